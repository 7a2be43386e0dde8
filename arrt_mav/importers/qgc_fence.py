"""The geoFence of a QGroundControl `.plan`: exclusion zones become obstacles, inclusion zones the boundary.

A fence zone holds at every height (arrt_mav.geofence), so an exclusion zone becomes an obstacle
from the ground to the map's ceiling. Circles become polygons of CIRCLE_SIDES sides that never
give away airspace: an exclusion circle's polygon circumscribes it (its edges touch the circle),
an inclusion circle's is inscribed (its corners lie on it). Every zone that cannot be read is
named; one bad zone refuses the file (a fence read in part would be a wrong fence).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.geofence import FenceZone, parse_geofence
from arrt_mav.importers.footprints import Footprint, SourceError, SourceResult, parse_json
from arrt_mav.world import Origin

CIRCLE_SIDES = 64
ROUNDING_M = 0.01
SUFFIXES = (".plan",)


def is_plan(path: Path) -> bool:
    return path.suffix.lower() in SUFFIXES


def read_plan_fence(path: Path, check_size) -> SourceResult:
    from arrt_mav.mission import PLAN_FILE_MAX_BYTES

    document = parse_json(path, check_size(path, PLAN_FILE_MAX_BYTES, ".plan file"), ".plan file")
    if not isinstance(document, dict) or document.get("fileType") != "Plan":
        raise SourceError(f'{path}: fileType: not a QGroundControl plan (expected "fileType": "Plan")')
    if "geoFence" not in document:
        raise SourceError(f"{path}: geoFence: missing; the plan has no fence to import")
    zones, problems = parse_geofence(document["geoFence"], str(path))
    if problems:  # QGroundControl refuses such a plan whole; so does the import
        from arrt_mav.qgc_plan import refused_items_error

        raise SourceError(refused_items_error(str(path), problems, "of its geoFence cannot be read"))
    if not zones:
        version = document["geoFence"].get("version") if isinstance(document["geoFence"], dict) else None
        why = " (version 1, which QGroundControl ignores too)" if version in (None, 1) else ""
        raise SourceError(f"{path}: geoFence: no polygon or circle{why}; nothing to import")
    return fence_source(str(path), zones)


def fence_source(path: str, zones: list[FenceZone]) -> SourceResult:
    """Fence zones as footprints for `build_map`: exclusions at full height, inclusions as the boundary
    (also the daemon's way in for the vehicle's own fence, arrt_mav.vehicle_fence)."""
    result = SourceResult(path)
    for zone in zones:
        ring = _ring_lon_lat(zone)
        role = "inclusion" if zone.inclusion else "exclusion"
        result.footprints.append(Footprint(zone.where, ring, (), 0.0, None, role))  # type: ignore[arg-type]
    return result


def _ring_lon_lat(zone: FenceZone) -> tuple[tuple[float, float], ...]:
    if not zone.is_circle:
        return tuple((lon, lat) for lat, lon in zone.polygon_deg)
    # circumscribed for a zone kept out of, inscribed for a zone kept inside; ROUNDING_M more on the safe
    # side, so the map file's millimetre coordinates cannot move an edge across the circle
    if zone.inclusion:
        radius = zone.radius_m - ROUNDING_M
    else:
        radius = zone.radius_m / math.cos(math.pi / CIRCLE_SIDES) + ROUNDING_M
    angles = np.arange(CIRCLE_SIDES) * (2.0 * math.pi / CIRCLE_SIDES)
    points = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(CIRCLE_SIDES)], axis=-1)
    lat, lon, _ = enu_to_geodetic(points, Origin(zone.center_deg[0], zone.center_deg[1], 0.0))
    return tuple((float(b), float(a)) for a, b in zip(lat, lon))
