"""The planners' checker interface (`planners.checker.ValidityChecker`): points, motions, batches and
distance, the same for boxes and prisms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arrt_mav.collision import NumpyChecker
from arrt_mav.planners.checker import EPS_MARGIN_M, ValidityChecker, WorldChecker, world_checker
from arrt_mav.world import Box, Prism, World

DIAMOND = Prism("diamond", ((40.0, 50.0), (50.0, 40.0), (60.0, 50.0), (50.0, 60.0)), (), 0.0, 20.0)
WORLDS = {
    "boxes": World((0, 0, 0), (100, 100, 40), (Box("a", (40, 40, 0), (60, 60, 20)), Box("b", (10, 70, 0), (20, 90, 35))), 1.0),
    "prisms": World((0, 0, 0), (100, 100, 40), (Box("b", (10, 70, 0), (20, 90, 35)),), 1.0, (DIAMOND,)),
}


def test_the_world_checker_has_every_method_of_the_interface():
    members = [m for m in vars(ValidityChecker) if not m.startswith("_")]
    assert set(members) == {"grid", "is_valid", "are_valid", "check_motion", "check_motions", "distances_m"}
    checker = world_checker(WORLDS["prisms"])
    assert isinstance(checker, WorldChecker) and all(hasattr(checker, m) for m in members)
    assert checker.grid is checker.planning.grid


@pytest.mark.parametrize("name", list(WORLDS))
def test_points_and_motions_agree_with_the_independent_checker_at_clearance_plus_margin(name):
    world = WORLDS[name]
    checker = world_checker(world)
    reference = NumpyChecker(world, world.clearance_m + EPS_MARGIN_M)
    rng = np.random.default_rng(5)
    a = rng.uniform(-5, 105, (500, 3)) * [1, 1, 0.4]
    b = a + rng.normal(0, 10, (500, 3))
    inside = lambda p: np.all((p >= np.array(world.bounds_min_m)) & (p <= np.array(world.bounds_max_m)), axis=1)
    want_points = inside(a) & np.array([reference.point_free(p) for p in a])
    np.testing.assert_array_equal(checker.are_valid(a), want_points)
    assert [checker.is_valid(p) for p in a[:50]] == list(want_points[:50])
    want_motions = inside(a) & inside(b) & reference.segments_free(a, b)
    np.testing.assert_array_equal(checker.check_motions(a, b), want_motions)
    assert [checker.check_motion(p, q) for p, q in zip(a[:50], b[:50])] == list(want_motions[:50])
    assert 0.1 < want_motions.mean() < 0.9


def test_distances_are_exact_for_boxes_and_prisms():
    checker = world_checker(WORLDS["prisms"])
    corner = 10 + math.sqrt(2)  # the inflated diamond's corners lie 10 + R·√2 from its centre (mitred)
    points = np.array([[30.0, 50.0, 10.0], [5.0, 80.0, 10.0], [50.0, 50.0, 30.0], [45.0, 50.0, 5.0], [50.0, 5.0, 39.0]])
    got = checker.distances_m(points)
    assert got[0] == pytest.approx(20 - corner, abs=1e-9)  # to the left corner
    assert got[1] == pytest.approx(4.0, abs=1e-9)  # to the inflated box's face x = 9
    assert got[2] == pytest.approx(30.0 - 21.0, abs=1e-9)  # above the roof (20 + R)
    assert got[3] == 0.0  # inside
    assert got[4] == pytest.approx(math.hypot(45 - corner, 39 - 21), abs=1e-9)  # the bottom corner, over the roof
