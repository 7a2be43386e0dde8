"""Waypoint-based metaheuristic baselines: GWO, I-GWO, Ex-GWO, PSO, WOA and IBA over a fixed
number of intermediate stations (the paper's "GWO", "I-GWO", ... rows of Tables 7-10).

A wolf / particle / whale / bat is `settings.stations` waypoints s1..s_dim, i.e. 3 * dim
variables, each inside the map bounds (x1, y1, z1, x2, ...). Its fitness is Eq. 3, the length
of S, s1..s_dim, D after the same obstacle handling the main planner uses (§3.3): stations
inside a box move to its nearest corner (Algorithm 1), then every blocked leg detours via box
corners (Algorithm 2). A path that cannot be mended is infeasible; it scores
INFEASIBLE_OFFSET_M + its (relocated) length + one map diagonal per blocked leg, so the search
can still rank infeasible candidates and every feasible one beats every infeasible one.
Convergence reports those as inf.

Optimisers and their parameters (Table 6) come from `arrt_mav.metaheuristics`; population
and iterations from the settings. With `settings.refine` the best few distinct feasible paths
found are post-optimised (refine.py) and the shortest is kept, as the main planner does.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from arrt_mav.metaheuristics.base import Optimizer
from arrt_mav.metaheuristics.variants import OPTIMIZERS, VARIANTS
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path
from arrt_mav.planners.checker import WorldChecker
from arrt_mav.planners.finish import finish_plan, problem_checker
from arrt_mav.planners.obstacle_management import ObstacleManager
from arrt_mav.planners.registry import register
from arrt_mav.planners.termination import Terminated, Termination

INFEASIBLE_OFFSET_M = 1e6
REFINE_CANDIDATES = 4
DUPLICATE_COST_TOL_M = 1e-6


class PathArchive:
    """The best few distinct feasible paths seen, for post-optimisation."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.items: list[tuple[float, np.ndarray]] = []

    @property
    def worst_cost_m(self) -> float:
        return self.items[-1][0] if len(self.items) == self.size else math.inf

    def offer(self, cost_m: float, path_m: np.ndarray) -> None:
        if not cost_m < self.worst_cost_m:
            return
        if any(abs(cost_m - c) < DUPLICATE_COST_TOL_M for c, _ in self.items):
            return
        self.items.append((cost_m, path_m))
        self.items.sort(key=lambda item: item[0])
        del self.items[self.size :]


class WaypointFitness:
    """Eq. 3 of S, waypoints, D after Algorithms 1 and 2, vectorised over a population.

    It keeps the best feasible cost after each evaluated population (the convergence when the
    termination cuts the optimiser short). Each call is a step of `termination`'s work budget;
    once the termination holds, a call raises `Terminated` and the optimiser's loop ends there."""

    def __init__(self, problem: Problem, stations: int, archive: PathArchive, checker: WorldChecker | None = None,
                 termination: Termination | None = None) -> None:
        checker = problem_checker(problem) if checker is None else checker
        self.problem = problem
        self.stations = stations
        self.archive = archive
        self.obstacles = ObstacleManager(problem.world, checker)
        self.checker = checker.planning
        lo, hi = checker.bounds_lo_m, checker.bounds_hi_m
        self.diagonal_m = float(np.linalg.norm(hi - lo))
        self.evaluations = 0
        self.termination = termination
        self.best_after_call: list[float] = []

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        world = self.problem.world
        return np.tile(world.bounds_min_m, self.stations).astype(float), np.tile(world.bounds_max_m, self.stations).astype(float)

    def stations_of(self, positions: np.ndarray) -> np.ndarray:
        """S, relocated s1..s_dim, D for every row: (n, dim + 2, 3)."""
        n = len(positions)
        waypoints = self.obstacles.relocate_stations(np.asarray(positions, dtype=float).reshape(n, self.stations, 3))
        start = np.broadcast_to(self.problem.start_m, (n, 1, 3))
        goal = np.broadcast_to(self.problem.goal_m, (n, 1, 3))
        return np.concatenate([start, waypoints, goal], axis=1)

    def mend(self, positions: np.ndarray) -> tuple[list[np.ndarray | None], np.ndarray, np.ndarray]:
        """Mended paths (None = infeasible), their Eq. 3 costs (inf if infeasible), stations."""
        stations = self.stations_of(positions)
        paths, costs = self.obstacles.mend_paths(stations)
        return paths, np.asarray(costs, dtype=float), stations

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        if self.termination is not None:
            if self.evaluations:
                self.termination.check()
            self.termination.spend()
        paths, costs, stations = self.mend(positions)
        self.evaluations += len(positions)
        for path, cost in zip(paths, costs):
            if path is not None:
                self.archive.offer(float(cost), path)
        self.best_after_call.append(self.archive.items[0][0] if self.archive.items else math.inf)
        infeasible = np.flatnonzero(~np.isfinite(costs))
        if len(infeasible):
            costs[infeasible] = self.penalty_m(stations[infeasible])
        return costs

    def penalty_m(self, stations: np.ndarray) -> np.ndarray:
        """Score of unmendable paths: offset + length + one diagonal per blocked leg."""
        a, b = stations[:, :-1].reshape(-1, 3), stations[:, 1:].reshape(-1, 3)
        blocked = (~self.checker.segments_free(a, b)).reshape(len(stations), -1).sum(axis=1)
        length = np.linalg.norm(np.diff(stations, axis=1), axis=2).sum(axis=1)
        return INFEASIBLE_OFFSET_M + length + self.diagonal_m * blocked


