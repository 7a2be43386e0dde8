"""Where the mock vehicle's UDP socket goes: MAVSDK-style loopback URLs and free ports.

``udpout://127.0.0.1:P``: the vehicle sends to port P, where the client listens (MAVSDK
``udpin://127.0.0.1:P``); ``udpin://127.0.0.1:P``: the vehicle binds P (0 picks a free one)
and answers whoever sent last. Only IPv4 loopback is accepted: the simulated vehicle never
leaves the machine.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass
from urllib.parse import urlsplit

__all__ = ["Endpoint", "bind_ephemeral_except", "free_udp_port", "parse_connect_url"]


@dataclass(frozen=True)
class Endpoint:
    """Where the vehicle's socket goes: ``udpout`` sends to host:port, ``udpin`` binds it."""

    mode: str
    host: str
    port: int

    @property
    def pymavlink_device(self) -> str:
        """The same endpoint as a pymavlink ``mavlink_connection`` device string."""
        return f"{self.mode}:{self.host}:{self.port}"

    @property
    def peer_url(self) -> str:
        """The MAVSDK URL the other side uses to meet this endpoint."""
        other = "udpin" if self.mode == "udpout" else "udpout"
        return f"{other}://{self.host}:{self.port}"


def parse_connect_url(url: str) -> Endpoint:
    """``udpout://127.0.0.1:PORT`` or ``udpin://127.0.0.1:PORT`` -> :class:`Endpoint`.

    Only loopback hosts are accepted (``localhost`` is taken as 127.0.0.1).
    """
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(
            f"connect URL must look like udpout://127.0.0.1:PORT or udpin://127.0.0.1:PORT, "
            f"got {url!r}")
    parts = urlsplit(url)
    mode = parts.scheme.lower()
    if mode not in ("udpout", "udpin"):
        raise ValueError(
            f"connect URL scheme must be udpout:// (vehicle sends to PORT) or udpin:// "
            f"(vehicle listens on PORT), got {url!r}")
    try:
        port = parts.port
    except ValueError as exc:
        raise ValueError(f"connect URL has a bad port: {url!r}") from exc
    host = parts.hostname or ""
    if port is None or not host:
        raise ValueError(f"connect URL needs a host and a port, e.g. {mode}://127.0.0.1:14540, "
                         f"got {url!r}")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        addr = ipaddress.ip_address(host)
    except ValueError as exc:
        raise ValueError(f"connect URL host must be a loopback IP address such as 127.0.0.1, "
                         f"got {host!r}") from exc
    if not addr.is_loopback or addr.version != 4:
        raise ValueError(f"the mock vehicle only talks over IPv4 loopback (127.0.0.1), "
                         f"got {host!r}")
    if mode == "udpout" and port == 0:
        raise ValueError(f"udpout needs the client's port, not 0: {url!r}")
    return Endpoint(mode, host, port)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free now (the OS picks it), for a vehicle, daemon or GCS link."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]



def bind_ephemeral_except(sock: socket.socket, host: str, peer_port: int) -> socket.socket:
    """Bind `sock` to an OS-chosen port other than `peer_port`.

    The peer's port is often one `free_udp_port()` just released, and the OS may hand that
    very port out again as our source port; the listener meant to bind it would then fail
    (BIND_ERROR). Re-binding a fresh socket until the port differs keeps it free."""
    for attempt in range(8):
        if attempt:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((host, 0))
        if sock.getsockname()[1] != peer_port:
            return sock
        sock.close()
    raise OSError(f"could not pick a source port other than the peer's {peer_port}")

