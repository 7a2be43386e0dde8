"""Timed routes: the speed model, holds, standing before and after."""

import numpy as np
import pytest

from arrt_mav.fleet.timing import SpeedModel, TimedRoute, distinct_points, schedule


def test_level_vertical_and_mixed_legs_take_the_binding_limit():
    speed = SpeedModel(speed_mps=5.0, climb_mps=2.0)
    route = np.array([[0, 0, 0], [0, 0, 10], [30, 40, 10], [30, 40, 10 + 50], [60, 80, 10]], dtype=float)
    # climb 10 m at 2 m/s; 50 m level at 5 m/s; climb 50 m at 2 m/s; mixed: 50 m across (10 s) and 50 m down (25 s)
    assert speed.leg_durations_s(route).tolist() == pytest.approx([5.0, 10.0, 25.0, 25.0])
    timed = schedule("a", route, speed, start_time_s=3.0)
    assert timed.times_s.tolist() == pytest.approx([3.0, 8.0, 18.0, 43.0, 68.0])


def test_holds_are_repeated_points_and_the_vehicle_waits_there():
    speed = SpeedModel(speed_mps=5.0, climb_mps=2.0)
    timed = schedule("a", np.array([[0, 0, 10], [10, 0, 10], [20, 0, 10.0]]), speed, 0.0, np.array([4.0, 3.0, 0.0]))
    assert timed.times_s.tolist() == pytest.approx([0, 4, 6, 9, 11])
    assert [i for i, _ in timed.holds()] == [0, 2]  # indices of the timed points where each wait begins
    assert [s for _, s in timed.holds()] == pytest.approx([4.0, 3.0])
    at = timed.positions_at(np.array([2.0, 5.0, 7.5, 10.0]))
    np.testing.assert_allclose(at, [[0, 0, 10], [5, 0, 10], [10, 0, 10], [15, 0, 10]])


def test_before_the_first_time_and_after_the_last_the_vehicle_stands_at_its_ends():
    timed = schedule("a", np.array([[0, 0, 0], [10, 0, 0.0]]), SpeedModel(5.0, 2.0), start_time_s=10.0)
    at = timed.positions_at(np.array([-100.0, 10.0, 11.0, 12.0, 1e6]))
    assert at[:, 0].tolist() == pytest.approx([0, 0, 5, 10, 10])


def test_a_single_point_route_stands_for_ever():
    timed = schedule("a", np.array([[1, 2, 3.0]]), SpeedModel(), 0.0)
    assert timed.positions_at(np.array([-5.0, 5.0])).tolist() == [[1, 2, 3], [1, 2, 3]]


def test_distinct_points_drops_zero_length_legs():
    route = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0.0]])
    assert distinct_points(route).tolist() == [[0, 0, 0], [1, 0, 0]]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(speed_mps=0.0), "speed_mps"),
        (dict(climb_mps=-1.0), "climb_mps"),
        (dict(speed_mps=float("nan")), "speed_mps"),
    ],
)
def test_speeds_must_be_positive(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SpeedModel(**kwargs)


def test_a_route_refuses_jumps_and_time_running_backwards():
    with pytest.raises(ValueError, match="jump"):
        TimedRoute("a", np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([0.0, 0.0]))
    with pytest.raises(ValueError, match="decrease"):
        TimedRoute("a", np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([1.0, 0.0]))


def test_holds_must_fit_the_route():
    route = np.array([[0, 0, 0], [1, 0, 0.0]])
    with pytest.raises(ValueError, match="one hold per route point"):
        schedule("a", route, SpeedModel(), 0.0, np.array([1.0]))
    with pytest.raises(ValueError, match="last point"):
        schedule("a", route, SpeedModel(), 0.0, np.array([0.0, 2.0]))
    with pytest.raises(ValueError, match=">= 0"):
        schedule("a", route, SpeedModel(), 0.0, np.array([-1.0, 0.0]))
