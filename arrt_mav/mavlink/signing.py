"""MAVLink 2 message signing on raw frames (the MAVLink signing spec), for the daemon's GCS link.

A signed frame ends with 13 bytes: link id (1), timestamp (6, little-endian, units of 10 us
since 2015-01-01 00:00 UTC) and the first 6 bytes of SHA-256(secret key + the frame up to and
including the timestamp). Incoming frames are judged by :meth:`Signer.verify`:

* ``unsigned``: no signature (incompat flag 0x01 clear, or a MAVLink 1 frame);
* ``bad_signature``: the signature does not match the key;
* ``reflected``: a frame we signed ourselves, sent back to us: it carries our own (system id,
  component id), or our link id with our system id (the autopilot's frames we re-sign for the
  GCS link). Without this, any host on the GCS link could replay our frames as a new stream;
* ``future``: a timestamp more than :data:`MAX_AHEAD_S` (60 s) ahead of our wall clock;
* ``replayed``: the signature matches but the timestamp is not newer than the last one of its
  stream (link id, system id, component id), or a new stream starts more than a minute behind
  our clock.

Only a frame whose signature checks and whose timestamp is at most a minute ahead moves its
stream's timestamp (and our own signing clock) on, so neither a forged frame nor one dated a
day ahead can lock a real sender out. :meth:`Signer.sign` signs a frame with the original header kept (a
MAVLink 1 frame is re-framed as MAVLink 2 first), which is how the daemon signs both its own
messages and those it routes onto the GCS link.

The key file holds the 32-byte secret as 64 hex characters on one line. MAVProxy's
``signing setup PASSPHRASE`` uses SHA-256 of the passphrase as the key; the same key in a file:
``printf %s 'PASSPHRASE' | sha256sum | cut -c1-64 > key && chmod 600 key``.
"""

from __future__ import annotations

import hashlib
import os
import stat
import struct
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13
_EPOCH_2015_S = 1420070400  # 2015-01-01 00:00:00 UTC
_NEW_STREAM_SLACK = 60 * 100_000  # a new stream may start a minute behind us (10 us units)
MAX_AHEAD_S = 60.0  # a timestamp further ahead of our wall clock is refused, never followed
_MAX_AHEAD = int(MAX_AHEAD_S * 100_000)


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message says why and how to fix it."""


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy derives from a passphrase (SHA-256 of its UTF-8 bytes)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_key(path: str | os.PathLike) -> bytes:
    """The 32-byte secret from a key file; refused when others may read it or it is malformed."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise SigningKeyError(f"signing key {p}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SigningKeyError(f"signing key {p}: not a regular file")
    if st.st_mode & (stat.S_IRWXO | stat.S_IRWXG | stat.S_IXUSR):
        raise SigningKeyError(f"signing key {p}: mode {stat.S_IMODE(st.st_mode):04o} is not owner-only; "
                              f"chmod 600 {p} (or 400), owned by the user the daemon runs as")
    try:
        text = p.read_text().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"signing key {p}: cannot read: {exc}") from None
    if len(text) != 64 or any(c not in "0123456789abcdefABCDEF" for c in text):
        raise SigningKeyError(f"signing key {p}: expected 64 hex characters (32 bytes) on one line")
    return bytes.fromhex(text)


def mavlink_timestamp(now_s: float | None = None) -> int:
    """Now in signing units: 10 us since 2015-01-01 UTC."""
    return int(((time.time() if now_s is None else now_s) - _EPOCH_2015_S) * 100_000)


@dataclass
class SigningStats:
    good: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0
    reflected: int = 0
    future: int = 0

    @property
    def dropped(self) -> int:
        return self.unsigned + self.bad_signature + self.replayed + self.reflected + self.future


