"""A corrupted read-back ends FAILED and leaves the previous mission on the vehicle, for both autopilots.

The mock vehicle's ``corrupt_uploads`` fault stores every upload attempt 1 m off what it
acknowledged; the daemon must answer VERIFY_MISMATCH, and the uploader must have put the
mission flown before back on the vehicle (read back equal).
"""

from __future__ import annotations

import pytest
from daemon_rig import ROOT, map_goal, spawn_loopback_daemon, stop_daemon

from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.requests import Reason
from arrt_mav.mavlink.uploader import Tolerance, compare_items
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 60.0
ATTEMPTS = 2


def goal(enu):
    return map_goal(enu, MISSION.origin)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_corrupted_readback_fails_and_the_previous_mission_is_restored(tmp_path, autopilot):
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}", autopilot=autopilot)).start()
    settings = {"upload_deadline_s": 40.0, "upload_attempts": ATTEMPTS, "log_format": "json", "worker": "thread"}
    daemon, log_path = spawn_loopback_daemon(tmp_path, settings, ap_port, gcs_port, MAP)
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        # the first mission, verified
        first = gcs.request_plan_when_vehicle_known(goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert first.accepted, (first, log_path.read_text()[-2000:])
        before = vehicle.reported_items(0)
        vehicle.update_faults(corrupt_uploads=ATTEMPTS)  # every attempt at the next mission is stored 1 m off
        second = gcs.request_plan(goal((50, 50, 50)), timeout_s=TIMEOUT_S)
        assert not second.accepted and second.reason == Reason.VERIFY_MISMATCH, second
        after = vehicle.reported_items(0)
        tol = Tolerance.for_autopilot(autopilot)
        assert len(after) == len(before) and compare_items(before, after, tol) == []
        uploads = [e for e in vehicle.mission_events() if e.kind == "upload" and e.ok]
        assert len(uploads) == 1 + ATTEMPTS + 1  # first, the corrupted attempts, the restore
    finally:
        stop_daemon(daemon)
        gcs.close()
        vehicle.stop()
