"""A SITL-free mock autopilot over UDP loopback, for tests, demos and the daemon.

The vehicle speaks MAVLink 2 (pymavlink's ``common`` dialect, encoded and decoded
here; the socket is our own so that faults can act on single packets). It stands on
the ground at ``home`` and:

* sends HEARTBEAT at 1 Hz as an autopilot (``MAV_TYPE_QUADROTOR``;
  ``MAV_AUTOPILOT_PX4`` or ``MAV_AUTOPILOT_ARDUPILOTMEGA``), SYS_STATUS, GPS_RAW_INT,
  EXTENDED_SYS_STATE (on ground), HOME_POSITION and MISSION_CURRENT at 1 Hz, and
  GLOBAL_POSITION_INT and ATTITUDE at ``telemetry_hz``;
* answers COMMAND_LONG / COMMAND_INT with COMMAND_ACK: MAV_CMD_REQUEST_MESSAGE (for
  AUTOPILOT_VERSION, HOME_POSITION, MISSION_CURRENT, ...),
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (AUTOPILOT_VERSION with MISSION_INT | MAVLINK2
  | COMMAND_INT | MISSION_FENCE | MISSION_RALLY | ...), MAV_CMD_GET_HOME_POSITION,
  MAV_CMD_DO_SET_HOME, MAV_CMD_DO_SET_MISSION_CURRENT, MAV_CMD_SET_MESSAGE_INTERVAL
  (accepted, not honoured), arm/disarm, MAV_CMD_DO_SET_MODE (and the SET_MODE message)
  and MAV_CMD_MISSION_START; other flight commands (takeoff, land, reposition, ...) are
  DENIED; anything else is UNSUPPORTED. Commands for another component (e.g. the
  planner companion, 195) are left alone;
* answers PING, TIMESYNC and the parameter protocol (a few typical parameters);
* runs the mission protocol of :mod:`arrt_mav.mavlink.mission_protocol` for MISSION,
  FENCE and RALLY, re-requesting lost items every 0.35 s, and stores and reports the
  mission as the firmware does (:mod:`arrt_mav.sim.storage`): ``px4`` as
  PX4 (local frames UNSUPPORTED_FRAME, frames 6/5 read back, params PX4 drops read 0),
  ``ardupilot`` as ArduPilot Copter (frame 3/0 read back, altitude in cm, params rebuilt,
  NaN refused where ``sanity_check_params`` refuses it, seq 0 = home, items written as
  they arrive). ``storage="echo"`` keeps every field exactly as received instead;
  :meth:`MockVehicle.stored_items` is what was received, :meth:`MockVehicle.reported_items`
  what a download returns;
* flies (:mod:`arrt_mav.sim.flight_model`): armed state and flight mode encoded in
  HEARTBEAT base_mode / custom_mode as PX4 or ArduPilot Copter do, and in AUTO.MISSION /
  AUTO it flies the stored mission at ``speed_m_s`` on the real clock, sending
  MISSION_CURRENT on each new item and MISSION_ITEM_REACHED; MISSION_SET_CURRENT and
  DO_SET_MISSION_CURRENT move the current item; a mission replaced in flight is handled
  as each autopilot does (see flight_model). :meth:`MockVehicle.arm`,
  :meth:`MockVehicle.set_mode` and :meth:`MockVehicle.start_mission` do the same as the
  MAVLink commands, for tests.

Faults (:class:`~arrt_mav.sim.faults.FaultSettings`): drop / duplicate / delay of
incoming and outgoing packets, seeded; a forced MAV_MISSION_* result; a capacity;
``silent`` (send nothing). All can be changed while running.

Use it in-process::

    with MockVehicle(MockVehicleConfig(connect_url="udpout://127.0.0.1:14541")) as v:
        ...                       # the client listens on udpin://127.0.0.1:14541
        v.stored_items(0)         # what was uploaded, every MISSION_ITEM_INT field

``start()``/``stop()`` are synchronous and quick (one background thread; ``stop``
joins it), so they can be called from async code too. ``run_mock_vehicle(config)``
(:mod:`arrt_mav.sim.run`) runs one until SIGINT/SIGTERM, for the CLI.

``connect_url`` is given in MAVSDK's form (:mod:`arrt_mav.sim.endpoint`) and maps onto pymavlink's device strings:
``udpout://127.0.0.1:P`` (pymavlink ``udpout:127.0.0.1:P``): the vehicle sends to port P,
where the client listens with MAVSDK ``udpin://127.0.0.1:P``; ``udpin://127.0.0.1:P``
(pymavlink ``udpin:127.0.0.1:P``): the vehicle listens on P (0 picks a free port, see
:attr:`MockVehicle.local_port`) and answers whoever sent last; the client connects with
``udpout://127.0.0.1:P`` and must speak first. Only loopback addresses are accepted.

MAVSDK 4.1 (``pip install mavsdk``, the native ctypes binding), as measured against
this vehicle::

    from mavsdk.asyncio import Mavsdk, Configuration, ComponentType
    from mavsdk.asyncio.plugins.mission_raw import (
        MissionRawAsync, MissionItem, MissionRawError, MissionRawResult)

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    handle = await mavsdk.add_any_connection("udpin://127.0.0.1:14541")  # raises
                                                  # MavsdkConnectionError on a bad URL
    system = await mavsdk.first_autopilot(timeout_s=10.0)   # None on timeout
    mission_raw = MissionRawAsync(system)
    items = [MissionItem(seq=i, frame=6, command=16, current=int(i == 0), autocontinue=1,
                         param1=0.0, param2=2.0, param3=0.0, param4=float("nan"),
                         x=lat_e7, y=lon_e7, z=alt_m, mission_type=0) for i ...]
    await mission_raw.upload_mission(items)            # returns MissionRawResult.SUCCESS
    got = await mission_raw.download_mission()          # list[MissionItem]
    try:
        await mission_raw.upload_mission(items)
    except MissionRawError as e:
        e.result                                        # MissionRawResult.TOO_MANY_MISSION_ITEMS
    mavsdk.destroy()                                    # synchronous; or `async with`

Notes: ``upload_mission`` requires exactly one item with ``current=1``
(CURRENT_INVALID otherwise), consecutive ``seq`` from 0 (INVALID_SEQUENCE) and one
``mission_type`` throughout (MISSION_TYPE_NOT_CONSISTENT) -- checked before anything is
sent; an empty list gives NO_MISSION_AVAILABLE. MAVSDK maps the vehicle's MISSION_ACK
(measured): NO_SPACE -> TOO_MANY_MISSION_ITEMS, ERROR -> PROTOCOL_ERROR, DENIED ->
DENIED, INVALID_SEQUENCE -> INVALID_SEQUENCE, INVALID and INVALID_PARAM1..7 ->
INVALID_ARGUMENT, UNSUPPORTED and UNSUPPORTED_FRAME -> UNSUPPORTED,
OPERATION_CANCELLED -> TRANSFER_CANCELLED, an ACCEPTED before the last item ->
PROTOCOL_ERROR; a silent vehicle -> TIMEOUT after ~2.5 s. MAVSDK times an upload out after 0.5 s without a
request (resending MISSION_COUNT up to 5 times) and gives an item up after 5 sends,
but never resends an item unasked: a lost final MISSION_ACK fails the upload with
TIMEOUT, so an uploader retries and verifies by download. ``upload_geofence`` /
``upload_rally_points`` / ``download_geofence`` / ``download_rallypoints`` /
``clear_mission()`` work the same way. The blocking calls run in the default executor.
MAVSDK's own ids: GROUND_STATION 245/190, COMPANION_COMPUTER 1/195 (the same sysid
as the vehicle; it still works), or ``Configuration.create_manual(sysid, compid,
always_send_heartbeats)`` (which heartbeats as MAV_TYPE_GENERIC; a companion-computer
configuration with its ``system_id`` / ``component_id`` set keeps ONBOARD_CONTROLLER). On connect MAVSDK sends
MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION) and MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
and PINGs.
"""

