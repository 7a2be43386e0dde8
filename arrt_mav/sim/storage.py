"""What an autopilot keeps of an uploaded mission item, and what it reports back.

:class:`~arrt_mav.mavlink.mission_protocol.MissionProtocol` runs the transfer; a
:class:`~arrt_mav.mavlink.mission_protocol.MissionStorage` decides, per item, whether the
autopilot takes it (else the ``MAV_MISSION_*`` refusal) and what a later download returns.
Three models (:func:`storage_for` by name):

* :class:`~arrt_mav.mavlink.mission_protocol.EchoStorage` -- every field kept exactly as
  received (the protocol's default, and a test double).
* :class:`Px4Storage` -- PX4 ``src/modules/mavlink/mavlink_mission.cpp``
  (``parse_mavlink_mission_item`` / ``format_mavlink_mission_item``): frames 0, 3 (and
  5, 6 when the item came as MISSION_ITEM_INT) for positions, 2 for commands without one;
  anything else UNSUPPORTED_FRAME, an unknown command UNSUPPORTED. Stored: lat/lon as
  double (x * 1e-7), altitude float32, only the params the command keeps (WAYPOINT hold
  time, acceptance radius and yaw; TAKEOFF yaw; LAND precision mode and yaw; LOITER_UNLIM
  radius and yaw; yaw goes through ``wrap_2pi(radians(.))`` and back, NaN stays NaN; the
  rest come back 0). A download answers frame 6/5 to MISSION_REQUEST_INT and 3/0 to
  MISSION_REQUEST. An upload is atomic (it goes to the inactive dataman buffer).
* :class:`ArduPilotCopterStorage` -- ArduPilot ``libraries/AP_Mission/AP_Mission.cpp``
  (``sanity_check_params`` / ``mavlink_int_to_mission_cmd`` / ``mission_cmd_to_mavlink_int``)
  with Copter semantics: NaN is refused in every param except param4 of WAYPOINT, LAND and
  TAKEOFF (param3 and 4 of VTOL_LAND), inf everywhere (INVALID_PARAMn); a location keeps
  lat/lon·1e7 and the altitude in whole centimetres (``int(z * 100)``, truncated toward 0)
  with only a relative/absolute/terrain flag, so every positional item comes back in frame
  3 (relative), 0 (absolute) or 10 (terrain), even in MISSION_ITEM_INT; params live in a
  16-bit ``p1`` rebuilt per command (Copter NAV_WAYPOINT keeps param1 = hold seconds;
  NAV_LAND param1 and param4 = -1 if it was negative else +1; LOITER_UNLIM |param3| with
  its sign; unstored params 0). Commands without a location come back in frame 0 with
  x = y = z = 0 (the reply packet is zero-initialised). Seq 0 always reads as home (the
  vehicle's own, frame 0, altitude AMSL), whatever was uploaded there. Items are written
  as they arrive (``MissionItemProtocol::handle_mission_item``; MISSION_COUNT truncates
  the list first), so an upload that fails half-way leaves the first items new and the
  rest old: ``atomic`` is False. A download marks ``current`` where the item's command id
  equals the current command's index (``MissionItemProtocol_Waypoints::get_item`` compares
  those two), so it rarely marks the item being flown.

Fence items (MAV_MISSION_TYPE_FENCE): PX4 keeps them as positional items (param1 = a polygon's vertex
count or a circle's radius, the frame as sent); ArduPilot as ``AC_PolyFenceItem`` (see
``_ap_fence_item``), written whole at the upload's end, never with home at seq 0.

``MissionStorage.store`` returns ``(MAV_MISSION_ACCEPTED, stored)`` or ``(code, None)``;
``MissionStorage.report`` turns a stored item back into the MISSION_ITEM_INT a download
sends. Both are pure functions of their inputs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import ARDUPILOT, PX4
from arrt_mav.mavlink.autopilot_readback import AP_LOCATION_COMMANDS, AP_NAN_ALLOWED
from arrt_mav.mavlink.mission_protocol import EchoStorage, Home, MissionItemInt, MissionStorage

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_INVALID_PARAM = (mavlink.MAV_MISSION_INVALID_PARAM1, mavlink.MAV_MISSION_INVALID_PARAM2,
                  mavlink.MAV_MISSION_INVALID_PARAM3, mavlink.MAV_MISSION_INVALID_PARAM4)

ECHO = "echo"  # every field as received, no firmware's rules
STORAGE_MODELS = (ECHO, PX4.name, ARDUPILOT.name)


def _f32(value: float) -> float:
    return float(np.float32(value))


def storage_for(name: str, *, supported_frames: frozenset[int] | None = None) -> MissionStorage:
    """The storage model called `name` (one of STORAGE_MODELS)."""
    if name == ECHO:
        return EchoStorage(supported_frames)
    if name == PX4.name:
        return Px4Storage()
    if name == ARDUPILOT.name:
        return ArduPilotCopterStorage()
    raise ValueError(f"storage model must be one of {STORAGE_MODELS}, got {name!r}")


# ------------------------------------------------------------------------------- PX4

_PX4_GLOBAL_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
    mavlink.MAV_CMD_DO_SET_ROI_LOCATION, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_LAND,
    mavlink.MAV_CMD_CONDITION_GATE, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mavlink.MAV_CMD_NAV_RALLY_POINT,
})

# Commands PX4 takes in MAV_FRAME_MISSION, with all seven params kept.
_PX4_MISSION_FRAME_COMMANDS = frozenset({
    mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_CMD_DO_WINCH, mavlink.MAV_CMD_DO_GRIPPER,
    mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_LAND_START,
    mavlink.MAV_CMD_DO_TRIGGER_CONTROL, mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_DO_MOUNT_CONFIGURE,
    mavlink.MAV_CMD_DO_MOUNT_CONTROL, mavlink.MAV_CMD_IMAGE_START_CAPTURE, mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
    mavlink.MAV_CMD_VIDEO_START_CAPTURE, mavlink.MAV_CMD_VIDEO_STOP_CAPTURE, mavlink.MAV_CMD_DO_CONTROL_VIDEO,
    mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST, mavlink.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
    mavlink.MAV_CMD_DO_VTOL_TRANSITION, mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_SET_ROI_NONE, mavlink.MAV_CMD_CONDITION_DELAY, mavlink.MAV_CMD_CONDITION_DISTANCE,
    mavlink.MAV_CMD_DO_SET_ACTUATOR, mavlink.MAV_CMD_DO_AUTOTUNE_ENABLE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
})

# Per positional command: which of param1..4 PX4 keeps ("yaw" goes through wrap_2pi(radians)).
_PX4_KEPT_PARAMS: dict[int, dict[int, str]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: {1: "float", 2: "float", 4: "yaw"},
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: {3: "float", 4: "yaw"},
    mavlink.MAV_CMD_NAV_LOITER_TIME: {1: "float", 2: "bool", 3: "float", 4: "bool"},
    # src/modules/mavlink/mavlink_mission.cpp, MavlinkMissionManager::parse_mavlink_mission_item:
    # land_precision = param2 into navigator's mission_item_s uint16_t land_precision.
    mavlink.MAV_CMD_NAV_LAND: {2: "uint16", 4: "yaw"},
    mavlink.MAV_CMD_NAV_TAKEOFF: {4: "yaw"},
    mavlink.MAV_CMD_NAV_LOITER_TO_ALT: {1: "bool", 2: "float", 4: "bool"},
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: {4: "yaw"},
    mavlink.MAV_CMD_NAV_VTOL_LAND: {4: "yaw"},
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: {1: "count"},
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: {1: "count"},
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: {1: "float"},
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: {1: "float"},
}

_RELATIVE = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_INT_GLOBAL = frozenset({mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


def _px4_yaw_deg(param4: float) -> float:
    """param4 (deg) -> PX4's stored yaw wrap_2pi(radians(p4)) (float32) -> degrees again."""
    if not math.isfinite(param4):
        return math.nan
    rad = np.float32(math.radians(np.float32(param4)))
    two_pi = np.float32(2 * math.pi)
    rad = np.float32(rad - two_pi * np.floor(rad / two_pi))
    return _f32(math.degrees(rad))


