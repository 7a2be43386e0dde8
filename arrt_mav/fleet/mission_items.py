"""Mission items that fly the schedule: the holds and the cruise speed of a timed route.

Standard MAVLink items only, so QGroundControl's loader and MAVSDK's importer take the `.plan`:

- DO_CHANGE_SPEED (178) after the takeoff (airborne: before the first waypoint): param1 = 1 (ground speed), param2 = the
  vehicle's speed_mps, param3 = -1 (throttle unchanged). The vertical speeds are parameters of
  the autopilot (docs/fleet.md says which).
- no wait on the ground: a later departure (start_time_s and any wait at the start) is the
  vehicle's launch time (`departure_time_s`, in --json and the intents): its mission is started
  then. An armed vehicle that waits on the ground is disarmed after 10 s (PX4 COM_DISARM_PRFLT,
  ArduPilot DISARM_DELAY), so NAV_DELAY before the takeoff is never written; a fleet planned with
  `hold_after_takeoff` waits in the air above its start instead (a loiter, below).
- a wait at a point in the air: NAV_LOITER_TIME (19) at that point right after the item that
  flies there, param1 = the seconds (param2 0: no heading needed, param3 0: the default radius).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from arrt_mav.fleet.timing import TimedRoute
from arrt_mav.mission import CMD_NAV_TAKEOFF, FRAME_MISSION, MissionItem, has_home_item, items_to_stations, validate_items
from arrt_mav.world import Origin

CMD_NAV_LOITER_TIME = 19
CMD_NAV_DELAY = 93
CMD_DO_CHANGE_SPEED = 178
SPEED_TYPE_GROUND = 1.0
_SAME_POINT_M = 0.05  # items carry lat/lon x 1e7 (~1 cm) and mm altitudes


def _command(command: int, p1: float, p2: float, p3: float, p4: float) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, command, 0, 1, float(p1), float(p2), float(p3), float(p4), 0, 0, 0.0)


def scheduled_items(items: Sequence[MissionItem], route: TimedRoute, origin: Origin, speed_mps: float) -> list[MissionItem]:
    """`items` (from stations_to_items for this route) with the speed item and the route's holds.

    A hold whose point no item flies to raises ValueError: the items are not this route's.
    """
    if not (math.isfinite(speed_mps) and speed_mps > 0):
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
    items = list(items)
    home = has_home_item(items)
    head, body = (items[:1], items[1:]) if home else ([], items)
    holds = route.holds()
    air = [(route.points_m[i], s) for i, s in holds if i != 0]  # a wait at the start is the launch time
    out: list[MissionItem] = []
    speed_item = _command(CMD_DO_CHANGE_SPEED, SPEED_TYPE_GROUND, speed_mps, -1, 0)
    placed_speed = False
    next_hold = 0
    for item in body:
        if item.is_positional and not placed_speed and item.command != CMD_NAV_TAKEOFF:
            out.append(speed_item)  # airborne: before the first leg
            placed_speed = True
        out.append(item)
        if not item.is_positional:
            continue
        if not placed_speed:
            out.append(speed_item)  # after the takeoff climb (which flies at the climb speed)
            placed_speed = True
        position = items_to_stations([item], origin, skip_home=False)[0]
        while next_hold < len(air) and np.linalg.norm(position - air[next_hold][0]) <= _SAME_POINT_M:
            out.append(replace(item, command=CMD_NAV_LOITER_TIME, param1=float(round(air[next_hold][1], 3)), param2=0.0, param3=0.0, param4=0.0))
            next_hold += 1
    if next_hold < len(air):
        p = air[next_hold][0]
        raise ValueError(f"{route.vehicle_id}: no mission item flies to the hold at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m")
    if not placed_speed:
        out.insert(0, speed_item)
    result = head + out
    first = 1 if home and len(result) > 1 else 0
    result = [replace(item, seq=i, current=int(i == first)) for i, item in enumerate(result)]
    validate_items(result)
    return result


def departure_time_s(route: TimedRoute) -> float:
    """When the vehicle leaves its start (seconds from the mission start): its launch time."""
    return route.start_time_s + sum(s for i, s in route.holds() if i == 0)


def route_items(route: TimedRoute, origin: Origin, speed_mps: float, ground_z_m: float = 0.0) -> list[MissionItem]:
    """The items `plan --plan-out` writes for a timed flown route: takeoff when it starts with a
    vertical climb from the ground, landing when it ends with a vertical descent to it, the legs
    between, and the schedule's items (`scheduled_items`)."""
    from arrt_mav.mission import EndAction, ItemOptions, stations_to_items
    from arrt_mav.fleet.timing import distinct_points

    points = distinct_points(route.points_m)
    if len(points) < 2:
        raise ValueError(f"{route.vehicle_id}: a route of one point has no mission")
    on_ground = abs(points[0, 2] - ground_z_m) <= 0.05
    vertical = lambda a, b: float(np.hypot(*(b - a)[:2])) <= 0.05  # noqa: E731
    takeoff = on_ground and len(points) > 2 and vertical(points[0], points[1])
    landing = abs(points[-1, 2] - ground_z_m) <= 0.05 and len(points) > 2 and vertical(points[-2], points[-1])
    stations = points[:-1] if landing else points
    if takeoff:
        stations = np.vstack([stations[:1], stations[2:]]) if len(stations) > 2 else stations
    options = ItemOptions(takeoff=takeoff, takeoff_alt_m=float(points[1, 2] - points[0, 2]) if takeoff else None,
                          ground_z_m=ground_z_m, end_action=EndAction.LAND if landing else EndAction.NONE)
    return scheduled_items(stations_to_items(stations, origin, options), route, origin, speed_mps)
