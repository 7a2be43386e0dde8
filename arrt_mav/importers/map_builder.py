"""From footprints in degrees to a map file: origin, projection, repair, bounds, fence boundary, YAML.

1. Origin: `--origin`, else the data's south-west corner (least latitude and longitude of every
   vertex) at 0 m AMSL, since no source here carries the ground's altitude.
2. Projection: every vertex to map-frame x east, y north through arrt_mav.frames (pymap3d's
   tangent plane about the origin). Heights stay heights above the local ground: the tangent
   plane's drop with distance (0.3 m at 2 km) is not added to them.
3. Repair: each footprint becomes a shapely polygon; an invalid one (self-intersecting, a hole
   crossing its outline) is repaired with `make_valid` and kept as its polygonal pieces, said by
   id; coordinates are then snapped to 1 mm (`set_precision`, which keeps the polygon valid).
   One with no area left is refused by id. None is dropped without a line saying so.
4. Bounds: `--bounds`, else the data's extent plus `margin_m` on every side, from the ground to
   the tallest obstacle plus `margin_m` (INCLUSION_CEILING_M without any building). With an
   inclusion fence the extent is the fence's (the intersection of every inclusion zone, which holds
   whether an autopilot wants the vehicle inside one or inside all), and the rest of the bounds is one
   full-height obstacle with the fence as its hole. Exclusion zones are full-height obstacles.
5. The map file: the mission YAML form of DESIGN.md §2 with every obstacle an inline prism,
   comments saying what was defaulted or repaired beside each obstacle and what was skipped at the
   end, and one example vehicle (start on the ground, goal at GOAL_ALT_M, both in free space at
   the south-west and north-east) for the user to edit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from arrt_mav.frames import geodetic_to_enu
from arrt_mav.importers.footprints import Footprint, SourceError, SourceResult
from arrt_mav.safe_yaml import YAML_LIMITS
from arrt_mav.world import LIMITS, Origin

GRID_M = 0.001  # coordinates are written to the millimetre
MIN_AREA_M2 = 0.01
INCLUSION_CEILING_M = 120.0  # the map's top when nothing sets it (the common 120 m / 400 ft rule)
GOAL_ALT_M = 20.0
FREE_MARGIN_M = 2.0  # the example vehicle's distance from every obstacle and from the bounds
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class MapOptions:
    name: str
    origin: Origin | None = None
    bounds: tuple[Vec3, Vec3] | None = None
    margin_m: float = 20.0


@dataclass(frozen=True)
class PrismEntry:
    name: str
    outer: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...]
    z_min_m: float
    z_max_m: float
    comment: str | None = None


@dataclass
class ImportedMap:
    name: str
    origin: Origin
    origin_said: str
    bounds: tuple[Vec3, Vec3]
    bounds_said: str
    prisms: list[PrismEntry]
    start_m: Vec3
    goal_m: Vec3
    sources: list[SourceResult]
    read: int = 0  # footprints read from the sources
    defaulted: list[str] = field(default_factory=list)  # ids whose height is the default
    repaired: list[str] = field(default_factory=list)  # "id: what"
    refused: list[str] = field(default_factory=list)  # "id: why" (found while projecting or repairing)
    outside: list[str] = field(default_factory=list)  # ids entirely outside the bounds

    @property
    def skipped(self) -> list[tuple[str, str, str]]:
        """(source path, id, reason) of everything read but not in the map."""
        out = [(s.path, k.source_id, k.reason) for s in self.sources for k in s.skipped]
        out += [("", text.split(": ", 1)[0], text.split(": ", 1)[1]) for text in self.refused]
        out += [("", source_id, "entirely outside the bounds") for source_id in self.outside]
        return out


def _origin(footprints: list[Footprint], given: Origin | None) -> tuple[Origin, str]:
    if given is not None:
        return given, "given with --origin"
    lon = min(p[0] for f in footprints for p in f.outer)
    lat = min(p[1] for f in footprints for p in f.outer)
    return Origin(round(lat, 7), round(lon, 7), 0.0), ("the data's south-west corner at 0 m AMSL; give --origin "
                                                       "LAT,LON,ALT with the ground's altitude AMSL")


def _project(footprints: list[Footprint], origin: Origin) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """Every footprint's rings in map-frame (x, y), converted in one vectorised call."""
    rings = [ring for f in footprints for ring in (f.outer, *f.holes)]
    sizes = [len(r) for r in rings]
    lon_lat = np.array([p for r in rings for p in r], dtype=float)
    xyz = geodetic_to_enu(lon_lat[:, 1], lon_lat[:, 0], 0.0, origin)
    xy = np.round(xyz[:, :2], 6)
    pieces = np.split(xy, np.cumsum(sizes)[:-1])
    out, k = [], 0
    for f in footprints:
        out.append((pieces[k], pieces[k + 1 : k + 1 + len(f.holes)]))
        k += 1 + len(f.holes)
    return out


