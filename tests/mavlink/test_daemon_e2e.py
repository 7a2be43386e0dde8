"""End to end over loopback: mock vehicle + daemon (a subprocess) + a pymavlink GCS.

Every port is a free one picked by binding port 0; faults are switched on the running mock
vehicle, and after each fault the daemon must serve the next request.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from daemon_rig import ROOT, log_events, map_goal, spawn_daemon, stop_daemon
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.collision import path_collision_free
from arrt_mav.mavlink.daemon_config import DaemonConfig
from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.requests import Reason
from arrt_mav.mavlink.uploader import Tolerance, compare_items, from_wire, to_wire
from arrt_mav.mission import MissionItem, items_to_stations
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import World, load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
TIMEOUT_S = 60.0


@dataclass
class Rig:
    autopilot: str
    vehicle: MockVehicle
    daemon: subprocess.Popen
    gcs: GcsClient
    state_dir: Path
    log_path: Path
    notes: list | None = None  # sd_notify lines received, when started with a NOTIFY_SOCKET

    def goal(self, enu):
        return map_goal(enu, MISSION.origin)

    def request(self, enu, **kw):
        return self.gcs.request_plan(self.goal(enu), timeout_s=TIMEOUT_S, **kw)

    def log_events(self):
        return log_events(self.log_path)


MISSION = load_mission(MAP)


def start_rig(autopilot: str, tmp: Path, env: dict | None = None, worker: str = "process", map_path: Path = MAP,
              vehicle_config: dict | None = None) -> Rig:
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}", autopilot=autopilot,
                                            **(vehicle_config or {}))).start()
    config = tmp / "daemon.yaml"
    config.write_text(yaml.safe_dump({
        "state_dir": str(tmp / "state"), "upload_deadline_s": 40.0, "link_timeout_s": 2.0,
        "progress_interval_s": 0.5, "log_format": "json", "worker": worker,
    }))
    log_path = tmp / "daemon.log"
    daemon = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--gcs", f"udpin://127.0.0.1:{gcs_port}",
                           "--map", str(map_path), "--config", str(config)], log_path,
                          env={**os.environ, **(env or {})})
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    rig = Rig(autopilot, vehicle, daemon, gcs, tmp / "state", log_path)
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        gcs.wait_heartbeat(1, 1, TIMEOUT_S)
        r = rig.gcs.request_plan_when_vehicle_known(rig.goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert r.accepted, (r, log_path.read_text()[-2000:])
    except BaseException:
        stop_rig(rig)
        raise
    return rig


def stop_rig(rig: Rig) -> int | None:
    rc = stop_daemon(rig.daemon)
    rig.gcs.close()
    rig.vehicle.stop()
    return rc


class NotifyListener:
    """A NOTIFY_SOCKET read as systemd does, every notification as it comes."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.2)
        self.notes: list[str] = []
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._done.is_set():
            try:
                self.notes.extend(self.sock.recv(4096).decode().splitlines())
            except (socket.timeout, OSError):
                pass

    def wait_for(self, line: str, timeout_s: float = TIMEOUT_S) -> bool:
        end = time.monotonic() + timeout_s
        while line not in self.notes and time.monotonic() < end:
            time.sleep(0.05)
        return line in self.notes

    def close(self) -> None:
        self._done.set()
        self._thread.join(timeout=5)
        self.sock.close()


@pytest.fixture(scope="module")
def notify_listener(tmp_path_factory):
    listener = NotifyListener(tmp_path_factory.mktemp("notify") / "notify.sock")
    yield listener
    listener.close()


@pytest.fixture(scope="module")
def px4(tmp_path_factory, notify_listener):
    env = {"NOTIFY_SOCKET": str(notify_listener.path), "WATCHDOG_USEC": "1500000"}
    rig = start_rig("px4", tmp_path_factory.mktemp("px4"), env=env)
    rig.notes = notify_listener.notes
    yield rig
    stop_rig(rig)


@pytest.fixture(scope="module")
def ardupilot(tmp_path_factory):
    rig = start_rig("ardupilot", tmp_path_factory.mktemp("ardupilot"), worker="thread")
    yield rig
    stop_rig(rig)


