"""Post-optimisation benchmark: `refine_path` time per path on the paper maps and the hard maps.

    python benchmarks/bench_refine.py                       # paper maps, small hard maps, cities of 100 / 1,000 / 10,000
    python benchmarks/bench_refine.py --cases hard-city-1000 --repeats 7

The inputs are what the default mode hands refine: per vehicle, the global stage's path
(`global_stage.global_shortest_path`: on the cities the coarse whole-world A* path, whose bends
refine slides onto the box edges) and the straight start-goal line mended with Algorithm 2
(`straight-mended`), where each exists. Everything runs in one process; each path gets one
untimed warm-up refine (compilation, per-world caches), then the best and the median of
`--repeats` timed ones (wall clock). It prints one line per path (vertices in and out, length
in and out, times) and writes out/bench-refine.csv and .md.
"""

from __future__ import annotations

import argparse
import csv
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(REPO))

from arrt_mav.maps.hard import hard_case  # noqa: E402
from arrt_mav.planners.base import path_length_m  # noqa: E402
from arrt_mav.planners.checker import world_checker  # noqa: E402
from arrt_mav.planners.global_stage import global_shortest_path  # noqa: E402
from arrt_mav.planners.obstacle_management import ObstacleManager  # noqa: E402
from arrt_mav.planners.refine import refine_path  # noqa: E402
from arrt_mav.world import World, load_mission  # noqa: E402

DEFAULT_CASES = (
    "paper-small,paper-medium,paper-large,paper-crowded,hard-warehouse,hard-pillar-forest,hard-corridors,"
    "hard-city-100,hard-city-1000,hard-city-10000"
)
FIELDS = ["case", "vehicle", "input", "vertices_in", "vertices_out", "length_in_m", "length_out_m", "best_ms", "median_ms"]


def case_world(name: str) -> tuple[World, list[tuple[str, np.ndarray, np.ndarray]]]:
    """The world of a paper mission (`paper-*`) or a hard case, and its vehicles' start / goal."""
    if name.startswith("paper-"):
        mission = load_mission(REPO / "missions" / f"{name}.yaml")
        world, vehicles = mission.world, mission.vehicles
    else:
        case = hard_case(name)
        world, vehicles = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m), case.vehicles
    return world, [(v.id, np.array(v.start_m, float), np.array(v.goal_m, float)) for v in vehicles]


def input_paths(world: World, start: np.ndarray, goal: np.ndarray) -> list[tuple[str, np.ndarray]]:
    out = []
    found = global_shortest_path(world, start, goal).path_m
    if found is not None:
        out.append(("global", found))
    mended = ObstacleManager(world, world_checker(world)).detour_path(np.stack([start, goal]))
    if mended is not None:
        out.append(("mended", mended))
    return out


def run(cases: list[str], repeats: int, vehicles: int | None) -> list[dict]:
    rows = []
    for name in cases:
        world, pairs = case_world(name)
        for vid, start, goal in pairs[:vehicles]:
            for kind, path in input_paths(world, start, goal):
                refined = refine_path(path, world)  # warm-up: compilation, per-world caches
                times = []
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    refined = refine_path(path, world)
                    times.append(time.perf_counter() - t0)
                row = {
                    "case": name, "vehicle": vid, "input": kind, "vertices_in": len(path), "vertices_out": len(refined),
                    "length_in_m": round(path_length_m(path), 4), "length_out_m": round(path_length_m(refined), 4),
                    "best_ms": round(1e3 * min(times), 2), "median_ms": round(1e3 * float(np.median(times)), 2),
                }
                rows.append(row)
                print("  ".join(f"{row[k]}" for k in FIELDS), flush=True)
    return rows


def write(rows: list[dict], out: Path, command: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    lines = [f"Command: `{command}` ({platform.python_version()}, {platform.machine()})", "",
             "| " + " | ".join(FIELDS) + " |", "|" + "---|" * len(FIELDS)]
    lines += ["| " + " | ".join(str(r[k]) for k in FIELDS) + " |" for r in rows]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=DEFAULT_CASES, help="comma-separated paper missions and hard cases")
    parser.add_argument("--repeats", type=int, default=5, help="timed refines per path")
    parser.add_argument("--vehicles", type=int, default=None, help="first N vehicles per case (default: all)")
    parser.add_argument("--out", default=str(REPO / "out" / "bench-refine"), help="output path without extension")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        print("error: --repeats must be >= 1", file=sys.stderr)
        return 2
    print("  ".join(FIELDS))
    rows = run([c.strip() for c in args.cases.split(",") if c.strip()], args.repeats, args.vehicles)
    write(rows, Path(args.out), "python benchmarks/bench_refine.py " + " ".join(argv if argv is not None else sys.argv[1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
