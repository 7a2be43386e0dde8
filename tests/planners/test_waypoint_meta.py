"""Waypoint-based metaheuristic baselines (gwo, igwo, exgwo, pso, woa, iba): valid, deterministic
paths on the paper maps, and the fitness they minimise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arrt_mav.collision import path_collision_free
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
from arrt_mav.planners.waypoint_meta import (
    INFEASIBLE_OFFSET_M,
    PathArchive,
    WaypointFitness,
    WaypointMetaheuristic,
    as_convergence,
)
from arrt_mav.world import Box, World

from planner_checks import assert_valid_plan, paper_problems  # noqa: E402
OPTIMISERS = ("gwo", "igwo", "exgwo", "pso", "woa", "iba")
SMALL_BUDGET = PlannerSettings(population=10, iterations=10, refine=False)


@pytest.mark.parametrize("map_name", ["small", "medium"])
@pytest.mark.parametrize("name", OPTIMISERS)
def test_paper_maps_valid_paths(name: str, map_name: str) -> None:
    planner = registry.get(name)
    for k, problem in enumerate(paper_problems(map_name)):
        result = planner.solve(problem, SMALL_BUDGET, np.random.default_rng(10 + k))
        assert_valid_plan(result, problem, SMALL_BUDGET.iterations)
        assert result.stats["evaluations"] == SMALL_BUDGET.population * (SMALL_BUDGET.iterations + 1)


@pytest.mark.parametrize("name", OPTIMISERS)
def test_deterministic_for_a_seed(name: str) -> None:
    problem = paper_problems("medium")[2]
    first = registry.get(name).solve(problem, SMALL_BUDGET, np.random.default_rng(5))
    again = registry.get(name).solve(problem, SMALL_BUDGET, np.random.default_rng(5))
    np.testing.assert_array_equal(first.path_m, again.path_m)
    assert first.convergence == again.convergence


def test_refine_keeps_the_shortest_and_never_lengthens() -> None:
    problem = paper_problems("small")[0]
    result = registry.get("pso").solve(problem, PlannerSettings(10, 10, refine=True), np.random.default_rng(1))
    assert result.status == "ok"
    assert result.cost_m <= result.stats["paper_cost_m"] + 1e-9
    assert path_collision_free(problem.world, result.path_m)


def test_fitness_is_eq3_after_obstacle_handling() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("b", (4, 4, 0), (6, 6, 10)),))
    problem = Problem(world, np.zeros(3), np.array([10.0, 10.0, 0.0]))
    fitness = WaypointFitness(problem, 1, PathArchive(2))
    # A waypoint off the obstacle: two straight legs, exactly Eq. 3.
    clear = np.array([[10.0, 0.0, 0.0]])
    assert fitness(clear)[0] == pytest.approx(20.0)
    # A waypoint inside the box is relocated to a corner, then legs are mended: a finite,
    # feasible length, never shorter than the straight line.
    inside = np.array([[5.0, 5.0, 5.0]])
    cost = fitness(inside)[0]
    assert math.sqrt(200.0) <= cost < INFEASIBLE_OFFSET_M
    paths, costs, _ = fitness.mend(inside)
    assert path_collision_free(world, paths[0])
    assert costs[0] == pytest.approx(path_length_m(paths[0]))
    assert fitness.archive.items[0][0] == pytest.approx(cost)


def test_unmendable_paths_are_penalised_and_ranked() -> None:
    # A wall across the whole map: nothing can get round it.
    world = World((0, 0, 0), (10, 10, 10), (Box("wall", (5, 0, 0), (5, 10, 10)),))
    problem = Problem(world, np.array([1.0, 5.0, 5.0]), np.array([9.0, 5.0, 5.0]))
    fitness = WaypointFitness(problem, 2, PathArchive(2))
    one_crossing = np.array([[2.0, 5.0, 5.0, 3.0, 5.0, 5.0]])
    three_crossings = np.array([[6.0, 5.0, 5.0, 4.0, 5.0, 5.0]])
    f1, f3 = fitness(np.vstack([one_crossing, three_crossings]))
    assert INFEASIBLE_OFFSET_M < f1 < f3
    assert as_convergence((f1, 12.0)) == (math.inf, 12.0)
    result = WaypointMetaheuristic("gwo").solve(problem, SMALL_BUDGET, np.random.default_rng(0))
    assert result.status == "no_path"
    assert all(math.isinf(c) for c in result.convergence)


def test_archive_keeps_the_best_distinct() -> None:
    archive = PathArchive(2)
    for cost in (5.0, 3.0, 3.0, 4.0, 9.0):
        archive.offer(cost, np.full((2, 3), cost))
    assert [c for c, _ in archive.items] == [3.0, 4.0]


def test_options_are_rejected() -> None:
    problem = paper_problems("small")[0]
    with pytest.raises(ValueError, match="no options"):
        registry.get("woa").solve(problem, PlannerSettings(10, 2, options={"a": 1}), np.random.default_rng(0))
