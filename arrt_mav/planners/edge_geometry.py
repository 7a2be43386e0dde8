"""Edges of the inflated boxes and the continuous optimisation of bend points along them.

Among axis-aligned boxes a shortest path is a polyline that bends only on box edges (or at
start/goal). Our collision model makes the obstacle set closed (`collision.py`): a segment
that merely *touches* a box inflated by the clearance collides. A path lying exactly on an
inflated box edge would therefore be rejected, so every point produced here lies on the
edges of a slightly larger box, inflated by `clearance_m + NODE_OFFSET_M`:

- A point on such an offset edge is `NODE_OFFSET_M` outside the clearance box in the two
  axes across the edge, hence free.
- A segment between two points of the same offset face lies in that face, a plane
  `NODE_OFFSET_M` outside the clearance box, hence free; a segment between points of
  offset edges that share no face cuts through the box and is (correctly) rejected.
- The cost of the offset is O(NODE_OFFSET_M) per bend: ~1e-6 m, far below any tolerance.

Degenerate boxes (a zero-thickness plate, a line segment, a point) would give pairs of
edges only 2·NODE_OFFSET_M apart, which makes bends on them nearly coincident and badly
coupled. So the first zero-thickness axis of a box is *collapsed*: its edges sit in the
plate's own plane (still `NODE_OFFSET_M` clear in the other axes, hence free), and the
duplicate edges vanish. Only one axis is ever collapsed, so a line or point obstacle keeps
an offset in the remaining axes and its nodes stay outside it.

Offset boxes are clipped to the map bounds: edges stay inside the map, and where a box
pierces a bounds face the clipped box's edges on that face are the places a path hugging
the bounds can bend around it ("virtual" edges; they carry no outward normal).

Prisms: among vertical prisms a shortest path bends on their vertical edges (at the footprint's
vertices) and on their roof and floor outlines. Their edges are those of the planning prism
offset once more by NODE_OFFSET_M (mitred, so each wall plane moves out by exactly that much and
the argument above holds wall by wall): one vertical edge per vertex of every ring (holes too),
the roof outline and, unless the prism stands on or below the map floor, the floor outline;
clipped to the map's heights, and dropped where a vertex lies outside the map's x/y bounds. They
carry no axis-aligned outward normals (sides 0: the visibility planner's tangency screen leaves
them unscreened). Each edge belongs to the convex piece of its prism whose bounding box holds it
(so the broad phase finds it near that piece); `of_obstacles` widens a piece to all its prism's
edges, which is what a blocked leg needs.

The optimisation works on a fixed *edge sequence*: bend i sits at `start_m[e_i] + t_i
vector_m[e_i]`, t_i in [0, 1]. Path length is convex in (t_1..t_k) (a sum of norms of affine
maps), so coordinate descent with the exact 1-D minimiser and a projected Newton step both
reach the optimum of the sequence; every accepted move is re-checked with the exact closed
slab test (through the broad phase of the planning boxes, `GridChecker.grid`), so a free path
stays free and never gets longer. The per-bend loops run compiled (`_edge_kernels.py`, the
same arithmetic as the numpy code they replaced); the functions here orchestrate them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from arrt_mav.collision import GridChecker
from arrt_mav.planners import _edge_kernels as kernels
from arrt_mav.planners.offsets import NODE_OFFSET_M, EPS_MARGIN_M
from arrt_mav.obstacle_pieces import convex_pieces_of
from arrt_mav.prism_geometry import offset_footprint, polygon_rings
from arrt_mav.world import World

_DEGENERATE_M = 1e-12
_NEWTON_COLLISION_TRIES = 3
_FREE_TARGET_TRIES = 4
_INSERTION_MIN_GAIN = 1e-4  # a bend insertion is tried only where it may gain this fraction of the length
_SCREEN_SLACK = 1e-10  # bend_gains_m's rounding is below 1e-14 of the length: a wide margin


@dataclass(frozen=True, eq=False)
class EdgeSet:
    """The offset, bounds-clipped edges of every box of a world, in box order.

    Sides are -1 / +1 where a point sits on the low / high offset face of its own box in that
    axis (an outward normal), 0 where it does not (along the edge, collapsed or clipped).
    `box_edge_start[j]:box_edge_start[j + 1]` are the edges of box j (`of_box`).
    """

    start_m: np.ndarray  # (E, 3)
    vector_m: np.ndarray  # (E, 3): end - start
    box_index: np.ndarray  # (E,), ascending
    edge_sides: np.ndarray  # (E, 3) int
    edge_corners: np.ndarray  # (E, 2) corner ids of t = 0 and t = 1
    corners_m: np.ndarray  # (C, 3)
    corner_sides: np.ndarray  # (C, 3) int
    corner_box: np.ndarray  # (C,)
    box_edge_start: np.ndarray  # (boxes + 1,)
    item_first: np.ndarray | None = None  # (items,): the first grid item of each item's obstacle (None: itself)
    item_last: np.ndarray | None = None  # (items,): its last item
    edge_normals: np.ndarray | None = None  # (E, 9): up to 3 outward normals per edge (None: from edge_sides)
    corner_normals: np.ndarray | None = None  # (C, 9): the same per corner (None: from corner_sides)

    @functools.cached_property
    def edge_normals_all(self) -> np.ndarray:
        """(E, 9) the tangency screen's normals of every edge: a box edge's are its sides times the axes."""
        return normals_from_sides(self.edge_sides) if self.edge_normals is None else self.edge_normals

    @functools.cached_property
    def corner_normals_all(self) -> np.ndarray:
        return normals_from_sides(self.corner_sides) if self.corner_normals is None else self.corner_normals

    @property
    def count(self) -> int:
        return len(self.start_m)

    def points_m(self, edges: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self.start_m[edges] + np.asarray(t, dtype=float)[..., None] * self.vector_m[edges]

    def of_box(self, box: int) -> np.ndarray:
        """The edge ids of one box."""
        return np.arange(self.box_edge_start[box], self.box_edge_start[box + 1])

    def of_boxes(self, boxes: np.ndarray) -> np.ndarray:
        """The edge ids of several boxes, ascending for ascending boxes."""
        boxes = np.asarray(boxes, dtype=int)
        if len(boxes) == 0:
            return np.zeros(0, dtype=int)
        first, last = self.box_edge_start[boxes], self.box_edge_start[boxes + 1]
        counts = last - first
        offsets = np.repeat(first - np.cumsum(counts) + counts, counts)
        return np.arange(int(counts.sum())) + offsets

    def of_obstacles(self, items: np.ndarray) -> np.ndarray:
        """The edge ids of the obstacles the grid items belong to (a box: its own; a prism's piece:
        every piece of that prism), ascending."""
        items = np.asarray(items, dtype=int)
        if self.item_first is None or len(items) == 0:
            return self.of_boxes(items)
        ranges = [np.arange(self.box_edge_start[self.item_first[j]], self.box_edge_start[self.item_last[j] + 1])
                  for j in np.unique(items)]
        return np.unique(np.concatenate(ranges))

    @functools.cached_property
    def corner_edges(self) -> tuple[tuple[tuple[int, int], ...], ...]:
        """(edge, end) pairs meeting at each corner, end 0 = t 0, 1 = t 1 (built on first use)."""
        incident: list[list[tuple[int, int]]] = [[] for _ in range(len(self.corners_m))]
        for e, (c0, c1) in enumerate(self.edge_corners.tolist()):
            incident[c0].append((e, 0))
            incident[c1].append((e, 1))
        return tuple(tuple(x) for x in incident)


def compute_planning_boxes(world: World, merge: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The planning boxes of a world: (lo, hi), each (n, 3); `merge=False`: one per world box,
    in the world's order.

    Each clearance box grows by `offsets.EPS_MARGIN_M` (1e-6 m) on every side, so a
    path free for these boxes keeps that margin from the clearance boxes and an independent
    checker can never call it touching (DESIGN.md §2). Boxes whose union is a box (the same
    extent in two axes, overlapping or touching in the third: a building cut into stacked
    slices) are merged into it, which changes no point's status but spares the planners
    detours around seams that are not there. A face closer than NODE_OFFSET_M to a bounds
    face (but inside the map) is extended to it: a path threading such a sub-offset gap
    would be free only by a hair, so the planners treat the gap as closed. These boxes
    contain the world's, so whatever is free for them is free for `collision.NumpyChecker`."""
    lo, hi = world.box_arrays(world.clearance_m + EPS_MARGIN_M)
    if merge:
        lo, hi = coalesce_boxes(lo, hi)
    bounds_lo = np.asarray(world.bounds_min_m, dtype=float)
    bounds_hi = np.asarray(world.bounds_max_m, dtype=float)
    lo = np.where((lo > bounds_lo) & (lo - bounds_lo < NODE_OFFSET_M), bounds_lo, lo)
    hi = np.where((hi < bounds_hi) & (bounds_hi - hi < NODE_OFFSET_M), bounds_hi, hi)
    return lo, hi


