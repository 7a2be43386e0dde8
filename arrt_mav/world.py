"""World model: map bounds, box obstacles, clearance, and loading of mission / obstacle YAML.

Everything is in the map frame: ENU metres from the mission origin (x east, y north, z up).
Boxes are closed (touching is a collision) and their corners are normalised per axis, so a
reversed box in a file is read as the box it spans and a zero-thickness plate still blocks.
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
    boxes: int = 200_000  # per mission (inline or obstacle file; a YAML file holds fewer, see safe_yaml)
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
OBSTACLE_FILE_KEYS = ("boxes",)
VEHICLE_KEYS = ("id", "start", "goal", "speed_mps", "climb_mps", "accel_mps2", "speed_error", "start_time_s", "priority")
PLANNER_KEYS = ("algorithm", "population", "iterations", "stations", "clearance_m")
_ALL_SECTIONS = {"": TOP_LEVEL_KEYS, "origin.": ORIGIN_KEYS, "bounds.": BOUNDS_KEYS, "obstacles[i].": BOX_KEYS,
                 "vehicles[i].": VEHICLE_KEYS, "planner.": PLANNER_KEYS}


@dataclass(frozen=True)
class Box:
    name: str
    min_m: Vec3
    max_m: Vec3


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

    def boxes_containing(self, point_m: np.ndarray) -> list[Box]:
        """Boxes (inflated by the clearance) that contain the point, closed."""
        p = np.asarray(point_m, dtype=float)
        lo, hi = self.box_arrays()
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        return [b for b, hit in zip(self.boxes, inside) if hit]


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


def parse_boxes(entries: Any, where: _Where, field_name: str) -> tuple[Box, ...]:
    if not isinstance(entries, list):
        raise where.fail(field_name, f"expected a list of boxes, got {type(entries).__name__}")
    if len(entries) > LIMITS.boxes:
        raise where.fail(field_name, f"{len(entries)} boxes are above the limit of {LIMITS.boxes}")
    boxes = []
    for i, entry in enumerate(entries):
        name_field = f"{field_name}[{i}]"
        entry = where.mapping(entry, name_field)
        where.known_keys(entry, BOX_KEYS, name_field)
        a = np.array(where.vec3(where.key(entry, "min", name_field), f"{name_field}.min"))
        b = np.array(where.vec3(where.key(entry, "max", name_field), f"{name_field}.max"))
        name = where.text(entry.get("name", f"box{i + 1}"), f"{name_field}.name", LIMITS.name_chars)
        boxes.append(Box(name, tuple(np.minimum(a, b).tolist()), tuple(np.maximum(a, b).tolist())))
    return tuple(boxes)


def load_obstacles(path: str | Path) -> tuple[Box, ...]:
    path = Path(path)
    data = read_yaml(path)
    where = _Where(str(path))
    data = where.mapping(data, "(top level)")
    where.known_keys(data, OBSTACLE_FILE_KEYS, "")
    return parse_boxes(where.key(data, "boxes", ""), where, "boxes")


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


def _load_obstacle_file(reference: str, where: _Where, base_dir: Path) -> tuple[Box, ...]:
    path = base_dir / reference
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "not found"
        raise where.fail("obstacles", f"obstacle file {str(path)!r} {what} (a path relative to this mission file)")
    return load_obstacles(path)


def _check_boxes_in_bounds(boxes: tuple[Box, ...], lo: Vec3, hi: Vec3, where: _Where, field_name: str) -> None:
    """A box entirely outside the bounds is an error: it would silently never matter (a typo in its corners)."""
    for i, box in enumerate(boxes):
        if any(box.max_m[k] < lo[k] or box.min_m[k] > hi[k] for k in range(3)):
            raise where.fail(f"{field_name}[{i}]", f"box '{box.name}' {list(box.min_m)}..{list(box.max_m)} lies entirely "
                             f"outside the map bounds {list(lo)}..{list(hi)}; fix its corners or the bounds")


def parse_mission(data: Any, source: str, base_dir: Path) -> Mission:
    where = _Where(source)
    data = where.mapping(data, "(top level)")
    where.known_keys(data, TOP_LEVEL_KEYS, "")
    name = where.text(where.key(data, "name", ""), "name", LIMITS.name_chars)
    origin = _parse_origin(data, where)
    lo, hi = _parse_bounds(data, where)
    obstacles = data.get("obstacles", [])
    if isinstance(obstacles, str):
        boxes = _load_obstacle_file(obstacles, where, base_dir)
        _check_boxes_in_bounds(boxes, lo, hi, _Where(str(base_dir / obstacles)), "boxes")
    elif obstacles is None:
        boxes = ()
    else:
        boxes = parse_boxes(obstacles, where, "obstacles")
        _check_boxes_in_bounds(boxes, lo, hi, where, "obstacles")
    world = World(lo, hi, boxes, _parse_clearance(data, where))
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
    document["obstacles"] = [{"name": b.name, "min": list(b.min_m), "max": list(b.max_m)} for b in mission.world.boxes]
    return document
