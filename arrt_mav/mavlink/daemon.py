"""The daemon: the I/O edge around :class:`~arrt_mav.mavlink.requests.RequestServer`, and its loops.

One MAVSDK instance is the companion computer (system id = the vehicle's, component 191,
heartbeat MAV_TYPE_ONBOARD_CONTROLLER at 1 Hz, sent by MAVSDK's own thread) with two links,
the autopilot's and the GCS's, both with forwarding on, so a GCS sees the daemon and, routed
through it, the autopilot. MavlinkDirectServer gives every message received (requests,
sparse-mission traffic for 191, the vehicle's position, heartbeats and MISSION_ACKs) and
sends what the state machine returns; MissionRaw uploads to the autopilot
(:mod:`arrt_mav.mavlink.uploader`).

The parts: settings in :mod:`~arrt_mav.mavlink.daemon_config`, logging and sd_notify in
:mod:`~arrt_mav.mavlink.daemon_log`, link plumbing in :mod:`~arrt_mav.mavlink.links`, and
plan -> items -> upload -> verify in :mod:`~arrt_mav.mavlink.job_pipeline`. This module holds
the loops (receive, send, tick, watchdog) and the command line. One request at a time; the
state machine refuses others with BUSY.

Signals: SIGTERM / SIGINT stop cleanly (a running request gets FAILED SHUTTING_DOWN, MAVSDK is
destroyed, exit 0); SIGHUP reloads the map file (a bad file is logged and the old map kept).
systemd (Type=notify): READY=1 after the first autopilot heartbeat, WATCHDOG=1 from the loop
while it is healthy (loop lag below half the watchdog interval and no job stuck past its
time budget), STATUS= lines, STOPPING=1.

Logs are one JSON object a line on stderr (``log_format: text`` for humans), with an
``event`` name and the fields of the event.

The last planned mission is written to ``state_dir`` (``last-mission.json``: request, stations,
items; and ``last-mission.plan``) when the directory is set (systemd's StateDirectory).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import math
import os
import signal
import sys
import time
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.daemon_config import DaemonConfig, DaemonConfigError, load_daemon_config
from arrt_mav.mavlink.daemon_log import SdNotify, event, log, route_mavsdk_logs, setup_logging
from arrt_mav.mavlink.job_pipeline import JobContext, JobPipeline, close_pool
from arrt_mav.mavlink.links import COMPONENT_ID, companion_configuration, to_json, to_pymavlink
from arrt_mav.mavlink.requests import (
    CancelJob,
    Log,
    PlanJob,
    RequestConfig,
    RequestServer,
    Send,
    StartJob,
    VehicleState,
)
from arrt_mav.mavlink.uploader import MavsdkMissionTransport
from arrt_mav.world import Mission, MissionError, load_mission

_TICK_S = 0.1

__all__ = ["COMPONENT_ID", "Daemon", "DaemonConfig", "DaemonConfigError", "SdNotify", "add_arguments", "close_pool",
           "config_from_args", "load_daemon_config", "main", "run_daemon"]


class Daemon:
    def __init__(self, config: DaemonConfig, mission: Mission) -> None:
        self.config = config
        self.mission = mission
        self.state = RequestServer(mission, RequestConfig(
            system_id=config.system_id, progress_interval_s=config.progress_interval_s,
            max_sparse_items=config.max_sparse_items))
        self.notify = SdNotify()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._sdk: Any = None
        self._direct: Any = None
        self._transport: MavsdkMissionTransport | None = None
        self._job_task: asyncio.Task | None = None
        self._job_id: int | None = None
        self._job_started_s = 0.0
        self._job_budget_s = math.inf
        self._stop = asyncio.Event()
        self._exit_code = 0
        self._ready = False
        self._last_hb_s: float | None = None
        self._autopilot_kind: str | None = None if config.autopilot == "auto" else config.autopilot
        self._autopilot_comp = mavlink.MAV_COMP_ID_AUTOPILOT1
        self._landed: bool | None = None
        self._home_alt_m: float | None = None  # the autopilot's HOME_POSITION altitude, m AMSL
        self._mission_acks: collections.deque[int] = collections.deque(maxlen=64)
        self._link_lost = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self._outbox: asyncio.Queue = asyncio.Queue()
        self.planner_name = config.planner or mission.planner.algorithm
        self.pipeline = JobPipeline(config, self.planner_name)
        self.requests_served = 0

    # ------------------------------------------------------------ helpers

    def now(self) -> float:
        return time.monotonic()

    def apply(self, actions: list[Any]) -> None:
        for action in actions:
            if isinstance(action, Send):
                self._outbox.put_nowait(action.message)
            elif isinstance(action, StartJob):
                self._start_job(action.job)
            elif isinstance(action, CancelJob):
                if self._job_task is not None and self._job_id == action.job_id:
                    self._job_task.cancel()
            elif isinstance(action, Log):
                event(action.level, action.event, **action.fields)

    # ------------------------------------------------------------ MAVSDK side

    async def _send_loop(self) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct_server import MavlinkMessage

        while True:
            msg = await self._outbox.get()
            target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
            try:
                await self._direct.send_message(MavlinkMessage(msg.get_type(), 0, 0, target[0], target[1], to_json(msg)))
            except Exception as exc:
                event("warning", "send_failed", message=msg.get_type(), error=str(exc))

    async def _receive_loop(self) -> None:
        async for m in self._direct.subscribe_message(""):
            try:
                self._on_mavsdk_message(m)
            except Exception:
                log.exception("message handling failed", extra={"event": "message_error", "fields": {"message": m.message_name}})

    def _on_mavsdk_message(self, m: Any) -> None:
        name = m.message_name
        src = (int(m.system_id), int(m.component_id))
        now = self.now()
        sysid = self.config.system_id
        if src[0] == sysid and src[1] != COMPONENT_ID:
            self._on_vehicle_message(name, m, src, now)
            return  # the vehicle's own components (and their replies to our uploads) are not requests
        if name in ("COMMAND_INT", "COMMAND_LONG") or name.startswith("MISSION_"):
            msg = to_pymavlink(name, m.fields_json)
            if msg is None:
                return
            if name in ("COMMAND_INT", "COMMAND_LONG") and msg.command != mavlink.MAV_CMD_USER_1:
                return  # other commands for 191 are MAVSDK's own business
            self.apply(self.state.on_message(msg, now, src_system=src[0], src_component=src[1]))

    def _on_vehicle_message(self, name: str, m: Any, src: tuple[int, int], now: float) -> None:
        if name == "HEARTBEAT":
            data = json.loads(m.fields_json)
            if data.get("autopilot", mavlink.MAV_AUTOPILOT_INVALID) == mavlink.MAV_AUTOPILOT_INVALID:
                return
            self._autopilot_comp = src[1]
            if self._autopilot_kind is None:
                self._autopilot_kind = "ardupilot" if data.get("autopilot") == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else "px4"
                event("info", "autopilot_detected", kind=self._autopilot_kind, component=src[1])
            first = self._last_hb_s is None
            self._last_hb_s = now
            self._link_lost.clear()
            self.apply(self.state.on_vehicle_link(True, now))
            if first and not self._ready:
                self._ready = True
                self.notify.notify("READY=1", f"STATUS=serving; autopilot {self._autopilot_kind} sysid {src[0]}")
                event("info", "ready", autopilot=self._autopilot_kind)
        elif name == "GLOBAL_POSITION_INT" and src[1] == self._autopilot_comp:
            d = json.loads(m.fields_json)
            self.state.on_vehicle(VehicleState(d["lat"] / 1e7, d["lon"] / 1e7, d["relative_alt"] / 1000.0, now, self._landed,
                                               self._home_alt_m))
        elif name == "HOME_POSITION" and src[1] == self._autopilot_comp:
            alt_m = json.loads(m.fields_json)["altitude"] / 1000.0
            if alt_m != self._home_alt_m:
                event("info", "vehicle_home", alt_amsl_m=alt_m,
                      origin_alt_amsl_m=self.state.mission.origin.alt_amsl_m)
            self._home_alt_m = alt_m
        elif name == "EXTENDED_SYS_STATE" and src[1] == self._autopilot_comp:
            landed = json.loads(m.fields_json).get("landed_state", 0)
            self._landed = {mavlink.MAV_LANDED_STATE_ON_GROUND: True, mavlink.MAV_LANDED_STATE_IN_AIR: False,
                            mavlink.MAV_LANDED_STATE_TAKEOFF: False, mavlink.MAV_LANDED_STATE_LANDING: False}.get(landed)
        elif name == "MISSION_ACK" and m.target_component_id == COMPONENT_ID:
            self._mission_acks.append(int(json.loads(m.fields_json).get("type", 0)))

    def _take_mission_acks(self) -> list[int]:
        acks = list(self._mission_acks)
        self._mission_acks.clear()
        return acks

    async def _find_autopilot(self) -> None:
        system = None
        while system is None:
            system = await self._sdk.first_autopilot(timeout_s=1.0)
        self._transport = MavsdkMissionTransport(system, self._take_mission_acks)
        sysid = await system.get_system_id()
        event("info", "autopilot_system", sysid=sysid)
        if sysid != self.config.system_id:
            # Its heartbeats and position would never count: every request NO_VEHICLE, no READY=1.
            event("error", "system_id_mismatch", autopilot_sysid=sysid, system_id=self.config.system_id,
                  fix=f"set system_id (--system-id) to {sysid}")
            self.notify.notify(f"STATUS=autopilot is system {sysid}, configured system_id {self.config.system_id}")

    async def _tick_loop(self) -> None:
        while True:
            await asyncio.sleep(_TICK_S)
            now = self.now()
            if self._last_hb_s is not None and now - self._last_hb_s > self.config.link_timeout_s:
                if not self._link_lost.is_set():
                    self._link_lost.set()
                    self.apply(self.state.on_vehicle_link(False, now))
                    self.notify.notify("STATUS=autopilot link lost")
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
        return JobContext(mission=self.state.mission, autopilot_kind=self._autopilot_kind, transport=self._transport,
                          link_lost=self._link_lost, link_timeout_s=self.config.link_timeout_s,
                          progress=lambda percent, note="": self._progress(job, percent, note))

    async def _run_job(self, job: PlanJob) -> None:
        try:
            outcome = await self.pipeline.run(job, self._job_context(job))
        finally:
            self._job_task = None
            self._job_id = None
        self.requests_served += 1
        self.apply(self.state.on_job_done(job.job_id, outcome, self.now()))

    def _progress(self, job: PlanJob, percent: float, note: str = "") -> None:
        self.apply(self.state.on_job_progress(job.job_id, percent, self.now(), note))

    # ------------------------------------------------------------ run

    def reload_map(self) -> None:
        try:
            mission = load_mission(self.config.map_path)
        except MissionError as exc:
            event("error", "map_reload_failed", error=str(exc))
            return
        self.apply(self.state.set_mission(mission))
        self.notify.notify(f"STATUS=serving; map {mission.name} reloaded")

    async def run(self) -> int:
        from mavsdk.asyncio import ForwardingOption, Mavsdk
        from mavsdk.asyncio.plugins.mavlink_direct_server import MavlinkDirectServerAsync

        loop = asyncio.get_running_loop()
        self._loop = loop
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, self._stop.set)
        loop.add_signal_handler(signal.SIGHUP, self.reload_map)
        warm = self.pipeline.open()
        warm.add_done_callback(self._on_warm_up)
        route_mavsdk_logs()
        self._sdk = Mavsdk(companion_configuration(self.config.system_id))
        try:
            for link, url in (("autopilot", self.config.autopilot_url), ("gcs", self.config.gcs_url)):
                try:
                    await self._sdk.add_any_connection(url, ForwardingOption.ON)
                except Exception as exc:
                    event("error", "connection_failed", link=link, url=url, error=str(exc))
                    print(f"arrt-mav serve: cannot open the {link} link {url}: {exc}", file=sys.stderr)
                    return 2
            component = await self._sdk.server_component_by_id(COMPONENT_ID)
            self._direct = MavlinkDirectServerAsync(component)
            event("info", "started", autopilot_url=self.config.autopilot_url, gcs_url=self.config.gcs_url,
                  map=self.state.mission.name, planner=self.planner_name, system_id=self.config.system_id,
                  component_id=COMPONENT_ID, worker=self.config.worker, pid=os.getpid())
            self.notify.notify("STATUS=waiting for the autopilot heartbeat")
            self._tasks = [asyncio.create_task(c) for c in (
                self._send_loop(), self._receive_loop(), self._claim_commands(), self._tick_loop(),
                self._watchdog_loop(), self._find_autopilot())]
            for task in self._tasks:
                task.add_done_callback(self._on_task_done)
            await self._stop.wait()
            event("info", "stopping", requests_served=self.requests_served)
            self.notify.notify("STOPPING=1", "STATUS=stopping")
            self.apply(self.state.shutdown(self.now()))
            if self._job_task is not None:
                self._job_task.cancel()
                await asyncio.gather(self._job_task, return_exceptions=True)
            await self._flush_outbox()
            return self._exit_code
        finally:
            warm.cancel()  # a warm-up cut short by the stop is no error
            for task in self._tasks:
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            if self._transport is not None:
                self._transport.close()
            if self._direct is not None:
                self._direct.destroy()
            self._sdk.destroy()
            self.pipeline.close()
            self.notify.close()
            event("info", "stopped")

    def _on_warm_up(self, fut: asyncio.Future) -> None:
        if fut.cancelled():
            return
        if fut.exception() is None:
            event("info", "planner_ready", planner=self.planner_name)
        elif not self._stop.is_set():
            event("error", "planner_warmup_failed", error=str(fut.exception()))

    def _on_task_done(self, task: asyncio.Task) -> None:
        """A loop of the daemon (receive, send, tick, watchdog ...) that dies stops the daemon with exit 1.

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

    async def _flush_outbox(self, timeout_s: float = 1.0) -> None:
        end = self.now() + timeout_s
        while not self._outbox.empty() and self.now() < end:
            await asyncio.sleep(0.02)
        await asyncio.sleep(0.05)

    async def _claim_commands(self) -> None:
        """Subscribing to MAV_CMD_USER_1 stops MAVSDK from answering it itself; the requests are
        taken from the all-messages stream (which also sees broadcasts), so these are dropped."""
        async for _ in self._direct.subscribe_command(mavlink.MAV_CMD_USER_1):
            pass


