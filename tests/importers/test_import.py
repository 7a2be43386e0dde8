"""`arrt-mav import`: OSM, GeoJSON, QGC geoFence and KML files the tests write, into map files of prisms."""

from __future__ import annotations

import json
import math

import pytest
from shapely.geometry import Point, Polygon

from arrt_mav.cli import main
from arrt_mav.importers.heights import HeightRule, osm_heights, parse_length_m
from arrt_mav.safe_yaml import load_yaml_file
from import_files import ORIGIN_ARG, OsmWriter, feature_collection, fence_plan, geojson_polygon, rectangle

TOLERANCE_M = 0.02  # OSM stores 1e-7 degrees (1.1 cm); pymap3d there and back; the map file's millimetres


def run_import(tmp_path, capsys, *args: str) -> tuple[int, str, str]:
    code = main(["import", *args])
    out, err = capsys.readouterr()
    return code, out, err


def imported(tmp_path, capsys, source: str, text: str, *extra: str) -> tuple[dict, str, str]:
    (tmp_path / source).write_text(text)
    code, out, err = run_import(tmp_path, capsys, str(tmp_path / source), "--out", str(tmp_path / "map.yaml"),
                                "--origin", ORIGIN_ARG, *extra)
    assert code == 0, err
    return load_yaml_file(tmp_path / "map.yaml"), out, (tmp_path / "map.yaml").read_text()


def by_name(document: dict) -> dict[str, dict]:
    return {o["name"]: o for o in document["obstacles"]}


def same_ring(ring, expected) -> bool:
    """The same polygon up to the start vertex and the orientation."""
    return Polygon(ring).hausdorff_distance(Polygon(expected)) < TOLERANCE_M and len(ring) == len(expected)


@pytest.mark.parametrize("text, metres", [("12", 12.0), ("12.5 m", 12.5), ("12,5", 12.5), ("40'", 12.192),
                                          ("40 ft", 12.192), ("12'6\"", 3.81), ("tall", None), ("-3", None),
                                          ("nan", None), ("5000", None)])
def test_osm_lengths(text, metres):
    value = parse_length_m(text)
    assert (value is None) == (metres is None)
    if metres is not None:
        assert value == pytest.approx(metres)


def test_height_rules_follow_simple_3d_buildings():
    rule = HeightRule(level_height_m=3.0, default_height_m=10.0)
    assert (osm_heights({"height": "20", "min_height": "5"}, rule).z_min_m,
            osm_heights({"height": "20", "min_height": "5"}, rule).z_max_m) == (5.0, 20.0)
    levels = osm_heights({"building:levels": "4", "roof:levels": "1", "building:min_level": "1"}, rule)
    assert (levels.z_min_m, levels.z_max_m, levels.source) == (3.0, 15.0, "levels")
    default = osm_heights({"building": "yes"}, rule)
    assert default.defaulted and default.z_max_m == 10.0
    unreadable = osm_heights({"height": "tall", "building:levels": "2"}, rule)
    assert unreadable.source == "levels" and "height='tall' unreadable" in unreadable.note
    assert isinstance(osm_heights({"height": "5", "min_height": "8"}, rule), str)
    assert HeightRule.from_levels(3, 4.0).default_height_m == 12.0


