"""The flight simulator: exported mission items flown with acceleration, corner speeds, speed error and holds."""

import math

import numpy as np
import pytest

from arrt_mav.fleet.mission_items import CMD_NAV_DELAY, CMD_NAV_LOITER_TIME, route_items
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


def test_holds_and_the_armed_wait_on_the_ground():
    flown = np.array([[0, 0, 0], [0, 0, 5], [40, 0, 5], [40, 0, 0.0]])
    timed = schedule("a", flown, SpeedModel(5.0, 2.0), 0.0, np.array([12.0, 0, 6.0, 0]))
    items = route_items(timed, HOME, 5.0)
    assert [i.command for i in items][:2] == [CMD_NAV_DELAY, CMD_NAV_TAKEOFF]
    assert CMD_NAV_LOITER_TIME in [i.command for i in items] and items[-1].command == CMD_NAV_LAND
    exact = fly_items("a", items, HOME, flown[0], dynamics=VehicleDynamics(accel_mps2=1e6, cruise_mps=5.0, climb_mps=2.0))
    # with (almost) no acceleration limit the flight is the schedule
    t = np.linspace(0, timed.end_time_s + 5, 400)
    assert np.abs(exact.route.positions_at(t) - timed.positions_at(t)).max() < 0.05
    assert len(exact.problems) == 1 and "12.0 s armed on the ground" in exact.problems[0] and "px4" in exact.problems[0]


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