def _polygons(geometry) -> list:
    """The polygons of a shapely geometry (a collection's other parts, lines or points, have no area)."""
    from shapely.geometry import MultiPolygon, Polygon

    if isinstance(geometry, Polygon):
        return [geometry] if not geometry.is_empty else []
    if isinstance(geometry, MultiPolygon):
        return list(geometry.geoms)
    return [g for part in getattr(geometry, "geoms", []) for g in _polygons(part)]


def _clean(outer: np.ndarray, holes: list[np.ndarray]) -> tuple[list, str | None, str | None]:
    """(valid polygons on the 1 mm grid, what was repaired or None, why refused or None)."""
    import shapely
    from shapely.geometry import Polygon

    try:
        shape = Polygon(outer, holes)
    except (ValueError, shapely.errors.GEOSException) as exc:
        return [], None, f"not a polygon ({exc})"
    repaired = None
    if not shape.is_valid:
        reason = shapely.is_valid_reason(shape)
        shape = shapely.make_valid(shape)
        repaired = f"repaired ({reason.split('[')[0].lower()} near {_near(reason)})"
    pieces = [p for p in _polygons(shapely.set_precision(shape, GRID_M)) if p.area >= MIN_AREA_M2]
    if not pieces:
        return [], None, "no area left after repair" if repaired else f"encloses less than {MIN_AREA_M2:g} m²"
    if repaired and len(pieces) > 1:
        repaired += f", kept as {len(pieces)} pieces"
    return pieces, repaired, None


def _near(reason: str) -> str:
    if "[" in reason and reason.endswith("]"):
        return "[" + ", ".join(f"{float(c):.1f}" for c in reason[reason.index("[") + 1 : -1].split()[:2]) + "]"
    return "?"


def _ring(coords) -> tuple[tuple[float, float], ...]:
    points = [(round(x, 3) + 0.0, round(y, 3) + 0.0) for x, y in list(coords)[:-1]]  # + 0.0: no -0.0
    return tuple(points)


def _entries(name: str, polygon, z_min: float, z_max: float, comment: str | None) -> PrismEntry:
    from shapely.geometry.polygon import orient

    polygon = orient(polygon, 1.0)  # outer counter-clockwise, holes clockwise
    return PrismEntry(name, _ring(polygon.exterior.coords), tuple(_ring(h.coords) for h in polygon.interiors),
                      z_min, z_max, comment)


def _bounds(options: MapOptions, inside, obstacles: list, sources: list[SourceResult]) -> tuple[Vec3, Vec3, str]:
    """(min, max, how they were chosen): --bounds, else the inclusion fence's or the data's extent plus the margin,
    from the ground to the tallest obstacle plus the margin (INCLUSION_CEILING_M without any height)."""
    import shapely

    if options.bounds is not None:
        lo, hi = options.bounds
        said = "given with --bounds"
    else:
        shapes = [inside] if inside is not None else [p for _, pieces, _ in obstacles for p in pieces]
        if not shapes:
            raise SourceError(f"{', '.join(s.path for s in sources)}: no obstacle to import")
        corners = shapely.bounds(shapes)
        x0, y0 = corners[:, 0].min(), corners[:, 1].min()
        x1, y1 = corners[:, 2].max(), corners[:, 3].max()
        m = options.margin_m
        tops = [f.z_max_m for f, _, _ in obstacles if f.z_max_m is not None]
        top = max(tops) + m if tops else INCLUSION_CEILING_M
        lo, hi = (_r(x0 - m), _r(y0 - m), 0.0), (_r(x1 + m), _r(y1 + m), _r(top))
        what = "the inclusion fence's extent" if inside is not None else "the data's extent"
        ceiling = f"the tallest obstacle plus {m:g} m" if tops else f"{INCLUSION_CEILING_M:g} m (no obstacle height given)"
        said = f"{what} plus {m:g} m, from the ground to {ceiling}; set them with --bounds"
    if max(abs(v) for v in (*lo, *hi)) > LIMITS.coordinate_m:
        raise SourceError(f"the bounds {list(lo)}..{list(hi)} reach beyond {LIMITS.coordinate_m:g} m from the "
                          "origin (the map's limit); import a smaller area")
    return lo, hi, said


