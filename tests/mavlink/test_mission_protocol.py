"""The vehicle-side mission protocol state machine, driven by scripted messages and a fake clock."""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.mission_protocol import (
    FENCE,
    GLOBAL_FRAMES,
    MISSION,
    RALLY,
    MissionItemInt,
    MissionProtocol,
    MissionProtocolConfig,
    result_name,
)

GCS = (255, 190)
OTHER_GCS = (246, 190)
VEHICLE = (1, 1)


def item_msg(seq, mission_type=MISSION, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
             current=None, z=10.0):
    return mavlink.MAVLink_mission_item_int_message(
        VEHICLE[0], VEHICLE[1], seq, frame, mavlink.MAV_CMD_NAV_WAYPOINT,
        int(seq == 0) if current is None else current, 1,
        0.0, 2.0, 0.0, float("nan"), 473977419 + 100 * seq, 85455938 - 50 * seq, z + seq,
        mission_type)


def count_msg(count, mission_type=MISSION):
    return mavlink.MAVLink_mission_count_message(VEHICLE[0], VEHICLE[1], count, mission_type)


class Gcs:
    """Feeds one protocol instance as a GCS with the given ids; keeps the fake clock."""

    def __init__(self, proto: MissionProtocol, ids=GCS):
        self.proto = proto
        self.ids = ids
        self.now = 100.0

    def send(self, msg, dt=0.01):
        self.now += dt
        return self.proto.handle(msg, self.now, src_system=self.ids[0], src_component=self.ids[1])

    def tick(self, dt):
        self.now += dt
        return self.proto.tick(self.now)


def same_fields(a, b):
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if not (va == vb or (isinstance(va, float) and math.isnan(va) and math.isnan(vb))):
            return False
    return True


def types(out):
    return [m.get_type() for m in out]


def only(out, kind):
    assert types(out) == [kind], types(out)
    return out[0]


def assert_request(out, seq, mission_type=MISSION, to=GCS):
    req = only(out, "MISSION_REQUEST_INT")
    assert (req.seq, req.mission_type) == (seq, mission_type)
    assert (req.target_system, req.target_component) == to


def assert_ack(out, result, mission_type=MISSION, to=GCS):
    ack = only(out, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (result, mission_type), result_name(ack.type)
    assert (ack.target_system, ack.target_component) == to


def upload(gcs, n, mission_type=MISSION):
    assert_request(gcs.send(count_msg(n, mission_type)), 0, mission_type)
    out = []
    for seq in range(n):
        out = gcs.send(item_msg(seq, mission_type))
        if seq < n - 1:
            assert_request(out, seq + 1, mission_type)
    return out


def test_full_upload_stores_every_field_as_received():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_ack(upload(gcs, 5), mavlink.MAV_MISSION_ACCEPTED)
    stored = proto.stored_items(MISSION)
    assert [it.seq for it in stored] == list(range(5))
    for seq, it in enumerate(stored):
        expected = MissionItemInt.from_message(item_msg(seq))
        assert same_fields(it, expected)
        assert math.isnan(it.param4)  # the NaN survived untouched
        assert (it.target_system, it.target_component) == VEHICLE
        assert it.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert proto.current_seq == 0
    assert not proto.upload_in_progress
    assert proto.events[-1].kind == "upload" and proto.events[-1].ok
    assert proto.stats.uploads_accepted == 1 and proto.stats.rerequests == 0


def test_lost_item_is_rerequested_until_it_arrives():
    proto = MissionProtocol(MissionProtocolConfig(rerequest_interval_s=0.35))
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(3)), 0)
    assert_request(gcs.send(item_msg(0)), 1)
    # item 1 is lost: nothing before the interval, then one re-request per interval
    assert gcs.tick(0.2) == []
    assert_request(gcs.tick(0.2), 1)
    assert gcs.tick(0.1) == []
    assert_request(gcs.tick(0.3), 1)
    assert_request(gcs.send(item_msg(1)), 2)
    assert_ack(gcs.send(item_msg(2)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.stats.rerequests == 2
    assert len(proto.stored_items()) == 3


def test_lost_request_for_first_item_is_rerequested():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(2)), 0)
    assert_request(gcs.tick(0.4), 0)


