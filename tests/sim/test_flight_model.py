"""The mock's flight model on a fake clock: modes, flying a mission, set-current, a mission replaced in flight."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.mission_protocol import MissionItemInt
from arrt_mav.sim.flight_model import MODES, FlightModel, FlightSettings, base_mode, mode_name

HOME = (47.3977419, 8.5455938, 488.0)
M_PER_DEG_LAT = math.radians(1) * 6378137.0


def item(seq, command, north_m=0.0, z=10.0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, param2=0.0):
    x = round((HOME[0] + north_m / M_PER_DEG_LAT) * 1e7)
    y = round(HOME[1] * 1e7)
    if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        frame, x, y, z = mavlink.MAV_FRAME_MISSION, 0, 0, 0.0
    return MissionItemInt(seq, frame, command, 0, 1, 0.0, param2, 0.0, math.nan, x, y, z)


def route(first_seq=0, norths=(20.0, 40.0)):
    items = [item(first_seq, mavlink.MAV_CMD_NAV_TAKEOFF, z=10.0)]
    items += [item(first_seq + 1 + i, mavlink.MAV_CMD_NAV_WAYPOINT, n, 10.0) for i, n in enumerate(norths)]
    items.append(item(first_seq + 1 + len(norths), mavlink.MAV_CMD_NAV_LAND, norths[-1], 0.0))
    return items


def ardupilot_route(norths=(20.0, 40.0)):
    home = MissionItemInt(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                          round(HOME[0] * 1e7), round(HOME[1] * 1e7), HOME[2])
    return [home] + route(1, norths)


def fly(model, items, seconds, dt=0.1, t0=0.0, version=0):
    out = []
    steps = int(round(seconds / dt))
    for k in range(steps + 1):
        out += model.step(t0 + k * dt, items, version, model.current_seq)
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_heartbeat_mode_encoding(autopilot):
    m = FlightModel(FlightSettings(autopilot, HOME))
    assert not m.armed and m.mode == {"px4": "AUTO.LOITER", "ardupilot": "LOITER"}[autopilot]
    assert not m.base_mode() & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if autopilot == "px4":
        assert MODES["px4"]["AUTO.MISSION"] == (4 << 16) | (4 << 24)  # main AUTO, sub MISSION
        assert base_mode("px4", MODES["px4"]["AUTO.MISSION"], True) & mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    else:
        assert MODES["ardupilot"]["AUTO"] == 3 and mode_name("ardupilot", 3) == "AUTO"
        assert not base_mode("ardupilot", 3, True) & mavlink.MAV_MODE_FLAG_AUTO_ENABLED  # ArduPilot never sets it
    assert base_mode(autopilot, 0, True) & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert base_mode(autopilot, 0, True) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_flies_a_mission_and_reports_progress(autopilot):
    items = route() if autopilot == "px4" else ardupilot_route()
    m = FlightModel(FlightSettings(autopilot, HOME, speed_m_s=10.0))
    assert m.start_mission(items) and m.executing_mission and m.armed
    first = 0 if autopilot == "px4" else 1  # ArduPilot's seq 0 is home, never flown
    assert m.current_seq == first
    out = fly(m, items, 3.0)
    assert not m.landed and m.reached[0] == first  # the takeoff, reached at 10 m - 2 m acceptance
    out += fly(m, items, 20.0, t0=3.1)
    reached = [o.seq for o in out if o.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(first, len(items)))
    currents = [o.seq for o in out if o.get_type() == "MISSION_CURRENT"]
    assert currents == list(range(first + 1, len(items)))
    assert m.mission_state == mavlink.MISSION_STATE_COMPLETE
    assert m.landed and not m.armed  # landed at the last waypoint and disarmed
    lat, _, alt = m.position()
    assert abs((lat - HOME[0]) * M_PER_DEG_LAT - 40.0) < 0.01 and abs(alt - HOME[2]) < 1e-9


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_set_current_jumps(autopilot):
    items = route() if autopilot == "px4" else ardupilot_route()
    m = FlightModel(FlightSettings(autopilot, HOME, speed_m_s=10.0))
    m.start_mission(items)
    assert m.set_current(len(items) - 2, items) and m.current_seq == len(items) - 2
    assert not m.set_current(len(items), items)
    if autopilot == "ardupilot":
        assert m.set_current(0, items) and m.current_seq == 1  # AP_Mission: 0 restarts at 1


def test_px4_flies_a_replaced_mission_at_once_from_its_current_item():
    m = FlightModel(FlightSettings("px4", HOME, speed_m_s=10.0))
    old = route(norths=(20.0, 40.0, 60.0, 80.0))
    m.start_mission(old)
    fly(m, old, 4.0)
    assert m.current_seq == 2
    new = [item(0, mavlink.MAV_CMD_NAV_WAYPOINT, -30.0, 10.0), item(1, mavlink.MAV_CMD_NAV_LAND, -30.0, 0.0)]
    out = m.step(5.0, new, mission_version=1, current_seq=0)  # the upload marked item 0 current
    assert m.current_seq == 0 and [o.seq for o in out if o.get_type() == "MISSION_CURRENT"] == [0]
    fly(m, new, 10.0, t0=5.1, version=1)
    assert m.landed and m.reached[-2:] == [0, 1]


def test_ardupilot_keeps_the_index_of_a_replaced_mission():
    m = FlightModel(FlightSettings("ardupilot", HOME, speed_m_s=10.0))
    old = ardupilot_route(norths=(20.0, 40.0, 60.0, 80.0))
    m.start_mission(old)
    fly(m, old, 4.0)
    assert m.current_seq == 3
    new = ardupilot_route(norths=(-20.0, -40.0, -60.0, -80.0))
    m.step(5.0, new, mission_version=1, current_seq=3)
    assert m.current_seq == 3 and "Auto mission changed, restarted command" in m.texts
    fly(m, new, 3.0, t0=5.1, version=1)
    lat, _, _ = m.position()
    assert (lat - HOME[0]) * M_PER_DEG_LAT < 20.0  # heading south to the new item 3, not on to item 4
    # ... and only MISSION_SET_CURRENT makes it fly the new route from its start.
    assert m.set_current(1, new) and m.current_seq == 1


def test_mission_mode_needs_a_mission_and_leaving_it_pauses():
    m = FlightModel(FlightSettings("px4", HOME))
    assert not m.set_mode(MODES["px4"]["AUTO.MISSION"], []) and m.texts
    items = route()
    assert m.set_mode(MODES["px4"]["AUTO.MISSION"], items) and m.mission_state == mavlink.MISSION_STATE_ACTIVE
    fly(m, items, 1.0)
    assert m.set_mode(MODES["px4"]["AUTO.LOITER"], items)
    assert m.mission_state == mavlink.MISSION_STATE_PAUSED and not m.executing_mission
    assert not m.arm(False)  # no disarming in the air
    assert not m.set_mode(12345, items)


def test_px4_feasibility_rejects_a_takeoff_not_above_home_and_will_not_fly_it():
    from arrt_mav.sim.flight_model import px4_feasibility

    low = route()
    low[0] = item(0, mavlink.MAV_CMD_NAV_TAKEOFF, z=0.0)  # FeasibilityChecker::checkTakeoff: not above home
    assert px4_feasibility(low, True, HOME[2]) == "Mission rejected: Takeoff altitude below home altitude!"
    shallow = route()
    shallow[0] = item(0, mavlink.MAV_CMD_NAV_TAKEOFF, z=2.5)  # MIN_TAKEOFF_ALT_M: flown (no NAV_ACC_RAD + 1 m rule)
    assert px4_feasibility(shallow, True, HOME[2]) is None
    assert px4_feasibility(route(), True, HOME[2]) is None
    assert "starts with landing" in px4_feasibility([item(0, mavlink.MAV_CMD_NAV_LAND, z=0.0)], True, HOME[2])
    late = [item(0, mavlink.MAV_CMD_NAV_WAYPOINT)] + route(1)
    assert "takeoff not first" in px4_feasibility(late, True, HOME[2])
    m = FlightModel(FlightSettings("px4", HOME))
    m.step(0.0, [], 0)
    m.step(0.1, low, 1)  # the upload: accepted, then rejected by the navigator
    assert m.mission_rejected and m.texts[0].startswith("Mission rejected")
    assert not m.start_mission(low) and not m.armed