def planned(rig: Rig) -> tuple[list[MissionItem], np.ndarray]:
    """The items the daemon built and the planner's stations (map frame), from its state file."""
    doc = json.loads((rig.state_dir / "last-mission.json").read_text(), parse_constant=pytest.fail)  # strict JSON
    items = [MissionItem(*(math.nan if v is None else v for v in values)) for values in doc["items"]]
    return items, np.asarray(doc["stations_m"], dtype=float)


def assert_stored_is_planned_and_free(rig: Rig, goal_enu) -> np.ndarray:
    stored = [from_wire(i) for i in rig.vehicle.stored_items(0)]
    planned_items, planned_stations = planned(rig)
    assert compare_items([to_wire(i) for i in planned_items], [to_wire(i) for i in stored]) == []
    stations = items_to_stations(stored, MISSION.origin)
    flown = np.vstack([[0.0, 0.0, 0.0], stations])  # the vehicle stands at home = map origin
    w = MISSION.world
    edge = World(tuple(np.subtract(w.bounds_min_m, 0.05)), tuple(np.add(w.bounds_max_m, 0.05)), w.boxes, w.clearance_m)
    assert path_collision_free(edge, flown), flown
    positional = [i for i in stored if i.is_positional and not (rig.autopilot == "ardupilot" and i.seq == 0)]
    assert len(positional) == len(stations)
    waypoints = np.array([s for s, i in zip(stations, positional) if i.command == mavlink.MAV_CMD_NAV_WAYPOINT])
    # The waypoints are the planner's stations after the start (the vehicle, on the ground here),
    # to the 1e-7 deg rounding of the wire, ending at the goal.
    np.testing.assert_allclose(planned_stations[0], (0.0, 0.0, 0.0), atol=0.02)
    np.testing.assert_allclose(waypoints, planned_stations[1:], atol=0.02)
    assert np.linalg.norm(waypoints[-1] - np.asarray(goal_enu)) < 0.05
    return stations


# ------------------------------------------------------------------ both flavours


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_accepted_mission_is_stored_as_planned_and_collision_free(flavour, request):
    rig = request.getfixturevalue(flavour)
    progress = []
    r = rig.request((50, 50, 50), on_progress=progress.append)
    assert r.accepted and r.reason == Reason.OK, r
    assert progress and progress == sorted(progress)
    assert any("verified" in t for t in r.texts)
    stored = rig.vehicle.stored_items(0)
    if flavour == "ardupilot":
        assert stored[0].command == mavlink.MAV_CMD_NAV_WAYPOINT and stored[0].frame == mavlink.MAV_FRAME_GLOBAL_INT
        assert stored[1].command == mavlink.MAV_CMD_NAV_TAKEOFF
    else:
        assert stored[0].command == mavlink.MAV_CMD_NAV_TAKEOFF
    assert stored[-1].command == mavlink.MAV_CMD_NAV_LAND
    assert_stored_is_planned_and_free(rig, (50, 50, 50))
    # The GCS reads the same mission from the autopilot, routed through the daemon, as the
    # firmware reports it (ArduPilot: frame 3, params rebuilt, its own home at seq 0).
    downloaded = rig.gcs.download_mission()
    assert compare_items([to_wire(from_wire(i)) for i in stored], [to_wire(from_wire(i)) for i in downloaded],
                         Tolerance.for_autopilot(flavour)) == []


def test_gcs_sees_daemon_and_autopilot(px4):
    heard = px4.gcs.heard()
    assert (1, 195) in heard and (1, 1) in heard
    types = px4.gcs.heartbeat_types()
    assert types[(1, 195)] == mavlink.MAV_TYPE_ONBOARD_CONTROLLER  # DESIGN.md §2
    assert types[(1, 1)] == mavlink.MAV_TYPE_QUADROTOR


def test_stopping_does_not_wait_for_a_leg_being_planned():
    # SIGTERM in the middle of a long leg: the worker process is ended, not waited for.
    import concurrent.futures
    import multiprocessing

    from arrt_mav.mavlink.daemon import close_pool

    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    try:
        assert pool.submit(os.getpid).result(timeout=TIMEOUT_S) != os.getpid()  # the worker is up
        busy = pool.submit(time.sleep, 60)
        procs = list(pool._processes.values())
        time.sleep(0.2)
        close_pool(pool)
        for proc in procs:  # ended, not waited for: a wait would take the leg's 60 s (the join only stops a hang)
            proc.join(timeout=TIMEOUT_S)
            assert not proc.is_alive()
        with pytest.raises(Exception):
            busy.result(timeout=10)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


