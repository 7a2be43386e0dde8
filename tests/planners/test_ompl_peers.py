"""Optional OMPL peers: valid paths on the paper maps with our exact motion checks. Skipped when
the `ompl` package is not installed. Time-limited OMPL runs are not reproducible, so only
validity is tested, not determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ompl")

from arrt_mav.collision import NumpyChecker, path_collision_free  # noqa: E402
from arrt_mav.planners import registry  # noqa: E402
from arrt_mav.planners.base import PlannerSettings, Problem  # noqa: E402
from arrt_mav.planners.ompl_peers import PEERS, CostTrace, OmplSetup  # noqa: E402
from arrt_mav.planners.checker import EdgeChecker  # noqa: E402
from arrt_mav.planners.checker import planning_box_arrays  # noqa: E402
from arrt_mav.world import Box, World, load_mission  # noqa: E402

from planner_checks import MISSIONS, assert_valid_plan, paper_problems  # noqa: E402
# A work budget ends the search (the time limit only stops a hang), so a busy machine changes nothing.
FAST = PlannerSettings(population=10, iterations=10, refine=False, time_limit_s=60.0,
                       options={"max_edge_checks": 3000})


def test_all_peers_are_registered() -> None:
    assert set(PEERS) <= set(registry.available())
    assert set(registry._OPTIONAL_MODULES["arrt_mav.planners.ompl_peers"][1]) == set(PEERS)  # listed without importing
    assert set(PEERS) == {"ompl-rrtconnect", "ompl-rrtstar", "ompl-informed-rrtstar", "ompl-bitstar"}


@pytest.mark.parametrize("map_name", ["small", "medium"])
@pytest.mark.parametrize("name", sorted(PEERS))
def test_paper_maps_valid_paths(name: str, map_name: str) -> None:
    planner = registry.get(name)
    for k, problem in enumerate(paper_problems(map_name)):
        result = planner.solve(problem, FAST, np.random.default_rng(k))
        assert_valid_plan(result, problem, FAST.iterations)
        assert result.stats["ompl_status"] == "Exact solution"


def test_refine_is_applied_and_never_lengthens() -> None:
    problem = paper_problems("small")[0]
    settings = PlannerSettings(population=10, iterations=5, refine=True, time_limit_s=60.0,
                               options={"max_edge_checks": 3000})
    result = registry.get("ompl-rrtconnect").solve(problem, settings, np.random.default_rng(0))
    assert result.status == "ok"
    assert result.cost_m <= result.stats["paper_cost_m"] + 1e-9
    assert path_collision_free(problem.world, result.path_m)


def test_motion_validator_is_our_exact_check() -> None:
    world = load_mission(MISSIONS / "paper-medium.yaml").world
    edges = EdgeChecker(world)
    setup = OmplSetup(paper_problems("medium")[0], edges)
    rng = np.random.default_rng(4)
    a = rng.random((400, 3)) * 100
    b = np.clip(a + rng.uniform(-30, 30, a.shape), 0, 100)
    expected = NumpyChecker.from_box_arrays(*planning_box_arrays(world)).segments_free(a, b)
    s1, s2 = setup.space.allocState(), setup.space.allocState()
    got = []
    for p, q in zip(a, b):
        for axis in range(3):
            s1[axis], s2[axis] = float(p[axis]), float(q[axis])
        got.append(setup.si.checkMotion(s1, s2))
    np.testing.assert_array_equal(got, expected)
    assert not expected.all() and expected.any()


def test_an_impossible_problem_is_no_path() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("wall", (5, 0, 0), (5, 10, 10)),))
    problem = Problem(world, np.array([1.0, 5.0, 5.0]), np.array([9.0, 5.0, 5.0]))
    settings = PlannerSettings(population=10, iterations=4, refine=False, time_limit_s=0.02)
    for name in ("ompl-rrtconnect", "ompl-rrtstar"):
        result = registry.get(name).solve(problem, settings, np.random.default_rng(0))
        assert result.status == "no_path"
        assert all(math.isinf(c) for c in result.convergence)


def test_goal_inside_an_obstacle_is_no_path_without_planning() -> None:
    world = World((0, 0, 0), (10, 10, 10), (Box("b", (4, 4, 4), (6, 6, 6)),))
    problem = Problem(world, np.zeros(3), np.array([5.0, 5.0, 5.0]))
    result = registry.get("ompl-bitstar").solve(problem, FAST, np.random.default_rng(0))
    assert result.status == "no_path"
    assert "goal" in result.stats["reason"]


def test_the_edge_check_budget_ends_the_search_whatever_the_clock() -> None:
    problem = paper_problems("small")[0]
    settings = PlannerSettings(population=10, iterations=4, refine=False, time_limit_s=600.0,
                               options={"max_edge_checks": 500})
    result = registry.get("ompl-rrtstar").solve(problem, settings, np.random.default_rng(0))
    # RRT* would use the whole 600 s; the budget ends it after its 500th check (OMPL checks a
    # sample's near neighbours in one go, so it may overshoot by one sample's checks)
    assert 500 <= result.stats["edge_checks"] < 2000


def test_cost_trace_slots() -> None:
    trace = CostTrace(budget_s=1.0, slots=4)
    trace.best = [math.inf, 12.0]
    assert trace.convergence(11.0) == (math.inf, 12.0, 11.0, 11.0)
