"""Every source read, the map built, the report the CLI prints (see arrt_mav/importers/__init__.py)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from arrt_mav.importers import FORMATS, OSM_LICENCE
from arrt_mav.importers.footprints import SourceError, SourceResult
from arrt_mav.importers.heights import HeightRule
from arrt_mav.importers.map_builder import ImportedMap, MapOptions, build_map, map_text
from arrt_mav.safe_yaml import read_regular_file

MAX_LISTED = 5  # ids shown per reason in the printed report; the map file lists all


def _check_size(path: Path, max_bytes: int, kind: str) -> bytes:
    return read_regular_file(path, max_bytes, kind, SourceError)


def read_source(path: Path, rule: HeightRule) -> SourceResult:
    from arrt_mav.importers import geojson, osm, qgc_fence

    if path.is_dir():
        raise SourceError(f"{path}: is a folder, not a source file; give the files in it")
    if osm.is_osm(path):
        return osm.read_osm(path, rule, _check_size)
    if geojson.is_geojson(path):
        return geojson.read_geojson(path, rule, _check_size)
    if qgc_fence.is_plan(path):
        return qgc_fence.read_plan_fence(path, _check_size)
    if path.suffix.lower() == ".kml":
        from arrt_mav.importers import kml

        return kml.read_kml(path, rule, _check_size)
    raise SourceError(f"{path}: unknown format {path.suffix or '(no suffix)'!r}; expected {FORMATS}")


@dataclass(frozen=True)
class ImportReport:
    imported: ImportedMap
    text: str  # the map file
    lines: tuple[str, ...]  # what the CLI prints


def import_map(paths: list[Path], options: MapOptions, rule: HeightRule) -> ImportReport:
    from arrt_mav.importers import osm

    sources = [read_source(Path(p), rule) for p in paths]
    imported = build_map(sources, options)
    uses_osm = any(osm.is_osm(Path(s.path)) for s in sources)
    header = [f"arrt-mav map imported from {', '.join(Path(s.path).name for s in sources)} by `arrt-mav import`"]
    if uses_osm:
        header.append(OSM_LICENCE)
    if imported.defaulted:
        header.append(f"{len(imported.defaulted)} heights were defaulted (no height or levels in the data): "
                      "the obstacles marked 'default height' below; correct their z_max_m where you know better")
    text = map_text(imported, header)
    return ImportReport(imported, text, tuple(_report_lines(imported, sources, rule, uses_osm)))


def _listed(ids: list[str]) -> str:
    shown = ", ".join(ids[:MAX_LISTED])
    return shown + (f" and {len(ids) - MAX_LISTED} more" if len(ids) > MAX_LISTED else "")


def _report_lines(imported: ImportedMap, sources: list[SourceResult], rule: HeightRule, uses_osm: bool) -> list[str]:
    lines = []
    for s in sources:
        roles = Counter(f.role for f in s.footprints)
        said = ", ".join(f"{n} {role}{'s' if n != 1 else ''}" for role, n in sorted(roles.items()))
        lines.append(f"{s.path}: read {said or 'nothing'}; skipped {len(s.skipped)}")
        lines += [f"  {note}" for note in s.notes]
    lo, hi = imported.bounds
    o = imported.origin
    lines.append(f"origin {o.lat_deg:.7f}, {o.lon_deg:.7f}, {o.alt_amsl_m:g} m AMSL: {imported.origin_said}")
    lines.append(f"bounds x {lo[0]:g}..{hi[0]:g} m, y {lo[1]:g}..{hi[1]:g} m, z {lo[2]:g}..{hi[2]:g} m: "
                 f"{imported.bounds_said}")
    lines.append(f"{len(imported.prisms)} obstacles (prisms) from {imported.read} footprints read")
    if imported.defaulted:
        lines.append(f"{len(imported.defaulted)} heights defaulted to {rule.default_height_m:g} m (no height or levels): "
                     f"{_listed(imported.defaulted)}; marked 'default height' in the map file")
    else:
        lines.append("0 heights defaulted")
    if imported.repaired:
        lines.append(f"{len(imported.repaired)} repaired: {_listed(imported.repaired)}")
    by_reason: dict[str, list[str]] = {}
    for _, source_id, reason in imported.skipped:
        by_reason.setdefault(reason, []).append(source_id)
    for reason, ids in by_reason.items():
        lines.append(f"skipped {len(ids)}, {reason}: {_listed(ids)}")
    if uses_osm:
        lines.append(OSM_LICENCE)
    return lines
