"""The one collision-checking seam of the planners: built once per world, handed to every planner
and to `refine`.

`world_checker(world)` bundles what a planner asks of a map:

- `bounds_lo_m`, `bounds_hi_m`: the map bounds;
- `planning`: the exact closed tests (`collision.GridChecker`: broad phase + slab narrow
  phase, plus the half-plane clip of prisms' convex pieces) against the *planning boxes* and
  *planning prisms* (their footprint's mitred offset) — each inflated by the clearance plus
  `EPS_MARGIN_M`, boxes whose union is a box merged, sub-offset gaps to the bounds
  closed (`edge_geometry.compute_planning_boxes`). Every leg a planner returns is free for these boxes, so it keeps
  more than EPS_MARGIN_M (1e-6 m) outside every clearance box, and an independent exact
  check (FCL, numpy slabs, a distance computation) never calls it touching (DESIGN.md §2);
- `exact`: the same tests against the clearance boxes themselves (the contract's reference);
- `edges`: the offset box edges that `refine` and the visibility planner bend on;
- `final_check(path)`: bounds, numpy slabs and FCL on the clearance boxes inflated by half the
  margin, which a path that honours the contract always passes.

It is cached per world object (`collision.cached_per_world`): building the grid, the edges
and FCL's tree is per map, not per vehicle.

The interface a planner codes against is `ValidityChecker` (below): `is_valid`, `check_motion`,
their batch forms and `distances_m`, with `grid` for the compiled kernels. Boxes and prisms
reach it the same way, as convex pieces (`obstacle_pieces.py`).
"""

from __future__ import annotations

from functools import cached_property
from typing import Protocol

import numpy as np

from arrt_mav.broad_phase import BoxGrid
from arrt_mav.collision import GridChecker, cached_per_world, numpy_checker, path_collision_free
from arrt_mav.planners.edge_geometry import EdgeSet, build_box_edges, compute_planning_boxes, compute_planning_pieces
from arrt_mav.planners.offsets import EPS_MARGIN_M
from arrt_mav.world import World


