"""Which fields of a mission item each autopilot preserves, for the uploader's read-back check.

A read-back is compared only where the autopilot keeps what was sent; every preserved field
must equal (a difference there is still a mismatch). The rules, from the firmware sources
(see :mod:`arrt_mav.sim.storage` for the details of each):

The firmware facts themselves (frames, altitude resolution, which fields are kept) are the
profiles' (:mod:`arrt_mav.autopilot_profile`); the per-command param tables are here.

* ``generic``: every field exactly (within float32 carriage), frame included.
* ``px4``: seq, command, mission_type, autocontinue; the frame's meaning (relative /
  absolute altitude) and, as MAVSDK downloads with MISSION_REQUEST_INT, the ``_INT`` variant
  (a frame 3 item reads back as 6, 0 as 5, 2 stays 2); lat/lon exactly; z within 1 mm;
  per command only the params PX4 stores (WAYPOINT hold, acceptance radius, yaw; TAKEOFF yaw;
  LAND precision mode, yaw; LOITER_UNLIM radius, yaw; yaw compared modulo 360 deg); every
  param of a MAV_FRAME_MISSION item.
* ``ardupilot`` (Copter): seq, command, mission_type; for commands with a location, the
  frame's meaning only (6 reads back as 3, 5 as 0), lat/lon exactly, z to ArduPilot's
  1 cm (it truncates to whole cm); params as Copter's 16-bit ``p1`` keeps them (WAYPOINT /
  TAKEOFF param1 as a whole number; LAND param1 and the sign of param4; LOITER_UNLIM the
  whole part of param3 with its sign; DO_CHANGE_SPEED's float throttle; the DO commands'
  content fields with their C types ...). Not preserved: autocontinue (always 1), the
  frame and position of commands without a location (RTL reads back as frame 0, x = y = z =
  0), and all of seq 0 but its command (home, rewritten by the vehicle).

:func:`refused_params` says which params an autopilot would refuse (ArduPilot's
``sanity_check_params``: NaN outside the params that may be NaN, and inf anywhere), so the
uploader can stop before sending them.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import ARDUPILOT, AUTOPILOT_NAMES, PX4, AutopilotProfile, profile_for

GENERIC = "generic"  # no firmware's rules: every field compared exactly
PROFILES = (GENERIC, *AUTOPILOT_NAMES)

_RELATIVE = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_ABSOLUTE = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
_TERRAIN = frozenset({mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_TO_INT = {mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
           mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
           mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}

ARDUPILOT_ALT_RESOLUTION_M = ARDUPILOT.alt_resolution_m

# Commands ArduPilot stores with a location (AP_Mission::stored_in_location); the mock's storage uses them too.
AP_LOCATION_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
    mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink.MAV_CMD_NAV_GUIDED_ENABLE, mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_DO_GO_AROUND, mavlink.MAV_CMD_DO_SET_ROI,
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_LAND, mavlink.MAV_CMD_NAV_PAYLOAD_PLACE,
})

# sanity_check_params: params (1-based) that may be NaN; inf is refused everywhere.
AP_NAN_ALLOWED: dict[int, frozenset[int]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: frozenset({4}), mavlink.MAV_CMD_NAV_LAND: frozenset({4}),
    mavlink.MAV_CMD_NAV_TAKEOFF: frozenset({4}), mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: frozenset({4}),
    mavlink.MAV_CMD_NAV_VTOL_LAND: frozenset({3, 4}),
}

Compare = Callable[[float, float], bool]


def _trunc_u16(v: float) -> int:
    return 0 if not math.isfinite(v) else int(min(max(math.trunc(v), 0), 65535))


def _float_eq(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= 1e-5 + 1e-6 * max(abs(a), abs(b))


def _yaw_eq(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    d = (a - b) % 360.0
    return min(d, 360.0 - d) <= 1e-3


def _bool_eq(a: float, b: float) -> bool:
    return (a > 0) == (b > 0)


def _whole_eq(a: float, b: float) -> bool:  # float -> uint16 p1
    return b == _trunc_u16(a)


def _low_byte_eq(a: float, b: float) -> bool:
    return b == (_trunc_u16(a) & 0xFF)


def _int8_eq(a: float, b: float) -> bool:  # float -> int8_t (NAV_DELAY's UTC fields, zoom step)
    expected = 0 if not math.isfinite(a) else int(min(max(math.trunc(a), -128), 127))
    return b == expected


def _sign_eq(a: float, b: float) -> bool:  # kept as a direction flag: -1 if negative else +1
    return b == (-1.0 if a < 0 else 1.0)


def _signed_whole_eq(a: float, b: float) -> bool:  # |value| in p1, sign in loiter_ccw
    if not math.isfinite(a):
        return b == 0
    mag = float(_trunc_u16(abs(a)))
    return b == (-mag if a < 0 else mag)


def _signed_byte_eq(a: float, b: float) -> bool:
    if not math.isfinite(a):
        return b == 0
    mag = float(_trunc_u16(abs(a)) & 0xFF)
    return b == (-mag if a < 0 else mag)


_PX4_PARAMS: dict[int, dict[int, Compare]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: {1: _float_eq, 2: _float_eq, 4: _yaw_eq},
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: {3: _float_eq, 4: _yaw_eq},
    mavlink.MAV_CMD_NAV_LOITER_TIME: {1: _float_eq, 2: _bool_eq, 3: _float_eq, 4: _bool_eq},
    mavlink.MAV_CMD_NAV_LAND: {2: _whole_eq, 4: _yaw_eq},  # land_precision is a uint16_t
    mavlink.MAV_CMD_NAV_TAKEOFF: {4: _yaw_eq},
    mavlink.MAV_CMD_NAV_LOITER_TO_ALT: {1: _bool_eq, 2: _float_eq, 4: _bool_eq},
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: {4: _yaw_eq},
    mavlink.MAV_CMD_NAV_VTOL_LAND: {4: _yaw_eq},
}

_AP_PARAMS: dict[int, dict[int, Compare]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: {1: _whole_eq},
    mavlink.MAV_CMD_NAV_TAKEOFF: {1: _whole_eq},
    mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT: {1: _whole_eq},
    mavlink.MAV_CMD_NAV_LAND: {1: _whole_eq, 4: _sign_eq},
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: {3: _signed_whole_eq},
    mavlink.MAV_CMD_NAV_LOITER_TIME: {1: _whole_eq, 3: _sign_eq, 4: _bool_eq},
    mavlink.MAV_CMD_NAV_LOITER_TURNS: {1: _low_byte_eq, 3: _signed_byte_eq, 4: _bool_eq},
    mavlink.MAV_CMD_NAV_LOITER_TO_ALT: {2: _signed_whole_eq, 4: _bool_eq},
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: {},
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: {},
    mavlink.MAV_CMD_NAV_VTOL_LAND: {},
    mavlink.MAV_CMD_DO_LAND_START: {},
    mavlink.MAV_CMD_DO_CHANGE_SPEED: {1: _low_byte_eq, 2: _float_eq, 3: _float_eq},  # throttle_pct is a float
    mavlink.MAV_CMD_CONDITION_DELAY: {1: _float_eq},
    mavlink.MAV_CMD_NAV_GUIDED_ENABLE: {1: _whole_eq},
    mavlink.MAV_CMD_DO_GO_AROUND: {},
    mavlink.MAV_CMD_DO_FENCE_ENABLE: {1: _whole_eq},
    mavlink.MAV_CMD_NAV_DELAY: {1: _float_eq, 2: _int8_eq, 3: _int8_eq, 4: _int8_eq},
    mavlink.MAV_CMD_DO_SET_RELAY: {1: _low_byte_eq, 2: _low_byte_eq},
    mavlink.MAV_CMD_DO_GRIPPER: {1: _low_byte_eq, 2: _low_byte_eq},
    mavlink.MAV_CMD_DO_SET_SERVO: {1: _low_byte_eq, 2: _whole_eq},
    mavlink.MAV_CMD_DO_MOUNT_CONTROL: {1: _float_eq, 2: _float_eq, 3: _float_eq},
    mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST: {1: _float_eq},
    mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE: {1: _low_byte_eq, 2: _whole_eq, 3: _low_byte_eq, 4: _whole_eq},
    mavlink.MAV_CMD_DO_DIGICAM_CONTROL: {1: _low_byte_eq, 2: _low_byte_eq, 3: _int8_eq, 4: _low_byte_eq},
}


def _rules(profile: str | AutopilotProfile) -> AutopilotProfile | None:
    """The firmware's profile, None for "generic"."""
    return None if profile == GENERIC else profile_for(profile)


