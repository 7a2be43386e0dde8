"""The daemon's MAVLink links: raw frames in and out of UDP, TCP and serial ports, on asyncio.

The daemon owns every link itself (pymavlink decodes, these classes carry bytes) so it always
knows which link a message came from: vehicle state is believed only from the autopilot link,
requests only from the GCS link, and a GCS link can be signed (:mod:`.signing`). MAVSDK, kept
for the mission upload, talks to the daemon over a private loopback link
(:class:`UdpOutLink` towards the daemon's :class:`UdpInLink` on 127.0.0.1) and never sees the
GCS link.

URLs are MAVSDK's: ``udpin://HOST:PORT`` (listen; answer every peer heard in the last
:data:`PEER_TIMEOUT_S`; ``udpin://:PORT`` on every interface), ``udpout://HOST:PORT`` (send
there), ``tcpin://HOST:PORT``, ``tcpout://HOST:PORT`` (``tcp://`` too),
``serial:///dev/ttyAMA0:921600`` (57600 baud without ``:BAUD``, as MAVSDK; and
``serial_flowcontrol://`` with RTS/CTS). ``udp://`` is ``udpin://`` (``udp://:14540`` is
MAVSDK's own example). MAVProxy's forms are taken too: ``udpin:0.0.0.0:14550``,
``udpout:HOST:PORT``, ``udp:HOST:PORT`` (listen), ``tcp:HOST:5760`` (connect),
``tcpin:HOST:PORT`` and ``/dev/ttyAMA0,921600`` (57600 without ``,BAUD``).

Frames are split with their own lengths and checked with pymavlink (CRC, length); garbage,
truncated frames and bad CRCs are dropped and counted. A frame of a message id the dialect
does not know cannot be CRC-checked; it is passed on (routed) but never interpreted.
"""

from __future__ import annotations

import asyncio
import collections
import errno
import logging
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: The daemon's default component id: MAV_COMP_ID_PATHPLANNER, MAVLink's id for a component that
#: "finds an optimal path between points", and MAVSDK's companion default (191, the first
#: release's MAV_COMP_ID_ONBOARD_COMPUTER, is configurable: DaemonConfig.component_id).
COMPONENT_ID = mavlink.MAV_COMP_ID_PATHPLANNER  # 195
PEER_TIMEOUT_S = 10.0  # a udpin peer silent this long gets no more frames
MAX_UDP_PEERS = 16  # a udpin link answers at most this many peers (the ones heard last)
_MAX_FRAME = 280
_STX_V1, _STX_V2 = 0xFE, 0xFD
_log = logging.getLogger("arrt_mav.daemon")


class LinkUrlError(ValueError):
    """A link URL that cannot be used; the message shows the accepted forms."""


@dataclass(frozen=True)
class LinkSpec:
    scheme: str  # udpin | udpout | tcpin | tcpout | serial
    host: str = ""
    port: int = 0
    path: str = ""  # serial device
    baud: int = 0
    flow_control: bool = False


_FORMS = ("udpin://[HOST]:PORT, udpout://HOST:PORT, tcpin://HOST:PORT, tcpout://HOST:PORT, serial:///dev/ttyX[:BAUD], "
          "or MAVProxy's udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, /dev/ttyX[,BAUD]")
#: Serial speed when the URL names none, as MAVSDK and MAVProxy take it.
DEFAULT_BAUD = 57600
# MAVSDK's scheme aliases; MAVProxy's (mavutil) "udp:" listens and "tcp:" connects, the same.
_SCHEMES = {"udp": "udpin", "tcp": "tcpout", "udpin": "udpin", "udpout": "udpout", "tcpin": "tcpin", "tcpout": "tcpout"}


