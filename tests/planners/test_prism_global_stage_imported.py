"""The global stage's certified path on an imported map's shapes is free, with and without a deadline (the
daemon always plans with one): a block, a rotated building beside a courtyard block (a hole's corners are
graph nodes that must not be joined through its walls). These failed with a numba cache compiled before the
prism kernels changed (the cache keys only the defining file), never from a fresh one."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.collision import path_collision_free
from arrt_mav.planners.checker import world_checker
from arrt_mav.planners.global_stage import global_shortest_path
from arrt_mav.planners.termination import Termination
from arrt_mav.world import Prism, World

ROTATED = Prism("rotated", ((12.0, 7.0), (20.0, -10.0), (30.0, -5.0), (22.0, 12.0)), (), 0.0, 25.0)
COURTYARD = Prism("courtyard", ((40.0, -15.0), (60.0, -15.0), (60.0, 15.0), (40.0, 15.0)),
                  (((46.0, -5.0), (46.0, 5.0), (54.0, 5.0), (54.0, -5.0)),), 0.0, 18.0)
BLOCK = Prism("block", COURTYARD.polygon_m, (), 0.0, 18.0)


def _certified_and_free(prisms: tuple[Prism, ...], termination: Termination) -> bool:
    world = World((-10.0, -35.0, 0.0), (100.0, 35.0, 45.0), prisms=prisms)
    found = global_shortest_path(world, np.array([0.0, 0.0, 5.0]), np.array([90.0, 0.0, 10.0]),
                                 termination=termination, checker=world_checker(world))
    return found.certified and path_collision_free(world, found.path_m)


@pytest.mark.parametrize("prisms", [(BLOCK,), (ROTATED, BLOCK), (COURTYARD,)], ids=["block", "rotated+block", "courtyard"])
def test_without_a_deadline_the_certified_path_is_free(prisms):
    assert _certified_and_free(prisms, Termination.never())


def test_without_a_deadline_beside_a_rotated_building_a_courtyard_is_gone_around():
    assert _certified_and_free((ROTATED, COURTYARD), Termination.never())


@pytest.mark.parametrize("prisms", [(BLOCK,), (ROTATED, COURTYARD)], ids=["block", "rotated+courtyard"])
def test_with_a_deadline_the_certified_path_is_free(prisms):
    assert _certified_and_free(prisms, Termination(60.0))
