"""World model: map bounds, obstacles (boxes and vertical prisms), clearance, and loading of mission /
obstacle YAML.

Everything is in the map frame: ENU metres from the mission origin (x east, y north, z up).
Boxes are closed (touching is a collision) and their corners are normalised per axis, so a
reversed box in a file is read as the box it spans and a zero-thickness plate still blocks.
Prisms (`{name, polygon: [[x, y], ...], holes: [[[x, y], ...]], z_min_m, z_max_m}`) are simple
polygon footprints at any orientation, convex or not, with holes, between two heights; their rings
are validated and normalised when read (`prism_geometry.py`: outer counter-clockwise, holes
clockwise, no closing vertex) and they are closed too.
Errors in input files raise `MissionError` with one line naming the file, the field and what
to fix; the CLI prints that line and exits 2. Unknown keys are errors too (with a "did you mean"
suggestion), so is a box lying entirely outside the bounds (a box partly outside is fine: only
its part inside matters), and sizes above `LIMITS` are refused before anything is allocated.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from arrt_mav.safe_yaml import YAML_LIMITS, YamlInputError, excerpt, load_yaml_file

Vec3 = tuple[float, float, float]


class MissionError(ValueError):
    """Bad mission or obstacle input; the message says where and what to fix."""


@dataclass(frozen=True)
class Limits:
    """Upper bounds on sizes in mission files and `plan` options, checked before anything is allocated.

    They keep a typo (stations: 100000000) from taking a companion computer's memory down with the
    planner; each is far above what any of the shipped maps or benchmarks use.
    """

    stations: int = 200  # intermediate stations per path
    population: int = 1000  # search agents
    iterations: int = 10_000
    vehicles: int = 1000  # per mission file (a fleet; arrt_mav.fleet deconflicts up to this many)
    boxes: int = 200_000  # obstacles (boxes + prisms) per mission (a YAML file holds fewer, see safe_yaml)
    ring_vertices: int = 10_000  # per prism ring (an OSM building has at most 2,000 nodes per way)
    holes: int = 1_000  # per prism
    coordinate_m: float = 100_000.0  # |x|, |y|, |z| of bounds, boxes, starts and goals
    clearance_m: float = 100.0
    takeoff_alt_m: float = 1_000.0
    name_chars: int = 200  # a mission's name
    id_chars: int = 64  # a vehicle's id (it names files: FILE-<id>.plan)
    same_point_m: float = 0.01  # a goal closer than this to its start is the start


LIMITS = Limits()
DEFAULT_TAKEOFF_ALT_M = 5.0  # the climb above a start on the ground when none is asked for

# Keys a mission file may hold, per section. The fleet keys are read by arrt_mav.fleet.config.
TOP_LEVEL_KEYS = ("name", "origin", "bounds", "obstacles", "vehicles", "planner", "separation_m", "time_margin_s")
ORIGIN_KEYS = ("lat", "lon", "alt")
BOUNDS_KEYS = ("min", "max")
BOX_KEYS = ("name", "min", "max")
PRISM_KEYS = ("name", "polygon", "holes", "z_min_m", "z_max_m")
OBSTACLE_FILE_KEYS = ("boxes", "prisms")
VEHICLE_KEYS = ("id", "start", "goal", "speed_mps", "climb_mps", "accel_mps2", "speed_error", "start_time_s", "priority")
PLANNER_KEYS = ("algorithm", "population", "iterations", "stations", "clearance_m")
_ALL_SECTIONS = {"": TOP_LEVEL_KEYS, "origin.": ORIGIN_KEYS, "bounds.": BOUNDS_KEYS, "obstacles[i].": BOX_KEYS,
                 "prisms[i].": PRISM_KEYS, "vehicles[i].": VEHICLE_KEYS, "planner.": PLANNER_KEYS}


@dataclass(frozen=True)
class Box:
    name: str
    min_m: Vec3
    max_m: Vec3


Ring = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Prism:
    """A vertical prism: a simple polygon footprint between `z_min_m` < `z_max_m`, closed.

    `polygon_m`: the outer ring, counter-clockwise, no closing vertex; `holes_m`: inner rings,
    clockwise (normalised when read, see `prism_geometry`)."""

    name: str
    polygon_m: Ring
    holes_m: tuple[Ring, ...]
    z_min_m: float
    z_max_m: float

    @property
    def bbox_min_m(self) -> Vec3:
        """Corner of the axis-aligned bounding box (for indexing and bounds checks, never as the obstacle)."""
        return (min(p[0] for p in self.polygon_m), min(p[1] for p in self.polygon_m), self.z_min_m)

    @property
    def bbox_max_m(self) -> Vec3:
        return (max(p[0] for p in self.polygon_m), max(p[1] for p in self.polygon_m), self.z_max_m)

    def contains(self, point_m: np.ndarray, inflate_m: float = 0.0) -> bool:
        """The closed prism, inflated by `inflate_m` (mitred, `prism_geometry.offset_footprint`), holds the point."""
        from arrt_mav.prism_geometry import footprint_covers  # shapely loads only for maps with prisms

        p = np.asarray(point_m, dtype=float)
        if not self.z_min_m - inflate_m <= p[2] <= self.z_max_m + inflate_m:
            return False
        return footprint_covers(self.polygon_m, self.holes_m, inflate_m, float(p[0]), float(p[1]))

    def exit_m(self, point_m: np.ndarray, axis: int, sign: float, inflate_m: float = 0.0) -> float:
        """The coordinate on `axis` where the ray from a point inside along `sign` (+1 / -1) leaves the
        prism inflated by `inflate_m`: its floor or roof for z, its footprint's boundary for x and y."""
        from arrt_mav.prism_geometry import ray_exit_m  # shapely loads only for maps with prisms

        if axis == 2:
            return self.z_max_m + inflate_m if sign > 0 else self.z_min_m - inflate_m
        return ray_exit_m(self.polygon_m, self.holes_m, inflate_m, (float(point_m[0]), float(point_m[1])), axis, sign)