def parse_link_url(url: str) -> LinkSpec:
    """A link URL in MAVSDK's form (``udpin://:14540`` = every interface) or MAVProxy's
    (``udpin:0.0.0.0:14550``, ``tcp:host:5760``, ``/dev/ttyAMA0,921600``) -> LinkSpec."""
    if not isinstance(url, str) or not url:
        raise LinkUrlError(f"expected a link URL ({_FORMS}), got {url!r}")
    if url.startswith("/"):  # MAVProxy's serial form: DEVICE[,BAUD]
        path, _, baud = url.partition(",")
        return LinkSpec("serial", path=path, baud=_baud(baud, url))
    if "://" in url:
        scheme, rest = url.split("://", 1)
    elif ":" in url:  # MAVProxy's SCHEME:HOST:PORT
        scheme, rest = url.split(":", 1)
        if scheme not in _SCHEMES:
            raise LinkUrlError(f"unknown link type {scheme!r} in {url!r}; use {_FORMS}")
    else:
        raise LinkUrlError(f"expected a link URL ({_FORMS}), got {url!r}")
    if scheme in ("serial", "serial_flowcontrol"):
        path, sep, baud = rest.rpartition(":") if ":" in rest else (rest, "", "")
        if not path.startswith("/"):
            raise LinkUrlError(f"expected serial:///dev/ttyX[:BAUD], got {url!r}")
        return LinkSpec("serial", path=path, baud=_baud(baud, url), flow_control=scheme == "serial_flowcontrol")
    if scheme not in _SCHEMES:
        raise LinkUrlError(f"unknown link type {scheme!r} in {url!r}; use {_FORMS}")
    scheme = _SCHEMES[scheme]
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host and scheme in ("udpin", "tcpin"):
        host = "0.0.0.0"  # udpin://:14540 listens on every interface (MAVSDK)
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535 or "/" in host:
        raise LinkUrlError(f"expected {scheme}://HOST:PORT, got {url!r}")
    return LinkSpec(scheme, host=host, port=int(port))


def _baud(text: str, url: str) -> int:
    if not text:
        return DEFAULT_BAUD
    if not text.isdigit() or int(text) <= 0:
        raise LinkUrlError(f"baud rate {text!r} in {url!r} is not a positive whole number")
    return int(text)


# ------------------------------------------------------------------ frames


@dataclass(frozen=True)
class Frame:
    """One MAVLink frame as received: its bytes and, when the dialect knows its id, the decoded message."""

    raw: bytes
    msg: Any | None  # pymavlink message; None for an id the dialect does not know
    src: tuple[int, int]  # header (system id, component id)
    msg_id: int
    signed: bool  # carries a signature block (not yet checked)
    peer: Any = None  # the UDP sender's address; None on a stream or serial link (one peer)

    @property
    def name(self) -> str:
        return self.msg.get_type() if self.msg is not None else f"UNKNOWN_{self.msg_id}"


@dataclass
class LinkStats:
    frames_in: int = 0
    bad_in: int = 0  # garbage bytes runs, truncated frames, bad CRC, undecodable payloads
    frames_out: int = 0
    send_failed: int = 0
    handler_failed: int = 0  # frames whose handler raised (logged; the link reads on)
    foreign_in: int = 0  # datagrams from another sender than a first-peer-only link's peer


