"""Prioritised deconfliction: delays first, re-planning where waiting cannot help, a named failure otherwise."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from arrt_mav.fleet.config import fleet_from_mission
from arrt_mav.fleet.conflicts import find_conflicts
from arrt_mav.fleet.resolve import FleetConflictError, FleetSettings, FleetVehicle, deconflict, independent_routes, plan_fleet
from arrt_mav.fleet.route_planners import registry_planner
from arrt_mav.fleet.timing import SpeedModel, schedule
from arrt_mav.planners.base import PlannerSettings
from arrt_mav.world import World, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
OPEN = World((0, 0, 0), (100, 100, 40))


def straight(world, start_m, goal_m):
    return np.array([start_m, goal_m], dtype=float)


def _fleet(name):
    mission = load_mission(MISSIONS / name)
    settings, vehicles = fleet_from_mission(mission, yaml.safe_load((MISSIONS / name).read_text()))
    return mission, settings, vehicles


def _independent_conflicts(plan):
    s = plan.settings
    return find_conflicts([o.independent for o in plan.outcomes], s.separation_m, s.time_margin_s)


@pytest.mark.parametrize("name", ["paper-small.yaml", "paper-crowded.yaml"])
def test_the_paper_maps_planned_together_keep_the_separation(name):
    mission, settings, vehicles = _fleet(name)
    plan = plan_fleet(mission.world, vehicles, registry_planner("adapted-rrt-exgwo", PlannerSettings()), settings)
    assert plan.min_separation_m >= settings.separation_m
    pairs = {frozenset((c.vehicle_a, c.vehicle_b)) for c in _independent_conflicts(plan)}
    assert pairs, "planned alone, some vehicles meet"
    if name == "paper-small.yaml":
        assert frozenset(("uav1", "uav3")) in pairs  # the crossing pair
    assert sum(plan.resolved_by().values()) >= 1
    assert find_conflicts([o.route for o in plan.outcomes], settings.separation_m, settings.time_margin_s) == []


def test_a_plaza_of_twelve_crossing_the_centre_is_deconflicted():
    mission, settings, vehicles = _fleet("plaza-12.yaml")
    plan = plan_fleet(mission.world, vehicles, registry_planner("visibility", PlannerSettings()), settings)
    assert len(plan.outcomes) == 12
    assert len(_independent_conflicts(plan)) >= 11  # alone, nearly every pair meets at the centre
    assert plan.min_separation_m >= settings.separation_m
    assert plan.makespan_s > plan.independent_makespan_s
    assert plan.outcomes[0].method == "none" and plan.outcomes[0].delay_s == 0.0


def test_head_on_in_a_corridor_one_waits_or_goes_around():
    mission, settings, vehicles = _fleet("corridor-headon.yaml")
    plan = plan_fleet(mission.world, vehicles, registry_planner("visibility", PlannerSettings()), settings)
    assert _independent_conflicts(plan), "alone, they meet in the corridor"
    first, second = sorted(plan.outcomes, key=lambda o: o.method != "none")  # the planner picks who goes first
    assert first.method == "none"
    assert second.method in ("delay", "replan") and (second.delay_s > 0 or second.replans > 0)
    assert plan.min_separation_m >= settings.separation_m


def test_two_vehicles_sharing_a_goal_fail_naming_the_pair():
    vehicles = [
        FleetVehicle("a", (10, 10, 0), (50, 50, 10)),
        FleetVehicle("b", (90, 10, 0), (50, 50, 10)),
    ]
    with pytest.raises(FleetConflictError) as caught:
        plan_fleet(OPEN, vehicles, straight)
    err = caught.value
    assert {err.vehicle_a, err.vehicle_b} == {"a", "b"}
    assert err.point_m == pytest.approx((50, 50, 10))
    assert "a and b cannot be kept apart near (50.0, 50.0, 10.0) m" in str(err)


def test_a_vehicle_hovering_for_ever_in_the_way_is_flown_around():
    # a (first by priority) ends hovering at the centre; b's straight route crosses it just after: no wait can help
    vehicles = [
        FleetVehicle("a", (10, 50, 10), (50, 50, 10), priority=1),
        FleetVehicle("b", (50, 5, 10), (50, 95, 10)),
    ]
    planner = registry_planner("visibility", PlannerSettings())
    plan = plan_fleet(OPEN, vehicles, planner)
    a, b = plan.outcomes
    assert b.method == "replan" and b.replans >= 1
    assert plan.min_separation_m >= 5.0
    assert len(b.route.points_m) > 2  # no longer the straight line: it bends around a's space


def test_the_priority_key_decides_who_waits():
    a = FleetVehicle("a", (0, 50, 10), (100, 50, 10))
    b = FleetVehicle("b", (50, 0, 10), (50, 100, 10))
    first = plan_fleet(OPEN, [a, b], straight)
    assert first.outcomes[0].delay_s == 0 and first.outcomes[1].delay_s > 0
    b_first = plan_fleet(OPEN, [a, FleetVehicle("b", b.start_m, b.goal_m, priority=1)], straight)
    assert b_first.outcomes[1].delay_s == 0 and b_first.outcomes[0].delay_s > 0


def test_delays_wait_on_the_ground_when_that_is_clear():
    def climb_and_cross(world, start_m, goal_m):
        return np.array([start_m, np.add(start_m, (0, 0, 10)), np.add(goal_m, (0, 0, 10)), goal_m], dtype=float)

    vehicles = [FleetVehicle("a", (0, 50, 0), (100, 50, 0)), FleetVehicle("b", (50, 0, 0), (50, 100, 0))]
    plan = plan_fleet(OPEN, vehicles, climb_and_cross)
    b = plan.outcomes[1]
    assert b.method == "delay"
    [(index, seconds)] = b.route.holds()
    assert index == 0 and seconds == pytest.approx(b.delay_s)  # a later start, not a hover
    assert plan.min_separation_m >= 5.0


def test_the_delay_found_is_the_smallest_that_clears():
    # b crosses a's path at right angles: the delay found leaves exactly the separation
    a = FleetVehicle("a", (0, 50, 10), (100, 50, 10))
    b = FleetVehicle("b", (50, 0, 10), (50, 100, 10))
    settings = FleetSettings(separation_m=5.0, time_margin_s=1.0)
    plan = plan_fleet(OPEN, [a, b], straight, settings)
    assert plan.min_separation_m == pytest.approx(5.0, abs=1e-3)
    less = schedule("b", np.array([b.start_m, b.goal_m], dtype=float), SpeedModel(), 0.0, np.array([plan.outcomes[1].delay_s - 0.05, 0]))
    assert find_conflicts([plan.outcomes[0].route, less], 5.0, 1.0)


def test_routes_already_apart_are_left_alone():
    vehicles = [FleetVehicle("a", (10, 10, 10), (90, 10, 10)), FleetVehicle("b", (10, 90, 10), (90, 90, 10))]
    plan = deconflict(OPEN, vehicles, independent_routes(OPEN, vehicles, straight), straight)
    assert [o.method for o in plan.outcomes] == ["none", "none"]
    assert plan.total_delay_s == 0 and plan.makespan_s == plan.independent_makespan_s
    assert plan.min_separation_m == pytest.approx(80.0)


def test_a_start_within_the_separation_of_another_is_refused_up_front():
    vehicles = [FleetVehicle("a", (10, 10, 0), (90, 10, 0)), FleetVehicle("b", (12, 10, 0), (90, 90, 0))]
    with pytest.raises(FleetConflictError, match="a's start and b's start are 2.00 m apart"):
        plan_fleet(OPEN, vehicles, straight)


@st.composite
def _open_fleets(draw):
    n = draw(st.integers(2, 6))
    rng = np.random.default_rng(draw(st.integers(0, 10_000)))
    ends = []
    while len(ends) < 2 * n:  # endpoints on the ground, 8 m apart
        p = np.array([*rng.uniform(0, 100, 2), 0.0])
        if all(np.linalg.norm(p - q) >= 8.0 for q in ends):
            ends.append(p)
    vehicles = [
        FleetVehicle(f"v{i}", tuple(ends[2 * i]), tuple(ends[2 * i + 1]), SpeedModel(draw(st.floats(2, 8)), 2.0), draw(st.floats(0, 10)))
        for i in range(n)
    ]
    return vehicles, draw(st.sampled_from([0.0, 1.0, 2.0]))


def _climb_cross_land(world, start_m, goal_m):
    cruise = np.array([0, 0, 10.0])
    return np.array([start_m, start_m + cruise, goal_m + cruise, goal_m], dtype=float)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(_open_fleets())
def test_random_fleets_end_separated_or_fail_naming_a_pair(case):
    vehicles, margin_s = case
    try:
        plan = plan_fleet(OPEN, vehicles, _climb_cross_land, FleetSettings(time_margin_s=margin_s))
    except FleetConflictError as exc:  # a pair that cannot be kept apart, named
        assert {exc.vehicle_a, exc.vehicle_b} <= {v.id for v in vehicles}
        return
    routes = [o.route for o in plan.outcomes]
    assert plan.min_separation_m >= 5.0
    assert find_conflicts(routes, 5.0, margin_s) == []
    for o, v in zip(plan.outcomes, vehicles):
        assert o.route.start_time_s >= v.start_time_s and o.delay_s >= 0
