"""Vehicle side of the MAVLink mission protocol, as a sans-IO state machine.

:class:`MissionProtocol` is fed decoded messages together with a clock value
``now_s`` and returns the messages to send in reply; :meth:`MissionProtocol.tick`
drives re-requests and timeouts. It does no I/O and never reads a clock itself,
so tests drive it with scripted messages and a fake clock, and the mock vehicle
(:mod:`arrt_mav.sim.vehicle`) wraps it with a UDP socket.

Covered, for each of the mission types MISSION, FENCE and RALLY (stored separately):

* **upload** (GCS -> vehicle): ``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` for each
  ``seq`` in turn -> ``MISSION_ACK``. The outstanding item is re-requested every
  ``rerequest_interval_s`` until it arrives (MAVSDK never resends an item on its own,
  so a lossy link only works with a vehicle that does this, as real autopilots do).
  Without progress for ``transfer_timeout_s`` the upload is abandoned with
  ``MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED)``. Duplicate items are ignored; an item
  ahead of the expected one is ignored and the expected one re-requested at once. The
  new list replaces the stored one only once complete (atomic; ArduPilot's storage
  writes in place, see below). A ``MISSION_COUNT`` of 0 clears the list. Over
  ``capacity`` -> ``MAV_MISSION_NO_SPACE``.
* **download** (vehicle -> GCS): ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT``;
  ``MISSION_REQUEST_INT`` or ``MISSION_REQUEST`` -> ``MISSION_ITEM_INT`` as the storage reports it
  (out of range -> ``MAV_MISSION_INVALID_SEQUENCE``); the GCS's ``MISSION_ACK`` ends it.
* ``MISSION_CLEAR_ALL`` (``MAV_MISSION_TYPE_ALL`` clears every type) -> ``MISSION_ACK``
  (``clear_guard`` may refuse it, as ArduPilot does while flying the mission).
* ``MISSION_SET_CURRENT`` -> ``MISSION_CURRENT``.

States, after h11: each direction is a named :class:`TransferState` (``upload_state``: IDLE or
RECEIVING; ``download_state``: IDLE or SENDING) that moves only along its table
(:data:`UPLOAD_TRANSITIONS`, :data:`DOWNLOAD_TRANSITIONS`: (state, event) -> state); the transfer's
data is held only in the non-IDLE state, and a move the table does not list raises
:class:`ProtocolStateError` (a bug here, never the peer's doing: a peer's odd message is answered
or ignored by the handlers, as the list above says).

Fault injection lives in the config: ``forced_result`` answers uploads with any
``MAV_MISSION_*`` result (after ``forced_result_after_items`` items; 0 answers the
``MISSION_COUNT`` itself), and ``supported_frames`` makes items in other frames fail
with ``MAV_MISSION_UNSUPPORTED_FRAME`` (PX4 rejects local frames this way).

What the vehicle keeps of each item, and what a download reports, is the job of a
:class:`MissionStorage` passed in (default :class:`EchoStorage`: every field as received;
:mod:`arrt_mav.sim.storage` has PX4's and ArduPilot's). A storage that is not
``atomic`` (ArduPilot) truncates the list at MISSION_COUNT and writes each item as it
arrives, so an upload that fails half-way leaves a mix of new and old items, as ArduPilot
does. :meth:`MissionProtocol.stored_items` gives the items as received,
:meth:`MissionProtocol.reported_items` what a download returns. A legacy MISSION_ITEM whose
x / y is NaN, infinite or outside int32 once scaled is refused (INVALID_PARAM5_X / 6_Y), as
ArduPilot's ``convert_MISSION_ITEM_to_MISSION_ITEM_INT`` does, and ends the upload. Messages given to :meth:`MissionProtocol.handle` are pymavlink message
objects (anything with ``get_type()`` and the message's fields as attributes); the
sender's ids come from ``get_srcSystem()``/``get_srcComponent()`` or are passed in.
Messages returned are pymavlink ``MAVLink_*_message`` objects, not yet packed.

The class is not thread-safe: one caller at a time.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol

from pymavlink.dialects.v20 import common as mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL_TYPES = mavlink.MAV_MISSION_TYPE_ALL
MISSION_TYPES: tuple[int, ...] = (MISSION, FENCE, RALLY)
MISSION_TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

#: Every MAV_MISSION_RESULT value, by name (MAV_MISSION_ACCEPTED ... OPERATION_CANCELLED).
MISSION_RESULTS: dict[int, str] = {
    value: entry.name for value, entry in mavlink.enums["MAV_MISSION_RESULT"].items()
    if not entry.name.endswith("ENUM_END")
}

#: Frames a PX4 or ArduPilot mission accepts: the global ones and MAV_FRAME_MISSION.
GLOBAL_FRAMES: frozenset[int] = frozenset({
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_MISSION,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})

#: Local frames: MISSION_ITEM carries x/y in metres there, MISSION_ITEM_INT metres * 1e4.
LOCAL_FRAMES = frozenset({
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_ENU,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_FRD,
    mavlink.MAV_FRAME_LOCAL_FRD,
    mavlink.MAV_FRAME_LOCAL_FLU,
})

# Frames whose x/y are latitude/longitude: MISSION_ITEM carries degrees there, and
# MISSION_ITEM_INT degrees * 1e7.
_LATLON_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})


class ItemValueError(ValueError):
    """A legacy MISSION_ITEM's x or y cannot become MISSION_ITEM_INT's int32; `result` is the refusal."""

    def __init__(self, field_name: str, value: float) -> None:
        super().__init__(f"{field_name} = {value} does not fit MISSION_ITEM_INT's int32")
        self.result = (mavlink.MAV_MISSION_INVALID_PARAM5_X if field_name == "x"
                       else mavlink.MAV_MISSION_INVALID_PARAM6_Y)


def _scaled_int32(value: float, scale: float, field_name: str) -> int:
    scaled = float(value) * scale
    if not math.isfinite(scaled) or not -(2**31) <= round(scaled) < 2**31:
        raise ItemValueError(field_name, value)
    return int(round(scaled))


def result_name(result: int) -> str:
    """``MAV_MISSION_*`` name of a mission result code (``"UNKNOWN(99)"`` otherwise)."""
    return MISSION_RESULTS.get(result, f"UNKNOWN({result})")


@dataclass(frozen=True)
class MissionItemInt:
    """One mission item: every field of MAVLink ``MISSION_ITEM_INT``, as received."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION
    target_system: int = 0
    target_component: int = 0

    @classmethod
    def from_message(cls, msg: Any) -> "MissionItemInt":
        """From a ``MISSION_ITEM_INT`` (fields copied) or a legacy ``MISSION_ITEM``.

        A ``MISSION_ITEM`` carries x/y as floats; they become MISSION_ITEM_INT's
        encoding: degrees * 1e7 in a latitude/longitude frame, metres * 1e4 in a local
        one, otherwise (MAV_FRAME_MISSION: plain parameters) rounded as they are.
        """
        x, y = msg.x, msg.y
        if _msg_type(msg) == "MISSION_ITEM":
            scale = 1e7 if msg.frame in _LATLON_FRAMES else 1e4 if msg.frame in LOCAL_FRAMES else 1.0
            x, y = _scaled_int32(x, scale, "x"), _scaled_int32(y, scale, "y")
        return cls(
            seq=int(msg.seq), frame=int(msg.frame), command=int(msg.command),
            current=int(msg.current), autocontinue=int(msg.autocontinue),
            param1=float(msg.param1), param2=float(msg.param2),
            param3=float(msg.param3), param4=float(msg.param4),
            x=int(x), y=int(y), z=float(msg.z),
            mission_type=int(getattr(msg, "mission_type", MISSION)),
            target_system=int(getattr(msg, "target_system", 0)),
            target_component=int(getattr(msg, "target_component", 0)),
        )

    def to_message(self, target_system: int, target_component: int) -> Any:
        """A ``MISSION_ITEM_INT`` with these fields, addressed to the given target."""
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command,
            self.current, self.autocontinue, self.param1, self.param2, self.param3,
            self.param4, self.x, self.y, self.z, self.mission_type)


