"""The job pipeline: one validated request (:class:`~arrt_mav.mavlink.requests.PlanJob`) ->
planned legs -> mission items -> upload and verify -> a :class:`JobOutcome`.

It knows nothing of links or loops: the daemon hands it a :class:`JobContext` (the map, the
autopilot's kind, a mission transport, a "link lost" event and a progress callback), so tests
drive it with a thread worker and the scripted transport of tests/test_uploader.py.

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
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from arrt_mav.airframe import Airframe, NoRoom, check_corridor, corridor_world
from arrt_mav.flown_route import BOUNDS_TOLERANCE_M, NoRoomError, check_flown_points, mission_stations, takeoff_point
from arrt_mav.home_placement import pad_under
from arrt_mav.mavlink.daemon_config import DaemonConfig
from arrt_mav.mavlink.daemon_log import event, finite_or_none, json_default
from arrt_mav.mavlink.requests import JobOutcome, PlanJob, Reason, format_point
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

#: ArduCopter's WPNAV_RADIUS default (200 cm): its S-curve corners are cut at least this far, as
#: it ignores NAV_WAYPOINT's param2, so corners are checked with max(acceptance_radius_m, this).
ARDUPILOT_WPNAV_RADIUS_M = 2.0
#: ArduCopter stops at a waypoint with a hold time (param1 > 0, seconds): no corner cut there.
ARDUPILOT_STOP_HOLD_S = 1.0


# ------------------------------------------------------------------ planning (runs in the worker)


@dataclass(frozen=True)
class LegResult:
    ok: bool
    path_m: list[list[float]]
    cost_m: float
    time_s: float
    error: str = ""
    why: str = ""  # no path: why, in words (planners.base.NO_PATH_WORDS)


def plan_leg(world: World, start_m: tuple, goal_m: tuple, planner_name: str, settings: Any, seed: int) -> LegResult:
    """One leg with a registered planner. A top-level function: it runs in a worker process."""
    from arrt_mav.collision import path_collision_free
    from arrt_mav.planners import registry
    from arrt_mav.planners.base import Problem, no_path_words

    t0 = time.perf_counter()
    try:
        result = registry.get(planner_name).solve(Problem(world, start_m, goal_m), settings, np.random.default_rng(seed))
    except Exception as exc:  # a planner bug must not kill the worker
        return LegResult(False, [], math.inf, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")
    path = np.asarray(result.path_m, dtype=float)
    if result.status != "ok" or len(path) < 2:
        return LegResult(False, [], math.inf, time.perf_counter() - t0, "no_path", no_path_words(result))
    if not path_collision_free(world, path):
        return LegResult(False, [], math.inf, time.perf_counter() - t0, "planner returned a colliding path")
    return LegResult(True, path.tolist(), float(result.cost_m), time.perf_counter() - t0)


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


def _without(world: World, box: Any) -> World:
    """`world` without `box` (None: the world itself)."""
    if box is None:
        return world
    return replace(world, boxes=tuple(b for b in world.boxes if b is not box))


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
    autopilot_kind: str | None  # px4 | ardupilot; None = not detected yet (built as PX4)
    transport: MissionTransport | None  # None = autopilot not discovered yet
    link_lost: asyncio.Event  # set while the autopilot's heartbeats are missing
    progress: Callable[[float, str], None]  # (percent, note)
    link_timeout_s: float = 3.0
    #: How often the daemon has seen the vehicle's mission written by another system (the
    #: autopilot's MISSION_ACK to someone else, a mission write routed from the GCS link); None:
    #: it cannot tell, so a backup taken while planning is always downloaded again.
    mission_writes: Callable[[], int] | None = None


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
        """The planner's seed for a leg, from what the leg is (map, ends to the centimetre, planner,
        settings, the configured seed), never from when it is asked: the same request plans the
        same route, so a retransmission arriving after the replay window flies what the first did."""
        doc = {"seed": self.config.seed, "map": mission.name, "world": repr(world), "planner": self.planner_name,
               "settings": repr(self.settings(mission)), "leg": leg,
               "a": [round(float(v), 2) for v in a], "b": [round(float(v), 2) for v in b]}
        digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).digest()
        return int.from_bytes(digest[:8], "little")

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
        from arrt_mav.mission import (
            CMD_NAV_LAND,
            EndAction,
            ItemOptions,
            MissionItemsError,
            items_to_stations,
            stations_to_items,
        )

        mission = ctx.mission
        world, origin = mission.world, mission.origin
        start = np.asarray(job.start_m, dtype=float)
        pad = pad_under(world, start) if job.takeoff else None  # a roof the vehicle stands on
        ardupilot = (ctx.autopilot_kind or "px4") == "ardupilot"
        takeoff = None
        if job.takeoff:  # the climb off a roof goes up out of the roof's own clearance
            try:
                climb_m = self.config.takeoff_alt_m
                climb_m = mission.default_takeoff_alt_m() if climb_m is None else climb_m
                takeoff = takeoff_point(_without(world, pad), start, climb_m)
            except NoRoomError as exc:
                raise JobFailed(Reason.START_INVALID, exc.reason) from None
        first = takeoff.point_m if takeoff is not None else start
        # plan every leg (0-60 %)
        points = [first] + [np.asarray(g, dtype=float) for g in job.goals_m]
        route: list[np.ndarray] = [first]
        for i, (a, b) in enumerate(zip(points[:-1], points[1:])):
            ctx.progress(5 + 55 * i / len(job.goals_m), f"planning leg {i + 1}")
            for planning in self.planning_worlds(world, a, b, first_leg=i == 0, ardupilot=ardupilot):
                leg = await self.plan(planning, a, b, self.leg_seed(mission, planning, a, b, i), mission)
                if leg.ok or leg.error != "no_path":
                    break
            if not leg.ok:
                if leg.error == "no_path":
                    why = f": {leg.why}" if leg.why else ""
                    raise JobFailed(Reason.NO_PATH, f"no collision-free path for leg {i + 1} to {format_point(b)}{why}")
                raise JobFailed(Reason.INTERNAL_ERROR, f"leg {i + 1}: {leg.error}")
            route.extend(np.asarray(p, dtype=float) for p in leg.path_m[1:])
            event("info", "leg_planned", job_id=job.job_id, leg=i + 1, cost_m=round(leg.cost_m, 3),
                  stations=len(leg.path_m), time_s=round(leg.time_s, 3), planner=self.planner_name)
        ctx.progress(60, "building mission")
        stations = mission_stations(start, np.array(route), takeoff)
        # Item altitudes count from the vehicle's home, which is at map z job.home_z_m.
        up = np.array([0.0, 0.0, job.home_z_m])
        options = ItemOptions(takeoff=takeoff is not None, takeoff_alt_m=takeoff.climb_m if takeoff else None,
                              ground_z_m=float(world.bounds_min_m[2]) - job.home_z_m,
                              end_action=EndAction(self.config.end_action), ardupilot_home=ardupilot,
                              acceptance_radius_m=self.config.acceptance_radius_m)
        try:
            items = stations_to_items(stations - up, origin, options)
        except (ValueError, MissionItemsError) as exc:
            raise JobFailed(Reason.INTERNAL_ERROR, f"mission items: {exc}") from None
        # The flown route as the items say it, back in the map, checked by the function `plan` uses
        # (arrt_mav.flown_route); a climb off a roof is checked against the other boxes.
        flown = np.vstack([start[None, :], items_to_stations(items, origin) + up])
        positional = [item.command for item in items if item.is_positional][1 if ardupilot else 0:]
        landing = bool(positional) and positional[-1] == CMD_NAV_LAND
        try:
            if takeoff is not None and pad is not None:
                check_flown_points(_without(world, pad), flown[:2], True, False, BOUNDS_TOLERANCE_M)
                check_flown_points(world, flown[1:], False, landing, BOUNDS_TOLERANCE_M)
            else:
                check_flown_points(world, flown, takeoff is not None, landing, BOUNDS_TOLERANCE_M)
        except NoRoomError as exc:
            raise JobFailed(Reason.NO_PATH, exc.reason) from None
        # The map edge is no obstacle: allow the ~1 cm that lat/lon x 1e7 rounding moves a point out.
        check_world = replace(world, bounds_min_m=tuple(np.subtract(world.bounds_min_m, BOUNDS_TOLERANCE_M)),
                              bounds_max_m=tuple(np.add(world.bounds_max_m, BOUNDS_TOLERANCE_M)))
        items = self.fit_corners(job, check_world, flown, items, pad, ardupilot)
        self.write_state(job, mission, ctx.autopilot_kind, stations, items)
        if len(items) > self.config.max_items:
            raise JobFailed(Reason.TOO_MANY_ITEMS, f"{len(items)} items exceed the limit of {self.config.max_items}")
        # upload and verify (60-100 %)
        report = await self.upload(job, ctx, items, Tolerance.for_autopilot("ardupilot" if ardupilot else "px4"),
                                   backup)
        event("info", "mission_verified", job_id=job.job_id, items=report.item_count, attempts=report.attempts,
              upload_s=round(report.upload_s, 3), verify_s=round(report.verify_s, 3),
              recovered_by_readback=report.recovered_by_readback,
              backup_download_s=finite_or_none(round(backup.download_s, 3)) if backup else None,
              backup_wait_s=round(backup.wait_s, 3) if backup else None, backup_in_upload_s=round(report.backup_s, 3))
        text = f"{report.item_count} items uploaded and verified"
        if job.replaces_flown_mission:
            text += await self.fly_new_route(job, ctx, ardupilot)
        return JobOutcome(Reason.OK, text, report.item_count)

    def fit_corners(self, job: PlanJob, check_world: World, flown: np.ndarray, items: list[Any], pad: Any,
                    ardupilot: bool) -> list[Any]:
        """Check the flown corridor (arrt_mav.airframe) and give tight corners what they need: a
        smaller acceptance radius on PX4 (that waypoint's param2), a stop on ArduPilot (a hold,
        param1), which ignores param2. Raises JobFailed NO_PATH when the map has no room."""
        from arrt_mav.mission import CMD_NAV_WAYPOINT

        radius = self.corner_radius_m(ardupilot)
        try:
            cuts = check_corridor(check_world, flown, self.airframe, radius,
                                  min_acceptance_radius_m=self.config.min_acceptance_radius_m, pad=pad)
        except NoRoom as exc:
            raise JobFailed(Reason.NO_PATH, f"no room for the airframe: {exc}") from None
        positional = [k for k, item in enumerate(items) if item.is_positional][1 if ardupilot else 0:]
        items = list(items)
        tightened = []
        for cut in cuts:
            if not cut.reduced:
                continue
            k = positional[cut.index - 1]  # flown point i >= 1 is positional item i - 1
            item = items[k]
            if item.command != CMD_NAV_WAYPOINT:
                raise JobFailed(Reason.NO_PATH, f"no room for the airframe: the turn at {format_point(flown[cut.index])} "
                                                f"needs an acceptance radius of {cut.acceptance_radius_m:g} m, which "
                                                f"item {item.seq} (command {item.command}) cannot carry")
            items[k] = (replace(item, param1=ARDUPILOT_STOP_HOLD_S) if ardupilot
                        else replace(item, param2=float(np.float32(cut.acceptance_radius_m))))
            tightened.append({"seq": item.seq, "acceptance_radius_m": cut.acceptance_radius_m, "stop": ardupilot})
        if tightened:
            event("info", "corners_tightened", job_id=job.job_id, corners=tightened)
        return items

    async def fly_new_route(self, job: PlanJob, ctx: JobContext, ardupilot: bool) -> str:
        """The mission replaced one being flown: make the vehicle fly the new route from its start
        (MISSION_SET_CURRENT to the first waypoint; ArduPilot would otherwise finish the command it
        had cached from the old mission, then go on at the next index of the new one)."""
        seq = 1 if ardupilot else 0  # ArduPilot's seq 0 is home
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

    async def plan(self, world: World, a: np.ndarray, b: np.ndarray, seed: int, mission: Mission) -> LegResult:
        if self._pool is None:
            self._pool = make_pool(self.config.worker)
        if self.warm is not None and not self.warm.done():
            await asyncio.wait({self.warm})  # the leg's time starts when the worker is free to plan it
        loop = asyncio.get_running_loop()
        fut = loop.run_in_executor(self._pool, plan_leg, world, tuple(map(float, a)), tuple(map(float, b)),
                                   self.planner_name, self.settings(mission), seed)
        try:
            return await asyncio.wait_for(fut, self.config.plan_timeout_s)
        except asyncio.TimeoutError:
            self._reset_pool()
            raise JobFailed(Reason.INTERNAL_ERROR, f"planner took over {self.config.plan_timeout_s:g} s") from None
        except concurrent.futures.process.BrokenProcessPool:
            self._reset_pool()
            raise JobFailed(Reason.INTERNAL_ERROR, "planner worker died") from None

    def corner_radius_m(self, ardupilot: bool) -> float:
        """How far before a bend the vehicle turns: the acceptance radius (PX4: NAV_WAYPOINT param2),
        at least WPNAV_RADIUS's default on ArduPilot, which ignores param2."""
        radius = self.config.acceptance_radius_m
        return max(radius, ARDUPILOT_WPNAV_RADIUS_M) if ardupilot else radius

    def planning_worlds(self, world: World, a: np.ndarray, b: np.ndarray, first_leg: bool = True,
                        ardupilot: bool = False) -> list[World]:
        """The worlds to plan the leg a -> b in, in turn until one gives a path. First with room for
        the corner cuts too (every chord point is within one acceptance radius of its bend, so a
        bend that far from the corridor needs no smaller radius), then without it (tight corners
        then get smaller radii, and room for the smallest, min_acceptance_radius_m, is kept); each
        with the planning margin, dropped when it swallows an end."""
        worlds: list[World] = []
        for extra in (self.corner_radius_m(ardupilot), self.config.min_acceptance_radius_m):
            w = self.planning_world(world, a, b, first_leg, extra_m=extra)
            if not any(w.clearance_m == other.clearance_m for other in worlds):
                worlds.append(w)
        return worlds

    def planning_world(self, world: World, a: np.ndarray, b: np.ndarray, first_leg: bool = True,
                       extra_m: float = 0.0) -> World:
        """The world the leg a -> b is planned in: boxes inflated by the map's clearance plus the
        airframe's corridor (arrt_mav.airframe) plus `extra_m` plus the planning margin (the extra
        and the margin dropped when they swallow an end of the leg). JobFailed when an end is
        within the corridor of a box: no room."""
        base = corridor_world(world, self.airframe)
        for end, label, reason in ((a, "start", Reason.START_INVALID), (b, "goal", Reason.NO_PATH)):
            if label == "start" and not first_leg:
                continue  # an earlier leg's goal, checked as that
            hits = base.boxes_containing(end)
            if hits:
                where = "inside" if world.boxes_containing(end) else f"within {base.clearance_m:.2f} m of"
                raise JobFailed(reason, f"{label} {format_point(end)} is {where} obstacle {hits[0].name}: no room "
                                        f"for the airframe (vehicle_radius_m + position_uncertainty_m = "
                                        f"{self.airframe.corridor_m:g} m)")
        for margin in (extra_m + self.config.planning_margin_m, self.config.planning_margin_m):
            if margin <= 0:
                continue
            wider = base.with_clearance(base.clearance_m + margin)
            if not (wider.boxes_containing(a) or wider.boxes_containing(b)):
                return wider
        return base

    def write_state(self, job: PlanJob, mission: Mission, autopilot_kind: str | None, stations: np.ndarray,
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
            write_plan(d / "last-mission.plan", plan_document(items, home, firmware=autopilot_kind or "px4"))
        except Exception as exc:  # a full disk must not fail the request
            event("warning", "state_write_failed", error=str(exc))
