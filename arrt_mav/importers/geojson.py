"""GeoJSON (RFC 7946) buildings and zones: Polygon and MultiPolygon features with height properties.

Coordinates are WGS-84 longitude, latitude (a third value, an altitude, is ignored). Heights
come from the properties with the OSM keys (`height`, `min_height`, `building:levels`,
`building:min_level`, `roof:levels`; `levels` also counts as building:levels), as numbers or OSM
text (arrt_mav.importers.heights). A feature is named by its `id`, else its `name` property,
else `features[i]`. Other geometry types (points, lines) are skipped with their id; a file that
is no GeoJSON, a coordinate that is no number and a `crs` other than WGS-84 refuse the file.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from arrt_mav.importers.footprints import SourceError, SourceResult, parse_json
from arrt_mav.importers.heights import HeightRule, property_heights
from arrt_mav.safe_yaml import excerpt

MAX_BYTES = 32 * 1024 * 1024
SUFFIXES = (".geojson", ".json")
_WGS84 = ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84", "EPSG:4326", "urn:ogc:def:crs:EPSG::4326")


def is_geojson(path: Path) -> bool:
    return path.suffix.lower() in SUFFIXES


def read_geojson(path: Path, rule: HeightRule, check_size) -> SourceResult:
    document = parse_json(path, check_size(path, MAX_BYTES, "GeoJSON file"), "GeoJSON file")
    fail = lambda field, what: SourceError(f"{path}: {field}: {what}")  # noqa: E731
    if not isinstance(document, dict):
        raise fail("(top level)", f"expected a GeoJSON object, got {type(document).__name__}")
    crs = document.get("crs")
    if crs is not None:
        name = crs.get("properties", {}).get("name") if isinstance(crs, dict) and isinstance(crs.get("properties"), dict) else None
        if name not in _WGS84:
            raise fail("crs", f"{excerpt(name if name else crs)}: only WGS-84 longitude, latitude is read (RFC 7946); "
                       "reproject the file first")
    kind = document.get("type")
    if kind == "FeatureCollection":
        features = document.get("features")
        if not isinstance(features, list):
            raise fail("features", "missing or not a list")
        field_of = lambda i: f"features[{i}]"  # noqa: E731
    elif kind == "Feature":
        features, field_of = [document], (lambda i: "(the feature)")
    else:
        raise fail("type", f"expected 'FeatureCollection' or 'Feature', got {excerpt(kind)}")
    result = SourceResult(str(path))
    for i, feature in enumerate(features):
        where = field_of(i)
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            raise fail(where, f"expected a Feature object, got {excerpt(feature)}")
        properties = feature.get("properties") or {}
        if not isinstance(properties, dict):
            raise fail(f"{where}.properties", f"expected an object or null, got {excerpt(properties)}")
        name = _name(feature, properties, where)
        geometry = feature.get("geometry")
        if not isinstance(geometry, dict):
            result.skip(name, "no geometry")
            continue
        gtype = geometry.get("type")
        if gtype not in ("Polygon", "MultiPolygon"):
            result.skip(name, f"a {excerpt(gtype)} geometry (only Polygon and MultiPolygon have a footprint)")
            continue
        polygons = [geometry.get("coordinates")] if gtype == "Polygon" else geometry.get("coordinates")
        if not isinstance(polygons, list):
            raise fail(f"{where}.geometry.coordinates", f"expected a list, got {excerpt(polygons)}")
        heights = property_heights(properties, rule)
        if isinstance(heights, str):
            result.skip(name, heights)
            continue
        for k, rings in enumerate(polygons):
            piece = name if len(polygons) == 1 else f"{name}#{k + 1}"
            field = f"{where}.geometry.coordinates" + ("" if gtype == "Polygon" else f"[{k}]")
            parsed = _rings(rings, field, fail)
            if not parsed:
                result.skip(piece, "a polygon without rings")
                continue
            result.add_building(piece, parsed, heights)
    return result


def _name(feature: dict, properties: dict, where: str) -> str:
    for value in (feature.get("id"), properties.get("id"), properties.get("name")):
        if isinstance(value, (str, int)) and not isinstance(value, bool) and str(value).strip():
            return str(value)[:100]
    return where


def _rings(rings: Any, field: str, fail) -> list[list[tuple[float, float]]]:
    if not isinstance(rings, list):
        raise fail(field, f"expected a list of rings, got {excerpt(rings)}")
    parsed = []
    for j, ring in enumerate(rings):
        if not isinstance(ring, list):
            raise fail(f"{field}[{j}]", f"expected a list of [longitude, latitude], got {excerpt(ring)}")
        points = []
        for n, position in enumerate(ring):
            if (not isinstance(position, list) or len(position) < 2
                    or not all(_finite(v) for v in position[:2])):
                raise fail(f"{field}[{j}][{n}]", f"expected [longitude, latitude] numbers, got {excerpt(position)}")
            points.append((float(position[0]), float(position[1])))
        parsed.append(points)
    return parsed


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
