"""Post-optimisation of a free path: shortcut, tighten, slide bends onto box edges, shortcut.

`refine_path` is the path-simplification pass of the planner seam (OMPL's PathSimplifier in
spirit). Its contract:

- it never makes a path longer, and never turns a free path into a colliding one: every step
  is a local move that is accepted only if the exact closed slab test (`collision.py`'s
  arithmetic, through the broad phase, on the planning boxes: the world's clearance plus the
  1e-6 m margin) passes on the changed legs and the length does not grow, and the result is
  verified once more as a whole (inside the bounds, free, no longer) before it is returned;
- the endpoints are kept bit-for-bit;
- an input that is not free (or leaves the bounds) is returned unchanged: there is nothing to
  preserve, and shortening it could hide the collision from the caller.

Steps, repeated for a few rounds while they gain:

1. greedy shortcut: from each kept vertex jump to the farthest later vertex it sees;
2. tighten: split long legs, then pull every free vertex towards the chord of its neighbours
   with a line search (red-black, so each move is exact with its neighbours fixed); the string
   settles against the obstacles;
3. shortcut again; then snap: each remaining free vertex jumps to the best point of a nearby
   inflated-box edge (edges of the boxes that block its chord, and the nearest edges), and the
   edge-bound bends slide to the optimum of their edge sequence (`edge_geometry`, the same
   machinery as the visibility planner: exact 1-D moves, projected Newton, edge switches);
4. shortcut (this also drops duplicate and collinear vertices).

A path in the right homotopy class ends at the local optimum of its edge sequence (to ~1e-6 m
of length), which is the exact optimum of that class when the sequence is the right one.
Cost: about a millisecond on the paper maps, tens of ms for a long path across the city of
1,000 buildings (`benchmarks/bench_refine.py`): the per-bend loops run compiled
(`_edge_kernels.py`), the rest is batched into few calls.
"""

from __future__ import annotations

import numpy as np

from arrt_mav.collision import GridChecker
from arrt_mav.planners import _edge_kernels as kernels
from arrt_mav.planners.edge_geometry import (
    NODE_OFFSET_M,
    EdgeBends,
    EdgeSet,
    drop_removable,
    leg_lengths_m,
    move_to_best_edges,
    optimise_on_edges,
    shortcut_indices,
)
from arrt_mav.planners.checker import WorldChecker, slab_checker, world_checker as get_world_checker
from arrt_mav.planners.termination import Termination
from arrt_mav.world import World

DEFAULT_MAX_ROUNDS = 3
_PULL_STEPS = np.array([1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125])
_NEAREST_EDGES = 4
_PULL_SETTLED = 2e-3  # stop pulling once an iteration gains less than this fraction of the length


def shortcut_path(path_m: np.ndarray, world: World, checker: GridChecker | None = None) -> np.ndarray:
    """Greedy shortcut: from each kept vertex jump to the farthest later vertex it sees.

    Never longer (triangle inequality); free if the input is free; endpoints kept."""
    path = np.asarray(path_m, dtype=float)
    if len(path) <= 2:
        return path.copy()
    return path[shortcut_indices(path, slab_checker(world) if checker is None else checker)]


def _drop_duplicates(path_m: np.ndarray) -> np.ndarray:
    """Consecutive repeated vertices removed; the first and last vertex kept (twice if equal)."""
    keep = np.concatenate([[True], np.any(np.diff(path_m, axis=0) != 0.0, axis=1)])
    keep[-1] = True
    out = path_m[keep]
    if len(out) >= 3 and np.array_equal(out[-1], out[-2]):
        out = np.delete(out, -2, axis=0)
    return out


def _has_free_interior(bends: EdgeBends) -> bool:
    return bool(np.any(bends.edge[1:-1] < 0))


