"""Adapted-RRT (Kiani et al. 2021, Algorithm 3) with GWO, I-GWO or Ex-GWO.

A wolf is one path S, s1..s_dim, D grown station by station like an RRT branch, and its search
variables are the dim step lengths (Table 2; DESIGN.md §4 decisions 1-8):

- r = |D - S| / (dim + 1), a scalar (Eq. 19).
- Each iteration the pack's step lengths move by the grey-wolf rule of the variant (Eq. 11,
  15 or 18), then Eq. 20 pulls each towards r; the step is then kept within
  [STEP_MIN_R * r, STEP_MAX_R * r] and never beyond the remaining distance to D.
- Direction: the heading from the current station to D, azimuth and elevation (our reading of
  the paper's "two angles"), offset within +-beta*a (beta = 15 deg). Two readings (option
  `angles`): "drawn", the offsets resampled uniformly each time (Eqs. 21-23), or "optimised"
  (§3.5.2, the direction "defined and optimized by metaheuristic algorithms"): each wolf's two
  offsets per station are search variables beside its step lengths, moved by the same grey-wolf
  rule and clipped to +-beta*a. Default: optimised for GWO and Ex-GWO, drawn for I-GWO (measured,
  docs/benchmarks.md). `literal_eq24` keeps Z constant as Eq. 24 is written (the last leg then
  makes the climb).
- I-GWO / Ex-GWO (Eqs. 15, 18): option `mean_of`, "new" (DESIGN.md decision 8, the default:
  measured as good or better here) or "current" (as printed).
- A station inside a box moves to its nearest corner (Algorithm 1); stations are clamped to
  the map; the leg to D is always appended; blocked legs detour via box corners (Algorithm 2).
- Fitness is Eq. 3 per wolf; a path that cannot be cleared is infeasible (inf). Wolves are
  ranked, and the best path so far is kept (Algorithm 3, line 17).

With `settings.refine` (the default mode) the complete global stage (global_stage.py: the exact
shortest path by lazy obstacle inclusion, or on dense maps a whole-world coarse search) adds its
candidate. A certified one is the optimum and the only one refined. A coarse one is refined
first, beside only the method's best (`REFINE_BESIDE_COARSE`: the coarse path won every city
run, and each refine of a long path costs 0.05-0.3 s). Otherwise the best few distinct
Adapted-RRT paths are post-optimised (refine.py). The shortest is kept, `stats["winner_source"]`
says which won, and the convergence curve ends with the reported cost. Without it (`--paper`)
the result is the method alone. Option `global_stage` (bool) turns the stage off; its budgets
are work (`global_max_rounds` rounds; `global_max_pops` pops of the whole-world search, None =
sized from the map's graph), never time, so a mission and seed give the same route on any
machine; only `settings.time_limit_s`, the user's deadline, is a clock.

When there is no path, `stats["no_path_reason"]` says why: "disconnected" (the global stage
proved start and goal apart in the planning world), "deadline" (the user's time limit ended the
search first) or "budget" (a work budget ended it: the global stage's, or no candidate of the
method could be mended).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arrt_mav.metaheuristics.gwo import select_leaders
from arrt_mav.metaheuristics.igwo import check_mean_of
from arrt_mav.metaheuristics.schedules import A_SCHEDULES
from arrt_mav.metaheuristics.variants import RULE_VARIANTS, UPDATE_RULES, VARIANTS
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, path_length_m
from arrt_mav.planners.checker import WorldChecker
from arrt_mav.planners.finish import finish_plan, problem_checker
from arrt_mav.planners.global_stage import DEFAULT_MAX_ROUNDS, GlobalResult, global_shortest_path
from arrt_mav.planners.obstacle_management import ObstacleManager
from arrt_mav.planners.registry import register
from arrt_mav.planners.termination import Termination

STEP_MIN_R = 0.05
STEP_MAX_R = 2.0
BETA_DEG = 15.0
REFINE_CANDIDATES = 4
REFINE_BESIDE_COARSE = 1  # the method's candidates refined beside a coarse global path (refine is the cost on big maps)
ANGLE_READINGS = ("drawn", "optimised")
# Measured in --paper mode on the paper's 12 cases (docs/benchmarks.md): optimised angles are better
# for GWO and Ex-GWO, drawn ones for I-GWO; a tie on the hard maps.
DEFAULT_ANGLES = {"gwo": "optimised", "igwo": "drawn", "exgwo": "optimised"}
DEFAULT_MEAN_OF = "new"


@dataclass(frozen=True)
class AdaptedRrtOptions:
    """Knobs read from `PlannerSettings.options` (all optional)."""

    a_schedule: str  # "linear" (Eq. 8) or "quadratic" (Eq. 12)
    beta_deg: float = BETA_DEG
    literal_eq24: bool = False
    refine_candidates: int = REFINE_CANDIDATES
    angles: str = "drawn"  # "drawn" (Eqs. 22-23) or "optimised" (search variables, +-beta*a); default per variant
    mean_of: str = DEFAULT_MEAN_OF  # I-GWO / Ex-GWO Eqs. 15, 18: mean of the "new" or "current" positions
    global_stage: bool = True  # default mode only: add the complete global stage's candidate
    global_max_rounds: int = DEFAULT_MAX_ROUNDS  # inclusion rounds (global_stage.py)
    global_max_pops: int | None = None  # pops of the whole-world search; None = sized from the map

    @classmethod
    def from_settings(cls, variant: str, settings: PlannerSettings) -> "AdaptedRrtOptions":
        raw = dict(settings.options)
        schedule = raw.pop("a_schedule", VARIANTS[variant].a_schedule)
        if schedule not in A_SCHEDULES:
            raise ValueError(f"a_schedule must be one of {sorted(A_SCHEDULES)}, got {schedule!r}")
        raw.setdefault("angles", DEFAULT_ANGLES[variant])
        options = cls(a_schedule=schedule, **{k: raw.pop(k) for k in list(raw) if k in cls.__dataclass_fields__})
        if raw:
            raise ValueError(f"unknown adapted-rrt options: {sorted(raw)}")
        if options.angles not in ANGLE_READINGS:
            raise ValueError(f"angles must be one of {list(ANGLE_READINGS)}, got {options.angles!r}")
        check_mean_of(options.mean_of)
        return options


class _PathGrower:
    """Grows every wolf's stations from S towards D and mends them into feasible paths."""

    def __init__(self, problem: Problem, options: AdaptedRrtOptions, checker: WorldChecker) -> None:
        self.start = np.ascontiguousarray(problem.start_m, dtype=float)
        self.goal = np.ascontiguousarray(problem.goal_m, dtype=float)
        self.options = options
        self.beta_rad = np.deg2rad(options.beta_deg)
        self.obstacles = ObstacleManager(problem.world, checker)

    def grow(self, positions: np.ndarray, a: float, rng: np.random.Generator, dim: int) -> np.ndarray:
        """Stations (n, dim + 2, 3): S, s1..s_dim, D for the wolves' positions: step lengths
        (n, dim), and with optimised angles also the azimuth and elevation offsets (n, 3 dim)."""
        steps_m = positions[:, :dim]
        if self.options.angles == "optimised":
            azimuth_noise = np.ascontiguousarray(positions[:, dim : 2 * dim])
            elevation_noise = np.ascontiguousarray(positions[:, 2 * dim :])
        else:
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
        if variant not in RULE_VARIANTS:
            raise ValueError(f"variant must be one of {sorted(RULE_VARIANTS)}, got {variant!r}")
        self.variant = variant
        self.name = f"adapted-rrt-{variant}"

    def _update(self, steps: np.ndarray, fitness: np.ndarray, leaders: np.ndarray, a: float, rng, mean_of: str) -> np.ndarray:
        return UPDATE_RULES[self.variant](steps, fitness, leaders, a, rng, mean_of)

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        termination = Termination.from_settings(settings)
        options = AdaptedRrtOptions.from_settings(self.variant, settings)
        schedule = A_SCHEDULES[options.a_schedule]
        checker = problem_checker(problem)
        grower = _PathGrower(problem, options, checker)
        n, dim, iterations = settings.population, settings.stations, settings.iterations
        r = float(np.linalg.norm(problem.goal_m - problem.start_m)) / (dim + 1)
        if r == 0.0:
            path = np.stack([problem.start_m, problem.goal_m])
            return PlanResult("ok", path, 0.0, (0.0,) * iterations, termination.elapsed_s())
        step_lo, step_hi = STEP_MIN_R * r, STEP_MAX_R * r
        archive = _Archive(max(1, options.refine_candidates))

        steps = rng.uniform(step_lo, step_hi, (n, dim))
        if options.angles == "optimised":  # two angle offsets per station join the search variables
            spread = grower.beta_rad * schedule(0, iterations)
            steps = np.concatenate([steps, rng.uniform(-spread, spread, (n, 2 * dim))], axis=1)
        paths, fitness = grower.mend(grower.grow(steps, schedule(0, iterations), rng, dim))
        leader_steps, leader_fitness = select_leaders(steps[:0], fitness[:0], steps, fitness)
        archive.offer_pack(paths, fitness)
        convergence: list[float] = []
        for t in range(iterations):
            if termination():  # the best so far stands; the convergence repeats it
                convergence += [archive.best_cost] * (iterations - t)
                break
            termination.spend()
            a = schedule(t, iterations)
            steps = self._update(steps, fitness, leader_steps, a, rng, options.mean_of)
            steps[:, :dim] = np.clip(_pull_towards_r(steps[:, :dim], r, rng), step_lo, step_hi)
            if options.angles == "optimised":
                spread = grower.beta_rad * a
                steps[:, dim:] = np.clip(steps[:, dim:], -spread, spread)
            paths, fitness = grower.mend(grower.grow(steps, a, rng, dim))
            leader_steps, leader_fitness = select_leaders(leader_steps, leader_fitness, steps, fitness)
            archive.offer_pack(paths, fitness)
            convergence.append(archive.best_cost)

        stats: dict = {"r_m": r, "paper_cost_m": archive.best_cost}
        candidates = [path for _, path in archive.items]
        return finish_with_global_stage(problem, settings, options, candidates, convergence, termination, stats, checker)


