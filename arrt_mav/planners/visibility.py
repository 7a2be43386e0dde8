"""Exact reference planner: a visibility graph over box edges, then continuous refinement.

Among boxes the shortest path is a polyline that bends on box edges. We place graph nodes on
the edges of every box inflated by the clearance plus `NODE_OFFSET_M` (1e-6 m; see
`edge_geometry` for why nodes must sit just outside the closed clearance boxes, how plates
and lines are collapsed and how edges are clipped to the map): the 8 corners and points
every `edge_spacing_m` along the 12 edges. Nodes inside any clearance box are dropped.
Mutually visible pairs (exact numpy slab test) are joined by their length, after a
tangency screen: a segment leaving a node on a box edge into the box, or straight away from
both of its faces, can never be part of a shortest path (it either collides or the path
would not need to bend there). The node-node graph is built once per world and cached;
each query adds start and goal, runs Dijkstra (scipy.sparse.csgraph) and then slides every
bend continuously along its edge (`edge_geometry.optimise_on_edges`: exact 1-D moves by
coordinate descent plus projected-Newton polish, each move re-checked collision-free).

Narrow openings: nodes every `edge_spacing_m` alone miss an opening narrower than the
spacing (a 1 m window in a wall of four boxes: the window's edges are parts of longer box
edges, and the nodes on them fall inside the neighbouring boxes' slabs). So each edge also
carries a node 2 * NODE_OFFSET_M beyond every face plane of every box within one spacing of
it (`_gap_nodes`). Guarantee: every opening bounded by box faces, however narrow, has graph
nodes at its corners on the edges that bound it, so if a path through it exists (the opening
is wider than 2 * (clearance + 2 * NODE_OFFSET_M)), the graph connects through it.

Accuracy: the graph path is within the discretisation error of the best path of *any* edge
sequence (its graph length is no more than the true optimum plus that error, and refining
only shortens it), and the refinement then removes that error for its own sequence. With
the default spacing this reproduces the reference optima of DESIGN.md §5 to ~0.01 m.

Options (`PlannerSettings.options`): `edge_spacing_m` (float, default: map diagonal / 100,
at least 0.25 m), `max_points_per_edge` (int, default 200), `max_candidates` (edge sequences
refined per query, default 6), `margin_fraction` (how far above the graph optimum a
candidate may be, default 0.002).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from arrt_mav.broad_phase import BoxGrid, build_grid
from arrt_mav.collision import GridChecker
from arrt_mav.planners._gap_kernels import gap_nodes as gap_nodes_kernel
from arrt_mav.planners._visibility_kernels import astar_path as astar_path_kernel
from arrt_mav.planners._visibility_kernels import visible_pairs as visible_pairs_kernel
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path, path_length_m
from arrt_mav.planners.checker import WorldChecker, box_edges, exact_checker, planning_box_arrays, slab_checker
from arrt_mav.planners.finish import problem_checker
from arrt_mav.planners.edge_geometry import NODE_OFFSET_M, EdgeBends, EdgeSet, optimise_on_edges
from arrt_mav.planners.registry import register
from arrt_mav.planners.termination import Termination
from arrt_mav.world import World

DEFAULT_MAX_POINTS_PER_EDGE = 200
DEFAULT_MAX_CANDIDATES = 6
DEFAULT_MARGIN_FRACTION = 0.002
_MAX_THROUGH_NODES = 400


def default_edge_spacing_m(world: World) -> float:
    diagonal = float(np.linalg.norm(np.subtract(world.bounds_max_m, world.bounds_min_m)))
    return max(0.25, diagonal / 100.0)


@dataclass(frozen=True, eq=False)
class VisibilityGraph:
    """Nodes on box edges and their mutual visibility (symmetric, by upper-triangle pairs)."""

    edges: EdgeSet
    points_m: np.ndarray  # (N, 3)
    node_edge: np.ndarray  # (N,) an edge the node lies on
    node_t: np.ndarray  # (N,) its parameter on that edge
    node_sides: np.ndarray  # (N, 3) outward face normals (signs), 0 where none
    node_normals: np.ndarray  # (N, 9) the tangency screen's normals (`_useful_direction`)
    pair_i: np.ndarray  # visible pairs, i < j
    pair_j: np.ndarray
    pair_length_m: np.ndarray
    matrix: csr_matrix  # (N, N) symmetric lengths of the visible pairs


# ------------------------------------------------------------------------- nodes


def _edge_nodes(edges: EdgeSet, spacing_m: float, max_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior subdivision points of every edge: (edge ids, t, sides)."""
    lengths = np.linalg.norm(edges.vector_m, axis=1)
    pieces = np.clip(np.ceil(lengths / spacing_m).astype(int), 1, max_points)
    edge_ids = np.repeat(np.arange(edges.count), pieces - 1)
    starts = np.repeat(np.cumsum(pieces - 1) - (pieces - 1), pieces - 1)
    k = np.arange(len(edge_ids)) - starts + 1
    t = k / pieces[edge_ids]
    return edge_ids, t, edges.edge_sides[edge_ids]


