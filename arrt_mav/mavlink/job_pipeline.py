"""The job pipeline: one validated request (:class:`~arrt_mav.mavlink.requests.PlanJob`) ->
planned legs -> mission items -> upload and verify -> a :class:`JobOutcome`.

It knows nothing of links or loops: the daemon hands it a :class:`JobContext` (the map, the
autopilot's kind, a mission transport, a "link lost" event and a progress callback), so tests
drive it with a thread worker and the scripted transport of tests/mavlink/test_uploader.py.

Planning runs in a worker (a process by default, one leg per call; ``worker: thread`` for
debugging) so the caller's event loop never waits on it.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import json
import logging
import math
import multiprocessing
import os
import time
import weakref
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from arrt_mav.airframe import Airframe
from arrt_mav.autopilot_profile import AutopilotProfile, VehicleKind, profile_for
from arrt_mav.compiler import CheckedMission, FlightOptions, MissionRequest
from arrt_mav.mavlink.daemon_config import DaemonConfig
from arrt_mav.mavlink.daemon_log import event, finite_or_none, json_default
from arrt_mav.mavlink.requests import JobOutcome, PlanJob, Reason
from arrt_mav.mavlink.uploader import (
    MissionTransport,
    TransportError,
    ReadbackMismatchError,
    Tolerance,
    TransferAbortedError,
    UploadError,
    UploadPolicy,
    UploadPrecheckError,
    UploadTimeoutError,
    VehicleNackError,
)
from arrt_mav.world import Mission, World

log = logging.getLogger("arrt_mav.daemon")

# ------------------------------------------------------------------ planning (runs in the worker)


@dataclass(frozen=True)
class CompileOutcome:
    """What the worker sends back: the checked mission, or why there is none (a value: it pickles)."""

    compiled: CheckedMission | None
    phase: str = ""  # NoRoomError's phase, or "internal" (a planner fault)
    text: str = ""
    legs: tuple[dict, ...] = ()  # per leg planned: cost_m, stations, time_s (for the log)


class PlannerFault(Exception):
    """The planner crashed or returned a path that collides: not the map's fault."""


#: The worker's inflated worlds per map and budget, kept between requests so the caches keyed by a
#: world's identity are built once (a new World per leg rebuilt them: 0.3-0.5 s on a 10,000-box map).
_WORLDS: dict[tuple, Any] = {}


def leg_seed(config_seed: int, mission: Mission, world: World, planner_name: str, settings: Any,
             a: np.ndarray, b: np.ndarray, leg: int) -> int:
    """The planner's seed for a leg, from what the leg is (map, ends to the centimetre, planner,
    settings, the configured seed), never from when it is asked: the same request plans the
    same route, so a retransmission arriving after the replay window flies what the first did."""
    doc = {"seed": config_seed, "map": mission.name, "world": repr(world), "planner": planner_name,
           "settings": repr(settings), "leg": leg,
           "a": [round(float(v), 2) for v in a], "b": [round(float(v), 2) for v in b]}
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).digest()
    return int.from_bytes(digest[:8], "little")


def compile_job(mission: Mission, map_key: str, request: MissionRequest, planner_name: str, settings: Any,
                config_seed: int) -> CompileOutcome:
    """`compile_mission` for one request with a registered planner. A top-level function: it runs in
    the worker process."""
    from arrt_mav.collision import path_collision_free
    from arrt_mav.compiler import compile_mission, planning_worlds
    from arrt_mav.compiler.compile import budget_for
    from arrt_mav.flown_route import NoRoomError
    from arrt_mav.planners import registry
    from arrt_mav.planners.base import Problem

    planner = registry.get(planner_name)
    legs: list[dict] = []
    budget = budget_for(mission.world, request.flight)
    key = (map_key, budget, request.flight.min_acceptance_radius_m, request.flight.vehicle)
    if key not in _WORLDS:
        _WORLDS.clear()  # one map at a time (a reload replaces it)
        _WORLDS[key] = planning_worlds(mission.world, request.flight)

    def plan_leg(world: World, a_m: np.ndarray, b_m: np.ndarray, leg: int):
        t0 = time.perf_counter()
        try:
            result = planner.solve(Problem(world, a_m, b_m), settings,
                                   np.random.default_rng(leg_seed(config_seed, mission, world, planner_name, settings,
                                                                  a_m, b_m, leg)))
        except Exception as exc:  # a planner bug must not kill the worker
            raise PlannerFault(f"leg {leg + 1}: {type(exc).__name__}: {exc}") from None
        if result.status == "ok" and not path_collision_free(world, np.asarray(result.path_m, dtype=float)):
            raise PlannerFault(f"leg {leg + 1}: planner returned a colliding path")
        legs.append({"leg": leg + 1, "cost_m": round(float(result.cost_m), 3), "stations": len(result.path_m),
                     "time_s": round(time.perf_counter() - t0, 3), "ok": result.status == "ok"})
        return result

    try:
        return CompileOutcome(compile_mission(request, _WORLDS[key], plan_leg), legs=tuple(legs))
    except NoRoomError as exc:
        return CompileOutcome(None, exc.phase, exc.reason, tuple(legs))
    except PlannerFault as exc:
        return CompileOutcome(None, "internal", str(exc), tuple(legs))


