"""`compile_mission(request, world, plan_leg) -> CheckedMission`: the one place a mission is built.

In order, for one vehicle (`arrt-mav plan`, `plan --plan-in`, the fleet's re-plans and the
daemon all come here):

1. the ends: the start, and every goal, must keep the airframe's corridor (map clearance +
   vehicle radius + position uncertainty) from every box; a start on a roof stands on it;
2. the takeoff (a vehicle on the ground): straight up, as high as asked when that climb keeps the
   corridor and the margin, else as high as it does (a shelf 3.8 m up with 0.5 m of clearance and
   no airframe gives 3.2 m), at least MIN_TAKEOFF_ALT_M and what the autopilot flies;
3. the legs, each planned by `plan_leg` in the worlds of the clearance budget
   (arrt_mav.compiler.budget), from the takeoff point through every goal;
4. the end: "land" descends below the last goal onto what is there (the floor or a roof); a
   goal on the ground is reached from above (the takeoff height), never by a waypoint on it;
5. the items (arrt_mav.mission) for the autopilot profile, altitudes above home;
6. the checks as the items are written (lat/lon rounded to 1e-7 degrees): every flown leg
   against the map, then the corridor and the corner cuts (arrt_mav.airframe); a tight corner
   gets a smaller radius (an autopilot with per-waypoint radii) or a stop (one without), or the
   mission is refused naming the corner and the box; no waypoint below MIN_WAYPOINT_HEIGHT_M
   above the ground under it (only a landing goes there).

A rover is compiled on the ground: the map becomes the slab ROVER_HEIGHT_M above the floor
(every box reaching into it blocks), no takeoff or landing, items at ground level. A fixed-wing
takes off along a straight climb-out toward its first goal, no steeper than FIXED_WING_CLIMB_DEG
(the NAV_TAKEOFF is where it ends), and lands along a glide slope no steeper than
FIXED_WING_GLIDE_DEG from an approach point, on the side of the landing it comes from; both are
checked with the corridor like every leg, and a map with no room for them refuses the mission
with the reason (a 20 m climb needs 113 m of climb-out, a 20 m descent 229 m of approach).

Any refusal raises NoRoomError (arrt_mav.flown_route) with one line and the phase: "start",
"takeoff", "leg", "landing", "corridor" or "items".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
import numpy as np

from arrt_mav.airframe import CornerCut, NoRoom, check_corridor
from arrt_mav.autopilot_profile import FIXED_WING_CLIMB_DEG, FIXED_WING_GLIDE_DEG
from arrt_mav.collision import path_collision_free, segments_hit_boxes
from arrt_mav.compiler.budget import ClearanceBudget, PlanningWorlds
from arrt_mav.compiler.request import ROVER_HEIGHT_M, FlightOptions, MissionRequest
from arrt_mav.flown_route import (
    FlownRoute,
    LegPlanner,
    NoRoomError,
    Takeoff,
    check_flown_points,
    format_point,
    mission_stations,
)
from arrt_mav.frames import enu_to_geodetic
from arrt_mav.home_placement import pad_under
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_WAYPOINT,
    MIN_TAKEOFF_ALT_M,
    ON_GROUND_TOLERANCE_M,
    EndAction,
    ItemOptions,
    MissionItem,
    MissionItemsError,
    items_to_stations,
    stations_to_items,
)
from arrt_mav.planners.base import PlanResult, no_path_words, path_length_m
from arrt_mav.world import Box, Origin, Prism, World

__all__ = ["CheckedMission", "MIN_WAYPOINT_HEIGHT_M", "compile_mission", "planning_worlds"]

MIN_WAYPOINT_HEIGHT_M = ON_GROUND_TOLERANCE_M
"""A flying vehicle's waypoint at least this far above the ground under it (a landing goes lower)."""