def build_map(sources: list[SourceResult], options: MapOptions) -> ImportedMap:
    """The map of these sources (`build_prisms`) with an example vehicle; SourceError when nothing is left."""
    from shapely.geometry import box

    result = build_prisms(sources, options)
    lo, hi = result.bounds
    if not result.prisms:
        raise SourceError(f"{', '.join(s.path for s in sources)}: nothing left inside the bounds {list(lo)}..{list(hi)}")
    result.start_m, result.goal_m = _example_vehicle(result, box(lo[0], lo[1], hi[0], hi[1]))
    return result


def build_prisms(sources: list[SourceResult], options: MapOptions) -> ImportedMap:
    """Steps 1-4 of the module docstring: every footprint as prisms in the bounds (the start and goal left at 0)."""
    import shapely
    from shapely.geometry import box

    footprints = [f for s in sources for f in s.footprints]
    if not footprints:
        raise SourceError(f"{', '.join(s.path for s in sources)}: no building, part or fence zone to import "
                          f"({sum(len(s.skipped) for s in sources)} skipped)")
    origin, origin_said = _origin(footprints, options.origin)
    projected = _project(footprints, origin)
    cleaned: list[tuple[Footprint, list, str | None]] = []
    refused: list[str] = []
    for f, (outer, holes) in zip(footprints, projected):
        if float(np.abs(outer).max()) > LIMITS.coordinate_m:
            refused.append(f"{f.source_id}: more than {LIMITS.coordinate_m:g} m from the origin (the map's limit)")
            continue
        pieces, repaired, why = _clean(outer, holes)
        if why:
            refused.append(f"{f.source_id}: {why}")
        else:
            cleaned.append((f, pieces, repaired))
    if not cleaned:
        raise SourceError(f"{', '.join(s.path for s in sources)}: no footprint left to import; {len(refused)} refused, "
                          f"e.g. {refused[0]}")
    inclusions = [shapely.union_all(pieces) for f, pieces, _ in cleaned if f.role == "inclusion"]
    inside = shapely.intersection_all(inclusions) if inclusions else None
    if inside is not None and inside.area < MIN_AREA_M2:
        raise SourceError(f"{', '.join(s.path for s in sources)}: the inclusion zones have no area in common")
    obstacles = [(f, pieces, repaired) for f, pieces, repaired in cleaned if f.role != "inclusion"]
    lo, hi, bounds_said = _bounds(options, inside, obstacles, sources)
    area = box(lo[0], lo[1], hi[0], hi[1])
    result = ImportedMap(options.name, origin, origin_said, (lo, hi), bounds_said, [], (0, 0, 0), (0, 0, 0), sources,
                         read=len(footprints), refused=refused)
    for f, pieces, repaired in obstacles:
        z_min, z_max = (lo[2], hi[2]) if f.z_max_m is None else (f.z_min_m, f.z_max_m)
        if not any(p.intersects(area) for p in pieces) or z_min >= hi[2] or z_max <= lo[2]:
            result.outside.append(f.source_id)
            continue
        comments = [c for c in (f"{f.role}" if f.role == "exclusion" else None, f.note, repaired) if c]
        if f.defaulted:
            result.defaulted.append(f.source_id)
        if repaired:
            result.repaired.append(f"{f.source_id}: {repaired}")
        for k, piece in enumerate(pieces):
            name = f.source_id if len(pieces) == 1 else f"{f.source_id}#{k + 1}"
            result.prisms.append(_entries(name, piece, z_min, z_max, "; ".join(comments) or None))
    if inside is not None:
        outside = area.difference(inside)
        for k, piece in enumerate(_polygons(shapely.set_precision(outside, GRID_M))):
            if piece.area >= MIN_AREA_M2:
                result.prisms.append(_entries(f"outside-fence#{k + 1}", piece, lo[2], hi[2],
                                              "everything outside the inclusion fence, at every height"))
    return result


def _r(value: float) -> float:
    return round(value, 3) + 0.0


