"""Stations -> MAVLink mission items, and QGroundControl `.plan` export / import.

No MAVLink I/O happens here: this module builds and checks values that `arrt_mav.mavlink`
uploads (it only reads pymavlink's constants).

A planned route is a list of stations in the map frame (ENU metres from the mission origin);
the first is the start, where the vehicle is, the last the goal. The mission is

    [home]      ArduPilot only: seq 0 is home (NAV_WAYPOINT, frame GLOBAL_INT, AMSL)
    [takeoff]   NAV_TAKEOFF above the start, when the start is on the ground
    waypoints   NAV_WAYPOINT for every station after the start (the goal included)
    [end]       NAV_LAND at the goal position / NAV_LOITER_UNLIM at the goal / NAV_RETURN_TO_LAUNCH

Item values follow what PX4 stores and reports back, so a mission reads back equal:
params and z are float32 values (what MAVLink carries), yaw (param4) is NaN, i.e. "autopilot
default" (face the next waypoint), waypoint param3 (pass radius) is 0 because PX4 drops it,
and RTL uses MAV_FRAME_MISSION, the only frame PX4 accepts it in.

`MissionItem` mirrors MAVLink's MISSION_ITEM_INT / MAVSDK's MissionRaw item. x / y encoding
depends on the frame:

- GLOBAL_INT (5), GLOBAL_RELATIVE_ALT_INT (6), GLOBAL_TERRAIN_ALT_INT (11): lat, lon x 1e7 ints
- GLOBAL (0), GLOBAL_RELATIVE_ALT (3), GLOBAL_TERRAIN_ALT (10): lat, lon degrees (floats)
- LOCAL_NED (1): x north, y east, z down, metres (floats, unscaled; MISSION_ITEM_INT would
  carry metres x 1e4, which the uploader's business, and PX4 refuses local frames anyway)
- MISSION (2): no position; x, y, z are plain parameters 5-7

Altitudes z: relative to home for the *_RELATIVE_ALT frames, AMSL for the GLOBAL ones.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, fields, replace
from enum import Enum
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from pymavlink.dialects.v20 import common as _common  # the enums alone; mavutil loads far more

from arrt_mav.autopilot_profile import AUTOPILOTS, PX4, AutopilotProfile, VehicleKind
from arrt_mav.frames import enu_to_geodetic, geodetic_to_enu, ned_to_enu
from arrt_mav.output_paths import write_atomically
from arrt_mav.safe_yaml import read_regular_file
from arrt_mav.world import Origin

_MAV = _common

FRAME_GLOBAL = _MAV.MAV_FRAME_GLOBAL  # 0
FRAME_LOCAL_NED = _MAV.MAV_FRAME_LOCAL_NED  # 1
FRAME_MISSION = _MAV.MAV_FRAME_MISSION  # 2
FRAME_GLOBAL_RELATIVE_ALT = _MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = _MAV.MAV_FRAME_GLOBAL_INT  # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = _MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
FRAME_GLOBAL_TERRAIN_ALT = _MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10
FRAME_GLOBAL_TERRAIN_ALT_INT = _MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11

CMD_NAV_WAYPOINT = _MAV.MAV_CMD_NAV_WAYPOINT  # 16
CMD_NAV_LOITER_UNLIM = _MAV.MAV_CMD_NAV_LOITER_UNLIM  # 17
CMD_NAV_RETURN_TO_LAUNCH = _MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_NAV_LAND = _MAV.MAV_CMD_NAV_LAND  # 21
CMD_NAV_TAKEOFF = _MAV.MAV_CMD_NAV_TAKEOFF  # 22

_INT_FRAMES = frozenset({FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT_INT})
_DEG_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_TERRAIN_ALT})
_ABSOLUTE_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
_RELATIVE_FRAMES = frozenset({FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
# NAV commands whose x / y / z are a place the vehicle flies to.
_POSITIONAL_COMMANDS = frozenset(
    {
        CMD_NAV_WAYPOINT,
        CMD_NAV_LOITER_UNLIM,
        _MAV.MAV_CMD_NAV_LOITER_TURNS,
        _MAV.MAV_CMD_NAV_LOITER_TIME,
        CMD_NAV_LAND,
        CMD_NAV_TAKEOFF,
        _MAV.MAV_CMD_NAV_LOITER_TO_ALT,
        _MAV.MAV_CMD_NAV_SPLINE_WAYPOINT,
        _MAV.MAV_CMD_NAV_VTOL_TAKEOFF,
        _MAV.MAV_CMD_NAV_VTOL_LAND,
    }
)

POSITIONAL_COMMANDS = _POSITIONAL_COMMANDS

MIN_TAKEOFF_ALT_M = 2.5
"""Default lower bound of the takeoff climb above the start."""
ON_GROUND_TOLERANCE_M = 0.5
"""A start within this of the ground height counts as on the ground (takeoff needed)."""
INT32_MAX = 2**31 - 1

FIRMWARE_TYPES = {**{p.name: p.mav_autopilot for p in AUTOPILOTS.values()}, "generic": _MAV.MAV_AUTOPILOT_GENERIC}
VEHICLE_TYPES = {kind.value: kind.mav_type for kind in VehicleKind}
QGC_ALTITUDE_MODE_RELATIVE = 1
QGC_ALTITUDE_MODE_ABSOLUTE = 2


class MissionItemsError(ValueError):
    """A mission item list that an autopilot would refuse or misread.

    `seq` is the offending item's index (None when the list as a whole is wrong), `reason`
    says what is wrong and what to fix.
    """

    def __init__(self, reason: str, seq: int | None = None) -> None:
        self.reason = reason
        self.seq = seq
        super().__init__(f"mission item {seq}: {reason}" if seq is not None else f"mission items: {reason}")


class PlanFileError(ValueError):
    """A `.plan` file that cannot be read; the message names the file and the field."""


def _f32(value: float) -> float:
    """The float32 value MAVLink will carry."""
    return float(np.float32(value))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@dataclass(frozen=True, eq=False)
class MissionItem:
    """One MAVLink mission item (see the module docstring for the x / y / z encoding).

    Equality treats NaN params as equal: in MAVLink a NaN param means "unset / default".
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int | float
    y: int | float
    z: float
    mission_type: int = 0

    def _key(self) -> tuple:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in self.values())

    def values(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return all(_same(a, b) for a, b in zip(self.values(), other.values()))

    def __hash__(self) -> int:
        return hash(self._key())

    @property
    def is_positional(self) -> bool:
        """True when x / y / z are a place to fly to (not MAV_FRAME_MISSION, not a DO_ command)."""
        return self.frame != FRAME_MISSION and self.command in _POSITIONAL_COMMANDS


class EndAction(str, Enum):
    LAND = "land"  # NAV_LAND at the goal's horizontal position
    LOITER = "loiter"  # NAV_LOITER_UNLIM at the goal
    RTL = "rtl"  # NAV_RETURN_TO_LAUNCH (the autopilot's own return path: not collision-checked here)
    NONE = "none"  # nothing: the autopilot holds at the last waypoint


@dataclass(frozen=True)
class ItemOptions:
    """How stations become mission items.

    frame: "global-relative" (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, the upload frame) or
        "local-ned" (MAV_FRAME_LOCAL_NED, metres from the origin; an export option only).
    takeoff: None = auto: a takeoff first when the start is on the ground, i.e. its z is within
        ON_GROUND_TOLERANCE_M of `ground_z_m`.
    takeoff_alt_m: climb of the takeoff above the start, metres. Default: up to the first
        station after the start, at least MIN_TAKEOFF_ALT_M.
    ground_z_m: map z of the ground (e.g. the world's bounds min z); also where NAV_LAND's
        altitude is put (autopilots land on whatever is below and ignore it).
    end_action: what follows the goal waypoint.
    ardupilot_home: prepend a home item at seq 0 (ArduPilot treats seq 0 as home); `autopilot`
        (an arrt_mav.autopilot_profile profile) decides instead when given, and the NAV_LOITER_UNLIM
        yaw with it.
    acceptance_radius_m: NAV_WAYPOINT param2; 0 = the autopilot's default.
    """

    frame: str = "global-relative"
    takeoff: bool | None = None
    takeoff_alt_m: float | None = None
    ground_z_m: float = 0.0
    end_action: EndAction = EndAction.LAND
    ardupilot_home: bool = False
    acceptance_radius_m: float = 1.0
    autopilot: AutopilotProfile | None = None
    takeoff_at_m: tuple[float, float, float] | None = None  # the NAV_TAKEOFF's position; None: above the start
    takeoff_pitch_deg: float = 0.0  # NAV_TAKEOFF param1, a fixed-wing's minimum pitch
    landing_at_m: tuple[float, float, float] | None = None  # the NAV_LAND's position; None: below the goal

    @property
    def home_item(self) -> bool:
        return self.autopilot.home_at_seq0 if self.autopilot is not None else self.ardupilot_home

    @property
    def loiter_yaw_nan(self) -> bool:
        return self.autopilot.loiter_yaw_nan_ok if self.autopilot is not None else not self.ardupilot_home

    def __post_init__(self) -> None:
        if self.frame not in ("global-relative", "local-ned"):
            raise ValueError(f"ItemOptions.frame: expected 'global-relative' or 'local-ned', got {self.frame!r}")
        try:
            object.__setattr__(self, "end_action", EndAction(self.end_action))
        except ValueError:
            known = ", ".join(a.value for a in EndAction)
            raise ValueError(f"ItemOptions.end_action: expected one of {known}, got {self.end_action!r}") from None
        if self.takeoff_alt_m is not None and not (math.isfinite(self.takeoff_alt_m) and self.takeoff_alt_m > 0):
            raise ValueError(f"ItemOptions.takeoff_alt_m: must be a positive number of metres, got {self.takeoff_alt_m!r}")
        if not (math.isfinite(self.acceptance_radius_m) and self.acceptance_radius_m >= 0):
            raise ValueError(f"ItemOptions.acceptance_radius_m: must be >= 0 m, got {self.acceptance_radius_m!r}")
        if not math.isfinite(self.ground_z_m):
            raise ValueError(f"ItemOptions.ground_z_m: must be finite, got {self.ground_z_m!r}")


# ------------------------------------------------------------------ stations -> items


def _home_item(origin: Origin) -> MissionItem:
    """ArduPilot's seq-0 home: NAV_WAYPOINT at the origin, frame GLOBAL_INT, altitude AMSL (as MAVSDK builds it)."""
    return MissionItem(
        seq=0,
        frame=FRAME_GLOBAL_INT,
        command=CMD_NAV_WAYPOINT,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=_deg_to_e7(origin.lat_deg),
        y=_deg_to_e7(origin.lon_deg),
        z=_f32(origin.alt_amsl_m),
    )


def _deg_to_e7(deg: float) -> int:
    return int(round(float(deg) * 1e7))


def _renumber(items: Sequence[MissionItem], has_home: bool) -> list[MissionItem]:
    """seq = 0..n-1; the first item after home (if any) is current, as MAVSDK and QGC set it."""
    first = 1 if has_home and len(items) > 1 else 0
    return [replace(item, seq=i, current=int(i == first)) for i, item in enumerate(items)]


def stations_to_items(
    stations_enu_m: np.ndarray, origin: Origin, options: ItemOptions = ItemOptions()
) -> list[MissionItem]:
    """Mission items flying the route `stations_enu_m` (N >= 2 rows; first = start, last = goal)."""
    stations = np.asarray(stations_enu_m, dtype=float)
    if stations.ndim != 2 or stations.shape[1] != 3 or len(stations) < 2:
        raise ValueError(f"stations_enu_m: expected shape (N, 3) with N >= 2 (start ... goal), got {stations.shape}")
    if not np.all(np.isfinite(stations)):
        raise ValueError("stations_enu_m: coordinates must be finite")

    start, goal = stations[0], stations[-1]
    on_ground = abs(start[2] - options.ground_z_m) <= ON_GROUND_TOLERANCE_M
    takeoff = on_ground if options.takeoff is None else options.takeoff

    # (command, ENU position or None, params 1-4); params are what PX4 keeps and reports back.
    legs: list[tuple[int, np.ndarray | None, tuple[float, float, float, float]]] = []
    if takeoff:
        climb_m = options.takeoff_alt_m
        if climb_m is None:
            climb_m = max(float(stations[1][2] - start[2]), MIN_TAKEOFF_ALT_M)
        # param1 = minimum pitch (fixed-wing only), param4 = yaw (NaN: keep heading); a fixed-wing's takeoff
        # point is where its climb-out ends, ahead of the start
        at = options.takeoff_at_m
        where = np.array([start[0], start[1], start[2] + climb_m]) if at is None else np.asarray(at, dtype=float)
        legs.append((CMD_NAV_TAKEOFF, where, (options.takeoff_pitch_deg, 0.0, 0.0, math.nan)))
    for station in stations[1:]:
        # param1 hold s, param2 acceptance radius m, param3 pass radius (PX4 drops it), param4 yaw
        legs.append((CMD_NAV_WAYPOINT, station, (0.0, options.acceptance_radius_m, 0.0, math.nan)))
    if options.end_action is EndAction.LAND:
        # param1 abort altitude (unused by PX4), param2 precision-land mode 0 = off, param4 yaw
        land = (np.array([goal[0], goal[1], options.ground_z_m]) if options.landing_at_m is None
                else np.asarray(options.landing_at_m, dtype=float))
        legs.append((CMD_NAV_LAND, land, (0.0, 0.0, 0.0, math.nan)))
    elif options.end_action is EndAction.LOITER:
        # param3 loiter radius (0: the autopilot's default; a multirotor holds position), param4 yaw:
        # NaN (keep heading) for PX4; ArduPilot's sanity_check_params refuses NaN here, and ignores it.
        legs.append((CMD_NAV_LOITER_UNLIM, goal, (0.0, 0.0, 0.0, math.nan if options.loiter_yaw_nan else 0.0)))
    elif options.end_action is EndAction.RTL:
        legs.append((CMD_NAV_RETURN_TO_LAUNCH, None, (0.0, 0.0, 0.0, 0.0)))

    positions = np.array([p for _, p, _ in legs if p is not None])
    if options.frame == "global-relative":
        lat, lon, alt = (np.atleast_1d(v) for v in enu_to_geodetic(positions, origin))
        # Altitudes to the millimetre (lat / lon x 1e7 resolve ~1 cm): files stay readable and
        # the sub-mm tangent-plane curvature term does not show up as 8.0000095 m.
        coords = [(_deg_to_e7(la), _deg_to_e7(lo), _f32(round(float(al), 3))) for la, lo, al in zip(lat, lon, alt)]
        position_frame = FRAME_GLOBAL_RELATIVE_ALT_INT
    else:
        coords = [(float(p[1]), float(p[0]), _f32(-p[2])) for p in positions]
        position_frame = FRAME_LOCAL_NED

    items: list[MissionItem] = [_home_item(origin)] if options.home_item else []
    coord_iter = iter(coords)
    for command, position, params in legs:
        p1, p2, p3, p4 = (_f32(v) for v in params)
        if position is None:
            frame, (x, y, z) = FRAME_MISSION, (0, 0, 0.0)
        else:
            frame, (x, y, z) = position_frame, next(coord_iter)
        items.append(MissionItem(0, frame, command, 0, 1, p1, p2, p3, p4, x, y, z))
    items = _renumber(items, options.home_item)
    validate_items(items)
    return items


# ------------------------------------------------------------------ items -> stations


def has_home_item(items: Sequence[MissionItem]) -> bool:
    """True when seq 0 is an ArduPilot-style home: NAV_WAYPOINT in an absolute (AMSL) global frame."""
    return bool(items) and items[0].seq == 0 and items[0].command == CMD_NAV_WAYPOINT and items[0].frame in _ABSOLUTE_FRAMES


def _item_lat_lon_deg(item: MissionItem) -> tuple[float, float]:
    if item.frame in _INT_FRAMES:
        return item.x / 1e7, item.y / 1e7
    return float(item.x), float(item.y)


def _item_alt_rel_m(item: MissionItem, origin: Origin) -> float:
    return float(item.z) - origin.alt_amsl_m if item.frame in _ABSOLUTE_FRAMES else float(item.z)


def items_to_stations(items: Sequence[MissionItem], origin: Origin, *, skip_home: bool | None = None) -> np.ndarray:
    """Positions the mission flies to, back in the map frame (ENU), shape (M, 3).

    One row per positional item (takeoff, waypoints, land, loiter), in order; the home item
    (skip_home None = when `has_home_item`) and items without a position (RTL, DO_ commands)
    are left out. With the start prepended, consecutive rows are the legs actually flown:
    the takeoff climb, the planned legs, and the landing descent.
    Terrain-relative frames are refused: their altitude is not relative to home.
    """
    if skip_home is None:
        skip_home = has_home_item(items)
    rows = []
    for item in items[1:] if skip_home and items else items:
        if not item.is_positional:
            continue
        if item.frame == FRAME_LOCAL_NED:
            rows.append(ned_to_enu(np.array([item.x, item.y, item.z], dtype=float)))
        elif item.frame in _ABSOLUTE_FRAMES | _RELATIVE_FRAMES:
            lat, lon = _item_lat_lon_deg(item)
            rows.append(geodetic_to_enu(lat, lon, _item_alt_rel_m(item, origin), origin))
        else:
            raise MissionItemsError(f"frame {item.frame} cannot be mapped to the map frame", item.seq)
    return np.array(rows, dtype=float).reshape(-1, 3)


# ------------------------------------------------------------------ validation


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def validate_items(items: Sequence[MissionItem], max_items: int | None = None) -> None:
    """Raise MissionItemsError if the list is not a well-formed mission an autopilot would accept.

    Checks: item type; count <= max_items; seq = 0..n-1; current and autocontinue 0/1, at most
    one current item; frame, command and mission_type known to MAVLink; params finite or NaN
    (NaN = "default" in MAVLink); x / y / z finite; int frames carry int32 lat/lon x 1e7 and
    degree frames degrees, within [-90, 90] / [-180, 180].
    """
    items = list(items)
    if max_items is not None and len(items) > max_items:
        raise MissionItemsError(f"{len(items)} items exceed the vehicle's limit of {max_items}; plan fewer stations")
    currents = []
    mission_types = set()
    for i, item in enumerate(items):
        if not isinstance(item, MissionItem):
            raise MissionItemsError(f"expected a MissionItem, got {type(item).__name__}", i)
        seq = item.seq
        if seq != i:
            raise MissionItemsError(f"seq is {seq} at position {i}; seq must run 0..{len(items) - 1} in order", i)
        for name in ("current", "autocontinue"):
            if getattr(item, name) not in (0, 1):
                raise MissionItemsError(f"{name} must be 0 or 1, got {getattr(item, name)!r}", seq)
        if item.current:
            currents.append(seq)
        if item.frame not in _MAV.enums["MAV_FRAME"]:
            raise MissionItemsError(f"unknown MAV_FRAME {item.frame!r}", seq)
        if item.command not in _MAV.enums["MAV_CMD"]:
            raise MissionItemsError(f"unknown MAV_CMD {item.command!r}", seq)
        if item.mission_type not in _MAV.enums["MAV_MISSION_TYPE"] or item.mission_type == _MAV.MAV_MISSION_TYPE_ALL:
            raise MissionItemsError(f"mission_type must be 0 (mission), 1 (fence) or 2 (rally), got {item.mission_type!r}", seq)
        mission_types.add(item.mission_type)
        for n in (1, 2, 3, 4):
            value = getattr(item, f"param{n}")
            if not _is_number(value) or math.isinf(value):
                raise MissionItemsError(f"param{n} must be a finite number or NaN (default), got {value!r}", seq)
        for name in ("x", "y", "z"):
            value = getattr(item, name)
            if not _is_number(value) or not math.isfinite(value):
                raise MissionItemsError(f"{name} must be a finite number, got {value!r}", seq)
        if item.frame in _INT_FRAMES:
            for name, limit in (("x", 90e7), ("y", 180e7)):
                value = getattr(item, name)
                if not isinstance(value, (int, np.integer)):
                    raise MissionItemsError(f"{name} must be an int (degrees x 1e7) in frame {item.frame}, got {value!r}", seq)
                if abs(value) > limit:
                    what = "latitude" if name == "x" else "longitude"
                    raise MissionItemsError(f"{what} {value / 1e7} deg is out of range [-{limit / 1e7:g}, {limit / 1e7:g}]", seq)
        elif item.frame in _DEG_FRAMES:
            for name, limit in (("x", 90.0), ("y", 180.0)):
                value = getattr(item, name)
                if abs(value) > limit:
                    what = "latitude" if name == "x" else "longitude"
                    raise MissionItemsError(f"{what} {value} deg is out of range [-{limit:g}, {limit:g}]", seq)
        elif item.frame == FRAME_MISSION and isinstance(item.x, (int, np.integer)):
            if abs(item.x) > INT32_MAX or abs(item.y) > INT32_MAX:
                raise MissionItemsError("x / y do not fit MISSION_ITEM_INT's int32", seq)
    if len(currents) > 1:
        raise MissionItemsError(f"more than one current item (seq {currents}); mark at most one", currents[1])
    if len(mission_types) > 1:
        raise MissionItemsError(f"mixed mission types {sorted(mission_types)}; upload each type as its own list")


# ------------------------------------------------------------------ QGC .plan


def _json_number(value: float) -> float | None:
    """QGC writes NaN params as null."""
    return None if isinstance(value, float) and math.isnan(value) else value


def plan_document(
    items: Sequence[MissionItem],
    origin: Origin,
    *,
    vehicle_type: str = "multirotor",
    firmware: str = PX4.name,
    cruise_speed_m_s: float = 15.0,
    hover_speed_m_s: float = 5.0,
) -> dict:
    """The QGroundControl `.plan` JSON object (a dict) for `items`.

    firmware: "px4" (QGC firmwareType 12), "ardupilot" (3) or "generic"; vehicle_type one of
    VEHICLE_TYPES.

    Positions go out as frame GLOBAL_RELATIVE_ALT (3) with degrees in params[4], params[5] and
    the altitude above home in params[6] (local-NED items are converted through `origin`; AMSL
    items stay GLOBAL, 0). The home item, if any, is left out: QGC keeps home in
    `plannedHomePosition` (= origin) and inserts it itself when uploading to ArduPilot.
    """
    validate_items(items)
    if firmware not in FIRMWARE_TYPES:
        raise ValueError(f"firmware: expected one of {', '.join(FIRMWARE_TYPES)}, got {firmware!r}")
    if vehicle_type not in VEHICLE_TYPES:
        raise ValueError(f"vehicle_type: expected one of {', '.join(VEHICLE_TYPES)}, got {vehicle_type!r}")
    for name, speed in (("cruise_speed_m_s", cruise_speed_m_s), ("hover_speed_m_s", hover_speed_m_s)):
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"{name}: must be a positive speed in m/s, got {speed!r}")

    body = list(items[1:]) if has_home_item(items) else list(items)
    if not body:
        raise MissionItemsError("a .plan needs at least one mission item besides home")
    plan_items = []
    for jump_id, item in enumerate(body, start=1):
        entry: dict[str, Any] = {"type": "SimpleItem", "autoContinue": bool(item.autocontinue), "command": item.command}
        if item.frame == FRAME_MISSION:
            frame, position = FRAME_MISSION, [item.x, item.y, item.z]
        elif item.frame == FRAME_LOCAL_NED:
            enu = ned_to_enu(np.array([item.x, item.y, item.z], dtype=float))
            lat, lon, alt = enu_to_geodetic(enu, origin)
            frame, position = FRAME_GLOBAL_RELATIVE_ALT, [float(lat), float(lon), _f32(round(float(alt), 3))]
        elif item.frame in _ABSOLUTE_FRAMES | _RELATIVE_FRAMES:
            lat, lon = _item_lat_lon_deg(item)
            frame = FRAME_GLOBAL if item.frame in _ABSOLUTE_FRAMES else FRAME_GLOBAL_RELATIVE_ALT
            position = [lat, lon, item.z]
        else:
            raise MissionItemsError(f"frame {item.frame} has no .plan equivalent here", item.seq)
        if frame != FRAME_MISSION:
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = position[2]
            entry["AltitudeMode"] = QGC_ALTITUDE_MODE_ABSOLUTE if frame == FRAME_GLOBAL else QGC_ALTITUDE_MODE_RELATIVE
        entry["doJumpId"] = jump_id
        entry["frame"] = frame
        entry["params"] = [_json_number(v) for v in (item.param1, item.param2, item.param3, item.param4, *position)]
        plan_items.append(entry)

    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "arrt-mav",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPES[firmware],
            "vehicleType": VEHICLE_TYPES[vehicle_type],
            "cruiseSpeed": float(cruise_speed_m_s),
            "hoverSpeed": float(hover_speed_m_s),
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [origin.lat_deg, origin.lon_deg, origin.alt_amsl_m],
            "items": plan_items,
        },
        "geoFence": {"version": 2, "polygons": [], "circles": []},  # plan_export adds the map's (arrt_mav.geofence)
        "rallyPoints": {"version": 2, "points": []},
    }