@dataclass(frozen=True)
class CheckedMission:
    """A mission that was planned and checked as written: what is flown is what was planned."""

    request: MissionRequest
    flown: FlownRoute  # start, takeoff, planned legs, landing (map frame)
    items: tuple[MissionItem, ...]  # what goes to the autopilot or into the .plan
    corner_cuts: tuple[CornerCut, ...]  # per bend of the flown route: the radius that fits
    budget: ClearanceBudget
    home_m: np.ndarray  # the vehicle's home in the map (the .plan's plannedHomePosition)
    corner_room_m: tuple[float, ...]  # per leg: the corner room it was planned with
    notes: tuple[str, ...] = ()  # what was changed from what was asked, and why

    @property
    def home(self) -> Origin:
        """plannedHomePosition: the home's latitude, longitude and AMSL altitude."""
        origin = self.request.origin
        lat, lon, _ = (float(v) for v in enu_to_geodetic(self.home_m, origin))
        return Origin(lat, lon, origin.alt_amsl_m + float(self.home_m[2]))

    @property
    def tightened(self) -> list[dict]:
        """The corners given less than the asked radius (seq, radius, stop), for logs and --json."""
        return [{"index": c.index, "acceptance_radius_m": c.acceptance_radius_m} for c in self.corner_cuts if c.reduced]


def budget_for(world: World, flight: FlightOptions) -> ClearanceBudget:
    return ClearanceBudget(world.clearance_m, flight.airframe.vehicle_radius_m, flight.airframe.position_uncertainty_m,
                           flight.corner_radius_m, flight.planning_margin_m)


def planning_worlds(world: World, flight: FlightOptions) -> PlanningWorlds:
    """The inflated worlds of `world` for `flight`, built once; pass them to every compile of the same map."""
    if flight.vehicle.on_ground:
        world = ground_world(world)
    return PlanningWorlds(world, budget_for(world, flight), flight.min_acceptance_radius_m)


def ground_world(world: World, height_m: float = ROVER_HEIGHT_M) -> World:
    """The slab a rover drives in: the floor up to `height_m`, with every box that reaches into it."""
    floor = float(world.bounds_min_m[2])
    top = min(floor + height_m, float(world.bounds_max_m[2]))
    boxes = tuple(b for b in world.boxes if min(b.min_m[2], b.max_m[2]) - world.clearance_m <= top)
    prisms = tuple(p for p in world.prisms if p.z_min_m - world.clearance_m <= top)
    lo, hi = list(world.bounds_min_m), list(world.bounds_max_m)
    hi[2] = top
    return World(tuple(lo), tuple(hi), boxes, world.clearance_m, prisms)


def _ground_z(world: World, height_m: float = ROVER_HEIGHT_M) -> float:
    """Where a rover's route runs in its slab (the middle; its items are at the floor)."""
    return float(world.bounds_min_m[2]) + min(height_m, float(world.bounds_max_m[2] - world.bounds_min_m[2])) / 2


def _without(world: World, *obstacles: Box | Prism | None) -> World:
    drop = [o for o in obstacles if o is not None]
    if not drop:
        return world
    keep = lambda group: tuple(o for o in group if all(o is not d for d in drop))  # noqa: E731
    return replace(world, boxes=keep(world.boxes), prisms=keep(world.prisms))


def _surface_under(world: World, point_m: np.ndarray) -> tuple[float, Box | Prism | None]:
    """The highest surface at or below `point_m`: an obstacle's top whose footprint holds it, else the floor."""
    heights, pads = _surfaces_under(world, np.asarray(point_m, dtype=float).reshape(1, 3))
    return float(heights[0]), pads[0]


