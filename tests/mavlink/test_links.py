"""The daemon's link layer on its own: frame splitting, link URLs, MAVLink 2 signing, a serial link on a pty."""

from __future__ import annotations

import asyncio
import hashlib
import os

import pytest
from pymavlink.dialects.v20 import ardupilotmega, common as mavlink

from arrt_mav.mavlink.links import (
    MAX_UDP_PEERS,
    FrameParser,
    LinkSpec,
    LinkStats,
    LinkUrlError,
    SerialLink,
    TcpOutLink,
    UdpInLink,
    parse_link_url,
)
from arrt_mav.mavlink.signing import Signer, SigningKeyError, load_key, mavlink_timestamp, passphrase_key

KEY = bytes(range(32))


def frame(msg=None, src=(255, 190), seq=0) -> bytes:
    mav = mavlink.MAVLink(None, *src)
    mav.seq = seq
    msg = msg or mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    return msg.pack(mav)


def command() -> object:
    return mavlink.MAVLink_command_int_message(1, 191, 6, 31010, 0, 0, 7.0, 0, 0, 0, 473977419, 85455938, 10.0)


# ------------------------------------------------------------------ frames


def test_frames_split_from_garbage_and_bad_crc():
    stats = LinkStats()
    parser = FrameParser(stats)
    good = frame(command())
    bad = bytearray(frame())
    bad[-1] ^= 0xFF  # CRC
    frames = parser.feed(b"\x00\x13garbage" + good + bytes(bad) + good, stream=False)
    assert [f.name for f in frames] == ["COMMAND_INT", "COMMAND_INT"]
    assert frames[0].raw == good and frames[0].src == (255, 190) and not frames[0].signed
    assert stats.frames_in == 2 and stats.bad_in >= 2


def test_truncated_frame_is_dropped_on_datagrams_and_kept_on_streams():
    good = frame(command())
    parser = FrameParser(LinkStats())
    assert parser.feed(good[:10], stream=False) == []
    assert parser.feed(good[10:], stream=False) == []  # not glued to the previous datagram
    stream = FrameParser(LinkStats())
    assert stream.feed(good[:10]) == []
    assert [f.name for f in stream.feed(good[10:])] == ["COMMAND_INT"]


def test_a_false_start_byte_costs_a_wait_not_the_frames_after_it():
    # 0xFE in line noise looks like a MAVLink 1 start with a long length: once that many bytes
    # have come its CRC fails and the parser resynchronises one byte on, finding every frame.
    good = frame(command())
    stream = FrameParser(LinkStats())
    got = stream.feed(b"\xfe\xfd" + good)
    got += stream.feed(good * 12)
    assert len(got) == 13 and {f.name for f in got} == {"COMMAND_INT"}


def test_unknown_message_id_is_passed_on_uninterpreted():
    raw = bytearray(frame())
    raw[7:10] = (60000).to_bytes(3, "little")  # an id no dialect here knows (its CRC cannot be checked)
    (f,) = FrameParser(LinkStats()).feed(bytes(raw), stream=False)
    assert f.msg is None and f.msg_id == 60000 and f.raw == bytes(raw)


def test_nan_and_inf_fields_decode():
    msg = mavlink.MAVLink_command_int_message(1, 191, 6, 31010, 0, 0, float("nan"), 0, 0, 0, 1, 2, float("inf"))
    (f,) = FrameParser(LinkStats()).feed(frame(msg), stream=False)
    assert f.msg.z == float("inf") and f.msg.param1 != f.msg.param1