def plan_json(document: dict) -> str:
    """The document as QGC-compatible JSON text (no NaN literals)."""
    return json.dumps(document, indent=4, allow_nan=False) + "\n"


def write_plan(path: str | os.PathLike, document: dict) -> None:
    """Write a `.plan` document atomically (a partly written file never replaces a good one)."""
    text = plan_json(document)
    write_atomically([(Path(path), lambda temporary: temporary.write_text(text, encoding="utf-8"))])


_PLAN_FRAME_TO_UPLOAD_FRAME = {
    FRAME_GLOBAL: FRAME_GLOBAL_INT,
    FRAME_GLOBAL_INT: FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT: FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_RELATIVE_ALT_INT: FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT: FRAME_GLOBAL_TERRAIN_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT_INT: FRAME_GLOBAL_TERRAIN_ALT_INT,
    FRAME_MISSION: FRAME_MISSION,
}


def plan_mission_section(document: Any, source: str) -> dict:
    """The `mission` object of a QGroundControl `.plan` document, or PlanFileError naming what is wrong."""
    if not isinstance(document, dict) or document.get("fileType") != "Plan":
        raise PlanFileError(f'{source}: fileType: not a QGroundControl plan (expected "fileType": "Plan")')
    mission = document.get("mission")
    if not isinstance(mission, dict):
        raise PlanFileError(f"{source}: mission: missing or not an object")
    return mission


