"""Obstacle management of the paper's §3.3: station relocation (Algorithm 1) and corner detours
(Algorithm 2), in true 3D and exact (DESIGN.md §4 decision 9).

Detour points are box corners pushed out by the clearance plus `DETOUR_MARGIN_M`, so a leg to
a corner passes the closed box without touching it. Along an axis where a box spans the whole
map (a pillar from ground to ceiling, a wall) there is no corner inside the map; the detour then
keeps the mid coordinate of the leg it mends, i.e. it goes around in the other axes.

Algorithm 2, per blocked leg: sort the boxes it hits by proximity to the current station (a
bounding-sphere screen, Heron's h against R, then the exact slab test); go to the nearest corner
of the nearest box (one in sight if any), then, if the next station is not yet in sight, to the
adjacent corner that brings it closest; re-check every new leg the same way, at most
`_obstacle_kernels.MAX_DETOURS_PER_LEG` detours. The loops are compiled (`_obstacle_kernels.py`).
"""

from __future__ import annotations

import numpy as np

from arrt_mav.planners import _obstacle_kernels as kernels
from arrt_mav.planners.checker import WorldChecker, world_checker
from arrt_mav.world import World

DETOUR_MARGIN_M = 0.01


class ObstacleManager:
    """Algorithms 1 and 2 for one world, against its planning boxes (`checker.WorldChecker`:
    clearance plus the 1e-6 m margin, through the broad phase)."""

    def __init__(self, world: World, checker: WorldChecker | None = None) -> None:
        self.world = world
        self.checker = world_checker(world) if checker is None else checker
        self.grid = self.checker.planning.grid
        self.lo_m, self.hi_m = self.grid.lo, self.grid.hi
        self.bounds_lo_m = self.checker.bounds_lo_m
        self.bounds_hi_m = self.checker.bounds_hi_m

    def relocate_stations(self, stations_m: np.ndarray) -> np.ndarray:
        """Algorithm 1: every station inside a box moves to the nearest detour corner of that box.

        stations (..., 3); returns a new array. A station no corner frees stays put (its legs
        then collide and the path is infeasible)."""
        points = np.array(stations_m, dtype=float).reshape(-1, 3)
        kernels.relocate(points, self.grid, self.bounds_lo_m, self.bounds_hi_m, DETOUR_MARGIN_M)
        return points.reshape(np.shape(stations_m))

    def mend_paths(self, stations_m: np.ndarray) -> tuple[list[np.ndarray | None], np.ndarray]:
        """Algorithm 2 on a batch of paths (n, k, 3): the mended paths (None = infeasible), costs."""
        points, counts, costs = kernels.mend_paths(np.ascontiguousarray(stations_m, dtype=float), *self._kernel_world())
        return [points[i, :c].copy() if c else None for i, c in enumerate(counts)], costs

    def detour_path(self, path_m: np.ndarray) -> np.ndarray | None:
        """Algorithm 2 on every leg of one path; the mended path, or None."""
        paths, _ = self.mend_paths(np.asarray(path_m, dtype=float)[None])
        return paths[0]

    def grow_stations(self, start_m: np.ndarray, goal_m: np.ndarray, steps_m: np.ndarray, azimuth_noise: np.ndarray,
                      elevation_noise: np.ndarray, keep_height: bool) -> np.ndarray:
        """Adapted-RRT station growth (`_obstacle_kernels.grow_stations`) in this world."""
        return kernels.grow_stations(
            np.ascontiguousarray(start_m, dtype=float), np.ascontiguousarray(goal_m, dtype=float),
            np.ascontiguousarray(steps_m, dtype=float), azimuth_noise, elevation_noise, keep_height, *self._kernel_world())

    def _kernel_world(self) -> tuple:
        return (self.grid, self.bounds_lo_m, self.bounds_hi_m, DETOUR_MARGIN_M)
