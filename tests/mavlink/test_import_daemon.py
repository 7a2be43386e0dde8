"""An imported map is served by the daemon: a request among OSM buildings (prisms: a rotated building, a
courtyard block) and a QGC fence's no-fly circle is planned, uploaded and read back equal on both mock
autopilots, every leg the vehicle stores clear of every prism."""

from __future__ import annotations

import numpy as np
import pytest
from daemon_rig import log_events, map_goal, spawn_loopback_daemon, stop_daemon

from arrt_mav.cli import main
from arrt_mav.collision import path_collision_free
from arrt_mav.frames import geodetic_to_enu
from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission
from import_files import ORIGIN_ARG, OsmWriter, fence_plan, rectangle

TIMEOUT_S = 90.0


def _imported_map(tmp_path):
    osm = OsmWriter()
    osm.way([(20, -10), (30, -5), (22, 12), (12, 7)], {"building": "yes", "height": "25"}, way_id=1)  # rotated
    outer = osm.way(rectangle(40, -15, 60, 15), way_id=2)
    inner = osm.way(rectangle(46, -5, 54, 5), way_id=3)
    osm.multipolygon(outer, [inner], {"building": "yes", "building:levels": "6"}, relation_id=900)  # courtyard
    (tmp_path / "town.osm").write_text(osm.text())
    (tmp_path / "fence.plan").write_text(fence_plan(circles=[(False, (75, 0), 6.0)]))
    assert main(["import", str(tmp_path / "town.osm"), str(tmp_path / "fence.plan"), "--out",
                 str(tmp_path / "town.yaml"), "--origin", ORIGIN_ARG]) == 0
    return tmp_path / "town.yaml"


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_daemon_plans_on_an_imported_map(tmp_path, autopilot, capsys):
    map_path = _imported_map(tmp_path)
    capsys.readouterr()
    mission = load_mission(map_path)
    assert len(mission.world.prisms) == 3
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}", autopilot=autopilot)).start()
    settings = {"log_format": "json", "worker": "thread", "takeoff_alt_m": 5.0}
    daemon, log_path = spawn_loopback_daemon(tmp_path, settings, ap_port, gcs_port, map_path)
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        goal_m = (90.0, 0.0, 10.0)  # beyond the rotated building, the courtyard block and the no-fly circle
        reply = gcs.request_plan_when_vehicle_known(map_goal(goal_m, mission.origin), wait_s=TIMEOUT_S,
                                                    timeout_s=TIMEOUT_S)
        assert reply.accepted, (reply, log_path.read_text()[-2000:])
        stored = [i for i in vehicle.reported_items(0) if i.command in (16, 21, 22) and (i.x or i.y)]
        lat = np.array([i.x for i in stored]) / 1e7
        lon = np.array([i.y for i in stored]) / 1e7
        alt = np.array([i.z for i in stored], dtype=float)
        if autopilot == "ardupilot":  # seq 0 is home (AMSL); the rest are relative to home
            lat, lon, alt = lat[1:], lon[1:], alt[1:]
        points = geodetic_to_enu(lat, lon, alt, mission.origin)
        points[:, 2] = np.maximum(points[:, 2], 0.0)  # the touchdown read back a fraction of a mm below the ground
        route = np.vstack([[0.0, 0.0, 0.0], points])
        assert np.linalg.norm(route[-2 if stored[-1].command == 21 else -1][:2] - np.array(goal_m[:2])) < 0.5
        assert path_collision_free(mission.world, route[1:])  # the takeoff climb is over the start, in free air
        assert log_events(log_path, "mission_verified")  # whole JSON lines: the running daemon's last may be half written
    finally:
        stop_daemon(daemon)
        gcs.close()
        vehicle.stop()