def test_duplicate_items_are_tolerated():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(3)), 0)
    assert_request(gcs.send(item_msg(0)), 1)
    assert gcs.send(item_msg(0)) == []  # duplicate: ignored
    assert_request(gcs.send(item_msg(1)), 2)
    assert gcs.send(item_msg(1)) == []
    assert gcs.send(item_msg(0)) == []
    assert_ack(gcs.send(item_msg(2)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.stats.duplicate_items == 3
    assert [it.seq for it in proto.stored_items()] == [0, 1, 2]


def test_duplicate_count_does_not_restart_and_resent_final_item_is_acked_again():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(2)), 0)
    assert_request(gcs.send(count_msg(2)), 0)  # duplicated MISSION_COUNT: same request
    assert_request(gcs.send(item_msg(0)), 1)
    assert_ack(gcs.send(item_msg(1)), mavlink.MAV_MISSION_ACCEPTED)
    # the GCS missed our ACK and sends the final item again
    assert_ack(gcs.send(item_msg(1)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.stats.uploads_accepted == 1


def test_out_of_sequence_item_is_ignored_and_expected_one_requested():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(3)), 0)
    assert_request(gcs.send(item_msg(2)), 0)  # ahead of seq 0: ask for 0 again
    assert_request(gcs.send(item_msg(0)), 1)
    assert_request(gcs.send(item_msg(2)), 1)
    assert_request(gcs.send(item_msg(1)), 2)
    assert_ack(gcs.send(item_msg(2)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.stats.out_of_sequence_items == 2
    assert [it.seq for it in proto.stored_items()] == [0, 1, 2]


def test_no_space_when_count_exceeds_capacity():
    proto = MissionProtocol(MissionProtocolConfig(capacity=4))
    gcs = Gcs(proto)
    assert_ack(upload(gcs, 4), mavlink.MAV_MISSION_ACCEPTED)
    assert_ack(gcs.send(count_msg(5)), mavlink.MAV_MISSION_NO_SPACE)
    assert len(proto.stored_items()) == 4  # the old list stays
    assert not proto.upload_in_progress
    assert proto.events[-1].result == mavlink.MAV_MISSION_NO_SPACE


@pytest.mark.parametrize("result", [mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_DENIED,
                                    mavlink.MAV_MISSION_INVALID_PARAM5_X,
                                    mavlink.MAV_MISSION_NO_SPACE])
def test_forced_error_answers_the_count(result):
    proto = MissionProtocol(MissionProtocolConfig(forced_result=result))
    gcs = Gcs(proto)
    assert_ack(gcs.send(count_msg(3)), result)
    assert proto.stored_items() == ()
    assert not proto.upload_in_progress


def test_forced_error_after_some_items_and_switched_off_at_run_time():
    proto = MissionProtocol(MissionProtocolConfig(
        forced_result=mavlink.MAV_MISSION_INVALID_SEQUENCE, forced_result_after_items=2))
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(4)), 0)
    assert_request(gcs.send(item_msg(0)), 1)
    assert_ack(gcs.send(item_msg(1)), mavlink.MAV_MISSION_INVALID_SEQUENCE)
    assert proto.stored_items() == ()
    proto.reconfigure(forced_result=None)
    assert_ack(upload(gcs, 4), mavlink.MAV_MISSION_ACCEPTED)


def test_forced_error_past_the_count_replaces_the_final_ack():
    proto = MissionProtocol(MissionProtocolConfig(
        forced_result=mavlink.MAV_MISSION_ERROR, forced_result_after_items=99))
    gcs = Gcs(proto)
    assert_ack(upload(gcs, 3), mavlink.MAV_MISSION_ERROR)
    assert proto.stored_items() == ()


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="forced_result"):
        MissionProtocolConfig(forced_result=42)
    with pytest.raises(ValueError, match="capacity"):
        MissionProtocolConfig(capacity=-1)
    with pytest.raises(ValueError, match="transfer_timeout_s"):
        MissionProtocolConfig(rerequest_interval_s=1.0, transfer_timeout_s=0.5)


