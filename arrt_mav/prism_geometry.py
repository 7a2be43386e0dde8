"""Footprints of vertical prisms: validity, orientation, the clearance offset and convex pieces.

A prism is a simple polygon footprint (outer ring, optional holes; map-frame metres, x east,
y north) between `z_min_m` and `z_max_m`. It is closed, like a box: touching is a collision.

Validity (checked once, when a map is read): every ring has at least 3 distinct vertices,
encloses an area, does not cross or touch itself; every hole lies inside the outer ring and
the rings together form a valid polygon (OGC rules, as shapely / GEOS check them). Orientation
is normalised: the outer ring counter-clockwise, holes clockwise, no closing vertex, so every
later step (offsets, half-planes, edges) can rely on the interior lying to the left of an
outer edge.

Clearance offset, MITRED: an obstacle inflated by r is its footprint with every wall moved
out by r (the walls' lines meet at each corner, as a mitre), and z_min_m - r .. z_max_m + r.
For an axis-aligned rectangle that is exactly the box inflation (the Minkowski sum with the
cube of half-size r, `collision.py`), so a box written as a prism plans the same route. Every
point of a wall is kept exactly r away; at a convex corner of interior angle θ the mitre point
lies r / sin(θ / 2) from the corner (1.41 r at a right angle) — the offset always contains the
rounded one (the Minkowski sum with a disk of radius r), so it is conservative against a
sphere of radius r. A corner sharper than the mitre limit (`MITRE_LIMIT` = 5: interior angle
below 23.1°) is cut square at 5 r from the corner, which still contains the disk about it.
Holes shrink by r (a courtyard narrower than 2 r closes). The offset is computed by GEOS
(shapely's `buffer` with mitre joins) once per map and clearance, never per query.

Convex pieces: the (offset) footprint is cut into convex polygons — a constrained Delaunay
triangulation (holes respected), then triangles merged across their shared diagonals while the
union stays convex (Hertel–Mehlhorn) — whose union is exactly the footprint. Each piece is a
list of half-planes n·(x, y) <= c, one per edge; with the z slab and its bounding box that is
the closed convex set the compiled kernels and FCL test (a box is the case with no side
planes). Checks then need no polygon arithmetic per query.
"""

from __future__ import annotations

import functools

import numpy as np
import shapely
from shapely.geometry import LinearRing, Polygon

MITRE_LIMIT = 5.0
"""A mitred corner reaching further than this many clearances from its corner is cut square there."""

Ring = tuple[tuple[float, float], ...]


def signed_area_m2(ring: Ring | np.ndarray) -> float:
    """Shoelace area: positive for a counter-clockwise ring (no closing vertex)."""
    xy = np.asarray(ring, dtype=float).reshape(-1, 2)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def distinct_ring(points: list[tuple[float, float]]) -> Ring:
    """The ring without repeated consecutive vertices and without a closing copy of the first."""
    out: list[tuple[float, float]] = []
    for p in points:
        if not out or p != out[-1]:
            out.append(p)
    while len(out) > 1 and out[-1] == out[0]:
        out.pop()
    return tuple(out)


def oriented(ring: Ring, counter_clockwise: bool) -> Ring:
    """The ring turning the asked way; a reversed ring keeps its first vertex (so it is idempotent)."""
    if (signed_area_m2(ring) > 0) == counter_clockwise:
        return ring
    return (ring[0],) + tuple(reversed(ring[1:]))


def _ring_problem(ring: Ring) -> str | None:
    if len(ring) < 3:
        return f"needs at least 3 distinct vertices [x, y], got {len(ring)}"
    xy = np.asarray(ring, dtype=float)
    scale = max(1.0, float(np.abs(xy).max()))
    if np.linalg.matrix_rank(xy - xy[0], tol=1e-12 * scale) < 2:
        return "encloses no area (its vertices are collinear); give the footprint's outline"
    linear = LinearRing(ring)
    if not linear.is_simple:
        reason = shapely.is_valid_reason(Polygon(ring))
        where = _reason_point(reason)
        return f"crosses or touches itself{where}; list the outline's vertices in order around it"
    return None


def _reason_point(reason: str) -> str:
    """' near [x, y]' from a GEOS validity reason such as 'Self-intersection[0.5 0.5]', else ''."""
    if "[" in reason and reason.endswith("]"):
        coords = reason[reason.index("[") + 1 : -1].split()
        try:
            return " near [" + ", ".join(f"{float(c):g}" for c in coords[:2]) + "]"
        except ValueError:
            return ""
    return ""


def footprint_problem(outer: Ring, holes: tuple[Ring, ...]) -> tuple[str, str] | None:
    """(field, what to fix) of the first defect of a footprint, or None: `field` is 'polygon' or
    'holes[j]'. Rings must already be `distinct_ring`s."""
    problem = _ring_problem(outer)
    if problem:
        return "polygon", problem
    shell = Polygon(outer)
    for j, hole in enumerate(holes):
        problem = _ring_problem(hole)
        if problem:
            return f"holes[{j}]", problem
        if not shell.contains(Polygon(hole)):
            return f"holes[{j}]", "is not inside the outer ring (polygon); a hole must lie within the footprint"
    if holes:
        whole = Polygon(outer, holes)
        if not whole.is_valid:
            reason = shapely.is_valid_reason(whole)
            return "holes", (f"the holes overlap or touch each other or the outer ring{_reason_point(reason)} "
                             f"({reason.split('[')[0]}); merge or separate them")
    return None


def footprint(outer: Ring, holes: tuple[Ring, ...] = ()) -> Polygon:
    return Polygon(outer, holes)


