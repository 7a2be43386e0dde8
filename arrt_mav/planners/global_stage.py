"""The complete global stage of the default mode: a visibility graph over only the boxes that matter.

Adapted-RRT grows a handful of stations towards the goal; where the only way is a 1 m hole in a
roof or a serpentine of corridors it finds nothing, and in a city it may settle on the wrong side
of a block. This stage finds the shortest path's homotopy class directly, by lazy obstacle
inclusion:

1. start with the boxes the straight line start -> goal hits;
2. find the shortest path of the visibility graph among the included boxes only (nodes on
   the box edges, at every narrow gap too): by Dijkstra over the sub-world's cached full graph
   (`visibility.shortest_path_m`), or on maps of more than `LAZY_ROUNDS_ABOVE_BOXES` boxes by
   lazy A* over the same graph (`visibility.graph_path_m`, which tests a pair through the broad
   phase only when it comes first to its node, so no graph of all pairs is built);
3. check it against every box of the world (the broad phase's segment test); if it hits boxes
   not yet included, add them and repeat; otherwise slide its bends along their edges
   (`visibility.shortest_path_m`, several candidate edge sequences) and check that path again.

Why it is sound: the included boxes are a subset of the world's, so the free space only grows
when boxes are left out: the relaxed shortest path is never longer than the true one, and once it
is free in the whole world it *is* the true shortest path (to the visibility planner's accuracy).
Equally, if start and goal are not connected among a subset of the boxes, they are not connected
in the world. Each round adds at least one box, so it ends after at most as many rounds as there
are boxes; in practice a few, because only the boxes around the answer are ever included.

The result carries `certified`: True when the path is the shortest among the included boxes and
free in the whole world (the relaxation argument above) on the visibility planner's default
graph.

Dense maps: once more than `COARSE_ABOVE_BOXES` boxes are included (unless a spacing is given),
inclusion stops and one search runs on the whole world instead. Measured on the 10,000-building
city, the relaxed path there gains only ~90 boxes a round, each round slower than the last (22
rounds, 1,945 boxes, 230 s to converge), because the shortest way past the included boxes always
runs into their neighbours. The whole-world search instead tests every pair it pops against every
box, so its path is free as found; what keeps it fast is a coarse graph (`coarse_nodes`: corners,
points every `COARSE_SPACING_DEFAULTS` default spacings, gap nodes only where boxes touch; built
once per world), pairs only up to a length within which a node meets about `COARSE_NEIGHBOURS`
others (`coarse_pair_length_m`: 96 m on the 1,000-building city, 45 m on the 10,000), and weighted
A* (`COARSE_WEIGHT`): its path is at most that factor longer than the coarse graph's shortest, and
it expands a fraction of the nodes where many routes are nearly as short. Its path is a
candidate for refine, not certified.

Budgets are work, never time, so the same problem gives the same answer on any machine and
under any load: at most `max_rounds` inclusion rounds, and the whole-world search pops at most
`coarse_pop_budget` pairs (COARSE_POPS_PER_NODE per coarse node: sized from the map). Only a
deadline the user gave (`time_limit_s`) is a clock. When one runs out first, there is no path
from this stage (`stopped` says which) and the caller relies on its other candidates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from arrt_mav.collision import cached_per_world
from arrt_mav.planners.checker import WorldChecker, world_checker
from arrt_mav.planners.termination import Termination
from arrt_mav.planners.visibility import (
    GraphNodes,
    GraphSearch,
    default_edge_spacing_m,
    graph_nodes,
    graph_path_m,
    graph_search,
    shortest_path_m,
)
from arrt_mav.world import World

DEFAULT_MAX_ROUNDS = 64
COARSE_ABOVE_BOXES = 32
LAZY_ROUNDS_ABOVE_BOXES = 400  # maps with more boxes search the exact rounds by lazy A* (loop notes)
COARSE_SPACING_DEFAULTS = 1.7  # the coarse graph's edge spacing, in default spacings (measured: 25 m on the 1 km cities)
COARSE_PAIR_SPACINGS = 10.0  # the longest coarse pair, in default spacings
COARSE_NEIGHBOURS = 500  # a coarse pair's length: a node meets about this many nodes within it
COARSE_WEIGHT = 1.02  # weighted A* on the coarse graph (measured on the cities, docs/benchmarks.md)
COARSE_POPS_PER_NODE = 16  # the whole-world search's work budget, pairs popped per coarse node: >= 6x the most the 1,000 and 10,000-building cities need (2.5)


@dataclass(frozen=True)
class GlobalResult:
    path_m: np.ndarray | None  # (K, 3) free in the whole world, or None
    certified: bool  # the shortest path among the included boxes and free: the optimum (see module notes)
    connected: bool  # False: no path exists (start and goal are apart even among a subset of the boxes)
    rounds: int
    boxes_included: int
    time_s: float
    stopped: str | None = None  # no path because "deadline" (the user's) or "budget" (rounds, pops) ran out
    pops: int = 0  # pairs the whole-world search popped (its work)


def _boxes_hit(checker: WorldChecker, path_m: np.ndarray) -> np.ndarray:
    """Indices in `World.obstacles` of the boxes and prisms (clearance and planning gaps included)
    that the path's legs hit."""
    checker = checker.per_world_box  # one item per world box (the planning boxes may merge), pieces per prism
    if len(checker.lo_m) == 0 or len(path_m) < 2:
        return np.zeros(0, dtype=int)
    return np.unique(checker.owner[np.flatnonzero(checker.hits(path_m[:-1], path_m[1:]).any(axis=0))])