def test_unsupported_frame_is_rejected():
    proto = MissionProtocol(MissionProtocolConfig(supported_frames=GLOBAL_FRAMES))
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(2)), 0)
    out = gcs.send(item_msg(0, frame=mavlink.MAV_FRAME_LOCAL_NED))
    assert_ack(out, mavlink.MAV_MISSION_UNSUPPORTED_FRAME)
    assert proto.stored_items() == ()


def test_upload_times_out_without_progress():
    cfg = MissionProtocolConfig(rerequest_interval_s=0.35, transfer_timeout_s=2.0)
    proto = MissionProtocol(cfg)
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(3)), 0)
    assert_request(gcs.send(item_msg(0)), 1)
    rerequests = 0
    out = []
    for _ in range(100):
        out = gcs.tick(0.05)
        if types(out) == ["MISSION_ACK"]:
            break
        rerequests += len(out)
    assert_ack(out, mavlink.MAV_MISSION_OPERATION_CANCELLED)
    assert rerequests == 5  # at 0.35, 0.70, ... 1.75 s; the timeout at 2.0 s
    assert not proto.upload_in_progress
    assert proto.stored_items() == ()
    assert gcs.tick(1.0) == []
    ev = proto.events[-1]
    assert (ev.kind, ev.result) == ("upload", mavlink.MAV_MISSION_OPERATION_CANCELLED)
    # an item arriving afterwards is stray
    assert gcs.send(item_msg(1)) == []


def test_failed_upload_keeps_the_previous_list():
    proto = MissionProtocol(MissionProtocolConfig(transfer_timeout_s=1.0))
    gcs = Gcs(proto)
    upload(gcs, 3)
    before = proto.stored_items()
    assert_request(gcs.send(count_msg(5)), 0)
    gcs.send(item_msg(0))
    gcs.tick(1.5)
    assert proto.stored_items() == before


def test_count_zero_clears():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    upload(gcs, 2)
    assert_ack(gcs.send(count_msg(0)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.stored_items() == ()


def test_download_returns_what_was_uploaded():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    upload(gcs, 4)
    count = only(gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, MISSION)),
                 "MISSION_COUNT")
    assert (count.count, count.mission_type, count.target_system) == (4, MISSION, GCS[0])
    for seq in range(4):
        req = (mavlink.MAVLink_mission_request_int_message if seq % 2 == 0
               else mavlink.MAVLink_mission_request_message)(1, 1, seq, MISSION)
        it = only(gcs.send(req), "MISSION_ITEM_INT")
        sent = item_msg(seq)
        assert (it.target_system, it.target_component) == GCS
        for name in ("seq", "frame", "command", "current", "autocontinue", "param1", "param2",
                     "param3", "x", "y", "z", "mission_type"):
            assert getattr(it, name) == getattr(sent, name), name
    # out of range
    out = gcs.send(mavlink.MAVLink_mission_request_int_message(1, 1, 4, MISSION))
    assert_ack(out, mavlink.MAV_MISSION_INVALID_SEQUENCE)
    assert gcs.send(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_ACCEPTED,
                                                        MISSION)) == []
    assert proto.events[-1].kind == "download" and proto.events[-1].ok


def test_download_of_empty_list():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    count = only(gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, FENCE)),
                 "MISSION_COUNT")
    assert (count.count, count.mission_type) == (0, FENCE)


