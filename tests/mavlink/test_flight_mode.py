"""HEARTBEAT base_mode / custom_mode decoding per autopilot."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.flight_mode import decode_heartbeat, px4_custom_mode

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_px4_custom_mode_layout_matches_px4s_union():
    # px4_custom_mode.h: uint16 reserved, uint8 main_mode, uint8 sub_mode (little endian)
    assert px4_custom_mode(4, 4) == 0x04040000
    assert px4_custom_mode(3) == 0x00030000
    with pytest.raises(ValueError):
        px4_custom_mode(256)


@pytest.mark.parametrize("main, sub, name, mission", [
    (4, 4, "AUTO.MISSION", True),
    (4, 3, "AUTO.LOITER", False),
    (4, 5, "AUTO.RTL", False),
    (3, 0, "POSCTL", False),
    (6, 0, "OFFBOARD", False),
    (42, 0, "MAIN_42", False),
])
def test_px4_modes(main, sub, name, mission):
    mode = decode_heartbeat("px4", ARMED | CUSTOM, px4_custom_mode(main, sub))
    assert (mode.name, mode.armed, mode.executing_mission) == (name, True, mission)


def test_px4_mission_mode_disarmed_is_not_executing():
    mode = decode_heartbeat("px4", CUSTOM, px4_custom_mode(4, 4))
    assert mode.name == "AUTO.MISSION" and not mode.armed and not mode.executing_mission


@pytest.mark.parametrize("number, name, mission", [(3, "AUTO", True), (5, "LOITER", False), (4, "GUIDED", False),
                                                   (6, "RTL", False), (99, "MODE_99", False)])
def test_arducopter_modes(number, name, mission):
    mode = decode_heartbeat("ardupilot", ARMED | CUSTOM, number, mavlink.MAV_TYPE_QUADROTOR)
    assert (mode.name, mode.executing_mission) == (name, mission)


def test_arduplane_numbers_differ_from_copter():
    plane = decode_heartbeat("ardupilot", ARMED | CUSTOM, 10, mavlink.MAV_TYPE_FIXED_WING)
    copter_3 = decode_heartbeat("ardupilot", ARMED | CUSTOM, 3, mavlink.MAV_TYPE_QUADROTOR)
    plane_3 = decode_heartbeat("ardupilot", ARMED | CUSTOM, 3, mavlink.MAV_TYPE_FIXED_WING)
    assert plane.name == "AUTO" and plane.executing_mission
    assert copter_3.executing_mission and not plane_3.executing_mission and plane_3.name == "TRAINING"


def test_without_custom_mode_flag_the_mode_is_unknown():
    mode = decode_heartbeat("px4", ARMED, px4_custom_mode(4, 4))
    assert mode.name == "UNKNOWN" and mode.armed and not mode.executing_mission


def test_unknown_autopilot_is_refused():
    with pytest.raises(ValueError, match="px4, ardupilot"):
        decode_heartbeat("inav", 0, 0)