def test_osm_buildings_parts_courtyards_and_what_is_skipped(tmp_path, capsys):
    osm = OsmWriter()
    # a rotated rectangle with a height, an L with levels, one with no height at all
    rotated = [(20, 0), (30, 10), (25, 15), (15, 5)]
    osm.way(rotated, {"building": "yes", "height": "40 ft"}, way_id=1)
    osm.way([(40, 0), (60, 0), (60, 8), (48, 8), (48, 20), (40, 20)], {"building": "house", "building:levels": "3"},
            way_id=2)
    osm.way(rectangle(70, 0, 80, 10), {"building": "yes"}, way_id=3)
    # an outline with two parts of different heights inside it: the parts are the obstacles
    osm.way(rectangle(0, 40, 30, 60), {"building": "yes", "height": "30"}, way_id=4)
    osm.way(rectangle(0, 40, 30, 50), {"building:part": "yes", "height": "8"}, way_id=5)
    osm.way(rectangle(10, 50, 20, 60), {"building:part": "yes", "height": "45", "min_height": "8"}, way_id=6)
    # a courtyard building: a multipolygon relation, its outer and inner ways untagged
    outer = osm.way(rectangle(40, 40, 70, 70), way_id=7)
    inner = osm.way(rectangle(50, 50, 60, 60), way_id=8)
    osm.multipolygon(outer, [inner], {"building": "yes", "height": "12"}, relation_id=900)
    # skipped, each by id: an unclosed way, a point, building=no; repaired: a bow-tie
    osm.way([(90, 0), (100, 0), (100, 10)], {"building": "yes"}, closed=False, way_id=9)
    osm.node(95, 30, {"building": "yes"})
    osm.way(rectangle(110, 0, 120, 10), {"building": "no"}, way_id=10)
    osm.way([(90, 40), (100, 50), (100, 40), (90, 50)], {"building": "yes", "height": "6"}, way_id=11)
    document, out, text = imported(tmp_path, capsys, "town.osm", osm.text())

    prisms = by_name(document)
    assert same_ring(prisms["way/1"]["polygon"], rotated) and prisms["way/1"]["z_max_m"] == pytest.approx(12.192)
    assert prisms["way/2"]["z_max_m"] == 9 and len(prisms["way/2"]["polygon"]) == 6
    assert prisms["way/3"]["z_max_m"] == 10 and "way/3" in out and "1 heights defaulted to 10 m" in out
    assert "default height" in next(line for line in text.splitlines() if '"way/3"' in line)
    assert "way/4" not in prisms and "1 building outline replaced by the building:parts" in out
    assert (prisms["way/5"]["z_min_m"], prisms["way/5"]["z_max_m"]) == (0, 8)
    assert (prisms["way/6"]["z_min_m"], prisms["way/6"]["z_max_m"]) == (8, 45)
    courtyard = prisms["relation/900"]
    assert same_ring(courtyard["polygon"], rectangle(40, 40, 70, 70))
    assert len(courtyard["holes"]) == 1 and same_ring(courtyard["holes"][0], rectangle(50, 50, 60, 60))
    assert Polygon(courtyard["polygon"]).exterior.is_ccw and not Polygon(courtyard["holes"][0]).exterior.is_ccw
    # the bow-tie: repaired into its two triangles, said by id
    assert {"way/11#1", "way/11#2"} <= set(prisms) and "repaired" in out and "way/11" in out
    assert sum(Polygon(prisms[n]["polygon"]).area for n in ("way/11#1", "way/11#2")) == pytest.approx(50, abs=0.2)
    for reason, source_id in (("not closed", "way/9"), ("mapped as a point", "node/"), ("building=no", "way/10")):
        line = next(line for line in out.splitlines() if reason in line)
        assert source_id in line and line.startswith("skipped 1")
        assert source_id in text  # and listed in the map file
    assert "© OpenStreetMap contributors" in out and "© OpenStreetMap contributors" in text
    # bounds: the data's extent plus the margin, up to the tallest plus the margin
    assert document["bounds"]["max"][2] == 45 + 20
    assert document["bounds"]["min"][:2] == pytest.approx([-20, -20], abs=TOLERANCE_M)


def test_the_example_vehicle_is_in_free_space(tmp_path, capsys):
    osm = OsmWriter()
    osm.way(rectangle(0, 0, 10, 10), {"building": "yes", "height": "10"}, way_id=1)
    document, _, _ = imported(tmp_path, capsys, "a.osm", osm.text())
    vehicle = document["vehicles"][0]
    for end in (vehicle["start"], vehicle["goal"]):
        assert Polygon(document["obstacles"][0]["polygon"]).distance(Point(end[:2])) >= 2.0 - 1e-9
    assert vehicle["start"][2] == 0 and vehicle["goal"][2] == 15  # 20 m, or half the map's height (30 m) if lower