def test_mission_types_are_stored_separately_and_cleared():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_ack(upload(gcs, 3, MISSION), mavlink.MAV_MISSION_ACCEPTED, MISSION)
    assert_ack(upload(gcs, 2, FENCE), mavlink.MAV_MISSION_ACCEPTED, FENCE)
    assert_ack(upload(gcs, 1, RALLY), mavlink.MAV_MISSION_ACCEPTED, RALLY)
    assert [len(proto.stored_items(t)) for t in (MISSION, FENCE, RALLY)] == [3, 2, 1]
    assert all(it.mission_type == FENCE for it in proto.stored_items(FENCE))

    out = gcs.send(mavlink.MAVLink_mission_clear_all_message(1, 1, FENCE))
    assert_ack(out, mavlink.MAV_MISSION_ACCEPTED, FENCE)
    assert [len(proto.stored_items(t)) for t in (MISSION, FENCE, RALLY)] == [3, 0, 1]

    out = gcs.send(mavlink.MAVLink_mission_clear_all_message(1, 1, mavlink.MAV_MISSION_TYPE_ALL))
    assert_ack(out, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_ALL)
    assert [len(proto.stored_items(t)) for t in (MISSION, FENCE, RALLY)] == [0, 0, 0]


def test_item_of_another_type_does_not_enter_the_upload():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(2, FENCE)), 0, FENCE)
    assert gcs.send(item_msg(0, MISSION)) == []
    assert_request(gcs.send(item_msg(0, FENCE)), 1, FENCE)


def test_set_current():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    upload(gcs, 4)
    cur = only(gcs.send(mavlink.MAVLink_mission_set_current_message(1, 1, 2)), "MISSION_CURRENT")
    assert (cur.seq, cur.total) == (2, 4)
    assert proto.current_seq == 2
    cur = only(gcs.send(mavlink.MAVLink_mission_set_current_message(1, 1, 9)), "MISSION_CURRENT")
    assert cur.seq == 2  # out of range: unchanged
    assert proto.mission_current().seq == 2


def test_messages_for_other_targets_are_ignored():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    msg = mavlink.MAVLink_mission_count_message(1, 191, 3, MISSION)  # the companion's list
    assert gcs.send(msg) == []
    msg = mavlink.MAVLink_mission_count_message(2, 1, 3, MISSION)
    assert gcs.send(msg) == []
    assert not proto.upload_in_progress
    assert proto.stats.ignored_messages == 2
    assert gcs.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)) == []


def test_second_gcs_is_denied_while_an_upload_runs():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    other = Gcs(proto, OTHER_GCS)
    other.now = gcs.now
    assert_request(gcs.send(count_msg(2)), 0)
    assert_ack(other.send(count_msg(2)), mavlink.MAV_MISSION_DENIED, to=OTHER_GCS)
    assert other.send(item_msg(0)) == []
    assert_request(gcs.send(item_msg(0)), 1)


def test_gcs_cancel_ends_the_upload():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(3)), 0)
    gcs.send(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                                                 MISSION))
    assert not proto.upload_in_progress
    assert gcs.tick(1.0) == []


def test_source_ids_come_from_a_parsed_message():
    proto = MissionProtocol()
    sender = mavlink.MAVLink(None, srcSystem=42, srcComponent=7)
    buf = count_msg(1).pack(sender)
    parsed = mavlink.MAVLink(None).parse_buffer(buf)[0]
    out = proto.handle(parsed, 0.0)
    assert_request(out, 0, to=(42, 7))


def test_legacy_mission_item_is_converted_to_int():
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(1)), 0)
    legacy = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT, 1, 1,
        0, 0, 0, 0, 47.3977419, 8.5455938, 20.0, MISSION)
    assert_ack(gcs.send(legacy), mavlink.MAV_MISSION_ACCEPTED)
    it = proto.stored_items()[0]
    assert (it.x, it.y, it.z) == (473977419, 85455938, 20.0)
    # A local frame: metres become MISSION_ITEM_INT's metres * 1e4.
    assert_request(gcs.send(count_msg(1)), 0)
    local = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT, 1, 1,
        0, 0, 0, 0, 40.25, -15.5, -20.0, MISSION)
    assert_ack(gcs.send(local), mavlink.MAV_MISSION_ACCEPTED)
    it = proto.stored_items()[0]
    assert (it.x, it.y, it.z) == (402500, -155000, -20.0)