def finish_with_global_stage(
    problem: Problem,
    settings: PlannerSettings,
    options: AdaptedRrtOptions,
    candidates: list[np.ndarray],
    convergence: list[float],
    termination: Termination,
    stats: dict,
    checker: WorldChecker,
    source: str = "adapted-rrt",
) -> PlanResult:
    """The default mode's ending: the global stage's path joins the candidates, all go to
    refine, the shortest wins; stats say which (`winner_source`). In --paper mode the
    candidates are the method's alone. In default mode the convergence curve ends with the
    reported (refined) cost."""
    sources = [source] * len(candidates)
    found = None
    if settings.refine and options.global_stage:
        found = global_shortest_path(
            problem.world, problem.start_m, problem.goal_m, termination=termination, checker=checker,
            max_rounds=options.global_max_rounds, max_pops=options.global_max_pops,
        )
        stats["global_stage"] = {
            "found": found.path_m is not None, "certified": found.certified, "connected": found.connected,
            "rounds": found.rounds, "boxes_included": found.boxes_included, "time_s": found.time_s,
            "stopped": found.stopped, "pops": found.pops,
        }
        if found.certified:  # the optimum (global_stage.py): refining the others cannot beat it
            candidates, sources = [found.path_m], ["global"]
        elif found.path_m is not None:  # a whole-world coarse path: the method's best few join it
            candidates = [found.path_m, *candidates[:REFINE_BESIDE_COARSE]]
            sources = ["global", *sources[:REFINE_BESIDE_COARSE]]
    method_cost_m = stats.get("paper_cost_m")
    result = finish_plan(problem, settings, candidates, tuple(convergence), termination, stats, checker)
    if method_cost_m is not None:
        result.stats["paper_cost_m"] = method_cost_m  # the method's own best, before refine and global stage
    if "winner" in result.stats and candidates:
        result.stats["winner_source"] = sources[result.stats["winner"]]
    if settings.refine and result.status == "ok":
        result = replace(result, convergence=(*result.convergence, result.cost_m))
    if result.status != "ok":
        result.stats["no_path_reason"] = no_path_reason(found, result.stats)
    return result