def compute_planning_pieces(world: World, merge: bool = True):
    """The planning boxes (`compute_planning_boxes`) and the world's prisms inflated by the clearance
    plus the margin, as convex pieces (`obstacle_pieces.ConvexPieces`); a roof or floor closer
    than NODE_OFFSET_M to the map's top or floor is extended to it, as for boxes."""

    lo, hi = compute_planning_boxes(world, merge)
    pieces = convex_pieces_of(world, world.clearance_m + EPS_MARGIN_M, lo, hi)
    z_lo, z_hi = float(world.bounds_min_m[2]), float(world.bounds_max_m[2])
    p_lo, p_hi = pieces.lo_m[len(lo):, 2], pieces.hi_m[len(lo):, 2]
    p_lo[(p_lo > z_lo) & (p_lo - z_lo < NODE_OFFSET_M)] = z_lo
    p_hi[(p_hi < z_hi) & (z_hi - p_hi < NODE_OFFSET_M)] = z_hi
    return pieces


def coalesce_boxes(lo_m: np.ndarray, hi_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge every run of boxes that share their extent in two axes (exactly) and overlap or
    touch in the third, axis after axis until nothing merges. The union is unchanged (closed
    boxes); a merged box takes the place of its first member, so boxes that merge with
    nothing keep their order."""
    lo = np.array(lo_m, dtype=float).reshape(-1, 3)
    hi = np.array(hi_m, dtype=float).reshape(-1, 3)
    first = np.arange(len(lo))
    merged_any = len(lo) > 1
    while merged_any:
        merged_any = False
        for axis in range(3):
            a, b = [k for k in range(3) if k != axis]
            order = np.lexsort((lo[:, axis], hi[:, b], lo[:, b], hi[:, a], lo[:, a]))
            keep, new_hi, new_first = _merge_sorted_runs(lo[order], hi[order], first[order], axis, a, b)
            if len(keep) < len(lo):
                merged_any = True
                rows = order[keep]
                lo, hi, first = lo[rows], new_hi, new_first
                place = np.argsort(first, kind="stable")
                lo, hi, first = lo[place], hi[place], first[place]
    return lo, hi


@njit(cache=True)
def _merge_sorted_runs(lo, hi, first, axis, a, b):
    """Rows sorted by their (a, b) extents, then lo[axis]: the first row of each run of rows
    with equal (a, b) extents that overlap or touch along `axis`, the run's hi, its first index."""
    n = lo.shape[0]
    keep = np.empty(n, dtype=np.int64)
    out_hi = np.empty((n, 3))
    out_first = np.empty(n, dtype=np.int64)
    m = -1
    for i in range(n):
        if (m >= 0 and lo[i, a] == lo[keep[m], a] and hi[i, a] == out_hi[m, a] and lo[i, b] == lo[keep[m], b]
                and hi[i, b] == out_hi[m, b] and lo[i, axis] <= out_hi[m, axis]):
            out_hi[m, axis] = max(out_hi[m, axis], hi[i, axis])
            out_first[m] = min(out_first[m], first[i])
            continue
        m += 1
        keep[m] = i
        out_hi[m] = hi[i]
        out_first[m] = first[i]
    return keep[: m + 1], out_hi[: m + 1], out_first[: m + 1]


def offset_box_m(
    lo_m: np.ndarray, hi_m: np.ndarray, bounds_lo_m: np.ndarray, bounds_hi_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """One clearance box -> (lo, hi, lo_side_valid, hi_side_valid) of its offset, collapsed,
    bounds-clipped box; None if it lies outside the bounds."""
    lo = lo_m - NODE_OFFSET_M
    hi = hi_m + NODE_OFFSET_M
    lo_valid = np.ones(3, dtype=bool)
    hi_valid = np.ones(3, dtype=bool)
    degenerate = np.flatnonzero(hi_m - lo_m <= _DEGENERATE_M)
    if len(degenerate):
        axis = int(degenerate[0])
        lo[axis] = hi[axis] = lo_m[axis]
        lo_valid[axis] = hi_valid[axis] = False
    clipped_lo = lo < bounds_lo_m
    clipped_hi = hi > bounds_hi_m
    lo = np.where(clipped_lo, bounds_lo_m, lo)
    hi = np.where(clipped_hi, bounds_hi_m, hi)
    if np.any(lo > hi):
        return None
    return lo, hi, lo_valid & ~clipped_lo, hi_valid & ~clipped_hi


def _box_corners_and_edges(
    lo: np.ndarray, hi: np.ndarray, lo_valid: np.ndarray, hi_valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """Unique corners (K, 3), their sides (K, 3) and edges as corner-index pairs."""
    index_of: dict[tuple[float, float, float], int] = {}
    corners: list[np.ndarray] = []
    sides: list[np.ndarray] = []
    for bits in np.ndindex(2, 2, 2):
        point = np.where(np.array(bits) == 1, hi, lo)
        key = tuple(point.tolist())
        if key in index_of:
            continue
        side = np.zeros(3, dtype=int)
        for axis, bit in enumerate(bits):
            if lo[axis] == hi[axis]:
                continue
            if bit == 0 and lo_valid[axis]:
                side[axis] = -1
            elif bit == 1 and hi_valid[axis]:
                side[axis] = 1
        index_of[key] = len(corners)
        corners.append(point)
        sides.append(side)
    edges: set[tuple[int, int]] = set()
    for axis in range(3):
        if hi[axis] <= lo[axis]:
            continue
        others = [k for k in range(3) if k != axis]
        for b0, b1 in np.ndindex(2, 2):
            a = lo.copy()
            a[others[0]] = (lo, hi)[b0][others[0]]
            a[others[1]] = (lo, hi)[b1][others[1]]
            b = a.copy()
            b[axis] = hi[axis]
            edges.add((index_of[tuple(a.tolist())], index_of[tuple(b.tolist())]))
    return np.array(corners), np.array(sides), sorted(edges)


_TEMPLATE_CACHE: list = []


def _template() -> tuple[np.ndarray, np.ndarray]:
    """Corner bits (8, 3) and edges (12, 2) of a regular box, in `_box_corners_and_edges` order."""
    if not _TEMPLATE_CACHE:
        points, _, edges = _box_corners_and_edges(np.zeros(3), np.ones(3), np.ones(3, bool), np.ones(3, bool))
        _TEMPLATE_CACHE.append((points.astype(bool), np.array(edges, dtype=int)))
    return _TEMPLATE_CACHE[0]


def build_box_edges(world: World, planning) -> EdgeSet:
    """The offset edges of the planning boxes (`planning.lo_m`, `hi_m`), vectorised.

    A regular box (extent in every axis after collapsing and clipping) has 8 distinct corners
    and 12 edges in a fixed order; the others go through `offset_box_m` one by one. The result
    is the same as building every box with `offset_box_m` and `_box_corners_and_edges`."""
    m_items = len(planning.lo_m)
    m = planning.box_count
    lo_c, hi_c = planning.lo_m[:m], planning.hi_m[:m]
    bounds_lo = np.asarray(world.bounds_min_m, dtype=float)
    bounds_hi = np.asarray(world.bounds_max_m, dtype=float)
    bits, template_edges = _template()
    lo = np.maximum(lo_c - NODE_OFFSET_M, bounds_lo)
    hi = np.minimum(hi_c + NODE_OFFSET_M, bounds_hi)
    lo_valid = lo_c - NODE_OFFSET_M >= bounds_lo
    hi_valid = hi_c + NODE_OFFSET_M <= bounds_hi
    regular = np.all(hi_c - lo_c > _DEGENERATE_M, axis=1) & np.all(hi > lo, axis=1)
    corners = np.where(bits[None], hi[:, None, :], lo[:, None, :])  # (m, 8, 3)
    sides = np.where(bits[None], np.where(hi_valid[:, None, :], 1, 0), np.where(lo_valid[:, None, :], -1, 0))
    corner_ok = np.repeat(regular[:, None], 8, axis=1)
    edges = np.broadcast_to(template_edges, (m, 12, 2)).copy()
    edge_ok = np.repeat(regular[:, None], 12, axis=1)
    for j in np.flatnonzero(~regular):
        box = offset_box_m(lo_c[j], hi_c[j], bounds_lo, bounds_hi)
        if box is None:
            continue
        points, box_sides, pairs = _box_corners_and_edges(*box)
        corners[j, : len(points)], sides[j, : len(points)], corner_ok[j, : len(points)] = points, box_sides, True
        if pairs:
            edges[j, : len(pairs)], edge_ok[j, : len(pairs)] = pairs, True
    base = np.cumsum(corner_ok.sum(axis=1)) - corner_ok.sum(axis=1)
    corners_m = corners[corner_ok].reshape(-1, 3)
    sides_arr = sides[corner_ok].reshape(-1, 3).astype(int)
    box_of_corner = np.repeat(np.arange(m), corner_ok.sum(axis=1))
    rows = (edges + base[:, None, None])[edge_ok].reshape(-1, 2)
    edge_box = np.repeat(np.arange(m), edge_ok.sum(axis=1))
    vector = corners_m[rows[:, 1]] - corners_m[rows[:, 0]]
    edge_sides = np.where(vector != 0.0, 0, sides_arr[rows[:, 0]])
    # An edge with no offset face across it (both across-axes clipped to the bounds, or one
    # clipped and one collapsed) lies on its own box (or within NODE_OFFSET_M of it): drop it.
    useful = np.any(edge_sides != 0, axis=1)
    rows, vector, edge_sides, edge_box = rows[useful], vector[useful], edge_sides[useful], edge_box[useful]
    item_first = item_last = edge_normals = corner_normals = None
    if m_items > m:  # prisms: their edges follow the boxes'
        p_corners, p_corner_box, p_rows, p_box, p_corner_normals, p_edge_normals = prism_edges(world, planning)
        edge_normals = np.concatenate([normals_from_sides(edge_sides), p_edge_normals])
        corner_normals = np.concatenate([normals_from_sides(sides_arr), p_corner_normals])
        rows = np.concatenate([rows, p_rows + len(corners_m)]).astype(int)
        corners_m = np.concatenate([corners_m, p_corners])
        sides_arr = np.concatenate([sides_arr, np.zeros((len(p_corners), 3), dtype=int)])
        box_of_corner = np.concatenate([box_of_corner, p_corner_box])
        vector = corners_m[rows[:, 1]] - corners_m[rows[:, 0]]
        edge_sides = np.concatenate([edge_sides, np.zeros((len(p_rows), 3), dtype=int)])
        edge_box = np.concatenate([edge_box, p_box])
        item_first, item_last = obstacle_item_ranges(planning.owner)
    return EdgeSet(
        start_m=corners_m[rows[:, 0]],
        vector_m=vector,
        box_index=edge_box,
        edge_sides=edge_sides,
        edge_corners=rows,
        corners_m=corners_m,
        corner_sides=sides_arr,
        corner_box=box_of_corner,
        box_edge_start=np.searchsorted(edge_box, np.arange(m_items + 1)),
        item_first=item_first,
        item_last=item_last,
        edge_normals=edge_normals,
        corner_normals=corner_normals,
    )


def normals_from_sides(sides: np.ndarray) -> np.ndarray:
    """(n, 3) axis signs -> (n, 9): normal k = sides[:, k] times axis k (zero where no side)."""
    sides = np.asarray(sides, dtype=float).reshape(-1, 3)
    out = np.zeros((len(sides), 3, 3))
    for k in range(3):
        out[:, k, k] = sides[:, k]
    return out.reshape(-1, 9)


def obstacle_item_ranges(owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, last) grid item of each item's obstacle; an obstacle's items are contiguous."""
    owner = np.asarray(owner)
    n = len(owner)
    starts = np.flatnonzero(np.concatenate([[True], owner[1:] != owner[:-1]]))
    ends = np.concatenate([starts[1:], [n]]) - 1
    run = np.repeat(np.arange(len(starts)), np.diff(np.concatenate([starts, [n]])))
    return starts[run], ends[run]


def prism_edges(world: World, planning) -> tuple[np.ndarray, ...]:
    """The prisms' offset edges (module notes): corners (C, 3), each corner's grid item (C,), edges as
    corner-index pairs (E, 2) and each edge's grid item (E,), sorted by item, and the corners' and
    edges' outward normals for the tangency screen ((C, 9), (E, 9)).

    Only convex vertices carry a vertical edge: a shortest path never bends on a reflex (or flat)
    vertex of an obstacle, where the free space is locally convex. A vertical edge's normals are
    its two walls'; a roof (floor) edge's its wall's and up (down); a convex roof (floor) corner's
    its two walls' and up (down); any other corner only up (down), so it is never screened.

    The map's sides clip the outlines: an outline edge keeps its part inside the map's x/y bounds,
    and where a wall crosses a side a "virtual" vertical edge stands on that side (no normals), as
    a box clipped by the bounds has, so a path hugging the map's side can bend around the prism."""
    inflate = world.clearance_m + EPS_MARGIN_M + NODE_OFFSET_M
    bounds_lo = np.asarray(world.bounds_min_m, dtype=float)
    bounds_hi = np.asarray(world.bounds_max_m, dtype=float)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("corners", "corner_item", "corner_normals", "rows", "item",
                                                        "normals")}
    count = 0
    for k, prism in enumerate(world.prisms):
        items = np.flatnonzero(planning.owner == len(world.boxes) + k)
        if len(items) == 0:
            continue
        lo_items, hi_items = planning.lo_m[items, :2], planning.hi_m[items, :2]
        z0 = max(prism.z_min_m - inflate, bounds_lo[2])
        z1 = min(prism.z_max_m + inflate, bounds_hi[2])
        if z0 > z1:
            continue
        levels = [(z1, 1.0, prism.z_max_m + inflate <= bounds_hi[2])]
        if z1 > z0:
            levels.append((z0, -1.0, prism.z_min_m - inflate >= bounds_lo[2]))
        for ring in polygon_rings(offset_footprint(prism.polygon_m, prism.holes_m, inflate)):
            n = len(ring)
            nxt = (np.arange(n) + 1) % n
            prv = (np.arange(n) - 1) % n
            wall = ring[nxt] - ring
            wall_normal = np.column_stack([wall[:, 1], -wall[:, 0]]) / np.hypot(wall[:, 0], wall[:, 1])[:, None]
            turn = wall[prv, 0] * wall[:, 1] - wall[prv, 1] * wall[:, 0]
            convex = turn > 0.0  # interior on the left of every directed edge (outer ring ccw, holes cw)
            inside = np.all((ring >= bounds_lo[:2]) & (ring <= bounds_hi[:2]), axis=1)
            t0, t1 = _clip_to_rectangle(ring, wall, bounds_lo[:2], bounds_hi[:2])
            along = np.flatnonzero(t0 < t1)  # outline edges with a part inside the map
            enters = along[t0[along] > 0.0]  # ... whose part starts (ends) on a side of the map
            leaves = along[t1[along] < 1.0]
            # the points of one level: the ring's vertices, then where walls enter and leave the map
            xy = np.concatenate([ring, ring[enters] + t0[enters, None] * wall[enters],
                                 ring[leaves] + t1[leaves, None] * wall[leaves]])
            first = np.where(t0[along] > 0.0, n + np.searchsorted(enters, along), along)
            last = np.where(t1[along] < 1.0, n + len(enters) + np.searchsorted(leaves, along), nxt[along])
            point_item = items[_holding_item(xy, lo_items, hi_items)]
            along_item = items[_holding_item(ring[along] + (t0[along] + t1[along])[:, None] / 2 * wall[along],
                                             lo_items, hi_items)]
            m = len(xy)
            ids = {}
            for z, up, wanted in levels:
                ids[up] = np.arange(m) + count
                corner_normals = np.zeros((m, 9))
                corner_normals[:, 2] = up
                walls = np.column_stack([wall_normal[prv], np.zeros(n), wall_normal, np.zeros(n), np.zeros(n), np.zeros(n),
                                         np.full(n, up)])
                corner_normals[:n][convex] = walls[convex]
                out["corners"].append(np.column_stack([xy, np.full(m, z)]))
                out["corner_item"].append(point_item)
                out["corner_normals"].append(corner_normals)
                count += m
                if wanted:  # the roof (floor) outline
                    out["rows"].append(np.column_stack([ids[up][first], ids[up][last]]))
                    out["item"].append(along_item)
                    normals = np.zeros((len(along), 9))
                    normals[:, :2] = wall_normal[along]
                    normals[:, 5] = up
                    out["normals"].append(normals)
            if z1 > z0:
                vertical = np.concatenate([np.flatnonzero(convex & inside), np.arange(n, m)])  # + the virtual ones
                out["rows"].append(np.column_stack([ids[-1.0][vertical], ids[1.0][vertical]]))
                out["item"].append(point_item[vertical])
                normals = np.zeros((len(vertical), 9))
                real = vertical < n
                normals[real, :2] = wall_normal[prv[vertical[real]]]
                normals[real, 3:5] = wall_normal[vertical[real]]
                out["normals"].append(normals)
    if not out["rows"]:
        return (np.zeros((0, 3)), np.zeros(0, dtype=int), np.zeros((0, 2), dtype=int), np.zeros(0, dtype=int),
                np.zeros((0, 9)), np.zeros((0, 9)))
    rows, item, normals = (np.concatenate(out[key]) for key in ("rows", "item", "normals"))
    order = np.argsort(item, kind="stable")
    return (np.concatenate(out["corners"]), np.concatenate(out["corner_item"]), rows[order].astype(int), item[order],
            np.concatenate(out["corner_normals"]), normals[order])


def _clip_to_rectangle(start: np.ndarray, vector: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Liang-Barsky in 2D: the parameter interval [t0, t1] of each segment start + t vector, t in [0, 1],
    inside the closed rectangle lo..hi (t0 > t1: none of it)."""
    t0 = np.zeros(len(start))
    t1 = np.ones(len(start))
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(2):
            a, d = start[:, axis], vector[:, axis]
            ta, tb = (lo[axis] - a) / d, (hi[axis] - a) / d
            moving = d != 0.0
            t0 = np.maximum(t0, np.where(moving, np.minimum(ta, tb), np.where((a >= lo[axis]) & (a <= hi[axis]), 0.0, np.inf)))
            t1 = np.minimum(t1, np.where(moving, np.maximum(ta, tb), 1.0))
    return t0, t1


def _holding_item(points_xy: np.ndarray, lo_xy: np.ndarray, hi_xy: np.ndarray) -> np.ndarray:
    """Per point, the index (into lo/hi) of the nearest bounding box: 0 distance for a box holding it
    (an edge sits NODE_OFFSET_M outside its piece, so none holds it exactly)."""
    gap = np.maximum(np.maximum(lo_xy[None] - points_xy[:, None], points_xy[:, None] - hi_xy[None]), 0.0)
    return np.argmin(np.hypot(gap[..., 0], gap[..., 1]), axis=1)


# ------------------------------------------------------------------ 1-D exact minimiser


def best_t_on_lines(start_m: np.ndarray, vector_m: np.ndarray, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
    """argmin over t in [0, 1] of |p(t) - a| + |p(t) - b|, p(t) = start + t vector; rows (N, 3) -> (N,).

    Unfold b about the line into the half-plane opposite a: the optimum is where the straight
    segment a-b' meets the line, t* = ta + (tb - ta) ra / (ra + rb) (ta, tb: projections,
    ra, rb: distances to the line). The function is convex in t, so clipping is exact.
    """
    return kernels.best_t_on_lines(_rows(start_m), _rows(vector_m), _rows(a_m), _rows(b_m))


def _rows(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float).reshape(-1, 3)


def leg_lengths_m(path_m: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(path_m, axis=0), axis=1)


# ------------------------------------------------------------- bends on an edge sequence


@dataclass
class EdgeBends:
    """A polyline whose interior vertices may be bound to edges.

    `edge[i] >= 0`: vertex i is `edges.points_m(edge[i], t[i])`; -1: a free vertex that stays
    where it is. Vertex 0 and the last are always -1 (the endpoints never move).
    """

    path_m: np.ndarray
    edge: np.ndarray
    t: np.ndarray

    def copy(self) -> "EdgeBends":
        return EdgeBends(self.path_m.copy(), self.edge.copy(), self.t.copy())

    @property
    def length_m(self) -> float:
        """float(leg_lengths_m(path_m).sum()), compiled (the same rounding)."""
        return float(kernels.path_length_m(np.ascontiguousarray(self.path_m, dtype=float)))


def _legs_free(checker: GridChecker, a_m: np.ndarray, p_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
    n = len(p_m)
    free = checker.segments_free(np.concatenate([a_m, p_m]), np.concatenate([p_m, b_m]))
    return free[:n] & free[n:]


def _kernel_ready(bends: EdgeBends) -> EdgeBends:
    """`bends` with contiguous float64 / int64 arrays, which the kernels change in place."""
    bends.path_m = np.ascontiguousarray(bends.path_m, dtype=float)
    bends.edge = np.ascontiguousarray(bends.edge, dtype=np.int64)
    bends.t = np.ascontiguousarray(bends.t, dtype=float)
    return bends


def coordinate_sweep(bends: EdgeBends, edges: EdgeSet, checker: GridChecker, halvings: int = 5) -> float:
    """One red-black sweep of exact 1-D moves of the edge-bound bends; returns the gain in m.

    Vertices of one parity move together: their neighbours are of the other parity and stay
    put, so each move is an exact coordinate minimisation and the moves are independent. A
    move whose new legs collide is pulled back towards the old t by halving (convexity keeps
    every intermediate t no worse); if no try is free the bend stays.
    """
    before = bends.length_m
    _kernel_ready(bends)
    kernels.coordinate_sweep(bends.path_m, bends.edge, bends.t, edges.start_m, edges.vector_m, checker.grid, halvings)
    return before - bends.length_m


def _newton_direction(bends: EdgeBends, edges: EdgeSet, movable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradient and projected-Newton direction of the path length w.r.t. the t of `movable`.

    Leg u = q_j+1 - q_j contributes |u|; with q = start + t d, its gradient is +-(u/|u|).d and
    its Hessian d_a^T (I - u u^T / |u|^2) d_b / |u|: tridiagonal in the bends' t. Bounds by
    an active set: a t at 0 (1) whose gradient pushes it further out is held."""
    _kernel_ready(bends)
    grad, free, h = kernels.newton_terms(bends.path_m, bends.edge, bends.t, movable, edges.vector_m)
    step = np.zeros(len(movable))
    if len(h):  # the free bends' Hessian, its diagonal raised by 1e-9 of its largest entry
        try:
            step[free] = -np.linalg.solve(h, grad[free])
        except np.linalg.LinAlgError:
            step[free] = -grad[free]
    return grad, step


def newton_polish(
    bends: EdgeBends, edges: EdgeSet, checker: GridChecker, iterations: int = 30, tol_m: float = 1e-9
) -> tuple[float, bool]:
    """Joint projected-Newton steps on all edge-bound bends, each accepted only if free and
    shorter (backtracking otherwise). Returns (gain in m, converged): converged when the
    predicted gain of the next step is below `tol_m`, i.e. not stopped by an obstacle."""
    before = bends.length_m
    movable = np.flatnonzero(bends.edge >= 0)
    if len(movable) == 0:
        return 0.0, True
    for _ in range(iterations):
        current = bends.length_m
        grad, step = _newton_direction(bends, edges, movable)
        if -0.5 * float(grad @ step) < tol_m:
            return before - bends.length_m, True
        accepted = kernels.newton_line_search(
            bends.path_m, bends.edge, bends.t, movable, step, edges.start_m, edges.vector_m, checker.grid, current
        )
        if not accepted or _bends_coincide(bends):
            return before - bends.length_m, False
        if current - bends.length_m < tol_m:
            return before - bends.length_m, True
    return before - bends.length_m, False


def _bends_coincide(bends: EdgeBends, tol_m: float = 1e-7) -> bool:
    """Two consecutive vertices (nearly) coincide: the length is not smooth there and Newton
    zig-zags; the shortcut merges them and an edge switch continues from the corner."""
    return bool(kernels.any_leg_shorter(_kernel_ready(bends).path_m, tol_m))


def move_to_best_edges(
    bends: EdgeBends, edges: EdgeSet, checker: GridChecker, idx: np.ndarray, options: list[np.ndarray]
) -> bool:
    """Move each vertex idx[k] (no two adjacent) to the best point of the best edge among
    options[k], neighbours fixed, where that is strictly shorter and both new legs are free;
    the vertex becomes bound to that edge (the first option of equal cost). True if any moved."""
    if len(idx) == 0:
        return False
    counts = np.array([len(m) for m in options], dtype=np.int64)
    option_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    option_edges = np.concatenate(options).astype(np.int64) if counts.sum() else np.zeros(0, dtype=np.int64)
    _kernel_ready(bends)
    return bool(kernels.move_to_best_edges(
        bends.path_m, bends.edge, bends.t, np.asarray(idx, dtype=np.int64), option_start, option_edges,
        edges.start_m, edges.vector_m, checker.grid,
    ))


def switch_box_edges(bends: EdgeBends, edges: EdgeSet, checker: GridChecker) -> bool:
    """Let each edge-bound bend jump to another edge of its own box (e.g. across a corner, or
    to the neighbouring edge of a face it grazes) where that is strictly shorter and free.

    Coordinate descent on one edge sequence cannot leave it; this move connects sequences
    that differ by the edge used on one box. Red-black, like the coordinate sweep
    (`move_to_best_edges` per parity). Returns True if any bend switched."""
    _kernel_ready(bends)
    return bool(kernels.switch_box_edges(
        bends.path_m, bends.edge, bends.t, edges.start_m, edges.vector_m, edges.box_index, edges.box_edge_start,
        checker.grid,
    ))


def shortcut_indices(path_m: np.ndarray, checker: GridChecker, bend_box: np.ndarray | None = None) -> np.ndarray:
    """Vertices kept by the greedy shortcut: from each kept vertex jump to the farthest later
    vertex it sees (the next one if it sees none). Only the segments it needs are tested, from
    the far end down; bend_box[m] (the box whose edge vertex m bends on, or -1) lets a segment
    be found blocked by the box of a bend it would drop before the grid is walked."""
    path = np.ascontiguousarray(path_m, dtype=float)
    boxes = np.full(len(path), -1, dtype=np.int64) if bend_box is None else np.asarray(bend_box, dtype=np.int64)
    return kernels.greedy_shortcut_indices(path, boxes, checker.grid)


def drop_removable(bends: EdgeBends, checker: GridChecker, edges: EdgeSet | None = None) -> bool:
    """Greedy shortcut of the vertices (`shortcut_indices`; `edges`, those the bends are bound
    to, supply the bends' boxes). Coincident vertices go too. Never longer (triangle
    inequality). Returns True if any vertex was removed."""
    if len(bends.path_m) <= 2:
        return False
    bend_box = None
    if edges is not None:
        bend_box = np.where(bends.edge >= 0, edges.box_index[np.maximum(bends.edge, 0)], -1)
    kept = shortcut_indices(bends.path_m, checker, bend_box)
    if len(kept) == len(bends.path_m):
        return False
    bends.path_m, bends.edge, bends.t = bends.path_m[kept], bends.edge[kept], bends.t[kept]
    return True


def _insert_at(bends: EdgeBends, i: int, point_m: np.ndarray, edge: int, t: float) -> EdgeBends:
    """A copy with a new edge-bound vertex inserted before vertex i."""
    return EdgeBends(
        np.insert(bends.path_m, i, point_m, axis=0), np.insert(bends.edge, i, edge), np.insert(bends.t, i, t)
    )


def _best_insertion(
    near_m: np.ndarray, far_m: np.ndarray, box: int, edges: EdgeSet, checker: GridChecker, keep_to_m: np.ndarray
) -> tuple[int, float, np.ndarray, float] | None:
    """The best point q on an edge of `box` between `near` and `far` (exact 1-D optimum per
    edge) with both near-q and q-keep_to free: (edge, t, q, |near-q| + |q-far|), or None."""
    options = edges.of_obstacles(np.array([box]))
    if len(options) == 0:
        return None
    near = np.repeat(near_m[None], len(options), axis=0)
    far = np.repeat(far_m[None], len(options), axis=0)
    t = best_t_on_lines(edges.start_m[options], edges.vector_m[options], near, far)
    q = edges.points_m(options, t)
    ok = _legs_free(checker, near, q, np.repeat(keep_to_m[None], len(options), axis=0))
    if not ok.any():
        return None
    cost = np.linalg.norm(q - near, axis=1) + np.linalg.norm(far - q, axis=1)
    k = int(np.flatnonzero(ok)[np.argmin(cost[ok])])
    return int(options[k]), float(t[k]), q[k], float(cost[k])


def _bridge(
    bends: EdgeBends, i: int, target_edge: int, target_t: float, edges: EdgeSet, checker: GridChecker
) -> EdgeBends | None:
    """A copy with vertex i moved to (target_edge, target_t) and, where a leg to it would be
    blocked, a new bend on the blocking box that makes it free; None if that fails."""
    target = edges.points_m(np.array([target_edge]), np.array([target_t]))[0]
    a, b = bends.path_m[i - 1], bends.path_m[i + 1]
    hits = checker.hits(np.array([a, target]), np.array([target, b]))
    out = bends.copy()
    out.edge[i], out.t[i], out.path_m[i] = target_edge, target_t, target
    for side in (1, 0):  # after first, so the index i stays valid for the insertion before
        blocked = np.flatnonzero(hits[side])
        if len(blocked) == 0:
            continue
        near = b if side == 1 else a
        found = [x for x in (_best_insertion(near, target, int(box), edges, checker, target) for box in blocked) if x]
        if not found:
            return None
        edge, t, q, _ = min(found, key=lambda x: x[3])
        out = _insert_at(out, i + side, q, edge, t)
    return out


def insertion_trials(
    bends: EdgeBends, edges: EdgeSet, checker: GridChecker, limit: int = 3, free_options: dict[int, np.ndarray] | None = None
) -> list[EdgeBends]:
    """Trial paths that add a bend where a bend's move is blocked, shortest first.

    A bend whose best position (the exact 1-D optimum on its edge, neighbours fixed; for a free
    vertex, the best point of its candidate edges `free_options[i]`) is out of reach because a
    leg to it would hit a box B usually misses a bend on B: the leg is tangent to B. Two kinds
    of trial: move the bend to its best position and bridge each blocked leg with a new bend on
    B (`_bridge`); or keep it and insert a bend on B where the current path stays free. Trials
    are free but may be longer than `bends`; the caller optimises them and keeps one only if it
    ends shorter."""
    if len(checker.lo_m) == 0:
        return []
    length_m = bends.length_m
    min_gain_m = _INSERTION_MIN_GAIN * length_m
    # A compiled screen first: a bend whose gain is clearly below the threshold (by far more than
    # the rounding of the screen's arithmetic) has no trial; the others are decided exactly.
    gains = kernels.bend_gains_m(_kernel_ready(bends).path_m, bends.edge, edges.start_m, edges.vector_m)
    screen_m = max(min_gain_m, 1e-9) - _SCREEN_SLACK * max(length_m, 1.0)
    trials: list[EdgeBends] = []
    for i in np.flatnonzero(gains > screen_m):
        trials += _edge_bound_trials(bends, int(i), edges, checker, min_gain_m)
    for i, options in (free_options or {}).items():
        for target in _free_targets(bends, i, options, edges, min_gain_m)[:_FREE_TARGET_TRIES]:
            trial = _bridge(bends, i, *target, edges, checker)
            if trial is not None:
                trials.append(trial)
                break
    trials.sort(key=lambda x: x.length_m)
    return trials[:limit]


def _free_targets(bends: EdgeBends, i: int, options: np.ndarray, edges: EdgeSet, min_gain_m: float) -> list[tuple[int, float]]:
    """(edge, t) of the candidate edges that would be shorter for vertex i than where it is
    (collisions ignored), in the order of `options` (the caller's preference)."""
    if len(options) == 0:
        return []
    a = np.repeat(bends.path_m[i - 1][None], len(options), axis=0)
    b = np.repeat(bends.path_m[i + 1][None], len(options), axis=0)
    t = best_t_on_lines(edges.start_m[options], edges.vector_m[options], a, b)
    p = edges.points_m(options, t)
    cost = np.linalg.norm(p - a, axis=1) + np.linalg.norm(b - p, axis=1)
    here = bends.path_m[i]
    old = np.linalg.norm(here - a[0]) + np.linalg.norm(b[0] - here)
    return [(int(options[k]), float(t[k])) for k in np.flatnonzero(cost < old - max(min_gain_m, 1e-12))]


def _edge_bound_trials(bends: EdgeBends, i: int, edges: EdgeSet, checker: GridChecker, min_gain_m: float) -> list[EdgeBends]:
    e = int(bends.edge[i])
    a, b = bends.path_m[i - 1], bends.path_m[i + 1]
    t_best = float(best_t_on_lines(edges.start_m[e][None], edges.vector_m[e][None], a[None], b[None])[0])
    target = edges.points_m(np.array([e]), np.array([t_best]))[0]
    here = bends.path_m[i]
    gain = np.linalg.norm(here - a) + np.linalg.norm(b - here) - np.linalg.norm(target - a) - np.linalg.norm(b - target)
    if gain <= max(min_gain_m, 1e-9):
        return []
    out = []
    bridged = _bridge(bends, i, e, t_best, edges, checker)
    if bridged is not None:
        out.append(bridged)
    hits = checker.hits(np.array([a, target]), np.array([target, b]))
    for side, near in ((0, a), (1, b)):
        found = [
            x for x in (_best_insertion(near, target, int(box), edges, checker, bends.path_m[i]) for box in np.flatnonzero(hits[side])) if x
        ]
        if found:
            edge, t, q, _ = min(found, key=lambda x: x[3])
            out.append(_insert_at(bends, i + side, q, edge, t))
    return out


def _optimise_sequence(
    bends: EdgeBends, edges: EdgeSet, checker: GridChecker, tol_m: float, max_rounds: int, shortcut_first: bool = True
) -> None:
    """In place: Newton polish, coordinate sweeps, edge switches and shortcuts until stable.

    A trial with a freshly inserted bend must not start with a shortcut: that bend is not
    needed yet (the current legs are free), it becomes needed once its neighbours move."""
    if shortcut_first:
        drop_removable(bends, checker, edges)
    for _ in range(max_rounds):
        gain, converged = newton_polish(bends, edges, checker)
        if not converged:
            gain += coordinate_sweep(bends, edges, checker)
        changed = switch_box_edges(bends, edges, checker)
        changed = drop_removable(bends, checker, edges) or changed
        if not changed and (converged or gain < tol_m):
            break


def optimise_on_edges(
    bends: EdgeBends,
    edges: EdgeSet,
    checker: GridChecker,
    *,
    tol_m: float = 1e-6,
    max_rounds: int = 50,
    max_insertions: int = 4,
    free_options: Callable[[EdgeBends], dict[int, np.ndarray]] | None = None,
) -> EdgeBends:
    """Slide the edge-bound bends to the shortest free path of their edge sequence (switching
    edges within a box, dropping bends that become unnecessary, adding a bend where a leg is
    tangent to a box); never longer, never colliding.

    Each round: projected-Newton polish of all bends jointly (fast, handles strongly coupled
    bends); exact coordinate sweeps when Newton gains little (they make progress where a joint
    step is blocked by an obstacle); edge switches; shortcut. When that is stable, bend
    insertions are tried (`insertion_trials`), each kept only if it ends shorter;
    `free_options(bends)` gives candidate edges for free vertices, so they can be bridged too.
    `checker`: the planning boxes' `GridChecker` (`slab_checker(world)`); the compiled moves
    walk its `grid`."""
    out = bends.copy()
    _optimise_sequence(out, edges, checker, tol_m, max_rounds)
    for _ in range(max_insertions):
        improved = False
        for trial in insertion_trials(out, edges, checker, free_options=free_options(out) if free_options else None):
            _optimise_sequence(trial, edges, checker, tol_m, max_rounds, shortcut_first=False)
            if trial.length_m < out.length_m - tol_m:
                out, improved = trial, True
                break
        if not improved:
            break
    return out
