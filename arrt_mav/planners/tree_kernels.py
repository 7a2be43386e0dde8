"""The compiled (numba) tree kernels of the sampling baselines (rrt_family.py), and the flat
arrays they grow.

One forest of flat arrays holds one tree (RRT*) or two (the bidirectional search: `side`
0 = rooted at S, 1 = rooted at D). Children are doubly linked sibling lists, so a rewire
unhooks a vertex in O(1) and shifts its subtree's cost with an explicit stack. Nearest and
near queries are brute force over the vertices, compiled: exact, and at these sizes
(<= 10^4 vertices) cheaper than keeping a spatial index. Segments are checked with the
compiled slab test through the broad phase (`arrt_mav.broad_phase`: g is the `BoxGrid` of the
planning boxes; the arithmetic of `collision.segments_hit_boxes`).

The grid's items are convex pieces (a box, or a prism's piece with half-spaces (nx, ny, nz, c));
numba keys this module's disk cache on this file only, so an edit of broad_phase.py must come with
an edit here (or a deleted __pycache__), else a stale kernel reads the new arrays the old way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arrt_mav.broad_phase import point_box, seg_free

COST_EPS_M = 1e-9


@njit(cache=True)
def _sq_dist(pos, i, p) -> float:
    dx = pos[i, 0] - p[0]
    dy = pos[i, 1] - p[1]
    dz = pos[i, 2] - p[2]
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _nearest(pos, n, p):
    best, best_d2 = -1, np.inf
    for i in range(n):
        d2 = _sq_dist(pos, i, p)
        if d2 < best_d2:
            best, best_d2 = i, d2
    return best, best_d2


@njit(cache=True)
def _near(pos, n, p, radius, out_idx, out_dist) -> int:
    """Vertices within `radius` (closed) into out_idx / out_dist; returns how many."""
    r2 = radius * radius
    k = 0
    for i in range(n):
        d2 = _sq_dist(pos, i, p)
        if d2 <= r2:
            out_idx[k] = i
            out_dist[k] = np.sqrt(d2)
            k += 1
    return k


@njit(cache=True)
def _nearest_and_near(pos, n, p, radius, out_idx, out_dist):
    """`_nearest` and `_near` around the same point in one pass: (nearest, its d^2, count)."""
    r2 = radius * radius
    best, best_d2, k = -1, np.inf, 0
    for i in range(n):
        d2 = _sq_dist(pos, i, p)
        if d2 < best_d2:
            best, best_d2 = i, d2
        if d2 <= r2:
            out_idx[k] = i
            out_dist[k] = np.sqrt(d2)
            k += 1
    return best, best_d2, k


@njit(cache=True)
def _hang(v, par, first_child, next_sib, prev_sib) -> None:
    prev_sib[v] = -1
    next_sib[v] = first_child[par]
    if first_child[par] >= 0:
        prev_sib[first_child[par]] = v
    first_child[par] = v


@njit(cache=True)
def _unhang(v, par, first_child, next_sib, prev_sib) -> None:
    if prev_sib[v] >= 0:
        next_sib[prev_sib[v]] = next_sib[v]
    else:
        first_child[par] = next_sib[v]
    if next_sib[v] >= 0:
        prev_sib[next_sib[v]] = prev_sib[v]


@njit(cache=True)
def _add_vertex(pos, parent, cost, side, first_child, next_sib, prev_sib, n, p, par, c) -> int:
    pos[n, 0], pos[n, 1], pos[n, 2] = p[0], p[1], p[2]
    parent[n] = par
    cost[n] = c
    side[n] = side[par]
    first_child[n] = -1
    _hang(n, par, first_child, next_sib, prev_sib)
    return n + 1


@njit(cache=True)
def _reparent(v, new_par, new_cost, parent, cost, first_child, next_sib, prev_sib, stack) -> None:
    """Hang v under new_par and shift the cost of v's whole subtree."""
    _unhang(v, parent[v], first_child, next_sib, prev_sib)
    _hang(v, new_par, first_child, next_sib, prev_sib)
    parent[v] = new_par
    delta = new_cost - cost[v]
    top = 0
    stack[0] = v
    while top >= 0:
        u = stack[top]
        top -= 1
        cost[u] += delta
        child = first_child[u]
        while child >= 0:
            top += 1
            stack[top] = child
            child = next_sib[child]


@njit(cache=True)
def _steer(from_p, to_p, step, out) -> bool:
    """out = the point at most `step` from from_p towards to_p; True if it is to_p."""
    d0, d1, d2 = to_p[0] - from_p[0], to_p[1] - from_p[1], to_p[2] - from_p[2]
    length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if length <= step:
        out[0], out[1], out[2] = to_p[0], to_p[1], to_p[2]
        return True
    s = step / length
    out[0], out[1], out[2] = from_p[0] + d0 * s, from_p[1] + d1 * s, from_p[2] + d2 * s
    return False