class FrameParser:
    """Splits bytes into frames. A datagram link calls :meth:`feed` with ``stream=False``, so a
    truncated frame at a datagram's end is dropped, not glued to the next datagram."""

    def __init__(self, stats: LinkStats) -> None:
        self._buf = bytearray()
        self._decoder = mavlink.MAVLink(None)
        self.stats = stats

    def feed(self, data: bytes, stream: bool = True, peer: Any = None) -> list[Frame]:
        buf = self._buf
        buf += data
        out: list[Frame] = []
        i = 0
        n = len(buf)
        while i < n:
            j1, j2 = buf.find(_STX_V1, i), buf.find(_STX_V2, i)
            j = min(x for x in (j1, j2, n) if x >= 0)
            if j > i:
                self.stats.bad_in += 1  # bytes between frames
            if j >= n:
                i = n
                break
            v2 = buf[j] == _STX_V2
            head = 10 if v2 else 6
            if n - j < head:
                break
            length = buf[j + 1]
            flags = buf[j + 2] if v2 else 0
            if flags & ~0x01:
                self.stats.bad_in += 1  # no incompat flag but "signed" exists
                i = j + 1
                continue
            total = head + length + 2 + (13 if flags & 0x01 else 0)
            if n - j < total:
                break
            raw = bytes(buf[j:j + total])
            frame = self._decode(raw, v2, peer)
            if frame is None:
                self.stats.bad_in += 1
                i = j + 1  # resynchronise from the next byte
                continue
            out.append(frame)
            self.stats.frames_in += 1
            i = j + total
        rest = buf[i:]
        if not stream or len(rest) > _MAX_FRAME:
            if rest:
                self.stats.bad_in += 1
            rest = bytearray()
        self._buf = bytearray(rest)
        return out

    def _decode(self, raw: bytes, v2: bool, peer: Any = None) -> Frame | None:
        if v2:
            msg_id = raw[7] | raw[8] << 8 | raw[9] << 16
            src = (raw[5], raw[6])
            signed = bool(raw[2] & 0x01)
        else:
            msg_id, src, signed = raw[5], (raw[3], raw[4]), False
        try:
            msg = self._decoder.decode(bytearray(raw))
        except Exception:  # bad CRC, bad length, payload that does not unpack
            return None
        if msg.get_type() == "UNKNOWN" or isinstance(msg, mavlink.MAVLink_unknown):
            msg = None
        return Frame(raw, msg, src, msg_id, signed, peer)


class DuplicateFilter:
    """Tells a frame the link delivered twice from a new one: the same sender, sequence number and
    bytes as one of the sender's last `window` frames. A sender re-sending on purpose (an autopilot
    re-requesting a mission item) packs a new frame with the next sequence number, so it is never
    taken for a duplicate; identical bytes under the same number come only from the link."""

    def __init__(self, window: int = 8, max_senders: int = 64) -> None:
        self.window = window
        self.max_senders = max_senders
        self._recent: dict[tuple[int, int], collections.deque] = {}

    def is_duplicate(self, frame: Frame) -> bool:
        seq = frame.raw[4] if frame.raw[0] == _STX_V2 else frame.raw[2]
        key = (seq, frame.raw)
        recent = self._recent.get(frame.src)
        if recent is None:
            if len(self._recent) >= self.max_senders:
                del self._recent[next(iter(self._recent))]
            recent = self._recent[frame.src] = collections.deque(maxlen=self.window)
        if key in recent:
            return True
        recent.append(key)
        return False


# ------------------------------------------------------------------ links


# Returns False for a frame it refused (e.g. unsigned on a signed link): its sender is no udpin peer.
FrameHandler = Callable[["Link", Frame], "bool | None"]


class Link:
    """A bidirectional frame carrier. :meth:`open` starts it; frames go to `on_frame` in the loop's thread."""

    def __init__(self, name: str, spec: LinkSpec, on_frame: FrameHandler) -> None:
        self.name = name
        self.spec = spec
        self.on_frame = on_frame
        self.stats = LinkStats()

    async def open(self) -> None:
        raise NotImplementedError

    def send(self, raw: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def _deliver(self, frames: list[Frame]) -> bool:
        """Hands each frame to the handler; True when it took at least one."""
        # A handler's exception must not escape into the link's reader: on TCP that would end the
        # read task, and the link with it, while the daemon ran on deaf.
        took = False
        for frame in frames:
            try:
                took |= self.on_frame(self, frame) is not False
            except Exception:
                self.stats.handler_failed += 1
                _log.exception("frame handler failed", extra={"event": "message_error", "fields": {
                    "link": self.name, "message": frame.name}})
        return took

    @property
    def description(self) -> str:
        s = self.spec
        return f"{s.scheme}://{s.path}:{s.baud}" if s.scheme == "serial" else f"{s.scheme}://{s.host}:{s.port}"


class _Datagram(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, Any], None]) -> None:
        self.on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:  # ICMP port unreachable: the peer is not up yet
        pass


