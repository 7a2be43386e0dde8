"""Which sender on a UDP autopilot link is the autopilot: one peer address, pinned.

A ``udpin://`` autopilot link hears every local program that sends to its port. Only one of
them is the autopilot (or the router in front of it), so the link is pinned to one address:

* ``autopilot_peer`` configured (``HOST:PORT``): that address and no other, ever;
* otherwise the first address that sends the autopilot's heartbeat (the vehicle's system id,
  an autopilot type, a vehicle MAV_TYPE). If that peer then stays silent longer than
  ``repin_after_s`` (the autopilot restarted on a new port), the next address to send the
  autopilot's heartbeat takes its place.

Every frame from another address is dropped before it reaches MAVSDK, the vehicle state or
the routing, and counted by why (:attr:`AutopilotPin.dropped`):

* ``before_autopilot``: nothing is pinned yet and the frame is no autopilot heartbeat;
* ``foreign_peer``: another address than the pinned one.

Stream and serial links have one peer by construction (``peer`` None): nothing is judged.
Sans-IO: the caller passes the clock.
"""

from __future__ import annotations

import collections
import ipaddress
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

# MAV_TYPEs of components that are no flight controller, whatever their HEARTBEAT's autopilot field
# says (companion scripts often send MAV_AUTOPILOT_GENERIC): their base/custom mode is not the vehicle's.
NOT_A_VEHICLE = frozenset({
    mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB,
    mavlink.MAV_TYPE_CAMERA, mavlink.MAV_TYPE_CHARGING_STATION, mavlink.MAV_TYPE_FLARM, mavlink.MAV_TYPE_SERVO,
    mavlink.MAV_TYPE_ODID, mavlink.MAV_TYPE_BATTERY, mavlink.MAV_TYPE_PARACHUTE, mavlink.MAV_TYPE_LOG,
    mavlink.MAV_TYPE_OSD, mavlink.MAV_TYPE_IMU, mavlink.MAV_TYPE_GPS, mavlink.MAV_TYPE_WINCH,
})


class PeerAddressError(ValueError):
    """An autopilot_peer that is not HOST:PORT with an IP address."""


@dataclass(frozen=True)
class PeerAddress:
    host: str  # an IP address literal, normalised (ipaddress)
    port: int

    @classmethod
    def parse(cls, text: str) -> PeerAddress:
        """'127.0.0.1:14580' or '[::1]:14580' -> PeerAddress; PeerAddressError otherwise."""
        if not isinstance(text, str) or ":" not in text:
            raise PeerAddressError(f"expected HOST:PORT (an IP address and a UDP port, e.g. 127.0.0.1:14580), got {text!r}")
        host, _, port = text.rpartition(":")
        host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
        try:
            address = ipaddress.ip_address(host)
        except ValueError:
            raise PeerAddressError(f"{host!r} in {text!r} is no IP address; give the sender's address, "
                                   f"e.g. 127.0.0.1:14580") from None
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise PeerAddressError(f"port {port!r} in {text!r} must be 1..65535")
        return cls(str(address), int(port))

    def matches(self, addr: Any) -> bool:
        """True for a socket address (host, port[, flow, scope]) that is this one."""
        try:
            return ipaddress.ip_address(addr[0]) == ipaddress.ip_address(self.host) and int(addr[1]) == self.port
        except (TypeError, ValueError, IndexError):
            return False


def is_autopilot_heartbeat(msg: Any, src: tuple[int, int], system_id: int) -> bool:
    """A HEARTBEAT of the vehicle's flight controller (not a camera, gimbal, GCS or companion)."""
    return (msg is not None and msg.get_type() == "HEARTBEAT" and src[0] == system_id
            and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and msg.type not in NOT_A_VEHICLE)


class AutopilotPin:
    """Judges each frame of the autopilot link by the address it came from (see the module docstring)."""

    def __init__(self, system_id: int, configured: PeerAddress | None = None, repin_after_s: float = 3.0) -> None:
        self.system_id = system_id
        self.configured = configured
        self.repin_after_s = repin_after_s
        self.pinned: Any = None  # the address frames are taken from (None: none yet)
        self._last_heard_s = -float("inf")
        self.dropped: collections.Counter[str] = collections.Counter()
        self.pins = 0  # how often an address was pinned (1 = never replaced)

    def admit(self, peer: Any, msg: Any, src: tuple[int, int], now_s: float) -> str | None:
        """None when the frame is taken; else why it is dropped (and counted)."""
        if peer is None:
            return None
        if self.configured is not None:
            if self.configured.matches(peer):
                self.pinned = peer
                return None
            return self._drop("foreign_peer")
        if peer == self.pinned:
            self._last_heard_s = now_s
            return None
        silent = now_s - self._last_heard_s > self.repin_after_s
        if (self.pinned is None or silent) and is_autopilot_heartbeat(msg, src, self.system_id):
            self.pinned = peer
            self._last_heard_s = now_s
            self.pins += 1
            return None
        return self._drop("before_autopilot" if self.pinned is None else "foreign_peer")

    def _drop(self, why: str) -> str:
        self.dropped[why] += 1
        return why