def test_geojson_polygons_multipolygons_and_properties(tmp_path, capsys):
    square = rectangle(0, 0, 10, 10)
    multi = geojson_polygon(rectangle(20, 0, 30, 10), {"building:levels": 2})
    second = geojson_polygon(rectangle(40, 0, 50, 10), {})
    multi["geometry"] = {"type": "MultiPolygon", "coordinates": [multi["geometry"]["coordinates"],
                                                                 second["geometry"]["coordinates"]]}
    text = feature_collection(
        geojson_polygon(square, {"height": 25, "min_height": "5"}, feature_id="tower"),
        {**multi, "properties": {"name": "twins", "levels": 2}},
        geojson_polygon(rectangle(60, 0, 70, 10), {}),
        {"type": "Feature", "properties": {"name": "mast"}, "geometry": {"type": "Point", "coordinates": [8.5, 47.4]}},
    )
    document, out, _ = imported(tmp_path, capsys, "b.geojson", text, "--default-levels", "4", "--level-height", "2.5")
    prisms = by_name(document)
    assert (prisms["tower"]["z_min_m"], prisms["tower"]["z_max_m"]) == (5, 25)
    assert prisms["twins#1"]["z_max_m"] == 5 and prisms["twins#2"]["z_max_m"] == 5
    assert prisms["features[2]"]["z_max_m"] == 10  # 4 levels x 2.5 m
    assert "skipped 1, a 'Point' geometry" in out and "mast" in out


def test_a_geofence_becomes_obstacles_and_a_boundary(tmp_path, capsys):
    inclusion = [(0, 0), (200, 0), (200, 150), (0, 150)]
    exclusion = rectangle(50, 50, 80, 80)
    text = fence_plan(polygons=[(True, inclusion), (False, exclusion)], circles=[(False, (150, 100), 20.0)])
    document, out, _ = imported(tmp_path, capsys, "fence.plan", text)
    lo, hi = document["bounds"]["min"], document["bounds"]["max"]
    assert lo == pytest.approx([-20, -20, 0], abs=TOLERANCE_M) and hi[:2] == pytest.approx([220, 170], abs=TOLERANCE_M)
    assert hi[2] == 120  # no heights anywhere: the default ceiling
    prisms = by_name(document)
    for zone in prisms.values():  # every fence zone holds at every height
        assert (zone["z_min_m"], zone["z_max_m"]) == (lo[2], hi[2])
    assert same_ring(prisms["geoFence.polygons[1]"]["polygon"], exclusion)
    circle = Polygon(prisms["geoFence.circles[0]"]["polygon"])
    assert circle.contains(Point(150, 100).buffer(20.0, 256))  # circumscribed: no airspace of the circle given away
    assert circle.area < math.pi * 20.0 ** 2 * 1.01
    outside = prisms["outside-fence#1"]
    assert same_ring(outside["polygon"], rectangle(lo[0], lo[1], hi[0], hi[1]))
    assert len(outside["holes"]) == 1 and same_ring(outside["holes"][0], inclusion)
    assert "2 exclusions, 1 inclusion" in out


def test_an_inclusion_circle_is_inscribed(tmp_path, capsys):
    document, _, _ = imported(tmp_path, capsys, "c.plan", fence_plan(circles=[(True, (0, 0), 100.0)]))
    hole = Polygon(by_name(document)["outside-fence#1"]["holes"][0])
    assert Point(0, 0).buffer(100.0, 256).contains(hole) and hole.area > math.pi * 100 ** 2 * 0.99


def test_kml_polygons_with_heights(tmp_path, capsys):
    from import_files import lat_lon

    def coords(points):
        ring = points + points[:1]
        return " ".join(f"{lat_lon(x, y)[1]:.9f},{lat_lon(x, y)[0]:.9f},25" for x, y in ring)

    text = ('<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document><Folder>'
            '<Placemark><name>hall</name><ExtendedData><Data name="height"><value>14</value></Data></ExtendedData>'
            f'<Polygon><outerBoundaryIs><LinearRing><coordinates>{coords(rectangle(0, 0, 10, 10))}</coordinates>'
            '</LinearRing></outerBoundaryIs></Polygon></Placemark>'
            '<Placemark><name>block</name><Polygon><extrude>1</extrude><altitudeMode>relativeToGround</altitudeMode>'
            f'<outerBoundaryIs><LinearRing><coordinates>{coords(rectangle(20, 0, 30, 10))}</coordinates></LinearRing>'
            '</outerBoundaryIs></Polygon></Placemark>'
            '<Placemark><name>pin</name><Point><coordinates>8.5,47.4,0</coordinates></Point></Placemark>'
            '</Folder></Document></kml>')
    document, out, _ = imported(tmp_path, capsys, "d.kml", text)
    prisms = by_name(document)
    assert prisms["hall"]["z_max_m"] == 14 and prisms["block"]["z_max_m"] == 25
    assert same_ring(prisms["block"]["polygon"], rectangle(20, 0, 30, 10))
    assert "pin" in out


