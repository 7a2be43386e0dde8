"""plan_uploaded_missions (the QGroundControl path), tested with a pymavlink ground station that
uploads a drawn mission to the mock autopilot through the daemon's GCS link, as QGC's Upload does:
the daemon reads it back, plans obstacle-free legs between the drawn waypoints, uploads the
checked mission in its place, verifies it and says so; a drawn mission it cannot make safe is
cleared and refused in words."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import yaml
from daemon_rig import ROOT, differences, log_events, map_goal, spawn_daemon, stop_daemon
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.collision import path_collision_free
from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.uploader import from_wire
from arrt_mav.mission import items_to_stations
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 120.0
TAKEOFF, WAYPOINT, LAND = mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LAND


@pytest.fixture(scope="module")
def qgc(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qgc")
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}")).start()
    config = tmp / "daemon.yaml"
    config.write_text(yaml.safe_dump({"plan_uploaded_missions": True, "planner": "visibility", "log_format": "json"}))
    log_path, state_dir = tmp / "daemon.log", tmp / "state"
    proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--gcs", f"udpin://127.0.0.1:{gcs_port}",
                         "--map", str(MAP), "--config", str(config)], log_path,
                        env={**os.environ, "STATE_DIRECTORY": str(state_dir)})
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        r = gcs.request_plan_when_vehicle_known(map_goal((46, 10, 10), MISSION.origin), wait_s=TIMEOUT_S,
                                                timeout_s=TIMEOUT_S)  # warm, position known
        assert r.accepted, (r, log_path.read_text()[-2000:])
        yield gcs, vehicle, log_path, state_dir
    finally:
        gcs.close()
        stop_daemon(proc)
        vehicle.stop()


def draw(points_enu, commands):
    return [map_goal(p, MISSION.origin) for p in points_enu], commands


def wait_text(gcs: GcsClient, mark: int, needle: str) -> str:
    end = time.monotonic() + TIMEOUT_S
    while time.monotonic() < end:
        for _, _, text in gcs.statustexts[mark:]:
            if needle in text:
                return text
        time.sleep(0.1)
    raise AssertionError(f"no STATUSTEXT with {needle!r}: {[t for *_, t in gcs.statustexts[mark:]]}")


def test_a_drawn_mission_through_an_obstacle_is_replaced_by_the_checked_one(qgc):
    gcs, vehicle, log_path, state_dir = qgc
    # The straight line from (15, 2, 20) to (48, 48, 20) crosses box b2 (20..44 x 5..44 x 10..36 m).
    points, commands = draw([(0, 0, 20), (15, 2, 20), (48, 48, 20), (48, 48, 0)], [TAKEOFF, WAYPOINT, WAYPOINT, LAND])
    assert not path_collision_free(MISSION.world, np.array([(15, 2, 20), (48, 48, 20)], dtype=float))
    mark = len(gcs.statustexts)
    assert gcs.upload_mission(points, commands, target_component=1) == mavlink.MAV_MISSION_ACCEPTED
    text = wait_text(gcs, mark, "uploaded and verified")
    assert "req 0" in text
    wait_text(gcs, mark, "of the uploaded mission")
    assert differences(vehicle, state_dir) == []  # the vehicle holds what the daemon planned and checked
    stored = [from_wire(i) for i in vehicle.stored_items(0)]
    flown = items_to_stations(stored, MISSION.origin)
    assert path_collision_free(MISSION.world, flown[:-1])  # every air leg (the last point is the touchdown, at z 0)
    assert len(stored) > len(commands)  # waypoints were planned in around b2
    np.testing.assert_allclose(flown[-1][:2], (48, 48), atol=0.05)
    assert [e["items"] for e in log_events(log_path, "uploaded_mission")][-1] == len(commands)


def test_a_drawn_waypoint_inside_an_obstacle_is_cleared_and_refused_in_words(qgc):
    gcs, vehicle, log_path, _ = qgc
    box = MISSION.world.boxes[0]
    inside = tuple((np.asarray(box.min_m) + np.asarray(box.max_m)) / 2)
    points, commands = draw([(5, 5, 10), inside], [WAYPOINT, WAYPOINT])
    mark = len(gcs.statustexts)
    assert gcs.upload_mission(points, commands, target_component=1) == mavlink.MAV_MISSION_ACCEPTED
    text = wait_text(gcs, mark, "GOAL_IN_OBSTACLE")
    assert "uploaded mission not flown" in text and "cleared" in text
    end = time.monotonic() + TIMEOUT_S
    while vehicle.stored_items(0) and time.monotonic() < end:
        time.sleep(0.1)
    assert not vehicle.stored_items(0)  # replaced by nothing
    assert log_events(log_path, "uploaded_mission_cleared")[-1]["ok"]
