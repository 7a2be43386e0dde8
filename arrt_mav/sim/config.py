"""The mock vehicle's settings: autopilot flavour, home, ids, faults, rates, storage model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import AUTOPILOT_NAMES, PX4
from arrt_mav.mavlink.mission_protocol import MissionProtocolConfig
from arrt_mav.sim.endpoint import Endpoint, parse_connect_url
from arrt_mav.sim.faults import FaultSettings
from arrt_mav.sim.flight_model import FlightSettings
from arrt_mav.sim.storage import STORAGE_MODELS

__all__ = ["AUTOPILOTS", "DEFAULT_HOME", "MockVehicleConfig", "check_home", "parse_home"]

#: PX4 SITL's home: latitude, longitude (degrees), altitude (m AMSL).
DEFAULT_HOME: tuple[float, float, float] = (47.3977419, 8.5455938, 488.0)
AUTOPILOTS = AUTOPILOT_NAMES


def parse_home(text: str) -> tuple[float, float, float]:
    """``"LAT,LON,ALT"`` (degrees, degrees, m AMSL) -> a checked tuple (for ``--home``)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise ValueError(f"home must be LAT,LON,ALT (degrees, degrees, metres AMSL), got {text!r}")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError as exc:
        raise ValueError(f"home must be three numbers LAT,LON,ALT, got {text!r}") from exc
    return check_home((lat, lon, alt))


def check_home(home: Any) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in home)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"home must be (lat_deg, lon_deg, alt_m_amsl), got {home!r}") from exc
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ValueError(f"home latitude must be in [-90, 90] degrees, got {lat}")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ValueError(f"home longitude must be in [-180, 180] degrees, got {lon}")
    if not (math.isfinite(alt) and -500.0 <= alt <= 10000.0):
        raise ValueError(f"home altitude must be in [-500, 10000] m AMSL, got {alt}")
    return (lat, lon, alt)


@dataclass(frozen=True)
class MockVehicleConfig:
    """Settings of a :class:`MockVehicle` (see the module docstring for the URL forms)."""

    connect_url: str = "udpout://127.0.0.1:14540"
    autopilot: str = PX4.name
    home: tuple[float, float, float] = DEFAULT_HOME
    sysid: int = 1
    compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    faults: FaultSettings = field(default_factory=FaultSettings)
    #: Rate of GLOBAL_POSITION_INT and ATTITUDE; the rest goes at 1 Hz.
    telemetry_hz: float = 4.0
    #: Re-request a missing upload item after this long (real autopilots: 0.25-1 s).
    rerequest_interval_s: float = 0.35
    #: Abandon an upload after this long without a new item.
    transfer_timeout_s: float = 5.0
    #: How missions are stored and reported: None = as the autopilot does ("px4" or
    #: "ardupilot"), "echo" = every field as received.
    storage: str | None = None
    #: Flight speed when flying a mission.
    speed_m_s: float = 5.0

    def __post_init__(self) -> None:
        parse_connect_url(self.connect_url)
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"autopilot must be one of {AUTOPILOTS}, got {self.autopilot!r}")
        if self.storage is not None and self.storage not in STORAGE_MODELS:
            raise ValueError(f"storage must be one of {STORAGE_MODELS} or None, got {self.storage!r}")
        FlightSettings(self.autopilot, speed_m_s=self.speed_m_s)
        object.__setattr__(self, "home", check_home(self.home))
        for name in ("sysid", "compid"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise ValueError(f"{name} must be an integer in 1..255, got {value!r}")
        if not isinstance(self.faults, FaultSettings):
            raise ValueError(f"faults must be a FaultSettings, got {type(self.faults).__name__}")
        if not (0.1 <= self.telemetry_hz <= 50.0):
            raise ValueError(f"telemetry_hz must be in [0.1, 50], got {self.telemetry_hz}")
        MissionProtocolConfig(rerequest_interval_s=self.rerequest_interval_s,
                              transfer_timeout_s=self.transfer_timeout_s)

    @property
    def endpoint(self) -> Endpoint:
        return parse_connect_url(self.connect_url)
