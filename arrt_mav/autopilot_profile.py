"""What each autopilot does with a mission, in one place: PX4 and ArduPilot (Copter, Plane, Rover).

Everything that differs between the firmwares and that the compiler, the read-back, the
uploader, the daemon and the simulated vehicle need is a field of :class:`AutopilotProfile`;
nothing else in the package compares an autopilot's name. From the firmware sources:

| what | PX4 | ArduPilot |
|---|---|---|
| HEARTBEAT.autopilot / QGC firmwareType | 12 (MAV_AUTOPILOT_PX4) | 3 (MAV_AUTOPILOT_ARDUPILOTMEGA) |
| seq 0 | the first item | home (``AP_Mission``: rewritten by the vehicle) |
| frames kept | 6 and 2 as sent, 3 read back as 6 (``mavlink_mission.cpp``) | positional items as 3 or 0 (``mission_cmd_to_mavlink_int``) |
| altitude stored | float32 | whole cm |
| params stored | what was sent (per command, ``autopilot_readback``) | rebuilt per command in 16 bits (``AP_Mission``) |
| NAV_WAYPOINT param2 | the acceptance radius (0: ``NAV_ACC_RAD``, 10 m) | ignored: ``WPNAV_RADIUS`` (2 m by default) |
| armed on the ground, not taking off | disarmed after ``COM_DISARM_PRFLT`` (10 s) | disarmed after ``DISARM_DELAY`` (10 s) |
| a tight corner | a smaller param2 at that waypoint | a stop: a hold time (param1 > 0) is not blended |
| NaN params | kept | refused except a few (``sanity_check_params``) |
| takeoff refused | not above home (``FeasibilityChecker::checkTakeoff``: < FLT_EPSILON; up to 1.13: < NAV_ACC_RAD + 1 m) | not above the vehicle: Copter counts it done at once (Auto mode docs) |
| mission mode | AUTO.MISSION (main 4, sub 4 of ``px4_custom_mode.h``) | AUTO: Copter 3, Plane 10, Rover 10 (``mode.h``) |
| first item flown after MISSION_SET_CURRENT | 0 | 1 |

Plane and Rover differ from the copter in how the vehicle leaves and ends (``VehicleKind``):
a rover neither takes off nor lands and drives on the ground; a fixed-wing takes off along a
climb-out no steeper than ``max_climb_deg`` and lands along a glide slope no steeper than
``max_glide_deg`` (PX4 ``FW_TKO_PITCH_MIN`` 10°, ``FW_LND_ANG`` 5°; ArduPlane
``TKOFF_LVL_PITCH`` 15°, ``LAND_PF_*``/slope about 5°), so a vertical climb or descent is
never written for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from pymavlink.dialects.v20 import common as _mav

__all__ = ["ARDUPILOT", "AUTOPILOTS", "AUTOPILOT_NAMES", "PX4", "AutopilotProfile", "VehicleKind", "profile_for", "profile_from_heartbeat"]


class VehicleKind(str, Enum):
    """How the vehicle moves, for the mission's first and last items."""

    MULTIROTOR = "multirotor"
    FIXED_WING = "fixed-wing"
    VTOL = "vtol"
    ROVER = "rover"

    @property
    def mav_type(self) -> int:
        return {VehicleKind.MULTIROTOR: _mav.MAV_TYPE_QUADROTOR, VehicleKind.FIXED_WING: _mav.MAV_TYPE_FIXED_WING,
                VehicleKind.VTOL: _mav.MAV_TYPE_VTOL_QUADROTOR, VehicleKind.ROVER: _mav.MAV_TYPE_GROUND_ROVER}[self]

    @classmethod
    def from_mav_type(cls, mav_type: int | None) -> "VehicleKind":
        """The kind a HEARTBEAT.type flies as (a multirotor when unknown)."""
        if mav_type == _mav.MAV_TYPE_FIXED_WING:
            return cls.FIXED_WING
        if mav_type in _ROVER_TYPES:
            return cls.ROVER
        if mav_type in _PLANE_TYPES:  # the VTOL types: they take off and land in hover
            return cls.VTOL
        return cls.MULTIROTOR

    @property
    def on_ground(self) -> bool:
        """Drives on the map's floor: planned in 2D, no takeoff or landing."""
        return self is VehicleKind.ROVER

    @property
    def takes_off_along_a_climb_out(self) -> bool:
        """Takes off along a runway or climb-out and lands along a glide slope (FIXED_WING_*_DEG)."""
        return self is VehicleKind.FIXED_WING

    @property
    def climbs_vertically(self) -> bool:
        """Takes off and lands straight up and down (multirotor, VTOL in hover)."""
        return self in (VehicleKind.MULTIROTOR, VehicleKind.VTOL)