def _surfaces_under(world: World, points_m: np.ndarray) -> tuple[np.ndarray, list[Box | Prism | None]]:
    """`_surface_under` of each point (n, 3), all boxes at once (a city has thousands of them), then the
    prisms (a building's roof)."""
    floor = float(world.bounds_min_m[2])
    if not world.boxes:
        return _prism_roofs(world, points_m, np.full(len(points_m), floor), [None] * len(points_m))
    corner_a, corner_b = world.box_arrays(0.0)
    lo, hi = np.minimum(corner_a, corner_b), np.maximum(corner_a, corner_b)
    p = points_m[:, None, :]
    under = ((lo[:, 0] <= p[..., 0]) & (p[..., 0] <= hi[:, 0]) & (lo[:, 1] <= p[..., 1]) & (p[..., 1] <= hi[:, 1])
             & (hi[:, 2] <= p[..., 2] + 1e-9) & (hi[:, 2] > floor))
    tops = np.where(under, hi[:, 2], -np.inf)
    best = np.argmax(tops, axis=1)  # the first of equal tops, as a scan in box order keeps
    found = np.isfinite(tops[np.arange(len(points_m)), best])
    heights = np.where(found, tops[np.arange(len(points_m)), best], floor)
    return _prism_roofs(world, points_m, heights, [world.boxes[k] if hit else None for k, hit in zip(best, found)])


def _prism_roofs(world: World, points_m: np.ndarray, heights: np.ndarray, pads: list
                 ) -> tuple[np.ndarray, list[Box | Prism | None]]:
    """`heights` and `pads` raised to the prisms' roofs under the points, where higher."""
    heights = np.array(heights, dtype=float)
    if not world.prisms:
        return heights, pads
    tops = np.array([prism.z_max_m for prism in world.prisms], dtype=float)
    low = np.array([prism.bbox_min_m[:2] for prism in world.prisms], dtype=float)
    high = np.array([prism.bbox_max_m[:2] for prism in world.prisms], dtype=float)
    for i, p in enumerate(points_m):
        near = np.flatnonzero((low[:, 0] <= p[0]) & (p[0] <= high[:, 0]) & (low[:, 1] <= p[1]) & (p[1] <= high[:, 1])
                              & (tops > heights[i]) & (tops <= p[2] + 1e-9))
        for k in near[np.argsort(-tops[near], kind="stable")]:  # the highest roof whose outline holds the point
            if world.prisms[k].contains(np.array([p[0], p[1], tops[k]])):
                heights[i], pads[i] = tops[k], world.prisms[k]
                break
    return heights, pads


def _end_problem(worlds: PlanningWorlds, point_m: np.ndarray, label: str, pad: Box | None) -> str | None:
    """Why an end of the route has no room for the airframe (None: it has)."""
    hits = [b for b in worlds.checked.boxes_containing(point_m) if b is not pad]
    if not hits:
        return None
    where = "inside" if [b for b in worlds.map.boxes_containing(point_m) if b is not pad] else \
        f"within {worlds.budget.checked_m:.2f} m of"
    return (f"{label} {format_point(point_m)} is {where} obstacle {hits[0].name}: no room for the airframe "
            f"(clearance {worlds.budget.map_m:g} m + vehicle_radius_m + position_uncertainty_m = "
            f"{worlds.budget.checked_m:g} m)")


def _ceiling_m(world: World, point_m: np.ndarray) -> tuple[float, str | None]:
    """How far straight up from `point_m` is free in `world` (inflated boxes and prisms), and the obstacle
    that ends it."""
    lo, hi = world.box_arrays()
    p = np.asarray(point_m, dtype=float)
    bottoms = [(float(lo[k, 2]), world.boxes[k].name) for k in range(len(lo))
               if lo[k, 0] <= p[0] <= hi[k, 0] and lo[k, 1] <= p[1] <= hi[k, 1] and lo[k, 2] > p[2]]
    bottoms += [(prism.z_min_m - world.clearance_m, prism.name) for prism in world.prisms  # prisms: mitred footprints
                if prism.z_min_m - world.clearance_m > p[2] and prism.contains([p[0], p[1], prism.z_min_m], world.clearance_m)]
    if not bottoms:
        return float("inf"), None
    bottom, name = min(bottoms, key=lambda b: b[0])
    return bottom - float(p[2]) - 4e-6, name


