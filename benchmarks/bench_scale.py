"""Scale benchmark: planning time and peak memory per vehicle on generated cities.

    python benchmarks/bench_scale.py                 # 1,000 and 10,000 buildings, whole and sliced x10
    python benchmarks/bench_scale.py --buildings 1000 --vehicles 2

A city is 1 km x 1 km x 120 m cut into a square grid of lots, one building per lot (a
seeded random footprint inside its lot, so streets stay open and the lot corners at street
level are free), 8-110 m tall. "Sliced" is the same geometry with every building cut into 10
stacked boxes that share their face planes: the time should grow with the geometry, not the
number of boxes. Vehicles fly between seeded street corners on opposite sides of the city.

Each case (city, slicing, mode) runs in a fresh process of its own (`--one-process`: all in
this one, as before), after one untimed warm-up solve on a small city; its vehicles are planned
one after another in that process. Per case it prints the median and worst plan time per
vehicle (wall clock, and the process's CPU time, which a machine shared with other jobs
inflates less), the first vehicle's (which pays the world's one-off builds), the world-level
collision checker build time, the peak traced memory of one solve (tracemalloc: numpy and
Python allocations, measured in a separate untimed solve) and the process's peak RSS: with a
process per case, what planning that city costs (the interpreter with numpy, scipy, numba and
the compiled planner included); with one process, the peak so far. Results go to
out/bench-scale.csv (and .md).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import json
import multiprocessing
import os
import platform
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(REPO))

from arrt_mav.collision import path_collision_free  # noqa: E402
from arrt_mav.planners import registry  # noqa: E402
from arrt_mav.planners.base import PlannerSettings, Problem  # noqa: E402
from arrt_mav.world import Box, World  # noqa: E402

CITY_SIZE_M = 1000.0
CITY_HEIGHT_M = 120.0
SLICES = 10
FLIGHT_ALTITUDE_M = 5.0
ALGORITHM = "adapted-rrt-exgwo"


def city_world(buildings: int, seed: int, slices: int = 1) -> World:
    """A seeded city of about `buildings` boxes (a square grid of lots), each cut into `slices`."""
    rng = np.random.default_rng(seed)
    per_side = int(round(np.sqrt(buildings)))
    lot_m = CITY_SIZE_M / per_side
    boxes = []
    for i in range(per_side):
        for j in range(per_side):
            size = rng.uniform(0.4, 0.8, 2) * lot_m
            offset = rng.uniform(0.1 * lot_m, lot_m - size - 0.1 * lot_m)
            lo_xy = np.array([i * lot_m, j * lot_m]) + offset
            hi_xy = lo_xy + size
            height = float(rng.uniform(8.0, 110.0))
            cuts = np.linspace(0.0, height, slices + 1)
            for k in range(slices):
                boxes.append(Box(f"b{i}-{j}-{k}", (lo_xy[0], lo_xy[1], cuts[k]), (hi_xy[0], hi_xy[1], cuts[k + 1])))
    return World((0.0, 0.0, 0.0), (CITY_SIZE_M, CITY_SIZE_M, CITY_HEIGHT_M), tuple(boxes))


def street_corners(buildings: int, seed: int, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Start/goal pairs on lot corners (always free) in opposite quarters of the city."""
    rng = np.random.default_rng(seed + 1)
    per_side = int(round(np.sqrt(buildings)))
    lot_m = CITY_SIZE_M / per_side
    quarter = max(1, per_side // 4)
    pairs = []
    for _ in range(count):
        a = rng.integers(0, quarter + 1, 2)
        b = per_side - rng.integers(0, quarter + 1, 2)
        pairs.append((np.array([*(a * lot_m), FLIGHT_ALTITUDE_M]), np.array([*(b * lot_m), FLIGHT_ALTITUDE_M])))
    return pairs


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _traced_peak_mb(planner, problem: Problem, settings: PlannerSettings) -> float:
    tracemalloc.start()
    try:
        planner.solve(problem, settings, np.random.default_rng(12345))
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def _checker_build_s(world: World) -> float:
    """Time to build the world's collision checker, when the planners share one (else nan)."""
    try:
        from arrt_mav.planners.checker import world_checker
    except ImportError:
        return float("nan")
    world_checker.cache_clear()
    started = time.perf_counter()
    world_checker(world)
    return time.perf_counter() - started


def run_case(buildings: int, slices: int, vehicles: int, paper: bool, seed: int, memory: bool, options: dict) -> dict:
    world = city_world(buildings, seed, slices)
    planner = registry.get(ALGORITHM)
    settings = PlannerSettings(refine=not paper, options=options)
    build_s = _checker_build_s(world)
    times, cpu, costs, valid = [], [], [], 0
    for v, (start, goal) in enumerate(street_corners(buildings, seed, vehicles)):
        problem = Problem(world, start, goal)
        started, started_cpu = time.perf_counter(), time.process_time()
        result = planner.solve(problem, settings, np.random.default_rng([seed, v]))
        times.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
        costs.append(result.cost_m / float(np.linalg.norm(goal - start)))
        valid += result.status == "ok" and path_collision_free(world, result.path_m)
    traced = _traced_peak_mb(planner, Problem(world, *street_corners(buildings, seed, 1)[0]), settings) if memory else float("nan")
    return {
        "buildings": buildings, "boxes": len(world.boxes), "slices": slices, "mode": "paper" if paper else "default",
        "vehicles": vehicles, "valid": valid, "median_s": float(np.median(times)), "worst_s": float(np.max(times)),
        "median_cpu_s": float(np.median(cpu)),
        "first_s": times[0], "checker_build_s": build_s, "median_cost_over_straight": float(np.median(costs)),
        "traced_peak_mb": traced, "process_peak_rss_mb": _peak_rss_mb(),
    }


def _row(r: dict) -> str:
    return (f"| {r['buildings']} | {r['boxes']} | {r['mode']} | {r['valid']}/{r['vehicles']} | {r['median_s']:.3f} | {r['median_cpu_s']:.3f} "
            f"| {r['worst_s']:.3f} | {r['first_s']:.3f} | {r['checker_build_s']:.3f} | {r['median_cost_over_straight']:.4f} "
            f"| {r['traced_peak_mb']:.0f} | {r['process_peak_rss_mb']:.0f} |")


HEADER = ("| Buildings | Boxes | Mode | Valid | Median s/vehicle | Median CPU s/vehicle | Worst s | First s | Checker build s "
          "| Median cost / straight line | Traced peak MB | Process peak RSS MB |\n"
          "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")


def _warm_up() -> None:
    warm = Problem(city_world(16, 99), (0.0, 0.0, 5.0), (1000.0, 1000.0, 5.0))
    registry.get(ALGORITHM).solve(warm, PlannerSettings(population=4, iterations=2), np.random.default_rng(0))


def _case_in_this_process(case: tuple) -> dict:
    _warm_up()
    return run_case(*case)


def _case_in_fresh_process(case: tuple) -> dict:
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_case_in_this_process, case).result()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--buildings", default="1000,10000", help="comma-separated city sizes")
    parser.add_argument("--vehicles", type=int, default=3, help="start/goal pairs per city")
    parser.add_argument("--modes", default="default,paper", help="default and/or paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-slices", action="store_true", help="skip the sliced (10x more boxes) cities")
    parser.add_argument("--no-memory", action="store_true", help="skip the tracemalloc solve")
    parser.add_argument("--options", default="{}", help="planner options as JSON, e.g. '{\"global_stage\": false}'")
    parser.add_argument("--one-process", action="store_true", help="run every case in this process (peak RSS accumulates)")
    parser.add_argument("--out", default=str(REPO / "out" / "bench-scale"), help="output path without extension")
    args = parser.parse_args(argv)
    sizes = [int(x) for x in args.buildings.split(",")]
    modes = args.modes.split(",")
    if args.one_process:
        _warm_up()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# {ALGORITHM} 25x40, options {args.options}, Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs, "
          f"1-min load average {load:.1f} at start")
    print(HEADER)
    rows = []
    for n in sizes:
        for slices in (1,) if args.no_slices else (1, SLICES):
            for mode in modes:
                case = (n, slices, args.vehicles, mode == "paper", args.seed, not args.no_memory, json.loads(args.options))
                r = run_case(*case) if args.one_process else _case_in_fresh_process(case)
                rows.append(r)
                print(_row(r), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    load_end = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# 1-min load average {load_end:.1f} at the end")
    out.with_suffix(".md").write_text(HEADER + "\n" + "\n".join(_row(r) for r in rows) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