#: A fixed-wing's climb-out and glide slope, at most (PX4 FW_TKO_PITCH_MIN 10 deg, FW_LND_ANG 5 deg).
FIXED_WING_CLIMB_DEG = 10.0
FIXED_WING_GLIDE_DEG = 5.0

#: MAV_TYPEs a HEARTBEAT may carry, per kind (for ArduPilot's per-vehicle mode numbers).
_PLANE_TYPES = frozenset({_mav.MAV_TYPE_FIXED_WING, _mav.MAV_TYPE_VTOL_DUOROTOR, _mav.MAV_TYPE_VTOL_QUADROTOR,
                          _mav.MAV_TYPE_VTOL_TILTROTOR})
_ROVER_TYPES = frozenset({_mav.MAV_TYPE_GROUND_ROVER, _mav.MAV_TYPE_SURFACE_BOAT})


@dataclass(frozen=True, eq=False)
class AutopilotProfile:
    """One firmware's mission rules (the module docstring's table). Compare profiles with `is`."""

    name: str
    mav_autopilot: int  # HEARTBEAT.autopilot, and QGC's firmwareType
    home_at_seq0: bool  # seq 0 is home: a home item is prepended, and read back rewritten
    waypoint_radius_param: bool  # NAV_WAYPOINT param2 is that waypoint's acceptance radius
    min_corner_cut_m: float  # the autopilot cuts every corner at least this far (ArduPilot: WPNAV_RADIUS)
    default_acceptance_radius_m: float  # a waypoint's radius without param2 (PX4 NAV_ACC_RAD, ArduPilot WPNAV_RADIUS)
    disarm_on_ground_s: float  # an armed vehicle waiting on the ground is disarmed after this (COM_DISARM_PRFLT, DISARM_DELAY)
    corner_stop_hold_s: float  # a tight corner without a per-waypoint radius: hold this long (a stop)
    nan_params_kept: bool  # NaN ("default") params stored as sent; else refused outside a few
    loiter_yaw_nan_ok: bool  # NAV_LOITER_UNLIM param4 may be NaN
    min_takeoff_climb_m: float  # a NAV_TAKEOFF climbing less is refused or climbed higher by the firmware
    takeoff_rule: str  # the firmware's rule behind min_takeoff_climb_m, in words
    alt_resolution_m: float  # how finely the stored altitude is kept
    readback_frames: str  # "int": the _INT variant of the frame sent; "meaning": relative / absolute only
    autocontinue_kept: bool
    positions_only_for_location_commands: bool  # commands without a location read back at 0, 0, 0
    mission_seq_first: int  # the first item flown (MISSION_SET_CURRENT) after an upload
    checks_mission_on_upload: bool  # PX4's navigator re-runs its feasibility checks on every new mission
    flies_new_mission_at_once: bool  # PX4 flies a replaced mission at once; ArduPilot keeps its command index
    mode_union: bool  # custom_mode is PX4's union (main mode in byte 2, sub mode in byte 3), else a number
    modes: dict[str, dict[int, str]] = field(repr=False)  # vehicle family -> custom_mode -> name
    mission_mode: dict[str, str] = field(repr=False)  # vehicle family -> the mode that flies the mission
    hold_mode: dict[str, str] = field(repr=False)

    def family(self, mav_type: int | None) -> str:
        """Which mode table a HEARTBEAT.type uses: "copter", "plane" or "rover" (PX4: one table)."""
        if mav_type in _PLANE_TYPES:
            return "plane" if "plane" in self.modes else "copter"
        if mav_type in _ROVER_TYPES:
            return "rover" if "rover" in self.modes else "copter"
        return "copter"

    def item_acceptance_radius_m(self, command: int, param2: float) -> float:
        """The radius a mission item is reached within (a NAV_WAYPOINT's param2 where the firmware reads it)."""
        if self.waypoint_radius_param and command == _mav.MAV_CMD_NAV_WAYPOINT and param2 > 0:
            return float(param2)
        return self.default_acceptance_radius_m

    def mode_name(self, custom_mode: int, family: str = "copter") -> str:
        """The name of a HEARTBEAT custom_mode, e.g. "AUTO.MISSION", "MAIN_42", "MODE_99"."""
        table = self.modes[family]
        if custom_mode in table:
            return table[custom_mode]
        if self.mode_union:
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            base = table.get(main << 16, f"MAIN_{main}")
            return f"{table.get(4 << 16 | sub << 24, f'AUTO.SUB_{sub}')}" if main == 4 else base
        return f"MODE_{custom_mode}"

    def corner_radius_m(self, acceptance_radius_m: float) -> float:
        """How far before a bend the vehicle turns when asked for `acceptance_radius_m`."""
        return max(acceptance_radius_m, self.min_corner_cut_m)

    def takeoff_problem(self, climb_m: float) -> str | None:
        """Why the firmware would refuse (or fly otherwise) a NAV_TAKEOFF climbing `climb_m`; None: it flies it."""
        if climb_m < self.min_takeoff_climb_m:
            return f"{self.name} {self.takeoff_rule} (asked {climb_m:g} m)"
        return None


