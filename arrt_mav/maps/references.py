"""Reference costs of the hard-map suite: the best path any method found, and by what.

    python -m arrt_mav.maps.references --cases hard-window-1,hard-city-100   # recompute, print
    python -m arrt_mav.maps.references --write                               # every case -> the JSON

Each case (map, vehicle) records `cost_m` (the shortest collision-free path found), `method`
and `budget` (what found it), and `certified_optimum_m` when the global stage's lazy
obstacle inclusion finished (`global_stage.py`: the shortest path among a subset of the boxes
that is free among all of them is the optimum, to the visibility planner's accuracy), else
null. `cost_m` is never above a certified optimum by more than refine's rounding. The methods
tried, each within `GLOBAL_TIME_S`: the global stage on the full graph (up to `GLOBAL_MAX_BOXES`
boxes); above that, exact lazy A* over the whole world's visibility graph at the default spacing
with pairs up to `COARSE_PAIR_SPACINGS` spacings (a finer, longer-paired graph and no weight:
stronger than the default mode's coarse search), then refine; and OMPL InformedRRT* for
`OMPL_TIME_S` then our refine (when OMPL is installed). `--write` keeps a recorded reference
that is shorter than the recomputed one (a reference is the best any method found).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

REFERENCES_JSON = Path(__file__).with_name("hard_references.json")
GLOBAL_TIME_S = 240.0
GLOBAL_MAX_BOXES = 2000  # beyond this the full graph's rounds take hours; the coarse graph is tried
OMPL_TIME_S = 10.0


@dataclass(frozen=True)
class Reference:
    cost_m: float
    method: str
    budget: str
    certified_optimum_m: float | None


@functools.lru_cache(maxsize=1)
def _table() -> dict[str, dict]:
    if not REFERENCES_JSON.is_file():
        return {}
    return json.loads(REFERENCES_JSON.read_text())["cases"]


def reference_for(map_name: str, vehicle_id: str) -> Reference | None:
    """The recorded reference of a hard case, or None."""
    row = _table().get(f"{map_name}/{vehicle_id}")
    return None if row is None else Reference(**row)


def compute_reference(map_name: str, vehicle_id: str, cache_root: Path) -> Reference:
    from arrt_mav.collision import path_collision_free
    from arrt_mav.maps.hard import ensure_mission_files
    from arrt_mav.planners import registry
    from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
    from arrt_mav.planners.global_stage import COARSE_PAIR_SPACINGS, global_shortest_path, whole_world_path
    from arrt_mav.planners.visibility import default_edge_spacing_m
    from arrt_mav.planners.refine import refine_path
    from arrt_mav.planners.termination import Termination
    from arrt_mav.world import load_mission

    [path] = ensure_mission_files([map_name], cache_root)
    mission = load_mission(path)
    vehicle = next(v for v in mission.vehicles if v.id == vehicle_id)
    start, goal = np.asarray(vehicle.start_m, dtype=float), np.asarray(vehicle.goal_m, dtype=float)
    found: list[tuple[float, str, str]] = []
    certified = None
    if len(mission.world.boxes) <= GLOBAL_MAX_BOXES:
        t0 = time.perf_counter()
        g = global_shortest_path(
            mission.world, start, goal, termination=Termination(GLOBAL_TIME_S), max_rounds=10_000,
            edge_spacing_m=default_edge_spacing_m(mission.world),  # the full graph: a certified answer
        )
        if g.path_m is not None and path_collision_free(mission.world, g.path_m):
            cost = path_length_m(g.path_m)
            found.append((cost, "global stage (lazy visibility graph)", f"{time.perf_counter() - t0:.1f} s, {g.rounds} rounds"))
            certified = cost if g.certified else None
    else:  # the whole world's graph at the default spacing, exact A*, long pairs: a candidate, never certified
        t0 = time.perf_counter()
        spacing = default_edge_spacing_m(mission.world)
        path = whole_world_path(
            mission.world, start, goal, spacing_m=spacing, max_pair_length_m=COARSE_PAIR_SPACINGS * spacing,
            weight=1.0, termination=Termination(GLOBAL_TIME_S), max_pops=sys.maxsize,  # a reference: only its own clock
        )
        if path is not None:
            refined = refine_path(path, mission.world)
            if path_collision_free(mission.world, refined):
                budget = f"{time.perf_counter() - t0:.1f} s, spacing {spacing:.1f} m, pairs to {COARSE_PAIR_SPACINGS * spacing:.0f} m"
                found.append((path_length_m(refined), "whole-world visibility graph (lazy A*) + refine", budget))
    if "ompl-informed-rrtstar" in registry.available():
        result = registry.get("ompl-informed-rrtstar").solve(
            Problem(mission.world, start, goal), PlannerSettings(refine=False, time_limit_s=OMPL_TIME_S), np.random.default_rng(0)
        )
        if result.status == "ok":
            refined = refine_path(result.path_m, mission.world)
            if path_collision_free(mission.world, refined):
                found.append((path_length_m(refined), "ompl-informed-rrtstar + refine", f"{OMPL_TIME_S:g} s, seed 0"))
    if not found:
        return Reference(math.inf, "none found", "", None)
    cost, method, budget = min(found)
    return Reference(cost, method, budget, certified)


def write_table(refs: dict[str, Reference], seed: int) -> None:
    rows = {k: {**asdict(v), "cost_m": v.cost_m if math.isfinite(v.cost_m) else None} for k, v in sorted(refs.items())}
    REFERENCES_JSON.write_text(json.dumps({"seed": seed, "cases": rows}, indent=1) + "\n")
    _table.cache_clear()


def main(argv: list[str] | None = None) -> int:
    from arrt_mav.maps.hard import CASE_NAMES, DEFAULT_SEED, hard_case

    parser = argparse.ArgumentParser(prog="python -m arrt_mav.maps.references", description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASE_NAMES), help="comma-separated case names (default: all)")
    parser.add_argument("--cache", type=Path, default=Path("out/maps"), help="where the big cities are generated")
    parser.add_argument("--write", action="store_true", help=f"update {REFERENCES_JSON.name} with the results")
    args = parser.parse_args(argv)
    refs = {k: Reference(**v) for k, v in _table().items()}
    for name in [c for c in args.cases.split(",") if c]:
        for vehicle in hard_case(name).vehicles:
            key = f"{name}/{vehicle.id}"
            ref = compute_reference(name, vehicle.id, args.cache)
            recorded = refs.get(key)
            if recorded is not None and recorded.cost_m < ref.cost_m - 1e-9:  # references only get better
                print(f"{key}: recomputed {ref.cost_m:.3f} m by {ref.method}; the recorded {recorded.cost_m:.3f} m stays")
                ref = Reference(recorded.cost_m, recorded.method, recorded.budget, ref.certified_optimum_m or recorded.certified_optimum_m)
            refs[key] = ref
            print(f"{name}/{vehicle.id}: {ref.cost_m:.3f} m by {ref.method} ({ref.budget}); certified {ref.certified_optimum_m}", flush=True)
            if args.write:
                write_table(refs, DEFAULT_SEED)
    return 0


if __name__ == "__main__":
    sys.exit(main())
