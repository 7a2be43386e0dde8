"""The flown corridor: legs with the airframe's clearance, corner cuts, the climb off a roof."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.airframe import Airframe, NoRoom, check_corridor, corner_chord, corridor_world
from arrt_mav.collision import path_collision_free
from arrt_mav.world import Box, World

BLOCK = Box("block", (10.0, 10.0, 0.0), (20.0, 20.0, 30.0))
WORLD = World((0.0, 0.0, 0.0), (50.0, 50.0, 50.0), (BLOCK,))
AIRFRAME = Airframe(vehicle_radius_m=0.3, position_uncertainty_m=0.7)  # corridor 1.0 m


def test_defaults_are_a_small_quadcopter_and_bad_values_are_refused():
    assert Airframe().corridor_m == pytest.approx(1.3)
    with pytest.raises(ValueError, match="vehicle_radius_m"):
        Airframe(vehicle_radius_m=-1)
    with pytest.raises(ValueError, match="position_uncertainty_m"):
        Airframe(position_uncertainty_m=float("nan"))


def test_corridor_world_adds_to_the_maps_clearance():
    assert corridor_world(WORLD.with_clearance(0.5), AIRFRAME).clearance_m == pytest.approx(1.5)


def test_chord_is_one_radius_before_and_after_the_bend():
    chord = corner_chord(np.array([0.0, 0, 5]), np.array([10.0, 0, 5]), np.array([10.0, 10, 5]), 2.0)
    np.testing.assert_allclose(chord, [[8.0, 0, 5], [10.0, 2, 5]])
    short = corner_chord(np.array([9.0, 0, 5]), np.array([10.0, 0, 5]), np.array([10.0, 10, 5]), 2.0)
    np.testing.assert_allclose(short[0], [9.0, 0, 5])  # clamped to the leg


def test_a_leg_hugging_a_box_at_0_1_m_has_no_room():
    # the route a point-sized planner with a 0.1 m margin would give: along the block's south face
    route = np.array([[5.0, 9.9, 10.0], [25.0, 9.9, 10.0]])
    assert path_collision_free(WORLD, route)
    with pytest.raises(NoRoom, match=r"leg 1 .* within 1.00 m of block"):
        check_corridor(WORLD, route, AIRFRAME, 1.0)


def test_a_leg_with_room_and_a_corner_with_room_keep_the_full_radius():
    route = np.array([[5.0, 5.0, 10.0], [25.0, 5.0, 10.0], [25.0, 25.0, 10.0]])
    cuts = check_corridor(WORLD, route, AIRFRAME, 2.0)
    assert [(c.index, c.acceptance_radius_m, c.reduced) for c in cuts] == [(1, 2.0, False)]


def test_a_tight_inside_corner_gets_a_smaller_radius():
    # around the block's south-east corner (20, 10), 1.5 m off both faces: the legs have room
    # (1.0 m needed), but the chord of a cut R >= 1 m meets the inflated corner (21, 9)
    # (at R = 1 it touches it), so halving from 4 m stops at 0.5 m
    route = np.array([[5.0, 8.5, 10.0], [21.5, 8.5, 10.0], [21.5, 25.0, 10.0]])
    cuts = check_corridor(WORLD, route, AIRFRAME, 4.0)
    assert cuts[0].reduced and cuts[0].acceptance_radius_m == 0.5
    chord_full = corner_chord(*route, 4.0)
    assert not path_collision_free(corridor_world(WORLD, AIRFRAME), chord_full)
    assert path_collision_free(corridor_world(WORLD, AIRFRAME), corner_chord(*route, 0.5))


def test_a_corner_with_no_room_for_any_cut_is_refused():
    # the bend is 1.05 m off two faces: the legs just have room, but only a cut under 0.1 m
    # misses the inflated corner, below the 0.2 m an autopilot can be asked for
    route = np.array([[5.0, 8.95, 10.0], [21.05, 8.95, 10.0], [21.05, 25.0, 10.0]])
    with pytest.raises(NoRoom, match=r"corner at \(21.1, 8.9, 10.0\) has no room.*0.2 m acceptance radius"):
        check_corridor(WORLD, route, AIRFRAME, 2.0, min_acceptance_radius_m=0.2)


def test_climb_off_a_roof_is_allowed_only_vertically():
    start = np.array([15.0, 15.0, 30.0])  # on the block's top
    route = np.array([start, start + [0, 0, 5.0], [40.0, 40.0, 35.0]])
    with pytest.raises(NoRoom):  # without the pad, the climb starts inside the corridor
        check_corridor(WORLD, route, AIRFRAME, 1.0)
    assert len(check_corridor(WORLD, route, AIRFRAME, 1.0, pad=BLOCK)) == 1
    sideways = np.array([start, [15.0, 25.0, 30.5]])
    with pytest.raises(NoRoom, match="sideways"):
        check_corridor(WORLD, sideways, AIRFRAME, 1.0, pad=BLOCK)
