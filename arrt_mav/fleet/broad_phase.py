"""Broad phase: space cells and time bins over pieces, so only pairs that may be close get an exact test.

Each piece is a box in space (its end points, widened by half of `reach_m` on every side) and an
interval in time (widened by `margin_s` on both ends, and by the piece's own timing tube: its
`early_s` before and `late_s` after). Moving pieces and holds are filed under
every (space cell, time bin) their box and interval cover, in one sorted table; the stands before
a vehicle's first time and after its last (unbounded in time) are filed by space cell alone in a
second table. A query reads, per space cell, one contiguous range of time bins from the first
table and the cell from the second, then keeps the pairs whose boxes and intervals really overlap.
Pieces no longer than the cell keep each piece in at most 2 x 2 x 2 cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrt_mav.fleet.segments import HOLD, LEG, Pieces

_AXIS_BITS = (14, 14, 12)  # x, y, z cell indices (16384 x 16384 x 4096 cells)
_TIME_BITS = 21
_TIME_OFFSET = 1 << 19  # bins before t = 0 (negative times from the margin)
_TIME_MAX = (1 << _TIME_BITS) - 1


@dataclass(frozen=True)
class GridShape:
    cell_m: float  # space cell edge
    bin_s: float  # time bin length
    reach_m: float  # pairs closer than this are always candidates
    margin_s: float  # each vehicle's timing margin (intervals widened by it on both sides)

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.bin_s > 0 and self.reach_m >= 0 and self.margin_s >= 0):
            raise ValueError(f"bad grid shape {self}")


def _cells(shape: GridShape, lo_m: np.ndarray, hi_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(owner index, packed cell key) for every space cell each box covers."""
    half = shape.reach_m / 2
    lo_i = np.floor((lo_m - half) / shape.cell_m).astype(np.int64)
    hi_i = np.floor((hi_m + half) / shape.cell_m).astype(np.int64)
    for axis, bits in enumerate(_AXIS_BITS):
        offset, top = 1 << (bits - 1), (1 << bits) - 1
        lo_i[:, axis] = np.clip(lo_i[:, axis] + offset, 0, top)
        hi_i[:, axis] = np.clip(hi_i[:, axis] + offset, 0, top)
    size = hi_i - lo_i + 1
    count = np.prod(size, axis=1)
    owner = np.repeat(np.arange(len(lo_m)), count)
    local = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    sz = size[owner]
    iz = local % sz[:, 2]
    iy = (local // sz[:, 2]) % sz[:, 1]
    ix = local // (sz[:, 2] * sz[:, 1])
    base = lo_i[owner]
    key = (((base[:, 0] + ix) << _AXIS_BITS[1]) | (base[:, 1] + iy)) << _AXIS_BITS[2] | (base[:, 2] + iz)
    return owner, key


def _time_bin(shape: GridShape, t_s: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        raw = np.floor(np.clip(t_s / shape.bin_s, -_TIME_OFFSET, _TIME_MAX)) + _TIME_OFFSET
    return np.clip(raw, 0, _TIME_MAX).astype(np.int64)


class SpaceTimeGrid:
    """An index over a fixed set of pieces, queried with other pieces."""

    def __init__(self, shape: GridShape, pieces: Pieces) -> None:
        self.shape = shape
        self.pieces = pieces
        finite = np.flatnonzero((pieces.kind == LEG) | (pieces.kind == HOLD))
        stands = np.flatnonzero((pieces.kind != LEG) & (pieces.kind != HOLD))
        owner, cell = _cells(shape, pieces.lo_m[finite], pieces.hi_m[finite])
        tb0 = _time_bin(shape, (pieces.t0_s - shape.margin_s - pieces.early_s)[finite])[owner]
        tb1 = _time_bin(shape, (pieces.t1_s + shape.margin_s + pieces.late_s)[finite])[owner]
        n_bins = tb1 - tb0 + 1
        entry = np.repeat(np.arange(len(owner)), n_bins)
        local = np.arange(len(entry)) - np.repeat(np.cumsum(n_bins) - n_bins, n_bins)
        keys = (cell[entry] << _TIME_BITS) | (tb0[entry] + local)
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._ids = finite[owner[entry]][order]
        s_owner, s_cell = _cells(shape, pieces.lo_m[stands], pieces.hi_m[stands])
        order = np.argsort(s_cell, kind="stable")
        self._stand_keys = s_cell[order]
        self._stand_ids = stands[s_owner][order]

    def query(self, q: Pieces) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs (index into q, index into the indexed pieces), each once, different vehicles."""
        if len(q) == 0 or len(self.pieces) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        shape = self.shape
        owner, cell = _cells(shape, q.lo_m, q.hi_m)
        tb0 = _time_bin(shape, q.t0_s - shape.margin_s - q.early_s)[owner]
        tb1 = _time_bin(shape, q.t1_s + shape.margin_s + q.late_s)[owner]
        start = np.searchsorted(self._keys, (cell << _TIME_BITS) | tb0, side="left")
        stop = np.searchsorted(self._keys, (cell << _TIME_BITS) | tb1, side="right")
        qi_a, fi_a = _expand(owner, start, stop, self._ids)
        start = np.searchsorted(self._stand_keys, cell, side="left")
        stop = np.searchsorted(self._stand_keys, cell, side="right")
        qi_b, fi_b = _expand(owner, start, stop, self._stand_ids)
        qi = np.concatenate([qi_a, qi_b])
        fi = np.concatenate([fi_a, fi_b])
        if len(qi) == 0:
            return qi, fi
        pair = np.unique(qi.astype(np.int64) * len(self.pieces) + fi)
        qi, fi = pair // len(self.pieces), pair % len(self.pieces)
        return _overlapping(shape, q, qi, self.pieces, fi)


def _expand(owner: np.ndarray, start: np.ndarray, stop: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    count = np.maximum(stop - start, 0)
    qi = np.repeat(owner, count)
    local = np.arange(len(qi)) - np.repeat(np.cumsum(count) - count, count)
    return qi, ids[np.repeat(start, count) + local]


def _overlapping(shape: GridShape, q: Pieces, qi: np.ndarray, f: Pieces, fi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keep the pairs of different vehicles whose widened boxes and intervals overlap."""
    m = shape.margin_s
    keep = q.vehicle[qi] != f.vehicle[fi]
    keep &= (q.t0_s[qi] - m - q.early_s[qi] <= f.t1_s[fi] + m + f.late_s[fi])
    keep &= (f.t0_s[fi] - m - f.early_s[fi] <= q.t1_s[qi] + m + q.late_s[qi])
    keep &= np.all(q.lo_m[qi] - shape.reach_m <= f.hi_m[fi], axis=1)
    keep &= np.all(f.lo_m[fi] - shape.reach_m <= q.hi_m[qi], axis=1)
    return qi[keep], fi[keep]
