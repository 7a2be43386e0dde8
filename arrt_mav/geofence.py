"""QGroundControl's `geoFence` section of a `.plan`: read it into zones, and write a map's stay-out zones into it.

The layout, as QGroundControl's GeoFenceController / QGCFencePolygon / QGCFenceCircle save and load it:

    "geoFence": {"version": 2,
                 "polygons": [{"version": 1, "inclusion": true|false, "polygon": [[lat, lon], ...]}],
                 "circles":  [{"version": 1, "inclusion": true|false, "circle": {"center": [lat, lon], "radius": m}}],
                 "breachReturn": [lat, lon, alt]}        # optional; not a zone

QGC ignores a geoFence of version 1 or without a version; it refuses any other version. A fence
zone has no altitude: PX4 and ArduPilot hold a fence polygon or circle at every height (a
ceiling is a parameter, PX4 GF_MAX_VER_DIST / ArduPilot FENCE_ALT_MAX, not part of the file).
So a map obstacle is a stay-out zone exactly when it spans the map's whole height: those are
written as exclusion polygons, and a full-height obstacle whose outline covers the whole map and
has holes (an inclusion boundary, as `arrt-mav import` writes one) as one inclusion polygon per
hole. Lower obstacles (buildings the route flies over) are never written: a fence would forbid
the airspace above them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.safe_yaml import excerpt
from arrt_mav.world import Origin

GEOFENCE_VERSION = 2
ZONE_VERSION = 1
MAX_ZONES = 10_000
MAX_ZONE_VERTICES = 10_000
MAX_RADIUS_M = 100_000.0
XY = tuple[float, float]


@dataclass(frozen=True)
class FenceZone:
    """One polygon or circle of a geoFence. `where` names it in the file: "geoFence.polygons[2]"."""

    where: str
    inclusion: bool
    polygon_deg: tuple[tuple[float, float], ...] = ()  # (lat, lon) vertices, as QGC stores them
    center_deg: tuple[float, float] | None = None  # a circle: (lat, lon) and radius
    radius_m: float = 0.0

    @property
    def is_circle(self) -> bool:
        return self.center_deg is not None

    def describe(self) -> str:
        kind = "inclusion" if self.inclusion else "exclusion"
        if self.is_circle:
            return f"{self.where}: {kind} circle, radius {self.radius_m:g} m at {self.center_deg[0]:.7f}, {self.center_deg[1]:.7f}"
        return f"{self.where}: {kind} polygon of {len(self.polygon_deg)} vertices"


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _lat_lon(value: Any) -> tuple[float, float] | None:
    if (isinstance(value, list) and len(value) in (2, 3) and all(_number(v) for v in value)
            and abs(value[0]) <= 90 and abs(value[1]) <= 180):
        return float(value[0]), float(value[1])
    return None


def parse_geofence(section: Any, source: str) -> tuple[list[FenceZone], list[str]]:
    """(zones, problems) of a geoFence object; every zone that cannot be read is a problem naming it.
    An absent fence, or one of version 1 (which QGC ignores), has no zones."""
    if section is None:
        return [], []
    if not isinstance(section, dict):
        return [], [f"geoFence: expected an object, got {excerpt(section)}"]
    version = section.get("version")
    if version is None or version == 1:
        return [], []
    if version != GEOFENCE_VERSION:
        return [], [f"geoFence.version: QGroundControl reads version {GEOFENCE_VERSION}, got {excerpt(version)}"]
    zones: list[FenceZone] = []
    problems: list[str] = []
    for key in ("polygons", "circles"):
        entries = section.get(key, [])
        if not isinstance(entries, list):
            problems.append(f"geoFence.{key}: expected a list, got {excerpt(entries)}")
            continue
        if len(entries) > MAX_ZONES:
            problems.append(f"geoFence.{key}: {len(entries):,} zones, above the limit of {MAX_ZONES:,}")
            continue
        for i, entry in enumerate(entries):
            where = f"geoFence.{key}[{i}]"
            zone = _zone(entry, where, key == "circles")
            if isinstance(zone, str):
                problems.append(zone)
            else:
                zones.append(zone)
    return zones, problems


def _zone(entry: Any, where: str, circle: bool) -> FenceZone | str:
    if not isinstance(entry, dict):
        return f"{where}: expected an object, got {excerpt(entry)}"
    inclusion = entry.get("inclusion")
    if not isinstance(inclusion, bool):
        return f"{where}.inclusion: expected true or false, got {excerpt(inclusion)}"
    if circle:
        body = entry.get("circle")
        if not isinstance(body, dict):
            return f"{where}.circle: expected {{center: [lat, lon], radius: m}}, got {excerpt(body)}"
        center, radius = _lat_lon(body.get("center")), body.get("radius")
        if center is None:
            return f"{where}.circle.center: expected [latitude, longitude] in degrees, got {excerpt(body.get('center'))}"
        if not _number(radius) or not 0 < radius <= MAX_RADIUS_M:
            return f"{where}.circle.radius: expected metres within (0, {MAX_RADIUS_M:g}], got {excerpt(radius)}"
        return FenceZone(where, inclusion, center_deg=center, radius_m=float(radius))
    polygon = entry.get("polygon")
    if not isinstance(polygon, list) or len(polygon) < 3:
        got = f"{len(polygon)}" if isinstance(polygon, list) else excerpt(polygon, 30)
        return f"{where}.polygon: expected at least 3 [latitude, longitude] vertices, got {got}"
    if len(polygon) > MAX_ZONE_VERTICES:
        return f"{where}.polygon: {len(polygon):,} vertices, above the limit of {MAX_ZONE_VERTICES:,}"
    vertices = []
    for k, vertex in enumerate(polygon):
        point = _lat_lon(vertex)
        if point is None:
            return f"{where}.polygon[{k}]: expected [latitude, longitude] in degrees, got {excerpt(vertex, 40)}"
        vertices.append(point)
    return FenceZone(where, inclusion, polygon_deg=tuple(vertices))


# ------------------------------------------------------------------ writing


def _polygon_json(vertices_deg: Sequence[tuple[float, float]], inclusion: bool) -> dict:
    return {"inclusion": inclusion, "polygon": [[round(float(lat), 7), round(float(lon), 7)] for lat, lon in vertices_deg],
            "version": ZONE_VERSION}


def geofence_json(exclusions_xy: Sequence[Sequence[XY]], inclusions_xy: Sequence[Sequence[XY]], origin: Origin) -> dict:
    """A geoFence section with these map-frame polygons ((x, y) rings, not closed) as exclusion and inclusion zones."""
    polygons = []
    for ring, inclusion in [(r, False) for r in exclusions_xy] + [(r, True) for r in inclusions_xy]:
        points = np.array([[x, y, 0.0] for x, y in ring], dtype=float)
        lat, lon, _ = enu_to_geodetic(points, origin)
        polygons.append(_polygon_json(list(zip(np.atleast_1d(lat), np.atleast_1d(lon))), inclusion))
    return {"version": GEOFENCE_VERSION, "polygons": polygons, "circles": []}


def empty_geofence() -> dict:
    return {"version": GEOFENCE_VERSION, "polygons": [], "circles": []}


def _full_height(obstacle, lo_z: float, hi_z: float) -> bool:
    bottom, top = (obstacle.min_m[2], obstacle.max_m[2]) if hasattr(obstacle, "min_m") else (obstacle.z_min_m,
                                                                                               obstacle.z_max_m)
    return bottom <= lo_z and top >= hi_z


def map_fence_zones(world) -> tuple[list[list[XY]], list[list[XY]]]:
    """(exclusion rings, inclusion rings) of a map, in the map frame (see the module's docstring): full-height
    boxes and prisms without holes are exclusions; a full-height prism whose outline covers the bounds gives
    its holes as inclusions. A full-height prism with holes inside the map is not written (a fence polygon
    has no holes, and its outline would fence off the holes too)."""
    from shapely.geometry import Polygon, box

    lo, hi = world.bounds_min_m, world.bounds_max_m
    area = box(lo[0], lo[1], hi[0], hi[1])
    exclusions: list[list[XY]] = []
    inclusions: list[list[XY]] = []
    for b in world.boxes:
        if _full_height(b, lo[2], hi[2]):
            (x0, y0), (x1, y1) = b.min_m[:2], b.max_m[:2]
            if x1 > x0 and y1 > y0:  # a zero-thickness wall has no area to fence
                exclusions.append([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    for p in world.prisms:
        if not _full_height(p, lo[2], hi[2]):
            continue
        if not p.holes_m:
            exclusions.append(list(p.polygon_m))
        elif Polygon(p.polygon_m).covers(area):
            inclusions += [list(h) for h in p.holes_m]
    return exclusions, inclusions


def map_geofence(world, origin: Origin, bounds_inclusion: bool = False) -> dict:
    """The geoFence section for a map's .plan: its stay-out zones, its inclusion boundary, and with
    `bounds_inclusion` (`plan --fence`) the map bounds as one more inclusion polygon."""
    exclusions, inclusions = map_fence_zones(world)
    if bounds_inclusion:
        (x0, y0), (x1, y1) = world.bounds_min_m[:2], world.bounds_max_m[:2]
        inclusions.append([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    return geofence_json(exclusions, inclusions, origin)


def merged_geofence(existing: Any, added: dict) -> dict:
    """`existing` (a drawn plan's geoFence) with the zones of `added` it does not already hold."""
    if not isinstance(existing, dict) or existing.get("version") != GEOFENCE_VERSION:
        return added
    merged = {**existing, "polygons": list(existing.get("polygons") or []), "circles": list(existing.get("circles") or [])}
    for key in ("polygons", "circles"):
        merged[key] += [zone for zone in added[key] if zone not in merged[key]]
    return merged
