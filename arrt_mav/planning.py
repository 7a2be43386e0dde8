"""Plan every vehicle of a mission with a registered planner (the job behind `arrt-mav plan`).

Each vehicle's mission (takeoff, planned legs, landing, the items as written) is compiled and
checked by `arrt_mav.compiler.compile_mission`, the same code the daemon uses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arrt_mav.compiler import CheckedMission, FlightOptions, MissionRequest, PlanningWorlds, compile_mission
from arrt_mav.compiler import planning_worlds as _planning_worlds
from arrt_mav.flown_route import FlownRoute, NoRoomError
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path
from arrt_mav.world import Box, Mission, Vehicle, World, check_free_endpoint

# A tiny problem solved once, untimed, before the real ones: the first call of a compiled
# (numba) planner loads its kernels (~0.4 s), which is not planning time.
_WARM_UP = Problem(World((0, 0, 0), (10, 10, 10), (Box("warm-up", (4, 4, 0), (6, 6, 10)),)), (1, 5, 5), (9, 5, 5))


__all__ = ["FlightOptions", "VehiclePlan", "plan_drawn_mission", "plan_mission", "plan_vehicle", "vehicle_seeds",
           "with_clearance"]


@dataclass(frozen=True)
class VehiclePlan:
    vehicle: Vehicle
    result: PlanResult  # the planner's result for the route from the takeoff point (or the start)
    flown: FlownRoute | None = None  # None when the route could not be built
    reason: str = ""  # why there is no route, one line
    compiled: CheckedMission | None = None  # the checked mission (items, corner fits, budget); None with flown

    @property
    def ok(self) -> bool:
        return self.flown is not None


def vehicle_seeds(seed: int, count: int) -> list[np.random.SeedSequence]:
    """One independent seed per vehicle, stable for a given mission seed."""
    return np.random.SeedSequence(seed).spawn(count)


def with_clearance(mission: Mission, clearance_m: float) -> Mission:
    """The mission with another clearance; start and goal are re-checked against it."""
    if not clearance_m >= 0:
        raise ValueError(f"--clearance: must be >= 0 m, got {clearance_m}")
    world = mission.world.with_clearance(clearance_m)
    for index, vehicle in enumerate(mission.vehicles):
        check_free_endpoint(world, vehicle.start_m, f"vehicles[{index}].start", mission.source)
        check_free_endpoint(world, vehicle.goal_m, f"vehicles[{index}].goal", mission.source)
    return replace(mission, world=world)


def _leg_planner(planner, settings: PlannerSettings, rng: np.random.Generator, results: list[PlanResult]):
    def plan_leg(world: World, a_m: np.ndarray, b_m: np.ndarray, _leg: int) -> PlanResult:
        results.append(planner.solve(Problem(world, a_m, b_m), settings, rng))
        return results[-1]

    return plan_leg


def plan_vehicle(mission: Mission, vehicle: Vehicle, planner, settings: PlannerSettings,
                 seed: np.random.SeedSequence, flight: FlightOptions = FlightOptions(),
                 worlds: PlanningWorlds | None = None) -> VehiclePlan:
    """One vehicle compiled from its start to its goal (`worlds`: the mission's inflated worlds, to reuse)."""
    results: list[PlanResult] = []
    request = MissionRequest(vehicle.start_m, (vehicle.goal_m,), mission.origin, flight)
    try:
        compiled = compile_mission(request, worlds or mission.world, _leg_planner(planner, settings,
                                                                                   np.random.default_rng(seed), results))
    except NoRoomError as exc:
        # keep the planner's time and convergence; `ok` is False all the same
        return VehiclePlan(vehicle, results[-1] if results else no_path(), None, exc.reason)
    return VehiclePlan(vehicle, compiled.flown.legs[0], compiled.flown, compiled=compiled)


def plan_mission(
    mission: Mission,
    algorithm: str,
    settings: PlannerSettings,
    seed: int = 0,
    vehicle_ids: list[str] | None = None,
    flight: FlightOptions = FlightOptions(),
) -> list[VehiclePlan]:
    """Each vehicle gets the seed of its place in the mission, so it plans the same alone or with the others."""
    planner = registry.get(algorithm)
    planner.solve(_WARM_UP, PlannerSettings(population=4, iterations=2, stations=2), np.random.default_rng(0))
    seeds = vehicle_seeds(seed, len(mission.vehicles))
    worlds = _planning_worlds(mission.world, flight)  # built once for every vehicle
    return [plan_vehicle(mission, vehicle, planner, settings, seq, flight, worlds)
            for vehicle, seq in zip(mission.vehicles, seeds)
            if vehicle_ids is None or vehicle.id in vehicle_ids]


def plan_drawn_mission(mission: Mission, vehicle: Vehicle, drawn, algorithm: str, settings: PlannerSettings,
                       seed: int = 0, flight: FlightOptions = FlightOptions()):
    """Plan a mission drawn in QGroundControl (`arrt_mav.qgc_plan.plan_drawn`) for one vehicle of the mission.

    Returns (VehiclePlan, PlannedDrawn or None); the vehicle keeps the seed of its place in the mission.
    """
    from arrt_mav.planners.base import path_length_m
    from arrt_mav.qgc_plan import plan_drawn

    planner = registry.get(algorithm)
    planner.solve(_WARM_UP, PlannerSettings(population=4, iterations=2, stations=2), np.random.default_rng(0))
    index = [v.id for v in mission.vehicles].index(vehicle.id)
    rng = np.random.default_rng(vehicle_seeds(seed, len(mission.vehicles))[index])
    results: list[PlanResult] = []
    try:
        planned = plan_drawn(mission, vehicle, drawn, _leg_planner(planner, settings, rng, results), flight)
    except NoRoomError as exc:
        return VehiclePlan(vehicle, results[-1] if results else no_path(), None, exc.reason), None
    route = planned.flown.planned_m
    total = PlanResult("ok", route, path_length_m(route), (), sum(r.time_s for r in results))
    return VehiclePlan(vehicle, total, planned.flown, compiled=planned.compiled), planned
