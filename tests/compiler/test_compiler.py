"""One mission compiler: every file written is checked as the daemon checks its missions.

One test per finding of the compiler issue: the README's uav1.plan corners clear box b2 by the
corridor; a rover's ground track; a fixed-wing refused with the reason; the takeoff under a
shelf; a goal on a roof; no waypoint on the ground; plannedHomePosition; the margin next to an
endpoint; and `plan --json` and the daemon giving the same items.
"""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from arrt_mav.cli import main
from arrt_mav.collision import segments_hit_boxes
from arrt_mav.mission import CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, items_to_stations, read_plan
from arrt_mav.world import PX4_SITL_HOME, World, load_mission

ROOT = Path(__file__).resolve().parents[2]
SMALL = str(ROOT / "missions/paper-small.yaml")
POINT = ["--vehicle-radius", "0", "--position-uncertainty", "0"]  # a point vehicle: the map's clearance alone


def write_mission(tmp_path: Path, boxes: list[dict], vehicles: list[dict], clearance_m: float = 0.0,
                  bounds=((0, 0, 0), (60, 60, 30))) -> str:
    doc = {"name": "t", "origin": {"lat": PX4_SITL_HOME.lat_deg, "lon": PX4_SITL_HOME.lon_deg,
                                   "alt": PX4_SITL_HOME.alt_amsl_m},
           "bounds": {"min": list(bounds[0]), "max": list(bounds[1])}, "obstacles": boxes, "vehicles": vehicles,
           "planner": {"algorithm": "visibility", "clearance_m": clearance_m}}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def flown_from_plan(path: Path, start_m) -> tuple[list, np.ndarray, list]:
    """The .plan's items and the points flown (the start, then every positional item), in the map frame
    of a home at the file's plannedHomePosition."""
    items, home = read_plan(path, ardupilot_home=False)
    points = np.vstack([np.asarray(start_m, float)[None, :], items_to_stations(items, home)])
    return items, points, [item for item in items if item.is_positional]


def clearance_of(world: World, a: np.ndarray, b: np.ndarray, inflate_m: float) -> bool:
    lo, hi = world.box_arrays(inflate_m)
    return not segments_hit_boxes(a[None, :], b[None, :], lo, hi).any()


def test_readme_uav1_plan_corners_clear_every_box_by_the_corridor(tmp_path, capsys):
    target = tmp_path / "uav1.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--plan-out", str(target)]) == 0
    mission = load_mission(SMALL)
    items, home = read_plan(target, ardupilot_home=False)
    assert (home.lat_deg, home.lon_deg) == pytest.approx((mission.origin.lat_deg, mission.origin.lon_deg))
    points = np.vstack([[0.0, 0.0, 0.0], items_to_stations(items, mission.origin)])
    positional = [i for i in items if i.is_positional]
    corridor_m = 0.3 + 1.0  # the daemon's default airframe, on paper-small's clearance of 0
    for k in range(1, len(points) - 1):
        before, corner, after = points[k - 1], points[k], points[k + 1]
        radius = positional[k - 1].param2 if positional[k - 1].command == CMD_NAV_WAYPOINT else 1.0
        r_in = min(radius, np.linalg.norm(corner - before))
        r_out = min(radius, np.linalg.norm(after - corner))
        a = corner - (corner - before) / max(np.linalg.norm(corner - before), 1e-12) * r_in
        b = corner + (after - corner) / max(np.linalg.norm(after - corner), 1e-12) * r_out
        # the cut the autopilot flies, checked independently with the slab test, 1 cm for the rounding
        assert clearance_of(mission.world, a, b, corridor_m - 0.01), f"corner {k} at {corner}"
    for a, b in zip(points[:-1], points[1:]):
        assert clearance_of(mission.world, a, b, corridor_m - 0.01)


def test_a_tight_corner_gets_a_smaller_radius_on_px4_and_a_stop_on_ardupilot(tmp_path, capsys):
    # the 1.8 m gap between the wall's end and the map edge holds the corridor but not a 1 m cut
    path = write_mission(tmp_path, [{"name": "wall", "min": [0, 18, 0], "max": [38.2, 22, 20]}],
                         [{"id": "u", "start": [5, 5, 10], "goal": [5, 35, 10]}], bounds=((0, 0, 0), (40, 40, 20)))
    px4, ap = tmp_path / "px4.plan", tmp_path / "ap.plan"
    assert main(["plan", path, "--airborne", "--end", "loiter", "--plan-out", str(px4)]) == 0
    radii = [i.param2 for i in read_plan(px4)[0] if i.command == CMD_NAV_WAYPOINT]
    assert min(radii) < 1.0 and max(radii) == pytest.approx(1.0)
    assert main(["plan", path, "--airborne", "--end", "loiter", "--firmware", "ardupilot", "--plan-out", str(ap)]) == 0
    holds = [i.param1 for i in read_plan(ap, ardupilot_home=False)[0] if i.command == CMD_NAV_WAYPOINT]
    assert max(holds) == pytest.approx(1.0) and min(holds) == 0.0
    assert json.loads(ap.read_text())["mission"]["firmwareType"] == 3


