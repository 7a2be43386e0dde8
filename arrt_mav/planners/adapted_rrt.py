"""Adapted-RRT (Kiani et al. 2021, Algorithm 3) with GWO, I-GWO or Ex-GWO.

A wolf is one path S, s1..s_dim, D grown station by station like an RRT branch, and its search
variables are the dim step lengths (Table 2; DESIGN.md §4 decisions 1-8):

- r = |D - S| / (dim + 1), a scalar (Eq. 19).
- Each iteration the pack's step lengths move by the grey-wolf rule of the variant (Eq. 11,
  15 or 18), then Eq. 20 pulls each towards r; the step is then kept within
  [STEP_MIN_R * r, STEP_MAX_R * r] and never beyond the remaining distance to D.
- Direction: the heading from the current station to D, azimuth and elevation (our reading of
  the paper's "two angles"), each resampled uniformly in +-beta*a (Eqs. 21-23, beta = 15 deg).
  `literal_eq24` keeps Z constant as Eq. 24 is written (the last leg then makes the climb).
- A station inside a box moves to its nearest corner (Algorithm 1); stations are clamped to
  the map; the leg to D is always appended; blocked legs detour via box corners (Algorithm 2).
- Fitness is Eq. 3 per wolf; a path that cannot be cleared is infeasible (inf). Wolves are
  ranked, and the best path so far is kept (Algorithm 3, line 17).

With `settings.refine` the best few distinct paths found are post-optimised (refine.py) and the
shortest kept; without it (`--paper`) the result is the method alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrt_mav.metaheuristics.exgwo import exgwo_update
from arrt_mav.metaheuristics.gwo import gwo_update, select_leaders
from arrt_mav.metaheuristics.igwo import igwo_update
from arrt_mav.metaheuristics.schedules import A_SCHEDULES
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem
from arrt_mav.planners.checker import WorldChecker
from arrt_mav.planners.finish import Deadline, finish_plan, problem_checker
from arrt_mav.planners.obstacle_management import ObstacleManager
from arrt_mav.planners.registry import register

STEP_MIN_R = 0.05
STEP_MAX_R = 2.0
BETA_DEG = 15.0
REFINE_CANDIDATES = 4
DEFAULT_A_SCHEDULE = {"gwo": "linear", "igwo": "quadratic", "exgwo": "linear"}


@dataclass(frozen=True)
class AdaptedRrtOptions:
    """Knobs read from `PlannerSettings.options` (all optional)."""

    a_schedule: str  # "linear" (Eq. 8) or "quadratic" (Eq. 12)
    beta_deg: float = BETA_DEG
    literal_eq24: bool = False
    refine_candidates: int = REFINE_CANDIDATES

    @classmethod
    def from_settings(cls, variant: str, settings: PlannerSettings) -> "AdaptedRrtOptions":
        raw = dict(settings.options)
        schedule = raw.pop("a_schedule", DEFAULT_A_SCHEDULE[variant])
        if schedule not in A_SCHEDULES:
            raise ValueError(f"a_schedule must be one of {sorted(A_SCHEDULES)}, got {schedule!r}")
        options = cls(a_schedule=schedule, **{k: raw.pop(k) for k in list(raw) if k in cls.__dataclass_fields__})
        if raw:
            raise ValueError(f"unknown adapted-rrt options: {sorted(raw)}")
        return options


class _PathGrower:
    """Grows every wolf's stations from S towards D and mends them into feasible paths."""

    def __init__(self, problem: Problem, options: AdaptedRrtOptions, checker: WorldChecker) -> None:
        self.start = np.ascontiguousarray(problem.start_m, dtype=float)
        self.goal = np.ascontiguousarray(problem.goal_m, dtype=float)
        self.options = options
        self.beta_rad = np.deg2rad(options.beta_deg)
        self.obstacles = ObstacleManager(problem.world, checker)

    def grow(self, steps_m: np.ndarray, a: float, rng: np.random.Generator) -> np.ndarray:
        """Stations (n, dim + 2, 3): S, s1..s_dim, D for step lengths (n, dim)."""
        spread = self.beta_rad * a
        azimuth_noise = rng.uniform(-spread, spread, steps_m.shape)
        elevation_noise = rng.uniform(-spread, spread, steps_m.shape)
        return self.obstacles.grow_stations(
            self.start, self.goal, steps_m, azimuth_noise, elevation_noise, self.options.literal_eq24)

    def mend(self, stations_m: np.ndarray) -> tuple[list[np.ndarray | None], np.ndarray]:
        """Detour every blocked leg (Algorithm 2). Returns paths (None = infeasible) and costs."""
        return self.obstacles.mend_paths(stations_m)


