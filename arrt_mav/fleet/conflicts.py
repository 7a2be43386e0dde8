"""Conflicts between vehicles: the exact closest approach of every pair that the broad phase lets through.

`separation_m` is the distance two vehicles must keep; `time_margin_s` how far each may run off its
schedule (see arrt_mav.fleet.closest_approach for the exact test). `FleetChecker` indexes a fixed set
of routes once and answers for one more route (prioritised planning); `closest_pairs` and
`min_separation` look at a whole fleet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrt_mav.fleet.broad_phase import GridShape, SpaceTimeGrid
from arrt_mav.fleet.closest_approach import closest_approach
from arrt_mav.fleet.segments import LEG, Pieces, fleet_pieces
from arrt_mav.fleet.timing import TimedRoute

DEFAULT_PIECE_M = 10.0
"""Legs are cut into pieces at most this long for the broad phase (tighter boxes, more entries)."""


@dataclass(frozen=True)
class Approach:
    """Where two vehicles come closest: their ids, the distance and each one's time and position."""

    vehicle_a: str
    vehicle_b: str
    distance_m: float
    time_a_s: float
    time_b_s: float
    point_a_m: tuple[float, float, float]
    point_b_m: tuple[float, float, float]

    @property
    def midpoint_m(self) -> tuple[float, float, float]:
        return tuple(((np.asarray(self.point_a_m) + np.asarray(self.point_b_m)) / 2).tolist())  # type: ignore[return-value]

    def describe(self) -> str:
        x, y, z = self.midpoint_m
        return (
            f"{self.vehicle_a} and {self.vehicle_b} come {self.distance_m:.2f} m apart near "
            f"({x:.1f}, {y:.1f}, {z:.1f}) m at t = {min(self.time_a_s, self.time_b_s):.1f} s"
        )


@dataclass(frozen=True)
class Hits:
    """Pairs of (query piece, indexed piece) closer than the separation."""

    query: np.ndarray
    fixed: np.ndarray
    distance_m: np.ndarray
    query_time_s: np.ndarray
    fixed_time_s: np.ndarray

    def __len__(self) -> int:
        return len(self.query)


def grid_shape(pieces: Pieces, reach_m: float, margin_s: float, piece_m: float = DEFAULT_PIECE_M) -> GridShape:
    """Cells a piece plus the reach wide (at most 2 per axis), time bins about one piece's duration."""
    moving = pieces.kind == LEG
    durations = (pieces.t1_s - pieces.t0_s)[moving]
    bin_s = float(np.median(durations)) if len(durations) else 2.0
    return GridShape(cell_m=piece_m + reach_m, bin_s=max(bin_s, 0.25), reach_m=reach_m, margin_s=margin_s)


def exact_pairs(q: Pieces, qi: np.ndarray, f: Pieces, fi: np.ndarray, margin_s: float) -> tuple[np.ndarray, ...]:
    dist, tq, tf = closest_approach(q.take(qi), f.take(fi), 2 * margin_s)
    return dist, tq, tf


class FleetChecker:
    """The fixed vehicles' pieces, indexed once; `hits(route)` finds where another route comes too close."""

    def __init__(self, pieces: Pieces, separation_m: float, time_margin_s: float, piece_m: float = DEFAULT_PIECE_M) -> None:
        if not separation_m > 0:
            raise ValueError(f"separation_m must be > 0, got {separation_m}")
        if not time_margin_s >= 0:
            raise ValueError(f"time_margin_s must be >= 0, got {time_margin_s}")
        self.pieces = pieces
        self.separation_m = float(separation_m)
        self.time_margin_s = float(time_margin_s)
        self.piece_m = piece_m
        self.grid = SpaceTimeGrid(grid_shape(pieces, separation_m, time_margin_s, piece_m), pieces)
        self.pair_tests = 0  # exact tests made: the work a planner's budget counts

    def hits(self, q: Pieces) -> Hits:
        qi, fi = self.grid.query(q)
        self.pair_tests += len(qi)
        dist, tq, tf = exact_pairs(q, qi, self.pieces, fi, self.time_margin_s)
        close = dist < self.separation_m
        return Hits(qi[close], fi[close], dist[close], tq[close], tf[close])

    def volume_hits(self, q: Pieces) -> Hits:
        """Pairs whose 4D volumes intersect (see arrt_mav.fleet.intents): boxes grown by half the
        separation overlap and the intervals widened by the margin overlap, both strictly."""
        qi, fi = self.grid.query(q)
        qi, fi = overlapping_volumes(q, qi, self.pieces, fi, self.separation_m, self.time_margin_s)
        gap = np.max(np.maximum(q.lo_m[qi] - self.pieces.hi_m[fi], self.pieces.lo_m[fi] - q.hi_m[qi]), axis=1, initial=-np.inf)
        return Hits(qi, fi, np.maximum(gap, 0.0), q.t0_s[qi], self.pieces.t0_s[fi])