# ------------------------------------------------------------------ faults (PX4 rig)


def test_lossy_vehicle_link_still_verifies(px4):
    stats = px4.vehicle.link_stats
    before = (stats.dropped_in, stats.dropped_out)
    px4.vehicle.update_faults(drop_in=0.2, drop_out=0.2, seed=11)
    try:
        r = px4.request((15, 40, 20))
    finally:
        px4.vehicle.update_faults(drop_in=0.0, drop_out=0.0)
    stats = px4.vehicle.link_stats
    after = (stats.dropped_in, stats.dropped_out)
    assert r.accepted, r
    assert after[0] > before[0] and after[1] > before[1]  # the link really was lossy
    assert_stored_is_planned_and_free(px4, (15, 40, 20))
    assert px4.request((46, 10, 10)).accepted


def test_vehicle_nack_gives_upload_failed(px4):
    px4.vehicle.update_faults(forced_result=mavlink.MAV_MISSION_NO_SPACE)
    try:
        r = px4.request((15, 40, 20))
    finally:
        px4.vehicle.update_faults(forced_result=None)
    assert r.result == mavlink.MAV_RESULT_FAILED and r.reason == Reason.UPLOAD_FAILED, r
    assert any("NO_SPACE" in t for t in r.texts), r.texts
    assert px4.request((46, 10, 10)).accepted


@pytest.mark.parametrize("code", [mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_OPERATION_CANCELLED])
def test_vehicle_ending_the_transfer_is_upload_failed_not_timeout(px4, code):
    px4.vehicle.update_faults(forced_result=code, forced_result_after_items=2)
    try:
        r = px4.request((15, 40, 20))
    finally:
        px4.vehicle.update_faults(forced_result=None, forced_result_after_items=0)
    assert r.result == mavlink.MAV_RESULT_FAILED and r.reason == Reason.UPLOAD_FAILED, r
    name = mavlink.enums["MAV_MISSION_RESULT"][code].name.removeprefix("MAV_MISSION_")
    assert any(name in t for t in r.texts), r.texts
    assert px4.request((46, 10, 10)).accepted


def test_corrupted_read_back_fails_and_restores_the_previous_mission(px4):
    assert px4.request((46, 10, 10)).accepted
    before = [to_wire(from_wire(i)) for i in px4.vehicle.stored_items(0)]
    # Every upload attempt (the rig runs with the default number) is stored 1 m off; the restore is not.
    px4.vehicle.update_faults(corrupt_uploads=DaemonConfig.upload_attempts)
    try:
        r = px4.request((15, 40, 20))
    finally:
        px4.vehicle.update_faults(corrupt_uploads=0)
    assert r.result == mavlink.MAV_RESULT_FAILED and r.reason == Reason.VERIFY_MISMATCH, r
    assert any("previous mission restored" in t for t in r.texts), r.texts
    after = [to_wire(from_wire(i)) for i in px4.vehicle.stored_items(0)]
    assert compare_items(before, after) == []


def test_silent_vehicle_fails_within_deadline_then_recovers(px4):
    px4.vehicle.silent = True
    try:
        r = px4.request((15, 40, 20))
    finally:
        px4.vehicle.silent = False
    assert r.result == mavlink.MAV_RESULT_FAILED and r.reason == Reason.UPLOAD_TIMEOUT, r
    deadline = time.monotonic() + TIMEOUT_S
    while True:  # the link comes back with the next heartbeats
        r = px4.request((46, 10, 10))
        if r.accepted or time.monotonic() > deadline:
            break
        assert r.reason in (Reason.NO_VEHICLE, Reason.NO_POSITION), r
        time.sleep(0.3)
    assert r.accepted, r


# ------------------------------------------------------------------ bad requests (PX4 rig)


