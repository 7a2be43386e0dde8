"""The flown route: what the vehicle really flies for a plan, and its exact checks.

A vehicle on the ground climbs vertically above its start (NAV_TAKEOFF), flies the planned legs
*from that takeoff point* through every goal, and (end action "land") descends vertically at the
last goal (NAV_LAND). `arrt_mav.compiler` builds that route for `arrt-mav plan` and the daemon;
this module holds the value (`FlownRoute`) and the checks of its legs with the exact checkers of
`arrt_mav.collision` (`check_flown_points`, `check_flown_items` for the items as written, lat/lon
rounded to 1e-7 degrees, with the map edge widened by `BOUNDS_TOLERANCE_M` since the bounds are
no obstacle). A route the map has no room for raises `NoRoomError` with a one-line reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Literal, Sequence

import numpy as np

from arrt_mav.collision import NumpyChecker, path_collision_free
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    ON_GROUND_TOLERANCE_M,
    MissionItem,
    items_to_stations,
)
from arrt_mav.planners.base import PlanResult
from arrt_mav.world import Origin, World

BOUNDS_TOLERANCE_M = 0.05
"""How far outside the map edge a flown point may be (lat/lon x 1e7 rounding moves points ~1 cm)."""

Phase = Literal["start", "takeoff", "leg", "landing", "corridor", "items"]
LegPlanner = Callable[[World, np.ndarray, np.ndarray, int], PlanResult]
"""plan_leg(world, from_m, to_m, leg_index) -> PlanResult, path first = from_m, last = to_m,
planned in `world` (the map inflated by the clearance budget, arrt_mav.compiler.budget)."""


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


def format_point(point_m: np.ndarray) -> str:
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


def mission_stations(start_m: np.ndarray, planned_m: np.ndarray, takeoff: Takeoff | None) -> np.ndarray:
    """Stations for `stations_to_items`: with a takeoff the route's first point (the takeoff point)
    is the NAV_TAKEOFF item, so the stations are the start and then the planned points after it."""
    planned = np.asarray(planned_m, dtype=float)
    if takeoff is None:
        return planned
    return np.vstack([np.asarray(start_m, dtype=float)[None, :], planned[1:]])


def widened(world: World, tolerance_m: float) -> World:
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
    check_world = widened(world, bounds_tolerance_m)
    last = len(points) - 2
    for k, (a, b) in enumerate(zip(points[:-1], points[1:])):
        if _segment_free(check_world, a, b):
            continue
        box = _blocking_box(world, a, b)
        what = f"obstacle '{box}' is in the way" if box else "it leaves the map bounds"
        if takeoff and k == 0:
            raise NoRoomError(f"no room to take off above the start {format_point(a)}: {what}", "takeoff")
        if landing and k == last:
            raise NoRoomError(f"no room to land below the goal {format_point(a)}: {what}", "landing")
        raise NoRoomError(f"flown leg {k + 1} from {format_point(a)} to {format_point(b)} is not collision-free: {what}", "leg", k)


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