def test_sources_together_and_the_map_file_is_deterministic(tmp_path, capsys):
    osm = OsmWriter()
    osm.way(rectangle(0, 0, 10, 10), {"building": "yes", "height": "10"}, way_id=1)
    (tmp_path / "a.osm").write_text(osm.text())
    (tmp_path / "f.plan").write_text(fence_plan(polygons=[(False, rectangle(30, 30, 40, 40))]))
    texts = []
    for _ in range(2):
        code, out, err = run_import(tmp_path, capsys, str(tmp_path / "a.osm"), str(tmp_path / "f.plan"),
                                    "--out", str(tmp_path / "m.yaml"))
        assert code == 0, err
        texts.append((tmp_path / "m.yaml").read_text())
    assert texts[0] == texts[1]
    document = load_yaml_file(tmp_path / "m.yaml")
    assert {o["name"] for o in document["obstacles"]} == {"way/1", "geoFence.polygons[0]"}
    assert "the data's south-west corner" in out and document["name"] == "m"


@pytest.mark.parametrize("args, fragment", [
    (["--bounds", "0,0,0,10,10"], "--bounds: expected XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX"),
    (["--bounds", "0,0,0,-10,10,10"], "--bounds: each minimum below its maximum"),
    (["--origin", "91,8,0"], "--origin"),
    (["--origin", "north"], "--origin: expected LAT,LON[,ALT]"),
    (["--default-height", "-1"], "--default-height: must be within (0, 1000]"),
    (["--default-height", "5", "--default-levels", "2"], "not allowed with argument"),
    (["--level-height", "0"], "--level-height"),
    (["--margin", "1e9"], "--margin"),
])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, args, fragment):
    (tmp_path / "a.geojson").write_text(feature_collection(geojson_polygon(rectangle(0, 0, 5, 5), {})))
    try:
        code = main(["import", str(tmp_path / "a.geojson"), "--out", str(tmp_path / "m.yaml"), *args])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and fragment in err, err
    assert not (tmp_path / "m.yaml").exists()


def test_the_out_file_is_never_a_source(tmp_path, capsys):
    source = tmp_path / "a.geojson"
    source.write_text(feature_collection(geojson_polygon(rectangle(0, 0, 5, 5), {})))
    code, _, err = run_import(tmp_path, capsys, str(source), "--out", str(tmp_path / "a.yaml"))
    assert code == 0
    code, _, err = run_import(tmp_path, capsys, str(tmp_path / "a.yaml"), "--out", str(tmp_path / "a.yaml"))
    assert code == 2 and "--out" in err and json.loads(source.read_text())  # nothing lost


def test_the_imported_map_loads_and_shows(tmp_path, capsys):
    from arrt_mav.world import load_mission

    osm = OsmWriter()
    outer = osm.way(rectangle(40, 40, 70, 70), way_id=7)
    inner = osm.way(rectangle(50, 50, 60, 60), way_id=8)
    osm.multipolygon(outer, [inner], {"building": "yes", "height": "12"}, relation_id=900)
    osm.way([(90, 40), (100, 50), (100, 40), (90, 50)], {"building": "yes"}, way_id=11)
    (tmp_path / "a.osm").write_text(osm.text())
    (tmp_path / "f.plan").write_text(fence_plan(polygons=[(True, rectangle(0, 0, 120, 100)),
                                                          (False, rectangle(10, 10, 20, 20))]))
    code, _, err = run_import(tmp_path, capsys, str(tmp_path / "a.osm"), str(tmp_path / "f.plan"),
                              "--out", str(tmp_path / "m.yaml"), "--origin", ORIGIN_ARG)
    assert code == 0, err
    mission = load_mission(tmp_path / "m.yaml")
    prisms = {p.name: p for p in mission.world.prisms}
    assert set(prisms) == {"relation/900", "way/11#1", "way/11#2", "geoFence.polygons[1]", "outside-fence#1"}
    assert len(prisms["relation/900"].holes_m) == 1 and prisms["relation/900"].z_max_m == 12
    vehicle = mission.vehicles[0]
    assert not mission.world.boxes_containing(vehicle.start_m) and not mission.world.boxes_containing(vehicle.goal_m)
    assert main(["show", str(tmp_path / "m.yaml")]) == 0
    shown = capsys.readouterr().out
    assert "0 boxes and 5 prisms" in shown