Obstacle = Box | Prism


@dataclass(frozen=True)
class Origin:
    """Geodetic position of map (0, 0, 0): degrees, altitude AMSL in metres."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


PX4_SITL_HOME = Origin(47.3977419, 8.5455938, 488.0)


@dataclass(frozen=True)
class World:
    bounds_min_m: Vec3
    bounds_max_m: Vec3
    boxes: tuple[Box, ...] = ()
    clearance_m: float = 0.0
    prisms: tuple[Prism, ...] = ()

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Boxes first, then prisms: the order obstacle indices count in."""
        return self.boxes + self.prisms

    def box_arrays(self, inflate_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) arrays of shape (n, 3), inflated by `inflate_m` (default: the clearance)."""
        margin = self.clearance_m if inflate_m is None else inflate_m
        if not self.boxes:
            return np.zeros((0, 3)), np.zeros((0, 3))
        lo = np.array([b.min_m for b in self.boxes], dtype=float) - margin
        hi = np.array([b.max_m for b in self.boxes], dtype=float) + margin
        return lo, hi

    def in_bounds(self, point_m: np.ndarray) -> bool:
        p = np.asarray(point_m, dtype=float)
        return bool(np.all(p >= np.asarray(self.bounds_min_m) - 1e-9) and np.all(p <= np.asarray(self.bounds_max_m) + 1e-9))

    def clamp(self, points_m: np.ndarray) -> np.ndarray:
        return np.clip(points_m, self.bounds_min_m, self.bounds_max_m)

    def with_clearance(self, clearance_m: float) -> "World":
        return replace(self, clearance_m=float(clearance_m))

    def boxes_containing(self, point_m: np.ndarray) -> list[Obstacle]:
        """Obstacles (boxes, then prisms; inflated by the clearance) that contain the point, closed."""
        p = np.asarray(point_m, dtype=float)
        lo, hi = self.box_arrays()
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        return [b for b, hit in zip(self.boxes, inside) if hit] + [
            prism for prism in self.prisms if prism.contains(p, self.clearance_m)]


@dataclass(frozen=True)
class Vehicle:
    id: str
    start_m: Vec3
    goal_m: Vec3


@dataclass(frozen=True)
class PlannerConfig:
    algorithm: str = "adapted-rrt-exgwo"
    population: int = 25
    iterations: int = 40
    stations: int = 5


@dataclass(frozen=True)
class Mission:
    name: str
    origin: Origin
    world: World
    vehicles: tuple[Vehicle, ...]
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    source: str = "<inline>"
    # the file's parsed YAML, read once (the fleet keys are read from it); not part of the value
    document: Mapping[str, Any] | None = field(default=None, compare=False, repr=False)

    def default_takeoff_alt_m(self) -> float:
        """The takeoff climb when none is asked for: DEFAULT_TAKEOFF_ALT_M, or the map's height on a lower map
        (a default must fit every shipped map; only a climb the user asks for above the map is refused)."""
        return min(DEFAULT_TAKEOFF_ALT_M, float(self.world.bounds_max_m[2] - self.world.bounds_min_m[2]))

    def takeoff_alt_problem(self, takeoff_alt_m: float) -> str | None:
        """Why a takeoff climb of `takeoff_alt_m` cannot be flown on this map (None: it can); the one rule of
        `plan --takeoff-alt` and the daemon's takeoff_alt_m. Lowering under an obstacle is the flown route's."""
        height_m = float(self.world.bounds_max_m[2] - self.world.bounds_min_m[2])
        if takeoff_alt_m > height_m:
            return f"{takeoff_alt_m:g} m is above the map's height of {height_m:g} m ({self.source}: bounds)"
        return None

    @property
    def map_name(self) -> str:
        """The map part of the name: 'paper-small' -> 'small'."""
        return self.name.removeprefix("paper-")


# ---------------------------------------------------------------- validation helpers


class _Where:
    """Names the file and field in error messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field_name: str, what: str) -> MissionError:
        return MissionError(f"{self.source}: {field_name}: {what}")

    def number(self, value: Any, field_name: str, maximum: float | None = None) -> float:
        """A finite number (|value| <= maximum when given)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ""
            if isinstance(value, str) and _parses_as_float(value):
                hint = " (a number in quotes is text; write it without quotes)"
            raise self.fail(field_name, f"expected a number, got {excerpt(value)}{hint}")
        if not math.isfinite(value):
            raise self.fail(field_name, f"must be finite, got {value!r}")
        if maximum is not None and abs(value) > maximum:
            raise self.fail(field_name, f"{value:g} is beyond the limit of {maximum:g}")
        return float(value)

    def vec3(self, value: Any, field_name: str) -> Vec3:
        """[x, y, z] in metres, each within LIMITS.coordinate_m."""
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise self.fail(field_name, f"expected a list of 3 numbers [x, y, z], got {excerpt(value)}")
        return tuple(self.number(v, f"{field_name}[{i}]", LIMITS.coordinate_m)  # type: ignore[return-value]
                     for i, v in enumerate(value))

    def mapping(self, value: Any, field_name: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(field_name, f"expected a mapping, got {type(value).__name__}")
        return value

    def text(self, value: Any, field_name: str, max_chars: int, pattern: re.Pattern | None = None) -> str:
        """A non-empty name: a string (or a whole number, read as its digits) of at most `max_chars`."""
        if isinstance(value, int) and not isinstance(value, bool):
            value = str(value)
        if not isinstance(value, str) or not value.strip():
            raise self.fail(field_name, f"expected a non-empty name, got {excerpt(value)}")
        if len(value) > max_chars:
            raise self.fail(field_name, f"{len(value)} characters is above the limit of {max_chars}")
        if pattern is not None and not pattern.fullmatch(value):
            raise self.fail(field_name, f"{excerpt(value)}: use letters, digits, '_', '-' and '.' only, starting with "
                            "a letter or digit (it names files)")
        return value

    def key(self, mapping: dict, key: str, field_name: str) -> Any:
        if key not in mapping:
            raise self.fail(f"{field_name}.{key}" if field_name else key, "missing; add it")
        return mapping[key]

    def positive_int(self, value: Any, field_name: str, minimum: int = 1, maximum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(field_name, f"expected a whole number >= {minimum}, got {excerpt(value)}")
        if maximum is not None and value > maximum:
            raise self.fail(field_name, f"{value} is above the limit of {maximum}")
        return value

    def known_keys(self, mapping: dict, known: tuple[str, ...], field_name: str) -> None:
        """Refuse keys outside `known`, suggesting the closest known one (here or in another section)."""
        for key in mapping:
            if key in known:
                continue
            where = f"{field_name}.{key}" if field_name else str(key)
            raise self.fail(where, f"unknown key{_suggestion(str(key), known)}; known here: {', '.join(known)}")


def _suggestion(key: str, known: tuple[str, ...]) -> str:
    """' (did you mean 'x'?)' from this section's keys, else from another section's, else ''."""
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    others = {prefix + k: k for prefix, keys in _ALL_SECTIONS.items() for k in keys if k not in known}
    close = difflib.get_close_matches(key, list(set(others.values())), n=1, cutoff=0.6)
    if close:
        paths = sorted(path for path, k in others.items() if k == close[0])
        return f" (did you mean {paths[0]!r}?)"
    return ""


def _parses_as_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


VEHICLE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def read_yaml(path: Path) -> Any:
    """A mission or obstacle file's YAML, read once within the limits of arrt_mav.safe_yaml."""
    try:
        data = load_yaml_file(path, YAML_LIMITS)
    except YamlInputError as exc:
        raise MissionError(str(exc)) from None
    if data is None:
        raise MissionError(f"{path}: the file is empty")
    return data


