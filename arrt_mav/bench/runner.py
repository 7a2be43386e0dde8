"""The benchmark grid: missions x vehicles x algorithms x configs x runs, in parallel processes.

Each run is a picklable `RunTask` naming its mission *file*: a worker process loads the
mission and builds its own checkers (FCL objects neither pickle nor release the GIL), plans
with a generator seeded from what the run is (`seeds.run_seed`), re-checks the path with
`path_collision_free` and returns a `RunRecord`. The first run of each algorithm in a process is
preceded by one untimed warm-up solve (other seed), so import and compilation costs stay out
of the measured times. The pool uses the spawn start method, so it
behaves the same on every platform; jobs=1 runs in this process. Results are sorted by grid
position, so the CSV is identical for any number of jobs (but for the measured times).

A script that calls `run_bench` with jobs > 1 must guard its entry point with
`if __name__ == "__main__":` (spawn re-imports the main module in each worker).

Planners that run until a wall-clock budget ends (the OMPL peers) get `time_limit_s`: the
given one, or else the median plan time of the matching Adapted-RRT runs of the same case and
config, measured first in the same grid.
"""

from __future__ import annotations

import functools
import importlib
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from arrt_mav.bench.outputs import write_outputs
from arrt_mav.bench.records import BenchResult, Config, RunRecord
from arrt_mav.bench.seeds import run_rng, run_seed
from arrt_mav.world import Mission, load_mission

# Planners whose time budget defaults to an Adapted-RRT median, in order of preference.
TIME_BUDGET_REFERENCES: tuple[str, ...] = ("adapted-rrt-exgwo", "adapted-rrt-igwo", "adapted-rrt-gwo")
FALLBACK_TIME_LIMIT_S = 1.0  # when no reference planner is in the grid and no --time-limit is given
ENDPOINT_TOLERANCE_M = 1e-6


class BenchInputError(ValueError):
    """Bad benchmark input (unknown algorithm, bad config, unusable mission); the message says what to fix."""


@dataclass(frozen=True)
class RunTask:
    mission_path: str
    map_name: str
    vehicle_id: str
    algorithm: str
    population: int
    iterations: int
    stations: int
    run: int
    seed: int
    refine: bool | None
    time_limit_s: float | None
    planner_modules: tuple[str, ...] = ()  # imported first: planners registered outside the package


# ----------------------------------------------------------------------- worker side


_WARMED: set[str] = set()  # algorithms this process has already run once
WARM_UP_SEED_XOR = 0x5EED_0F_3A41


@functools.lru_cache(maxsize=32)
def _mission(path: str) -> Mission:
    return load_mission(path)


