"""The flown route: what the vehicle really flies for a plan, built and checked in one place.

A vehicle on the ground climbs vertically above its start (NAV_TAKEOFF), flies the planned legs
*from that takeoff point* through every goal, and (end action "land") descends vertically at the
last goal (NAV_LAND). Every leg of that route (takeoff climb, planned legs, landing descent) is
checked with the exact checkers of `arrt_mav.collision`; a route the map has no room for raises
`NoRoomError` with a one-line reason. `arrt-mav plan` and the daemon both build the route here,
so the exported `.plan` is the mission that was checked.

Synchronous callers use `build_flown_route(world, start, goals, plan_leg)`. The daemon plans
its legs in a worker pool, so it calls the pure pieces around its own planning:

    takeoff = None
    if job.takeoff:
        takeoff = takeoff_point(world, start, config.takeoff_alt_m)   # NoRoomError -> START_INVALID
    first = takeoff.point_m if takeoff else start
    route = [first]
    for k, (a, b) in legs from first through job.goals_m:             # planned in the pool,
        leg = plan(planning_world(world, a, b, config.planning_margin_m), a, b)   # in this world
        route += leg.path_m[1:]
    stations = mission_stations(start, np.array(route), takeoff)
    options = ItemOptions(takeoff=takeoff is not None,
                          takeoff_alt_m=takeoff.climb_m if takeoff else None, ...)
    items = stations_to_items(stations, origin, options)
    check_flown_items(world, start, items, origin)                    # NoRoomError -> NO_PATH, exc.reason

`check_flown_items` checks the items as they go out (lat/lon rounded to 1e-7 degrees), with the
map edge widened by `bounds_tolerance_m` since the bounds are no obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Literal, Sequence

import numpy as np

from arrt_mav.collision import NumpyChecker, path_collision_free
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    MIN_TAKEOFF_ALT_M,
    ON_GROUND_TOLERANCE_M,
    EndAction,
    MissionItem,
    items_to_stations,
)
from arrt_mav.planners.base import PlanResult, no_path_words
from arrt_mav.world import DEFAULT_TAKEOFF_ALT_M, Origin, World

"""Climb above the start when it is free (the daemon's `takeoff_alt_m` default)."""
BOUNDS_TOLERANCE_M = 0.05
"""How far outside the map edge a flown point may be (lat/lon x 1e7 rounding moves points ~1 cm)."""

PLANNING_MARGIN_M = 0.1
"""Extra clearance while planning (not while checking), so the items' 1e-7 degree rounding
(~1 cm) cannot move a leg that runs along an inflated box's face into it."""

Phase = Literal["takeoff", "leg", "landing"]
LegPlanner = Callable[[World, np.ndarray, np.ndarray, int], PlanResult]
"""plan_leg(world, from_m, to_m, leg_index) -> PlanResult, path first = from_m, last = to_m,
planned in `world` (the map with the planning margin, see `planning_world`)."""


class NoRoomError(Exception):
    """The map has no room for part of the flown route. `reason` is one line; `phase` says which part."""

    def __init__(self, reason: str, phase: Phase, leg: int | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.phase = phase
        self.leg = leg


@dataclass(frozen=True)
class Takeoff:
    point_m: np.ndarray  # above the start, where the planned route begins
    climb_m: float  # metres above the start (NAV_TAKEOFF's climb)


@dataclass(frozen=True)
class FlownRoute:
    """start -> [takeoff point] -> planned legs -> last goal -> [landing point], map frame."""

    start_m: np.ndarray
    takeoff: Takeoff | None
    planned_m: np.ndarray  # (N, 3): first = takeoff point (or start), last = last goal
    landing_m: np.ndarray | None  # on the ground below the last goal, for end action "land"
    legs: tuple[PlanResult, ...]  # one planner result per leg

    @property
    def points_m(self) -> np.ndarray:
        """Every point flown through, in order; consecutive rows are the legs flown."""
        rows = [self.start_m[None, :]] if self.takeoff is not None else []
        rows.append(self.planned_m)
        if self.landing_m is not None:
            rows.append(self.landing_m[None, :])
        return np.vstack(rows)

    @property
    def stations_m(self) -> np.ndarray:
        """The stations to turn into mission items (`mission.stations_to_items`)."""
        return mission_stations(self.start_m, self.planned_m, self.takeoff)


def starts_on_ground(world: World, start_m: np.ndarray) -> bool:
    """True when the start is within ON_GROUND_TOLERANCE_M of the ground (the bounds' min z): a takeoff is needed."""
    return abs(float(start_m[2]) - float(world.bounds_min_m[2])) <= ON_GROUND_TOLERANCE_M


def _format(point_m: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(c):g}" for c in point_m) + "]"


def _blocking_box(world: World, a_m: np.ndarray, b_m: np.ndarray) -> str | None:
    """The name of the first (inflated) box the segment a-b touches, None when it is free of boxes."""
    checker = NumpyChecker(world)
    if len(checker.lo_m) == 0 and not world.prisms:
        return None
    hits = np.flatnonzero(checker.hits(a_m[None, :], b_m[None, :])[0])
    return world.obstacles[int(hits[0])].name if len(hits) else None


def _segment_free(world: World, a_m: np.ndarray, b_m: np.ndarray) -> bool:
    return path_collision_free(world, np.array([a_m, b_m]))


def takeoff_point(world: World, start_m: np.ndarray, takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M) -> Takeoff:
    """The takeoff above the start: `takeoff_alt_m` when that climb is free, else the MIN_TAKEOFF_ALT_M minimum.

    Each climb is capped at the map top. Raises NoRoomError (phase "takeoff") when not even the
    minimum climb is free or fits under the top.
    """
    start = np.asarray(start_m, dtype=float)
    room_m = float(world.bounds_max_m[2]) - float(start[2])
    blocker = None
    for wanted_m in (float(takeoff_alt_m), MIN_TAKEOFF_ALT_M):
        climb_m = min(wanted_m, room_m)
        if climb_m < MIN_TAKEOFF_ALT_M * 0.999:
            break
        point = start + np.array([0.0, 0.0, climb_m])
        if _segment_free(world, start, point):
            return Takeoff(point, climb_m)
        blocker = blocker or _blocking_box(world, start, point)
    if blocker is not None:
        why = f"obstacle '{blocker}' is less than {MIN_TAKEOFF_ALT_M:g} m above it"
    else:
        why = f"the map top is less than {MIN_TAKEOFF_ALT_M:g} m above it"
    raise NoRoomError(f"no room to take off above the start {_format(start)}: {why}", "takeoff")


def landing_point(world: World, goal_m: np.ndarray) -> np.ndarray:
    """Where NAV_LAND puts the vehicle: below the goal on the ground (the bounds' min z)."""
    goal = np.asarray(goal_m, dtype=float)
    return np.array([goal[0], goal[1], float(world.bounds_min_m[2])])


def planning_world(world: World, a_m: np.ndarray, b_m: np.ndarray, margin_m: float = PLANNING_MARGIN_M) -> World:
    """The world a leg a-b is planned in: the clearance widened by `margin_m`, unless that swallows an end of the leg."""
    if margin_m <= 0:
        return world
    wider = world.with_clearance(world.clearance_m + margin_m)
    if wider.boxes_containing(np.asarray(a_m)) or wider.boxes_containing(np.asarray(b_m)):
        return world
    return wider


def mission_stations(start_m: np.ndarray, planned_m: np.ndarray, takeoff: Takeoff | None) -> np.ndarray:
    """Stations for `stations_to_items`: with a takeoff the route's first point (the takeoff point)
    is the NAV_TAKEOFF item, so the stations are the start and then the planned points after it."""
    planned = np.asarray(planned_m, dtype=float)
    if takeoff is None:
        return planned
    return np.vstack([np.asarray(start_m, dtype=float)[None, :], planned[1:]])


def _widened(world: World, tolerance_m: float) -> World:
    if tolerance_m <= 0:
        return world
    return replace(world, bounds_min_m=tuple(np.subtract(world.bounds_min_m, tolerance_m)),
                   bounds_max_m=tuple(np.add(world.bounds_max_m, tolerance_m)))


def check_flown_points(world: World, points_m: np.ndarray, takeoff: bool, landing: bool,
                       bounds_tolerance_m: float = 0.0) -> None:
    """Check every leg of a flown route (consecutive rows of `points_m`) with the exact checkers.

    `takeoff`: the first leg is the takeoff climb; `landing`: the last leg is the landing descent
    (they are named so in the error). Raises NoRoomError naming the leg and the box in the way.
    """
    points = np.asarray(points_m, dtype=float)
    check_world = _widened(world, bounds_tolerance_m)
    last = len(points) - 2
    for k, (a, b) in enumerate(zip(points[:-1], points[1:])):
        if _segment_free(check_world, a, b):
            continue
        box = _blocking_box(world, a, b)
        what = f"obstacle '{box}' is in the way" if box else "it leaves the map bounds"
        if takeoff and k == 0:
            raise NoRoomError(f"no room to take off above the start {_format(a)}: {what}", "takeoff")
        if landing and k == last:
            raise NoRoomError(f"no room to land below the goal {_format(a)}: {what}", "landing")
        raise NoRoomError(f"flown leg {k + 1} from {_format(a)} to {_format(b)} is not collision-free: {what}", "leg", k)


def check_flown_items(world: World, start_m: np.ndarray, items: Sequence[MissionItem], origin: Origin,
                      bounds_tolerance_m: float = BOUNDS_TOLERANCE_M) -> np.ndarray:
    """Check the mission as it goes out: the start, then every positional item. Returns those points.

    A NAV_TAKEOFF first is the takeoff climb and a NAV_LAND last the landing descent.
    """
    positional = [item for item in items if item.is_positional]
    points = np.vstack([np.asarray(start_m, dtype=float)[None, :], items_to_stations(items, origin)])
    takeoff = bool(positional) and positional[0].command == CMD_NAV_TAKEOFF
    landing = bool(positional) and positional[-1].command == CMD_NAV_LAND
    check_flown_points(world, points, takeoff, landing, bounds_tolerance_m)
    return points


def build_flown_route(
    world: World,
    start_m: np.ndarray,
    goals_m: Sequence[np.ndarray],
    plan_leg: LegPlanner,
    *,
    takeoff: bool | None = None,
    takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M,
    end_action: EndAction | str = EndAction.LAND,
    planning_margin_m: float = PLANNING_MARGIN_M,
) -> FlownRoute:
    """Plan and check the whole flown route from `start_m` through `goals_m` (the last is the goal).

    takeoff None = when the start is on the ground. Raises NoRoomError when the takeoff, a leg
    or the landing has no room; a leg the planner finds no path for raises it with phase "leg"
    and `legs` of the partial result lost (the reason says which leg).
    """
    start = np.asarray(start_m, dtype=float)
    goals = [np.asarray(g, dtype=float) for g in goals_m]
    if not goals:
        raise ValueError("goals_m: at least one goal is needed")
    if takeoff is None:
        takeoff = starts_on_ground(world, start)
    lift = takeoff_point(world, start, takeoff_alt_m) if takeoff else None
    first = lift.point_m if lift is not None else start
    route = [first[None, :]]
    legs = []
    for k, (a, b) in enumerate(zip([first] + goals[:-1], goals)):
        result = plan_leg(planning_world(world, a, b, planning_margin_m), a, b, k)
        legs.append(result)
        if result.status != "ok" or len(result.path_m) < 2:
            why = no_path_words(result)
            raise NoRoomError(f"no collision-free path for leg {k + 1} from {_format(a)} to {_format(b)}"
                              + (f": {why}" if why else ""), "leg", k)
        route.append(np.asarray(result.path_m, dtype=float)[1:])
    planned = np.vstack(route)
    landing = landing_point(world, goals[-1]) if EndAction(end_action) is EndAction.LAND else None
    flown = FlownRoute(start, lift, planned, landing, tuple(legs))
    check_flown_points(world, flown.points_m, lift is not None, landing is not None)
    return flown