#: Home as an autopilot holds it: latitude, longitude (degrees), altitude (m AMSL).
Home = tuple[float, float, float]


class MissionStorage(Protocol):
    """What an autopilot keeps of an uploaded item and reports back (see arrt_mav.sim.storage)."""

    name: str
    #: True: an upload replaces the list only once complete; False: items are written as they arrive.
    atomic: bool
    #: True: seq 0 is the vehicle's home, whatever was uploaded there.
    home_at_seq0: bool
    #: A download's ``current`` flag: "as_received", "seq" (the item being flown) or
    #: "command" (ArduPilot compares the item's command id with the current index).
    current_field: str

    def store(self, item: MissionItemInt, *, legacy: bool = False) -> tuple[int, MissionItemInt | None]:
        """Take an uploaded item (``legacy``: it came as MISSION_ITEM): (ACCEPTED, stored) or (refusal, None)."""

    def report(self, stored: MissionItemInt, *, int_request: bool = True,
               home: Home | None = None) -> MissionItemInt | None:
        """The item a download sends for a stored one (None: the autopilot answers MAV_MISSION_ERROR)."""


@dataclass(frozen=True)
class EchoStorage:
    """Every field kept as received; items in frames outside `supported_frames` refused."""

    supported_frames: frozenset[int] | None = None
    name: str = "echo"
    atomic: bool = True
    home_at_seq0: bool = False
    current_field: str = "as_received"

    def store(self, item: MissionItemInt, *, legacy: bool = False) -> tuple[int, MissionItemInt | None]:
        if self.supported_frames is not None and item.frame not in self.supported_frames:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, None
        return mavlink.MAV_MISSION_ACCEPTED, item

    def report(self, stored: MissionItemInt, *, int_request: bool = True,
               home: Home | None = None) -> MissionItemInt | None:
        return stored


