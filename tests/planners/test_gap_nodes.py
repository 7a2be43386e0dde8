"""The visibility graph's gap and corner nodes through the grid broad phase equal the dense
definition exactly (same edges, t, sides, in the same order), on the hard maps, the 1,000
building city and random worlds of touching boxes."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav import broad_phase
from arrt_mav.maps.hard import hard_case, hard_cases
from arrt_mav.planners import visibility
from arrt_mav.planners.checker import box_edges, planning_box_arrays, slab_checker
from arrt_mav.planners.edge_geometry import NODE_OFFSET_M, EdgeSet
from arrt_mav.world import Box, World


def dense_gap_nodes(edges: EdgeSet, lo_m: np.ndarray, hi_m: np.ndarray, reach_m: float):
    """The specification: every (edge, box) pair tested in dense (edges x boxes) masks."""
    if edges.count == 0 or len(lo_m) == 0:
        return np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 3), dtype=int)
    axis = np.argmax(np.abs(edges.vector_m), axis=1)
    length = edges.vector_m[np.arange(edges.count), axis]
    ids, ts = [], []
    step = max(1, 2_000_000 // max(len(lo_m), 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        for e0 in range(0, edges.count, step):
            e = np.arange(e0, min(edges.count, e0 + step))
            start = edges.start_m[e]
            near = np.ones((len(e), len(lo_m)), dtype=bool)
            for k in range(3):
                across = axis[e] != k
                c = start[:, k][:, None]
                near &= ~across[:, None] | ((c >= lo_m[None, :, k] - reach_m) & (c <= hi_m[None, :, k] + reach_m))
            a0 = start[np.arange(len(e)), axis[e]][:, None]
            for plane in (lo_m - 2 * NODE_OFFSET_M, hi_m + 2 * NODE_OFFSET_M):
                coord = plane[:, axis[e]].T
                t = (coord - a0) / length[e][:, None]
                hit = near & (t > 0.0) & (t < 1.0)
                rows, cols = np.nonzero(hit)
                ids.append(e[rows])
                ts.append(t[rows, cols])
    edge_ids = np.concatenate(ids)
    t_all = np.concatenate(ts)
    if len(edge_ids):
        keys = np.unique(np.stack([edge_ids, np.round(t_all * 1e12)], axis=1), axis=0, return_index=True)[1]
        edge_ids, t_all = edge_ids[keys], t_all[keys]
    return edge_ids, t_all, edges.edge_sides[edge_ids]


def loop_corner_nodes(edges: EdgeSet):
    """The specification: each corner's first (edge, end) pair of `EdgeSet.corner_edges`."""
    edge_ids, ts = [], []
    for c in range(len(edges.corners_m)):
        e, end = edges.corner_edges[c][0] if edges.corner_edges[c] else (-1, 0)
        edge_ids.append(e)
        ts.append(float(end))
    return np.array(edge_ids, dtype=int), np.array(ts), edges.corner_sides


def _world_of(case) -> World:
    return World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)


def _lattice_world(seed: int, count: int, clearance_m: float, jitter_m: float) -> World:
    """Boxes on a 2 m lattice (so many share face planes or touch), some crossing the bounds or
    flat; jitter_m moves every coordinate by up to that much (places that round to one node)."""
    rng = np.random.default_rng(seed)
    boxes = []
    for k in range(count):
        lo = rng.integers(-2, 30, size=3) * 2.0
        size = rng.integers(0, 6, size=3) * 2.0  # 0: a plate or a line
        lo = lo + rng.uniform(-jitter_m, jitter_m, size=3)
        hi = lo + size + rng.uniform(-jitter_m, jitter_m, size=3)
        hi = np.maximum(hi, lo)
        boxes.append(Box(f"b{k}", tuple(lo.tolist()), tuple(hi.tolist())))
    return World((0.0, 0.0, 0.0), (60.0, 60.0, 40.0), tuple(boxes), clearance_m)


def _assert_same(got, want) -> None:
    for g, w in zip(got, want):
        assert g.dtype.kind == w.dtype.kind and g.shape == w.shape
        np.testing.assert_array_equal(g, w)


