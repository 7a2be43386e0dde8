"""The geoFence of a .plan: read as QGroundControl writes it, written from a map's full-height zones, read
back by `show`, `--plan-in` and MAVSDK."""

from __future__ import annotations

import json

import numpy as np
import pytest
from shapely.geometry import Polygon

from arrt_mav.cli import main
from arrt_mav.frames import geodetic_to_enu
from arrt_mav.geofence import map_fence_zones, map_geofence, merged_geofence, parse_geofence
from arrt_mav.world import Box, Origin, Prism, World
from import_files import ORIGIN, fence_plan, rectangle

HOME = Origin(*ORIGIN)


def test_qgc_layout_is_read_and_old_versions_are_ignored_as_qgc_does():
    fence = json.loads(fence_plan(polygons=[(True, rectangle(0, 0, 50, 50))], circles=[(False, (10, 10), 5.0)]))
    zones, problems = parse_geofence(fence["geoFence"], "x.plan")
    assert problems == [] and [(z.where, z.inclusion, z.is_circle) for z in zones] == [
        ("geoFence.polygons[0]", True, False), ("geoFence.circles[0]", False, True)]
    assert zones[1].radius_m == 5.0
    assert parse_geofence({"version": 1, "polygons": "anything"}, "x") == ([], [])
    assert parse_geofence(None, "x") == ([], [])


def test_every_bad_zone_is_named():
    section = {"version": 2, "polygons": [{"inclusion": 1, "polygon": []}, {"inclusion": True, "polygon": [[1, 2]] * 3},
                                          {"inclusion": False, "polygon": [[91, 0], [0, 0], [0, 1]]}],
               "circles": [{"inclusion": True, "circle": {"center": [47, 8], "radius": 0}}, "x"]}
    zones, problems = parse_geofence(section, "x.plan")
    assert [z.where for z in zones] == ["geoFence.polygons[1]"]  # three equal vertices parse; the import refuses them
    assert [p.split(":")[0] for p in problems] == ["geoFence.polygons[0].inclusion", "geoFence.polygons[2].polygon[0]",
                                                  "geoFence.circles[0].circle.radius", "geoFence.circles[1]"]


def _world() -> World:
    lo, hi = (-10.0, -10.0, 0.0), (110.0, 110.0, 40.0)
    return World(lo, hi, boxes=(Box("wall", (0, 0, 0), (10, 10, 40)), Box("low", (20, 0, 0), (30, 10, 12))),
                 prisms=(Prism("zone", ((50, 50), (60, 50), (55, 60)), (), 0, 40),
                         Prism("roof", ((70, 70), (80, 70), (80, 80)), (), 0, 15),
                         Prism("outside", ((-20, -20), (120, -20), (120, 120), (-20, 120)),
                               (((0, 90), (100, 90), (100, 100), (0, 100))[::-1],), 0, 40)))


def test_only_full_height_zones_become_fence_zones():
    exclusions, inclusions = map_fence_zones(_world())
    assert [Polygon(e).area for e in exclusions] == [100.0, 50.0]  # the wall and the zone; never the low ones
    assert len(inclusions) == 1 and Polygon(inclusions[0]).area == 1000.0


def test_fence_zones_land_where_the_map_has_them():
    fence = map_geofence(_world(), HOME, bounds_inclusion=True)
    assert fence["version"] == 2 and fence["circles"] == []
    assert [p["inclusion"] for p in fence["polygons"]] == [False, False, True, True]
    assert all(p["version"] == 1 for p in fence["polygons"])
    wall = np.array(fence["polygons"][0]["polygon"])
    xy = geodetic_to_enu(wall[:, 0], wall[:, 1], 0.0, HOME)[:, :2]
    assert xy == pytest.approx(np.array([(0, 0), (10, 0), (10, 10), (0, 10)]), abs=0.01)  # 1e-7 degrees


def test_merging_keeps_a_drawn_fence_and_adds_nothing_twice():
    ours = map_geofence(_world(), HOME)
    drawn = {"version": 2, "polygons": [ours["polygons"][0]], "circles": [{"inclusion": True, "version": 1,
                                                                           "circle": {"center": [47, 8], "radius": 9}}]}
    merged = merged_geofence(drawn, ours)
    assert merged["polygons"] == ours["polygons"] and merged["circles"] == drawn["circles"]


FENCED = """name: fenced
origin: {lat: 47.3977419, lon: 8.5455938, alt: 488.0}
bounds: {min: [0, 0, 0], max: [60, 40, 20]}
obstacles:
  - {name: no-fly, min: [25, 0, 0], max: [35, 25, 20]}
  - {name: shed, min: [5, 30, 0], max: [10, 35, 4]}
vehicles:
  - {id: uav1, start: [5, 5, 0], goal: [55, 5, 10]}
planner: {population: 8, iterations: 10}
"""


def test_plan_out_writes_the_maps_fence_and_show_and_mavsdk_read_it(tmp_path, capsys, mavsdk_importer):
    (tmp_path / "m.yaml").write_text(FENCED)
    target = tmp_path / "out.plan"
    assert main(["plan", str(tmp_path / "m.yaml"), "--plan-out", str(target)]) == 0
    document = json.loads(target.read_text())
    polygons = document["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polygons] == [False]  # the full-height box; the shed is flown over
    corners = np.array(polygons[0]["polygon"])
    xy = geodetic_to_enu(corners[:, 0], corners[:, 1], 0.0, HOME)[:, :2]
    assert Polygon(xy).hausdorff_distance(Polygon(rectangle(25, 0, 35, 25))) < 0.02
    capsys.readouterr()
    assert main(["show", str(target)]) == 0
    shown = capsys.readouterr().out
    assert "geoFence: 1 zone (1 exclusion, 0 inclusion)" in shown and "geoFence.polygons[0]: exclusion polygon" in shown
    imported = mavsdk_importer["px4"].import_qgroundcontrol_mission(str(target))
    assert len(imported.geofence_items) == 4  # MAVSDK: one MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION per vertex
    assert {item.command for item in imported.geofence_items} == {5002}


def test_a_plan_with_a_broken_fence_is_refused_by_show_naming_every_zone(tmp_path, capsys):
    document = json.loads(fence_plan(polygons=[(False, rectangle(0, 0, 5, 5))], circles=[(True, (0, 0), 5.0)]))
    document["mission"]["items"] = [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 47.3978, 8.5456, 10]}]
    document["geoFence"]["polygons"][0]["inclusion"] = "yes"
    document["geoFence"]["circles"][0]["circle"]["radius"] = -1
    (tmp_path / "x.plan").write_text(json.dumps(document))
    assert main(["show", str(tmp_path / "x.plan")]) == 2
    err = capsys.readouterr().err
    assert "2 items of its geoFence cannot be read" in err and "polygons[0].inclusion" in err and "circles[0]" in err