@dataclass(frozen=True)
class MissionProtocolConfig:
    """Settings of :class:`MissionProtocol`. Times in seconds of the caller's clock."""

    system_id: int = 1
    component_id: int = 1
    #: Most items a list of one mission type may hold; a longer upload gets NO_SPACE.
    capacity: int = 1000
    #: The outstanding upload item is requested again after this long without it.
    rerequest_interval_s: float = 0.35
    #: An upload (or download) with no progress for this long is abandoned.
    transfer_timeout_s: float = 5.0
    #: Answer uploads with this MAV_MISSION_* result instead of accepting them.
    forced_result: int | None = None
    #: ... once this many items have arrived (0: answer the MISSION_COUNT itself; at
    #: least the item count: replace the final ACCEPTED).
    forced_result_after_items: int = 0
    #: Frames accepted in uploaded items (None: any); others -> UNSUPPORTED_FRAME.
    supported_frames: frozenset[int] | None = None
    supported_mission_types: frozenset[int] = frozenset(MISSION_TYPES)

    def __post_init__(self) -> None:
        for name in ("system_id", "component_id"):
            value = getattr(self, name)
            if not 1 <= value <= 255:
                raise ValueError(f"{name} must be in 1..255, got {value}")
        if self.capacity < 0:
            raise ValueError(f"capacity must be >= 0 items, got {self.capacity}")
        if not (self.rerequest_interval_s > 0 and math.isfinite(self.rerequest_interval_s)):
            raise ValueError(
                f"rerequest_interval_s must be a positive number of seconds, "
                f"got {self.rerequest_interval_s}")
        if not self.transfer_timeout_s > self.rerequest_interval_s:
            raise ValueError(
                f"transfer_timeout_s ({self.transfer_timeout_s}) must exceed "
                f"rerequest_interval_s ({self.rerequest_interval_s})")
        if self.forced_result is not None and self.forced_result not in MISSION_RESULTS:
            raise ValueError(
                f"forced_result must be a MAV_MISSION_RESULT value "
                f"{sorted(MISSION_RESULTS)}, got {self.forced_result}")
        if self.forced_result_after_items < 0:
            raise ValueError(
                f"forced_result_after_items must be >= 0, got {self.forced_result_after_items}")
        unknown = set(self.supported_mission_types) - set(MISSION_TYPES)
        if unknown:
            raise ValueError(
                f"supported_mission_types may hold only {MISSION_TYPES}, got {sorted(unknown)}")


@dataclass(frozen=True)
class MissionEvent:
    """Something that finished: an upload, a download, a clear, a set-current."""

    time_s: float
    kind: str  # upload | download | clear | set_current
    mission_type: int
    result: int  # MAV_MISSION_* (OPERATION_CANCELLED for a timeout or a GCS cancel)
    count: int
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.result == mavlink.MAV_MISSION_ACCEPTED


