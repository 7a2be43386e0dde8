"""The daemon's request protocol (DESIGN.md §2) as a sans-IO state machine.

:class:`RequestServer` is fed decoded MAVLink messages (pymavlink message objects, or
anything with ``get_type()`` and the fields as attributes) together with a clock value
``now_s``, plus what the I/O edge knows of the vehicle (:meth:`on_vehicle`,
:meth:`on_vehicle_link`) and of the planning job it runs (:meth:`on_job_progress`,
:meth:`on_job_done`). It returns actions: :class:`Send` (a pymavlink message to transmit
from our component, 195 by default), :class:`StartJob` (plan + upload + verify a request), :class:`CancelJob`
and :class:`Log` (a structured log record). It never reads a clock nor does I/O, so tests
drive it with scripted messages and a fake clock; :mod:`arrt_mav.mavlink.daemon` wraps it.

Requests
--------
* ``COMMAND_INT`` addressed to (vehicle sysid, our component: 195 MAV_COMP_ID_PATHPLANNER by
  default, 191 configurable), command ``MAV_CMD_NAV_PATHPLANNING`` (81: goal in x / y / z =
  params 5-7, param2 1 or 2 = plan, 3 = plan and replace a mission being flown, 0 = disable:
  refused; param3 = request id, 0 if unset) or ``MAV_CMD_USER_1`` (31010: param1 = request id,
  param2 = 1 replaces a mission being flown). The goal in frame 3 or 6 (GLOBAL_RELATIVE_ALT[_INT]:
  x = lat·1e7, y = lon·1e7, z = m above home; 6 is superseded by 3 since 2024-03), 0 (GLOBAL:
  z = m AMSL) or 1 (LOCAL_NED about the map origin: x = north·1e4, y = east·1e4, z = down m).
  Replies carry the request's command.
* A mission of sparse waypoints uploaded to our component (the vehicle side of the mission
  protocol is :class:`~arrt_mav.mavlink.mission_protocol.MissionProtocol`). Items are
  ``MAV_CMD_NAV_WAYPOINT`` in frames 3, 6, 0 or 1; ``NAV_TAKEOFF``,
  ``NAV_LAND`` and ``NAV_RETURN_TO_LAUNCH`` are accepted and skipped (the daemon adds its own
  takeoff and end action). Invalid items make the final ``MISSION_ACK`` carry an error instead
  of ACCEPTED; the result of planning is then reported like a command's, by ``COMMAND_ACK``
  with ``command = 31010`` sent to the uploader.

Replies: ``COMMAND_ACK`` IN_PROGRESS with a progress percentage (on every change and at least
every ``progress_interval_s``), then one final ACCEPTED / FAILED / DENIED /
TEMPORARILY_REJECTED with ``result_param2`` = a :class:`Reason`; a ``STATUSTEXT`` says the
same in words. One request is handled at a time; another one meanwhile is refused with
``BUSY``. A request repeated with the same id by the same sender (a retransmission) gets
IN_PROGRESS while it runs and the same final reply for ``replay_window_s`` after.

States: the server's one job slot is a named :class:`ServerState` (IDLE, RUNNING, STOPPED) that moves
only along :data:`SERVER_TRANSITIONS` (start, done, shutdown); the running request's data lives only
in RUNNING. A request's final reply is kept for the replay window, then forgotten. The planner's
warm-up (``warming_up``, a note the daemon sets) and the vehicle link are conditions checked before a
start, not states of the slot: a worker restarting warms up again whatever the slot holds. The sparse
mission upload runs the mission protocol's own transfer states
(:class:`~arrt_mav.mavlink.mission_protocol.TransferState`).

Only messages addressed to our component or broadcast are looked at. A planning command
that is broadcast (target system 0, or component 0 of this system) is refused with
``WRONG_TARGET``, so the sender learns where to send it; messages addressed to other
components (the autopilot) or to other systems (another vehicle's companion) are left alone.
A repeat counts as a retransmission only when it is the same request (same sender, id, frame
and goal); a new goal under an old id is a new request. A request from the vehicle's own
system id, or from one outside ``allowed_system_ids``, is refused with ``SENDER_NOT_ALLOWED``
(with the reason in words, never silence).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Literal

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.frames import geodetic_to_enu, ned_to_enu
from arrt_mav.home_placement import HomeImplausible, HomePlacement, pad_under, place_home
from arrt_mav.mavlink.flight_mode import FlightMode
from arrt_mav.mavlink.reply_limits import ReplyLimiter
from arrt_mav.mavlink.mission_protocol import MISSION, MissionItemInt, MissionProtocol, MissionProtocolConfig
from arrt_mav.vehicle_fence import PRISM_PREFIX, is_fence_prism
from arrt_mav.world import Mission, Origin, World

MAV_CMD_USER_1 = mavlink.MAV_CMD_USER_1  # 31010, the first release's request (param1 = request id)
#: The standard one: "Control autonomous path planning on the MAV", goal in params 5-7 (x, y, z);
#: param2 0 disable / 1 enable / 2 enable and reset the map / 3 enable and reset the planned route.
MAV_CMD_NAV_PATHPLANNING = mavlink.MAV_CMD_NAV_PATHPLANNING  # 81
PLANNING_COMMANDS = frozenset({MAV_CMD_USER_1, MAV_CMD_NAV_PATHPLANNING})
#: MAV_COMP_ID_PATHPLANNER ("finds an optimal path between points"), MAVSDK's companion default.
COMPANION_COMPONENT_ID = mavlink.MAV_COMP_ID_PATHPLANNER  # 195
LEGACY_COMPONENT_ID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191, the first release's (configurable)
STATUSTEXT_CHUNK = 50  # characters of text in one STATUSTEXT
# Finals remembered for replay_window_s (retransmissions get them again); bounded, so a flood of
# distinct request ids (any sender may send them) cannot grow memory or the per-tick pruning.
MAX_REMEMBERED_FINALS = 256


class Reason(IntEnum):
    """Reason codes sent in ``COMMAND_ACK.result_param2`` (documented in docs/daemon.md)."""

    OK = 0
    BUSY = 1  # another request is being planned or uploaded
    UNSUPPORTED_FRAME = 2  # goal frame is not 3, 6, 0 or 1; COMMAND_LONG
    INVALID_VALUE = 3  # NaN / infinite / out-of-range number, or goal = current position
    OUT_OF_BOUNDS = 4  # goal outside the map bounds
    GOAL_IN_OBSTACLE = 5  # goal inside an obstacle (with the clearance)
    START_INVALID = 6  # the vehicle is outside the map or in an obstacle, or its home cannot be placed in the map
    NO_POSITION = 7  # no recent vehicle position yet
    NO_PATH = 8  # the planner found no collision-free path
    UPLOAD_FAILED = 9  # the vehicle refused the upload (MISSION_ACK error)
    UPLOAD_TIMEOUT = 10  # the vehicle did not complete the transfer within the deadline
    VERIFY_MISMATCH = 11  # the mission read back differs from the one uploaded
    WRONG_TARGET = 12  # request broadcast or addressed to another system id
    TOO_MANY_ITEMS = 13  # the mission would exceed the configured item limit
    INTERNAL_ERROR = 14  # planner crashed or produced an unsafe path
    NO_VEHICLE = 15  # the autopilot link is down
    SHUTTING_DOWN = 16  # the daemon is stopping
    UNSUPPORTED_COMMAND = 17  # a sparse mission item that is not a waypoint
    EMPTY_MISSION = 18  # a sparse mission without any waypoint
    MISSION_RUNNING = 19  # the vehicle is flying a mission; replacing it needs param2 = 1 (see replace_in_flight)
    SENDER_NOT_ALLOWED = 20  # the sender's system id is the vehicle's own, or not in allowed_gcs_system_ids
    WARMING_UP = 21  # the planner is still being loaded and compiled (before READY=1); retry in a few seconds
    GOAL_OUTSIDE_FENCE = 22  # goal outside the vehicle's own fence: in an exclusion zone or outside the inclusion zones
    FENCE_UNKNOWN = 23  # the vehicle's fence could not be downloaded, or cannot be read (each bad zone named)


#: MAV_RESULT of the final COMMAND_ACK for each reason.
REASON_RESULT: dict[Reason, int] = {
    Reason.OK: mavlink.MAV_RESULT_ACCEPTED,
    Reason.BUSY: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Reason.UNSUPPORTED_FRAME: mavlink.MAV_RESULT_DENIED,
    Reason.INVALID_VALUE: mavlink.MAV_RESULT_DENIED,
    Reason.OUT_OF_BOUNDS: mavlink.MAV_RESULT_DENIED,
    Reason.GOAL_IN_OBSTACLE: mavlink.MAV_RESULT_DENIED,
    Reason.START_INVALID: mavlink.MAV_RESULT_DENIED,
    Reason.NO_POSITION: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Reason.NO_PATH: mavlink.MAV_RESULT_FAILED,
    Reason.UPLOAD_FAILED: mavlink.MAV_RESULT_FAILED,
    Reason.UPLOAD_TIMEOUT: mavlink.MAV_RESULT_FAILED,
    Reason.VERIFY_MISMATCH: mavlink.MAV_RESULT_FAILED,
    Reason.WRONG_TARGET: mavlink.MAV_RESULT_DENIED,
    Reason.TOO_MANY_ITEMS: mavlink.MAV_RESULT_DENIED,
    Reason.INTERNAL_ERROR: mavlink.MAV_RESULT_FAILED,
    Reason.NO_VEHICLE: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Reason.SHUTTING_DOWN: mavlink.MAV_RESULT_FAILED,
    Reason.UNSUPPORTED_COMMAND: mavlink.MAV_RESULT_DENIED,
    Reason.EMPTY_MISSION: mavlink.MAV_RESULT_DENIED,
    Reason.MISSION_RUNNING: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Reason.SENDER_NOT_ALLOWED: mavlink.MAV_RESULT_DENIED,
    Reason.WARMING_UP: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Reason.GOAL_OUTSIDE_FENCE: mavlink.MAV_RESULT_DENIED,
    Reason.FENCE_UNKNOWN: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
}

#: MAV_MISSION_RESULT put in the final MISSION_ACK of a sparse upload that is refused.
REASON_MISSION_RESULT: dict[Reason, int] = {
    Reason.BUSY: mavlink.MAV_MISSION_DENIED,
    Reason.UNSUPPORTED_FRAME: mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    Reason.INVALID_VALUE: mavlink.MAV_MISSION_INVALID,
    Reason.OUT_OF_BOUNDS: mavlink.MAV_MISSION_INVALID,
    Reason.GOAL_IN_OBSTACLE: mavlink.MAV_MISSION_DENIED,
    Reason.START_INVALID: mavlink.MAV_MISSION_DENIED,
    Reason.NO_POSITION: mavlink.MAV_MISSION_DENIED,
    Reason.NO_VEHICLE: mavlink.MAV_MISSION_DENIED,
    Reason.UNSUPPORTED_COMMAND: mavlink.MAV_MISSION_UNSUPPORTED,
    Reason.EMPTY_MISSION: mavlink.MAV_MISSION_INVALID,
    Reason.SHUTTING_DOWN: mavlink.MAV_MISSION_DENIED,
    Reason.MISSION_RUNNING: mavlink.MAV_MISSION_DENIED,
    Reason.SENDER_NOT_ALLOWED: mavlink.MAV_MISSION_DENIED,
    Reason.WARMING_UP: mavlink.MAV_MISSION_DENIED,
    Reason.GOAL_OUTSIDE_FENCE: mavlink.MAV_MISSION_DENIED,
    Reason.FENCE_UNKNOWN: mavlink.MAV_MISSION_DENIED,
}

RESULT_NAMES = {v: e.name for v, e in mavlink.enums["MAV_RESULT"].items()}

#: Outcomes that say something about the moment, not the request: the vehicle, the link or the
#: daemon may be ready a second later. They are never replayed (a retransmission is tried afresh);
#: only final outcomes, which the same request and map would give again, are remembered.
TRANSIENT_REASONS = frozenset({
    Reason.BUSY, Reason.NO_VEHICLE, Reason.NO_POSITION, Reason.MISSION_RUNNING, Reason.SHUTTING_DOWN,
    Reason.START_INVALID, Reason.UPLOAD_FAILED, Reason.UPLOAD_TIMEOUT, Reason.VERIFY_MISMATCH,
    Reason.INTERNAL_ERROR, Reason.WARMING_UP, Reason.FENCE_UNKNOWN, Reason.GOAL_OUTSIDE_FENCE,
})

_GLOBAL_REL_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
_SKIPPED_MISSION_COMMANDS = (
    mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
)


class RequestRefused(Exception):
    """A request fails validation: the reason code and what to fix."""

    def __init__(self, reason: Reason, text: str) -> None:
        super().__init__(text)
        self.reason = reason
        self.text = text


# ------------------------------------------------------------------ values in and out


@dataclass(frozen=True)
class RequestConfig:
    """Settings of :class:`RequestServer`. Times in seconds of the caller's clock."""

    system_id: int = 1  # the vehicle's system id, which the daemon shares
    component_id: int = COMPANION_COMPONENT_ID
    progress_interval_s: float = 1.0  # IN_PROGRESS is repeated at least this often
    replay_window_s: float = 60.0  # a finished request sent again this soon gets its final replayed, not run again
    allowed_system_ids: frozenset[int] | None = None  # senders whose requests are served; None = any but ours
    max_position_age_s: float = 3.0  # an older vehicle position counts as none
    # Landed: how far the AMSL-based height (home altitude - origin's + relative altitude) may be
    # from a surface under the vehicle (GPS altitude error); see arrt_mav.home_placement.
    home_alt_tolerance_m: float = 10.0
    max_home_offset_m: float = 1000.0  # a home further than this above or below the origin is implausible
    # A mission is being flown (PX4 AUTO.MISSION, ArduPilot AUTO): "on_request" = replace it only
    # when the request's param2 is 1; "never"; "always" (also for sparse missions, which carry no param2).
    replace_in_flight: str = "on_request"
    on_ground_alt_m: float = 0.5  # below this relative altitude (without a landed state) = on the ground
    start_snap_m: float = 1.0  # a vehicle this close outside the map is moved onto its boundary
    goal_snap_m: float = 0.05  # a goal this close outside the map (1e-7 deg rounding) is moved onto it
    min_leg_m: float = 0.05  # a goal this close to the vehicle is refused (nothing to plan)
    max_sparse_items: int = 64  # most items a sparse mission uploaded to our component may hold
    mission_rerequest_interval_s: float = 0.35
    mission_transfer_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("system_id", "component_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise ValueError(f"{name} must be in 1..255, got {getattr(self, name)}")
        for name in ("progress_interval_s", "replay_window_s", "max_position_age_s", "home_alt_tolerance_m"):
            value = getattr(self, name)
            unit = "metres" if name.endswith("_m") else "seconds"
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a positive number of {unit}, got {value}")
        if self.max_sparse_items < 1:
            raise ValueError(f"max_sparse_items must be >= 1, got {self.max_sparse_items}")
        if self.allowed_system_ids is not None and self.system_id in self.allowed_system_ids:
            raise ValueError(f"allowed_system_ids must not hold the vehicle's own system id {self.system_id}")
        if self.replace_in_flight not in ("on_request", "never", "always"):
            raise ValueError(f"replace_in_flight must be on_request, never or always, got {self.replace_in_flight!r}")


@dataclass(frozen=True)
class VehicleState:
    """The vehicle's position as last reported (GLOBAL_POSITION_INT) and whether it is landed."""

    lat_deg: float
    lon_deg: float
    alt_rel_m: float  # above home
    time_s: float  # caller's clock when received
    on_ground: bool | None = None  # from EXTENDED_SYS_STATE; None = unknown (use the altitude)
    home_alt_amsl_m: float | None = None  # from HOME_POSITION; None = not reported (taken to be the origin's)


RequestKind = Literal["command", "mission", "uploaded"]  # "uploaded": a GCS's mission to the autopilot


@dataclass(frozen=True)
class PlanJob:
    """A validated request, for the I/O edge to plan, upload and verify."""

    job_id: int
    kind: RequestKind
    requester: tuple[int, int]  # (system id, component id) to reply to
    request_id: int
    start_m: tuple[float, float, float]  # map frame
    goals_m: tuple[tuple[float, float, float], ...]  # map frame, one leg to each in turn
    takeoff: bool  # the vehicle is on the ground: the mission starts with a takeoff
    received_s: float
    home_z_m: float = 0.0  # map z of the vehicle's home: item altitudes are map z - home_z_m
    replaces_flown_mission: bool = False  # a mission is being flown: start it at the new route (MISSION_SET_CURRENT)
    command: int = MAV_CMD_USER_1  # what the request was (COMMAND_ACK.command of the replies)
    #: A mission a GCS uploaded to the autopilot (plan_uploaded_missions): after any failure the
    #: autopilot's mission is cleared, never restored (it is the unchecked drawn one).
    clear_on_failure: bool = False


@dataclass(frozen=True)
class JobOutcome:
    reason: Reason
    text: str = ""
    item_count: int = 0

    @property
    def ok(self) -> bool:
        return self.reason == Reason.OK


@dataclass(frozen=True)
class Send:
    message: Any  # pymavlink MAVLink_*_message, addressed through its target fields


@dataclass(frozen=True)
class StartJob:
    job: PlanJob


@dataclass(frozen=True)
class CancelJob:
    job_id: int


@dataclass(frozen=True)
class ClearMission:
    """Clear the autopilot's mission and read it back empty (a refused uploaded mission)."""

    why: str


@dataclass(frozen=True)
class Log:
    level: str  # debug | info | warning | error
    event: str
    fields: dict = field(default_factory=dict)


Action = Send | StartJob | CancelJob | ClearMission | Log


def statustext(severity: int, text: str, chunk_id: int = 0) -> list[Any]:
    """STATUSTEXT messages for `text`, chunked per MAVLink 2 (id != 0 and chunk_seq) when long."""
    data = text.encode("utf-8", "replace")
    if len(data) <= STATUSTEXT_CHUNK:
        return [mavlink.MAVLink_statustext_message(severity, data, 0, 0)]
    chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")  # a full last chunk needs an empty (NUL) one to end it
    cid = chunk_id % 65535 + 1
    return [mavlink.MAVLink_statustext_message(severity, c, cid, i) for i, c in enumerate(chunks)]


def command_ack(target: tuple[int, int], result: int, progress: int = 0, reason: int = 0,
                command: int = MAV_CMD_USER_1) -> Any:
    return mavlink.MAVLink_command_ack_message(command, result, progress, int(reason), target[0], target[1])


# ------------------------------------------------------------------ goal conversion


def goal_to_map(frame: int, x: int | float, y: int | float, z: float, origin: Origin, *, int_xy: bool = True) -> np.ndarray:
    """A goal as MAVLink carries it -> map ENU metres; raises RequestRefused on a bad value or frame.

    Frames: 3 / 6 (global, altitude relative to home = the origin; x/y = degrees·1e7 when
    `int_xy`, else degrees; 6 is superseded by 3 since 2024-03, both are taken), 0 (global,
    altitude AMSL) and 1 (LOCAL_NED about the origin; x/y = metres·1e4 when `int_xy`, else
    metres; z = down).
    """
    for name, value in (("x", x), ("y", y), ("z", z)):
        if not math.isfinite(float(value)):
            raise RequestRefused(Reason.INVALID_VALUE, f"goal {name} is {value}; send a finite number")
    if frame in _GLOBAL_REL_FRAMES or frame == mavlink.MAV_FRAME_GLOBAL:
        scale = 1e-7 if int_xy else 1.0
        lat, lon = float(x) * scale, float(y) * scale
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise RequestRefused(Reason.INVALID_VALUE, f"goal lat/lon {lat:.7f}/{lon:.7f} out of range")
        alt_rel_m = float(z) - (origin.alt_amsl_m if frame == mavlink.MAV_FRAME_GLOBAL else 0.0)
        return np.asarray(geodetic_to_enu(lat, lon, alt_rel_m, origin), dtype=float).reshape(3)
    if frame == mavlink.MAV_FRAME_LOCAL_NED:
        scale = 1e-4 if int_xy else 1.0
        return np.asarray(ned_to_enu(np.array([float(x) * scale, float(y) * scale, float(z)])), dtype=float).reshape(3)
    raise RequestRefused(Reason.UNSUPPORTED_FRAME,
                         f"frame {frame} unsupported; use 3 or 6 (GLOBAL_RELATIVE_ALT[_INT]), 0 (GLOBAL, AMSL) "
                         f"or 1 (LOCAL_NED)")


def check_goal(world: World, goal_m: np.ndarray, label: str = "goal", snap_m: float = 0.0) -> np.ndarray:
    """The goal, moved onto the map if within `snap_m` outside it; RequestRefused if outside or in a box."""
    snapped = world.clamp(np.asarray(goal_m, dtype=float))
    if float(np.max(np.abs(snapped - goal_m))) <= snap_m:
        goal_m = snapped
    if not world.in_bounds(goal_m):
        raise RequestRefused(
            Reason.OUT_OF_BOUNDS,
            f"{label} {format_point(goal_m)} outside map {format_point(world.bounds_min_m)}..{format_point(world.bounds_max_m)}",
        )
    hits = world.boxes_containing(goal_m)
    fenced = [h for h in hits if is_fence_prism(h)]
    if fenced:  # a prism of the vehicle's own fence (arrt_mav.vehicle_fence), with the clearance
        raise RequestRefused(Reason.GOAL_OUTSIDE_FENCE, f"{label} {format_point(goal_m)} is outside the vehicle's "
                             f"fence ({fenced[0].name[len(PRISM_PREFIX):]}, with the {world.clearance_m:g} m clearance)")
    if hits:
        raise RequestRefused(Reason.GOAL_IN_OBSTACLE, f"{label} {format_point(goal_m)} is inside obstacle {hits[0].name}")
    return goal_m


def format_point(p: Any) -> str:
    """A point as "(x, y, z)" to 0.1 m, for texts."""
    return "(" + ", ".join(f"{float(v):.1f}" for v in np.asarray(p, dtype=float).reshape(-1)) + ")"


# ------------------------------------------------------------------ the state machine


class ServerState(enum.Enum):
    """Where the server's one job slot stands."""

    IDLE = "idle"  # requests are taken (when the planner is warm and the vehicle heard)
    RUNNING = "running"  # one request is planned / uploaded; others get BUSY, its repeats IN_PROGRESS
    STOPPED = "stopped"  # shutdown: everything gets SHUTTING_DOWN


class ServerStateError(RuntimeError):
    """A transition SERVER_TRANSITIONS does not allow: a bug in this module, never a sender's doing."""


#: (state, event) -> next state; any other pair is a ServerStateError.
SERVER_TRANSITIONS: dict[tuple[ServerState, str], ServerState] = {
    (ServerState.IDLE, "start"): ServerState.RUNNING,  # a request passed every check: StartJob
    (ServerState.RUNNING, "done"): ServerState.IDLE,  # its job's outcome: the final reply
    (ServerState.IDLE, "shutdown"): ServerState.STOPPED,
    (ServerState.RUNNING, "shutdown"): ServerState.STOPPED,  # the job is cancelled, its requester told
    (ServerState.STOPPED, "shutdown"): ServerState.STOPPED,
}


@dataclass
class _Running:
    job: PlanJob
    fingerprint: tuple | None = None  # what the request said (see _fingerprint)
    progress: int = 0
    last_progress_sent_s: float = -math.inf
    note: str = ""


@dataclass(frozen=True)
class _Final:
    reason: Reason
    text: str
    time_s: float
    fingerprint: tuple | None = None


def _fingerprint(msg: Any, kind: str) -> tuple:
    """Everything a command says (command, frame, every param, the goal), to tell a retransmission
    from a new request under an old id: the same id with param2 = 1 (replace the flown mission) is
    another request. repr() so that a NaN param equals itself."""
    return (kind, *((name, repr(getattr(msg, name))) for name in msg.get_fieldnames()))


class RequestServer:
    """The request protocol of the planner component (see the module docstring). One caller at a time."""

    def __init__(self, mission: Mission, config: RequestConfig | None = None) -> None:
        self._config = config or RequestConfig()
        self._mission = mission
        cfg = self._config
        self._sparse = MissionProtocol(
            MissionProtocolConfig(
                system_id=cfg.system_id,
                component_id=cfg.component_id,
                capacity=cfg.max_sparse_items,
                rerequest_interval_s=cfg.mission_rerequest_interval_s,
                transfer_timeout_s=cfg.mission_transfer_timeout_s,
                supported_mission_types=frozenset({MISSION}),
            )
        )
        self._sparse_verdict: dict[tuple[int, int], int] = {}  # partner -> final MISSION_ACK type
        self._vehicle: VehicleState | None = None
        self._flight_mode: FlightMode | None = None  # from the autopilot's HEARTBEAT; None = not known
        self._link_up = False
        #: The job slot's state (SERVER_TRANSITIONS); `_running` is held only while RUNNING.
        self.state = ServerState.IDLE
        self._running: _Running | None = None
        self._finals: dict[tuple[int, int, int], _Final] = {}  # (sys, comp, request id)
        self._next_job_id = 1
        self._text_id = 0
        self._limiter = ReplyLimiter()
        #: While the planner warms up: what it is doing, in words (the daemon sets it; None = warm).
        self.warming_up: str | None = None

    # ---------------------------------------------------------------- state

    @property
    def config(self) -> RequestConfig:
        return self._config

    @property
    def mission(self) -> Mission:
        return self._mission

    @property
    def replies_not_sent(self) -> int:
        """Refusal replies left out because their sender (or all senders) was over the limit."""
        return self._limiter.suppressed_total

    @property
    def busy(self) -> bool:
        return self.state is ServerState.RUNNING

    def _move(self, event: str, run: _Running | None = None) -> None:
        """Take a transition of SERVER_TRANSITIONS; `run` is the job RUNNING holds."""
        try:
            self.state = SERVER_TRANSITIONS[(self.state, event)]
        except KeyError:
            raise ServerStateError(f"no transition from {self.state.value} on {event!r}") from None
        self._running = run if self.state is ServerState.RUNNING else None

    @property
    def current_job(self) -> PlanJob | None:
        return self._running.job if self._running else None

    def sparse_items(self) -> tuple[MissionItemInt, ...]:
        """The sparse mission last accepted from a GCS (what a download from our component returns)."""
        return self._sparse.stored_items(MISSION)

    def set_mission(self, mission: Mission) -> list[Action]:
        """Use another map for the next requests (SIGHUP); a running job keeps its own."""
        self._mission = mission
        return [Log("info", "map_reloaded", {"map": mission.name, "source": mission.source})]

    # --------------------------------------------------------------- inputs

    def on_vehicle(self, state: VehicleState) -> None:
        self._vehicle = state

    def on_flight_mode(self, mode: FlightMode) -> list[Action]:
        """The armed state and mode the autopilot's HEARTBEAT reports (decoded per autopilot)."""
        before, self._flight_mode = self._flight_mode, mode
        if before is not None and (before.armed, before.name) == (mode.armed, mode.name):
            return []
        return [Log("info", "flight_mode", {"armed": mode.armed, "mode": mode.name,
                                            "executing_mission": mode.executing_mission})]

    def on_vehicle_link(self, connected: bool, now_s: float) -> list[Action]:
        changed = connected != self._link_up
        self._link_up = connected
        if not changed:
            return []
        return [Log("info" if connected else "warning", "autopilot_link", {"connected": connected, "t": now_s})]

    def on_message(self, msg: Any, now_s: float, *, src_system: int | None = None, src_component: int | None = None) -> list[Action]:
        kind = msg.get_type()
        src = (
            int(src_system if src_system is not None else msg.get_srcSystem()),
            int(src_component if src_component is not None else msg.get_srcComponent()),
        )
        if kind in ("COMMAND_INT", "COMMAND_LONG"):
            return self._on_command(msg, kind, src, float(now_s))
        if kind.startswith("MISSION_"):
            return self._on_mission_message(msg, kind, src, float(now_s))
        return []

    def on_job_progress(self, job_id: int, percent: float, now_s: float, note: str = "") -> list[Action]:
        run = self._running
        if run is None or run.job.job_id != job_id:
            return []
        pct = int(max(0, min(100, round(percent))))
        if note:
            run.note = note
        if pct == run.progress and now_s - run.last_progress_sent_s < self._config.progress_interval_s:
            return []
        run.progress = max(run.progress, pct)
        return [self._progress_ack(run, now_s)]

    def on_job_done(self, job_id: int, outcome: JobOutcome, now_s: float) -> list[Action]:
        run = self._running
        if run is None or run.job.job_id != job_id:
            return [Log("warning", "stale_job_result", {"job_id": job_id, "reason": outcome.reason.name})]
        self._move("done")
        job = run.job
        if outcome.ok:
            text = outcome.text or f"{outcome.item_count} items uploaded and verified"
        else:
            text = outcome.text or outcome.reason.name.lower()
        return self._final(job.requester, job.request_id, outcome.reason, f"req {job.request_id}: {text}", now_s,
                           command=job.command,
                           fingerprint=run.fingerprint, job_id=job.job_id, items=outcome.item_count,
                           elapsed_s=round(now_s - job.received_s, 3))

    def tick(self, now_s: float) -> list[Action]:
        now_s = float(now_s)
        out: list[Action] = [Send(m) for m in self._sparse.tick(now_s)]
        run = self._running
        if run is not None and now_s - run.last_progress_sent_s >= self._config.progress_interval_s:
            out.append(self._progress_ack(run, now_s))
        horizon = now_s - self._config.replay_window_s
        for key in [k for k, f in self._finals.items() if f.time_s < horizon]:
            del self._finals[key]
        return out

    def shutdown(self, now_s: float) -> list[Action]:
        """Refuse what comes next; fail the running job (SIGTERM)."""
        run = self._running
        self._move("shutdown")
        if run is None:
            return []
        job = run.job
        return [CancelJob(job.job_id)] + self._final(
            job.requester, job.request_id, Reason.SHUTTING_DOWN, f"req {job.request_id}: daemon stopping", now_s,
            fingerprint=run.fingerprint, command=job.command, job_id=job.job_id)

    # ------------------------------------------------------------ commands

    def _ours(self, target_system: int, target_component: int) -> str:
        """'yes' addressed to us, 'near' broadcast (so maybe meant for us), 'no' for someone else.

        Broadcast: target system 0 (any component 0 or ours), or component 0 of our system.
        Another system's planner component is another vehicle's companion: 'no', not ours to answer.
        """
        cfg = self._config
        if target_system == cfg.system_id and target_component == cfg.component_id:
            return "yes"
        if (target_system == 0 and target_component in (0, cfg.component_id)) or (
                target_system == cfg.system_id and target_component == 0):
            return "near"
        return "no"

    def _on_command(self, msg: Any, kind: str, src: tuple[int, int], now_s: float) -> list[Action]:
        command = int(msg.command)
        where = self._ours(int(msg.target_system), int(msg.target_component))
        if where == "no":
            return []
        if command not in PLANNING_COMMANDS:
            if where == "yes":
                ack = mavlink.MAVLink_command_ack_message(command, mavlink.MAV_RESULT_UNSUPPORTED, 0, 0, *src)
                return [Send(ack)] if self._limiter.allow(src, now_s)[0] else []
            return []
        id_param = "param1" if command == MAV_CMD_USER_1 else "param3"  # 81's param3 is empty in the spec
        request_id = _request_id(getattr(msg, id_param, 0.0))
        fingerprint = _fingerprint(msg, kind)
        log_fields = {"src": list(src), "request_id": request_id, "kind": kind, "command": command}
        if where == "near":
            return self._refuse(src, request_id if request_id is not None else 0, Reason.WRONG_TARGET,
                                f"send command {command} to ({self._config.system_id}, {self._config.component_id}), "
                                f"not ({msg.target_system}, {msg.target_component})", now_s, command=command)
        refused = self._sender_refused(src)
        if refused:
            return self._refuse(src, request_id if request_id is not None else 0, Reason.SENDER_NOT_ALLOWED, refused,
                                now_s, command=command)
        run = self._running
        if request_id is not None:
            key = (src[0], src[1], request_id)
            if (run is not None and run.job.kind == "command" and run.job.requester == src
                    and run.job.request_id == request_id and run.fingerprint == fingerprint):
                if not self._limiter.allow(src, now_s)[0]:
                    return []
                return [self._progress_ack(run, now_s), Log("debug", "duplicate_request", log_fields)]
            replay = self._finals.get(key)
            if replay is not None and replay.fingerprint == fingerprint:  # its final ACK was lost
                if not self._limiter.allow(src, now_s)[0]:
                    return []
                return [Send(_final_ack(src, replay.reason, command)),
                        Log("debug", "replayed_final", {**log_fields, "reason": replay.reason.name})]
        try:
            if request_id is None:
                raise RequestRefused(Reason.INVALID_VALUE, f"{id_param} (request id) is {getattr(msg, id_param)}; "
                                                           f"send a whole number")
            if kind == "COMMAND_LONG":
                raise RequestRefused(Reason.UNSUPPORTED_FRAME, "COMMAND_LONG has no frame; send COMMAND_INT (frame 3, 6, 0 or 1)")
            replace = _asks_replace(command, getattr(msg, "param2", 0.0))
            self._check_available()
            goal = goal_to_map(int(msg.frame), msg.x, msg.y, float(msg.z), self._mission.origin)
            start, on_ground, home = self._vehicle_start(now_s)
            goal = check_goal(self._mission.world, _above_home(int(msg.frame), goal, home), snap_m=self._config.goal_snap_m)
            self._check_leg(start, goal)
            in_flight = self._check_replace(asked=replace)
        except RequestRefused as exc:
            return self._refuse(src, request_id if request_id is not None else 0, exc.reason, exc.text, now_s,
                                fingerprint=fingerprint, command=command)
        return self._start(src, "command", request_id, start, (goal,), on_ground, now_s, fingerprint, home, in_flight,
                           command=command)

    def on_uploaded_mission(self, items: tuple[MissionItemInt, ...], uploader: tuple[int, int],
                            now_s: float) -> list[Action]:
        """A mission `uploader` (a GCS) uploaded to the autopilot, as the autopilot holds it
        (plan_uploaded_missions): its legs are planned like a sparse mission's, and the checked
        mission is uploaded in its place. Refused (in words): the autopilot's mission is cleared,
        except when BUSY (the running request replaces it anyway)."""
        try:
            refused = self._sender_refused(uploader)
            if refused:
                raise RequestRefused(Reason.SENDER_NOT_ALLOWED, refused)
            self._check_available()
            start, on_ground, home = self._vehicle_start(now_s)
            goals = self._sparse_goals(items, home)
            self._check_leg(start, goals[0])
            in_flight = self._check_replace(asked=self._config.replace_in_flight == "always")
        except RequestRefused as exc:
            clear = exc.reason != Reason.BUSY
            what = "the autopilot's mission is cleared" if clear else "upload it again later"
            out = self._refuse(uploader, 0, exc.reason, f"uploaded mission not flown: {exc.text}; {what}", now_s)
            return out + ([ClearMission(exc.reason.name)] if clear else [])
        return self._start(uploader, "uploaded", 0, start, goals, on_ground, now_s, home=home, in_flight=in_flight)

    def _sender_refused(self, src: tuple[int, int]) -> str | None:
        """Why requests from `src` are not served (None: they are)."""
        cfg = self._config
        if src[0] == cfg.system_id:
            return (f"sender system id {src[0]} is the vehicle's own; give the GCS another one "
                    f"(e.g. 255; MAVProxy --source-system)")
        if cfg.allowed_system_ids is not None and src[0] not in cfg.allowed_system_ids:
            return f"system id {src[0]} is not in allowed_gcs_system_ids"
        return None

    def _check_available(self) -> None:
        if self.state is ServerState.STOPPED:
            raise RequestRefused(Reason.SHUTTING_DOWN, "daemon stopping")
        if self.state is ServerState.RUNNING:
            assert self._running is not None
            raise RequestRefused(Reason.BUSY, f"busy with request {self._running.job.request_id}; retry later")
        if self.warming_up is not None:
            raise RequestRefused(Reason.WARMING_UP, f"planner warming up ({self.warming_up}); retry in a few s")
        if not self._link_up:
            raise RequestRefused(Reason.NO_VEHICLE, "no autopilot heartbeat; retry later")

    def _vehicle_start(self, now_s: float) -> tuple[np.ndarray, bool, HomePlacement]:
        """The vehicle's map position, whether it is on the ground, and where its home is in the map."""
        cfg = self._config
        v = self._vehicle
        if v is None or now_s - v.time_s > cfg.max_position_age_s:
            raise RequestRefused(Reason.NO_POSITION, "no recent vehicle position; retry later")
        try:
            level = np.asarray(geodetic_to_enu(v.lat_deg, v.lon_deg, 0.0, self._mission.origin), dtype=float).reshape(3)
        except ValueError as exc:
            raise RequestRefused(Reason.START_INVALID, f"vehicle position unusable: {exc}") from None
        on_ground = bool(v.on_ground if v.on_ground is not None else v.alt_rel_m < cfg.on_ground_alt_m)
        offset = None if v.home_alt_amsl_m is None else v.home_alt_amsl_m - self._mission.origin.alt_amsl_m
        world = self._mission.world
        try:
            home = place_home(world, home_amsl_offset_m=offset, vehicle_xy_m=level[:2], vehicle_alt_rel_m=v.alt_rel_m,
                              landed=on_ground, surface_tolerance_m=cfg.home_alt_tolerance_m,
                              max_home_offset_m=cfg.max_home_offset_m)
        except HomeImplausible as exc:
            raise RequestRefused(Reason.START_INVALID, f"vehicle home: {exc}") from None
        start = level + np.array([0.0, 0.0, home.z_from_alt_rel(v.alt_rel_m)])
        snapped = world.clamp(start)
        if float(np.max(np.abs(snapped - start))) > cfg.start_snap_m:
            raise RequestRefused(Reason.START_INVALID, f"vehicle at {format_point(start)} is outside the map")
        pad = pad_under(world, snapped) if on_ground else None  # standing on a roof is not being in it
        hits = [b for b in world.boxes_containing(snapped) if b is not pad]
        if hits:
            raise RequestRefused(Reason.START_INVALID, f"vehicle at {format_point(snapped)} is inside obstacle {hits[0].name}")
        return snapped, on_ground, home

    def _check_replace(self, asked: bool) -> bool:
        """True when this request replaces a mission being flown (allowed); RequestRefused when not allowed."""
        mode = self._flight_mode
        if mode is None or not mode.executing_mission:
            return False
        policy = self._config.replace_in_flight
        if policy == "always" or (policy == "on_request" and asked):
            return True
        how = "send param2 = 1 to replace it" if policy == "on_request" else "replace_in_flight is never"
        raise RequestRefused(Reason.MISSION_RUNNING,
                             f"vehicle is flying its mission ({mode.describe()}); {how}, or switch to hold first")

    def _check_leg(self, a: np.ndarray, b: np.ndarray) -> None:
        if float(np.linalg.norm(np.asarray(b) - np.asarray(a))) < self._config.min_leg_m:
            raise RequestRefused(Reason.INVALID_VALUE, f"goal {format_point(b)} is where the vehicle already is")

    def _start(self, src: tuple[int, int], kind: RequestKind, request_id: int, start: np.ndarray,
               goals: tuple[np.ndarray, ...], on_ground: bool, now_s: float,
               fingerprint: tuple | None = None, home: HomePlacement | None = None,
               in_flight: bool = False, command: int = MAV_CMD_USER_1) -> list[Action]:
        job = PlanJob(
            job_id=self._next_job_id,
            kind=kind,
            requester=src,
            request_id=request_id,
            start_m=tuple(float(v) for v in start),
            goals_m=tuple(tuple(float(v) for v in g) for g in goals),
            takeoff=on_ground,
            received_s=now_s,
            home_z_m=home.home_z_m if home is not None else 0.0,
            replaces_flown_mission=in_flight,
            command=command,
            clear_on_failure=kind == "uploaded",
        )
        self._next_job_id += 1
        run = _Running(job, fingerprint)
        self._move("start", run)
        self._finals.pop((src[0], src[1], request_id), None)
        text = f"req {request_id}: planning {len(goals)} leg{'s' if len(goals) > 1 else ''}"
        if kind == "uploaded":
            text += " of the uploaded mission"
        return [
            self._progress_ack(run, now_s),
            *self._text(mavlink.MAV_SEVERITY_INFO, text),
            StartJob(job),
            Log("info", "request_accepted", {"job_id": job.job_id, "kind": kind, "src": list(src), "request_id": request_id,
                                             "start_m": [round(v, 3) for v in job.start_m],
                                             "goals_m": [[round(v, 3) for v in g] for g in job.goals_m],
                                             "takeoff": on_ground, "home_z_m": round(job.home_z_m, 3),
                                             "home": home.method if home is not None else "origin",
                                             "replaces_flown_mission": in_flight}),
        ]

    def _progress_ack(self, run: _Running, now_s: float) -> Send:
        run.last_progress_sent_s = now_s
        return Send(command_ack(run.job.requester, mavlink.MAV_RESULT_IN_PROGRESS, run.progress, Reason.OK,
                                run.job.command))

    def _refuse(self, src: tuple[int, int], request_id: int, reason: Reason, text: str, now_s: float,
                fingerprint: tuple | None = None, mission_ack: Any = None,
                command: int = MAV_CMD_USER_1) -> list[Action]:
        """The refusal's replies (`mission_ack` first, for a sparse upload), unless the sender is over
        its reply limit: then nothing but a log line, which the daemon folds into one per interval."""
        allowed, left_out = self._limiter.allow(src, now_s)
        if not allowed:
            return [Log("warning", "reply_not_sent", {"src": list(src), "reason": reason.name})]
        if left_out:
            text += f" ({left_out} similar repl{'ies' if left_out > 1 else 'y'} not sent)"
        first = [Send(mission_ack)] if mission_ack is not None else []
        return first + self._final(src, request_id, reason, f"req {request_id}: {text}", now_s, fingerprint=fingerprint,
                                   command=command)

    def _final(self, src: tuple[int, int], request_id: int, reason: Reason, text: str, now_s: float,
               fingerprint: tuple | None = None, command: int = MAV_CMD_USER_1, **fields: Any) -> list[Action]:
        result = REASON_RESULT[reason]
        if reason not in TRANSIENT_REASONS:
            key = (src[0], src[1], request_id)
            self._finals.pop(key, None)  # re-inserted last: the dict stays in time order
            self._finals[key] = _Final(reason, text, now_s, fingerprint)
            if len(self._finals) > MAX_REMEMBERED_FINALS:
                del self._finals[next(iter(self._finals))]  # the oldest
        severity = mavlink.MAV_SEVERITY_INFO if reason == Reason.OK else (
            mavlink.MAV_SEVERITY_WARNING if result in (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            else mavlink.MAV_SEVERITY_ERROR)
        words = text if reason == Reason.OK else f"{text} [{reason.name} {int(reason)}]"
        return [  # the words first, so a GCS holding the final ACK has them too
            *self._text(severity, words),
            Send(_final_ack(src, reason, command)),
            Log("info" if reason == Reason.OK else "warning", "request_final",
                {"src": list(src), "request_id": request_id, "result": RESULT_NAMES.get(result, str(result)),
                 "reason": reason.name, "text": text, **fields}),
        ]

    def _text(self, severity: int, text: str) -> list[Send]:
        self._text_id += 1
        return [Send(m) for m in statustext(severity, "arrt: " + text, self._text_id)]

    # ------------------------------------------------------- sparse missions

    def _on_mission_message(self, msg: Any, kind: str, src: tuple[int, int], now_s: float) -> list[Action]:
        cfg = self._config
        if int(getattr(msg, "target_system", 0)) != cfg.system_id or int(getattr(msg, "target_component", 0)) != cfg.component_id:
            return []  # mission traffic for the autopilot (or broadcast) is not ours
        refused = self._sender_refused(src)
        if refused:
            if kind != "MISSION_COUNT":
                return []
            ack = mavlink.MAVLink_mission_ack_message(src[0], src[1], mavlink.MAV_MISSION_DENIED, MISSION)
            return self._refuse(src, 0, Reason.SENDER_NOT_ALLOWED, refused, now_s, mission_ack=ack)
        if kind == "MISSION_COUNT" and int(getattr(msg, "mission_type", MISSION)) == MISSION and int(msg.count) > 0:
            try:
                self._check_available()
            except RequestRefused as exc:
                ack = mavlink.MAVLink_mission_ack_message(src[0], src[1], REASON_MISSION_RESULT.get(exc.reason, mavlink.MAV_MISSION_DENIED), MISSION)
                return self._refuse(src, 0, exc.reason, exc.text, now_s, mission_ack=ack)
        accepted_before = self._sparse.stats.uploads_accepted
        previous = self._sparse.stored_items(MISSION)
        replies = self._sparse.handle(msg, now_s, src_system=src[0], src_component=src[1])
        out: list[Action] = []
        if self._sparse.stats.uploads_accepted == accepted_before:
            # Not a new upload; a re-sent final item must get the verdict we gave, not ACCEPTED.
            for reply in replies:
                if reply.get_type() == "MISSION_ACK" and src in self._sparse_verdict and reply.type == mavlink.MAV_MISSION_ACCEPTED:
                    reply = replace_ack(reply, self._sparse_verdict[src])
                out.append(Send(reply))
            return out
        items = self._sparse.stored_items(MISSION)
        if not items:  # a MISSION_COUNT of 0: nothing to plan
            self._sparse_verdict[src] = mavlink.MAV_MISSION_ACCEPTED
            return [Send(r) for r in replies] + [Log("info", "sparse_mission_cleared", {"src": list(src)})]
        try:
            self._check_available()
            start, on_ground, home = self._vehicle_start(now_s)
            goals = self._sparse_goals(items, home)
            self._check_leg(start, goals[0])
            in_flight = self._check_replace(asked=False)
        except RequestRefused as exc:
            self._sparse.set_stored_items(MISSION, previous)
            verdict = REASON_MISSION_RESULT.get(exc.reason, mavlink.MAV_MISSION_DENIED)
            self._sparse_verdict[src] = verdict
            for reply in replies:
                if reply.get_type() == "MISSION_ACK":
                    reply = replace_ack(reply, verdict)
                out.append(Send(reply))
            return out + self._refuse(src, 0, exc.reason, f"mission: {exc.text}", now_s)
        self._sparse_verdict[src] = mavlink.MAV_MISSION_ACCEPTED
        out.extend(Send(r) for r in replies)
        return out + self._start(src, "mission", 0, start, goals, on_ground, now_s, home=home, in_flight=in_flight)

    def _sparse_goals(self, items: tuple[MissionItemInt, ...], home: HomePlacement) -> tuple[np.ndarray, ...]:
        goals: list[np.ndarray] = []
        world = self._mission.world
        for item in items:
            if item.command in _SKIPPED_MISSION_COMMANDS:
                continue
            if item.command != mavlink.MAV_CMD_NAV_WAYPOINT:
                raise RequestRefused(Reason.UNSUPPORTED_COMMAND, f"item {item.seq}: command {item.command} unsupported; send NAV_WAYPOINT (16)")
            if item.frame not in (*_GLOBAL_REL_FRAMES, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_LOCAL_NED):
                raise RequestRefused(Reason.UNSUPPORTED_FRAME, f"item {item.seq}: frame {item.frame} unsupported; "
                                                               f"use 3, 6, 0 or 1")
            try:
                goal = _above_home(item.frame, goal_to_map(item.frame, item.x, item.y, item.z, self._mission.origin), home)
                goal = check_goal(world, goal, f"item {item.seq}", self._config.goal_snap_m)
            except RequestRefused as exc:
                raise RequestRefused(exc.reason, exc.text if exc.text.startswith("item") else f"item {item.seq}: {exc.text}") from None
            if goals and float(np.linalg.norm(goal - goals[-1])) < self._config.min_leg_m:
                continue  # a repeated waypoint adds no leg
            goals.append(goal)
        if not goals:
            raise RequestRefused(Reason.EMPTY_MISSION, "no waypoint in the mission")
        return tuple(goals)


def _above_home(frame: int, goal_m: np.ndarray, home: HomePlacement) -> np.ndarray:
    """A goal from goal_to_map in the map: frames 6 / 3 count altitude from home (goal_to_map took
    home to be at the origin), so home's map z is added; LOCAL_NED is about the map origin already."""
    if frame in _GLOBAL_REL_FRAMES:
        return np.asarray(goal_m, dtype=float) + np.array([0.0, 0.0, home.home_z_m])
    return np.asarray(goal_m, dtype=float)


def _asks_replace(command: int, param2: Any) -> bool:
    """Whether the request asks to replace a mission being flown: MAV_CMD_USER_1 with param2 = 1;
    MAV_CMD_NAV_PATHPLANNING with param2 = 3 ("enable and reset planned route"). Its param2 = 0
    (disable path planning) or anything but 0-3 is refused: there is nothing to plan."""
    try:
        value = float(param2)
    except (TypeError, ValueError):
        value = math.nan
    if command == MAV_CMD_USER_1:
        return value == 1.0
    if value not in (1.0, 2.0, 3.0):
        what = "disables path planning" if value == 0.0 else "is none of 1, 2, 3"
        raise RequestRefused(Reason.INVALID_VALUE, f"MAV_CMD_NAV_PATHPLANNING param2 = {param2} {what}; send 1 "
                                                   f"(plan to the goal) or 3 (also replace a mission being flown)")
    return value == 3.0


def _final_ack(target: tuple[int, int], reason: Reason, command: int = MAV_CMD_USER_1) -> Any:
    """The final COMMAND_ACK for `reason` (progress 100 when ACCEPTED), for `command`."""
    return command_ack(target, REASON_RESULT[reason], 100 if reason == Reason.OK else 0, reason, command)


def replace_ack(ack: Any, result: int) -> Any:
    return mavlink.MAVLink_mission_ack_message(ack.target_system, ack.target_component, result, ack.mission_type)


def _request_id(value: Any) -> int | None:
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(f) or f != int(f) or abs(f) > 2**24:
        return None
    return int(f)


__all__ = [
    "Action", "CancelJob", "ClearMission", "JobOutcome", "Log", "PlanJob", "REASON_MISSION_RESULT", "REASON_RESULT", "Reason",
    "RequestConfig", "RequestRefused", "RequestServer", "Send", "StartJob", "TRANSIENT_REASONS", "VehicleState",
    "check_goal",
    "command_ack", "format_point", "goal_to_map", "statustext",
]
