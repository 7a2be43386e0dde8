"""The request protocol state machine, driven by scripted messages and a fake clock."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.mavlink.requests import (
    CancelJob,
    MAX_REMEMBERED_FINALS,
    JobOutcome,
    Log,
    Reason,
    REASON_RESULT,
    RequestConfig,
    RequestServer,
    Send,
    StartJob,
    VehicleState,
    statustext,
)
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[2]
GCS = (255, 190)
SYS, COMP = 1, 195


@pytest.fixture(scope="module")
def mission():
    return load_mission(ROOT / "missions" / "paper-small.yaml")


def geo(mission, p):
    lat, lon, alt = enu_to_geodetic(np.asarray(p, dtype=float), mission.origin)
    return float(lat), float(lon), float(alt)


def server(mission, **cfg):
    srv = RequestServer(mission, RequestConfig(**cfg))
    srv.on_vehicle_link(True, 0.0)
    lat, lon, alt = geo(mission, (0.0, 0.0, 0.0))
    srv.on_vehicle(VehicleState(lat, lon, alt, time_s=0.0))
    return srv


def cmd_int(mission, goal, request_id=7, frame=6, target=(SYS, COMP), command=mavlink.MAV_CMD_USER_1):
    if frame == 6:
        lat, lon, alt = geo(mission, goal)
        x, y, z = int(round(lat * 1e7)), int(round(lon * 1e7)), alt
    elif frame == 1:
        e, n, u = goal
        x, y, z = int(round(n * 1e4)), int(round(e * 1e4)), -u
    else:
        x, y, z = 0, 0, 0.0
    return mavlink.MAVLink_command_int_message(*target, frame, command, 0, 0, float(request_id), 0, 0, 0, x, y, z)


def sent(actions, kind=None):
    msgs = [a.message for a in actions if isinstance(a, Send)]
    return [m for m in msgs if kind is None or m.get_type() == kind]


def acks(actions):
    return sent(actions, "COMMAND_ACK")


def texts(actions):
    return "".join(m.text if isinstance(m.text, str) else m.text.decode() for m in sent(actions, "STATUSTEXT"))


def jobs(actions):
    return [a.job for a in actions if isinstance(a, StartJob)]


def feed(srv, msg, now=0.5, src=GCS):
    return srv.on_message(msg, now, src_system=src[0], src_component=src[1])


def test_valid_request_starts_job_and_acks_in_progress(mission):
    srv = server(mission)
    out = feed(srv, cmd_int(mission, (50, 50, 50)))
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_IN_PROGRESS and ack.command == 31010
    assert (ack.target_system, ack.target_component) == GCS
    (job,) = jobs(out)
    assert job.request_id == 7 and job.requester == GCS and job.takeoff is True
    np.testing.assert_allclose(job.goals_m[0], (50, 50, 50), atol=0.01)
    np.testing.assert_allclose(job.start_m, (0, 0, 0), atol=0.01)
    assert srv.busy


def test_local_ned_frame(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (46.0, 10.0, 30.0), frame=1)))
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 30), atol=1e-3)


def test_progress_then_accepted_with_statustext(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50))))
    out = srv.on_job_progress(job.job_id, 40, 1.0)
    assert acks(out)[0].progress == 40
    assert srv.on_job_progress(job.job_id, 40, 1.1) == []  # unchanged and recent: nothing
    assert acks(srv.tick(2.2))[0].progress == 40  # repeated at the interval
    out = srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=9), 3.0)
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and ack.result_param2 == 0
    assert "9 items" in texts(out)
    assert not srv.busy


@pytest.mark.parametrize(
    "goal, frame, reason",
    [
        ((60, 10, 10), 6, Reason.OUT_OF_BOUNDS),
        ((7, 10, 10), 6, Reason.GOAL_IN_OBSTACLE),
        ((10, 10, 10), 5, Reason.UNSUPPORTED_FRAME),
        ((0, 0, 0), 6, Reason.INVALID_VALUE),  # where the vehicle already is
    ],
)
def test_bad_goals_are_denied_with_reason(mission, goal, frame, reason):
    srv = server(mission)
    out = feed(srv, cmd_int(mission, goal, frame=frame))
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_DENIED == REASON_RESULT[reason]
    assert ack.result_param2 == reason
    assert reason.name in texts(out)
    assert not jobs(out) and not srv.busy


def test_nan_altitude_and_nan_request_id(mission):
    srv = server(mission)
    msg = cmd_int(mission, (30, 30, 40))
    msg.z = math.nan
    assert acks(feed(srv, msg))[0].result_param2 == Reason.INVALID_VALUE
    msg = cmd_int(mission, (30, 30, 40))
    msg.param1 = math.nan
    assert acks(feed(srv, msg))[0].result_param2 == Reason.INVALID_VALUE
    assert jobs(feed(srv, cmd_int(mission, (30, 30, 40), request_id=8)))  # still serving


def test_busy_then_serves_next(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=1)))
    out = feed(srv, cmd_int(mission, (46, 10, 10), request_id=2))
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and ack.result_param2 == Reason.BUSY
    srv.on_job_done(job.job_id, JobOutcome(Reason.UPLOAD_FAILED, "vehicle NACK"), 2.0)
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=2), now=2.5))


def test_warming_up_refuses_with_its_step_then_the_same_request_id_is_served(mission):
    srv = server(mission)
    srv.warming_up = "step 1 of 2, the global stage"
    out = feed(srv, cmd_int(mission, (50, 50, 50), request_id=4))
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and ack.result_param2 == Reason.WARMING_UP == 21
    assert "warming up (step 1 of 2, the global stage)" in texts(out) and not jobs(out)
    srv.warming_up = None
    # not remembered as a final: the retry with the same id plans instead of replaying the refusal
    assert jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=4), now=1.0))


def test_warming_up_refuses_a_sparse_mission_upload(mission):
    srv = server(mission)
    srv.warming_up = "starting"
    out = feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, 2, 0))
    (mission_ack,) = sent(out, "MISSION_ACK")
    assert mission_ack.type == mavlink.MAV_MISSION_DENIED and acks(out)[0].result_param2 == Reason.WARMING_UP


def test_retransmitted_request_is_not_busy_and_final_is_replayed(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=3)))
    out = feed(srv, cmd_int(mission, (50, 50, 50), request_id=3), now=0.7)
    assert acks(out)[0].result == mavlink.MAV_RESULT_IN_PROGRESS and not jobs(out)
    failed = srv.on_job_done(job.job_id, JobOutcome(Reason.NO_PATH), 1.0)
    assert acks(failed)[0].result == mavlink.MAV_RESULT_FAILED
    again = feed(srv, cmd_int(mission, (50, 50, 50), request_id=3), now=1.5)
    assert not jobs(again) and acks(again)[0].result_param2 == Reason.NO_PATH
    srv.tick(31.0)  # a late retransmission (30 s after the final) is still replayed, not planned again
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=31.0))
    late = feed(srv, cmd_int(mission, (50, 50, 50), request_id=3), now=31.0)
    assert not jobs(late) and acks(late)[0].result_param2 == Reason.NO_PATH
    srv.tick(62.0)  # the 60 s replay window is over: the same id is a new request
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=62.0))
    assert jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=3), now=62.1))


def test_replay_window_is_configurable(mission):
    srv = server(mission, replay_window_s=5.0)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=4)))
    srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=9), 1.0)
    srv.tick(7.0)
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=7.0))
    assert jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=4), now=7.1))


def test_sender_with_the_vehicles_system_id_gets_a_reason(mission):
    srv = server(mission)
    out = feed(srv, cmd_int(mission, (46, 10, 10)), src=(1, 190))
    assert not jobs(out)
    (ack,) = acks(out)
    assert ack.result == mavlink.MAV_RESULT_DENIED and ack.result_param2 == Reason.SENDER_NOT_ALLOWED
    assert "vehicle's own" in texts(out)
    count = mavlink.MAVLink_mission_count_message(SYS, COMP, 1, 0)
    out = feed(srv, count, src=(1, 190))
    assert [m.type for m in sent(out, "MISSION_ACK")] == [mavlink.MAV_MISSION_DENIED]
    assert acks(out)[0].result_param2 == Reason.SENDER_NOT_ALLOWED


def test_allow_list(mission):
    srv = server(mission, allowed_system_ids=frozenset({255}))
    out = feed(srv, cmd_int(mission, (46, 10, 10)), src=(42, 190))
    assert not jobs(out) and acks(out)[0].result_param2 == Reason.SENDER_NOT_ALLOWED
    assert "allowed_gcs_system_ids" in texts(out)
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10)), src=(255, 190)))
    with pytest.raises(ValueError, match="own system id"):
        RequestConfig(allowed_system_ids=frozenset({1}))


def test_same_id_with_another_goal_is_a_new_request(mission):
    # A GCS restarted within the replay window reuses id 1: it must not get the old ACCEPTED.
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=1)))
    other = feed(srv, cmd_int(mission, (46, 10, 10), request_id=1), now=0.6)  # while the first runs
    assert acks(other)[0].result_param2 == Reason.BUSY and not jobs(other)
    done = srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=5), 1.0)
    assert acks(done)[0].progress == 100
    replay = feed(srv, cmd_int(mission, (50, 50, 50), request_id=1), now=1.5)
    (ack,) = acks(replay)
    assert (ack.result, ack.progress, ack.result_param2) == (mavlink.MAV_RESULT_ACCEPTED, 100, Reason.OK)
    assert not jobs(replay)
    (new,) = jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=1), now=2.0))
    np.testing.assert_allclose(new.goals_m[0], (46, 10, 10), atol=0.01)


def test_final_is_replayed_while_another_request_runs(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=1)))
    srv.on_job_done(job.job_id, JobOutcome(Reason.NO_PATH), 1.0)
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=1.0))
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=2), now=1.2, src=(250, 1)))
    (ack,) = acks(feed(srv, cmd_int(mission, (50, 50, 50), request_id=1), now=1.5))  # request 1's ACK was lost
    assert ack.result == mavlink.MAV_RESULT_FAILED and ack.result_param2 == Reason.NO_PATH


def test_home_off_the_origin_altitude_is_placed_not_refused(mission):
    srv = server(mission)
    lat, lon, alt = geo(mission, (0, 0, 0))
    # landed on the floor, GPS home 2 m above the origin: home is the floor, goals keep their height
    srv.on_vehicle(VehicleState(lat, lon, alt, time_s=0.0, home_alt_amsl_m=mission.origin.alt_amsl_m + 2.0))
    (job,) = jobs(feed(srv, cmd_int(mission, (46, 10, 10))))
    assert job.home_z_m == pytest.approx(0.0, abs=1e-6) and job.start_m[2] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 10), atol=0.01)
    srv.on_job_done(job.job_id, JobOutcome(Reason.NO_PATH), 0.6)
    # airborne 20 m above a home 25 m above the origin: the vehicle is at map z 45, a goal
    # "10 m above home" is at map z 35
    srv.on_vehicle(VehicleState(*geo(mission, (2, 2, 20)), time_s=0.7, on_ground=False,
                                home_alt_amsl_m=mission.origin.alt_amsl_m + 25.0))
    (job,) = jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=8), now=0.8))
    assert job.home_z_m == pytest.approx(25.0) and job.start_m[2] == pytest.approx(45.0, abs=1e-3)
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 35), atol=0.01)


def test_landed_home_the_map_cannot_hold_is_refused(mission):
    srv = server(mission)
    lat, lon, alt = geo(mission, (0, 0, 0))
    srv.on_vehicle(VehicleState(lat, lon, alt, time_s=0.0, home_alt_amsl_m=mission.origin.alt_amsl_m + 25.0))
    out = feed(srv, cmd_int(mission, (50, 50, 50)))
    assert acks(out)[0].result_param2 == Reason.START_INVALID and "nearest surface under it is floor" in texts(out)


def test_frame_3_is_global_relative_alt_too(mission):
    srv = server(mission)
    msg = cmd_int(mission, (46, 10, 30))
    msg.frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    (job,) = jobs(feed(srv, msg))
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 30), atol=0.01)


def test_targets(mission):
    srv = server(mission)
    assert feed(srv, cmd_int(mission, (30, 30, 40), target=(1, 1))) == []  # the autopilot's
    assert feed(srv, cmd_int(mission, (30, 30, 40), target=(2, 5))) == []
    assert feed(srv, cmd_int(mission, (30, 30, 40), target=(2, 195))) == []  # another vehicle's companion
    assert feed(srv, cmd_int(mission, (30, 30, 40), target=(0, 1))) == []
    for target in ((0, 0), (0, 195), (1, 0)):  # broadcasts
        (ack,) = acks(feed(srv, cmd_int(mission, (30, 30, 40), target=target)))
        assert ack.result == mavlink.MAV_RESULT_DENIED and ack.result_param2 == Reason.WRONG_TARGET
    other = feed(srv, cmd_int(mission, (30, 30, 40), command=400))
    assert acks(other)[0].result == mavlink.MAV_RESULT_UNSUPPORTED


def test_command_long_is_refused(mission):
    srv = server(mission)
    msg = mavlink.MAVLink_command_long_message(SYS, COMP, 31010, 0, 1, 0, 0, 0, 0, 0, 0)
    assert acks(feed(srv, msg))[0].result_param2 == Reason.UNSUPPORTED_FRAME


def test_no_vehicle_and_stale_position(mission):
    srv = RequestServer(mission, RequestConfig())
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40))))[0].result_param2 == Reason.NO_VEHICLE
    srv.on_vehicle_link(True, 0.0)
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40), request_id=9)))[0].result_param2 == Reason.NO_POSITION
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=0.0))
    out = feed(srv, cmd_int(mission, (30, 30, 40), request_id=10), now=10.0)
    assert acks(out)[0].result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def test_start_in_air_and_start_outside(mission):
    srv = server(mission)
    srv.on_vehicle(VehicleState(*geo(mission, (2, 2, 20)), time_s=0.0))
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50))))
    assert job.takeoff is False
    srv = server(mission)
    srv.on_vehicle(VehicleState(*geo(mission, (-30, 2, 20)), time_s=0.0))
    assert acks(feed(srv, cmd_int(mission, (50, 50, 50))))[0].result_param2 == Reason.START_INVALID


def test_map_reload_applies_to_next_request(mission):
    srv = server(mission)
    from dataclasses import replace

    from arrt_mav.world import World

    smaller = replace(mission, world=World((0, 0, 0), (20, 20, 20), ()))
    srv.set_mission(smaller)
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40))))[0].result_param2 == Reason.OUT_OF_BOUNDS


def test_shutdown_fails_running_job(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50))))
    out = srv.shutdown(1.0)
    assert any(isinstance(a, CancelJob) and a.job_id == job.job_id for a in out)
    assert acks(out)[0].result_param2 == Reason.SHUTTING_DOWN
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40), request_id=2)))[0].result_param2 == Reason.SHUTTING_DOWN


def test_long_statustext_is_chunked():
    msgs = statustext(mavlink.MAV_SEVERITY_INFO, "x" * 120, 4)
    assert len(msgs) == 3 and {m.id for m in msgs} == {5} and [m.chunk_seq for m in msgs] == [0, 1, 2]
    assert statustext(mavlink.MAV_SEVERITY_INFO, "short")[0].id == 0


# ------------------------------------------------------------ sparse missions


def mission_items(mission, points, frame=6, command=mavlink.MAV_CMD_NAV_WAYPOINT):
    items = []
    for seq, p in enumerate(points):
        lat, lon, alt = geo(mission, p)
        items.append(mavlink.MAVLink_mission_item_int_message(
            SYS, COMP, seq, frame, command, 0, 1, 0, 0, 0, math.nan, int(round(lat * 1e7)), int(round(lon * 1e7)), alt, 0))
    return items


def upload(srv, items, now=1.0):
    out = feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, len(items), 0), now)
    allout = list(out)
    for item in items:
        reqs = sent(out, "MISSION_REQUEST_INT")
        assert reqs and reqs[0].seq == item.seq
        out = feed(srv, item, now)
        allout += out
    return out, allout


def test_sparse_mission_starts_multi_leg_job(mission):
    srv = server(mission)
    last, _ = upload(srv, mission_items(mission, [(15, 40, 20), (50, 50, 50)]))
    (ack,) = sent(last, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and (ack.target_system, ack.target_component) == GCS
    (job,) = jobs(last)
    assert job.kind == "mission" and len(job.goals_m) == 2
    np.testing.assert_allclose(job.goals_m[1], (50, 50, 50), atol=0.01)
    assert acks(last)[0].result == mavlink.MAV_RESULT_IN_PROGRESS
    assert len(srv.sparse_items()) == 2


def test_sparse_mission_of_legacy_local_items(mission):
    # MISSION_ITEM (floats) in LOCAL_NED: metres, not MISSION_ITEM_INT's metres * 1e4.
    srv = server(mission)
    item = mavlink.MAVLink_mission_item_message(SYS, COMP, 0, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT,
                                                0, 1, 0, 0, 0, math.nan, 40.0, 15.0, -20.0, 0)
    feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, 1, 0), 1.0)
    (job,) = jobs(feed(srv, item, 1.0))
    np.testing.assert_allclose(job.goals_m[0], (15, 40, 20), atol=1e-3)


def test_sparse_mission_goal_in_obstacle_nacked(mission):
    srv = server(mission)
    last, _ = upload(srv, mission_items(mission, [(15, 40, 20), (30, 30, 30)]))
    (ack,) = sent(last, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_DENIED
    assert acks(last)[0].result_param2 == Reason.GOAL_IN_OBSTACLE and not jobs(last)
    assert srv.sparse_items() == ()
    # The final item re-sent (our ACK lost) gets the same verdict, not ACCEPTED.
    again = feed(srv, mission_items(mission, [(15, 40, 20), (30, 30, 30)])[1], 1.2)
    assert sent(again, "MISSION_ACK")[0].type == mavlink.MAV_MISSION_DENIED


def test_sparse_mission_bad_frame_and_command(mission):
    srv = server(mission)
    last, _ = upload(srv, mission_items(mission, [(15, 40, 20)], frame=2))
    assert sent(last, "MISSION_ACK")[0].type == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    last, _ = upload(srv, mission_items(mission, [(15, 40, 20)], command=mavlink.MAV_CMD_DO_SET_SERVO), now=2.0)
    assert sent(last, "MISSION_ACK")[0].type == mavlink.MAV_MISSION_UNSUPPORTED
    assert acks(last)[0].result_param2 == Reason.UNSUPPORTED_COMMAND


def test_sparse_mission_busy_and_too_long(mission):
    srv = server(mission, max_sparse_items=3)
    jobs(feed(srv, cmd_int(mission, (50, 50, 50))))
    out = feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, 2, 0), 1.0)
    assert sent(out, "MISSION_ACK")[0].type == mavlink.MAV_MISSION_DENIED
    assert acks(out)[0].result_param2 == Reason.BUSY
    srv2 = server(mission, max_sparse_items=3)
    out = feed(srv2, mavlink.MAVLink_mission_count_message(SYS, COMP, 4, 0), 1.0)
    assert sent(out, "MISSION_ACK")[0].type == mavlink.MAV_MISSION_NO_SPACE


def test_mission_traffic_for_the_autopilot_is_ignored(mission):
    srv = server(mission)
    assert feed(srv, mavlink.MAVLink_mission_count_message(SYS, 1, 2, 0)) == []
    assert feed(srv, mavlink.MAVLink_mission_request_list_message(SYS, 1, 0)) == []
    # The autopilot's replies to our own upload (addressed to 195) are not a GCS's requests.
    assert feed(srv, mavlink.MAVLink_mission_request_int_message(SYS, COMP, 0, 0), src=(SYS, 1)) == []
    assert feed(srv, mavlink.MAVLink_mission_ack_message(SYS, COMP, 0, 0), src=(SYS, 1)) == []


def test_sparse_download_and_rerequest(mission):
    srv = server(mission)
    out = feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, 1, 0), 1.0)
    assert sent(out, "MISSION_REQUEST_INT")
    assert sent(srv.tick(1.5), "MISSION_REQUEST_INT")  # lost item re-requested
    feed(srv, mission_items(mission, [(15, 40, 20)])[0], 1.6)
    out = feed(srv, mavlink.MAVLink_mission_request_list_message(SYS, COMP, 0), 2.0)
    assert sent(out, "MISSION_COUNT")[0].count == 1


def test_logs_are_structured(mission):
    srv = server(mission)
    out = feed(srv, cmd_int(mission, (50, 50, 50)))
    (log,) = [a for a in out if isinstance(a, Log)]
    assert log.event == "request_accepted" and log.fields["request_id"] == 7


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_sparse_legacy_item_with_non_finite_position_is_refused_not_raised(mission, bad):
    # A legacy MISSION_ITEM (floats) whose x is NaN or inf: a NACK with a reason on the first try and
    # on every resend, never an exception.
    srv = server(mission)
    item = mavlink.MAVLink_mission_item_message(SYS, COMP, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, math.nan, bad, 8.5, 10.0, 0)
    feed(srv, mavlink.MAVLink_mission_count_message(SYS, COMP, 1, 0), 1.0)
    for t in (1.1, 1.5, 2.0):  # the GCS resends the item it thinks was lost
        out = feed(srv, item, t)
        assert not jobs(out)
        nacks = [m.type for m in sent(out, "MISSION_ACK")]
        assert all(n != mavlink.MAV_MISSION_ACCEPTED for n in nacks), nacks
    srv.tick(3.0)
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=3.0))
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=9), 3.1))  # still serving


def test_remembered_finals_are_bounded_and_the_newest_still_replays(mission):
    # Every final is remembered for replay_window_s; a sender flooding distinct request ids must not
    # grow that memory without bound (it is pruned every tick), and recent retransmissions still replay.
    srv = server(mission)
    n = 3 * MAX_REMEMBERED_FINALS
    here = geo(mission, (0, 0, 0))
    for rid in range(1, n + 1):  # paced under the reply limit (2 a second per sender)
        srv.on_vehicle(VehicleState(*here, time_s=0.5 * rid))
        out = feed(srv, cmd_int(mission, (500, 500, 500), request_id=rid), now=0.5 * rid)  # outside the map: refused
        assert not jobs(out) and acks(out)[-1].result != mavlink.MAV_RESULT_ACCEPTED
    assert len(srv._finals) == MAX_REMEMBERED_FINALS
    srv.on_vehicle(VehicleState(*here, time_s=0.5 * n + 0.5))
    newest = feed(srv, cmd_int(mission, (500, 500, 500), request_id=n), now=0.5 * n + 0.5)
    assert any(isinstance(a, Log) and a.event == "replayed_final" for a in newest), newest
    oldest = feed(srv, cmd_int(mission, (500, 500, 500), request_id=1), now=0.5 * n + 1.0)
    assert not any(isinstance(a, Log) and a.event == "replayed_final" for a in oldest)
    assert any(isinstance(a, Log) and a.event == "request_final" for a in oldest)


# ------------------------------------------------------------------ what is remembered


def _flying_mission():
    from arrt_mav.mavlink.flight_mode import FlightMode

    return FlightMode("px4", armed=True, name="AUTO.MISSION", executing_mission=True)


def test_mission_running_is_not_replayed_and_param2_is_a_new_request(mission):
    # The refusal text says "send param2 = 1": the same id with param2 = 1 must be planned, not get 19 again.
    srv = server(mission)
    srv.on_flight_mode(_flying_mission())
    srv.on_vehicle(VehicleState(*geo(mission, (10, 10, 20)), time_s=0.0, on_ground=False))
    (ack,) = acks(feed(srv, cmd_int(mission, (46, 10, 10), request_id=30)))
    assert ack.result_param2 == Reason.MISSION_RUNNING
    again = cmd_int(mission, (46, 10, 10), request_id=30)
    again.param2 = 1.0
    (job,) = jobs(feed(srv, again, now=0.8))
    assert job.replaces_flown_mission


def test_mission_running_is_not_replayed_once_the_vehicle_holds(mission):
    from arrt_mav.mavlink.flight_mode import FlightMode

    srv = server(mission)
    srv.on_flight_mode(_flying_mission())
    assert acks(feed(srv, cmd_int(mission, (46, 10, 10), request_id=31)))[0].result_param2 == Reason.MISSION_RUNNING
    srv.on_flight_mode(FlightMode("px4", armed=True, name="AUTO.LOITER", executing_mission=False))
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=31), now=0.9))


def test_no_vehicle_is_not_replayed_after_the_vehicle_is_back(mission):
    srv = RequestServer(mission, RequestConfig())
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40), request_id=32)))[0].result_param2 == Reason.NO_VEHICLE
    srv.on_vehicle_link(True, 1.0)
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40), request_id=32), now=1.1))[0].result_param2 == Reason.NO_POSITION
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=1.2))
    assert jobs(feed(srv, cmd_int(mission, (30, 30, 40), request_id=32), now=1.3))


@pytest.mark.parametrize("reason", [Reason.UPLOAD_FAILED, Reason.UPLOAD_TIMEOUT, Reason.VERIFY_MISMATCH])
def test_a_failed_upload_is_tried_again_on_retransmission(mission, reason):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=33)))
    srv.on_job_done(job.job_id, JobOutcome(reason), 1.0)
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=1.0))
    assert jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=33), now=1.5))


def test_final_outcomes_are_still_replayed(mission):
    srv = server(mission)
    (ack,) = acks(feed(srv, cmd_int(mission, (200, 10, 10), request_id=34)))
    assert ack.result_param2 == Reason.OUT_OF_BOUNDS
    replay = feed(srv, cmd_int(mission, (200, 10, 10), request_id=34), now=0.7)
    assert any(isinstance(a, Log) and a.event == "replayed_final" for a in replay)


def test_the_fingerprint_covers_every_param(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=35)))
    srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=9), 1.0)
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=1.0))
    for name in ("param2", "param3", "param4"):
        other = cmd_int(mission, (50, 50, 50), request_id=35)
        setattr(other, name, 5.0)
        out = feed(srv, other, now=1.5)
        assert not any(isinstance(a, Log) and a.event == "replayed_final" for a in out), name
        for started in jobs(out):
            srv.on_job_done(started.job_id, JobOutcome(Reason.OK, item_count=9), 1.6)


# ------------------------------------------------------------------ bounded replies


def test_a_flood_of_refused_requests_gets_a_bounded_number_of_replies(mission):
    srv = server(mission)
    sent_count = 0
    for i in range(1000):  # 100 Hz for 10 s, all refused (outside the map)
        srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=0.01 * i))
        out = feed(srv, cmd_int(mission, (500, 500, 500), request_id=i), now=0.01 * i)
        sent_count += len(sent(out))
        assert not jobs(out)
    # 5 at once, then 2 a second: about 25 refusals, each a COMMAND_ACK and 1-3 STATUSTEXTs.
    assert sent_count <= 4 * (5 + 2 * 10 + 1), sent_count
    assert srv.replies_not_sent >= 1000 - 26
    # The next refusal that passes says how many were left out; a valid request is served at once.
    srv.on_vehicle(VehicleState(*geo(mission, (0, 0, 0)), time_s=20.0))
    later = feed(srv, cmd_int(mission, (500, 500, 500), request_id=5000), now=20.0)
    assert "similar replies not sent" in texts(later)
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), request_id=5001), now=20.1))


def test_forged_mission_counts_from_rotating_ids_are_bounded_for_everyone(mission):
    srv = server(mission)
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50), request_id=1)))  # busy: every upload is refused
    denied = 0
    for i in range(100):  # one second at 100 Hz, a new forged sender each time
        count = mavlink.MAVLink_mission_count_message(SYS, COMP, 3, 0)
        out = feed(srv, count, now=1.0 + 0.01 * i, src=(10 + i, 190))
        denied += len(sent(out, "MISSION_ACK"))
    assert denied <= 20 + 10 + 1, denied  # the shared bucket: 20 at once, 10 a second


def test_repeated_log_lines_are_folded_with_a_count():
    from arrt_mav.mavlink.reply_limits import LogCoalescer

    logs = LogCoalescer(interval_s=5.0)
    lines = [line for t in range(100) for line in logs.offer(("request_final", "OUT_OF_BOUNDS"), "warning",
                                                             "request_final", {"n": t}, now_s=0.1 * t)]
    assert lines == [("warning", "request_final", {"n": 0}), ("warning", "request_final", {"n": 50, "repeated": 49})]
    assert logs.flush(10.0) == [("warning", "request_final", {"n": 99, "repeated": 49})]
    assert logs.flush(20.0) == []


# ------------------------------------------------------------------ standard ids and commands


def pathplanning(mission, goal, request_id=40, param2=1.0, frame=3, target=(SYS, COMP)):
    lat, lon, alt = geo(mission, goal)
    return mavlink.MAVLink_command_int_message(*target, frame, mavlink.MAV_CMD_NAV_PATHPLANNING, 0, 0, 0.0, param2,
                                               float(request_id), math.nan, int(round(lat * 1e7)),
                                               int(round(lon * 1e7)), alt)


def test_nav_pathplanning_81_plans_to_the_goal_in_params_5_to_7(mission):
    srv = server(mission)
    out = feed(srv, pathplanning(mission, (46, 10, 10)))
    (job,) = jobs(out)
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 10), atol=0.01)
    assert job.request_id == 40 and acks(out)[0].command == 81  # replies carry the request's command
    done = srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=7), 1.0)
    assert (acks(done)[0].command, acks(done)[0].result) == (81, mavlink.MAV_RESULT_ACCEPTED)
    replay = feed(srv, pathplanning(mission, (46, 10, 10)), now=1.5)
    assert acks(replay)[0].command == 81 and not jobs(replay)


def test_nav_pathplanning_param2_as_its_spec_says(mission):
    srv = server(mission)
    (ack,) = acks(feed(srv, pathplanning(mission, (46, 10, 10), param2=0.0)))  # "disable full path planning"
    assert ack.command == 81 and ack.result_param2 == Reason.INVALID_VALUE
    assert acks(feed(srv, pathplanning(mission, (46, 10, 10), request_id=41, param2=7.0), now=0.6))[0].result_param2 \
        == Reason.INVALID_VALUE
    srv.on_flight_mode(_flying_mission())
    srv.on_vehicle(VehicleState(*geo(mission, (10, 10, 20)), time_s=0.6, on_ground=False))
    (ack,) = acks(feed(srv, pathplanning(mission, (46, 10, 10), request_id=42, param2=1.0), now=0.7))
    assert ack.result_param2 == Reason.MISSION_RUNNING
    (job,) = jobs(feed(srv, pathplanning(mission, (46, 10, 10), request_id=42, param2=3.0), now=0.8))
    assert job.replaces_flown_mission  # 3 = "enable and reset planned route"


@pytest.mark.parametrize("frame", [3, 6])
def test_relative_frames_3_and_6_are_the_same(mission, frame):
    srv = server(mission)
    (job,) = jobs(feed(srv, pathplanning(mission, (46, 10, 10), frame=frame)))
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 10), atol=0.01)


def test_frame_0_takes_the_altitude_amsl(mission):
    srv = server(mission)
    lat, lon, alt_rel = geo(mission, (46, 10, 10))
    msg = mavlink.MAVLink_command_int_message(SYS, COMP, 0, mavlink.MAV_CMD_USER_1, 0, 0, 43.0, 0, 0, 0,
                                              int(round(lat * 1e7)), int(round(lon * 1e7)),
                                              alt_rel + mission.origin.alt_amsl_m)
    (job,) = jobs(feed(srv, msg))
    np.testing.assert_allclose(job.goals_m[0], (46, 10, 10), atol=0.01)


def test_component_191_still_configurable(mission):
    srv = server(mission, component_id=191)
    assert jobs(feed(srv, cmd_int(mission, (46, 10, 10), target=(SYS, 191))))
    assert feed(srv, cmd_int(mission, (46, 10, 10), request_id=8, target=(SYS, 195)), now=0.6) == []  # not ours now


def test_the_job_slot_walks_its_table(mission):
    from arrt_mav.mavlink.requests import ServerState

    srv = server(mission)
    assert srv.state is ServerState.IDLE
    (job,) = jobs(feed(srv, cmd_int(mission, (50, 50, 50))))
    assert srv.state is ServerState.RUNNING and srv.current_job == job
    assert acks(feed(srv, cmd_int(mission, (30, 30, 40), request_id=2)))[0].result_param2 == Reason.BUSY
    assert srv.state is ServerState.RUNNING  # a refusal moves nothing
    srv.on_job_done(job.job_id, JobOutcome(Reason.OK, item_count=3), 2.0)
    assert srv.state is ServerState.IDLE and srv.current_job is None
    srv.shutdown(3.0)
    assert srv.state is ServerState.STOPPED
    srv.shutdown(3.5)  # a second SIGTERM is no error
    assert srv.state is ServerState.STOPPED


def test_a_move_the_server_table_does_not_list_is_a_bug(mission):
    from arrt_mav.mavlink.requests import SERVER_TRANSITIONS, ServerState, ServerStateError

    srv = server(mission)
    with pytest.raises(ServerStateError, match="idle"):
        srv._move("done")
    srv.shutdown(1.0)
    with pytest.raises(ServerStateError, match="stopped"):
        srv._move("start")
    assert {s for (s, _), n in SERVER_TRANSITIONS.items()} | set(SERVER_TRANSITIONS.values()) == set(ServerState)
