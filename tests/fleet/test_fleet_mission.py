"""A mission file's vehicles planned with their flown routes (takeoff, legs, landing) and flown together."""

from pathlib import Path

import numpy as np
import pytest

from arrt_mav.fleet.conflicts import find_conflicts
from arrt_mav.fleet.mission_fleet import fleet_for_mission, fleet_json, fleet_vehicle_json, replanner
from arrt_mav.fleet.resolve import FleetConflictError, FleetSettings, FleetVehicle, plan_fleet
from arrt_mav.planners.base import PlannerSettings
from arrt_mav.planning import FlightOptions, plan_mission
from arrt_mav.world import World, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _fleet(name, independent=False, algorithm="adapted-rrt-exgwo"):
    mission = load_mission(MISSIONS / name)
    settings = PlannerSettings(population=mission.planner.population, iterations=mission.planner.iterations, stations=mission.planner.stations)
    plans = plan_mission(mission, algorithm, settings, 0)
    return mission, plans, fleet_for_mission(mission, plans, replanner(mission, algorithm, settings, 0, FlightOptions()), independent=independent)


def test_flown_routes_with_takeoff_and_landing_are_deconflicted_on_the_small_map():
    mission, plans, fleet = _fleet("paper-small.yaml")
    alone = fleet_for_mission(mission, plans, None, independent=True)
    assert alone.min_separation_m < 5.0  # planned alone, uav1 and uav3 meet
    assert fleet.min_separation_m >= 5.0
    routes = list(fleet.routes.values())
    assert find_conflicts(routes, 5.0, 2.0) == []
    for plan in fleet.plans:
        route = fleet.routes[plan.vehicle.id]
        # the timed route flies the flown route: start on the ground, takeoff, ..., landing below the goal
        assert np.allclose(route.points_m[0], plan.flown.points_m[0]) and np.allclose(route.points_m[-1], plan.flown.points_m[-1])
        entry = fleet_vehicle_json(fleet, plan.vehicle.id)
        assert len(entry["flown"]) == len(entry["times_s"]) == len(route.points_m)
    top = fleet_json(fleet)
    assert top["min_separation_m"] >= top["fleet"]["separation_m"] == 5.0 and top["makespan_s"] > 0
    assert not top["fleet"]["independent"]
    assert {v["resolved_by"] for v in top["fleet"]["vehicles"].values()} <= {"none", "delay", "replan"}


def test_independent_keeps_each_vehicle_alone_and_reports_how_close_they_come():
    _, plans, fleet = _fleet("paper-small.yaml", independent=True)
    assert fleet.deconflicted is None
    assert [p.flown.points_m.tolist() for p in fleet.plans] == [p.flown.points_m.tolist() for p in plans]
    assert fleet_json(fleet)["min_separation_m"] < 5.0 and fleet_json(fleet)["fleet"]["independent"]
    assert fleet_json(fleet)["fleet"]["vehicles"] == {}


def test_head_on_corridor_mission_waits_or_goes_around():
    _, _, fleet = _fleet("corridor-headon.yaml")
    east = next(o for o in fleet.deconflicted.outcomes if o.vehicle_id == "east")
    assert east.method in ("delay", "replan")
    assert fleet.min_separation_m >= 5.0


def _straight(world, s, g):
    return np.array([s, g], dtype=float)


def test_a_vehicle_that_cannot_be_flown_around_fails_naming_the_pair():
    # a (first by priority) ends hovering where b must pass, and b may not re-plan
    vehicles = [FleetVehicle("a", (10, 50, 10), (50, 50, 10), priority=1), FleetVehicle("b", (50, 5, 10), (50, 95, 10))]
    with pytest.raises(FleetConflictError) as caught:
        plan_fleet(World((0, 0, 0), (100, 100, 40)), vehicles, _straight, FleetSettings(max_replans=0))
    assert (caught.value.vehicle_a, caught.value.vehicle_b) == ("b", "a")
    assert "stands there from then on" in str(caught.value)


def test_among_equal_priorities_the_blocked_vehicle_goes_first():
    # the same two with equal priority: b passes before a arrives to hover there
    vehicles = [FleetVehicle("a", (10, 50, 10), (50, 50, 10)), FleetVehicle("b", (50, 5, 10), (50, 95, 10))]
    plan = plan_fleet(World((0, 0, 0), (100, 100, 40)), vehicles, _straight, FleetSettings(max_replans=0))
    a, b = plan.outcomes
    assert b.delay_s == 0 and b.method == "none" and a.method == "delay"
    assert plan.min_separation_m >= 5.0


