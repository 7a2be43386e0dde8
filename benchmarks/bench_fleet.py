"""Fleet benchmark: many vehicles of one mission deconflicted in space and time.

    python benchmarks/bench_fleet.py                          # 3, 12, 50, 100 vehicles x small, city, plaza
    python benchmarks/bench_fleet.py --sizes 100 --maps city  # one case
    python benchmarks/bench_fleet.py --volumes                # keep the 4D volumes apart too

Maps: the paper's small map (50 m cube), the 1 km x 1 km city of 100 buildings from the hard-map
suite (`hard-city-100`), and a plaza (N vehicles on a circle, each flying to just past the point
opposite, halfway between two starts, so every route crosses the centre; radius 40 m, or wider so 2N endpoints keep 7.5 m).
With 3 vehicles the small map and the city fly their mission's own vehicles; otherwise starts and
goals are drawn from a seeded generator, every endpoint at least 1.5 x separation from every other
and outside every box: on the city's streets (on the ground), and anywhere in the small map's
free space (its ground holds only ~30 such points, so most of its vehicles start in the air, and
they hold at their goal instead of landing, since the ground below a goal may be a box).

Every vehicle flies its flown route (arrt_mav.flown_route: takeoff above a start on the ground, the
legs planned with the planner, the landing below the goal).
Per case: the time to plan every vehicle alone (the route planner), the time to deconflict those
routes (delays, re-plans and the final whole-fleet check), the makespan and total delay against
independent planning, the minimum separation before and after (exact, margin applied), and the
conflicts resolved per method. Results go to out/bench-fleet/ (results.json, results.md).
Target: 100 vehicles on the 1 km^2 city deconflicted in under 10 s, separation never below
separation_m.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(REPO))

from arrt_mav.fleet.conflicts import min_separation  # noqa: E402
from arrt_mav.fleet.resolve import FleetConflictError, FleetSettings, FleetVehicle, deconflict, independent_routes  # noqa: E402
from arrt_mav.fleet.route_planners import flown_route_planner, registry_planner  # noqa: E402
from arrt_mav.fleet.timing import schedule  # noqa: E402
from arrt_mav.maps.hard import hard_case  # noqa: E402
from arrt_mav.mission import EndAction  # noqa: E402
from arrt_mav.planners.base import PlannerSettings  # noqa: E402
from arrt_mav.world import Box, World, load_mission  # noqa: E402

MAPS = ("small", "city", "plaza")
SIZES = (3, 12, 50, 100)
TARGET_S = 10.0


@dataclass(frozen=True)
class CaseResult:
    map: str
    vehicles: int
    plan_s: float  # every vehicle planned alone
    deconflict_s: float
    makespan_s: float
    independent_makespan_s: float
    total_delay_s: float
    min_separation_m: float
    independent_min_separation_m: float
    resolved_by_delay: int
    resolved_by_replan: int
    replanned_vehicles: int
    separation_m: float
    failed: str = ""  # the pair that could not be kept apart, when deconfliction failed


def _free_points(world: World, rng: np.random.Generator, count: int, z_range: tuple[float, float], taken: list[np.ndarray], spacing_m: float) -> list[np.ndarray]:
    lo, hi = np.array(world.bounds_min_m, float), np.array(world.bounds_max_m, float)
    out: list[np.ndarray] = []
    for _ in range(200_000):
        if len(out) == count:
            return out
        p = rng.uniform(lo, hi)
        p[2] = rng.uniform(*z_range)
        if world.boxes_containing(p) or any(np.linalg.norm(p - q) < spacing_m for q in taken + out):
            continue
        out.append(p)
    raise RuntimeError(f"could not place {count} free endpoints {spacing_m} m apart")


def _random_vehicles(world: World, rng: np.random.Generator, n: int, z_range: tuple[float, float], spacing_m: float) -> list[FleetVehicle]:
    starts = _free_points(world, rng, n, z_range, [], spacing_m)
    goals = _free_points(world, rng, n, z_range, starts, spacing_m)
    return [FleetVehicle(f"v{i:03d}", tuple(s.tolist()), tuple(g.tolist())) for i, (s, g) in enumerate(zip(starts, goals))]


def _plaza(n: int) -> tuple[World, list[FleetVehicle]]:
    radius_m = max(40.0, 2 * n * 7.5 / (2 * math.pi))
    centre = radius_m + 10.0
    world = World((0, 0, 0), (2 * centre, 2 * centre, 30), (Box("fountain", (centre - 3, centre - 3, 0), (centre + 3, centre + 3, 3)),), 0.5)
    vehicles = []
    for k in range(n):
        a = 2 * math.pi * k / n
        b = a + math.pi + (math.pi / n if n % 2 == 0 else 0.0)  # halfway between the starts across the centre
        start = (centre + radius_m * math.cos(a), centre + radius_m * math.sin(a), 0.0)
        goal = (centre + radius_m * math.cos(b), centre + radius_m * math.sin(b), 0.0)
        vehicles.append(FleetVehicle(f"p{k:03d}", start, goal))
    return world, vehicles


def build_case(map_name: str, n: int, seed: int, spacing_m: float) -> tuple[World, list[FleetVehicle]]:
    rng = np.random.default_rng([seed, MAPS.index(map_name), n])
    if map_name == "plaza":
        return _plaza(n)
    if map_name == "small":
        mission = load_mission(REPO / "missions" / "paper-small.yaml")
        world, own, z_range = mission.world, mission.vehicles, (0.0, 50.0)
    else:
        case = hard_case("hard-city-100")
        world, own, z_range = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m), case.vehicles, (0.0, 0.0)
    if n == len(own):
        return world, [FleetVehicle(v.id, v.start_m, v.goal_m) for v in own]
    return world, _random_vehicles(world, rng, n, z_range, spacing_m)


def run_case(map_name: str, n: int, algorithm: str, settings: FleetSettings, seed: int) -> CaseResult:
    world, vehicles = build_case(map_name, n, seed, 1.5 * settings.separation_m)
    # the small map's random goals float above its boxes: there the vehicles hold at the goal
    end = EndAction.NONE if map_name == "small" and n != 3 else EndAction.LAND
    plan_route = flown_route_planner(algorithm, PlannerSettings(), seed, end_action=end)
    registry_planner(algorithm, PlannerSettings(), seed)(World((0, 0, 0), (10, 10, 10)), np.array([1.0, 1, 1]), np.array([9.0, 9, 9]))  # load compiled kernels, untimed
    t0 = time.perf_counter()
    routes = independent_routes(world, vehicles, plan_route)
    t1 = time.perf_counter()
    alone = [schedule(v.id, r, v.speed, v.start_time_s) for v, r in zip(vehicles, routes)]
    closest_alone = min_separation(alone, settings.time_margin_s)
    try:
        plan = deconflict(world, vehicles, routes, plan_route, settings)
    except FleetConflictError as exc:
        nan = math.nan
        return CaseResult(map_name, n, t1 - t0, time.perf_counter() - t1, nan, max(r.end_time_s for r in alone), nan, nan,
                          closest_alone.distance_m if closest_alone else math.inf, 0, 0, 0, settings.separation_m, str(exc))
    t2 = time.perf_counter()
    by = plan.resolved_by()
    return CaseResult(
        map_name, n, t1 - t0, t2 - t1, plan.makespan_s, plan.independent_makespan_s, plan.total_delay_s,
        plan.min_separation_m, closest_alone.distance_m if closest_alone else math.inf,
        by["delay"], by["replan"], sum(o.method == "replan" for o in plan.outcomes), settings.separation_m,
    )


HEADER = (
    "| map | vehicles | plan alone s | deconflict s | makespan s (alone) | total delay s | min sep m (alone) | resolved: delay / replan | re-planned vehicles |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def row(r: CaseResult) -> str:
    if r.failed:
        return f"| {r.map} | {r.vehicles} | {r.plan_s:.2f} | {r.deconflict_s:.2f} | FAILED: {r.failed} | | | | |"
    return (
        f"| {r.map} | {r.vehicles} | {r.plan_s:.2f} | {r.deconflict_s:.2f} | {r.makespan_s:.1f} ({r.independent_makespan_s:.1f}) | "
        f"{r.total_delay_s:.1f} | {r.min_separation_m:.2f} ({r.independent_min_separation_m:.2f}) | "
        f"{r.resolved_by_delay} / {r.resolved_by_replan} | {r.replanned_vehicles} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default=",".join(MAPS), help=f"comma-separated, of {', '.join(MAPS)}")
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)), help="vehicle counts, comma-separated")
    parser.add_argument("--algorithm", default="adapted-rrt-exgwo", help="route planner for every vehicle")
    parser.add_argument("--separation", type=float, default=5.0, help="separation_m")
    parser.add_argument("--margin", type=float, default=2.0, help="time_margin_s")
    parser.add_argument("--volumes", action="store_true", help="deconflict on the 4D volumes too")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench-fleet")
    args = parser.parse_args(argv)
    maps = [m.strip() for m in args.maps.split(",") if m.strip()]
    bad = [m for m in maps if m not in MAPS]
    if bad:
        parser.error(f"--maps: unknown {bad[0]!r}; choose from {', '.join(MAPS)}")
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    settings = FleetSettings(separation_m=args.separation, time_margin_s=args.margin, volumes=args.volumes)
    print(f"separation_m {settings.separation_m}, time_margin_s {settings.time_margin_s}, volumes {settings.volumes}, "
          f"planner {args.algorithm}, seed {args.seed}; {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    print(HEADER)
    results = []
    for map_name in maps:
        for n in sizes:
            result = run_case(map_name, n, args.algorithm, settings, args.seed)
            results.append(result)
            print(row(result), flush=True)
    done = [r for r in results if not r.failed]
    worst = min((r.min_separation_m - r.separation_m for r in done), default=math.inf)
    city = [r for r in results if r.map == "city" and r.vehicles == 100]
    summary = [f"separation kept in every case deconflicted: {'yes' if worst >= 0 else 'NO'} (smallest margin over separation_m: {worst:.4f} m); "
               f"{len(results) - len(done)} of {len(results)} cases failed to deconflict"]
    if city and not city[0].failed:
        verdict = "met" if city[0].deconflict_s < TARGET_S else "MISSED"
        summary.append(f"target: 100 vehicles on the 1 km^2 city deconflicted in {city[0].deconflict_s:.2f} s (< {TARGET_S:.0f} s: {verdict}); "
                       f"planning them alone took {city[0].plan_s:.2f} s more")
    for line in summary:
        print(line)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"settings": asdict(settings), "algorithm": args.algorithm, "seed": args.seed, "cases": [asdict(r) for r in results]}, indent=1))
    (args.out / "results.md").write_text("\n".join([HEADER, *map(row, results), "", *summary, ""]))
    print(f"wrote {args.out / 'results.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
