"""Upload a mission to the autopilot with MAVSDK MissionRaw, read it back and compare.

The steps, each with its typed failure (one exception type per kind, MAVSDK style):

1. :func:`precheck` -- locally, what the vehicle would refuse: seq 0..n-1, exactly one
   current item (MAVSDK's MissionRaw insists on one), one mission type, known frames and
   commands, finite values, the item count against ``UploadPolicy.max_items``, and params
   the autopilot refuses (ArduPilot: NaN outside the params ``sanity_check_params`` lets be
   NaN) -> :class:`UploadPrecheckError`.
2. backup -- the vehicle's current mission is downloaded (``UploadPolicy.on_failure``
   "restore"; "clear" and "none" skip it, "none" the recovery below too). A caller that has
   it already (:func:`download_mission`, e.g. while planning) passes ``backup=`` instead.
3. upload (``MissionRaw.upload_mission_with_progress``) -> :class:`VehicleNackError` with
   the vehicle's MISSION_ACK code when the vehicle refuses (NO_SPACE, DENIED,
   UNSUPPORTED_FRAME, ...); :class:`TransferAbortedError` (a VehicleNackError) when the
   vehicle itself ended the transfer with MAV_MISSION_ERROR or OPERATION_CANCELLED on
   every attempt; a stalled transfer -> :class:`UploadTimeoutError`.
4. download and compare what the autopilot preserves (:class:`Tolerance`,
   :mod:`arrt_mav.mavlink.autopilot_readback`) -> :class:`ReadbackMismatchError`.
5. on any failure after something was sent: restore the backup (``on_failure="restore"``,
   the default; an empty backup, or one that could not be downloaded, means clear) or clear
   (``"clear"``), then read back to prove it. If restoring fails the mission is cleared.
   What happened is in the exception's ``recovery`` (:class:`Recovery`: ``action`` =
   "restored" | "cleared" | "failed", ``ok``, ``text`` for a STATUSTEXT); its own deadline
   is ``UploadPolicy.recovery_deadline_s``.

Public API (callers written before the autopilot profiles keep working):
``upload_verified(transport, items, UploadPolicy(on_failure="restore", tolerance=
Tolerance.for_autopilot("px4" | "ardupilot")))``; ``Tolerance(ignore_home=True)`` without
``autopilot`` means the ArduPilot profile; the transport gains ``clear()``.

Retry policy: the whole thing has one deadline (``deadline_s``) and at most ``attempts``
uploads. Retried: MAVSDK TIMEOUT / BUSY / PROTOCOL_ERROR / TRANSFER_CANCELLED / ERROR /
UNKNOWN (lossy links, a vehicle that cancelled a stalled transfer), a failed download, and a
read-back mismatch. Not retried: a definite refusal by the vehicle (NO_SPACE, DENIED,
UNSUPPORTED(_FRAME), INVALID_*, ...), which would be refused again. After an upload TIMEOUT
that had sent every item the mission is read back first: MAVSDK never resends an item unasked,
so when only the final MISSION_ACK was lost the vehicle already holds the mission and a
download proves it (no second upload). A TIMEOUT before the last item was sent (the
transport's progress says so) is uploaded again at once: the vehicle cannot hold that mission,
and on a lossy link a read-back costs as much as an upload.

Comparison (:func:`compare_items`), profile "generic": seq, frame, command, autocontinue and
mission_type exactly; x / y (the wire's int32: lat/lon·1e7, or local metres·1e4) within
``xy_units`` (default 0: exactly the integers sent, which both firmwares store); z within ``z_m`` (1 mm); params within ``param_abs`` +
``param_rel``·|value| (float32 carriage), NaN only equal to NaN. ``current`` is not compared
(a vehicle reports its own active item). With ``ignore_home`` (ArduPilot) only the command of
seq 0 is compared: the vehicle overwrites home with its own position. Profiles "px4" and
"ardupilot" compare only what that firmware keeps (autopilot_readback).

The MAVSDK edge is :class:`MavsdkMissionTransport`; tests can pass any object with the
:class:`MissionTransport` methods.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import struct
import time
from dataclasses import dataclass, field
from typing import Any, Awaitable, Callable, Protocol, Sequence

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import ARDUPILOT, AutopilotProfile, profile_for
from arrt_mav.mavlink.autopilot_readback import GENERIC, PROFILES, compare_preserved, refused_params
from arrt_mav.mavlink.mission_protocol import LOCAL_FRAMES, MissionItemInt
from arrt_mav.mission import (
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT,
    MissionItem,
    MissionItemsError,
    validate_items,
)

log = logging.getLogger(__name__)

_DEG_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_TERRAIN_ALT})

#: MAVSDK MissionRawResult names that a retry can cure.
RETRYABLE_RESULTS = frozenset({"TIMEOUT", "BUSY", "PROTOCOL_ERROR", "TRANSFER_CANCELLED", "ERROR", "UNKNOWN", "NO_SYSTEM"})

#: MAVSDK's mapping of the vehicle's MISSION_ACK (used when the raw ACK was not observed).
MAVSDK_RESULT_TO_MISSION = {
    "TOO_MANY_MISSION_ITEMS": mavlink.MAV_MISSION_NO_SPACE,
    "DENIED": mavlink.MAV_MISSION_DENIED,
    "INVALID_SEQUENCE": mavlink.MAV_MISSION_INVALID_SEQUENCE,
    "INVALID_ARGUMENT": mavlink.MAV_MISSION_INVALID,
    "UNSUPPORTED": mavlink.MAV_MISSION_UNSUPPORTED,
    "PROTOCOL_ERROR": mavlink.MAV_MISSION_ERROR,
    "TRANSFER_CANCELLED": mavlink.MAV_MISSION_OPERATION_CANCELLED,
}


def mission_result_name(code: int | None) -> str:
    if code is None:
        return "unknown"
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"UNKNOWN({code})"


# ------------------------------------------------------------------ errors


class UploadError(Exception):
    """Base of the uploader's failures; `kind` names which step failed, `attempts` how many uploads ran."""

    kind = "upload"

    def __init__(self, message: str, attempts: int = 0) -> None:
        super().__init__(message)
        self.message = message
        self.attempts = attempts
        #: What was done about the vehicle's mission after the failure (None: nothing was sent).
        self.recovery: Recovery | None = None


