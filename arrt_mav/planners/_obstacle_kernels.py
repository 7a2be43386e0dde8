"""Compiled (numba) kernels behind obstacle_management.py: the hot loop of every planner.

They implement exactly the semantics documented there and in collision.py (closed boxes, the
same slab arithmetic as `segments_hit_boxes`), one scalar leg at a time, which numpy cannot do
without ~50 us of call overhead per tiny array operation.

Every box query goes through the broad phase (`arrt_mav.broad_phase`): g is the `BoxGrid` of
the planning boxes (lo, hi, centres and bounding radii inside); blo, bhi (3,) the map bounds.

The grid's items are convex pieces (a box, or a prism's piece with half-spaces (nx, ny, nz, c));
numba keys this module's disk cache on this file only, so an edit of broad_phase.py must come with
an edit here (or a deleted __pycache__), else a stale kernel reads the new arrays the old way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arrt_mav.broad_phase import first_blocking_box, point_box, seg_free

MAX_DETOURS_PER_LEG = 12
MAX_RELOCATIONS = 4
# Each detour replaces one leg by at most three, so the points of one mended leg are bounded.
LEG_CAPACITY = 2 * MAX_DETOURS_PER_LEG + 2
BIG = 1e12


@njit(cache=True)
def detour_corners(box, a, b, g, blo, bhi, margin):
    """Pushed-out corners of `box` for the leg a-b, inside the map and outside every box.

    Returns (corners (8, 3), count). An axis with no corner inside the map keeps the leg's
    mid coordinate (the detour goes around in the other axes)."""
    options = np.empty((3, 2))
    n_options = np.zeros(3, dtype=np.int64)
    for axis in range(3):
        for value in (g.lo[box, axis] - margin, g.hi[box, axis] + margin):
            if blo[axis] <= value <= bhi[axis]:
                options[axis, n_options[axis]] = value
                n_options[axis] += 1
        if n_options[axis] == 0:
            mid = 0.5 * (a[axis] + b[axis])
            options[axis, 0] = min(max(mid, blo[axis]), bhi[axis])
            n_options[axis] = 1
    corners = np.empty((8, 3))
    count = 0
    point = np.empty(3)
    for i in range(n_options[0]):
        for j in range(n_options[1]):
            for k in range(n_options[2]):
                point[0] = options[0, i]
                point[1] = options[1, j]
                point[2] = options[2, k]
                if point_box(point, g) < 0:
                    corners[count] = point
                    count += 1
    return corners, count


@njit(cache=True)
def _distance(a, b) -> float:
    return np.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


@njit(cache=True)
def corner_route(box, p, q, g, blo, bhi, margin):
    """Algorithm 2, line 3: the nearest corner to the current station (one in sight of it if
    any), then, unless the next station is in sight, the adjacent corner that brings it closest.

    Returns (points (2, 3), count); count 0 = no corner available."""
    corners, n = detour_corners(box, p, q, g, blo, bhi, margin)
    route = np.empty((2, 3))
    if n == 0:
        return route, 0
    first = -1
    first_score = np.inf
    for i in range(n):
        score = _distance(p, corners[i])
        if not seg_free(p, corners[i], g):
            score += BIG
        if score < first_score:
            first_score = score
            first = i
    route[0] = corners[first]
    if seg_free(corners[first], q, g):
        return route, 1
    second = -1
    second_score = np.inf
    for i in range(n):
        differing = 0
        for axis in range(3):
            if abs(corners[i, axis] - corners[first, axis]) > 1e-12:
                differing += 1
        if differing != 1:
            continue
        score = _distance(corners[first], corners[i]) + _distance(corners[i], q)
        if not seg_free(corners[i], q, g):
            score += BIG
        if score < second_score:
            second_score = score
            second = i
    if second < 0:
        return route, 1
    route[1] = corners[second]
    return route, 2


@njit(cache=True)
def detour_leg(a, b, g, blo, bhi, margin):
    """Points strictly between a and b that make the leg collision-free.

    Returns (points (LEG_CAPACITY, 3), count); count -1 = could not be cleared within
    MAX_DETOURS_PER_LEG corner detours. Depth-first: mend the first blocked leg from a, then
    re-check its parts in order."""
    out = np.empty((LEG_CAPACITY + 1, 3))
    n_out = 0
    stack = np.empty((2 * LEG_CAPACITY + 4, 2, 3))
    top = 0
    stack[0, 0] = a
    stack[0, 1] = b
    top = 1
    detours = 0
    while top > 0:
        top -= 1
        p = stack[top, 0].copy()
        q = stack[top, 1].copy()
        box = first_blocking_box(p, q, g)
        if box < 0:
            out[n_out] = q
            n_out += 1
            continue
        detours += 1
        if detours > MAX_DETOURS_PER_LEG:
            return out, -1
        route, n_route = corner_route(box, p, q, g, blo, bhi, margin)
        if n_route == 0:
            return out, -1
        # chain p, route..., q pushed in reverse so it is processed from p.
        last = q
        for i in range(n_route - 1, -1, -1):
            stack[top, 0] = route[i]
            stack[top, 1] = last
            top += 1
            last = route[i]
        stack[top, 0] = p
        stack[top, 1] = last
        top += 1
    return out, n_out - 1  # the last point is b itself


@njit(cache=True)
def relocate_point(point, g, blo, bhi, margin):
    """Algorithm 1 in place for one point (3,): inside a box it moves to the nearest pushed-out corner."""
    for _ in range(MAX_RELOCATIONS):
        box = point_box(point, g)
        if box < 0:
            break
        corners, n = detour_corners(box, point, point, g, blo, bhi, margin)
        if n == 0:
            break
        best = 0
        best_distance = np.inf
        for i in range(n):
            distance = _distance(point, corners[i])
            if distance < best_distance:
                best_distance = distance
                best = i
        point[:] = corners[best]


@njit(cache=True)
def relocate(points, g, blo, bhi, margin):
    """Algorithm 1 in place on every row of points (n, 3)."""
    for row in range(points.shape[0]):
        relocate_point(points[row], g, blo, bhi, margin)


@njit(cache=True)
def mend_paths(stations, g, blo, bhi, margin):
    """Detour every blocked leg of every path (n, k, 3).

    Returns (points (n, capacity, 3), counts (n,), costs (n,)); an unmendable path has count 0
    and cost inf."""
    n, k, _ = stations.shape
    capacity = k + (k - 1) * LEG_CAPACITY
    points = np.empty((n, capacity, 3))
    counts = np.zeros(n, dtype=np.int64)
    costs = np.full(n, np.inf)
    for wolf in range(n):
        points[wolf, 0] = stations[wolf, 0]
        m = 1
        ok = True
        for leg in range(k - 1):
            p = stations[wolf, leg]
            q = stations[wolf, leg + 1]
            if not seg_free(p, q, g):
                via, n_via = detour_leg(p, q, g, blo, bhi, margin)
                if n_via < 0:
                    ok = False
                    break
                for i in range(n_via):
                    points[wolf, m] = via[i]
                    m += 1
            points[wolf, m] = q
            m += 1
        if ok:
            counts[wolf] = m
            cost = 0.0
            for i in range(m - 1):
                cost += _distance(points[wolf, i], points[wolf, i + 1])
            costs[wolf] = cost
    return points, counts, costs


@njit(cache=True)
def grow_stations(start, goal, steps, azimuth_noise, elevation_noise, keep_height, g, blo, bhi, margin):
    """Adapted-RRT station growth (Eqs. 21-24 with Algorithm 1) for a pack of wolves.

    steps (n, dim) step lengths; azimuth_noise, elevation_noise (n, dim) angle offsets in
    radians; keep_height = Eq. 24 literally (no elevation). Each station heads for the goal,
    never steps past it, is clamped to the map and relocated out of any box. Returns the
    stations (n, dim + 2, 3): S, s1..s_dim, D."""
    n, dim = steps.shape
    out = np.empty((n, dim + 2, 3))
    for wolf in range(n):
        out[wolf, 0] = start
        current = start.copy()
        for k in range(dim):
            dx = goal[0] - current[0]
            dy = goal[1] - current[1]
            dz = goal[2] - current[2]
            horizontal = np.sqrt(dx * dx + dy * dy)
            remaining = np.sqrt(dx * dx + dy * dy + dz * dz)
            azimuth = np.arctan2(dy, dx) + azimuth_noise[wolf, k]
            elevation = 0.0 if keep_height else np.arctan2(dz, horizontal) + elevation_noise[wolf, k]
            step = min(steps[wolf, k], remaining)
            current[0] = current[0] + step * np.cos(elevation) * np.cos(azimuth)
            current[1] = current[1] + step * np.cos(elevation) * np.sin(azimuth)
            current[2] = current[2] + step * np.sin(elevation)
            for axis in range(3):
                current[axis] = min(max(current[axis], blo[axis]), bhi[axis])
            relocate_point(current, g, blo, bhi, margin)
            out[wolf, k + 1] = current
        out[wolf, dim + 1] = goal
    return out
