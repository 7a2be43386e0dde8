"""Never swap a mission under a flying vehicle by surprise: the request state machine's side."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.mavlink.flight_mode import decode_heartbeat, px4_custom_mode
from arrt_mav.mavlink.requests import Reason, RequestConfig, RequestServer, Send, StartJob, VehicleState
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[2]
GCS = (255, 190)
MISSION = load_mission(ROOT / "missions" / "paper-small.yaml")
ARMED_CUSTOM = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
FLYING_MISSION = {
    "px4": decode_heartbeat("px4", ARMED_CUSTOM, px4_custom_mode(4, 4)),
    "ardupilot": decode_heartbeat("ardupilot", ARMED_CUSTOM, 3, mavlink.MAV_TYPE_QUADROTOR),
}
HOLDING = decode_heartbeat("px4", ARMED_CUSTOM, px4_custom_mode(4, 3))  # AUTO.LOITER


def request(goal, request_id=7, replace=False):
    lat, lon, alt = enu_to_geodetic(np.asarray(goal, dtype=float), MISSION.origin)
    return mavlink.MAVLink_command_int_message(1, 195, 6, mavlink.MAV_CMD_USER_1, 0, 0, float(request_id),
                                               1.0 if replace else 0.0, 0, 0, int(round(float(lat) * 1e7)),
                                               int(round(float(lon) * 1e7)), float(alt))


def airborne_server(mode, **cfg):
    srv = RequestServer(MISSION, RequestConfig(**cfg))
    srv.on_vehicle_link(True, 0.0)
    lat, lon, alt = enu_to_geodetic(np.array([2.0, 2.0, 20.0]), MISSION.origin)
    srv.on_vehicle(VehicleState(float(lat), float(lon), float(alt), time_s=0.0, on_ground=False))
    srv.on_flight_mode(mode)
    return srv


def outcome(actions):
    acks = [a.message for a in actions if isinstance(a, Send) and a.message.get_type() == "COMMAND_ACK"]
    jobs = [a.job for a in actions if isinstance(a, StartJob)]
    words = "".join(a.message.text for a in actions if isinstance(a, Send) and a.message.get_type() == "STATUSTEXT")
    return acks[-1], jobs, words


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_replacing_a_flown_mission_is_refused_unless_asked(autopilot):
    srv = airborne_server(FLYING_MISSION[autopilot])
    ack, jobs, words = outcome(srv.on_message(request((46, 10, 10)), 0.5, src_system=GCS[0], src_component=GCS[1]))
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and ack.result_param2 == Reason.MISSION_RUNNING
    assert not jobs and "param2 = 1" in words and "armed, AUTO" in words
    ack, jobs, _ = outcome(srv.on_message(request((46, 10, 10), request_id=8, replace=True), 0.6,
                                          src_system=GCS[0], src_component=GCS[1]))
    assert ack.result == mavlink.MAV_RESULT_IN_PROGRESS
    (job,) = jobs
    assert job.replaces_flown_mission and not job.takeoff
    np.testing.assert_allclose(job.start_m, (2, 2, 20), atol=0.01)  # the new route starts where the vehicle is


def test_a_vehicle_holding_or_on_the_ground_is_not_flying_a_mission():
    srv = airborne_server(HOLDING)
    _, (job,), _ = outcome(srv.on_message(request((46, 10, 10)), 0.5, src_system=GCS[0], src_component=GCS[1]))
    assert not job.replaces_flown_mission
    disarmed = decode_heartbeat("px4", mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4_custom_mode(4, 4))
    assert not disarmed.executing_mission


def test_policy_never_and_always():
    never = airborne_server(FLYING_MISSION["px4"], replace_in_flight="never")
    ack, _, words = outcome(never.on_message(request((46, 10, 10), replace=True), 0.5,
                                             src_system=GCS[0], src_component=GCS[1]))
    assert ack.result_param2 == Reason.MISSION_RUNNING and "replace_in_flight is never" in words
    always = airborne_server(FLYING_MISSION["px4"], replace_in_flight="always")
    _, (job,), _ = outcome(always.on_message(request((46, 10, 10)), 0.5, src_system=GCS[0], src_component=GCS[1]))
    assert job.replaces_flown_mission
    with pytest.raises(ValueError, match="replace_in_flight"):
        RequestConfig(replace_in_flight="sometimes")


def _upload_sparse(srv, goals, now=1.0):
    """A sparse mission of waypoints (frame 6) uploaded to 195; every reply of the transfer."""
    out = srv.on_message(mavlink.MAVLink_mission_count_message(1, 195, len(goals), 0), now,
                         src_system=GCS[0], src_component=GCS[1])
    replies = list(out)
    for seq, goal in enumerate(goals):
        lat, lon, alt = enu_to_geodetic(np.asarray(goal, dtype=float), MISSION.origin)
        item = mavlink.MAVLink_mission_item_int_message(1, 195, seq, 6, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0,
                                                        float("nan"), int(round(float(lat) * 1e7)),
                                                        int(round(float(lon) * 1e7)), float(alt), 0)
        replies += srv.on_message(item, now, src_system=GCS[0], src_component=GCS[1])
    return replies


def test_a_sparse_mission_cannot_ask_so_it_replaces_a_flown_one_only_with_policy_always():
    srv = airborne_server(FLYING_MISSION["ardupilot"])
    out = _upload_sparse(srv, [(15, 40, 20), (46, 10, 10)])
    mission_acks = [a.message for a in out if isinstance(a, Send) and a.message.get_type() == "MISSION_ACK"]
    assert mission_acks[-1].type == mavlink.MAV_MISSION_DENIED
    assert not [a for a in out if isinstance(a, StartJob)]
    ack, _, words = outcome(out)
    assert ack.result_param2 == Reason.MISSION_RUNNING and "flying its mission" in words
    always = airborne_server(FLYING_MISSION["ardupilot"], replace_in_flight="always")
    (job,) = [a.job for a in _upload_sparse(always, [(15, 40, 20), (46, 10, 10)]) if isinstance(a, StartJob)]
    assert job.replaces_flown_mission and len(job.goals_m) == 2


def test_daemon_config_checks_the_in_flight_and_airframe_settings():
    from arrt_mav.mavlink.daemon_config import DaemonConfig, DaemonConfigError

    base = {"autopilot_url": "udpin://127.0.0.1:1", "gcs_url": "udpin://127.0.0.1:2", "map_path": "m.yaml"}
    assert DaemonConfig(**base).replace_in_flight == "on_request"
    for bad, match in (({"replace_in_flight": "sometimes"}, "replace_in_flight"),
                       ({"vehicle_radius_m": -0.1}, "vehicle_radius_m"),
                       ({"position_uncertainty_m": float("inf")}, "position_uncertainty_m"),
                       ({"min_acceptance_radius_m": 2.0}, "min_acceptance_radius_m"),
                       ({"home_alt_tolerance_m": 0}, "home_alt_tolerance_m")):
        with pytest.raises(DaemonConfigError, match=match):
            DaemonConfig(**base, **bad)


def test_flight_mode_changes_are_logged_once():
    srv = airborne_server(HOLDING)
    assert srv.on_flight_mode(HOLDING) == []
    (log,) = srv.on_flight_mode(FLYING_MISSION["px4"])
    assert log.event == "flight_mode" and log.fields["executing_mission"] is True


# ------------------------------------------------------------------ end to end: the mock flying a mission

E2E_TIMEOUT_S = 60.0


def _wait(predicate, timeout_s, what):
    import time

    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_e2e_mission_being_flown_is_replaced_only_when_asked_and_flown_from_the_new_start(tmp_path, autopilot):
    import time

    from test_daemon_e2e import start_rig, stop_rig

    from arrt_mav.mavlink.uploader import from_wire
    from arrt_mav.mission import CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, items_to_stations
    from arrt_mav.sim.flight_model import MISSION_MODE

    rig = start_rig(autopilot, tmp_path, vehicle_config={"speed_m_s": 2.0})  # (46, 10, 10) already uploaded
    try:
        assert rig.vehicle.start_mission()
        _wait(lambda: rig.vehicle.mode == MISSION_MODE[autopilot] and rig.vehicle.position[2] > MISSION.origin.alt_amsl_m + 3,
              E2E_TIMEOUT_S, "the vehicle to climb in its mission mode")
        time.sleep(1.5)  # a HEARTBEAT in the mission mode reaches the daemon (1 Hz)
        refused = rig.request((15, 40, 20))
        assert refused.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and refused.reason == Reason.MISSION_RUNNING, refused
        assert any("param2 = 1" in t for t in refused.texts)
        old = rig.vehicle.stored_items()
        r = rig.request((15, 40, 20), replace_in_flight=True)
        assert r.accepted, (r, rig.log_path.read_text()[-2000:])
        new = [from_wire(w) for w in rig.vehicle.stored_items()]
        assert new != [from_wire(w) for w in old]
        real = new[1:] if autopilot == "ardupilot" else new
        assert real[0].command == CMD_NAV_WAYPOINT and all(i.command != CMD_NAV_TAKEOFF for i in real)
        first_seq = 1 if autopilot == "ardupilot" else 0
        assert any(f"flying it from item {first_seq}" in t for t in r.texts), r.texts
        # the vehicle flies the new route: still in its mission mode, on the new mission's items
        assert rig.vehicle.mode == MISSION_MODE[autopilot]
        assert first_seq <= rig.vehicle.current_seq < len(new)  # (it may have reached a station since)
        # and the route starts where the vehicle was, in the air: its first point is near the vehicle
        first = items_to_stations(real[:1], MISSION.origin)[0]
        assert first[2] > 3.0
        assert any(e.get("event") == "mission_current_set" for e in rig.log_events())
    finally:
        stop_rig(rig)


def test_another_components_heartbeat_does_not_replace_the_autopilots_flight_mode():
    # A companion script heartbeating as (1, 91) with MAV_AUTOPILOT_GENERIC, or a peripheral claiming
    # an autopilot type, must not make a vehicle flying AUTO look disarmed (its mission could then be
    # swapped without the replace flag) nor take the position source away from the autopilot.
    from arrt_mav.mavlink.daemon import Daemon
    from arrt_mav.mavlink.daemon_config import DaemonConfig

    d = Daemon(DaemonConfig("udpin://127.0.0.1:1", "udpin://127.0.0.1:2", str(ROOT / "missions" / "paper-small.yaml")),
               MISSION)
    armed_custom = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    auto = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             armed_custom, 3, mavlink.MAV_STATE_ACTIVE, 3)  # Copter AUTO
    d._on_vehicle_message(auto, (1, 1), 0.0)
    assert d.state._flight_mode.executing_mission
    others = [
        ((1, 91), mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_GENERIC,
                                                    0, 0, mavlink.MAV_STATE_ACTIVE, 3)),
        ((1, 154), mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                     0, 0, mavlink.MAV_STATE_STANDBY, 3)),
    ]
    for src, heartbeat in others:
        d._on_vehicle_message(heartbeat, src, 0.5)
        assert d.state._flight_mode.executing_mission, src
        assert d._autopilot_comp == 1 and d.vehicle_heartbeat is auto, src
