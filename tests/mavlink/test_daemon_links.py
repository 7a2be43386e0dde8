"""The daemon's two links end to end (mock vehicle + daemon subprocess + pymavlink GCS on loopback):
telemetry is believed only from the autopilot link, requests only from the GCS link, and a
signed GCS link takes only frames signed with its key."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from daemon_rig import ROOT, UdpHub, differences, log_events, map_goal, spawn_daemon, stop_daemon
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.gcs_client import GcsClient, GcsError
from arrt_mav.mavlink.requests import Reason
from arrt_mav.mavlink.uploader import from_wire
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 60.0
KEY = bytes(range(32))


def goal(enu):
    return map_goal(enu, MISSION.origin)


class Daemon:
    def __init__(self, tmp: Path, *extra: str) -> None:
        self.ap_port, self.gcs_port = free_udp_port(), free_udp_port()
        self.vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{self.ap_port}")).start()
        self.log_path = tmp / "daemon.log"
        self.state_dir = tmp / "state"
        self.proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{self.ap_port}", "--gcs",
                                  f"udpin://127.0.0.1:{self.gcs_port}", "--map", str(MAP), "--log-format", "json",
                                  *extra], self.log_path, env={**os.environ, "STATE_DIRECTORY": str(self.state_dir)})

    def gcs(self, **kw) -> GcsClient:
        return GcsClient(f"udpout://127.0.0.1:{self.gcs_port}", **kw).start()

    def serve_first(self, gcs: GcsClient) -> None:
        """Wait until the daemon plans (it has the vehicle's position), with one ACCEPTED request."""
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        r = gcs.request_plan_when_vehicle_known(goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert r.accepted, (r, self.log_path.read_text()[-2000:])

    def events(self, name: str) -> list[dict]:
        return log_events(self.log_path, name)

    def stop(self) -> int | None:
        rc = stop_daemon(self.proc)
        self.vehicle.stop()
        return rc


def assert_sender_refused(d: Daemon, why: str, **gcs_kw) -> None:
    """A request from a new GCS (`gcs_kw`) is DENIED SENDER_NOT_ALLOWED with `why` in its STATUSTEXT."""
    other = d.gcs(**gcs_kw)
    try:
        r = other.request_plan(goal((46, 10, 10)), timeout_s=TIMEOUT_S)
    finally:
        other.close()
    assert r.result == mavlink.MAV_RESULT_DENIED and r.reason == Reason.SENDER_NOT_ALLOWED, r
    assert any(why in t for t in r.texts), r.texts


def serving(d: Daemon, **gcs_kw):
    """A module fixture's body: (daemon, a GCS with `gcs_kw`) once a first request was served; stopped after."""
    gcs = d.gcs(**gcs_kw)
    try:
        d.serve_first(gcs)
        yield d, gcs
    finally:
        gcs.close()
        d.stop()


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    yield from serving(Daemon(tmp_path_factory.mktemp("plain")))


def planned_stations(d: Daemon) -> np.ndarray:
    doc = json.loads((d.state_dir / "last-mission.json").read_text())
    return np.asarray(doc["stations_m"], dtype=float)


class Spoofer:
    """Claims to be the autopilot (1, 1) on the GCS link: airborne, elsewhere, another home."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(None, 1, 1)

    def burst(self) -> None:
        lat, lon, _ = goal((20, 5, 0))
        for msg in (
            mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0,
                                              mavlink.MAV_STATE_ACTIVE, 3),
            mavlink.MAVLink_global_position_int_message(0, int(lat * 1e7), int(lon * 1e7), 518000, 30000, 0, 0, 0, 0),
            mavlink.MAVLink_extended_sys_state_message(0, mavlink.MAV_LANDED_STATE_IN_AIR),
            mavlink.MAVLink_home_position_message(int(lat * 1e7), int(lon * 1e7), 600000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0),
        ):
            self.send(msg)

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)
        self.mav.seq = (self.mav.seq + 1) % 256

    def close(self) -> None:
        self.sock.close()


def test_telemetry_spoofed_on_the_gcs_link_is_ignored(plain):
    d, gcs = plain
    spoofer = Spoofer(d.gcs_port)
    try:
        for _ in range(20):  # the fake airborne start is sent well before and during the request
            spoofer.burst()
            time.sleep(0.02)
        gcs.send(gcs.request_message(goal((50, 50, 50)), request_id=500))
        for _ in range(20):
            spoofer.burst()
            time.sleep(0.02)
        ack = gcs.wait_ack(TIMEOUT_S, final_only=True)
    finally:
        spoofer.close()
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
    stored = [from_wire(i) for i in d.vehicle.stored_items(0)]
    assert stored[0].command == mavlink.MAV_CMD_NAV_TAKEOFF  # planned from the ground, where the vehicle is
    np.testing.assert_allclose(planned_stations(d)[0], (0.0, 0.0, 0.0), atol=0.02)


def autopilot_version_without_mission_int() -> object:
    """What tells MAVSDK the autopilot speaks no MISSION_INT (so every MissionRaw transfer fails)."""
    caps = mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    return mavlink.MAVLink_autopilot_version_message(caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18)


def assert_holds_what_was_planned(d: Daemon, request_id: int) -> None:
    """A request from the ground ends ACCEPTED; the vehicle holds the planned mission, from where it stands."""
    gcs = d.gcs(system_id=254)
    try:
        r = gcs.request_plan(goal((50, 50, 50)), request_id=request_id, timeout_s=TIMEOUT_S)
    finally:
        gcs.close()
    assert r.accepted, (r, d.log_path.read_text()[-3000:])
    assert differences(d.vehicle, d.state_dir) == []
    stored = [from_wire(i) for i in d.vehicle.stored_items(0)]
    assert stored[0].command == mavlink.MAV_CMD_NAV_TAKEOFF  # planned from the ground, where the vehicle is
    np.testing.assert_allclose(planned_stations(d)[0], (0.0, 0.0, 0.0), atol=0.02)


def test_autopilot_version_from_another_local_sender_does_not_reach_mavsdk(plain):
    # Another program on the companion sends to the UDP autopilot port, claiming to be (1, 1).
    d, _ = plain
    spoofer = Spoofer(d.ap_port)
    try:
        for _ in range(5):
            spoofer.send(autopilot_version_without_mission_int())
            time.sleep(0.05)
    finally:
        spoofer.close()
    assert_holds_what_was_planned(d, 510)
    assert d.vehicle.stored_items(0)


def test_second_sender_on_the_autopilot_link_is_not_believed(plain):
    # Its position (airborne at (20, 5, 30)) would start the route in the air without a takeoff.
    d, _ = plain
    spoofer = Spoofer(d.ap_port)
    stop = threading.Event()
    thread = threading.Thread(target=lambda: [(spoofer.burst(), time.sleep(0.02)) for _ in iter(stop.is_set, True)])
    thread.start()
    try:
        time.sleep(0.5)
        assert_holds_what_was_planned(d, 511)
    finally:
        stop.set()
        thread.join()
        spoofer.close()


def test_nav_pathplanning_81_to_component_195_is_accepted(plain):
    d, gcs = plain
    r = gcs.request_plan(goal((15, 40, 20)), command=mavlink.MAV_CMD_NAV_PATHPLANNING,
                         frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, timeout_s=TIMEOUT_S)
    assert r.accepted, r
    assert differences(d.vehicle, d.state_dir) == []
    assert gcs.heartbeat_types()[(1, mavlink.MAV_COMP_ID_PATHPLANNER)] == mavlink.MAV_TYPE_ONBOARD_CONTROLLER


def test_gcs_with_the_vehicles_system_id_gets_a_reason(plain):
    d, _ = plain
    assert_sender_refused(d, "vehicle's own", system_id=1, component_id=190)


def test_infinite_goal_is_named_inf(plain):
    _, gcs = plain
    lat, lon, _ = goal((46, 10, 10))
    r = gcs.request_plan((lat, lon, math.inf), timeout_s=TIMEOUT_S)
    assert r.reason == Reason.INVALID_VALUE, r
    assert any("is inf" in t for t in r.texts), r.texts


def test_routing_still_reaches_the_autopilot(plain):
    d, gcs = plain
    assert len(gcs.download_mission()) == len(d.vehicle.stored_items(0))
    assert (1, 1) in gcs.heard() and (1, 195) in gcs.heard()


# ------------------------------------------------------------------ signing and the allow-list


@pytest.fixture(scope="module")
def signed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("signed")
    key_file = tmp / "gcs.key"
    key_file.write_text(KEY.hex() + "\n")
    key_file.chmod(0o600)
    yield from serving(Daemon(tmp, "--signing-key", str(key_file), "--allow-gcs", "255,250"), signing_key=KEY)


def _no_answer(client: GcsClient, request_id: int) -> bool:
    try:
        client.request_plan(goal((46, 10, 10)), request_id=request_id, timeout_s=3.0)
    except GcsError:
        return True
    return False


def test_signed_requests_are_served_and_replies_signed(signed):
    _, gcs = signed
    # The client takes only signed frames: hearing the daemon at all proves it signs.
    r = gcs.request_plan(goal((15, 40, 20)), timeout_s=TIMEOUT_S)
    assert r.accepted, r
    assert gcs._conn.mav.signing.goodsig_count > 0


def test_unsigned_and_wrongly_signed_requests_are_dropped_and_counted(signed):
    d, _ = signed
    unsigned = d.gcs()
    wrong = d.gcs(signing_key=bytes(32))
    try:
        assert _no_answer(unsigned, 600)
        assert _no_answer(wrong, 601)
    finally:
        unsigned.close()
        wrong.close()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        drops = d.events("gcs_frames_dropped")
        if drops and drops[-1].get("unsigned", 0) > 0 and drops[-1].get("bad_signature", 0) > 0:
            break
        time.sleep(0.3)
    assert drops and drops[-1]["unsigned"] > 0 and drops[-1]["bad_signature"] > 0, drops


def test_replayed_signed_frame_is_dropped(signed):
    d, gcs = signed
    from pymavlink.dialects.v20 import ardupilotmega

    mav = ardupilotmega.MAVLink(None, 255, 190)
    mav.signing.secret_key = KEY
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    mav.signing.link_id = 7
    frame = gcs.request_message(goal((15, 40, 20)), request_id=700).pack(mav)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        gcs.drain()
        sock.sendto(frame, ("127.0.0.1", d.gcs_port))
        first = gcs.wait_ack(TIMEOUT_S, final_only=True)
        assert first is not None and first.result == mavlink.MAV_RESULT_ACCEPTED, first
        before = d.events("gcs_frames_dropped")
        time.sleep(0.2)
        for _ in range(3):
            sock.sendto(frame, ("127.0.0.1", d.gcs_port))  # the same bytes again: a replay
        assert gcs.wait_ack(3.0) is None  # not even the replayed final: the frame never got in
    finally:
        sock.close()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        drops = d.events("gcs_frames_dropped")
        if drops and drops[-1].get("replayed", 0) >= 3:
            break
        time.sleep(0.3)
    assert drops[-1].get("replayed", 0) >= 3 and drops != before, drops


def _wait_dropped(d: Daemon, why: str, at_least: int, send=lambda: None) -> list[dict]:
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        send()
        drops = d.events("gcs_frames_dropped")
        if drops and drops[-1].get(why, 0) >= at_least:
            break
        time.sleep(0.3)
    return drops


def test_the_daemons_own_signed_frames_sent_back_are_dropped(signed):
    # A host on the GCS link hears the daemon's signed frames (its heartbeats as (1, 195), the
    # autopilot's re-signed as (1, 1)) and sends them back: they must not start a stream and reach
    # the autopilot.
    d, gcs = signed
    listener = GcsClient(f"udpout://127.0.0.1:{d.gcs_port}", signing_key=KEY, system_id=250).start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    captured: list[bytes] = []
    try:
        # Join as a peer with one good signed heartbeat, then record what the daemon sends us.
        mav = mavlink.MAVLink(None, 250, 190)
        mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = KEY, True, 3
        mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        sock.sendto(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav), ("127.0.0.1", d.gcs_port))
        deadline = time.monotonic() + 30  # until both kinds came: the daemon's own and the autopilot's
        while time.monotonic() < deadline and not (len(captured) >= 10 and {(1, 1), (1, 195)} <= {
                (raw[5], raw[6]) for raw in captured}):
            try:
                captured.append(sock.recv(65535))
            except OSError:
                continue
        assert captured and all(raw[0] == 0xFD and raw[2] & 1 for raw in captured)
        assert {(raw[5], raw[6]) for raw in captured} >= {(1, 1), (1, 195)}

        def send_back():
            for raw in captured:
                sock.sendto(raw, ("127.0.0.1", d.gcs_port))

        drops = _wait_dropped(d, "reflected", len(captured), send_back)
    finally:
        sock.close()
        listener.close()
    assert drops and drops[-1]["reflected"] >= len(captured), drops
    assert drops[-1].get("replayed", 0) == 0 or drops[-1]["replayed"] < drops[-1]["reflected"]


def test_a_frame_dated_a_day_ahead_is_refused_and_moves_no_clock(signed):
    d, _ = signed
    mav = mavlink.MAVLink(None, 250, 190)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = KEY, True, 9
    mav.signing.timestamp = int((time.time() + 86400 - 1420070400) * 100_000)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        heartbeat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
        drops = _wait_dropped(d, "future", 1, lambda: sock.sendto(heartbeat.pack(mav), ("127.0.0.1", d.gcs_port)))
    finally:
        sock.close()
    assert drops and drops[-1]["future"] >= 1, drops
    # A GCS starting now is a new stream at today's time: still served, not dropped as replayed.
    fresh = d.gcs(signing_key=KEY, system_id=250, component_id=191)
    try:
        r = fresh.request_plan(goal((15, 40, 20)), timeout_s=TIMEOUT_S)
    finally:
        fresh.close()
    assert r.accepted, r


def test_sender_outside_the_allow_list_is_denied(signed):
    d, _ = signed
    assert_sender_refused(d, "allowed_gcs_system_ids", system_id=42, signing_key=KEY)


def test_key_file_readable_by_others_is_refused_at_start(tmp_path):
    key_file = tmp_path / "gcs.key"
    key_file.write_text(KEY.hex() + "\n")
    key_file.chmod(0o644)
    done = subprocess.run(
        [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", f"udpin://127.0.0.1:{free_udp_port()}",
         "--gcs", f"udpin://127.0.0.1:{free_udp_port()}", "--map", str(MAP), "--signing-key", str(key_file)],
        cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "signing_key_path" in lines[0] and "chmod 600" in lines[0], done.stderr


def test_mavsdk_as_the_gcs_is_served(plain):
    # A GCS written with MAVSDK (MavlinkDirect.send_command: retransmits, waits past IN_PROGRESS).
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.plugins.mavlink_direct import MavlinkMessage

    d, _ = plain
    lat, lon, alt = goal((15, 40, 20))

    async def go():
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        sdk = Mavsdk(config)
        try:
            await sdk.add_any_connection(f"udpout://127.0.0.1:{d.gcs_port}")
            system = await sdk.first_autopilot(timeout_s=30)  # the autopilot, routed through the daemon
            assert system is not None
            direct = MavlinkDirectAsync(system)
            try:
                fields = {"target_system": 1, "target_component": 195, "frame": 6, "command": 31010,
                          "current": 0, "autocontinue": 0, "param1": 900.0, "param2": 0.0, "param3": 0.0,
                          "param4": 0.0, "x": int(round(lat * 1e7)), "y": int(round(lon * 1e7)), "z": alt}
                ack = await asyncio.wait_for(direct.send_command(
                    MavlinkMessage("COMMAND_INT", 0, 0, 1, 195, json.dumps(fields))), TIMEOUT_S)
                return json.loads(ack.fields_json)
            finally:
                direct.destroy()
        finally:
            sdk.destroy()

    ack = asyncio.run(go())
    assert ack["command"] == 31010 and ack["result"] == mavlink.MAV_RESULT_ACCEPTED, ack


def test_without_a_gcs_link_requests_come_over_the_autopilot_link(tmp_path):
    # As behind mavlink-router: one link; the GCS's frames arrive from the router's address, as the
    # autopilot's do.
    ap_port = free_udp_port()
    hub = UdpHub(ap_port)
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{hub.port}")).start()
    log_path = tmp_path / "daemon.log"
    proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--map", str(MAP)], log_path)
    gcs = GcsClient(f"udpout://127.0.0.1:{hub.port}").start()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        r = gcs.request_plan_when_vehicle_known(goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert r.accepted, (r, log_path.read_text()[-2000:])
        assert len(vehicle.stored_items(0)) > 2
    finally:
        gcs.close()
        assert stop_daemon(proc) == 0
        vehicle.stop()
        hub.close()


def test_a_wrong_autopilot_version_through_the_router_is_healed_without_a_restart(tmp_path):
    # Behind a router every frame comes from the pinned address; one claiming (1, 1) speaks no
    # MISSION_INT reaches MAVSDK. The next transfer fails with INT_MESSAGES_NOT_SUPPORTED, MAVSDK is
    # built again, learns the autopilot afresh, and the request still ends ACCEPTED.
    ap_port = free_udp_port()
    hub = UdpHub(ap_port)
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{hub.port}")).start()
    log_path, state_dir = tmp_path / "daemon.log", tmp_path / "state"
    proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--map", str(MAP)], log_path,
                        env={**os.environ, "STATE_DIRECTORY": str(state_dir)})
    gcs = GcsClient(f"udpout://127.0.0.1:{hub.port}").start()
    spoofer = Spoofer(hub.port)
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        assert gcs.request_plan_when_vehicle_known(goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S).accepted
        for _ in range(5):
            spoofer.send(autopilot_version_without_mission_int())
            time.sleep(0.05)
        r = gcs.request_plan(goal((50, 50, 50)), request_id=520, timeout_s=TIMEOUT_S)
        assert r.accepted, (r, log_path.read_text()[-3000:])
        assert differences(vehicle, state_dir) == []
        assert [e["why"] for e in log_events(log_path, "mavsdk_rebuilt")] == ["INT_MESSAGES_NOT_SUPPORTED"]
    finally:
        spoofer.close()
        gcs.close()
        assert stop_daemon(proc) == 0
        vehicle.stop()
        hub.close()


def test_unsigned_sender_on_a_signed_gcs_link_is_not_answered(tmp_path):
    # The GCS link (udpin) answers every peer; a sender that cannot sign must not become one, or
    # anyone could make the daemon stream the autopilot's traffic to any address it names.
    from arrt_mav.mavlink.daemon import Daemon
    from arrt_mav.mavlink.daemon_config import DaemonConfig
    from arrt_mav.mavlink.links import LinkSpec, UdpInLink
    from arrt_mav.mavlink.signing import Signer

    key_file = tmp_path / "gcs.key"
    key_file.write_text(KEY.hex() + "\n")
    key_file.chmod(0o600)
    daemon = Daemon(DaemonConfig("udpin://127.0.0.1:1", "udpin://127.0.0.1:2", str(MAP),
                                 signing_key_path=str(key_file)), MISSION)
    link = UdpInLink("gcs", LinkSpec("udpin", "127.0.0.1", 0), daemon.on_gcs_frame)
    mav = mavlink.MAVLink(None, 255, 190)
    heartbeat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    unsigned = heartbeat.pack(mav)
    link._on_datagram(unsigned, ("127.0.0.1", 40001))
    link._on_datagram(bytes(Signer(bytes(32)).sign(unsigned)), ("127.0.0.1", 40002))  # another key
    assert link.peers == {} and daemon.dropped == {"unsigned": 1, "bad_signature": 1}
    link._on_datagram(Signer(KEY).sign(unsigned), ("127.0.0.1", 40003))
    assert list(link.peers) == [("127.0.0.1", 40003)]


def test_the_daemon_sends_first_to_a_listening_gcs(tmp_path):
    """gcs_url udpout://GCS:14550 (docs/systemd.md): a GCS that only listens, as QGroundControl's automatic UDP
    link does, hears the daemon's heartbeat, and its request is served on the same link."""
    gcs_port, ap_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}")).start()
    gcs = GcsClient(f"udpin://127.0.0.1:{gcs_port}").start()  # listens; sends only once it has heard someone
    proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--gcs", f"udpout://127.0.0.1:{gcs_port}",
                         "--map", str(MAP), "--log-format", "json"], tmp_path / "daemon.log")
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        result = gcs.request_plan_when_vehicle_known(goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert result.accepted, (result, (tmp_path / "daemon.log").read_text()[-2000:])
    finally:
        gcs.close()
        assert stop_daemon(proc) == 0
        vehicle.stop()


def test_an_autopilot_port_in_use_is_one_line_before_any_warm_up(tmp_path):
    # The links are opened before the planner's warm-up starts, so a port taken by another program
    # (here: a bound socket) is the one line on stderr, with no warm-up log line before it.
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        proc = subprocess.run([sys.executable, "-m", "arrt_mav.cli", "serve", "--autopilot",
                               f"udpin://127.0.0.1:{port}", "--map", str(MAP), "--log-format", "json"],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
    finally:
        taken.close()
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [proc.stderr.strip()], proc.stderr
    assert proc.stderr.startswith("arrt-mav serve: cannot open the autopilot link") and proc.stdout == ""
