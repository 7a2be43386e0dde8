"""The job pipeline on its own: a thread worker and the scripted transport, no links, no MAVSDK."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from test_uploader import ScriptedTransport

from arrt_mav.autopilot_profile import PX4
from arrt_mav.compiler import MissionRequest
from arrt_mav.mavlink.daemon_config import DaemonConfig
from arrt_mav.mavlink.job_pipeline import JobContext, JobPipeline, upload_failure
from arrt_mav.mavlink.requests import PlanJob, Reason
from arrt_mav.sim.storage import storage_for
from arrt_mav.mavlink.uploader import (
    ReadbackMismatchError,
    TransportError,
    UploadPrecheckError,
    UploadTimeoutError,
    VehicleNackError,
    from_wire,
)
from arrt_mav.mission import items_to_stations
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[2]
MAP = ROOT / "missions" / "paper-small.yaml"


@pytest.fixture(scope="module")
def mission():
    return load_mission(MAP)


def config(**kw):
    base = {"autopilot_url": "udpin://127.0.0.1:1", "gcs_url": "udpin://127.0.0.1:2", "map_path": str(MAP),
            "worker": "thread", "planner": "visibility", "upload_deadline_s": 5.0, "upload_attempts": 3}
    return DaemonConfig(**{**base, **kw})


def job(goals=((46.0, 10.0, 10.0),), takeoff=True, job_id=1):
    return PlanJob(job_id=job_id, kind="command", requester=(255, 190), request_id=7, start_m=(0.0, 0.0, 0.0),
                   goals_m=tuple(goals), takeoff=takeoff, received_s=0.0)


def run_job(mission, transport, cfg=None, kind="px4", plan_job=None, mission_writes=lambda: 0, progress=None,
            vehicle_type=None):
    progress = [] if progress is None else progress

    async def go():
        cfg_ = cfg or config()
        pipeline = JobPipeline(cfg_, cfg_.planner)
        ctx = JobContext(mission=mission, autopilot=kind, transport=transport, link_lost=asyncio.Event(),
                         progress=lambda percent, note="": progress.append(percent), mission_writes=mission_writes,
                         vehicle_type=vehicle_type)
        try:
            return await pipeline.run(plan_job or job(), ctx)
        finally:
            pipeline.close()

    return asyncio.run(go()), progress


def test_planned_uploaded_and_verified(mission):
    transport = ScriptedTransport()
    outcome, progress = run_job(mission, transport)
    assert outcome.reason == Reason.OK, outcome
    assert transport.calls.count("upload") == 1 and transport.calls[-1] == "download"  # read back after the upload
    stored = [from_wire(w) for w in transport.stored]
    assert outcome.item_count == len(stored)
    assert stored[0].command == mavlink.MAV_CMD_NAV_TAKEOFF and stored[-1].command == mavlink.MAV_CMD_NAV_LAND
    stations = items_to_stations(stored, mission.origin)
    assert np.linalg.norm(stations[-1] - (46.0, 10.0, 0.0)) < 0.05  # landed below the goal
    assert progress == sorted(progress) and progress[-1] >= 98


class ArduPilotTransport(ScriptedTransport):
    """The scripted transport, read back as ArduPilot Copter stores and reports items."""

    def __init__(self, home):
        super().__init__()
        self.home = home
        self.storage = storage_for("ardupilot")

    async def download(self):
        self.calls.append("download")
        return [self.storage.report(self.storage.store(w)[1], home=self.home) for w in self.stored]


def test_ardupilot_mission_starts_with_home(mission):
    o = mission.origin
    transport = ArduPilotTransport((o.lat_deg, o.lon_deg, o.alt_amsl_m))
    outcome, _ = run_job(mission, transport, kind="ardupilot")
    assert outcome.ok, outcome
    stored = [from_wire(w) for w in transport.stored]
    assert stored[0].frame == mavlink.MAV_FRAME_GLOBAL_INT and stored[1].command == mavlink.MAV_CMD_NAV_TAKEOFF


@pytest.mark.parametrize("uploads, downloads, reason", [
    ([TransportError("DENIED", mavlink.MAV_MISSION_DENIED)], [], Reason.UPLOAD_FAILED),
    (["hang"], [], Reason.UPLOAD_TIMEOUT),
    ([], [lambda got: got[:-1]] * 9, Reason.VERIFY_MISMATCH),
])
def test_upload_failures_map_to_reasons(mission, uploads, downloads, reason):
    outcome, _ = run_job(mission, ScriptedTransport(uploads, downloads), cfg=config(upload_deadline_s=1.0))
    assert outcome.reason == reason, outcome


def test_no_transport_is_no_vehicle(mission):
    outcome, _ = run_job(mission, None)
    assert outcome.reason == Reason.NO_VEHICLE


def test_goal_out_of_room_fails_with_no_path(mission):
    # A leg into a box's inside cannot be planned: NO_PATH, nothing uploaded.
    transport = ScriptedTransport()
    outcome, _ = run_job(mission, transport, plan_job=job(goals=((30.0, 30.0, 30.0),)))
    assert outcome.reason in (Reason.NO_PATH, Reason.INTERNAL_ERROR), outcome
    assert "upload" not in transport.calls and "clear" not in transport.calls  # at most the backup was read


def test_typed_upload_errors():
    assert upload_failure(VehicleNackError("x", 4, "NO_SPACE")).reason == Reason.UPLOAD_FAILED
    assert upload_failure(UploadTimeoutError("x")).reason == Reason.UPLOAD_TIMEOUT
    assert upload_failure(ReadbackMismatchError("x", ["a"])).reason == Reason.VERIFY_MISMATCH
    assert upload_failure(UploadPrecheckError("x", too_many=True)).reason == Reason.TOO_MANY_ITEMS


def test_same_request_plans_the_same_route(mission):
    # A stochastic planner: two jobs (other ids, other times) of the same content fly the same route.
    cfg = config(planner="rrt-star", population=8, iterations=20)
    stored = []
    for job_id in (1, 7):
        transport = ScriptedTransport()
        outcome, _ = run_job(mission, transport, cfg=cfg, plan_job=job(goals=((50.0, 50.0, 50.0),), job_id=job_id))
        assert outcome.ok, outcome
        stored.append([from_wire(w) for w in transport.stored])
    assert stored[0] == stored[1]
    pipeline = JobPipeline(cfg, "rrt-star")
    a, b = np.zeros(3), np.array([50.0, 50.0, 50.0])
    assert pipeline.leg_seed(mission, mission.world, a, b, 0) != pipeline.leg_seed(mission, mission.world, a, b + 1, 0)


def test_aborted_transfer_is_upload_failed_with_the_recovery(mission):
    from arrt_mav.mavlink.uploader import TransportError

    aborted = [TransportError("PROTOCOL_ERROR", mavlink.MAV_MISSION_OPERATION_CANCELLED)] * 3
    outcome, _ = run_job(mission, ScriptedTransport(aborted), cfg=config(on_failure="clear"))
    assert outcome.reason == Reason.UPLOAD_FAILED, outcome
    assert "cleared" in outcome.text, outcome.text


def test_failed_verify_restores_the_previous_mission(mission):
    previous, _ = run_job(mission, first := ScriptedTransport())
    assert previous.ok
    held = list(first.stored)
    corrupt = lambda got: [dataclasses.replace(w, z=w.z + 1.0) for w in got]  # noqa: E731
    transport = ScriptedTransport(downloads=[None, corrupt, corrupt, corrupt])  # backup, then 3 bad read-backs
    transport.stored = list(held)
    outcome, _ = run_job(mission, transport, plan_job=job(goals=((15.0, 40.0, 20.0),)))
    assert outcome.reason == Reason.VERIFY_MISMATCH, outcome
    assert "previous mission restored" in outcome.text, outcome.text
    assert transport.stored == held


def test_backup_is_downloaded_while_planning_not_before_the_upload(mission):
    # The backup download starts with the job and overlaps planning (the worker thread); the
    # upload then finds it done and the uploader does not download again.
    progress, seen = [], []
    transport = ScriptedTransport(downloads=[lambda got: seen.append(list(progress)) or got])
    outcome, _ = run_job(mission, transport, progress=progress)
    assert outcome.ok, outcome
    assert transport.calls == ["download", "upload", "download"]  # backup, upload, read-back
    assert all(p < 60 for p in seen[0])  # the backup was read before the mission was built (60 %)


def test_backup_taken_before_a_foreign_mission_write_is_downloaded_again(mission):
    # Someone else writes the vehicle's mission while the job plans: the backup taken at the
    # start is stale, so the uploader downloads the one to restore right before uploading.
    writes = iter([0, 1])  # at the backup's start, then when the upload takes it
    previous, _ = run_job(mission, first := ScriptedTransport())
    held = list(first.stored)
    corrupt = lambda got: [dataclasses.replace(w, z=w.z + 1.0) for w in got]  # noqa: E731
    stale = lambda got: got[:1]  # noqa: E731  (what the vehicle held before the other write)
    transport = ScriptedTransport(downloads=[stale, None, corrupt, corrupt, corrupt], stored=held)
    outcome, _ = run_job(mission, transport, plan_job=job(goals=((15.0, 40.0, 20.0),)),
                         mission_writes=lambda: next(writes))
    assert outcome.reason == Reason.VERIFY_MISMATCH, outcome
    assert transport.calls[:3] == ["download", "download", "upload"]
    assert transport.stored == held  # the mission as it was when the upload began, not the stale backup


def test_failed_backup_download_is_retried_by_the_uploader(mission):
    transport = ScriptedTransport(downloads=[TransportError("TIMEOUT")])
    outcome, _ = run_job(mission, transport)
    assert outcome.ok, outcome
    assert transport.calls == ["download", "download", "upload", "download"]


def test_daemon_counts_mission_writes_by_other_systems(mission):
    # What JobContext.mission_writes reads: the autopilot's MISSION_ACK to another system ends a
    # write of the mission; its ACKs to the daemon itself (our own uploads) and fence ACKs do not count.
    from arrt_mav.mavlink.daemon import COMPONENT_ID, Daemon

    d = Daemon(config(), mission)
    d._on_vehicle_message(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0), (1, 1), 0.0)
    assert d.mission_writes == 1
    d._on_vehicle_message(mavlink.MAVLink_mission_ack_message(1, COMPONENT_ID, 0, 0), (1, 1), 0.0)
    d._on_vehicle_message(mavlink.MAVLink_mission_ack_message(255, 190, 0, 1), (1, 1), 0.0)  # a geofence
    assert d.mission_writes == 1 and d._take_mission_acks() == [0]


def test_the_planner_gets_the_daemons_budget_as_its_deadline(mission):
    from arrt_mav.mavlink.daemon_config import PLANNER_BUDGET_FRACTION, DaemonConfigError

    default = JobPipeline(config(plan_timeout_s=30.0), "visibility")
    assert default.settings(mission).time_limit_s == pytest.approx(PLANNER_BUDGET_FRACTION * 30.0)
    assert default.settings(mission).time_limit_s < 30.0  # it stops before its worker would be stopped
    given = JobPipeline(config(plan_timeout_s=30.0, planner_time_limit_s=5.0), "visibility")
    assert given.settings(mission).time_limit_s == 5.0
    with pytest.raises(DaemonConfigError, match="planner_time_limit_s: must be below plan_timeout_s"):
        config(plan_timeout_s=30.0, planner_time_limit_s=30.0)


def test_warm_up_tells_each_step_and_a_leg_waits_for_it(mission, monkeypatch):
    """The warm-up's steps are told in turn, then None; a leg asked meanwhile is planned only once
    the warm-up is done, so its time counts from when planning starts."""
    import threading

    from arrt_mav.planners import warm_up

    release = threading.Event()
    order: list[str] = []
    steps = (warm_up.WarmStep("first", lambda: order.append("first"), frozenset({"*"})),
             warm_up.WarmStep("second", lambda: (release.wait(30), order.append("second")), frozenset({"*"})))
    monkeypatch.setattr(warm_up, "STEPS", steps)
    notes: list[str | None] = []

    async def go():
        pipeline = JobPipeline(config(), "visibility")
        pipeline.on_warming = notes.append
        warm = pipeline.open()
        try:
            await asyncio.sleep(0.2)
            plan_job = job(takeoff=False)
            request = MissionRequest(plan_job.start_m, plan_job.goals_m, mission.origin,
                                     pipeline.flight_options(plan_job, mission, PX4))
            leg = asyncio.ensure_future(pipeline.compile(plan_job, request, mission))
            await asyncio.sleep(0.2)
            assert not leg.done() and notes[-1] == "step 2 of 2, second"
            release.set()
            result = await leg
            order.append("leg")
            return await warm, result
        finally:
            pipeline.close()

    seconds, compiled = asyncio.run(go())
    assert len(compiled.items) >= 2 and seconds > 0
    assert notes == ["starting", "step 1 of 2, first", "step 2 of 2, second", None]
    assert order == ["first", "second", "leg"]


def test_the_worker_builds_the_inflated_worlds_once_per_map(mission):
    """compile_job keeps the map's inflated worlds between requests (the caches keyed by a world's
    identity are then built once), and a new map replaces them."""
    from arrt_mav.mavlink import job_pipeline

    pipeline = JobPipeline(config(), "visibility")
    plan_job = job(goals=((46.0, 10.0, 10.0), (10.0, 40.0, 20.0)))
    request = MissionRequest(plan_job.start_m, plan_job.goals_m, mission.origin,
                             pipeline.flight_options(plan_job, mission, PX4))
    key = job_pipeline._map_key(mission)
    first = job_pipeline.compile_job(mission, key, request, "visibility", pipeline.settings(mission), 0)
    assert first.compiled is not None and len(first.legs) >= 2
    (worlds,) = job_pipeline._WORLDS.values()
    built = dict(worlds._worlds)
    again = job_pipeline.compile_job(mission, key, request, "visibility", pipeline.settings(mission), 0)
    assert again.compiled.items == first.compiled.items
    assert list(job_pipeline._WORLDS.values()) == [worlds]
    assert all(worlds._worlds[k] is w for k, w in built.items())  # the same World objects, not rebuilt
    other = dataclasses.replace(mission, name="other")
    job_pipeline.compile_job(other, job_pipeline._map_key(other), request, "visibility", pipeline.settings(other), 0)
    assert list(job_pipeline._WORLDS.values()) != [worlds]


def test_a_rover_heartbeat_gets_a_ground_mission(mission):
    """The autopilot's HEARTBEAT.type decides how the mission is compiled: a rover drives (no takeoff, no
    landing, items on the ground), as `plan --vehicle-type rover` writes it."""
    transport = ScriptedTransport()
    outcome, _ = run_job(mission, transport, vehicle_type=mavlink.MAV_TYPE_GROUND_ROVER,
                         plan_job=job(goals=((46.0, 10.0, 0.0),)))
    assert outcome.ok, outcome
    stored = [from_wire(w) for w in transport.stored]
    assert {i.command for i in stored} == {mavlink.MAV_CMD_NAV_WAYPOINT} and all(i.z == 0.0 for i in stored)