def _takeoff(worlds: PlanningWorlds, start: np.ndarray, flight: FlightOptions, pad: Box | None) -> tuple[Takeoff, str]:
    """The climb above the start (module docstring, step 2), and a note when it is lower than asked."""
    budget = worlds.budget
    room_world = _without(worlds.world(budget.checked_m + budget.margin_m), pad)
    top_m = float(worlds.map.bounds_max_m[2]) - float(start[2])
    free_m, blocker = _ceiling_m(room_world, start)
    climb_m = min(float(flight.takeoff_alt_m), top_m, free_m)
    if climb_m < MIN_TAKEOFF_ALT_M * 0.999:
        if blocker is not None and free_m <= top_m:
            why = (f"obstacle '{blocker}' is less than {MIN_TAKEOFF_ALT_M:g} m above it (keeping "
                   f"{budget.checked_m + budget.margin_m:g} m of clearance: map, airframe and margin)")
        else:
            why = f"the map top is less than {MIN_TAKEOFF_ALT_M:g} m above it"
        raise NoRoomError(f"no room to take off above the start {format_point(start)}: {why}", "takeoff")
    problem = flight.autopilot.takeoff_problem(climb_m)
    if problem:
        raise NoRoomError(f"the takeoff above the start {format_point(start)} would not be flown: {problem}", "takeoff")
    note = ""
    if climb_m < float(flight.takeoff_alt_m) - 1e-9:
        why = f"obstacle '{blocker}' above the start" if free_m <= top_m and blocker else "the map top"
        note = (f"takeoff lowered to {climb_m:.2f} m (asked {flight.takeoff_alt_m:g} m): {why}, keeping "
                f"{budget.checked_m + budget.margin_m:g} m of clearance")
    return Takeoff(start + np.array([0.0, 0.0, climb_m]), climb_m), note


def _horizontal_unit(from_m: np.ndarray, to_m: np.ndarray) -> np.ndarray | None:
    d = np.array([to_m[0] - from_m[0], to_m[1] - from_m[1], 0.0])
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else None


def _sloped_leg_problem(worlds: PlanningWorlds, a: np.ndarray, b: np.ndarray, pad: Box | None) -> str | None:
    """Why a fixed-wing's climb-out or glide a-b cannot be flown (None: it can): it leaves the map or
    comes within the corridor of a box."""
    if not (worlds.map.in_bounds(a) and worlds.map.in_bounds(b)):
        return "it leaves the map"
    checked = _without(worlds.checked, pad)
    if path_collision_free(checked, np.array([a, b])):
        return None
    lo, hi = checked.box_arrays()
    hit = np.flatnonzero(segments_hit_boxes(a[None, :], b[None, :], lo, hi)[0])
    return f"it comes within {worlds.budget.checked_m:g} m of {checked.boxes[int(hit[0])].name}" if len(hit) else \
        "it is not collision-free"


def _up_the_slope(ground_m: np.ndarray, heading: np.ndarray, height_m: float, angle_deg: float
                  ) -> tuple[np.ndarray, float]:
    """The point `height_m` above `ground_m` along `heading` on a slope of `angle_deg`, and its horizontal run."""
    run_m = height_m / math.tan(math.radians(angle_deg))
    return ground_m + heading * run_m + np.array([0.0, 0.0, height_m]), run_m


def _fixed_wing_takeoff(worlds: PlanningWorlds, start: np.ndarray, toward: np.ndarray, flight: FlightOptions,
                        pad: Box | None) -> Takeoff:
    """The climb-out: straight toward `toward`, at most FIXED_WING_CLIMB_DEG, to the takeoff altitude."""
    climb_m = min(float(flight.takeoff_alt_m), float(worlds.map.bounds_max_m[2]) - float(start[2]))
    heading = _horizontal_unit(start, toward)
    if heading is None:
        raise NoRoomError(f"a fixed-wing cannot take off toward a goal straight above its start {format_point(start)}",
                          "takeoff")
    top, run_m = _up_the_slope(start, heading, climb_m, FIXED_WING_CLIMB_DEG)
    problem = _sloped_leg_problem(worlds, start, top, pad)
    if problem:
        raise NoRoomError(f"no room for a fixed-wing's takeoff from {format_point(start)}: climbing {climb_m:g} m at "
                          f"{FIXED_WING_CLIMB_DEG:g} deg takes {run_m:.0f} m toward the goal, and {problem}", "takeoff")
    return Takeoff(top, climb_m)