def _pull_towards_r(x: np.ndarray, r: float, rng: np.random.Generator) -> np.ndarray:
    """Eq. 20: X = r + (X - r) rand if X > r, else X + (r - X) rand."""
    u = rng.random(x.shape)
    return np.where(x > r, r + (x - r) * u, x + (r - x) * u)


class _Archive:
    """The best few distinct paths seen, best first: the result (Algorithm 3, line 17) and the
    candidates of post-optimisation."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.items: list[tuple[float, np.ndarray]] = []

    def offer(self, cost: float, path: np.ndarray) -> None:
        if not np.isfinite(cost) or any(abs(cost - c) < 1e-6 for c, _ in self.items):
            return
        if len(self.items) < self.size or cost < self.items[-1][0]:
            self.items.append((cost, path))
            self.items.sort(key=lambda item: item[0])
            del self.items[self.size :]

    def offer_pack(self, paths: list[np.ndarray | None], costs: np.ndarray) -> None:
        for i in np.argsort(costs)[: self.size]:
            if paths[i] is not None:
                self.offer(float(costs[i]), paths[i])

    @property
    def best_cost(self) -> float:
        return self.items[0][0] if self.items else np.inf


class AdaptedRrt:
    def __init__(self, variant: str) -> None:
        if variant not in DEFAULT_A_SCHEDULE:
            raise ValueError(f"variant must be one of {sorted(DEFAULT_A_SCHEDULE)}, got {variant!r}")
        self.variant = variant
        self.name = f"adapted-rrt-{variant}"

    def _update(self, steps: np.ndarray, fitness: np.ndarray, leaders: np.ndarray, a: float, rng) -> np.ndarray:
        if self.variant == "gwo":
            return gwo_update(steps, leaders, a, rng)
        order = np.argsort(fitness, kind="stable")
        if self.variant == "igwo":
            updated = igwo_update(steps[order], leaders[0], a, rng)
        else:
            updated = exgwo_update(steps[order], leaders, a, rng)
        out = np.empty_like(updated)
        out[order] = updated
        return out

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        deadline = Deadline(settings.time_limit_s)
        options = AdaptedRrtOptions.from_settings(self.variant, settings)
        schedule = A_SCHEDULES[options.a_schedule]
        checker = problem_checker(problem)
        grower = _PathGrower(problem, options, checker)
        n, dim, iterations = settings.population, settings.stations, settings.iterations
        r = float(np.linalg.norm(problem.goal_m - problem.start_m)) / (dim + 1)
        if r == 0.0:
            path = np.stack([problem.start_m, problem.goal_m])
            return PlanResult("ok", path, 0.0, (0.0,) * iterations, deadline.elapsed_s())
        step_lo, step_hi = STEP_MIN_R * r, STEP_MAX_R * r
        archive = _Archive(max(1, options.refine_candidates))

        steps = rng.uniform(step_lo, step_hi, (n, dim))
        paths, fitness = grower.mend(grower.grow(steps, schedule(0, iterations), rng))
        leader_steps, leader_fitness = select_leaders(steps[:0], fitness[:0], steps, fitness)
        archive.offer_pack(paths, fitness)
        convergence: list[float] = []
        for t in range(iterations):
            if deadline.expired():  # the best so far stands; the convergence repeats it
                convergence += [archive.best_cost] * (iterations - t)
                break
            a = schedule(t, iterations)
            steps = self._update(steps, fitness, leader_steps, a, rng)
            steps = np.clip(_pull_towards_r(steps, r, rng), step_lo, step_hi)
            paths, fitness = grower.mend(grower.grow(steps, a, rng))
            leader_steps, leader_fitness = select_leaders(leader_steps, leader_fitness, steps, fitness)
            archive.offer_pack(paths, fitness)
            convergence.append(archive.best_cost)

        stats: dict = {"r_m": r, "paper_cost_m": archive.best_cost}
        candidates = [path for _, path in archive.items]
        return finish_plan(problem, settings, candidates, tuple(convergence), deadline, stats, checker)


for _variant in DEFAULT_A_SCHEDULE:
    register(f"adapted-rrt-{_variant}", lambda v=_variant: AdaptedRrt(v))
