"""Prism obstacles in the world model: reading, validation errors, orientation, show and round trip."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from arrt_mav.prism_geometry import signed_area_m2
from arrt_mav.report import mission_summary_lines
from arrt_mav.world import MissionError, Prism, load_mission, parse_mission, self_contained_document

HEADER = """name: prisms
bounds: {min: [0, 0, 0], max: [100, 100, 40]}
vehicles: [{id: u1, start: [1, 1, 1], goal: [95, 95, 10]}]
"""
COURT = """  - name: court
    polygon: [[20, 20], [20, 60], [60, 60], [60, 20], [20, 20]]
    holes: [[[30, 30], [50, 30], [50, 50], [30, 50]]]
    z_min_m: 0
    z_max_m: 25
"""


def write(tmp_path: Path, obstacles: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(HEADER + "obstacles:\n" + obstacles)
    return path


def test_a_prism_is_read_with_normalised_orientation_beside_a_box(tmp_path):
    mission = load_mission(write(tmp_path, "  - {name: b1, min: [5, 5, 0], max: [10, 10, 10]}\n" + COURT))
    world = mission.world
    assert [b.name for b in world.boxes] == ["b1"]
    (court,) = world.prisms
    # written clockwise and closed: read counter-clockwise, first vertex kept, closing copy dropped
    assert court.polygon_m == ((20.0, 20.0), (60.0, 20.0), (60.0, 60.0), (20.0, 60.0))
    assert signed_area_m2(court.polygon_m) > 0 and signed_area_m2(court.holes_m[0]) < 0
    assert (court.z_min_m, court.z_max_m) == (0.0, 25.0)
    assert court.bbox_min_m == (20.0, 20.0, 0.0) and court.bbox_max_m == (60.0, 60.0, 25.0)
    assert [o.name for o in world.obstacles] == ["b1", "court"]


def test_prism_containment_is_closed_and_respects_holes_and_clearance(tmp_path):
    world = load_mission(write(tmp_path, COURT)).world
    assert world.boxes_containing(np.array([20.0, 40.0, 25.0]))  # on the wall and the roof: closed
    assert not world.boxes_containing(np.array([40.0, 40.0, 5.0]))  # in the courtyard
    assert not world.boxes_containing(np.array([19.5, 40.0, 5.0]))
    inflated = world.with_clearance(1.0)
    assert inflated.boxes_containing(np.array([19.5, 40.0, 5.0]))
    assert inflated.boxes_containing(np.array([40.0, 40.0, 25.9]))  is not None
    assert inflated.boxes_containing(np.array([31.0, 40.0, 5.0]))  # the hole shrinks by the clearance
    assert not inflated.boxes_containing(np.array([32.0, 40.0, 5.0]))
    # mitred: a convex corner reaches (19, 19), exactly r out along both walls
    assert inflated.boxes_containing(np.array([19.0, 19.0, 5.0]))
    assert not inflated.boxes_containing(np.array([18.999, 19.0, 5.0]))


def test_round_trip_of_the_self_contained_document(tmp_path):
    mission = load_mission(write(tmp_path, "  - {name: b1, min: [5, 5, 0], max: [10, 10, 10]}\n" + COURT))
    document = self_contained_document(mission)
    text = yaml.safe_dump(document)
    again = parse_mission(yaml.safe_load(text), "copy", tmp_path)
    assert again.world == mission.world


def test_obstacle_file_with_prisms_and_show(tmp_path):
    (tmp_path / "obs.yaml").write_text("prisms:\n" + COURT.replace("  - ", "  - ", 1))
    path = tmp_path / "m.yaml"
    path.write_text(HEADER + "obstacles: obs.yaml\n")
    mission = load_mission(path)
    assert [p.name for p in mission.world.prisms] == ["court"]
    lines = "\n".join(mission_summary_lines(mission))
    assert "0 boxes and 1 prism" in lines
    assert "court        prism of 4 vertices, 1 hole, 1200 m², z 0..25 m, within x 20..60, y 20..60 m" in lines


L_SHAPE = "[[0, 0], [10, 0], [10, 4], [4, 4], [4, 10], [0, 10]]"


@pytest.mark.parametrize(
    "entry, message",
    [
        ("{name: p, polygon: [[0, 0], [1, 1], [1, 0], [0, 1]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon: crosses or touches itself near \[0\.5, 0\.5\]"),
        ("{name: p, polygon: [[0, 0], [1, 1]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon: needs at least 3 distinct vertices \[x, y\], got 2"),
        ("{name: p, polygon: [[0, 0], [1, 1], [1, 1], [0, 0]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon: needs at least 3 distinct vertices"),
        ("{name: p, polygon: [[0, 0], [1, 1], [2, 2]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon: encloses no area"),
        (f"{{name: p, polygon: {L_SHAPE}, holes: [[[6, 6], [8, 6], [8, 8]]], z_min_m: 0, z_max_m: 5}}",
         r"obstacles\[0\]\.holes\[0\]: is not inside the outer ring"),
        (f"{{name: p, polygon: {L_SHAPE}, holes: [[[1, 1], [3, 1], [3, 3]], [[2, 1], [3, 2], [2, 3]]], z_min_m: 0, z_max_m: 5}}",
         r"obstacles\[0\]\.holes: the holes overlap or touch"),
        (f"{{name: p, polygon: {L_SHAPE}, z_min_m: 5, z_max_m: 5}}", r"obstacles\[0\]\.z_min_m: 5 must be below z_max_m = 5"),
        (f"{{name: p, polygon: {L_SHAPE}, z_min_m: 0, z_max_m: .nan}}", r"obstacles\[0\]\.z_max_m: must be finite"),
        ("{name: p, polygon: [[0, 0], [1, .inf], [1, 0]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon\[1\]\[1\]: must be finite"),
        ("{name: p, polygon: [[0, 0], [1, 1, 2], [1, 0]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon\[1\]: expected \[x, y\]"),
        ("{name: p, polygon: [[0, 0], [1e9, 1], [1, 0]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]\.polygon\[1\]\[0\]: 1e\+09 is beyond the limit"),
        (f"{{name: p, polygon: {L_SHAPE}, z_max_m: 5}}", r"obstacles\[0\]\.z_min_m: missing"),
        (f"{{name: p, polygon: {L_SHAPE}, z_min: 0, z_max_m: 5}}",
         r"obstacles\[0\]\.z_min: unknown key \(did you mean 'z_min_m'\?\)"),
        ("{name: p, polygon: [[200, 200], [210, 200], [210, 210]], z_min_m: 0, z_max_m: 5}",
         r"obstacles\[0\]: prism 'p' .* lies entirely outside the map bounds"),
    ],
)
def test_bad_prisms_are_refused_with_one_line_naming_file_and_field(tmp_path, entry, message):
    with pytest.raises(MissionError, match=message) as err:
        load_mission(write(tmp_path, f"  - {entry}\n"))
    assert str(err.value).startswith(str(tmp_path / "m.yaml")) and "\n" not in str(err.value)


def test_bad_prism_in_an_obstacle_file_names_that_file_and_the_prisms_list(tmp_path):
    (tmp_path / "obs.yaml").write_text("prisms:\n  - {name: p, polygon: [[0, 0], [1, 1]], z_min_m: 0, z_max_m: 5}\n")
    path = tmp_path / "m.yaml"
    path.write_text(HEADER + "obstacles: obs.yaml\n")
    with pytest.raises(MissionError, match=r"obs\.yaml: prisms\[0\]\.polygon: needs at least 3"):
        load_mission(path)


def test_the_cli_exits_2_on_a_bad_prism(tmp_path, capsys):
    from arrt_mav.cli import main

    path = write(tmp_path, "  - {name: p, polygon: [[0, 0], [1, 1], [1, 0], [0, 1]], z_min_m: 0, z_max_m: 5}\n")
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "obstacles[0].polygon: crosses or touches itself" in err


def test_a_start_inside_a_prism_is_refused(tmp_path):
    data = yaml.safe_load(HEADER + "obstacles:\n" + COURT)
    data["vehicles"][0]["start"] = [25, 40, 3]
    with pytest.raises(MissionError, match=r"vehicles\[0\]\.start: \[25.0, 40.0, 3.0\] is inside obstacle 'court'"):
        parse_mission(data, "m.yaml", tmp_path)
    data["vehicles"][0]["start"] = [40, 40, 3]  # the courtyard is free
    assert isinstance(parse_mission(data, "m.yaml", tmp_path).world.prisms[0], Prism)
