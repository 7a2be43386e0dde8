"""The daemon against a vehicle nobody here wrote: MAVSDK 4.1's own vehicle side.

MAVSDK's ``mission_raw_server`` plugin stores an uploaded mission and serves downloads;
``telemetry_server`` publishes the position, home and landed state. The daemon plans a
request from a pymavlink GCS, uploads with MAVSDK MissionRaw, reads the mission back through
MAVSDK's own vehicle implementation and must end ACCEPTED, with the vehicle holding exactly
the mission the daemon planned (from its state file).
"""

from __future__ import annotations

import json
import math
import threading

import pytest
from daemon_rig import ROOT, map_goal, spawn_loopback_daemon, stop_daemon

from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.requests import Reason
from arrt_mav.mavlink.uploader import Tolerance, compare_items, to_wire
from arrt_mav.mission import MissionItem
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.world import load_mission

mavsdk = pytest.importorskip("mavsdk")
mission_raw_server = pytest.importorskip("mavsdk.plugins.mission_raw_server")
telemetry_server = pytest.importorskip("mavsdk.plugins.telemetry_server")

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 60.0


class MavsdkVehicle:
    """An autopilot made of MAVSDK's server plugins, standing on the ground at home."""

    def __init__(self, url: str, home: tuple[float, float, float]) -> None:
        from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe

        log_subscribe(lambda *a: True)  # keep MAVSDK's console quiet
        self.home = home
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
        self.sdk.add_any_connection(url)
        component = self.sdk.server_component_by_type(ComponentType.AUTOPILOT)
        self.missions = mission_raw_server.MissionRawServer(component)
        self.telemetry = telemetry_server.TelemetryServer(component)
        self.received: list[list] = []
        self._lock = threading.Lock()
        self.missions.subscribe_incoming_mission(self._on_mission)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._publish, daemon=True)
        self._thread.start()

    def _on_mission(self, result, plan, _user=None) -> None:
        with self._lock:
            self.received.append(list(plan.mission_items))

    def _publish(self) -> None:
        ts = telemetry_server
        lat, lon, alt = self.home
        while not self._stop.is_set():
            self.telemetry.publish_position(ts.Position(lat, lon, alt, 0.0), ts.VelocityNed(0.0, 0.0, 0.0),
                                            ts.Heading(0.0))
            # MAVSDK 4.1's publish_home multiplies the altitude by 1e-3 where it means 1e3
            # (metres -> HOME_POSITION's millimetres): pass metres x 1e6 to get it right.
            self.telemetry.publish_home(ts.Position(lat, lon, alt * 1e6, 0.0))
            self.telemetry.publish_extended_sys_state(ts.VtolState.UNDEFINED, ts.LandedState.ON_GROUND)
            self._stop.wait(0.2)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sdk.destroy()


def _heard(gcs: GcsClient, ids: tuple[int, int]) -> bool:
    try:
        gcs.wait_heartbeat(*ids, TIMEOUT_S)
        return True
    except Exception:
        return False


def goal(enu):
    return map_goal(enu, MISSION.origin)


def test_daemon_mission_is_accepted_after_readback_through_mavsdk_vehicle(tmp_path):
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    origin = MISSION.origin
    vehicle = MavsdkVehicle(f"udpout://127.0.0.1:{ap_port}", (origin.lat_deg, origin.lon_deg, origin.alt_amsl_m))
    daemon, log_path = spawn_loopback_daemon(tmp_path, {"upload_deadline_s": 40.0, "log_format": "json",
                                                        "worker": "thread"}, ap_port, gcs_port, MAP)
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    try:
        if daemon.poll() is not None or not _heard(gcs, (1, 195)):
            pytest.fail(f"daemon did not come up: {log_path.read_text()[-3000:]}")
        r = gcs.request_plan_when_vehicle_known(goal((50, 50, 50)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S, pause_s=0.3)
        assert r.accepted and r.reason == Reason.OK, (r, log_path.read_text()[-3000:])
        assert any("verified" in t for t in r.texts)
        doc = json.loads((tmp_path / "state" / "last-mission.json").read_text())
        planned = [MissionItem(*(math.nan if v is None else v for v in values)) for values in doc["items"]]
        with vehicle._lock:
            held = vehicle.received[-1]
        # What MAVSDK's vehicle side holds is the planned mission, field for field.
        assert compare_items([to_wire(i) for i in planned], held, Tolerance(autopilot="generic")) == []
        assert planned[0].command == 22 and planned[-1].command == 21  # takeoff ... land
    finally:
        stop_daemon(daemon)
        gcs.close()
        vehicle.close()