class Signer:
    """Verifies and signs frames with one secret key. Not thread-safe: use from one thread.

    `own_ids` = (system id, component id) the frames we send carry: frames back with them (or with
    our `link_id` and our system id) are ``reflected``."""

    def __init__(self, key: bytes, link_id: int = 0, clock_s=time.time,
                 own_ids: tuple[int, int] | None = None) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")
        self._key = bytes(key)
        self.link_id = link_id & 0xFF
        self.own_ids = own_ids
        self._clock_s = clock_s
        self._timestamp = 0
        self._streams: dict[tuple[int, int, int], int] = {}
        self.stats = SigningStats()

    def _next_timestamp(self) -> int:
        self._timestamp = max(self._timestamp + 1, mavlink_timestamp(self._clock_s()))
        return self._timestamp

    def verify(self, frame: bytes) -> str:
        """'ok', 'unsigned', 'bad_signature', 'reflected', 'future' or 'replayed' (counted in :attr:`stats`)."""
        if len(frame) < 10 + SIGNATURE_LEN + 2 or frame[0] != 0xFD or not frame[2] & IFLAG_SIGNED:
            self.stats.unsigned += 1
            return "unsigned"
        body, signature = frame[:-6], frame[-6:]
        if hashlib.sha256(self._key + body).digest()[:6] != signature:
            self.stats.bad_signature += 1
            return "bad_signature"
        link_id = frame[-13]
        src = (frame[5], frame[6])
        if self.own_ids is not None and (src == self.own_ids or (link_id == self.link_id and src[0] == self.own_ids[0])):
            self.stats.reflected += 1
            return "reflected"
        stamp = int.from_bytes(frame[-12:-6], "little")
        wall = mavlink_timestamp(self._clock_s())
        if stamp > wall + _MAX_AHEAD:
            self.stats.future += 1
            return "future"
        stream = (link_id, *src)
        last = self._streams.get(stream)
        now = max(self._timestamp, wall)
        if (last is not None and stamp <= last) or (last is None and stamp + _NEW_STREAM_SLACK < now):
            self.stats.replayed += 1
            return "replayed"
        self._streams[stream] = stamp
        self._timestamp = max(self._timestamp, stamp)  # per the spec: never send behind a peer
        self.stats.good += 1
        return "ok"

    def sign(self, frame: bytes) -> bytes:
        """`frame` (MAVLink 1 or 2, signed or not) signed with our key, header fields kept."""
        frame = to_v2_unsigned(frame)
        header = bytearray(frame[:10])
        header[2] |= IFLAG_SIGNED
        payload = frame[10:-2]
        msg_id = int.from_bytes(frame[7:10], "little")
        crc = mavlink.x25crc(bytes(header[1:]) + payload)
        crc.accumulate(bytes([crc_extra(msg_id, frame)]))
        body = bytes(header) + payload + struct.pack("<H", crc.crc)
        body += bytes([self.link_id]) + self._next_timestamp().to_bytes(6, "little")
        return body + hashlib.sha256(self._key + body).digest()[:6]


_UNKNOWN_CRC_EXTRA: dict[int, int] = {}
MAX_UNKNOWN_CRC_EXTRAS = 1024  # message ids are 24 bits: the cache of recovered extras is bounded


def crc_extra(msg_id: int, frame: bytes) -> int:
    """The message's CRC extra; for a message unknown to the dialect, recovered from the frame's own CRC."""
    cls = mavlink.mavlink_map.get(msg_id)
    if cls is not None:
        return cls.crc_extra
    if msg_id in _UNKNOWN_CRC_EXTRA:
        return _UNKNOWN_CRC_EXTRA[msg_id]
    v2 = frame[0] == 0xFD
    end = len(frame) - (SIGNATURE_LEN if v2 and frame[2] & IFLAG_SIGNED else 0)
    want = int.from_bytes(frame[end - 2:end], "little")
    for extra in range(256):  # the one byte that makes the sender's CRC come out
        crc = mavlink.x25crc(bytes(frame[1:end - 2]))
        crc.accumulate(bytes([extra]))
        if crc.crc == want:
            if len(_UNKNOWN_CRC_EXTRA) < MAX_UNKNOWN_CRC_EXTRAS:
                _UNKNOWN_CRC_EXTRA[msg_id] = extra
            return extra
    return 0


def to_v2_unsigned(frame: bytes) -> bytes:
    """A MAVLink 2 frame without signature, same header fields and payload (CRC as received)."""
    if frame[0] == 0xFD:
        if frame[2] & IFLAG_SIGNED:
            frame = frame[:-SIGNATURE_LEN]
        return bytes(frame)
    # MAVLink 1: FE len seq sys comp msgid payload crc -> FD len 0 0 seq sys comp msgid(3) payload crc
    length, seq, sysid, compid, msg_id = frame[1], frame[2], frame[3], frame[4], frame[5]
    payload = bytes(frame[6:6 + length])
    header = bytes([0xFD, length, 0, 0, seq, sysid, compid]) + msg_id.to_bytes(3, "little")
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(bytes([crc_extra(msg_id, frame)]))
    return header + payload + struct.pack("<H", crc.crc)