def _gap_nodes(
    edges: EdgeSet, lo_m: np.ndarray, hi_m: np.ndarray, reach_m: float, grid: BoxGrid | None = None,
    box_count: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes just past the face planes of the boxes near each edge: (edge ids, t, sides).

    An opening between boxes (a window, a slot, the gap between two walls) is bounded by face
    planes of the boxes around it. Wherever a box comes within `reach_m` of an edge (across the
    edge's two other axes) and its extent along the edge ends inside the edge, a node is placed
    `2 * NODE_OFFSET_M` beyond that face plane on the edge. So every opening narrower than the
    edge spacing still has nodes at its corners, however narrow it is. Each edge looks only at
    the boxes in the cells of a uniform grid around it (`_gap_kernels`), not at every box: `grid`,
    a `broad_phase.BoxGrid` over exactly these boxes (the world checker's), else one built here.

    With prisms (`box_count`: the grid items from there on are prisms' convex pieces): box edges
    get nodes at the boxes' faces as above, and every vertical edge (a box's or a prism's) also
    at the roof and floor planes of the prisms near it; a piece's other bounding-box faces are
    no obstacle faces, and a prism's sloping roof edges have no axis to place them on."""
    if edges.count == 0 or len(lo_m) == 0:
        return np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 3), dtype=int)
    if grid is None:
        grid = build_grid(lo_m, hi_m, np.min(lo_m, axis=0), np.max(hi_m, axis=0))
    if box_count is None or box_count >= len(lo_m):
        edge_ids, t_all = _gap_nodes_of(edges, np.arange(edges.count), grid.lo, grid.hi, reach_m, grid)
    else:
        boxes_only = np.arange(len(lo_m)) < box_count
        box_edges = np.flatnonzero(edges.box_index < box_count)
        vertical = np.flatnonzero(np.all(edges.vector_m[:, :2] == 0.0, axis=1) & (edges.vector_m[:, 2] != 0.0))
        e1, t1 = _gap_nodes_of(edges, box_edges, *_only(grid, boxes_only), reach_m, grid)
        e2, t2 = _gap_nodes_of(edges, vertical, *_only(grid, ~boxes_only), reach_m, grid)
        edge_ids, t_all = np.concatenate([e1, e2]), np.concatenate([t1, t2])
    if len(edge_ids):  # one node per distinct place on an edge (the first of each, in kernel order)
        keys = np.unique(np.stack([edge_ids, np.round(t_all * 1e12)], axis=1), axis=0, return_index=True)[1]
        edge_ids, t_all = edge_ids[keys], t_all[keys]
    return edge_ids, t_all, edges.edge_sides[edge_ids]


def _only(grid: BoxGrid, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid's lo, hi with the rows not kept emptied (lo +inf, hi -inf: near no edge)."""
    return np.where(keep[:, None], grid.lo, np.inf), np.where(keep[:, None], grid.hi, -np.inf)


def _gap_nodes_of(edges: EdgeSet, ids: np.ndarray, lo: np.ndarray, hi: np.ndarray, reach_m: float,
                  grid: BoxGrid) -> tuple[np.ndarray, np.ndarray]:
    """The gap-node kernel over the edges `ids` and the items lo/hi (`_gap_nodes`): (edge ids, t)."""
    if len(ids) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    vector = np.ascontiguousarray(edges.vector_m[ids], dtype=float)
    found, t_all = gap_nodes_kernel(
        np.ascontiguousarray(edges.start_m[ids], dtype=float), vector,
        np.argmax(np.abs(vector), axis=1).astype(np.int64), np.ascontiguousarray(lo), np.ascontiguousarray(hi),
        float(reach_m), 2 * NODE_OFFSET_M, grid.origin, grid.inv_cell, grid.shape, grid.cell_start, grid.cell_boxes,
    )
    return np.asarray(ids)[found], t_all


def _corner_nodes(edges: EdgeSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners as nodes: (an incident edge, its t (0 or 1), sides); edge -1 for a corner no edge
    meets. The incident edge is the first in (edge, end) order, as `EdgeSet.corner_edges` lists them."""
    edge_ids = np.full(len(edges.corners_m), -1, dtype=int)
    ts = np.zeros(len(edges.corners_m))
    corners, first = np.unique(np.asarray(edges.edge_corners, dtype=int).reshape(-1), return_index=True)
    edge_ids[corners] = first // 2
    ts[corners] = first % 2
    return edge_ids, ts, edges.corner_sides


def _useful_direction(normals: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Tangency screen (N,): False where the line along `direction` through a node enters its
    obstacle locally, i.e. all of the node's (two or three) outward normals (`normals` (N, 9): up
    to three per node, all-zero rows none; a box node's are its axis signs times the axes) see
    the direction with one strict sign: into the obstacle it collides; away from every face, a
    taut path would not bend there (at any convex corner: were the leg strictly away from every
    face there, the chord cutting the bend would be free). Nodes with fewer than two normals
    (plates, clipped edges) are never screened."""
    count = np.zeros(len(normals), dtype=np.int8)
    pos = np.zeros(len(normals), dtype=np.int8)
    neg = np.zeros(len(normals), dtype=np.int8)
    for k in range(3):
        n = normals[:, 3 * k : 3 * k + 3]
        proj = n[:, 0] * direction[:, 0] + n[:, 1] * direction[:, 1] + n[:, 2] * direction[:, 2]
        count += np.any(n != 0.0, axis=1)
        pos += proj > 0.0
        neg += proj < 0.0
    return (count < 2) | ((pos < count) & (neg < count))


def segments_hit_box_by_columns(a_m: np.ndarray, b_m: np.ndarray, lo_m: np.ndarray, hi_m: np.ndarray) -> np.ndarray:
    """Closed segment-vs-one-box test (N,), the same arithmetic as
    `collision.segments_hit_boxes` (Liang-Barsky slabs, bit-identical results) laid out by
    coordinate columns, which is several times faster for the bulk pair tests here."""
    t_in = np.zeros(len(a_m))
    t_out = np.ones(len(a_m))
    inside = np.ones(len(a_m), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            a = a_m[:, axis]
            d = b_m[:, axis] - a
            moving = d != 0.0
            t1 = (lo_m[axis] - a) / d
            t2 = (hi_m[axis] - a) / d
            t_in = np.maximum(t_in, np.where(moving, np.minimum(t1, t2), -np.inf))
            t_out = np.minimum(t_out, np.where(moving, np.maximum(t1, t2), np.inf))
            inside &= moving | ((a >= lo_m[axis]) & (a <= hi_m[axis]))
    return inside & (t_in <= t_out)


def _visible_pairs(
    points_m: np.ndarray, normals: np.ndarray, node_edge: np.ndarray, checker: GridChecker,
    max_length_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Visible, tangency-screened node pairs i < j (pairs on one edge are never needed: a
    straight run along an edge has no bend between); with max_length_m only pairs that close.
    Visibility is the exact closed slab test through the world's broad phase (`checker`); the
    loop is compiled (`_visibility_kernels`)."""
    limit = np.inf if max_length_m is None else float(max_length_m) ** 2
    return visible_pairs_kernel(
        np.ascontiguousarray(points_m, dtype=float), np.ascontiguousarray(normals, dtype=float),
        np.ascontiguousarray(node_edge, dtype=np.int64), limit, len(checker.lo_m) > 0, checker.grid,
    )


@dataclass(frozen=True, eq=False)
class GraphNodes:
    """The nodes of a world's visibility graph (before any pair is tested)."""

    edges: EdgeSet
    points_m: np.ndarray  # (N, 3)
    node_edge: np.ndarray  # (N,)
    node_t: np.ndarray  # (N,)
    node_sides: np.ndarray  # (N, 3)
    node_normals: np.ndarray  # (N, 9): the tangency screen's outward normals (`_useful_direction`)


@functools.lru_cache(maxsize=8)
def graph_nodes(
    world: World, spacing_m: float, max_points_per_edge: int = DEFAULT_MAX_POINTS_PER_EDGE, gap_reach_m: float | None = None
) -> GraphNodes:
    """Corners, edge points and gap nodes of every planning box, those inside a box dropped."""
    edges = box_edges(world)
    lo_c, hi_c = planning_box_arrays(world)
    ce, ct, cs = _corner_nodes(edges)
    ee, et, es = _edge_nodes(edges, spacing_m, max_points_per_edge)
    reach = min(spacing_m, default_edge_spacing_m(world)) if gap_reach_m is None else gap_reach_m
    grid = slab_checker(world).grid if len(lo_c) else None  # the broad phase over exactly lo_c, hi_c
    prisms_from = (slab_checker(world).box_count,) if world.prisms else ()  # where the grid's prism pieces begin
    ge, gt, gs = _gap_nodes(edges, lo_c, hi_c, reach, grid, *prisms_from)
    ee, et, es = np.concatenate([ee, ge]), np.concatenate([et, gt]), np.concatenate([es, gs])
    node_edge = np.concatenate([ce, ee])
    node_t = np.concatenate([ct, et])
    sides = np.concatenate([cs, es]).astype(float)
    normals = np.concatenate([edges.corner_normals_all, edges.edge_normals_all[ee]]).reshape(-1, 9)
    points = np.concatenate([edges.corners_m, edges.points_m(ee, et)]).reshape(-1, 3)
    free = slab_checker(world).points_free(points) if len(lo_c) else np.ones(len(points), bool)
    free &= node_edge >= 0
    return GraphNodes(edges, points[free], node_edge[free], node_t[free], sides[free], normals[free])


@functools.lru_cache(maxsize=8)
def visibility_graph(
    world: World, spacing_m: float, max_points_per_edge: int = DEFAULT_MAX_POINTS_PER_EDGE, gap_reach_m: float | None = None,
    max_pair_length_m: float | None = None,
) -> VisibilityGraph:
    """The node-node visibility graph of a world (its clearance applies), cached.

    gap_reach_m: how near a box must come to an edge to put gap nodes on it (`_gap_nodes`);
    None = the smaller of the spacing and the default spacing (the guarantee of the module notes).
    max_pair_length_m: join only nodes this close (a sparser, faster, no longer exact graph)."""
    nodes = graph_nodes(world, spacing_m, max_points_per_edge, gap_reach_m)
    points, node_edge, sides = nodes.points_m, nodes.node_edge, nodes.node_sides
    pi, pj = _visible_pairs(points, nodes.node_normals, node_edge, slab_checker(world), max_pair_length_m)
    lengths = np.linalg.norm(points[pj] - points[pi], axis=1)
    n = len(points)
    # csgraph treats explicit zeros as missing edges; coincident nodes are joined at ~0 cost.
    weights = np.maximum(lengths, 1e-12)
    matrix = coo_matrix((np.concatenate([weights, weights]), (np.concatenate([pi, pj]), np.concatenate([pj, pi]))), shape=(n, n)).tocsr()
    return VisibilityGraph(nodes.edges, points, node_edge, nodes.node_t, sides, nodes.node_normals, pi, pj, lengths,
                           matrix)


def _endpoints(
    world: World, start_m: np.ndarray, goal_m: np.ndarray, world_checker: WorldChecker | None = None
) -> tuple[np.ndarray, np.ndarray, GridChecker, np.ndarray | None]:
    """Start, goal (contiguous floats), the planning checker (the given world checker's, else the
    world's), and the answer when no graph is needed: an empty path when an end is not free, the
    straight line when it is free; None otherwise."""
    start = np.ascontiguousarray(start_m, dtype=float)
    goal = np.ascontiguousarray(goal_m, dtype=float)
    checker = slab_checker(world) if world_checker is None else world_checker.planning
    if not (checker.point_free(start) and checker.point_free(goal)):
        return start, goal, checker, np.zeros((0, 3))
    if checker.segment_free(start, goal):
        return start, goal, checker, np.array([start, goal])
    return start, goal, checker, None


#: Why a graph search ended without a path (GraphSearch.stopped).
STOPPED_BY = {-1: "disconnected", -2: "deadline", -3: "budget"}


@dataclass(frozen=True)
class GraphSearch:
    path_m: np.ndarray | None  # (K, 3) start ... goal, or None
    stopped: str | None  # None: a path; "disconnected" (the graph does not join them), "deadline", "budget"
    pops: int  # pairs popped by the lazy A* (an upper bound within its last slice): its work


def graph_path_m(world: World, start_m: np.ndarray, goal_m: np.ndarray, **kw) -> np.ndarray | None:
    """`graph_search(...).path_m`: the path, or None."""
    return graph_search(world, start_m, goal_m, **kw).path_m


def graph_search(
    world: World,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    edge_spacing_m: float | None = None,
    max_points_per_edge: int = DEFAULT_MAX_POINTS_PER_EDGE,
    gap_reach_m: float | None = None,
    max_pair_length_m: float | None = None,
    optimise: bool = False,
    weight: float = 1.0,
    termination: Termination | None = None,
    max_pops: int | None = None,
    nodes: GraphNodes | None = None,
    world_checker: WorldChecker | None = None,
) -> GraphSearch:
    """The shortest path of the visibility graph start -> goal, by lazy A* whose pairs are
    tested only when they come first to their node (`_visibility_kernels.astar_path`). optimise=True:
    its bends then slid along their edges (this one edge sequence; `shortest_path_m` refines
    several). weight > 1: weighted A*, a path at most that many times the graph's shortest,
    found much faster on dense maps. The termination's deadline (termination.py) and max_pops
    (pairs popped) end the search without a path once passed. nodes: `graph_nodes(world, ...)`
    built before (the other node arguments are then unused). world_checker: the problem's
    (`Problem.checker`), else the world's.

    The graph is the one `shortest_path_m` searches (same nodes, pairs, tangency screen, exact
    slab test), so the length is the same as its Dijkstra's (the path may differ among equal-length
    ties), but only a few pairs leaving the nodes with g + |node - goal| below the optimum are
    ever tested, not all N^2 pairs. Start and goal must be free."""
    start, goal, checker, trivial = _endpoints(world, start_m, goal_m, world_checker)
    if trivial is not None:
        return GraphSearch(trivial, None, 0) if len(trivial) else GraphSearch(None, "disconnected", 0)
    if nodes is None:
        spacing = default_edge_spacing_m(world) if edge_spacing_m is None else float(edge_spacing_m)
        nodes = graph_nodes(world, spacing, int(max_points_per_edge), gap_reach_m)
    limit = np.inf if max_pair_length_m is None else float(max_pair_length_m) ** 2
    order, pops = astar_path_kernel(
        np.ascontiguousarray(nodes.points_m), np.ascontiguousarray(nodes.node_normals, dtype=float),
        np.ascontiguousarray(nodes.node_edge, dtype=np.int64), start, goal, limit, len(checker.lo_m) > 0, checker.grid,
        weight, None if termination is None else termination.deadline_s, max_pops,
    )
    if len(order) == 1 and order[0] < 0:
        return GraphSearch(None, STOPPED_BY[int(order[0])], pops)
    if optimise:
        return GraphSearch(_slide_bends(world, nodes, order, start, goal), None, pops)
    return GraphSearch(np.vstack([start, nodes.points_m[order], goal]), None, pops)


# ------------------------------------------------------------------------- query


def _endpoint_links(graph: VisibilityGraph, point_m: np.ndarray, checker: GridChecker) -> np.ndarray:
    """Indices of graph nodes visible from a free point (tangency-screened at the node)."""
    n = len(graph.points_m)
    a = np.repeat(point_m[None], n, axis=0)
    useful = _useful_direction(graph.node_normals, a - graph.points_m)
    idx = np.flatnonzero(useful)
    if len(checker.lo_m) == 0 or len(idx) == 0:
        return idx
    return idx[checker.segments_free(a[idx], graph.points_m[idx])]


def _from_endpoint(graph: VisibilityGraph, point_m: np.ndarray, checker: GridChecker) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dijkstra from a free point over the cached node graph: (links, dist (N,), pred (N,)).

    The point becomes row N of a directed copy of the symmetric node-node matrix (one row
    appended, no existing row touched, so building it is a cheap concatenation)."""
    n = len(graph.points_m)
    links = _endpoint_links(graph, point_m, checker)
    weights = np.maximum(np.linalg.norm(graph.points_m[links] - point_m, axis=1), 1e-12)
    csr = graph.matrix
    matrix = csr_matrix(
        (np.concatenate([csr.data, weights]), np.concatenate([csr.indices, links]), np.append(csr.indptr, csr.indptr[-1] + len(links))),
        shape=(n + 1, n + 1),
    )
    dist, pred = dijkstra(matrix, directed=True, indices=n, return_predecessors=True)
    return links, dist[:n], pred[:n]


def _chain(pred: np.ndarray, node: int) -> list[int]:
    """Nodes from `node` back to the Dijkstra root (excluded; its predecessor index is N)."""
    out = []
    n = len(pred)
    while 0 <= node < n:
        out.append(node)
        node = int(pred[node])
    return out


def candidate_node_paths(
    graph: VisibilityGraph,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    checker: GridChecker,
    *,
    max_candidates: int,
    margin_fraction: float,
) -> list[list[int]]:
    """Graph paths (bend node ids) start -> goal: the shortest, then the shortest paths through
    other nodes, best first, with distinct edge sequences and within `margin_fraction` of the
    shortest. Empty if start and goal are not connected.

    Why several: refinement is exact within one edge sequence, but the graph ranks sequences
    only up to its discretisation error, so a sequence whose *graph* path is slightly longer
    may refine to the true optimum."""
    _, dist_s, pred_s = _from_endpoint(graph, start_m, checker)
    _, dist_g, pred_g = _from_endpoint(graph, goal_m, checker)
    through = dist_s + dist_g
    if len(through) == 0 or not np.isfinite(through).any():
        return []
    order = np.argsort(through, kind="stable")
    best = through[order[0]]
    order = order[through[order] <= best * (1.0 + margin_fraction)]
    paths: list[list[int]] = []
    covered: set[int] = set()
    seen_edges: set[tuple[int, ...]] = set()
    for k in order[:_MAX_THROUGH_NODES]:
        if len(paths) >= max_candidates:
            break
        if int(k) in covered:  # its best through-path is (almost always) one already listed
            continue
        nodes = _chain(pred_s, int(k))[::-1] + _chain(pred_g, int(pred_g[k]))
        covered.update(nodes)
        signature = tuple(graph.node_edge[nodes].tolist())
        if signature in seen_edges:
            continue
        seen_edges.add(signature)
        paths.append(nodes)
    return paths


def shortest_path_m(
    world: World,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    edge_spacing_m: float | None = None,
    max_points_per_edge: int = DEFAULT_MAX_POINTS_PER_EDGE,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    margin_fraction: float = DEFAULT_MARGIN_FRACTION,
    gap_reach_m: float | None = None,
    optimise: bool = True,
    max_pair_length_m: float | None = None,
) -> np.ndarray | None:
    """The (refined) shortest free path start -> goal, (K, 3), or None if there is none.

    Start and goal must be free and inside the bounds (as `check_free_endpoint` ensures).
    optimise=False: the shortest graph path as it is (no bends slid along their edges)."""
    start, goal, checker, trivial = _endpoints(world, start_m, goal_m)
    if trivial is not None:
        return trivial if len(trivial) else None
    spacing = default_edge_spacing_m(world) if edge_spacing_m is None else float(edge_spacing_m)
    graph = visibility_graph(world, spacing, int(max_points_per_edge), gap_reach_m, max_pair_length_m)
    candidates = candidate_node_paths(
        graph, start, goal, checker, max_candidates=max_candidates, margin_fraction=margin_fraction
    )
    if not optimise:
        return np.vstack([start, graph.points_m[candidates[0]], goal]) if candidates else None
    best: np.ndarray | None = None
    for nodes in candidates:
        refined = _slide_bends(world, graph, nodes, start, goal)
        if best is None or path_length_m(refined) < path_length_m(best):
            best = refined
    return best


def _slide_bends(world: World, graph: VisibilityGraph | GraphNodes, nodes, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The graph path start, nodes..., goal with every bend slid along its edge (optimise_on_edges)."""
    bends = EdgeBends(
        path_m=np.vstack([start, graph.points_m[nodes], goal]),
        edge=np.concatenate([[-1], graph.node_edge[nodes], [-1]]).astype(int),
        t=np.concatenate([[0.0], graph.node_t[nodes], [0.0]]),
    )
    refined = optimise_on_edges(bends, graph.edges, slab_checker(world)).path_m
    if not exact_checker(world).path_free(refined):  # cannot happen (every move is checked)
        refined = bends.path_m
    return refined


@functools.lru_cache(maxsize=256)
def _reference_optimum_cached(world: World, start: tuple[float, ...], goal: tuple[float, ...]) -> float:
    path = shortest_path_m(world, np.array(start), np.array(goal))
    return math.inf if path is None else path_length_m(path)


def reference_optimum_m(world: World, start_m: np.ndarray, goal_m: np.ndarray) -> float:
    """Length of the exact shortest free path (inf if none), memoised per (world, start, goal)."""
    start = tuple(float(v) for v in np.asarray(start_m, dtype=float))
    goal = tuple(float(v) for v in np.asarray(goal_m, dtype=float))
    return _reference_optimum_cached(world, start, goal)


def _endpoint_problem(world: World, point_m: np.ndarray, label: str) -> str | None:
    if not world.in_bounds(point_m):
        return f"{label} is outside the map bounds"
    if not slab_checker(world).point_free(point_m):
        return f"{label} is inside an obstacle (with the clearance)"
    return None


class VisibilityPlanner:
    """Deterministic exact planner; meant for small maps and for reference optima.

    The rng and the population/iteration settings are unused (there is nothing random or
    iterative); `options` may set `edge_spacing_m`, `max_points_per_edge`, `max_candidates` and
    `margin_fraction` (see `shortest_path_m`). Building a world's graph dominates the first
    query on it; later queries on the same world reuse it. With `time_limit_s` it searches the
    same graph by lazy A* instead (`graph_path_m`: the same shortest graph path, its one edge
    sequence slid), which stops at the deadline with `no_path` (reason "time limit reached",
    no_path_reason "deadline"):
    building the whole graph cannot be cut short."""

    name = "visibility"

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        termination = Termination.from_settings(settings)
        for point, label in ((problem.start_m, "start"), (problem.goal_m, "goal")):
            reason = _endpoint_problem(problem.world, point, label)
            if reason:
                return no_path(termination.elapsed_s(), reason=reason)
        opts = settings.options
        graph = dict(edge_spacing_m=opts.get("edge_spacing_m"),
                     max_points_per_edge=int(opts.get("max_points_per_edge", DEFAULT_MAX_POINTS_PER_EDGE)))
        stopped = "disconnected"
        if settings.time_limit_s is None:
            path = shortest_path_m(
                problem.world, problem.start_m, problem.goal_m, **graph,
                max_candidates=int(opts.get("max_candidates", DEFAULT_MAX_CANDIDATES)),
                margin_fraction=float(opts.get("margin_fraction", DEFAULT_MARGIN_FRACTION)),
            )
        else:
            found = graph_search(problem.world, problem.start_m, problem.goal_m, **graph, optimise=True,
                                 termination=termination, world_checker=problem_checker(problem))
            path, stopped = found.path_m, found.stopped
        elapsed = termination.elapsed_s()
        if path is None:
            reason = "time limit reached" if stopped == "deadline" else "start and goal are not connected"
            return no_path(elapsed, reason=reason, no_path_reason=stopped)
        cost = path_length_m(path)
        return PlanResult("ok", path, cost, (cost,), elapsed, {"bends": len(path) - 2})


register("visibility", VisibilityPlanner)