def parse_plan(document: Any, source: str = "<plan>", *, ardupilot_home: bool | None = None) -> tuple[list[MissionItem], Origin]:
    """Items (in the upload frames: lat/lon x 1e7 ints) and planned home of a `.plan` document.

    Global frames come back as their _INT forms (3 -> 6, 0 -> 5); params and altitudes are
    float32 values, null params NaN. ardupilot_home None = prepend a home item (from
    plannedHomePosition) when the plan's firmwareType is ArduPilot, as MAVSDK's importer does.
    """

    def fail(field_name: str, what: str) -> PlanFileError:
        return PlanFileError(f"{source}: {field_name}: {what}")

    def number(value: Any, field_name: str, allow_null: bool = False) -> float:
        if value is None and allow_null:
            return math.nan
        if not _is_number(value) or not math.isfinite(value):
            raise fail(field_name, f"expected a finite number{' or null' if allow_null else ''}, got {value!r}")
        return value

    mission = plan_mission_section(document, source)
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise fail("mission.plannedHomePosition", f"expected [lat, lon, alt AMSL], got {home!r}")
    lat0, lon0, alt0 = (number(v, f"mission.plannedHomePosition[{i}]") for i, v in enumerate(home))
    if abs(lat0) > 90 or abs(lon0) > 180:
        raise fail("mission.plannedHomePosition", f"latitude / longitude out of range: {home!r}")
    planned_home = Origin(float(lat0), float(lon0), float(alt0))
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise fail("mission.items", "missing or not a list")

    if ardupilot_home is None:
        ardupilot_home = any(p.home_at_seq0 and mission.get("firmwareType") == p.mav_autopilot for p in AUTOPILOTS.values())
    items: list[MissionItem] = [_home_item(planned_home)] if ardupilot_home else []
    for i, raw in enumerate(raw_items):
        where = f"mission.items[{i}]"
        if not isinstance(raw, dict):
            raise fail(where, "expected an object")
        if raw.get("type") != "SimpleItem":
            raise fail(f"{where}.type", f"only SimpleItem is supported (got {raw.get('type')!r}); flatten surveys in QGC first")
        command, frame = raw.get("command"), raw.get("frame")
        if not isinstance(command, int) or isinstance(command, bool):
            raise fail(f"{where}.command", f"expected a MAV_CMD number, got {command!r}")
        if frame not in _PLAN_FRAME_TO_UPLOAD_FRAME:
            raise fail(f"{where}.frame", f"unsupported frame {frame!r} (expected a global frame or 2 = MISSION)")
        params = raw.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise fail(f"{where}.params", f"expected 7 values, got {params!r}")
        values = [number(v, f"{where}.params[{k}]", allow_null=True) for k, v in enumerate(params)]
        p1, p2, p3, p4 = (_f32(v) for v in values[:4])
        if frame == FRAME_MISSION:
            # MISSION_ITEM_INT carries params 5 / 6 as int32 in this frame too; null -> 0
            x, y = (0 if math.isnan(v) else int(round(v)) for v in values[4:6])
            z = 0.0 if math.isnan(values[6]) else _f32(values[6])
        else:
            for k in (4, 5, 6):
                if math.isnan(values[k]):
                    raise fail(f"{where}.params[{k}]", "a positional item needs latitude, longitude and altitude")
            if abs(values[4]) > 90 or abs(values[5]) > 180:
                raise fail(f"{where}.params", f"latitude / longitude out of range: {values[4]}, {values[5]}")
            x, y, z = _deg_to_e7(values[4]), _deg_to_e7(values[5]), _f32(values[6])
        autocontinue = raw.get("autoContinue", True)
        items.append(
            MissionItem(0, _PLAN_FRAME_TO_UPLOAD_FRAME[frame], command, 0, int(bool(autocontinue)), p1, p2, p3, p4, x, y, z)
        )
    if len(items) == (1 if ardupilot_home else 0):
        raise fail("mission.items", "the plan has no mission items")
    items = _renumber(items, ardupilot_home)
    try:
        validate_items(items)
    except MissionItemsError as exc:
        raise fail("mission.items", str(exc)) from None
    return items, planned_home