@pytest.mark.parametrize("url, spec", [
    ("udpin://0.0.0.0:14550", LinkSpec("udpin", "0.0.0.0", 14550)),
    ("udp://127.0.0.1:14540", LinkSpec("udpin", "127.0.0.1", 14540)),
    ("udpout://10.0.0.2:14550", LinkSpec("udpout", "10.0.0.2", 14550)),
    ("tcp://127.0.0.1:5760", LinkSpec("tcpout", "127.0.0.1", 5760)),
    ("tcpin://0.0.0.0:5760", LinkSpec("tcpin", "0.0.0.0", 5760)),
    ("serial:///dev/serial0:921600", LinkSpec("serial", path="/dev/serial0", baud=921600)),
    ("serial_flowcontrol:///dev/ttyTHS1:921600", LinkSpec("serial", path="/dev/ttyTHS1", baud=921600, flow_control=True)),
    # MAVSDK's own docstring form, an empty host listening everywhere, serial without a baud (57600)
    ("udp://:14540", LinkSpec("udpin", "0.0.0.0", 14540)),
    ("udpin://:14540", LinkSpec("udpin", "0.0.0.0", 14540)),
    ("serial:///dev/ttyAMA0", LinkSpec("serial", path="/dev/ttyAMA0", baud=57600)),
    # MAVProxy's forms
    ("udpin:0.0.0.0:14550", LinkSpec("udpin", "0.0.0.0", 14550)),
    ("udpout:10.0.0.2:14550", LinkSpec("udpout", "10.0.0.2", 14550)),
    ("udp:127.0.0.1:14550", LinkSpec("udpin", "127.0.0.1", 14550)),
    ("/dev/ttyAMA0,921600", LinkSpec("serial", path="/dev/ttyAMA0", baud=921600)),
    ("/dev/ttyAMA0", LinkSpec("serial", path="/dev/ttyAMA0", baud=57600)),
    ("tcp:host:5760", LinkSpec("tcpout", "host", 5760)),
    ("tcpin:0.0.0.0:5760", LinkSpec("tcpin", "0.0.0.0", 5760)),
])
def test_link_urls(url, spec):
    assert parse_link_url(url) == spec


@pytest.mark.parametrize("url", ["14550", "udpout://:14550", "udpin://host", "serial:///dev/ttyS0:fast", "ftp://x:1",
                                 "serial://ttyS0:57600", "udpin://h:port", "udpin://h:0", "udpin://h:70000",
                                 "/dev/ttyS0,fast", "ftp:x:1", "tcp://:5760", ""])
def test_bad_link_urls(url):
    with pytest.raises(LinkUrlError):
        parse_link_url(url)


def test_serial_link_on_a_pty():
    # A pty stands in for the UART: the daemon's SerialLink configures it, reads frames and writes.
    master, slave = os.openpty()
    got = []

    async def go():
        link = SerialLink("autopilot", LinkSpec("serial", path=os.ttyname(slave), baud=921600),
                          lambda _link, f: got.append(f))
        await link.open()
        try:
            os.write(master, b"\x00\x13" + frame(command())[:7])
            await asyncio.sleep(0.05)
            os.write(master, frame(command())[7:])  # a frame split across reads
            for _ in range(100):
                if got:
                    break
                await asyncio.sleep(0.01)
            link.send(frame())
            await asyncio.sleep(0.05)
            return os.read(master, 1024)
        finally:
            link.close()

    try:
        echoed = asyncio.run(go())
    finally:
        os.close(master)
        os.close(slave)
    assert [f.name for f in got] == ["COMMAND_INT"]
    assert echoed == frame()


def test_a_handler_that_raises_does_not_kill_the_link():
    # A TCP client link reads in a task: an exception from the frame handler escaping it would end
    # the task, and with it the link (no more frames, no reconnect), while the daemon ran on deaf.
    got = []

    def handler(_link, f):
        got.append(f.msg.seq)
        if f.msg.seq == 0:
            raise RuntimeError("handler bug")

    async def go():
        sent = asyncio.Event()

        async def serve(reader, writer):
            writer.write(frame(mavlink.MAVLink_mission_current_message(0)) +
                         frame(mavlink.MAVLink_mission_current_message(1)))
            await writer.drain()
            await asyncio.sleep(0.05)
            writer.write(frame(mavlink.MAVLink_mission_current_message(2)))
            await writer.drain()
            sent.set()
            await reader.read()  # until the link closes

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        link = TcpOutLink("autopilot", LinkSpec("tcpout", "127.0.0.1", port), handler)
        await link.open()
        try:
            await asyncio.wait_for(sent.wait(), 5.0)
            for _ in range(500):
                if 2 in got:
                    break
                await asyncio.sleep(0.01)
        finally:
            link.close()
            server.close()
        return link.stats

    stats = asyncio.run(go())
    assert got == [0, 1, 2]
    assert stats.handler_failed == 1


