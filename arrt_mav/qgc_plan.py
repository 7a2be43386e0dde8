"""A QGroundControl `.plan` as it was drawn: read item by item, and its legs planned on a map.

QGC stores each mission item as a SimpleItem (command, frame, params[7]; for a position
params 5-7 are latitude, longitude, altitude) or a ComplexItem (survey, corridor scan,
structure scan, landing pattern: a description that QGC expands into SimpleItems only when it
uploads). `AltitudeMode` says what the altitude means: 1 relative to home, 2 AMSL, 3
"calculated above terrain" (QGC works it out from its terrain tiles and the file holds null
in params[6], frame 0), 4 terrain frame (frame 10, metres above the terrain).

`read_drawn_plan` reads every item without refusing any (for `arrt-mav show`); `plan_drawn`
plans the legs between the drawn positional items on the map, as the daemon does for a sparse
mission, and keeps every other item (DO_CHANGE_SPEED, DO_SET_ROI*, camera and gimbal commands,
loiters ...) in its place. Items the map cannot place are refused with their number and why:
complex items, terrain frames and terrain-calculated altitudes (the map knows no terrain), and
DO_JUMP (its target would move when waypoints are planned in).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import all as _all_dialect  # every command's name; no connection code

from arrt_mav.compiler import CheckedMission, FlightOptions, MissionRequest, compile_mission
from arrt_mav.flown_route import BOUNDS_TOLERANCE_M, FlownRoute, LegPlanner, check_flown_points
from arrt_mav.frames import enu_to_geodetic, geodetic_to_enu
from arrt_mav.geofence import FenceZone, parse_geofence
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
    FRAME_MISSION,
    QGC_ALTITUDE_MODE_RELATIVE,
    EndAction,
    PlanFileError,
    POSITIONAL_COMMANDS,
    load_plan_json,
    plan_mission_section,
)
from arrt_mav.safe_yaml import excerpt
from arrt_mav.world import Mission, MissionError, Origin, Vehicle, check_free_endpoint

_MAV = _all_dialect
CMD_DO_JUMP = _MAV.MAV_CMD_DO_JUMP  # 177
QGC_ALTITUDE_MODE_CALC_ABOVE_TERRAIN = 3
QGC_ALTITUDE_MODE_TERRAIN_FRAME = 4
_RELATIVE = frozenset({FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
_ABSOLUTE = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
_TERRAIN = frozenset({FRAME_GLOBAL_TERRAIN_ALT, FRAME_GLOBAL_TERRAIN_ALT_INT})


def command_name(command: int | None) -> str:
    entry = _MAV.enums["MAV_CMD"].get(command) if command is not None else None
    return entry.name.removeprefix("MAV_CMD_").removeprefix("NAV_") if entry is not None else str(command)


def frame_name(frame: int | None) -> str:
    entry = _MAV.enums["MAV_FRAME"].get(frame) if frame is not None else None
    return entry.name.removeprefix("MAV_FRAME_") if entry is not None else str(frame)


def _number_or_none(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


@dataclass(frozen=True)
class DrawnItem:
    """One item of `mission.items`, as drawn. `number` counts from 1, as QGC's list does."""

    number: int
    raw: dict
    kind: str  # "simple" | "complex"
    command: int | None = None
    frame: int | None = None
    params: tuple[float | None, ...] = ()
    altitude_mode: int | None = None
    complex_type: str | None = None

    @property
    def name(self) -> str:
        return f"ComplexItem {self.complex_type}" if self.kind == "complex" else command_name(self.command)

    @property
    def positional(self) -> bool:
        """A place the vehicle flies to (not MAV_FRAME_MISSION, not a DO_ command); complex items count."""
        if self.kind == "complex":
            return True
        return self.frame != FRAME_MISSION and self.command in POSITIONAL_COMMANDS

    @property
    def lat_lon_alt(self) -> tuple[float | None, float | None, float | None]:
        return (self.params[4], self.params[5], self.params[6]) if len(self.params) == 7 else (None, None, None)

    def placement_problem(self) -> str | None:
        """Why the map cannot place this item (None when it can, or when it has no position)."""
        if self.kind == "complex":
            return f"complex item '{self.complex_type}': QGC expands it only when uploading; flatten it first"
        if self.command == CMD_DO_JUMP:
            return "DO_JUMP: its target would move when waypoints are planned in; remove it"
        if not self.positional:
            return None
        lat, lon, alt = self.lat_lon_alt
        if self.frame in _TERRAIN or self.altitude_mode == QGC_ALTITUDE_MODE_TERRAIN_FRAME:
            return "terrain frame: its altitude is above the terrain, which the map does not know"
        if alt is None and self.altitude_mode == QGC_ALTITUDE_MODE_CALC_ABOVE_TERRAIN:
            return "altitude calculated above terrain by QGC (null in the file), which the map cannot do"
        if lat is None or lon is None or alt is None:
            return "no latitude, longitude or altitude"
        if (problem := _lat_lon_problem(lat, lon)):
            return problem
        if self.frame not in _RELATIVE | _ABSOLUTE:
            return f"frame {self.frame} ({frame_name(self.frame)}) is not a global frame"
        return None

    def describe(self) -> str:
        """One line for `arrt-mav show`: number, command, frame, position."""
        head = f"{self.number:3d} {self.name:<22}"
        if self.kind == "complex":
            return f"{head} (QGC expands it into items when uploading)"
        where = f"frame {self.frame} {frame_name(self.frame):<20}"
        lat, lon, alt = self.lat_lon_alt
        if not self.positional:
            shown = ", ".join("null" if p is None else f"{p:g}" for p in self.params[:4])
            at = f" at {lat:.7f}, {lon:.7f}" if self.frame != FRAME_MISSION and lat and lon else ""
            return f"{head} {where} params {shown}{at}"
        position = f"{lat:.7f}, {lon:.7f}" if lat is not None and lon is not None else "no position"
        if alt is None:
            height = ("altitude calculated above terrain (not in the file)"
                      if self.altitude_mode == QGC_ALTITUDE_MODE_CALC_ABOVE_TERRAIN else "no altitude")
        elif self.frame in _TERRAIN:
            height = f"{alt:.2f} m above terrain"
        elif self.frame in _ABSOLUTE:
            height = f"{alt:.2f} m AMSL"
        else:
            height = f"{alt:.2f} m above home"
        return f"{head} {where} {position}, {height}"