from __future__ import annotations

import collections
import dataclasses
import heapq
import itertools
import logging
import math
import select
import socket
import struct
import threading
import time
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import profile_for
from arrt_mav.mavlink.mission_protocol import (
    GLOBAL_FRAMES,
    MISSION,
    MissionEvent,
    MissionItemInt,
    MissionProtocol,
    MissionProtocolConfig,
    MissionStats,
)
from arrt_mav.sim import firmware
from arrt_mav.sim.config import MockVehicleConfig, check_home
from arrt_mav.sim.endpoint import bind_ephemeral_except
from arrt_mav.sim.faults import INCOMING, OUTGOING, FaultSettings, LinkFaults, LinkStats
from arrt_mav.sim.firmware import FLAVOURS
from arrt_mav.sim.flight_model import MODES, FlightModel, FlightSettings
from arrt_mav.sim.parameters import ParameterTable
from arrt_mav.sim.storage import storage_for

__all__ = ["MockVehicle"]

log = logging.getLogger(__name__)

_LOOP_PERIOD_S = 0.01

# Commands that would make a real vehicle move: this one stays on the ground.
_FLIGHT_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_DO_PAUSE_CONTINUE, mavlink.MAV_CMD_NAV_WAYPOINT,
})


class _Capture:
    """The ``file`` of a pymavlink MAVLink encoder: keeps the bytes of the last send."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, buf: bytes) -> None:
        self.buf = bytes(buf)



class MockVehicle:
    """The mock autopilot. ``start()`` it (or use ``with``), ``stop()`` it when done."""

    def __init__(self, config: MockVehicleConfig | None = None) -> None:
        self.config = config or MockVehicleConfig()
        self._endpoint = self.config.endpoint
        self._flavour = FLAVOURS[self.config.autopilot]
        self._home = self.config.home
        self._lock = threading.RLock()
        self._link = LinkFaults(self.config.faults)
        storage_name = self.config.storage or self.config.autopilot
        self._protocol = MissionProtocol(
            self._protocol_config(self.config.faults, echo=storage_name == "echo"),
            storage_for(storage_name))
        self._protocol.home = self._home
        self._flight = FlightModel(FlightSettings(self.config.autopilot, self._home, self.config.speed_m_s))
        if not profile_for(self.config.autopilot).flies_new_mission_at_once:
            # ArduPilot's AP_Mission::clear refuses while the mission runs (MissionItemProtocol: ERROR).
            self._protocol.clear_guard = (
                lambda: mavlink.MAV_MISSION_ERROR if self._flight.executing_mission else None)
        self._corrupt_left = self.config.faults.corrupt_uploads
        self._flown_version: int | None = None
        self._flown_items: tuple[Any, ...] = ()
        self._params = ParameterTable(self._flavour, self.config.sysid)
        self._capture = _Capture()
        self._tx = mavlink.MAVLink(self._capture, srcSystem=self.config.sysid,
                                   srcComponent=self.config.compid)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self._queue: list[tuple[float, int, int, Any]] = []
        self._counter = itertools.count()
        self._received: collections.Counter[str] = collections.Counter()
        self._message_intervals: dict[int, float] = {}
        self._sock: socket.socket | None = None
        self._peer: tuple[str, int] | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self.error: BaseException | None = None

    def _protocol_config(self, faults: FaultSettings, echo: bool = True) -> MissionProtocolConfig:
        return MissionProtocolConfig(
            system_id=self.config.sysid, component_id=self.config.compid,
            capacity=faults.capacity, rerequest_interval_s=self.config.rerequest_interval_s,
            transfer_timeout_s=self.config.transfer_timeout_s,
            forced_result=faults.forced_result,
            forced_result_after_items=faults.forced_result_after_items,
            # A firmware storage model decides on frames itself (PX4 and ArduPilot differ).
            supported_frames=GLOBAL_FRAMES if echo else None)

    # ---------------------------------------------------------------- life

    def start(self) -> "MockVehicle":
        """Open the socket and start the vehicle thread. Raises OSError if it cannot bind."""
        if self._thread is not None:
            raise RuntimeError("this MockVehicle was already started; make a new one")
        ep = self._endpoint
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if ep.mode == "udpin":
                sock.bind((ep.host, ep.port))
            else:
                sock = bind_ephemeral_except(sock, ep.host, ep.port)
                self._peer = (ep.host, ep.port)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"mock-vehicle-{self.config.sysid}",
                                        daemon=True)
        self._thread.start()
        log.info("mock vehicle %s sysid %d on %s", self.config.autopilot, self.config.sysid,
                 self.config.connect_url)
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the thread and close the socket. Idempotent."""
        self._stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()

    def __enter__(self) -> "MockVehicle":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def local_port(self) -> int:
        """The UDP port the vehicle's socket is bound to (the listening port for udpin)."""
        if self._sock is None:
            raise RuntimeError("the vehicle is not started")
        return self._sock.getsockname()[1]

    @property
    def peer_url(self) -> str:
        """The MAVSDK URL a client uses to reach this vehicle (real port for udpin:...:0)."""
        ep = self._endpoint
        port = self.local_port if ep.mode == "udpin" else ep.port
        return dataclasses.replace(ep, port=port).peer_url

    # ------------------------------------------------------------- inspect

    def stored_items(self, mission_type: int = MISSION) -> tuple[MissionItemInt, ...]:
        """The stored list of a mission type (0 mission, 1 fence, 2 rally), each item as received."""
        with self._lock:
            return self._protocol.stored_items(mission_type)

    def reported_items(self, mission_type: int = MISSION) -> tuple[MissionItemInt | None, ...]:
        """What a download (MISSION_REQUEST_INT) returns for each stored item, as the firmware reports it."""
        with self._lock:
            return self._protocol.reported_items(mission_type)

    def set_stored_items(self, mission_type: int, items: Any) -> None:
        """Put a list on the vehicle directly (test setup)."""
        with self._lock:
            self._protocol.set_stored_items(mission_type, items)

    def mission_events(self) -> list[MissionEvent]:
        """Finished transfers (uploads, downloads, clears, set-current), oldest first."""
        with self._lock:
            return list(self._protocol.events)

    @property
    def mission_stats(self) -> MissionStats:
        with self._lock:
            return dataclasses.replace(self._protocol.stats)

    @property
    def link_stats(self) -> LinkStats:
        with self._lock:
            return dataclasses.replace(self._link.stats)

    def message_counts(self) -> dict[str, int]:
        """How many of each message type the vehicle has received (after faults)."""
        with self._lock:
            return dict(self._received)

    @property
    def current_seq(self) -> int:
        with self._lock:
            return self._protocol.current_seq

    # ------------------------------------------------------------- control

    @property
    def faults(self) -> FaultSettings:
        return self._link.settings

    def set_faults(self, faults: FaultSettings) -> None:
        """Replace every fault setting at run time."""
        if not isinstance(faults, FaultSettings):
            raise ValueError(f"faults must be a FaultSettings, got {type(faults).__name__}")
        with self._lock:
            self._link.settings = faults
            self._corrupt_left = faults.corrupt_uploads
            self._protocol.reconfigure(
                capacity=faults.capacity, forced_result=faults.forced_result,
                forced_result_after_items=faults.forced_result_after_items)

    def update_faults(self, **changes: Any) -> None:
        """Change some fault settings at run time, e.g. ``update_faults(drop_in=0.2)``."""
        self.set_faults(dataclasses.replace(self.faults, **changes))

    @property
    def silent(self) -> bool:
        return self.faults.silent

    @silent.setter
    def silent(self, value: bool) -> None:
        self.update_faults(silent=bool(value))

    @property
    def home(self) -> tuple[float, float, float]:
        return self._home

    def set_home(self, lat_deg: float, lon_deg: float, alt_m_amsl: float) -> None:
        """Move home (and the vehicle, when it stands on the ground)."""
        with self._lock:
            self._home = check_home((lat_deg, lon_deg, alt_m_amsl))
            self._protocol.home = self._home
            self._flight.set_home(self._home)

    # ------------------------------------------------------------- flight

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._flight.armed

    @property
    def mode(self) -> str | None:
        """The flight mode's name (e.g. "AUTO.MISSION", "AUTO"), None for an unmodelled one."""
        with self._lock:
            return self._flight.mode

    @property
    def position(self) -> tuple[float, float, float]:
        """lat, lon (degrees), altitude (m AMSL) of the vehicle now."""
        with self._lock:
            return self._flight.position()

    @property
    def landed(self) -> bool:
        with self._lock:
            return self._flight.landed

    @property
    def mission_state(self) -> int:
        """MISSION_STATE_* of the flight plan (NOT_STARTED, ACTIVE, PAUSED, COMPLETE)."""
        with self._lock:
            return self._flight.mission_state

    @property
    def reached(self) -> list[int]:
        """Every seq reported in MISSION_ITEM_REACHED so far, in order."""
        with self._lock:
            return list(self._flight.reached)

    def arm(self, arm: bool = True) -> bool:
        with self._lock:
            return self._flight.arm(arm)

    def set_mode(self, name: str) -> bool:
        """Switch to a named mode (flight_model.MODES of this autopilot)."""
        modes = MODES[self.config.autopilot]
        if name not in modes:
            raise ValueError(f"{self.config.autopilot} modes are {sorted(modes)}, got {name!r}")
        with self._lock:
            return self._flight.set_mode(modes[name], self._flight_items())

    def start_mission(self) -> bool:
        """As MAV_CMD_MISSION_START: arm, enter the mission mode, fly from the first item."""
        with self._lock:
            ok = self._flight.start_mission(self._flight_items())
            self._protocol.track_current(self._flight.current_seq)
            return ok

    def _flight_items(self) -> tuple[Any, ...]:
        if self._flown_version != self._protocol.mission_version:
            self._flown_items = self._protocol.reported_items(MISSION)
            self._flown_version = self._protocol.mission_version
        return self._flown_items

    def _set_current(self, seq: int, now: float) -> tuple[bool, list[Any]]:
        ok = self._flight.set_current(seq, self._flight_items())
        if ok:
            self._protocol.track_current(self._flight.current_seq)
        return ok, [self._mission_current()]

    def _mission_current(self) -> Any:
        # PX4 reports a mission its navigator rejected as NO_MISSION (update_mission_state).
        state = mavlink.MISSION_STATE_NO_MISSION if self._flight.mission_rejected else self._flight.mission_state
        return self._protocol.mission_current(state, 1 if self._flight.in_mission_mode else 2)

    def _step_flight(self, now: float) -> None:
        items = self._flight_items()
        out = self._flight.step(now, items, self._protocol.mission_version, self._protocol.current_seq)
        self._protocol.track_current(self._flight.current_seq)
        for msg in out:
            self._emit(msg, now)
        while self._flight.texts:
            text = self._flight.texts.pop(0)
            self._emit(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text.encode()[:50]), now)

    # ---------------------------------------------------------------- loop

    def _now_ms(self, now: float) -> int:
        return int((now - self._t0) * 1000) & 0xFFFFFFFF

    def _now_us(self, now: float) -> int:
        return int((now - self._t0) * 1e6)

    def _run(self) -> None:
        sock = self._sock
        assert sock is not None
        fast_period = 1.0 / self.config.telemetry_hz
        now = time.monotonic()
        next_slow = now
        next_fast = now
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                with self._lock:
                    if now >= next_slow:
                        self._send_slow(now)
                        next_slow = max(next_slow + 1.0, now + 0.5)
                    if now >= next_fast:
                        self._send_fast(now)
                        next_fast = max(next_fast + fast_period, now + fast_period / 2)
                    for msg in self._protocol.tick(now):
                        self._emit(msg, now)
                    self._step_flight(now)
                    self._flush(now)
                wait = min(_LOOP_PERIOD_S, next_slow - now, next_fast - now)
                if self._queue:
                    wait = min(wait, self._queue[0][0] - now)
                try:
                    ready, _, _ = select.select([sock], [], [], max(wait, 0.0))
                except (OSError, ValueError):
                    if self._stop.is_set():
                        break
                    raise
                if ready:
                    self._receive(sock)
        except BaseException as exc:  # keep the error for the owner, end the thread
            if not self._stop.is_set():
                self.error = exc
                log.exception("mock vehicle thread failed")

    def _receive(self, sock: socket.socket) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionError:
                continue  # ICMP port unreachable from an earlier send: nobody listening yet
            except OSError:
                return
            now = time.monotonic()
            with self._lock:
                if self._endpoint.mode == "udpin":
                    self._peer = addr
                try:
                    msgs = self._rx.parse_buffer(data) or []
                except Exception:  # a malformed datagram must not stop the vehicle
                    log.debug("unparsable datagram from %s", addr)
                    continue
                for msg in msgs:
                    if isinstance(msg, mavlink.MAVLink_bad_data):
                        continue
                    for t in self._link.deliveries(INCOMING, msg.get_msgId(), now):
                        if t <= now:
                            self._dispatch(msg, now)
                        else:
                            heapq.heappush(self._queue, (t, next(self._counter), INCOMING, msg))
                self._flush(now)

    def _flush(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, payload = heapq.heappop(self._queue)
            if direction == INCOMING:
                self._dispatch(payload, now)
            else:
                self._sendto(payload)

    def _sendto(self, buf: bytes) -> None:
        sock, peer = self._sock, self._peer
        if sock is None or peer is None:
            return
        try:
            sock.sendto(buf, peer)
        except OSError:
            pass  # nobody listening (yet): UDP has no one to tell

    def _emit(self, msg: Any, now: float) -> None:
        self._tx.send(msg)
        buf = self._capture.buf
        for t in self._link.deliveries(OUTGOING, msg.get_msgId(), now):
            if t <= now:
                self._sendto(buf)
            else:
                heapq.heappush(self._queue, (t, next(self._counter), OUTGOING, buf))

    # ------------------------------------------------------------ telemetry

    def _heartbeat(self) -> Any:
        return firmware.heartbeat(self._flavour, self._flight)

    def _home_position(self, now: float) -> Any:
        return firmware.home_position(self._home, self._now_us(now))

    def _autopilot_version(self) -> Any:
        return firmware.autopilot_version(self._flavour, self.config.sysid)

    def _global_position(self, now: float) -> Any:
        return firmware.global_position(self._flight, self._now_ms(now))

    def _gps_raw(self, now: float) -> Any:
        return firmware.gps_raw(self._home, self._now_us(now))

    def _sys_status(self) -> Any:
        return firmware.sys_status()

    def _message_by_id(self, msgid: int, now: float) -> Any | None:
        makers: dict[int, Callable[[], Any]] = {
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: lambda: self._home_position(now),
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda: self._global_position(now),
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: lambda: self._gps_raw(now),
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
        }
        maker = makers.get(msgid)
        return maker() if maker else None

    def _extended_sys_state(self) -> Any:
        return firmware.extended_sys_state(self._flight)

    def _send_slow(self, now: float) -> None:
        for msg in (self._heartbeat(), self._sys_status(), self._gps_raw(now),
                    self._extended_sys_state(), self._home_position(now),
                    self._mission_current()):
            self._emit(msg, now)

    def _send_fast(self, now: float) -> None:
        self._emit(self._global_position(now), now)
        self._emit(mavlink.MAVLink_attitude_message(self._now_ms(now), 0.0, 0.0, 0.0,
                                                    0.0, 0.0, 0.0), now)

    # ------------------------------------------------------------- dispatch

    def _addressed_to_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.config.sysid) and tc in (0, self.config.compid)

    def _dispatch(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        self._received[kind] += 1
        try:
            out = self._handle(kind, msg, now)
        except (ValueError, OverflowError, TypeError, struct.error) as exc:
            # A field no real sender would put there (NaN id, out-of-range seq): drop the message.
            log.debug("dropped a malformed %s: %s", kind, exc)
            self._received["malformed"] += 1
            return
        for reply in out:
            self._emit(reply, now)

    def _handle(self, kind: str, msg: Any, now: float) -> list[Any]:
        if kind == "MISSION_SET_CURRENT":
            if not self._addressed_to_us(msg):
                return []
            return self._set_current(int(msg.seq), now)[1]
        if kind == "SET_MODE":
            if msg.target_system not in (0, self.config.sysid):
                return []
            self._flight.set_mode(int(msg.custom_mode), self._flight_items())
            return []
        if kind.startswith("MISSION_"):
            accepted = self._protocol.stats.uploads_accepted
            out = self._protocol.handle(msg, now)
            if self._protocol.stats.uploads_accepted != accepted:
                self._after_upload()
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            out = self._on_command(msg, now)
        elif kind == "PING":
            out = self._on_ping(msg)
        elif kind == "TIMESYNC":
            out = self._on_timesync(msg, now)
        elif kind.startswith("PARAM_"):
            out = self._params.handle(msg) if self._addressed_to_us(msg) else []
        else:
            out = []
        return out

    def _on_ping(self, msg: Any) -> list[Any]:
        if msg.target_system != 0 or msg.target_component != 0:
            return []  # a reply to somebody's ping, not a request
        return [mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                             msg.get_srcComponent())]

    def _on_timesync(self, msg: Any, now: float) -> list[Any]:
        if msg.tc1 != 0:
            return []
        return [mavlink.MAVLink_timesync_message(int((now - self._t0) * 1e9) + 1, msg.ts1)]

    def _on_command(self, msg: Any, now: float) -> list[Any]:
        if not self._addressed_to_us(msg):
            return []
        cmd = int(msg.command)
        p1 = msg.param1
        if msg.get_type() == "COMMAND_INT":
            p5, p6, p7 = msg.x / 1e7, msg.y / 1e7, msg.z
        else:
            p5, p6, p7 = msg.param5, msg.param6, msg.param7
        result = mavlink.MAV_RESULT_UNSUPPORTED
        extra: list[Any] = []
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            reply = self._message_by_id(int(p1), now) if math.isfinite(p1) else None
            if reply is not None:
                result, extra = mavlink.MAV_RESULT_ACCEPTED, [reply]
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, extra = mavlink.MAV_RESULT_ACCEPTED, [self._autopilot_version()]
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            result, extra = mavlink.MAV_RESULT_ACCEPTED, [self._home_position(now)]
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            if math.isfinite(p1):
                self._message_intervals[int(p1)] = float(msg.param2)
                result = mavlink.MAV_RESULT_ACCEPTED
            else:
                result = mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok, extra = self._set_current(int(p1), now) if math.isfinite(p1) else (False, [])
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_DO_SET_HOME:
            result = mavlink.MAV_RESULT_ACCEPTED
            if p1 != 1:  # 1: use the current position, which is home already
                try:
                    self.set_home(p5, p6, p7)
                except ValueError:
                    result = mavlink.MAV_RESULT_DENIED
            extra = [self._home_position(now)]
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            ok = self._flight.arm(p1 == 1)
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            custom = self._custom_mode_from_command(msg.param2, msg.param3)
            ok = custom is not None and self._flight.set_mode(custom, self._flight_items())
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_MISSION_START:
            ok = self._flight.start_mission(self._flight_items())
            self._protocol.track_current(self._flight.current_seq)
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        elif cmd in _FLIGHT_COMMANDS:
            result = mavlink.MAV_RESULT_DENIED
        ack = mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent())
        return [ack, *extra]

    def _after_upload(self) -> None:
        events = self._protocol.events
        if not (self._corrupt_left and events and events[-1].kind == "upload" and events[-1].mission_type == MISSION):
            return
        kept = self._protocol.reported_items(MISSION)
        if kept:
            self._corrupt_left -= 1
            seq = 1 if len(kept) > 1 else 0
            self._protocol.alter_kept(MISSION, seq, z=kept[seq].z + 1.0)

    def _custom_mode_from_command(self, param2: float, param3: float) -> int | None:
        """DO_SET_MODE: PX4 param2 = main mode, param3 = sub mode; ArduPilot param2 = mode number."""
        if not (math.isfinite(param2) and math.isfinite(param3)):
            return None
        if profile_for(self.config.autopilot).mode_union:  # PX4
            return (int(param2) & 0xFF) << 16 | (int(param3) & 0xFF) << 24
        return int(param2)

    # ---------------------------------------------------------------- params
