"""Plan every vehicle of a mission with a registered planner (the job behind `arrt-mav plan`).

Each vehicle's flown route (takeoff, planned legs, landing) is built and checked by
`arrt_mav.flown_route`, the same code the daemon uses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arrt_mav.flown_route import DEFAULT_TAKEOFF_ALT_M, PLANNING_MARGIN_M, FlownRoute, NoRoomError, build_flown_route
from arrt_mav.mission import EndAction
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path
from arrt_mav.world import Box, Mission, Vehicle, World, check_free_endpoint

# A tiny problem solved once, untimed, before the real ones: the first call of a compiled
# (numba) planner loads its kernels (~0.4 s), which is not planning time.
_WARM_UP = Problem(World((0, 0, 0), (10, 10, 10), (Box("warm-up", (4, 4, 0), (6, 6, 10)),)), (1, 5, 5), (9, 5, 5))


@dataclass(frozen=True)
class FlightOptions:
    """How the vehicle flies the plan: takeoff None = when the start is on the ground."""

    takeoff: bool | None = None
    takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M
    end_action: EndAction = EndAction.LAND
    planning_margin_m: float = PLANNING_MARGIN_M


@dataclass(frozen=True)
class VehiclePlan:
    vehicle: Vehicle
    result: PlanResult  # the planner's result for the route from the takeoff point (or the start)
    flown: FlownRoute | None = None  # None when the route could not be built
    reason: str = ""  # why there is no route, one line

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


def plan_vehicle(mission: Mission, vehicle: Vehicle, planner, settings: PlannerSettings,
                 seed: np.random.SeedSequence, flight: FlightOptions = FlightOptions()) -> VehiclePlan:
    rng = np.random.default_rng(seed)
    results: list[PlanResult] = []

    def plan_leg(world: World, a_m: np.ndarray, b_m: np.ndarray, _leg: int) -> PlanResult:
        results.append(planner.solve(Problem(world, a_m, b_m), settings, rng))
        return results[-1]

    try:
        flown = build_flown_route(mission.world, np.asarray(vehicle.start_m, dtype=float), [vehicle.goal_m], plan_leg,
                                  takeoff=flight.takeoff, takeoff_alt_m=flight.takeoff_alt_m,
                                  end_action=flight.end_action, planning_margin_m=flight.planning_margin_m)
    except NoRoomError as exc:
        # keep the planner's time and convergence; `ok` is False all the same
        return VehiclePlan(vehicle, results[-1] if results else no_path(), None, exc.reason)
    return VehiclePlan(vehicle, flown.legs[0], flown)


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
    return [plan_vehicle(mission, vehicle, planner, settings, seq, flight)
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

    def plan_leg(world: World, a_m: np.ndarray, b_m: np.ndarray, _leg: int) -> PlanResult:
        results.append(planner.solve(Problem(world, a_m, b_m), settings, rng))
        return results[-1]

    try:
        planned = plan_drawn(mission, vehicle, drawn, plan_leg, takeoff_alt_m=flight.takeoff_alt_m,
                             planning_margin_m=flight.planning_margin_m)
    except NoRoomError as exc:
        return VehiclePlan(vehicle, results[-1] if results else no_path(), None, exc.reason), None
    route = planned.flown.planned_m
    total = PlanResult("ok", route, path_length_m(route), (), sum(r.time_s for r in results))
    return VehiclePlan(vehicle, total, planned.flown), planned