class UploadPrecheckError(UploadError):
    """The items would be refused; nothing was sent. `seq` is the offending item (or None)."""

    kind = "precheck"

    def __init__(self, message: str, seq: int | None = None, too_many: bool = False) -> None:
        super().__init__(message, 0)
        self.seq = seq
        self.too_many = too_many


class UploadTimeoutError(UploadError):
    """The transfer did not complete within the deadline (or every attempt timed out)."""

    kind = "timeout"


class VehicleNackError(UploadError):
    """The vehicle refused the mission: `mission_result` is its MAV_MISSION_RESULT code."""

    kind = "nack"

    def __init__(self, message: str, mission_result: int | None, mavsdk_result: str, attempts: int = 0) -> None:
        super().__init__(message, attempts)
        self.mission_result = mission_result
        self.mavsdk_result = mavsdk_result


class TransferAbortedError(VehicleNackError):
    """The vehicle ended the transfer itself (MAV_MISSION_ERROR or OPERATION_CANCELLED) on every attempt."""

    kind = "aborted"


class ReadbackMismatchError(UploadError):
    """The mission read back differs from the one uploaded; `differences` says where."""

    kind = "mismatch"

    def __init__(self, message: str, differences: Sequence[str], attempts: int = 0) -> None:
        super().__init__(message, attempts)
        self.differences = tuple(differences)


class TransportError(Exception):
    """What a transport raises: MAVSDK's result name and, if seen, the vehicle's MISSION_ACK code."""

    def __init__(self, result: str, mission_result: int | None = None) -> None:
        super().__init__(result)
        self.result = result
        self.mission_result = mission_result


# ------------------------------------------------------------------ values


#: A mission item as MISSION_ITEM_INT carries it (x / y int32): the mock vehicle's value type,
#: whose target fields (0 here) are neither sent nor compared.
WireItem = MissionItemInt

#: The MISSION_ITEM_INT fields MAVSDK's MissionRaw item takes, in its order.
_RAW_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
               "x", "y", "z", "mission_type")


@dataclass(frozen=True)
class Tolerance:
    # int32 units (1e-7 deg or 1e-4 m): 0 = exactly the integers sent. PX4 (mavlink_mission.cpp,
    # MavlinkMissionManager::parse_mavlink_mission_item / format_mavlink_mission_item) keeps
    # x / y as int32 for global frames, ArduPilot (AP_Mission.cpp, mavlink_int_to_mission_cmd /
    # mission_cmd_to_mavlink_int) stores Location lat/lng as the int32 sent: both give them back.
    xy_units: int = 0
    z_m: float = 1e-3
    param_abs: float = 1e-5
    param_rel: float = 1e-6
    ignore_home: bool = False  # ArduPilot: seq 0 is home, rewritten by the vehicle
    #: "px4" | "ardupilot" | "generic": compare what that autopilot preserves. None: "generic",
    #: or "ardupilot" with ignore_home (what ignore_home alone always meant).
    autopilot: str | None = None

    def __post_init__(self) -> None:
        if self.autopilot is not None and self.autopilot not in PROFILES:
            raise ValueError(f"Tolerance.autopilot must be one of {PROFILES} or None, got {self.autopilot!r}")

    @classmethod
    def for_autopilot(cls, autopilot: AutopilotProfile | str, **changes: Any) -> "Tolerance":
        """The read-back check for `autopilot` (a profile, its name, or "generic")."""
        if autopilot == GENERIC:
            return cls(autopilot=GENERIC, **changes)
        profile = profile_for(autopilot)
        return cls(ignore_home=profile.home_at_seq0, autopilot=profile.name, **changes)

    @property
    def profile(self) -> str:
        if self.autopilot is not None:
            return self.autopilot
        return ARDUPILOT.name if self.ignore_home else GENERIC

    @property
    def home_at_seq0(self) -> bool:
        return self.profile != GENERIC and profile_for(self.profile).home_at_seq0