def _sub_world(world: World, included: set[int]) -> World:
    """The world with only the obstacles `included` (indices in `World.obstacles`)."""
    n = len(world.boxes)
    chosen = sorted(included)
    return World(world.bounds_min_m, world.bounds_max_m, tuple(world.boxes[i] for i in chosen if i < n),
                 world.clearance_m, tuple(world.prisms[i - n] for i in chosen if i >= n))


@cached_per_world
def coarse_nodes(world: World, spacing_m: float | None = None) -> GraphNodes:
    """The whole world's coarse graph nodes (module notes), built once per world and spacing
    (None: COARSE_SPACING_DEFAULTS default spacings)."""
    spacing = COARSE_SPACING_DEFAULTS * default_edge_spacing_m(world) if spacing_m is None else spacing_m
    return graph_nodes(world, spacing, gap_reach_m=0.0)


def coarse_pair_length_m(world: World, node_count: int) -> float:
    """The radius of a ball holding about COARSE_NEIGHBOURS of the world's nodes, were they
    spread evenly over the map, capped at COARSE_PAIR_SPACINGS default spacings: dense maps
    join only near nodes (a long pair there is nearly always blocked), open ones far ones."""
    volume_m3 = float(np.prod(np.maximum(np.subtract(world.bounds_max_m, world.bounds_min_m), 1e-9)))
    radius_m = (3.0 * COARSE_NEIGHBOURS * volume_m3 / (4.0 * np.pi * max(node_count, 1))) ** (1.0 / 3.0)
    return min(radius_m, COARSE_PAIR_SPACINGS * default_edge_spacing_m(world))


def coarse_pop_budget(nodes: GraphNodes) -> int:
    """The whole-world search's work budget on a coarse graph: COARSE_POPS_PER_NODE pops a node."""
    return COARSE_POPS_PER_NODE * (len(nodes.points_m) + 2)


def whole_world_path(world: World, start_m: np.ndarray, goal_m: np.ndarray, **kw) -> np.ndarray | None:
    """`whole_world_search(...).path_m`."""
    return whole_world_search(world, start_m, goal_m, **kw).path_m


def whole_world_search(
    world: World,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    spacing_m: float | None = None,
    max_pair_length_m: float | None = None,
    weight: float = COARSE_WEIGHT,
    termination: Termination | None = None,
    max_pops: int | None = None,
    checker: WorldChecker | None = None,
) -> GraphSearch:
    """Weighted lazy A* over the whole world's coarse graph, every pair tested against every box
    (module notes); no path when the graph does not connect start and goal, the termination's
    deadline passed first, or `max_pops` pops (None: `coarse_pop_budget`) ran out.
    Defaults: the dense-map branch's graph and weight; the reference computation asks for a
    finer, longer-paired graph at weight 1. The bends are not slid here: refine does that and
    more (measured: sliding first saves refine no time)."""
    nodes = coarse_nodes(world, spacing_m)
    pair_m = coarse_pair_length_m(world, len(nodes.points_m)) if max_pair_length_m is None else max_pair_length_m
    return graph_search(
        world, start_m, goal_m, nodes=nodes, max_pair_length_m=pair_m, weight=weight, termination=termination,
        max_pops=coarse_pop_budget(nodes) if max_pops is None else max_pops, world_checker=checker,
    )


