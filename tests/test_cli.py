import json
from dataclasses import replace
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arrt_mav.cli import main
from arrt_mav.mission import read_plan

ROOT = Path(__file__).resolve().parents[1]
SMALL = str(ROOT / "missions/paper-small.yaml")


def test_plan_json_contract(capsys):
    assert main(["plan", SMALL, "--json", "--paper", "--seed", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mission"] == "paper-small" and out["algorithm"] == "adapted-rrt-exgwo"
    assert [v["id"] for v in out["vehicles"]] == ["uav1", "uav2", "uav3"]
    for v in out["vehicles"]:
        assert v["status"] == "ok"
        assert set(v) == {"id", "status", "cost", "stations", "flown", "takeoff_climb_m", "reason", "time_s",
                          "convergence", "winner", "times_s", "launch_time_s", "early_s", "late_s",
                          "no_path_reason", "clearance_budget_m", "items", "corners_tightened", "home", "notes"}
        assert v["clearance_budget_m"] == {"map": 0.0, "airframe": 1.3, "vehicle_radius": 0.3,
                                           "position_uncertainty": 1.0, "corner_room": 1.0, "margin": 0.1,
                                           "eps": 1e-6}
        assert v["no_path_reason"] is None
        assert len(v["convergence"]) == 40 and v["cost"] > 0 and v["reason"] is None
        assert all(len(s) == 3 for s in v["stations"])
    uav1 = out["vehicles"][0]
    # on the ground at the start: planned from 5 m above it; flown = start, stations..., landing
    assert uav1["takeoff_climb_m"] == 5.0 and uav1["stations"][0] == [0.0, 0.0, 5.0]
    assert uav1["stations"][-1] == [50.0, 50.0, 50.0]
    flown = [p for k, p in enumerate(uav1["flown"]) if k == 0 or p != uav1["flown"][k - 1]]  # a wait repeats a point
    assert flown == [[0.0, 0.0, 0.0], *uav1["stations"], [50.0, 50.0, 0.0]]


def test_airborne_plans_from_the_start_itself(capsys):
    assert main(["plan", SMALL, "--json", "--paper", "--vehicle", "uav1", "--airborne", "--end", "loiter"]) == 0
    uav1 = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert uav1["stations"][0] == [0.0, 0.0, 0.0] and uav1["takeoff_climb_m"] is None
    assert uav1["flown"] == uav1["stations"]


def test_a_vehicle_plans_the_same_alone_or_with_the_others(capsys):
    main(["plan", SMALL, "--json", "--paper", "--seed", "4", "--independent"])  # no re-plan around the others
    together = json.loads(capsys.readouterr().out)["vehicles"][1]
    main(["plan", SMALL, "--json", "--paper", "--seed", "4", "--vehicle", "uav2"])
    alone = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert alone["id"] == together["id"] == "uav2" and alone["stations"] == together["stations"]


def test_plan_is_deterministic(capsys):
    main(["plan", SMALL, "--json", "--paper", "--vehicle", "uav2"])
    first = json.loads(capsys.readouterr().out)
    main(["plan", SMALL, "--json", "--paper", "--vehicle", "uav2"])
    second = json.loads(capsys.readouterr().out)
    assert first["vehicles"][0]["stations"] == second["vehicles"][0]["stations"]


def test_plan_writes_plan_files_and_png(tmp_path, capsys):
    target = tmp_path / "small.plan"
    png = tmp_path / "small.png"
    assert main(["plan", SMALL, "--paper", "--plan-out", str(target), "--png", str(png)]) == 0
    assert png.stat().st_size > 10_000
    mode = (tmp_path / "small-uav1.plan").stat().st_mode & 0o777
    assert mode == 0o666 & ~_umask()  # the usual file mode, not mkstemp's 0600
    from arrt_mav.frames import enu_to_geodetic
    from arrt_mav.world import load_mission

    mission = load_mission(SMALL)
    for vehicle in mission.vehicles:
        items, home = read_plan(tmp_path / f"small-{vehicle.id}.plan")
        positional = [item for item in items if item.is_positional]  # a fleet's NAV_DELAY may come first
        assert positional[0].command == 22 and positional[-1].command == 21  # takeoff from the ground ... land
        lat, lon, _ = enu_to_geodetic(np.array(vehicle.start_m, dtype=float), mission.origin)
        assert (home.lat_deg, home.lon_deg) == pytest.approx((lat, lon))  # plannedHomePosition: the start
    assert "uav1" in capsys.readouterr().out


def _umask() -> int:
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_png_without_suffix_names_the_file_it_writes(tmp_path, capsys):
    assert main(["plan", SMALL, "--paper", "--vehicle", "uav1", "--iterations", "2", "--png", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out.png").is_file() and not (tmp_path / "out").exists()
    assert f"wrote {tmp_path / 'out.png'}" in capsys.readouterr().err


MEZZANINE = """name: mezzanine
bounds: {min: [0, 0, 0], max: [40, 30, 10]}
obstacles: [{name: mezzanine, min: [0, 0, 3], max: [4, 4, 3.2]}]
vehicles: [{id: u, start: [2, 2, 0], goal: [30, 20, 6.5]}]
"""


def test_mezzanine_plan_flies_what_was_checked(tmp_path, capsys):
    from arrt_mav.collision import path_collision_free
    from arrt_mav.mission import items_to_stations
    from arrt_mav.world import load_mission

    mission_file = tmp_path / "mezzanine.yaml"
    mission_file.write_text(MEZZANINE)
    target = tmp_path / "m.plan"
    point = ["--vehicle-radius", "0", "--position-uncertainty", "0"]  # no airframe: 1.3 m would leave no climb
    assert main(["plan", str(mission_file), "--json", "--plan-out", str(target), *point]) == 0
    vehicle = json.loads(capsys.readouterr().out)["vehicles"][0]
    # as high as keeps the 0.1 m margin under the mezzanine
    assert vehicle["takeoff_climb_m"] == pytest.approx(2.9, abs=1e-4)
    items, home = read_plan(target)
    assert items[0].command == 22 and items[0].z == pytest.approx(2.9, abs=1e-3)  # not 6.5 m through the mezzanine
    flown = np.vstack([[2.0, 2.0, 0.0], items_to_stations(items, home)])
    world = load_mission(mission_file).world
    # lat/lon x 1e7 and the tangent plane move points by millimetres, the landing to -0.1 mm: the map edge is no obstacle
    edge = replace(world, bounds_min_m=(-0.05, -0.05, -0.05), bounds_max_m=(40.05, 30.05, 10.05))
    assert path_collision_free(edge, flown)


@pytest.mark.parametrize(
    "box, goal, fragment",
    [
        ("{name: shelf, min: [0, 0, 2], max: [4, 4, 2.2]}", "[30, 20, 6.5]",
         "u: no room to take off above the start [2, 2, 0]: obstacle 'shelf'"),
    ],
)
def test_no_room_to_take_off_or_land_is_exit_3_with_the_reason(tmp_path, capsys, box, goal, fragment):
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text(f"name: m\nbounds: {{min: [0, 0, 0], max: [40, 30, 10]}}\nobstacles: [{box}]\n"
                            f"vehicles: [{{id: u, start: [2, 2, 0], goal: {goal}}}]\n")
    target = tmp_path / "m.plan"
    assert main(["plan", str(mission_file), "--json", "--plan-out", str(target)]) == 3
    captured = capsys.readouterr()
    vehicle = json.loads(captured.out)["vehicles"][0]
    assert vehicle["status"] == "no_path" and vehicle["reason"].startswith(fragment.split(": ", 1)[1])
    assert fragment in captured.err and not target.exists()


def test_single_vehicle_writes_exactly_the_named_file(tmp_path):
    target = tmp_path / "one.plan"
    assert main(["plan", SMALL, "--paper", "--vehicle", "uav1", "--plan-out", str(target)]) == 0
    assert target.exists()


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["plan", "missing.yaml"], "missing.yaml: file not found"),
        (["plan", SMALL, "--algorithm", "nope"], "unknown 'nope'"),
        (["plan", SMALL, "--vehicle", "uav9"], "no vehicle 'uav9'"),
        (["plan", SMALL, "--clearance", "30"], "inside obstacle"),
    ],
)
def test_bad_input_exit_2_one_line(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_bad_yaml_through_the_console_script(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [oops\n")
    proc = subprocess.run([sys.executable, "-m", "arrt_mav.cli", "plan", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "malformed YAML" in proc.stderr and "Traceback" not in proc.stderr


def test_no_path_exit_3(tmp_path, capsys):
    walls = [((3, 3, 3), (7, 7, 3)), ((3, 3, 7), (7, 7, 7)), ((3, 3, 3), (3, 7, 7)),
             ((7, 3, 3), (7, 7, 7)), ((3, 3, 3), (7, 3, 7)), ((3, 7, 3), (7, 7, 7))]
    boxes = ", ".join(f"{{min: {list(lo)}, max: {list(hi)}}}" for lo, hi in walls)
    mission = tmp_path / "sealed.yaml"
    mission.write_text(f"name: sealed\nbounds: {{min: [0, 0, 0], max: [10, 10, 10]}}\nobstacles: [{boxes}]\n"
                       "vehicles: [{id: u, start: [1, 1, 1], goal: [5, 5, 5]}]\n")
    assert main(["plan", str(mission), "--json", "--iterations", "3"]) == 3
    captured = capsys.readouterr()
    vehicle = json.loads(captured.out)["vehicles"][0]
    assert vehicle["status"] == "no_path" and vehicle["cost"] is None
    # the global stage proves the goal sealed off, and the message says so in words
    assert vehicle["no_path_reason"] == "disconnected" and "not connected in the planning world" in captured.err


def test_show_mission_and_plan(tmp_path, capsys):
    assert main(["show", SMALL]) == 0
    assert "4 boxes" in capsys.readouterr().out
    target = tmp_path / "x.plan"
    main(["plan", SMALL, "--paper", "--vehicle", "uav1", "--plan-out", str(target)])
    capsys.readouterr()
    assert main(["show", str(target)]) == 0
    assert "TAKEOFF" in capsys.readouterr().out


def test_cli_plan_file_is_accepted_by_mavsdk_importer(tmp_path, mavsdk_importer):
    target = tmp_path / "uav1.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-out", str(target)]) == 0
    ours, _ = read_plan(target)
    imported = mavsdk_importer["px4"].import_qgroundcontrol_mission(str(target)).mission_items
    assert [i.command for i in imported] == [i.command for i in ours]
    assert [(i.x, i.y) for i in imported] == [(i.x, i.y) for i in ours]
    assert [i.z for i in imported] == pytest.approx([i.z for i in ours], abs=1e-3)


# ---------------------------------------------------------------- help, version, messages


def test_plan_help_lists_planners_exit_codes_and_truthful_defaults(capsys):
    with pytest.raises(SystemExit) as done:
        main(["plan", "--help"])
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "adapted-rrt-exgwo" in text and "visibility" in text and "rrt-star" in text
    assert "exit codes: 0" in text and "3 a vehicle has no path" in text
    assert "(default: the mission's, else 5)" in text  # --stations: the mission's value wins


@pytest.mark.parametrize("command", ["plan", "show", "maps", "mock-vehicle", "serve", "demo", "bench", "systemd-unit"])
def test_every_subcommand_has_a_description(command):
    from arrt_mav.cli import build_parser

    sub = next(a for a in build_parser(full=True)._actions if a.dest == "command")
    assert len(sub.choices[command].description or "") > 30, command


def test_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == "arrt-mav 0.1.0"


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["plan", SMALL, "--seed", "-5"], "argument --seed: must be >= 0"),
        (["plan", SMALL, "--stations", "1000000000"], "argument --stations: must be within [1, 200], got 1000000000"),
        (["plan", SMALL, "--population", "100000000"], "argument --population: must be within [4, 1000]"),
        (["plan", SMALL, "--nope"], "unrecognized arguments: --nope"),
    ],
)
def test_bad_arguments_are_one_line_naming_the_option(argv, fragment, capsys):
    with pytest.raises(SystemExit) as done:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert done.value.code == 2 and fragment in err and len(err.splitlines()) == 1


def test_messages_name_the_real_culprit(tmp_path, capsys):
    typo = tmp_path / "typo.yaml"
    typo.write_text(Path(SMALL).read_text().replace("algorithm: adapted-rrt-exgwo", "algorithm: adapted-rrt-exgw")
                    .replace("../obstacles/", str(ROOT / "obstacles") + "/"))
    assert main(["plan", str(typo)]) == 2
    err = capsys.readouterr().err
    assert f"{typo}: planner.algorithm: unknown 'adapted-rrt-exgw' (did you mean 'adapted-rrt-exgwo'?)" in err
    assert "--algorithm" not in err
    assert main(["plan", str(tmp_path)]) == 2
    assert "is a folder, not a YAML file" in capsys.readouterr().err
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert main(["plan", str(empty)]) == 2
    err = capsys.readouterr().err
    assert "the file is empty" in err and "NoneType" not in err
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-out", str(tmp_path / "no" / "x.plan")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"--plan-out: {tmp_path / 'no' / 'x.plan'}: folder '{tmp_path / 'no'}' does not exist "
                        "(it is not created)") and ".x.plan." not in err