ON_FAILURE = ("restore", "clear", "none")


@dataclass(frozen=True)
class Recovery:
    """What the uploader did about the vehicle's mission after a failed upload or verify."""

    action: str  # "restored" | "cleared" | "failed"
    ok: bool  # the read-back proved it
    detail: str
    item_count: int = 0  # items restored

    @property
    def text(self) -> str:
        """One line for a STATUSTEXT (50 characters are what MAVLink carries)."""
        if self.action == "restored" and self.ok:
            return f"previous mission restored ({self.item_count} items)"
        if self.action == "cleared" and self.ok:
            return "mission cleared"
        return f"mission left unverified: {self.detail}"


@dataclass(frozen=True)
class UploadPolicy:
    deadline_s: float = 30.0  # for everything: all attempts, uploads and read-backs
    attempts: int = 3
    retry_delay_s: float = 0.2
    max_items: int = 500  # the vehicle's mission capacity as configured
    tolerance: Tolerance = field(default_factory=Tolerance)
    #: After a failed upload / verify: "restore" the mission downloaded before, "clear" it,
    #: or "none" (no backup download, nothing done: the bare transfer, for benchmarks).
    on_failure: str = "restore"
    #: Time for the restore or clear and its read-back (after `deadline_s` ran out, too).
    recovery_deadline_s: float = 10.0

    def __post_init__(self) -> None:
        if not (self.deadline_s > 0 and math.isfinite(self.deadline_s)):
            raise ValueError(f"deadline_s must be a positive number of seconds, got {self.deadline_s}")
        if self.attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {self.attempts}")
        if not self.retry_delay_s >= 0:
            raise ValueError(f"retry_delay_s must be >= 0 s, got {self.retry_delay_s}")
        if self.max_items < 1:
            raise ValueError(f"max_items must be >= 1, got {self.max_items}")
        if self.on_failure not in ON_FAILURE:
            raise ValueError(f"on_failure must be one of {ON_FAILURE}, got {self.on_failure!r}")
        if not (self.recovery_deadline_s > 0 and math.isfinite(self.recovery_deadline_s)):
            raise ValueError(f"recovery_deadline_s must be a positive number of seconds, got {self.recovery_deadline_s}")


@dataclass(frozen=True)
class UploadReport:
    item_count: int
    attempts: int
    upload_s: float  # time in uploads (all attempts)
    verify_s: float  # time in read-backs
    total_s: float
    recovered_by_readback: bool = False  # an upload timed out but the vehicle held the mission
    backup_s: float = 0.0  # time downloading the vehicle's mission before the upload (in total_s)


# ------------------------------------------------------------------ conversions


def _e7(v: float) -> int:
    return int(round(float(v) * 1e7))


def to_wire(item: MissionItem) -> WireItem:
    """MissionItem (mission.py's x / y encoding per frame) -> MISSION_ITEM_INT values."""
    if item.frame in _DEG_FRAMES:
        x, y = _e7(item.x), _e7(item.y)
    elif item.frame in LOCAL_FRAMES:
        x, y = int(round(float(item.x) * 1e4)), int(round(float(item.y) * 1e4))
    else:
        x, y = int(item.x), int(item.y)
    return WireItem(item.seq, item.frame, item.command, item.current, item.autocontinue,
                    float(item.param1), float(item.param2), float(item.param3), float(item.param4),
                    x, y, float(item.z), item.mission_type)


