"""Which reading of the paper's ambiguous parts is better, measured: the angles and Eqs. 15/18.

    python benchmarks/bench_readings.py            # prints, writes out/bench_readings.md
    python benchmarks/bench_readings.py --docs     # also replaces its section of docs/benchmarks.md

- Angles (§3.5.2 vs Eqs. 22-23): Adapted-RRT with `angles: drawn` and `angles: optimised`, each
  variant, --paper mode (the method alone), the paper's 12 cases at 25 x 40, `--runs` seeds.
- Eqs. 15 and 18: `mean_of: new` (DESIGN.md decision 8) and `mean_of: current` (as printed) for
  Adapted-RRT(I-GWO / Ex-GWO) and the waypoint I-GWO / Ex-GWO, --paper mode, same cases.
- The default mode at population 4, 1 iteration on the same cases: how far from the optimum.
- Angles on the small hard maps (`arrt_mav/maps/hard.py`): Adapted-RRT(Ex-GWO) --paper mode,
  3 seeds per case, success rate and cost over the recorded reference.

Costs over the exact optimum (visibility planner); seeds 1000, 1001, ...
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from arrt_mav.bench.cli import paper_mission_paths  # noqa: E402
from arrt_mav.planners import registry  # noqa: E402
from arrt_mav.planners.base import PlannerSettings, Problem  # noqa: E402
from arrt_mav.planners.visibility import reference_optimum_m  # noqa: E402
from arrt_mav.world import load_mission  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
from bench_planner import machine_line, replace_section  # noqa: E402

DOCS = REPO / "docs" / "benchmarks.md"
OUT = REPO / "out" / "bench_readings.md"


def _ratios(algorithm: str, settings: PlannerSettings, runs: int) -> np.ndarray:
    out = []
    for path in paper_mission_paths():
        mission = load_mission(path)
        for v in mission.vehicles:
            problem = Problem(mission.world, np.asarray(v.start_m), np.asarray(v.goal_m))
            opt = reference_optimum_m(mission.world, problem.start_m, problem.goal_m)
            for k in range(runs):
                result = registry.get(algorithm).solve(problem, settings, np.random.default_rng(1000 + k))
                out.append(result.cost_m / opt)
    return np.array(out)


def _row(label: str, reading: str, ratios: np.ndarray) -> str:
    ok = np.isfinite(ratios)
    r = ratios[ok]
    return (f"| {label} | {reading} | {np.median(r):.4f} | {r.mean():.4f} | {r.min():.4f} | {r.max():.4f} "
            f"| {ok.sum()}/{len(ratios)} |")


def _hard_row(reading: str, runs: int) -> str:
    from arrt_mav.maps.hard import hard_cases
    from arrt_mav.maps.references import reference_for

    ok, total, ratios = 0, 0, []
    for case in hard_cases(small_only=True):
        mission = load_mission(REPO / "missions" / f"{case.name}.yaml")
        for v in mission.vehicles:
            problem = Problem(mission.world, np.asarray(v.start_m), np.asarray(v.goal_m))
            ref = reference_for(case.name, v.id)
            for k in range(runs):
                settings = PlannerSettings(refine=False, options={"angles": reading})
                result = registry.get("adapted-rrt-exgwo").solve(problem, settings, np.random.default_rng(2000 + k))
                total += 1
                if result.status == "ok":
                    ok += 1
                    ratios.append(result.cost_m / ref.cost_m)
    return f"| adapted-rrt-exgwo --paper | {reading} | {ok}/{total} | {np.median(ratios):.4f} | {np.max(ratios):.4f} |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="seeds per case (default 5)")
    parser.add_argument("--docs", action="store_true", help="also replace the section of docs/benchmarks.md")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    header = "| Planner | Reading | Median/opt | Mean/opt | Best/opt | Worst/opt | Valid |\n|---|---|---:|---:|---:|---:|---:|"
    angles = [header]
    for variant in ("exgwo", "gwo", "igwo"):
        for reading in ("drawn", "optimised"):
            settings = PlannerSettings(refine=False, options={"angles": reading})
            angles.append(_row(f"adapted-rrt-{variant}", reading, _ratios(f"adapted-rrt-{variant}", settings, args.runs)))
    means = [header]
    for algorithm in ("adapted-rrt-exgwo", "adapted-rrt-igwo", "exgwo", "igwo"):
        for reading in ("new", "current"):
            settings = PlannerSettings(refine=False, options={"mean_of": reading})
            means.append(_row(algorithm, reading, _ratios(algorithm, settings, args.runs)))
    tiny = [header]
    for label, options in (("global stage on (default)", {}), ("global stage off", {"global_stage": False})):
        settings = PlannerSettings(population=4, iterations=1, options=options)
        tiny.append(_row("adapted-rrt-exgwo 4 x 1, default mode", label, _ratios("adapted-rrt-exgwo", settings, 10)))
    hard = ["| Planner | Angles | Success | Median/ref (found) | Worst/ref |", "|---|---|---:|---:|---:|"]
    hard += [_hard_row(reading, 3) for reading in ("drawn", "optimised")]
    wall = time.perf_counter() - t0
    section = (
        "## Readings of the paper, measured\n\n"
        f"Command: `python benchmarks/bench_readings.py{' --runs ' + str(args.runs) if args.runs != 5 else ''}`\n\n"
        f"{machine_line(1, wall, [])} The paper's 12 cases, 25 x 40 unless said, {args.runs} seeds per case "
        "(seeds 1000...), cost over the exact optimum.\n\n"
        f"Angles, --paper mode (the method alone):\n\n{chr(10).join(angles)}\n\n"
        f"Eqs. 15 and 18, --paper mode:\n\n{chr(10).join(means)}\n\n"
        f"The default mode at population 4, 1 iteration (10 seeds per case):\n\n{chr(10).join(tiny)}\n\n"
        f"Angles on the small hard maps, --paper mode, 3 seeds per case (seeds 2000...):\n\n{chr(10).join(hard)}\n"
    )
    print(section)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(section)
    if args.docs:
        replace_section(DOCS, "bench_readings", section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