@pytest.mark.parametrize("bad_x", [float("nan"), float("inf"), -float("inf"), 1e30])
def test_legacy_item_with_unusable_x_is_refused_at_once_not_raised(bad_x):
    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert_request(gcs.send(count_msg(2)), 0)
    legacy = mavlink.MAVLink_mission_item_message(
        VEHICLE[0], VEHICLE[1], 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
        1, 1, 0.0, 0.0, 0.0, float("nan"), bad_x, 8.5, 10.0)
    assert_ack(gcs.send(legacy), mavlink.MAV_MISSION_INVALID_PARAM5_X)
    assert not proto.upload_in_progress and proto.stored_items() == ()
    assert gcs.send(legacy) == []  # a resend after the refusal is a stray item, not an error
    assert_ack(upload(gcs, 2), mavlink.MAV_MISSION_ACCEPTED)  # and the next upload works


# ------------------------------------------------------------------ named states, transition table


def test_each_direction_walks_its_table():
    from arrt_mav.mavlink.mission_protocol import TransferState

    proto = MissionProtocol()
    gcs = Gcs(proto)
    assert (proto.upload_state, proto.download_state) == (TransferState.IDLE, TransferState.IDLE)
    gcs.send(count_msg(2))
    assert proto.upload_state is TransferState.RECEIVING and proto.upload_in_progress
    gcs.send(item_msg(0))
    assert proto.upload_state is TransferState.RECEIVING
    assert_ack(gcs.send(item_msg(1)), mavlink.MAV_MISSION_ACCEPTED)
    assert proto.upload_state is TransferState.IDLE
    gcs.send(mavlink.MAVLink_mission_request_list_message(VEHICLE[0], VEHICLE[1], MISSION))
    assert proto.download_state is TransferState.SENDING
    gcs.send(count_msg(3))  # an upload may run beside the download
    assert (proto.upload_state, proto.download_state) == (TransferState.RECEIVING, TransferState.SENDING)
    gcs.tick(10.0)  # both time out
    assert (proto.upload_state, proto.download_state) == (TransferState.IDLE, TransferState.IDLE)


def test_every_ending_of_an_upload_returns_to_idle():
    from arrt_mav.mavlink.mission_protocol import TransferState

    endings = {
        "complete": lambda gcs: upload(gcs, 1),
        "refused": lambda gcs: (gcs.send(count_msg(1)), gcs.send(item_msg(0, frame=mavlink.MAV_FRAME_LOCAL_NED))),
        "cancelled": lambda gcs: (gcs.send(count_msg(2)), gcs.send(
            mavlink.MAVLink_mission_ack_message(VEHICLE[0], VEHICLE[1], mavlink.MAV_MISSION_OPERATION_CANCELLED, MISSION))),
        "timed_out": lambda gcs: (gcs.send(count_msg(2)), gcs.tick(10.0)),
    }
    for name, run in endings.items():
        proto = MissionProtocol(MissionProtocolConfig(supported_frames=GLOBAL_FRAMES))
        run(Gcs(proto))
        assert proto.upload_state is TransferState.IDLE, name


def test_a_move_the_table_does_not_list_is_a_bug_not_a_silent_change():
    from arrt_mav.mavlink.mission_protocol import (
        DOWNLOAD_TRANSITIONS, UPLOAD_TRANSITIONS, ProtocolStateError, TransferState, next_state)

    with pytest.raises(ProtocolStateError, match="idle"):
        next_state(UPLOAD_TRANSITIONS, TransferState.IDLE, "complete")
    with pytest.raises(ProtocolStateError):
        next_state(DOWNLOAD_TRANSITIONS, TransferState.IDLE, "acked")
    uploads = {s for pair in UPLOAD_TRANSITIONS.items() for s in (pair[0][0], pair[1])}
    downloads = {s for pair in DOWNLOAD_TRANSITIONS.items() for s in (pair[0][0], pair[1])}
    assert uploads == {TransferState.IDLE, TransferState.RECEIVING}
    assert downloads == {TransferState.IDLE, TransferState.SENDING}