def no_path_reason(found: GlobalResult | None, stats: dict) -> str:
    """Why the default mode found no path: "disconnected" when the global stage proved start and
    goal apart, "deadline" when the user's time limit cut the search, else "budget"."""
    if found is not None and not found.connected:
        return "disconnected"
    if stats.get("timed_out") or (found is not None and found.stopped == "deadline"):
        return "deadline"
    return "budget"


class StraightMended:
    """Adapted-RRT's pipeline with its search replaced by the straight line S -> D mended with
    Algorithm 2 (the corner detours): what the default mode finds without Adapted-RRT."""

    name = "straight-mended"

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        termination = Termination.from_settings(settings)
        options = AdaptedRrtOptions.from_settings("exgwo", settings)
        checker = problem_checker(problem)
        mended = ObstacleManager(problem.world, checker).detour_path(np.stack([problem.start_m, problem.goal_m]))
        candidates = [] if mended is None else [mended]
        convergence = [path_length_m(mended) if mended is not None else np.inf]
        return finish_with_global_stage(
            problem, settings, options, candidates, convergence, termination, {}, checker, source="straight-mended"
        )


for _variant in RULE_VARIANTS:
    register(f"adapted-rrt-{_variant}", lambda v=_variant: AdaptedRrt(v))
register("straight-mended", StraightMended)
