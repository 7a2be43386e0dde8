"""The exact reference planner: paper optima, hand-computed cases, collision freedom."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from arrt_mav.collision import NumpyChecker, path_collision_free, segments_hit_boxes
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
from arrt_mav.planners.checker import EPS_MARGIN_M, box_edges
from arrt_mav.planners.edge_geometry import NODE_OFFSET_M
from arrt_mav.planners.refine import refine_path
from arrt_mav.planners.visibility import (
    VisibilityPlanner,
    reference_optimum_m,
    segments_hit_box_by_columns,
    shortest_path_m,
)
from arrt_mav.world import Box, World, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

# DESIGN.md §5, uav1 / uav2 / uav3 of each paper map.
REFERENCE_OPTIMA_M = {
    "small": (89.91, 74.29, 89.55),
    "medium": (175.37, 141.42, 173.21),
    "crowded": (175.54, 174.67, 141.42),
    "large": (261.76, 212.13, 259.81),
}
PAPER_CASES = [(name, k) for name in REFERENCE_OPTIMA_M for k in range(3)]


def _solve(world: World, start: tuple, goal: tuple):
    planner = VisibilityPlanner()
    return planner.solve(Problem(world, np.array(start, float), np.array(goal, float)), PlannerSettings(), np.random.default_rng(0))


@pytest.mark.parametrize(("map_name", "vehicle"), PAPER_CASES)
def test_paper_optimum_reproduced_and_path_free(map_name: str, vehicle: int) -> None:
    mission = load_mission(MISSIONS / f"paper-{map_name}.yaml")
    v = mission.vehicles[vehicle]
    result = _solve(mission.world, v.start_m, v.goal_m)
    assert result.status == "ok"
    reference = REFERENCE_OPTIMA_M[map_name][vehicle]
    assert result.cost_m == pytest.approx(reference, rel=1e-3)
    assert result.cost_m == pytest.approx(path_length_m(result.path_m), abs=1e-9)
    np.testing.assert_array_equal(result.path_m[0], v.start_m)
    np.testing.assert_array_equal(result.path_m[-1], v.goal_m)
    assert path_collision_free(mission.world, result.path_m)


def test_reference_optimum_matches_planner_and_is_memoised() -> None:
    mission = load_mission(MISSIONS / "paper-small.yaml")
    v = mission.vehicles[0]
    first = reference_optimum_m(mission.world, v.start_m, v.goal_m)
    assert first == pytest.approx(89.91, rel=1e-3)
    assert reference_optimum_m(mission.world, np.array(v.start_m), np.array(v.goal_m)) == first


def test_registered_by_name() -> None:
    assert isinstance(registry.get("visibility"), VisibilityPlanner)


def test_empty_world_gives_the_straight_line() -> None:
    world = World((0, 0, 0), (10, 10, 10))
    result = _solve(world, (1, 2, 3), (9, 8, 7))
    assert result.status == "ok"
    np.testing.assert_array_equal(result.path_m, [[1, 2, 3], [9, 8, 7]])
    assert result.cost_m == pytest.approx(math.dist((1, 2, 3), (9, 8, 7)))


def _wall_with_window(window: bool = True) -> World:
    """A 1 m thick wall x in [4.5, 5.5] across the 10 m cube, with a 2 x 2 m window
    y, z in [4, 6] (or none)."""
    if not window:
        return World((0, 0, 0), (10, 10, 10), (Box("wall", (4.5, 0, 0), (5.5, 10, 10)),))
    boxes = (
        Box("below", (4.5, 0, 0), (5.5, 10, 4)),
        Box("above", (4.5, 0, 6), (5.5, 10, 10)),
        Box("left", (4.5, 0, 4), (5.5, 4, 6)),
        Box("right", (4.5, 6, 4), (5.5, 10, 6)),
    )
    return World((0, 0, 0), (10, 10, 10), boxes)


def _window_length_m(clearance_m: float) -> float:
    """By hand: start (0, 1, 5) and goal (10, 1, 5) sit in the window's mid-plane z = 5, which
    holds the optimum (projecting any free path onto it keeps it free and no longer). In that
    plane the path bends on the window's lower sill edges, y = 4 + c, at x = 4.5 - c and
    x = 5.5 + c: two equal slanted legs and the run through the wall."""
    c = clearance_m
    slant = math.hypot(4.5 - c, (4.0 + c) - 1.0)
    return 2.0 * slant + (1.0 + 2.0 * c)


def test_wall_with_one_window_forces_the_path_through_it() -> None:
    world = _wall_with_window()
    result = _solve(world, (0, 1, 5), (10, 1, 5))
    assert result.status == "ok"
    assert result.cost_m == pytest.approx(_window_length_m(0.0), abs=1e-4)
    assert path_collision_free(world, result.path_m)
    crossing = result.path_m[(result.path_m[:, 0] >= 4.5 - 1e-3) & (result.path_m[:, 0] <= 5.5 + 1e-3)]
    assert len(crossing) >= 1
    assert np.all((crossing[:, 1] >= 4.0) & (crossing[:, 1] <= 6.0) & (crossing[:, 2] >= 4.0) & (crossing[:, 2] <= 6.0))


def test_clearance_lengthens_the_path_as_computed_by_hand() -> None:
    plain = _solve(_wall_with_window(), (0, 1, 5), (10, 1, 5))
    world = _wall_with_window().with_clearance(0.2)
    wide = _solve(world, (0, 1, 5), (10, 1, 5))
    assert wide.status == "ok"
    assert wide.cost_m > plain.cost_m + 0.1
    assert wide.cost_m == pytest.approx(_window_length_m(0.2), abs=1e-4)
    assert path_collision_free(world, wide.path_m)


def test_disconnected_gives_no_path() -> None:
    result = _solve(_wall_with_window(window=False), (1, 5, 5), (9, 5, 5))
    assert result.status == "no_path"
    assert result.path_m.shape == (0, 3)
    assert result.cost_m == math.inf


def test_a_plate_is_passed_at_its_edge() -> None:
    """A zero-thickness plate x = 5, y in [0, 6], full height: bend once on its edge y = 6."""
    world = World((0, 0, 0), (10, 10, 10), (Box("plate", (5, 0, 0), (5, 6, 10)),))
    result = _solve(world, (0, 2, 5), (10, 2, 5))
    assert result.cost_m == pytest.approx(2 * math.hypot(5, 4), abs=1e-4)
    assert path_collision_free(world, result.path_m)


def test_edge_nodes_sit_just_outside_the_clearance_boxes() -> None:
    mission = load_mission(MISSIONS / "paper-crowded.yaml")
    edges = box_edges(mission.world)
    lo, hi = mission.world.box_arrays()
    mids = edges.start_m + 0.5 * edges.vector_m
    own = edges.box_index
    gap = np.maximum(lo[own] - mids, mids - hi[own]).max(axis=1)
    assert np.all(gap == pytest.approx(EPS_MARGIN_M + NODE_OFFSET_M, abs=1e-9))  # outside the planning boxes


def test_column_slab_test_is_bit_identical_to_the_checker() -> None:
    rng = np.random.default_rng(7)
    lo = np.array([2.0, 2.0, 2.0])
    hi = np.array([4.0, 5.0, 2.0])  # a plate: touching and grazing cases abound
    grid = np.array([0.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    a = rng.choice(grid, size=(4000, 3))
    b = rng.choice(grid, size=(4000, 3))
    a[:2000] += rng.normal(scale=0.5, size=(2000, 3))
    expected = segments_hit_boxes(a, b, lo[None], hi[None])[:, 0]
    np.testing.assert_array_equal(segments_hit_box_by_columns(a, b, lo, hi), expected)


@st.composite
def _small_worlds(draw: st.DrawFn) -> World:
    boxes = []
    for i in range(draw(st.integers(1, 5))):
        lo = np.array([draw(st.floats(0.0, 19.0)) for _ in range(3)])
        extent = np.array([draw(st.sampled_from([0.0, 1.0, 4.0, 10.0, 20.0])) for _ in range(3)])
        boxes.append(Box(f"b{i}", tuple(lo.tolist()), tuple(np.minimum(lo + extent, 20.0).tolist())))
    return World((0.0, 0.0, 0.0), (20.0, 20.0, 20.0), tuple(boxes), draw(st.sampled_from([0.0, 0.3])))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=_small_worlds(), seed=st.integers(0, 2**32 - 1))
def test_no_refined_random_path_beats_the_visibility_path(world: World, seed: int) -> None:
    """Cross-check on random maps: the reference is free and no shorter path turns up by
    refining random free polylines between the same endpoints."""
    rng = np.random.default_rng(seed)
    checker = NumpyChecker(world)
    start, goal = rng.uniform(0.0, 20.0, size=(2, 3))
    assume(checker.point_free(start) and checker.point_free(goal))
    best = shortest_path_m(world, start, goal)
    assume(best is not None)
    assert path_collision_free(world, best)
    for _ in range(3):
        walk = [start]
        for _ in range(int(rng.integers(1, 6))):
            p = rng.uniform(0.0, 20.0, size=3)
            if checker.segment_free(walk[-1], p):
                walk.append(p)
        if checker.segment_free(walk[-1], goal):
            refined = refine_path(np.array(walk + [goal]), world)
            assert path_length_m(best) <= path_length_m(refined) + 1e-6


def test_endpoint_inside_an_obstacle_is_no_path_with_a_reason() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("b", (4, 4, 4), (6, 6, 6)),), clearance_m=0.5)
    result = _solve(world, (3.7, 5, 5), (9, 9, 9))  # free without clearance, inside with it
    assert result.status == "no_path"
    assert "start" in result.stats["reason"]
