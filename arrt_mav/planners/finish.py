"""The ending every planner shares: post-optimisation of its candidates, final check.

A planner searches until its own budget (iterations, samples) ends or its `Termination`
(termination.py: the user's deadline, a work budget) holds, and hands its candidates, best
first, to `finish_plan`: with `settings.refine` each is post-optimised (refine.py, under the
same termination) until that holds, and the shortest kept; the winner must pass the world checker's final check (both
independent checkers, the bounds, the 1e-6 m margin); the result says which candidate won.
No candidate means `no_path`, with `stats["no_path_reason"]` "deadline" (the user's time limit
ended the search) or "budget" (its iterations, samples or work budget ended without one); a
planner that proves start and goal apart says "disconnected".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path, path_length_m
from arrt_mav.planners.checker import WorldChecker, world_checker
from arrt_mav.planners.refine import refine_path
from arrt_mav.planners.termination import Termination


def problem_checker(problem: Problem) -> WorldChecker:
    """The checker handed in with the problem, else the world's (built once per world)."""
    given = getattr(problem, "checker", None)
    return given if given is not None else world_checker(problem.world)


def finish_plan(
    problem: Problem,
    settings: PlannerSettings,
    candidates: Sequence[np.ndarray],
    convergence: tuple[float, ...],
    termination: Termination,
    stats: dict,
    checker: WorldChecker | None = None,
) -> PlanResult:
    """Refine the candidates (best first) when asked, keep the shortest, check it, build the result.

    stats gains `paper_cost_m` (the first candidate's length, before refinement),
    `refined_candidates` and `winner` (the index of the candidate the path came from);
    `timed_out` when the deadline cut the search or the refinement short."""
    checker = problem_checker(problem) if checker is None else checker
    candidates = [np.asarray(c, dtype=float) for c in candidates if c is not None]
    if termination.deadline_passed():
        stats["timed_out"] = True
    if not candidates:  # the search's budget ended (its iterations, samples) or the user's deadline did
        stats.setdefault("no_path_reason", "deadline" if stats.get("timed_out") else "budget")
        return no_path(termination.elapsed_s(), convergence, **stats)
    best_path, best_cost, winner = candidates[0], path_length_m(candidates[0]), 0
    stats["paper_cost_m"] = best_cost
    refined = 0
    if settings.refine:
        for k, candidate in enumerate(candidates):
            if termination():
                if termination.deadline_passed():
                    stats["timed_out"] = True
                break
            path = refine_path(candidate, problem.world, world_checker=checker, termination=termination)
            refined += 1
            cost = path_length_m(path)
            if cost < best_cost:
                best_path, best_cost, winner = path, cost, k
        stats["refined_candidates"] = refined
    stats["winner"] = winner
    if not checker.final_check(best_path):
        return no_path(termination.elapsed_s(), convergence, reason="final check failed", **stats)
    return PlanResult("ok", best_path, path_length_m(best_path), convergence, termination.elapsed_s(), stats)
