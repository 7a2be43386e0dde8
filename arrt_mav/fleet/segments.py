"""A fleet's timed routes as one flat table of linear motions ("pieces").

Each route becomes: a stand at its first point from -inf to its first time, its legs and holds,
and a stand at its last point from its last time to +inf. Legs longer than `max_piece_m` are cut
into equal pieces (the same motion, so exact tests over pieces are exact over the route); short
pieces keep the boxes of the broad phase tight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrt_mav.fleet.timing import TimedRoute

PRE, LEG, HOLD, POST = 0, 1, 2, 3
"""Piece kinds: standing before the first time, moving, waiting at a point, standing after the last time."""


@dataclass(frozen=True)
class Pieces:
    vehicle: np.ndarray  # (S,) int: index of the route in the list given
    kind: np.ndarray  # (S,) int: PRE, LEG, HOLD or POST
    base: np.ndarray  # (S,) int: index of the route point the piece leaves (holds: the point waited at)
    p0_m: np.ndarray  # (S, 3) position at t0
    p1_m: np.ndarray  # (S, 3) position at t1
    t0_s: np.ndarray  # (S,) -inf for PRE
    t1_s: np.ndarray  # (S,) +inf for POST
    early_s: np.ndarray | None = None  # (S,) how much earlier than [t0, t1] the vehicle may fly the piece (the route's tube)
    late_s: np.ndarray | None = None  # (S,) how much later

    def __post_init__(self) -> None:
        for name in ("early_s", "late_s"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(len(self.vehicle)))

    def __len__(self) -> int:
        return len(self.vehicle)

    def take(self, index: np.ndarray) -> "Pieces":
        return Pieces(*(getattr(self, f)[index] for f in _FIELDS))

    def shifted(self, delay_s: np.ndarray | float) -> "Pieces":
        """The same pieces later by delay_s (per piece or one value)."""
        return Pieces(self.vehicle, self.kind, self.base, self.p0_m, self.p1_m, self.t0_s + delay_s, self.t1_s + delay_s,
                      self.early_s, self.late_s)

    @property
    def lo_m(self) -> np.ndarray:
        return np.minimum(self.p0_m, self.p1_m)

    @property
    def hi_m(self) -> np.ndarray:
        return np.maximum(self.p0_m, self.p1_m)

    def positions_at(self, times_s: np.ndarray) -> np.ndarray:
        """Position of piece i at times_s[i] (clamped to the piece's interval)."""
        t = np.asarray(times_s, dtype=float)
        span = self.t1_s - self.t0_s
        moving = np.isfinite(span) & (span > 0)
        frac = np.zeros_like(t)
        frac[moving] = np.clip((t[moving] - self.t0_s[moving]) / span[moving], 0.0, 1.0)
        return self.p0_m + frac[:, None] * (self.p1_m - self.p0_m)


_FIELDS = ("vehicle", "kind", "base", "p0_m", "p1_m", "t0_s", "t1_s", "early_s", "late_s")


def concat(parts: list[Pieces]) -> Pieces:
    if not parts:
        return empty()
    return Pieces(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))


def empty() -> Pieces:
    return Pieces(np.zeros(0, int), np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0),
                  np.zeros(0), np.zeros(0))


def route_pieces(route: TimedRoute, vehicle: int, max_piece_m: float) -> Pieces:
    """The pieces of one route, in time order. A piece's tube is the route's at the end of its leg
    for the lateness (the braking at a leg's end may come anywhere along it), interpolated to the
    piece's end for the earliness (which grows with the flying time alone)."""
    points, times = route.points_m, route.times_s
    delta = np.diff(points, axis=0)
    length_m = np.linalg.norm(delta, axis=1)
    moving = length_m > 1e-9
    base_of_point = np.concatenate([[0], np.cumsum(moving)])  # route point index a timed point stands for
    cuts = np.where(moving, np.maximum(1, np.ceil(length_m / max_piece_m)).astype(int), 1)
    seg = np.repeat(np.arange(len(delta)), cuts)
    # Piece k of a segment cut into n runs over fractions [k/n, (k+1)/n].
    first = np.repeat(np.cumsum(cuts) - cuts, cuts)
    k = np.arange(len(seg)) - first
    n = cuts[seg]
    f0, f1 = k / n, (k + 1) / n
    p0 = points[seg] + f0[:, None] * delta[seg]
    p1 = points[seg] + f1[:, None] * delta[seg]
    span = times[seg + 1] - times[seg]
    t0 = times[seg] + f0 * span
    t1 = times[seg] + f1 * span
    early = route.early_s[seg] + f1 * (route.early_s[seg + 1] - route.early_s[seg])
    late = route.late_s[seg + 1]
    kind = np.where(moving[seg], LEG, HOLD)
    base = base_of_point[seg]
    first_p, last_p = points[:1], points[-1:]
    last_base = int(base_of_point[-1])
    return Pieces(
        vehicle=np.full(len(seg) + 2, vehicle, dtype=int),
        kind=np.concatenate([[PRE], kind, [POST]]).astype(int),
        base=np.concatenate([[0], base, [last_base]]).astype(int),
        p0_m=np.concatenate([first_p, p0, last_p]),
        p1_m=np.concatenate([first_p, p1, last_p]),
        t0_s=np.concatenate([[-np.inf], t0, [times[-1]]]),
        t1_s=np.concatenate([[times[0]], t1, [np.inf]]),
        early_s=np.concatenate([route.early_s[:1], early, route.early_s[-1:]]),
        late_s=np.concatenate([route.late_s[:1], late, route.late_s[-1:]]),
    )


def fleet_pieces(routes: list[TimedRoute], max_piece_m: float) -> Pieces:
    return concat([route_pieces(r, i, max_piece_m) for i, r in enumerate(routes)])
