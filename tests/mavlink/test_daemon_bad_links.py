"""The daemon on a vehicle link that duplicates every frame, both ways: duplicates are ignored
by sequence number before MAVSDK, the vehicle state and the routing see them, and each request
is uploaded, verified and ACCEPTED within a short (8 s) upload deadline."""

from __future__ import annotations

from daemon_rig import ROOT, differences, log_events, map_goal, spawn_loopback_daemon, stop_daemon

from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.faults import FaultSettings
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 60.0


def test_a_link_that_duplicates_every_frame_still_gets_each_mission_verified(tmp_path):
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}")).start()
    state_dir = tmp_path / "state"
    settings = {"upload_deadline_s": 8.0, "log_format": "json", "worker": "thread", "planner": "visibility"}
    daemon, log_path = spawn_loopback_daemon(tmp_path, settings, ap_port, gcs_port, MAP)
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        vehicle.set_faults(FaultSettings(seed=5, duplicate_in=1.0, duplicate_out=1.0))
        goals = [(46, 10, 10), (50, 50, 50), (15, 40, 20)]
        results = [gcs.request_plan_when_vehicle_known(map_goal(g, MISSION.origin), wait_s=TIMEOUT_S,
                                                       timeout_s=TIMEOUT_S) for g in goals]
        assert all(r.accepted for r in results), (results, log_path.read_text()[-3000:])
        assert differences(vehicle, state_dir) == []
    finally:
        stop_daemon(daemon)
        gcs.close()
        vehicle.stop()
    stopping = log_events(log_path, "stopping")[-1]
    assert stopping["autopilot_frames_dropped"]["duplicate"] > 50, stopping
