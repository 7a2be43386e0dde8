"""The daemon: the I/O edge around :class:`~arrt_mav.mavlink.requests.RequestServer`, and its loops.

Links (:mod:`~arrt_mav.mavlink.links`), all owned by the daemon so it knows where each frame
came from:

* the **autopilot link** (``autopilot_url``): the only source of vehicle state (HEARTBEAT,
  GLOBAL_POSITION_INT, HOME_POSITION, EXTENDED_SYS_STATE, the autopilot's MISSION_ACKs);
* the **GCS link** (``gcs_url``, optional): the only source of planning requests; optionally
  signed (``signing_key_path``: unsigned, wrongly signed and replayed frames are dropped and
  counted, everything the daemon sends there is signed) and limited to
  ``allowed_gcs_system_ids``;
* a private loopback link to MAVSDK, which uploads and reads back missions (MissionRaw,
  :mod:`arrt_mav.mavlink.uploader`) and heartbeats to the autopilot as (system id, component id:
  195 MAV_COMP_ID_PATHPLANNER by default, 191 configurable).

Routing: every autopilot frame goes to MAVSDK and to the GCS link (re-signed there when
signing is on), except replies addressed to the daemon itself; GCS frames that passed the
checks go to the autopilot, except those addressed to the daemon only. MAVSDK's frames go to
the autopilot only. The daemon heartbeats on the GCS link itself (MAV_TYPE_ONBOARD_CONTROLLER,
1 Hz). Without ``gcs_url`` (a router such as mavlink-router serving the GCS on the autopilot
link), requests are taken from the autopilot link from system ids other than the vehicle's
and answered there.

The parts: settings in :mod:`~arrt_mav.mavlink.daemon_config`, logging and sd_notify in
:mod:`~arrt_mav.mavlink.daemon_log`, links in :mod:`~arrt_mav.mavlink.links` and
:mod:`~arrt_mav.mavlink.signing`, and plan -> items -> upload -> verify in
:mod:`~arrt_mav.mavlink.job_pipeline`. This module holds the loops (tick, watchdog, heartbeat)
and the command line. One request at a time; the state machine refuses others with BUSY.

Signals: SIGTERM / SIGINT stop cleanly (a running request gets FAILED SHUTTING_DOWN, MAVSDK is
destroyed, exit 0); SIGHUP reloads the map file (a bad file is logged and the old map kept).
systemd (Type=notify): READY=1 once the links are open, the map loaded and the planner
warmed up (`arrt_mav.planners.warm_up`; until then requests get WARMING_UP, and STATUS= and a
STATUSTEXT say which step it is at); STATUS= says "waiting for autopilot" until the first
autopilot heartbeat; WATCHDOG=1 from the loop while it is healthy (loop lag below half the watchdog interval and no job stuck
past its time budget); STOPPING=1.

Logs are one JSON object a line on stderr (``log_format: text`` for humans), with an
``event`` name, the fields of the event and a syslog priority for journald.

The last planned mission is written to ``state_dir`` (``last-mission.json``: request, stations,
items; and ``last-mission.plan``) when the directory is set (systemd's StateDirectory).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import dataclasses
import math
import os
import signal
import sys
import time
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import AutopilotProfile, profile_for, profile_from_heartbeat
from arrt_mav.mavlink.daemon_config import (
    DaemonConfig,
    DaemonConfigError,
    add_arguments,
    check_before_start,
    config_from_args,
    load_daemon_config,
)
from arrt_mav.mavlink.autopilot_pin import NOT_A_VEHICLE, AutopilotPin, PeerAddress, is_autopilot_heartbeat
from arrt_mav.mavlink.daemon_log import DropReport, SdNotify, event, log, route_mavsdk_logs, setup_logging
from arrt_mav.mavlink.flight_mode import decode_heartbeat
from arrt_mav.mavlink.job_pipeline import JobContext, JobPipeline, close_pool
from arrt_mav.mavlink.links import (
    COMPONENT_ID,
    DuplicateFilter,
    Frame,
    Link,
    Outgoing,
    UdpInLink,
    make_link,
)
from arrt_mav.mavlink.fence_watch import FenceStatus, FenceWatch
from arrt_mav.mavlink.requests import (
    CancelJob,
    ClearMission,
    JobOutcome,
    Log,
    PlanJob,
    Reason,
    RequestRefused,
    RequestConfig,
    RequestServer,
    Send,
    StartJob,
    VehicleState,
    check_goal,
    statustext,
)
from arrt_mav.mavlink.signing import Signer, load_key
from arrt_mav.mavlink.mavsdk_session import MavsdkSession
from arrt_mav.mavlink.uploader import Tolerance, TransportError, UploadPolicy, clear_verified, from_raw_item
from arrt_mav.mavlink.reply_limits import LogCoalescer
from arrt_mav.world import Mission, MissionError, load_mission

_TICK_S = 0.1
_DROP_LOG_INTERVAL_S = 5.0
_REQUEST_TYPES = frozenset({"COMMAND_INT", "COMMAND_LONG"})
# What MAVSDK gets of the autopilot's traffic: enough to discover it and run MissionRaw (plus the
# MISSION_* messages). Nothing else, so a misbehaving autopilot-side sender cannot reach MAVSDK's
# other plugins (its parameter server logged binary parameter names raw to the journal).
_FOR_MAVSDK = frozenset({"HEARTBEAT", "COMMAND_ACK", "COMMAND_LONG", "COMMAND_INT", "AUTOPILOT_VERSION",
                         "PROTOCOL_VERSION", "TIMESYNC", "PING"})

# Frames that set up MAVSDK's view of the autopilot (its capabilities, its MAVLink version, that
# it exists): taken only from the autopilot's own (system id, component), never from another
# component of the vehicle, so a frame claiming no MISSION_INT support cannot turn MAVSDK off.
_CONFIGURES_MAVSDK = frozenset({"HEARTBEAT", "AUTOPILOT_VERSION", "PROTOCOL_VERSION"})

__all__ = ["COMPONENT_ID", "Daemon", "DaemonConfig", "DaemonConfigError", "SdNotify", "add_arguments", "close_pool",
           "config_from_args", "load_daemon_config", "main", "run_daemon"]


#: Log events of refusals, folded into one line per interval and reason (a flood of them is one line).
_FOLDED_EVENTS = frozenset({"request_final", "reply_not_sent", "duplicate_request", "replayed_final"})

#: GCS messages that start changing the vehicle's mission.
_MISSION_WRITES = frozenset({"MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_WRITE_PARTIAL_LIST"})


def _target(msg: Any) -> tuple[int, int] | None:
    """(target system, target component) of a message that has them; None for one that has not."""
    if msg is None or not hasattr(msg, "target_system"):
        return None
    return int(msg.target_system), int(getattr(msg, "target_component", 0))


class Daemon:
    def __init__(self, config: DaemonConfig, mission: Mission) -> None:
        self.config = config
        self.mission = mission  # the map as read; the requests are checked and planned in it with the fence
        self.fence = FenceWatch(config.upload_deadline_s)
        self.state = RequestServer(mission, RequestConfig(
            system_id=config.system_id, component_id=config.component_id, progress_interval_s=config.progress_interval_s,
            max_sparse_items=config.max_sparse_items, replay_window_s=config.replay_window_s,
            allowed_system_ids=frozenset(config.allowed_gcs_system_ids) if config.allowed_gcs_system_ids else None,
            home_alt_tolerance_m=config.home_alt_tolerance_m, max_home_offset_m=config.max_home_offset_m,
            replace_in_flight=config.replace_in_flight))
        self.notify = SdNotify()
        self.mavsdk = MavsdkSession(config.system_id, config.component_id, self.on_mavsdk_frame, self._take_mission_acks)
        self._job_task: asyncio.Task | None = None
        self._job_id: int | None = None
        self._job_started_s = 0.0
        self._job_budget_s = math.inf
        self._stop = asyncio.Event()
        self._exit_code = 0
        self._last_hb_s: float | None = None  # last frame from the autopilot (after its first heartbeat)
        #: The autopilot's profile (arrt_mav.autopilot_profile): configured, else from its first HEARTBEAT.
        self._autopilot: AutopilotProfile | None = None if config.autopilot == "auto" else profile_for(config.autopilot)
        self._autopilot_comp = mavlink.MAV_COMP_ID_AUTOPILOT1
        self.vehicle_heartbeat: Any = None  # the autopilot's last HEARTBEAT (armed state, flight mode)
        self._landed: bool | None = None
        self._home_alt_m: float | None = None  # the autopilot's HOME_POSITION altitude, m AMSL
        self._mission_acks: collections.deque[int] = collections.deque(maxlen=64)
        self.mission_writes = 0  # mission writes by other systems seen (JobContext.mission_writes)
        self._link_lost = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self.planner_name = config.planner or mission.planner.algorithm
        self.pipeline = JobPipeline(config, self.planner_name)
        self.pipeline.on_warming = self._on_warming
        self._ready = False
        self._warm_texts = 0
        self.requests_served = 0
        # links
        self.autopilot_link: Link | None = None
        self.gcs_link: Link | None = None
        self._ours = (config.system_id, config.component_id)  # the daemon's own MAVLink address
        self._outgoing = Outgoing(config.system_id, config.component_id)
        self.signer: Signer | None = None
        if config.signing_key_path:
            # Our link id is our component id, so frames we signed and that come back are told apart
            # (a GCS's, MAVProxy's and pymavlink's default is 0).
            self.signer = Signer(load_key(config.signing_key_path), link_id=config.component_id,
                                 own_ids=(config.system_id, config.component_id))
        self.dropped: collections.Counter[str] = collections.Counter()  # GCS-link frames not taken, by why
        self._log_folds = LogCoalescer(_DROP_LOG_INTERVAL_S)
        self._gcs_drops = DropReport("gcs_frames_dropped", self.dropped, _DROP_LOG_INTERVAL_S)
        self.pin = AutopilotPin(config.system_id, PeerAddress.parse(config.autopilot_peer) if config.autopilot_peer
                                else None, repin_after_s=config.link_timeout_s)
        self._duplicates = DuplicateFilter()
        self._other_systems: set[int] = set()  # autopilot system ids heard that are not ours
        self._autopilot_drops = DropReport("autopilot_frames_dropped", self.pin.dropped, _DROP_LOG_INTERVAL_S)

    # ------------------------------------------------------------ helpers

    def now(self) -> float:
        return time.monotonic()

    def apply(self, actions: list[Any]) -> None:
        for action in actions:
            if isinstance(action, Send):
                self.send_to_gcs(action.message)
            elif isinstance(action, StartJob):
                self._start_job(action.job)
            elif isinstance(action, CancelJob):
                if self._job_task is not None and self._job_id == action.job_id:
                    self._job_task.cancel()
            elif isinstance(action, ClearMission):
                self._background(self._clear_uploaded(action.why))
            elif isinstance(action, Log):
                self._log(action)

    def _log(self, action: Log) -> None:
        """A log line of the state machine; refusals (a flood of them) are folded, one line per
        event and reason each interval, with the count of those folded in (``repeated``). Job
        outcomes (one job at a time) are never folded."""
        if action.event in _FOLDED_EVENTS and action.fields.get("reason") != "OK" and "job_id" not in action.fields:
            lines = self._log_folds.offer((action.event, action.fields.get("reason")), action.level, action.event,
                                          action.fields, self.now())
        else:
            lines = [(action.level, action.event, action.fields)]
        for level, name, fields in lines:
            event(level, name, **fields)

    @property
    def request_link(self) -> Link | None:
        """Where requests come from and replies go: the GCS link, or the autopilot link without one."""
        return self.gcs_link if self.gcs_link is not None else self.autopilot_link

    def send_to_gcs(self, msg: Any) -> None:
        """One of the daemon's own messages, as (system id, component id), onto the request link."""
        link = self.request_link
        if link is None:
            return
        raw = self._outgoing.pack(msg)
        self._send_raw_to_gcs(link, raw)

    def _send_raw_to_gcs(self, link: Link, raw: bytes) -> None:
        if self.signer is not None and link is self.gcs_link:
            raw = self.signer.sign(raw)
        link.send(raw)

    # ------------------------------------------------------------ frames in

    def on_autopilot_frame(self, link: Link, frame: Frame) -> bool:
        """False for a frame from another address than the autopilot's (see autopilot_pin): it is
        dropped here, before the vehicle state, MAVSDK and the routing, and its sender is no peer."""
        pinned_before = self.pin.pinned
        why = self.pin.admit(frame.peer, frame.msg, frame.src, self.now())
        if why is not None:
            self._drop_autopilot(why, frame)
            if why == "before_autopilot" and is_autopilot_heartbeat(frame.msg, frame.src, frame.src[0]):
                self._other_system_heard(frame.src[0])
            return False
        if self._duplicates.is_duplicate(frame):
            self.pin.dropped["duplicate"] += 1  # the link delivered it twice: MAVSDK would take it as a protocol error
            return True
        if self.pin.pinned != pinned_before and isinstance(link, UdpInLink):
            link.forget_peers_but(self.pin.pinned)
            event("info" if pinned_before is None else "warning", "autopilot_peer_pinned",
                  peer=f"{frame.peer[0]}:{frame.peer[1]}", replaces=None if pinned_before is None
                  else f"{pinned_before[0]}:{pinned_before[1]}")
        try:
            if frame.msg is not None and frame.src[0] == self.config.system_id:
                now = self.now()
                self._on_vehicle_message(frame.msg, frame.src, now)
                if self._last_hb_s is not None and frame.src[1] == self._autopilot_comp and frame.name != "HEARTBEAT":
                    self._autopilot_alive(frame.src, now)
            elif self.gcs_link is None and frame.msg is not None and frame.src[0] != self.config.system_id:
                self._on_request_frame(frame)  # single-link mode: a GCS behind a router
        except Exception:
            log.exception("message handling failed", extra={"event": "message_error", "fields": {
                "link": "autopilot", "message": frame.name}})
        if self.mavsdk.link is not None and self._for_mavsdk(frame):
            self.mavsdk.link.send(frame.raw)
        if self.gcs_link is not None and _target(frame.msg) != self._ours:
            self._send_raw_to_gcs(self.gcs_link, frame.raw)
        return True

    def _other_system_heard(self, sysid: int) -> None:
        """An autopilot heartbeat of another system id before ours: the configuration is wrong (every
        request would get NO_VEHICLE); said once per system id."""
        if sysid in self._other_systems:
            return
        self._other_systems.add(sysid)
        event("error", "system_id_mismatch", autopilot_sysid=sysid, system_id=self.config.system_id,
              fix=f"set system_id (--system-id) to {sysid}")
        self.notify.notify(f"STATUS=autopilot is system {sysid}, configured system_id {self.config.system_id}")

    def _for_mavsdk(self, frame: Frame) -> bool:
        """What MAVSDK gets: the vehicle's frames it needs for MissionRaw; those that set up its view
        of the autopilot only from the autopilot's own (system id, component)."""
        if frame.src[0] != self.config.system_id:
            return False
        if frame.name in _CONFIGURES_MAVSDK:
            return self._last_hb_s is not None and frame.src[1] == self._autopilot_comp
        return frame.name in _FOR_MAVSDK or frame.name.startswith("MISSION_")

    def on_mavsdk_frame(self, link: Link, frame: Frame) -> None:
        if self.autopilot_link is not None:
            self.autopilot_link.send(frame.raw)

    def on_gcs_frame(self, link: Link, frame: Frame) -> bool:
        """False for a frame that fails signing: its sender is not answered (no udpin peer)."""
        if self.signer is not None:
            verdict = self.signer.verify(frame.raw)
            if verdict != "ok":
                self._drop(verdict, frame)
                return False
        allowed = self.config.allowed_gcs_system_ids
        src_ok = not allowed or frame.src[0] in allowed
        if frame.msg is not None and (frame.name in _REQUEST_TYPES or frame.name.startswith("MISSION_")):
            try:
                self._on_request_frame(frame)  # the state machine refuses a sender not allowed, with a reason
            except Exception:
                log.exception("message handling failed", extra={"event": "message_error", "fields": {
                    "link": "gcs", "message": frame.name}})
        if not src_ok:
            self._drop("not_allowed", frame)
            return True  # answered (SENDER_NOT_ALLOWED) but not routed to the autopilot
        if self.autopilot_link is not None and _target(frame.msg) != self._ours:
            if frame.name in _MISSION_WRITES and getattr(frame.msg, "mission_type", 0) == 0:
                self.mission_writes += 1  # a GCS starts writing the mission (its ACK is counted too)
            self.autopilot_link.send(frame.raw)
        return True

    def _drop(self, why: str, frame: Frame) -> None:
        self.dropped[why] += 1
        self._gcs_drops.maybe_log(self.now(), last=frame)

    def _drop_autopilot(self, why: str, frame: Frame) -> None:
        self._autopilot_drops.maybe_log(self.now(), last=frame)  # AutopilotPin counted it

    def _on_request_frame(self, frame: Frame) -> None:
        msg = frame.msg
        self.apply(self.state.on_message(msg, self.now(), src_system=frame.src[0], src_component=frame.src[1]))

    def _on_vehicle_message(self, msg: Any, src: tuple[int, int], now: float) -> None:
        name = msg.get_type()
        if name == "HEARTBEAT":
            if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type in NOT_A_VEHICLE:
                return  # a camera, a gimbal, MAVSDK, a companion script: not the autopilot
            if self._last_hb_s is not None and src[1] not in (self._autopilot_comp, mavlink.MAV_COMP_ID_AUTOPILOT1):
                return  # the autopilot is known; another component claiming an autopilot type does not replace it
            self._autopilot_comp = src[1]
            self.vehicle_heartbeat = msg
            if self._autopilot is None:
                self._autopilot = profile_from_heartbeat(msg.autopilot)
                event("info", "autopilot_detected", kind=self._autopilot.name, component=src[1])
            self.apply(self.state.on_flight_mode(decode_heartbeat(self._autopilot, msg.base_mode, msg.custom_mode,
                                                                  msg.type)))
            if self._last_hb_s is None:
                event("info", "autopilot_heard", autopilot=self._autopilot.name, sysid=src[0], component=src[1])
            self._autopilot_alive(src, now)
        elif src[1] != self._autopilot_comp:
            return
        elif name == "GLOBAL_POSITION_INT":
            self.state.on_vehicle(VehicleState(msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0, now, self._landed,
                                               self._home_alt_m))
        elif name == "HOME_POSITION":
            alt_m = msg.altitude / 1000.0
            if alt_m != self._home_alt_m:
                event("info", "vehicle_home", alt_amsl_m=alt_m, origin_alt_amsl_m=self.state.mission.origin.alt_amsl_m)
            self._home_alt_m = alt_m
        elif name == "EXTENDED_SYS_STATE":
            self._landed = {mavlink.MAV_LANDED_STATE_ON_GROUND: True, mavlink.MAV_LANDED_STATE_IN_AIR: False,
                            mavlink.MAV_LANDED_STATE_TAKEOFF: False, mavlink.MAV_LANDED_STATE_LANDING: False
                            }.get(int(msg.landed_state))
        elif name == "MISSION_ACK" and _target(msg) == self._ours:
            self._mission_acks.append(int(msg.type))
        elif name == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mavlink.MAV_MISSION_TYPE_FENCE:
            # a job downloads it first; without a MAVSDK system there is nothing to download it with
            if int(msg.type) == mavlink.MAV_MISSION_ACCEPTED and self._job_task is None and self.mavsdk.ready:
                self._background(self._refresh_fence("a fence upload was acknowledged"))
        elif name == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mavlink.MAV_MISSION_TYPE_MISSION:
            self.mission_writes += 1  # another system wrote (or cleared) the mission: a backup may be stale
            if (self.config.plan_uploaded_missions and int(msg.type) == mavlink.MAV_MISSION_ACCEPTED
                    and int(msg.target_system) != self.config.system_id):
                self._background(self._plan_uploaded((int(msg.target_system), int(msg.target_component))))

    def _autopilot_alive(self, src: tuple[int, int], now: float) -> None:
        """A frame from the autopilot: its link is up. Any frame counts, not only heartbeats, so a
        lossy link (40 % lost) that still carries telemetry is not taken for a lost one."""
        first = self._last_hb_s is None
        self._last_hb_s = now
        if first or self._link_lost.is_set():
            self._link_lost.clear()
            if self.state.warming_up is None:  # while warming up, STATUS= names the step (READY=1 says serving)
                self.notify.notify(f"STATUS=serving; autopilot {profile_for(self._autopilot).name} sysid {src[0]}")
        self.apply(self.state.on_vehicle_link(True, now))

    def _take_mission_acks(self) -> list[int]:
        acks = list(self._mission_acks)
        self._mission_acks.clear()
        return acks

    # ------------------------------------------------------------ loops

    async def _heartbeat_loop(self) -> None:
        """The daemon's heartbeat on the GCS link (MAVSDK's goes to the autopilot)."""
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE, 3)
        while True:
            if self.gcs_link is not None:
                self.send_to_gcs(hb)
            await asyncio.sleep(1.0)

    async def _tick_loop(self) -> None:
        while True:
            await asyncio.sleep(_TICK_S)
            now = self.now()
            if self._last_hb_s is not None and now - self._last_hb_s > self.config.link_timeout_s:
                if not self._link_lost.is_set():
                    self._link_lost.set()
                    self.apply(self.state.on_vehicle_link(False, now))
                    self.notify.notify("STATUS=autopilot link lost; waiting for autopilot")
            self._gcs_drops.maybe_log(now)
            for level, name, fields in self._log_folds.flush(now):
                event(level, name, **fields)
            self._autopilot_drops.maybe_log(now)
            self.apply(self.state.tick(now))

    async def _watchdog_loop(self) -> None:
        interval = self.notify.watchdog_s
        if not interval:
            return
        period = interval / 3.0
        last = self.now()
        while True:
            await asyncio.sleep(period)
            now = self.now()
            lag = now - last - period
            last = now
            stuck = self._job_task is not None and now - self._job_started_s > self._job_budget_s
            if lag < interval / 2 and not stuck:
                self.notify.notify("WATCHDOG=1")
            else:
                event("error", "unhealthy", loop_lag_s=round(lag, 3), job_stuck=stuck)

    # ------------------------------------------------------------ jobs

    def _start_job(self, job: PlanJob) -> None:
        self._job_id = job.job_id
        self._job_started_s = self.now()
        self._job_budget_s = self.pipeline.budget_s(job)
        self._job_task = asyncio.create_task(self._run_job(job))

    def _job_context(self, job: PlanJob) -> JobContext:
        return JobContext(mission=self.state.mission, autopilot=self._autopilot, transport=self.mavsdk if self.mavsdk.ready else None,
                          link_lost=self._link_lost, link_timeout_s=self.config.link_timeout_s,
                          mission_writes=lambda: self.mission_writes,
                          vehicle_type=getattr(self.vehicle_heartbeat, "type", None),
                          progress=lambda percent, note="": self._progress(job, percent, note))

    async def _run_job(self, job: PlanJob) -> None:
        try:
            outcome = await self._fence_refusal(job) or await self.pipeline.run(job, self._job_context(job))
            if job.clear_on_failure and not outcome.ok:  # the drawn mission failed before any upload, too
                outcome = dataclasses.replace(outcome, text=f"{outcome.text}; {await self._clear_uploaded(outcome.reason.name)}")
        finally:
            self._job_task = None
            self._job_id = None
        self.requests_served += 1
        self.apply(self.state.on_job_done(job.job_id, outcome, self.now()))

    # ------------------------------------------------------------ the vehicle's fence

    async def _refresh_fence(self, why: str) -> FenceStatus | None:
        """Download the vehicle's fence (arrt_mav.mavlink.fence_watch) and plan in it; None without a MAVSDK system."""
        if not self.mavsdk.ready:
            return None
        if self._link_lost.is_set():
            status = self.fence.download_failed(why, "the autopilot's link is down")
        else:
            status = await self.fence.refresh(self.mavsdk, self.mission, why)
        if status.changed:
            self.state.set_mission(self.fence.apply(self.mission))  # its "map_reloaded" line is not logged: same map
        return status

    async def _first_fence(self) -> None:
        await self.mavsdk.wait_ready()
        if self._job_task is None:  # a request that came first downloads it itself
            await self._refresh_fence("autopilot found")

    async def _fence_refusal(self, job: PlanJob) -> JobOutcome | None:
        """The fence as it is now (downloaded again: nothing says when it changes); the outcome refusing the
        job when it cannot be had or a goal is outside it, else None."""
        status = await self._refresh_fence("request")
        if status is None:
            return None  # no MAVSDK system yet: the pipeline says so
        if status.problem is not None:
            return JobOutcome(Reason.FENCE_UNKNOWN, status.problem)
        try:
            for goal in job.goals_m:
                check_goal(self.state.mission.world, np.asarray(goal, dtype=float))
        except RequestRefused as exc:
            return JobOutcome(exc.reason, exc.text)
        return None

    # ------------------------------------------------------------ plan_uploaded_missions

    def _background(self, coro: Any) -> None:
        task = asyncio.create_task(coro)
        self._tasks.append(task)
        task.add_done_callback(lambda t: self._tasks.remove(t) if t in self._tasks else None)

    async def _plan_uploaded(self, uploader: tuple[int, int]) -> None:
        """A GCS's mission upload to the autopilot was ACCEPTED: read the mission back as the autopilot
        holds it and hand it to the state machine (it plans the legs, or refuses and clears)."""
        if self.state.busy:
            self.apply(self.state.on_uploaded_mission((), uploader, self.now()))  # BUSY, in words
            return
        if not self.mavsdk.ready:
            event("warning", "uploaded_mission_unread", uploader=list(uploader), error="no MAVSDK system yet")
            return
        try:
            raw = await asyncio.wait_for(self.mavsdk.download(), self.config.upload_deadline_s)
        except (asyncio.TimeoutError, TransportError) as exc:
            event("warning", "uploaded_mission_unread", uploader=list(uploader), error=getattr(exc, "result", "timeout"))
            return
        items = tuple(from_raw_item(i) for i in raw)
        if profile_for(self._autopilot).home_at_seq0:
            items = tuple(i for i in items if i.seq != 0)  # seq 0 is home (ArduPilot), not a drawn point
        event("info", "uploaded_mission", uploader=list(uploader), items=len(items))
        if items:
            self.apply(self.state.on_uploaded_mission(items, uploader, self.now()))

    async def _clear_uploaded(self, why: str) -> str:
        """Clear the autopilot's mission (an uploaded mission that is not flown); what happened, in words."""
        if not self.mavsdk.ready:
            return "the autopilot's mission could not be cleared (no MAVSDK system)"
        recovery = await clear_verified(self.mavsdk, UploadPolicy(tolerance=Tolerance.for_autopilot(
            profile_for(self._autopilot))))
        event("info" if recovery.ok else "error", "uploaded_mission_cleared", why=why, ok=recovery.ok,
              detail=recovery.detail)
        return recovery.text

    def _on_warming(self, note: str | None) -> None:
        """The planner's warm-up moved on (`note` says to what) or ended (None). Meanwhile requests
        get TEMPORARILY_REJECTED / WARMING_UP, and the GCS a STATUSTEXT per step."""
        self.state.warming_up = note
        if note is None:
            if self._ready:  # a restarted worker is warm again
                self.notify.notify("STATUS=serving")
            return
        self.notify.notify(f"STATUS=warming up the planner: {note}")
        event("info", "planner_warming_up", step=note)
        self._warm_texts += 1
        for msg in statustext(mavlink.MAV_SEVERITY_INFO, f"arrt: warming up the planner: {note}",
                              0xF000 + self._warm_texts % 0x0FFF):
            self.send_to_gcs(msg)

    def _progress(self, job: PlanJob, percent: float, note: str = "") -> None:
        self.apply(self.state.on_job_progress(job.job_id, percent, self.now(), note))

    # ------------------------------------------------------------ run

    def reload_map(self) -> None:
        try:
            mission = load_mission(self.config.map_path)
        except MissionError as exc:
            event("error", "map_reload_failed", error=str(exc))
            return
        self.mission = mission
        self.fence.remake(mission)
        self.apply(self.state.set_mission(self.fence.apply(mission)))
        self.notify.notify(f"STATUS=serving; map {mission.name} reloaded")

    async def _open_links(self) -> str | None:
        """Open every link; the first failure as one line, or None."""
        links: list[tuple[str, str | None, Any]] = [("autopilot", self.config.autopilot_url, self.on_autopilot_frame),
                                                   ("gcs", self.config.gcs_url, self.on_gcs_frame)]
        for name, url, handler in links:
            if url is None:
                continue
            link = make_link(name, url, handler)
            try:
                await link.open()
            except OSError as exc:  # printed by run() as the one line
                return f"cannot open the {name} link {url}: {exc.strerror or exc}"
            setattr(self, f"{name}_link", link)
        return None

    async def run(self) -> int:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, self._stop.set)
        loop.add_signal_handler(signal.SIGHUP, self.reload_map)
        route_mavsdk_logs()
        failure = None
        warm: asyncio.Future | None = None
        try:
            failure = await self._open_links()  # before the warm-up, which logs: a port in use is one line alone
            if failure is not None:  # the one line, no log lines around it
                print(f"arrt-mav serve: {failure}", file=sys.stderr)
                return 2
            warm = self.pipeline.open()
            await self.mavsdk.open()
            self._tasks = [asyncio.create_task(c) for c in (
                self._tick_loop(), self._watchdog_loop(), self._heartbeat_loop())]
            for task in self._tasks:
                task.add_done_callback(self._on_task_done)
            self._background(self._first_fence())
            if not await self._wait_warm_up(warm):
                return self._exit_code
            event("info", "started", autopilot_url=self.config.autopilot_url, gcs_url=self.config.gcs_url,
                  map=self.state.mission.name, planner=self.planner_name, system_id=self.config.system_id,
                  component_id=self.config.component_id, worker=self.config.worker, signing=self.signer is not None,
                  allowed_gcs_system_ids=list(self.config.allowed_gcs_system_ids or []), pid=os.getpid())
            status = "serving" if self._last_hb_s is not None else "waiting for autopilot"
            self._ready = True
            self.notify.notify("READY=1", f"STATUS={status}")
            event("info", "ready", status=status)
            await self._stop.wait()
            event("info", "stopping", requests_served=self.requests_served, gcs_frames_dropped=dict(self.dropped),
                  autopilot_frames_dropped=dict(self.pin.dropped),
                  replies_not_sent=self.state.replies_not_sent,
                  links={link.name: dataclasses.asdict(link.stats) for link in
                         (self.autopilot_link, self.gcs_link, self.mavsdk.link) if link is not None},
                  mavsdk_rebuilds=self.mavsdk.rebuilds)
            self.notify.notify("STOPPING=1", "STATUS=stopping")
            self.apply(self.state.shutdown(self.now()))
            if self._job_task is not None:
                self._job_task.cancel()
                await asyncio.gather(self._job_task, return_exceptions=True)
            await asyncio.sleep(0.1)  # the final replies leave
            return self._exit_code
        finally:
            if warm is not None:
                warm.cancel()  # a warm-up cut short by the stop is no error
            for task in self._tasks:
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            self.mavsdk.close()
            for link in (self.autopilot_link, self.gcs_link):
                if link is not None:
                    link.close()
            self.pipeline.close()
            self.notify.close()
            if failure is None:
                event("info", "stopped")

    async def _wait_warm_up(self, warm: asyncio.Future) -> bool:
        """The planner imported and compiled before READY=1, so the first request pays no compile.
        False when a stop came first."""
        stop = asyncio.ensure_future(self._stop.wait())
        try:
            await asyncio.wait({warm, stop}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            stop.cancel()
        if not warm.done():
            return False
        if warm.cancelled() or warm.exception() is not None:
            error = "cancelled" if warm.cancelled() else str(warm.exception())
            event("error", "planner_warmup_failed", error=error)  # requests are served; they compile what they need
            return not self._stop.is_set()
        event("info", "planner_ready", planner=self.planner_name, compile_s=round(warm.result(), 3))
        return not self._stop.is_set()

    def _on_task_done(self, task: asyncio.Task) -> None:
        """A loop of the daemon (tick, watchdog, heartbeat ...) that dies stops the daemon with exit 1.

        Deaf or mute but still pinging the watchdog would be the worst state; exiting lets
        systemd's Restart=on-failure start it again.
        """
        if task.cancelled() or task.exception() is None:
            return
        exc = task.exception()
        log.error("daemon task failed", exc_info=(type(exc), exc, exc.__traceback__),
                  extra={"event": "task_failed", "fields": {"task": task.get_coro().__qualname__}})
        self._exit_code = 1
        self._stop.set()


def run_daemon(config: DaemonConfig, mission: Mission) -> int:
    """Run until SIGTERM/SIGINT. 0 = clean stop; 1 = an internal task failed; 2 = an unknown planner.
    `mission`: the map as `check_before_start(config)` read and checked it."""
    setup_logging(config.log_format, config.log_level)
    from arrt_mav.planners import registry

    name = config.planner or mission.planner.algorithm
    try:
        registry.get(name)
    except KeyError as exc:
        print(f"arrt-mav serve: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(Daemon(config, mission).run())


def main(argv: list[str] | None = None) -> int:
    """`python -m arrt_mav.mavlink.daemon ...` (the same as `arrt-mav serve ...`)."""
    parser = argparse.ArgumentParser(prog="arrt-mav serve", description="MAVLink companion-computer planning daemon")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
        mission = check_before_start(config)
    except DaemonConfigError as exc:  # one line, as for every bad input
        print(f"arrt-mav serve: {exc}", file=sys.stderr)
        return 2
    return run_daemon(config, mission)


if __name__ == "__main__":
    sys.exit(main())