def test_bad_requests_are_refused_and_serving_goes_on(px4):
    cases = [
        ((30, 30, 30), {}, Reason.GOAL_IN_OBSTACLE),
        ((60, 10, 10), {}, Reason.OUT_OF_BOUNDS),
        ((46, 10, math.nan), {}, Reason.INVALID_VALUE),
        ((46, 10, 10), {"frame": mavlink.MAV_FRAME_GLOBAL_INT}, Reason.UNSUPPORTED_FRAME),
        ((46, 10, 10), {"target": (0, 195)}, Reason.WRONG_TARGET),
    ]
    for goal, kw, reason in cases:
        if math.isnan(goal[2]):
            lat, lon, _ = px4.goal((goal[0], goal[1], 10))
            r = px4.gcs.request_plan((lat, lon, math.nan), timeout_s=TIMEOUT_S, **kw)
        else:
            r = px4.request(goal, **kw)
        assert r.reason == reason, (goal, r)
        assert r.result == mavlink.MAV_RESULT_DENIED
        assert any(reason.name in t for t in r.texts), r.texts
    assert px4.request((46, 10, 10)).accepted


def test_local_ned_goal(px4):
    r = px4.gcs.request_plan((10.0, 46.0, -10.0), frame=mavlink.MAV_FRAME_LOCAL_NED, timeout_s=TIMEOUT_S)
    assert r.accepted, r
    assert_stored_is_planned_and_free(px4, (46, 10, 10))


def test_busy_while_planning(px4):
    px4.vehicle.update_faults(delay_in_s=0.1, delay_out_s=0.1)  # a slow link keeps the first request running
    try:
        px4.gcs.drain()
        px4.gcs.send(px4.gcs.request_message(px4.goal((15, 40, 20)), request_id=900))
        first = px4.gcs.wait_ack(TIMEOUT_S)
        assert first is not None and first.result == mavlink.MAV_RESULT_IN_PROGRESS
        px4.gcs.send(px4.gcs.request_message(px4.goal((46, 10, 10)), request_id=901))
        finals = []
        while len(finals) < 2:
            ack = px4.gcs.wait_ack(TIMEOUT_S, final_only=True)
            assert ack is not None
            finals.append(ack)
    finally:
        px4.vehicle.update_faults(delay_in_s=0.0, delay_out_s=0.0)
    busy, done = finals
    assert busy.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and busy.result_param2 == Reason.BUSY
    assert done.result == mavlink.MAV_RESULT_ACCEPTED


def test_sparse_mission_every_leg_planned(px4):
    waypoints = [px4.goal((15, 40, 20)), px4.goal((50, 50, 50))]
    r = px4.gcs.upload_sparse(waypoints, timeout_s=TIMEOUT_S)
    assert r.mission_ack == mavlink.MAV_MISSION_ACCEPTED and r.accepted, r
    stations = assert_stored_is_planned_and_free(px4, (50, 50, 50))
    assert np.min(np.linalg.norm(stations - np.array([15, 40, 20]), axis=1)) < 0.05
    bad = px4.gcs.upload_sparse([px4.goal((15, 40, 20)), px4.goal((30, 30, 30))], timeout_s=TIMEOUT_S)
    assert bad.mission_ack == mavlink.MAV_MISSION_DENIED and bad.reason == Reason.GOAL_IN_OBSTACLE