def _parse_box(entry: dict, where: _Where, name_field: str, i: int) -> Box:
    where.known_keys(entry, BOX_KEYS, name_field)
    a = np.array(where.vec3(where.key(entry, "min", name_field), f"{name_field}.min"))
    b = np.array(where.vec3(where.key(entry, "max", name_field), f"{name_field}.max"))
    name = where.text(entry.get("name", f"box{i + 1}"), f"{name_field}.name", LIMITS.name_chars)
    return Box(name, tuple(np.minimum(a, b).tolist()), tuple(np.maximum(a, b).tolist()))


def _parse_ring(value: Any, where: _Where, field_name: str) -> Ring:
    """[[x, y], ...] in metres, each within LIMITS.coordinate_m; repeated and closing vertices dropped."""
    from arrt_mav.prism_geometry import distinct_ring  # shapely loads only for maps with prisms

    if not isinstance(value, list):
        raise where.fail(field_name, f"expected a list of [x, y] vertices, got {excerpt(value)}")
    if len(value) > LIMITS.ring_vertices:
        raise where.fail(field_name, f"{len(value)} vertices are above the limit of {LIMITS.ring_vertices}")
    points = []
    for k, vertex in enumerate(value):
        if not isinstance(vertex, (list, tuple)) or len(vertex) != 2:
            raise where.fail(f"{field_name}[{k}]", f"expected [x, y] (2 numbers, metres), got {excerpt(vertex)}")
        points.append(tuple(where.number(v, f"{field_name}[{k}][{axis}]", LIMITS.coordinate_m)
                            for axis, v in enumerate(vertex)))
    return distinct_ring(points)