def _fixed_wing_approach(worlds: PlanningWorlds, goal: np.ndarray, coming_from: np.ndarray, height_m: float
                         ) -> tuple[np.ndarray, np.ndarray, Box | None]:
    """The landing point below `goal`, the approach point a glide slope away on the side the route
    comes from, and the roof landed on (None: the floor)."""
    surface, pad = _surface_under(worlds.map, goal)
    landing = np.array([goal[0], goal[1], surface])
    back = _horizontal_unit(landing, coming_from)
    if back is None:
        back = np.array([1.0, 0.0, 0.0])
    approach, run_m = _up_the_slope(landing, back, height_m, FIXED_WING_GLIDE_DEG)
    problem = _sloped_leg_problem(worlds, approach, landing, pad)
    if problem:
        raise NoRoomError(f"no room for a fixed-wing's landing at {format_point(landing)}: a {height_m:g} m descent at "
                          f"{FIXED_WING_GLIDE_DEG:g} deg starts {run_m:.0f} m before it, and {problem}", "landing")
    return landing, approach, pad


def _plan_legs(worlds: PlanningWorlds, ends: list[np.ndarray], plan_leg: LegPlanner
               ) -> tuple[np.ndarray, tuple[PlanResult, ...], tuple[float, ...]]:
    route, legs, rooms = [ends[0][None, :]], [], []
    for k, (a, b) in enumerate(zip(ends[:-1], ends[1:])):
        result, used = None, None
        for used in worlds.for_leg(a, b):
            result = plan_leg(used.world, used.a_m, used.b_m, k)
            if result.status == "ok" and len(result.path_m) >= 2:
                break
        legs.append(result)
        if result.status != "ok" or len(result.path_m) < 2:
            why = no_path_words(result)
            raise NoRoomError(f"no collision-free path for leg {k + 1} from {format_point(a)} to {format_point(b)}"
                              + (f": {why}" if why else ""), "leg", k)
        path = np.asarray(result.path_m, dtype=float)
        if not np.array_equal(used.a_m, a):  # the escape out of the margin
            path = np.vstack([a[None, :], path])
        if not np.array_equal(used.b_m, b):
            path = np.vstack([path, b[None, :]])
        if len(path) != len(result.path_m):
            legs[-1] = replace(result, path_m=path, cost_m=path_length_m(path))
        route.append(path[1:])
        rooms.append(used.corner_room_m)
    return np.vstack(route), tuple(legs), tuple(rooms)


def _check_points(world: World, points: np.ndarray, takeoff: bool, landing: bool, pad: Box | None,
                  landing_pad: Box | None, tolerance_m: float = 0.0) -> None:
    """check_flown_points, with the climb off a roof checked without the roof and the descent onto one
    without that roof (the vehicle stands inside its clearance there)."""
    first, last = 0, len(points)
    if takeoff and pad is not None:
        check_flown_points(_without(world, pad), points[:2], True, False, tolerance_m)
        first = 1
    if landing and landing_pad is not None:
        check_flown_points(_without(world, landing_pad), points[-2:], False, True, tolerance_m)
        last -= 1
    if last - first >= 2:
        check_flown_points(world, points[first:last], takeoff and first == 0, landing and last == len(points),
                           tolerance_m)