@dataclass(frozen=True)
class DrawnPlan:
    source: str
    home: Origin  # plannedHomePosition
    firmware_type: int | None
    vehicle_type: int | None
    items: tuple[DrawnItem, ...]
    document: dict
    fence: tuple[FenceZone, ...] = ()  # its geoFence's polygons and circles (arrt_mav.geofence)


MAX_LISTED_PROBLEMS = 8  # in one error line; the count says how many more


def refused_items_error(source: str, problems: list[str], what: str) -> str:
    """One line naming every refused item (the first MAX_LISTED_PROBLEMS, then how many more)."""
    shown = "; ".join(problems[:MAX_LISTED_PROBLEMS])
    more = f"; and {len(problems) - MAX_LISTED_PROBLEMS} more" if len(problems) > MAX_LISTED_PROBLEMS else ""
    return f"{source}: {len(problems)} item{'s' if len(problems) != 1 else ''} {what}: {shown}{more}"


def _lat_lon_problem(lat: float | None, lon: float | None) -> str | None:
    if lat is not None and not -90.0 <= lat <= 90.0:
        return f"latitude {lat:g} is not within -90..90 degrees"
    if lon is not None and not -180.0 <= lon <= 180.0:
        return f"longitude {lon:g} is not within -180..180 degrees"
    return None


_PARAM_NAMES = ("param1", "param2", "param3", "param4", "latitude", "longitude", "altitude")


