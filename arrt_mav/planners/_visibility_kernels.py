"""Compiled pair enumeration of the visibility graph (`visibility._visible_pairs`).

One pass over the node pairs i < j does what the numpy version did in chunks: skip pairs on
one edge, keep only pairs within the length bound, apply the tangency screen at both ends
(`visibility._useful_direction`, same arithmetic) and test the segment through the broad phase
(`broad_phase.seg_free`, the exact closed slab test). No N^2 temporary arrays: memory follows
the pairs kept, and each pair costs a few flops unless it passes the cheap screens.

broad_phase's kernels are inlined here, so numba's disk cache of this module must be deleted
after editing broad_phase.py (its notes).
"""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit

from arrt_mav.broad_phase import seg_free


@njit(cache=True, inline="always")
def _useful(sides, i, d0, d1, d2, sign) -> bool:
    """`visibility._useful_direction` for node i and direction sign * d."""
    count = 0
    pos = 0
    neg = 0
    for axis in range(3):
        s = sides[i, axis]
        d = d0 if axis == 0 else (d1 if axis == 1 else d2)
        proj = s * (sign * d)
        if s != 0.0:
            count += 1
        if proj > 0.0:
            pos += 1
        elif proj < 0.0:
            neg += 1
    return count < 2 or (pos < count and neg < count)


@njit(cache=True, inline="always")
def _keep(points, sides, node_edge, i, j, max_length_sq, check, g) -> bool:
    if node_edge[i] == node_edge[j]:
        return False
    a = points[i]
    b = points[j]
    d0 = b[0] - a[0]
    d1 = b[1] - a[1]
    d2 = b[2] - a[2]
    if d0 * d0 + d1 * d1 + d2 * d2 > max_length_sq:
        return False
    if not _useful(sides, i, d0, d1, d2, 1.0) or not _useful(sides, j, d0, d1, d2, -1.0):
        return False
    return not check or seg_free(a, b, g)


@njit(cache=True)
def visible_pairs(points, sides, node_edge, max_length_sq, check, g):
    """(pair_i, pair_j): tangency-screened pairs i < j on different edges, at most
    sqrt(max_length_sq) apart (inf: any), and, if `check`, free for the grid's boxes."""
    n = points.shape[0]
    cap = 1024
    out_i = np.empty(cap, dtype=np.int64)
    out_j = np.empty(cap, dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if not _keep(points, sides, node_edge, i, j, max_length_sq, check, g):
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
def astar_path(points, sides, node_edge, start, goal, max_length_sq, check, g):
    """Bend nodes (indices into points) of a shortest graph path start -> goal, in order, or
    [-1] when the graph does not connect them.

    The graph is `visible_pairs`' over the nodes plus start and goal (joined to every visible,
    tangency-screened node at any length). A* with the straight-line distance to the goal (a
    consistent heuristic: closed nodes are final); a pair is tested only when its first node is
    expanded and it would lower the other's cost, so the tests follow the nodes whose
    cost + heuristic is below the optimum, not all pairs."""
    n = points.shape[0]
    s_idx = n
    g_idx = n + 1
    pts = np.empty((n + 2, 3))
    pts[:n] = points
    pts[s_idx] = start
    pts[g_idx] = goal
    cost = np.full(n + 2, np.inf)
    parent = np.full(n + 2, -1, dtype=np.int64)
    closed = np.zeros(n + 2, dtype=np.bool_)
    h = np.empty(n + 2)
    for v in range(n + 2):
        h[v] = np.sqrt((pts[v, 0] - goal[0]) ** 2 + (pts[v, 1] - goal[1]) ** 2 + (pts[v, 2] - goal[2]) ** 2)
    cost[s_idx] = 0.0
    heap = [(h[s_idx], s_idx)]
    found = False
    while len(heap) > 0:
        f, u = heapq.heappop(heap)
        if closed[u] or f > cost[u] + h[u]:
            continue
        if u == g_idx:
            found = True
            break
        closed[u] = True
        a = pts[u]
        for v in range(n + 2):
            if closed[v] or v == s_idx:
                continue
            node_pair = u < n and v < n
            if node_pair and node_edge[u] == node_edge[v]:
                continue
            b = pts[v]
            d0 = b[0] - a[0]
            d1 = b[1] - a[1]
            d2 = b[2] - a[2]
            length_sq = d0 * d0 + d1 * d1 + d2 * d2
            if node_pair and length_sq > max_length_sq:
                continue
            tentative = cost[u] + max(np.sqrt(length_sq), 1e-12)
            if tentative >= cost[v]:
                continue
            if u < n and not _useful(sides, u, d0, d1, d2, 1.0):
                continue
            if v < n and not _useful(sides, v, d0, d1, d2, -1.0):
                continue
            if check and not seg_free(a, b, g):
                continue
            cost[v] = tentative
            parent[v] = u
            heapq.heappush(heap, (tentative + h[v], v))
    if not found:
        return np.full(1, -1, dtype=np.int64)
    count = 0
    v = parent[g_idx]
    while v != s_idx:
        count += 1
        v = parent[v]
    out = np.empty(count, dtype=np.int64)
    v = parent[g_idx]
    for k in range(count - 1, -1, -1):
        out[k] = v
        v = parent[v]
    return out