def _fit_corners(items: list[MissionItem], cuts: list[CornerCut], flown: np.ndarray, flight: FlightOptions
                 ) -> list[MissionItem]:
    """A smaller radius where a corner is tight (param2, when the autopilot has per-waypoint radii), else a stop."""
    profile = flight.autopilot
    positional = [k for k, item in enumerate(items) if item.is_positional][1 if profile.home_at_seq0 else 0:]
    items = list(items)
    for cut in cuts:
        if not cut.reduced:
            continue
        k = positional[cut.index - 1]  # flown point i >= 1 is positional item i - 1
        item = items[k]
        if item.command != CMD_NAV_WAYPOINT:
            raise NoRoomError(f"no room for the airframe: the turn at {format_point(flown[cut.index])} needs an "
                              f"acceptance radius of {cut.acceptance_radius_m:g} m, which item {item.seq} "
                              f"(command {item.command}) cannot carry", "corridor")
        items[k] = (replace(item, param2=float(np.float32(cut.acceptance_radius_m))) if profile.waypoint_radius_param
                    else replace(item, param1=float(np.float32(profile.corner_stop_hold_s))))
    return items


def _check_heights(world: World, flown: np.ndarray, items: list[MissionItem], flight: FlightOptions,
                   pads: tuple[Box | None, ...]) -> None:
    """No waypoint on the ground: only a landing ends there (a rover drives there)."""
    if flight.vehicle.on_ground:
        return
    positional = [item for item in items if item.is_positional][1 if flight.autopilot.home_at_seq0 else 0:]
    surfaces, _ = _surfaces_under(world, np.asarray(flown[1:len(positional) + 1], dtype=float).reshape(-1, 3))
    for item, point, surface in zip(positional, flown[1:], surfaces):
        if item.command == CMD_NAV_LAND:
            continue
        if point[2] - surface < MIN_WAYPOINT_HEIGHT_M - 1e-6:
            raise NoRoomError(f"item {item.seq} at {format_point(point)} is {point[2] - surface:.2f} m above the ground "
                              f"under it: only a landing goes below {MIN_WAYPOINT_HEIGHT_M:g} m (end with a landing, "
                              f"or give the goal a height)", "items")


