"""Broad phase for the obstacles: a uniform grid over the (inflated) convex pieces, in numba arrays.

The grid's items are closed convex polyhedra (`obstacle_pieces.py`): a bounding box lo-hi,
intersected with the item's half-spaces `planes[plane_start[i]:plane_start[i + 1]]`
(nx x + ny y + nz z <= c). A box is an item with no further half-spaces (its bounding box is its
six planes), so on a map of boxes every test is the slab test alone, with the same arithmetic as
before other shapes existed; a prism's convex piece adds a clip of the slab interval by each of
its walls (`seg_hits_item`, `point_in_item`), still exact and closed. Any other convex shape
plugs in the same way (half-spaces in any direction), without touching a planner or a kernel.

Every point and segment check of the planners and of `refine` goes through these kernels, so
a check looks only at the boxes registered in the grid cells it passes, not at every box:
the cost follows the geometry near the query, not the number of boxes (a city cut into ten
times more boxes costs about the same). The narrow phase is the exact closed slab test of
`collision.segments_hit_boxes` (same arithmetic), so the answers are exactly those of the
brute-force loop: the same boxes hit, the same first containing box, the same nearest
blocking box.

Soundness: a box is registered in every cell its extent touches, widened by `EPS_CELLS` of a
cell; a segment visits, slab by slab along its major axis, every cell its own sweep touches,
widened the same way. A point where segment and box meet lies in a cell both visit. The grid
spans the map bounds and every box, and cells outside it hold no box, so a query there is
clamped to the border cells. Maps with at most `BRUTE_FORCE_MAX_BOXES` boxes get one cell
(the plain loop is faster there).

`BoxGrid` is a namedtuple of arrays so the kernels take it as one argument. Its `stamp` and
`counter` arrays mark boxes already tested by the current query (a box spans several cells):
the kernels are not re-entrant, which numba's GIL-holding calls guarantee within a process.

The query kernels are inlined into their callers (`_obstacle_kernels`, `tree_kernels`,
`planners/_visibility_kernels`, `planners/_edge_kernels`): a call would pass the grid's eleven
arrays by value. numba's on-disk cache checks only the caller's own file, so after editing this
module delete the `__pycache__/*.nbi, *.nbc` of those modules (a fresh checkout has none).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

BRUTE_FORCE_MAX_BOXES = 24
CELLS_PER_BOX = 2.0  # target grid cells per box
MAX_CELLS = 2_000_000
MAX_ENTRIES_PER_BOX = 24  # coarsen the grid while boxes register in more cells than this on average
EPS_CELLS = 1e-7

BoxGrid = namedtuple(
    "BoxGrid",
    ["lo", "hi", "center", "radius", "origin", "inv_cell", "shape", "cell_start", "cell_boxes", "stamp", "counter",
     "plane_start", "planes"],
)


# --------------------------------------------------------------------------------- build


def build_grid(lo_m: np.ndarray, hi_m: np.ndarray, bounds_lo_m: np.ndarray, bounds_hi_m: np.ndarray,
               plane_start: np.ndarray | None = None, planes: np.ndarray | None = None) -> BoxGrid:
    """The grid of closed items lo/hi (M, 3) over the map bounds (and every item); `plane_start` (M + 1,)
    and `planes` (P, 4): the items' half-spaces (module notes), none by default (boxes)."""
    lo = np.ascontiguousarray(lo_m, dtype=float).reshape(-1, 3)
    hi = np.ascontiguousarray(hi_m, dtype=float).reshape(-1, 3)
    m = len(lo)
    if plane_start is None:
        plane_start, planes = np.zeros(m + 1, dtype=np.int64), np.zeros((0, 4))
    plane_start = np.ascontiguousarray(plane_start, dtype=np.int64)
    planes = np.ascontiguousarray(planes, dtype=float).reshape(-1, 4)
    origin = np.asarray(bounds_lo_m, dtype=float).copy()
    top = np.asarray(bounds_hi_m, dtype=float).copy()
    if m:
        origin = np.minimum(origin, lo.min(axis=0))
        top = np.maximum(top, hi.max(axis=0))
    extent = np.maximum(top - origin, 1e-9)
    shape = _grid_shape(lo, hi, origin, extent)
    inv_cell = shape / extent
    first, last = _box_cell_ranges(lo, hi, origin, inv_cell, shape)
    cell_start, cell_boxes = _fill_cells(first, last, shape)
    return BoxGrid(
        lo, hi, (lo + hi) / 2.0, np.linalg.norm(hi - lo, axis=1) / 2.0, origin, inv_cell, shape.astype(np.int64),
        cell_start, cell_boxes, np.zeros(m, dtype=np.int64), np.zeros(1, dtype=np.int64), plane_start, planes,
    )


