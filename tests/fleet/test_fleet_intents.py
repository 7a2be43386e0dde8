"""Operational intents: 4D volumes per vehicle that contain the vehicle, and the intersection check."""

import json
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from arrt_mav.fleet.intents import FORMAT, intersecting_volumes, operational_intents, volume_overlaps
from arrt_mav.fleet.resolve import FleetSettings, FleetVehicle, plan_fleet
from arrt_mav.fleet.timing import SpeedModel, schedule
from arrt_mav.frames import geodetic_to_enu
from arrt_mav.world import PX4_SITL_HOME, World

LAUNCH = datetime(2026, 12, 18, 16, 0, 0, tzinfo=timezone.utc)
GEOID_M = 47.4  # EGM96 near the PX4 SITL home (Zurich)


def intents(routes, separation_m=5.0, margin_s=2.0, **kw):
    return operational_intents(routes, PX4_SITL_HOME, separation_m, margin_s, launch_time=LAUNCH, geoid_height_m=GEOID_M, **kw)

OPEN = World((0, 0, 0), (100, 100, 40))
CROSSING = [FleetVehicle("a", (0, 50, 10), (100, 50, 10)), FleetVehicle("b", (50, 0, 10), (50, 100, 10))]


def straight(world, start_m, goal_m):
    return np.array([start_m, goal_m], dtype=float)


def _inside(doc, vehicle, t_s, point_m):
    """Is the point inside one of the vehicle's volumes that covers time t_s?"""
    for box in doc["vehicles"][vehicle]["map_volumes"]:
        if box["time_start_s"] <= t_s <= box["time_end_s"] and np.all(point_m >= box["min"]) and np.all(point_m <= box["max"]):
            return True
    return False


def test_a_vehicle_off_its_schedule_by_the_margin_stays_inside_its_volumes():
    route = schedule("a", np.array([[0, 0, 0], [0, 0, 10], [60, 30, 10], [60, 30, 0.0]]), SpeedModel(), 2.0, np.array([0, 3.0, 0, 0]))
    doc = intents([route])
    for t_s in np.linspace(route.start_time_s, route.end_time_s, 200):
        for offset_s in (-2.0, 0.0, 2.0):  # really at t_s, it may be where the schedule puts it at t_s + offset
            assert _inside(doc, 0, t_s, route.positions_at(np.array([t_s + offset_s]))[0])


def test_the_volumes_hold_the_timing_tube_too():
    points = np.array([[0, 0, 0], [0, 0, 10], [200, 0, 10], [200, 0, 0.0]])
    route = schedule("a", points, SpeedModel(5.0, 2.0, 2.5, 0.1), 0.0)
    doc = intents([route], margin_s=0.0)
    late = route.late_s[-2]
    assert late > 5.0  # 40 s of cruise at +-10 % and three legs of braking
    # the slowest vehicle arrives above the goal `late` seconds after its time, still inside its volumes
    assert _inside(doc, 0, route.times_s[-2] + late - 1e-6, points[2])
    assert not _inside(doc, 0, route.times_s[-2] + late + 10.0, points[1])


def test_the_intents_are_f3548_operational_intent_details_in_w84_and_rfc3339():
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import AltitudeReference, OperationalIntentDetails, TimeFormat

    route = schedule("a", np.array([[0, 0, 10], [30, 40, 10.0]]), SpeedModel(), 3.0, np.array([1.5, 0]))
    doc = json.loads(json.dumps(intents([route], mission="m")))
    assert doc["format"] == FORMAT and doc["mission"] == "m" and doc["launch_time"] == "2026-12-18T16:00:00.000Z"
    entry = doc["vehicles"][0]
    assert entry["launch_time_s"] == 4.5 and entry["launch_time"] == "2026-12-18T16:00:04.500Z"
    details = ImplicitDict.parse(entry["operational_intent"], OperationalIntentDetails)  # the standard's own types
    assert len(details.volumes) == len(entry["map_volumes"]) > 2
    for volume, box in zip(details.volumes, entry["map_volumes"]):
        v3 = volume.volume
        assert v3.altitude_lower.reference == AltitudeReference.W84 and v3.altitude_upper.units == "M"
        # W84 = AMSL + the geoid height
        assert v3.altitude_lower.value == pytest.approx(PX4_SITL_HOME.alt_amsl_m + GEOID_M + box["min"][2], abs=1e-3)
        assert volume.time_start.format == TimeFormat.RFC3339 and volume.time_start.value.endswith("Z")
        start = volume.time_start.value.datetime
        assert (start - LAUNCH) / timedelta(seconds=1) == pytest.approx(box["time_start_s"], abs=1e-3)
        corner = v3.outline_polygon.vertices[0]
        east_north = geodetic_to_enu(corner.lat, corner.lng, 0.0, PX4_SITL_HOME)
        assert east_north[:2] == pytest.approx(box["min"][:2], abs=1e-3)
    # an AMSL altitude is not F3548: the standard's types refuse it
    entry["operational_intent"]["volumes"][0]["volume"]["altitude_lower"]["reference"] = "AMSL"
    with pytest.raises(ValueError, match="AltitudeReference"):
        ImplicitDict.parse(entry["operational_intent"], OperationalIntentDetails)


def test_the_check_finds_the_crossing_of_two_routes_planned_alone():
    routes = [schedule(v.id, np.array([v.start_m, v.goal_m], float), SpeedModel(), 0.0) for v in CROSSING]
    doc = intents(routes)
    hits = intersecting_volumes(doc)
    assert hits and {(a, b) for a, _, b, _ in hits} == {("a", "b")}
    assert volume_overlaps(routes, 5.0, 2.0) == [("a", "b")]


def test_deconflicting_on_the_volumes_leaves_none_intersecting():
    exact = plan_fleet(OPEN, CROSSING, straight, FleetSettings())
    strategic = plan_fleet(OPEN, CROSSING, straight, FleetSettings(volumes=True))
    exact_doc = intents([o.route for o in exact.outcomes])
    strategic_doc = intents([o.route for o in strategic.outcomes])
    # the exact plan is just apart, and its conservative boxes still meet; the strategic one waits longer
    assert exact.min_separation_m >= 5.0 and intersecting_volumes(exact_doc)
    assert intersecting_volumes(strategic_doc) == []
    assert strategic.outcomes[1].delay_s > exact.outcomes[1].delay_s
