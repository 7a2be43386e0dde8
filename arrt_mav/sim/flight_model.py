"""A kinematic stand-in for a flying multicopter: armed state, flight mode, flying a mission.

:class:`FlightModel` is sans-IO: :meth:`FlightModel.step` is given the clock and the
mission the vehicle holds (the items as the autopilot reports them) and returns the
MAVLink messages that progress produces (MISSION_CURRENT on a change of item,
MISSION_ITEM_REACHED). It moves in a straight line at ``speed_m_s`` towards the current
item, on a flat-earth approximation around home (fine over a few km), and reaches a
waypoint within its acceptance radius (param2, else ``acceptance_radius_m``).

Flight modes and HEARTBEAT encoding, per autopilot:

* PX4 (``px4_custom_mode.h``): custom_mode = main mode << 16 | sub mode << 24; main
  AUTO = 4 with sub LOITER 3 (Hold), MISSION 4, RTL 5, LAND 6, TAKEOFF 2; POSCTL = 3.
  base_mode has CUSTOM_MODE_ENABLED, and AUTO_ENABLED | GUIDED_ENABLED | STABILIZE_ENABLED in
  the AUTO modes (MANUAL_INPUT | STABILIZE for POSCTL), SAFETY_ARMED when armed.
  "Executing a mission" = AUTO.MISSION.
* ArduPilot Copter (``ArduCopter/mode.h``): custom_mode = the mode number: STABILIZE 0,
  ALT_HOLD 2, AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9. base_mode = CUSTOM_MODE_ENABLED |
  MANUAL_INPUT_ENABLED | STABILIZE_ENABLED, GUIDED_ENABLED in AUTO, GUIDED, LOITER, RTL (never
  AUTO_ENABLED: "does not match what APM does in any mode"), SAFETY_ARMED when armed.
  "Executing a mission" = AUTO.

What each does when the mission is replaced while it flies it (read in their sources):

* PX4: the upload goes to the inactive dataman buffer and is published whole
  (``MavlinkMissionManager::update_active_mission``) with ``current_seq`` = the uploaded
  item marked current. The navigator (``MissionBase::updateMavlinkMission`` ->
  ``onMissionUpdate``) re-runs the feasibility checks and, if the mission mode is active,
  resets its setpoint triplet and flies the new mission at once from that item.
* ArduPilot Copter: items overwrite the stored ones one by one as they arrive
  (``MissionItemProtocol::handle_mission_item``); the running mission keeps its current
  command index. ``ModeAuto`` polls ``AP_Mission_ChangeDetector``, which compares the next
  three nav commands from that index; when they changed it calls
  ``restart_current_nav_cmd()``: the vehicle flies to whatever the new mission holds at the
  same index ("Auto mission changed, restarted command"). A MISSION_CLEAR_ALL is refused
  while the mission runs. So a GCS replacing an ArduPilot mission in flight must set the
  current item itself (MISSION_SET_CURRENT) to fly the new route from its start.

PX4 also runs its navigator's feasibility checks on every new mission
(``MissionFeasibility/FeasibilityChecker.cpp``), which do not refuse the upload (it was
ACCEPTED) but mark the mission invalid with a "Mission rejected: ..." STATUSTEXT; an invalid
mission is not flown ("No valid mission available"). Modelled for a multicopter
(:func:`px4_feasibility`): a mission starting with a landing while landed, a takeoff not above
home (``FeasibilityChecker::checkTakeoff``: relative altitude < FLT_EPSILON), a takeoff that is
not the first position item.

Mission state in MISSION_CURRENT: NOT_STARTED, ACTIVE (flying it), PAUSED (left the mission
mode before the end), COMPLETE; mission_mode 1 in the mission mode, 2 otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import AUTOPILOTS, PX4, profile_for
from arrt_mav.mavlink.mission_protocol import MissionItemInt

EARTH_RADIUS_M = 6378137.0
_FLT_EPSILON = 1.1920929e-07

# PX4 main / sub modes (px4_custom_mode.h).
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER, PX4_AUTO_MISSION, PX4_AUTO_RTL, PX4_AUTO_LAND = 2, 3, 4, 5, 6

# ArduCopter mode numbers (ArduCopter/mode.h).
COPTER_STABILIZE, COPTER_ALT_HOLD, COPTER_AUTO, COPTER_GUIDED = 0, 2, 3, 4
COPTER_LOITER, COPTER_RTL, COPTER_LAND = 5, 6, 9

#: Mode names a test or the CLI may ask for, per autopilot -> custom_mode (the profiles' copter tables).
MODES: dict[str, dict[str, int]] = {p.name: {name: number for number, name in p.modes["copter"].items()}
                                    for p in AUTOPILOTS.values()}
MISSION_MODE = {p.name: p.mission_mode["copter"] for p in AUTOPILOTS.values()}
HOLD_MODE = {p.name: p.hold_mode["copter"] for p in AUTOPILOTS.values()}

_NON_POSITION = frozenset({mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH})
_NAV_POSITION = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
})
_RELATIVE_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})


_NO_POSITION_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_DO_TRIGGER_CONTROL,
    mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_IMAGE_START_CAPTURE, mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
    mavlink.MAV_CMD_VIDEO_START_CAPTURE, mavlink.MAV_CMD_VIDEO_STOP_CAPTURE, mavlink.MAV_CMD_DO_CONTROL_VIDEO,
    mavlink.MAV_CMD_DO_MOUNT_CONFIGURE, mavlink.MAV_CMD_DO_MOUNT_CONTROL, mavlink.MAV_CMD_DO_SET_ROI,
    mavlink.MAV_CMD_DO_SET_ROI_LOCATION, mavlink.MAV_CMD_DO_SET_ROI_NONE, mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    mavlink.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, mavlink.MAV_CMD_DO_VTOL_TRANSITION,
})


def px4_feasibility(items: Sequence[MissionItemInt | None], landed: bool, home_alt_m: float) -> str | None:
    """PX4's multicopter feasibility checks (module docstring): None, or the STATUSTEXT rejecting it.
    PX4 src/modules/navigator/MissionFeasibility/FeasibilityChecker.cpp, FeasibilityChecker::checkTakeoff:
    the takeoff altitude above home must exceed FLT_EPSILON (older releases asked NAV_ACC_RAD + 1 m)."""
    found_position = False
    for index, item in enumerate(items):
        if item is None:
            continue
        if index == 0 and item.command == mavlink.MAV_CMD_NAV_LAND and landed:
            return "Mission rejected: starts with landing"
        if item.command in (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF):
            alt = item.z if item.frame in _RELATIVE_FRAMES else item.z - home_alt_m
            if alt < _FLT_EPSILON:
                return "Mission rejected: Takeoff altitude below home altitude!"
            if found_position:
                return "Mission rejected: takeoff not first waypoint item"
        if item.command not in _NO_POSITION_COMMANDS:
            found_position = True
    return None


def mode_name(autopilot: str, custom_mode: int) -> str | None:
    """The name of a custom_mode (None when it is not one we model)."""
    for name, value in MODES[autopilot].items():
        if value == custom_mode:
            return name
    return None


def base_mode(autopilot: str, custom_mode: int, armed: bool) -> int:
    """HEARTBEAT base_mode as the autopilot encodes it (see the module docstring)."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if profile_for(autopilot).mode_union:  # PX4
        if (custom_mode >> 16) & 0xFF == PX4_MAIN_AUTO:
            flags |= (mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
                      | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        else:
            flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    else:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if custom_mode in (COPTER_AUTO, COPTER_GUIDED, COPTER_LOITER, COPTER_RTL):  # GCS_MAVLINK_Copter
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


@dataclass(frozen=True)
class FlightSettings:
    autopilot: str = PX4.name
    home: tuple[float, float, float] = (47.3977419, 8.5455938, 488.0)  # lat, lon deg, alt m AMSL
    speed_m_s: float = 5.0
    acceptance_radius_m: float = 2.0  # reached within this (ArduPilot WPNAV_RADIUS 2 m; PX4 NAV_ACC_RAD defaults to 10 m)

    def __post_init__(self) -> None:
        if self.autopilot not in MODES:
            raise ValueError(f"autopilot must be one of {sorted(MODES)}, got {self.autopilot!r}")
        if not (self.speed_m_s > 0 and math.isfinite(self.speed_m_s)):
            raise ValueError(f"speed_m_s must be a positive number, got {self.speed_m_s}")
        if not (self.acceptance_radius_m > 0 and math.isfinite(self.acceptance_radius_m)):
            raise ValueError(f"acceptance_radius_m must be > 0 m, got {self.acceptance_radius_m}")


class FlightModel:
    """Armed state, mode, position and mission progress of one vehicle (module docstring)."""

    def __init__(self, settings: FlightSettings = FlightSettings()) -> None:
        self.settings = settings
        self.autopilot = settings.autopilot
        self.home = settings.home
        self.armed = False
        self.custom_mode = MODES[self.autopilot][HOLD_MODE[self.autopilot]]
        self.landed = True
        # Position as east / north / up metres from home.
        self.east_m = self.north_m = self.up_m = 0.0
        self.current_seq = 0
        self.mission_state = mavlink.MISSION_STATE_NOT_STARTED
        self.reached: list[int] = []  # every MISSION_ITEM_REACHED, in order
        self.texts: list[str] = []  # STATUSTEXTs the autopilot would send
        self._last_s: float | None = None
        self._mission_version: int | None = None
        self._watched: tuple[MissionItemInt | None, ...] = ()
        #: PX4: why the navigator rejected the stored mission (None: feasible or ArduPilot).
        self.mission_rejected: str | None = None

    # ------------------------------------------------------------ state

    @property
    def mode(self) -> str | None:
        return mode_name(self.autopilot, self.custom_mode)

    @property
    def in_mission_mode(self) -> bool:
        return self.mode == MISSION_MODE[self.autopilot]

    @property
    def executing_mission(self) -> bool:
        """Armed, airborne or taking off, in the mission mode, mission not complete."""
        return self.armed and self.in_mission_mode and self.mission_state == mavlink.MISSION_STATE_ACTIVE

    def base_mode(self) -> int:
        return base_mode(self.autopilot, self.custom_mode, self.armed)

    def position(self) -> tuple[float, float, float]:
        """lat, lon (degrees), altitude (m AMSL)."""
        lat0, lon0, alt0 = self.home
        lat = lat0 + math.degrees(self.north_m / EARTH_RADIUS_M)
        lon = lon0 + math.degrees(self.east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
        return lat, lon, alt0 + self.up_m

    def set_home(self, home: tuple[float, float, float]) -> None:
        """Move home, keeping the vehicle where it is only when it is airborne."""
        self.home = home
        if self.landed:
            self.east_m = self.north_m = self.up_m = 0.0

    def _enu(self, item: MissionItemInt) -> tuple[float, float, float] | None:
        if item.command in _NON_POSITION:
            return None
        lat0, lon0, alt0 = self.home
        if item.x == 0 and item.y == 0:
            east, north = self.east_m, self.north_m  # no position given: here
        else:
            north = math.radians(item.x / 1e7 - lat0) * EARTH_RADIUS_M
            east = math.radians(item.y / 1e7 - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        up = item.z if item.frame in _RELATIVE_FRAMES else item.z - alt0
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            east, north = self.east_m, self.north_m  # a multicopter climbs straight up
        return east, north, up

    # ---------------------------------------------------------- commands

    def arm(self, arm: bool) -> bool:
        if not arm and not self.landed:
            return False  # no disarming in the air
        self.armed = arm
        return True

    def set_mode(self, custom_mode: int, items: Sequence[MissionItemInt | None] = ()) -> bool:
        """Switch flight mode; False for a mode we do not model or a mission mode without a mission."""
        name = mode_name(self.autopilot, custom_mode)
        if name is None:
            return False
        entering_mission = name == MISSION_MODE[self.autopilot] and not self.in_mission_mode
        if entering_mission and (self._first_real(items) is None or self.mission_rejected):
            self.texts.append("No valid mission available")
            return False
        was_mission = self.in_mission_mode
        self.custom_mode = custom_mode
        if entering_mission:
            self._start_mission(items)
        elif was_mission and not self.in_mission_mode and self.mission_state == mavlink.MISSION_STATE_ACTIVE:
            self.mission_state = mavlink.MISSION_STATE_PAUSED
        return True

    def start_mission(self, items: Sequence[MissionItemInt | None]) -> bool:
        """MAV_CMD_MISSION_START: fly the mission from its first item (arms if needed)."""
        if self._first_real(items) is None or self.mission_rejected:
            self.texts.append("No valid mission available, refusing takeoff" if self.landed
                              else "No valid mission available, loitering")
            return False
        self.armed = True
        self.current_seq = 0
        self.mission_state = mavlink.MISSION_STATE_NOT_STARTED
        self.custom_mode = MODES[self.autopilot][MISSION_MODE[self.autopilot]]
        self._start_mission(items, restart=True)
        return True

    def set_current(self, seq: int, items: Sequence[MissionItemInt | None]) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: fly `seq` next (ArduPilot: 0 means 1)."""
        if profile_for(self.autopilot).home_at_seq0 and seq == 0:
            seq = 1  # AP_Mission::set_current_cmd: index 0 restarts the mission at 1
        if not 0 <= seq < len(items):
            return False
        self.current_seq = seq
        if self.mission_state == mavlink.MISSION_STATE_COMPLETE:
            self.mission_state = mavlink.MISSION_STATE_NOT_STARTED
        if self.in_mission_mode and self.armed:
            self.mission_state = mavlink.MISSION_STATE_ACTIVE
        return True

    def _first_real(self, items: Sequence[MissionItemInt | None]) -> int | None:
        first = profile_for(self.autopilot).mission_seq_first  # ArduPilot's seq 0 is home
        return first if len(items) > first else None

    def _start_mission(self, items: Sequence[MissionItemInt | None], restart: bool = False) -> None:
        first = self._first_real(items)
        assert first is not None
        if restart or self.mission_state == mavlink.MISSION_STATE_COMPLETE:
            self.current_seq = first
        self.current_seq = max(self.current_seq, first)
        self.armed = True
        self.mission_state = mavlink.MISSION_STATE_ACTIVE

    # -------------------------------------------------------------- time

    def mission_replaced(self, items: Sequence[MissionItemInt | None], current_seq: int) -> list[Any]:
        """The stored mission changed (an upload, a clear); `current_seq` is the protocol's."""
        out: list[Any] = []
        profile = profile_for(self.autopilot)
        if profile.checks_mission_on_upload:
            self.mission_rejected = px4_feasibility(items, self.landed, self.home[2]) if items else None
            if self.mission_rejected:
                self.texts.append(self.mission_rejected)
                if self.executing_mission:  # the navigator holds where it is
                    self.custom_mode = MODES[profile.name][HOLD_MODE[profile.name]]
                    self.mission_state = mavlink.MISSION_STATE_PAUSED
                    self.texts.append("No valid mission available, loitering")
                return out
        if not items:
            self.current_seq = 0
            if self.mission_state == mavlink.MISSION_STATE_ACTIVE:
                self.mission_state = mavlink.MISSION_STATE_COMPLETE
            return out
        if profile.flies_new_mission_at_once:
            # PX4's onMissionUpdate: the new mission is flown at once from its current item.
            self.current_seq = min(current_seq, len(items) - 1)
            if self.mission_state == mavlink.MISSION_STATE_COMPLETE and self.in_mission_mode and self.armed:
                self.mission_state = mavlink.MISSION_STATE_ACTIVE
            out.append(self._mission_current_msg(items))
            return out
        # ArduPilot: same index; past the end the mission is complete.
        if self.current_seq >= len(items) and self.mission_state == mavlink.MISSION_STATE_ACTIVE:
            self.mission_state = mavlink.MISSION_STATE_COMPLETE
        watched = tuple(items[self.current_seq:self.current_seq + 3])
        if self.executing_mission and watched != self._watched:
            self.texts.append("Auto mission changed, restarted command")
        self._watched = watched
        return out

    def step(self, now_s: float, items: Sequence[MissionItemInt | None], mission_version: int = 0,
             current_seq: int = 0) -> list[Any]:
        """Advance to `now_s` flying `items`; returns MISSION_CURRENT / MISSION_ITEM_REACHED to send."""
        out: list[Any] = []
        if mission_version != self._mission_version:
            if self._mission_version is not None:
                out.extend(self.mission_replaced(items, current_seq))
            self._mission_version = mission_version
        dt = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        if not self.executing_mission:
            return out
        budget_m = self.settings.speed_m_s * dt
        for _ in range(len(items) + 1):  # do-commands and reached items pass without time
            if self.current_seq >= len(items):
                self._complete()
                break
            item = items[self.current_seq]
            if item is None:
                self._advance(items, out)
                continue
            done, budget_m = self._fly(item, budget_m)
            if not done:
                break
            out.append(mavlink.MAVLink_mission_item_reached_message(self.current_seq))
            self.reached.append(self.current_seq)
            if item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM or not item.autocontinue:
                break  # holds there
            if item.command == mavlink.MAV_CMD_NAV_LAND or item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.landed, self.armed = True, False  # both autopilots disarm after landing
                self.up_m = 0.0
            self._advance(items, out)
            if not self.armed:
                self._complete()
                break
        return out

    def _advance(self, items: Sequence[MissionItemInt | None], out: list[Any]) -> None:
        self.current_seq += 1
        if self.current_seq < len(items):
            out.append(self._mission_current_msg(items))

    def _complete(self) -> None:
        self.mission_state = mavlink.MISSION_STATE_COMPLETE
        self.current_seq = max(0, self.current_seq - 1) if self.current_seq else 0

    def _mission_current_msg(self, items: Sequence[Any]) -> Any:
        return mavlink.MAVLink_mission_current_message(
            self.current_seq, len(items), self.mission_state, 1 if self.in_mission_mode else 2)

    def _fly(self, item: MissionItemInt, budget_m: float) -> tuple[bool, float]:
        """Move towards `item`; (reached, distance budget left)."""
        if item.command not in _NAV_POSITION and item.command not in _NON_POSITION:
            return True, budget_m  # a do-command: done as soon as it starts
        if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            target = (0.0, 0.0, 0.0)
        else:
            target = self._enu(item)
            assert target is not None
        if item.command == mavlink.MAV_CMD_NAV_LAND:
            target = (target[0], target[1], 0.0)  # lands on whatever is below
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF or target[2] > 0:
            self.landed = False
        d = (target[0] - self.east_m, target[1] - self.north_m, target[2] - self.up_m)
        dist = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        exact = item.command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                 mavlink.MAV_CMD_NAV_LOITER_UNLIM)
        radius = 0.0 if exact else (item.param2 if item.command == mavlink.MAV_CMD_NAV_WAYPOINT
                                    and item.param2 > 0 else self.settings.acceptance_radius_m)
        if dist <= radius + 1e-9:
            return True, budget_m
        move = min(budget_m, dist - radius) if radius else min(budget_m, dist)
        f = move / dist
        self.east_m += d[0] * f
        self.north_m += d[1] * f
        self.up_m += d[2] * f
        budget_m -= move
        return (dist - move) <= radius + 1e-9, budget_m