def test_plan_and_show_take_a_shipped_map_by_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["show", "paper-small"]) == 0
    assert "4 boxes" in capsys.readouterr().out
    assert main(["maps"]) == 0
    assert "paper-small" in capsys.readouterr().out.split()


def test_systemd_unit_points_at_this_installation(capsys):
    assert main(["systemd-unit", "--exec", "/usr/local/bin/arrt-mav"]) == 0
    unit = capsys.readouterr().out
    assert "ExecStart=/usr/local/bin/arrt-mav serve --config /etc/arrt-mav/arrt-mav.yaml\n" in unit
    assert "[Service]" in unit and unit.count("ExecStart=") == 1
    assert main(["systemd-unit", "--config"]) == 0
    assert (ROOT / "systemd/arrt-mav.yaml").read_text() == capsys.readouterr().out


# ---------------------------------------------------------------- .plan for both firmwares, fence


def test_ardupilot_plan_with_fence_is_what_mavsdk_imports(tmp_path, mavsdk_importer):
    from arrt_mav.frames import geodetic_to_enu
    from arrt_mav.world import load_mission

    target = tmp_path / "ap.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-out", str(target), "--firmware", "ardupilot",
                 "--vehicle-type", "vtol", "--fence"]) == 0
    document = json.loads(target.read_text())
    assert document["mission"]["firmwareType"] == 3 and document["mission"]["vehicleType"] == 20
    (fence,) = document["geoFence"]["polygons"]
    assert fence["inclusion"] is True and len(fence["polygon"]) == 4
    mission = load_mission(SMALL)
    corners = [geodetic_to_enu(lat, lon, 0.0, mission.origin)[:2] for lat, lon in fence["polygon"]]
    assert np.allclose(corners, [[0, 0], [50, 0], [50, 50], [0, 50]], atol=1e-3)  # the map bounds
    ours, _ = read_plan(target)  # firmwareType 3: home prepended as MAVSDK does
    imported = mavsdk_importer["ardupilot"].import_qgroundcontrol_mission(str(target)).mission_items
    assert [i.command for i in imported] == [i.command for i in ours]
    assert ours[0].command == 16 and ours[1].command == 22  # ArduPilot's home, then the takeoff


