"""The mock vehicle over UDP loopback: raw pymavlink probes, then real MAVSDK 4.1 as the client.

Every socket is on 127.0.0.1 with a free ephemeral port. Waits are generous and the
assertions are on outcomes, never on durations. The lossy-link test is deterministic in
outcome: each (direction, message id) has its own seeded stream and the mission protocol
runs in lockstep, so a seed drops the same mission messages on every run.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.mission_protocol import MissionItemInt
from arrt_mav.sim.config import DEFAULT_HOME, MockVehicleConfig, parse_home
from arrt_mav.sim.endpoint import free_udp_port, parse_connect_url
from arrt_mav.sim.faults import INCOMING, OUTGOING, FaultSettings, LinkFaults
from arrt_mav.sim.run import run_mock_vehicle
from arrt_mav.sim.vehicle import MockVehicle

ROOT = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------- config


def test_connect_urls_map_to_pymavlink_and_peer_urls():
    ep = parse_connect_url("udpout://127.0.0.1:14540")
    assert (ep.mode, ep.host, ep.port) == ("udpout", "127.0.0.1", 14540)
    assert ep.pymavlink_device == "udpout:127.0.0.1:14540"
    assert ep.peer_url == "udpin://127.0.0.1:14540"
    ep = parse_connect_url("udpin://localhost:14550")
    assert ep.pymavlink_device == "udpin:127.0.0.1:14550"
    assert ep.peer_url == "udpout://127.0.0.1:14550"


@pytest.mark.parametrize("url", [
    "udpout://192.168.1.5:14540", "udpin://0.0.0.0:14540", "udp://:14540", "tcp://127.0.0.1:5760",
    "udpout://127.0.0.1", "udpout://127.0.0.1:0", "127.0.0.1:14540", "udpout://example.com:1",
    "udpout://127.0.0.1:99999",
])
def test_bad_or_non_loopback_urls_are_refused(url):
    with pytest.raises(ValueError):
        parse_connect_url(url)


def test_config_validation_and_home():
    assert MockVehicleConfig().home == DEFAULT_HOME == (47.3977419, 8.5455938, 488.0)
    assert parse_home("47.1, 8.2, 500") == (47.1, 8.2, 500.0)
    for bad in ("47.1,8.2", "a,b,c", "91,0,0", "0,181,0"):
        with pytest.raises(ValueError):
            parse_home(bad)
    with pytest.raises(ValueError, match="autopilot"):
        MockVehicleConfig(autopilot="inav")
    with pytest.raises(ValueError, match="sysid"):
        MockVehicleConfig(sysid=0)
    with pytest.raises(ValueError, match="latitude"):
        MockVehicleConfig(home=(123.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="drop_in"):
        FaultSettings(drop_in=1.5)
    with pytest.raises(ValueError, match="forced_result"):
        FaultSettings(forced_result=99)


# ----------------------------------------------------------------------------- faults


def test_link_faults_are_seeded_per_message_id():
    settings = FaultSettings(seed=7, drop_in=0.3, drop_out=0.3, duplicate_in=0.2)
    a, b = LinkFaults(settings), LinkFaults(settings)
    pattern_a = [len(a.deliveries(INCOMING, 39, 0.0)) for _ in range(200)]
    # b sees telemetry of other message ids interleaved: message 39's pattern is unchanged
    pattern_b = []
    for _ in range(200):
        b.deliveries(OUTGOING, 0, 0.0)
        b.deliveries(INCOMING, 0, 0.0)
        pattern_b.append(len(b.deliveries(INCOMING, 39, 0.0)))
    assert pattern_a == pattern_b
    counts = np.bincount(pattern_a, minlength=3)
    assert 30 <= counts[0] <= 90  # ~30 % dropped
    assert counts[2] > 0  # some duplicated
    other = LinkFaults(FaultSettings(seed=8, drop_in=0.3))
    assert [len(other.deliveries(INCOMING, 39, 0.0)) for _ in range(200)] != pattern_a


def test_link_faults_delay_and_silent():
    lf = LinkFaults(FaultSettings(delay_in_s=0.25, delay_out_s=0.5))
    assert lf.deliveries(INCOMING, 1, 10.0) == [10.25]
    assert lf.deliveries(OUTGOING, 1, 10.0) == [10.5]
    lf.settings = FaultSettings(silent=True)
    assert lf.deliveries(OUTGOING, 1, 10.0) == []
    assert lf.deliveries(INCOMING, 1, 10.0) == [10.0]  # a silent vehicle still listens
    assert lf.stats.suppressed_silent == 1


# ------------------------------------------------------------- raw pymavlink probes


class RawGcs:
    """A pymavlink GCS on a loopback socket, for probing the vehicle without MAVSDK."""

    def __init__(self, port: int = 0, target: tuple[str, int] | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.target = target
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = mavlink.MAVLink(None)

    def send(self, msg):
        assert self.target is not None
        self.sock.sendto(msg.pack(self.mav), self.target)
        self.mav.seq = (self.mav.seq + 1) % 256

    def receive(self, kind, timeout_s=10.0, where=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            if self.target is None:
                self.target = addr
            for m in self.rx.parse_buffer(data) or []:
                if m.get_type() == kind and where(m):
                    self.last_magic = data[0]
                    return m
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def close(self):
        self.sock.close()


@pytest.fixture
def raw_px4():
    gcs = RawGcs()
    home = (47.1, 8.2, 321.5)
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{gcs.port}",
                                            home=home)).start()
    yield gcs, vehicle, home
    vehicle.stop()
    gcs.close()


def test_px4_heartbeat_position_and_home(raw_px4):
    gcs, vehicle, (lat, lon, alt) = raw_px4
    hb = gcs.receive("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert gcs.last_magic == 0xFD  # MAVLink 2 framing
    pos = gcs.receive("GLOBAL_POSITION_INT")
    assert (pos.lat, pos.lon, pos.alt, pos.relative_alt) == (471000000, 82000000, 321500, 0)
    home = gcs.receive("HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (471000000, 82000000, 321500)
    state = gcs.receive("EXTENDED_SYS_STATE")
    assert state.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    vehicle.set_home(47.2, 8.3, 400.0)
    gcs.receive("HOME_POSITION", where=lambda m: m.latitude == 472000000)


def test_commands_autopilot_version_and_acks(raw_px4):
    gcs, vehicle, _ = raw_px4
    gcs.receive("HEARTBEAT")

    def command(cmd, p1=0.0, target_component=1):
        gcs.send(mavlink.MAVLink_command_long_message(1, target_component, cmd, 0, p1,
                                                      *([float("nan")] * 6)))

    command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    ack = gcs.receive("COMMAND_ACK")
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_REQUEST_MESSAGE,
                                         mavlink.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == (255, 190)
    version = gcs.receive("AUTOPILOT_VERSION")
    for cap in (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE):
        assert version.capabilities & cap
    command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)
    gcs.receive("AUTOPILOT_VERSION")
    command(mavlink.MAV_CMD_NAV_TAKEOFF)
    ack = gcs.receive("COMMAND_ACK", where=lambda m: m.command == mavlink.MAV_CMD_NAV_TAKEOFF)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    command(mavlink.MAV_CMD_DO_SET_SERVO)
    ack = gcs.receive("COMMAND_ACK", where=lambda m: m.command == mavlink.MAV_CMD_DO_SET_SERVO)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    # a request for the companion computer (component 191) is not the autopilot's
    command(mavlink.MAV_CMD_USER_1, 7.0, target_component=191)
    command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    ack = gcs.receive("COMMAND_ACK",
                      where=lambda m: m.command in (mavlink.MAV_CMD_USER_1,
                                                    mavlink.MAV_CMD_COMPONENT_ARM_DISARM))
    assert ack.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert vehicle.message_counts()["COMMAND_LONG"] == 6


def test_ping_and_params(raw_px4):
    gcs, _, _ = raw_px4
    gcs.receive("HEARTBEAT")
    gcs.send(mavlink.MAVLink_ping_message(123456, 9, 0, 0))
    ping = gcs.receive("PING")
    assert (ping.time_usec, ping.seq, ping.target_system, ping.target_component) == (
        123456, 9, 255, 190)
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    p = gcs.receive("PARAM_VALUE")
    assert p.param_id == "MIS_TAKEOFF_ALT" and p.param_value == pytest.approx(2.5)
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 5.0,
                                               mavlink.MAV_PARAM_TYPE_REAL32))
    p = gcs.receive("PARAM_VALUE", where=lambda m: m.param_value == 5.0)
    gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
    p = gcs.receive("PARAM_VALUE", where=lambda m: m.param_index == m.param_count - 1)
    assert p.param_count >= 5


def test_raw_mission_upload_over_udpin_vehicle():
    vehicle = MockVehicle(MockVehicleConfig(connect_url="udpin://127.0.0.1:0")).start()
    gcs = RawGcs(target=("127.0.0.1", vehicle.local_port))
    try:
        assert vehicle.peer_url == f"udpout://127.0.0.1:{vehicle.local_port}"
        gcs.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        gcs.receive("HEARTBEAT")  # the vehicle answers whoever spoke last
        gcs.send(mavlink.MAVLink_mission_count_message(1, 1, 2, 0))
        for seq in range(2):
            req = gcs.receive("MISSION_REQUEST_INT")
            assert req.seq == seq
            gcs.send(mavlink.MAVLink_mission_item_int_message(
                1, 1, seq, 6, 16, int(seq == 0), 1, 0, 0, 0, 0, 10 * seq, 20 * seq, 5.0, 0))
        ack = gcs.receive("MISSION_ACK")
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        assert [(it.x, it.y) for it in vehicle.stored_items(0)] == [(0, 0), (10, 20)]
    finally:
        vehicle.stop()
        gcs.close()
    assert not vehicle.running


def test_stop_is_clean_and_idempotent():
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{free_udp_port()}"))
    with vehicle:
        assert vehicle.running
    assert not vehicle.running and vehicle.error is None
    vehicle.stop()
    with pytest.raises(RuntimeError):
        vehicle.start()


def test_run_mock_vehicle_in_process_until_stopped():
    stop = threading.Event()
    result = []
    config = MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{free_udp_port()}")
    thread = threading.Thread(target=lambda: result.append(run_mock_vehicle(config, stop_event=stop)))
    thread.start()
    time.sleep(0.3)
    stop.set()
    thread.join(10)
    assert result == [0]


def test_run_mock_vehicle_refuses_a_port_in_use():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        code = run_mock_vehicle(MockVehicleConfig(connect_url=f"udpin://127.0.0.1:{port}"),
                                stop_event=threading.Event())
    assert code == 1


def test_runs_as_a_process_and_stops_on_sigterm():
    gcs = RawGcs()
    code = ("import sys; from arrt_mav.sim.config import MockVehicleConfig; "
            "from arrt_mav.sim.run import run_mock_vehicle; sys.exit(run_mock_vehicle(MockVehicleConfig("
            f"connect_url='udpout://127.0.0.1:{gcs.port}', autopilot='ardupilot')))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT,
                            stderr=subprocess.PIPE, text=True)
    try:
        hb = gcs.receive("HEARTBEAT", timeout_s=30)
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        assert "mock-vehicle" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        gcs.close()


# ------------------------------------------------------------------ real MAVSDK 4.1

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
mission_raw = pytest.importorskip("mavsdk.asyncio.plugins.mission_raw")
Mavsdk = mavsdk_asyncio.Mavsdk
Configuration = mavsdk_asyncio.Configuration
ComponentType = mavsdk_asyncio.ComponentType
MissionItem = mission_raw.MissionItem
MissionRawAsync = mission_raw.MissionRawAsync
MissionRawError = mission_raw.MissionRawError
MissionRawResult = mission_raw.MissionRawResult

TEST_TIMEOUT_S = 60.0
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
          "param4", "x", "y", "z", "mission_type")


def waypoints(n=10, mission_type=0, home_first=False):
    """n NAV_WAYPOINT items in GLOBAL_RELATIVE_ALT_INT around PX4 SITL home.

    Values are exact in float32 so the round trip can be compared with ==; param4 (yaw)
    is NaN as a planner leaves it.
    """
    items = []
    for i in range(n):
        home = home_first and i == 0
        items.append(MissionItem(
            seq=i, frame=0 if home else 6, command=16, current=int(i == 0), autocontinue=1,
            param1=0.0, param2=2.0, param3=0.0, param4=float("nan"),
            x=473977419 + 137 * i, y=85455938 - 71 * i, z=488.0 if home else 10.0 + 2.5 * i,
            mission_type=mission_type))
    return items


def same(a, b) -> bool:
    for name in FIELDS:
        va, vb = getattr(a, name), getattr(b, name)
        if not (va == vb or (isinstance(va, float) and math.isnan(va) and math.isnan(vb))):
            return False
    return True


def assert_same_lists(got, sent):
    assert len(got) == len(sent)
    for g, s in zip(got, sent):
        assert same(g, s), f"{g} != {s}"


def run(coro):
    async def bounded():
        return await asyncio.wait_for(coro, TEST_TIMEOUT_S)
    return asyncio.run(bounded())


class Client:
    """MAVSDK 4.1 connected to one mock vehicle."""

    def __init__(self, mavsdk, system):
        self.mavsdk = mavsdk
        self.system = system
        self.mission_raw = MissionRawAsync(system)


async def connect(url: str, component=ComponentType.GROUND_STATION) -> Client:
    mavsdk = Mavsdk(Configuration.create_with_component_type(component))
    try:
        await mavsdk.add_any_connection(url)
        system = await mavsdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK found no autopilot"
        return Client(mavsdk, system)
    except BaseException:
        mavsdk.destroy()
        raise


def vehicle_for_mavsdk(**config) -> tuple[MockVehicle, str]:
    """A started vehicle sending to a free port, and the URL MAVSDK listens on."""
    port = free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{port}", **config))
    vehicle.start()
    return vehicle, f"udpin://127.0.0.1:{port}"


@pytest.mark.parametrize("autopilot,vehicle_listens", [("px4", False), ("ardupilot", True)])
def test_mavsdk_upload_download_round_trip(autopilot, vehicle_listens):
    if vehicle_listens:
        vehicle = MockVehicle(MockVehicleConfig(connect_url="udpin://127.0.0.1:0",
                                                autopilot=autopilot)).start()
        url = vehicle.peer_url
    else:
        vehicle, url = vehicle_for_mavsdk(autopilot=autopilot)
    items = waypoints(10, home_first=(autopilot == "ardupilot"))

    async def scenario():
        client = await connect(url, ComponentType.COMPANION_COMPUTER if vehicle_listens
                               else ComponentType.GROUND_STATION)
        try:
            expected = {"px4": mavsdk_asyncio.Autopilot.PX4,
                        "ardupilot": mavsdk_asyncio.Autopilot.ARDUPILOT}[autopilot]
            assert await client.system.autopilot_type() == expected
            result = await client.mission_raw.upload_mission(items)
            assert result == MissionRawResult.SUCCESS
            return await client.mission_raw.download_mission()
        finally:
            client.mavsdk.destroy()

    try:
        got = run(scenario())
        stored = vehicle.stored_items(0)
        assert_same_lists(stored, items)  # as received, seq 0 included
        assert all((it.target_system, it.target_component) == (1, 1) for it in stored)
        if autopilot == "px4":
            assert_same_lists(got, items)  # PX4 keeps every field these items use
        else:
            # ArduPilot: seq 0 reads back as the vehicle's own home; the rest in frame 3
            # (not 6) with the params Copter does not store (acceptance radius, yaw) as 0; no
            # item is current (ArduPilot compares each command id, 16, with the current index, 0).
            lat, lon, alt = vehicle.home
            home = MissionItem(seq=0, frame=0, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0,
                               param3=0.0, param4=0.0, x=round(lat * 1e7), y=round(lon * 1e7), z=alt, mission_type=0)
            rest = [MissionItem(seq=i.seq, frame=3, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0,
                                param3=0.0, param4=0.0, x=i.x, y=i.y, z=i.z, mission_type=0) for i in items[1:]]
            assert_same_lists(got, [home, *rest])
        assert vehicle.mission_stats.rerequests == 0
    finally:
        vehicle.stop()


def test_mavsdk_upload_completes_over_a_lossy_link():
    # 20 % of packets dropped each way. Seed 0 is one whose pattern does not hit the
    # final MISSION_ACK (MAVSDK never recovers from that one; about 1 seed in 4 does).
    faults = FaultSettings(seed=0, drop_in=0.2, drop_out=0.2)
    vehicle, url = vehicle_for_mavsdk(faults=faults)
    items = waypoints(10)

    async def scenario():
        client = await connect(url)
        try:
            await client.mission_raw.upload_mission(items)
            return await client.mission_raw.download_mission()
        finally:
            client.mavsdk.destroy()

    try:
        got = run(scenario())
        assert_same_lists(vehicle.stored_items(0), items)
        assert_same_lists(got, items)
        assert vehicle.mission_stats.rerequests > 0  # lost items were asked for again
        link = vehicle.link_stats
        assert link.dropped_in > 0 and link.dropped_out > 0
    finally:
        vehicle.stop()


def test_mavsdk_no_space_and_forced_error():
    vehicle, url = vehicle_for_mavsdk(faults=FaultSettings(capacity=5))
    small, big = waypoints(4), waypoints(6)

    async def scenario():
        client = await connect(url)
        try:
            mr = client.mission_raw
            await mr.upload_mission(small)
            with pytest.raises(MissionRawError) as too_big:
                await mr.upload_mission(big)
            vehicle.update_faults(capacity=1000,
                                  forced_result=mavlink.MAV_MISSION_NO_SPACE)
            with pytest.raises(MissionRawError) as forced:
                await mr.upload_mission(big)
            vehicle.update_faults(forced_result=mavlink.MAV_MISSION_DENIED,
                                  forced_result_after_items=3)
            with pytest.raises(MissionRawError) as denied:
                await mr.upload_mission(big)
            vehicle.update_faults(forced_result=None)
            await mr.upload_mission(big)
            return too_big.value, forced.value, denied.value
        finally:
            client.mavsdk.destroy()

    try:
        too_big, forced, denied = run(scenario())
        assert too_big.result == MissionRawResult.TOO_MANY_MISSION_ITEMS
        assert forced.result == MissionRawResult.TOO_MANY_MISSION_ITEMS
        assert denied.result == MissionRawResult.DENIED
        assert_same_lists(vehicle.stored_items(0), big)
        results = [e.result for e in vehicle.mission_events() if e.kind == "upload"]
        assert results == [mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_NO_SPACE,
                           mavlink.MAV_MISSION_NO_SPACE, mavlink.MAV_MISSION_DENIED,
                           mavlink.MAV_MISSION_ACCEPTED]
    finally:
        vehicle.stop()


def test_mavsdk_upload_fails_when_the_vehicle_goes_silent():
    vehicle, url = vehicle_for_mavsdk()
    items = waypoints(3)

    async def scenario():
        client = await connect(url)
        try:
            vehicle.silent = True
            with pytest.raises(MissionRawError) as failed:
                await client.mission_raw.upload_mission(items)
            vehicle.silent = False
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:  # until MAVSDK sees it again
                try:
                    await client.mission_raw.upload_mission(items)
                    return failed.value, True
                except MissionRawError:
                    await asyncio.sleep(0.5)
            return failed.value, False
        finally:
            client.mavsdk.destroy()

    try:
        error, recovered = run(scenario())
        assert error.result in (MissionRawResult.TIMEOUT, MissionRawResult.NO_SYSTEM)
        assert recovered
        assert vehicle.link_stats.suppressed_silent > 0
        assert_same_lists(vehicle.stored_items(0), items)
    finally:
        vehicle.stop()


def test_mavsdk_fence_rally_and_clear():
    vehicle, url = vehicle_for_mavsdk()
    mission = waypoints(3)
    fence = [MissionItem(seq=i, frame=5, command=mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                         current=int(i == 0), autocontinue=0, param1=4.0, param2=0.0, param3=0.0,
                         param4=0.0, x=473970000 + 1000 * (i % 2), y=85450000 + 1000 * (i // 2),
                         z=0.0, mission_type=1) for i in range(4)]
    rally = waypoints(2, mission_type=2)

    async def scenario():
        client = await connect(url)
        try:
            mr = client.mission_raw
            await mr.upload_mission(mission)
            await mr.upload_geofence(fence)
            await mr.upload_rally_points(rally)
            got = (await mr.download_mission(), await mr.download_geofence(),
                   await mr.download_rallypoints())
            await mr.clear_mission()
            return got, await mr.download_mission()
        finally:
            client.mavsdk.destroy()

    try:
        (got_mission, got_fence, got_rally), after_clear = run(scenario())
        assert_same_lists(got_mission, mission)
        assert_same_lists(got_fence, fence)
        assert_same_lists(got_rally, rally)
        assert after_clear == []
        assert vehicle.stored_items(0) == ()
        assert len(vehicle.stored_items(1)) == 4 and len(vehicle.stored_items(2)) == 2
    finally:
        vehicle.stop()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_flies_a_mission_commanded_over_mavlink(autopilot):
    from arrt_mav.sim.flight_model import MODES

    gcs = RawGcs()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{gcs.port}", autopilot=autopilot,
                                            speed_m_s=15.0)).start()
    try:
        lat, lon, alt = vehicle.home
        ap = autopilot == "ardupilot"
        items = [MissionItemInt(0, mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7),
                                round(lon * 1e7), alt)] if ap else []
        north = [(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 6.0), (16, 2700, 6.0), (16, 5400, 6.0), (16, 8100, 6.0),
                 (mavlink.MAV_CMD_NAV_LAND, 8100, 0.0)]  # 30 m legs north
        for cmd, dlat, z in north:
            items.append(MissionItemInt(len(items), mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, int(not items), 1,
                                        0.0, 0.0, 0.0, float("nan"), round(lat * 1e7) + dlat, round(lon * 1e7), z))
        vehicle.set_stored_items(0, items)
        gcs.receive("HEARTBEAT")

        def command(cmd, *params):
            params = list(params) + [0.0] * (7 - len(params))
            gcs.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params))
            return gcs.receive("COMMAND_ACK", where=lambda m: m.command == cmd).result

        assert command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink.MAV_RESULT_ACCEPTED
        mission_mode = MODES[autopilot]["AUTO" if ap else "AUTO.MISSION"]
        params = (1.0, float(mission_mode)) if ap else (1.0, 4.0, 4.0)  # PX4: main AUTO, sub MISSION
        assert command(mavlink.MAV_CMD_DO_SET_MODE, *params) == mavlink.MAV_RESULT_ACCEPTED
        first = 1 if ap else 0
        cur = gcs.receive("MISSION_CURRENT", where=lambda m: m.seq == first + 1)  # past the takeoff
        assert cur.mission_state == mavlink.MISSION_STATE_ACTIVE and cur.total == len(items)
        assert vehicle.reached[0] == first
        hb = gcs.receive("HEARTBEAT", where=lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb.custom_mode == mission_mode and hb.system_status == mavlink.MAV_STATE_ACTIVE
        gcs.send(mavlink.MAVLink_mission_set_current_message(1, 1, len(items) - 2))
        gcs.receive("MISSION_CURRENT", where=lambda m: m.seq == len(items) - 2)
        gcs.receive("MISSION_ITEM_REACHED", where=lambda m: m.seq == len(items) - 1, timeout_s=30.0)
        skipped = first + 2  # jumped over by the set-current
        assert skipped not in vehicle.reached
        gcs.receive("EXTENDED_SYS_STATE", where=lambda m: m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        assert not vehicle.armed and vehicle.mission_state == mavlink.MISSION_STATE_COMPLETE
        pos = vehicle.position
        assert abs(pos[0] * 1e7 - (round(lat * 1e7) + 8100)) < 1.0  # landed at the last waypoint
    finally:
        vehicle.stop()
        gcs.close()


def test_vehicle_survives_nan_and_inf_fields(raw_px4):
    gcs, vehicle, _ = raw_px4
    gcs.receive("HEARTBEAT")
    nan, inf = float("nan"), float("inf")
    gcs.send(mavlink.MAVLink_mission_count_message(1, 1, 1, 0))
    gcs.receive("MISSION_REQUEST_INT")
    gcs.send(mavlink.MAVLink_mission_item_message(1, 1, 0, 3, 16, 1, 1, 0, 0, 0, nan, inf, nan, nan))
    ack = gcs.receive("MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_INVALID_PARAM5_X
    for cmd in (mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_REQUEST_MESSAGE):
        gcs.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, nan, inf, nan, nan, nan, nan, nan))
        assert gcs.receive("COMMAND_ACK", where=lambda m: m.command == cmd).result != mavlink.MAV_RESULT_ACCEPTED
    assert vehicle.running and vehicle.error is None
    gcs.send(mavlink.MAVLink_ping_message(1, 2, 0, 0))
    gcs.receive("PING")


def _route(lat_e7, lon_e7, alt, norths_e7, ardupilot):
    items = [MissionItem(seq=0, frame=0, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0,
                         param4=0.0, x=lat_e7, y=lon_e7, z=alt, mission_type=0)] if ardupilot else []
    legs = [(22, 0, 6.0)] + [(16, n, 6.0) for n in norths_e7] + [(21, norths_e7[-1], 0.0)]
    for cmd, north, z in legs:
        items.append(MissionItem(seq=len(items), frame=6, command=cmd, current=0, autocontinue=1, param1=0.0,
                                 param2=0.0, param3=0.0, param4=0.0, x=lat_e7 + north, y=lon_e7, z=z,
                                 mission_type=0))
    items[1 if ardupilot else 0].current = 1
    return items


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mission_replaced_in_flight_as_the_firmware_does(autopilot):
    ap = autopilot == "ardupilot"
    vehicle, url = vehicle_for_mavsdk(autopilot=autopilot, speed_m_s=10.0)
    lat, lon, alt = vehicle.home
    lat_e7, lon_e7 = round(lat * 1e7), round(lon * 1e7)
    old = _route(lat_e7, lon_e7, alt, [2700 * k for k in range(1, 7)], ap)  # 30 m legs north
    new = _route(lat_e7, lon_e7, alt, [-2700 * k for k in range(1, 7)], ap)  # the same, south

    async def scenario():
        client = await connect(url)
        try:
            await client.mission_raw.upload_mission(old)
            assert vehicle.start_mission()
            deadline = time.monotonic() + 20
            while vehicle.current_seq < 3 and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            flying = vehicle.current_seq
            assert flying >= 3 and vehicle.mode == ("AUTO" if ap else "AUTO.MISSION")
            await client.mission_raw.upload_mission(new)
            await asyncio.sleep(0.3)
            return flying
        finally:
            client.mavsdk.destroy()

    try:
        flying = run(scenario())
        if ap:  # ArduPilot keeps its index and flies to the new mission's item there (south)
            assert vehicle.current_seq in (flying, flying + 1)
        else:  # PX4 flies the new mission at once from the item marked current (the takeoff, seq 0)
            assert vehicle.current_seq <= 1
        start = vehicle.position[0]
        time.sleep(1.0)
        assert vehicle.position[0] < start  # heading south now
        assert vehicle.mission_state == mavlink.MISSION_STATE_ACTIVE
    finally:
        vehicle.stop()
