"""Sampling baselines (rrt-star, bpib-rrt-star, tgsrt): valid, deterministic paths on the paper
maps; a narrow window; the exact screens and queries they rely on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arrt_mav.collision import NumpyChecker, path_collision_free
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem
from arrt_mav.broad_phase import build_grid
from arrt_mav.planners.checker import EdgeChecker
from arrt_mav.planners.checker import planning_box_arrays
from arrt_mav.planners.rrt_family import SamplingBudget, free_volume_m3, rewire_radius_m, rrt_star_gamma
from arrt_mav.planners.tree_kernels import Forest, _add_vertex, _near, _nearest, _push_out, _reparent
from arrt_mav.world import Box, World, load_mission

from planner_checks import MISSIONS, assert_valid_plan, paper_problems  # noqa: E402
SAMPLING = ("rrt-star", "bpib-rrt-star", "tgsrt")
SMALL_BUDGET = PlannerSettings(population=20, iterations=15, refine=False)


@pytest.mark.parametrize("map_name", ["small", "medium"])
@pytest.mark.parametrize("name", SAMPLING)
def test_paper_maps_valid_paths(name: str, map_name: str) -> None:
    planner = registry.get(name)
    for k, problem in enumerate(paper_problems(map_name)):
        result = planner.solve(problem, SMALL_BUDGET, np.random.default_rng(100 + k))
        assert_valid_plan(result, problem, SMALL_BUDGET.iterations)


@pytest.mark.parametrize("name", SAMPLING)
def test_deterministic_for_a_seed(name: str) -> None:
    problem = paper_problems("medium")[0]
    first = registry.get(name).solve(problem, SMALL_BUDGET, np.random.default_rng(7))
    again = registry.get(name).solve(problem, SMALL_BUDGET, np.random.default_rng(7))
    np.testing.assert_array_equal(first.path_m, again.path_m)
    assert first.convergence == again.convergence
    assert first.stats["edge_checks"] == again.stats["edge_checks"]


def test_rrt_star_improves_with_budget_and_stays_near_optimum() -> None:
    # DESIGN.md §5: the small map's UAV 1 optimum is 89.91 m.
    problem = paper_problems("small")[0]
    result = registry.get("rrt-star").solve(problem, PlannerSettings(25, 40, refine=False), np.random.default_rng(1))
    assert result.status == "ok"
    assert result.convergence[-1] <= result.convergence[len(result.convergence) // 4]
    assert result.cost_m < 1.15 * 89.91


def test_refine_never_lengthens() -> None:
    problem = paper_problems("small")[1]
    settings = PlannerSettings(population=20, iterations=15, refine=True)
    for name in SAMPLING:
        result = registry.get(name).solve(problem, settings, np.random.default_rng(3))
        assert result.status == "ok"
        assert result.cost_m <= result.stats["paper_cost_m"] + 1e-9
        assert path_collision_free(problem.world, result.path_m)


def narrow_window_world() -> World:
    """A 2 m wall at x in [19, 21] across a 40 m cube, with one 4 m x 4 m window at y, z in [18, 22]."""
    boxes = (
        Box("below", (19, 0, 0), (21, 40, 18)),
        Box("above", (19, 0, 22), (21, 40, 40)),
        Box("left", (19, 0, 18), (21, 18, 22)),
        Box("right", (19, 22, 18), (21, 40, 22)),
    )
    return World((0, 0, 0), (40, 40, 40), boxes)


def test_rrt_star_through_a_narrow_window() -> None:
    # A narrow passage is RRT*'s hard case: at 2000 samples 15 of seeds 0-19 get through
    # (measured); seed 0 is one of them, and the test is deterministic.
    world = narrow_window_world()
    problem = Problem(world, np.array([3.0, 5.0, 5.0]), np.array([37.0, 5.0, 35.0]))
    assert not NumpyChecker(world).segment_free(problem.start_m, problem.goal_m)
    result = registry.get("rrt-star").solve(problem, PlannerSettings(40, 50, refine=False), np.random.default_rng(0))
    assert_valid_plan(result, problem, 50)
    for a, b in zip(result.path_m[:-1], result.path_m[1:]):
        if (a[0] - 20.0) * (b[0] - 20.0) < 0:  # a leg crossing the wall's mid-plane passes the window
            y, z = (a + (20.0 - a[0]) / (b[0] - a[0]) * (b - a))[1:]
            assert 18 < y < 22 and 18 < z < 22


def test_endpoint_inside_an_obstacle_is_no_path() -> None:
    world = narrow_window_world()
    problem = Problem(world, np.array([20.0, 5.0, 5.0]), np.array([37.0, 5.0, 35.0]))
    for name in SAMPLING:
        result = registry.get(name).solve(problem, SMALL_BUDGET, np.random.default_rng(0))
        assert result.status == "no_path"
        assert "start" in result.stats["reason"]
        assert len(result.convergence) == SMALL_BUDGET.iterations


def test_time_limit_stops_early() -> None:
    problem = paper_problems("medium")[0]
    settings = PlannerSettings(population=100, iterations=100, refine=False, time_limit_s=0.05)
    result = registry.get("rrt-star").solve(problem, settings, np.random.default_rng(0))
    assert result.stats["samples_used"] < 10_000
    assert len(result.convergence) == 100


def test_unknown_option_is_rejected() -> None:
    problem = paper_problems("small")[0]
    settings = PlannerSettings(population=10, iterations=2, refine=False, options={"steer_stepm": 3.0})
    with pytest.raises(ValueError, match="steer_stepm"):
        registry.get("rrt-star").solve(problem, settings, np.random.default_rng(0))


def test_budget_maps_population_times_iterations() -> None:
    budget = SamplingBudget.from_settings(PlannerSettings(population=25, iterations=40))
    assert (budget.samples, budget.block, budget.iterations) == (1000, 25, 40)


def test_rewire_radius_formula() -> None:
    world = World((0, 0, 0), (10, 10, 10))
    assert free_volume_m3(world) == pytest.approx(1000.0)
    gamma = rrt_star_gamma(world, 1.0)
    expected = (2 * (1 + 1 / 3) * 1000 / (4 / 3 * math.pi)) ** (1 / 3)
    assert gamma == pytest.approx(expected)
    assert rewire_radius_m(gamma, 1000, 100.0) == pytest.approx(gamma * (math.log(1000) / 1000) ** (1 / 3))
    assert rewire_radius_m(gamma, 1000, 0.5) == 0.5


# ------------------------------------------------------------------ exact screens and queries


@pytest.mark.parametrize("map_name", ["small", "medium", "crowded", "large"])
def test_edge_checks_are_the_exact_test_on_the_planning_boxes(map_name: str) -> None:
    world = load_mission(MISSIONS / f"paper-{map_name}.yaml").world
    edges = EdgeChecker(world)
    rng = np.random.default_rng(5)
    top = np.asarray(world.bounds_max_m)
    a = rng.random((3000, 3)) * top
    # Segments from box corners, face centres and the map's faces (the z = top plane, where
    # the full-height plates end), short and long.
    anchors = np.clip(np.concatenate([edges.lo_m, edges.hi_m, (edges.lo_m + edges.hi_m) / 2]), 0, top)
    a = np.concatenate([a, np.repeat(anchors, 40, axis=0)])
    a[::7, 2] = top[2]
    b = np.clip(a + rng.uniform(-15, 15, a.shape), 0, top)
    b[::7, 2] = top[2]
    exact = NumpyChecker.from_box_arrays(*planning_box_arrays(world)).segments_free(a, b)
    assert exact.any() and not exact.all()
    np.testing.assert_array_equal(edges.free_many(a, b), exact)
    assert all(edges.free(p, q) == e for p, q, e in zip(a[:300], b[:300], exact[:300]))


def test_forest_queries_match_brute_force() -> None:
    rng = np.random.default_rng(2)
    points = rng.random((1500, 3)) * 100
    forest = Forest(points[:1], 1500)
    for p in points[1:]:
        forest.size = _add_vertex(*forest.tree_arrays(), forest.size, p, 0, 1.0)
    for q in rng.random((30, 3)) * 100:
        d = np.linalg.norm(points - q, axis=1)
        i, d2 = _nearest(forest.pos_m, forest.size, q)
        assert i == int(np.argmin(d)) and math.sqrt(d2) == pytest.approx(d.min())
        k = _near(forest.pos_m, forest.size, q, 12.0, forest.near_idx, forest.near_dist)
        np.testing.assert_array_equal(forest.near_idx[:k], np.flatnonzero(d <= 12.0))
        np.testing.assert_allclose(forest.near_dist[:k], d[d <= 12.0])


def test_reparent_shifts_the_subtree_cost() -> None:
    forest = Forest(np.zeros((1, 3)), 8)
    arrays = forest.tree_arrays()
    n = 1
    for x, parent, cost in ((1.0, 0, 1.0), (2.0, 1, 2.0), (3.0, 2, 3.0), (4.0, 1, 4.0)):
        n = _add_vertex(*arrays, n, np.array([x, 0.0, 0.0]), parent, cost)
    forest.size = n
    # 0 -> 1 -> {2 -> 3, 4}; move 2 (with 3) under the root.
    _reparent(2, 0, 1.5, forest.parent, forest.cost_m, forest.first_child, forest.next_sibling, forest.prev_sibling, forest.stack)
    np.testing.assert_allclose(forest.cost_m[:5], [0.0, 1.0, 1.5, 2.5, 4.0])
    np.testing.assert_array_equal(forest.path_to(3)[:, 0], [0.0, 2.0, 3.0])

    def children(v: int) -> list[int]:
        out, c = [], int(forest.first_child[v])
        while c >= 0:
            out.append(c)
            c = int(forest.next_sibling[c])
        return sorted(out)

    assert children(0) == [1, 2] and children(1) == [4] and children(2) == [3]


def test_push_out_moves_a_sample_through_the_nearest_face() -> None:
    grid = build_grid(np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 10.0, 10.0]]), np.zeros(3), np.full(3, 20.0))
    p = np.array([9.0, 5.0, 4.0])
    _push_out(p, grid, 0.1)
    np.testing.assert_allclose(p, [10.1, 5.0, 4.0])
    q = np.array([11.0, 5.0, 5.0])  # outside: untouched
    _push_out(q, grid, 0.1)
    np.testing.assert_allclose(q, [11.0, 5.0, 5.0])