@dataclass
class MissionStats:
    """Counters, for tests and logs."""

    uploads_started: int = 0
    uploads_accepted: int = 0
    uploads_failed: int = 0
    items_received: int = 0
    rerequests: int = 0
    duplicate_items: int = 0
    out_of_sequence_items: int = 0
    stray_items: int = 0
    downloads_started: int = 0
    items_sent: int = 0
    ignored_messages: int = 0


class TransferState(enum.Enum):
    """Where one direction of the protocol stands (uploads and downloads run independently)."""

    IDLE = "idle"
    RECEIVING = "receiving"  # an upload: items requested one by one until the last
    SENDING = "sending"  # a download: items answered until the GCS's MISSION_ACK


class ProtocolStateError(RuntimeError):
    """A transition the tables do not allow: a bug in this module, never the peer's doing."""


_IDLE, _RECEIVING, _SENDING = TransferState.IDLE, TransferState.RECEIVING, TransferState.SENDING

#: The upload's transitions: (state, event) -> next state. Every other pair is a ProtocolStateError.
UPLOAD_TRANSITIONS: dict[tuple[TransferState, str], TransferState] = {
    (_IDLE, "count"): _RECEIVING,  # MISSION_COUNT > 0 taken: request item 0
    (_RECEIVING, "item"): _RECEIVING,  # the expected item stored: request the next
    (_RECEIVING, "complete"): _IDLE,  # the last item stored: ACCEPTED
    (_RECEIVING, "refused"): _IDLE,  # an item refused (frame, storage, forced result): that ACK
    (_RECEIVING, "timed_out"): _IDLE,  # no progress for transfer_timeout_s: OPERATION_CANCELLED
    (_RECEIVING, "cancelled"): _IDLE,  # the GCS's ACK, a MISSION_CLEAR_ALL or a new MISSION_COUNT
}
#: The download's transitions, as UPLOAD_TRANSITIONS.
DOWNLOAD_TRANSITIONS: dict[tuple[TransferState, str], TransferState] = {
    (_IDLE, "list"): _SENDING,  # MISSION_REQUEST_LIST of a non-empty list: MISSION_COUNT
    (_SENDING, "list"): _SENDING,  # asked again: start over
    (_IDLE, "empty_list"): _IDLE,  # MISSION_COUNT 0: nothing to send
    (_SENDING, "empty_list"): _IDLE,
    (_SENDING, "acked"): _IDLE,  # the GCS's MISSION_ACK ends it
    (_SENDING, "timed_out"): _IDLE,  # no request for transfer_timeout_s
}


def next_state(table: dict[tuple[TransferState, str], TransferState], state: TransferState, event: str) -> TransferState:
    try:
        return table[(state, event)]
    except KeyError:
        raise ProtocolStateError(f"no transition from {state.value} on {event!r}") from None


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    started_s: float
    last_request_s: float
    last_progress_s: float
    items: list[MissionItemInt] = field(default_factory=list)
    kept: list[MissionItemInt] = field(default_factory=list)

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _Download:
    partner: tuple[int, int]
    mission_type: int
    items: tuple[MissionItemInt, ...]
    last_activity_s: float


def _msg_type(msg: Any) -> str:
    return msg.get_type()


def _source(msg: Any, src_system: int | None, src_component: int | None) -> tuple[int, int]:
    if src_system is None:
        src_system = msg.get_srcSystem()
    if src_component is None:
        src_component = msg.get_srcComponent()
    return int(src_system), int(src_component)