class _DatagramLink(Link):
    """UDP: one datagram transport and parser; a truncated frame ends with its datagram."""

    def __init__(self, name: str, spec: LinkSpec, on_frame: FrameHandler) -> None:
        super().__init__(name, spec, on_frame)
        self._transport: asyncio.DatagramTransport | None = None
        self._parser = FrameParser(self.stats)

    async def _open(self, **endpoint: Any) -> None:
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(lambda: _Datagram(self._on_datagram), **endpoint)

    def _on_datagram(self, data: bytes, addr: Any) -> None:
        self._deliver(self._parser.feed(data, stream=False, peer=addr))

    def _sendto(self, raw: bytes, addr: Any = None) -> None:
        try:
            self._transport.sendto(raw, addr)
            self.stats.frames_out += 1
        except OSError:
            self.stats.send_failed += 1

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None


class UdpInLink(_DatagramLink):
    """Listens on HOST:PORT; sends to every peer heard from in the last PEER_TIMEOUT_S.

    A peer is a sender of frames the handler took (an unsigned sender on a signed GCS link is
    none), and only the MAX_UDP_PEERS heard last are kept, so a flood of source addresses
    neither grows memory nor multiplies what the daemon sends. With `first_peer_only` the first
    sender of frames is the link's only peer for good and every other sender is ignored (the
    daemon's loopback link to MAVSDK: no other local process may reach the autopilot through it,
    around the GCS link's signing and allow-list)."""

    def __init__(self, name: str, spec: LinkSpec, on_frame: FrameHandler, *, first_peer_only: bool = False) -> None:
        super().__init__(name, spec, on_frame)
        self.peers: dict[Any, float] = {}
        self._first_peer_only = first_peer_only
        self._pinned: Any = None  # the one peer of a first-peer-only link, once heard

    async def open(self) -> None:
        await self._open(local_addr=(self.spec.host, self.spec.port))

    @property
    def local_port(self) -> int:
        return self._transport.get_extra_info("sockname")[1] if self._transport else 0

    def _on_datagram(self, data: bytes, addr: Any) -> None:
        if self._pinned is not None and addr != self._pinned:
            self.stats.foreign_in += 1
            return
        frames = self._parser.feed(data, stream=False, peer=addr)
        if not frames:
            return
        if self._first_peer_only:
            self._pinned = addr
        known = addr in self.peers
        self.peers.pop(addr, None)
        self.peers[addr] = time.monotonic()  # before delivery: a reply to this very frame must reach it
        if not self._deliver(frames) and not known:
            del self.peers[addr]
        elif len(self.peers) > MAX_UDP_PEERS:
            del self.peers[next(iter(self.peers))]  # dict order is the order last heard

    def forget_peers_but(self, addr: Any) -> None:
        """Sends go to `addr` alone from now on (the autopilot link once it is pinned to one peer)."""
        for other in [a for a in self.peers if a != addr]:
            del self.peers[other]

    def send(self, raw: bytes) -> None:
        if self._transport is None:
            return
        now = time.monotonic()
        for addr, seen in list(self.peers.items()):
            if now - seen > PEER_TIMEOUT_S:
                del self.peers[addr]
            else:
                self._sendto(raw, addr)


class UdpOutLink(_DatagramLink):
    """Sends to HOST:PORT from an ephemeral port; takes replies from there."""

    async def open(self) -> None:
        await self._open(remote_addr=(self.spec.host, self.spec.port))

    def send(self, raw: bytes) -> None:
        if self._transport is not None:
            self._sendto(raw)


class _StreamLink(Link):
    """TCP: every connected peer gets every frame; each has its own parser."""

    def __init__(self, name: str, spec: LinkSpec, on_frame: FrameHandler) -> None:
        super().__init__(name, spec, on_frame)
        self._writers: dict[asyncio.StreamWriter, FrameParser] = {}
        self._tasks: list[asyncio.Task] = []

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        parser = FrameParser(self.stats)
        self._writers[writer] = parser
        try:
            while data := await reader.read(4096):
                self._deliver(parser.feed(data))
        except (ConnectionError, OSError):
            pass
        finally:
            self._writers.pop(writer, None)
            writer.close()

    def send(self, raw: bytes) -> None:
        for writer in list(self._writers):
            if writer.transport.get_write_buffer_size() > 65536:
                self.stats.send_failed += 1  # a peer not reading must not grow our memory
                continue
            writer.write(raw)
            self.stats.frames_out += 1

    def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for writer in list(self._writers):
            writer.close()
        self._writers.clear()