def test_systemd_notify_sighup_reload_and_clean_sigterm(px4, notify_listener):
    # Last test of the PX4 rig: it ends the daemon.
    assert notify_listener.wait_for("READY=1")
    assert notify_listener.wait_for("WATCHDOG=1")
    px4.daemon.send_signal(signal.SIGHUP)
    deadline = time.monotonic() + TIMEOUT_S
    while not any(e.get("event") == "map_reloaded" for e in px4.log_events()):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert px4.request((46, 10, 10)).accepted
    px4.daemon.send_signal(signal.SIGTERM)
    assert px4.daemon.wait(timeout=20) == 0
    assert notify_listener.wait_for("STOPPING=1", 5.0)
    notes = notify_listener.notes
    assert notes.index("READY=1") < notes.index("STOPPING=1")
    assert any(e.get("event") == "stopped" for e in px4.log_events())
    assert (px4.state_dir / "last-mission.plan").is_file()


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_unit_file_verifies(tmp_path):
    # The unit names the install location (/opt/arrt-mav); verify checks that ExecStart
    # exists, so point it at this checkout's console script, changing nothing else.
    unit = (ROOT / "systemd" / "arrt-mav.service").read_text()
    exe = Path(sys.executable).parent / "arrt-mav"
    if not exe.exists():
        pytest.skip("arrt-mav console script not installed in this environment")
    (tmp_path / "arrt-mav.service").write_text(unit.replace("/opt/arrt-mav/bin/arrt-mav", str(exe)))
    done = subprocess.run(["systemd-analyze", "verify", str(tmp_path / "arrt-mav.service")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    for key in ("Type=notify", "WatchdogSec=", "Restart=on-failure", "NoNewPrivileges=yes", "ProtectSystem=strict",
                "ProtectHome=yes", "PrivateTmp=yes", "StateDirectory=", "RestrictAddressFamilies=", "User=arrt-mav",
                "DeviceAllow=char-ttyAMA rw", "DeviceAllow=char-ttyTHS rw", "SyslogLevelPrefix=yes"):
        assert key in unit
    # A finite start timeout (with no flight controller attached the boot must still go on), long
    # enough for a first start to compile the planner on a Pi-class core (docs/systemd.md).
    (timeout,) = [line.split("=", 1)[1] for line in unit.splitlines() if line.startswith("TimeoutStartSec=")]
    assert timeout.isdigit() and 600 <= int(timeout) <= 1800
    security = subprocess.run(["systemd-analyze", "security", "--offline=true", str(tmp_path / "arrt-mav.service")],
                              capture_output=True, text=True, timeout=60)
    exposure = [line for line in security.stdout.splitlines() if "Overall exposure level" in line]
    if exposure:  # systemd >= 250 has --offline
        assert float(exposure[0].split(":")[1].split()[0]) <= 1.5, exposure


def test_daemon_config_file_and_errors(tmp_path):
    from arrt_mav.mavlink.daemon import DaemonConfigError, load_daemon_config

    cfg = load_daemon_config(ROOT / "systemd" / "arrt-mav.yaml", map_path=str(MAP))
    assert cfg.autopilot_url.startswith("udpin://127.0.0.1") and cfg.end_action == "land"
    assert load_daemon_config(None, autopilot_url="udpin://127.0.0.1:1", gcs_url="udpin://127.0.0.1:2",
                              map_path=str(MAP), planner="visibility").planner == "visibility"
    bad = tmp_path / "bad.yaml"
    bad.write_text("autopilot_url: udpin://127.0.0.1:1\nend_action: crash\n")
    with pytest.raises(DaemonConfigError, match="end_action"):
        load_daemon_config(bad, gcs_url="udpin://127.0.0.1:2", map_path=str(MAP))
    bad.write_text("colour: red\n")
    with pytest.raises(DaemonConfigError, match="unknown setting"):
        load_daemon_config(bad)
    assert load_daemon_config(None, autopilot_url="udpin://127.0.0.1:1", map_path=str(MAP)).gcs_url is None
    with pytest.raises(DaemonConfigError, match="map_path"):
        load_daemon_config(None, autopilot_url="udpin://127.0.0.1:1")
    with pytest.raises(DaemonConfigError, match="must differ from autopilot_url"):
        load_daemon_config(None, autopilot_url="udpin://127.0.0.1:1", gcs_url="udpin://127.0.0.1:1", map_path=str(MAP))


def test_bad_link_url_exits_2_with_the_url_and_no_traceback():
    done = subprocess.run(
        [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", "udpin://999.1.1.1:1",
         "--gcs", f"udpin://127.0.0.1:{free_udp_port()}", "--map", str(MAP), "--log-format", "text"],
        cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 2, done.stderr
    assert "cannot open the autopilot link udpin://999.1.1.1:1" in done.stderr
    assert "Traceback" not in done.stderr and "never retrieved" not in done.stderr, done.stderr


def test_autopilot_of_another_system_id_is_reported(tmp_path):
    # A vehicle with system id 2 and the daemon left at 1: every request would get NO_VEHICLE.
    ap = free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap}", sysid=2)).start()
    log_path = tmp_path / "daemon.log"
    with log_path.open("w") as log_file:
        daemon = subprocess.Popen(
            [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", f"udpin://127.0.0.1:{ap}",
             "--gcs", f"udpin://127.0.0.1:{free_udp_port()}", "--map", str(MAP)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log_file)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        mismatch = []
        while not mismatch and time.monotonic() < deadline and daemon.poll() is None:
            time.sleep(0.2)
            mismatch = log_events(log_path, "system_id_mismatch")  # whole lines only: the daemon is writing
        assert mismatch and mismatch[0]["autopilot_sysid"] == 2 and mismatch[0]["system_id"] == 1, log_path.read_text()[-2000:]
    finally:
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(timeout=20) == 0
        vehicle.stop()


def test_a_failed_daemon_task_stops_it_with_exit_1():
    import asyncio

    from arrt_mav.mavlink.daemon import Daemon, DaemonConfig

    async def go():
        daemon = Daemon(DaemonConfig("udpin://127.0.0.1:1", "udpin://127.0.0.1:2", str(MAP)), MISSION)

        async def deaf():
            raise RuntimeError("subscription ended")

        task = asyncio.create_task(deaf())
        task.add_done_callback(daemon._on_task_done)
        await asyncio.wait_for(daemon._stop.wait(), 10)
        return daemon._exit_code

    assert asyncio.run(go()) == 1


def test_sd_notify_never_blocks_when_nobody_reads(tmp_path, monkeypatch):
    from arrt_mav.mavlink.daemon import SdNotify

    path = tmp_path / "n.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    try:
        monkeypatch.setenv("NOTIFY_SOCKET", str(path))
        monkeypatch.setenv("WATCHDOG_USEC", "2000000")
        monkeypatch.delenv("WATCHDOG_PID", raising=False)
        notify = SdNotify()
        assert notify.enabled and notify.watchdog_s == 2.0
        for _ in range(500):  # far more than the socket queue holds: a blocking send would hang here
            notify.notify("WATCHDOG=1")
        assert sock.recv(100) == b"WATCHDOG=1"
        notify.close()
    finally:
        sock.close()


def test_ready_without_an_autopilot_and_waiting_status(tmp_path):
    # No flight controller attached: READY=1 once links and map are up, STATUS says it waits.
    listener = NotifyListener(tmp_path / "n.sock")
    try:
        daemon = subprocess.Popen(
            [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", f"udpin://127.0.0.1:{free_udp_port()}",
             "--map", str(MAP)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env={**os.environ, "NOTIFY_SOCKET": str(listener.path)})
        try:
            assert listener.wait_for("READY=1"), listener.notes
            assert "STATUS=waiting for autopilot" in listener.notes, listener.notes
        finally:
            daemon.send_signal(signal.SIGTERM)
            assert daemon.wait(timeout=20) == 0
    finally:
        listener.close()


@pytest.mark.parametrize("text, setting", [
    ("iterations: -1\n", "iterations"),
    ("seed: abc\n", "seed"),
    ("population: 0\n", "population"),
    ("system_id: one\n", "system_id"),
    ("upload_deadlin_s: 3\n", "did you mean 'upload_deadline_s'"),
    ("upload_attempts: 2.5\n", "upload_attempts"),
    ("allowed_gcs_system_ids: [255, x]\n", "allowed_gcs_system_ids"),
    ("on_failure: keep\n", "on_failure"),
])
def test_bad_setting_exits_2_before_ready_naming_it(tmp_path, text, setting):
    config = tmp_path / "d.yaml"
    config.write_text(f"autopilot_url: udpin://127.0.0.1:{free_udp_port()}\nmap_path: {MAP}\n{text}")
    listener = NotifyListener(tmp_path / "n.sock")
    try:
        done = subprocess.run([sys.executable, "-m", "arrt_mav.mavlink.daemon", "--config", str(config)],
                              cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S,
                              env={**os.environ, "NOTIFY_SOCKET": str(listener.path)})
        time.sleep(0.2)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and setting in lines[0], done.stderr
        assert "READY=1" not in listener.notes
    finally:
        listener.close()
