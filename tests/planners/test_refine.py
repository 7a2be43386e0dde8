"""Post-optimisation: never longer, never colliding, endpoints kept, reaches the optimum."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from arrt_mav import broad_phase
from arrt_mav.collision import GridChecker, NumpyChecker, path_collision_free, segments_hit_boxes
from arrt_mav.planners.base import path_length_m
from arrt_mav.planners.refine import refine_path, shortcut_path
from arrt_mav.planners.visibility import reference_optimum_m, shortest_path_m
from arrt_mav.world import Box, World, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _detoured(path_m: np.ndarray, world: World, rng: np.random.Generator, scale_m: float, extra: int) -> np.ndarray | None:
    """`path_m` with `extra` random free vertices added on every leg (each new leg checked free)."""
    checker = NumpyChecker(world)
    out = [path_m[0]]
    for a, b in zip(path_m[:-1], path_m[1:]):
        for k in range(extra):
            for _ in range(100):
                p = world.clamp(a + (k + 1) / (extra + 1) * (b - a) + rng.normal(scale=scale_m, size=3))
                if checker.segment_free(out[-1], p):
                    out.append(p)
                    break
        if not checker.segment_free(out[-1], b):
            return None
        out.append(b)
    return np.array(out)


def _random_walk(world: World, start: np.ndarray, goal: np.ndarray, rng: np.random.Generator, steps: int) -> np.ndarray | None:
    """A free polyline start -> random free points -> goal, or None."""
    checker = NumpyChecker(world)
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    out = [start]
    for _ in range(steps):
        for _ in range(50):
            p = rng.uniform(lo, hi)
            if checker.segment_free(out[-1], p):
                out.append(p)
                break
    if not checker.segment_free(out[-1], goal):
        return None
    return np.array(out + [goal])


@st.composite
def worlds(draw: st.DrawFn) -> World:
    size = 20.0
    n = draw(st.integers(1, 6))
    boxes = []
    for i in range(n):
        lo = np.array([draw(st.floats(0.0, size - 1.0)) for _ in range(3)])
        extent = np.array([draw(st.sampled_from([0.0, 0.5, 2.0, 5.0, 10.0, 20.0])) for _ in range(3)])
        hi = np.minimum(lo + extent, size)
        boxes.append(Box(f"b{i}", tuple(lo.tolist()), tuple(hi.tolist())))
    clearance = draw(st.sampled_from([0.0, 0.0, 0.25]))
    return World((0.0, 0.0, 0.0), (size, size, size), tuple(boxes), clearance)


def _assert_refined(path: np.ndarray, world: World) -> np.ndarray:
    out = refine_path(path, world)
    assert path_length_m(out) <= path_length_m(path) + 1e-9
    assert path_collision_free(world, out)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    return out


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=worlds(), seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.5, 2.0, 6.0]), extra=st.integers(1, 3))
def test_refine_of_detoured_visibility_paths_is_no_longer_and_free(world: World, seed: int, scale: float, extra: int) -> None:
    rng = np.random.default_rng(seed)
    checker = NumpyChecker(world)
    start, goal = rng.uniform(0.0, 20.0, size=(2, 3))
    assume(checker.point_free(start) and checker.point_free(goal))
    base = shortest_path_m(world, start, goal, edge_spacing_m=4.0)
    assume(base is not None)
    path = _detoured(base, world, rng, scale, extra)
    assume(path is not None and path_collision_free(world, path))
    _assert_refined(path, world)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=worlds(), seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 8))
def test_refine_of_random_free_polylines_is_no_longer_and_free(world: World, seed: int, steps: int) -> None:
    rng = np.random.default_rng(seed)
    checker = NumpyChecker(world)
    start, goal = rng.uniform(0.0, 20.0, size=(2, 3))
    assume(checker.point_free(start) and checker.point_free(goal))
    path = _random_walk(world, start, goal, rng, steps)
    assume(path is not None and path_collision_free(world, path))
    _assert_refined(path, world)


@pytest.mark.parametrize("map_name", ["small", "medium", "crowded", "large"])
def test_refine_of_a_detoured_optimum_reaches_the_optimum(map_name: str) -> None:
    mission = load_mission(MISSIONS / f"paper-{map_name}.yaml")
    v = mission.vehicles[0]
    optimum = shortest_path_m(mission.world, v.start_m, v.goal_m)
    rng = np.random.default_rng(11)
    path = _detoured(optimum, mission.world, rng, scale_m=3.0, extra=2)
    assert path is not None and path_length_m(path) > 1.02 * path_length_m(optimum)
    out = _assert_refined(path, mission.world)
    assert path_length_m(out) <= 1.005 * reference_optimum_m(mission.world, v.start_m, v.goal_m)


def test_refine_tightens_a_coarse_detour_onto_the_box_edge() -> None:
    """One box in the way; a path over a far corner slides onto the box's top edge."""
    world = World((0, 0, 0), (20, 20, 20), (Box("b", (8, 0, 0), (12, 20, 10)),))
    path = np.array([[0.0, 10.0, 5.0], [6.0, 12.0, 16.0], [14.0, 8.0, 17.0], [20.0, 10.0, 5.0]])
    out = _assert_refined(path, world)
    # by hand: over the top, bends on the edges (8, y, 10) and (12, y, 10) at y = 10
    expected = 2 * np.hypot(8.0, 5.0) + 4.0
    assert path_length_m(out) == pytest.approx(expected, abs=1e-4)


