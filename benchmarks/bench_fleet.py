"""Fleet benchmark: crowded missions deconflicted, then flown with acceleration limits and speed error.

    python benchmarks/bench_fleet.py                                  # the four scenarios and the 1,000-vehicle city
    python benchmarks/bench_fleet.py --scenarios corridor-20,circle-50 --draws 2
    python benchmarks/bench_fleet.py --scenarios city-1000 --restarts 0

Scenarios (arrt_mav/fleet/scenarios.py, seeded): corridor-20 (two groups swap ends through a 10 m
corridor), circle-50 (each to the far side of a 100 m radius circle), city-100 and city-1000
(random street pairs in the 1,000-building city), mixed-speed-40 (2-15 m/s, starts 0-60 s apart).
Every vehicle takes off and lands; mission defaults: separation_m 5, time_margin_s 2, accel_mps2
2.5, speed_error 0.1 (the timing tube, docs/fleet.md).

Per scenario: the time to plan every vehicle alone and to deconflict them; makespan and sum of
arrival times against the independent bound (every vehicle flying its own route at once); the
planned minimum separation (exact, tubes applied); and the separation flown: the exported mission
items flown by arrt_mav.fleet.simulate at a = 2 and 3 m/s^2, each vehicle's speeds off by a draw
within +-10 % (half of them at the bound) and its launch off by a draw within +-time_margin_s,
the worst of --draws seeded draws. Vehicles the deconfliction could not keep apart stay on the
ground and are named (ground_unresolved).

Beside them, when `pymapf` is installed (pip install pymapf), its prioritised planner and LaCAM on
the same two crowded scenarios on a 5 m grid (one vehicle per cell, 4-connected, 1 s steps, no
timing margin): makespan and sum of costs against their own independent bound.
Results go to out/bench-fleet/ (results.json, results.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(REPO))

from arrt_mav.fleet.conflicts import min_separation  # noqa: E402
from arrt_mav.fleet.resolve import FleetSettings, deconflict, independent_routes  # noqa: E402
from arrt_mav.fleet.route_planners import flown_route_planner, registry_planner  # noqa: E402
from arrt_mav.fleet.scenarios import Scenario, scenario  # noqa: E402
from arrt_mav.fleet.simulate import fly_fleet, speed_factors  # noqa: E402
from arrt_mav.fleet.timing import TimedRoute  # noqa: E402
from arrt_mav.planners.base import PlannerSettings  # noqa: E402
from arrt_mav.world import PX4_SITL_HOME, World  # noqa: E402

SCENARIOS = ("corridor-20", "circle-50", "city-100", "mixed-speed-40", "city-1000")
ACCELERATIONS = (2.0, 3.0)
GRID_SCENARIOS = ("corridor-20", "circle-50")


@dataclass(frozen=True)
class CaseResult:
    scenario: str
    vehicles: int
    plan_s: float  # every vehicle planned alone
    deconflict_s: float
    deconflicted: int  # vehicles that fly
    grounded: list[str]  # the rest, kept on the ground
    makespan_ratio: float
    arrivals_ratio: float
    planned_min_separation_m: float
    flown_min_separation_m: dict[str, float]  # per acceleration, the worst of the draws
    flight_problems: int
    replanned: int
    separation_m: float
    grounded_why: list[str] = field(default_factory=list)


def run_case(name: str, settings: FleetSettings, algorithm: str, seed: int, draws: int) -> CaseResult:
    sc = scenario(name, seed)
    plan_route = flown_route_planner(algorithm, PlannerSettings(), seed)
    t0 = time.perf_counter()
    routes = independent_routes(sc.world, sc.vehicles, plan_route)
    t1 = time.perf_counter()
    print(f"  {name}: {len(routes)} vehicles planned alone in {t1 - t0:.1f} s; deconflicting", file=sys.stderr, flush=True)
    plan = deconflict(sc.world, sc.vehicles, routes, plan_route, settings)
    t2 = time.perf_counter()
    print(f"  {name}: deconflicted in {t2 - t1:.1f} s; flying the plan", file=sys.stderr, flush=True)
    flying = {o.vehicle_id for o in plan.outcomes}
    speeds = {v.id: v.speed for v in sc.vehicles}
    timed = [o.route for o in plan.outcomes]
    grounded = [np.asarray(v.start_m, float) for v in sc.vehicles if v.id not in flying]
    flown: dict[str, float] = {}
    problems = 0
    for accel in ACCELERATIONS:
        worst = math.inf
        for draw in range(draws):
            rng = np.random.default_rng([seed, draw, int(accel * 10)])
            factors = speed_factors(rng, len(timed), 0.1)
            late_s = rng.uniform(-settings.time_margin_s, settings.time_margin_s, len(timed))
            flights = fly_fleet(timed, [speeds[r.vehicle_id].speed_mps for r in timed], [speeds[r.vehicle_id].climb_mps for r in timed],
                                PX4_SITL_HOME, speed_factor=factors, accel_mps2=accel, launch_offsets_s=late_s)
            problems += sum(len(f.problems) for f in flights)
            stands = [TimedRoute(f"grounded{k}", p.reshape(1, 3), np.zeros(1)) for k, p in enumerate(grounded)]
            closest = min_separation([f.route for f in flights] + stands, 0.0)
            worst = min(worst, closest.distance_m if closest else math.inf)
        flown[f"{accel:g}"] = worst
    return CaseResult(
        name, len(sc.vehicles), t1 - t0, t2 - t1, len(plan.outcomes), [g for g, _ in plan.grounded],
        plan.makespan_s / plan.independent_makespan_s, plan.arrivals_sum_s / plan.independent_arrivals_sum_s,
        plan.min_separation_m, flown, problems, sum(o.method == "replan" for o in plan.outcomes), settings.separation_m,
        [why for _, why in plan.grounded],
    )


# ------------------------------------------------------------------ the grid peer


def _grid_case(sc: Scenario, cell_m: float) -> tuple[list[list[int]], list[tuple[str, tuple[int, int], tuple[int, int]]]]:
    lo, hi = np.array(sc.world.bounds_min_m[:2], float), np.array(sc.world.bounds_max_m[:2], float)
    shape = np.ceil((hi - lo) / cell_m).astype(int)
    grid = [[0] * int(shape[0]) for _ in range(int(shape[1]))]  # rows = y, cols = x
    for box in sc.world.boxes:
        x0, y0 = np.floor((np.array(box.min_m[:2]) - lo) / cell_m).astype(int)
        x1, y1 = np.ceil((np.array(box.max_m[:2]) - lo) / cell_m).astype(int)
        for row in range(max(y0, 0), min(y1, shape[1])):
            for col in range(max(x0, 0), min(x1, shape[0])):
                grid[row][col] = 1
    taken: set[tuple[int, int]] = set()

    def cell(p: tuple[float, ...]) -> tuple[int, int]:
        col, row = np.clip(np.floor((np.array(p[:2]) - lo) / cell_m).astype(int), 0, shape - 1)
        for ring in range(4):  # the nearest free cell when rounding put two endpoints in one
            for dr in range(-ring, ring + 1):
                for dc in range(-ring, ring + 1):
                    r, c = int(row + dr), int(col + dc)
                    if 0 <= r < shape[1] and 0 <= c < shape[0] and not grid[r][c] and (r, c) not in taken:
                        taken.add((r, c))
                        return r, c
        raise RuntimeError("no free grid cell near an endpoint")

    starts = [cell(v.start_m) for v in sc.vehicles]
    goals = [cell(v.goal_m) for v in sc.vehicles]
    return grid, [(v.id, s, g) for v, s, g in zip(sc.vehicles, starts, goals)]


def run_grid_peer(name: str, solver: str, seed: int, cell_m: float = 5.0) -> dict:
    import pymapf

    sc = scenario(name, seed)
    grid, agents = _grid_case(sc, cell_m)
    gmap = pymapf.GridMap(grid)
    problem = pymapf.MAPFProblem(gmap, [pymapf.Agent(i, start=s, goal=g) for i, s, g in agents])
    alone = []
    for i, s, g in agents:
        single = pymapf.solve(pymapf.MAPFProblem(gmap, [pymapf.Agent(i, start=s, goal=g)]), "prioritized")
        alone.append(len(single.paths[i]) - 1)
    t0 = time.perf_counter()
    solution = pymapf.solve(problem, solver)
    elapsed = time.perf_counter() - t0
    if solution is None:
        return {"scenario": name, "solver": solver, "solved": False, "time_s": elapsed}
    return {
        "scenario": name, "solver": solver, "solved": bool(solution.is_valid()), "time_s": elapsed,
        "makespan_ratio": solution.makespan / max(alone), "sum_ratio": solution.sum_of_costs / sum(alone),
    }


# ------------------------------------------------------------------ output

HEADER = (
    "| scenario | vehicles | plan alone s | deconflict s | flying (grounded) | makespan / bound | arrivals / bound | "
    "planned min sep m | flown min sep m, a = 2 / 3 m/s^2, +-10 % | re-planned |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def row(r: CaseResult) -> str:
    flown = " / ".join(f"{r.flown_min_separation_m[f'{a:g}']:.2f}" for a in ACCELERATIONS)
    grounded = f" ({len(r.grounded)}: {', '.join(r.grounded[:5])}{'...' if len(r.grounded) > 5 else ''})" if r.grounded else ""
    return (f"| {r.scenario} | {r.vehicles} | {r.plan_s:.2f} | {r.deconflict_s:.2f} | {r.deconflicted}{grounded} | "
            f"{r.makespan_ratio:.2f} | {r.arrivals_ratio:.2f} | {r.planned_min_separation_m:.2f} | {flown} | {r.replanned} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=",".join(SCENARIOS), help=f"comma-separated, of {', '.join(SCENARIOS)}")
    parser.add_argument("--algorithm", default="adapted-rrt-exgwo", help="route planner for every vehicle")
    parser.add_argument("--restarts", type=int, default=FleetSettings().restarts, help="orders tried beyond the first")
    parser.add_argument("--draws", type=int, default=3, help="seeded flights per acceleration (the worst is reported)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-grid-peer", action="store_true", help="skip pymapf even when it is installed")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench-fleet")
    args = parser.parse_args(argv)
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if bad:
        parser.error(f"--scenarios: unknown {bad[0]!r}; choose from {', '.join(SCENARIOS)}")
    settings = FleetSettings(restarts=args.restarts, ground_unresolved=True)
    print(f"separation_m {settings.separation_m}, time_margin_s {settings.time_margin_s}, restarts {settings.restarts}, "
          f"planner {args.algorithm}, seed {args.seed}, {args.draws} draws; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    registry_planner(args.algorithm, PlannerSettings(), 0)(World((0, 0, 0), (10, 10, 10)), np.array([1.0, 1, 1]), np.array([9.0, 9, 9]))  # compile, untimed
    print(HEADER)
    results = []
    for name in names:
        big = name == "city-1000"
        case_settings = replace(settings, restarts=0) if big else settings  # one order: the longest flight first
        result = run_case(name, case_settings, args.algorithm, args.seed, 1 if big else args.draws)
        results.append(result)
        print(row(result), flush=True)
    peers = []
    try:
        import pymapf  # noqa: F401

        have_peer = not args.no_grid_peer
    except ImportError:
        have_peer = False
        print("pymapf is not installed (pip install pymapf): no grid peer")
    if have_peer:
        print("| grid peer (pymapf, 5 m cells) | solver | solved | time s | makespan / bound | sum of costs / bound |\n|---|---|---|---:|---:|---:|")
        for name in GRID_SCENARIOS:
            for solver in ("prioritized", "lacam"):
                peer = run_grid_peer(name, solver, args.seed)
                peers.append(peer)
                print(f"| {name} | {solver} | {peer['solved']} | {peer['time_s']:.2f} | {peer.get('makespan_ratio', math.nan):.2f} | "
                      f"{peer.get('sum_ratio', math.nan):.2f} |", flush=True)
    kept = all(min(r.flown_min_separation_m.values()) >= r.separation_m for r in results)
    summary = [f"separation flown >= separation_m in every case: {'yes' if kept else 'NO'}"]
    for r in results:
        if r.scenario in ("city-100", "city-1000"):
            share = r.deconflicted / r.vehicles
            summary.append(f"{r.scenario}: planned alone {r.plan_s:.1f} s + deconflicted {r.deconflict_s:.1f} s = "
                           f"{r.plan_s + r.deconflict_s:.1f} s; {100 * share:.1f} % fly")
    for line in summary:
        print(line)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"settings": asdict(settings), "algorithm": args.algorithm, "seed": args.seed,
                                                        "cases": [asdict(r) for r in results], "grid_peer": peers}, indent=1))
    (args.out / "results.md").write_text("\n".join([HEADER, *map(row, results), "", *summary, ""]))
    print(f"wrote {args.out / 'results.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