#: NoRoomError's phase -> the request's reason code.
_PHASE_REASONS = {"start": Reason.START_INVALID, "takeoff": Reason.START_INVALID, "items": Reason.INTERNAL_ERROR,
                  "internal": Reason.INTERNAL_ERROR}


def _log_warm_up(warm: asyncio.Future) -> None:
    if warm.cancelled():
        return
    if warm.exception() is not None:
        event("error", "planner_warmup_failed", error=str(warm.exception()))
    else:
        event("info", "planner_ready", compile_s=round(warm.result(), 3))


class JobFailed(Exception):
    def __init__(self, reason: Reason, text: str) -> None:
        super().__init__(text)
        self.reason = reason
        self.text = text


def close_pool(pool: concurrent.futures.Executor | None) -> None:
    """Shut a planner pool down without waiting for the leg it may be running.

    A process worker is terminated (only our own worker, found through the pool), else the
    interpreter's exit would wait for the leg to finish (up to ``plan_timeout_s``, past
    systemd's TimeoutStopSec). A thread worker cannot be stopped; it is left to finish.
    """
    if pool is None:
        return
    if isinstance(pool, concurrent.futures.ProcessPoolExecutor):
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def make_pool(worker: str) -> concurrent.futures.Executor:
    if worker == "thread":
        return concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner")
    return concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))


_MAX_ERROR_TEXT = 160  # the uploader's detail is cut here, so what was done about the mission stays in view


def upload_failure(exc: UploadError) -> JobFailed:
    """The uploader's typed failure -> the request's reason code and text, which ends with what
    happened to the vehicle's mission (restored, cleared, or left unverified)."""
    detail = exc.message if len(exc.message) <= _MAX_ERROR_TEXT else exc.message[:_MAX_ERROR_TEXT - 3] + "..."
    if isinstance(exc, TransferAbortedError):
        # The vehicle itself ended the transfer (MAV_MISSION_ERROR / OPERATION_CANCELLED): a refusal, not a timeout.
        reason, text = Reason.UPLOAD_FAILED, f"vehicle aborted the upload: {detail}"
    elif isinstance(exc, VehicleNackError):
        reason, text = Reason.UPLOAD_FAILED, f"upload failed: {detail}"
    elif isinstance(exc, UploadTimeoutError):
        reason, text = Reason.UPLOAD_TIMEOUT, f"upload: {detail}"
    elif isinstance(exc, ReadbackMismatchError):
        reason, text = Reason.VERIFY_MISMATCH, f"read-back: {detail}"
    elif isinstance(exc, UploadPrecheckError):
        reason, text = (Reason.TOO_MANY_ITEMS if exc.too_many else Reason.INTERNAL_ERROR), detail
    else:
        reason, text = Reason.UPLOAD_FAILED, detail
    recovery = getattr(exc, "recovery", None)
    if recovery is not None:
        event("warning" if recovery.ok else "error", "mission_recovery_after_failure", action=recovery.action,
              ok=recovery.ok, detail=recovery.detail, items=recovery.item_count)
        text = f"{text}; {recovery.text}"
    return JobFailed(reason, text)


# ------------------------------------------------------------------ the pipeline


