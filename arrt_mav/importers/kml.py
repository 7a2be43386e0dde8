"""KML polygons (Google Earth, QGIS, many UTM tools), read with fastkml.

Every Placemark with a Polygon, or a MultiGeometry of polygons, in any Document or Folder, is a
footprint named by the placemark's name (else `placemark[i]`). Its top: a `height` in
ExtendedData (with the other OSM height keys, arrt_mav.importers.heights), else an extruded
polygon's altitude when relative to the ground (`<extrude>1</extrude>`, `relativeToGround`: the
walls reach down to the ground from that altitude), else the default. Other geometries are
skipped with their name. A KML that is no XML is refused with the parser's line.
"""

from __future__ import annotations

from pathlib import Path

from arrt_mav.importers.footprints import SourceError, SourceResult
from arrt_mav.importers.heights import HeightRule, Heights, property_heights

MAX_BYTES = 32 * 1024 * 1024


def _placemarks(feature, found: list) -> list:
    for child in getattr(feature, "features", None) or []:
        _placemarks(child, found)
    if type(feature).__name__ == "Placemark":
        found.append(feature)
    return found


def _extended(placemark) -> dict:
    data = getattr(placemark, "extended_data", None)
    values = {}
    for element in getattr(data, "elements", None) or []:
        name, value = getattr(element, "name", None), getattr(element, "value", None)
        if isinstance(name, str) and isinstance(value, str):
            values[name] = value
    return values


def _polygons(geometry) -> list:
    kind = type(geometry).__name__
    if kind == "Polygon":
        return [geometry]
    if kind in ("MultiPolygon", "GeometryCollection"):
        return [g for part in geometry.geoms for g in _polygons(part)]
    return []


def read_kml(path: Path, rule: HeightRule, check_size) -> SourceResult:
    from fastkml import kml

    data = check_size(path, MAX_BYTES, "KML file")
    try:
        document = kml.KML.from_string(data)
    except Exception as exc:  # lxml / ElementTree parse errors and fastkml's own; all mean: not a KML we can read
        raise SourceError(f"{path}: not readable as KML: {str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}") from None
    result = SourceResult(str(path))
    for i, placemark in enumerate(_placemarks(document, [])):
        name = (placemark.name or "").strip()[:100] or f"placemark[{i}]"
        polygons = _polygons(placemark.geometry) if placemark.geometry is not None else []
        if not polygons:
            result.skip(name, f"no polygon ({type(placemark.geometry).__name__ if placemark.geometry else 'no geometry'})")
            continue
        heights = property_heights(_extended(placemark), rule)
        if isinstance(heights, str):
            result.skip(name, heights)
            continue
        extruded = _extruded_top_m(placemark)
        if heights.defaulted and extruded is not None and extruded > heights.z_min_m:
            heights = Heights(heights.z_min_m, extruded, "height")
        for k, polygon in enumerate(polygons):
            piece = name if len(polygons) == 1 else f"{name}#{k + 1}"
            rings = [[(float(c[0]), float(c[1])) for c in polygon.exterior.coords]]
            rings += [[(float(c[0]), float(c[1])) for c in hole.coords] for hole in polygon.interiors]
            result.add_building(piece, rings, heights)
    return result


def _extruded_top_m(placemark) -> float | None:
    """The altitude of an extruded polygon drawn relative to the ground (its walls reach the ground)."""
    shape = getattr(placemark, "kml_geometry", None)
    mode = str(getattr(shape, "altitude_mode", "") or "")
    if not getattr(shape, "extrude", False) or "relative_to_ground" not in mode:
        return None
    coords = [c for polygon in _polygons(placemark.geometry) for c in polygon.exterior.coords if len(c) > 2]
    tops = [float(c[2]) for c in coords]
    return max(tops) if tops and min(tops) > 0 else None
