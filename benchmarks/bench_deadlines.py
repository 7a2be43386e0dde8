"""Deadlines that hold: does every planner return within time_limit_s x 1.2 + 50 ms?

    python benchmarks/bench_deadlines.py                      # 0.2 s and 1 s, the 10,000-building city and the corridors
    python benchmarks/bench_deadlines.py --limits 0.2 --maps hard-corridors --planners visibility rrt-star

In one warm process (`arrt_mav.planners.warm_up.warm()` first, so no compile is timed), each
planner solves each vehicle of each map with each `time_limit_s`; the wall time of `solve` is
compared with the bound. A map's first problem also builds that world's checker, grid and
graphs, which no deadline can cut short: it is reported apart ("first on the map"), and each
map gets one untimed solve first so the rows after it see what a daemon holding the map sees.
Writes out/bench-deadlines.csv and .md.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from arrt_mav.maps.hard import ensure_mission_files  # noqa: E402
from arrt_mav.planners import registry  # noqa: E402
from arrt_mav.planners.base import PlannerSettings, Problem  # noqa: E402
from arrt_mav.planners.warm_up import warm  # noqa: E402
from arrt_mav.world import load_mission  # noqa: E402

DEFAULT_PLANNERS = ("adapted-rrt-exgwo", "straight-mended", "exgwo", "pso", "rrt-star", "bpib-rrt-star", "tgsrt",
                    "visibility", "ompl-rrtconnect", "ompl-informed-rrtstar")
BOUND_FACTOR = 1.2
BOUND_SLACK_S = 0.05


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["hard-city-10000", "hard-corridors"])
    parser.add_argument("--planners", nargs="+", default=list(DEFAULT_PLANNERS))
    parser.add_argument("--limits", nargs="+", type=float, default=[0.2, 1.0], help="time_limit_s values")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench-deadlines.csv")
    args = parser.parse_args(argv)
    planners = [p for p in args.planners if p in registry.available()]
    warm(planners)
    rows = []
    for path in ensure_mission_files(args.maps, ROOT / "out" / "maps"):
        mission = load_mission(path)
        first = True
        for name in planners:
            planner = registry.get(name)
            for v in mission.vehicles:
                problem = Problem(mission.world, v.start_m, v.goal_m)
                if first:  # the world's caches are built here, untimed by the bound
                    t0 = time.perf_counter()
                    planner.solve(problem, PlannerSettings(time_limit_s=min(args.limits)), np.random.default_rng(0))
                    rows.append({"map": mission.name, "planner": name, "vehicle": v.id, "limit_s": min(args.limits),
                                 "wall_s": round(time.perf_counter() - t0, 3), "status": "first on the map",
                                 "bound_s": "", "held": ""})
                    first = False
                for limit in args.limits:
                    settings = PlannerSettings(time_limit_s=limit)
                    t0 = time.perf_counter()
                    result = planner.solve(problem, settings, np.random.default_rng(1))
                    wall = time.perf_counter() - t0
                    bound = limit * BOUND_FACTOR + BOUND_SLACK_S
                    rows.append({"map": mission.name, "planner": name, "vehicle": v.id, "limit_s": limit,
                                 "wall_s": round(wall, 3), "status": result.status, "bound_s": round(bound, 3),
                                 "held": wall <= bound})
                    print(f"{mission.name} {name} {v.id} limit {limit:g} s: {wall:.3f} s {result.status} "
                          f"{'held' if wall <= bound else 'OVER'}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    timed = [r for r in rows if r["held"] != ""]
    lines = ["| map | planner | limit s | worst wall s | bound s | held |", "|---|---|---|---|---|---|"]
    for key in sorted({(r["map"], r["planner"], r["limit_s"]) for r in timed}):
        group = [r for r in timed if (r["map"], r["planner"], r["limit_s"]) == key]
        worst = max(group, key=lambda r: r["wall_s"])
        held = sum(1 for r in group if r["held"])
        lines.append(f"| {key[0]} | {key[1]} | {key[2]:g} | {worst['wall_s']:.3f} | {worst['bound_s']:.3f} | "
                     f"{held}/{len(group)} |")
    firsts = [r for r in rows if r["status"] == "first on the map"]
    lines.append("")
    lines += [f"first problem on {r['map']} ({r['planner']}, builds its caches): {r['wall_s']:.2f} s" for r in firsts]
    md = args.out.with_suffix(".md")
    md.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"held in {sum(1 for r in timed if r['held'])} of {len(timed)} timed runs; wrote {args.out} and {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