@functools.lru_cache(maxsize=65536)
def offset_footprint(outer: Ring, holes: tuple[Ring, ...], inflate_m: float) -> Polygon:
    """The footprint grown by `inflate_m` with mitred corners (see the module notes), oriented
    outer counter-clockwise, holes clockwise. `inflate_m` = 0: the footprint itself."""
    polygon = footprint(outer, holes)
    if inflate_m > 0.0:
        polygon = shapely.buffer(polygon, inflate_m, join_style="mitre", mitre_limit=MITRE_LIMIT)
        if polygon.geom_type != "Polygon":  # a positive offset of one valid polygon is one polygon
            polygon = shapely.convex_hull(polygon) if polygon.is_empty else max(polygon.geoms, key=lambda g: g.area)
    return shapely.orient_polygons(polygon, exterior_cw=False)


def footprint_covers(outer: Ring, holes: tuple[Ring, ...], inflate_m: float, x_m: float, y_m: float) -> bool:
    """(x, y) lies in the closed footprint grown by `inflate_m` (its boundary counts)."""
    return bool(shapely.intersects_xy(offset_footprint(outer, holes, float(inflate_m)), x_m, y_m))


def polygon_rings(polygon: Polygon) -> list[np.ndarray]:
    """Every ring of a polygon as (k, 2) without the closing vertex: outer first (counter-clockwise),
    then holes (clockwise), so the interior is to the left of every directed edge."""
    rings = [polygon.exterior] + list(polygon.interiors)
    return [np.asarray(r.coords, dtype=float)[:-1] for r in rings]


# ----------------------------------------------------------------------------- convex pieces


def convex_pieces(polygon: Polygon) -> list[np.ndarray]:
    """Convex polygons (k, 2), counter-clockwise, whose union is exactly `polygon`.

    A constrained Delaunay triangulation, then Hertel–Mehlhorn: a diagonal shared by two pieces
    is removed when the merged piece stays convex (at most 4x the minimum number of pieces)."""
    if _is_convex(polygon):
        ring = polygon_rings(polygon)[0]
        return [ring]
    triangles = [np.asarray(t.exterior.coords, dtype=float)[:-1] for t in shapely.constrained_delaunay_triangles(polygon).geoms]
    pieces = [_ccw_points(t) for t in triangles if abs(signed_area_m2(t)) > 0.0]
    return _merge_convex(pieces)


def _is_convex(polygon: Polygon) -> bool:
    if len(polygon.interiors):
        return False
    ring = polygon_rings(polygon)[0]
    return _ring_convex(ring)


def _ring_convex(ring: np.ndarray) -> bool:
    """No right turn along a counter-clockwise ring (collinear vertices allowed)."""
    d = np.roll(ring, -1, axis=0) - ring
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    return bool(np.all(cross >= 0.0))


def _ccw_points(points: np.ndarray) -> np.ndarray:
    return points if signed_area_m2(points) > 0 else points[::-1].copy()


def _merge_convex(pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Greedy Hertel–Mehlhorn over pieces that share whole edges (vertex coordinates exactly equal)."""
    alive = {i: [tuple(p) for p in piece.tolist()] for i, piece in enumerate(pieces)}
    changed = True
    while changed:
        changed = False
        owner: dict[tuple, int] = {}
        for i, ring in alive.items():
            for k in range(len(ring)):
                owner[(ring[k], ring[(k + 1) % len(ring)])] = i
        for i in sorted(alive):
            if i not in alive:
                continue
            ring = alive[i]
            for k in range(len(ring)):
                a, b = ring[k], ring[(k + 1) % len(ring)]
                j = owner.get((b, a))
                if j is None or j == i or j not in alive:
                    continue
                merged = _join(ring, alive[j], a, b)
                if merged is not None and _ring_convex(np.array(merged)):
                    alive[i] = merged
                    del alive[j]
                    for kk in range(len(merged)):
                        owner[(merged[kk], merged[(kk + 1) % len(merged)])] = i
                    changed = True
                    break
    return [np.array(ring, dtype=float) for _, ring in sorted(alive.items())]


def _join(ring_i: list, ring_j: list, a: tuple, b: tuple) -> list | None:
    """The ring of two counter-clockwise rings sharing the edge a->b (in ring_i) and b->a (in ring_j)."""
    ka = ring_i.index(a)
    kb = ring_j.index(b)
    n_i, n_j = len(ring_i), len(ring_j)
    # ring_i from b around to a, then ring_j from a (after b->a) around to b, without repeating a, b
    out = [ring_i[(ka + 1 + s) % n_i] for s in range(n_i)]  # starts at b, ends at a
    rest = [ring_j[(kb + 2 + s) % n_j] for s in range(n_j - 2)]  # after a, up to before b
    merged = out + rest
    return merged if len(set(merged)) == len(merged) else None


def half_planes(piece: np.ndarray) -> np.ndarray:
    """(k, 3) rows (nx, ny, c): the closed piece is {p : nx px + ny py <= c} for every row, one per
    edge of the counter-clockwise piece (outward unit normals)."""
    d = np.roll(piece, -1, axis=0) - piece
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 0.0
    normal = np.column_stack([d[keep, 1], -d[keep, 0]]) / length[keep, None]
    c = np.einsum("ij,ij->i", normal, piece[keep])
    return np.column_stack([normal, c])


def ring_bounds(polygon: Polygon) -> tuple[float, float, float, float]:
    minx, miny, maxx, maxy = polygon.bounds
    return float(minx), float(miny), float(maxx), float(maxy)

