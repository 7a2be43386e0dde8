"""The flight simulator: exported mission items flown with acceleration, corner speeds, speed error and holds."""

import math

import numpy as np
import pytest

from dataclasses import replace

from arrt_mav.fleet.mission_items import CMD_NAV_DELAY, CMD_NAV_LOITER_TIME, departure_time_s, route_items
from arrt_mav.fleet.simulate import ARDUPILOT, PX4, VehicleDynamics, fly_items, speed_factors
from arrt_mav.fleet.timing import SpeedModel, schedule
from arrt_mav.mission import CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, EndAction, ItemOptions, stations_to_items
from arrt_mav.world import PX4_SITL_HOME

HOME = PX4_SITL_HOME


def _fly(stations, options=ItemOptions(takeoff=False, end_action=EndAction.NONE), **kw):
    items = stations_to_items(np.array(stations, float), HOME, options)
    return fly_items("a", items, HOME, stations[0], **kw)


def test_a_straight_leg_from_rest_to_rest_takes_the_trapezoid_time():
    # 100 m at 5 m/s with 2.5 m/s^2: 2 s up, 2 s down (10 m), 90 m cruising: 20 s + 2 s
    flight = _fly([[0, 0, 10], [100, 0, 10]], dynamics=VehicleDynamics(accel_mps2=2.5, cruise_mps=5.0))
    assert flight.route.end_time_s == pytest.approx(22.0, abs=0.005)
    mid = flight.route.positions_at(np.array([11.0]))[0]
    assert mid[0] == pytest.approx(5.0 + 5.0 * 9.0, abs=0.02)  # 5 m accelerating, then 9 s at 5 m/s


def test_speed_error_scales_every_speed():
    slow = _fly([[0, 0, 10], [100, 0, 10]], dynamics=VehicleDynamics(accel_mps2=2.5, cruise_mps=5.0, speed_factor=0.9))
    v = 4.5
    assert slow.route.end_time_s == pytest.approx((100 - v * v / 2.5) / v + 2 * v / 2.5, abs=0.005)


def test_a_corner_is_passed_at_the_speed_the_acceptance_radius_allows():
    # 90 degrees, R = 1 m, a = 2.5: sqrt(2.5 * 1 / tan(45 deg)) = 1.58 m/s at the corner
    stations = [[0, 0, 10], [50, 0, 10], [50, 50, 10]]
    flight = _fly(stations, ItemOptions(takeoff=False, end_action=EndAction.NONE, acceptance_radius_m=1.0),
                  dynamics=VehicleDynamics(accel_mps2=2.5, cruise_mps=5.0))
    corner = math.sqrt(2.5)
    one_leg = lambda v0, v1: (50 - (25 - v0 ** 2) / 5 - (25 - v1 ** 2) / 5) / 5 + (5 - v0) / 2.5 + (5 - v1) / 2.5  # noqa: E731
    assert flight.route.end_time_s == pytest.approx(one_leg(0, corner) + one_leg(corner, 0), abs=0.005)
    # ArduPilot ignores param2 and takes WPNAV_RADIUS (2 m): a faster corner
    ardu = _fly(stations, ItemOptions(takeoff=False, end_action=EndAction.NONE, acceptance_radius_m=1.0),
                dynamics=VehicleDynamics(accel_mps2=2.5, cruise_mps=5.0), profile=ARDUPILOT)
    assert ardu.route.end_time_s < flight.route.end_time_s