def _px4_modes() -> dict[int, str]:
    main = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
            8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION"}
    auto = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
            9: "PRECLAND", 10: "VTOL_TAKEOFF"}
    table = {m << 16: name for m, name in main.items() if m != 4}
    table.update({(4 << 16) | (s << 24): f"AUTO.{name}" for s, name in auto.items()})
    return table


PX4 = AutopilotProfile(
    name="px4", mav_autopilot=_mav.MAV_AUTOPILOT_PX4, home_at_seq0=False, waypoint_radius_param=True,
    min_corner_cut_m=0.0, default_acceptance_radius_m=10.0, disarm_on_ground_s=10.0, corner_stop_hold_s=0.0, nan_params_kept=True, loiter_yaw_nan_ok=True,
    min_takeoff_climb_m=1.2e-7,
    takeoff_rule="refuses a mission whose takeoff is not above home (FeasibilityChecker::checkTakeoff)",
    alt_resolution_m=1e-3, readback_frames="int", autocontinue_kept=True, positions_only_for_location_commands=False,
    mission_seq_first=0, checks_mission_on_upload=True, flies_new_mission_at_once=True, mode_union=True, modes={"copter": _px4_modes()},
    mission_mode={"copter": "AUTO.MISSION"}, hold_mode={"copter": "AUTO.LOITER"},
)

ARDUPILOT = AutopilotProfile(
    name="ardupilot", mav_autopilot=_mav.MAV_AUTOPILOT_ARDUPILOTMEGA, home_at_seq0=True, waypoint_radius_param=False,
    min_corner_cut_m=2.0, default_acceptance_radius_m=2.0, disarm_on_ground_s=10.0, corner_stop_hold_s=1.0, nan_params_kept=False, loiter_yaw_nan_ok=False,
    min_takeoff_climb_m=0.01,
    takeoff_rule="counts a NAV_TAKEOFF not above the vehicle as done at once (Copter Auto mode), so it never climbs",
    alt_resolution_m=0.01, readback_frames="meaning", autocontinue_kept=False,
    positions_only_for_location_commands=True, mission_seq_first=1, checks_mission_on_upload=False,
    flies_new_mission_at_once=False, mode_union=False,
    modes={
        "copter": {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
                   7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD",
                   17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
                   22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
                   28: "TURTLE"},
        "plane": {0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FLY_BY_WIRE_A",
                  6: "FLY_BY_WIRE_B", 7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER",
                  13: "TAKEOFF", 14: "AVOID_ADSB", 15: "GUIDED", 17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER",
                  20: "QLAND", 21: "QRTL"},
        "rover": {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE",
                  10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED"},
    },
    mission_mode={"copter": "AUTO", "plane": "AUTO", "rover": "AUTO"},
    hold_mode={"copter": "LOITER", "plane": "LOITER", "rover": "HOLD"},
)

AUTOPILOTS: dict[str, AutopilotProfile] = {p.name: p for p in (PX4, ARDUPILOT)}
AUTOPILOT_NAMES: tuple[str, ...] = tuple(AUTOPILOTS)


def profile_for(name: str | AutopilotProfile | None) -> AutopilotProfile:
    """The profile of `name` ("px4", "ardupilot"); None = PX4 (an autopilot not detected yet is built as PX4)."""
    if isinstance(name, AutopilotProfile):
        return name
    if name is None:
        return PX4
    try:
        return AUTOPILOTS[name]
    except KeyError:
        raise ValueError(f"autopilot: expected one of {', '.join(AUTOPILOTS)}, got {name!r}") from None


def profile_from_heartbeat(mav_autopilot: int) -> AutopilotProfile:
    """The profile of a HEARTBEAT's autopilot field: ArduPilot's, else PX4's rules (the stricter default)."""
    return ARDUPILOT if mav_autopilot == ARDUPILOT.mav_autopilot else PX4


def mode_number(profile: AutopilotProfile, name: str, family: str = "copter") -> int:
    """custom_mode of mode `name` (the inverse of the profile's table)."""
    for number, mode in profile.modes[family].items():
        if mode == name:
            return number
    raise ValueError(f"{profile.name} {family}: no mode {name!r}")

