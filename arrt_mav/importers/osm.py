"""OpenStreetMap buildings from .osm (XML, also .osm.gz / .osm.bz2) and .osm.pbf files, read with pyosmium.

Read: closed ways and multipolygon relations tagged `building` or `building:part` (pyosmium's
area assembler builds their rings, courtyards as holes). Heights: arrt_mav.importers.heights.
Simple 3D Buildings: when `building:part`s lie inside a building outline, the parts are the
obstacle and the outline is not used (it is said how many outlines were replaced).

Never silently dropped: a building way that is not closed, a multipolygon the assembler cannot
build (a member missing from the extract, rings that do not close), `building=no`, underground
buildings and relations of type=building (which group an outline and its parts, read as ways)
are reported as skipped, each with its id.
"""

from __future__ import annotations

from pathlib import Path

from arrt_mav.importers.footprints import Footprint, SourceError, SourceResult, check_ring
from arrt_mav.importers.heights import HeightRule, Heights, osm_heights

MAX_BYTES = {".pbf": 32 * 1024 * 1024, "xml": 64 * 1024 * 1024}  # a city district is a few MB; crop larger extracts first
SUFFIXES = (".osm", ".osm.pbf", ".pbf", ".osm.gz", ".osm.bz2")


def is_osm(path: Path) -> bool:
    return any(path.name.lower().endswith(s) for s in SUFFIXES)


def _kind(tags) -> str | None:
    """'building' or 'part' for the tags we read, else None."""
    if tags.get("building:part", "no") != "no":
        return "part"
    if tags.get("building", "no") != "no":
        return "building"
    return None


def _underground(tags) -> bool:
    return tags.get("location") == "underground" or tags.get("building") == "underground"


def read_osm(path: Path, rule: HeightRule, check_size) -> SourceResult:
    import osmium  # imported here: only `import` of OSM data needs it

    name = path.name.lower()
    data = check_size(path, MAX_BYTES[".pbf" if name.endswith(".pbf") else "xml"], "OpenStreetMap file")
    file_format = next(f for s, f in ((".pbf", "pbf"), (".osm.gz", "osm.gz"), (".osm.bz2", "osm.bz2"), (".osm", "osm"))
                       if name.endswith(s))
    result = SourceResult(str(path))
    wanted: dict[str, str] = {}  # "way/1" -> kind, for every object that should become an area
    areas: dict[str, tuple[dict, list, list]] = {}  # what the area assembler built
    way_rings: dict[str, tuple[dict, list]] = {}  # each wanted way's own ring, for the assembler's refusals
    try:
        processor = (osmium.FileProcessor(osmium.io.FileBuffer(data, file_format)).with_areas()
                     .with_filter(osmium.filter.KeyFilter("building", "building:part")))
        for obj in processor:
            if obj.is_area():
                source_id = f"{'way' if obj.from_way() else 'relation'}/{obj.orig_id()}"
                outers = [[(n.lon, n.lat) for n in ring] for ring in obj.outer_rings()]
                holes = [[(n.lon, n.lat) for n in inner] for ring in obj.outer_rings() for inner in obj.inner_rings(ring)]
                areas[source_id] = (dict(obj.tags), outers, holes)
                continue
            tags = obj.tags
            kind = _kind(tags)
            if obj.is_node():
                result.skip(f"node/{obj.id}", "a building mapped as a point (no footprint)")
            elif obj.is_way():
                source_id = f"way/{obj.id}"
                if tags.get("building") == "no" and "building:part" not in tags:
                    result.skip(source_id, "building=no")
                elif kind and not obj.is_closed():
                    result.skip(source_id, "a building way that is not closed (no area)")
                elif kind and any(not n.location.valid() for n in obj.nodes):
                    result.skip(source_id, "nodes missing from the extract (a way cut at its edge)")
                elif kind:
                    wanted[source_id] = kind
                    way_rings[source_id] = (dict(tags), [(n.lon, n.lat) for n in obj.nodes])
            elif obj.is_relation():
                source_id = f"relation/{obj.id}"
                if tags.get("type") == "building":
                    result.skip(source_id, "type=building relation (it groups an outline and its parts; they are "
                                           "read as their own ways)")
                elif kind and tags.get("type") == "multipolygon":
                    wanted[source_id] = kind
                elif kind:
                    result.skip(source_id, f"a building relation of type={tags.get('type', '')[:20]!r} (only "
                                           "multipolygons have an area)")
    except RuntimeError as exc:  # libosmium's parse errors
        raise SourceError(f"{path}: not readable as OpenStreetMap data: {str(exc).splitlines()[0][:200]}") from None
    parts, outlines = [], []
    for source_id in sorted(wanted, key=_order):
        kind = wanted[source_id]
        if source_id in areas and areas[source_id][2]:
            tags, outers, holes = areas[source_id]
        elif source_id in way_rings:  # the assembler refuses a ring that crosses itself: repaired later
            tags, outers, holes = way_rings[source_id][0], [way_rings[source_id][1]], []
        else:
            result.skip(source_id, "its multipolygon could not be assembled (a member missing from the extract, or "
                                   "rings that do not close)")
            continue
        if _underground(tags):
            result.skip(source_id, "underground")
            continue
        heights = osm_heights(tags, rule)
        if isinstance(heights, str):
            result.skip(source_id, heights)
            continue
        problem = next((p for k, ring in enumerate(outers + holes)
                        if (p := check_ring(ring, source_id, "outer ring" if k < len(outers) else "inner ring"))), None)
        if problem:
            result.skip(source_id, problem)
            continue
        for k, outer in enumerate(outers):
            name = source_id if len(outers) == 1 else f"{source_id}#{k + 1}"
            inner = tuple(tuple(h) for h in holes) if len(outers) == 1 else _holes_inside(outer, holes)
            footprint = _footprint(name, outer, inner, heights, "part" if kind == "part" else "building")
            (parts if kind == "part" else outlines).append(footprint)
    kept_outlines, replaced = _outlines_without_parts(outlines, parts)
    if replaced:
        result.notes.append(f"{replaced} building outline{'s' if replaced != 1 else ''} replaced by the "
                            "building:parts inside (OSM Simple 3D Buildings)")
    result.footprints = kept_outlines + parts
    return result


def _order(source_id: str) -> tuple[str, int]:
    kind, _, number = source_id.partition("/")
    return kind, int(number)


def _footprint(name: str, outer, holes, heights: Heights, role: str) -> Footprint:
    return Footprint(name, tuple(outer), tuple(holes), heights.z_min_m, heights.z_max_m, role,  # type: ignore[arg-type]
                     heights.note, heights.defaulted)


def _holes_inside(outer, holes) -> tuple:
    from shapely.geometry import Point, Polygon

    shell = Polygon(outer)
    return tuple(tuple(h) for h in holes if shell.contains(Point(h[0])))


def _outlines_without_parts(outlines: list[Footprint], parts: list[Footprint]) -> tuple[list[Footprint], int]:
    """The outlines that have no building:part inside (Simple 3D Buildings), and how many were replaced."""
    if not parts:
        return outlines, 0
    import shapely
    from shapely.geometry import Polygon

    part_points = shapely.points([shapely.make_valid(Polygon(p.outer, p.holes)).representative_point().coords[0]
                                  for p in parts])
    tree = shapely.STRtree(part_points)
    kept, replaced = [], 0
    for outline in outlines:
        shape = shapely.make_valid(Polygon(outline.outer, outline.holes))
        if len(tree.query(shape, predicate="contains")):
            replaced += 1
        else:
            kept.append(outline)
    return kept, replaced
