"""When a search stops: one termination condition, after OMPL's `PlannerTerminationCondition`.

A planner builds one `Termination` from its settings when `solve` starts and hands the same
object to everything that may stop early: its own loop, the global stage (its inclusion rounds
and whole-world search), `refine_path` and `finish_plan`. It holds two things:

- the **deadline**: `settings.time_limit_s` from the start, the only wall clock that may decide
  a result, and only because the user gave it (DESIGN.md §2); None = no deadline;
- the **work budget**: `settings.work_budget` steps in total, None = none beyond each search's
  own (iterations, samples, rounds, pops). A step is one unit of a loop that can end a search:
  an Adapted-RRT iteration, a call of a waypoint optimiser's objective (one population), a block
  of RRT samples, a round of the global stage or of refine. Work is the same on any machine, so
  a work budget keeps results deterministic where a deadline cannot.

`reason()` says which ended it ("deadline" or "budget", the `no_path_reason` words); code that
cannot return from deep inside a loop (an objective called by an optimiser) raises `Terminated`.
Numba kernels take `deadline_s` (a `time.perf_counter()` instant) as a plain number.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Literal

Reason = Literal["deadline", "budget"]


class Terminated(Exception):
    """Raised inside a search once its termination condition holds; `reason` says which part."""

    def __init__(self, reason: Reason) -> None:
        super().__init__(f"search ended by its {reason}")
        self.reason = reason


class Termination:
    """A deadline (seconds from construction) and a work budget (steps); either may be None."""

    def __init__(self, time_limit_s: float | None = None, work_budget: int | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if time_limit_s is not None and not time_limit_s >= 0:
            raise ValueError(f"time_limit_s must be >= 0 or None, got {time_limit_s}")
        if work_budget is not None and not (isinstance(work_budget, int) and work_budget >= 0):
            raise ValueError(f"work_budget must be an integer >= 0 or None, got {work_budget!r}")
        self._clock = clock
        self.started_s = clock()
        self.time_limit_s = time_limit_s
        self.work_budget = work_budget
        self.work_done = 0

    @classmethod
    def from_settings(cls, settings) -> "Termination":
        """The condition `PlannerSettings` asks for (`time_limit_s`, `work_budget`)."""
        return cls(settings.time_limit_s, getattr(settings, "work_budget", None))

    @classmethod
    def never(cls) -> "Termination":
        """No deadline and no budget: the search runs to its own end."""
        return cls()

    # ------------------------------------------------------------------ clock

    @property
    def deadline_s(self) -> float | None:
        """The deadline as a `time.perf_counter()` instant (for kernels), None without one."""
        return None if self.time_limit_s is None else self.started_s + self.time_limit_s

    def elapsed_s(self) -> float:
        return self._clock() - self.started_s

    def remaining_s(self) -> float | None:
        """Seconds left before the deadline (0 once passed), None without a deadline."""
        return None if self.time_limit_s is None else max(0.0, self.time_limit_s - self.elapsed_s())

    def deadline_passed(self) -> bool:
        return self.time_limit_s is not None and self.elapsed_s() >= self.time_limit_s

    # ------------------------------------------------------------------- work

    def spend(self, steps: int = 1) -> None:
        """Count `steps` steps of work done."""
        self.work_done += steps

    def budget_spent(self) -> bool:
        return self.work_budget is not None and self.work_done >= self.work_budget

    @property
    def steps_left(self) -> float:
        """Steps before the budget is spent (inf without one)."""
        return math.inf if self.work_budget is None else max(0, self.work_budget - self.work_done)

    # ------------------------------------------------------------------- both

    def reason(self) -> Reason | None:
        """Why the search must stop now ("deadline" first), None while it may go on."""
        if self.deadline_passed():
            return "deadline"
        if self.budget_spent():
            return "budget"
        return None

    def __call__(self) -> bool:
        """True once the search must stop (OMPL's `ptc()`)."""
        return self.reason() is not None

    def check(self) -> None:
        """Raise `Terminated` once the search must stop."""
        reason = self.reason()
        if reason is not None:
            raise Terminated(reason)
