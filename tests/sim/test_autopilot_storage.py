"""PX4- and ArduPilot-accurate mission storage: what each keeps, what it reports, what it refuses."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.autopilot_readback import refused_params
from arrt_mav.mavlink.mission_protocol import MISSION, MissionItemInt, MissionProtocol, MissionProtocolConfig
from arrt_mav.mavlink.uploader import Tolerance, compare_items
from arrt_mav.sim.storage import ArduPilotCopterStorage, Px4Storage, storage_for

NAN = math.nan
HOME = (47.3977419, 8.5455938, 488.0)
LAT, LON = 473977419, 85455938
GCS = (255, 190)


def wp(seq, z=8.0049, p1=0.0, p2=1.0, p3=0.0, p4=NAN, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
       command=mavlink.MAV_CMD_NAV_WAYPOINT, x=LAT, y=LON):
    return MissionItemInt(seq, frame, command, int(seq == 0), 1, p1, p2, p3, p4, x + seq, y, z)


# ------------------------------------------------------------------ ArduPilot


def test_ardupilot_waypoint_comes_back_in_frame_3_whole_cm_param1_only():
    result, kept = ArduPilotCopterStorage().store(wp(1, z=8.0049, p1=2.7, p2=1.0, p4=NAN))
    assert result == mavlink.MAV_MISSION_ACCEPTED
    assert kept.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # not 6, even for MISSION_ITEM_INT
    assert kept.z == pytest.approx(8.00, abs=1e-6)  # 800 cm: truncated, not rounded
    assert (kept.param1, kept.param2, kept.param3, kept.param4) == (2.0, 0.0, 0.0, 0.0)
    assert (kept.x, kept.y) == (LAT + 1, LON)
    assert ArduPilotCopterStorage().store(wp(1, z=-3.019))[1].z == pytest.approx(-3.01, abs=1e-6)  # toward 0


def test_ardupilot_land_param4_becomes_a_sign_and_absolute_frames_become_0():
    land = wp(2, z=0.0, p4=NAN, command=mavlink.MAV_CMD_NAV_LAND, frame=mavlink.MAV_FRAME_GLOBAL_INT)
    kept = ArduPilotCopterStorage().store(land)[1]
    assert kept.param4 == 1.0 and kept.frame == mavlink.MAV_FRAME_GLOBAL
    kept = ArduPilotCopterStorage().store(land.__class__(**{**land.__dict__, "param4": -30.0}))[1]
    assert kept.param4 == -1.0


def test_ardupilot_refuses_nan_and_inf_where_sanity_check_params_does():
    ap = ArduPilotCopterStorage()
    loiter = wp(1, command=mavlink.MAV_CMD_NAV_LOITER_UNLIM, p4=NAN)
    assert ap.store(loiter) == (mavlink.MAV_MISSION_INVALID_PARAM4, None)
    assert ap.store(wp(1, p2=math.inf)) == (mavlink.MAV_MISSION_INVALID_PARAM2, None)
    assert ap.store(wp(1, p1=NAN)) == (mavlink.MAV_MISSION_INVALID_PARAM1, None)
    assert ap.store(wp(1, frame=mavlink.MAV_FRAME_LOCAL_NED))[0] == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert ap.store(wp(1, z=NAN))[0] == mavlink.MAV_MISSION_INVALID_PARAM7
    assert refused_params("ardupilot", loiter) == ["param4 = nan"] and refused_params("px4", loiter) == []


def test_ardupilot_rtl_reads_back_without_frame_or_position():
    rtl = MissionItemInt(3, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1,
                         0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)
    kept = ArduPilotCopterStorage().store(rtl)[1]
    assert (kept.frame, kept.x, kept.y, kept.z) == (mavlink.MAV_FRAME_GLOBAL, 0, 0, 0.0)


def test_ardupilot_seq0_reads_as_the_vehicles_home():
    ap = ArduPilotCopterStorage()
    sent_home = wp(0, z=12.0, frame=mavlink.MAV_FRAME_GLOBAL_INT)
    got = ap.report(ap.store(sent_home)[1], home=(47.0, 8.0, 500.123))
    assert (got.x, got.y, got.frame) == (470000000, 80000000, mavlink.MAV_FRAME_GLOBAL)
    assert got.z == pytest.approx(500.12, abs=1e-4)


def upload(proto, items, now=0.0):
    out = proto.handle(mavlink.MAVLink_mission_count_message(1, 1, len(items), MISSION), now,
                       src_system=GCS[0], src_component=GCS[1])
    for it in items:
        now += 0.01
        out = proto.handle(it.to_message(1, 1), now, src_system=GCS[0], src_component=GCS[1])
        if out and out[0].get_type() == "MISSION_ACK":
            break
    return out


def test_ardupilot_upload_is_written_in_place_so_a_failed_one_leaves_a_mix():
    proto = MissionProtocol(MissionProtocolConfig(), ArduPilotCopterStorage())
    old = [wp(i, z=10.0 + i) for i in range(5)]
    assert upload(proto, old)[0].type == mavlink.MAV_MISSION_ACCEPTED
    new = [wp(i, z=20.0 + i) for i in range(4)]
    new[2] = wp(2, command=mavlink.MAV_CMD_NAV_LOITER_UNLIM, p4=NAN)  # refused: INVALID_PARAM4
    assert upload(proto, new)[0].type == mavlink.MAV_MISSION_INVALID_PARAM4
    held = [it.z for it in proto.stored_items()]
    assert held == [20.0, 21.0, 12.0, 13.0]  # truncated to the new count, first two new, rest old
    px4 = MissionProtocol(MissionProtocolConfig(), Px4Storage())
    upload(px4, old)
    assert upload(px4, [wp(0, frame=mavlink.MAV_FRAME_LOCAL_NED)])[0].type == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert [it.z for it in px4.stored_items()] == [it.z for it in old]  # PX4: atomic, old mission intact


# ------------------------------------------------------------------------ PX4


def test_px4_keeps_frames_6_and_2_and_the_params_it_stores():
    px4 = Px4Storage()
    kept = px4.store(wp(1, p1=1.5, p2=2.0, p3=7.0, p4=-90.0))[1]
    assert kept.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert (kept.param1, kept.param2, kept.param3, kept.param4) == (1.5, 2.0, 0.0, 270.0)  # pass radius dropped
    assert math.isnan(px4.store(wp(1, p4=NAN))[1].param4)
    takeoff = px4.store(wp(0, p1=15.0, command=mavlink.MAV_CMD_NAV_TAKEOFF))[1]
    assert takeoff.param1 == 0.0  # minimum pitch is not stored
    legacy_frame3 = px4.store(wp(1, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT))[1]
    assert legacy_frame3.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # read back as _INT
    assert px4.report(legacy_frame3, int_request=False).frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert px4.store(wp(1, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT))[0] == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert px4.store(wp(1, command=mavlink.MAV_CMD_NAV_LOITER_TURNS))[0] == mavlink.MAV_MISSION_UNSUPPORTED
    assert px4.store(wp(1, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), legacy=True)[0] == \
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME  # frame 6 in a legacy MISSION_ITEM


# ----------------------------------------------------------- read-back check


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_readback_check_accepts_what_the_firmware_changes_and_nothing_else(autopilot):
    storage = storage_for(autopilot)
    sent = [wp(0, frame=mavlink.MAV_FRAME_GLOBAL_INT, z=488.0, p4=0.0, p2=0.0)] + [wp(i, z=5.0 + 0.3337 * i)
                                                                                  for i in range(1, 6)]
    back = [storage.report(storage.store(it)[1], home=HOME) for it in sent]
    tol = Tolerance.for_autopilot(autopilot)
    assert compare_items(sent, back, tol) == []
    if autopilot == "ardupilot":
        assert compare_items(sent, back, Tolerance(autopilot="generic"))  # an exact check fails ArduPilot
    for field, value in (("x", back[3].x + 5), ("z", back[3].z + 0.05), ("command", mavlink.MAV_CMD_NAV_LAND),
                         ("frame", mavlink.MAV_FRAME_GLOBAL_INT)):
        corrupted = list(back)
        corrupted[3] = back[3].__class__(**{**back[3].__dict__, field: value})
        diffs = compare_items(sent, corrupted, tol)
        assert diffs and all(d.startswith("item 3:") for d in diffs), (field, diffs)
    hold = list(back)
    hold[2] = back[2].__class__(**{**back[2].__dict__, "param1": 5.0})  # a hold time the plan did not ask for
    assert compare_items(sent, hold, tol)


def test_protocol_survives_nan_and_inf_legacy_items():
    proto = MissionProtocol(MissionProtocolConfig(), ArduPilotCopterStorage())
    upload(proto, [wp(0)])
    now = 1.0
    proto.handle(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION), now, src_system=255, src_component=190)
    for bad in (NAN, math.inf, 1e30):
        legacy = mavlink.MAVLink_mission_item_message(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                      mavlink.MAV_CMD_NAV_WAYPOINT, 1, 1, 0, 0, 0, 0, bad, 8.5, 10.0)
        out = proto.handle(legacy, now, src_system=255, src_component=190)
        if out:
            assert out[0].get_type() == "MISSION_ACK" and out[0].type == mavlink.MAV_MISSION_INVALID_PARAM5_X
            proto.handle(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION), now, src_system=255,
                         src_component=190)
    assert proto.stats.uploads_failed >= 1 and len(proto.stored_items()) == 1


# ------------------------------------------------------------------ the firmware's own types


def _do(seq, command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
    return MissionItemInt(seq, mavlink.MAV_FRAME_MISSION, command, 0, 1, p1, p2, p3, p4, x, y, z)


def _round_trip(storage, item, autopilot):
    result, kept = storage.store(item)
    assert result == mavlink.MAV_MISSION_ACCEPTED, (item, result)
    return kept, compare_items([item], [storage.report(kept)], Tolerance.for_autopilot(autopilot))


def test_ardupilot_change_speed_keeps_a_float_throttle():
    # Change_Speed_Command.throttle_pct is a float: a fleet .plan's -1 (no change) and 37.5 % come back as sent.
    for throttle in (-1.0, 37.5):
        kept, diffs = _round_trip(ArduPilotCopterStorage(), _do(1, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 5.5, throttle),
                                  "ardupilot")
        assert kept.param3 == throttle and diffs == []


@pytest.mark.parametrize("command, params, kept", [
    (mavlink.MAV_CMD_NAV_DELAY, (12.5, 14, 30, -1), (12.5, 14, 30, -1)),
    (mavlink.MAV_CMD_DO_SET_SERVO, (9, 1900.7, 0, 0), (9, 1900, 0, 0)),
    (mavlink.MAV_CMD_DO_SET_RELAY, (2, 1, 0, 0), (2, 1, 0, 0)),
    (mavlink.MAV_CMD_DO_MOUNT_CONTROL, (-45.5, 0, 90, 0), (-45.5, 0, 90, 0)),
    (mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST, (25.5, 0, 1, 0), (25.5, 0, 0, 0)),  # its trigger flag is not read back
    (mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE, (1, 1000, 28, 200), (1, 1000, 28, 200)),
    (mavlink.MAV_CMD_DO_DIGICAM_CONTROL, (1, 2, -1, 0), (1, 2, -1, 0)),
    (mavlink.MAV_CMD_DO_GRIPPER, (1, 0, 0, 0), (1, 0, 0, 0)),
    (mavlink.MAV_CMD_DO_FENCE_ENABLE, (1, 0, 0, 0), (1, 0, 0, 0)),
])
def test_ardupilot_takes_the_do_commands_it_stores(command, params, kept):
    stored, diffs = _round_trip(ArduPilotCopterStorage(), _do(1, command, *params), "ardupilot")
    assert (stored.param1, stored.param2, stored.param3, stored.param4) == kept and diffs == []


def test_ardupilot_digicam_carries_its_fields_in_x_y_z():
    stored, _ = _round_trip(ArduPilotCopterStorage(),
                            _do(1, mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE, 1, 1000, 28, 200, x=2, y=7, z=1.5), "ardupilot")
    assert (stored.x, stored.y, stored.z) == (2, 7, 1.5)


@pytest.mark.parametrize("command", [mavlink.MAV_CMD_NAV_GUIDED_ENABLE, mavlink.MAV_CMD_DO_GO_AROUND])
def test_ardupilot_guided_enable_and_go_around_keep_a_location(command):
    item = wp(1, z=30.0, p1=1.0, p2=0.0, p4=0.0, command=command)
    stored, diffs = _round_trip(ArduPilotCopterStorage(), item, "ardupilot")
    assert (stored.x, stored.y, stored.frame) == (item.x, item.y, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    assert stored.z == pytest.approx(30.0) and diffs == []
    moved = MissionItemInt(**{**stored.__dict__, "x": stored.x + 10})
    assert compare_items([item], [moved], Tolerance.for_autopilot("ardupilot"))  # its position is compared


def test_px4_land_precision_is_a_uint16():
    land = wp(2, z=0.0, p2=2.7, p4=0.0, command=mavlink.MAV_CMD_NAV_LAND)
    stored, diffs = _round_trip(Px4Storage(), land, "px4")
    assert stored.param2 == 2.0 and diffs == []  # land_precision = param2 into a uint16_t