def _value_problem(raw: dict, params: list, command: int, frame: int) -> str | None:
    """Why the values of a readable item are wrong (a param that is no number, e.g. "x" or NaN; a
    position off the globe), as 'field: what'; None when they are fine. `show` and `--plan-in` both
    read a plan through this, so `show` lists what `--plan-in` would refuse."""
    for k, value in enumerate(params):
        if value is not None and _number_or_none(value) is None:
            field_name = "coordinate" if k >= 4 and "coordinate" in raw else "params"
            return f"{field_name}: {_PARAM_NAMES[k]} expected a number or null, got {excerpt(value)}"
    if frame != FRAME_MISSION and command in POSITIONAL_COMMANDS:
        problem = _lat_lon_problem(_number_or_none(params[4]), _number_or_none(params[5]))
        if problem:
            return f"{'coordinate' if 'coordinate' in raw else 'params'}: {problem}"
    return None


def _coordinate(value: Any) -> list | None:
    """[lat, lon, alt] of QGC's older layouts (alt required, as QGC's loader requires it)."""
    return list(value) if isinstance(value, list) and len(value) == 3 else None


def _simple_params(raw: dict) -> tuple[list | None, str | None]:
    """The 7 params of a simple item in each layout QGroundControl writes or still loads.

    - today's: `params` of 7 (5-7 = latitude, longitude, altitude);
    - QGC's earlier .plan layout (its own test plans, e.g. SectionTest.plan): `params` of 4 and
      `coordinate` [lat, lon, alt];
    - the first .mission layout (type "missionItem"): `param1`..`param4` and `coordinate`.
    Returns (params, None) or (None, what is wrong).
    """
    params, coordinate = raw.get("params"), raw.get("coordinate")
    if coordinate is None:
        if isinstance(params, list) and len(params) == 7:
            return params, None
        return None, f"params: expected 7 values (or 4 with a coordinate), got {excerpt(params)}"
    position = _coordinate(coordinate)
    if position is None:
        return None, f"coordinate: expected [latitude, longitude, altitude], got {excerpt(coordinate)}"
    if params is None:
        first = [raw.get(f"param{k}") for k in range(1, 5)]
        missing = [f"param{k}" for k, v in zip(range(1, 5), first) if v is None and f"param{k}" not in raw]
        if missing:
            return None, f"{', '.join(missing)}: missing (an item with a coordinate has params or param1..param4)"
        return first + position, None
    if isinstance(params, list) and len(params) == 4:
        return list(params) + position, None
    return None, f"params: expected 4 values beside a coordinate, got {excerpt(params)}"


def _planned_home(mission: dict) -> list | None:
    """plannedHomePosition: [lat, lon, alt] today; an item with a coordinate in QGC's first layout."""
    home = mission.get("plannedHomePosition")
    if isinstance(home, dict):
        return _coordinate(home.get("coordinate"))
    return home if isinstance(home, list) and len(home) == 3 else None


def _mission_section(document: Any, source: str) -> dict:
    """The mission of a .plan, or the whole document of a .mission file (QGC's first file layout)."""
    if isinstance(document, dict) and "items" in document and (
            document.get("fileType") == "Mission" or ("fileType" not in document and "plannedHomePosition" in document)):
        return document  # QGC reads a file without fileType as a .mission too
    return plan_mission_section(document, source)