def refused_params(profile: str | AutopilotProfile, item: Any) -> list[str]:
    """Params `profile` would refuse in `item` (empty: none); e.g. ['param4 = nan']."""
    rules = _rules(profile)
    if rules is None or rules.nan_params_kept:
        return []
    nan_ok = AP_NAN_ALLOWED.get(int(item.command), frozenset())
    bad = []
    for n in (1, 2, 3, 4):
        v = float(getattr(item, f"param{n}"))
        if math.isinf(v) or (math.isnan(v) and n not in nan_ok):
            bad.append(f"param{n} = {v}")
    return bad


#: What each firmware keeps of the params, per command (by profile name).
PARAM_TABLES: dict[str, dict[int, dict[int, Compare]]] = {PX4.name: _PX4_PARAMS, ARDUPILOT.name: _AP_PARAMS}


def compare_preserved(profile: str | AutopilotProfile, e: Any, g: Any, *, xy_units: int, z_m: float,
                      params: Callable[[float, float], bool], ignore_home: bool) -> list[str]:
    """Differences between a sent item `e` and its read-back `g` in what `profile` preserves."""
    rules = _rules(profile)
    where = f"item {e.seq}"
    diffs = [f"{where}: {n} {getattr(e, n)} != {getattr(g, n)}"
             for n in ("seq", "command", "mission_type") if getattr(e, n) != getattr(g, n)]
    if ignore_home and e.seq == 0:
        return diffs
    located = rules is None or not rules.positions_only_for_location_commands or e.command in AP_LOCATION_COMMANDS
    if (rules is None or rules.autocontinue_kept) and e.autocontinue != g.autocontinue:
        diffs.append(f"{where}: autocontinue {e.autocontinue} != {g.autocontinue}")
    if located:
        if rules is None:
            expected_frame_ok = e.frame == g.frame
        elif rules.readback_frames == "int":
            expected_frame_ok = _TO_INT.get(e.frame, e.frame) == g.frame
        else:
            expected_frame_ok = _meaning(e.frame) == _meaning(g.frame)
        if not expected_frame_ok:
            diffs.append(f"{where}: frame {e.frame} != {g.frame}")
        for n in ("x", "y"):
            if abs(getattr(e, n) - getattr(g, n)) > xy_units:
                diffs.append(f"{where}: {n} {getattr(e, n)} != {getattr(g, n)}")
        coarse = rules is not None and rules.alt_resolution_m > z_m
        tol = max(z_m, rules.alt_resolution_m + 1e-6 * abs(e.z)) if coarse else z_m
        if not (math.isfinite(g.z) and abs(e.z - g.z) <= tol):
            diffs.append(f"{where}: z {e.z} != {g.z}")
    table = PARAM_TABLES.get(rules.name, {}) if rules is not None else {}
    if rules is not None and rules.nan_params_kept and e.frame == mavlink.MAV_FRAME_MISSION:
        kept: dict[int, Compare] = {n: params for n in (1, 2, 3, 4)}
    else:
        kept = table.get(e.command, {n: params for n in (1, 2, 3, 4)})
    for n, equal in kept.items():
        a, b = getattr(e, f"param{n}"), getattr(g, f"param{n}")
        if not equal(a, b):
            diffs.append(f"{where}: param{n} {a} != {b}")
    return diffs


def _meaning(frame: int) -> str:
    if frame in _RELATIVE:
        return "relative"
    if frame in _ABSOLUTE or frame == mavlink.MAV_FRAME_MISSION:
        return "absolute"  # ArduPilot stores a MISSION-frame location as absolute
    if frame in _TERRAIN:
        return "terrain"
    return f"frame {frame}"
