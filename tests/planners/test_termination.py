"""One termination condition (planners/termination.py): the user's deadline and a work budget,
handed by every planner to its own loop, the global stage, refine and finish_plan.

Deadlines are tested with a fake clock here and with a 1 µs limit in test_deadlines.py; work
budgets are counted steps, so every outcome below is the same on any machine."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings
from arrt_mav.planners.global_stage import global_shortest_path
from arrt_mav.planners.refine import refine_path
from arrt_mav.planners.termination import Terminated, Termination
from arrt_mav.resources import shipped_mission
from arrt_mav.world import load_mission

from planner_checks import paper_problems  # noqa: E402


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_deadline_and_budget_each_end_it_with_their_reason():
    clock = FakeClock()
    t = Termination(2.0, work_budget=3, clock=clock)
    assert t.deadline_s == 102.0 and t.remaining_s() == 2.0 and not t()
    t.spend(2)
    assert t.steps_left == 1 and t.reason() is None
    t.spend()
    assert t.reason() == "budget"
    clock.now_s = 102.5
    assert t.reason() == "deadline" and t.remaining_s() == 0.0  # the deadline is named first
    with pytest.raises(Terminated) as ended:
        t.check()
    assert ended.value.reason == "deadline"


def test_never_never_holds():
    t = Termination.never()
    t.spend(10**9)
    assert not t() and t.deadline_s is None and t.remaining_s() is None and t.steps_left == np.inf


@pytest.mark.parametrize("bad", [dict(time_limit_s=-1.0), dict(work_budget=-1), dict(work_budget=1.5)])
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError):
        Termination(**bad)


def test_settings_refuse_a_bad_work_budget():
    with pytest.raises(ValueError, match="work_budget"):
        PlannerSettings(work_budget=0)


@pytest.mark.parametrize("algorithm", ["adapted-rrt-exgwo", "gwo", "rrt-star"])
def test_a_work_budget_ends_the_search_the_same_way_every_run(algorithm):
    """Fewer steps than the search's own iterations: it stops early, and the same seed and budget
    give the same path (no clock decides it)."""
    problem = paper_problems("small")[0]
    budgeted = PlannerSettings(population=8, iterations=20, refine=False, work_budget=3)
    full = PlannerSettings(population=8, iterations=20, refine=False)
    planner = registry.get(algorithm)
    a = planner.solve(problem, budgeted, np.random.default_rng(5))
    b = planner.solve(problem, budgeted, np.random.default_rng(5))
    c = planner.solve(problem, full, np.random.default_rng(5))
    assert a.status == b.status
    np.testing.assert_array_equal(a.path_m, b.path_m)
    assert a.convergence == b.convergence
    assert len(a.convergence) == len(c.convergence)  # the curve keeps its length, the best repeated
    assert a.convergence[-1] == a.convergence[3] and "timed_out" not in a.stats
    if a.status == "ok":
        assert a.cost_m >= c.cost_m - 1e-9
    else:
        assert a.stats["no_path_reason"] == "budget"


def test_refine_stops_between_rounds_when_the_budget_is_spent():
    problem = paper_problems("small")[0]
    found = registry.get("adapted-rrt-exgwo").solve(problem, PlannerSettings(population=8, iterations=5, refine=False),
                                                  np.random.default_rng(1))
    assert found.status == "ok"
    spent = Termination(work_budget=0)
    np.testing.assert_array_equal(
        refine_path(found.path_m, problem.world, termination=spent), refine_path(found.path_m, problem.world, max_rounds=0))
    counted = Termination()
    refine_path(found.path_m, problem.world, termination=counted)
    assert 1 <= counted.work_done <= 3  # one step a round, at most DEFAULT_MAX_ROUNDS


def test_the_global_stage_says_budget_when_the_work_budget_ends_it():
    mission = load_mission(shipped_mission("hard-enclosure-side-1"))  # five inclusion rounds
    v = mission.vehicles[0]
    free = global_shortest_path(mission.world, v.start_m, v.goal_m)
    assert free.path_m is not None and free.rounds >= 2
    cut = global_shortest_path(mission.world, v.start_m, v.goal_m, termination=Termination(work_budget=1))
    assert cut.path_m is None and cut.stopped == "budget" and cut.rounds == 1