def parse_drawn_plan(document: Any, source: str = "<plan>") -> DrawnPlan:
    """Every item of a `.plan` (or `.mission`) document in any layout QGroundControl writes or still
    loads; PlanFileError when the file is not a plan, or naming every item that cannot be read."""

    def fail(field_name: str, what: str) -> PlanFileError:
        return PlanFileError(f"{source}: {field_name}: {what}")

    mission = _mission_section(document, source)
    home = _planned_home(mission)
    values = [_number_or_none(v) for v in home] if home is not None else []
    if len(values) != 3 or None in values or abs(values[0]) > 90 or abs(values[1]) > 180:
        raise fail("mission.plannedHomePosition", f"expected [lat, lon, alt AMSL] in range, got "
                   f"{excerpt(mission.get('plannedHomePosition'))}")
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise fail("mission.items", "missing or not a list")
    complex_items = mission.get("complexItems")  # the first layout kept them apart
    if isinstance(complex_items, list):
        raw_items = raw_items + complex_items
    items, problems = [], []
    for i, raw in enumerate(raw_items):
        where = f"mission.items[{i}]"

        def refuse(field_name: str, what: str) -> None:
            problems.append(f"item {i + 1} ({where}{field_name}): {what}")

        if not isinstance(raw, dict):
            refuse("", "expected an object")
            continue
        kind = raw.get("type")
        if kind == "ComplexItem" or (kind is None and "complexItemType" in raw):
            items.append(DrawnItem(i + 1, raw, "complex", complex_type=str(raw.get("complexItemType"))))
            continue
        if kind not in ("SimpleItem", "missionItem"):
            refuse(".type", f"expected SimpleItem or ComplexItem, got {excerpt(kind)}")
            continue
        command, frame = raw.get("command"), raw.get("frame")
        params, problem = _simple_params(raw)
        if problem is None and isinstance(command, int) and isinstance(frame, int):
            problem = _value_problem(raw, params, command, frame)
        if not isinstance(command, int) or isinstance(command, bool):
            refuse(".command", f"expected a MAV_CMD number, got {excerpt(command)}")
        elif not isinstance(frame, int) or isinstance(frame, bool):
            refuse(".frame", f"expected a MAV_FRAME number, got {excerpt(frame)}")
        elif problem:
            refuse("." + problem.split(":", 1)[0].split(",", 1)[0], problem.split(": ", 1)[1])
        else:
            mode = raw.get("AltitudeMode")
            items.append(DrawnItem(i + 1, _today_item(raw, params), "simple", command, frame,
                                   tuple(_number_or_none(p) for p in params), mode if isinstance(mode, int) else None))
    if problems:
        raise PlanFileError(refused_items_error(source, problems, "cannot be read"))
    fence, fence_problems = parse_geofence(document.get("geoFence") if document is not mission else None, source)
    if fence_problems:  # QGroundControl refuses such a plan whole
        raise PlanFileError(refused_items_error(source, fence_problems, "of its geoFence cannot be read"))
    firmware = mission.get("firmwareType", mission.get("MAV_AUTOPILOT"))
    vehicle = mission.get("vehicleType")
    firmware = firmware if isinstance(firmware, int) else None
    vehicle = vehicle if isinstance(vehicle, int) else None
    return DrawnPlan(source, Origin(*values), firmware, vehicle, tuple(items),
                     _today_document(document, mission, values, [item.raw for item in items], firmware, vehicle),
                     tuple(fence))


def _today_item(raw: dict, params: list) -> dict:
    """A simple item in today's layout (params of 7, no coordinate), as the planned .plan is written."""
    item = {k: v for k, v in raw.items() if k not in ("coordinate", "param1", "param2", "param3", "param4", "id")}
    item["type"] = "SimpleItem"
    item["params"] = list(params)
    item.setdefault("autoContinue", True)
    return item


def _today_document(document: dict, mission: dict, home: list, items: list[dict], firmware: int | None,
                    vehicle: int | None) -> dict:
    """The drawn document in today's .plan layout: a .mission file becomes a .plan; the mission section
    version 2, plannedHomePosition [lat, lon, alt], the items as read."""
    if document is mission:  # a .mission file
        plan = {"fileType": "Plan", "version": 1, "groundStation": document.get("groundStation") or "QGroundControl",
                "geoFence": {"version": 2, "polygons": [], "circles": []}, "rallyPoints": {"version": 2, "points": []}}
    else:
        plan = {k: v for k, v in document.items() if k != "mission"}
    section = {k: v for k, v in mission.items()
               if k not in ("items", "complexItems", "plannedHomePosition", "MAV_AUTOPILOT", "fileType", "groundStation")}
    section.update({"version": 2, "plannedHomePosition": list(home), "items": items})
    if firmware is not None:
        section["firmwareType"] = firmware
    if vehicle is not None:
        section["vehicleType"] = vehicle
    plan["mission"] = section
    return json.loads(json.dumps(plan))  # a deep copy


def read_drawn_plan(path: str | os.PathLike) -> DrawnPlan:
    return parse_drawn_plan(load_plan_json(path), str(path))


# ------------------------------------------------------------------ planning the drawn mission


@dataclass(frozen=True)
class PlannedDrawn:
    flown: FlownRoute
    compiled: CheckedMission  # the drawn legs compiled and checked (arrt_mav.compiler)
    document: dict  # the drawn plan with the planned waypoints put in
    added_waypoints: int


