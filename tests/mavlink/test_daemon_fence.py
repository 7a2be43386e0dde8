"""The daemon plans inside the vehicle's own fence, on both mock autopilots: the fence stored on the vehicle
(as the firmware stores it) is downloaded, the route stays inside the inclusion zone and clear of the
exclusion zone, a goal outside the fence is refused with GOAL_OUTSIDE_FENCE, and a fence changed later (uploaded
through the daemon's GCS link, or where the daemon cannot see it) is the one the next request is checked against."""

from __future__ import annotations

import numpy as np
import pytest
from daemon_rig import log_events, map_goal, spawn_loopback_daemon, stop_daemon
from pymavlink.dialects.v20 import common as mavlink
from shapely.geometry import LineString, Point, Polygon

from arrt_mav.frames import geodetic_to_enu
from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.mission_protocol import MissionItemInt
from arrt_mav.mavlink.requests import Reason
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.vehicle_fence import CIRCLE_EXCLUSION, POLYGON_EXCLUSION, POLYGON_INCLUSION
from arrt_mav.world import load_mission
from import_files import ORIGIN, lat_lon, rectangle

TIMEOUT_S = 90.0
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
INCLUSION = rectangle(-25, -30, 50, 30)
EXCLUSION = rectangle(12, -8, 22, 8)  # across the straight line from the start (0, 0) to the goal (40, 0)

MAP = f"""name: fence-test
origin: {{lat: {ORIGIN[0]}, lon: {ORIGIN[1]}, alt: {ORIGIN[2]}}}
bounds: {{min: [-60, -60, 0], max: [60, 60, 40]}}
obstacles: []
vehicles:
  - {{id: uav1, start: [0, 0, 0], goal: [40, 0, 10]}}
planner: {{algorithm: adapted-rrt-exgwo, population: 10, iterations: 10, stations: 3, clearance_m: 0.0}}
"""


def _fence_items(polygons) -> list[MissionItemInt]:
    items = []
    for command, points in polygons:
        for x, y in points:
            lat, lon = lat_lon(x, y)
            items.append(MissionItemInt(len(items), 6, command, 0, 1, float(len(points)), 0.0, 0.0, 0.0,
                                        round(lat * 1e7), round(lon * 1e7), 0.0, FENCE))
    return items


def _route(vehicle, autopilot: str, origin) -> np.ndarray:
    stored = [i for i in vehicle.reported_items(0) if i.command in (16, 21, 22) and (i.x or i.y)]
    if autopilot == "ardupilot":  # seq 0 is home (AMSL); the rest are relative to home
        stored = stored[1:]
    points = geodetic_to_enu(np.array([i.x for i in stored]) / 1e7, np.array([i.y for i in stored]) / 1e7,
                             np.array([i.z for i in stored], dtype=float), origin)
    return np.vstack([[0.0, 0.0, 0.0], points])


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_daemon_plans_inside_the_vehicle_fence_and_refuses_a_goal_outside_it(tmp_path, autopilot):
    map_path = tmp_path / "map.yaml"
    map_path.write_text(MAP)
    mission = load_mission(map_path)
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}", autopilot=autopilot)).start()
    vehicle.set_stored_items(FENCE, _fence_items([(POLYGON_INCLUSION, INCLUSION), (POLYGON_EXCLUSION, EXCLUSION)]))
    settings = {"log_format": "json", "worker": "thread", "takeoff_alt_m": 5.0}
    daemon, log_path = spawn_loopback_daemon(tmp_path, settings, ap_port, gcs_port, map_path)
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        goal_m = (40.0, 0.0, 10.0)
        reply = gcs.request_plan_when_vehicle_known(map_goal(goal_m, mission.origin), wait_s=TIMEOUT_S,
                                                    timeout_s=TIMEOUT_S)
        assert reply.accepted, (reply, log_path.read_text()[-3000:])
        route = _route(vehicle, autopilot, mission.origin)
        assert np.linalg.norm(route[-1][:2] - np.array(goal_m[:2])) < 0.5 or np.linalg.norm(
            route[-2][:2] - np.array(goal_m[:2])) < 0.5
        legs = LineString(route[:, :2])
        assert not legs.intersects(Polygon(EXCLUSION)), route  # around the exclusion zone, at any height
        assert Polygon(INCLUSION).contains(legs), route  # inside the inclusion zone
        fences = [e for e in log_events(log_path) if e.get("event") == "vehicle_fence"]
        assert fences and fences[0]["zones"] == 2 and fences[0]["problem"] is None, fences
        assert "inclusion polygon of 4 vertices" in fences[0]["fence"]

        for outside_m in ((55.0, 0.0, 10.0), (17.0, 0.0, 30.0)):  # beyond the inclusion zone; above the exclusion
            reply = gcs.request_plan(map_goal(outside_m, mission.origin), timeout_s=TIMEOUT_S)
            assert reply.reason == Reason.GOAL_OUTSIDE_FENCE, (outside_m, reply)
            assert reply.result == mavlink.MAV_RESULT_DENIED
            assert any("outside the vehicle's fence" in t for t in reply.texts), reply.texts

        # a new fence through the daemon's GCS link: a no-fly circle on the goal; the next request is checked in it
        lat, lon = lat_lon(40.0, 0.0)
        assert gcs.upload_fence([(CIRCLE_EXCLUSION, 4.0, lat, lon)]) == mavlink.MAV_MISSION_ACCEPTED
        assert len(vehicle.stored_items(FENCE)) == 1
        reply = gcs.request_plan(map_goal(goal_m, mission.origin), timeout_s=TIMEOUT_S)
        assert reply.reason == Reason.GOAL_OUTSIDE_FENCE, reply
        reply = gcs.request_plan(map_goal((40.0, 10.0, 10.0), mission.origin), timeout_s=TIMEOUT_S)
        assert reply.accepted, (reply, log_path.read_text()[-3000:])
        route = _route(vehicle, autopilot, mission.origin)
        assert LineString(route[:, :2]).distance(Point(40.0, 0.0)) >= 4.0, route
        fences = [e for e in log_events(log_path) if e.get("event") == "vehicle_fence"]
        assert fences[-1]["zones"] == 1 and "exclusion circle, radius 4 m" in fences[-1]["fence"], fences

        # a fence changed where the daemon cannot see it (another radio): the download before the request finds it
        vehicle.set_stored_items(FENCE, _fence_items([(POLYGON_INCLUSION, rectangle(-25, -30, 30, 30))]))
        reply = gcs.request_plan(map_goal((40.0, 10.0, 10.0), mission.origin), timeout_s=TIMEOUT_S)
        assert reply.reason == Reason.GOAL_OUTSIDE_FENCE, reply
        assert [e["why"] for e in log_events(log_path) if e.get("event") == "vehicle_fence"][-1] == "request"
    finally:
        stop_daemon(daemon)
        gcs.close()
        vehicle.stop()