def _assert_gap_nodes_match(world: World, reaches) -> None:
    edges = box_edges(world)
    lo, hi = planning_box_arrays(world)
    placed = 0
    for reach in reaches:
        want = dense_gap_nodes(edges, lo, hi, reach)
        _assert_same(visibility._gap_nodes(edges, lo, hi, reach), want)
        if len(lo):  # through the world checker's grid, as graph_nodes calls it
            _assert_same(visibility._gap_nodes(edges, lo, hi, reach, slab_checker(world).grid), want)
        placed += len(want[0])
    assert placed > 0
    _assert_same(visibility._corner_nodes(edges), loop_corner_nodes(edges))


SMALL_CASES = hard_cases(small_only=True)


@pytest.mark.parametrize("case", SMALL_CASES, ids=[c.name for c in SMALL_CASES])
def test_gap_nodes_match_dense_on_small_hard_maps(case):
    world = _world_of(case)
    spacing = visibility.default_edge_spacing_m(world)
    _assert_gap_nodes_match(world, (0.0, 0.5, spacing, 4 * spacing))  # the cities' streets are wider than a spacing


@pytest.mark.parametrize(
    "seed, clearance_m, jitter_m", [(1, 0.0, 0.0), (2, 0.3, 0.0), (3, 0.0, 1e-13), (4, 0.25, 3e-13), (5, 1.0, 0.0)]
)
def test_gap_nodes_match_dense_on_random_touching_boxes(seed, clearance_m, jitter_m):
    world = _lattice_world(seed, 120, clearance_m, jitter_m)
    lo, _ = planning_box_arrays(world)
    assert len(lo) > 24  # more than the broad phase's one-cell maps: cells are walked
    _assert_gap_nodes_match(world, (0.0, 1.0, 2.0, 7.5, np.inf, np.nan, -0.5))


def test_gap_nodes_match_dense_on_1000_building_city():
    world = _world_of(hard_case("hard-city-1000"))
    _assert_gap_nodes_match(world, (0.0, visibility.default_edge_spacing_m(world)))


def test_gap_nodes_without_boxes_or_edges_are_empty():
    edges = box_edges(_lattice_world(6, 30, 0.0, 0.0))
    empty = np.zeros((0, 3))
    _assert_same(visibility._gap_nodes(edges, empty, empty, 1.0), dense_gap_nodes(edges, empty, empty, 1.0))
    bare = World((0.0, 0.0, 0.0), (10.0, 10.0, 10.0))
    lo, hi = planning_box_arrays(bare)
    got = visibility._gap_nodes(box_edges(bare), lo, hi, 1.0)
    assert [len(a) for a in got] == [0, 0, 0]
    _assert_same(visibility._corner_nodes(box_edges(bare)), loop_corner_nodes(box_edges(bare)))


def _edges_of(start_m: np.ndarray, vector_m: np.ndarray) -> EdgeSet:
    """Bare edges (only what `_gap_nodes` reads is meaningful)."""
    n = len(start_m)
    return EdgeSet(
        start_m=start_m, vector_m=vector_m, box_index=np.zeros(n, dtype=int), edge_sides=np.tile([0, -1, -1], (n, 1)),
        edge_corners=np.zeros((n, 2), dtype=int), corners_m=np.zeros((0, 3)), corner_sides=np.zeros((0, 3), dtype=int),
        corner_box=np.zeros(0, dtype=int), box_edge_start=np.zeros(1, dtype=int),
    )


