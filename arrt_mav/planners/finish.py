"""The ending every planner shares: deadline, post-optimisation of its candidates, final check.

A planner searches until its budget (iterations, samples) or `settings.time_limit_s` ends —
the idea of OMPL's termination condition — and hands its candidates, best first, to
`finish_plan`: with `settings.refine` each is post-optimised (refine.py) while time remains
and the shortest kept; the winner must pass the world checker's final check (both
independent checkers, the bounds, the 1e-6 m margin); the result says which candidate won.
No candidate means `no_path`, with `stats["no_path_reason"]` "deadline" (the user's time limit
ended the search) or "budget" (its iterations or samples ended without one); a planner that
proves start and goal apart says "disconnected".
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path, path_length_m
from arrt_mav.planners.checker import WorldChecker, world_checker


class Deadline:
    """Wall-clock budget from construction; `limit_s` None = no limit."""

    def __init__(self, limit_s: float | None) -> None:
        self.started_s = time.perf_counter()
        self.limit_s = limit_s

    def elapsed_s(self) -> float:
        return time.perf_counter() - self.started_s

    def expired(self) -> bool:
        return self.limit_s is not None and self.elapsed_s() >= self.limit_s


def problem_checker(problem: Problem) -> WorldChecker:
    """The checker handed in with the problem, else the world's (built once per world)."""
    given = getattr(problem, "checker", None)
    return given if given is not None else world_checker(problem.world)


def finish_plan(
    problem: Problem,
    settings: PlannerSettings,
    candidates: Sequence[np.ndarray],
    convergence: tuple[float, ...],
    deadline: Deadline,
    stats: dict,
    checker: WorldChecker | None = None,
) -> PlanResult:
    """Refine the candidates (best first) when asked, keep the shortest, check it, build the result.

    stats gains `paper_cost_m` (the first candidate's length, before refinement),
    `refined_candidates` and `winner` (the index of the candidate the path came from);
    `timed_out` when the deadline cut the search or the refinement short."""
    checker = problem_checker(problem) if checker is None else checker
    candidates = [np.asarray(c, dtype=float) for c in candidates if c is not None]
    if deadline.expired():
        stats["timed_out"] = True
    if not candidates:  # the search's budget ended (its iterations, samples) or the user's deadline did
        stats.setdefault("no_path_reason", "deadline" if stats.get("timed_out") else "budget")
        return no_path(deadline.elapsed_s(), convergence, **stats)
    best_path, best_cost, winner = candidates[0], path_length_m(candidates[0]), 0
    stats["paper_cost_m"] = best_cost
    refined = 0
    if settings.refine:
        from arrt_mav.planners.refine import refine_path

        for k, candidate in enumerate(candidates):
            if deadline.expired():
                stats["timed_out"] = True
                break
            path = refine_path(candidate, problem.world, world_checker=checker)
            refined += 1
            cost = path_length_m(path)
            if cost < best_cost:
                best_path, best_cost, winner = path, cost, k
        stats["refined_candidates"] = refined
    stats["winner"] = winner
    if not checker.final_check(best_path):
        return no_path(deadline.elapsed_s(), convergence, reason="final check failed", **stats)
    return PlanResult("ok", best_path, path_length_m(best_path), convergence, deadline.elapsed_s(), stats)
