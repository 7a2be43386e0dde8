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
(shapely's `buffer` with mitre joins) once per map and clearance, never per query; GEOS first
fills concavities shallower than 1 % of r (its buffer input simplification), which only adds
to the offset, so it stays conservative.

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


def signed_area_m2(ring) -> float:
    """Shoelace area: positive for a counter-clockwise ring (no closing vertex)."""
    xy = np.asarray(ring, dtype=float).reshape(-1, 2)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]) + x[-1] * y[0] - x[0] * y[-1])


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
        if polygon.geom_type != "Polygon":  # never: a positive offset of one valid polygon is one polygon
            raise ValueError(f"the offset of a footprint by {inflate_m} m is a {polygon.geom_type}, not one polygon")
    return shapely.orient_polygons(polygon, exterior_cw=False)


def footprint_covers(outer: Ring, holes: tuple[Ring, ...], inflate_m: float, x_m: float, y_m: float) -> bool:
    """(x, y) lies in the closed footprint grown by `inflate_m` (its boundary counts)."""
    return bool(shapely.intersects_xy(offset_footprint(outer, holes, float(inflate_m)), x_m, y_m))


def ray_exit_m(outer: Ring, holes: tuple[Ring, ...], inflate_m: float, xy_m: tuple[float, float], axis: int,
               sign: float) -> float:
    """The coordinate (x for axis 0, y for 1) where the ray from `xy_m` along +-axis first meets the
    boundary of the footprint grown by `inflate_m`: where a point inside leaves it; the start's own
    coordinate when the ray meets none (the point is outside)."""
    polygon = offset_footprint(outer, holes, float(inflate_m))
    minx, miny, maxx, maxy = polygon.bounds
    reach = 2.0 * max(maxx - minx, maxy - miny) + 1.0
    end = list(xy_m)
    end[axis] += sign * reach
    crossing = shapely.intersection(polygon.boundary, shapely.LineString([xy_m, end]))
    points = shapely.get_coordinates(crossing)
    if len(points) == 0:
        return float(xy_m[axis])
    return float(points[np.argmin(np.abs(points[:, axis] - xy_m[axis])), axis])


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
    rings = polygon_rings(polygon)
    if len(rings) == 1 and _ring_convex([tuple(p) for p in rings[0].tolist()]):
        return [rings[0]]
    corners = shapely.get_coordinates(shapely.constrained_delaunay_triangles(polygon)).reshape(-1, 4, 2)[:, :3]
    cross = _cross(corners[:, 0], corners[:, 1], corners[:, 2])
    corners = np.where((cross < 0)[:, None, None], corners[:, ::-1], corners)[cross != 0]
    return [np.array(ring, dtype=float) for ring in _merge_convex([[tuple(p) for p in t] for t in corners.tolist()])]


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def _turn(o: tuple, a: tuple, b: tuple) -> float:
    """> 0: o -> a -> b turns left."""
    return (a[0] - o[0]) * (b[1] - a[1]) - (a[1] - o[1]) * (b[0] - a[0])


def _ring_convex(ring: list[tuple]) -> bool:
    """No right turn along a counter-clockwise ring (collinear vertices allowed)."""
    n = len(ring)
    return all(_turn(ring[k - 1], ring[k], ring[(k + 1) % n]) >= 0.0 for k in range(n))


def _merge_convex(pieces: list[list[tuple]]) -> list[list[tuple]]:
    """Greedy Hertel–Mehlhorn over counter-clockwise pieces sharing whole edges (equal vertex
    coordinates): merging i (with edge a->b) and j (with b->a) stays convex iff the merged ring
    turns left (or goes straight) at a and at b, the only vertices whose angles change."""
    alive: dict[int, list[tuple]] = dict(enumerate(pieces))
    owner: dict[tuple, int] = {}
    for i, ring in alive.items():
        for k in range(len(ring)):
            owner[(ring[k], ring[(k + 1) % len(ring)])] = i
    for i in range(len(pieces)):
        k = 0
        while i in alive and k < len(alive[i]):
            ring = alive[i]
            n = len(ring)
            a, b = ring[k], ring[(k + 1) % n]
            j = owner.get((b, a))
            if j is None or j == i:
                k += 1
                continue
            other = alive[j]
            m = len(other)
            kb = other.index(b)  # other: ..., b, a, ...
            before_a, after_b = ring[k - 1], ring[(k + 2) % n]
            after_a, before_b = other[(kb + 2) % m], other[kb - 1]
            if _turn(before_a, a, after_a) < 0.0 or _turn(before_b, b, after_b) < 0.0:
                k += 1
                continue
            # ring from b around to a, then the other ring's vertices after a up to before b
            merged = [ring[(k + 1 + s) % n] for s in range(n)] + [other[(kb + 2 + s) % m] for s in range(m - 2)]
            del alive[j]
            alive[i] = merged
            for q in range(len(merged)):
                owner[(merged[q], merged[(q + 1) % len(merged)])] = i
            owner.pop((a, b), None)
            owner.pop((b, a), None)
            k = 0
    return [ring for _, ring in sorted(alive.items())]


def half_planes(vertices: np.ndarray, first: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes of several counter-clockwise convex pieces stored one after another in
    `vertices` (piece i: `sizes[i]` rows from `first[i]`): ((P, 3) rows (nx, ny, c), so that the
    closed piece is {p : nx px + ny py <= c} for each of its rows (outward unit normals, one per
    edge of non-zero length), and how many rows each piece has)."""
    index = np.arange(len(vertices))
    piece = np.repeat(np.arange(len(sizes)), sizes)
    following = np.where(index + 1 == first[piece] + sizes[piece], first[piece], index + 1)
    d = vertices[following] - vertices
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 0.0
    normal = np.column_stack([d[keep, 1], -d[keep, 0]]) / length[keep, None]
    c = np.einsum("ij,ij->i", normal, vertices[keep])
    return np.column_stack([normal, c]), np.bincount(piece[keep], minlength=len(sizes))


def ring_bounds(polygon: Polygon) -> tuple[float, float, float, float]:
    minx, miny, maxx, maxy = polygon.bounds
    return float(minx), float(miny), float(maxx), float(maxy)

