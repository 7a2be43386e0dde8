"""The complete global stage of the default mode: a visibility graph over only the boxes that matter.

Adapted-RRT grows a handful of stations towards the goal; where the only way is a 1 m hole in a
roof or a serpentine of corridors it finds nothing, and in a city it may settle on the wrong side
of a block. This stage finds the shortest path's homotopy class directly, by lazy obstacle
inclusion:

1. start with the boxes the straight line start -> goal hits;
2. find the shortest path of the visibility graph among the included boxes only (nodes on
   the box edges, at every narrow gap too): on the coarse graph (below) by lazy A*
   (`visibility.graph_path_m`, which tests a pair through the broad phase only when it comes
   first to its node, so no graph of all pairs is built), on the exact graph by Dijkstra over
   the sub-world's cached full graph (`visibility.shortest_path_m`);
3. check it against every box of the world (the broad phase's segment test); if it hits boxes
   not yet included, add them and repeat; otherwise slide its bends along their edges (on the
   exact graph: `visibility.shortest_path_m`, several candidate edge sequences) and check that
   path again.

Why it is sound: the included boxes are a subset of the world's, so the free space only grows
when boxes are left out: the relaxed shortest path is never longer than the true one, and once it
is free in the whole world it *is* the true shortest path (to the visibility planner's accuracy).
Equally, if start and goal are not connected among a subset of the boxes, they are not connected
in the world. Each round adds at least one box, so it ends after at most as many rounds as there
are boxes; in practice a few, because only the boxes around the answer are ever included.

The result carries `certified`: True when the path is the shortest among the included boxes and
free in the whole world (the relaxation argument above) on the visibility planner's default
graph. Above `COARSE_ABOVE_BOXES` included boxes (unless a spacing is given) the graph keeps
corners, points every `COARSE_SPACING_DEFAULTS` default spacings and the gap nodes of touching
boxes, joined up to `COARSE_PAIR_SPACINGS` default spacings apart, and the bends of its one
shortest path are slid: its path is then a candidate, not certified. When the time
budget, the box limit or the round limit runs out first there is no path from this stage and the
caller relies on its other candidates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from arrt_mav.planners.checker import world_checker
from arrt_mav.planners.visibility import default_edge_spacing_m, graph_path_m, shortest_path_m
from arrt_mav.world import World

DEFAULT_MAX_ROUNDS = 64
COARSE_ABOVE_BOXES = 32
COARSE_SPACING_DEFAULTS = 1.7  # the coarse graph's edge spacing, in default spacings (measured: 25 m on the 1 km cities)
COARSE_PAIR_SPACINGS = 10.0


@dataclass(frozen=True)
class GlobalResult:
    path_m: np.ndarray | None  # (K, 3) free in the whole world, or None
    certified: bool  # the shortest path among the included boxes and free: the optimum (see module notes)
    connected: bool  # False: no path exists (start and goal are apart even among a subset of the boxes)
    rounds: int
    boxes_included: int
    time_s: float


def _boxes_hit(world: World, path_m: np.ndarray) -> np.ndarray:
    """Indices of the world's boxes (clearance and planning gaps included) that the path's legs hit."""
    checker = world_checker(world).per_world_box  # indices of world.boxes (the planning boxes may merge)
    if len(checker.lo_m) == 0 or len(path_m) < 2:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(checker.hits(path_m[:-1], path_m[1:]).any(axis=0))


def global_shortest_path(
    world: World,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    time_limit_s: float | None = None,
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    max_boxes: int | None = None,
    edge_spacing_m: float | None = None,
) -> GlobalResult:
    """The shortest free path by lazy obstacle inclusion (module notes). Start and goal must be free.

    It gives up (path None, connected True) after `max_rounds` rounds, once more than
    `max_boxes` boxes are included, or once `time_limit_s` has passed (checked between rounds)."""
    t0 = time.perf_counter()
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    included = set(_boxes_hit(world, np.stack([start, goal])).tolist())
    rounds = 0
    coarse = False  # a coarse graph's path is a good candidate but not certified: its graph may miss the best bends
    while True:
        rounds += 1
        sub = World(world.bounds_min_m, world.bounds_max_m, tuple(world.boxes[i] for i in sorted(included)), world.clearance_m)
        spacing, reach, pair_m = edge_spacing_m, None, None
        if spacing is None and len(included) > COARSE_ABOVE_BOXES:
            # corners, gap nodes only where boxes touch an edge, node pairs only up to
            # COARSE_PAIR_SPACINGS default spacings apart; the bends then slide along their edges
            spacing, reach, coarse = COARSE_SPACING_DEFAULTS * default_edge_spacing_m(world), 0.0, True
            pair_m = COARSE_PAIR_SPACINGS * default_edge_spacing_m(world)
        kw = dict(edge_spacing_m=spacing, gap_reach_m=reach, max_pair_length_m=pair_m)
        # The raw graph path first; only once it is free in the whole world are its bends slid
        # along their edges, and that path is checked again. Coarse rounds search by lazy A*
        # (no graph of all pairs is built: the sub-worlds of a big map are new every round);
        # exact rounds use the sub-world's full graph, cached (small maps: the same sub-worlds
        # recur across vehicles and plans, and a long corridor's many edge nodes make A*'s
        # queue of untested pairs large).
        if coarse:
            path = graph_path_m(sub, start, goal, **kw)
        else:
            path = shortest_path_m(sub, start, goal, optimise=False, **kw)
        if path is not None and len(_boxes_hit(world, path)) == 0:
            if coarse:  # the coarse graph ranks edge sequences too roughly for several candidates to pay
                path = graph_path_m(sub, start, goal, optimise=True, **kw)
            else:  # the sub-world's full graph is cached: the same boxes recur across vehicles and plans
                path = shortest_path_m(sub, start, goal, **kw)
        elapsed = time.perf_counter() - t0
        if path is None:  # a sparse (coarse) graph proves nothing; only the exact graph's "apart" counts
            return GlobalResult(None, False, coarse, rounds, len(included), elapsed)
        new = set(_boxes_hit(world, path).tolist()) - included
        if not new:
            return GlobalResult(path, not coarse, True, rounds, len(included), elapsed)
        included |= new
        too_many = max_boxes is not None and len(included) > max_boxes
        if too_many or rounds >= max_rounds or (time_limit_s is not None and elapsed >= time_limit_s):
            return GlobalResult(None, False, True, rounds, len(included), elapsed)