def from_wire(w: Any) -> MissionItem:
    """MISSION_ITEM_INT values (WireItem, MAVSDK MissionItem, ...) -> MissionItem."""
    frame = int(w.frame)
    if frame in _DEG_FRAMES:
        x, y = w.x / 1e7, w.y / 1e7
    elif frame in LOCAL_FRAMES:
        x, y = w.x / 1e4, w.y / 1e4
    else:
        x, y = int(w.x), int(w.y)
    return MissionItem(int(w.seq), frame, int(w.command), int(w.current), int(w.autocontinue),
                       float(w.param1), float(w.param2), float(w.param3), float(w.param4), x, y, float(w.z),
                       int(getattr(w, "mission_type", 0)))


def _wire(w: Any) -> WireItem:
    if isinstance(w, WireItem):
        return w  # target fields, if any, play no part in a comparison
    return WireItem(int(w.seq), int(w.frame), int(w.command), int(w.current), int(w.autocontinue),
                    float(w.param1), float(w.param2), float(w.param3), float(w.param4),
                    int(w.x), int(w.y), float(w.z), int(getattr(w, "mission_type", 0)))


# ------------------------------------------------------------------ checks


def precheck(items: Sequence[MissionItem], max_items: int, autopilot: str = GENERIC) -> list[WireItem]:
    """The wire items, or UploadPrecheckError saying what the vehicle (`autopilot` profile) would refuse."""
    if not items:
        raise UploadPrecheckError("empty mission; nothing to upload")
    if len(items) > max_items:
        raise UploadPrecheckError(f"{len(items)} items exceed the configured limit of {max_items}", too_many=True)
    try:
        validate_items(items, max_items)
    except MissionItemsError as exc:
        raise UploadPrecheckError(str(exc), exc.seq) from None
    currents = [i.seq for i in items if i.current]
    if len(currents) != 1:
        raise UploadPrecheckError(f"exactly one item must be current, found {len(currents)}; mark the first item to fly")
    wire = [to_wire(i) for i in items]
    for w in wire:
        for name in ("x", "y"):
            if not -(2**31) <= getattr(w, name) < 2**31:
                raise UploadPrecheckError(f"{name} = {getattr(w, name)} does not fit MISSION_ITEM_INT's int32", w.seq)
        refused = refused_params(autopilot, w)
        if refused:
            raise UploadPrecheckError(
                f"item {w.seq} (command {w.command}): {autopilot} refuses {', '.join(refused)}", w.seq)
    return wire


def _param_equal(a: float, b: float, tol: Tolerance) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol.param_abs + tol.param_rel * max(abs(a), abs(b))


_FLOAT32S = struct.Struct("<5f")


def _as_carried(w: Any) -> tuple:
    """The item's compared fields as MISSION_ITEM_INT carries them (NaN never equals: checked in full)."""
    try:
        floats = _FLOAT32S.unpack(_FLOAT32S.pack(w.param1, w.param2, w.param3, w.param4, w.z))
    except (OverflowError, struct.error):  # beyond float32: no exact match, the full check decides
        floats = (object(),)  # a fresh object equals nothing (math.nan would: tuples compare identity first)
    return (w.seq, w.frame, w.command, w.autocontinue, w.x, w.y, getattr(w, "mission_type", 0)) + floats


def compare_items(expected: Sequence[Any], actual: Sequence[Any], tol: Tolerance = Tolerance()) -> list[str]:
    """Differences between two wire-level item lists (empty = equal within `tol`)."""
    exp = [_wire(i) for i in expected]
    if len(exp) != len(actual):
        return [f"count: uploaded {len(exp)} items, vehicle holds {len(actual)}"]
    diffs: list[str] = []
    profile = tol.profile
    # An item read back exactly as the wire carried it (params and z as float32) matches under any
    # profile; only the others (the autopilot changed something) are converted and checked field by field.
    pairs = [(e, _wire(g)) for e, g in zip(exp, actual) if _as_carried(e) != _as_carried(g)]
    if profile != GENERIC:
        for e, g in pairs:
            diffs.extend(compare_preserved(profile, e, g, xy_units=tol.xy_units, z_m=tol.z_m,
                                           params=lambda a, b: _param_equal(a, b, tol), ignore_home=tol.ignore_home
                                           or tol.home_at_seq0))
        return diffs
    for e, g in pairs:
        where = f"item {e.seq}"
        for name in ("seq", "command", "mission_type"):
            if getattr(e, name) != getattr(g, name):
                diffs.append(f"{where}: {name} {getattr(e, name)} != {getattr(g, name)}")
        if tol.ignore_home and e.seq == 0:
            continue
        for name in ("frame", "autocontinue"):
            if getattr(e, name) != getattr(g, name):
                diffs.append(f"{where}: {name} {getattr(e, name)} != {getattr(g, name)}")
        for name in ("x", "y"):
            if abs(getattr(e, name) - getattr(g, name)) > tol.xy_units:
                diffs.append(f"{where}: {name} {getattr(e, name)} != {getattr(g, name)}")
        if not (math.isfinite(g.z) and abs(e.z - g.z) <= tol.z_m):
            diffs.append(f"{where}: z {e.z} != {g.z}")
        for n in (1, 2, 3, 4):
            a, b = getattr(e, f"param{n}"), getattr(g, f"param{n}")
            if not _param_equal(a, b, tol):
                diffs.append(f"{where}: param{n} {a} != {b}")
    return diffs