def overlapping_volumes(q: Pieces, qi: np.ndarray, f: Pieces, fi: np.ndarray, separation_m: float, margin_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Of the candidate pairs, those whose volumes (box + separation / 2, interval widened by the
    margin and the piece's tube) intersect."""
    keep = np.all(q.lo_m[qi] - separation_m < f.hi_m[fi], axis=1) & np.all(f.lo_m[fi] - separation_m < q.hi_m[qi], axis=1)
    keep &= (q.t0_s[qi] - margin_s - q.early_s[qi] < f.t1_s[fi] + margin_s + f.late_s[fi])
    keep &= (f.t0_s[fi] - margin_s - f.early_s[fi] < q.t1_s[qi] + margin_s + q.late_s[qi])
    keep &= q.vehicle[qi] != f.vehicle[fi]
    return qi[keep], fi[keep]


def _approach(routes: list[TimedRoute], q: Pieces, qi: int, f: Pieces, fi: int, dist: float, tq: float, tf: float) -> Approach:
    pa = q.take(np.array([qi])).positions_at(np.array([tq]))[0]
    pb = f.take(np.array([fi])).positions_at(np.array([tf]))[0]
    return Approach(
        routes[int(q.vehicle[qi])].vehicle_id,
        routes[int(f.vehicle[fi])].vehicle_id,
        float(dist),
        float(tq),
        float(tf),
        tuple(pa.tolist()),
        tuple(pb.tolist()),
    )


def closest_pairs(routes: list[TimedRoute], reach_m: float, time_margin_s: float, piece_m: float = DEFAULT_PIECE_M) -> list[Approach]:
    """For every pair of vehicles that comes closer than reach_m: its closest approach (nearest first)."""
    pieces = fleet_pieces(routes, piece_m)
    grid = SpaceTimeGrid(grid_shape(pieces, reach_m, time_margin_s, piece_m), pieces)
    qi, fi = grid.query(pieces)
    keep = pieces.vehicle[qi] < pieces.vehicle[fi]
    qi, fi = qi[keep], fi[keep]
    dist, tq, tf = exact_pairs(pieces, qi, pieces, fi, time_margin_s)
    close = dist < reach_m
    qi, fi, dist, tq, tf = qi[close], fi[close], dist[close], tq[close], tf[close]
    best: dict[tuple[int, int], int] = {}
    for k in np.argsort(dist, kind="stable"):
        best.setdefault((int(pieces.vehicle[qi[k]]), int(pieces.vehicle[fi[k]])), int(k))
    return [_approach(routes, pieces, qi[k], pieces, fi[k], dist[k], tq[k], tf[k]) for k in sorted(best.values(), key=lambda k: dist[k])]


def find_conflicts(routes: list[TimedRoute], separation_m: float, time_margin_s: float) -> list[Approach]:
    """Every pair of vehicles closer than separation_m at some moment the margin allows."""
    return closest_pairs(routes, separation_m, time_margin_s)


def min_separation(routes: list[TimedRoute], time_margin_s: float, start_reach_m: float = 10.0) -> Approach | None:
    """The closest approach of any two vehicles over the whole mission (None with fewer than two).

    Exact: the search radius grows until some pair lies within it, and every pair closer than the
    radius is tested exactly.
    """
    if len(routes) < 2:
        return None
    points = np.concatenate([r.points_m for r in routes])
    span_m = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    reach_m = max(start_reach_m, 1e-3)
    while True:
        found = closest_pairs(routes, reach_m, time_margin_s, piece_m=max(DEFAULT_PIECE_M, reach_m))
        if found or reach_m > 2 * span_m + 1.0:
            return found[0] if found else None
        reach_m *= 4
