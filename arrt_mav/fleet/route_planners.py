"""Route planners for the fleet: adapters from the planner registry to `RoutePlanner`.

The fleet needs a route from a start to a goal in a world that grows boxes (the others' space)
as it re-plans; any registered planner does that. A seed per vehicle keeps every route the same
for the same input.
"""

from __future__ import annotations

import numpy as np

from arrt_mav.fleet.resolve import NoRouteError, RoutePlanner
from arrt_mav.compiler import FlightOptions, MissionRequest, PlanningWorlds, compile_mission, planning_worlds
from arrt_mav.flown_route import NoRoomError
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path, path_length_m
from arrt_mav.world import PX4_SITL_HOME, World


def registry_planner(algorithm: str, settings: PlannerSettings, seed: int = 0) -> RoutePlanner:
    """plan_route(world, start, goal) with a registered planner; the seed depends on the endpoints
    only, so a re-plan of the same vehicle draws the same numbers as its first plan."""
    planner = registry.get(algorithm)

    def plan_route(world: World, start_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
        entropy = [seed, *np.round(np.concatenate([start_m, goal_m]) * 1000).astype(np.int64).tolist()]
        rng = np.random.default_rng(np.random.SeedSequence([abs(int(v)) for v in entropy]))
        result = planner.solve(Problem(world, start_m, goal_m), settings, rng)
        if result.status != "ok":
            raise NoRouteError(f"{algorithm} found no path")
        return result.path_m

    return plan_route


def flown_route_planner(algorithm: str, settings: PlannerSettings, seed: int = 0,
                        flight: FlightOptions = FlightOptions()) -> RoutePlanner:
    """plan_route(world, start, goal) -> the flown route's points, compiled as every mission is
    (arrt_mav.compiler: takeoff above a start on the ground, the legs with a registered planner, the
    end action, the airframe's corridor and corner cuts)."""
    plan = registry_planner(algorithm, settings, seed)
    last: list[tuple[World, PlanningWorlds]] = []  # the map's inflated worlds, built once for every vehicle

    def worlds_of(world: World) -> PlanningWorlds:
        if not last or last[0][0] is not world:  # a re-plan's world (others' space added) gets its own
            last[:] = [(world, planning_worlds(world, flight))]
        return last[0][1]

    def plan_route(world: World, start_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
        def plan_leg(leg_world: World, a_m: np.ndarray, b_m: np.ndarray, _leg: int) -> PlanResult:
            try:
                path = plan(leg_world, a_m, b_m)
            except NoRouteError:
                return no_path()
            return PlanResult("ok", path, path_length_m(path))

        request = MissionRequest(tuple(start_m), (tuple(goal_m),), PX4_SITL_HOME, flight)
        try:
            return compile_mission(request, worlds_of(world), plan_leg).flown.points_m
        except NoRoomError as exc:
            raise NoRouteError(exc.reason) from None

    return plan_route
