"""Every obstacle of a world as closed convex pieces: the one form the checkers and kernels test.

A piece is an axis-aligned bounding box (lo, hi) intersected with a list of half-spaces
nx x + ny y + nz z <= c. A box is one piece with no half-spaces beyond its bounding box (its six
slab planes); a prism is the convex pieces of its inflated footprint (`prism_geometry`), each with
the prism's inflated z slab and one vertical half-space per piece edge (nz = 0). Another convex
shape would be its bounding box and its face planes: the broad phase and every kernel take
pieces, never shapes. Pieces are closed, so touching a
piece is a collision, as for boxes, and the union of a prism's pieces is exactly its inflated
footprint between its inflated heights: no bounding-box hull anywhere.

Order: the boxes' pieces first (piece i = box row i of the given box arrays, so box-only code
and indices are unchanged), then each prism's pieces in world order. `owner[i]` is the index in
`World.obstacles` (boxes, then prisms) of the obstacle piece i belongs to.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from arrt_mav.prism_geometry import convex_pieces, half_planes, offset_footprint
from arrt_mav.world import Prism, World


@dataclass(frozen=True, eq=False)
class ConvexPieces:
    lo_m: np.ndarray  # (M, 3) bounding box of each piece
    hi_m: np.ndarray  # (M, 3)
    plane_start: np.ndarray  # (M + 1,) int64: piece i's half-spaces are planes[plane_start[i]:plane_start[i + 1]]
    planes: np.ndarray  # (P, 4): nx, ny, nz, c (outward unit normal, n.p <= c inside)
    owner: np.ndarray  # (M,) int64: index in World.obstacles
    box_count: int  # pieces [0, box_count) are boxes (no half-planes), the rest prisms' pieces

    @property
    def count(self) -> int:
        return len(self.lo_m)



@functools.lru_cache(maxsize=65536)
def prism_piece_arrays(prism: Prism, inflate_m: float) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """(lo (k, 3), hi (k, 3), half-planes per piece, piece polygons (counter-clockwise (n, 2))) of one
    prism inflated by `inflate_m` (mitred). Cached per prism and inflation (a map's checkers share
    them): the arrays are read-only."""
    polygon = offset_footprint(prism.polygon_m, prism.holes_m, float(inflate_m))
    pieces = convex_pieces(polygon)
    z0, z1 = prism.z_min_m - inflate_m, prism.z_max_m + inflate_m
    vertices = np.concatenate(pieces)
    sizes = np.array([len(p) for p in pieces])
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    lo_xy, hi_xy = np.minimum.reduceat(vertices, first), np.maximum.reduceat(vertices, first)
    lo = np.column_stack([lo_xy, np.full(len(pieces), z0)])
    hi = np.column_stack([hi_xy, np.full(len(pieces), z1)])
    rows, counts = half_planes(vertices, first, sizes)
    spaces = np.column_stack([rows[:, :2], np.zeros(len(rows)), rows[:, 2]])  # vertical: nz = 0
    out = lo, hi, np.split(spaces, np.cumsum(counts)[:-1]), pieces
    for array in (lo, hi, *out[2], *pieces):
        array.flags.writeable = False
    return out


def convex_pieces_of(
    world: World, inflate_m: float, box_lo_m: np.ndarray | None = None, box_hi_m: np.ndarray | None = None,
    box_owner: np.ndarray | None = None,
) -> ConvexPieces:
    """The world's obstacles inflated by `inflate_m` as convex pieces (module notes). `box_lo_m`,
    `box_hi_m`: box rows to use instead of the world's boxes inflated by `inflate_m` (e.g. the
    planners' merged boxes), with `box_owner` their obstacle indices (default: row i is box i)."""
    if box_lo_m is None:
        box_lo_m, box_hi_m = world.box_arrays(inflate_m)
    box_lo = np.asarray(box_lo_m, dtype=float).reshape(-1, 3)
    box_hi = np.asarray(box_hi_m, dtype=float).reshape(-1, 3)
    owner = [np.arange(len(box_lo), dtype=np.int64) if box_owner is None else np.asarray(box_owner, dtype=np.int64)]
    lo, hi = [box_lo], [box_hi]
    counts = [np.zeros(len(box_lo), dtype=np.int64)]
    planes: list[np.ndarray] = [np.zeros((0, 4))]
    for k, prism in enumerate(world.prisms):
        p_lo, p_hi, p_planes, _ = prism_piece_arrays(prism, inflate_m)
        lo.append(p_lo)
        hi.append(p_hi)
        owner.append(np.full(len(p_lo), len(world.boxes) + k, dtype=np.int64))
        counts.append(np.array([len(p) for p in p_planes], dtype=np.int64))
        planes += p_planes
    count = np.concatenate(counts)
    return ConvexPieces(
        np.ascontiguousarray(np.concatenate(lo)), np.ascontiguousarray(np.concatenate(hi)),
        np.concatenate([[0], np.cumsum(count)]).astype(np.int64), np.ascontiguousarray(np.concatenate(planes)),
        np.concatenate(owner), len(box_lo),
    )