def _to_map(item: DrawnItem, home: Origin, origin: Origin) -> np.ndarray:
    """A placeable item's position in the map frame (ENU from the mission origin)."""
    lat, lon, alt = item.lat_lon_alt
    amsl = alt + home.alt_amsl_m if item.frame in _RELATIVE else alt
    return np.asarray(geodetic_to_enu(lat, lon, amsl - origin.alt_amsl_m, origin), dtype=float)


def _relative_alt(point_m: np.ndarray, home: Origin, origin: Origin) -> float:
    return float(point_m[2]) + origin.alt_amsl_m - home.alt_amsl_m


def _waypoint_json(point_m: np.ndarray, home: Origin, origin: Origin, hold_s: float, acceptance_radius_m: float) -> dict:
    lat, lon, _ = (float(v) for v in enu_to_geodetic(point_m, origin))
    alt = round(_relative_alt(point_m, home, origin), 3)
    return {"AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
            "autoContinue": True, "command": CMD_NAV_WAYPOINT, "doJumpId": 0, "frame": FRAME_GLOBAL_RELATIVE_ALT,
            "params": [round(hold_s, 6), round(acceptance_radius_m, 6), 0, None, round(lat, 7), round(lon, 7), alt],
            "type": "SimpleItem"}


def _takeoff_json(raw: dict | None, point_m: np.ndarray, home: Origin, origin: Origin) -> dict:
    """The drawn takeoff (or a new one) moved above the start, at the climb the flown route allows."""
    lat, lon, _ = (float(v) for v in enu_to_geodetic(point_m, origin))
    alt = round(_relative_alt(point_m, home, origin), 3)
    base = dict(raw) if raw is not None else {"autoContinue": True, "command": CMD_NAV_TAKEOFF, "type": "SimpleItem"}
    params = list(base.get("params") or [0, 0, 0, None, 0, 0, 0])
    params[4:7] = [round(lat, 7), round(lon, 7), alt]
    base.update({"AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
                 "frame": FRAME_GLOBAL_RELATIVE_ALT, "params": params})
    return base