def read_plan(path: str | os.PathLike, *, ardupilot_home: bool | None = None) -> tuple[list[MissionItem], Origin]:
    """Read a `.plan` file: (items, planned home). See `parse_plan`."""
    return parse_plan(load_plan_json(path), str(path), ardupilot_home=ardupilot_home)


PLAN_FILE_MAX_BYTES = 8 * 1024 * 1024  # as for YAML files (arrt_mav.safe_yaml); a 1,000-item plan is ~0.5 MB


def load_plan_json(path: str | os.PathLike) -> dict:
    """A `.plan` file's JSON document, or PlanFileError saying in one line why it cannot be read."""
    path = Path(path)
    data = read_regular_file(path, PLAN_FILE_MAX_BYTES, ".plan file", PlanFileError)
    try:
        return json.loads(data.decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise PlanFileError(f"{path}: JSON nested too deep to be a .plan file") from None
    except UnicodeDecodeError as exc:
        raise PlanFileError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def commands_summary(items: Iterable[MissionItem]) -> list[str]:
    """Short command names in order, e.g. ['TAKEOFF', 'WAYPOINT', 'LAND'] (for `arrt-mav show`)."""
    names = []
    for item in items:
        entry = _MAV.enums["MAV_CMD"].get(item.command)
        name = entry.name if entry is not None else str(item.command)
        names.append(name.removeprefix("MAV_CMD_").removeprefix("NAV_"))
    return names