@dataclass
class JobContext:
    """What one job needs of the daemon's state, taken when the job starts."""

    mission: Mission
    autopilot: AutopilotProfile | str | None  # None = not detected yet (built as PX4); a name is looked up
    transport: MissionTransport | None  # None = autopilot not discovered yet
    link_lost: asyncio.Event  # set while the autopilot's heartbeats are missing
    progress: Callable[[float, str], None]  # (percent, note)
    link_timeout_s: float = 3.0
    #: How often the daemon has seen the vehicle's mission written by another system (the
    #: autopilot's MISSION_ACK to someone else, a mission write routed from the GCS link); None:
    #: it cannot tell, so a backup taken while planning is always downloaded again.
    mission_writes: Callable[[], int] | None = None
    #: The autopilot's HEARTBEAT.type (MAV_TYPE): a plane's or a rover's mission is compiled as one.
    vehicle_type: int | None = None


@dataclass
class Backup:
    """The vehicle's mission, downloaded while the job plans, for ``upload_verified(backup=...)``."""

    task: asyncio.Future  # -> list of wire items
    writes: int | None  # ctx.mission_writes() when the download started
    started_s: float
    download_s: float = math.nan  # how long the download took (it ran beside planning)
    wait_s: float = 0.0  # how long the upload then waited for it (the request pays this)
    started: bool = False  # the download was asked of the transport