@pytest.mark.parametrize("side", ["hi", "lo"])
def test_gap_node_of_a_box_ending_in_the_cell_before_the_edge(side):
    """A face plane 2 * NODE_OFFSET_M beyond a box lies inside an edge, while the box itself
    ends (by less than that) in the grid cell before the edge's first cell: still found."""
    rng = np.random.default_rng(8)
    lo = rng.uniform(0.0, 20.0, size=(200, 3))
    hi = lo + rng.uniform(0.2, 1.0, size=(200, 3))
    grid = broad_phase.build_grid(lo, hi, lo.min(axis=0), hi.max(axis=0))  # as `_gap_nodes` builds it
    k = int(grid.shape[0]) // 2
    x_m = grid.origin[0] + k / grid.inv_cell[0]  # a cell boundary along x
    gap_m = 1.5 * NODE_OFFSET_M
    if side == "hi":  # the probe box ends just below x_m, the edge (run backwards) ends just above it
        lo[0], hi[0] = (x_m - 1.0, 8.0, 8.0), (x_m - gap_m, 9.0, 9.0)
        start, vector = np.array([[x_m + 0.1 * NODE_OFFSET_M + 3.0, 8.5, 8.5]]), np.array([[-3.0, 0.0, 0.0]])
    else:  # the probe box starts just above x_m, the edge ends just below it
        lo[0], hi[0] = (x_m + gap_m, 8.0, 8.0), (x_m + 1.0, 9.0, 9.0)
        start, vector = np.array([[x_m - 0.1 * NODE_OFFSET_M - 3.0, 8.5, 8.5]]), np.array([[3.0, 0.0, 0.0]])
    probe = broad_phase.build_grid(lo, hi, lo.min(axis=0), hi.max(axis=0))
    assert np.array_equal(probe.shape, grid.shape) and np.array_equal(probe.origin, grid.origin)
    box_cell = broad_phase._box_cell_ranges(lo[:1], hi[:1], probe.origin, probe.inv_cell, probe.shape)
    edge_cell = int(np.floor((start[0, 0] + vector[0, 0] - probe.origin[0]) * probe.inv_cell[0]))  # its end nearest the box
    assert (box_cell[1][0, 0] == k - 1 and edge_cell == k) if side == "hi" else (box_cell[0][0, 0] == k and edge_cell == k - 1)
    edges = _edges_of(start, vector)
    want = dense_gap_nodes(edges, lo, hi, 0.0)
    assert len(want[0]) >= 1
    _assert_same(visibility._gap_nodes(edges, lo, hi, 0.0), want)


GRAPH_WORLDS = [
    ("hard-window-1", None),
    ("hard-pillar-forest", None),
    ("hard-warehouse", 0.0),
    ("hard-city-100", None),
    ("hard-city-1000", 0.0),
    ("hard-city-1000", None),
]


@pytest.mark.parametrize("name, reach", GRAPH_WORLDS, ids=[f"{n}-{r}" for n, r in GRAPH_WORLDS])
def test_graph_nodes_equal_with_dense_nodes(name, reach, monkeypatch):
    world = _world_of(hard_case(name))
    spacing = visibility.default_edge_spacing_m(world) * 1.7
    build = visibility.graph_nodes.__wrapped__  # not the lru cache
    got = build(world, spacing, 200, reach)
    monkeypatch.setattr(visibility, "_gap_nodes", lambda edges, lo, hi, reach, grid=None: dense_gap_nodes(edges, lo, hi, reach))
    monkeypatch.setattr(visibility, "_corner_nodes", loop_corner_nodes)
    want = build(world, spacing, 200, reach)
    assert got.edges is want.edges
    _assert_same(
        (got.points_m, got.node_edge, got.node_t, got.node_sides),
        (want.points_m, want.node_edge, want.node_t, want.node_sides),
    )


def test_graph_nodes_equal_with_dense_nodes_on_random_touching_boxes(monkeypatch):
    world = _lattice_world(7, 150, 0.2, 2e-13)
    build = visibility.graph_nodes.__wrapped__
    got = build(world, 1.3, 200, 1.3)
    monkeypatch.setattr(visibility, "_gap_nodes", lambda edges, lo, hi, reach, grid=None: dense_gap_nodes(edges, lo, hi, reach))
    monkeypatch.setattr(visibility, "_corner_nodes", loop_corner_nodes)
    want = build(world, 1.3, 200, 1.3)
    assert len(got.points_m) > 0
    _assert_same(
        (got.points_m, got.node_edge, got.node_t, got.node_sides),
        (want.points_m, want.node_edge, want.node_t, want.node_sides),
    )