def _grid_shape(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, extent: np.ndarray) -> np.ndarray:
    """Cells per axis: about CELLS_PER_BOX cells per box, near-cubic, coarser while boxes span
    too many cells each (large boxes over a fine grid cost memory and gain nothing)."""
    m = len(lo)
    if m <= BRUTE_FORCE_MAX_BOXES:
        return np.ones(3, dtype=np.int64)
    target = min(CELLS_PER_BOX * m, MAX_CELLS)
    cell = (float(np.prod(extent)) / target) ** (1.0 / 3.0)
    shape = np.clip(np.ceil(extent / cell), 1, None).astype(np.int64)
    while shape.max() > 1:
        first, last = _box_cell_ranges(lo, hi, origin, shape / extent, shape)
        entries = float(np.prod(last - first + 1, axis=1).sum())
        if entries <= MAX_ENTRIES_PER_BOX * m:
            break
        shape = np.maximum(1, (shape + 1) // 2)
    return shape


def _box_cell_ranges(lo, hi, origin, inv_cell, shape) -> tuple[np.ndarray, np.ndarray]:
    top = shape - 1
    first = np.clip(np.floor((lo - origin) * inv_cell - EPS_CELLS), 0, top).astype(np.int64)
    last = np.clip(np.floor((hi - origin) * inv_cell + EPS_CELLS), 0, top).astype(np.int64)
    return first, last


@njit(cache=True)
def _fill_cells(first, last, shape):
    """CSR lists of box indices per cell (cell id = (x * ny + y) * nz + z), ascending within a cell."""
    n_cells = shape[0] * shape[1] * shape[2]
    counts = np.zeros(n_cells + 1, dtype=np.int64)
    for b in range(first.shape[0]):
        for x in range(first[b, 0], last[b, 0] + 1):
            for y in range(first[b, 1], last[b, 1] + 1):
                for z in range(first[b, 2], last[b, 2] + 1):
                    counts[(x * shape[1] + y) * shape[2] + z + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    boxes = np.empty(start[-1], dtype=np.int32)
    for b in range(first.shape[0]):
        for x in range(first[b, 0], last[b, 0] + 1):
            for y in range(first[b, 1], last[b, 1] + 1):
                for z in range(first[b, 2], last[b, 2] + 1):
                    c = (x * shape[1] + y) * shape[2] + z
                    boxes[fill[c]] = b
                    fill[c] += 1
    return start, boxes


# ---------------------------------------------------------------------- narrow phase


@njit(cache=True)
def seg_hits_box(a, b, lo, hi) -> bool:
    """Closed segment a-b vs closed box lo-hi: the slab arithmetic of `collision._slab_hits`."""
    t_in = 0.0
    t_out = 1.0
    for axis in range(3):
        d = b[axis] - a[axis]
        if d == 0.0:
            if a[axis] < lo[axis] or a[axis] > hi[axis]:
                return False
        else:
            t1 = (lo[axis] - a[axis]) / d
            t2 = (hi[axis] - a[axis]) / d
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > t_in:
                t_in = t1
            if t2 < t_out:
                t_out = t2
            if t_in > t_out:
                return False
    return True


@njit(cache=True)
def point_in_box(p, lo, hi) -> bool:
    for axis in range(3):
        if p[axis] < lo[axis] or p[axis] > hi[axis]:
            return False
    return True


@njit(cache=True)
def seg_hits_item(a, b, g, item) -> bool:
    """Closed segment a-b vs grid item `item`: the slab test on its bounding box (the arithmetic of
    `seg_hits_box`), then (a prism's piece) the slab interval clipped by each half-space n.p <= c
    (Liang-Barsky again). Scalar indexing only: an inlined helper taking array views ran 40x slower."""
    t_in = 0.0
    t_out = 1.0
    for axis in range(3):
        d = b[axis] - a[axis]
        if d == 0.0:
            if a[axis] < g.lo[item, axis] or a[axis] > g.hi[item, axis]:
                return False
        else:
            t1 = (g.lo[item, axis] - a[axis]) / d
            t2 = (g.hi[item, axis] - a[axis]) / d
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > t_in:
                t_in = t1
            if t2 < t_out:
                t_out = t2
            if t_in > t_out:
                return False
    for k in range(g.plane_start[item], g.plane_start[item + 1]):
        nx, ny, nz, c = g.planes[k, 0], g.planes[k, 1], g.planes[k, 2], g.planes[k, 3]
        f0 = nx * a[0] + ny * a[1] + nz * a[2] - c  # <= 0 inside
        df = nx * (b[0] - a[0]) + ny * (b[1] - a[1]) + nz * (b[2] - a[2])
        if df == 0.0:
            if f0 > 0.0:
                return False
        elif df > 0.0:
            t_out = min(t_out, -f0 / df)
        else:
            t_in = max(t_in, -f0 / df)
        if t_in > t_out:
            return False
    return True


@njit(cache=True)
def point_in_item(p, g, item) -> bool:
    """Closed point-in-item test: the bounding box, then every half-space."""
    for axis in range(3):
        if p[axis] < g.lo[item, axis] or p[axis] > g.hi[item, axis]:
            return False
    for k in range(g.plane_start[item], g.plane_start[item + 1]):
        if g.planes[k, 0] * p[0] + g.planes[k, 1] * p[1] + g.planes[k, 2] * p[2] > g.planes[k, 3]:
            return False
    return True


# ------------------------------------------------------------------- grid traversal


@njit(cache=True)
def _cell_index(value, origin, inv_cell, n) -> int:
    i = int(np.floor((value - origin) * inv_cell))
    return min(max(i, 0), n - 1)


@njit(cache=True)
def _widened_range(u0, u1, n):
    """Cells [j0, j1] of cell coordinates u0..u1 (either order), widened by EPS_CELLS, clamped."""
    lo_u = min(u0, u1)
    hi_u = max(u0, u1)
    j0 = int(np.floor(lo_u - EPS_CELLS))
    j1 = int(np.floor(hi_u + EPS_CELLS))
    return min(max(j0, 0), n - 1), min(max(j1, 0), n - 1)


@njit(cache=True)
def _next_query(g) -> int:
    g.counter[0] += 1
    return g.counter[0]


@njit(cache=True, inline="always")
def _test_box(a, b, box, g, mode, d0, d1, d2, length_sq):
    """Mode 2's bounding-sphere screen (Algorithm 2: the height of the centre over the leg
    against R), then the exact test. Returns (hit, distance of the sphere from a)."""
    if mode == 2:
        c0, c1, c2 = g.center[box, 0], g.center[box, 1], g.center[box, 2]
        t = 0.0
        if length_sq > 0.0:
            t = ((c0 - a[0]) * d0 + (c1 - a[1]) * d1 + (c2 - a[2]) * d2) / length_sq
            t = min(max(t, 0.0), 1.0)
        h = np.sqrt((a[0] + t * d0 - c0) ** 2 + (a[1] + t * d1 - c1) ** 2 + (a[2] + t * d2 - c2) ** 2)
        if h > g.radius[box] + 1e-9:
            return False, 0.0
        if not seg_hits_item(a, b, g, box):
            return False, 0.0
        return True, np.sqrt((c0 - a[0]) ** 2 + (c1 - a[1]) ** 2 + (c2 - a[2]) ** 2) - g.radius[box]
    return seg_hits_item(a, b, g, box), 0.0


@njit(cache=True)
def _slab_range(ua, ub, t0, t1, n):
    """Cells of one axis swept by cell coordinates ua + t (ub - ua), t in [t0, t1], widened."""
    du = ub - ua
    return _widened_range(ua + t0 * du, ua + t1 * du, n)


@njit(cache=True, inline="always")
def _visit_segment(a, b, g, mode, out):
    """Walk the cells of segment a-b and test each box once (scalars only: no allocation).

    mode 0: return 1 at the first box hit (else 0); mode 1: write every box hit into `out`
    and return how many; mode 2: return the blocking box nearest to a (Algorithm 2's sorting
    phase: bounding-sphere screen, then the exact test; the lowest index on ties), or -1."""
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length_sq = d0 * d0 + d1 * d1 + d2 * d2
    count = 0
    best = -1
    best_distance = np.inf
    if g.cell_start.shape[0] == 2:  # one cell: the plain loop, no stamps
        for box in range(g.lo.shape[0]):
            hit, distance = _test_box(a, b, box, g, mode, d0, d1, d2, length_sq)
            if not hit:
                continue
            if mode == 0:
                return 1
            if mode == 1:
                out[count] = box
                count += 1
            elif distance < best_distance:
                best_distance = distance
                best = box
        return best if mode == 2 else count
    nx, ny, nz = g.shape[0], g.shape[1], g.shape[2]
    query = _next_query(g)
    ua0 = (a[0] - g.origin[0]) * g.inv_cell[0]
    ua1 = (a[1] - g.origin[1]) * g.inv_cell[1]
    ua2 = (a[2] - g.origin[2]) * g.inv_cell[2]
    ub0 = (b[0] - g.origin[0]) * g.inv_cell[0]
    ub1 = (b[1] - g.origin[1]) * g.inv_cell[1]
    ub2 = (b[2] - g.origin[2]) * g.inv_cell[2]
    # The major axis (most cells crossed) is walked slab by slab.
    major = 0
    span = abs(ub0 - ua0)
    if abs(ub1 - ua1) > span:
        major, span = 1, abs(ub1 - ua1)
    if abs(ub2 - ua2) > span:
        major = 2
    if major == 0:
        um_a, um_b, n_major = ua0, ub0, nx
    elif major == 1:
        um_a, um_b, n_major = ua1, ub1, ny
    else:
        um_a, um_b, n_major = ua2, ub2, nz
    du = um_b - um_a
    i0, i1 = _widened_range(um_a, um_b, n_major)
    for i in range(i0, i1 + 1):
        t0 = 0.0
        t1 = 1.0
        if du != 0.0:
            s_lo = -np.inf if i == 0 else i - EPS_CELLS
            s_hi = np.inf if i == n_major - 1 else i + 1 + EPS_CELLS
            ta = (s_lo - um_a) / du
            tb = (s_hi - um_a) / du
            t0 = max(min(ta, tb), 0.0)
            t1 = min(max(ta, tb), 1.0)
            if t0 > t1:
                continue
        x0, x1 = (i, i) if major == 0 else _slab_range(ua0, ub0, t0, t1, nx)
        y0, y1 = (i, i) if major == 1 else _slab_range(ua1, ub1, t0, t1, ny)
        z0, z1 = (i, i) if major == 2 else _slab_range(ua2, ub2, t0, t1, nz)
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                for z in range(z0, z1 + 1):
                    c = (x * ny + y) * nz + z
                    for e in range(g.cell_start[c], g.cell_start[c + 1]):
                        box = g.cell_boxes[e]
                        if g.stamp[box] == query:
                            continue
                        g.stamp[box] = query
                        hit, distance = _test_box(a, b, box, g, mode, d0, d1, d2, length_sq)
                        if not hit:
                            continue
                        if mode == 0:
                            return 1
                        if mode == 1:
                            out[count] = box
                            count += 1
                        elif distance < best_distance or (distance == best_distance and box < best):
                            best_distance = distance
                            best = box
    return best if mode == 2 else count


@njit(cache=True)
def seg_free(a, b, g) -> bool:
    """True if the closed segment a-b meets no box."""
    return _visit_segment(a, b, g, 0, g.stamp) == 0  # `out` is unused in this mode


@njit(cache=True)
def first_blocking_box(a, b, g) -> int:
    """The box nearest to a among those the leg a-b hits (sorting phase of Algorithm 2), or -1."""
    return _visit_segment(a, b, g, 2, g.stamp)  # `out` is unused in this mode


@njit(cache=True)
def point_box(p, g) -> int:
    """The lowest index of a box containing p (closed), or -1. Every box containing p is
    registered in p's cell, and a cell lists its boxes in ascending order."""
    shape = g.shape
    x = _cell_index(p[0], g.origin[0], g.inv_cell[0], shape[0])
    y = _cell_index(p[1], g.origin[1], g.inv_cell[1], shape[1])
    z = _cell_index(p[2], g.origin[2], g.inv_cell[2], shape[2])
    c = (x * shape[1] + y) * shape[2] + z
    for e in range(g.cell_start[c], g.cell_start[c + 1]):
        box = g.cell_boxes[e]
        if point_in_item(p, g, box):
            return box
    return -1


# ------------------------------------------------------------------------ batches


@njit(cache=True)
def segments_free(starts, ends, g):
    """bool (N,): which of the segments starts[i]-ends[i] meet no box."""
    out = np.empty(starts.shape[0], dtype=np.bool_)
    for i in range(starts.shape[0]):
        out[i] = _visit_segment(starts[i], ends[i], g, 0, g.stamp) == 0  # `out` unused in mode 0
    return out


@njit(cache=True)
def points_box(points, g):
    """int (N,): point_box of every row."""
    out = np.empty(points.shape[0], dtype=np.int64)
    for i in range(points.shape[0]):
        out[i] = point_box(points[i], g)
    return out


@njit(cache=True)
def hit_matrix(starts, ends, g):
    """bool (N, M): segment i touches or crosses box m."""
    m = g.lo.shape[0]
    out = np.zeros((starts.shape[0], m), dtype=np.bool_)
    scratch = np.empty(m, dtype=np.int64)
    for i in range(starts.shape[0]):
        count = _visit_segment(starts[i], ends[i], g, 1, scratch)
        for j in range(count):
            out[i, scratch[j]] = True
    return out


@njit(cache=True)
def boxes_near_point(p, g, radius_m, out) -> int:
    """Every box whose closed extent comes within `radius_m` of p (L-infinity, so a superset of
    the Euclidean ball) into `out`; returns how many."""
    shape = g.shape
    query = _next_query(g)
    lo_idx = np.empty(3, dtype=np.int64)
    hi_idx = np.empty(3, dtype=np.int64)
    for k in range(3):
        lo_idx[k] = _cell_index(p[k] - radius_m, g.origin[k], g.inv_cell[k], shape[k])
        hi_idx[k] = _cell_index(p[k] + radius_m, g.origin[k], g.inv_cell[k], shape[k])
    count = 0
    for x in range(lo_idx[0], hi_idx[0] + 1):
        for y in range(lo_idx[1], hi_idx[1] + 1):
            for z in range(lo_idx[2], hi_idx[2] + 1):
                c = (x * shape[1] + y) * shape[2] + z
                for e in range(g.cell_start[c], g.cell_start[c + 1]):
                    box = g.cell_boxes[e]
                    if g.stamp[box] == query:
                        continue
                    g.stamp[box] = query
                    near = True
                    for k in range(3):
                        if p[k] < g.lo[box, k] - radius_m or p[k] > g.hi[box, k] + radius_m:
                            near = False
                            break
                    if near:
                        out[count] = box
                        count += 1
    return count