@functools.lru_cache(maxsize=None)
def import_planner_modules(modules: tuple[str, ...]) -> None:
    """Import modules that register extra planners (plugins), once per process."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise BenchInputError(f"planner module {name!r} does not import: {exc}") from None


def _planner_uses_time_limit(name: str) -> bool:
    from arrt_mav.planners import registry

    planner = registry.get(name)
    flag = getattr(planner, "uses_time_limit", None)
    return bool(flag) if flag is not None else name.startswith("ompl-")


def execute_run(task: RunTask) -> RunRecord:
    """Plan one run and re-check what came back. Top-level, so spawn workers can import it."""
    from arrt_mav.collision import path_collision_free
    from arrt_mav.planners import registry
    from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m

    import_planner_modules(task.planner_modules)
    mission = _mission(task.mission_path)
    vehicle = next(v for v in mission.vehicles if v.id == task.vehicle_id)
    problem = Problem(mission.world, np.asarray(vehicle.start_m), np.asarray(vehicle.goal_m))
    settings_kw: dict[str, Any] = dict(
        population=task.population, iterations=task.iterations, stations=task.stations, time_limit_s=task.time_limit_s
    )
    if task.refine is not None:
        settings_kw["refine"] = task.refine
    base = dict(
        map_name=task.map_name,
        vehicle_id=task.vehicle_id,
        algorithm=task.algorithm,
        population=task.population,
        iterations=task.iterations,
        run=task.run,
        seed=task.seed,
        refine=task.refine,
        time_limit_s=task.time_limit_s,
    )
    t0 = time.perf_counter()
    try:
        settings = PlannerSettings(**settings_kw)
        if task.algorithm not in _WARMED:  # first use in this process: pay imports/compilation untimed
            registry.get(task.algorithm).solve(problem, settings, run_rng(task.seed ^ WARM_UP_SEED_XOR))
            _WARMED.add(task.algorithm)
            t0 = time.perf_counter()
        result = registry.get(task.algorithm).solve(problem, settings, run_rng(task.seed))
    except Exception as exc:  # a planner bug must not sink the whole grid; it shows in the tables
        return RunRecord(
            **base, status="error", cost_m=math.inf, cost_reported_m=math.inf, time_s=time.perf_counter() - t0,
            collision_free=False, endpoints_ok=False, path_points=0, error=f"{type(exc).__name__}: {exc}"[:300],
        )
    time_s = time.perf_counter() - t0
    path = np.asarray(result.path_m, dtype=float).reshape(-1, 3)
    has_path = result.status == "ok" and len(path) >= 2
    endpoints_ok = bool(
        has_path
        and np.allclose(path[0], problem.start_m, atol=ENDPOINT_TOLERANCE_M)
        and np.allclose(path[-1], problem.goal_m, atol=ENDPOINT_TOLERANCE_M)
    )
    return RunRecord(
        **base,
        status=result.status if has_path or result.status != "ok" else "no_path",
        cost_m=path_length_m(path) if has_path else math.inf,
        cost_reported_m=float(result.cost_m),
        time_s=time_s,
        collision_free=bool(has_path and path_collision_free(mission.world, path)),
        endpoints_ok=endpoints_ok,
        path_points=len(path),
        convergence=tuple(float(c) for c in result.convergence),
        path_m=tuple(tuple(float(x) for x in p) for p in path),
    )


HARD_MAP_PREFIX = "hard-"


def reference_optimum(mission_path: str, vehicle_id: str) -> float:
    """The reference cost of one case: the hard-map suite's recorded reference (the best path
    any method found, `maps/references.py`), else the exact shortest collision-free length
    (visibility planner), or nan when neither is available."""
    mission = _mission(mission_path)
    if mission.name.startswith(HARD_MAP_PREFIX):
        from arrt_mav.maps.references import reference_for

        ref = reference_for(mission.name, vehicle_id)
        if ref is not None:
            return float(ref.cost_m) if ref.cost_m is not None else math.inf
        if len(mission.world.boxes) > 1000:  # no reference recorded, and too big for the visibility planner
            return math.nan
    try:
        from arrt_mav.planners.visibility import reference_optimum_m
    except ImportError:
        return math.nan
    vehicle = next(v for v in mission.vehicles if v.id == vehicle_id)
    return float(reference_optimum_m(mission.world, np.asarray(vehicle.start_m), np.asarray(vehicle.goal_m)))


# ----------------------------------------------------------------------- parent side


def parse_config(text: str) -> Config:
    """'25x40' -> (25, 40)."""
    parts = text.strip().lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise BenchInputError(f"config {text!r}: write POPULATIONxITERATIONS, e.g. 25x40")
    population, iterations = int(parts[0]), int(parts[1])
    if population < 4 or iterations < 1:
        raise BenchInputError(f"config {text!r}: population must be >= 4 and iterations >= 1")
    return population, iterations


def _check_inputs(missions: Sequence[Mission], algorithms: Sequence[str], configs: Sequence[Config], runs: int, jobs: int) -> None:
    from arrt_mav.planners import registry

    if not missions:
        raise BenchInputError("no missions to run")
    if not algorithms:
        raise BenchInputError("no algorithms to run")
    if not configs:
        raise BenchInputError("no configs to run")
    if runs < 1:
        raise BenchInputError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise BenchInputError(f"jobs must be >= 1, got {jobs}")
    known = registry.available()
    unknown = [a for a in algorithms if a not in known]
    if unknown:
        raise BenchInputError(f"unknown algorithm {unknown[0]!r}; registered: {', '.join(known) or '(none)'}")
    if len(set(algorithms)) != len(algorithms):
        raise BenchInputError("an algorithm is listed twice")
    for population, iterations in configs:
        if population < 4 or iterations < 1:
            raise BenchInputError(f"config {population}x{iterations}: population must be >= 4 and iterations >= 1")
    names = [m.map_name for m in missions]
    if len(set(names)) != len(names):
        raise BenchInputError(f"two missions share the map name {next(n for n in names if names.count(n) > 1)!r}")
    for m in missions:
        if not Path(m.source).is_file():
            raise BenchInputError(f"mission {m.name!r} has no file ({m.source}); the workers load missions from files")


def _task_label(args: tuple) -> str:
    """What a task works on, for the progress lines: map, vehicle, algorithm and config of a run."""
    task = args[0]
    if isinstance(task, RunTask):
        return f"{task.map_name} {task.vehicle_id} {task.algorithm} {task.population}x{task.iterations}"
    return f"{Path(str(task)).stem} {args[1]}" if len(args) > 1 else str(task)


class _Executor:
    """A spawn process pool, or this process when jobs == 1, with a progress bar over all tasks.

    On a terminal the bar shows; piped (a log, CI), plain lines go to stderr instead, one each time
    the map, vehicle, algorithm or config of the finished tasks changes, with the count done."""

    def __init__(self, jobs: int, total: int, progress: bool) -> None:
        self.jobs = jobs
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) if jobs > 1 else None
        self._plain = progress and not sys.stderr.isatty()
        self._progress = _make_progress(progress and not self._plain)
        self._bar = self._progress.add_task("bench", total=total)
        self._total, self._done, self._last_line = total, 0, ""

    def __enter__(self) -> "_Executor":
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def _advance(self, label: str, args: tuple) -> None:
        self._progress.advance(self._bar)
        self._done += 1
        line = f"{label}: {_task_label(args)}"
        if self._plain and (line != self._last_line or self._done == self._total):
            print(f"bench [{self._done}/{self._total}] {line}", file=sys.stderr, flush=True)
            self._last_line = line

    def map(self, fn: Callable[..., Any], arg_tuples: Sequence[tuple], label: str) -> list[Any]:
        self._progress.update(self._bar, description=label)
        if self.pool is None:
            results = []
            for args in arg_tuples:
                results.append(fn(*args))
                self._advance(label, args)
            return results
        futures: dict[Future, int] = {self.pool.submit(fn, *args): i for i, args in enumerate(arg_tuples)}
        results: list[Any] = [None] * len(arg_tuples)
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                results[futures[fut]] = fut.result()
                self._advance(label, arg_tuples[futures[fut]])
        return results


def _make_progress(enabled: bool) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=not enabled,
    )


def _tasks_for(
    missions: Sequence[Mission],
    algorithms: Iterable[str],
    configs: Sequence[Config],
    runs: int,
    refine: bool | None,
    base_seed: int,
    time_limit: Callable[[str, str, str, Config], float | None],
    planner_modules: tuple[str, ...] = (),
) -> list[RunTask]:
    tasks = []
    for mission in missions:
        for vehicle in mission.vehicles:
            for algorithm in algorithms:
                for config in configs:
                    limit = time_limit(mission.map_name, vehicle.id, algorithm, config)
                    for run in range(runs):
                        seed = run_seed(mission.map_name, vehicle.id, algorithm, *config, run, base_seed=base_seed)
                        tasks.append(
                            RunTask(
                                str(Path(mission.source).resolve()), mission.map_name, vehicle.id, algorithm,
                                config[0], config[1], mission.planner.stations, run, seed, refine, limit,
                                planner_modules,
                            )
                        )
    return tasks


def _median_times(records: Sequence[RunRecord], algorithm: str) -> dict[tuple[str, str, Config], float]:
    times: dict[tuple[str, str, Config], list[float]] = {}
    for r in records:
        if r.algorithm == algorithm and r.status == "ok":
            times.setdefault((r.map_name, r.vehicle_id, r.config), []).append(r.time_s)
    return {k: float(np.median(v)) for k, v in times.items()}


def run_bench(
    missions: list[Mission],
    algorithms: list[str],
    configs: list[Config],
    runs: int,
    jobs: int,
    out_dir: Path | None,
    refine: bool | None,
    time_limit_s: float | None,
    progress: bool = True,
    *,
    base_seed: int = 0,
    figures: bool = True,
    planner_modules: Sequence[str] = (),
) -> BenchResult:
    """Run the grid and, if `out_dir` is given, write runs.csv, tables, ranking and figures there.

    refine: None = each planner's default, False = the paper's method alone (--paper).
    time_limit_s: the budget of time-budget planners; None = the matching Adapted-RRT median.
    planner_modules: modules to import (here and in every worker) that register more planners.
    """
    plugins = tuple(planner_modules)
    import_planner_modules(plugins)
    _check_inputs(missions, algorithms, configs, runs, jobs)
    t_start = time.perf_counter()
    load_start = _load_1min()
    budgeted = [a for a in algorithms if _planner_uses_time_limit(a)]
    fixed = [a for a in algorithms if a not in budgeted]
    reference = next((a for a in TIME_BUDGET_REFERENCES if a in fixed), None)
    if not budgeted:
        note = ""
    elif time_limit_s is not None:
        note = f"time-budget planners ran {time_limit_s:g} s per run (--time-limit)"
    elif reference is not None:
        note = f"time-budget planners ran for the median {reference} plan time of the same case and config"
    else:
        note = f"time-budget planners ran {FALLBACK_TIME_LIMIT_S:g} s per run (no Adapted-RRT in the grid to match)"

    first = _tasks_for(missions, fixed, configs, runs, refine, base_seed, lambda *_: None, plugins)
    cases = [(str(Path(m.source).resolve()), m.map_name, v.id) for m in missions for v in m.vehicles]
    n_budgeted = sum(len(m.vehicles) for m in missions) * len(budgeted) * len(configs) * runs
    total = len(cases) + len(first) + n_budgeted

    with _Executor(jobs, total, progress) as ex:
        optima = ex.map(reference_optimum, [(path, vid) for path, _, vid in cases], "reference optima")
        records: list[RunRecord] = ex.map(execute_run, [(t,) for t in first], "planning")
        limits: dict[tuple[str, str, str, int, int], float] = {}
        if budgeted:
            medians = _median_times(records, reference) if reference and time_limit_s is None else {}

            def limit_for(map_name: str, vehicle_id: str, algorithm: str, config: Config) -> float:
                value = time_limit_s or medians.get((map_name, vehicle_id, config), FALLBACK_TIME_LIMIT_S)
                limits[(map_name, vehicle_id, algorithm, *config)] = value
                return value

            second = _tasks_for(missions, budgeted, configs, runs, refine, base_seed, limit_for, plugins)
            records += ex.map(execute_run, [(t,) for t in second], "time-budget planners")

    optima_m = {(m, vid): float(o) for (_, m, vid), o in zip(cases, optima)}
    records = [_with_optimum(r, optima_m) for r in records]
    map_order = {m.map_name: i for i, m in enumerate(missions)}
    vehicle_order = {(m.map_name, v.id): i for m in missions for i, v in enumerate(m.vehicles)}
    alg_order = {a: i for i, a in enumerate(algorithms)}
    cfg_order = {c: i for i, c in enumerate(configs)}
    records.sort(
        key=lambda r: (map_order[r.map_name], vehicle_order[r.case], alg_order[r.algorithm], cfg_order[r.config], r.run)
    )
    result = BenchResult(
        records=records,
        optima_m=optima_m,
        maps=[m.map_name for m in missions],
        vehicles={m.map_name: [v.id for v in m.vehicles] for m in missions},
        missions={m.map_name: m for m in missions},
        algorithms=list(algorithms),
        configs=list(configs),
        runs=runs,
        jobs=jobs,
        refine=refine,
        time_limits_s=limits,
        time_limit_note=note,
    )
    result.wall_time_s = time.perf_counter() - t_start
    result.load_avg_1min = (load_start, _load_1min())
    if out_dir is not None:
        write_outputs(result, Path(out_dir), figures=figures, progress=progress)
    return result


def _load_1min() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return math.nan


def _with_optimum(record: RunRecord, optima_m: dict[tuple[str, str], float]) -> RunRecord:
    return replace(record, optimum_m=optima_m.get(record.case, math.nan))


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)
