"""The box-bounded minimiser interface shared by every optimiser.

An :class:`Optimizer` minimises a vectorised objective over a box ``lower <= x <= upper``:

- ``objective(positions)`` takes the whole population, an (n, d) array, and returns the n
  fitness values, lower is better. NaN counts as +inf (infeasible); +inf is allowed.
  The array it receives is read-only.
- ``initial`` (optional, (k, d) with k <= population) replaces the first k random starting
  positions, e.g. to seed the search with a known path. Like every position, it is clipped
  to the bounds.
- Every position the optimiser evaluates is clipped to the bounds.
- The result keeps the best position ever evaluated; ``convergence[t]`` is the best-so-far
  fitness after iteration t (``len(convergence) == iterations``), hence non-increasing.
- Randomness comes only from the ``rng`` passed in: the same seed gives the same result.

Every optimiser here is a :class:`PopulationOptimizer`: its ``minimize`` is the one shared
loop (draw, evaluate, then per iteration propose, clip, evaluate, keep the best so far) and
the algorithm supplies only a :class:`Search`, its per-iteration update and state.

The optimisers by name (``OPTIMIZERS``) are rows of one table, :mod:`.variants`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, ClassVar, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "MinimizeResult",
    "Objective",
    "Optimizer",
    "PopulationOptimizer",
    "Run",
    "Search",
    "evaluate",
    "prepare",
]

Objective = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class MinimizeResult:
    """Outcome of :meth:`Optimizer.minimize`."""

    best_x: np.ndarray
    """Best position found, shape (d,), within the bounds."""
    best_f: float
    """Its fitness (``inf`` if every evaluated position was infeasible)."""
    convergence: tuple[float, ...]
    """Best-so-far fitness after each iteration, non-increasing, one entry per iteration."""


@runtime_checkable
class Optimizer(Protocol):
    """A seeded box-bounded minimiser (see the module docstring for the contract)."""

    @property
    def name(self) -> str:
        """Registry name, e.g. ``"gwo"``."""
        ...

    def minimize(
        self,
        objective: Objective,
        lower: np.ndarray,
        upper: np.ndarray,
        population: int,
        iterations: int,
        rng: np.random.Generator,
        initial: np.ndarray | None = None,
    ) -> MinimizeResult:
        """Minimise ``objective`` over the box; see the module docstring."""
        ...


def prepare(
    lower: np.ndarray,
    upper: np.ndarray,
    population: int,
    iterations: int,
    rng: np.random.Generator,
    initial: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check the arguments of ``minimize`` and draw the starting population.

    Returns ``(lower, upper, positions)`` as float arrays, positions of shape
    (population, d) uniform in the box (one ``rng.random((population, d))`` draw), the first
    k rows replaced by the clipped ``initial`` rows when given.
    """
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    if lo.ndim != 1 or lo.shape[0] < 1 or lo.shape != hi.shape:
        raise ValueError(
            f"lower and upper must be 1-D arrays of the same length >= 1, "
            f"got shapes {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if np.any(lo > hi):
        bad = int(np.flatnonzero(lo > hi)[0])
        raise ValueError(f"lower must not exceed upper; dimension {bad}: {lo[bad]} > {hi[bad]}")
    if isinstance(population, bool) or int(population) != population or population < 1:
        raise ValueError(f"population must be an integer >= 1, got {population!r}")
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    d = lo.shape[0]
    positions = lo + (hi - lo) * rng.random((int(population), d))
    if initial is not None:
        seed = np.atleast_2d(np.asarray(initial, dtype=float))
        if seed.ndim != 2 or seed.shape[1] != d:
            raise ValueError(f"initial must have shape (k, {d}), got {np.shape(initial)}")
        if seed.shape[0] > population:
            raise ValueError(
                f"initial has {seed.shape[0]} rows but the population is only {population}"
            )
        if not np.all(np.isfinite(seed)):
            raise ValueError("initial must be finite (no NaN or inf)")
        positions[: seed.shape[0]] = np.clip(seed, lo, hi)
    return lo, hi, positions


def evaluate(objective: Objective, positions: np.ndarray) -> np.ndarray:
    """Fitness of every row of ``positions`` as a fresh float (n,) array, NaN -> +inf.

    The objective sees a read-only view, so it cannot disturb the optimiser's state.
    """
    view = positions.view()
    view.flags.writeable = False
    values = np.array(objective(view), dtype=float, copy=True).reshape(-1)
    if values.shape != (positions.shape[0],):
        raise ValueError(
            f"objective must return one fitness per row: expected shape "
            f"({positions.shape[0]},), got {np.shape(values)}"
        )
    if np.any(values == -np.inf):
        raise ValueError("objective returned -inf; fitness must be finite or +inf")
    values[np.isnan(values)] = np.inf
    return values


@dataclass(frozen=True)
class Run:
    """What a :class:`Search` sees of one ``minimize`` call: the checked box and budget."""

    lower: np.ndarray
    upper: np.ndarray
    iterations: int
    rng: np.random.Generator


class Search(ABC):
    """The state of one run between iterations, driven by :meth:`PopulationOptimizer.minimize`.

    Each iteration t = 0..iterations-1 the driver asks :meth:`propose` for positions, clips
    them to the box, evaluates them and hands both to :meth:`observe`; it keeps the best so
    far itself and passes it to :meth:`propose` (not to be modified). ``positions`` and
    ``fitness`` are the population the next proposal starts from.
    """

    def __init__(self, run: Run, positions: np.ndarray, fitness: np.ndarray) -> None:
        self.run = run
        self.positions = positions
        self.fitness = fitness

    @abstractmethod
    def propose(self, t: int, best: np.ndarray) -> np.ndarray:
        """Positions to evaluate at iteration ``t``, unclipped; ``best``: the best so far."""

    def observe(self, positions: np.ndarray, fitness: np.ndarray) -> None:
        """The clipped proposal and its fitness; by default they become the population."""
        self.positions, self.fitness = positions, fitness

    def ranked(self) -> np.ndarray:
        """The population sorted best-first (stable: ties keep their order)."""
        return self.positions[np.argsort(self.fitness, kind="stable")]


class PopulationOptimizer(ABC):
    """An :class:`Optimizer` whose algorithm is a :class:`Search` over a population."""

    name: ClassVar[str]

    @abstractmethod
    def start(self, run: Run, positions: np.ndarray, fitness: np.ndarray) -> Search:
        """The search after the first evaluation; it may draw from ``run.rng``."""

    def minimize(
        self,
        objective: Objective,
        lower: np.ndarray,
        upper: np.ndarray,
        population: int,
        iterations: int,
        rng: np.random.Generator,
        initial: np.ndarray | None = None,
    ) -> MinimizeResult:
        """Minimise ``objective`` over the box; see the module docstring."""
        lo, hi, positions = prepare(lower, upper, population, iterations, rng, initial)
        fitness = evaluate(objective, positions)
        i = int(np.argmin(fitness))
        best, best_f = positions[i].copy(), float(fitness[i])
        search = self.start(Run(lo, hi, iterations, rng), positions, fitness)
        convergence: list[float] = []
        for t in range(iterations):
            positions = np.clip(search.propose(t, best), lo, hi)
            fitness = evaluate(objective, positions)
            i = int(np.argmin(fitness))
            if fitness[i] < best_f:
                best, best_f = positions[i].copy(), float(fitness[i])
            search.observe(positions, fitness)
            convergence.append(best_f)
        return MinimizeResult(best, best_f, tuple(convergence))