def as_convergence(values: tuple[float, ...]) -> tuple[float, ...]:
    """Penalised (infeasible) fitness values read as inf."""
    return tuple(v if v < INFEASIBLE_OFFSET_M else math.inf for v in values)


class WaypointMetaheuristic:
    """A baseline optimiser searching waypoint positions directly."""

    def __init__(self, name: str) -> None:
        if name not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {sorted(OPTIMIZERS)}, got {name!r}")
        self.name = name

    def optimizer(self, settings: PlannerSettings) -> Optimizer:
        options = dict(settings.options)
        mean_of = options.pop("mean_of", None) if VARIANTS[self.name].reads_mean_of else None  # Eqs. 15 / 18 reading
        if options:
            raise ValueError(f"{self.name} takes no options but igwo/exgwo's mean_of, got {sorted(options)}")
        optimizer = OPTIMIZERS[self.name]()
        return optimizer if mean_of is None else dataclasses.replace(optimizer, mean_of=mean_of)

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        termination = Termination.from_settings(settings)
        optimizer = self.optimizer(settings)
        checker = problem_checker(problem)
        archive = PathArchive(REFINE_CANDIDATES)
        fitness = WaypointFitness(problem, settings.stations, archive, checker, termination)
        lower, upper = fitness.bounds()
        try:
            result = optimizer.minimize(fitness, lower, upper, settings.population, settings.iterations, rng)
        except Terminated as ended:  # the best so far is the archive's
            stats: dict = {"evaluations": fitness.evaluations}
            if ended.reason == "deadline":
                stats["timed_out"] = True
            after = fitness.best_after_call[1:settings.iterations + 1] or fitness.best_after_call
            convergence = tuple(after + after[-1:] * (settings.iterations - len(after)))
            return finish_plan(problem, settings, [p for _, p in archive.items], convergence, termination, stats, checker)
        convergence = as_convergence(result.convergence)
        stats = {"evaluations": fitness.evaluations, "best_fitness": float(result.best_f)}
        paths, _, _ = fitness.mend(result.best_x[None])
        if paths[0] is None:
            return no_path(termination.elapsed_s(), convergence, reason="no feasible waypoints found", **stats)
        candidates = [paths[0]] + [p for _, p in archive.items]
        return finish_plan(problem, settings, candidates, convergence, termination, stats, checker)


for _name in VARIANTS:
    register(_name, lambda n=_name: WaypointMetaheuristic(n))