def _px4_param(kind: str, value: float) -> float:
    if kind == "yaw":
        return _px4_yaw_deg(value)
    if kind == "bool":
        return 1.0 if value > 0 else 0.0
    if kind == "count":
        return float(int(_f32(value) + 0.5)) if math.isfinite(value) else 0.0
    if kind == "uint16":
        return float(_u16(value))
    return _f32(value)


@dataclass(frozen=True)
class Px4Storage:
    """PX4's mission storage (see the module docstring)."""

    name: str = PX4.name
    atomic: bool = True
    home_at_seq0: bool = PX4.home_at_seq0
    current_field: str = "seq"

    def store(self, item: MissionItemInt, *, legacy: bool = False) -> tuple[int, MissionItemInt | None]:
        frame, cmd = item.frame, item.command
        if frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) or (
                frame in _INT_GLOBAL and not legacy):
            if cmd in (mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_NAV_ROI):
                if int(item.param1) not in (mavlink.MAV_ROI_LOCATION, mavlink.MAV_ROI_NONE):
                    return mavlink.MAV_MISSION_INVALID_PARAM1, None
                params = [float(int(item.param1)), 0.0, 0.0, 0.0]
            elif cmd in _PX4_GLOBAL_COMMANDS:
                kept = _PX4_KEPT_PARAMS.get(cmd, {})
                params = [_px4_param(kept[n], getattr(item, f"param{n}")) if n in kept else 0.0
                          for n in (1, 2, 3, 4)]
            else:
                return mavlink.MAV_MISSION_UNSUPPORTED, None
            # lat/lon kept as double degrees (x * 1e-7), read back as round(lat * 1e7): exact.
            stored = dataclasses.replace(
                item, frame=(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if frame in _RELATIVE
                             else mavlink.MAV_FRAME_GLOBAL_INT),
                param1=params[0], param2=params[1], param3=params[2], param4=params[3],
                z=_f32(item.z), current=0)
            return ACCEPTED, stored
        if frame == mavlink.MAV_FRAME_MISSION:
            if cmd in (mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_NAV_ROI):
                if int(item.param1) not in (mavlink.MAV_ROI_NONE, mavlink.MAV_ROI_WPNEXT, mavlink.MAV_ROI_WPINDEX):
                    return mavlink.MAV_MISSION_INVALID_PARAM1, None
            elif cmd not in _PX4_MISSION_FRAME_COMMANDS:
                return mavlink.MAV_MISSION_UNSUPPORTED, None
            return ACCEPTED, dataclasses.replace(
                item, param1=_f32(item.param1), param2=_f32(item.param2), param3=_f32(item.param3),
                param4=_f32(item.param4), z=_f32(item.z), current=0)
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, None

    def report(self, stored: MissionItemInt, *, int_request: bool = True,
               home: Home | None = None) -> MissionItemInt | None:
        if stored.frame == mavlink.MAV_FRAME_MISSION or int_request:
            return stored
        relative = stored.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        return dataclasses.replace(
            stored, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if relative else mavlink.MAV_FRAME_GLOBAL)