def _subdivide(bends: EdgeBends, pieces_per_path: int) -> EdgeBends:
    """Split legs longer than 1/pieces_per_path of the path into equal free pieces; only legs
    that touch a free interior vertex (legs between edge-bound bends are already optimised)."""
    legs = leg_lengths_m(bends.path_m)
    target = max(legs.sum() / pieces_per_path, 1e-9)
    free = bends.edge < 0
    free[0] = free[-1] = False
    touches_free = free[:-1] | free[1:]
    if len(legs) == 1:
        touches_free[:] = True
    counts = np.where(touches_free, np.maximum(np.ceil(legs / target).astype(int), 1), 1)
    if np.all(counts == 1):
        return bends
    points, edge, t = [bends.path_m[:1]], [bends.edge[:1]], [bends.t[:1]]
    for i, k in enumerate(counts):
        s = np.arange(1, k + 1)[:, None] / k
        a, b = bends.path_m[i], bends.path_m[i + 1]
        inner = a + s[:-1] * (b - a)
        points += [inner, b[None]]
        edge += [np.full(k - 1, -1), bends.edge[i + 1 : i + 2]]
        t += [np.zeros(k - 1), bends.t[i + 1 : i + 2]]
    path = np.concatenate(points)
    path[-1] = bends.path_m[-1]  # endpoints exactly as given
    return EdgeBends(path, np.concatenate(edge).astype(int), np.concatenate(t))


