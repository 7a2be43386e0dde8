"""The hard-map suite: maps the planner was not built around, generated from one seed.

    python -m arrt_mav.maps.hard --write .          # the small cases -> missions/ and obstacles/
    python -m arrt_mav.maps.hard --write out/maps --all   # every case, the big cities too

Cases (map frame, ENU metres; every start and goal is free with the case's clearance):

- `hard-enclosure-roof-W`, `hard-enclosure-side-W` (W = 1, 2, 12 m): a 20 m x 20 m x 12 m room
  with 0.5 m walls whose only opening is a W x W hole in the roof, or a W wide (at most 8 m
  tall) opening in the east wall; one vehicle flies in, one flies out. The walls and roof are
  cut into boxes that share face planes around the opening.
- `hard-window-W` (W = 1, 2, 3, 4 m, no clearance) and `hard-window-W-clear` (W = 1, 2, 4 m,
  clearance 0.25 m): a wall across a 200 m x 120 m x 40 m map, 1 m thick, with one W x W window
  far from the straight start-goal lines; four boxes sharing face planes.
- `hard-city-N` (N = 100, 1,000, 10,000 buildings) over 1 km x 1 km x 120 m: one building per
  street-grid cell (cells of 1 km / ceil(sqrt N)), footprints 40-75 % of the cell, heights
  8-110 m, streets at least a quarter of a cell wide; starts and goals on street corners.
- `hard-warehouse`: 80 m x 50 m x 12 m hall with two blocks of 8 m racks and 3 m aisles, a
  mezzanine plate at 4 m on columns, and floor-to-ceiling building columns.
- `hard-pillar-forest`: 196 floor-to-ceiling pillars of 1-2.5 m on a jittered 7 m grid.
- `hard-corridors`: a serpentine of eight 2 m wide, 100 m long corridors (walls floor to
  ceiling, 1.5 m turns at alternating ends).

Everything random is drawn from `numpy.random.default_rng([seed, case index])`, so a case
is the same for a seed whatever other cases are built. `small` cases have files in the repo
(`missions/hard-*.yaml`, `obstacles/hard-*.yaml`, a test checks they equal the generator's);
the 1,000 and 10,000 building cities are written on demand (`ensure_mission_files`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arrt_mav.world import Box, Vec3, Vehicle

DEFAULT_SEED = 0
ORIGIN_LINE = "origin: {lat: 47.3977419, lon: 8.5455938, alt: 488.0}"
PLANNER_DEFAULTS = "algorithm: adapted-rrt-exgwo, population: 25, iterations: 40, stations: 5"


@dataclass(frozen=True)
class HardCase:
    name: str
    description: str
    bounds_min_m: Vec3
    bounds_max_m: Vec3
    boxes: tuple[Box, ...]
    vehicles: tuple[Vehicle, ...]
    clearance_m: float
    small: bool  # kept as files in the repo and run by the tests


def _box(name: str, lo: Sequence[float], hi: Sequence[float]) -> Box:
    return Box(name, tuple(float(v) for v in lo), tuple(float(v) for v in hi))  # type: ignore[arg-type]


def _vehicle(vid: str, start: Sequence[float], goal: Sequence[float]) -> Vehicle:
    return Vehicle(vid, tuple(float(v) for v in start), tuple(float(v) for v in goal))  # type: ignore[arg-type]


# ------------------------------------------------------------------ enclosures


ROOM_LO, ROOM_HI, ROOM_TOP_M, WALL_M = 20.0, 40.0, 12.0, 0.5


def _room_walls(skip_east: bool) -> list[Box]:
    lo, hi, top, t = ROOM_LO, ROOM_HI, ROOM_TOP_M, WALL_M
    walls = [
        _box("wall-west", (lo, lo, 0), (lo + t, hi, top)),
        _box("wall-south", (lo + t, lo, 0), (hi - t, lo + t, top)),
        _box("wall-north", (lo + t, hi - t, 0), (hi - t, hi, top)),
    ]
    if not skip_east:
        walls.append(_box("wall-east", (hi - t, lo, 0), (hi, hi, top)))
    return walls


def _enclosure(width_m: float, where: str) -> HardCase:
    lo, hi, top, t = ROOM_LO, ROOM_HI, ROOM_TOP_M, WALL_M
    mid, half = (lo + hi) / 2, width_m / 2
    if where == "roof":
        boxes = _room_walls(skip_east=False) + [
            _box("roof-west", (lo, lo, top), (mid - half, hi, top + t)),
            _box("roof-east", (mid + half, lo, top), (hi, hi, top + t)),
            _box("roof-south", (mid - half, lo, top), (mid + half, mid - half, top + t)),
            _box("roof-north", (mid - half, mid + half, top), (mid + half, hi, top + t)),
        ]
        opening = f"a {width_m:g} m x {width_m:g} m hole in the roof"
    else:
        z0, z1 = 2.0, 2.0 + min(width_m, 8.0)
        boxes = _room_walls(skip_east=True) + [
            _box("roof", (lo, lo, top), (hi, hi, top + t)),
            _box("east-south", (hi - t, lo, 0), (hi, mid - half, top)),
            _box("east-north", (hi - t, mid + half, 0), (hi, hi, top)),
            _box("east-below", (hi - t, mid - half, 0), (hi, mid + half, z0)),
            _box("east-above", (hi - t, mid - half, z1), (hi, mid + half, top)),
        ]
        opening = f"a {width_m:g} m wide, {z1 - z0:g} m tall opening in the east wall"
    vehicles = (_vehicle("uav1", (5, 5, 0), (32, 28, 3)), _vehicle("uav2", (25, 35, 1), (55, 55, 20)))
    return HardCase(
        f"hard-enclosure-{where}-{width_m:g}",
        f"A closed 20 m x 20 m x 12 m room whose only opening is {opening}; uav1 flies in, uav2 out.",
        (0, 0, 0), (60, 60, 30), tuple(boxes), vehicles, 0.2, True,
    )


# ------------------------------------------------------------------ windows


WINDOW_MAP_M = (200.0, 120.0, 40.0)


def _window(width_m: float, clearance_m: float) -> HardCase:
    # The map is big enough that the visibility planner's default edge spacing (diagonal / 100,
    # 2.4 m) is wider than the 1 and 2 m windows, and the window is far from the straight lines.
    x0, x1, yc, zc, half = 100.0, 101.0, 90.0, 10.0, width_m / 2
    sx, sy, sz = WINDOW_MAP_M
    boxes = (
        _box("wall-south", (x0, 0, 0), (x1, yc - half, sz)),
        _box("wall-north", (x0, yc + half, 0), (x1, sy, sz)),
        _box("below-window", (x0, yc - half, 0), (x1, yc + half, zc - half)),
        _box("above-window", (x0, yc - half, zc + half), (x1, yc + half, sz)),
    )
    suffix = "-clear" if clearance_m > 0 else ""
    with_clearance = f", clearance {clearance_m:g} m" if clearance_m > 0 else ", no clearance"
    vehicles = (_vehicle("uav1", (10, 20, 0), (190, 100, 30)), _vehicle("uav2", (190, 10, 0), (10, 110, 5)))
    return HardCase(
        f"hard-window-{width_m:g}{suffix}",
        f"A wall across the whole map with one {width_m:g} m x {width_m:g} m window{with_clearance}; "
        "four boxes sharing face planes.",
        (0, 0, 0), WINDOW_MAP_M, boxes, vehicles, clearance_m, True,
    )


# ------------------------------------------------------------------ cities


CITY_SIZE_M, CITY_CEILING_M = 1000.0, 120.0


def _city(buildings: int, rng: np.random.Generator) -> HardCase:
    k = math.ceil(math.sqrt(buildings))
    cell = CITY_SIZE_M / k
    cells = rng.choice(k * k, size=buildings, replace=False)
    cells.sort()
    ix, iy = cells % k, cells // k
    size = rng.uniform(0.40, 0.75, (buildings, 2)) * cell
    margin = 0.125 * cell  # each side of a cell: streets are at least a quarter cell wide
    slack = cell - 2 * margin - size
    offset = margin + rng.random((buildings, 2)) * slack
    lo_xy = np.stack([ix, iy], axis=1) * cell + offset
    hi_xy = lo_xy + size
    height = rng.uniform(8.0, 110.0, buildings)
    boxes = tuple(
        _box(f"b{i + 1}", (round(lo_xy[i, 0], 2), round(lo_xy[i, 1], 2), 0), (round(hi_xy[i, 0], 2), round(hi_xy[i, 1], 2), round(height[i], 1)))
        for i in range(buildings)
    )
    c, far, mid = cell, CITY_SIZE_M - cell, (k // 2) * cell  # street corners
    vehicles = (
        _vehicle("uav1", (c, c, 0), (far, far, 15)),
        _vehicle("uav2", (c, far, 0), (far, c, 40)),
        _vehicle("uav3", (c, mid, 0), (far, mid + 3 * cell, 60)),
    )
    return HardCase(
        f"hard-city-{buildings}",
        f"{buildings} buildings (8-110 m) on a {k} x {k} street grid over 1 km x 1 km x 120 m.",
        (0, 0, 0), (CITY_SIZE_M, CITY_SIZE_M, CITY_CEILING_M), boxes, vehicles, 0.5, buildings <= 100,
    )


# ------------------------------------------------------------------ indoor


def _warehouse() -> HardCase:
    boxes: list[Box] = []
    rows_y = [6.0 + 4.2 * r for r in range(9)]  # 1.2 m deep racks, 3 m aisles
    for block, (x0, x1) in enumerate(((26.0, 50.0), (54.0, 77.0))):
        for r, y0 in enumerate(rows_y):
            boxes.append(_box(f"rack{block + 1}-{r + 1}", (x0, y0, 0), (x1, y0 + 1.2, 8)))
    boxes.append(_box("mezzanine", (2, 4, 4), (20, 46, 4.3)))
    for i, x in enumerate((2.0, 10.8, 19.6)):
        for j, y in enumerate((4.0, 14.3, 24.6, 34.9, 45.6)):
            boxes.append(_box(f"mezz-col{i + 1}-{j + 1}", (x, y, 0), (x + 0.4, y + 0.4, 4)))
    for i, x in enumerate((22.0, 51.5, 79.0)):
        for j, y in enumerate((0.5, 24.7, 49.0)):
            boxes.append(_box(f"column{i + 1}-{j + 1}", (x, y, 0), (x + 0.5, y + 0.5, 12)))
    aisle = [y0 + 1.2 + 1.5 for y0 in rows_y[:-1]]  # aisle centre lines
    vehicles = (
        _vehicle("uav1", (8, 25, 0), (76, aisle[6], 2)),  # under the mezzanine -> an aisle at the far end
        _vehicle("uav2", (8, 25, 4.8), (60, aisle[2], 1.5)),  # on the mezzanine -> down an aisle
        _vehicle("uav3", (30, aisle[0], 1), (70, aisle[7], 1)),  # aisle to aisle across both blocks
    )
    return HardCase(
        "hard-warehouse",
        "An 80 m x 50 m x 12 m hall: two blocks of 8 m racks with 3 m aisles, a mezzanine at 4 m on "
        "columns, floor-to-ceiling building columns.",
        (0, 0, 0), (80, 50, 12), tuple(boxes), vehicles, 0.3, True,
    )


def _pillar_forest(rng: np.random.Generator) -> HardCase:
    starts_goals = ((1, 50, 1), (99, 50, 10), (1, 1, 0), (99, 99, 19), (50, 1, 2), (50, 99, 2))
    boxes = []
    for i in range(14):
        for j in range(14):
            side = rng.uniform(1.0, 2.5)
            cx, cy = 5.0 + 7.0 * i + rng.uniform(-2, 2), 5.0 + 7.0 * j + rng.uniform(-2, 2)
            if min(math.hypot(cx - p[0], cy - p[1]) for p in starts_goals) < 4.0:
                continue
            lo = (round(cx - side / 2, 2), round(cy - side / 2, 2), 0)
            boxes.append(_box(f"p{len(boxes) + 1}", lo, (round(lo[0] + side, 2), round(lo[1] + side, 2), 20)))
    vehicles = tuple(_vehicle(f"uav{k + 1}", starts_goals[2 * k], starts_goals[2 * k + 1]) for k in range(3))
    return HardCase(
        "hard-pillar-forest",
        "Floor-to-ceiling pillars of 1-2.5 m on a jittered 7 m grid over 100 m x 100 m x 20 m.",
        (0, 0, 0), (100, 100, 20), tuple(boxes), vehicles, 0.3, True,
    )


def _corridors() -> HardCase:
    pitch, wall, length, gap, n = 2.2, 0.2, 100.0, 1.5, 8
    boxes = []
    for w in range(1, n):  # walls between corridor w-1 and w; the turn alternates ends
        y0 = w * pitch - wall
        x_lo, x_hi = (0.0, length - gap) if w % 2 else (gap, length)
        boxes.append(_box(f"wall{w}", (x_lo, y0, 0), (x_hi, y0 + wall, 3)))
    centre = [(c * pitch + (c + 1) * pitch - wall) / 2 if c else (pitch - wall) / 2 for c in range(n)]
    vehicles = (
        _vehicle("uav1", (1, centre[0], 1.5), (1, centre[n - 1], 1.5)),  # the whole serpentine
        _vehicle("uav2", (50, centre[1], 1.0), (50, centre[4], 2.0)),
    )
    return HardCase(
        "hard-corridors",
        "A serpentine of eight 2 m wide, 100 m long corridors with 1.5 m turns at alternating ends; "
        "walls floor to ceiling (3 m).",
        (0, 0, 0), (length, n * pitch - wall, 3), tuple(boxes), vehicles, 0.2, True,
    )


# ------------------------------------------------------------------ the suite


def _builders() -> list[tuple[str, Callable[[np.random.Generator], HardCase]]]:
    out: list[tuple[str, Callable[[np.random.Generator], HardCase]]] = []
    for where in ("roof", "side"):
        for w in (1, 2, 12):
            out.append((f"hard-enclosure-{where}-{w}", lambda _r, w=w, where=where: _enclosure(w, where)))
    for w in (1, 2, 3, 4):
        out.append((f"hard-window-{w}", lambda _r, w=w: _window(w, 0.0)))
    for w in (1, 2, 4):
        out.append((f"hard-window-{w}-clear", lambda _r, w=w: _window(w, 0.25)))
    out.append(("hard-warehouse", lambda _r: _warehouse()))
    out.append(("hard-pillar-forest", _pillar_forest))
    out.append(("hard-corridors", lambda _r: _corridors()))
    for n in (100, 1000, 10000):
        out.append((f"hard-city-{n}", lambda r, n=n: _city(n, r)))
    return out


CASE_NAMES: tuple[str, ...] = tuple(name for name, _ in _builders())


def hard_case(name: str, seed: int = DEFAULT_SEED) -> HardCase:
    for index, (case_name, build) in enumerate(_builders()):
        if case_name == name:
            return build(np.random.default_rng([seed, index]))
    raise KeyError(f"unknown hard case {name!r}; known: {', '.join(CASE_NAMES)}")


def hard_cases(seed: int = DEFAULT_SEED, *, small_only: bool = False) -> list[HardCase]:
    cases = [hard_case(name, seed) for name in CASE_NAMES]
    return [c for c in cases if c.small] if small_only else cases


# ------------------------------------------------------------------ files


def _num(x: float) -> str:
    return f"{round(float(x), 3):g}"


def _vec(v: Sequence[float]) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def obstacles_yaml(case: HardCase, seed: int = DEFAULT_SEED) -> str:
    lines = [f"# {case.name} (arrt_mav/maps/hard.py, seed {seed}): {len(case.boxes)} boxes.", "boxes:"]
    lines += [f"  - {{name: {b.name}, min: {_vec(b.min_m)}, max: {_vec(b.max_m)}}}" for b in case.boxes]
    return "\n".join(lines) + "\n"


def mission_yaml(case: HardCase, obstacles_ref: str, seed: int = DEFAULT_SEED) -> str:
    lines = [
        f"# {case.description}",
        f"# Generated by arrt_mav/maps/hard.py (seed {seed}); regenerate, do not edit.",
        f"name: {case.name}",
        ORIGIN_LINE,
        f"bounds: {{min: {_vec(case.bounds_min_m)}, max: {_vec(case.bounds_max_m)}}}",
        f"obstacles: {obstacles_ref}",
        "vehicles:",
    ]
    lines += [f"  - {{id: {v.id}, start: {_vec(v.start_m)}, goal: {_vec(v.goal_m)}}}" for v in case.vehicles]
    lines.append(f"planner: {{{PLANNER_DEFAULTS}, clearance_m: {_num(case.clearance_m)}}}")
    return "\n".join(lines) + "\n"


def write_case(case: HardCase, root: Path, seed: int = DEFAULT_SEED) -> Path:
    """Write root/missions/NAME.yaml and root/obstacles/NAME.yaml (the repo's layout); the mission path."""
    missions, obstacles = root / "missions", root / "obstacles"
    missions.mkdir(parents=True, exist_ok=True)
    obstacles.mkdir(parents=True, exist_ok=True)
    (obstacles / f"{case.name}.yaml").write_text(obstacles_yaml(case, seed))
    path = missions / f"{case.name}.yaml"
    path.write_text(mission_yaml(case, f"../obstacles/{case.name}.yaml", seed))
    return path


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def ensure_mission_files(names: Sequence[str], cache_root: Path, seed: int = DEFAULT_SEED) -> list[Path]:
    """Mission files of the named cases: the repo's for small cases at the default seed, else
    generated under cache_root (written once, rewritten only if the content differs)."""
    paths = []
    for name in names:
        case = hard_case(name, seed)
        repo_file = repo_root() / "missions" / f"{name}.yaml"
        if case.small and seed == DEFAULT_SEED and repo_file.is_file():
            paths.append(repo_file)
            continue
        target = cache_root / "missions" / f"{name}.yaml"
        expected = mission_yaml(case, f"../obstacles/{name}.yaml", seed)
        if not (target.is_file() and target.read_text() == expected
                and (cache_root / "obstacles" / f"{name}.yaml").is_file()):
            target = write_case(case, cache_root, seed)
        paths.append(target)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m arrt_mav.maps.hard", description="Write the hard-map suite as mission files.")
    parser.add_argument("--write", type=Path, required=True, metavar="ROOT", help="writes ROOT/missions/ and ROOT/obstacles/")
    parser.add_argument("--all", action="store_true", help="the big cities too (default: the small cases only)")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    for case in hard_cases(args.seed, small_only=not args.all):
        print(write_case(case, args.write, args.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
