"""Small source files the import tests write themselves: OSM XML, GeoJSON, QGC .plan fences, KML.

Every shape is given in map-frame metres about ORIGIN and converted to degrees with pymap3d,
so a test knows where each vertex must land after `arrt-mav import --origin`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pymap3d

ORIGIN = (47.3977419, 8.5455938, 488.0)
ORIGIN_ARG = "47.3977419,8.5455938,488"


def lat_lon(x_m: float, y_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(x_m, y_m, 0.0, ORIGIN[0], ORIGIN[1], ORIGIN[2])
    return float(lat), float(lon)


def rectangle(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


@dataclass
class OsmWriter:
    """An .osm XML document built shape by shape (ids count up from 1 per kind)."""

    nodes: list[str] = field(default_factory=list)
    ways: list[str] = field(default_factory=list)
    relations: list[str] = field(default_factory=list)

    def node(self, x_m: float, y_m: float, tags: dict | None = None) -> int:
        lat, lon = lat_lon(x_m, y_m)
        nid = len(self.nodes) + 1
        self.nodes.append(f'  <node id="{nid}" version="1" lat="{lat:.9f}" lon="{lon:.9f}">{_tags(tags)}</node>')
        return nid

    def way(self, points_m: list[tuple[float, float]], tags: dict | None = None, closed: bool = True,
            way_id: int | None = None) -> int:
        refs = [self.node(x, y) for x, y in points_m]
        if closed:
            refs.append(refs[0])
        wid = way_id or 100 + len(self.ways)
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        self.ways.append(f'  <way id="{wid}" version="1">{nds}{_tags(tags)}</way>')
        return wid

    def multipolygon(self, outer_way: int, inner_ways: list[int], tags: dict, relation_id: int = 900) -> int:
        members = f'<member type="way" ref="{outer_way}" role="outer"/>'
        members += "".join(f'<member type="way" ref="{w}" role="inner"/>' for w in inner_ways)
        self.relations.append(f'  <relation id="{relation_id}" version="1">{members}'
                              f'{_tags({"type": "multipolygon", **tags})}</relation>')
        return relation_id

    def text(self) -> str:
        return ('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="tests">\n'
                + "\n".join(self.nodes + self.ways + self.relations) + "\n</osm>\n")


def _tags(tags: dict | None) -> str:
    return "".join(f'<tag k="{k}" v="{v}"/>' for k, v in (tags or {}).items())


def geojson_polygon(points_m, properties: dict, feature_id=None, holes=()) -> dict:
    ring = [list(reversed(lat_lon(x, y))) for x, y in points_m]
    rings = [ring + [ring[0]]] + [[list(reversed(lat_lon(x, y))) for x, y in h] for h in holes]
    feature = {"type": "Feature", "properties": properties, "geometry": {"type": "Polygon", "coordinates": rings}}
    if feature_id is not None:
        feature["id"] = feature_id
    return feature


def feature_collection(*features: dict) -> str:
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def fence_plan(polygons: list[tuple[bool, list[tuple[float, float]]]] = (),
               circles: list[tuple[bool, tuple[float, float], float]] = ()) -> str:
    """A .plan (as QGroundControl saves one) whose geoFence has these (inclusion, points in metres) polygons and
    (inclusion, centre in metres, radius) circles."""
    fence = {"version": 2,
             "polygons": [{"inclusion": inc, "polygon": [list(lat_lon(x, y)) for x, y in pts], "version": 1}
                          for inc, pts in polygons],
             "circles": [{"circle": {"center": list(lat_lon(*c)), "radius": r}, "inclusion": inc, "version": 1}
                         for inc, c, r in circles]}
    return json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                       "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15,
                                   "hoverSpeed": 5, "plannedHomePosition": list(ORIGIN), "items": []},
                       "geoFence": fence, "rallyPoints": {"version": 2, "points": []}})