# ------------------------------------------------------------------ transport


ProgressFn = Callable[[float], None]  # fraction 0..1 of the upload


class MissionTransport(Protocol):
    async def upload(self, items: Sequence[WireItem], progress: ProgressFn | None = None) -> None:
        """Upload; raise TransportError on failure."""

    async def download(self) -> list[Any]:
        """Download the vehicle's mission (wire items); raise TransportError on failure."""

    async def cancel(self) -> None:
        """Stop a transfer still running (after a deadline)."""

    async def clear(self) -> None:
        """Clear the vehicle's mission (MISSION_CLEAR_ALL); raise TransportError on failure."""


class MavsdkMissionTransport:
    """MissionRaw of one MAVSDK autopilot System, with completion callbacks as futures.

    `mission_acks`, when given, is a callable returning the MISSION_ACK codes the vehicle sent
    to us since it was last called (the daemon observes them with MavlinkDirect); it names the
    vehicle's own refusal code in VehicleNackError.
    """

    def __init__(self, system: Any, mission_acks: Callable[[], list[int]] | None = None) -> None:
        from mavsdk.plugins.mission_raw import MissionRaw

        raw_system = getattr(system, "_system", system)  # the asyncio wrapper or the plain System
        self._plugin = MissionRaw(raw_system)
        self._mission_acks = mission_acks

    def close(self) -> None:
        self._plugin.destroy()

    def _nack_code(self) -> int | None:
        if self._mission_acks is None:
            return None
        codes = [c for c in self._mission_acks() if c != mavlink.MAV_MISSION_ACCEPTED]
        return codes[-1] if codes else None

    async def upload(self, items: Sequence[WireItem], progress: ProgressFn | None = None) -> None:
        from mavsdk.plugins.mission_raw import MissionItem as RawItem, MissionPlan, MissionRawResult

        if self._mission_acks is not None:
            self._mission_acks()  # forget older ACKs
        loop = asyncio.get_running_loop()
        done: asyncio.Future = loop.create_future()
        last_sent = len(items) / (len(items) + 1) - 1e-6  # MAVSDK's fraction once the last item left
        passed = [-1.0]  # the last fraction handed to the event loop (only MAVSDK's thread writes it)

        def on_result(result: Any, data: Any, _user: Any = None) -> None:
            if result == MissionRawResult.NEXT:
                if progress is not None and data is not None and math.isfinite(data.progress):
                    fraction = float(data.progress)
                    # Every 10 % and the last item: waking the loop per item of a long mission costs
                    # as much as the transfer's own work on loopback.
                    if fraction - passed[0] >= 0.1 or (fraction >= last_sent > passed[0]):
                        passed[0] = fraction
                        loop.call_soon_threadsafe(progress, fraction)
                return
            loop.call_soon_threadsafe(_resolve, done, result)

        plan = MissionPlan([RawItem(**{k: getattr(w, k) for k in _RAW_FIELDS}) for w in items])
        self._plugin.upload_mission_with_progress_async(plan, on_result)
        result = await done
        if result != MissionRawResult.SUCCESS:
            await asyncio.sleep(0.05)  # let the MISSION_ACK observer catch up
            raise TransportError(result.name, self._nack_code())

    async def download(self) -> list[Any]:
        return await self._download(self._plugin.download_mission_async)

    async def download_fence(self) -> list[Any]:
        """The vehicle's fence items (MAV_MISSION_TYPE_FENCE); raise TransportError on failure."""
        return await self._download(self._plugin.download_geofence_async)

    async def _download(self, start: Callable[[Callable], None]) -> list[Any]:
        from mavsdk.plugins.mission_raw import MissionRawResult

        loop = asyncio.get_running_loop()
        done: asyncio.Future = loop.create_future()

        def on_result(result: Any, data: Any, _user: Any = None) -> None:
            loop.call_soon_threadsafe(_resolve, done, (result, list(data)))

        start(on_result)
        result, items = await done
        if result != MissionRawResult.SUCCESS:
            raise TransportError(result.name)
        return items

    async def clear(self) -> None:
        from mavsdk.plugins.mission_raw import MissionRawResult

        loop = asyncio.get_running_loop()
        done: asyncio.Future = loop.create_future()

        def on_result(result: Any, _user: Any = None) -> None:
            loop.call_soon_threadsafe(_resolve, done, result)

        self._plugin.clear_mission_async(on_result)
        result = await done
        if result != MissionRawResult.SUCCESS:
            raise TransportError(result.name, self._nack_code())

    async def set_current(self, seq: int) -> None:
        """Make item `seq` the one the vehicle flies to (MAVSDK sends MISSION_SET_CURRENT and waits
        for the vehicle's MISSION_CURRENT); raise TransportError on failure."""
        from mavsdk.plugins.mission_raw import MissionRawResult

        loop = asyncio.get_running_loop()
        done: asyncio.Future = loop.create_future()

        def on_result(result: Any, _user: Any = None) -> None:
            loop.call_soon_threadsafe(_resolve, done, result)

        self._plugin.set_current_mission_item_async(int(seq), on_result)
        result = await done
        if result != MissionRawResult.SUCCESS:
            raise TransportError(result.name)

    async def cancel(self) -> None:
        for cancel in (self._plugin.cancel_mission_upload, self._plugin.cancel_mission_download):
            try:
                await asyncio.get_running_loop().run_in_executor(None, cancel)
            except Exception:  # nothing to cancel: MAVSDK raises
                pass