def run_daemon(config: DaemonConfig) -> int:
    """Run until SIGTERM/SIGINT. 0 = clean stop; 1 = an internal task failed; 2 = bad map or connection URL."""
    setup_logging(config.log_format, config.log_level)
    try:
        mission = load_mission(config.map_path)
    except MissionError as exc:
        event("error", "bad_map", error=str(exc))
        print(f"arrt-mav serve: {exc}", file=sys.stderr)
        return 2
    from arrt_mav.planners import registry

    name = config.planner or mission.planner.algorithm
    try:
        registry.get(name)
    except KeyError as exc:
        print(f"arrt-mav serve: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(Daemon(config, mission).run())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `arrt-mav serve` arguments (for cli.py)."""
    parser.add_argument("--autopilot", metavar="URL", help="autopilot link, MAVSDK form, e.g. udpin://127.0.0.1:14540")
    parser.add_argument("--gcs", metavar="URL", help="GCS link, MAVSDK form, e.g. udpin://127.0.0.1:14550")
    parser.add_argument("--map", metavar="MISSION.yaml", help="mission/map file whose world and origin are used")
    parser.add_argument("--config", metavar="FILE", help="daemon settings YAML (see systemd/arrt-mav.yaml)")
    parser.add_argument("--planner", metavar="NAME", help="planner name (default: the map file's planner.algorithm)")
    parser.add_argument("--system-id", type=int, help="the vehicle's MAVLink system id (default 1)")
    parser.add_argument("--log-format", choices=("json", "text"), help="log line format (default json)")


def config_from_args(args: argparse.Namespace) -> DaemonConfig:
    return load_daemon_config(args.config, autopilot_url=args.autopilot, gcs_url=args.gcs, map_path=args.map,
                              planner=args.planner, system_id=args.system_id, log_format=args.log_format)


def main(argv: list[str] | None = None) -> int:
    """`python -m arrt_mav.mavlink.daemon ...` (the same as `arrt-mav serve ...`)."""
    parser = argparse.ArgumentParser(prog="arrt-mav serve", description="MAVLink companion-computer planning daemon")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except DaemonConfigError as exc:
        print(f"arrt-mav serve: {exc}", file=sys.stderr)
        return 2
    return run_daemon(config)


if __name__ == "__main__":
    sys.exit(main())
