"""I-GWO (Seyyedabbasi & Kiani 2019) as written in Kiani et al. 2021, Eqs. 12-15.

The wolves are sorted best-first. Read per DESIGN.md section 4, decision 8:

- wolf 1 encircles the alpha (Eqs. 13-14, with A and C from Eqs. 6-7)::

      D_alpha = |C_alpha * X_alpha - X_1|      (13)
      X_1' = X_alpha - A_1 * D_alpha           (14)

- wolf n >= 2 moves to the mean of the *new* positions of wolves 1..n-1 (Eq. 15)::

      X_n' = (X_1' + ... + X_{n-1}') / (n - 1)     (15)

- ``a`` follows the quadratic schedule of Eq. 12 by default (``schedules.quadratic_a``).

Consequence of this reading: by induction every wolf n >= 2 lands exactly on X_1' (the
mean of copies of one point is that point), so after one step the pack is a single point and
the search is a one-wolf random walk around the alpha. The rule is kept as decided; a caller
that needs a diverse pack must add the diversity itself.

Random draws: ``r1 = rng.random(d)`` then ``r2 = rng.random(d)`` (only wolf 1 is random).

The printed reading (``mean_of="current"``): Eq. 15 as printed averages the wolves' *current*
positions, ``X_n(t+1) = (X_1(t) + ... + X_{n-1}(t)) / (n - 1)``, so the pack keeps the spread
of the positions it had. Both readings are options of :func:`igwo_update` and
:class:`IGWOOptimizer`; which one is the default, and why, is in docs/benchmarks.md.

:class:`IGWOOptimizer` sorts the pack by fitness before each step and keeps the best
position evaluated so far as the alpha (elitism: the alpha never gets worse).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._arrays import check_guided
from .gwo import GreyWolfOptimizer, encircle
from .schedules import ASchedule, ScheduledSearch

__all__ = ["MEAN_OF", "IGWOOptimizer", "cascade_mean", "cascade_mean_of_current", "igwo_update"]

MEAN_OF = ("new", "current")  # Eqs. 15 and 18: the mean of the new or of the current positions


def cascade_mean(rows: np.ndarray, start: int) -> np.ndarray:
    """Eqs. 15 and 18, in place: ``rows[k] = mean(rows[0..k-1])`` for every k >= start.

    The means use the rows already replaced (the *new* positions). Returns ``rows``.
    """
    if start < 1:
        raise ValueError(f"start must be >= 1 (the mean needs a wolf before it), got {start}")
    total = rows[:start].sum(axis=0)
    for k in range(start, rows.shape[0]):
        rows[k] = total / k
        total = total + rows[k]
    return rows


def cascade_mean_of_current(new: np.ndarray, current: np.ndarray, start: int) -> np.ndarray:
    """Eqs. 15 and 18 as printed, in place: ``new[k] = mean(current[0..k-1])`` for k >= start."""
    if start < 1:
        raise ValueError(f"start must be >= 1 (the mean needs a wolf before it), got {start}")
    running = np.cumsum(current[:-1], axis=0) / np.arange(1, len(current))[:, None]
    new[start:] = running[start - 1 :]
    return new


def check_mean_of(mean_of: str) -> str:
    if mean_of not in MEAN_OF:
        raise ValueError(f"mean_of must be one of {list(MEAN_OF)}, got {mean_of!r}")
    return mean_of


def igwo_update(
    positions_sorted: np.ndarray, alpha: np.ndarray, a: float, rng: np.random.Generator, mean_of: str = "new"
) -> np.ndarray:
    """One I-GWO step (Eqs. 13-15) for the (n, d) pack sorted best-first.

    ``alpha`` (d,) is the best position known (it may equal ``positions_sorted[0]``).
    ``mean_of``: Eq. 15 over the "new" positions (DESIGN.md decision 8) or the "current" ones
    (as printed). Returns the new (n, d) positions; the inputs are not modified.
    """
    check_mean_of(mean_of)
    wolves, prey, a = check_guided(positions_sorted, "positions_sorted", alpha, "alpha", a)
    n, d = wolves.shape
    r1 = rng.random(d)
    r2 = rng.random(d)
    new = np.empty((n, d))
    new[0] = encircle(prey, wolves[0], a, r1, r2)  # Eqs. 13-14
    if mean_of == "current":
        return cascade_mean_of_current(new, wolves, 1) if n > 1 else new
    return cascade_mean(new, 1)  # Eq. 15


class _AlphaPack(ScheduledSearch):
    """A pack sorted best-first behind the best position so far (the alpha)."""

    mean_of = "new"

    def propose(self, t: int, best: np.ndarray) -> np.ndarray:
        """Eqs. 13-15 for the ranked pack."""
        return igwo_update(self.ranked(), best, self.a(t), self.run.rng, self.mean_of)


@dataclass(frozen=True)
class CascadeGreyWolfOptimizer(GreyWolfOptimizer):
    """A grey-wolf variant whose later wolves take a cascaded mean (I-GWO Eq. 15, Ex-GWO Eq. 18);
    ``mean_of`` picks its reading ("new" or "current" positions), handed to the pack."""

    mean_of: str = "current"  # the printed reading: measured better (docs/benchmarks.md)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_mean_of(self.mean_of)

    def start(self, run, positions, fitness):
        search = super().start(run, positions, fitness)
        search.mean_of = self.mean_of
        return search


@dataclass(frozen=True)
class IGWOOptimizer(CascadeGreyWolfOptimizer):
    """Box-bounded I-GWO (Eqs. 12-15), quadratic ``a`` (Eq. 12) by default; ``mean_of`` picks
    the reading of Eq. 15 ("new" or "current" positions)."""

    a_schedule: str | ASchedule = "quadratic"
    name: ClassVar[str] = "igwo"
    pack: ClassVar[type[ScheduledSearch]] = _AlphaPack