def _resolve(fut: asyncio.Future, value: Any) -> None:
    if not fut.done():
        fut.set_result(value)


# ------------------------------------------------------------------ the procedure


async def _bounded(aw: Awaitable[Any], deadline: float, clock: Callable[[], float]) -> Any:
    remaining = deadline - clock()
    if remaining <= 0:
        raise asyncio.TimeoutError
    return await asyncio.wait_for(aw, remaining)


async def upload_verified(
    transport: MissionTransport,
    items: Sequence[MissionItem],
    policy: UploadPolicy = UploadPolicy(),
    *,
    progress: ProgressFn | None = None,
    clock: Callable[[], float] = time.monotonic,
    backup: Sequence[Any] | None = None,
) -> UploadReport:
    """Pre-check, back up, upload, read back and compare `items`; raise an UploadError subclass on failure.

    `progress` gets the fraction done (0..1): the upload is 0..0.8, the read-back 0.8..1.
    A failure after anything was sent carries `recovery` (see the module docstring).
    `backup`: the vehicle's mission as the caller already downloaded it (e.g. with
    :func:`download_mission` while planning), so the uploader does not download it again.
    """
    profile = policy.tolerance.profile
    wire = precheck(items, policy.max_items, profile)
    t0 = clock()
    deadline = t0 + policy.deadline_s  # the backup counts against the one deadline too
    backup_error = ""
    if backup is not None:
        backup = [_wire(i) for i in backup]
    elif policy.on_failure == "restore":
        try:
            backup = [_wire(i) for i in await _bounded(transport.download(), deadline, clock)]
            backup_error = ""
        except (asyncio.TimeoutError, TransportError) as exc:
            if isinstance(exc, asyncio.TimeoutError):
                await transport.cancel()
            backup_error = f"previous mission unknown ({exc.result if isinstance(exc, TransportError) else 'timeout'})"
            log.warning("could not download the mission before the upload: %s", backup_error,
                        extra={"event": "backup_failed", "fields": {"error": backup_error}})
    try:
        backup_s = clock() - t0
        report = await _upload_and_verify(transport, wire, policy, progress, clock, t0, deadline)
        return dataclasses.replace(report, backup_s=backup_s)
    except UploadError as exc:
        if policy.on_failure != "none":
            exc.recovery = await _recover(transport, policy, backup, backup_error)
            log.warning("after the failed upload: %s", exc.recovery.text,
                        extra={"event": "mission_recovery", "fields": {
                            "action": exc.recovery.action, "ok": exc.recovery.ok, "detail": exc.recovery.detail}})
        raise


async def download_mission(transport: MissionTransport, timeout_s: float) -> list[WireItem]:
    """The vehicle's current mission (for `upload_verified(backup=...)`); TransportError / TimeoutError on failure."""
    try:
        return [_wire(i) for i in await asyncio.wait_for(transport.download(), timeout_s)]
    except asyncio.TimeoutError:
        await transport.cancel()
        raise


async def clear_verified(transport: MissionTransport, policy: UploadPolicy = UploadPolicy()) -> Recovery:
    """Clear the vehicle's mission and read it back empty, retried within ``policy.recovery_deadline_s``
    (as after a failed upload with on_failure "clear"); never raises."""
    return await _recover(transport, dataclasses.replace(policy, on_failure="clear"), None, "")


def from_raw_item(item: Any) -> WireItem:
    """A MAVSDK MissionRaw item (or anything with the MISSION_ITEM_INT fields) as a WireItem."""
    return _wire(item)


