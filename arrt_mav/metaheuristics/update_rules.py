"""The grey-wolf update rules behind one signature: what a caller that runs its own loop
(Adapted-RRT moves step lengths, not waypoints) takes from a row of :mod:`.variants`.

A rule maps (positions (n, d), fitness (n,), leaders (3, d) best first, a, rng, mean_of) to
the new positions (n, d), in the input's row order. I-GWO and Ex-GWO rank the pack
best-first (stable) as their cascades need and put the rows back; GWO needs no ranking.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .exgwo import exgwo_update
from .gwo import gwo_update
from .igwo import igwo_update

UpdateRule = Callable[[np.ndarray, np.ndarray, np.ndarray, float, np.random.Generator, str], np.ndarray]


def _ranked(update: Callable[[np.ndarray], np.ndarray], positions: np.ndarray, fitness: np.ndarray) -> np.ndarray:
    order = np.argsort(fitness, kind="stable")
    moved = update(positions[order])
    out = np.empty_like(moved)
    out[order] = moved
    return out


def gwo_rule(positions, fitness, leaders, a, rng, mean_of="new"):
    """Eqs. 6-11 (mean_of does not apply)."""
    return gwo_update(positions, leaders, a, rng)


def igwo_rule(positions, fitness, leaders, a, rng, mean_of="new"):
    """Eqs. 13-15 behind the alpha."""
    return _ranked(lambda ranked: igwo_update(ranked, leaders[0], a, rng, mean_of), positions, fitness)


def exgwo_rule(positions, fitness, leaders, a, rng, mean_of="new"):
    """Eqs. 16-18 behind alpha, beta and delta."""
    return _ranked(lambda ranked: exgwo_update(ranked, leaders, a, rng, mean_of), positions, fitness)