def _pull_free_vertices(bends: EdgeBends, checker: GridChecker, iterations: int) -> None:
    """Red-black string pulling of the free vertices towards their neighbours' chord.

    The target is the point of the chord nearest the vertex; the first free step of
    `_PULL_STEPS` is taken (|a-v| + |v-b| is convex and minimal on the chord, so every step
    towards it is no longer)."""
    positions = np.arange(len(bends.edge))
    steps = len(_PULL_STEPS)
    length = bends.length_m
    for _ in range(iterations):
        moved = False
        for parity in (1, 0):
            idx = np.flatnonzero((bends.edge < 0) & (positions % 2 == parity) & (positions > 0) & (positions < len(positions) - 1))
            if len(idx) == 0:
                continue
            a, v, b = bends.path_m[idx - 1], bends.path_m[idx], bends.path_m[idx + 1]
            chord = b - a
            length2 = np.einsum("ij,ij->i", chord, chord)
            s = np.clip(np.einsum("ij,ij->i", v - a, chord) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
            target = a + s[:, None] * chord
            cand = v[:, None, :] + _PULL_STEPS[None, :, None] * (target - v)[:, None, :]  # (n, steps, 3)
            flat = cand.reshape(-1, 3)
            aa = np.repeat(a, steps, axis=0)
            bb = np.repeat(b, steps, axis=0)
            ok = checker.segments_free(np.concatenate([aa, flat]), np.concatenate([flat, bb]))
            ok = (ok[: len(flat)] & ok[len(flat) :]).reshape(len(idx), steps)
            has = ok.any(axis=1) & (np.linalg.norm(target - v, axis=1) > 1e-9)
            if not has.any():
                continue
            first = np.argmax(ok, axis=1)
            rows = np.flatnonzero(has)
            bends.path_m[idx[rows]] = cand[rows, first[rows]]
            moved = True
        previous, length = length, bends.length_m
        if not moved or previous - length < _PULL_SETTLED * previous:
            break


def _edge_distances_m(point_m: np.ndarray, edges: EdgeSet, ids: np.ndarray) -> np.ndarray:
    """Euclidean distance from one point to each edge segment `ids` (compiled)."""
    return kernels.edge_distances_m(np.ascontiguousarray(point_m, dtype=float), edges.start_m, edges.vector_m,
                                    np.asarray(ids, dtype=np.int64))


def _nearest_edges(point_m: np.ndarray, edges: EdgeSet, checker: GridChecker, k: int) -> np.ndarray:
    """The k edges nearest to a point, exactly, through the broad phase: the edges of the boxes
    within a growing radius (edges sit NODE_OFFSET_M outside their box, hence the slack) until
    the k-th nearest of them lies within the radius, so no other edge can be nearer (compiled)."""
    return kernels.nearest_edges(np.ascontiguousarray(point_m, dtype=float), checker.grid, edges.box_edge_start,
                                 edges.start_m, edges.vector_m, k, 2 * NODE_OFFSET_M)


def _edge_options(bends: EdgeBends, edges: EdgeSet, checker: GridChecker, idx: np.ndarray) -> list[np.ndarray]:
    """Candidate edges per vertex, nearest to the vertex first: all edges of the obstacles (a box,
    a whole prism) that block its neighbours' chord, and the edges nearest to the vertex."""
    a, v, b = bends.path_m[idx - 1], bends.path_m[idx], bends.path_m[idx + 1]
    blocking = checker.hits(a, b) if len(checker.lo_m) else np.zeros((len(idx), 0), bool)
    all_edges = np.arange(edges.count)
    one_cell = int(np.prod(checker.grid.shape)) == 1  # a small map: every edge is a neighbour anyway
    options = []
    for k in range(len(idx)):
        if one_cell:
            dist = _edge_distances_m(v[k], edges, all_edges)
            nearest = np.argsort(dist)[:_NEAREST_EDGES]
        else:
            nearest = _nearest_edges(v[k], edges, checker, _NEAREST_EDGES)
        chosen = np.union1d(edges.of_obstacles(np.flatnonzero(blocking[k])), nearest)
        options.append(chosen[np.argsort(_edge_distances_m(v[k], edges, chosen), kind="stable")])
    return options


def _free_vertex_options(bends: EdgeBends, edges: EdgeSet, checker: GridChecker) -> dict[int, np.ndarray]:
    """Candidate edges of every free interior vertex (for bend insertion trials)."""
    idx = np.flatnonzero(bends.edge < 0)[1:-1]
    if len(idx) == 0 or edges.count == 0:
        return {}
    return dict(zip(idx.tolist(), _edge_options(bends, edges, checker, idx)))


def _snap_free_vertices(bends: EdgeBends, edges: EdgeSet, checker: GridChecker) -> bool:
    """Bind free vertices to the best point of a candidate edge where shorter and free."""
    if edges.count == 0:
        return False
    positions = np.arange(len(bends.edge))
    snapped = False
    for parity in (1, 0):
        idx = np.flatnonzero((bends.edge < 0) & (positions % 2 == parity) & (positions > 0) & (positions < len(positions) - 1))
        if len(idx):
            snapped = move_to_best_edges(bends, edges, checker, idx, _edge_options(bends, edges, checker, idx)) or snapped
    return snapped


def _path_ok(path_m: np.ndarray, world: World, checker: GridChecker) -> bool:
    """Inside the bounds (with `World.in_bounds`' tolerance) and free."""
    lo = np.asarray(world.bounds_min_m) - 1e-9
    hi = np.asarray(world.bounds_max_m) + 1e-9
    return bool(np.all((path_m >= lo) & (path_m <= hi))) and checker.path_free(path_m)


def refine_path(
    path_m: np.ndarray,
    world: World,
    *,
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    pieces_per_path: int = 16,
    pull_iterations: int = 12,
    world_checker: WorldChecker | None = None,
    termination: Termination | None = None,
) -> np.ndarray:
    """A no-longer, still-free version of `path_m` (K, 3), map frame, same endpoints.

    See the module notes for the steps and guarantees. `max_rounds` bounds the outer loop;
    `pieces_per_path` and `pull_iterations` set the tightening resolution and effort.
    `world_checker`: the world's checker (`checker.world_checker(world)` when not given):
    moves are checked on its planning boxes, the input and the result on its clearance boxes.
    `termination`: the planner's (`termination.py`); each round is a step of its work budget,
    and no round starts once it holds (the best path so far is returned, verified as always)."""
    original = np.array(path_m, dtype=float)
    if original.ndim != 2 or original.shape[1] != 3:
        raise ValueError(f"path_m must have shape (K, 3), got {original.shape}")
    if len(original) < 3:
        return original.copy()
    world_checker = get_world_checker(world) if world_checker is None else world_checker
    checker, exact = world_checker.planning, world_checker.exact
    if not _path_ok(original, world, exact):
        return original.copy()
    edges = world_checker.edges
    start = shortcut_path(_drop_duplicates(original), world, checker)
    bends = EdgeBends(start, np.full(len(start), -1), np.zeros(len(start)))
    best = start
    for _ in range(max_rounds):
        before = bends.length_m
        if not _has_free_interior(bends) or (termination is not None and termination()):
            break
        if termination is not None:
            termination.spend()
        bends = _subdivide(bends, pieces_per_path)
        _pull_free_vertices(bends, checker, pull_iterations)
        drop_removable(bends, checker)
        _snap_free_vertices(bends, edges, checker)
        bends = optimise_on_edges(bends, edges, checker, free_options=lambda x: _free_vertex_options(x, edges, checker))
        if bends.length_m <= float(leg_lengths_m(best).sum()) and _path_ok(bends.path_m, world, checker):
            best = bends.path_m.copy()
        if before - bends.length_m < 1e-7 * max(before, 1.0):
            break
    best[0], best[-1] = original[0], original[-1]
    if float(leg_lengths_m(best).sum()) > float(leg_lengths_m(original).sum()) or not _path_ok(best, world, exact):
        return original.copy()
    return best