def test_the_flight_stays_on_the_legs():
    stations = [[0, 0, 10], [30, 0, 10], [30, 40, 20], [0, 40, 20]]
    flight = _fly(stations, dynamics=VehicleDynamics(accel_mps2=2.0, cruise_mps=6.0))
    samples = flight.route.positions_at(np.linspace(0, flight.route.end_time_s, 500))
    legs = np.array(stations, float)
    a, b = legs[:-1], legs[1:]
    t = np.clip(np.einsum("pij,ij->pi", samples[:, None] - a[None], b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    off = np.linalg.norm(samples[:, None] - (a[None] + t[..., None] * (b - a)[None]), axis=2).min(axis=1)
    assert off.max() < 0.02
    assert np.allclose(flight.route.points_m[-1], legs[-1], atol=0.02)


def test_a_wait_at_the_start_is_a_launch_time_and_a_wait_in_the_air_a_loiter():
    flown = np.array([[0, 0, 0], [0, 0, 5], [40, 0, 5], [40, 0, 0.0]])
    timed = schedule("a", flown, SpeedModel(5.0, 2.0), 3.0, np.array([9.0, 0, 6.0, 0]))
    items = route_items(timed, HOME, 5.0)
    assert departure_time_s(timed) == 12.0 and items[0].command == CMD_NAV_TAKEOFF
    assert CMD_NAV_LOITER_TIME in [i.command for i in items] and items[-1].command == CMD_NAV_LAND
    exact = fly_items("a", items, HOME, flown[0], launch_time_s=12.0,
                      dynamics=VehicleDynamics(accel_mps2=1e6, cruise_mps=5.0, climb_mps=2.0))
    # with (almost) no acceleration limit the flight is the schedule
    t = np.linspace(0, timed.end_time_s + 5, 400)
    assert np.abs(exact.route.positions_at(t) - timed.positions_at(t)).max() < 0.05
    assert exact.problems == ()


def test_an_armed_wait_on_the_ground_longer_than_the_autopilot_allows_is_a_problem():
    items = stations_to_items(np.array([[0, 0, 0], [20, 0, 5.0]]), HOME, ItemOptions(takeoff=True, takeoff_alt_m=5.0))
    delay = replace(items[0], command=CMD_NAV_DELAY, param1=12.0, param2=-1, param3=-1, param4=-1)
    flight = fly_items("a", [delay, *items], HOME, [0, 0, 0])
    assert len(flight.problems) == 1 and "12.0 s armed on the ground" in flight.problems[0] and "px4" in flight.problems[0]
    assert fly_items("a", [replace(delay, param1=8.0), *items], HOME, [0, 0, 0]).problems == ()


def test_landing_descends_at_the_climb_speed_and_takeoff_climbs_vertically():
    stations = np.array([[0, 0, 0], [20, 0, 8]])
    items = stations_to_items(stations, HOME, ItemOptions(takeoff=True, takeoff_alt_m=8.0))
    assert [i.command for i in items] == [CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, CMD_NAV_LAND]
    flight = fly_items("a", items, HOME, stations[0], dynamics=VehicleDynamics(accel_mps2=1e6, climb_mps=2.0, cruise_mps=5.0))
    assert flight.route.end_time_s == pytest.approx(4.0 + 4.0 + 4.0, abs=1e-3)
    assert flight.problems == ()


def test_speed_factors_are_seeded_and_within_the_bound():
    a = speed_factors(np.random.default_rng(3), 200, 0.1)
    assert np.array_equal(a, speed_factors(np.random.default_rng(3), 200, 0.1))
    assert a.min() >= 0.9 - 1e-12 and a.max() <= 1.1 + 1e-12
    assert np.isclose(a, 0.9).any() and np.isclose(a, 1.1).any()


# ---------------------------------------------------------------- deconflicted plans, flown

from arrt_mav.fleet.conflicts import min_separation  # noqa: E402
from arrt_mav.fleet.resolve import FleetSettings, deconflict, independent_routes  # noqa: E402
from arrt_mav.fleet.route_planners import flown_route_planner  # noqa: E402
from arrt_mav.fleet.scenarios import scenario  # noqa: E402
from arrt_mav.fleet.simulate import fly_fleet  # noqa: E402
from arrt_mav.planners.base import PlannerSettings  # noqa: E402


def _flown_min_separation_m(name: str, n: int, tube: bool, draws: int = 4) -> tuple[float, float]:
    """(planned, worst flown) minimum separation: the plan flown at a = 2 m/s^2 with speed errors
    within +-10 % and launches within +-time_margin_s, `draws` seeded draws."""
    sc = scenario(name, 0, n, tube=tube)
    plan_route = flown_route_planner("adapted-rrt-exgwo", PlannerSettings(), 0)
    settings = FleetSettings()
    plan = deconflict(sc.world, sc.vehicles, independent_routes(sc.world, sc.vehicles, plan_route), plan_route, settings)
    routes = [o.route for o in plan.outcomes]
    worst = np.inf
    for seed in range(draws):
        rng = np.random.default_rng([7, seed])
        factors = speed_factors(rng, n, 0.1)
        late = rng.uniform(-settings.time_margin_s, settings.time_margin_s, n)
        flights = fly_fleet(routes, [v.speed.speed_mps for v in sc.vehicles], [v.speed.climb_mps for v in sc.vehicles], HOME,
                            speed_factor=factors, accel_mps2=2.0, launch_offsets_s=late)
        assert all(f.problems == () for f in flights)  # no armed wait on the ground
        worst = min(worst, min_separation([f.route for f in flights], 0.0).distance_m)
    return plan.min_separation_m, worst


@pytest.mark.parametrize("name, n", [("circle-50", 10), ("corridor-20", 8)])
def test_separation_holds_in_flight_with_the_timing_tube_and_not_without(name, n):
    planned, flown = _flown_min_separation_m(name, n, tube=True)
    assert planned >= 5.0 - 1e-9 and flown >= 5.0
    # the same scenario planned on the constant-speed schedule +- time_margin_s alone
    planned_plain, flown_plain = _flown_min_separation_m(name, n, tube=False)
    assert planned_plain >= 5.0 - 1e-9 and flown_plain < 5.0


def test_hold_after_takeoff_waits_in_the_air_above_the_start_and_still_keeps_the_separation():
    sc = scenario("circle-50", 0, 8)
    plan_route = flown_route_planner("adapted-rrt-exgwo", PlannerSettings(), 0)
    settings = FleetSettings(hold_after_takeoff=True)
    plan = deconflict(sc.world, sc.vehicles, independent_routes(sc.world, sc.vehicles, plan_route), plan_route, settings)
    routes = [o.route for o in plan.outcomes]
    assert all(departure_time_s(r) == 0.0 for r in routes)  # every one launches at the mission start
    waiting = [r for r in routes if any(i == 1 for i, _ in r.holds())]
    assert waiting, "some vehicle must wait in this crowd"
    for route in waiting:
        items = route_items(route, HOME, 5.0)
        assert [i.command for i in items][:3] == [CMD_NAV_TAKEOFF, 178, CMD_NAV_LOITER_TIME]  # speed, then the wait
    flights = fly_fleet(routes, [5.0] * 8, [2.0] * 8, HOME, speed_factor=speed_factors(np.random.default_rng(2), 8, 0.1),
                        accel_mps2=2.0, launch_offsets_s=np.random.default_rng(3).uniform(-2, 2, 8))
    assert min_separation([f.route for f in flights], 0.0).distance_m >= 5.0
