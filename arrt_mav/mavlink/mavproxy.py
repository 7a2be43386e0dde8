"""A MAVProxy module for the arrt-mav daemon: ask for a plan from MAVProxy's console.

    MAV> module load arrt_mav.mavlink.mavproxy
    MAV> arrt plan 47.3979 8.5461 20          # goal: lat, lon (degrees), metres above home
    MAV> arrt status                          # the daemon heard? the last request's progress and answer
    MAV> arrt component 191                   # a daemon of the first release (default 195)

``arrt plan`` sends ``COMMAND_INT`` ``MAV_CMD_NAV_PATHPLANNING`` (81; frame 3, param2 = 1,
param3 = the request id; ``arrt plan LAT LON ALT replace`` sends param2 = 3, replacing a mission
being flown) to (target system, 195), resends it every second until the daemon answers (as the
MAVLink command protocol does), then prints the progress and the final answer with its reason
code's name ("arrt: req 3 ACCEPTED OK 0"). MAVProxy prints the daemon's STATUSTEXTs itself. With
MAVProxy's ``signing key PASSPHRASE`` (the daemon's key file holds SHA-256 of the passphrase),
the request is signed like everything MAVProxy sends.

This file needs MAVProxy (``pip install MAVProxy``); nothing else in arrt_mav imports it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from MAVProxy.modules.lib import mp_module
from pymavlink import mavutil

from arrt_mav.mavlink.requests import Reason

PLANNER_COMPONENT = mavutil.mavlink.MAV_COMP_ID_PATHPLANNER  # 195
COMMAND = mavutil.mavlink.MAV_CMD_NAV_PATHPLANNING  # 81
RESEND_S = 1.0
MAX_SENDS = 10
USAGE = "usage: arrt plan LAT LON ALT [replace] | arrt status | arrt component ID"


@dataclass
class _Request:
    request_id: int
    goal: tuple[float, float, float]
    replace: bool
    sent_s: float
    sends: int = 1
    answered: bool = False
    progress: int = 0
    final: str | None = None  # "ACCEPTED OK 0" once the final COMMAND_ACK came
    history: list[str] = field(default_factory=list)


def _result_name(result: int) -> str:
    entry = mavutil.mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.replace("MAV_RESULT_", "") if entry is not None else str(result)


def _reason_name(code: int) -> str:
    try:
        return Reason(code).name
    except ValueError:
        return str(code)


class ArrtModule(mp_module.MPModule):
    def __init__(self, mpstate) -> None:
        super().__init__(mpstate, "arrt", "arrt-mav planning requests", public=True)
        self.add_command("arrt", self.cmd_arrt, "ask the arrt-mav daemon for a plan", ["<plan|status|component>"])
        self.component = PLANNER_COMPONENT
        self.next_id = int(time.time()) % 100_000  # a restarted MAVProxy does not reuse the last ids
        self.request: _Request | None = None
        self.daemon_heard_s: float | None = None

    # ---------------------------------------------------------------- commands

    def cmd_arrt(self, args: list[str]) -> None:
        if not args:
            print(USAGE)
        elif args[0] == "plan":
            self._plan(args[1:])
        elif args[0] == "status":
            print(self.status_text())
        elif args[0] == "component" and len(args) == 2 and args[1].isdigit() and 1 <= int(args[1]) <= 255:
            self.component = int(args[1])
            print(f"arrt: daemon component {self.component}")
        else:
            print(USAGE)

    def _plan(self, args: list[str]) -> None:
        replace = bool(args) and args[-1] == "replace"
        numbers = args[:-1] if replace else args
        try:
            lat, lon, alt = (float(v) for v in numbers)
        except ValueError:
            print(USAGE)
            return
        if not (all(math.isfinite(v) for v in (lat, lon, alt)) and -90 <= lat <= 90 and -180 <= lon <= 180):
            print("arrt: LAT must be within [-90, 90], LON within [-180, 180], ALT a finite number of metres")
            return
        self.next_id += 1
        self.request = _Request(self.next_id, (lat, lon, alt), replace, time.monotonic())
        self._send()
        print(f"arrt: req {self.next_id} sent to ({self.target_system}, {self.component})")

    def _send(self) -> None:
        r = self.request
        lat, lon, alt = r.goal
        self.master.mav.command_int_send(
            self.target_system, self.component, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, COMMAND, 0, 0,
            0.0, 3.0 if r.replace else 1.0, float(r.request_id), math.nan,
            int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt))

    def status_text(self) -> str:
        heard = ("daemon not heard" if self.daemon_heard_s is None
                 else f"daemon ({self.target_system}, {self.component}) heard {time.monotonic() - self.daemon_heard_s:.0f} s ago")
        r = self.request
        if r is None:
            return f"arrt: {heard}; no request yet"
        state = r.final or (f"in progress {r.progress} %" if r.answered else f"no answer yet ({r.sends} sent)")
        return f"arrt: {heard}; req {r.request_id}: {state}"

    # ---------------------------------------------------------------- MAVLink in

    def idle_task(self) -> None:
        r = self.request
        if r is None or r.answered or r.final is not None:
            return
        if time.monotonic() - r.sent_s >= RESEND_S * r.sends:
            if r.sends >= MAX_SENDS:
                r.final = f"no answer after {r.sends} sends"
                print(f"arrt: req {r.request_id}: {r.final}; is the daemon's GCS link this one?")
                return
            r.sends += 1
            self._send()

    def mavlink_packet(self, m) -> None:
        if m.get_srcComponent() != self.component or m.get_srcSystem() != self.target_system:
            return
        kind = m.get_type()
        if kind == "HEARTBEAT":
            self.daemon_heard_s = time.monotonic()
        elif (kind == "COMMAND_ACK" and m.command == COMMAND and self.request is not None
              and m.target_system in (0, self.settings.source_system)):  # not another GCS's answer
            self._on_ack(m)

    def _on_ack(self, m) -> None:
        r = self.request
        r.answered = True
        if m.result == mavutil.mavlink.MAV_RESULT_IN_PROGRESS:
            if m.progress != r.progress:
                r.progress = int(m.progress)
                print(f"arrt: req {r.request_id}: {r.progress} %")
            return
        final = f"{_result_name(m.result)} {_reason_name(m.result_param2)} {m.result_param2}"
        if final != r.final:
            r.final = final
            print(f"arrt: req {r.request_id} {final}")


def init(mpstate):
    """MAVProxy's entry point (`module load arrt_mav.mavlink.mavproxy`)."""
    return ArrtModule(mpstate)
