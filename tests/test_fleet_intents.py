"""Operational intents: 4D volumes per vehicle that contain the vehicle, and the intersection check."""

import json

import numpy as np
import pytest

from arrt_mav.fleet.intents import FORMAT, intersecting_volumes, operational_intents, volume_overlaps
from arrt_mav.fleet.resolve import FleetSettings, FleetVehicle, plan_fleet
from arrt_mav.fleet.timing import SpeedModel, schedule
from arrt_mav.frames import geodetic_to_enu
from arrt_mav.world import PX4_SITL_HOME, World

OPEN = World((0, 0, 0), (100, 100, 40))
CROSSING = [FleetVehicle("a", (0, 50, 10), (100, 50, 10)), FleetVehicle("b", (50, 0, 10), (50, 100, 10))]


def straight(world, start_m, goal_m):
    return np.array([start_m, goal_m], dtype=float)


def _inside(doc, vehicle, t_s, point_m):
    """Is the point inside one of the vehicle's volumes that covers time t_s?"""
    for volume in doc["vehicles"][vehicle]["volumes"]:
        box = volume["map_box_m"]
        if volume["time_start_s"] <= t_s <= volume["time_end_s"] and np.all(point_m >= box["min"]) and np.all(point_m <= box["max"]):
            return True
    return False


def test_a_vehicle_off_its_schedule_by_the_margin_stays_inside_its_volumes():
    route = schedule("a", np.array([[0, 0, 0], [0, 0, 10], [60, 30, 10], [60, 30, 0.0]]), SpeedModel(), 2.0, np.array([0, 3.0, 0, 0]))
    doc = operational_intents([route], PX4_SITL_HOME, separation_m=5.0, time_margin_s=2.0)
    for t_s in np.linspace(route.start_time_s, route.end_time_s, 200):
        for offset_s in (-2.0, 0.0, 2.0):  # really at t_s, it may be where the schedule puts it at t_s + offset
            assert _inside(doc, 0, t_s, route.positions_at(np.array([t_s + offset_s]))[0])


def test_the_document_is_json_with_geodetic_outlines_matching_the_map_boxes():
    route = schedule("a", np.array([[0, 0, 10], [30, 40, 10.0]]), SpeedModel(), 0.0)
    doc = json.loads(json.dumps(operational_intents([route], PX4_SITL_HOME, 5.0, 2.0, mission="m")))
    assert doc["format"] == FORMAT and doc["mission"] == "m"
    volume = doc["vehicles"][0]["volumes"][1]
    corner = volume["outline_polygon"]["vertices"][0]
    east_north = geodetic_to_enu(corner["lat"], corner["lng"], 0.0, PX4_SITL_HOME)
    assert east_north[:2] == pytest.approx(volume["map_box_m"]["min"][:2], abs=1e-3)
    assert volume["altitude_lower"]["value"] == pytest.approx(PX4_SITL_HOME.alt_amsl_m + volume["map_box_m"]["min"][2])
    assert volume["altitude_lower"]["reference"] == "AMSL" and volume["altitude_upper"]["units"] == "M"


def test_the_check_finds_the_crossing_of_two_routes_planned_alone():
    routes = [schedule(v.id, np.array([v.start_m, v.goal_m], float), SpeedModel(), 0.0) for v in CROSSING]
    doc = operational_intents(routes, PX4_SITL_HOME, 5.0, 2.0)
    hits = intersecting_volumes(doc)
    assert hits and {(a, b) for a, _, b, _ in hits} == {("a", "b")}
    assert volume_overlaps(routes, 5.0, 2.0) == [("a", "b")]


def test_deconflicting_on_the_volumes_leaves_none_intersecting():
    exact = plan_fleet(OPEN, CROSSING, straight, FleetSettings())
    strategic = plan_fleet(OPEN, CROSSING, straight, FleetSettings(volumes=True))
    exact_doc = operational_intents([o.route for o in exact.outcomes], PX4_SITL_HOME, 5.0, 2.0)
    strategic_doc = operational_intents([o.route for o in strategic.outcomes], PX4_SITL_HOME, 5.0, 2.0)
    # the exact plan is just apart, and its conservative boxes still meet; the strategic one waits longer
    assert exact.min_separation_m >= 5.0 and intersecting_volumes(exact_doc)
    assert intersecting_volumes(strategic_doc) == []
    assert strategic.outcomes[1].delay_s > exact.outcomes[1].delay_s
