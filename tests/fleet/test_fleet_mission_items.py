"""Mission items that fly the schedule, accepted by MAVSDK's QGroundControl importer."""

import math

import numpy as np
import pytest

from arrt_mav.fleet.mission_items import CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LOITER_TIME, departure_time_s, scheduled_items
from arrt_mav.fleet.timing import SpeedModel, schedule
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    ItemOptions,
    items_to_stations,
    plan_document,
    plan_json,
    stations_to_items,
)
from arrt_mav.world import PX4_SITL_HOME

# start on the ground, takeoff to 5 m, two waypoints, landing below the goal
FLOWN = np.array([[0, 0, 0], [0, 0, 5], [20, 10, 8], [40, 0, 8], [40, 0, 0.0]])
STATIONS = np.vstack([FLOWN[:1], FLOWN[2:4]])


def _items(ardupilot_home=False):
    return stations_to_items(STATIONS, PX4_SITL_HOME, ItemOptions(takeoff=True, takeoff_alt_m=5.0, ardupilot_home=ardupilot_home))


def _route(holds):
    return schedule("a", FLOWN, SpeedModel(4.0, 1.5), 0.0, np.array(holds, dtype=float))


def test_a_later_start_is_a_launch_time_not_an_armed_wait_and_the_cruise_speed_follows_the_takeoff():
    route = _route([7.5, 0, 0, 0, 0])
    items = scheduled_items(_items(), route, PX4_SITL_HOME, 4.0)
    assert [i.command for i in items] == [CMD_NAV_TAKEOFF, CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT, CMD_NAV_WAYPOINT, CMD_NAV_LAND]
    assert departure_time_s(route) == 7.5
    assert (items[1].param1, items[1].param2, items[1].param3) == (1.0, 4.0, -1.0)
    assert [i.seq for i in items] == list(range(5)) and [i.current for i in items] == [1, 0, 0, 0, 0]


def test_a_wait_in_the_air_is_a_timed_loiter_at_that_waypoint():
    items = scheduled_items(_items(), _route([0, 0, 3.25, 0, 0]), PX4_SITL_HOME, 4.0)
    commands = [i.command for i in items]
    assert commands == [CMD_NAV_TAKEOFF, CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT, CMD_NAV_LOITER_TIME, CMD_NAV_WAYPOINT, CMD_NAV_LAND]
    loiter = items[3]
    assert loiter.param1 == 3.25 and (loiter.x, loiter.y, loiter.z) == (items[2].x, items[2].y, items[2].z)
    # the flown points are unchanged: the loiter adds a zero-length leg where the vehicle waits
    flown = items_to_stations(items, PX4_SITL_HOME)
    assert np.allclose(flown[[0, 1, 3, 4]], FLOWN[1:], atol=0.02) and np.allclose(flown[2], flown[1])


def test_the_launch_time_counts_from_the_mission_start():
    late = schedule("a", FLOWN, SpeedModel(4.0, 1.5), 10.0, np.array([2.5, 0, 0, 0, 0]))
    items = scheduled_items(_items(), late, PX4_SITL_HOME, 4.0)
    assert departure_time_s(late) == 12.5 and CMD_NAV_DELAY not in [i.command for i in items]


def test_a_hold_no_item_flies_to_is_refused():
    with pytest.raises(ValueError, match="no mission item flies to the hold"):
        scheduled_items(_items(), schedule("a", FLOWN + [1, 0, 0], SpeedModel(), 0.0, np.array([0, 0, 2.0, 0, 0])), PX4_SITL_HOME, 5.0)


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_mavsdk_imports_the_scheduled_plan_item_for_item(mavsdk_importer, firmware):
    items = scheduled_items(_items(ardupilot_home=firmware == "ardupilot"), _route([4.0, 2.0, 3.0, 0, 0]), PX4_SITL_HOME, 4.0)
    doc = plan_document(items, PX4_SITL_HOME, firmware=firmware)
    imported = mavsdk_importer[firmware].import_qgroundcontrol_mission_from_string(plan_json(doc)).mission_items
    assert [i.command for i in imported] == [i.command for i in items]
    for ours, theirs in zip(items, imported):
        assert (theirs.seq, theirs.x, theirs.y, theirs.z) == (ours.seq, ours.x, ours.y, ours.z)
        for n in (1, 2, 3, 4):
            a, b = getattr(ours, f"param{n}"), getattr(theirs, f"param{n}")
            assert (math.isnan(a) and math.isnan(b)) or a == b