def _one_current(items: Sequence[WireItem]) -> list[WireItem]:
    """The downloaded items with exactly one current flag (MAVSDK's MissionRaw requires one)."""
    currents = [i.seq for i in items if i.current]
    first = currents[0] if currents else (1 if len(items) > 1 and items[0].seq == 0 and items[0].frame in (0, 5)
                                          and items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT else 0)
    return [dataclasses.replace(i, current=int(i.seq == first)) for i in items]


async def _recover(transport: MissionTransport, policy: UploadPolicy, backup: list[WireItem] | None,
                   backup_error: str) -> Recovery:
    """Restore `backup` (or clear), then read back to prove it; never raises. Each step is tried
    again until its share of ``recovery_deadline_s`` is spent (restore 2/3, clear the rest), so
    only a link that fails every transfer for that long leaves the mission unverified."""
    deadline = time.monotonic() + policy.recovery_deadline_s
    tol = policy.tolerance

    async def bounded(aw: Awaitable[Any], until: float = deadline) -> Any:
        return await asyncio.wait_for(aw, max(0.01, until - time.monotonic()))

    restore_error = ""
    if policy.on_failure == "restore" and backup:
        items = _one_current(backup)
        # Restore attempts until two thirds of the deadline (a lossy link fails whole transfers; each
        # try is a new chance), then the rest is for clearing.
        restore_until = time.monotonic() + 2.0 / 3.0 * policy.recovery_deadline_s
        tries = 0
        while True:
            tries += 1
            try:
                await bounded(transport.upload(items), restore_until)
                got = await bounded(transport.download(), restore_until)
                diffs = compare_items(items, got, tol)
                if not diffs:
                    return Recovery("restored", True, f"{len(items)} items restored and read back", len(items))
                restore_error = f"restored mission reads back different: {'; '.join(diffs[:2])}"
            except (asyncio.TimeoutError, TransportError) as exc:
                await transport.cancel()
                restore_error = (f"restore failed ({tries} tries): "
                                 f"{exc.result if isinstance(exc, TransportError) else 'timeout'}")
            if time.monotonic() + policy.retry_delay_s >= restore_until:
                break
            await asyncio.sleep(policy.retry_delay_s)
    clear_error = ""
    got = None
    while got is None:
        try:
            await bounded(transport.clear())
            got = [_wire(i) for i in await bounded(transport.download())]
        except (asyncio.TimeoutError, TransportError) as exc:
            await transport.cancel()
            clear_error = f"clear failed: {exc.result if isinstance(exc, TransportError) else 'timeout'}"
            if time.monotonic() + policy.retry_delay_s >= deadline:
                return Recovery("failed", False, "; ".join(filter(None, (backup_error, restore_error, clear_error))))
            await asyncio.sleep(policy.retry_delay_s)
    # ArduPilot reports its home at seq 0 even with no mission.
    leftover = [i for i in got if not (tol.home_at_seq0 and i.seq == 0)]
    detail = "; ".join(filter(None, (backup_error, restore_error)))
    if leftover:
        return Recovery("failed", False, "; ".join(filter(None, (detail, f"{len(got)} items still after clear"))))
    return Recovery("cleared", True, detail or "mission cleared and read back empty")


def _ended_by_vehicle(exc: TransportError, transfer: str, attempt: int) -> TransferAbortedError | None:
    """The error to report when the vehicle itself ended the `transfer` (ERROR / OPERATION_CANCELLED), else None."""
    code = exc.mission_result if exc.mission_result is not None else MAVSDK_RESULT_TO_MISSION.get(exc.result)
    if code not in (mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_OPERATION_CANCELLED):
        return None
    return TransferAbortedError(f"vehicle ended the {transfer}: {mission_result_name(code)} ({code}); MAVSDK {exc.result}",
                                code, exc.result, attempt)