def plan_drawn(
    mission: Mission,
    vehicle: Vehicle,
    drawn: DrawnPlan,
    plan_leg: LegPlanner,
    flight: FlightOptions = FlightOptions(),
) -> PlannedDrawn:
    """Plan the legs between the drawn positional items, from the vehicle's start.

    A drawn NAV_TAKEOFF first sets the climb (its altitude; lowered to what is free, see
    arrt_mav.compiler) and is moved above the start; the drawn positional items after it
    are the goals, each reached exactly, with planned NAV_WAYPOINTs put in before it; a NAV_LAND
    last is reached at the altitude before it, then the descent is checked; a trailing RTL is the
    autopilot's own path (not checked). The vehicle's goal in the mission file is not used. The legs
    are compiled as every mission is (`compile_mission`: the airframe's corridor, the corner cuts, a
    tight corner's smaller radius or stop, written into the planned waypoints).
    Raises MissionError for an item the map cannot place, NoRoomError when there is no route.
    """
    origin, home, world = mission.origin, drawn.home, mission.world
    problems = [f"item {item.number} ({item.name}): {problem}" for item in drawn.items
                if (problem := item.placement_problem())]
    if problems:
        raise MissionError(refused_items_error(drawn.source, problems, "cannot be placed on the map"))
    positional = [item for item in drawn.items if item.positional]
    if not positional:
        raise MissionError(f"{drawn.source}: the plan has no item with a position to fly to")
    takeoff_item = positional[0] if positional[0].command == CMD_NAV_TAKEOFF else None
    goal_items = positional[1:] if takeoff_item else positional
    for item in goal_items:
        if item.command == CMD_NAV_TAKEOFF:
            raise MissionError(f"{drawn.source}: item {item.number} (TAKEOFF): a takeoff is only planned first")
        if item.command == CMD_NAV_LAND and item is not goal_items[-1]:
            raise MissionError(f"{drawn.source}: item {item.number} (LAND): a landing is only planned last")
    start = np.asarray(vehicle.start_m, dtype=float)
    climb_m = flight.takeoff_alt_m
    if takeoff_item is not None:
        climb_m = float(_to_map(takeoff_item, home, origin)[2] - start[2])
        if not climb_m > 0:
            raise MissionError(f"{drawn.source}: item {takeoff_item.number} (TAKEOFF): its altitude is not above the "
                               f"start {list(vehicle.start_m)}")
    goals, previous = [], None
    for item in goal_items:
        point = _to_map(item, home, origin)
        if item.command == CMD_NAV_LAND:  # flown to above the touchdown, then down
            point[2] = previous[2] if previous is not None else start[2] + climb_m
        check_free_endpoint(world, tuple(point), f"item {item.number} ({item.name})", drawn.source)
        goals.append(point)
        previous = point
    if not goals:
        raise MissionError(f"{drawn.source}: the plan has no position to fly to after its takeoff")
    lands = goal_items[-1].command == CMD_NAV_LAND
    leg_flight = replace(flight, takeoff=None if takeoff_item is None else True, takeoff_alt_m=climb_m,
                         end_action=EndAction.LAND if lands else EndAction.NONE)
    request = MissionRequest(tuple(start), tuple(tuple(g) for g in goals), origin, leg_flight,
                             home_z_m=home.alt_amsl_m - origin.alt_amsl_m)
    compiled = compile_mission(request, world, plan_leg)
    flown = compiled.flown
    # the compiled positional items in flown order (after home): their params carry the corner fits
    fitted = iter([item for item in compiled.items if item.is_positional][1 if leg_flight.autopilot.home_at_seq0 else 0:])

    out: list[dict] = []
    if flown.takeoff is not None:
        next(fitted)
        if takeoff_item is None:
            out.append(_takeoff_json(None, flown.takeoff.point_m, home, origin))
    leg_of = {id(item): k for k, item in enumerate(goal_items)}
    for item in drawn.items:
        if item is takeoff_item:
            if flown.takeoff is not None:
                out.append(_takeoff_json(item.raw, flown.takeoff.point_m, home, origin))
            continue
        raw = dict(item.raw)
        if id(item) in leg_of:
            path = np.asarray(flown.legs[leg_of[id(item)]].path_m, dtype=float)
            # a landing is reached at the planned point above the touchdown, then NAV_LAND descends
            for station in path[1:] if item.command == CMD_NAV_LAND else path[1:-1]:
                wp = next(fitted)
                out.append(_waypoint_json(station, home, origin, wp.param1, wp.param2))
            fit = next(fitted)
            params = list(raw.get("params") or [])
            if item.command == CMD_NAV_WAYPOINT and len(params) == 7:  # a drawn waypoint takes a tight corner's fit
                if fit.param2 < leg_flight.acceptance_radius_m:
                    params[1] = round(fit.param2, 6)
                if fit.param1 > 0:
                    params[0] = max(float(params[0] or 0), round(fit.param1, 6))
                raw["params"] = params
        out.append(raw)
    for jump_id, entry in enumerate(out, start=1):
        entry["doJumpId"] = jump_id
    document = json.loads(json.dumps(drawn.document))  # a deep copy
    document["mission"]["items"] = out
    document["groundStation"] = document.get("groundStation") or "arrt-mav"
    _check_written(world, start, document, drawn.source, home, origin, flown.takeoff is not None, lands)
    return PlannedDrawn(flown, compiled, document, len(out) - len(drawn.items))


def _check_written(world, start: np.ndarray, document: dict, source: str, home: Origin, origin: Origin,
                   takeoff: bool, lands: bool) -> None:
    """The legs of the written plan, as its positions read back (7-decimal degrees), with the exact checkers."""
    written = parse_drawn_plan(document, source)
    points = [start] + [_to_map(item, home, origin) for item in written.items if item.positional]
    if lands:  # NAV_LAND descends from the waypoint above the touchdown to the ground
        points[-1] = np.array([points[-1][0], points[-1][1], float(world.bounds_min_m[2])])
    check_flown_points(world, np.array(points), takeoff, lands, BOUNDS_TOLERANCE_M)