@njit(cache=True)
def _choose_parent(pos, cost, side, x_new, fallback, fallback_cost, want_side, idx, dist, k, g, counters):
    """The near vertex (of `want_side`, or any side if -1) with the cheapest free edge to x_new
    among those cheaper than `fallback_cost`; else (fallback, fallback_cost)."""
    through = np.empty(k)
    for j in range(k):
        ok = want_side < 0 or side[idx[j]] == want_side
        through[j] = cost[idx[j]] + dist[j] if ok else np.inf
    order = np.argsort(through)
    for j in order:
        if not through[j] < fallback_cost - COST_EPS_M:
            break
        counters[0] += 1
        if seg_free(pos[idx[j]], x_new, g):
            return idx[j], through[j]
    return fallback, fallback_cost


@njit(cache=True)
def _rewire(i_new, pos, parent, cost, side, first_child, next_sib, prev_sib, idx, dist, k, g, stack, counters) -> None:
    """Hang every near vertex of i_new's tree that gets cheaper through i_new under it."""
    for j in range(k):
        v = idx[j]
        if side[v] != side[i_new] or v == parent[i_new]:
            continue
        c = cost[i_new] + dist[j]
        if c < cost[v] - COST_EPS_M:
            counters[0] += 1
            if seg_free(pos[i_new], pos[v], g):
                _reparent(v, i_new, c, parent, cost, first_child, next_sib, prev_sib, stack)


@njit(cache=True)
def rrt_star_block(samples, to_goal, goal_vertex, n, pos, parent, cost, side, first_child, next_sib, prev_sib,
                   radius, step, g, near_idx, near_dist, stack, counters):
    """Karaman & Frazzoli's RRT* for one block of samples. Returns (vertices, goal vertex)."""
    x_new = np.empty(3)
    for j in range(samples.shape[0]):
        counters[1] += 1
        if to_goal[j] and goal_vertex >= 0:
            continue  # the goal is in the tree already; rewiring improves its cost
        x = samples[j]
        i_near, d2, k = _nearest_and_near(pos, n, x, radius, near_idx, near_dist)
        if d2 == 0.0:
            continue  # the sample is a vertex
        reached = _steer(pos[i_near], x, step, x_new)
        counters[0] += 1
        if not seg_free(pos[i_near], x_new, g):
            continue  # ObstacleFree(x_nearest, x_new) fails: the sample is dropped
        if not reached:  # the near set is around x_new, not around the sample
            k = _near(pos, n, x_new, radius, near_idx, near_dist)
        near_cost = cost[i_near] + min(np.sqrt(d2), step)
        par, c = _choose_parent(pos, cost, side, x_new, i_near, near_cost, -1, near_idx, near_dist, k, g, counters)
        i_new = n
        n = _add_vertex(pos, parent, cost, side, first_child, next_sib, prev_sib, n, x_new, par, c)
        _rewire(i_new, pos, parent, cost, side, first_child, next_sib, prev_sib, near_idx, near_dist, k, g, stack, counters)
        if to_goal[j] and reached:
            goal_vertex = i_new
    return n, goal_vertex


@njit(cache=True)
def _push_out(p, g, margin) -> None:
    """Move p, if inside a box (closed), out through that box's nearest face to `margin`
    beyond it (the first containing box; a point pushed into another box stays there)."""
    b = point_box(p, g)
    lo, hi = g.lo, g.hi
    if b < 0:
        return
    best_axis, best_gap, to_low = 0, np.inf, True
    for axis in range(3):
        if p[axis] - lo[b, axis] < best_gap:
            best_axis, best_gap, to_low = axis, p[axis] - lo[b, axis], True
        if hi[b, axis] - p[axis] < best_gap:
            best_axis, best_gap, to_low = axis, hi[b, axis] - p[axis], False
    p[best_axis] = lo[b, best_axis] - margin if to_low else hi[b, best_axis] + margin


@njit(cache=True)
def _biased_sample(pos, newest, u, jitter, step, blo, bhi, out) -> None:
    """A point on the segment joining the two trees' newest vertices, moved by up to half a
    steer step per axis, clamped to the map."""
    a, b = newest[0], newest[1]
    for axis in range(3):
        v = pos[a, axis] + u * (pos[b, axis] - pos[a, axis]) + jitter[axis] * step / 2.0
        out[axis] = min(max(v, blo[axis]), bhi[axis])


@njit(cache=True)
def _try_link(i_new, pos, cost, side, idx, dist, k, best, g, links, link_len, n_links, counters):
    """Record the cheapest free edge from i_new to a near vertex of the other tree if it beats
    `best`. Returns (links recorded, best)."""
    other = 1 - side[i_new]
    total = np.empty(k)
    for j in range(k):
        total[j] = cost[i_new] + dist[j] + cost[idx[j]] if side[idx[j]] == other else np.inf
    for j in np.argsort(total):
        if not total[j] < best - COST_EPS_M:
            break
        counters[0] += 1
        if seg_free(pos[i_new], pos[idx[j]], g):
            a, b = (i_new, idx[j]) if other == 1 else (idx[j], i_new)
            links[n_links, 0], links[n_links, 1] = a, b
            link_len[n_links] = dist[j]
            return n_links + 1, total[j]
    return n_links, best


