"""time_limit_s is a termination condition for every search planner: when it has passed, the
planner returns its best path so far (checked like any other), or no_path when it has none.

The budget here is 1 microsecond, which has always passed by the first check, so the outcome
does not depend on the machine's speed."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.collision import path_collision_free
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem

from planner_checks import paper_problems  # noqa: E402

TINY_S = 1e-6


@pytest.mark.parametrize("algorithm", ["adapted-rrt-exgwo", "adapted-rrt-igwo", "gwo", "pso"])
@pytest.mark.parametrize("refine", [False, True])
def test_population_planners_return_their_best_so_far(algorithm: str, refine: bool) -> None:
    problem = paper_problems("small")[0]
    settings = PlannerSettings(population=25, iterations=40, refine=refine, time_limit_s=TINY_S)
    result = registry.get(algorithm).solve(problem, settings, np.random.default_rng(3))
    assert result.stats.get("timed_out") is True
    full = registry.get(algorithm).solve(problem, PlannerSettings(population=25, iterations=40, refine=refine),
                                         np.random.default_rng(3))
    if result.status == "ok":  # the first population's best: a valid path, no better than the full run's
        assert path_collision_free(problem.world, result.path_m)
        np.testing.assert_array_equal(result.path_m[0], problem.start_m)
        np.testing.assert_array_equal(result.path_m[-1], problem.goal_m)
        assert result.cost_m >= full.cost_m - 1e-9
        assert result.stats.get("refined_candidates", 0) == 0  # no time left to refine
    else:
        assert result.status == "no_path" and result.stats["no_path_reason"] == "deadline"
    assert "timed_out" not in full.stats


@pytest.mark.parametrize("algorithm", ["rrt-star", "bpib-rrt-star", "tgsrt"])
def test_sampling_planners_stop_at_the_deadline(algorithm: str) -> None:
    problem = paper_problems("medium")[0]
    settings = PlannerSettings(population=25, iterations=40, time_limit_s=TINY_S)
    result = registry.get(algorithm).solve(problem, settings, np.random.default_rng(3))
    assert result.stats["samples_used"] < 25 * 40
    assert result.status in ("ok", "no_path")
    if result.status == "ok":
        assert path_collision_free(problem.world, result.path_m)


def test_a_problem_without_a_path_found_in_time_is_no_path() -> None:
    world = paper_problems("crowded")[0].world
    problem = Problem(world, np.array([0.0, 0.0, 0.0]), np.array([100.0, 100.0, 0.0]))
    result = registry.get("rrt-star").solve(problem, PlannerSettings(time_limit_s=TINY_S), np.random.default_rng(0))
    assert result.status == "no_path" and np.isinf(result.cost_m) and len(result.path_m) == 0
    assert result.stats["no_path_reason"] == "deadline"


def _city_100_problem() -> Problem:
    from arrt_mav.maps.hard import hard_case
    from arrt_mav.world import World

    case = hard_case("hard-city-100")
    v = case.vehicles[0]
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    return Problem(world, np.array(v.start_m, float), np.array(v.goal_m, float))


def test_the_visibility_planner_stops_at_its_deadline() -> None:
    # a fine graph: the lazy search pops far more pairs than it takes to look at the clock
    settings = PlannerSettings(time_limit_s=TINY_S, options={"edge_spacing_m": 5.0})
    result = registry.get("visibility").solve(_city_100_problem(), settings, np.random.default_rng(0))
    assert result.status == "no_path" and result.stats["reason"] == "time limit reached"
    assert result.stats["no_path_reason"] == "deadline"


def test_the_visibility_planner_within_its_deadline_finds_the_graphs_shortest_path() -> None:
    problem = _city_100_problem()
    planner = registry.get("visibility")
    unbounded = planner.solve(problem, PlannerSettings(), np.random.default_rng(0))
    bounded = planner.solve(problem, PlannerSettings(time_limit_s=600.0), np.random.default_rng(0))
    assert unbounded.status == bounded.status == "ok"
    assert path_collision_free(problem.world, bounded.path_m)
    # one slid edge sequence against several: never shorter, and the same graph path underneath
    assert unbounded.cost_m - 1e-9 <= bounded.cost_m <= unbounded.cost_m * 1.01


def test_adapted_rrt_cut_by_the_deadline_in_its_global_stage_says_deadline(monkeypatch) -> None:
    """No candidate of the method and the global stage stopped by the user's clock: 'deadline'.
    Without a deadline the same problem is solved: no clock of its own decides it."""
    from arrt_mav.planners import adapted_rrt

    problem = _city_100_problem()
    settings = PlannerSettings(population=4, iterations=1, time_limit_s=TINY_S)
    monkeypatch.setattr(adapted_rrt._Archive, "offer", lambda self, cost, path: None)  # the method finds nothing
    result = registry.get("adapted-rrt-exgwo").solve(problem, settings, np.random.default_rng(0))
    assert result.status == "no_path" and result.stats["no_path_reason"] == "deadline"
    untimed = registry.get("adapted-rrt-exgwo").solve(problem, PlannerSettings(population=4, iterations=1),
                                                      np.random.default_rng(0))
    assert untimed.status == "ok" and untimed.stats["winner_source"] == "global"
