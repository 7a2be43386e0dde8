"""The vehicle's own fence: downloaded MAV_MISSION_TYPE_FENCE items (as PX4 and ArduPilot store and report
them) become fence zones and then full-height prisms of the map; a bad fence is refused, zone by zone."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.collision import path_collision_free
from arrt_mav.mavlink.mission_protocol import MissionItemInt
from arrt_mav.sim.storage import storage_for
from arrt_mav.vehicle_fence import (CIRCLE_EXCLUSION, CIRCLE_INCLUSION, POLYGON_EXCLUSION, POLYGON_INCLUSION,
                                    RETURN_POINT, fence_from_items, fence_prisms, fenced_mission, is_fence_prism)
from arrt_mav.world import parse_mission
from import_files import ORIGIN, lat_lon, rectangle

FENCE = mavlink.MAV_MISSION_TYPE_FENCE


def _mission():
    return parse_mission({"name": "fence-test", "origin": {"lat": ORIGIN[0], "lon": ORIGIN[1], "alt": ORIGIN[2]},
                          "bounds": {"min": [-60, -60, 0], "max": [60, 60, 40]},
                          "vehicles": [{"id": "uav1", "start": [-50, -50, 0], "goal": [50, 50, 10]}]},
                         "<test>", Path("."))


def _item(seq: int, command: int, param1: float, x_m: float, y_m: float, frame: int = 6) -> MissionItemInt:
    lat, lon = lat_lon(x_m, y_m)
    return MissionItemInt(seq, frame, command, 0, 1, param1, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                          0.0, FENCE)


def _polygon(command: int, points, first: int = 0) -> list[MissionItemInt]:
    return [_item(first + k, command, float(len(points)), x, y) for k, (x, y) in enumerate(points)]


def _stored(items, autopilot: str) -> list[MissionItemInt]:
    """What a download returns after this fence was uploaded to `autopilot` (the mock's storage model)."""
    storage = storage_for(autopilot)
    out = []
    for item in items:
        result, kept = storage.store(item)
        assert result == mavlink.MAV_MISSION_ACCEPTED, (autopilot, item, result)
        out.append(storage.report(kept, home=(ORIGIN[0], ORIGIN[1], ORIGIN[2])))
    return out


def _inside(prisms, x: float, y: float, z: float = 10.0) -> list[str]:
    return [p.name for p in prisms if p.contains(np.array([x, y, z]))]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_an_exclusion_polygon_and_circle_become_full_height_prisms(autopilot):
    items = (_polygon(POLYGON_EXCLUSION, rectangle(-10, -10, 10, 10))
             + [_item(4, CIRCLE_EXCLUSION, 8.0, 30, 30), _item(5, RETURN_POINT, 0.0, -40, -40)])
    fence = fence_from_items(_stored(items, autopilot))
    assert fence.ok and len(fence.zones) == 2, fence.describe()
    assert [z.inclusion for z in fence.zones] == [False, False]
    assert fence.zones[1].radius_m == 8.0 and fence.zones[0].where == "fence items 0-3"
    mission = _mission()
    prisms, problems = fence_prisms(fence, mission)
    assert not problems and len(prisms) == 2
    assert all(p.z_min_m == 0.0 and p.z_max_m == 40.0 for p in prisms)  # the map's floor to its ceiling
    assert _inside(prisms, 0, 0, 39.9) and _inside(prisms, 9.9, -9.9)
    assert not _inside(prisms, 10.2, 0)
    # the circle's polygon circumscribes it: every point of the circle is inside, a point 0.2 m beyond is not
    for angle in np.linspace(0, 2 * math.pi, 37):
        assert _inside(prisms, 30 + 7.999 * math.cos(angle), 30 + 7.999 * math.sin(angle))
    assert not _inside(prisms, 30 + 8.6, 30)
    world = fenced_mission(mission, prisms).world
    assert all(is_fence_prism(p) for p in world.prisms)
    assert not path_collision_free(world, np.array([[-30.0, 0.0, 10.0], [30.0, 0.0, 10.0]]))  # through the polygon
    assert path_collision_free(world, np.array([[-30.0, -20.0, 10.0], [30.0, -20.0, 10.0]]))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_inclusion_zones_bound_the_route(autopilot):
    items = _polygon(POLYGON_INCLUSION, rectangle(-40, -40, 40, 40)) + [_item(4, CIRCLE_INCLUSION, 45.0, 0, 0)]
    fence = fence_from_items(_stored(items, autopilot))
    assert fence.ok and [z.inclusion for z in fence.zones] == [True, True]
    prisms, problems = fence_prisms(fence, _mission())
    assert not problems and prisms
    # inside both: free; outside the square (though in the circle), or outside the circle: a fence prism
    assert not _inside(prisms, 0, 0) and not _inside(prisms, 39.5, 0) and not _inside(prisms, 30, 30)
    assert _inside(prisms, 41, 0) and _inside(prisms, 0, -50) and _inside(prisms, 39, 39)  # 39,39 is beyond r=45
    assert all(p.name.startswith("vehicle fence: outside-fence") for p in prisms)


def test_both_autopilots_report_what_the_zones_are_read_from():
    items = _polygon(POLYGON_EXCLUSION, rectangle(-10, -10, 10, 10)) + [_item(4, CIRCLE_INCLUSION, 30.25, 0, 0)]
    px4, ap = _stored(items, "px4"), _stored(items, "ardupilot")
    assert [i.frame for i in px4] == [mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT] * 5  # PX4 keeps the frame
    assert [i.frame for i in ap] == [mavlink.MAV_FRAME_GLOBAL] * 5 and all(i.z == 0 for i in ap)  # zeroed packet
    assert ap[0].x == items[0].x and ap[0].seq == 0  # no home at seq 0 in a fence
    assert fence_from_items(px4).zones == fence_from_items(ap).zones


def test_ardupilot_refuses_what_it_cannot_store():
    storage = storage_for("ardupilot")
    assert storage.store(_item(0, POLYGON_EXCLUSION, 256.0, 0, 0))[0] == mavlink.MAV_MISSION_INVALID_PARAM1
    assert storage.store(_item(0, POLYGON_EXCLUSION, 4.0, 0, 0, frame=1))[0] == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert storage.store(_item(0, 16, 0.0, 0, 0))[0] == mavlink.MAV_MISSION_UNSUPPORTED


def test_a_bad_fence_is_refused_whole_naming_each_bad_zone():
    good = _polygon(POLYGON_EXCLUSION, rectangle(-10, -10, 10, 10))
    short = _polygon(POLYGON_INCLUSION, rectangle(-40, -40, 40, 40), first=4)[:3]  # says 4 vertices, has 3
    two = [dataclasses.replace(i, param1=2.0) for i in _polygon(POLYGON_EXCLUSION, [(0, 0), (5, 5)], first=7)]
    circle = _item(9, CIRCLE_EXCLUSION, 0.0, 20, 20)
    mixed = _polygon(POLYGON_EXCLUSION, rectangle(20, 20, 30, 30), first=10)
    mixed[2] = dataclasses.replace(mixed[2], command=POLYGON_INCLUSION)
    far = dataclasses.replace(_item(14, CIRCLE_EXCLUSION, 5.0, 0, 0), x=950_000_000)
    fence = fence_from_items(good + short + two + [circle] + mixed + [far])
    assert not fence.ok and fence.zones == ()
    text = fence.describe()
    for where in ("fence items 4-6: a polygon of 4 vertices ends after 3", "fence item 7: polygon vertex count",
                  "fence item 9: circle radius", "fence items 10-11: a polygon of 4 vertices ends after 2",
                  "fence item 14: circle centre"):
        assert where in text, text
    assert "fence items 0-3" not in text  # the good zone is not blamed
    assert fence_prisms(fence, _mission()) == ((), ())


def test_no_fence_and_a_return_point_alone_are_no_zone():
    assert fence_from_items([]).describe() == "no fence"
    alone = fence_from_items([_item(0, RETURN_POINT, 0.0, 0, 0)])
    assert alone.ok and alone.zones == ()
    mission = _mission()
    assert fenced_mission(mission, ()) == mission


class _Transport:
    """A fence download that returns `items`, or raises TransportError when `items` is None."""

    def __init__(self, items):
        self.items = items

    async def download_fence(self):
        from arrt_mav.mavlink.uploader import TransportError

        if self.items is None:
            raise TransportError("TIMEOUT")
        return self.items


def test_the_daemon_fence_watch_keeps_a_read_fence_and_refuses_without_one():
    import asyncio

    from arrt_mav.mavlink.fence_watch import FenceWatch

    mission = _mission()
    watch = FenceWatch(timeout_s=5.0)
    status = asyncio.run(watch.refresh(_Transport(None), mission, "test"))
    assert status.fence is None and "could not be downloaded (TIMEOUT)" in status.problem
    good = _polygon(POLYGON_EXCLUSION, rectangle(-10, -10, 10, 10))
    status = asyncio.run(watch.refresh(_Transport(good), mission, "test"))
    assert status.problem is None and status.changed and len(status.prisms) == 1
    assert asyncio.run(watch.refresh(_Transport(good), mission, "test")).changed is False
    status = asyncio.run(watch.refresh(_Transport(None), mission, "test"))  # the fence read before is kept
    assert status.problem is None and len(status.prisms) == 1 and not status.changed
    assert len(watch.apply(mission).world.prisms) == 1
    status = asyncio.run(watch.refresh(_Transport(good[:3]), mission, "test"))  # 3 of a polygon's 4 vertices
    assert status.changed and status.prisms == () and "fence items 0-2: a polygon of 4 vertices" in status.problem
