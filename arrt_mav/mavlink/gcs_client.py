"""A small pymavlink ground station for the daemon: tests, the demo and the benchmark use it.

With ``signing_key`` it signs everything it sends and, as pymavlink does, drops every frame
that is not signed with the same key (so it hears a signing daemon only when the daemon signs).

It heartbeats as a GCS (so a daemon listening with ``udpin://`` learns where to answer),
sends a planning request (``COMMAND_INT`` ``MAV_CMD_USER_1``, or ``MAV_CMD_NAV_PATHPLANNING``
with ``command=81``, to (sysid, 195)), retransmits it until the first ACK as the MAVLink command
protocol does, streams the IN_PROGRESS progress and waits for the final ``COMMAND_ACK``; it can
upload a sparse mission to the daemon's component and
download the mission the autopilot holds (routed through the daemon).

URLs are in MAVSDK's form: ``udpout://127.0.0.1:14550`` sends to a daemon's ``--gcs
udpin://127.0.0.1:14550``.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

MAV_CMD_USER_1 = mavlink.MAV_CMD_USER_1
MAV_CMD_NAV_PATHPLANNING = mavlink.MAV_CMD_NAV_PATHPLANNING
RESULT_NAMES = {v: e.name.removeprefix("MAV_RESULT_") for v, e in mavlink.enums["MAV_RESULT"].items()}


class GcsError(Exception):
    """No answer in time, or a protocol step that failed."""


def pymavlink_device(url: str) -> str:
    """A link URL (MAVSDK's or MAVProxy's form, :func:`~arrt_mav.mavlink.links.parse_link_url`) as
    pymavlink's device: 'udpout://127.0.0.1:P' -> 'udpout:127.0.0.1:P', 'tcp://h:5760' -> 'tcp:h:5760',
    'serial:///dev/ttyACM0:921600' -> '/dev/ttyACM0' (the baud: :func:`pymavlink_baud`)."""
    from arrt_mav.mavlink.links import LinkUrlError, parse_link_url

    try:
        spec = parse_link_url(url)
    except LinkUrlError as exc:
        raise ValueError(str(exc)) from None
    if spec.scheme == "serial":
        return spec.path
    scheme = {"udpin": "udpin", "udpout": "udpout", "tcpout": "tcp", "tcpin": "tcpin"}[spec.scheme]
    return f"{scheme}:{spec.host}:{spec.port}"


def pymavlink_baud(url: str) -> int:
    from arrt_mav.mavlink.links import DEFAULT_BAUD, parse_link_url

    spec = parse_link_url(url)
    return spec.baud if spec.scheme == "serial" else DEFAULT_BAUD


@dataclass
class RequestResult:
    """The final COMMAND_ACK of a request, and what came before it."""

    result: int  # MAV_RESULT
    reason: int  # result_param2, a requests.Reason code
    progress: list[int] = field(default_factory=list)  # IN_PROGRESS percentages seen, in order
    texts: list[str] = field(default_factory=list)  # STATUSTEXT from the daemon meanwhile
    latency_s: float = 0.0  # request sent -> final ACK received
    mission_ack: int | None = None  # for a sparse upload: the final MISSION_ACK type

    @property
    def accepted(self) -> bool:
        return self.result == mavlink.MAV_RESULT_ACCEPTED

    @property
    def result_name(self) -> str:
        return RESULT_NAMES.get(self.result, str(self.result))

    def reason_name(self) -> str:
        from arrt_mav.mavlink.requests import Reason

        try:
            return Reason(self.reason).name
        except ValueError:
            return str(self.reason)


class GcsClient:
    """A ground station on one link (UDP, TCP or serial). Use as a context manager, or start() / close()."""

    def __init__(self, url: str = "udpout://127.0.0.1:14550", *, system_id: int = 255, component_id: int = 190,
                 target_system: int = 1, target_component: int = mavlink.MAV_COMP_ID_PATHPLANNER,
                 signing_key: bytes | None = None) -> None:
        self.url = url
        self.signing_key = signing_key  # MAVLink 2 signing: sign what we send, take only signed frames
        self.system_id = system_id
        self.component_id = component_id
        self.target_system = target_system
        self.target_component = target_component
        self._conn: Any = None
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._inbox: queue.Queue = queue.Queue()
        self._heartbeats: dict[tuple[int, int], float] = {}
        self._heartbeat_types: dict[tuple[int, int], int] = {}  # MAV_TYPE of each sender
        self._hb_cond = threading.Condition()
        self.statustexts: list[tuple[int, int, str]] = []  # (sysid, compid, text), all received
        self._chunks: dict[tuple[int, int, int], list[str]] = {}
        self._next_request_id = 1

    # ---------------------------------------------------------------- lifecycle

    def start(self) -> "GcsClient":
        self._conn = mavutil.mavlink_connection(pymavlink_device(self.url), baud=pymavlink_baud(self.url),
                                                source_system=self.system_id, source_component=self.component_id,
                                                dialect="common")
        if self.signing_key is not None:
            self._conn.setup_signing(self.signing_key, sign_outgoing=True)
        self._stop.clear()
        for target in (self._receive_loop, self._heartbeat_loop):
            t = threading.Thread(target=target, daemon=True, name=f"gcs-{target.__name__}")
            t.start()
            self._threads.append(t)
        return self

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads.clear()
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> "GcsClient":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def send(self, msg: Any) -> None:
        with self._send_lock:
            self._conn.mav.send(msg)

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                            mavlink.MAV_STATE_ACTIVE, 3))
            except OSError:
                pass
            self._stop.wait(0.5)

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.05)
            except OSError:
                continue
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if kind == "HEARTBEAT":
                with self._hb_cond:
                    self._heartbeats[src] = time.monotonic()
                    self._heartbeat_types[src] = int(msg.type)
                    self._hb_cond.notify_all()
                continue
            if kind == "STATUSTEXT":
                self._on_statustext(msg, src)
            target = (getattr(msg, "target_system", self.system_id), getattr(msg, "target_component", self.component_id))
            if target[0] in (0, self.system_id) and target[1] in (0, self.component_id):
                self._inbox.put(msg)

    def _on_statustext(self, msg: Any, src: tuple[int, int]) -> None:
        """Collect STATUSTEXT, joining MAVLink 2 chunks (same id, chunk_seq 0, 1, ...) into one text."""
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        text = text.split("\0", 1)[0]
        chunk_id = int(getattr(msg, "id", 0) or 0)
        if chunk_id == 0:
            self.statustexts.append((src[0], src[1], text))
            return
        key = (src[0], src[1], chunk_id)
        parts = self._chunks.setdefault(key, [])
        parts.append(text)
        if len(text) < 50:  # a short (or empty) chunk ends the text
            self.statustexts.append((src[0], src[1], "".join(self._chunks.pop(key))))

    # ---------------------------------------------------------------- helpers

    def heard(self) -> dict[tuple[int, int], float]:
        """(sysid, compid) of everyone heard, with when (monotonic)."""
        with self._hb_cond:
            return dict(self._heartbeats)

    def heartbeat_types(self) -> dict[tuple[int, int], int]:
        """(sysid, compid) -> the MAV_TYPE its last HEARTBEAT gave."""
        with self._hb_cond:
            return dict(self._heartbeat_types)

    def wait_heartbeat(self, system_id: int, component_id: int, timeout_s: float = 20.0) -> None:
        end = time.monotonic() + timeout_s
        with self._hb_cond:
            while (system_id, component_id) not in self._heartbeats:
                left = end - time.monotonic()
                if left <= 0:
                    raise GcsError(f"no HEARTBEAT from ({system_id}, {component_id}) within {timeout_s:g} s")
                self._hb_cond.wait(left)

    def _recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None:
        end = time.monotonic() + timeout_s
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            try:
                msg = self._inbox.get(timeout=left)
            except queue.Empty:
                return None
            if accept(msg):
                return msg

    def drain(self) -> None:
        while not self._inbox.empty():
            self._inbox.get_nowait()

    def _texts_since(self, n: int) -> list[str]:
        return [t for s, c, t in self.statustexts[n:] if (s, c) == (self.target_system, self.target_component)]

    def _wait_final(self, t0: float, timeout_s: float, on_progress: Callable[[int], None] | None,
                    resend: Callable[[], None] | None, text_mark: int, retransmit_s: float = 1.0,
                    command: int = MAV_CMD_USER_1) -> RequestResult:
        progress: list[int] = []
        end = t0 + timeout_s
        got_any = False
        last_send = time.monotonic()
        while True:
            now = time.monotonic()
            if now >= end:
                raise GcsError(f"no final COMMAND_ACK within {timeout_s:g} s (progress {progress})")
            wait = min(end - now, 0.2)
            msg = self._recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
                             and m.get_srcComponent() == self.target_component, wait)
            if msg is None:
                if not got_any and resend is not None and time.monotonic() - last_send >= retransmit_s:
                    resend()  # the request or its first ACK was lost: send it again (same request id)
                    last_send = time.monotonic()
                continue
            got_any = True
            if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
                progress.append(int(msg.progress))
                if on_progress is not None:
                    on_progress(int(msg.progress))
                continue
            settle = time.monotonic() + 0.5  # the daemon's STATUSTEXT goes just before its final ACK
            while not self._texts_since(text_mark) and time.monotonic() < settle:
                time.sleep(0.01)
            return RequestResult(int(msg.result), int(msg.result_param2), progress, self._texts_since(text_mark),
                                 time.monotonic() - t0)

    # ---------------------------------------------------------------- requests

    def new_request_id(self) -> int:
        rid = self._next_request_id
        self._next_request_id += 1
        return rid

    def request_plan(self, goal: Sequence[float], *, frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                     request_id: int | None = None, timeout_s: float = 60.0,
                     on_progress: Callable[[int], None] | None = None,
                     target: tuple[int, int] | None = None, replace_in_flight: bool = False,
                     command: int = MAV_CMD_USER_1) -> RequestResult:
        """Ask for a plan to `goal` and wait for the final ACK.

        frame 3 / 6: goal = (lat_deg, lon_deg, alt_rel_m); 0: (lat_deg, lon_deg, alt_amsl_m);
        1: (north_m, east_m, down_m). replace_in_flight: replace the mission even while the
        vehicle flies it. command: 31010 (MAV_CMD_USER_1) or 81 (MAV_CMD_NAV_PATHPLANNING).
        """
        msg = self.request_message(goal, frame=frame, request_id=request_id, target=target,
                                   replace_in_flight=replace_in_flight, command=command)
        self.drain()
        mark = len(self.statustexts)
        t0 = time.monotonic()
        self.send(msg)
        return self._wait_final(t0, timeout_s, on_progress, lambda: self.send(msg), mark, command=command)

    def request_plan_when_vehicle_known(self, goal: Sequence[float], *, wait_s: float = 60.0, pause_s: float = 0.2,
                                        **request_kw: Any) -> RequestResult:
        """:meth:`request_plan`, asked again while the daemon answers NO_VEHICLE or NO_POSITION (it
        has not yet heard the vehicle or its position) or WARMING_UP (its planner is still being
        compiled), for up to `wait_s`; the last answer."""
        from arrt_mav.mavlink.requests import Reason

        deadline = time.monotonic() + wait_s
        while True:
            result = self.request_plan(goal, **request_kw)
            if (result.reason not in (Reason.NO_POSITION, Reason.NO_VEHICLE, Reason.WARMING_UP)
                    or time.monotonic() > deadline):
                return result
            time.sleep(pause_s)

    def request_message(self, goal: Sequence[float], *, frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                        request_id: int | None = None, target: tuple[int, int] | None = None,
                        replace_in_flight: bool = False, command: int = MAV_CMD_USER_1) -> Any:
        """The COMMAND_INT of a request (see request_plan), to send yourself. MAV_CMD_USER_1 carries
        the request id in param1 and param2 = 1 to replace a flown mission; MAV_CMD_NAV_PATHPLANNING
        the id in param3 and param2 = 1 (plan) or 3 (plan, replacing a flown mission)."""
        rid = self.new_request_id() if request_id is None else request_id
        a, b, c = (float(v) for v in goal)
        if frame == mavlink.MAV_FRAME_LOCAL_NED:
            x, y = int(round(a * 1e4)), int(round(b * 1e4))
        else:
            x = int(round(a * 1e7)) if math.isfinite(a) else 0
            y = int(round(b * 1e7)) if math.isfinite(b) else 0
        ts, tc = target or (self.target_system, self.target_component)
        if command == MAV_CMD_NAV_PATHPLANNING:
            params = (0.0, 3.0 if replace_in_flight else 1.0, float(rid), math.nan)  # param4: no yaw at the goal
        else:
            params = (float(rid), 1.0 if replace_in_flight else 0.0, 0.0, 0.0)
        return mavlink.MAVLink_command_int_message(ts, tc, frame, command, 0, 0, *params, x, y, c)

    def wait_ack(self, timeout_s: float = 10.0, final_only: bool = False) -> Any | None:
        """The next COMMAND_ACK for MAV_CMD_USER_1 from the daemon (None on timeout)."""
        end = time.monotonic() + timeout_s
        while True:
            msg = self._recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV_CMD_USER_1
                             and m.get_srcComponent() == self.target_component, max(0.0, end - time.monotonic()))
            if msg is None or not final_only or msg.result != mavlink.MAV_RESULT_IN_PROGRESS:
                return msg

    def upload_sparse(self, waypoints: Sequence[Sequence[float]], *, frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                      timeout_s: float = 60.0, on_progress: Callable[[int], None] | None = None) -> RequestResult:
        """Upload NAV_WAYPOINTs to the daemon's component and wait for the planning result (final COMMAND_ACK).

        frame 6: (lat_deg, lon_deg, alt_rel_m) each; frame 1: (north_m, east_m, down_m).
        """
        mark = len(self.statustexts)
        t0 = time.monotonic()
        commands = [mavlink.MAV_CMD_NAV_WAYPOINT] * len(waypoints)
        # Refused: the MISSION_ACK says so, and the daemon also sends the final COMMAND_ACK with the reason.
        ack_type = self.upload_mission(waypoints, commands, frame=frame, timeout_s=min(timeout_s, 20.0))
        result = self._wait_final(t0, timeout_s, on_progress, None, mark)
        result.mission_ack = ack_type
        return result

    def upload_mission(self, points: Sequence[Sequence[float]], commands: Sequence[int], *,
                       frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, target_component: int | None = None,
                       timeout_s: float = 20.0) -> int | None:
        """Upload one item per point with its command (a drawn mission, as QGroundControl's Upload) to
        `target_component` (default the daemon's; 1 = the autopilot, routed through the daemon); the
        final MISSION_ACK type, or None when none came."""
        component = self.target_component if target_component is None else target_component
        items = []
        for seq, ((a, b, c), command) in enumerate(zip(points, commands)):
            scale = 1e4 if frame == mavlink.MAV_FRAME_LOCAL_NED else 1e7
            items.append(mavlink.MAVLink_mission_item_int_message(
                self.target_system, component, seq, frame, int(command), int(seq == 0), 1,
                0.0, 0.0, 0.0, math.nan, int(round(a * scale)), int(round(b * scale)), float(c), 0))
        self.drain()
        count = mavlink.MAVLink_mission_count_message(self.target_system, component, len(items), 0)
        self.send(count)
        return self._serve_items(items, count, deadline=time.monotonic() + timeout_s, component=component)

    def upload_fence(self, items: Sequence[tuple[int, float, float, float]], timeout_s: float = 20.0) -> int | None:
        """Upload a fence (MAV_MISSION_TYPE_FENCE) to the autopilot, routed through the daemon, as QGroundControl's
        geofence upload: (command 5000-5004, param1 = vertex count or radius m, lat_deg, lon_deg) per item; the final
        MISSION_ACK type, or None when none came."""
        fence, autopilot = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_COMP_ID_AUTOPILOT1
        messages = [mavlink.MAVLink_mission_item_int_message(
            self.target_system, autopilot, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, int(command), 0, 1,
            float(param1), 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), 0.0, fence)
            for seq, (command, param1, lat, lon) in enumerate(items)]
        self.drain()
        count = mavlink.MAVLink_mission_count_message(self.target_system, autopilot, len(messages), fence)
        self.send(count)
        return self._serve_items(messages, count, deadline=time.monotonic() + timeout_s, component=autopilot)

    def _serve_items(self, items: list[Any], count_msg: Any, deadline: float, component: int | None = None) -> int | None:
        tc = self.target_component if component is None else component
        while time.monotonic() < deadline:
            msg = self._recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
                             and m.get_srcComponent() == tc, 0.5)
            if msg is None:
                self.send(count_msg)  # nothing asked yet: the count was lost
                continue
            if msg.get_type() == "MISSION_ACK":
                return int(msg.type)
            if 0 <= msg.seq < len(items):
                self.send(items[msg.seq])
        raise GcsError("mission upload did not finish")

    def download_mission(self, target_component: int = mavlink.MAV_COMP_ID_AUTOPILOT1, timeout_s: float = 20.0,
                         mission_type: int = 0) -> list[Any]:
        """The mission held by (target_system, target_component), as MISSION_ITEM_INT messages."""
        ts = self.target_system
        end = time.monotonic() + timeout_s
        self.drain()

        def from_target(kinds: tuple[str, ...]) -> Callable[[Any], bool]:
            return lambda m: m.get_type() in kinds and m.get_srcComponent() == target_component and m.get_srcSystem() == ts

        count = None
        while count is None:
            if time.monotonic() > end:
                raise GcsError("no MISSION_COUNT")
            self.send(mavlink.MAVLink_mission_request_list_message(ts, target_component, mission_type))
            msg = self._recv(from_target(("MISSION_COUNT",)), 0.5)
            if msg is not None:
                count = int(msg.count)
        items: list[Any] = []
        while len(items) < count:
            if time.monotonic() > end:
                raise GcsError(f"download stalled at item {len(items)} of {count}")
            self.send(mavlink.MAVLink_mission_request_int_message(ts, target_component, len(items), mission_type))
            msg = self._recv(from_target(("MISSION_ITEM_INT", "MISSION_ACK")), 0.5)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                raise GcsError(f"download refused: MISSION_ACK {msg.type}")
            if msg.seq == len(items):
                items.append(msg)
        self.send(mavlink.MAVLink_mission_ack_message(ts, target_component, mavlink.MAV_MISSION_ACCEPTED, mission_type))
        return items


__all__ = ["GcsClient", "GcsError", "RequestResult", "pymavlink_device"]