def test_a_colliding_input_comes_back_unchanged() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("b", (4, 4, 4), (6, 6, 6)),))
    path = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 5.0], [10.0, 10.0, 10.0]])
    np.testing.assert_array_equal(refine_path(path, world), path)


def test_an_out_of_bounds_input_comes_back_unchanged() -> None:
    world = World((0, 0, 0), (10, 10, 10))
    path = np.array([[0.0, 0.0, 0.0], [5.0, 12.0, 5.0], [10.0, 10.0, 10.0]])
    np.testing.assert_array_equal(refine_path(path, world), path)


def test_two_point_and_collinear_paths() -> None:
    world = World((0, 0, 0), (10, 10, 10))
    line = np.array([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]])
    np.testing.assert_array_equal(refine_path(line, world), line)
    collinear = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0], [2.0, 2.0, 2.0], [7.0, 7.0, 7.0], [10.0, 10.0, 10.0]])
    np.testing.assert_array_equal(refine_path(collinear, world), line)


def test_shortcut_jumps_to_the_farthest_visible_vertex() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("wall", (4, 0, 0), (6, 6, 10)),))
    path = np.array([[0.0, 2.0, 5.0], [1.0, 8.0, 5.0], [3.0, 8.0, 5.0], [7.0, 8.0, 5.0], [10.0, 2.0, 5.0]])
    out = shortcut_path(path, world)
    np.testing.assert_array_equal(out, path[[0, 2, 3, 4]])  # 0 sees 2 (not 3: the wall), 2 sees 3 only


def test_refine_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="shape"):
        refine_path(np.zeros((4, 2)), World((0, 0, 0), (1, 1, 1)))


def test_vectorised_slab_test_matches_the_scalar_kernel_on_degenerate_boxes() -> None:
    rng = np.random.default_rng(3)
    lo = np.array([[2.0, 2.0, 2.0], [1.0, 3.0, 0.0], [4.0, 4.0, 4.0]])
    hi = np.array([[4.0, 5.0, 2.0], [3.0, 3.0, 6.0], [4.0, 4.0, 5.0]])  # a plate, a wall line, a segment
    grid = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    a = rng.choice(grid, size=(5000, 3))
    b = rng.choice(grid, size=(5000, 3))
    a[:2500] += rng.normal(scale=0.3, size=(2500, 3))
    expected = np.array([[broad_phase.seg_hits_box(p, q, l, h) for l, h in zip(lo, hi)] for p, q in zip(a, b)])
    assert 0 < expected.sum() < expected.size
    np.testing.assert_array_equal(NumpyChecker.from_box_arrays(lo, hi).hits(a, b), expected)
    np.testing.assert_array_equal(GridChecker(lo, hi, np.zeros(3), np.full(3, 6.0)).hits(a, b), expected)
    np.testing.assert_array_equal(segments_hit_boxes(a, b, lo, hi), expected)
