"""The flown route: takeoff only as high as is free, legs planned from the takeoff point, landing checked."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.collision import NumpyChecker, path_collision_free
from arrt_mav.compiler import build_flown_route
from arrt_mav.compiler.budget import ClearanceBudget, PlanningWorlds
from arrt_mav.flown_route import NoRoomError, Takeoff, check_flown_items, check_flown_points, mission_stations
from arrt_mav.mission import CMD_NAV_LAND, CMD_NAV_TAKEOFF, ItemOptions, stations_to_items
from arrt_mav.planners.base import PlanResult, no_path, path_length_m
from arrt_mav.world import PX4_SITL_HOME, Box, World

# The map of the report: a mezzanine 3 m above the start, the straight climb to 6.5 m goes through it.
MEZZANINE = World((0, 0, 0), (40, 30, 10), (Box("mezzanine", (0, 0, 3), (4, 4, 3.2)),))
START = np.array([2.0, 2.0, 0.0])


def straight(world: World, a: np.ndarray, b: np.ndarray, _leg: int) -> PlanResult:
    """A leg planner that flies straight when that is free (enough for these maps), else finds nothing."""
    path = np.array([a, b])
    return PlanResult("ok", path, path_length_m(path)) if path_collision_free(world, path) else no_path()


def exact(world: World, a: np.ndarray, b: np.ndarray, _leg: int) -> PlanResult:
    """The exact reference planner (a takeoff under a ceiling needs a sideways step first)."""
    from arrt_mav.planners import registry
    from arrt_mav.planners.base import PlannerSettings, Problem

    return registry.get("visibility").solve(Problem(world, a, b), PlannerSettings(), np.random.default_rng(0))


def _independently_free(world: World, points: np.ndarray) -> bool:
    """Each leg against each box, with the numpy slab test alone."""
    return not NumpyChecker(world).hits(points[:-1], points[1:]).any()


def test_mezzanine_takeoff_stops_below_it_and_the_route_leaves_from_there():
    flown = build_flown_route(MEZZANINE, START, [np.array([30.0, 20.0, 6.5])], exact)
    # 5 m is blocked: as high as keeps the 0.1 m planning margin below it
    assert flown.takeoff is not None and flown.takeoff.climb_m == pytest.approx(2.9, abs=1e-4)
    assert flown.planned_m[0] == pytest.approx([2, 2, 2.9], abs=1e-4)
    points = flown.points_m
    assert points[0] == pytest.approx(START) and points[-1] == pytest.approx([30, 20, 0])  # landing on the ground
    assert _independently_free(MEZZANINE, points)


def test_a_free_takeoff_climbs_the_full_altitude():
    flown = build_flown_route(MEZZANINE, np.array([20.0, 20.0, 0.0]), [np.array([30.0, 20.0, 6.5])], straight)
    assert flown.takeoff.climb_m == pytest.approx(5.0)


def test_start_under_a_low_box_has_no_room_to_take_off():
    world = World((0, 0, 0), (40, 30, 10), (Box("shelf", (0, 0, 2), (4, 4, 2.2)),))
    with pytest.raises(NoRoomError, match=r"no room to take off above the start \[2, 2, 0\]: obstacle 'shelf'") as err:
        build_flown_route(world, START, [np.array([30.0, 20.0, 6.5])], straight)
    assert err.value.phase == "takeoff"


def test_map_top_too_low_for_the_minimum_climb():
    with pytest.raises(NoRoomError, match="map top is less than 2.5 m"):
        build_flown_route(World((0, 0, 0), (10, 10, 2)), np.array([5.0, 5.0, 0.0]), [np.array([8.0, 8.0, 1.5])],
                          straight)


def test_a_goal_above_a_roof_lands_on_the_roof():
    world = World((0, 0, 0), (40, 30, 20), (Box("roof", (25, 15, 0), (35, 25, 4)),), clearance_m=0.5)
    flown = build_flown_route(world, np.array([5.0, 5.0, 0.0]), [np.array([30.0, 20.0, 8.0])], straight)
    assert flown.landing_m == pytest.approx([30, 20, 4])  # on the roof, not through it to the map floor
    # loitering at the goal needs no descent
    flown = build_flown_route(world, np.array([5.0, 5.0, 0.0]), [np.array([30.0, 20.0, 8.0])], straight,
                              end_action="loiter")
    assert flown.landing_m is None and flown.points_m[-1] == pytest.approx([30, 20, 8])


def test_goal_under_a_box_is_reached_from_the_side_and_landed():
    world = World((0, 0, 0), (40, 30, 20), (Box("canopy", (25, 15, 4), (35, 25, 5)),))
    flown = build_flown_route(world, np.array([5.0, 20.0, 0.0]), [np.array([30.0, 20.0, 2.0])], straight)
    assert _independently_free(world, flown.points_m)
    assert flown.landing_m == pytest.approx([30, 20, 0])


def test_a_leg_without_a_path_names_the_leg():
    world = World((0, 0, 0), (40, 30, 20), (Box("wall", (20, 0, 0), (21, 30, 20)),))
    with pytest.raises(NoRoomError, match="no collision-free path for leg 1") as err:
        build_flown_route(world, np.array([5.0, 5.0, 0.0]), [np.array([30.0, 20.0, 8.0])], straight)
    assert err.value.phase == "leg" and err.value.leg == 0


def test_airborne_start_plans_from_the_start_itself():
    flown = build_flown_route(MEZZANINE, np.array([20.0, 5.0, 6.0]), [np.array([30.0, 20.0, 6.5])], straight,
                              takeoff=False, end_action="none")
    assert flown.takeoff is None and flown.points_m[0] == pytest.approx([20, 5, 6])
    assert len(flown.points_m) == 2


def test_several_goals_chain_their_legs():
    goals = [np.array([20.0, 20.0, 5.0]), np.array([30.0, 5.0, 5.0])]
    seen = []

    def planner(world, a, b, leg):
        seen.append((tuple(a), tuple(b), leg))
        return straight(world, a, b, leg)

    flown = build_flown_route(MEZZANINE, np.array([20.0, 5.0, 0.0]), goals, planner)
    assert [s[2] for s in seen] == [0, 1] and seen[1][0] == tuple(goals[0])
    assert flown.planned_m[-1] == pytest.approx(goals[-1])


def test_items_of_the_flown_route_are_checked_as_they_go_out():
    flown = build_flown_route(MEZZANINE, START, [np.array([30.0, 20.0, 6.5])], exact)
    options = ItemOptions(takeoff=True, takeoff_alt_m=flown.takeoff.climb_m)
    items = stations_to_items(flown.stations_m, PX4_SITL_HOME, options)
    assert items[0].command == CMD_NAV_TAKEOFF and items[-1].command == CMD_NAV_LAND
    points = check_flown_items(MEZZANINE, START, items, PX4_SITL_HOME)
    assert points[1] == pytest.approx([2, 2, 2.9], abs=0.02)  # the takeoff stops under the mezzanine
    # what the old export did: climb straight to the first waypoint's altitude, through the mezzanine
    old = stations_to_items(np.array([START, [30.0, 20.0, 6.5]]), PX4_SITL_HOME, ItemOptions())
    with pytest.raises(NoRoomError, match="no room to take off.*'mezzanine'"):
        check_flown_items(MEZZANINE, START, old, PX4_SITL_HOME)


def test_check_flown_points_names_a_middle_leg():
    world = World((0, 0, 0), (40, 30, 20), (Box("post", (10, 10, 0), (12, 12, 20)),))
    points = np.array([[5, 11, 0], [5, 11, 5], [20, 11, 5], [20, 11, 0]], dtype=float)
    with pytest.raises(NoRoomError, match="flown leg 2 .* obstacle 'post'") as err:
        check_flown_points(world, points, takeoff=True, landing=True)
    assert err.value.leg == 1


def test_mission_stations_replace_the_takeoff_point_by_the_start():
    planned = np.array([[2, 2, 2.5], [10, 10, 5]], dtype=float)
    lifted = Takeoff(START + [0, 0, 2.5], 2.5)
    assert mission_stations(START, planned, lifted) == pytest.approx(np.array([START, [10, 10, 5]]))
    assert mission_stations(START, planned, None) == pytest.approx(planned)


def test_the_margin_is_kept_except_the_escape_of_an_end_inside_it():
    worlds = PlanningWorlds(MEZZANINE, ClearanceBudget(0.0, 0.0, 0.0, 0.0, 0.1), 0.0)
    a, b = np.array([5.0, 5.0, 2.5]), np.array([30.0, 20.0, 6.5])
    (leg,) = worlds.for_leg(a, b)
    assert leg.world.clearance_m == pytest.approx(0.1) and leg.a_m == pytest.approx(a)
    under = np.array([2.0, 2.0, 2.95])  # 5 cm under the mezzanine: inside the 0.1 m margin
    (leg,) = worlds.for_leg(under, b)
    assert leg.world.clearance_m == pytest.approx(0.1)  # the margin is kept for the leg
    assert leg.a_m == pytest.approx([2.0, 2.0, 2.9], abs=1e-5)  # after a 5 cm escape straight down
    assert worlds.for_leg(under, b)[0].world is leg.world  # the same World object for every leg