@njit(cache=True)
def bidirectional_block(uniform, biased, along, jitter, push_out, n, newest, pos, parent, cost, side,
                        first_child, next_sib, prev_sib, radius, step, g, blo, bhi, margin,
                        near_idx, near_dist, stack, links, link_len, n_links, best, counters):
    """The bidirectional biased RRT* for one block of samples. Returns (vertices, links, best)."""
    x = np.empty(3)
    x_new = np.empty(3)
    for j in range(uniform.shape[0]):
        counters[1] += 1
        if biased[j]:
            _biased_sample(pos, newest, along[j], jitter[j], step, blo, bhi, x)
        else:
            x[:] = uniform[j]
        if push_out:
            _push_out(x, g, margin)
        k = _near(pos, n, x, radius, near_idx, near_dist)
        x_new[:] = x
        if k == 0:  # no vertex of either tree in reach: steer from the nearest
            i_near, d2 = _nearest(pos, n, x)
            _steer(pos[i_near], x, step, x_new)
            counters[0] += 1
            if not seg_free(pos[i_near], x_new, g):
                continue
            k = _near(pos, n, x_new, radius, near_idx, near_dist)
            near_cost = cost[i_near] + min(np.sqrt(d2), step)
            par, c = _choose_parent(pos, cost, side, x_new, i_near, near_cost, side[i_near], near_idx, near_dist, k, g, counters)
        else:  # IB-RRT*: the cheapest free parent over both trees
            if near_dist[:k].min() == 0.0:
                continue  # the sample is a vertex
            par, c = _choose_parent(pos, cost, side, x_new, -1, np.inf, -1, near_idx, near_dist, k, g, counters)
            if par < 0:
                continue
        i_new = n
        n = _add_vertex(pos, parent, cost, side, first_child, next_sib, prev_sib, n, x_new, par, c)
        _rewire(i_new, pos, parent, cost, side, first_child, next_sib, prev_sib, near_idx, near_dist, k, g, stack, counters)
        newest[side[i_new]] = i_new
        n_links, best = _try_link(i_new, pos, cost, side, near_idx, near_dist, k, best, g, links, link_len, n_links, counters)
    return n, n_links, best


def branch_points(pos_m: np.ndarray, parent: np.ndarray, i: int) -> np.ndarray:
    """Root-first points of the branch ending at vertex i of a parent-linked tree, (K, 3)."""
    chain = []
    while i >= 0:
        chain.append(i)
        i = int(parent[i])
    return pos_m[chain[::-1]].copy()


class Forest:
    """The flat arrays the kernels grow: one tree per root (side 0, 1, ...)."""

    def __init__(self, roots_m: np.ndarray, capacity: int) -> None:
        capacity = int(capacity) + len(roots_m)
        self.pos_m = np.zeros((capacity, 3))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.cost_m = np.zeros(capacity)
        self.side = np.zeros(capacity, dtype=np.int64)
        self.first_child = np.full(capacity, -1, dtype=np.int64)
        self.next_sibling = np.full(capacity, -1, dtype=np.int64)
        self.prev_sibling = np.full(capacity, -1, dtype=np.int64)
        self.size = len(roots_m)
        self.pos_m[: self.size] = roots_m
        self.side[: self.size] = np.arange(self.size)
        # Scratch for the kernels: near sets and the rewiring stack.
        self.near_idx = np.empty(capacity, dtype=np.int64)
        self.near_dist = np.empty(capacity)
        self.stack = np.empty(capacity, dtype=np.int64)

    def tree_arrays(self) -> tuple:
        return (self.pos_m, self.parent, self.cost_m, self.side, self.first_child, self.next_sibling, self.prev_sibling)

    def path_to(self, i: int) -> np.ndarray:
        """Root-first points of the branch ending at vertex i, (K, 3)."""
        return branch_points(self.pos_m, self.parent, i)


class GrowingTree:
    """A plain numpy tree for the greedy RRT (no rewiring; brute-force nearest)."""

    def __init__(self, root_m: np.ndarray, capacity: int) -> None:
        capacity = max(16, int(capacity))
        self.pos_m = np.empty((capacity, 3))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.cost_m = np.empty(capacity)
        self.size = 0
        self.add(np.asarray(root_m, dtype=float), -1, 0.0)

    def add(self, point_m: np.ndarray, parent: int, cost_m: float) -> int:
        if self.size == len(self.cost_m):
            capacity = 2 * len(self.cost_m)
            self.pos_m = np.resize(self.pos_m, (capacity, 3))
            self.parent = np.resize(self.parent, capacity)
            self.cost_m = np.resize(self.cost_m, capacity)
        i = self.size
        self.pos_m[i], self.parent[i], self.cost_m[i] = point_m, parent, cost_m
        self.size += 1
        return i

    def nearest(self, point_m: np.ndarray) -> int:
        d = self.pos_m[: self.size] - point_m
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def path_to(self, i: int) -> np.ndarray:
        """Root-first points of the branch ending at vertex i, (K, 3)."""
        return branch_points(self.pos_m, self.parent, i)
