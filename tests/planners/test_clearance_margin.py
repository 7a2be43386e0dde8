"""The flown-route contract (DESIGN.md §2): every leg a planner returns keeps more than
EPS_MARGIN_M (1e-6 m) outside every clearance box, checked by an independent exact
distance computation, on faces shared by neighbouring boxes and on edges the straight line grazes."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem
from arrt_mav.planners.checker import EPS_MARGIN_M
from arrt_mav.world import Box, World

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def leg_distances_m(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Euclidean distance from the segment a-b to each box (M,), independently of the checkers:
    the distance from a + t (b - a) to a box is convex in t, so a golden-section search finds
    its minimum (to ~1e-13 m after 120 steps)."""

    def at(t: np.ndarray) -> np.ndarray:
        p = a[None, :] + t[:, None] * (b - a)[None, :]
        return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)

    left, right = np.zeros(len(lo)), np.ones(len(lo))
    for _ in range(120):
        x1 = right - _GOLDEN * (right - left)
        x2 = left + _GOLDEN * (right - left)
        lower = at(x1) <= at(x2)
        right = np.where(lower, x2, right)
        left = np.where(lower, left, x1)
    return np.minimum(np.minimum(at(left), at(np.zeros(len(lo)))), at(np.ones(len(lo))))


def path_clearance_m(world: World, path_m: np.ndarray) -> float:
    lo, hi = world.box_arrays()
    return min(float(leg_distances_m(p, q, lo, hi).min()) for p, q in zip(path_m[:-1], path_m[1:]))


def test_the_distance_check_is_exact_on_known_cases() -> None:
    lo, hi = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 1.0, 1.0]])
    assert leg_distances_m(np.array([-1.0, 2.0, 0.5]), np.array([2.0, 2.0, 0.5]), lo, hi)[0] == pytest.approx(1.0, abs=1e-12)
    assert leg_distances_m(np.array([-1.0, 1.0, 0.5]), np.array([2.0, 1.0, 0.5]), lo, hi)[0] == pytest.approx(0.0, abs=1e-12)
    grazing = leg_distances_m(np.array([2.0, 0.0, 0.5]), np.array([0.0, 2.0 + 3e-6, 0.5]), lo, hi)[0]
    assert grazing == pytest.approx(1.5e-6 / np.sqrt(2.0), rel=1e-3)  # passes the (1, 1) edge by a hair


# A wall of four boxes around a window, sharing their face planes (the window's sides are
# faces of two boxes each); a column whose edge the straight line grazes; a box whose face
# the straight line runs along.
WINDOW = World((0, 0, 0), (40, 40, 20), (
    Box("south", (20, 0, 0), (21, 15, 20)), Box("north", (20, 25, 0), (21, 40, 20)),
    Box("sill", (20, 15, 0), (21, 25, 5)), Box("lintel", (20, 15, 15), (21, 25, 20)),
), clearance_m=0.5)
GRAZE = World((0, 0, 0), (20, 20, 10), (Box("column", (8, 8, 0), (12, 12, 10)), Box("slab", (14, 2, 0), (18, 6, 4))))

CASES = [
    (WINDOW, (5.0, 5.0, 3.0), (35.0, 35.0, 15.0)),
    (WINDOW, (5.0, 20.0, 10.0), (35.0, 20.0, 10.0)),  # straight through the window's middle
    (GRAZE, (2.0, 8.0, 5.0), (18.0, 8.0, 5.0)),  # along the column's face y = 8
    (GRAZE, (4.0, 16.0, 5.0), (16.0, 4.0, 5.0)),  # across the column's (12, 12) corner... and past it
    (GRAZE, (14.0, 1.0, 4.0), (18.0, 7.0, 4.0)),  # along the slab's top face
]
PLANNERS = [
    ("adapted-rrt-exgwo", True), ("adapted-rrt-exgwo", False), ("gwo", True), ("rrt-star", True),
    ("bpib-rrt-star", True), ("tgsrt", True), ("visibility", True),
]


@pytest.mark.parametrize("algorithm, refine", PLANNERS)
@pytest.mark.parametrize("case", range(len(CASES)))
def test_every_returned_leg_keeps_the_margin(algorithm: str, refine: bool, case: int) -> None:
    world, start, goal = CASES[case]
    sampling = algorithm in ("rrt-star", "bpib-rrt-star", "tgsrt")
    settings = PlannerSettings(population=50 if sampling else 10, iterations=40 if sampling else 10, refine=refine)
    result = registry.get(algorithm).solve(Problem(world, start, goal), settings, np.random.default_rng(case))
    assert result.status == "ok", result.stats
    assert path_clearance_m(world, result.path_m) > EPS_MARGIN_M * (1 - 1e-6)