def _parse_prism(entry: dict, where: _Where, name_field: str, i: int) -> Prism:
    from arrt_mav.prism_geometry import footprint_problem, oriented

    where.known_keys(entry, PRISM_KEYS, name_field)
    outer = _parse_ring(where.key(entry, "polygon", name_field), where, f"{name_field}.polygon")
    raw_holes = entry.get("holes", []) or []
    if not isinstance(raw_holes, list):
        raise where.fail(f"{name_field}.holes", f"expected a list of rings [[[x, y], ...], ...], got {excerpt(raw_holes)}")
    if len(raw_holes) > LIMITS.holes:
        raise where.fail(f"{name_field}.holes", f"{len(raw_holes)} holes are above the limit of {LIMITS.holes}")
    holes = tuple(_parse_ring(h, where, f"{name_field}.holes[{j}]") for j, h in enumerate(raw_holes))
    problem = footprint_problem(outer, holes)
    if problem:
        raise where.fail(f"{name_field}.{problem[0]}", problem[1])
    z_min = where.number(where.key(entry, "z_min_m", name_field), f"{name_field}.z_min_m", LIMITS.coordinate_m)
    z_max = where.number(where.key(entry, "z_max_m", name_field), f"{name_field}.z_max_m", LIMITS.coordinate_m)
    if not z_min < z_max:
        raise where.fail(f"{name_field}.z_min_m", f"{z_min:g} must be below z_max_m = {z_max:g}")
    name = where.text(entry.get("name", f"prism{i + 1}"), f"{name_field}.name", LIMITS.name_chars)
    return Prism(name, oriented(outer, True), tuple(oriented(h, False) for h in holes), z_min, z_max)