def global_shortest_path(
    world: World,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    termination: Termination | None = None,
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    max_pops: int | None = None,
    edge_spacing_m: float | None = None,
    checker: WorldChecker | None = None,
) -> GlobalResult:
    """The shortest free path by lazy obstacle inclusion (module notes). Start and goal must be free.

    It gives up (path None, connected True, `stopped` = "budget") after `max_rounds` rounds,
    `max_pops` pops of the whole-world search (None: sized from its graph) or the termination's
    work budget (a round is a step), or ("deadline") once the termination's deadline (the user's
    time limit) has passed (checked between rounds and inside the whole-world search). checker: the problem's (`Problem.checker`), else the world's; the sub-worlds of the
    inclusion rounds have their own."""
    t0 = time.perf_counter()
    termination = Termination.never() if termination is None else termination
    timed = termination.time_limit_s is not None  # only searches that stop at a deadline
    checker = world_checker(world) if checker is None else checker
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    included = set(_boxes_hit(checker, np.stack([start, goal])).tolist())
    rounds = 0
    while True:
        rounds += 1
        termination.spend()
        if edge_spacing_m is None and len(included) > COARSE_ABOVE_BOXES:  # dense: one whole-world search
            found = whole_world_search(world, start, goal, termination=termination, max_pops=max_pops, checker=checker)
            return GlobalResult(found.path_m, False, found.stopped != "disconnected", rounds, len(world.obstacles),
                                time.perf_counter() - t0, None if found.stopped == "disconnected" else found.stopped,
                                found.pops)
        sub = _sub_world(world, included)
        # The raw graph path first; only once it is free in the whole world are its bends slid
        # along their edges (several candidate edge sequences, on the sub-world's full graph),
        # and that path is checked again. On maps of up to LAZY_ROUNDS_ABOVE_BOXES boxes the raw
        # path comes from the full graph too, cached (the same sub-worlds recur across vehicles
        # and plans, and a long corridor's many edge nodes make lazy A*'s queue large: 0.8 s
        # against 2.7 s); on bigger maps, where inclusion usually goes on to the whole-world
        # search, from lazy A* over the same graph (same length; 1,000-building city: 0.03
        # instead of 0.07 s a vehicle, nothing cached).
        # With the user's deadline, only searches that stop at it: lazy A* (its path slid along
        # its one edge sequence), never a full graph, which cannot be cut short.
        if timed:
            found = graph_search(sub, start, goal, edge_spacing_m=edge_spacing_m, optimise=True,
                                 termination=termination)
            if found.stopped == "deadline":
                return GlobalResult(None, False, True, rounds, len(included), time.perf_counter() - t0, "deadline")
            path = found.path_m
        elif len(world.obstacles) > LAZY_ROUNDS_ABOVE_BOXES:
            path = graph_path_m(sub, start, goal, edge_spacing_m=edge_spacing_m)
        else:
            path = shortest_path_m(sub, start, goal, optimise=False, edge_spacing_m=edge_spacing_m)
        if not timed and path is not None and len(_boxes_hit(checker, path)) == 0:
            path = shortest_path_m(sub, start, goal, edge_spacing_m=edge_spacing_m)
        elapsed = time.perf_counter() - t0
        if path is None:  # start and goal are apart among a subset of the boxes: so in the world
            return GlobalResult(None, False, False, rounds, len(included), elapsed)
        new = set(_boxes_hit(checker, path).tolist()) - included
        if not new:
            return GlobalResult(path, True, True, rounds, len(included), elapsed)
        included |= new
        if rounds >= max_rounds:
            return GlobalResult(None, False, True, rounds, len(included), elapsed, "budget")
        if termination():
            return GlobalResult(None, False, True, rounds, len(included), elapsed, termination.reason())