# ------------------------------------------------------------------------- ArduPilot

_LOCATION_ALT_MAX_M = 83000.0
# Which commands keep a location and which params may be NaN: AP_LOCATION_COMMANDS and
# AP_NAN_ALLOWED, shared with the read-back check so the two cannot drift apart.


def _u16(value: float) -> int:
    """C's float -> uint16_t as ArduPilot's targets do it: truncate, saturate, NaN -> 0."""
    if not math.isfinite(value):
        return 0 if math.isnan(value) else (65535 if value > 0 else 0)
    return int(min(max(math.trunc(_f32(value)), 0), 65535))


def _u8(value: float) -> int:
    """float -> uint8_t, as through the uint16_t conversion and its low byte (the read-back check's
    rule; C leaves out-of-range conversions undefined, and only in-range values are meant)."""
    return _u16(value) & 0xFF


def _i8(value: float) -> int:
    """float -> int8_t (truncate, saturate, NaN -> 0)."""
    if not math.isfinite(value):
        return 0 if math.isnan(value) else (127 if value > 0 else -128)
    return int(min(max(math.trunc(_f32(value)), -128), 127))


@dataclass(frozen=True)
class _ApCommand:
    """AP_Mission::Mission_Command, the fields Copter's commands use."""

    id: int
    p1: int = 0
    lat: int = 0
    lng: int = 0
    alt_cm: int = 0
    relative_alt: bool = False
    terrain_alt: bool = False
    loiter_ccw: bool = False
    loiter_xtrack: bool = False
    content: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # non-location content fields
    xyz: tuple[int, int, float] = (0, 0, 0.0)  # DO_DIGICAM_*: content fields carried in x / y / z