def test_udp_peers_are_senders_the_handler_took_and_bounded():
    # A udpin link sends to every peer: a sender whose frames the handler refuses (an unsigned one
    # on a signed GCS link) must not become one, nor may a flood of source ports grow the set.
    link = UdpInLink("gcs", LinkSpec("udpin", "127.0.0.1", 0), lambda _link, f: f.src[0] != 66)
    link._on_datagram(frame(src=(66, 190)), ("127.0.0.1", 1000))
    assert link.peers == {}
    for port in range(2000, 2000 + 3 * MAX_UDP_PEERS):
        link._on_datagram(frame(), ("127.0.0.1", port))
    assert len(link.peers) == MAX_UDP_PEERS
    assert ("127.0.0.1", 2000 + 3 * MAX_UDP_PEERS - 1) in link.peers  # the newest kept, the oldest gone
    assert ("127.0.0.1", 2000) not in link.peers


def test_a_first_peer_only_link_ignores_every_other_sender():
    got = []
    link = UdpInLink("mavsdk", LinkSpec("udpin", "127.0.0.1", 0), lambda _link, f: got.append(f.src),
                     first_peer_only=True)
    link._on_datagram(b"garbage", ("127.0.0.1", 3000))  # no frame: pins nothing
    link._on_datagram(frame(src=(1, 191)), ("127.0.0.1", 3001))
    link._on_datagram(frame(src=(1, 191)), ("127.0.0.1", 3002))  # another local process
    link._on_datagram(frame(src=(1, 191), seq=1), ("127.0.0.1", 3001))
    assert got == [(1, 191), (1, 191)] and list(link.peers) == [("127.0.0.1", 3001)]
    assert link.stats.foreign_in == 1


# ------------------------------------------------------------------ signing


def test_signed_frames_verify_once_and_tampering_fails():
    signer = Signer(KEY)
    receiver = Signer(KEY)
    signed = signer.sign(frame(command()))
    assert signed[2] & 0x01 and len(signed) == len(frame(command())) + 13
    assert receiver.verify(signed) == "ok"
    assert receiver.verify(signed) == "replayed"
    tampered = bytearray(signer.sign(frame(command())))
    tampered[12] ^= 0x01
    assert receiver.verify(bytes(tampered)) == "bad_signature"
    assert receiver.verify(frame(command())) == "unsigned"
    assert Signer(bytes(32)).verify(signer.sign(frame())) == "bad_signature"
    assert receiver.stats.good == 1 and receiver.stats.dropped == 3


def test_a_forged_frame_does_not_move_the_stream_on():
    signer, receiver = Signer(KEY), Signer(KEY)
    forged = bytearray(signer.sign(frame()))
    forged[-12:-6] = (2**47).to_bytes(6, "little")  # a timestamp far ahead, signature now wrong
    assert receiver.verify(bytes(forged)) == "bad_signature"
    assert receiver.verify(signer.sign(frame())) == "ok"  # the real sender is not locked out


def test_old_new_stream_is_a_replay():
    old = Signer(KEY, clock_s=lambda: 1.8e9 - 120)  # signed two minutes ago
    receiver = Signer(KEY, clock_s=lambda: 1.8e9)
    assert receiver.verify(old.sign(frame())) == "replayed"


def test_pymavlink_accepts_our_signature_and_we_accept_its():
    ours = Signer(KEY).sign(frame(command()))
    theirs = ardupilotmega.MAVLink(None, 255, 190)
    theirs.signing.secret_key = KEY
    msg = theirs.parse_char(bytearray(ours))
    assert msg is not None and msg.get_type() == "COMMAND_INT" and theirs.signing.goodsig_count == 1
    sender = ardupilotmega.MAVLink(None, 255, 190)
    sender.signing.secret_key = KEY
    sender.signing.sign_outgoing = True
    sender.signing.timestamp = Signer(KEY)._next_timestamp()
    assert Signer(KEY).verify(command().pack(sender)) == "ok"


