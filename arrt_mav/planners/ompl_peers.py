"""Optional OMPL peers: RRT-Connect (+ path simplification), RRT*, Informed RRT* and BIT* from
the Open Motion Planning Library, on our problem and our exact collision checks.

Importing this module raises ImportError when the `ompl` package (2.x, nanobind bindings) is
not installed; the registry then simply has no `ompl-*` planners.

- State space: RealVectorStateSpace(3) bounded by the map; objective: path length (Eq. 3).
- Validity: a state is valid if the planning boxes leave the point free; a motion is valid if our
  exact edge check says the segment is free (`checker.EdgeChecker`: the planning boxes'
  broad phase and exact slab test). It is a Python `MotionValidator` subclass set on
  the SpaceInformation, so OMPL never samples along edges: its checks are exactly ours.
- Budget: `settings.time_limit_s` (default DEFAULT_TIME_LIMIT_S); OMPL planners run on time,
  not on population x iterations. Option `max_edge_checks` adds a work budget (motion checks),
  which ends the search first on any machine: tests use it so that a busy machine changes
  nothing. RRT-Connect stops at its first solution, which
  `PathSimplifier.simplifyMax` then shortens; the asymptotically optimal planners use the
  whole budget.
- Convergence: the budget is spent in `settings.iterations` consecutive `solve` calls of
  equal length (OMPL planners continue their search across calls), and the best cost is read
  after each (inf before the first solution); the last entry is the planner's own final cost
  (after RRT-Connect's simplification, before any refine).
- Randomness: OMPL seeds all its generators from one process-wide seed that can be set only
  before OMPL first draws a random number, so the first solve in a process seeds it from the
  `rng` passed in; later solves cannot be reseeded, and time-limited runs are not
  reproducible anyway. `stats["ompl_seed"]` records the process seed.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path, path_length_m
from arrt_mav.planners.checker import EdgeChecker
from arrt_mav.planners.finish import finish_plan, problem_checker
from arrt_mav.planners.registry import register
from arrt_mav.planners.termination import Termination

DEFAULT_TIME_LIMIT_S = 0.1
ENDPOINT_TOL_M = 1e-9

ou.setLogLevel(ou.LOG_WARN)  # OMPL's Info lines go to stdout, which `plan --json` owns

_process_seed: int | None = None


def seed_ompl_once(rng: np.random.Generator) -> int:
    """Seed OMPL's process-wide generator the first time; return the seed in force."""
    global _process_seed
    if _process_seed is None:
        _process_seed = int(rng.integers(1, 2**31 - 1))
        ou.RNG.setSeed(_process_seed)
    return _process_seed


def state_point_m(state: ob.State) -> np.ndarray:
    return np.array([state[0], state[1], state[2]], dtype=float)


class ExactMotionValidator(ob.MotionValidator):
    """OMPL's motion check answered by our exact segment test."""

    def __init__(self, si: ob.SpaceInformation, edges: EdgeChecker) -> None:
        super().__init__(si)
        self.edges = edges

    def checkMotion(self, s1: ob.State, s2: ob.State, *last_valid: object) -> bool:  # noqa: N802 (OMPL's name)
        # The (s1, s2, lastValid) overload is not used by these planners; if it were, the
        # answer stays exact but lastValid is left untouched.
        return self.edges.free(state_point_m(s1), state_point_m(s2))


class OmplSetup:
    """Space, validity, problem definition for one Problem; keeps the Python objects OMPL
    calls back alive for the duration of a solve."""

    def __init__(self, problem: Problem, edges: EdgeChecker) -> None:
        world = problem.world
        self.space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        for axis in range(3):
            bounds.setLow(axis, float(world.bounds_min_m[axis]))
            bounds.setHigh(axis, float(world.bounds_max_m[axis]))
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        self._valid = lambda state: edges.point_free(state_point_m(state))
        self.si.setStateValidityChecker(self._valid)
        self.validator = ExactMotionValidator(self.si, edges)
        self.si.setMotionValidator(self.validator)
        self.si.setup()
        self.pdef = ob.ProblemDefinition(self.si)
        start, goal = self.space.allocState(), self.space.allocState()
        for axis in range(3):
            start[axis] = float(problem.start_m[axis])
            goal[axis] = float(problem.goal_m[axis])
        self.pdef.setStartAndGoalStates(start, goal)
        self.pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(self.si))