# Commands whose one stored param is p1 (uint16_t), read back as param1.
_AP_P1_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
    mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_SET_ROI,
    mavlink.MAV_CMD_NAV_GUIDED_ENABLE, mavlink.MAV_CMD_DO_FENCE_ENABLE,
})


def _ap_to_command(item: MissionItemInt) -> tuple[int, _ApCommand | None]:
    """ArduPilot libraries/AP_Mission/AP_Mission.cpp, AP_Mission::mavlink_int_to_mission_cmd (Copter
    build), the content types of AP_Mission.h's Mission_Command structs."""
    params = (item.param1, item.param2, item.param3, item.param4)
    nan_ok = AP_NAN_ALLOWED.get(item.command, frozenset())
    for n, value in enumerate(params, start=1):
        if math.isinf(value) or (math.isnan(value) and n not in nan_ok):
            return _INVALID_PARAM[n - 1], None
    p1, p2, p3, p4 = params
    cmd, kw = item.command, {}
    if cmd == 0:
        return mavlink.MAV_MISSION_INVALID, None
    if cmd in _AP_P1_COMMANDS:
        kw = {"p1": _u16(p1)}  # WAYPOINT: hold time s (Copter); TAKEOFF: min pitch (Plane only); GUIDED_ENABLE on/off
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
        kw = {"p1": _u16(abs(p3)), "loiter_ccw": p3 < 0}
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TURNS:
        kw = {"p1": ((_u16(abs(p3)) << 8) | (_u16(p1) & 0xFF)) & 0xFFFF, "loiter_ccw": p3 < 0, "loiter_xtrack": p4 > 0}
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
        kw = {"p1": _u16(p1), "loiter_ccw": p3 < 0, "loiter_xtrack": p4 > 0}
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TO_ALT:
        kw = {"p1": _u16(abs(p2)), "loiter_ccw": p2 < 0, "loiter_xtrack": p4 > 0}
    elif cmd == mavlink.MAV_CMD_NAV_LAND:
        kw = {"p1": _u16(p1), "loiter_ccw": p4 < 0}  # NaN < 0 is false: a NaN yaw reads back +1
    elif cmd == mavlink.MAV_CMD_NAV_PAYLOAD_PLACE:
        kw = {"p1": _u16(p1 * 100)}
    elif cmd in (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_DO_GO_AROUND,
                 mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_LAND):
        kw = {}
    elif cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        # Change_Speed_Command: uint8_t speed_type, float target_ms, float throttle_pct (AP_Mission.h), so a
        # fleet .plan's -1 (no change) and 37.5 % come back as sent.
        kw = {"content": (float(_u8(p1)), _f32(p2), _f32(p3), 0.0)}
    elif cmd == mavlink.MAV_CMD_NAV_DELAY:  # Navigation_Delay_Command: float seconds, int8_t hour/min/sec (UTC)
        kw = {"content": (_f32(p1), float(_i8(p2)), float(_i8(p3)), float(_i8(p4)))}
    elif cmd in (mavlink.MAV_CMD_DO_SET_RELAY, mavlink.MAV_CMD_DO_GRIPPER):  # uint8_t num, uint8_t state / action
        kw = {"content": (float(_u8(p1)), float(_u8(p2)), 0.0, 0.0)}
    elif cmd == mavlink.MAV_CMD_DO_SET_SERVO:  # Set_Servo_Command: uint8_t channel, uint16_t pwm
        kw = {"content": (float(_u8(p1)), float(_u16(p2)), 0.0, 0.0)}
    elif cmd == mavlink.MAV_CMD_DO_MOUNT_CONTROL:  # Mount_Control: float pitch, roll, yaw
        kw = {"content": (_f32(p1), _f32(p2), _f32(p3), 0.0)}
    elif cmd == mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST:  # Cam_Trigg_Distance: float meters (read back alone)
        kw = {"content": (_f32(p1), 0.0, 0.0, 0.0)}
    elif cmd == mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE:
        # Digicam_Configure: uint8_t shooting_mode, uint16_t shutter_speed, uint8_t aperture, uint16_t ISO,
        # uint8_t exposure_type (x), uint8_t cmd_id (y), float engine_cutoff_time (z)
        kw = {"content": (float(_u8(p1)), float(_u16(p2)), float(_u8(p3)), float(_u16(p4))),
              "xyz": (_u8(item.x), _u8(item.y), _f32(item.z))}
    elif cmd == mavlink.MAV_CMD_DO_DIGICAM_CONTROL:
        # Digicam_Control: uint8_t session, uint8_t zoom_pos, int8_t zoom_step, uint8_t focus_lock,
        # uint8_t shooting_cmd (x), uint8_t cmd_id (y)
        kw = {"content": (float(_u8(p1)), float(_u8(p2)), float(_i8(p3)), float(_u8(p4))),
              "xyz": (_u8(item.x), _u8(item.y), 0.0)}
    elif cmd == mavlink.MAV_CMD_DO_JUMP:  # target uint16, num_times int16
        kw = {"content": (float(_u16(p1)), float(int(max(min(math.trunc(p2), 32767), -32768))), 0.0, 0.0)}
    elif cmd in (mavlink.MAV_CMD_CONDITION_DELAY, mavlink.MAV_CMD_CONDITION_DISTANCE):
        kw = {"content": (_f32(p1), 0.0, 0.0, 0.0)}
    elif cmd == mavlink.MAV_CMD_CONDITION_YAW:
        kw = {"content": (_f32(p1), _f32(p2), float(int(p3)), float(_u8(p4)))}
    else:
        return mavlink.MAV_MISSION_UNSUPPORTED, None
    if cmd in AP_LOCATION_COMMANDS:
        if not -900_000_000 <= item.x <= 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, None
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y, None
        if math.isnan(item.z) or abs(item.z) >= _LOCATION_ALT_MAX_M:
            return mavlink.MAV_MISSION_INVALID_PARAM7, None
        frame = item.frame
        if frame in (mavlink.MAV_FRAME_MISSION, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            flags = {"relative_alt": False}
        elif frame in _RELATIVE:
            flags = {"relative_alt": True}
        elif frame in (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
            flags = {"relative_alt": True, "terrain_alt": True}
        else:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, None
        # `alt = packet.z * 100.0f` into an int32: float32 product, truncated toward zero.
        alt_cm = math.trunc(float(np.float32(item.z) * np.float32(100.0)))
        kw.update(flags, lat=int(item.x), lng=int(item.y), alt_cm=int(alt_cm))
    return ACCEPTED, _ApCommand(cmd, **kw)


def _ap_to_item(c: _ApCommand, seq: int) -> MissionItemInt | None:
    """AP_Mission.cpp, AP_Mission::mission_cmd_to_mavlink_int; None where ArduPilot fails the request
    (MAV_MISSION_ERROR)."""
    p = [0.0, 0.0, 0.0, 0.0]
    cmd = c.id
    if cmd in _AP_P1_COMMANDS:
        p[0] = float(c.p1)
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
        p[2] = -float(c.p1) if c.loiter_ccw else float(c.p1)
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TURNS:
        p[0] = float(c.p1 & 0xFF)
        p[2] = -float(c.p1 >> 8) if c.loiter_ccw else float(c.p1 >> 8)
        p[3] = float(c.loiter_xtrack)
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
        p[0], p[2], p[3] = float(c.p1), (-1.0 if c.loiter_ccw else 1.0), float(c.loiter_xtrack)
    elif cmd == mavlink.MAV_CMD_NAV_LOITER_TO_ALT:
        p[1], p[3] = (-float(c.p1) if c.loiter_ccw else float(c.p1)), float(c.loiter_xtrack)
    elif cmd == mavlink.MAV_CMD_NAV_LAND:
        p[0], p[3] = float(c.p1), (-1.0 if c.loiter_ccw else 1.0)
    elif cmd == mavlink.MAV_CMD_NAV_PAYLOAD_PLACE:
        p[0] = _f32(c.p1 / 100.0)
    else:
        p = list(c.content)
    if cmd in AP_LOCATION_COMMANDS:
        z = _f32(np.float32(c.alt_cm) / np.float32(100.0))
        if c.terrain_alt:
            if not c.relative_alt:
                return None  # ArduPilot refuses to report a non-relative terrain item
            frame = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
        else:
            frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if c.relative_alt else mavlink.MAV_FRAME_GLOBAL
        x, y = c.lat, c.lng
    else:
        frame, (x, y, z) = mavlink.MAV_FRAME_GLOBAL, c.xyz  # the zero-initialised reply packet (DIGICAM: its fields)
    return MissionItemInt(seq, frame, cmd, 0, 1, p[0], p[1], p[2], p[3], x, y, z)


_AP_FENCE_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                              mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                              mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_AP_POLYGON_ITEMS = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_AP_CIRCLE_ITEMS = (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)


def _ap_fence_item(item: MissionItemInt) -> tuple[int, MissionItemInt | None]:
    """ArduPilot libraries/GCS_MAVLink/MissionItemProtocol_Fence.cpp: convert_MISSION_ITEM_INT_to_AC_PolyFenceItem
    (a global frame, else UNSUPPORTED_FRAME; a polygon's count above 255 INVALID_PARAM1, kept as uint8_t; a
    circle's radius a float) and get_item_as_mission_item (the reply packet zero-initialised: frame 0, z 0,
    only param1, x and y set). The upload is written whole at its end (write_fence): atomic."""
    cmd = item.command
    if item.frame not in _AP_FENCE_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, None
    if cmd in _AP_POLYGON_ITEMS:
        if item.param1 > 255:
            return mavlink.MAV_MISSION_INVALID_PARAM1, None
        param1 = float(_u8(item.param1))
    elif cmd in _AP_CIRCLE_ITEMS:
        param1 = _f32(item.param1)
    elif cmd == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT:
        param1 = 0.0
    else:
        return mavlink.MAV_MISSION_UNSUPPORTED, None
    return ACCEPTED, MissionItemInt(item.seq, mavlink.MAV_FRAME_GLOBAL, cmd, 0, 0, param1, 0.0, 0.0, 0.0,
                                    int(item.x), int(item.y), 0.0, mavlink.MAV_MISSION_TYPE_FENCE)


@dataclass(frozen=True)
class ArduPilotCopterStorage:
    """ArduPilot Copter's mission storage (see the module docstring)."""

    name: str = ARDUPILOT.name
    atomic: bool = False
    home_at_seq0: bool = ARDUPILOT.home_at_seq0
    # MissionItemProtocol_Waypoints::get_item: `cmd.id == get_current_nav_cmd().index`.
    current_field: str = "command"

    def store(self, item: MissionItemInt, *, legacy: bool = False) -> tuple[int, MissionItemInt | None]:
        if item.mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
            return _ap_fence_item(item)
        result, command = _ap_to_command(item)
        if command is None:
            return result, None
        stored = _ap_to_item(command, item.seq)
        if stored is None:
            return mavlink.MAV_MISSION_ERROR, None
        return ACCEPTED, dataclasses.replace(stored, mission_type=item.mission_type)

    def report(self, stored: MissionItemInt, *, int_request: bool = True,
               home: Home | None = None) -> MissionItemInt | None:
        if stored.seq == 0 and home is not None and stored.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            # read_cmd_from_storage(0): always home, from the AHRS (altitude AMSL, cm).
            lat, lon, alt = home
            home_cmd = _ApCommand(mavlink.MAV_CMD_NAV_WAYPOINT, lat=int(round(lat * 1e7)), lng=int(round(lon * 1e7)),
                                  alt_cm=int(round(alt * 100)))
            item = _ap_to_item(home_cmd, 0)
            assert item is not None
            return dataclasses.replace(item, mission_type=stored.mission_type)
        return stored
