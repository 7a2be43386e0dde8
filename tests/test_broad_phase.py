"""The broad phase answers exactly what the brute-force slab test answers, on grids of many
cells, with faces shared by neighbouring boxes and lying on cell boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav import broad_phase
from arrt_mav.collision import GridChecker, NumpyChecker, points_in_boxes, segments_hit_boxes


def _touching_boxes(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer boxes (plates, lines and points among them): faces coincide with each other and,
    the map being 20 m over a grid of whole cells, often with cell boundaries."""
    lo = rng.integers(0, 20, (m, 3)).astype(float)
    return lo, lo + rng.integers(0, 5, (m, 3))


def _segments(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Segments on the integer lattice (along faces and edges), some axis-aligned, some outside the map."""
    a = rng.integers(-2, 22, (n, 3)).astype(float) + rng.choice([0.0, 0.0, 0.5, 0.25], (n, 3))
    b = np.where(rng.random((n, 3)) < 0.3, a, rng.integers(-2, 22, (n, 3)).astype(float))
    return a, b


@pytest.mark.parametrize("seed", range(6))
def test_grid_queries_equal_the_brute_force_slab_test(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = _touching_boxes(rng, int(rng.integers(60, 400)))
    grid = broad_phase.build_grid(lo, hi, np.zeros(3), np.full(3, 20.0))
    assert np.prod(grid.shape) > 1
    a, b = _segments(rng, 3000)
    expected = segments_hit_boxes(a, b, lo, hi)
    np.testing.assert_array_equal(broad_phase.hit_matrix(a, b, grid), expected)
    np.testing.assert_array_equal(broad_phase.segments_free(a, b, grid), ~expected.any(axis=1))
    np.testing.assert_array_equal(NumpyChecker.from_box_arrays(lo, hi).segments_free(a, b), ~expected.any(axis=1))
    inside = points_in_boxes(a, lo, hi)
    np.testing.assert_array_equal(broad_phase.points_box(a, grid), np.where(inside.any(axis=1), inside.argmax(axis=1), -1))


def test_first_blocking_box_is_the_brute_force_choice() -> None:
    rng = np.random.default_rng(11)
    lo, hi = _touching_boxes(rng, 200)
    grid = broad_phase.build_grid(lo, hi, np.zeros(3), np.full(3, 20.0))
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2
    a, b = _segments(rng, 800)
    hits = segments_hit_boxes(a, b, lo, hi)
    for k in range(len(a)):
        got = broad_phase.first_blocking_box(a[k], b[k], grid)
        if not hits[k].any():
            assert got == -1
            continue
        distance = np.where(hits[k], np.linalg.norm(centre - a[k], axis=1) - radius, np.inf)
        assert got == int(np.argmin(distance))


def test_boxes_near_a_point_cover_the_radius() -> None:
    rng = np.random.default_rng(4)
    lo, hi = _touching_boxes(rng, 300)
    grid = broad_phase.build_grid(lo, hi, np.zeros(3), np.full(3, 20.0))
    out = np.empty(len(lo), dtype=np.int64)
    for p in rng.uniform(-1, 21, (200, 3)):
        count = broad_phase.boxes_near_point(p, grid, 1.5, out)
        gap = np.maximum(np.maximum(lo - p, p - hi), 0.0).max(axis=1)  # L-infinity distance to each box
        np.testing.assert_array_equal(np.sort(out[:count]), np.flatnonzero(gap <= 1.5))


def test_a_long_segment_across_a_fine_grid_finds_a_thin_plate() -> None:
    lo = np.array([[x, 0.0, 0.0] for x in range(100)], dtype=float)
    hi = lo + np.array([0.5, 1.0, 1.0])
    plate_lo, plate_hi = np.array([[63.7, 0.0, 0.0]]), np.array([[63.7, 1.0, 1.0]])
    checker = GridChecker(np.vstack([lo, plate_lo]), np.vstack([hi, plate_hi]), np.zeros(3), np.array([100.0, 10.0, 10.0]))
    assert np.prod(checker.grid.shape) > 1
    # Between the rows of boxes at y = 1 (touching their top faces), then diagonally through the plate only.
    assert not checker.segment_free(np.array([0.0, 1.0, 0.5]), np.array([99.0, 1.0, 0.5]))
    assert not checker.segment_free(np.array([63.6, 0.8, 0.5]), np.array([63.8, 0.2, 0.5]))
    assert checker.segment_free(np.array([63.6, 2.0, 0.5]), np.array([63.8, 0.5, 0.5]))  # passes above the plate
    assert checker.segment_free(np.array([0.0, 1.0 + 1e-9, 0.5]), np.array([99.0, 1.0 + 1e-9, 0.5]))


def test_a_small_map_is_one_cell() -> None:
    lo, hi = np.zeros((3, 3)), np.ones((3, 3))
    assert tuple(broad_phase.build_grid(lo, hi, np.zeros(3), np.full(3, 5.0)).shape) == (1, 1, 1)


def test_stacked_slices_merge_into_their_building_and_nothing_else_moves() -> None:
    from arrt_mav.planners.edge_geometry import coalesce_boxes

    rng = np.random.default_rng(8)
    lo, hi = _touching_boxes(rng, 80)
    cuts = np.linspace(0.0, 9.0, 4)
    slices_lo = np.array([[30.0, 30.0, z] for z in cuts[:-1]])
    slices_hi = np.array([[33.0, 34.0, z] for z in cuts[1:]])
    all_lo, all_hi = np.vstack([lo, slices_lo]), np.vstack([hi, slices_hi])
    merged_lo, merged_hi = coalesce_boxes(all_lo, all_hi)
    assert len(merged_lo) < len(all_lo)
    assert any(np.array_equal(a, [30, 30, 0]) and np.array_equal(b, [33, 34, 9]) for a, b in zip(merged_lo, merged_hi))
    points = rng.uniform(-1, 35, (20000, 3))
    points[::2] = np.round(points[::2])  # on faces and seams
    np.testing.assert_array_equal(points_in_boxes(points, all_lo, all_hi).any(axis=1),
                                  points_in_boxes(points, merged_lo, merged_hi).any(axis=1))
    lone_lo, lone_hi = np.array([[0.0, 0, 0], [5, 5, 5]]), np.array([[1.0, 1, 1], [6, 6, 6]])
    out_lo, out_hi = coalesce_boxes(lone_lo, lone_hi)
    np.testing.assert_array_equal(out_lo, lone_lo)
    np.testing.assert_array_equal(out_hi, lone_hi)