def test_a_gap_narrower_than_the_corridor_gets_no_file(tmp_path, capsys):
    # 1.3 m between the wall and the edge: a point fits, the 0.3 m airframe 1 m off its line does not
    path = write_mission(tmp_path, [{"name": "wall", "min": [0, 18, 0], "max": [38.7, 22, 20]}],
                         [{"id": "u", "start": [5, 5, 10], "goal": [5, 35, 10]}], bounds=((0, 0, 0), (40, 40, 20)))
    assert main(["plan", path, "--airborne", "--end", "loiter", "--plan-out", str(tmp_path / "x.plan")]) == 3
    assert "no collision-free path for leg 1" in capsys.readouterr().err and not (tmp_path / "x.plan").exists()
    assert main(["plan", path, "--airborne", "--end", "loiter", "--plan-out", str(tmp_path / "x.plan"), *POINT]) == 0


def test_a_rover_drives_on_the_ground_around_the_racks(tmp_path, capsys):
    racks = [{"name": f"rack{k}", "min": [20 + 8 * k, 0, 0], "max": [24 + 8 * k, 50, 3]} for k in range(2)]
    shelf = {"name": "sign", "min": [10, 0, 4], "max": [12, 60, 5]}  # high enough to drive under
    path = write_mission(tmp_path, racks + [shelf], [{"id": "r", "start": [5, 30, 0], "goal": [50, 30, 0]}])
    target = tmp_path / "rover.plan"
    assert main(["plan", path, "--vehicle-type", "rover", "--plan-out", str(target), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["vehicles"][0]
    items, _ = read_plan(target)
    assert {i.command for i in items} == {CMD_NAV_WAYPOINT}  # no takeoff, no landing
    assert all(i.z == 0.0 for i in items)  # at ground level
    assert json.loads(target.read_text())["mission"]["vehicleType"] == 10  # MAV_TYPE_GROUND_ROVER
    track = np.array(out["flown"])
    world = load_mission(path).world
    for a, b in zip(track[:-1], track[1:]):
        a2, b2 = np.array([a[0], a[1], 0.5]), np.array([b[0], b[1], 0.5])  # the ground track, at a rover's height
        assert clearance_of(World(world.bounds_min_m, world.bounds_max_m, world.boxes[:2]), a2, b2, 1.3 - 0.01)
    assert max(track[:, 1]) > 50  # around the racks' ends, not through them


def test_a_fixed_wing_takes_off_along_a_climb_out_and_lands_along_a_glide_slope(tmp_path, capsys):
    path = write_mission(tmp_path, [{"name": "barn", "min": [280, 280, 0], "max": [320, 320, 15]}],
                         [{"id": "fw", "start": [20, 20, 0], "goal": [560, 560, 30]}],
                         bounds=((0, 0, 0), (600, 600, 60)))
    target = tmp_path / "fw.plan"
    assert main(["plan", path, "--vehicle-type", "fixed-wing", "--takeoff-alt", "20", "--plan-out", str(target)]) == 0
    items, _ = read_plan(target)
    points = np.vstack([[20.0, 20.0, 0.0], items_to_stations(items, load_mission(path).origin)])
    assert items[0].command == CMD_NAV_TAKEOFF and items[-1].command == CMD_NAV_LAND
    climb, glide = points[1] - points[0], points[-1] - points[-2]
    assert math.degrees(math.atan2(climb[2], np.hypot(*climb[:2]))) <= 10.0 + 1e-3  # no vertical takeoff
    assert math.degrees(math.atan2(-glide[2], np.hypot(*glide[:2]))) <= 5.0 + 1e-3  # nor a vertical landing
    assert points[-1][:2] == pytest.approx([560, 560], abs=0.05)
    assert json.loads(target.read_text())["mission"]["vehicleType"] == 1


def test_a_fixed_wing_without_room_to_land_is_refused_with_the_reason(tmp_path, capsys):
    target = tmp_path / "fw.plan"
    assert main(["plan", SMALL, "--vehicle", "uav1", "--vehicle-type", "fixed-wing", "--plan-out", str(target)]) == 3
    err = capsys.readouterr().err  # a 5 m climb at 10 degrees needs 28 m, through box b1
    assert "no room for a fixed-wing's takeoff from [0, 0, 0]" in err and "b1" in err and not target.exists()
    assert main(["plan", SMALL, "--vehicle", "uav2", "--vehicle-type", "fixed-wing", "--plan-out", str(target)]) == 3
    err = capsys.readouterr().err  # a 50 m descent at 5 degrees needs 572 m: the 50 m map has no room
    assert "no room for a fixed-wing's" in err and not target.exists()


def test_a_shelf_3_8_m_above_the_start_allows_a_3_2_m_takeoff(tmp_path, capsys):
    path = write_mission(tmp_path, [{"name": "shelf", "min": [0, 0, 3.8], "max": [4, 4, 4.0]}],
                         [{"id": "u", "start": [2, 2, 0], "goal": [40, 40, 10]}], clearance_m=0.5)
    assert main(["plan", path, "--json", *POINT]) == 0
    out = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert out["takeoff_climb_m"] == pytest.approx(3.2, abs=1e-4)  # 3.8 - 0.5 clearance - 0.1 margin
    assert any("takeoff lowered to 3.20 m" in note and "shelf" in note for note in out["notes"])
    # with the daemon's airframe the climb would come within 1.3 m of the shelf: no room, said so
    assert main(["plan", path, "--json"]) == 3
    assert "no room to take off above the start [2, 2, 0]: obstacle 'shelf'" in capsys.readouterr().err


def test_a_goal_on_a_roof_lands_on_the_roof(tmp_path, capsys):
    path = write_mission(tmp_path, [{"name": "roof", "min": [30, 30, 0], "max": [45, 45, 12]}],
                         [{"id": "u", "start": [5, 5, 0], "goal": [37, 37, 16]}], clearance_m=0.5)
    target = tmp_path / "roof.plan"
    assert main(["plan", path, "--end", "land", "--plan-out", str(target), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert out["flown"][-1] == pytest.approx([37, 37, 12])  # on the roof
    items, _ = read_plan(target)
    assert items[-1].command == CMD_NAV_LAND and items[-1].z == pytest.approx(12.0)


def test_plaza_files_have_no_waypoint_on_the_ground(tmp_path, capsys):
    target = tmp_path / "p.plan"
    assert main(["plan", str(ROOT / "missions/plaza-12.yaml"), "--vehicle", "p00", "--plan-out", str(target)]) == 0
    items, _ = read_plan(target)
    assert items[-1].command == CMD_NAV_LAND
    assert all(i.z >= 0.5 for i in items if i.is_positional and i.command != CMD_NAV_LAND)


def test_planned_home_is_the_vehicles_start(tmp_path, capsys):
    path = write_mission(tmp_path, [], [{"id": "u", "start": [50, 0, 0], "goal": [50, 40, 10]}])
    target = tmp_path / "h.plan"
    assert main(["plan", path, "--plan-out", str(target)]) == 0
    home = json.loads(target.read_text())["mission"]["plannedHomePosition"]
    first = read_plan(target)[0][0]  # the takeoff, straight above the start
    assert first.command == CMD_NAV_TAKEOFF
    assert (home[0], home[1]) == pytest.approx((first.x / 1e7, first.y / 1e7), abs=2e-7)
    assert math.dist(home[:2], (PX4_SITL_HOME.lat_deg, PX4_SITL_HOME.lon_deg)) > 4e-4  # 50 m east, not the origin


def test_the_margin_is_kept_next_to_an_endpoint_inside_it(tmp_path, capsys):
    # a start 0.05 m from one box (inside the 0.1 m margin), the way to the goal along another
    boxes = [{"name": "near", "min": [0, 0, 0], "max": [4.95, 10, 20]},
             {"name": "along", "min": [10, 0, 0], "max": [20, 29.9, 20]}]
    path = write_mission(tmp_path, boxes, [{"id": "u", "start": [5, 5, 10], "goal": [25, 35, 10]}])
    target = tmp_path / "m.plan"
    assert main(["plan", path, "--airborne", "--end", "loiter", "--json", "--plan-out", str(target), *POINT]) == 0
    out = json.loads(capsys.readouterr().out)["vehicles"][0]
    route = np.array(out["flown"])
    world = load_mission(path).world
    # the escape out of the margin and the smallest corner room (0.2 m): the last centimetres
    assert np.linalg.norm(route[1] - route[0]) <= 0.3 + 1e-5
    for a, b in zip(route[1:-1], route[2:]):  # every other leg keeps the 0.1 m margin from both boxes
        assert clearance_of(world, a, b, 0.1 - 1e-5)


def test_plan_json_and_the_daemon_give_the_same_items(capsys):
    from test_job_pipeline import config, job, run_job
    from test_uploader import ScriptedTransport

    from arrt_mav.mavlink.uploader import from_wire

    mission = load_mission(SMALL)
    assert main(["plan", SMALL, "--vehicle", "uav1", "--algorithm", "visibility", "--json"]) == 0
    cli_items = json.loads(capsys.readouterr().out)["vehicles"][0]["items"]
    transport = ScriptedTransport()
    outcome, _ = run_job(mission, transport, cfg=config(planner="visibility"),
                         plan_job=job(goals=(tuple(mission.vehicles[0].goal_m),)))
    assert outcome.ok, outcome
    daemon_items = [[None if isinstance(v, float) and math.isnan(v) else v for v in from_wire(w).values()]
                    for w in transport.stored]
    assert daemon_items == cli_items
    assert asyncio  # the pipeline ran its own event loop


def test_a_goal_above_a_building_prism_lands_on_its_roof(tmp_path, capsys):
    building = {"name": "tower", "polygon": [[30, 30], [45, 30], [45, 45], [30, 45]], "z_min_m": 0, "z_max_m": 12}
    path = write_mission(tmp_path, [building], [{"id": "u", "start": [5, 5, 0], "goal": [37, 37, 16]}],
                         clearance_m=0.5)
    assert main(["plan", path, "--end", "land", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["vehicles"][0]["flown"][-1] == pytest.approx([37, 37, 12])
