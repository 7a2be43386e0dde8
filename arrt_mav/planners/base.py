"""The planner seam, after OMPL: a problem, settings, a seeded rng in; a PlanResult out.

Each planner's `solve` builds one `termination.Termination` from the settings (the user's
`time_limit_s`, a `work_budget`) and passes it to everything that may end the search early."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Literal, Protocol

import numpy as np

from arrt_mav.world import World

if TYPE_CHECKING:
    from arrt_mav.planners.checker import ValidityChecker

Status = Literal["ok", "no_path"]


@dataclass(frozen=True)
class Problem:
    """Plan from `start_m` to `goal_m` (map frame) inside `world` (its clearance applies).

    `checker`: the world's validity checker (`planners.checker.ValidityChecker`, e.g. its
    `WorldChecker`), to share one across problems of the same world; None = the planner takes
    `world_checker(world)` (built once per world)."""

    world: World
    start_m: np.ndarray
    goal_m: np.ndarray
    checker: ValidityChecker | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_m", np.asarray(self.start_m, dtype=float))
        object.__setattr__(self, "goal_m", np.asarray(self.goal_m, dtype=float))


@dataclass(frozen=True)
class PlannerSettings:
    population: int = 25
    iterations: int = 40
    stations: int = 5
    refine: bool = True  # post-optimisation (planners/refine.py); False = the method alone (--paper)
    time_limit_s: float | None = None  # the user's deadline, s (termination.py); None: no clock decides
    work_budget: int | None = None  # steps of work in total (termination.py); None: each search's own budgets
    options: dict = field(default_factory=dict)  # planner-specific knobs, documented by each planner

    def __post_init__(self) -> None:
        if self.population < 4:
            raise ValueError(f"population must be >= 4 (a pack needs alpha, beta, delta and one more), got {self.population}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.stations < 1:
            raise ValueError(f"stations must be >= 1, got {self.stations}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        if self.work_budget is not None and not (isinstance(self.work_budget, int) and self.work_budget >= 1):
            raise ValueError(f"work_budget must be an integer >= 1 or None, got {self.work_budget!r}")


@dataclass(frozen=True)
class PlanResult:
    status: Status
    path_m: np.ndarray  # (K, 3) map frame, first = start, last = goal; empty (0, 3) when no_path
    cost_m: float  # Eq. 3 path length; inf when no_path
    convergence: tuple[float, ...] = ()  # best cost per iteration (inf while none feasible)
    time_s: float = 0.0
    stats: dict = field(default_factory=dict)


class Planner(Protocol):
    name: str

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult: ...


def path_length_m(path_m: np.ndarray) -> float:
    """Eq. 3: the sum of Euclidean leg lengths."""
    path = np.asarray(path_m, dtype=float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


#: `PlanResult.stats["no_path_reason"]` in words, for messages.
NO_PATH_WORDS = {
    "disconnected": "start and goal are not connected in the planning world",
    "deadline": "the time limit ended the search before it found one",
    "budget": "the search's work budget ended before it found one (more population or iterations may)",
}


def no_path_words(result: "PlanResult") -> str:
    """Why `result` has no path, in words ("" when it does not say)."""
    return NO_PATH_WORDS.get(str(result.stats.get("no_path_reason")), "")


def no_path(time_s: float = 0.0, convergence: tuple[float, ...] = (), **stats: object) -> PlanResult:
    return PlanResult("no_path", np.zeros((0, 3)), float("inf"), convergence, time_s, dict(stats))


PlannerFactory = Callable[[], Planner]
