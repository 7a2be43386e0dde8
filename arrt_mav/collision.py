"""Collision checking among boxes and vertical prisms: python-fcl for exact checks, numpy slabs
(and shapely's GEOS predicates for prisms) for bulk.

Clearance semantics: the vehicle is a point that must stay outside every box inflated by
`clearance_m` on each side (a Minkowski sum with a cube of half-size r). This is conservative
against a sphere of radius r and keeps both checkers exact and in agreement; the exact shortest
path then runs along edges of the inflated boxes.

FCL usage follows what we measured with python-fcl 0.7 (DESIGN.md §5): a segment is a
zero-width oriented `Box(L, 0, 0)` collided against a `DynamicAABBTreeCollisionManager` of
the (inflated) obstacles with a first-hit callback, long edges split into ~10 m pieces, and a
fresh `CollisionResult` each time. `fcl.distance` on boxes, `continuousCollide` and r = 0
capsules are not used: they are inexact.

Boxes are closed: a segment that touches a face, edge or corner collides, and a zero-thickness
plate blocks.

Prisms (`world.Prism`) inflate by a mitred offset of their footprint and by r below and above
(`prism_geometry.py`; for an axis-aligned rectangle exactly the box inflation). The three
checkers reach them three ways, so they stay independent: `NumpyChecker` clips each segment to
the prism's inflated z slab and asks GEOS whether the remaining 2D segment meets the inflated
footprint polygon itself (no decomposition involved); `FclChecker` collides against one
`fcl.Convex` per convex piece of that footprint; `GridChecker` runs the compiled slab and
half-plane clip over the same pieces (`obstacle_pieces.py`).

`GridChecker` answers the same closed tests through the broad phase (`broad_phase.py`): what
the planners and `refine` use. `path_collision_free`, the final word on a path, stays
independent of it: numpy slabs over every box (in chunks, so memory stays bounded) and FCL's
own AABB tree, both cached per world.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import TypeVar

import fcl
import numpy as np
import shapely

from arrt_mav import broad_phase
from arrt_mav.obstacle_pieces import ConvexPieces, convex_pieces_of, prism_piece_arrays
from arrt_mav.prism_geometry import offset_footprint
from arrt_mav.world import World

FCL_PIECE_LENGTH_M = 10.0
SLAB_CHUNK_ELEMENTS = 1_000_000  # segments x boxes per vectorised slab test (bounds its memory)

T = TypeVar("T")


def cached_per_world(build: Callable[..., T]) -> Callable[..., T]:
    """`build(world, *args)` computed once per world object and arguments.

    Keyed by identity, not by value: hashing a frozen World hashes every box (O(n) per call,
    milliseconds at 10,000 boxes). An entry goes when its world is garbage-collected."""
    cache: dict[tuple, T] = {}

    def get(world: World, *args: object) -> T:
        key = (id(world), *args)
        if key not in cache:
            cache[key] = build(world, *args)
            weakref.finalize(world, cache.pop, key, None)
        return cache[key]

    get.cache_clear = cache.clear  # type: ignore[attr-defined]
    get.__doc__ = build.__doc__
    get.__name__ = build.__name__
    return get


# ------------------------------------------------------------------- exact numpy slab test


def segments_hit_boxes(a_m: np.ndarray, b_m: np.ndarray, lo_m: np.ndarray, hi_m: np.ndarray) -> np.ndarray:
    """Exact closed segment-vs-AABB test, vectorised: a, b (N, 3); lo, hi (M, 3) -> bool (N, M).

    Liang-Barsky slabs: the segment a + t (b - a), t in [0, 1], meets the closed box iff the
    parameter intervals of the three slabs overlap inside [0, 1]. An axis the segment does not
    move along needs its coordinate inside that slab. Arrays are laid out coordinate first,
    (3, N, M), so the reductions run over the long axes (several times faster on small batches).
    """
    lo_t, hi_t = _coordinate_first(lo_m)[:, None, :], _coordinate_first(hi_m)[:, None, :]
    return _slab_hits(_coordinate_first(a_m)[:, :, None], _coordinate_first(b_m)[:, :, None], lo_t, hi_t)


def _coordinate_first(points_m: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 3).T)


def _slab_hits(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The slab test on coordinate-first arrays: a, b (3, N, 1); lo, hi (3, 1, M) -> (N, M)."""
    d = b - a
    moving = d != 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1 = (lo - a) / d
        t2 = (hi - a) / d
    t_in = np.maximum(np.where(moving, np.minimum(t1, t2), -np.inf).max(axis=0), 0.0)
    t_out = np.minimum(np.where(moving, np.maximum(t1, t2), np.inf).min(axis=0), 1.0)
    still_inside = (moving | ((a >= lo) & (a <= hi))).all(axis=0)
    return still_inside & (t_in <= t_out)


