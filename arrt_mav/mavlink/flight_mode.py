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

__all__ = [
    "ARDUCOPTER_MODES",
    "ARDUPLANE_MODES",
    "FlightMode",
    "PX4_AUTO_SUB_MODES",
    "PX4_MAIN_MODES",
    "decode_heartbeat",
    "px4_custom_mode",
]

PX4_MAIN_MODES: dict[int, str] = {
    1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
    8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION",
}
PX4_MAIN_AUTO = 4
PX4_AUTO_SUB_MODES: dict[int, str] = {
    1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
    9: "PRECLAND", 10: "VTOL_TAKEOFF",
}
PX4_SUB_AUTO_MISSION = 4

ARDUCOPTER_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW",
    19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
    25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}
ARDUPLANE_MODES: dict[int, str] = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FLY_BY_WIRE_A", 6: "FLY_BY_WIRE_B",
    7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF", 14: "AVOID_ADSB",
    15: "GUIDED", 17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND", 21: "QRTL",
}
_ARDUPILOT_AUTO = {"copter": 3, "plane": 10}

#: MAV_TYPEs flown with ArduPlane's mode numbers (fixed wing and the VTOL types it runs).
_PLANE_TYPES = frozenset({
    mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_TYPE_VTOL_DUOROTOR, mavlink.MAV_TYPE_VTOL_QUADROTOR,
    mavlink.MAV_TYPE_VTOL_TILTROTOR,
})


@dataclass(frozen=True)
class FlightMode:
    """What a HEARTBEAT says of the vehicle's state."""

    autopilot: str  # px4 | ardupilot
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


def decode_heartbeat(autopilot: str, base_mode: int, custom_mode: int, vehicle_type: int | None = None) -> FlightMode:
    """The armed state and flight mode of a HEARTBEAT from autopilot `autopilot` (px4 | ardupilot).

    `vehicle_type` (HEARTBEAT.type, MAV_TYPE) picks ArduPilot's mode table: Plane's for fixed
    wing and VTOL types, else Copter's. Without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED the mode is
    UNKNOWN (and no mission is taken to be flown, but the armed bit still counts).
    """
    if autopilot not in ("px4", "ardupilot"):
        raise ValueError(f"autopilot: expected px4 or ardupilot, got {autopilot!r}")
    base, custom = int(base_mode) & 0xFF, int(custom_mode) & 0xFFFFFFFF
    armed = bool(base & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return FlightMode(autopilot, armed, "UNKNOWN", False, custom)
    if autopilot == "px4":
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        name = PX4_MAIN_MODES.get(main, f"MAIN_{main}")
        if main == PX4_MAIN_AUTO:
            name += "." + PX4_AUTO_SUB_MODES.get(sub, f"SUB_{sub}")
        mission = main == PX4_MAIN_AUTO and sub == PX4_SUB_AUTO_MISSION
    else:
        kind = "plane" if vehicle_type in _PLANE_TYPES else "copter"
        table = ARDUPLANE_MODES if kind == "plane" else ARDUCOPTER_MODES
        name = table.get(custom, f"MODE_{custom}")
        mission = custom == _ARDUPILOT_AUTO[kind]
    return FlightMode(autopilot, armed, name, armed and mission, custom)