def test_default_plan_is_px4_multirotor_without_fence(tmp_path):
    target = tmp_path / "px4.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--iterations", "3", "--plan-out", str(target)]) == 0
    document = json.loads(target.read_text())
    assert (document["mission"]["firmwareType"], document["mission"]["vehicleType"]) == (12, 2)
    assert document["geoFence"]["polygons"] == []


def test_a_rover_neither_takes_off_nor_lands(tmp_path):
    target = tmp_path / "rover.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--iterations", "3", "--vehicle-type", "rover",
                 "--plan-out", str(target)]) == 0
    items, _ = read_plan(target)
    assert {i.command for i in items} == {16} and json.loads(target.read_text())["mission"]["vehicleType"] == 10


def test_each_subcommand_summary_is_its_parsers_help():
    """Only the named subcommand's parser is built; the others are listed by SUMMARIES alone."""
    from arrt_mav.cli import SUMMARIES, build_parser

    full = next(a for a in build_parser(full=True)._actions if a.dest == "command")
    assert {c.dest: c.help for c in full._choices_actions} == SUMMARIES
    light = next(a for a in build_parser(["maps"])._actions if a.dest == "command")
    assert list(light.choices) == list(SUMMARIES)


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["no-such-command"]])
def test_version_help_and_a_mistyped_command_import_nothing_heavy(args):
    code = ("import sys\nfrom arrt_mav.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'numba', 'fcl', 'matplotlib', 'mavsdk', 'pymavlink', 'yaml', 'rich')"
            " if m in sys.modules), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr


@pytest.mark.parametrize("command", [["plan"], ["show"], ["bench", "--no-figures", "--quiet", "--maps"],
                                     ["serve", "--config"]])
def test_a_bad_mission_file_is_refused_before_the_planners_are_imported(command, tmp_path):
    # Refusing bad input costs a read of the file (a mission, or serve's config), not numba's and the
    # planners' imports.
    bad = tmp_path / "m.yaml"
    bad.write_text("name: x\nname: again\n")
    code = ("import sys\nfrom arrt_mav.cli import main\nsys.argv[0] = 'arrt-mav'\nrc = main(sys.argv[1:])\n"
            "print(rc, sorted(m for m in ('numba', 'fcl', 'matplotlib', 'arrt_mav.planners', 'arrt_mav.fleet.resolve',"
            " 'arrt_mav.mavlink.daemon', 'mavsdk')"
            " if m in sys.modules), file=sys.stderr)")
    args = [*command, str(bad)] + (["--out", str(tmp_path / "bench")] if command[0] == "bench" else [])
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert "duplicate key 'name'" in lines[0] and lines[-1] == "2 []", proc.stderr


def test_default_takeoff_fits_a_map_lower_than_it(tmp_path, capsys):
    # A 3 m tall map: the default 5 m takeoff is lowered to the map's height, never refused; a height the
    # user asks for above the map is bad input.
    mission_file = tmp_path / "low.yaml"
    mission_file.write_text(
        "name: low\norigin: {lat: 47.3977419, lon: 8.5455938, alt: 488.0}\n"
        "bounds: {min: [0, 0, 0], max: [40, 20, 3]}\nobstacles: []\n"
        "vehicles:\n  - {id: u, start: [2, 2, 0], goal: [30, 15, 1.5]}\n")
    assert main(["plan", str(mission_file), "--json", "--iterations", "3"]) == 0
    vehicle = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert vehicle["status"] == "ok" and 2.5 <= vehicle["takeoff_climb_m"] <= 3.0
    assert main(["plan", str(mission_file), "--takeoff-alt", "4"]) == 2
    assert "above the map's height of 3 m" in capsys.readouterr().err


def test_the_daemon_default_takeoff_fits_a_low_map_and_a_set_one_above_it_is_refused():
    from arrt_mav.mavlink.daemon_config import DaemonConfig
    from arrt_mav.world import load_mission

    low = load_mission(ROOT / "missions/hard-corridors.yaml")  # 3 m tall
    assert DaemonConfig("udpin://127.0.0.1:14540", None, "m.yaml").takeoff_alt_m is None  # resolved with the map
    assert low.default_takeoff_alt_m() == 3.0 and low.takeoff_alt_problem(low.default_takeoff_alt_m()) is None
    assert "above the map's height of 3 m" in low.takeoff_alt_problem(4.0)
    assert load_mission(ROOT / "missions/paper-small.yaml").default_takeoff_alt_m() == 5.0
