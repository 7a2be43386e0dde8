"""A planned mission's vehicles flown together: what `arrt-mav plan` does with several vehicles.

The vehicles are planned alone first (arrt_mav.planning, each one's flown route built and checked by
arrt_mav.flown_route); `fleet_for_mission` then times every flown route and, unless independent,
deconflicts them (arrt_mav.fleet.resolve), re-planning a vehicle's flown route with the same
planner, seed and flight options when holds cannot help. A vehicle without a route takes no part.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from arrt_mav.fleet.config import fleet_from_mission
from arrt_mav.fleet.conflicts import Approach, min_separation
from arrt_mav.fleet.resolve import FleetPlan, FleetSettings, FleetVehicle, NoRouteError, deconflict
from arrt_mav.fleet.timing import TimedRoute, distinct_points, schedule
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings
from arrt_mav.planning import FlightOptions, VehiclePlan, plan_vehicle, vehicle_seeds
from arrt_mav.world import Mission, Vehicle, World

Replanner = Callable[[Mission, Vehicle], VehiclePlan]
"""replan(mission with a world that holds the others' space, vehicle) -> that vehicle planned again."""


@dataclass(frozen=True)
class MissionFleet:
    settings: FleetSettings
    vehicles: dict[str, FleetVehicle]  # the vehicles with a route, by id
    routes: dict[str, TimedRoute]  # what each flies and when (its own schedule when independent)
    plans: list[VehiclePlan]  # the mission's plans, re-planned flown routes in place
    closest: Approach | None  # the closest approach of any two, margin applied
    deconflicted: FleetPlan | None  # None when planned independently
    standing: tuple[str, ...] = ()  # vehicles that failed to plan: obstacles at their starts for the others

    @property
    def min_separation_m(self) -> float | None:
        return self.closest.distance_m if self.closest else None

    @property
    def makespan_s(self) -> float | None:
        return max((r.end_time_s for r in self.routes.values()), default=None)


def replanner(mission: Mission, algorithm: str, settings: PlannerSettings, seed: int, flight: FlightOptions) -> Replanner:
    """Re-plan a vehicle as `plan_mission` planned it: same planner, settings, own seed, flight options."""
    planner = registry.get(algorithm)
    seeds = dict(zip((v.id for v in mission.vehicles), vehicle_seeds(seed, len(mission.vehicles))))

    def replan(in_world: Mission, vehicle: Vehicle) -> VehiclePlan:
        return plan_vehicle(in_world, vehicle, planner, settings, seeds[vehicle.id], flight)

    return replan


def mission_data(mission: Mission) -> dict:
    """The mission file's YAML as load_mission read it (the fleet keys are read from it); {} for a
    mission not from a file."""
    data = mission.document
    return dict(data) if isinstance(data, dict) else {}


def fleet_for_mission(
    mission: Mission, plans: list[VehiclePlan], replan: Replanner, *, independent: bool = False, volumes: bool = False,
    hold_after_takeoff: bool = False,
) -> MissionFleet:
    """Time (and unless independent, deconflict) the planned vehicles. Raises FleetConflictError."""
    settings, all_vehicles = fleet_from_mission(mission, mission_data(mission))
    settings = replace(settings, volumes=volumes, hold_after_takeoff=hold_after_takeoff)
    by_id = {v.id: v for v in all_vehicles}
    flying = [p for p in plans if p.ok]
    vehicles = [by_id[p.vehicle.id] for p in flying]
    routes_m = [distinct_points(p.flown.points_m) for p in flying]
    # a vehicle that failed to plan stays where it is: the others keep away from it
    standing = [(p.vehicle.id, tuple(float(c) for c in p.vehicle.start_m)) for p in plans if not p.ok]
    if independent or not flying or len(flying) + len(standing) < 2:
        timed = {v.id: schedule(v.id, r, v.speed, v.start_time_s) for v, r in zip(vehicles, routes_m)}
        closest = min_separation(list(timed.values()), settings.time_margin_s)
        return MissionFleet(settings, {v.id: v for v in vehicles}, timed, plans, closest, None)

    replanned: dict[str, list[VehiclePlan]] = {}  # every re-plan made (orders tried, detours not taken)
    mission_vehicle = {p.vehicle.id: p.vehicle for p in flying}
    by_start = {tuple(np.round(v.start_m, 6)): v.id for v in vehicles}

    def plan_route(world: World, start_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
        vid = by_start[tuple(np.round(start_m, 6))]
        again = replan(replace(mission, world=world), mission_vehicle[vid])
        if not again.ok:
            raise NoRouteError(again.reason)
        replanned.setdefault(vid, []).append(again)
        return again.flown.points_m

    fleet = deconflict(mission.world, vehicles, routes_m, plan_route, settings, standing)
    method = {o.vehicle_id: o.method for o in fleet.outcomes}
    routes = {o.vehicle_id: distinct_points(o.route.points_m) for o in fleet.outcomes}

    def flown(plan: VehiclePlan) -> VehiclePlan:
        """The plan whose route the fleet flies (the original, or the re-plan it chose)."""
        if not plan.ok or method[plan.vehicle.id] != "replan":
            return plan
        route = routes[plan.vehicle.id]
        for again in reversed(replanned[plan.vehicle.id]):
            points = distinct_points(again.flown.points_m)
            if points.shape == route.shape and np.allclose(points, route):
                return again
        raise RuntimeError(f"{plan.vehicle.id}: the fleet flies a route no re-plan made")

    new_plans = [flown(p) for p in plans]
    timed = {o.vehicle_id: o.route for o in fleet.outcomes}
    return MissionFleet(settings, {v.id: v for v in vehicles}, timed, new_plans, fleet.closest, fleet, tuple(i for i, _ in standing))


def fleet_vehicle_json(fleet: MissionFleet, vehicle_id: str) -> dict:
    """The fleet keys of one vehicle's --json entry: launch_time_s (when to start its mission),
    flown (holds as repeated points), times_s, and the timing tube early_s / late_s."""
    route = fleet.routes.get(vehicle_id)
    if route is None:
        return {"times_s": []}
    from arrt_mav.fleet.mission_items import departure_time_s

    return {
        "launch_time_s": round(departure_time_s(route), 6),
        "flown": [[float(c) for c in p] for p in route.points_m],
        "times_s": [round(float(t), 6) for t in route.times_s],
        "early_s": [round(float(t), 6) for t in route.early_s],
        "late_s": [round(float(t), 6) for t in route.late_s],
    }


def _against_bound(plan: FleetPlan | None) -> dict:
    """The schedule against the independent bound (each vehicle flying its own route at once)."""
    if plan is None:
        return {}
    return {
        "makespan_s": round(plan.makespan_s, 6),
        "makespan_bound_s": round(plan.independent_makespan_s, 6),
        "arrivals_sum_s": round(plan.arrivals_sum_s, 6),
        "arrivals_sum_bound_s": round(plan.independent_arrivals_sum_s, 6),
    }


def fleet_json(fleet: MissionFleet) -> dict:
    """The fleet keys of the top level of --json: min_separation_m, makespan_s, and "fleet" with
    the settings and per vehicle the delay added and what resolved it."""
    closest = fleet.closest
    vehicles = {}
    if fleet.deconflicted is not None:
        vehicles = {
            o.vehicle_id: {"delay_s": round(o.delay_s, 6), "resolved_by": o.method, "conflicts": o.conflicts, "replans": o.replans}
            for o in fleet.deconflicted.outcomes
        }
    return {
        "min_separation_m": None if closest is None else round(closest.distance_m, 6),
        "makespan_s": None if fleet.makespan_s is None else round(fleet.makespan_s, 6),
        "fleet": {
            **_against_bound(fleet.deconflicted),
            "separation_m": fleet.settings.separation_m,
            "time_margin_s": fleet.settings.time_margin_s,
            "independent": fleet.deconflicted is None,
            "closest_pair": None if closest is None else [closest.vehicle_a, closest.vehicle_b],
            "standing": list(fleet.standing),
            "closest_point_m": None if closest is None else [round(c, 4) for c in closest.midpoint_m],
            "vehicles": vehicles,
        },
    }
