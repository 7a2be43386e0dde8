"""Hostile input for `arrt-mav import` (part of tests/hostile_cases.py): huge, malformed and wrong OSM, GeoJSON,
.plan and KML files, bad options and output paths; and a .plan whose geoFence `show` must refuse. Each ends with exit 2 and one line naming the file and field
(or the option)."""

from __future__ import annotations

import json

import numpy as np

from hostile_cases import HostileCase
from import_files import OsmWriter, feature_collection, fence_plan, geojson_polygon, rectangle


def _entity_bomb(root: str, levels: int) -> str:
    """XML's billion laughs: each entity ten of the one before."""
    lines = ['<?xml version="1.0"?>', f"<!DOCTYPE {root} [", '<!ENTITY a0 "lollollollollollollollollollol">']
    lines += [f'<!ENTITY a{i} "{("&a%d;" % (i - 1)) * 10}">' for i in range(1, levels)]
    return "\n".join(lines) + "\n]>\n"


def _osm_one(tags: dict, points=None) -> str:
    osm = OsmWriter()
    osm.way(points or rectangle(0, 0, 10, 10), tags, way_id=1)
    return osm.text()


def import_cases(rng: np.random.Generator) -> list[HostileCase]:
    d = "{dir}"
    out = (f"--out", f"{d}/map.yaml")
    good = feature_collection(geojson_polygon(rectangle(0, 0, 10, 10), {"height": 10}))
    levels = int(rng.integers(6, 10))
    depth = int(rng.choice([10_000, 100_000]))
    ring = int(rng.integers(10_001, 20_000))
    bad_coordinate = str(rng.choice(['"8.5"', "null", "[1, 2]", "true"]))
    far = float(rng.choice([10.0, 45.0, -60.0]))  # degrees of latitude away: thousands of km from the origin
    cases = [
        # OpenStreetMap
        ("an .osm over the size limit", {}, ("x.osm",), ("x.osm", "bytes is above the limit"), ("x.osm", 65 * 2**20)),
        ("an .osm.pbf over the size limit", {}, ("x.osm.pbf",), ("x.osm.pbf", "bytes is above the limit"),
         ("x.osm.pbf", 33 * 2**20)),
        ("an .osm entity bomb", {"x.osm": _entity_bomb("osm", levels) + '<osm version="0.6"><node id="1" lat="1" '
                                 'lon="1"><tag k="building" v="&a' + str(levels - 1) + ';"/></node></osm>\n'},
         ("x.osm",), ("x.osm", "entities are not supported"), None),
        ("an .osm nested deep", {"x.osm": '<osm version="0.6">' + "<x>" * depth + "</x>" * depth + "</osm>"},
         ("x.osm",), ("x.osm", "nested too deep"), None),
        ("a truncated .osm", {"x.osm": _osm_one({"building": "yes"})[:-40]}, ("x.osm",), ("x.osm", "XML parsing error"),
         None),
        ("an .osm.pbf of garbage", {"x.osm.pbf": "\x00\x00\x00\x0dgarbage" * 100}, ("x.osm.pbf",),
         ("x.osm.pbf", "not readable as OpenStreetMap data"), None),
        ("an .osm with no building", {"x.osm": _osm_one({"highway": "residential"})}, ("x.osm",),
         ("x.osm", "no building, part or fence zone to import")),
        ("an .osm whose only building has too many nodes",
         {"x.osm": _osm_one({"building": "yes"}, [(np.cos(a) * 50, np.sin(a) * 50)
                                                 for a in np.linspace(0, 6.28, ring, endpoint=False)])},
         ("x.osm",), ("x.osm", "no building", "1 skipped")),
        ("an .osm building far from the origin", {"x.osm": _osm_one({"building": "yes"})},
         ("x.osm", "--origin", f"{47.3977419 + far},8.5455938,0"), ("x.osm", "more than 100000 m from the origin")),
        # GeoJSON
        ("malformed GeoJSON", {"x.geojson": good[:-5]}, ("x.geojson",), ("x.geojson", "malformed JSON at line 1")),
        ("GeoJSON nested deep", {"x.geojson": "[" * depth + "]" * depth}, ("x.geojson",), ("x.geojson", "nested too deep")),
        ("GeoJSON that is no GeoJSON", {"x.geojson": json.dumps({"type": "Topology"})}, ("x.geojson",),
         ("x.geojson", "type", "expected 'FeatureCollection' or 'Feature'")),
        ("GeoJSON features not a list", {"x.geojson": json.dumps({"type": "FeatureCollection", "features": 3})},
         ("x.geojson",), ("x.geojson", "features: missing or not a list")),
        ("a GeoJSON coordinate that is no number",
         {"x.geojson": good.replace(good[good.index("[[[") + 3:good.index(",", good.index("[[["))], bad_coordinate, 1)},
         ("x.geojson",), ("x.geojson", "features[0].geometry.coordinates[0][0]", "expected [longitude, latitude]")),
        ("a projected GeoJSON crs", {"x.geojson": good[:-1] + ', "crs": {"type": "name", "properties": {"name": '
                                     '"urn:ogc:def:crs:EPSG::3857"}}}'}, ("x.geojson",), ("x.geojson", "crs", "3857")),
        ("a GeoJSON over the size limit", {}, ("x.geojson",), ("x.geojson", "bytes is above the limit"),
         ("x.geojson", 33 * 2**20)),
        # QGroundControl .plan geoFence
        ("a .plan with no geoFence", {"x.plan": json.dumps({"fileType": "Plan", "mission": {}})}, ("x.plan",),
         ("x.plan", "geoFence: missing")),
        ("a .plan geoFence of version 3", {"x.plan": fence_plan(polygons=[(False, rectangle(0, 0, 5, 5))])
                                           .replace('"version": 2, "polygons"', '"version": 3, "polygons"')},
         ("x.plan",), ("x.plan", "geoFence.version", "version 2, got 3")),
        ("a .plan with bad fence zones",
         {"x.plan": fence_plan(polygons=[(False, rectangle(0, 0, 5, 5)), (True, [(0, 0), (1, 1)])],
                               circles=[(False, (0, 0), 5.0)]).replace('"radius": 5.0', '"radius": -5')
          .replace('"inclusion": false, "polygon"', '"inclusion": "no", "polygon"')},
         ("x.plan",), ("x.plan", "3 items of its geoFence cannot be read", "geoFence.polygons[0].inclusion",
                       "geoFence.polygons[1].polygon", "geoFence.circles[0].circle.radius")),
        ("a .plan fence vertex off the globe",
         {"x.plan": json.dumps({"fileType": "Plan", "geoFence": {"version": 2, "circles": [], "polygons": [
             {"version": 1, "inclusion": False, "polygon": [[47, 8], [47.001, 8], [470, 8.001]]}]}})},
         ("x.plan",), ("x.plan", "geoFence.polygons[0].polygon[2]", "latitude, longitude")),
        ("a .plan nested deep", {"x.plan": "[" * depth + "]" * depth}, ("x.plan",), ("x.plan", "nested too deep")),
        # KML
        ("a KML entity bomb", {"x.kml": _entity_bomb("kml", levels) + '<kml xmlns="http://www.opengis.net/kml/2.2">'
                               '<Document><Placemark><name>&a' + str(levels - 1) + ';</name></Placemark></Document></kml>'},
         ("x.kml",), ("x.kml", "not readable as KML")),
        ("malformed KML", {"x.kml": "<kml><Document>"}, ("x.kml",), ("x.kml", "not readable as KML")),
        # sources and options
        ("a missing source", {}, ("nosuch.osm",), ("nosuch.osm", "file not found")),
        ("a source that is a folder", {}, (".",), ("is a folder",)),
        ("an unknown format", {"x.txt": "hello"}, ("x.txt",), ("x.txt", "unknown format '.txt'")),
    ]
    result = []
    for name, files, argv, expect, *sparse in cases:
        sparse_file = sparse[0] if sparse else None
        sources = tuple(a if a.startswith("-") or "," in a else f"{d}/{a}" for a in argv)
        expect = tuple(f"{d}/{e}" if e.startswith("x.") or e == "nosuch.osm" else e for e in expect)
        result.append(HostileCase(f"import: {name}", files, ("import", *sources, *out), expect,
                                  sparse_file=sparse_file))
    options = [
        ("--out a folder", ("--out", d), ("--out", "is a folder")),
        ("--out in a missing folder", ("--out", f"{d}/no/map.yaml"), ("--out", "does not exist")),
        ("--out a device", ("--out", "/dev/full"), ("--out", "/dev/full", "not a regular file")),
        ("--out not .yaml", ("--out", f"{d}/map.txt"), ("--out", "give a .yaml file name")),
        ("--bounds 1e9", ("--out", f"{d}/map.yaml", "--bounds", "0,0,0,1e9,10,10"), ("--bounds", "within ±100000 m")),
        ("--bounds of five numbers", ("--out", f"{d}/map.yaml", "--bounds", "0,0,0,10,10"), ("--bounds", "expected")),
        ("--origin off the globe", ("--out", f"{d}/map.yaml", "--origin", "95,8,0"), ("--origin", "latitude within")),
        ("--default-height 1e9", ("--out", f"{d}/map.yaml", "--default-height", "1e9"),
         ("--default-height", "within (0, 1000]")),
        ("--level-height 0", ("--out", f"{d}/map.yaml", "--level-height", "0"), ("--level-height", "within (0, 20]")),
        ("--name too long", ("--out", f"{d}/map.yaml", "--name", "n" * 300), ("--name", "1..200 characters")),
    ]
    for name, extra, expect in options:
        result.append(HostileCase(f"import: {name}", {"x.geojson": good}, ("import", f"{d}/x.geojson", *extra), expect))
    result.append(HostileCase("import: a named pipe source", {}, ("import", f"{d}/x.osm", *out),
                              (f"{d}/x.osm", "not a regular file"), fifo="x.osm"))
    broken = json.loads(fence_plan(polygons=[(False, rectangle(0, 0, 5, 5))], circles=[(True, (0, 0), 5.0)]))
    broken["mission"]["items"] = [{"type": "SimpleItem", "command": 16, "frame": 3,
                                   "params": [0, 0, 0, 0, 47.3978, 8.5456, 10]}]
    broken["geoFence"]["polygons"][0]["polygon"][1] = ["x", 8]
    broken["geoFence"]["circles"][0]["circle"]["radius"] = float(rng.choice([-1.0, 0.0, 1e9]))
    result.append(HostileCase("show: a .plan with a broken geoFence", {"p.plan": json.dumps(broken)},
                              ("show", f"{d}/p.plan"), (f"{d}/p.plan", "2 items of its geoFence cannot be read",
                                                        "geoFence.polygons[0].polygon[1]", "geoFence.circles[0].circle.radius")))
    return result
