"""Every item layout QGroundControl writes or still loads, read by `show` and `plan --plan-in`, and every
refused item named. The older layouts are made here from tests/fixtures/qgc/drawn-paper-small.plan the way
QGC's loaders read them (MissionItem::load: `params` of 4 beside a `coordinate` [lat, lon, alt], as in QGC's
own SectionTest.plan; the first .mission files: type "missionItem", param1..param4, plannedHomePosition as
an item, complexItems apart, MAV_AUTOPILOT for the firmware)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from arrt_mav.cli import main
from arrt_mav.qgc_plan import read_drawn_plan

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "qgc"
DRAWN = FIXTURES / "drawn-paper-small.plan"
SHAPES = FIXTURES / "qgc-shapes.plan"
SMALL = str(ROOT / "missions/paper-small.yaml")


def coordinate_layout(document: dict) -> dict:
    """Today's items as QGC wrote them before params held the position."""
    for item in document["mission"]["items"]:
        if item.get("type") == "SimpleItem":
            params = item.pop("params")
            item["params"], item["coordinate"] = params[:4], params[4:]
    document["geoFence"] = {"polygon": [], "version": 1}
    return document


def mission_file_layout(document: dict) -> dict:
    """The first .mission layout: the mission section at the top, V1 items."""
    mission = document["mission"]
    items = []
    for n, item in enumerate(mission["items"], 1):
        params = item["params"]
        items.append({"autoContinue": item["autoContinue"], "command": item["command"], "frame": item["frame"],
                      "id": n, "type": "missionItem", "coordinate": params[4:],
                      **{f"param{k}": params[k - 1] for k in range(1, 5)}})
    lat, lon, alt = mission["plannedHomePosition"]
    home = {"autoContinue": True, "command": 16, "coordinate": [lat, lon, alt], "frame": 0, "id": 0,
            "param1": 0, "param2": 0, "param3": 0, "param4": 0, "type": "missionItem"}
    return {"fileType": "Mission", "version": 1, "groundStation": "QGroundControl", "MAV_AUTOPILOT": 12,
            "complexItems": [], "items": items, "plannedHomePosition": home}


@pytest.mark.parametrize("layout, suffix", [(coordinate_layout, ".plan"), (mission_file_layout, ".mission")])
def test_older_layouts_read_and_plan_as_todays(tmp_path, capsys, layout, suffix):
    older = tmp_path / f"older{suffix}"
    older.write_text(json.dumps(layout(json.loads(DRAWN.read_text()))))
    today, before = read_drawn_plan(DRAWN), read_drawn_plan(older)
    assert [(i.command, i.frame, i.params) for i in before.items] == [(i.command, i.frame, i.params) for i in today.items]
    assert before.home == today.home and before.firmware_type == 12

    assert main(["show", str(DRAWN)]) == 0
    shown_today = capsys.readouterr().out.splitlines()[1:]
    assert main(["show", str(older)]) == 0
    assert capsys.readouterr().out.splitlines()[1:] == shown_today

    outputs = []
    for drawn in (DRAWN, older):
        target = tmp_path / f"from-{drawn.stem}.plan"
        assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(drawn), "--plan-out", str(target),
                     "--iterations", "5"]) == 0
        outputs.append(json.loads(target.read_text())["mission"])
    capsys.readouterr()
    core = lambda items: [(i["command"], i["frame"], i["params"], i["autoContinue"], i["doJumpId"]) for i in items]  # noqa: E731
    assert core(outputs[1]["items"]) == core(outputs[0]["items"])  # the same mission, written in today's layout
    assert all("coordinate" not in item and len(item["params"]) == 7 for item in outputs[1]["items"])
    assert outputs[1]["plannedHomePosition"] == outputs[0]["plannedHomePosition"]


def test_every_unreadable_item_is_named_in_one_line(tmp_path, capsys):
    document = json.loads(DRAWN.read_text())
    items = document["mission"]["items"]
    items[1]["params"] = [0, 0, 0]  # 3 params, no coordinate
    items[3]["command"] = "WAYPOINT"
    items[5]["type"] = "Waypoint"
    path = tmp_path / "bad.plan"
    path.write_text(json.dumps(document))
    for argv in (["show", str(path)], ["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert f"{path}: 3 items cannot be read: item 2 (mission.items[1].params): expected 7 values" in err
        assert "item 4 (mission.items[3].command): expected a MAV_CMD number, got 'WAYPOINT'" in err
        assert "item 6 (mission.items[5].type): expected SimpleItem or ComplexItem, got 'Waypoint'" in err


def test_every_item_the_map_cannot_place_is_named(capsys):
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-in", str(SHAPES)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{SHAPES}: 3 items cannot be placed on the map: " in err
    for fragment in ("item 6 (WAYPOINT): altitude calculated above terrain", "item 8 (WAYPOINT): terrain frame",
                     "item 9 (ComplexItem survey): complex item 'survey'"):
        assert fragment in err


def test_many_refused_items_are_counted_past_the_first_eight(tmp_path, capsys):
    document = json.loads(DRAWN.read_text())
    document["mission"]["items"] += [{"type": "SimpleItem", "command": 16, "frame": 3, "params": []}] * 12
    path = tmp_path / "many.plan"
    path.write_text(json.dumps(document))
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "12 items cannot be read" in err and err.endswith("; and 4 more")