class MissionProtocol:
    """Vehicle side of the mission protocol (see the module docstring)."""

    def __init__(self, config: MissionProtocolConfig | None = None,
                 storage: MissionStorage | None = None) -> None:
        self._config = config or MissionProtocolConfig()
        #: What the vehicle keeps of an item and reports back (see MissionStorage).
        self.storage: MissionStorage = storage or EchoStorage()
        #: The vehicle's home, for a storage that reports seq 0 as home (ArduPilot).
        self.home: Home | None = None
        #: Asked before MISSION_CLEAR_ALL: a MAV_MISSION_* refusal, or None to clear
        #: (ArduPilot refuses to clear a running mission).
        self.clear_guard: Callable[[], int | None] | None = None
        #: Bumped whenever the flight plan (MISSION) changes, also item by item.
        self.mission_version = 0
        # Per type: the items as received, and the same items as the storage keeps them.
        self._received: dict[int, tuple[MissionItemInt, ...]] = {t: () for t in MISSION_TYPES}
        self._stored: dict[int, tuple[MissionItemInt, ...]] = {t: () for t in MISSION_TYPES}
        self._current_seq = 0
        #: Each direction's state (TransferState); its transfer is held only while not IDLE.
        self.upload_state = TransferState.IDLE
        self.download_state = TransferState.IDLE
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        # The last upload that completed, to answer a re-sent final item with its ACK.
        self._last_accepted: tuple[tuple[int, int], int, int] | None = None
        self.events: collections.deque[MissionEvent] = collections.deque(maxlen=256)
        self.stats = MissionStats()

    # ------------------------------------------------------------------ state

    @property
    def config(self) -> MissionProtocolConfig:
        return self._config

    def reconfigure(self, **changes: Any) -> None:
        """Change settings at run time, e.g. ``reconfigure(forced_result=4)``."""
        self._config = dataclasses.replace(self._config, **changes)

    def stored_items(self, mission_type: int = MISSION) -> tuple[MissionItemInt, ...]:
        """The list of one mission type the vehicle holds, each item as it was received."""
        self._check_type(mission_type)
        return self._received[mission_type]

    def reported_items(self, mission_type: int = MISSION, *,
                       int_request: bool = True) -> tuple[MissionItemInt | None, ...]:
        """What a download returns for each stored item (None: the vehicle would answer ERROR)."""
        self._check_type(mission_type)
        return tuple(self._report(item, int_request) for item in self._stored[mission_type])

    def set_stored_items(self, mission_type: int, items: Iterable[MissionItemInt]) -> None:
        """Replace a stored list directly (test setup), seq renumbered 0..n-1.

        Raises ValueError when the storage refuses an item."""
        self._check_type(mission_type)
        received = tuple(dataclasses.replace(item, seq=i, mission_type=mission_type)
                         for i, item in enumerate(items))
        stored = []
        for item in received:
            result, kept = self.storage.store(item)
            if kept is None:
                raise ValueError(f"the {self.storage.name} storage refuses item {item.seq}: {result_name(result)}")
            stored.append(kept)
        self._received[mission_type], self._stored[mission_type] = received, tuple(stored)
        if mission_type == MISSION:
            self._current_seq = 0
            self.mission_version += 1

    def alter_kept(self, mission_type: int, seq: int, **changes: Any) -> None:
        """Change what the vehicle holds for one item, not what it received (fault injection)."""
        self._check_type(mission_type)
        kept = list(self._stored[mission_type])
        kept[seq] = dataclasses.replace(kept[seq], **changes)
        self._stored[mission_type] = tuple(kept)
        if mission_type == MISSION:
            self.mission_version += 1

    @property
    def current_seq(self) -> int:
        return self._current_seq

    @property
    def upload_in_progress(self) -> bool:
        return self.upload_state is TransferState.RECEIVING

    def _upload_event(self, event: str, transfer: _Upload | None = None) -> None:
        """Take an upload transition (UPLOAD_TRANSITIONS); `transfer` is the one RECEIVING holds."""
        self.upload_state = next_state(UPLOAD_TRANSITIONS, self.upload_state, event)
        self._upload = (transfer or self._upload) if self.upload_state is TransferState.RECEIVING else None

    def _download_event(self, event: str, transfer: _Download | None = None) -> None:
        """Take a download transition (DOWNLOAD_TRANSITIONS); `transfer` is the one SENDING holds."""
        self.download_state = next_state(DOWNLOAD_TRANSITIONS, self.download_state, event)
        self._download = transfer if self.download_state is TransferState.SENDING else None

    def mission_current(self, state: int | None = None, mode: int = 0) -> Any:
        """A ``MISSION_CURRENT`` for the flight plan, e.g. to stream at 1 Hz.

        `state` (MISSION_STATE_*) and `mode` (MISSION_MODE_*) come from whoever flies the
        mission; without a state: NOT_STARTED, or NO_MISSION for an empty list."""
        total = len(self._stored[MISSION])
        if state is None or (not total and state != mavlink.MISSION_STATE_NO_MISSION):
            state = (mavlink.MISSION_STATE_NOT_STARTED if total
                     else mavlink.MISSION_STATE_NO_MISSION)
        return mavlink.MAVLink_mission_current_message(self._current_seq, total, state, mode)

    def track_current(self, seq: int) -> None:
        """Follow the item the vehicle flies (no event, no reply): whoever flies the mission calls this."""
        self._current_seq = max(0, min(int(seq), max(0, len(self._stored[MISSION]) - 1)))

    def set_current(self, seq: int, now_s: float) -> tuple[bool, list[Any]]:
        """Make ``seq`` the current flight-plan item (also for MAV_CMD_DO_SET_MISSION_CURRENT).

        Returns whether it was in range and the ``MISSION_CURRENT`` to send (which
        shows the unchanged current item when it was not).
        """
        seq = int(seq)
        ok = 0 <= seq < len(self._stored[MISSION])
        if ok:
            self._current_seq = seq
        self._event(now_s, "set_current", MISSION,
                    mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_INVALID_SEQUENCE,
                    seq)
        return ok, [self.mission_current()]

    # ------------------------------------------------------------------ input

    def handle(self, msg: Any, now_s: float, *, src_system: int | None = None,
               src_component: int | None = None) -> list[Any]:
        """Feed one received message; returns the messages to send in reply.

        Messages that are not mission protocol messages, or not addressed to this
        vehicle (``target_system``/``target_component`` other than ours or 0), give [].
        """
        kind = _msg_type(msg)
        handler = self._HANDLERS.get(kind)
        if handler is None:
            return []
        if not self._addressed_to_us(msg):
            self.stats.ignored_messages += 1
            return []
        partner = _source(msg, src_system, src_component)
        return handler(self, msg, partner, float(now_s))

    def _report(self, item: MissionItemInt, int_request: bool) -> MissionItemInt | None:
        reported = self.storage.report(item, int_request=int_request, home=self.home)
        rule = self.storage.current_field
        if reported is None or rule == "as_received":
            return reported
        # Real autopilots mark the item being flown (ArduPilot: see arrt_mav.sim.storage), not the upload's.
        key = reported.command if rule == "command" else item.seq
        return dataclasses.replace(reported, current=int(key == self._current_seq))

    def tick(self, now_s: float) -> list[Any]:
        """Re-request the outstanding item, or give up a transfer that has stalled."""
        now_s = float(now_s)
        out: list[Any] = []
        cfg = self._config
        up = self._upload
        if up is not None:
            if now_s - up.last_progress_s >= cfg.transfer_timeout_s:
                self._upload_event("timed_out")
                self.stats.uploads_failed += 1
                self._event(now_s, "upload", up.mission_type,
                            mavlink.MAV_MISSION_OPERATION_CANCELLED, up.count,
                            f"timed out waiting for item {up.next_seq}")
                out.append(self._ack(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                                     up.mission_type))
            elif now_s - up.last_request_s >= cfg.rerequest_interval_s:
                self.stats.rerequests += 1
                out.append(self._request(up, now_s))
        down = self._download
        if down is not None and now_s - down.last_activity_s >= cfg.transfer_timeout_s:
            self._download_event("timed_out")
            self._event(now_s, "download", down.mission_type,
                        mavlink.MAV_MISSION_OPERATION_CANCELLED, len(down.items),
                        "no final MISSION_ACK from the GCS")
        return out

    # --------------------------------------------------------------- helpers

    def _check_type(self, mission_type: int) -> None:
        if mission_type not in MISSION_TYPES:
            raise ValueError(f"mission_type must be one of {MISSION_TYPES}, got {mission_type}")

    def _addressed_to_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self._config.system_id) and tc in (0, self._config.component_id)

    def _event(self, now_s: float, kind: str, mission_type: int, result: int, count: int,
               detail: str = "") -> None:
        self.events.append(MissionEvent(now_s, kind, mission_type, result, count, detail))

    def _ack(self, partner: tuple[int, int], result: int, mission_type: int) -> Any:
        return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)

    def _request(self, up: _Upload, now_s: float) -> Any:
        up.last_request_s = now_s
        return mavlink.MAVLink_mission_request_int_message(
            up.partner[0], up.partner[1], up.next_seq, up.mission_type)

    def _fail_upload(self, up: _Upload, result: int, now_s: float, detail: str) -> list[Any]:
        self._upload_event("refused")
        self.stats.uploads_failed += 1
        self._event(now_s, "upload", up.mission_type, result, up.count, detail)
        return [self._ack(up.partner, result, up.mission_type)]

    def _forced_now(self, items_received: int, count: int) -> bool:
        cfg = self._config
        return (cfg.forced_result is not None
                and min(cfg.forced_result_after_items, count) == items_received)

    # -------------------------------------------------------------- upload

    def _on_count(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        cfg = self._config
        mission_type = int(getattr(msg, "mission_type", MISSION))
        count = int(msg.count)
        if mission_type not in cfg.supported_mission_types:
            self._event(now_s, "upload", mission_type, mavlink.MAV_MISSION_UNSUPPORTED, count,
                        "mission type not supported")
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        up = self._upload
        if up is not None:
            if up.partner != partner:
                self._event(now_s, "upload", mission_type, mavlink.MAV_MISSION_DENIED, count,
                            f"busy with an upload from {up.partner}")
                return [self._ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)]
            if up.mission_type == mission_type and up.count == count and up.next_seq == 0:
                # The same MISSION_COUNT again (resent or duplicated): ask again.
                return [self._request(up, now_s)]
            # The GCS started over: drop the unfinished upload.
            self._upload_event("cancelled")
            self.stats.uploads_failed += 1
            self._event(now_s, "upload", up.mission_type, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        up.count, "replaced by a new MISSION_COUNT")
        self.stats.uploads_started += 1
        if self._forced_now(0, count):
            result = cfg.forced_result
            assert result is not None
            self.stats.uploads_failed += 1
            self._event(now_s, "upload", mission_type, result, count, "forced result")
            return [self._ack(partner, result, mission_type)]
        if count > cfg.capacity:
            self.stats.uploads_failed += 1
            self._event(now_s, "upload", mission_type, mavlink.MAV_MISSION_NO_SPACE, count,
                        f"capacity is {cfg.capacity} items")
            return [self._ack(partner, mavlink.MAV_MISSION_NO_SPACE, mission_type)]
        if count == 0:
            self._store(mission_type, (), ())
            self.stats.uploads_accepted += 1
            self._last_accepted = None
            self._event(now_s, "upload", mission_type, mavlink.MAV_MISSION_ACCEPTED, 0)
            return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]
        if self._in_place(mission_type):
            # ArduPilot: a new mission arriving truncates the stored one to its length.
            self._received[mission_type] = self._received[mission_type][:count]
            self._stored[mission_type] = self._stored[mission_type][:count]
            self.mission_version += 1
        up = _Upload(partner, mission_type, count, now_s, now_s, now_s)
        self._upload_event("count", up)
        return [self._request(up, now_s)]

    def _on_item(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        legacy = _msg_type(msg) == "MISSION_ITEM"
        try:
            item = MissionItemInt.from_message(msg)
        except ItemValueError as exc:
            up = self._upload
            if up is None or up.partner != partner or int(msg.seq) != up.next_seq:
                self.stats.stray_items += 1
                return []
            return self._fail_upload(up, exc.result, now_s, f"item {up.next_seq}: {exc}")
        up = self._upload
        if up is None or up.partner != partner or up.mission_type != item.mission_type:
            last = self._last_accepted
            if (up is None and last is not None and last == (partner, item.mission_type, item.seq + 1)):
                # The final item again: the GCS did not hear our ACK.
                return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, item.mission_type)]
            self.stats.stray_items += 1
            return []
        if item.seq < up.next_seq:
            self.stats.duplicate_items += 1
            return []
        if item.seq > up.next_seq:
            self.stats.out_of_sequence_items += 1
            return [self._request(up, now_s)]
        supported = self._config.supported_frames
        if supported is not None and item.frame not in supported:
            return self._fail_upload(up, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, now_s,
                                     f"item {item.seq} has frame {item.frame}")
        result, kept = self.storage.store(item, legacy=legacy)
        if kept is None:
            return self._fail_upload(up, result, now_s,
                                     f"item {item.seq} refused by the {self.storage.name} storage")
        self.stats.items_received += 1
        up.items.append(item)
        up.kept.append(kept)
        up.last_progress_s = now_s
        if self._in_place(up.mission_type):
            received, stored = list(self._received[up.mission_type]), list(self._stored[up.mission_type])
            if item.seq < len(received):
                received[item.seq], stored[item.seq] = item, kept
            else:
                received.append(item)
                stored.append(kept)
            self._received[up.mission_type], self._stored[up.mission_type] = tuple(received), tuple(stored)
            self.mission_version += 1
        if self._forced_now(up.next_seq, up.count):
            result = self._config.forced_result
            assert result is not None
            return self._fail_upload(up, result, now_s, "forced result")
        if up.next_seq < up.count:
            self._upload_event("item")
            return [self._request(up, now_s)]
        self._upload_event("complete")
        self._store(up.mission_type, tuple(up.items), tuple(up.kept))
        self.stats.uploads_accepted += 1
        self._last_accepted = (up.partner, up.mission_type, up.count)
        self._event(now_s, "upload", up.mission_type, mavlink.MAV_MISSION_ACCEPTED, up.count)
        return [self._ack(up.partner, mavlink.MAV_MISSION_ACCEPTED, up.mission_type)]

    def _in_place(self, mission_type: int) -> bool:
        return mission_type == MISSION and not self.storage.atomic

    def _store(self, mission_type: int, received: tuple[MissionItemInt, ...],
               kept: tuple[MissionItemInt, ...]) -> None:
        self._received[mission_type], self._stored[mission_type] = received, kept
        if mission_type != MISSION:
            return
        self.mission_version += 1
        if self.storage.home_at_seq0:
            # ArduPilot: an upload does not move the current command (clamped to the list).
            self._current_seq = max(0, min(self._current_seq, len(kept) - 1))
            return
        currents = [i for i, item in enumerate(received) if item.current]
        self._current_seq = currents[0] if currents else 0

    # ------------------------------------------------------------ download

    def _on_request_list(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", MISSION))
        if mission_type not in self._config.supported_mission_types:
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        items = self._stored[mission_type]
        self.stats.downloads_started += 1
        if items:
            self._download_event("list", _Download(partner, mission_type, items, now_s))
        else:
            self._download_event("empty_list")
            self._event(now_s, "download", mission_type, mavlink.MAV_MISSION_ACCEPTED, 0)
        return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], len(items),
                                                      mission_type)]

    def _on_request_item(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", MISSION))
        if mission_type not in self._config.supported_mission_types:
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        down = self._download
        if down is not None and down.partner == partner and down.mission_type == mission_type:
            items = down.items
            down.last_activity_s = now_s
        else:
            items = self._stored[mission_type]
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return [self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        reported = self._report(items[seq], _msg_type(msg) == "MISSION_REQUEST_INT")
        if reported is None:
            return [self._ack(partner, mavlink.MAV_MISSION_ERROR, mission_type)]
        self.stats.items_sent += 1
        return [reported.to_message(partner[0], partner[1])]

    def _on_ack(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", MISSION))
        result = int(msg.type)
        down = self._download
        if down is not None and down.partner == partner and down.mission_type == mission_type:
            self._download_event("acked")
            self._event(now_s, "download", mission_type, result, len(down.items))
            return []
        up = self._upload
        if up is not None and up.partner == partner and up.mission_type == mission_type:
            # The GCS gave up (MAVSDK sends OPERATION_CANCELLED when cancelled).
            self._upload_event("cancelled")
            self.stats.uploads_failed += 1
            self._event(now_s, "upload", mission_type, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        up.count, f"GCS sent MISSION_ACK {result_name(result)}")
        return []

    # --------------------------------------------------------------- other

    def _on_clear_all(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", MISSION))
        if mission_type == ALL_TYPES:
            types = tuple(self._config.supported_mission_types)
        elif mission_type in self._config.supported_mission_types:
            types = (mission_type,)
        else:
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        refusal = self.clear_guard() if self.clear_guard is not None and MISSION in types else None
        if refusal is not None:
            self._event(now_s, "clear", mission_type, refusal, 0, "refused while the mission runs")
            return [self._ack(partner, refusal, mission_type)]
        up = self._upload
        if up is not None and up.mission_type in types:
            self._upload_event("cancelled")
            self.stats.uploads_failed += 1
            self._event(now_s, "upload", up.mission_type, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        up.count, "cleared during the upload")
        for t in types:
            self._store(t, (), ())
        self._last_accepted = None
        self._event(now_s, "clear", mission_type, mavlink.MAV_MISSION_ACCEPTED, 0)
        return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    def _on_set_current(self, msg: Any, partner: tuple[int, int], now_s: float) -> list[Any]:
        return self.set_current(int(msg.seq), now_s)[1]

    _HANDLERS = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request_item,
        "MISSION_REQUEST": _on_request_item,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
    }