def _example_vehicle(result: ImportedMap, area) -> tuple[Vec3, Vec3]:
    """A start on the ground near the south-west and a goal near the north-east: the first points FREE_MARGIN_M
    clear of every obstacle and of the bounds, walking in 1 m steps along the diagonal from each corner."""
    import shapely
    from shapely.geometry import Polygon

    lo, hi = result.bounds
    tree = shapely.STRtree([Polygon(p.outer, p.holes) for p in result.prisms])
    inner = area.buffer(-FREE_MARGIN_M, join_style="mitre")
    diagonal = math.hypot(hi[0] - lo[0], hi[1] - lo[1])
    steps = np.linspace(0.0, 1.0, max(2, int(diagonal) + 1))
    goal_z = min(lo[2] + GOAL_ALT_M, (lo[2] + hi[2]) / 2)
    ends = []
    for (ax, ay), (bx, by), z in (((lo[0], lo[1]), (hi[0], hi[1]), lo[2]), ((hi[0], hi[1]), (lo[0], lo[1]), goal_z)):
        points = shapely.points(np.stack([ax + (bx - ax) * steps, ay + (by - ay) * steps], axis=-1))
        near = tree.query(points, predicate="dwithin", distance=FREE_MARGIN_M)  # (point index, obstacle index)
        blocked = np.zeros(len(points), dtype=bool)
        blocked[near[0]] = True
        free = np.flatnonzero(~blocked & shapely.contains(inner, points))
        if not len(free):
            raise SourceError(f"no free point on the diagonal of the bounds {list(lo)}..{list(hi)} for the example "
                              "vehicle; widen the bounds")
        point = points[free[0]]
        ends.append((_r(point.x), _r(point.y), _r(z)))
    if math.dist(ends[0], ends[1]) < 1.0:
        ends[1] = (ends[1][0], ends[1][1], _r(hi[2] - FREE_MARGIN_M))
    return ends[0], ends[1]


# ------------------------------------------------------------------ the file


def _number(value: float) -> str:
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _ring_text(ring) -> str:
    return "[" + ", ".join(f"[{_number(x)}, {_number(y)}]" for x, y in ring) + "]"


def _vec(v: Vec3) -> str:
    return "[" + ", ".join(_number(c) for c in v) + "]"


def map_text(result: ImportedMap, header: list[str]) -> str:
    """The map file: header comments, the mission YAML with inline prisms, then what was skipped."""
    lo, hi = result.bounds
    o = result.origin
    lines = [f"# {line}" for line in header]
    lines += [f"name: {json.dumps(result.name)}",
              f"# origin: {result.origin_said}",
              f"origin: {{lat: {o.lat_deg!r}, lon: {o.lon_deg!r}, alt: {o.alt_amsl_m!r}}}",
              f"# bounds: {result.bounds_said}",
              f"bounds: {{min: {_vec(lo)}, max: {_vec(hi)}}}",
              "obstacles:"]
    for p in result.prisms:
        holes = f", holes: [{', '.join(_ring_text(h) for h in p.holes)}]" if p.holes else ""
        comment = f"  # {p.comment}" if p.comment else ""
        lines.append(f"  - {{name: {json.dumps(p.name)}, polygon: {_ring_text(p.outer)}{holes}, "
                     f"z_min_m: {_number(p.z_min_m)}, z_max_m: {_number(p.z_max_m)}}}{comment}")
    lines += ["# an example vehicle, its start on the ground and its goal in free space: edit them",
              "vehicles:",
              f"  - {{id: uav1, start: {_vec(result.start_m)}, goal: {_vec(result.goal_m)}}}"]
    skipped = result.skipped
    if skipped:
        lines.append(f"# skipped ({len(skipped)}):")
        lines += [f"#   {source_id}: {reason}" for _, source_id, reason in skipped]
    text = "\n".join(lines) + "\n"
    _check_readable(result, text)
    return text


def _check_readable(result: ImportedMap, text: str) -> None:
    """Refuse a map the YAML reader would refuse (arrt_mav.safe_yaml's limits), before it is written."""
    size = len(text.encode("utf-8"))
    values = 20 + sum(5 + 3 * len(p.outer) + sum(1 + 3 * len(h) for h in p.holes) + (1 if p.holes else 0)
                      for p in result.prisms)
    if size > YAML_LIMITS.max_bytes or values > YAML_LIMITS.max_values or len(result.prisms) > YAML_LIMITS.max_items:
        raise SourceError(f"the map would hold {len(result.prisms):,} obstacles in {size:,} bytes ({values:,} values), "
                          f"above what a map file may hold ({YAML_LIMITS.max_bytes:,} bytes, {YAML_LIMITS.max_values:,} "
                          f"values, {YAML_LIMITS.max_items:,} obstacles); import a smaller area with --bounds")
