"""`arrt-mav plan` with several vehicles: deconflicted by default, --independent, .plan holds, intents, picture."""

import json
from pathlib import Path

import pytest
import yaml

from arrt_mav.cli import main
from arrt_mav.fleet.intents import intersecting_volumes
from arrt_mav.fleet.mission_items import CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY
from arrt_mav.mission import read_plan

ROOT = Path(__file__).resolve().parents[2]
SMALL = str(ROOT / "missions/paper-small.yaml")


def _plan_json(capsys, *args):
    code = main(["plan", *args, "--json"])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def test_plan_json_keeps_the_separation_and_times_every_flown_point(capsys):
    code, out, _ = _plan_json(capsys, SMALL)
    assert code == 0
    assert out["min_separation_m"] >= 5.0 and out["makespan_s"] > 0
    assert out["fleet"]["separation_m"] == 5.0 and out["fleet"]["time_margin_s"] == 2.0 and not out["fleet"]["independent"]
    for v in out["vehicles"]:
        assert len(v["times_s"]) == len(v["flown"]) and v["times_s"] == sorted(v["times_s"])
        assert v["flown"][0][2] == 0.0 and v["flown"][-1][2] == 0.0  # takeoff and landing included
    assert max(v["times_s"][-1] for v in out["vehicles"]) == pytest.approx(out["makespan_s"])
    fleet = out["fleet"]
    assert fleet["makespan_s"] == out["makespan_s"] >= fleet["makespan_bound_s"] > 0
    assert fleet["arrivals_sum_s"] == pytest.approx(sum(v["times_s"][-1] for v in out["vehicles"]))
    assert fleet["arrivals_sum_s"] >= fleet["arrivals_sum_bound_s"] > 0
    assert sum(f["delay_s"] for f in out["fleet"]["vehicles"].values()) > 0


def test_independent_plans_each_alone_and_shows_uav1_and_uav3_meet(capsys):
    code, out, _ = _plan_json(capsys, SMALL, "--independent")
    assert code == 0 and out["fleet"]["independent"]
    assert out["min_separation_m"] < 5.0
    assert all(len(v["times_s"]) == len(v["flown"]) for v in out["vehicles"])


def test_two_vehicles_sharing_a_goal_exit_3_naming_the_pair(tmp_path, capsys):
    mission = yaml.safe_load(Path(SMALL).read_text())
    mission["obstacles"] = []
    mission["vehicles"] = [{"id": "a", "start": [0, 0, 0], "goal": [25, 25, 20]}, {"id": "b", "start": [50, 0, 0], "goal": [25, 25, 20]}]
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump(mission))
    assert main(["plan", str(path)]) == 3
    err = capsys.readouterr().err
    assert "a and b cannot be kept apart near (25.0, 25.0, 0.0) m" in err and "Traceback" not in err


def test_an_unknown_fleet_key_is_refused(tmp_path, capsys):
    mission = yaml.safe_load(Path(SMALL).read_text())
    mission["obstacles"] = str(ROOT / "obstacles/paper-small.yaml")
    mission["vehicles"][0]["speed"] = 4.0
    path = tmp_path / "typo.yaml"
    path.write_text(yaml.safe_dump(mission))
    assert main(["plan", str(path)]) == 2
    assert "vehicles[0].speed" in capsys.readouterr().err


def test_plan_out_flies_the_schedule_with_standard_items(tmp_path, capsys, mavsdk_importer):
    code, out, _ = _plan_json(capsys, SMALL, "--plan-out", str(tmp_path / "small.plan"))
    assert code == 0
    delays = out["fleet"]["vehicles"]
    for vid in ("uav1", "uav2", "uav3"):
        path = tmp_path / f"small-{vid}.plan"
        items, _ = read_plan(path)
        commands = [i.command for i in items]
        assert CMD_DO_CHANGE_SPEED in commands
        assert CMD_NAV_DELAY not in commands  # never an armed wait on the ground
        header = json.loads(path.read_text())["mission"]
        assert header["cruiseSpeed"] == header["hoverSpeed"] == 5.0  # the vehicle's speed_mps, not QGC's 15 m/s
        entry = next(v for v in out["vehicles"] if v["id"] == vid)
        assert entry["launch_time_s"] == entry["times_s"][1 if entry["flown"][1] == entry["flown"][0] else 0]
        if delays[vid]["delay_s"] > 0:
            assert entry["launch_time_s"] > 0 or 19 in commands  # a later launch or a timed loiter
        imported = mavsdk_importer["px4"].import_qgroundcontrol_mission(str(path)).mission_items
        assert [i.command for i in imported] == commands


def test_independent_plan_out_is_todays_mission(tmp_path, capsys):
    assert main(["plan", SMALL, "--independent", "--plan-out", str(tmp_path / "small.plan")]) == 0
    items, _ = read_plan(tmp_path / "small-uav2.plan")
    assert CMD_DO_CHANGE_SPEED not in [i.command for i in items] and CMD_NAV_DELAY not in [i.command for i in items]


def test_intents_out_writes_volumes_that_do_not_intersect_when_planned_strategically(tmp_path, capsys):
    target = tmp_path / "intents.json"
    assert main(["plan", SMALL, "--strategic", "--intents-out", str(target), "--launch-time", "2026-12-18T17:00:00+01:00",
                 "--geoid-height-m", "47.4"]) == 0
    doc = json.loads(target.read_text())
    assert [v["id"] for v in doc["vehicles"]] == ["uav1", "uav2", "uav3"] and doc["launch_time"] == "2026-12-18T16:00:00.000Z"
    assert all(v["operational_intent"]["volumes"] for v in doc["vehicles"]) and intersecting_volumes(doc) == []


@pytest.mark.parametrize("extra, message", [
    ((), "give --launch-time"),
    (("--launch-time", "2026-12-18T16:00:00Z"), "give --geoid-height-m"),
    (("--launch-time", "2026-12-18 16:00"), "give the time zone"),
])
def test_intents_out_needs_the_launch_time_and_the_geoid_height_said_before_planning(tmp_path, capsys, extra, message):
    try:
        code = main(["plan", SMALL, "--intents-out", str(tmp_path / "i.json"), *extra])
    except SystemExit as exc:  # argparse refuses a malformed option value itself
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err and not (tmp_path / "i.json").exists()


def test_png_has_the_separation_panel(tmp_path, capsys):
    assert main(["plan", SMALL, "--png", str(tmp_path / "small.png")]) == 0
    assert (tmp_path / "small.png").stat().st_size > 10_000