class JobPipeline:
    """Plans, builds, uploads and verifies jobs with one planner worker pool."""

    def __init__(self, config: DaemonConfig, planner_name: str) -> None:
        self.config = config
        self.planner_name = planner_name
        self._pool: concurrent.futures.Executor | None = None
        self.airframe = Airframe(config.vehicle_radius_m, config.position_uncertainty_m)
        self.warm: asyncio.Future | None = None  # the worker's warm-up (arrt_mav.planners.warm_up)
        #: Told what the warm-up is doing, in words, before each step, and None once it ended.
        self.on_warming: Callable[[str | None], None] = lambda note: None

    # ------------------------------------------------------------ pool

    def open(self) -> asyncio.Future:
        """Start the worker; returns the warm-up's future (imports and compiles the planner; the
        seconds it took)."""
        self._pool = make_pool(self.config.worker)
        return self._start_warm_up()

    def _start_warm_up(self) -> asyncio.Future:
        if self.warm is not None:
            self.warm.cancel()
        self.warm = asyncio.ensure_future(self._warm_up(self._pool))
        self.on_warming("starting")
        return self.warm

    async def _warm_up(self, pool: concurrent.futures.Executor) -> float:
        """The warm-up steps of the planner, one worker call each (so progress can be told). No
        request runs meanwhile (they get WARMING_UP), so no request's deadline can stop it."""
        from arrt_mav.planners import warm_up

        loop = asyncio.get_running_loop()
        steps = warm_up.steps_for([self.planner_name])
        t0 = time.monotonic()
        try:
            for k, step in enumerate(steps):
                self.on_warming(f"step {k + 1} of {len(steps)}, {step.name}")
                await loop.run_in_executor(pool, warm_up.run_step, warm_up.STEPS.index(step))
        finally:
            if asyncio.current_task() is self.warm:  # not one cancelled by a newer warm-up
                self.on_warming(None)
        return time.monotonic() - t0

    def close(self) -> None:
        close_pool(self._pool)  # a leg still being planned must not hold up the exit
        self._pool = None

    def _reset_pool(self) -> None:
        pool = self._pool
        self._pool = make_pool(self.config.worker)
        close_pool(pool)
        self._start_warm_up()  # the next request need not import and compile (it gets WARMING_UP meanwhile)
        self.warm.add_done_callback(_log_warm_up)
        event("warning", "planner_worker_restarted")

    def budget_s(self, job: PlanJob) -> float:
        """Past this the watchdog counts the job stuck: every leg may take plan_timeout_s (a
        sparse mission has up to max_sparse_items legs), then the backup's download (when it outlasts
        planning), the upload and the recovery."""
        return self.config.plan_timeout_s * len(job.goals_m) + 2 * self.config.upload_deadline_s + 30.0

    # ------------------------------------------------------------ run

    async def run(self, job: PlanJob, ctx: JobContext) -> JobOutcome:
        """The job's outcome; never raises except CancelledError."""
        try:
            return await self.execute(job, ctx)
        except JobFailed as exc:
            return JobOutcome(exc.reason, exc.text)
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            log.exception("job failed", extra={"event": "job_crashed", "fields": {"job_id": job.job_id}})
            return JobOutcome(Reason.INTERNAL_ERROR, f"internal error: {type(exc).__name__}")

    def settings(self, mission: Mission) -> Any:
        from arrt_mav.planners.base import PlannerSettings

        p = mission.planner
        c = self.config
        return PlannerSettings(population=c.population or p.population, iterations=c.iterations or p.iterations,
                               stations=c.stations or p.stations, time_limit_s=c.planner_budget_s)

    def leg_seed(self, mission: Mission, world: World, a: np.ndarray, b: np.ndarray, leg: int) -> int:
        """The seed the worker plans leg `leg` a -> b in `world` with (`leg_seed`)."""
        return leg_seed(self.config.seed, mission, world, self.planner_name, self.settings(mission), a, b, leg)

    def flight_options(self, job: PlanJob, mission: Mission, profile: AutopilotProfile) -> FlightOptions:
        """The daemon's settings as the compiler's flight options (the same defaults as `arrt-mav plan`)."""
        c = self.config
        climb_m = mission.default_takeoff_alt_m() if c.takeoff_alt_m is None else c.takeoff_alt_m
        return FlightOptions(takeoff=job.takeoff, takeoff_alt_m=climb_m, end_action=c.end_action,
                             planning_margin_m=c.planning_margin_m, airframe=self.airframe,
                             acceptance_radius_m=c.acceptance_radius_m,
                             min_acceptance_radius_m=min(c.min_acceptance_radius_m, c.acceptance_radius_m),
                             autopilot=profile)

    async def execute(self, job: PlanJob, ctx: JobContext) -> JobOutcome:
        """Plan, build, upload and verify `job`; raises JobFailed with the reason. The vehicle's
        mission, to restore after a failed upload, is downloaded while the job plans."""
        backup = None if job.clear_on_failure else self.start_backup(ctx)  # nothing to restore
        try:
            return await self._execute(job, ctx, backup)
        finally:
            if backup is not None and not backup.task.done():  # planning failed first
                backup.task.cancel()
                await asyncio.gather(backup.task, return_exceptions=True)
                if backup.started:  # MAVSDK's download goes on unless told, and the next transfer would be BUSY
                    await ctx.transport.cancel()

    def start_backup(self, ctx: JobContext) -> Backup | None:
        """Start downloading the vehicle's mission beside planning (on_failure: restore only)."""
        if self.config.on_failure != "restore" or ctx.transport is None:
            return None
        from arrt_mav.mavlink.uploader import download_mission

        transport = ctx.transport
        timeout_s = self.config.upload_deadline_s

        async def download() -> list[Any]:
            backup.started = True
            return await download_mission(transport, timeout_s)

        backup = Backup(asyncio.ensure_future(download()),
                        ctx.mission_writes() if ctx.mission_writes is not None else None, time.monotonic())

        def finished(task: asyncio.Future) -> None:
            backup.download_s = time.monotonic() - backup.started_s

        backup.task.add_done_callback(finished)
        return backup

    async def take_backup(self, job: PlanJob, ctx: JobContext, backup: Backup | None) -> list[Any] | None:
        """The mission to restore after a failure, or None: the uploader downloads it itself (no
        backup started, its download failed, or the mission may have changed since it began)."""
        if backup is None:
            return None
        t = time.monotonic()
        try:
            items = await backup.task
        except (TransportError, asyncio.TimeoutError) as exc:
            event("info", "backup_download_again", job_id=job.job_id,
                  error=getattr(exc, "result", None) or "timeout")
            return None
        finally:
            backup.wait_s = time.monotonic() - t
        writes = ctx.mission_writes() if ctx.mission_writes is not None else None
        if writes is None or writes != backup.writes:
            event("info", "backup_download_again", job_id=job.job_id,
                  error="the mission may have changed since the backup" if writes is not None else "no write watch")
            return None
        return items

    async def _execute(self, job: PlanJob, ctx: JobContext, backup: Backup | None) -> JobOutcome:
        mission = ctx.mission
        profile = profile_for(ctx.autopilot)
        flight = replace(self.flight_options(job, mission, profile), vehicle=VehicleKind.from_mav_type(ctx.vehicle_type))
        request = MissionRequest(job.start_m, job.goals_m, mission.origin, flight, home_z_m=job.home_z_m)
        # compile in the worker (5-60 %): takeoff, every leg, the end, the items, every check as written
        ctx.progress(5, f"planning {len(job.goals_m)} leg{'s' if len(job.goals_m) != 1 else ''}")
        compiled = await self.compile(job, request, mission)
        items = list(compiled.items)
        ctx.progress(60, "building mission")
        event("info", "mission_compiled", job_id=job.job_id, clearance_budget_m=compiled.budget.as_json(),
              corner_room_m=list(compiled.corner_room_m), notes=list(compiled.notes), items=len(items))
        if compiled.tightened:
            event("info", "corners_tightened", job_id=job.job_id,
                  corners=[dict(c, stop=not profile.waypoint_radius_param) for c in compiled.tightened])
        self.write_state(job, mission, profile, compiled.flown.stations_m, items)
        if len(items) > self.config.max_items:
            raise JobFailed(Reason.TOO_MANY_ITEMS, f"{len(items)} items exceed the limit of {self.config.max_items}")
        # upload and verify (60-100 %)
        report = await self.upload(job, ctx, items, Tolerance.for_autopilot(profile), backup)
        event("info", "mission_verified", job_id=job.job_id, items=report.item_count, attempts=report.attempts,
              upload_s=round(report.upload_s, 3), verify_s=round(report.verify_s, 3),
              recovered_by_readback=report.recovered_by_readback,
              backup_download_s=finite_or_none(round(backup.download_s, 3)) if backup else None,
              backup_wait_s=round(backup.wait_s, 3) if backup else None, backup_in_upload_s=round(report.backup_s, 3))
        text = f"{report.item_count} items uploaded and verified"
        if job.replaces_flown_mission:
            text += await self.fly_new_route(job, ctx, profile)
        return JobOutcome(Reason.OK, text, report.item_count)

    async def compile(self, job: PlanJob, request: MissionRequest, mission: Mission) -> CheckedMission:
        """`compile_job` in the worker; JobFailed with the reason when there is no mission. Every leg may
        take plan_timeout_s in each of its worlds (arrt_mav.compiler.budget: two at most)."""
        if self._pool is None:
            self._pool = make_pool(self.config.worker)
        if self.warm is not None and not self.warm.done():
            await asyncio.wait({self.warm})  # the legs' time starts when the worker is free to plan them
        loop = asyncio.get_running_loop()
        fut = loop.run_in_executor(self._pool, compile_job, mission, _map_key(mission), request, self.planner_name,
                                   self.settings(mission), self.config.seed)
        timeout_s = self.config.plan_timeout_s * len(request.goals_m) * 2
        try:
            outcome = await asyncio.wait_for(fut, timeout_s)
        except asyncio.TimeoutError:
            self._reset_pool()
            raise JobFailed(Reason.INTERNAL_ERROR, f"planner took over {timeout_s:g} s") from None
        except concurrent.futures.process.BrokenProcessPool:
            self._reset_pool()
            raise JobFailed(Reason.INTERNAL_ERROR, "planner worker died") from None
        for leg in outcome.legs:
            event("info", "leg_planned", job_id=job.job_id, planner=self.planner_name, **leg)
        if outcome.compiled is None:
            raise JobFailed(_PHASE_REASONS.get(outcome.phase, Reason.NO_PATH), outcome.text)
        return outcome.compiled

    async def fly_new_route(self, job: PlanJob, ctx: JobContext, profile: AutopilotProfile) -> str:
        """The mission replaced one being flown: make the vehicle fly the new route from its start
        (MISSION_SET_CURRENT to the first waypoint; ArduPilot would otherwise finish the command it
        had cached from the old mission, then go on at the next index of the new one)."""
        seq = profile.mission_seq_first  # ArduPilot's seq 0 is home
        set_current = getattr(ctx.transport, "set_current", None)
        if set_current is None:
            raise JobFailed(Reason.INTERNAL_ERROR, "mission verified, but this transport cannot set the current item")
        try:
            await asyncio.wait_for(set_current(seq), self.config.upload_deadline_s)
        except Exception as exc:  # TransportError, a timeout
            raise JobFailed(Reason.UPLOAD_FAILED, f"mission verified, but setting item {seq} current failed: "
                                                  f"{getattr(exc, 'result', None) or type(exc).__name__}; the "
                                                  f"vehicle may still fly toward its old target") from None
        event("info", "mission_current_set", job_id=job.job_id, seq=seq)
        return f"; flying it from item {seq}"

    async def upload(self, job: PlanJob, ctx: JobContext, items: list[Any], tolerance: Tolerance,
                     backup: Backup | None = None) -> Any:
        """Upload and verify `items` (after the backup, if one is still downloading); the uploader's
        report, or JobFailed. The autopilot's link lost meanwhile ends the transfer (UPLOAD_TIMEOUT)."""
        from arrt_mav.mavlink.uploader import upload_verified

        transport = ctx.transport
        if transport is None:
            raise JobFailed(Reason.NO_VEHICLE, "autopilot not discovered yet")
        policy = UploadPolicy(deadline_s=self.config.upload_deadline_s, attempts=self.config.upload_attempts,
                              max_items=self.config.max_items, tolerance=tolerance,
                              on_failure="clear" if job.clear_on_failure else self.config.on_failure)
        ctx.progress(62, "uploading")

        async def backed_up_upload() -> Any:
            return await upload_verified(transport, items, policy, backup=await self.take_backup(job, ctx, backup),
                                         progress=lambda f: ctx.progress(62 + 36 * f, "uploading"))

        upload = asyncio.ensure_future(backed_up_upload())
        lost = asyncio.ensure_future(ctx.link_lost.wait())
        try:
            done, _ = await asyncio.wait({upload, lost}, return_when=asyncio.FIRST_COMPLETED)
        except asyncio.CancelledError:  # SIGTERM: the transfer goes with the job
            upload.cancel()
            await asyncio.gather(upload, return_exceptions=True)
            await transport.cancel()  # MAVSDK tells the vehicle, which drops the partial list
            raise
        finally:
            lost.cancel()
        if upload not in done:
            upload.cancel()
            await asyncio.gather(upload, return_exceptions=True)
            await transport.cancel()
            raise JobFailed(Reason.UPLOAD_TIMEOUT, f"vehicle silent for {ctx.link_timeout_s:g} s during the upload; "
                                                   f"its mission is unknown until the link is back")
        try:
            return upload.result()
        except UploadError as exc:
            raise upload_failure(exc) from None

    def write_state(self, job: PlanJob, mission: Mission, profile: AutopilotProfile, stations: np.ndarray,
                    items: list[Any]) -> None:
        """last-mission.json / .plan in state_dir ($STATE_DIRECTORY); a failure is only logged."""
        directory = self.config.state_dir or os.environ.get("STATE_DIRECTORY", "").split(":")[0] or None
        if not directory:
            return
        from arrt_mav.mission import plan_document, write_plan

        try:
            d = Path(directory)
            d.mkdir(parents=True, exist_ok=True)
            doc = {"job": asdict(job), "map": mission.name, "planner": self.planner_name,
                   "stations_m": stations.tolist(), "items": [[finite_or_none(v) for v in i.values()] for i in items]}
            tmp = d / "last-mission.json.tmp"
            tmp.write_text(json.dumps(doc, default=json_default, allow_nan=False))  # strict JSON: NaN as null
            tmp.replace(d / "last-mission.json")
            # QGC shows relative altitudes above plannedHomePosition: the vehicle's home, not the origin
            home = replace(mission.origin, alt_amsl_m=mission.origin.alt_amsl_m + job.home_z_m)
            write_plan(d / "last-mission.plan", plan_document(items, home, firmware=profile.name))
        except Exception as exc:  # a full disk must not fail the request
            event("warning", "state_write_failed", error=str(exc))


_MAP_KEYS: dict[int, str] = {}


def _map_key(mission: Mission) -> str:
    """Which map the worker's cached worlds belong to: a digest of the map, computed once per mission
    object here (the worker gets a copy of the mission with every request)."""
    key = _MAP_KEYS.get(id(mission))
    if key is None:
        key = hashlib.sha256(repr((mission.name, mission.world)).encode()).hexdigest()[:16]
        _MAP_KEYS[id(mission)] = key
        weakref.finalize(mission, _MAP_KEYS.pop, id(mission), None)
    return key
