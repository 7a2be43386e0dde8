"""Compiled (numba) kernels behind edge_geometry.py's bend optimisation: the inner loops of
`optimise_on_edges` (and so of `refine`), one bend and one leg at a time.

They compute exactly what the numpy code they replace computed (`tests/planners/test_edge_kernels.py`
keeps that code as the reference), in the same floating-point order, so the paths and every
accept / reject decision stay the same:

- a row dot product is ((x0 y0 + x2 y2) + x1 y1), the order of numpy's einsum("ij,ij->i") on
  contiguous rows; a row norm is sqrt((x0^2 + x1^2) + x2^2), that of np.linalg.norm(axis=1)
  (numpy 2's x86-64 builds; another build may differ in the last bit, within the tests' 1e-9);
- a path length is numpy's pairwise sum of its leg norms (`_numpy_sum`);
- every leg test is the broad phase's exact closed slab test (`broad_phase.seg_free` on the
  planning boxes' grid g), so a move is accepted only if its legs are free, as before;
- the screens (`bend_gains_m`, the bends' boxes in `greedy_shortcut_indices`) only skip work
  whose outcome they prove; the Newton step's linear solve stays in numpy (its LAPACK).

The broad phase's kernels (`seg_free`, inlined as broad_phase.py's notes ask, `seg_hits_item`,
`boxes_near_point`) are compiled into this module's cache, and numba's on-disk cache checks
only this file: after editing broad_phase.py delete this module's
`__pycache__/_edge_kernels.*.nbi, *.nbc` too (a fresh checkout has none).

Paths are (K, 3) float arrays, `edge` (K,) int (-1: a free vertex), `t` (K,) float; edge e is
start_m[e] + t vector_m[e]. The kernels that move bends write path, t (and edge) in place.

The grid's items are convex pieces (a box, or a prism's piece with half-spaces (nx, ny, nz, c));
numba keys this module's disk cache on this file only, so an edit of broad_phase.py must come with
an edit here (or a deleted __pycache__), else a stale kernel reads the new arrays the old way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arrt_mav.broad_phase import boxes_near_point, seg_free, seg_hits_item

_PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE
_COST_EPS_M = 1e-12  # an edge move must gain more than this (edge_geometry.move_to_best_edges)
_NEWTON_LENGTH_EPS_M = 1e-13  # a Newton trial must be shorter by more than this
_NEWTON_BACKTRACKS = 20
_NEWTON_COLLISION_TRIES = 3


# ------------------------------------------------------------------ numpy's arithmetic


@njit(cache=True)
def _dot(x, y) -> float:
    """x . y for 3-vectors in the order of numpy's einsum("ij,ij->i") on contiguous rows."""
    return (x[0] * y[0] + x[2] * y[2]) + x[1] * y[1]


@njit(cache=True)
def _norm(x0, x1, x2) -> float:
    """|x| in the order of np.linalg.norm(..., axis=1)."""
    return np.sqrt((x0 * x0 + x1 * x1) + x2 * x2)


@njit(cache=True)
def _distance(p, q) -> float:
    """|p - q| as np.linalg.norm(p - q)."""
    return _norm(p[0] - q[0], p[1] - q[1], p[2] - q[2])