def parse_obstacles(entries: Any, where: _Where, field_name: str, kind: str = "any") -> tuple[Obstacle, ...]:
    """A list of obstacles; `kind` 'box' or 'prism' takes that kind only, 'any' tells each entry by its keys
    (`polygon`: a prism, else a box)."""
    what = {"box": "boxes", "prism": "prisms", "any": "obstacles"}[kind]
    if not isinstance(entries, list):
        raise where.fail(field_name, f"expected a list of {what}, got {type(entries).__name__}")
    if len(entries) > LIMITS.boxes:
        raise where.fail(field_name, f"{len(entries)} {what} are above the limit of {LIMITS.boxes}")
    out: list[Obstacle] = []
    for i, entry in enumerate(entries):
        name_field = f"{field_name}[{i}]"
        entry = where.mapping(entry, name_field)
        is_prism = kind == "prism" or (kind == "any" and "polygon" in entry)
        out.append(_parse_prism(entry, where, name_field, i) if is_prism else _parse_box(entry, where, name_field, i))
    return tuple(out)


def parse_boxes(entries: Any, where: _Where, field_name: str) -> tuple[Box, ...]:
    return parse_obstacles(entries, where, field_name, "box")  # type: ignore[return-value]


def load_obstacles(path: str | Path) -> tuple[Obstacle, ...]:
    """An obstacle file's `boxes:` then `prisms:` (either may be left out, not both)."""
    path = Path(path)
    data = read_yaml(path)
    where = _Where(str(path))
    data = where.mapping(data, "(top level)")
    where.known_keys(data, OBSTACLE_FILE_KEYS, "")
    if not any(key in data for key in OBSTACLE_FILE_KEYS):
        raise where.fail("boxes", "missing; add a list of boxes and/or prisms")
    obstacles = parse_obstacles(data.get("boxes") or [], where, "boxes", "box")
    obstacles += parse_obstacles(data.get("prisms") or [], where, "prisms", "prism")
    if len(obstacles) > LIMITS.boxes:
        raise where.fail("prisms", f"{len(obstacles)} obstacles are above the limit of {LIMITS.boxes}")
    return obstacles


def _parse_bounds(data: dict, where: _Where) -> tuple[Vec3, Vec3]:
    bounds = where.mapping(where.key(data, "bounds", ""), "bounds")
    where.known_keys(bounds, BOUNDS_KEYS, "bounds")
    lo = where.vec3(where.key(bounds, "min", "bounds"), "bounds.min")
    hi = where.vec3(where.key(bounds, "max", "bounds"), "bounds.max")
    for axis, (a, b) in enumerate(zip(lo, hi)):
        if a >= b:
            raise where.fail(f"bounds.min[{axis}]", f"{a} must be below bounds.max[{axis}] = {b}")
    return lo, hi


def _parse_origin(data: dict, where: _Where) -> Origin:
    if "origin" not in data:
        return PX4_SITL_HOME
    origin = where.mapping(data["origin"], "origin")
    where.known_keys(origin, ORIGIN_KEYS, "origin")
    lat = where.number(where.key(origin, "lat", "origin"), "origin.lat")
    lon = where.number(where.key(origin, "lon", "origin"), "origin.lon")
    alt = where.number(origin.get("alt", 0.0), "origin.alt", LIMITS.coordinate_m)
    if not -90 <= lat <= 90:
        raise where.fail("origin.lat", f"must be within [-90, 90] degrees, got {lat}")
    if not -180 <= lon <= 180:
        raise where.fail("origin.lon", f"must be within [-180, 180] degrees, got {lon}")
    return Origin(lat, lon, alt)