def compile_mission(request: MissionRequest, world: World | PlanningWorlds, plan_leg: LegPlanner) -> CheckedMission:
    """Plan and check one vehicle's mission (the module docstring). Raises NoRoomError with the reason."""
    flight = request.flight
    worlds = world if isinstance(world, PlanningWorlds) else planning_worlds(world, flight)
    mapw = worlds.map
    kind = flight.vehicle
    start = np.asarray(request.start_m, dtype=float)
    goals = [np.asarray(g, dtype=float) for g in request.goals_m]
    end = EndAction(flight.end_action)
    notes: list[str] = []
    if kind.on_ground:
        z = _ground_z(mapw)
        start, goals = np.array([start[0], start[1], z]), [np.array([g[0], g[1], z]) for g in goals]
        takeoff, end = False, (end if end in (EndAction.RTL, EndAction.NONE) else EndAction.NONE)
    else:
        on_ground = abs(float(start[2]) - float(mapw.bounds_min_m[2])) <= ON_GROUND_TOLERANCE_M
        takeoff = (on_ground or pad_under(mapw, start) is not None) if flight.takeoff is None else flight.takeoff
    pad = pad_under(mapw, start) if takeoff else None
    problem = _end_problem(worlds, start, "start", pad)
    if problem:
        raise NoRoomError(problem, "start")
    lift = None
    if takeoff and kind.takes_off_along_a_climb_out:
        lift = _fixed_wing_takeoff(worlds, start, goals[0], flight, pad)
    elif takeoff:
        lift, note = _takeoff(worlds, start, flight, pad)
        notes += [note] if note else []
    landing, landing_pad = None, None
    if end is EndAction.LAND and kind.takes_off_along_a_climb_out:
        height_m = max(float(goals[-1][2]) - _surface_under(mapw, goals[-1])[0],
                       lift.climb_m if lift else float(flight.takeoff_alt_m))
        landing, goals[-1], landing_pad = _fixed_wing_approach(worlds, goals[-1], start, height_m)
        notes.append(f"a fixed-wing's approach: from {format_point(goals[-1])}, {FIXED_WING_GLIDE_DEG:g} deg down to "
                     f"{format_point(landing)}")
    elif end is EndAction.LAND:
        surface, landing_pad = _surface_under(mapw, goals[-1])
        landing = np.array([goals[-1][0], goals[-1][1], surface])
        if goals[-1][2] - surface < MIN_WAYPOINT_HEIGHT_M:  # a goal on the ground: reached from above
            above = landing.copy()
            free_m, _ = _ceiling_m(_without(worlds.world(worlds.budget.checked_m + worlds.budget.margin_m),
                                            landing_pad), landing)
            above[2] = surface + min(lift.climb_m if lift else float(flight.takeoff_alt_m), free_m,
                                     float(mapw.bounds_max_m[2]) - surface)
            goals[-1] = above
            notes.append(f"the goal {format_point(landing)} is on the ground: reached {above[2] - surface:.2f} m above "
                         f"it, then landed")
    for k, goal in enumerate(goals):
        problem = _end_problem(worlds, goal, "goal" if k == len(goals) - 1 else f"goal {k + 1}", None)
        if problem:
            raise NoRoomError(problem, "leg", k)
    first = lift.point_m if lift is not None else start
    planned, legs, rooms = _plan_legs(worlds, [first] + goals, plan_leg)
    flown = FlownRoute(start, lift, planned, landing, legs)
    _check_points(mapw, flown.points_m, lift is not None, landing is not None, pad, landing_pad)

    # the items, altitudes above home
    surface, _ = _surface_under(mapw, start)
    home_z = request.home_z_m if request.home_z_m is not None else surface
    if kind.on_ground:
        home_z = float(mapw.bounds_min_m[2])
    up = np.array([0.0, 0.0, home_z])
    ground = np.array([0.0, 0.0, z - home_z]) if kind.on_ground else np.zeros(3)
    stations = mission_stations(start, planned, lift) - ground
    profile = flight.autopilot
    options = ItemOptions(takeoff=lift is not None, takeoff_alt_m=lift.climb_m if lift else None,
                          ground_z_m=(landing[2] if landing is not None else float(mapw.bounds_min_m[2])) - home_z,
                          end_action=end, autopilot=profile,
                          acceptance_radius_m=flight.acceptance_radius_m,
                          takeoff_at_m=tuple(lift.point_m - up) if lift and kind.takes_off_along_a_climb_out else None,
                          takeoff_pitch_deg=FIXED_WING_CLIMB_DEG if kind.takes_off_along_a_climb_out else 0.0,
                          landing_at_m=tuple(landing - up) if landing is not None and kind.takes_off_along_a_climb_out
                          else None)
    try:
        items = stations_to_items(stations - up, request.origin, options)
    except (ValueError, MissionItemsError) as exc:
        raise NoRoomError(f"mission items: {exc}", "items") from None

    # checked as written: the items read back into the map
    as_written = np.vstack([start[None, :], items_to_stations(items, request.origin) + up + ground])
    _check_points(worlds.as_written, as_written, lift is not None, landing is not None, pad, landing_pad)
    try:
        cuts = check_corridor(worlds.as_written, as_written, flight.airframe, flight.corner_radius_m,
                              min_acceptance_radius_m=flight.min_acceptance_radius_m, pad=pad,
                              landing_pad=landing_pad, wide=worlds.as_written_corridor)
    except NoRoom as exc:
        raise NoRoomError(f"no room for the airframe: {exc}", "corridor") from None
    items = _fit_corners(items, cuts, as_written, flight)
    _check_heights(mapw, as_written, items, flight, (pad, landing_pad))
    return CheckedMission(request, flown, tuple(items), tuple(cuts), worlds.budget, start * [1, 1, 0] + up,
                          rooms, tuple(notes))

