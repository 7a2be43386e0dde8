"""Exact closest approach under a timing margin, against dense sampling; the broad phase against brute force."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arrt_mav.fleet.closest_approach import closest_approach
from arrt_mav.fleet.conflicts import closest_pairs, find_conflicts, min_separation
from arrt_mav.fleet.segments import LEG, Pieces, fleet_pieces
from arrt_mav.fleet.timing import SpeedModel, TimedRoute, schedule

coord = st.floats(0.0, 60.0, allow_nan=False)
point = st.tuples(coord, coord, st.floats(0.0, 30.0, allow_nan=False))


@st.composite
def timed_routes(draw, vehicle_id="a"):
    points = np.array(draw(st.lists(point, min_size=1, max_size=5)), dtype=float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0.5])
    points = points[keep]
    speed = SpeedModel(draw(st.floats(1.0, 10.0)), draw(st.floats(0.5, 4.0)))
    holds = np.array([draw(st.sampled_from([0.0, 0.0, 1.5, 4.0])) for _ in points])
    holds[-1] = 0.0
    return schedule(vehicle_id, points, speed, draw(st.floats(0.0, 15.0)), holds)


def _max_speed_mps(route: TimedRoute) -> float:
    dt = np.diff(route.times_s)
    dist = np.linalg.norm(np.diff(route.points_m, axis=0), axis=1)
    moving = dt > 0
    return float((dist[moving] / dt[moving]).max()) if moving.any() else 0.0


def _sampled_min_m(a: TimedRoute, b: TimedRoute, window_s: float, step_s: float) -> float:
    """min |pA(tA) - pB(tB)| over grid times with |tA - tB| <= window_s (window a multiple of the step)."""
    lo = min(a.start_time_s, b.start_time_s) - window_s - 1.0
    hi = max(a.end_time_s, b.end_time_s) + window_s + 1.0
    t = np.arange(lo, hi + step_s, step_s)
    pa, pb = a.positions_at(t), b.positions_at(t)
    k_max = int(round(window_s / step_s))
    best = np.inf
    for k in range(-k_max, k_max + 1):
        if k >= 0:
            d = np.linalg.norm(pa[k:] - pb[: len(t) - k], axis=1)
        else:
            d = np.linalg.norm(pa[: len(t) + k] - pb[-k:], axis=1)
        best = min(best, float(d.min()))
    return best


@settings(max_examples=80, deadline=None, derandomize=True)
@given(timed_routes("a"), timed_routes("b"), st.sampled_from([0.0, 0.5, 2.0]))
def test_route_min_separation_matches_dense_sampling(a, b, margin_s):
    step_s = 0.05
    window_s = 2 * margin_s
    exact = min_separation([a, b], margin_s, start_reach_m=1.0).distance_m
    sampled = _sampled_min_m(a, b, window_s, step_s)
    # exact is a true minimum: never above a sample; sampling misses it by at most one step of each motion
    assert exact <= sampled + 1e-7
    assert exact >= sampled - (_max_speed_mps(a) + _max_speed_mps(b)) * step_s - 1e-7


def _piece(p0, p1, t0, t1) -> Pieces:
    return Pieces(
        np.array([0]), np.array([LEG]), np.array([0]),
        np.array([p0], dtype=float), np.array([p1], dtype=float), np.array([t0], dtype=float), np.array([t1], dtype=float),
    )


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    point, point, st.floats(0, 20), st.floats(0.1, 20),
    point, point, st.floats(0, 20), st.floats(0.1, 20),
    st.floats(0.0, 5.0),
)
def test_two_linear_motions_match_a_dense_grid_over_the_feasible_times(a0, a1, ta0, da, b0, b1, tb0, db, window_s):
    a = _piece(a0, a1, ta0, ta0 + da)
    b = _piece(b0, b1, tb0, tb0 + db)
    dist, ta, tb = closest_approach(a, b, window_s)
    va = np.linalg.norm(np.subtract(a1, a0)) / da
    vb = np.linalg.norm(np.subtract(b1, b0)) / db
    # sample tB, and for each tB the tA interval the window allows, ends included
    n = 201
    tbs = np.linspace(tb0, tb0 + db, n)
    lo = np.maximum(ta0, tbs - window_s)
    hi = np.minimum(ta0 + da, tbs + window_s)
    if np.all(lo > hi):
        assert dist[0] == np.inf
        return
    best = np.inf
    for t_b, l, h in zip(tbs, lo, hi):
        if l > h:
            continue
        tas = np.linspace(l, h, n)
        pa = np.asarray(a0) + np.outer((tas - ta0) / da, np.subtract(a1, a0))
        pb = np.asarray(b0) + (t_b - tb0) / db * np.subtract(b1, b0)
        best = min(best, float(np.linalg.norm(pa - pb, axis=1).min()))
    h_b = db / (n - 1)
    h_a = 2 * window_s / (n - 1) + 1e-12
    assert dist[0] <= best + 1e-7
    # a grid point lies within h_a + h_b in tA and h_b in tB of the optimum (only when the sampled rows are feasible)
    assert dist[0] >= best - (va * (h_a + h_b) + vb * h_b) - 1e-7
    # the times returned are feasible and give that distance
    assert ta0 - 1e-9 <= ta[0] <= ta0 + da + 1e-9 and tb0 - 1e-9 <= tb[0] <= tb0 + db + 1e-9
    assert abs(ta[0] - tb[0]) <= window_s + 1e-9


def test_crossing_at_the_same_moment_is_a_conflict_and_a_later_start_clears_it():
    speed = SpeedModel(5.0, 2.0)
    a = schedule("a", np.array([[0, 0, 10], [50, 50, 10.0]]), speed)
    b = schedule("b", np.array([[0, 50, 10], [50, 0, 10.0]]), speed)
    [conflict] = find_conflicts([a, b], 5.0, 2.0)
    assert conflict.distance_m == pytest.approx(0.0, abs=1e-9)
    assert conflict.midpoint_m == pytest.approx((25.0, 25.0, 10.0))
    late = schedule("b", b.points_m, speed, start_time_s=20.0)
    assert find_conflicts([a, late], 5.0, 2.0) == []


def test_the_margin_widens_the_times_on_both_sides():
    # b passes a's crossing point 3 s after a: clear with no margin, a conflict once each may be 2 s off
    speed = SpeedModel(5.0, 2.0)
    a = schedule("a", np.array([[0, 0, 10], [50, 0, 10.0]]), speed)  # at (25, 0) at t = 5
    b = schedule("b", np.array([[25, -40, 10], [25, 40, 10.0]]), speed, start_time_s=0.0)  # at (25, 0) at t = 8
    assert min_separation([a, b], 0.0).distance_m > 5.0
    assert min_separation([a, b], 2.0).distance_m == pytest.approx(0.0, abs=1e-9)
    # a 2 s relative shift: a at (5 tA, 0), b at (25, 5 tA + 10 - 40); closest at 5 tA = 27.5: 2.5 m on each axis
    assert min_separation([a, b], 1.0).distance_m == pytest.approx(2.5 * np.sqrt(2))


def test_a_vehicle_still_on_the_ground_counts():
    # b has not left its start (it leaves at t = 100) when a flies over it at 3 m
    speed = SpeedModel(5.0, 2.0)
    a = schedule("a", np.array([[0, 0, 3], [40, 0, 3.0]]), speed)
    b = schedule("b", np.array([[20, 0, 0], [20, 0, 20.0]]), speed, start_time_s=100.0)
    assert find_conflicts([a, b], 5.0, 0.0)[0].distance_m == pytest.approx(3.0)


def _brute_force_pairs(routes, reach_m, margin_s):
    pieces = fleet_pieces(routes, 10.0)
    i, j = np.triu_indices(len(pieces), 1)
    keep = pieces.vehicle[i] != pieces.vehicle[j]
    i, j = i[keep], j[keep]
    dist, _, _ = closest_approach(pieces.take(i), pieces.take(j), 2 * margin_s)
    best = {}
    for k in np.flatnonzero(dist < reach_m):
        pair = tuple(sorted((routes[pieces.vehicle[i[k]]].vehicle_id, routes[pieces.vehicle[j[k]]].vehicle_id)))
        best[pair] = min(best.get(pair, np.inf), float(dist[k]))
    return best


def test_the_broad_phase_finds_every_pair_brute_force_finds():
    rng = np.random.default_rng(7)
    routes = []
    for k in range(25):
        points = rng.uniform([0, 0, 0], [200, 200, 40], size=(rng.integers(2, 6), 3))
        routes.append(schedule(f"v{k}", points, SpeedModel(rng.uniform(2, 8), 2.0), rng.uniform(0, 30)))
    for reach_m, margin_s in ((5.0, 2.0), (12.0, 0.0), (30.0, 5.0)):
        expected = _brute_force_pairs(routes, reach_m, margin_s)
        found = {tuple(sorted((a.vehicle_a, a.vehicle_b))): a.distance_m for a in closest_pairs(routes, reach_m, margin_s)}
        assert expected, "the case should have close pairs"
        assert found.keys() == expected.keys()
        for pair, dist in expected.items():
            assert found[pair] == pytest.approx(dist, abs=1e-9)