@njit(cache=True)
def _block_sum(x, lo, n) -> float:
    """numpy's pairwise_sum of one block (n <= 128): eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += x[i]
        return res
    r0, r1, r2, r3 = x[lo], x[lo + 1], x[lo + 2], x[lo + 3]
    r4, r5, r6, r7 = x[lo + 4], x[lo + 5], x[lo + 6], x[lo + 7]
    i = 8
    while i < n - (n % 8):
        j = lo + i
        r0 += x[j]
        r1 += x[j + 1]
        r2 += x[j + 2]
        r3 += x[j + 3]
        r4 += x[j + 4]
        r5 += x[j + 5]
        r6 += x[j + 6]
        r7 += x[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += x[lo + i]
        i += 1
    return res


@njit(cache=True)
def _numpy_sum(x, lo, n) -> float:
    """x[lo:lo + n].sum() with numpy's pairwise summation (same rounding): blocks of at most 128
    summed by `_block_sum`, longer runs halved (at a multiple of 8) and the halves added. The
    recursion runs on an explicit stack (numba's cache does not take recursive functions)."""
    if n <= _PAIRWISE_BLOCK:
        return _block_sum(x, lo, n)
    depth = 2 * 64
    stack_lo = np.empty(depth, dtype=np.int64)
    stack_n = np.empty(depth, dtype=np.int64)
    stage = np.empty(depth, dtype=np.int64)
    values = np.empty(depth)
    top = 0
    stack_lo[0], stack_n[0], stage[0] = lo, n, 0
    count = 0
    while top >= 0:
        run_lo, run_n = stack_lo[top], stack_n[top]
        if run_n <= _PAIRWISE_BLOCK:
            values[count] = _block_sum(x, run_lo, run_n)
            count += 1
            top -= 1
            continue
        half = run_n // 2
        half -= half % 8
        if stage[top] == 0:
            stage[top] = 1
            top += 1
            stack_lo[top], stack_n[top], stage[top] = run_lo, half, 0
        elif stage[top] == 1:
            stage[top] = 2
            top += 1
            stack_lo[top], stack_n[top], stage[top] = run_lo + half, run_n - half, 0
        else:
            count -= 1
            values[count - 1] = values[count - 1] + values[count]
            top -= 1
    return values[0]


@njit(cache=True)
def path_length_m(path) -> float:
    """leg_lengths_m(path).sum(), bit for bit."""
    k = path.shape[0]
    if k < 2:
        return 0.0
    legs = np.empty(k - 1)
    for i in range(k - 1):
        legs[i] = _distance(path[i + 1], path[i])
    return _numpy_sum(legs, 0, k - 1)


@njit(cache=True)
def _leg_free(a, b, g) -> bool:
    """broad_phase.seg_free, inlined once here: the kernels call this one copy (compiling the
    grid walk into every caller would multiply the first run's compile time)."""
    return seg_free(a, b, g)


@njit(cache=True)
def any_leg_shorter(path, tol_m) -> bool:
    """np.any(leg_lengths_m(path) < tol_m)."""
    for i in range(path.shape[0] - 1):
        if _distance(path[i + 1], path[i]) < tol_m:
            return True
    return False


@njit(cache=True)
def _path_free(path, g) -> bool:
    for i in range(path.shape[0] - 1):
        if not _leg_free(path[i], path[i + 1], g):
            return False
    return True


# ------------------------------------------------------------------ 1-D exact minimiser


@njit(cache=True)
def _best_t(s, v, a, b) -> float:
    """argmin over t in [0, 1] of |s + t v - a| + |s + t v - b| (edge_geometry.best_t_on_lines)."""
    length2 = _dot(v, v)
    safe = length2 if length2 > 0.0 else 1.0
    ta = ((a[0] - s[0]) * v[0] + (a[2] - s[2]) * v[2] + (a[1] - s[1]) * v[1]) / safe
    tb = ((b[0] - s[0]) * v[0] + (b[2] - s[2]) * v[2] + (b[1] - s[1]) * v[1]) / safe
    ra = _norm(a[0] - (s[0] + ta * v[0]), a[1] - (s[1] + ta * v[1]), a[2] - (s[2] + ta * v[2]))
    rb = _norm(b[0] - (s[0] + tb * v[0]), b[1] - (s[1] + tb * v[1]), b[2] - (s[2] + tb * v[2]))
    total = ra + rb
    if length2 <= 0.0:
        return 0.0
    t = ta + (tb - ta) * ra / total if total > 0.0 else 0.5 * (ta + tb)
    return min(max(t, 0.0), 1.0)


@njit(cache=True)
def best_t_on_lines(start_m, vector_m, a_m, b_m):
    """`_best_t` of every row (N,)."""
    out = np.empty(start_m.shape[0])
    for i in range(start_m.shape[0]):
        out[i] = _best_t(start_m[i], vector_m[i], a_m[i], b_m[i])
    return out


@njit(cache=True)
def _edge_point(start_m, vector_m, e, t, out) -> None:
    for k in range(3):
        out[k] = start_m[e, k] + t * vector_m[e, k]


@njit(cache=True)
def _via_m(a, p, b) -> float:
    """|p - a| + |b - p|."""
    return _distance(p, a) + _distance(b, p)


# ------------------------------------------------------------------------ moves


@njit(cache=True)
def coordinate_sweep(path, edge, t, start_m, vector_m, g, halvings):
    """One red-black sweep of exact 1-D moves of the edge-bound bends (odd positions, then even):
    each bend goes to its optimum on its edge, neighbours fixed, pulled back towards its old t
    by up to `halvings` halvings while a new leg collides or it would be longer; else it stays."""
    k = path.shape[0]
    p = np.empty(3)
    for parity in (1, 0):
        for i in range(parity, k, 2):
            e = edge[i]
            if e < 0:
                continue
            a, b = path[i - 1], path[i + 1]
            t_old = t[i]
            t_new = _best_t(start_m[e], vector_m[e], a, b)
            old_cost = _via_m(a, path[i], b)
            for _ in range(halvings + 1):
                _edge_point(start_m, vector_m, e, t_new, p)
                if _via_m(a, p, b) <= old_cost and _leg_free(a, p, g) and _leg_free(p, b, g):
                    t[i] = t_new
                    path[i, 0], path[i, 1], path[i, 2] = p[0], p[1], p[2]
                    break
                t_new = 0.5 * (t_new + t_old)


@njit(cache=True)
def _first_min(values, allowed) -> int:
    """The index of the smallest allowed value (the first on ties), -1 if none is allowed: one
    step of a stable sort, cheaper than sorting when the first pick usually wins."""
    best = -1
    for n in range(values.shape[0]):
        if allowed[n] and (best < 0 or values[n] < values[best]):
            best = n
    return best


@njit(cache=True)
def move_to_best_edges(path, edge, t, idx, option_start, option_edges, start_m, vector_m, g) -> bool:
    """Vertex idx[j] (no two adjacent) to the best point of the best of its options
    option_edges[option_start[j]:option_start[j + 1]], neighbours fixed, where that is shorter
    by more than 1e-12 m and both new legs are free (the first such option on equal cost).
    In place; True if any vertex moved."""
    n = idx.shape[0]
    chosen = np.full(n, -1, dtype=np.int64)
    chosen_t = np.empty(n)
    chosen_p = np.empty((n, 3))
    p = np.empty(3)
    for j in range(n):
        i = idx[j]
        a, b = path[i - 1], path[i + 1]
        old = _via_m(a, path[i], b)
        first, last = option_start[j], option_start[j + 1]
        costs = np.empty(last - first)
        ts = np.empty(last - first)
        better = np.zeros(last - first, dtype=np.bool_)
        for m in range(first, last):
            e = option_edges[m]
            if e == edge[i]:
                continue
            ts[m - first] = _best_t(start_m[e], vector_m[e], a, b)
            _edge_point(start_m, vector_m, e, ts[m - first], p)
            costs[m - first] = _via_m(a, p, b)
            better[m - first] = costs[m - first] < old - _COST_EPS_M
        while True:  # the cheapest untried better option (the first on equal cost) until one is free
            c = _first_min(costs, better)
            if c < 0:
                break
            better[c] = False
            _edge_point(start_m, vector_m, option_edges[first + c], ts[c], p)
            if _leg_free(a, p, g) and _leg_free(p, b, g):
                chosen[j] = option_edges[first + c]
                chosen_t[j] = ts[c]
                chosen_p[j] = p
                break
    moved = False
    for j in range(n):
        if chosen[j] >= 0:
            i = idx[j]
            edge[i], t[i] = chosen[j], chosen_t[j]
            path[i] = chosen_p[j]
            moved = True
    return moved


@njit(cache=True)
def switch_box_edges(path, edge, t, start_m, vector_m, box_index, box_edge_start, g) -> bool:
    """`move_to_best_edges` of the edge-bound bends over the edges of their own box, odd
    positions then even. True if any bend switched."""
    k = path.shape[0]
    switched = False
    for parity in (1, 0):
        count = 0
        for i in range(parity, k, 2):
            if edge[i] >= 0:
                count += 1
        if count == 0:
            continue
        idx = np.empty(count, dtype=np.int64)
        option_start = np.empty(count + 1, dtype=np.int64)
        option_start[0] = 0
        j = 0
        for i in range(parity, k, 2):
            if edge[i] >= 0:
                box = box_index[edge[i]]
                idx[j] = i
                option_start[j + 1] = option_start[j] + box_edge_start[box + 1] - box_edge_start[box]
                j += 1
        option_edges = np.empty(option_start[count], dtype=np.int64)
        for j in range(count):
            box = box_index[edge[idx[j]]]
            for m in range(option_start[j + 1] - option_start[j]):
                option_edges[option_start[j] + m] = box_edge_start[box] + m
        if move_to_best_edges(path, edge, t, idx, option_start, option_edges, start_m, vector_m, g):
            switched = True
    return switched


@njit(cache=True)
def bend_gains_m(path, edge, start_m, vector_m):
    """(K,): what each edge-bound bend would gain at its optimum on its edge, neighbours fixed
    and collisions ignored; -inf for the free vertices. Row-norm arithmetic, so within ~1e-15
    of the length of the gain computed with 1-D norms (a screen, not a decision)."""
    k = path.shape[0]
    out = np.full(k, -np.inf)
    p = np.empty(3)
    for i in range(1, k - 1):
        e = edge[i]
        if e < 0:
            continue
        a, b = path[i - 1], path[i + 1]
        _edge_point(start_m, vector_m, e, _best_t(start_m[e], vector_m[e], a, b), p)
        out[i] = _via_m(a, path[i], b) - _via_m(a, p, b)
    return out


# ------------------------------------------------------------------------ Newton


@njit(cache=True)
def newton_terms(path, edge, t, movable, vector_m):
    """Gradient (m,) of the path length w.r.t. the t of `movable`, which of them are free of the
    bounds' active set, and the Hessian of the free ones (f, f), its diagonal raised by 1e-9 of
    its largest entry (at least 1e-18) (edge_geometry._newton_direction)."""
    k = path.shape[0]
    m = movable.shape[0]
    legs = np.empty((k - 1, 3))
    norms = np.empty(k - 1)
    for i in range(k - 1):
        for c in range(3):
            legs[i, c] = path[i + 1, c] - path[i, c]
        norms[i] = max(np.sqrt(_dot(legs[i], legs[i])), 1e-12)
    unit = np.empty((k - 1, 3))
    for i in range(k - 1):
        for c in range(3):
            unit[i, c] = legs[i, c] / norms[i]
    grad = np.empty(m)
    ud_before = np.empty(m)
    ud_after = np.empty(m)
    hess = np.zeros((m, m))
    for j in range(m):
        i = movable[j]
        d = vector_m[edge[i]]
        ud_before[j] = _dot(unit[i - 1], d)  # leg into the bend
        ud_after[j] = _dot(unit[i], d)  # leg out of it
        dd = _dot(d, d)
        grad[j] = ud_before[j] - ud_after[j]
        hess[j, j] = (dd - ud_before[j] * ud_before[j]) / norms[i - 1] + (dd - ud_after[j] * ud_after[j]) / norms[i]
    for j in range(m - 1):
        if movable[j + 1] == movable[j] + 1:  # consecutive bends share a leg
            off = -(_dot(vector_m[edge[movable[j]]], vector_m[edge[movable[j + 1]]]) - ud_after[j] * ud_before[j + 1]) / norms[movable[j]]
            hess[j, j + 1] = off
            hess[j + 1, j] = off
    free = np.empty(m, dtype=np.bool_)
    for j in range(m):
        tj = t[movable[j]]
        free[j] = not ((tj <= 0.0 and grad[j] > 0.0) or (tj >= 1.0 and grad[j] < 0.0))
    rows = np.flatnonzero(free)
    f = rows.shape[0]
    h = np.empty((f, f))
    largest = 0.0
    for r in range(f):
        for c in range(f):
            h[r, c] = hess[rows[r], rows[c]]
        largest = max(largest, abs(h[r, r]))
    ridge = 1e-9 * max(largest, 1e-9)
    for r in range(f):
        h[r, r] += ridge
    return grad, free, h


@njit(cache=True)
def newton_line_search(path, edge, t, movable, step, start_m, vector_m, g, current_m) -> bool:
    """Backtracking along `step` (t clipped to [0, 1]): the first trial shorter than current_m
    by more than 1e-13 m whose legs are all free is taken (in place); gives up after 20
    halvings or 3 colliding trials. True if a trial was taken."""
    m = movable.shape[0]
    trial = path.copy()
    t_try = np.empty(m)
    alpha = 1.0
    collisions = 0
    for _ in range(_NEWTON_BACKTRACKS):
        for j in range(m):
            i = movable[j]
            t_try[j] = min(max(t[i] + alpha * step[j], 0.0), 1.0)
            _edge_point(start_m, vector_m, edge[i], t_try[j], trial[i])
        if path_length_m(trial) < current_m - _NEWTON_LENGTH_EPS_M:
            if _path_free(trial, g):
                for j in range(m):
                    t[movable[j]] = t_try[j]
                path[:] = trial
                return True
            collisions += 1
            if collisions >= _NEWTON_COLLISION_TRIES:  # blocked: left to the coordinate sweeps
                return False
        alpha *= 0.5
    return False


# ------------------------------------------------------------------------ shortcut


@njit(cache=True)
def greedy_shortcut_indices(path, bend_box, g):
    """Vertices kept by jumping from each kept vertex to the farthest later one it sees (the
    next one if it sees none): the greedy over the full visibility matrix, with the segments
    from each kept vertex tested from the far end only until the first free one.

    bend_box[m]: the planning box whose edge vertex m bends on, or -1. A chord i-j is first
    tested against the box that blocked the previous chord from i, then the boxes of the bends
    between i and j (the path wraps them, so one of them blocks a chord that would drop a
    needed bend): a hit there is a hit of the broad phase's own narrow phase, so the answer is
    the same, without walking the grid."""
    k = path.shape[0]
    kept = np.empty(k, dtype=np.int64)
    kept[0] = 0
    count = 1
    i = 0
    while i != k - 1:
        j = k - 1
        blocker = -1
        while j > i + 1:
            blocker = _chord_blocker(path, bend_box, i, j, blocker, g)
            if blocker == _FREE:
                break
            j -= 1
        kept[count] = j
        count += 1
        i = j
    return kept[:count]


_FREE = -2  # _chord_blocker: the chord is free
_BLOCKED = -1  # blocked by a box found by walking the grid


@njit(cache=True)
def _chord_blocker(path, bend_box, i, j, last, g) -> int:
    """A box that blocks chord i-j (`last` tried first, then the bends' boxes between), else
    _BLOCKED if the grid finds one, else _FREE."""
    a, b = path[i], path[j]
    if last >= 0 and seg_hits_item(a, b, g, last):
        return last
    for m in range(i + 1, j):
        box = bend_box[m]
        if box >= 0 and box != last and seg_hits_item(a, b, g, box):
            return box
    return _FREE if _leg_free(a, b, g) else _BLOCKED


# ------------------------------------------------------------------ nearest edges


@njit(cache=True)
def edge_distances_m(point, start_m, vector_m, ids):
    """Euclidean distance from `point` to each edge segment `ids` (refine._edge_distances_m)."""
    out = np.empty(ids.shape[0])
    rel = np.empty(3)
    for n in range(ids.shape[0]):
        e = ids[n]
        for c in range(3):
            rel[c] = point[c] - start_m[e, c]
        v = vector_m[e]
        length2 = _dot(v, v)
        s = _dot(rel, v) / (length2 if length2 > 0 else 1.0)
        s = min(max(s, 0.0), 1.0)
        out[n] = _norm(rel[0] - s * v[0], rel[1] - s * v[1], rel[2] - s * v[2])
    return out


@njit(cache=True)
def nearest_edges(point, g, box_edge_start, start_m, vector_m, k, slack_m):
    """The k edges nearest to `point` (refine._nearest_edges), nearest first, the lower edge id
    on ties: the edges of the boxes within a growing radius (+ slack_m) until the k-th nearest
    of them lies within the radius. (Edge ids ascend with their box, so this is the stable
    argsort of the distances over the boxes' edges in ascending box order.)"""
    m = g.lo.shape[0]
    radius = 1.0 / g.inv_cell.max()
    scratch = np.empty(m, dtype=np.int64)
    while True:
        count = boxes_near_point(point, g, radius + slack_m, scratch)
        total = 0
        for c in range(count):
            total += box_edge_start[scratch[c] + 1] - box_edge_start[scratch[c]]
        ids = np.empty(total, dtype=np.int64)
        n = 0
        for c in range(count):
            for e in range(box_edge_start[scratch[c]], box_edge_start[scratch[c] + 1]):
                ids[n] = e
                n += 1
        dist = edge_distances_m(point, start_m, vector_m, ids)
        left = np.ones(total, dtype=np.bool_)
        picked = np.empty(min(k, total), dtype=np.int64)
        for r in range(picked.shape[0]):
            best = -1
            for q in range(total):
                if left[q] and (best < 0 or dist[q] < dist[best] or (dist[q] == dist[best] and ids[q] < ids[best])):
                    best = q
            left[best] = False
            picked[r] = best
        if (picked.shape[0] == k and dist[picked[-1]] <= radius) or count == m:
            return ids[picked]
        radius *= 2.0
