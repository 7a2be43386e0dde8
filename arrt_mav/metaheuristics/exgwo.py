"""Ex-GWO (Seyyedabbasi & Kiani 2019) as written in Kiani et al. 2021, Eqs. 16-18.

The wolves are sorted best-first. Read per DESIGN.md section 4, decision 8:

- wolves 1, 2, 3 encircle alpha, beta and delta respectively (Eqs. 16-17, with A and C
  from Eqs. 6-7)::

      D_k = |C_k * X_leader_k - X_k|,   X_k' = X_leader_k - A_k * D_k,   k = 1, 2, 3

- wolf n >= 4 moves to the mean of the *new* positions of wolves 1..n-1 (Eq. 18)::

      X_n' = (X_1' + ... + X_{n-1}') / (n - 1)

- ``a`` follows the linear schedule of Eq. 8 by default (``schedules.linear_a``).

Consequence of this reading: by induction every wolf n >= 4 lands exactly on the mean of
X_1', X_2', X_3', so after one step the pack holds at most four distinct points. With
n < 3 wolves, wolf k follows leader k for k = 1..n and no mean is taken.

The printed reading of Eq. 18 (``mean_of="current"``) averages the *current* positions
X_1(t)..X_{n-1}(t) instead; both are options (see igwo.py).

Random draws: with k = min(3, n), ``r1 = rng.random((k, d))`` then ``r2 = rng.random((k, d))``.

:class:`ExGWOOptimizer` sorts the pack by fitness before each step and keeps alpha, beta
and delta as the three best positions evaluated so far (elitism: the alpha never gets
worse).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._arrays import check_led
from .gwo import LeaderPack, encircle
from .igwo import CascadeGreyWolfOptimizer, cascade_mean, cascade_mean_of_current, check_mean_of
from .schedules import ScheduledSearch

__all__ = ["ExGWOOptimizer", "exgwo_update"]


def exgwo_update(
    positions_sorted: np.ndarray, leaders: np.ndarray, a: float, rng: np.random.Generator, mean_of: str = "new"
) -> np.ndarray:
    """One Ex-GWO step (Eqs. 16-18) for the (n, d) pack sorted best-first.

    ``leaders`` is (3, d): alpha, beta, delta, best first. ``mean_of``: Eq. 18 over the "new"
    or the "current" positions. Returns the new (n, d) positions; the inputs are not modified.
    """
    check_mean_of(mean_of)
    wolves, chiefs, a = check_led(positions_sorted, "positions_sorted", leaders, a)
    n, d = wolves.shape
    k = min(3, n)
    r1 = rng.random((k, d))
    r2 = rng.random((k, d))
    new = np.empty((n, d))
    new[:k] = encircle(chiefs[:k], wolves[:k], a, r1, r2)  # Eqs. 16-17
    if n > k:
        if mean_of == "current":
            cascade_mean_of_current(new, wolves, k)
        else:
            cascade_mean(new, k)  # Eq. 18
    return new


class _RankedLeaderPack(LeaderPack):
    """A pack sorted best-first, led by the three best positions so far."""

    mean_of = "new"

    def propose(self, t: int, best: np.ndarray) -> np.ndarray:
        """Eqs. 16-18 for the ranked pack."""
        return exgwo_update(self.ranked(), self.leaders, self.a(t), self.run.rng, self.mean_of)


@dataclass(frozen=True)
class ExGWOOptimizer(CascadeGreyWolfOptimizer):
    """Box-bounded Ex-GWO (Eqs. 16-18), linear ``a`` (Eq. 8) by default; ``mean_of`` picks
    the reading of Eq. 18 ("new" or "current" positions)."""

    name: ClassVar[str] = "exgwo"
    pack: ClassVar[type[ScheduledSearch]] = _RankedLeaderPack