async def _upload_and_verify(
    transport: MissionTransport,
    wire: list[WireItem],
    policy: UploadPolicy,
    progress: ProgressFn | None,
    clock: Callable[[], float],
    t0: float,
    deadline: float,
) -> UploadReport:
    upload_s = verify_s = 0.0
    last: UploadError | None = None
    attempt = 0

    def report(recovered: bool = False) -> UploadReport:
        return UploadReport(len(wire), attempt, upload_s, verify_s, clock() - t0, recovered)

    sent = -1.0  # the transport's highest progress this attempt (-1: it reports none)

    def up_progress(fraction: float) -> None:
        nonlocal sent
        fraction = max(0.0, min(1.0, fraction))
        sent = max(sent, fraction)
        if progress is not None:
            progress(0.8 * fraction)

    def never_sent_last() -> bool:
        """The attempt stopped before the last item left: the vehicle cannot hold this mission, so a
        read-back would only spend the deadline. MAVSDK reports k/(n+1) after sending item k and 1
        on the final ACK; a transport that reports nothing is read back."""
        return 0.0 <= sent < len(wire) / (len(wire) + 1) - 1e-6

    async def read_back() -> list[str] | None:
        """Differences, or None when the download itself failed (recorded in `last`)."""
        nonlocal verify_s, last
        t = clock()
        try:
            got = await _bounded(transport.download(), deadline, clock)
        except asyncio.TimeoutError:
            await transport.cancel()
            last = UploadTimeoutError("read-back did not complete within the deadline", attempt)
            return None
        except TransportError as exc:
            last = _ended_by_vehicle(exc, "read-back", attempt) or UploadTimeoutError(f"read-back failed: {exc.result}", attempt)
            return None
        finally:
            verify_s += clock() - t
        return compare_items(wire, got, policy.tolerance)

    while attempt < policy.attempts and clock() < deadline:
        if attempt and policy.retry_delay_s:
            await asyncio.sleep(min(policy.retry_delay_s, max(0.0, deadline - clock())))
            if clock() >= deadline:
                break
        attempt += 1
        t = clock()
        timed_out = False
        sent = -1.0
        try:
            await _bounded(transport.upload(wire, up_progress), deadline, clock)
        except asyncio.TimeoutError:
            await transport.cancel()
            upload_s += clock() - t
            last = UploadTimeoutError(f"upload of {len(wire)} items did not complete within {policy.deadline_s:g} s", attempt)
            break
        except TransportError as exc:
            upload_s += clock() - t
            code = exc.mission_result if exc.mission_result is not None else MAVSDK_RESULT_TO_MISSION.get(exc.result)
            if exc.result not in RETRYABLE_RESULTS:
                raise VehicleNackError(
                    f"vehicle refused the mission: {mission_result_name(code)} ({code}); MAVSDK {exc.result}",
                    code, exc.result, attempt) from None
            log.info("upload attempt %d failed: %s", attempt, exc.result,
                     extra={"event": "upload_retry", "fields": {"attempt": attempt, "mavsdk_result": exc.result}})
            if exc.result == "TIMEOUT":
                last = UploadTimeoutError(f"upload timed out (MAVSDK TIMEOUT) after {attempt} attempt(s)", attempt)
                if never_sent_last():
                    log.info("upload attempt %d stopped at %.0f %% of the items: uploading again, no read-back",
                             attempt, 100 * sent, extra={"event": "upload_incomplete",
                                                         "fields": {"attempt": attempt, "progress": round(sent, 3)}})
                    continue
                timed_out = True
            else:
                # The vehicle said so itself: not a timeout (retried, as a stalled lossy link ends this way).
                last = _ended_by_vehicle(exc, "upload", attempt) or UploadTimeoutError(
                    f"upload failed: MAVSDK {exc.result}, vehicle {mission_result_name(code)}", attempt)
                continue
        else:
            upload_s += clock() - t
        up_progress(1.0)
        upload_error = last if timed_out else None
        diffs = None
        for _ in range(policy.attempts):  # a lost download is read again, not uploaded again
            diffs = await read_back()
            if diffs is not None or clock() >= deadline:
                break
        if diffs is None and upload_error is not None:
            last = upload_error  # the upload's own failure says more than the read-back's
        if diffs == []:
            if progress is not None:
                progress(1.0)
            return report(recovered=timed_out)
        if diffs:
            log.warning("read-back after upload %d differs: %s", attempt, "; ".join(diffs[:3]),
                        extra={"event": "readback_mismatch", "fields": {"attempt": attempt, "differences": diffs[:5]}})
        if diffs is not None and not timed_out:
            last = ReadbackMismatchError(
                f"read-back differs from the upload in {len(diffs)} place(s): {'; '.join(diffs[:3])}", diffs, attempt)
    if last is None:
        last = UploadTimeoutError(f"no attempt completed within {policy.deadline_s:g} s", attempt)
    last.attempts = attempt
    raise last


__all__ = [
    "ON_FAILURE", "MavsdkMissionTransport", "MissionTransport", "ReadbackMismatchError", "Recovery", "Tolerance",
    "TransferAbortedError", "TransportError", "UploadError",
    "UploadPolicy", "UploadPrecheckError", "UploadReport", "UploadTimeoutError", "VehicleNackError", "WireItem",
    "clear_verified", "compare_items", "from_raw_item", "download_mission", "from_wire", "precheck", "to_wire", "upload_verified",
]