@pytest.mark.parametrize(
    "top, vehicle, message",
    [
        ({"separation_m": 0}, {}, "separation_m: must be > 0"),
        ({"time_margin_s": -1}, {}, "time_margin_s: must be >= 0"),
        ({}, {"speed_mps": "fast"}, r"vehicles\[0\].speed_mps: expected a finite number"),
        ({}, {"climb_mps": 0}, r"vehicles\[0\].climb_mps: must be > 0"),
        ({}, {"start_time_s": -5}, r"vehicles\[0\].start_time_s: must be >= 0"),
        ({}, {"priority": True}, r"vehicles\[0\].priority: expected a number"),
    ],
)
def test_fleet_keys_are_checked_with_the_file_and_field(tmp_path, top, vehicle, message):
    from arrt_mav.fleet.config import fleet_from_mission
    from arrt_mav.world import MissionError, parse_mission

    data = {"name": "t", "bounds": {"min": [0, 0, 0], "max": [10, 10, 10]},
            "vehicles": [{"id": "a", "start": [1, 1, 0], "goal": [9, 9, 5], **vehicle}], **top}
    mission = parse_mission(data, "t.yaml", tmp_path)
    with pytest.raises(MissionError, match=f"t.yaml: {message}"):
        fleet_from_mission(mission, data)


def test_fleet_keys_reach_the_vehicles():
    from arrt_mav.fleet.config import fleet_from_mission
    from arrt_mav.world import parse_mission

    data = {"name": "t", "bounds": {"min": [0, 0, 0], "max": [10, 10, 10]}, "separation_m": 3, "time_margin_s": 0.5,
            "vehicles": [{"id": "a", "start": [1, 1, 0], "goal": [9, 9, 5], "speed_mps": 8, "climb_mps": 3, "start_time_s": 4, "priority": 2},
                         {"id": "b", "start": [1, 9, 0], "goal": [9, 1, 5]}]}
    settings, (a, b) = fleet_from_mission(parse_mission(data, "t.yaml", Path(".")), data)
    assert (settings.separation_m, settings.time_margin_s) == (3.0, 0.5)
    assert (a.speed.speed_mps, a.speed.climb_mps, a.start_time_s, a.priority) == (8.0, 3.0, 4.0, 2.0)
    assert (b.speed.speed_mps, b.speed.climb_mps, b.start_time_s, b.priority) == (5.0, 2.0, 0.0, 0.0)


def test_a_vehicle_that_failed_to_plan_is_an_obstacle_where_it_stands():
    from arrt_mav.fleet.resolve import deconflict
    from arrt_mav.fleet.route_planners import registry_planner
    from arrt_mav.fleet.timing import TimedRoute

    world = World((0, 0, 0), (100, 100, 40))
    b = FleetVehicle("b", (50, 5, 10), (50, 95, 10))
    plan_route = registry_planner("adapted-rrt-exgwo", PlannerSettings(), 0)
    dead = (50.0, 50.0, 10.0)
    plan = deconflict(world, [b], [_straight(world, b.start_m, b.goal_m)], plan_route, FleetSettings(), standing=[("dead", dead)])
    (outcome,) = plan.outcomes
    assert outcome.method == "replan"
    stand = TimedRoute("dead", np.array([dead]), np.zeros(1))
    assert find_conflicts([outcome.route, stand], 5.0, 2.0) == []
    assert plan.min_separation_m >= 5.0
    # standing on another's goal: nothing can keep them apart, said at once with both names
    with pytest.raises(FleetConflictError, match="b's end and dead's start are 2.00 m apart"):
        deconflict(world, [b], [_straight(world, b.start_m, b.goal_m)], plan_route, FleetSettings(), standing=[("dead", (50, 97, 10))])


def test_endpoints_in_the_volumes_geometry_are_apart_on_every_axis():
    from arrt_mav.fleet.resolve import check_endpoints

    # 4 m apart in x and 4 m in y: 5.66 m in a straight line, but the volumes (boxes) meet
    check_endpoints(["a", "b"], [(0, 0, 0), (4, 4, 0)], [(50, 0, 0), (50, 20, 0)], 5.0)
    with pytest.raises(FleetConflictError, match="a's start and b's start are 4.00 m apart on every axis"):
        check_endpoints(["a", "b"], [(0, 0, 0), (4, 4, 0)], [(50, 0, 0), (50, 20, 0)], 5.0, boxes=True)


def test_ground_unresolved_keeps_a_vehicle_that_cannot_be_kept_apart_at_its_start_and_names_it():
    vehicles = [FleetVehicle("a", (10, 50, 10), (50, 50, 10), priority=1), FleetVehicle("b", (50, 5, 10), (50, 95, 10)),
                FleetVehicle("c", (90, 90, 10), (90, 10, 10))]
    plan = plan_fleet(World((0, 0, 0), (100, 100, 40)), vehicles, _straight, FleetSettings(max_replans=0, ground_unresolved=True))
    assert [o.vehicle_id for o in plan.outcomes] == ["a", "c"]
    [(vid, why)] = plan.grounded
    assert vid == "b" and "b and a cannot be kept apart" in why
    assert plan.min_separation_m >= 5.0  # b standing at its start counts too
