"""Missions drawn in QGroundControl: `show` reads QGC's item shapes, `plan --plan-in` plans the legs between
the drawn positions and keeps every other item in order. The fixtures under tests/fixtures/qgc/ are written
for these tests in the shapes QGC's own test plans use (terrain-calculated null altitudes, a terrain frame,
a complex survey, DO_ commands, AMSL and relative altitudes)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from arrt_mav.cli import main
from arrt_mav.collision import path_collision_free
from arrt_mav.mission import items_to_stations, read_plan
from arrt_mav.qgc_plan import read_drawn_plan
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "qgc"
SHAPES = FIXTURES / "qgc-shapes.plan"
DRAWN = FIXTURES / "drawn-paper-small.plan"
SMALL = str(ROOT / "missions/paper-small.yaml")


def test_show_lists_every_item_with_command_frame_and_position(capsys):
    assert main(["show", str(SHAPES)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 + 10 + 1 and lines[-1] == "geoFence: none"
    assert lines[1].split()[:4] == ["1", "TAKEOFF", "frame", "3"] and "30.00 m above home" in lines[1]
    assert "DO_CHANGE_SPEED" in lines[3] and "params 1, 10, -1, 0" in lines[3]
    assert "159.50 m AMSL" in lines[4]
    assert lines[6].split()[:4] == ["6", "WAYPOINT", "frame", "0"] and "calculated above terrain" in lines[6]
    assert "40.00 m above terrain" in lines[8]
    assert "ComplexItem survey" in lines[9] and lines[10].split()[1] == "LAND"


def _without(numbers: set[int], tmp_path: Path) -> Path:
    document = json.loads(SHAPES.read_text())
    document["mission"]["items"] = [e for i, e in enumerate(document["mission"]["items"], 1) if i not in numbers]
    path = tmp_path / "cut.plan"
    path.write_text(json.dumps(document))
    return path


@pytest.mark.parametrize(
    "drop, fragment",
    [
        (set(), "item 6 (WAYPOINT): altitude calculated above terrain by QGC (null in the file)"),
        ({6}, "item 7 (WAYPOINT): terrain frame"),  # item 8 of the file, 7th once item 6 is gone
        ({6, 8}, "item 7 (ComplexItem survey): complex item 'survey': QGC expands it only when uploading"),
    ],
)
def test_items_the_map_cannot_place_are_refused_with_number_and_reason(tmp_path, capsys, drop, fragment):
    path = _without(drop, tmp_path) if drop else SHAPES
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1


def test_do_jump_is_refused(tmp_path, capsys):
    document = json.loads(DRAWN.read_text())
    document["mission"]["items"].insert(3, {"autoContinue": True, "command": 177, "doJumpId": 0, "frame": 2,
                                            "params": [2, 1, 0, 0, 0, 0, 0], "type": "SimpleItem"})
    path = tmp_path / "jump.plan"
    path.write_text(json.dumps(document))
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(path)]) == 2
    assert "item 4 (DO_JUMP): DO_JUMP: its target would move" in capsys.readouterr().err


@pytest.mark.parametrize("index, value, fragment", [(4, 95.0, "latitude 95"), (5, -400.0, "longitude -400")])
def test_a_position_off_the_globe_is_refused_with_its_item_number(tmp_path, capsys, index, value, fragment):
    document = json.loads(DRAWN.read_text())
    positional = [n for n, e in enumerate(document["mission"]["items"], 1) if e.get("command") == 16]
    number = positional[0]
    document["mission"]["items"][number - 1]["params"][index] = value
    path = tmp_path / "off.plan"
    path.write_text(json.dumps(document))
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"item {number} (mission.items[{number - 1}].params): {fragment}" in err and len(err.splitlines()) == 1, err
    assert main(["show", str(path)]) == 2  # show reads the plan through the same checks
    assert capsys.readouterr().err.strip().endswith(err.split(": ", 1)[1])


def test_several_vehicles_need_one_named(capsys):
    assert main(["plan", SMALL, "--plan-in", str(DRAWN)]) == 2
    assert "name the one that flies it with one --vehicle" in capsys.readouterr().err


def test_drawn_mission_is_planned_in_order_and_flies_clear(tmp_path, capsys, mavsdk_importer):
    target = tmp_path / "planned.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(DRAWN), "--plan-out", str(target), "--json"]) == 0
    vehicle = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert vehicle["status"] == "ok" and vehicle["takeoff_climb_m"] == pytest.approx(20.0, abs=1e-6)

    drawn, planned = read_drawn_plan(DRAWN), read_drawn_plan(target)
    kept = [item.raw for item in planned.items if item.command != 16 or item.frame == 0]  # new waypoints are frame 3
    originals = [item.raw for item in drawn.items if item.command != 16 or item.frame == 0]
    strip = lambda e: {k: v for k, v in e.items() if k != "doJumpId"}  # noqa: E731
    # every drawn item but the takeoff is there unchanged and in order; the takeoff moved above the start
    assert [strip(e) for e in kept[1:]] == [strip(e) for e in originals[1:]]
    assert planned.items[0].command == 22 and planned.items[0].params[6] == 20.0
    assert len(planned.items) > len(drawn.items)  # the detour around b2 added waypoints
    assert [item.raw["doJumpId"] for item in planned.items] == list(range(1, len(planned.items) + 1))

    # what the autopilot flies: the strict reader and MAVSDK's importer agree, and every leg is clear
    items, home = read_plan(target)
    imported = mavsdk_importer["px4"].import_qgroundcontrol_mission(str(target)).mission_items
    assert [i.command for i in imported] == [i.command for i in items]
    mission = load_mission(SMALL)
    flown = np.vstack([[0.0, 0.0, 0.0], items_to_stations(items, home)])
    assert flown[-1] == pytest.approx([2, 48, 0], abs=0.02) and flown[-2][2] == pytest.approx(15, abs=0.01)
    edge = replace(mission.world, bounds_min_m=(-0.05,) * 3, bounds_max_m=(50.05,) * 3)
    assert path_collision_free(edge, flown)


def test_plan_in_keeps_the_drawn_firmware_unless_asked_and_adds_a_fence(tmp_path):
    target = tmp_path / "out.plan"
    args = ["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(DRAWN), "--plan-out", str(target), "--iterations", "5"]
    assert main(args) == 0
    assert json.loads(target.read_text())["mission"]["firmwareType"] == 12  # the drawn plan's
    assert main(args + ["--firmware", "ardupilot", "--fence"]) == 0
    document = json.loads(target.read_text())
    assert document["mission"]["firmwareType"] == 3 and document["mission"]["vehicleType"] == 2
    assert [p["inclusion"] for p in document["geoFence"]["polygons"]] == [True]
