"""Seeded fleet scenarios, the crowded cases a fleet planner must handle (tests and bench_fleet.py).

  corridor-20     two groups of 10 swap ends of a 160 m hall through a 10 m wide, 20 m long
                  corridor between two walls that reach above the ceiling
  circle-50       50 vehicles on a circle of 100 m radius, each to just past the far side
                  (halfway between two starts there, so the 100 endpoints keep 6.3 m)
  city-100        100 random pairs on the streets of the 1,000-building city (arrt_mav.maps.hard)
  mixed-speed-40  40 random pairs over open ground at 2-15 m/s, starting 0-60 s apart

Every vehicle starts and ends on the ground (a takeoff, a landing), with the mission file's
defaults of the timing tube (accel_mps2 2.5, speed_error 0.1) unless `tube=False`. `vehicles=` makes a smaller
version of the same layout (tests); the same name, seed and size always give the same scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrt_mav.fleet.config import DEFAULT_ACCEL_MPS2, DEFAULT_SPEED_ERROR
from arrt_mav.fleet.resolve import FleetVehicle
from arrt_mav.fleet.timing import SpeedModel
from arrt_mav.world import Box, World

NAMES = ("corridor-20", "circle-50", "city-100", "mixed-speed-40")


@dataclass(frozen=True)
class Scenario:
    name: str
    world: World
    vehicles: tuple[FleetVehicle, ...]


def _speed(speed_mps: float = 5.0, tube: bool = True) -> SpeedModel:
    if not tube:
        return SpeedModel(speed_mps, 2.0)
    return SpeedModel(speed_mps, 2.0, DEFAULT_ACCEL_MPS2, DEFAULT_SPEED_ERROR)


def _corridor(n: int, tube: bool) -> Scenario:
    length, width = 160.0, 60.0
    walls = (Box("wall-south", (70, -1, 0), (90, 25, 25)), Box("wall-north", (70, 35, 0), (90, width + 1, 25)))
    world = World((0, 0, 0), (length, width, 20), walls, 0.5)
    slots = [(10.0 + 10 * c, 10.0 + 10 * r) for r in range(5) for c in range(4)]
    parity = [(i % 4 + i // 4) % 2 for i in range(len(slots))]
    east = [s for s, p in zip(slots, parity) if p == 0]
    west = [s for s, p in zip(slots, parity) if p == 1]
    vehicles = []
    for k in range(n):
        group, slot = k % 2, k // 2
        x, y = (east if group == 0 else west)[slot % 10]
        start, goal = ((x, y, 0.0), (length - x, y, 0.0))
        if group == 1:
            start, goal = goal, start
        vehicles.append(FleetVehicle(f"c{k:02d}", start, goal, _speed(tube=tube)))
    return Scenario(f"corridor-{n}", world, tuple(vehicles))


def _circle(n: int, tube: bool) -> Scenario:
    radius, centre = 100.0, 110.0
    world = World((0, 0, 0), (2 * centre, 2 * centre, 30), (), 0.5)
    vehicles = []
    for k in range(n):
        a = 2 * math.pi * k / n
        b = a + math.pi + (math.pi / n if n % 2 == 0 else 0.0)
        vehicles.append(FleetVehicle(
            f"o{k:02d}", (centre + radius * math.cos(a), centre + radius * math.sin(a), 0.0),
            (centre + radius * math.cos(b), centre + radius * math.sin(b), 0.0), _speed(tube=tube)))
    return Scenario(f"circle-{n}", world, tuple(vehicles))


def free_ground_points(world: World, rng: np.random.Generator, count: int, taken: list[np.ndarray], spacing_m: float) -> list[np.ndarray]:
    """`count` points on the ground outside every box (with the clearance), spacing_m from each other and from `taken`."""
    lo, hi = np.array(world.bounds_min_m, float), np.array(world.bounds_max_m, float)
    grown = world.with_clearance(world.clearance_m + 1.0)
    out: list[np.ndarray] = []
    for _ in range(200_000):
        if len(out) == count:
            return out
        p = rng.uniform(lo + 5, hi - 5)
        p[2] = lo[2]
        if grown.boxes_containing(p) or any(np.linalg.norm(p - q) < spacing_m for q in taken + out):
            continue
        out.append(p)
    raise RuntimeError(f"could not place {count} free ground points {spacing_m} m apart")


def _random_pairs(name: str, world: World, rng: np.random.Generator, n: int, tube: bool, speeds: np.ndarray | None = None,
                  starts_s: np.ndarray | None = None) -> Scenario:
    starts = free_ground_points(world, rng, n, [], 7.5)
    goals = free_ground_points(world, rng, n, starts, 7.5)
    vehicles = []
    for i, (s, g) in enumerate(zip(starts, goals)):
        speed = _speed(5.0 if speeds is None else float(speeds[i]), tube)
        vehicles.append(FleetVehicle(f"v{i:03d}", tuple(s.tolist()), tuple(g.tolist()), speed,
                                     0.0 if starts_s is None else float(starts_s[i])))
    return Scenario(name, world, tuple(vehicles))


def city_world(buildings: int = 1000) -> World:
    from arrt_mav.maps.hard import hard_case

    case = hard_case(f"hard-city-{buildings}")
    return World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)


def scenario(name: str, seed: int = 0, vehicles: int | None = None, tube: bool = True) -> Scenario:
    """The named scenario (NAMES; `city-N` for N vehicles in the city); `vehicles` overrides its size."""
    kind, _, size = name.rpartition("-")
    if not kind or not size.isdigit():
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(NAMES)}")
    n = vehicles if vehicles is not None else int(size)
    kinds = ("corridor", "circle", "city", "mixed-speed")
    if kind not in kinds:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(NAMES)}")
    rng = np.random.default_rng([seed, kinds.index(kind), n])
    if kind == "corridor":
        return _corridor(n, tube)
    if kind == "circle":
        return _circle(n, tube)
    if kind == "city":
        return _random_pairs(f"city-{n}", city_world(), rng, n, tube)
    world = World((0, 0, 0), (250, 250, 40), (), 0.5)
    return _random_pairs(f"mixed-speed-{n}", world, rng, n, tube, rng.uniform(2.0, 15.0, n), rng.uniform(0.0, 60.0, n))