class WorldChecker:
    """Bounds, planning boxes with their broad phase, exact narrow phase and final check."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.bounds_lo_m = np.asarray(world.bounds_min_m, dtype=float)
        self.bounds_hi_m = np.asarray(world.bounds_max_m, dtype=float)
        if world.prisms:
            self.planning = GridChecker.of_pieces(compute_planning_pieces(world), world)
        else:  # boxes only: the same grid as before prisms existed
            self.planning = GridChecker(*compute_planning_boxes(world), self.bounds_lo_m, self.bounds_hi_m)

    @cached_property
    def per_world_box(self) -> GridChecker:
        """The planning boxes unmerged (and the prisms' pieces): item m's obstacle is `owner[m]` in
        `World.obstacles`, box m is the world's box m (for code that names obstacles)."""
        if self.world.prisms:
            return GridChecker.of_pieces(compute_planning_pieces(self.world, merge=False), self.world)
        return GridChecker(*compute_planning_boxes(self.world, merge=False), self.bounds_lo_m, self.bounds_hi_m)

    @cached_property
    def exact(self) -> GridChecker:
        """Closed tests against the clearance boxes (no margin)."""
        return GridChecker.of_world(self.world)

    @cached_property
    def edges(self) -> EdgeSet:
        """The offset edges of the planning boxes (`edge_geometry.EdgeSet`)."""
        return build_box_edges(self.world, self.planning)

    def in_bounds(self, path_m: np.ndarray) -> bool:
        """Every point inside the bounds (with `World.in_bounds`' 1e-9 m tolerance)."""
        path = np.asarray(path_m, dtype=float).reshape(-1, 3)
        return bool(np.all((path >= self.bounds_lo_m - 1e-9) & (path <= self.bounds_hi_m + 1e-9)))

    def endpoint_problem(self, start_m: np.ndarray, goal_m: np.ndarray) -> str | None:
        """Why a start / goal pair cannot be planned at all, or None."""
        for label, point in (("start", start_m), ("goal", goal_m)):
            if not self.world.in_bounds(point):
                return f"{label} outside the map"
            if not self.exact.point_free(point):
                return f"{label} inside an obstacle"
            if not self.planning.point_free(point):
                return f"{label} within {EPS_MARGIN_M:g} m of an obstacle"
        return None

    def final_check(self, path_m: np.ndarray) -> bool:
        """Both independent checkers (numpy slabs over every box, FCL) and the bounds, on the
        clearance boxes inflated by half the margin."""
        return path_collision_free(self.world, path_m, clearance_m=self.world.clearance_m + EPS_MARGIN_M / 2)

    # --------------------------------------------------- the ValidityChecker interface

    @property
    def grid(self) -> BoxGrid:
        """The compiled kernels' view of the planning obstacles: convex pieces in the broad phase."""
        return self.planning.grid

    def is_valid(self, point_m: np.ndarray) -> bool:
        return self.in_bounds(point_m) and self.planning.point_free(point_m)

    def are_valid(self, points_m: np.ndarray) -> np.ndarray:
        points = np.asarray(points_m, dtype=float).reshape(-1, 3)
        inside = np.all((points >= self.bounds_lo_m - 1e-9) & (points <= self.bounds_hi_m + 1e-9), axis=1)
        return inside & self.planning.points_free(points)

    def check_motion(self, a_m: np.ndarray, b_m: np.ndarray) -> bool:
        return bool(self.check_motions(np.reshape(a_m, (1, 3)), np.reshape(b_m, (1, 3)))[0])

    def check_motions(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """The bounds are a box: a segment between two points inside lies inside."""
        a = np.asarray(a_m, dtype=float).reshape(-1, 3)
        b = np.asarray(b_m, dtype=float).reshape(-1, 3)
        ok = self.are_valid(a) & self.are_valid(b)
        if ok.any():
            ok[ok] = self.planning.segments_free(a[ok], b[ok])
        return ok

    def distances_m(self, points_m: np.ndarray) -> np.ndarray:
        """Exact distance to the nearest clearance obstacle (`collision.NumpyChecker.distances_m`):
        what the ε margin and the clearance are measured against."""
        return numpy_checker(self.world).distances_m(points_m)


class ValidityChecker(Protocol):
    """What a planner may ask of a map: OMPL's state validity checker and motion validator in one,
    for single points and segments and batches of them, plus the distance to the nearest obstacle.
    `WorldChecker` is the implementation; the compiled kernels reach the same planning obstacles
    through `grid` (`broad_phase.BoxGrid`: every obstacle as closed convex pieces, a box being the
    case of its six slab planes). A new obstacle shape plugs in as convex pieces
    (`obstacle_pieces.py`) and edges to bend on (`edge_geometry`), not in any planner.

    - `is_valid(p)`: p inside the bounds and outside every planning obstacle (clearance + ε, closed);
    - `check_motion(a, b)`: both ends valid and the segment a-b touches no planning obstacle;
    - `are_valid(points)`, `check_motions(a, b)`: the same for (N, 3) rows, bool (N,);
    - `distances_m(points)`: Euclidean distance to the nearest clearance obstacle (no ε), 0 inside."""

    @property
    def grid(self) -> BoxGrid: ...

    def is_valid(self, point_m: np.ndarray) -> bool: ...

    def are_valid(self, points_m: np.ndarray) -> np.ndarray: ...

    def check_motion(self, a_m: np.ndarray, b_m: np.ndarray) -> bool: ...

    def check_motions(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray: ...

    def distances_m(self, points_m: np.ndarray) -> np.ndarray: ...


@cached_per_world
def world_checker(world: World) -> WorldChecker:
    """The checker of a world, built once per world object."""
    return WorldChecker(world)


def planning_box_arrays(world: World) -> tuple[np.ndarray, np.ndarray]:
    """The boxes every planner plans against: (lo, hi), each (n, 3); built once per world
    (`world_checker`), see `edge_geometry.compute_planning_boxes`."""
    planning = world_checker(world).planning
    return planning.lo_m, planning.hi_m


def box_edges(world: World) -> EdgeSet:
    """The offset edges of every planning box of `world`, built once per world."""
    return world_checker(world).edges


def slab_checker(world: World) -> GridChecker:
    """The exact checker of a world's planning boxes (`collision.GridChecker`), one per world."""
    return world_checker(world).planning


def exact_checker(world: World) -> GridChecker:
    """The exact checker of a world's clearance boxes (`collision.GridChecker`), one per world."""
    return world_checker(world).exact


class EdgeChecker:
    """Counted point / segment checks on a world's planning boxes, for the planners that check
    one edge at a time from Python (the greedy RRT, the OMPL peers' motion validator)."""

    def __init__(self, world_or_checker: World | WorldChecker) -> None:
        self.world_checker = world_or_checker if isinstance(world_or_checker, WorldChecker) else world_checker(world_or_checker)
        self.planning = self.world_checker.planning
        self.lo_m, self.hi_m = self.planning.lo_m, self.planning.hi_m
        self.checks = 0

    def point_free(self, point_m: np.ndarray) -> bool:
        return self.planning.point_free(point_m)

    def free(self, a_m: np.ndarray, b_m: np.ndarray) -> bool:
        self.checks += 1
        return self.planning.segment_free(a_m, b_m)

    def free_many(self, starts_m: np.ndarray, ends_m: np.ndarray) -> np.ndarray:
        """bool (k,) for the segments starts[i]-ends[i]; either side may be one point (3,)."""
        k = len(starts_m) if starts_m.ndim == 2 else len(ends_m)
        a = starts_m if starts_m.ndim == 2 else np.broadcast_to(starts_m, (k, 3))
        b = ends_m if ends_m.ndim == 2 else np.broadcast_to(ends_m, (k, 3))
        self.checks += k
        return self.planning.segments_free(a, b)

    def first_free(self, starts_m: np.ndarray, end_m: np.ndarray) -> int:
        """Index of the first free segment starts[i]-end in order, -1 if none. Checked in
        growing chunks (1, 4, 16, ...): the first is usually free, and a blocked first rarely
        means all are blocked."""
        lo, size = 0, 1
        while lo < len(starts_m):
            chunk = starts_m[lo : lo + size]
            free = self.free_many(chunk, end_m)
            if free.any():
                return lo + int(np.argmax(free))
            lo, size = lo + size, size * 4
        return -1
