"""Armed state and flight mode from a HEARTBEAT, decoded per autopilot.

HEARTBEAT carries ``base_mode`` (MAV_MODE_FLAG bits: bit 7 = armed, bit 0 = ``custom_mode``
is meaningful) and ``custom_mode``, whose meaning each firmware defines:

* PX4 (``src/modules/commander/px4_custom_mode.h``): a union of 32 bits whose low 16 are
  reserved, byte 2 is the main mode and byte 3 the sub mode; so main = (custom >> 16) & 0xFF
  and sub = (custom >> 24) & 0xFF. Main modes: 1 MANUAL, 2 ALTCTL, 3 POSCTL, 4 AUTO, 5 ACRO,
  6 OFFBOARD, 7 STABILIZED, 8 RATTITUDE (legacy), 9 SIMPLE, 10 TERMINATION. AUTO's sub modes:
  1 READY, 2 TAKEOFF, 3 LOITER, 4 MISSION, 5 RTL, 6 LAND, 8 FOLLOW_TARGET, 9 PRECLAND,
  10 VTOL_TAKEOFF. A mission is being flown in AUTO.MISSION.
* ArduPilot: ``custom_mode`` is the vehicle's mode number, which differs per vehicle
  (``ArduCopter/mode.h`` ``Mode::Number``, ``ArduPlane/mode.h``). Copter: 0 STABILIZE,
  1 ACRO, 2 ALT_HOLD, 3 AUTO, 4 GUIDED, 5 LOITER, 6 RTL, 7 CIRCLE, 9 LAND, 11 DRIFT, 13 SPORT,
  14 FLIP, 15 AUTOTUNE, 16 POSHOLD, 17 BRAKE, 18 THROW, 19 AVOID_ADSB, 20 GUIDED_NOGPS,
  21 SMART_RTL, 22 FLOWHOLD, 23 FOLLOW, 24 ZIGZAG, 25 SYSTEMID, 26 AUTOROTATE, 27 AUTO_RTL,
  28 TURTLE. Plane (and VTOL): AUTO is 10. A mission is being flown in AUTO.

Pure functions and a frozen value: no I/O, so the daemon and the tests share them.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import AutopilotProfile, profile_for

__all__ = ["FlightMode", "decode_heartbeat", "px4_custom_mode"]

@dataclass(frozen=True)
class FlightMode:
    """What a HEARTBEAT says of the vehicle's state."""

    autopilot: str  # the profile's name
    armed: bool
    name: str  # e.g. "AUTO.MISSION", "POSCTL" (PX4); "AUTO", "LOITER" (ArduPilot); "UNKNOWN"
    executing_mission: bool  # armed and in the mode that flies the stored mission
    custom_mode: int = 0

    def describe(self) -> str:
        return f"{'armed' if self.armed else 'disarmed'}, {self.name}"


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4's HEARTBEAT custom_mode for a main / sub mode (the inverse of the decoding)."""
    if not (0 <= main_mode <= 255 and 0 <= sub_mode <= 255):
        raise ValueError(f"PX4 main and sub modes are bytes, got {main_mode}, {sub_mode}")
    return (main_mode << 16) | (sub_mode << 24)


def decode_heartbeat(autopilot: AutopilotProfile | str, base_mode: int, custom_mode: int,
                     vehicle_type: int | None = None) -> FlightMode:
    """The armed state and flight mode of a HEARTBEAT from `autopilot` (a profile, or its name).

    `vehicle_type` (HEARTBEAT.type, MAV_TYPE) picks the mode table of the vehicle's family
    (ArduPilot: Plane's for fixed wing and VTOL types, Rover's for rovers and boats, else
    Copter's). Without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED the mode is UNKNOWN (and no mission is
    taken to be flown, but the armed bit still counts).
    """
    profile = profile_for(autopilot)
    base, custom = int(base_mode) & 0xFF, int(custom_mode) & 0xFFFFFFFF
    armed = bool(base & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return FlightMode(profile.name, armed, "UNKNOWN", False, custom)
    family = profile.family(vehicle_type)
    name = profile.mode_name(custom, family)
    return FlightMode(profile.name, armed, name, armed and name == profile.mission_mode[family], custom)