def test_mavlink1_frame_is_signed_as_mavlink2():
    mav = mavlink.MAVLink(None, 1, 1)
    v1 = command().pack(mav, force_mavlink1=True)
    assert v1[0] == 0xFE
    signed = Signer(KEY).sign(v1)
    assert signed[0] == 0xFD
    (f,) = FrameParser(LinkStats()).feed(signed, stream=False)
    assert f.name == "COMMAND_INT" and f.src == (1, 1) and f.signed
    assert Signer(KEY).verify(signed) == "ok"


def test_key_files(tmp_path):
    key = tmp_path / "k"
    key.write_text(KEY.hex() + "\n")
    key.chmod(0o600)
    assert load_key(key) == KEY
    key.chmod(0o400)
    assert load_key(key) == KEY
    for mode in (0o640, 0o644, 0o604, 0o660, 0o700):  # owner-only: no group, no other, no execute
        key.chmod(mode)
        with pytest.raises(SigningKeyError, match="chmod 600"):
            load_key(key)
    key.chmod(0o600)
    key.write_text("abc\n")
    with pytest.raises(SigningKeyError, match="64 hex"):
        load_key(key)
    with pytest.raises(SigningKeyError, match="No such file"):
        load_key(tmp_path / "missing")
    assert passphrase_key("secret") == hashlib.sha256(b"secret").digest()


def test_our_own_frames_sent_back_are_reflected_not_a_new_stream():
    ours = Signer(KEY, link_id=195, own_ids=(1, 195))
    heartbeat = mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3)
    own = ours.sign(heartbeat.pack(mavlink.MAVLink(None, 1, 195)))
    routed = ours.sign(heartbeat.pack(mavlink.MAVLink(None, 1, 1)))  # the autopilot's, re-signed by us
    assert ours.verify(own) == "reflected" and ours.verify(routed) == "reflected"
    gcs = Signer(KEY, link_id=0)  # MAVProxy / pymavlink: link id 0, system 255
    assert ours.verify(gcs.sign(heartbeat.pack(mavlink.MAVLink(None, 255, 190)))) == "ok"
    assert ours.stats.reflected == 2 and ours.stats.good == 1


def test_a_timestamp_far_ahead_is_refused_and_moves_no_clock():
    wall = [1.8e9]
    ours = Signer(KEY, clock_s=lambda: wall[0])
    day_ahead = Signer(KEY, link_id=1, clock_s=lambda: wall[0] + 86400)
    heartbeat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    assert ours.verify(day_ahead.sign(heartbeat.pack(mavlink.MAVLink(None, 255, 190)))) == "future"
    assert ours.stats.future == 1
    just_ahead = Signer(KEY, link_id=2, clock_s=lambda: wall[0] + 50)  # clocks a little apart: fine
    assert ours.verify(just_ahead.sign(heartbeat.pack(mavlink.MAVLink(None, 255, 190)))) == "ok"
    now = Signer(KEY, link_id=3, clock_s=lambda: wall[0])  # a new stream at the true time
    assert ours.verify(now.sign(heartbeat.pack(mavlink.MAVLink(None, 254, 190)))) == "ok"
    assert ours._timestamp <= mavlink_timestamp(wall[0] + 60)


def test_crc_extras_recovered_for_unknown_ids_are_bounded(monkeypatch):
    # The autopilot link may carry ids our dialect lacks (up to 2**24 of them): the extras recovered
    # from their CRCs are cached, but not without bound.
    from pymavlink.dialects.v20 import ardupilotmega

    from arrt_mav.mavlink import signing

    monkeypatch.setattr(signing, "_UNKNOWN_CRC_EXTRA", {})
    n = signing.MAX_UNKNOWN_CRC_EXTRAS + 100
    for i in range(n):
        msg_id, extra = 0x700000 + i, (7 * i) % 256
        header = bytes([0xFD, 4, 0, 0, 0, 1, 1]) + msg_id.to_bytes(3, "little")
        crc = ardupilotmega.x25crc(header[1:] + b"abcd")
        crc.accumulate(bytes([extra]))
        raw = header + b"abcd" + crc.crc.to_bytes(2, "little")
        assert signing.crc_extra(msg_id, raw) == extra
    assert len(signing._UNKNOWN_CRC_EXTRA) == signing.MAX_UNKNOWN_CRC_EXTRAS