class TcpInLink(_StreamLink):
    _server: asyncio.Server | None = None

    async def open(self) -> None:
        self._server = await asyncio.start_server(self._serve, self.spec.host, self.spec.port)

    def close(self) -> None:
        super().close()
        if self._server is not None:
            self._server.close()


class TcpOutLink(_StreamLink):
    """Connects to HOST:PORT, and again every second after the connection drops."""

    async def open(self) -> None:
        self._tasks.append(asyncio.create_task(self._connect_loop()))

    async def _connect_loop(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.spec.host, self.spec.port)
            except OSError:
                await asyncio.sleep(1.0)
                continue
            await self._serve(reader, writer)
            await asyncio.sleep(1.0)


class SerialLink(Link):
    """A UART (termios, raw, 8N1) read with the loop's reader callbacks: no thread, no pyserial."""

    def __init__(self, name: str, spec: LinkSpec, on_frame: FrameHandler) -> None:
        super().__init__(name, spec, on_frame)
        self._fd: int | None = None
        self._parser = FrameParser(self.stats)

    async def open(self) -> None:
        import termios

        speed = getattr(termios, f"B{self.spec.baud}", None)
        if speed is None:
            raise OSError(errno.EINVAL, f"baud rate {self.spec.baud} not supported")
        fd = os.open(self.spec.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            attrs = termios.tcgetattr(fd)
            attrs[0] = 0  # iflag: raw
            attrs[1] = 0  # oflag
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL | (termios.CRTSCTS if self.spec.flow_control else 0)
            attrs[3] = 0  # lflag: no echo, not canonical
            attrs[4] = attrs[5] = speed
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except (OSError, termios.error) as exc:
            os.close(fd)
            raise OSError(errno.EINVAL, f"cannot configure {self.spec.path}: {exc}") from None
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._readable)

    def _readable(self) -> None:
        try:
            data = os.read(self._fd, 4096)
        except BlockingIOError:
            return
        except OSError:
            self.stats.bad_in += 1
            return
        self._deliver(self._parser.feed(data))

    def send(self, raw: bytes) -> None:
        if self._fd is None:
            return
        try:
            os.write(self._fd, raw)  # a full UART buffer drops the frame rather than stall the loop
            self.stats.frames_out += 1
        except OSError:
            self.stats.send_failed += 1

    def close(self) -> None:
        if self._fd is not None:
            try:
                asyncio.get_running_loop().remove_reader(self._fd)
            except RuntimeError:
                pass
            os.close(self._fd)
            self._fd = None


def make_link(name: str, url: str, on_frame: FrameHandler) -> Link:
    spec = parse_link_url(url)
    cls = {"udpin": UdpInLink, "udpout": UdpOutLink, "tcpin": TcpInLink, "tcpout": TcpOutLink,
           "serial": SerialLink}[spec.scheme]
    return cls(name, spec, on_frame)


# ------------------------------------------------------------------ MAVSDK


def companion_configuration(system_id: int, component_id: int = COMPONENT_ID) -> Any:
    """MAVSDK configuration of component (system_id, component_id) heartbeating as MAV_TYPE_ONBOARD_CONTROLLER.

    ``Configuration.create_manual`` would make MAVSDK heartbeat as MAV_TYPE_GENERIC (its
    "custom" component type); the companion-computer type gives ONBOARD_CONTROLLER and
    always-on heartbeats, and only its default ids (1, 195) are replaced.
    """
    from mavsdk.asyncio import ComponentType, Configuration

    config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    config.system_id = system_id
    config.component_id = component_id
    return config


@dataclass
class Outgoing:
    """Packs the daemon's own messages as (system id, component id), MAVLink 2, with its own sequence."""

    system_id: int
    component_id: int = COMPONENT_ID
    _mav: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._mav = mavlink.MAVLink(None, self.system_id, self.component_id)

    def pack(self, msg: Any) -> bytes:
        raw = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return raw
