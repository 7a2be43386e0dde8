"""Compiled pair enumeration of the visibility graph (`visibility._visible_pairs`).

One pass over the node pairs i < j does what the numpy version did in chunks: skip pairs on
one edge, keep only pairs within the length bound, apply the tangency screen at both ends
(`visibility._useful_direction`, same arithmetic) and test the segment through the broad phase
(`broad_phase.seg_free`, the exact closed slab test). No N^2 temporary arrays: memory follows
the pairs kept, and each pair costs a few flops unless it passes the cheap screens.

broad_phase's kernels are inlined here, so numba's disk cache of this module must be deleted
after editing broad_phase.py (its notes).

The grid's items are convex pieces (a box, or a prism's piece with half-spaces (nx, ny, nz, c));
numba keys this module's disk cache on this file only, so an edit of broad_phase.py must come with
an edit here (or a deleted __pycache__), else a stale kernel reads the new arrays the old way.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from arrt_mav.broad_phase import seg_free


@njit(cache=True, inline="always")
def _useful(normals, i, d0, d1, d2, sign) -> bool:
    """`visibility._useful_direction` for node i and direction sign * d: normals[i] holds up to
    three outward face normals (3 components each; all zero: none). A box node's normals are its
    axis signs times the axes, so the products are those of the axis-sign test, bit for bit."""
    count = 0
    pos = 0
    neg = 0
    for k in range(3):
        nx = normals[i, 3 * k]
        ny = normals[i, 3 * k + 1]
        nz = normals[i, 3 * k + 2]
        if nx == 0.0 and ny == 0.0 and nz == 0.0:
            continue
        count += 1
        proj = nx * (sign * d0) + ny * (sign * d1) + nz * (sign * d2)
        if proj > 0.0:
            pos += 1
        elif proj < 0.0:
            neg += 1
    return count < 2 or (pos < count and neg < count)


@njit(cache=True, inline="always")
def _keep(points, normals, node_edge, i, j, max_length_sq, check, g) -> bool:
    if node_edge[i] == node_edge[j]:
        return False
    a = points[i]
    b = points[j]
    d0 = b[0] - a[0]
    d1 = b[1] - a[1]
    d2 = b[2] - a[2]
    if d0 * d0 + d1 * d1 + d2 * d2 > max_length_sq:
        return False
    if not _useful(normals, i, d0, d1, d2, 1.0) or not _useful(normals, j, d0, d1, d2, -1.0):
        return False
    return not check or seg_free(a, b, g)


@njit(cache=True)
def visible_pairs(points, normals, node_edge, max_length_sq, check, g):
    """(pair_i, pair_j): tangency-screened pairs i < j on different edges, at most
    sqrt(max_length_sq) apart (inf: any), and, if `check`, free for the grid's boxes."""
    n = points.shape[0]
    cap = 1024
    out_i = np.empty(cap, dtype=np.int64)
    out_j = np.empty(cap, dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if not _keep(points, normals, node_edge, i, j, max_length_sq, check, g):
                continue
            if k == cap:
                cap *= 2
                grown_i = np.empty(cap, dtype=np.int64)
                grown_j = np.empty(cap, dtype=np.int64)
                grown_i[:k] = out_i[:k]
                grown_j[:k] = out_j[:k]
                out_i, out_j = grown_i, grown_j
            out_i[k] = i
            out_j[k] = j
            k += 1
    return out_i[:k].copy(), out_j[:k].copy()


@njit(cache=True)
def _bucket(points, cell_m):
    """Nodes bucketed in a uniform grid of cubes of side cell_m: (origin, shape, start, nodes),
    CSR lists per cell (cell id (x * ny + y) * nz + z)."""
    n = points.shape[0]
    origin = np.empty(3)
    shape = np.ones(3, dtype=np.int64)
    for k in range(3):
        origin[k] = points[:, k].min() if n else 0.0
        top = points[:, k].max() if n else 0.0
        shape[k] = max(1, min(256, int(np.floor((top - origin[k]) / cell_m)) + 1))
    cell = np.empty(n, dtype=np.int64)
    counts = np.zeros(shape[0] * shape[1] * shape[2] + 1, dtype=np.int64)
    for i in range(n):
        c = 0
        for k in range(3):
            j = min(shape[k] - 1, int(np.floor((points[i, k] - origin[k]) / cell_m)))
            c = c * shape[k] + j
        cell[i] = c
        counts[c + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    nodes = np.empty(n, dtype=np.int64)
    for i in range(n):
        nodes[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return origin, shape, start, nodes


@njit(cache=True, inline="always")
def _heap_push(keys, ids, size, key, idx):
    """Sift (key, idx) up a binary min-heap of `size` entries held in keys/ids (room for one more)."""
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        ids[i] = ids[parent]
        i = parent
    keys[i] = key
    ids[i] = idx


@njit(cache=True, inline="always")
def _heap_drop_root(keys, ids, size):
    """Remove the root of a heap of `size` entries (the caller has read it)."""
    last_key = keys[size - 1]
    last_id = ids[size - 1]
    n = size - 1
    i = 0
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= last_key:
            break
        keys[i] = keys[child]
        ids[i] = ids[child]
        i = child
    if n > 0:
        keys[i] = last_key
        ids[i] = last_id


@njit(cache=True)
def _grown(array, used, capacity):
    out = np.empty(capacity, dtype=array.dtype)
    out[:used] = array[:used]
    return out


POPS_PER_SLICE = 20_000  # the search runs in slices of this many pops; the clock is read between them
DEADLINE_POPS_PER_SLICE = 500  # with a deadline: a pop on a dense map may test a long pair (~1 ms)


@njit(cache=True)
def _astar_setup(points, start, goal, max_length_sq, weight):
    """The search's state: node positions with start (n) and goal (n + 1), heuristic, parents,
    closed flags, the node buckets, and a heap holding the start."""
    n = points.shape[0]
    pts = np.empty((n + 2, 3))
    pts[:n] = points
    pts[n] = start
    pts[n + 1] = goal
    h = np.empty(n + 2)
    for v in range(n + 2):
        h[v] = weight * np.sqrt((pts[v, 0] - goal[0]) ** 2 + (pts[v, 1] - goal[1]) ** 2 + (pts[v, 2] - goal[2]) ** 2)
    bounded = max_length_sq < np.inf and n > 0
    origin, shape, cell_start, cell_nodes = _bucket(points, np.sqrt(max_length_sq) if bounded else 1e300)
    # The heap: f = g + h of a pair u -> v and the pair packed as v << 32 | (u + 1) (16 bytes an
    # entry; g is f - h[v], exact to rounding, so nothing else is stored per pair).
    keys = np.empty(1 << 12)
    pairs = np.empty(1 << 12, dtype=np.int64)
    keys[0], pairs[0] = h[n], np.int64(n) << 32
    parent = np.full(n + 2, -1, dtype=np.int64)
    closed = np.zeros(n + 2, dtype=np.bool_)
    return pts, h, parent, closed, origin, shape, cell_start, cell_nodes, keys, pairs


@njit(cache=True)
def _astar_run(pts, h, parent, closed, origin, shape, cell_start, cell_nodes, keys, pairs, size,
               normals, node_edge, max_length_sq, check, g, max_pops):
    """Pop up to max_pops pairs. Returns (status, keys, pairs, size): status 0 = the goal is
    closed, 1 = the queue ran empty (no path), 2 = the pops ran out (call again with the state)."""
    n = pts.shape[0] - 2
    s_idx = n
    g_idx = n + 1
    bounded = max_length_sq < np.inf and n > 0
    cell_m = np.sqrt(max_length_sq) if bounded else 1.0
    candidates = np.empty(n + 1, dtype=np.int64)
    pops = 0
    while size > 0:
        if pops == max_pops:
            return 2, keys, pairs, size
        pops += 1
        packed = pairs[0]
        u = packed >> 32
        p = (packed & 0xFFFFFFFF) - 1
        gu = keys[0] - h[u]
        _heap_drop_root(keys, pairs, size)
        size -= 1
        if closed[u]:
            continue
        if p >= 0 and check and not seg_free(pts[p], pts[u], g):
            continue
        closed[u] = True
        parent[u] = p
        if u == g_idx:
            return 0, keys, pairs, size
        count = 0
        if not bounded or u == s_idx:
            for v in range(n):
                candidates[count] = v
                count += 1
        else:
            cx = min(shape[0] - 1, int(np.floor((pts[u, 0] - origin[0]) / cell_m)))
            cy = min(shape[1] - 1, int(np.floor((pts[u, 1] - origin[1]) / cell_m)))
            cz = min(shape[2] - 1, int(np.floor((pts[u, 2] - origin[2]) / cell_m)))
            for x in range(max(0, cx - 1), min(shape[0], cx + 2)):
                for y in range(max(0, cy - 1), min(shape[1], cy + 2)):
                    for z in range(max(0, cz - 1), min(shape[2], cz + 2)):
                        c = (x * shape[1] + y) * shape[2] + z
                        for k in range(cell_start[c], cell_start[c + 1]):
                            candidates[count] = cell_nodes[k]
                            count += 1
        candidates[count] = g_idx
        count += 1
        for k in range(count):
            v = candidates[k]
            if closed[v] or v == s_idx:
                continue
            node_pair = u < n and v < n
            if node_pair and node_edge[u] == node_edge[v]:
                continue
            d0 = pts[v, 0] - pts[u, 0]
            d1 = pts[v, 1] - pts[u, 1]
            d2 = pts[v, 2] - pts[u, 2]
            length_sq = d0 * d0 + d1 * d1 + d2 * d2
            if node_pair and length_sq > max_length_sq:
                continue
            if u < n and not _useful(normals, u, d0, d1, d2, 1.0):
                continue
            if v < n and not _useful(normals, v, d0, d1, d2, -1.0):
                continue
            if size == keys.shape[0]:
                keys = _grown(keys, size, 2 * size)
                pairs = _grown(pairs, size, 2 * size)
            tentative = gu + max(np.sqrt(length_sq), 1e-12)
            _heap_push(keys, pairs, size, tentative + h[v], (np.int64(v) << 32) | (u + 1))
            size += 1
    return 1, keys, pairs, size


@njit(cache=True)
def _bend_chain(parent, n):
    """The nodes from start (n) to goal (n + 1), both excluded, by the parent links."""
    count = 0
    v = parent[n + 1]
    while v != n:
        count += 1
        v = parent[v]
    out = np.empty(count, dtype=np.int64)
    v = parent[n + 1]
    for k in range(count - 1, -1, -1):
        out[k] = v
        v = parent[v]
    return out


def astar_path(points, normals, node_edge, start, goal, max_length_sq, check, g, weight=1.0, deadline_s=None,
               max_pops=None):
    """(bends, pops): bend nodes (indices into points) of a shortest graph path start -> goal, in
    order, and the pairs popped; bends [-1] when the graph does not connect them, [-2] when
    `deadline_s` (a perf_counter instant; None: none) passed first (the clock is read every
    DEADLINE_POPS_PER_SLICE pops), [-3] when `max_pops` pops (None: no limit) did not reach the goal.

    The graph is `visible_pairs`' over the nodes plus start and goal (joined to every visible,
    tangency-screened node at any length). Lazy A* with the straight-line distance to the goal
    times `weight` as heuristic: weight 1 is consistent, so the path is a shortest one; weight
    w > 1 (weighted A*) ends at most w times longer and expands far fewer nodes where many
    paths are nearly as short (a dense city). Pairs are queued untested and tested only when
    popped; pops come in order of cost + heuristic, so the first free pair that reaches a node
    is its shortest, and only pairs that come first to their node are ever tested (measured
    2-3x fewer tests than testing on expansion). With a finite pair length a node meets only
    the nodes in the 27 grid cubes (side: that length) around its own. The queue is a binary
    heap over arrays of every screened pair leaving an expanded node, 16 bytes a pair. The
    search runs in compiled slices so that the deadline is read in Python (numba's objmode
    and its disk cache do not mix safely); the pop budget is work, the same on any machine."""
    n = points.shape[0]
    state = _astar_setup(points, start, goal, max_length_sq, float(weight))
    pts, h, parent, closed, origin, shape, cell_start, cell_nodes, keys, pairs = state
    size = 1
    pops = 0
    while True:
        per_slice = POPS_PER_SLICE if deadline_s is None else DEADLINE_POPS_PER_SLICE
        slice_pops = per_slice if max_pops is None else min(per_slice, max_pops - pops)
        if slice_pops <= 0:
            return np.full(1, -3, dtype=np.int64), pops
        status, keys, pairs, size = _astar_run(
            pts, h, parent, closed, origin, shape, cell_start, cell_nodes, keys, pairs, size,
            normals, node_edge, max_length_sq, check, g, slice_pops,
        )
        pops += slice_pops  # a slice that ended the search may have popped fewer: an upper bound
        if status == 0:
            return _bend_chain(parent, n), pops
        if status == 1:
            return np.full(1, -1, dtype=np.int64), pops
        if deadline_s is not None and time.perf_counter() >= deadline_s:
            return np.full(1, -2, dtype=np.int64), pops