class CostTrace:
    """OMPL's best cost at `slots` evenly spaced instants of the budget.

    The 2.x bindings take no Python intermediate-solution callback and RRT* publishes its
    solution only when `solve` returns, so the budget is spent in `slots` consecutive `solve`
    calls (OMPL planners continue their search across calls) and the cost read after each."""

    def __init__(self, budget_s: float, slots: int, edges: EdgeChecker | None = None,
                 max_edge_checks: int | None = None) -> None:
        self.budget_s = budget_s
        self.slots = slots
        self.started_s = time.perf_counter()
        self.best: list[float] = []
        self.edges = edges
        self.max_edge_checks = max_edge_checks

    def _work_done(self, share: float) -> bool:
        return self.max_edge_checks is not None and self.edges.checks >= self.max_edge_checks * share

    def slot_deadline(self) -> Callable[[], bool]:
        """A termination condition for the next slot: true once its instant has passed (or its
        share of the edge checks has been made)."""
        share = (len(self.best) + 1) / self.slots
        end_s = self.started_s + self.budget_s * share
        return lambda: time.perf_counter() >= end_s or self._work_done(share)

    def record(self, pdef: ob.ProblemDefinition) -> None:
        cost = float(pdef.getSolutionPath().length()) if pdef.hasExactSolution() else math.inf
        self.best.append(min(cost, self.best[-1]) if self.best else cost)

    @property
    def done(self) -> bool:
        return (len(self.best) >= self.slots or time.perf_counter() - self.started_s >= self.budget_s
                or self._work_done(1.0))

    def convergence(self, final_cost_m: float) -> tuple[float, ...]:
        """One best-so-far cost per slot; slots after the search stopped (RRT-Connect stops at
        its first solution) and the last one hold the returned path's cost."""
        out = self.best[: self.slots]
        out = out + [final_cost_m] * (self.slots - len(out))
        out[-1] = min(out[-1], final_cost_m)
        return tuple(out)


def path_points_m(path: og.PathGeometric) -> np.ndarray:
    return np.array([state_point_m(path.getState(k)) for k in range(path.getStateCount())])


def snap_endpoints(path_m: np.ndarray, problem: Problem) -> np.ndarray | None:
    """The path with its ends exactly at S and D, or None if OMPL's ends are elsewhere."""
    if len(path_m) < 2:
        return None
    if np.max(np.abs(path_m[0] - problem.start_m)) > ENDPOINT_TOL_M or np.max(np.abs(path_m[-1] - problem.goal_m)) > ENDPOINT_TOL_M:
        return None
    out = path_m.copy()
    out[0], out[-1] = problem.start_m, problem.goal_m
    return out


PlannerFactory = Callable[[ob.SpaceInformation], ob.Planner]


class OmplPeer:
    """One OMPL planner behind our planner seam."""

    def __init__(self, name: str, factory: PlannerFactory, first_solution_only: bool) -> None:
        self.name = name
        self._factory = factory
        self._first_solution_only = first_solution_only  # RRT-Connect: stop, then simplify

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        # The time budget is OMPL's own termination condition of its search; the refine after it
        # is not cut (the termination handed to finish_plan never holds; it keeps the clock).
        clock = Termination.never()
        unknown = set(settings.options) - {"max_edge_checks"}
        if unknown:
            raise ValueError(f"{self.name} takes only the option max_edge_checks, got {sorted(unknown)}")
        max_checks = settings.options.get("max_edge_checks")
        budget_s = settings.time_limit_s or DEFAULT_TIME_LIMIT_S
        seed = seed_ompl_once(rng)
        checker = problem_checker(problem)
        edges = EdgeChecker(checker)
        reason = checker.endpoint_problem(problem.start_m, problem.goal_m)
        if reason is not None:
            return no_path(clock.elapsed_s(), (math.inf,) * settings.iterations, reason=reason)
        path, trace, status = self._plan(problem, edges, budget_s, settings.iterations, max_checks)
        stats: dict = {"ompl_status": status, "ompl_seed": seed, "time_limit_s": budget_s, "edge_checks": edges.checks}
        if path is None:
            return no_path(clock.elapsed_s(), (math.inf,) * settings.iterations, **stats)
        convergence = trace.convergence(path_length_m(path))
        return finish_plan(problem, settings, [path], convergence, clock, stats, checker)

    def _plan(self, problem: Problem, edges: EdgeChecker, budget_s: float, slots: int,
              max_edge_checks: int | None = None) -> tuple[np.ndarray | None, CostTrace, str]:
        setup = OmplSetup(problem, edges)
        planner = self._factory(setup.si)
        planner.setProblemDefinition(setup.pdef)
        planner.setup()
        trace = CostTrace(budget_s, slots, edges, max_edge_checks)
        status = ob.PlannerStatus()
        while not trace.done:
            status = planner.solve(ob.PlannerTerminationCondition(trace.slot_deadline()))
            trace.record(setup.pdef)
            if self._first_solution_only and setup.pdef.hasExactSolution():
                break
        path = None
        if setup.pdef.hasExactSolution():
            solution = setup.pdef.getSolutionPath()
            if self._first_solution_only:
                og.PathSimplifier(setup.si).simplifyMax(solution)
            path = snap_endpoints(path_points_m(solution), problem)
        planner.clear()
        return path, trace, status.asString()


PEERS: dict[str, tuple[PlannerFactory, bool]] = {
    "ompl-rrtconnect": (og.RRTConnect, True),
    "ompl-rrtstar": (og.RRTstar, False),
    "ompl-informed-rrtstar": (og.InformedRRTstar, False),
    "ompl-bitstar": (og.BITstar, False),
}

for _name, (_factory, _first_only) in PEERS.items():
    register(_name, lambda n=_name, f=_factory, s=_first_only: OmplPeer(n, f, s))