def _parse_planner(data: dict, where: _Where) -> PlannerConfig:
    raw = data.get("planner", {}) or {}
    raw = where.mapping(raw, "planner")
    where.known_keys(raw, PLANNER_KEYS, "planner")
    defaults = PlannerConfig()
    algorithm = raw.get("algorithm", defaults.algorithm)
    if not isinstance(algorithm, str):
        raise where.fail("planner.algorithm", f"expected a name, got {excerpt(algorithm)}")
    return PlannerConfig(
        algorithm=algorithm,
        population=where.positive_int(raw.get("population", defaults.population), "planner.population", 4,
                                      LIMITS.population),
        iterations=where.positive_int(raw.get("iterations", defaults.iterations), "planner.iterations", 1,
                                      LIMITS.iterations),
        stations=where.positive_int(raw.get("stations", defaults.stations), "planner.stations", 1, LIMITS.stations),
    )


def _parse_clearance(data: dict, where: _Where) -> float:
    planner = data.get("planner") or {}
    value = planner.get("clearance_m", 0.0) if isinstance(planner, dict) else 0.0
    clearance = where.number(value, "planner.clearance_m")
    if not 0 <= clearance <= LIMITS.clearance_m:
        raise where.fail("planner.clearance_m", f"must be within [0, {LIMITS.clearance_m:g}] m, got {clearance:g}")
    return clearance


def check_free_endpoint(world: World, point_m: Vec3, label: str, source: str = "<request>") -> None:
    """Raise MissionError if a start or goal is outside the bounds or inside an obstacle (with clearance)."""
    where = _Where(source)
    point = _plain(point_m)  # numpy scalars would print as np.float64(...)
    if not world.in_bounds(np.asarray(point_m)):
        raise where.fail(label, f"{point} is outside the map bounds {_plain(world.bounds_min_m)}..{_plain(world.bounds_max_m)}")
    hits = world.boxes_containing(np.asarray(point_m))
    if hits:
        extra = f" (with clearance {world.clearance_m} m)" if world.clearance_m > 0 else ""
        raise where.fail(label, f"{point} is inside obstacle '{hits[0].name}'{extra}; move it out")


def _plain(point_m: Vec3) -> list[float]:
    """A point as plain rounded floats, for messages."""
    return [round(float(v), 3) for v in point_m]


def _load_obstacle_file(reference: str, where: _Where, base_dir: Path) -> tuple[Obstacle, ...]:
    path = base_dir / reference
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "not found"
        raise where.fail("obstacles", f"obstacle file {str(path)!r} {what} (a path relative to this mission file)")
    return load_obstacles(path)


def _check_boxes_in_bounds(obstacles: tuple[Obstacle, ...], lo: Vec3, hi: Vec3, where: _Where,
                           field_name: str | dict[str, str]) -> None:
    """An obstacle entirely outside the bounds is an error: it would silently never matter (a typo in its
    corners). `field_name`: the list's name, or a mapping from obstacle kind to list name."""
    counters = {"box": 0, "prism": 0}
    for i, obstacle in enumerate(obstacles):
        kind = "prism" if isinstance(obstacle, Prism) else "box"
        index = i if isinstance(field_name, str) else counters[kind]
        counters[kind] += 1
        low, high = (obstacle.bbox_min_m, obstacle.bbox_max_m) if kind == "prism" else (obstacle.min_m, obstacle.max_m)
        if any(high[k] < lo[k] or low[k] > hi[k] for k in range(3)):
            name = field_name if isinstance(field_name, str) else field_name[kind]
            what = "its vertices or heights" if kind == "prism" else "its corners"
            raise where.fail(f"{name}[{index}]", f"{kind} '{obstacle.name}' {_plain(low)}..{_plain(high)} lies entirely "
                             f"outside the map bounds {list(lo)}..{list(hi)}; fix {what} or the bounds")