def points_in_boxes(points_m: np.ndarray, lo_m: np.ndarray, hi_m: np.ndarray) -> np.ndarray:
    """Closed point-in-box test: points (N, 3) -> bool (N, M)."""
    p = np.asarray(points_m, dtype=float)[:, None, :]
    return np.all((p >= lo_m[None]) & (p <= hi_m[None]), axis=2)


class _PrismFootprints:
    """The world's prisms inflated by r: footprint polygons (GEOS-prepared), z slabs, bounding boxes."""

    def __init__(self, world: World, inflate_m: float) -> None:
        self.polygons = [offset_footprint(p.polygon_m, p.holes_m, inflate_m) for p in world.prisms]
        for polygon in self.polygons:
            shapely.prepare(polygon)
        self.z0 = np.array([p.z_min_m - inflate_m for p in world.prisms])
        self.z1 = np.array([p.z_max_m + inflate_m for p in world.prisms])
        bounds = np.array([polygon.bounds for polygon in self.polygons]).reshape(-1, 4)
        self.lo = np.column_stack([bounds[:, 0], bounds[:, 1], self.z0])
        self.hi = np.column_stack([bounds[:, 2], bounds[:, 3], self.z1])

    def hits(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """bool (N, K): segment n meets the closed inflated prism k. The segment is clipped to the
        prism's z slab (a parameter interval, exactly as the box slabs), and GEOS decides whether the
        clipped segment's 2D shadow meets the footprint polygon (boundary included)."""
        out = np.zeros((len(a), len(self.polygons)), dtype=bool)
        seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
        d = b - a
        for k in self._near(seg_lo, seg_hi):
            polygon = self.polygons[k]
            near = np.flatnonzero(np.all((seg_lo <= self.hi[k]) & (seg_hi >= self.lo[k]), axis=1))
            az, dz = a[near, 2], d[near, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (self.z0[k] - az) / dz, (self.z1[k] - az) / dz
            flat = dz == 0.0
            t_in = np.where(flat, 0.0, np.maximum(np.minimum(t1, t2), 0.0))
            t_out = np.where(flat, np.where((az >= self.z0[k]) & (az <= self.z1[k]), 1.0, -1.0),
                             np.minimum(np.maximum(t1, t2), 1.0))
            keep = t_in <= t_out
            near, t_in, t_out = near[keep], t_in[keep], t_out[keep]
            p = a[near, :2] + t_in[:, None] * d[near, :2]
            q = a[near, :2] + t_out[:, None] * d[near, :2]
            moving = np.any(p != q, axis=1)
            hit = np.zeros(len(near), dtype=bool)
            if moving.any():
                lines = shapely.linestrings(np.stack([p[moving], q[moving]], axis=1))
                hit[moving] = shapely.intersects(polygon, lines)
            if (~moving).any():
                hit[~moving] = shapely.intersects_xy(polygon, p[~moving, 0], p[~moving, 1])
            out[near[hit], k] = True
        return out

    def distances_m(self, points: np.ndarray) -> np.ndarray:
        """(N, K): the Euclidean distance from point n to the inflated prism k (0 inside). A prism is
        a footprint times a height interval, so the squared distance is the sum of the footprint's
        (GEOS, 2D) and the interval's."""
        out = np.empty((len(points), len(self.polygons)))
        for k, polygon in enumerate(self.polygons):
            across = shapely.distance(polygon, shapely.points(points[:, :2]))
            below_above = np.maximum(np.maximum(self.z0[k] - points[:, 2], points[:, 2] - self.z1[k]), 0.0)
            out[:, k] = np.hypot(across, below_above)
        return out

    def points_inside(self, points: np.ndarray) -> np.ndarray:
        """bool (N, K): point n lies in the closed inflated prism k."""
        out = np.zeros((len(points), len(self.polygons)), dtype=bool)
        for k in self._near(points, points):
            near = np.flatnonzero(np.all((points >= self.lo[k]) & (points <= self.hi[k]), axis=1))
            out[near, k] = shapely.intersects_xy(self.polygons[k], points[near, 0], points[near, 1])
        return out

    def _near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The prisms whose bounding box meets at least one of the boxes lo/hi (N, 3), in chunks of
        rows so memory stays bounded on maps of thousands of prisms."""
        found = np.zeros(len(self.polygons), dtype=bool)
        rows = max(1, SLAB_CHUNK_ELEMENTS // max(len(self.polygons), 1))
        for start in range(0, len(lo), rows):
            l, h = lo[start : start + rows, None, :], hi[start : start + rows, None, :]
            found |= np.all((l <= self.hi[None]) & (h >= self.lo[None]), axis=2).any(axis=0)
        return np.flatnonzero(found)


class NumpyChecker:
    """Exact bulk checks with numpy slabs (and GEOS for prisms); fastest against the few boxes of a
    mission map. `hits` columns follow `World.obstacles`: boxes, then prisms."""

    def __init__(self, world: World, clearance_m: float | None = None) -> None:
        self.world = world
        self.clearance_m = world.clearance_m if clearance_m is None else float(clearance_m)
        self._set_boxes(*world.box_arrays(self.clearance_m))
        self._prisms = _PrismFootprints(world, self.clearance_m) if world.prisms else None

    @classmethod
    def from_box_arrays(cls, lo_m: np.ndarray, hi_m: np.ndarray) -> "NumpyChecker":
        """A checker of the given (already inflated) boxes, lo/hi (M, 3)."""
        checker = cls.__new__(cls)
        checker.world = None
        checker.clearance_m = 0.0
        checker._set_boxes(lo_m, hi_m)
        checker._prisms = None
        return checker

    def _set_boxes(self, lo_m: np.ndarray, hi_m: np.ndarray) -> None:
        self.lo_m = np.asarray(lo_m, dtype=float).reshape(-1, 3)
        self.hi_m = np.asarray(hi_m, dtype=float).reshape(-1, 3)
        self._lo_t = _coordinate_first(self.lo_m)[:, None, :]
        self._hi_t = _coordinate_first(self.hi_m)[:, None, :]

    def hits(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """bool (N, M): segment n touches or crosses obstacle m (boxes, then prisms)."""
        boxes = _slab_hits(_coordinate_first(a_m)[:, :, None], _coordinate_first(b_m)[:, :, None], self._lo_t, self._hi_t)
        if self._prisms is None:
            return boxes
        a = np.asarray(a_m, dtype=float).reshape(-1, 3)
        b = np.asarray(b_m, dtype=float).reshape(-1, 3)
        return np.concatenate([boxes.reshape(len(a), -1), self._prisms.hits(a, b)], axis=1)

    def distances_m(self, points_m: np.ndarray) -> np.ndarray:
        """(N,): the Euclidean distance from each point to the nearest inflated obstacle (0 inside one,
        inf on an empty map), exact: per box the norm of the per-axis gaps, per prism `_PrismFootprints`."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 3)
        out = np.full(len(p), np.inf)
        rows = max(1, SLAB_CHUNK_ELEMENTS // max(len(self.lo_m), 1))
        for start in range(0, len(p) if len(self.lo_m) else 0, rows):
            chunk = p[start : start + rows, None, :]
            gap = np.maximum(np.maximum(self.lo_m[None] - chunk, chunk - self.hi_m[None]), 0.0)
            out[start : start + rows] = np.sqrt((gap * gap).sum(axis=2)).min(axis=1)
        if self._prisms is not None and len(p):
            out = np.minimum(out, self._prisms.distances_m(p).min(axis=1))
        return out

    def point_free(self, point_m: np.ndarray) -> bool:
        points = np.atleast_2d(np.asarray(point_m, dtype=float))
        if self._prisms is not None and self._prisms.points_inside(points).any():
            return False
        return not points_in_boxes(points, self.lo_m, self.hi_m).any()

    def segment_free(self, a_m: np.ndarray, b_m: np.ndarray) -> bool:
        return bool(self.segments_free(a_m, b_m)[0])

    def segments_free(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """bool (N,): which of the N segments are free.

        Only the (segment, box) pairs whose bounding boxes overlap get the slab test (a segment
        lies inside its own bounding box, so no other pair can touch); rows go in chunks, so
        memory stays bounded by SLAB_CHUNK_ELEMENTS whatever the number of boxes."""
        a = np.asarray(a_m, dtype=float).reshape(-1, 3)
        b = np.asarray(b_m, dtype=float).reshape(-1, 3)
        n, m = len(a), len(self.lo_m)
        free = np.ones(n, dtype=bool)
        if self._prisms is not None and n:
            free &= ~self._prisms.hits(a, b).any(axis=1)
        if m == 0 or n == 0:
            return free
        seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
        rows = max(1, SLAB_CHUNK_ELEMENTS // m)
        for start in range(0, n, rows):
            stop = min(n, start + rows)
            overlap = np.ones((stop - start, m), dtype=bool)
            for axis in range(3):
                overlap &= self.lo_m[None, :, axis] <= seg_hi[start:stop, axis, None]
                overlap &= self.hi_m[None, :, axis] >= seg_lo[start:stop, axis, None]
            i, j = np.nonzero(overlap)
            if len(i) == 0:
                continue
            i = i + start
            hit = _slab_hits(_coordinate_first(a[i])[:, :, None], _coordinate_first(b[i])[:, :, None],
                             _coordinate_first(self.lo_m[j])[:, :, None], _coordinate_first(self.hi_m[j])[:, :, None])[:, 0]
            free[i[hit]] = False
        return free

    def path_free(self, path_m: np.ndarray) -> bool:
        path = np.asarray(path_m, dtype=float)
        if len(path) == 1:
            return self.point_free(path[0])
        return bool(self.segments_free(path[:-1], path[1:]).all())


class GridChecker:
    """The closed point / segment tests of NumpyChecker through the broad phase: the same
    answers, at a cost that follows the boxes near the query rather than all of them.

    `grid` is the `broad_phase.BoxGrid` the compiled planners take directly."""

    def __init__(self, lo_m: np.ndarray, hi_m: np.ndarray, bounds_lo_m: np.ndarray, bounds_hi_m: np.ndarray,
                 pieces: ConvexPieces | None = None) -> None:
        """Boxes lo/hi (M, 3), or with `pieces` their convex pieces (lo/hi are then `pieces`'): the
        grid's items; `owner[i]` is item i's index in `World.obstacles`."""
        if pieces is None:
            self.grid = broad_phase.build_grid(lo_m, hi_m, bounds_lo_m, bounds_hi_m)
            self.owner = np.arange(len(self.grid.lo), dtype=np.int64)
            self.box_count = len(self.grid.lo)
        else:
            self.grid = broad_phase.build_grid(pieces.lo_m, pieces.hi_m, bounds_lo_m, bounds_hi_m, pieces.plane_start,
                                               pieces.planes)
            self.owner = pieces.owner
            self.box_count = pieces.box_count
        self.lo_m, self.hi_m = self.grid.lo, self.grid.hi

    @classmethod
    def of_pieces(cls, pieces: ConvexPieces, world: World) -> "GridChecker":
        return cls(pieces.lo_m, pieces.hi_m, np.asarray(world.bounds_min_m, dtype=float),
                   np.asarray(world.bounds_max_m, dtype=float), pieces)

    @classmethod
    def of_world(cls, world: World, clearance_m: float | None = None) -> "GridChecker":
        inflate = world.clearance_m if clearance_m is None else float(clearance_m)
        if world.prisms:
            return cls.of_pieces(convex_pieces_of(world, inflate), world)
        lo, hi = world.box_arrays(inflate)
        return cls(lo, hi, np.asarray(world.bounds_min_m, dtype=float), np.asarray(world.bounds_max_m, dtype=float))

    @staticmethod
    def _rows(points_m: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(points_m, dtype=float).reshape(-1, 3)

    def point_box(self, point_m: np.ndarray) -> int:
        """The lowest index of a box containing the point, or -1."""
        return int(broad_phase.point_box(self._rows(point_m)[0], self.grid))

    def point_free(self, point_m: np.ndarray) -> bool:
        return self.point_box(point_m) < 0

    def points_free(self, points_m: np.ndarray) -> np.ndarray:
        return broad_phase.points_box(self._rows(points_m), self.grid) < 0

    def segment_free(self, a_m: np.ndarray, b_m: np.ndarray) -> bool:
        return bool(broad_phase.seg_free(self._rows(a_m)[0], self._rows(b_m)[0], self.grid))

    def segments_free(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """bool (N,): which of the N segments are free."""
        return broad_phase.segments_free(self._rows(a_m), self._rows(b_m), self.grid)

    def hits(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """bool (N, M): segment n touches or crosses item m (a box, or a convex piece of a prism)."""
        return broad_phase.hit_matrix(self._rows(a_m), self._rows(b_m), self.grid)

    def path_free(self, path_m: np.ndarray) -> bool:
        path = self._rows(path_m)
        if len(path) == 1:
            return self.point_free(path[0])
        return bool(self.segments_free(path[:-1], path[1:]).all())


# ------------------------------------------------------------------------ FCL checker


def _rotation_x_to(direction: np.ndarray) -> np.ndarray:
    """A rotation matrix whose first column is the unit vector along `direction`."""
    u = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(u, helper)
    v /= np.linalg.norm(v)
    w = np.cross(u, v)
    return np.column_stack([u, v, w])


def _prism_pieces_xy(prism, inflate_m: float):
    """(counter-clockwise piece (k, 2), z0, z1) of a prism inflated by `inflate_m`."""
    lo, hi, _, polygons = prism_piece_arrays(prism, inflate_m)
    for l, h, polygon in zip(lo, hi, polygons):
        yield polygon, float(l[2]), float(h[2])


def _fcl_convex(piece_xy: np.ndarray, z0: float, z1: float) -> fcl.Convex:
    """A vertical prism over a convex counter-clockwise polygon as an fcl.Convex (outward faces)."""
    k = len(piece_xy)
    vertices = np.concatenate([np.column_stack([piece_xy, np.full(k, z0)]), np.column_stack([piece_xy, np.full(k, z1)])])
    faces = [k, *range(k - 1, -1, -1), k, *range(k, 2 * k)]
    for i in range(k):
        j = (i + 1) % k
        faces += [4, i, j, k + j, k + i]
    return fcl.Convex(vertices, k + 2, np.array(faces, dtype=np.int64))


class FclChecker:
    """Exact point / segment / path checks with python-fcl against the inflated boxes.

    FCL objects neither pickle nor release the GIL: build one checker per process.
    """

    def __init__(self, world: World, clearance_m: float | None = None) -> None:
        self.world = world
        self.clearance_m = world.clearance_m if clearance_m is None else float(clearance_m)
        lo, hi = world.box_arrays(self.clearance_m)
        self._objects = [
            fcl.CollisionObject(fcl.Box(*(h - l)), fcl.Transform((l + h) / 2.0)) for l, h in zip(lo, hi)
        ]
        for prism in world.prisms:
            self._objects += [fcl.CollisionObject(_fcl_convex(piece, z0, z1), fcl.Transform())
                              for piece, z0, z1 in _prism_pieces_xy(prism, self.clearance_m)]
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._objects:
            self._manager.registerObjects(self._objects)
            self._manager.setup()

    def _collides(self, query: fcl.CollisionObject) -> bool:
        if not self._objects:
            return False
        data = fcl.CollisionData(request=fcl.CollisionRequest())  # fresh: results are sticky
        self._manager.collide(query, data, fcl.defaultCollisionCallback)  # stops at the first contact
        return bool(data.result.is_collision)

    def point_free(self, point_m: np.ndarray) -> bool:
        query = fcl.CollisionObject(fcl.Box(0.0, 0.0, 0.0), fcl.Transform(np.asarray(point_m, dtype=float)))
        return not self._collides(query)

    def segment_free(self, a_m: np.ndarray, b_m: np.ndarray) -> bool:
        a = np.asarray(a_m, dtype=float)
        b = np.asarray(b_m, dtype=float)
        length = float(np.linalg.norm(b - a))
        # GJK misses an oblique segment whose end only touches a box (a single contact point);
        # the end points are checked on their own so such touches count as they should.
        if not (self.point_free(a) and self.point_free(b)):
            return False
        if length == 0.0:
            return True
        rotation = _rotation_x_to(b - a)
        pieces = max(1, int(np.ceil(length / FCL_PIECE_LENGTH_M)))
        piece = fcl.Box(length / pieces, 0.0, 0.0)
        for k in range(pieces):
            center = a + (b - a) * ((k + 0.5) / pieces)
            if self._collides(fcl.CollisionObject(piece, fcl.Transform(rotation, center))):
                return False
        return True

    def path_free(self, path_m: np.ndarray) -> bool:
        path = np.asarray(path_m, dtype=float)
        if len(path) == 1:
            return self.point_free(path[0])
        return all(self.segment_free(a, b) for a, b in zip(path[:-1], path[1:]))


@cached_per_world
def numpy_checker(world: World, clearance_m: float | None = None) -> NumpyChecker:
    """The NumpyChecker of a world (and clearance), built once per world object."""
    return NumpyChecker(world, clearance_m)


@cached_per_world
def fcl_checker(world: World, clearance_m: float | None = None) -> FclChecker:
    """The FclChecker of a world (and clearance), built once per world object (and process)."""
    return FclChecker(world, clearance_m)


def path_collision_free(world: World, path_m: np.ndarray, clearance_m: float | None = None) -> bool:
    """True only if both checkers agree the whole path, inside the bounds, is free."""
    path = np.asarray(path_m, dtype=float)
    inside = all(world.in_bounds(p) for p in path)
    return inside and numpy_checker(world, clearance_m).path_free(path) and fcl_checker(world, clearance_m).path_free(path)
