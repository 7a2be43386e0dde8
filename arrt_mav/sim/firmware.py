"""What the mock autopilot says about itself: identity, capabilities, sensors and the status messages.

A :class:`Flavour` is one firmware's identity (MAV_AUTOPILOT, version, how integer parameters
travel, a few typical parameters). The message builders below are pure functions of the
vehicle's state and a clock value, so the vehicle loop only decides when to send them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.autopilot_profile import ARDUPILOT, PX4
from arrt_mav.sim.flight_model import FlightModel

__all__ = [
    "CAPABILITIES", "FLAVOURS", "Flavour", "autopilot_version", "extended_sys_state",
    "global_position", "gps_raw", "heartbeat", "home_position", "sys_status",
]

Home = tuple[float, float, float]

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)

SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)


def _sw_version(major: int, minor: int, patch: int) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL


@dataclass(frozen=True)
class Flavour:
    """One firmware's identity as the mock autopilot presents it."""

    autopilot: int
    sw_version: int
    int_param_encoding: str  # "bytewise" (PX4) or "c_cast" (ArduPilot)
    params: tuple[tuple[str, float, int], ...]  # name, value, MAV_PARAM_TYPE


REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT8 = mavlink.MAV_PARAM_TYPE_INT8

FLAVOURS = {
    # The flight mode (PX4 Hold, ArduCopter LOITER at start) is the flight model's.
    PX4.name: Flavour(mavlink.MAV_AUTOPILOT_PX4, _sw_version(1, 15, 4),
                   "bytewise",
                   (("MIS_TAKEOFF_ALT", 2.5, REAL32), ("NAV_ACC_RAD", 10.0, REAL32),
                    ("MPC_XY_CRUISE", 5.0, REAL32), ("MIS_DIST_1WP", 900.0, REAL32),
                    ("SYS_AUTOSTART", 4001, INT32), ("MAV_SYS_ID", -1, INT32))),
    ARDUPILOT.name: Flavour(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, _sw_version(4, 5, 7),
                         "c_cast",
                         (("WPNAV_SPEED", 500.0, REAL32), ("WPNAV_RADIUS", 200.0, REAL32),
                          ("RTL_ALT", 1500, INT16), ("FRAME_CLASS", 1, INT8),
                          ("SYSID_THISMAV", -1, INT16))),
}


def heartbeat(flavour: Flavour, flight: FlightModel) -> Any:
    state = mavlink.MAV_STATE_ACTIVE if flight.armed else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, flavour.autopilot, flight.base_mode(), flight.custom_mode, state, 3)


def home_position(home: Home, time_usec: int) -> Any:
    lat, lon, alt = home
    return mavlink.MAVLink_home_position_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec)


def autopilot_version(flavour: Flavour, sysid: int) -> Any:
    uid = (0x4D4F434B << 32) | sysid  # "MOCK"
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, flavour.sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid)


def global_position(flight: FlightModel, time_boot_ms: int) -> Any:
    lat, lon, alt = flight.position()
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000)), int(round(flight.up_m * 1000)), 0, 0, 0, 0)


def gps_raw(home: Home, time_usec: int) -> Any:
    lat, lon, alt = home
    return mavlink.MAVLink_gps_raw_int_message(
        time_usec, mavlink.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)),
        int(round(lon * 1e7)), int(round(alt * 1000)), 80, 120, 0, 0, 12)


def sys_status() -> Any:
    return mavlink.MAVLink_sys_status_message(SENSORS, SENSORS, SENSORS, 100, 12600, -1, 100, 0, 0, 0, 0, 0, 0)


def extended_sys_state(flight: FlightModel) -> Any:
    landed = mavlink.MAV_LANDED_STATE_ON_GROUND if flight.landed else mavlink.MAV_LANDED_STATE_IN_AIR
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