def parse_mission(data: Any, source: str, base_dir: Path) -> Mission:
    where = _Where(source)
    data = where.mapping(data, "(top level)")
    where.known_keys(data, TOP_LEVEL_KEYS, "")
    name = where.text(where.key(data, "name", ""), "name", LIMITS.name_chars)
    origin = _parse_origin(data, where)
    lo, hi = _parse_bounds(data, where)
    obstacles = data.get("obstacles", [])
    if isinstance(obstacles, str):
        found = _load_obstacle_file(obstacles, where, base_dir)
        _check_boxes_in_bounds(found, lo, hi, _Where(str(base_dir / obstacles)), {"box": "boxes", "prism": "prisms"})
    elif obstacles is None:
        found = ()
    else:
        found = parse_obstacles(obstacles, where, "obstacles")
        _check_boxes_in_bounds(found, lo, hi, where, "obstacles")
    boxes = tuple(o for o in found if isinstance(o, Box))
    prisms = tuple(o for o in found if isinstance(o, Prism))
    world = World(lo, hi, boxes, _parse_clearance(data, where), prisms)
    raw_vehicles = where.key(data, "vehicles", "")
    if not isinstance(raw_vehicles, list) or not raw_vehicles:
        raise where.fail("vehicles", "expected a non-empty list of {id, start, goal}")
    if len(raw_vehicles) > LIMITS.vehicles:
        raise where.fail("vehicles", f"{len(raw_vehicles)} vehicles are above the limit of {LIMITS.vehicles}")
    vehicles = []
    seen: set[str] = set()
    for i, raw in enumerate(raw_vehicles):
        field_name = f"vehicles[{i}]"
        raw = where.mapping(raw, field_name)
        where.known_keys(raw, VEHICLE_KEYS, field_name)
        vid = where.text(where.key(raw, "id", field_name), f"{field_name}.id", LIMITS.id_chars, VEHICLE_ID)
        if vid in seen:
            raise where.fail(f"{field_name}.id", f"duplicate vehicle id {vid!r}")
        seen.add(vid)
        start = where.vec3(where.key(raw, "start", field_name), f"{field_name}.start")
        goal = where.vec3(where.key(raw, "goal", field_name), f"{field_name}.goal")
        check_free_endpoint(world, start, f"{field_name}.start", source)
        check_free_endpoint(world, goal, f"{field_name}.goal", source)
        if math.dist(start, goal) < LIMITS.same_point_m:
            raise where.fail(f"{field_name}.goal", f"{_plain(goal)} is within {LIMITS.same_point_m:g} m of the start "
                             f"{_plain(start)}; nothing to plan")
        vehicles.append(Vehicle(vid, start, goal))
    return Mission(name, origin, world, tuple(vehicles), _parse_planner(data, where), source)


def load_mission(path: str | Path) -> Mission:
    """The mission of a YAML file, its obstacle file included; each file is parsed once."""
    path = Path(path)
    data = read_yaml(path)
    return replace(parse_mission(data, str(path), path.parent), document=data)


def self_contained_document(mission: Mission) -> dict:
    """The mission file's YAML with its obstacles inline instead of a file reference, so the map can be
    copied anywhere as one file (`arrt-mav maps --export`)."""
    if mission.document is None:
        raise MissionError(f"{mission.source}: not read from a file")
    document = dict(mission.document)
    document["obstacles"] = [obstacle_document(o) for o in mission.world.obstacles]
    return document


def obstacle_document(obstacle: Obstacle) -> dict:
    """One obstacle in the file form `parse_obstacles` reads back to an equal value."""
    if isinstance(obstacle, Box):
        return {"name": obstacle.name, "min": list(obstacle.min_m), "max": list(obstacle.max_m)}
    entry: dict = {"name": obstacle.name, "polygon": [list(p) for p in obstacle.polygon_m]}
    if obstacle.holes_m:
        entry["holes"] = [[list(p) for p in hole] for hole in obstacle.holes_m]
    entry.update(z_min_m=obstacle.z_min_m, z_max_m=obstacle.z_max_m)
    return entry
