"""Compiled gap-node placement of the visibility graph (`visibility._gap_nodes`).

For each box edge, only the boxes registered in the grid cells around it are looked at (the
uniform grid of `broad_phase.build_grid`), not every box: the cost follows the boxes near each
edge, not edges x boxes.

Which cells: a box puts a node on an edge only when (a) on both axes across the edge the edge's
start lies within [lo - reach, hi + reach] of the box, so the box overlaps the start widened by
reach there, and (b) one of its planes lo - offset, hi + offset along the edge's axis lies
strictly inside the edge, so the box overlaps the edge's span widened by offset. The cells
visited cover these intervals padded by `_PAD_M` plus a relative term (far above the rounding of
the comparisons), and a box is registered in every cell its extent touches, so no such box is
missed. The exact tests are then the dense version's arithmetic, so the nodes are the same.

Output order: per edge, the lo-plane nodes of its near boxes in ascending box order, then the
hi-plane nodes in ascending box order (the dense version's order within one edge), so a
stable dedupe keeps the same representative of nodes that round to one place.

Only the grid's arrays are passed in (no broad_phase function is called), so numba's disk cache
of this module depends on this file alone.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_PAD_M = 1e-6
_PAD_RELATIVE = 1e-9


@njit(cache=True)
def _cell_range(v0, v1, origin, inv_cell, n):
    """Cells [j0, j1] covering the coordinates v0 <= v1, padded, clamped to the grid (also for inf)."""
    pad0 = _PAD_M + _PAD_RELATIVE * abs(v0)
    pad1 = _PAD_M + _PAD_RELATIVE * abs(v1)
    u0 = (v0 - pad0 - origin) * inv_cell
    u1 = (v1 + pad1 - origin) * inv_cell
    if not u0 > 0.0:  # also NaN (an infinite or NaN reach): the whole axis, never too few cells
        u0 = 0.0
    elif u0 > n - 1.0:
        u0 = n - 1.0
    if not u1 < n - 1.0:
        u1 = n - 1.0
    elif u1 < 0.0:
        u1 = 0.0
    return int(np.floor(u0)), int(np.floor(u1))


@njit(cache=True)
def gap_nodes(start, vector, axis, lo, hi, reach, offset, origin, inv_cell, shape, cell_start, cell_boxes):
    """(edge ids, t) of the gap nodes of every edge, before the dedupe of `visibility._gap_nodes`.

    start, vector (E, 3): the edges; axis (E,): each edge's axis (largest |vector|); lo, hi
    (M, 3): the boxes; reach: how far across the edge a box may be; offset: how far beyond a
    face plane the node sits; the rest: a `broad_phase.BoxGrid` over exactly these boxes."""
    n_edges = start.shape[0]
    m = lo.shape[0]
    ny, nz = shape[1], shape[2]
    stamp = np.full(m, -1, dtype=np.int64)
    near = np.empty(m, dtype=np.int64)
    capacity = max(64, 2 * n_edges)
    out_edge = np.empty(capacity, dtype=np.int64)
    out_t = np.empty(capacity)
    count = 0
    query_reach = max(reach, 0.0)
    j0 = np.empty(3, dtype=np.int64)
    j1 = np.empty(3, dtype=np.int64)
    for e in range(n_edges):
        ax = axis[e]
        length = vector[e, ax]
        if length == 0.0:  # the dense t is then +-inf or nan: never strictly inside
            continue
        a0 = start[e, ax]
        for k in range(3):
            if k == ax:
                v0 = min(a0, a0 + length) - offset
                v1 = max(a0, a0 + length) + offset
            else:
                v0 = start[e, k] - query_reach
                v1 = start[e, k] + query_reach
            j0[k], j1[k] = _cell_range(v0, v1, origin[k], inv_cell[k], shape[k])
        n_near = 0
        for x in range(j0[0], j1[0] + 1):
            for y in range(j0[1], j1[1] + 1):
                for z in range(j0[2], j1[2] + 1):
                    c = (x * ny + y) * nz + z
                    for i in range(cell_start[c], cell_start[c + 1]):
                        box = cell_boxes[i]
                        if stamp[box] == e:
                            continue
                        stamp[box] = e
                        ok = True
                        for k in range(3):
                            if k != ax:
                                s = start[e, k]
                                if not (s >= lo[box, k] - reach and s <= hi[box, k] + reach):
                                    ok = False
                                    break
                        if ok:
                            near[n_near] = box
                            n_near += 1
        if n_near == 0:
            continue
        boxes = np.sort(near[:n_near])
        if count + 2 * n_near > capacity:
            capacity = max(2 * capacity, count + 2 * n_near)
            grown_edge = np.empty(capacity, dtype=np.int64)
            grown_t = np.empty(capacity)
            grown_edge[:count] = out_edge[:count]
            grown_t[:count] = out_t[:count]
            out_edge, out_t = grown_edge, grown_t
        for side in range(2):
            for box in boxes:
                plane = lo[box, ax] - offset if side == 0 else hi[box, ax] + offset
                t = (plane - a0) / length
                if t > 0.0 and t < 1.0:
                    out_edge[count] = e
                    out_t[count] = t
                    count += 1
    return out_edge[:count].copy(), out_t[:count].copy()
