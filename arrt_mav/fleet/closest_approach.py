"""Exact closest approach of two linear motions when their clocks may disagree.

Motion A is at pA(tA) = a0 + vA (tA - tA0) for tA in [tA0, tA1], motion B likewise. With each
vehicle allowed `time_margin_s` off its schedule, A's point at tA and B's point at tB can be there
at the same moment whenever |tA - tB| <= window_s = 2 x time_margin_s. The closest approach is

    min |pA(tA) - pB(tB)|  over  tA in [tA0, tA1], tB in [tB0, tB1], |tA - tB| <= window_s,

a convex quadratic in (tA, tB) over a convex polygon. With timing tubes (each piece may be flown
up to `early_s` sooner or `late_s` later than scheduled, see timing.py) the window is asymmetric:
A at tA and B at tB can meet when [tA - eA, tA + lA] and [tB - eB, tB + lB] overlap, i.e.
-(window_s + lA + eB) <= tA - tB <= window_s + eA + lB; the same polygon with other offsets (with window_s = 0 it is the classic quadratic
in t over the common interval). Its minimum lies at the unconstrained stationary point when that
is feasible, or else on the polygon's edge, and every edge lies on one of six lines (tA = tA0,
tA = tA1, tB = tB0, tB = tB1, tA - tB = +w_hi, tA - tB = -w_lo). On each line clipped to the
polygon the distance is a 1D quadratic minimised in closed form, so the answer is exact, for
arrays of pairs at once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arrt_mav.fleet.segments import Pieces


def _velocity(p0: np.ndarray, p1: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    span = t1 - t0
    moving = np.isfinite(span) & (span > 0)
    v = np.zeros_like(p0)
    v[moving] = (p1[moving] - p0[moving]) / span[moving, None]
    return v


def _finite_times(a: Pieces, b: Pieces, window_s: np.ndarray) -> tuple[np.ndarray, ...]:
    """Replace the stands' infinite ends by finite ones that change no minimum.

    A stand does not move, so any end far enough beyond the pair's finite times (and the window)
    leaves the set of reachable distances unchanged.
    """
    ta0, ta1, tb0, tb1 = a.t0_s.copy(), a.t1_s.copy(), b.t0_s.copy(), b.t1_s.copy()
    times = np.stack([ta0, ta1, tb0, tb1], axis=1)
    finite = np.isfinite(times)
    any_finite = finite.any(axis=1)
    lo = np.where(any_finite, np.min(np.where(finite, times, np.inf), axis=1), 0.0) - window_s - 1.0
    hi = np.where(any_finite, np.max(np.where(finite, times, -np.inf), axis=1), 0.0) + window_s + 1.0
    for t in (ta0, tb0):
        np.copyto(t, lo, where=~np.isfinite(t))
    for t in (ta1, tb1):
        np.copyto(t, hi, where=~np.isfinite(t))
    return ta0, ta1, tb0, tb1


@njit(cache=True)
def _line_min(c, va, vb, ta_0, ta_u, tb_0, tb_u, u0, u1):
    """min |d| on (tA, tB) = (ta_0 + ta_u u, tb_0 + tb_u u), u in [u0, u1]; d = e + f u. (inf, u) if empty."""
    if u0 > u1:
        return np.inf, u0
    e0 = c[0] + va[0] * ta_0 - vb[0] * tb_0
    e1 = c[1] + va[1] * ta_0 - vb[1] * tb_0
    e2 = c[2] + va[2] * ta_0 - vb[2] * tb_0
    f0 = va[0] * ta_u - vb[0] * tb_u
    f1 = va[1] * ta_u - vb[1] * tb_u
    f2 = va[2] * ta_u - vb[2] * tb_u
    ff = f0 * f0 + f1 * f1 + f2 * f2
    u = u0
    if ff > 0.0:
        u = -(e0 * f0 + e1 * f1 + e2 * f2) / ff
        u = min(max(u, u0), u1)
    d0, d1, d2 = e0 + f0 * u, e1 + f1 * u, e2 + f2 * u
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), u


@njit(cache=True)
def _pair_min(a0, va, ta0, ta1, b0, vb, tb0, tb1, w_hi, w_lo):
    """Closest approach of one pair under -w_lo <= tA - tB <= w_hi, times relative to ta0 = 0
    done by the caller: (dist, tA, tB)."""
    c = a0 - b0 - va * ta0 + vb * tb0
    best, best_ta, best_tb = np.inf, np.nan, np.nan
    for t_a in (ta0, ta1):  # tA fixed, u = tB
        d, u = _line_min(c, va, vb, t_a, 0.0, 0.0, 1.0, max(tb0, t_a - w_hi), min(tb1, t_a + w_lo))
        if d < best:
            best, best_ta, best_tb = d, t_a, u
    for t_b in (tb0, tb1):  # tB fixed, u = tA
        d, u = _line_min(c, va, vb, 0.0, 1.0, t_b, 0.0, max(ta0, t_b - w_lo), min(ta1, t_b + w_hi))
        if d < best:
            best, best_ta, best_tb = d, u, t_b
    for shift in (w_hi, -w_lo):  # tA = tB + shift, u = tB
        d, u = _line_min(c, va, vb, shift, 1.0, 0.0, 1.0, max(tb0, ta0 - shift), min(tb1, ta1 - shift))
        if d < best:
            best, best_ta, best_tb = d, u + shift, u
    # the unconstrained stationary point, when the motions are not parallel and it is feasible
    aa = va[0] * va[0] + va[1] * va[1] + va[2] * va[2]
    bb = vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]
    ab = va[0] * vb[0] + va[1] * vb[1] + va[2] * vb[2]
    det = aa * bb - ab * ab
    if det > 1e-12 * aa * bb and det > 0.0:
        ca = va[0] * c[0] + va[1] * c[1] + va[2] * c[2]
        cb = vb[0] * c[0] + vb[1] * c[1] + vb[2] * c[2]
        # normal equations: [aa, -ab; -ab, bb] [tA, tB] = [-ca, cb]
        ta = (-ca * bb + ab * cb) / det
        tb = (aa * cb - ab * ca) / det
        if ta0 <= ta <= ta1 and tb0 <= tb <= tb1 and -w_lo <= ta - tb <= w_hi:
            d0 = c[0] + va[0] * ta - vb[0] * tb
            d1 = c[1] + va[1] * ta - vb[1] * tb
            d2 = c[2] + va[2] * ta - vb[2] * tb
            d = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if d < best:
                best, best_ta, best_tb = d, ta, tb
    return best, best_ta, best_tb


@njit(cache=True)
def _all_pairs(a0, va, ta0, ta1, b0, vb, tb0, tb1, w_hi, w_lo, shift):
    n = len(ta0)
    dist, out_ta, out_tb = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        ref = ta0[i] + shift[i]  # relative times: large mission clocks lose no precision
        d, ta, tb = _pair_min(a0[i], va[i], 0.0, ta1[i] - ta0[i], b0[i], vb[i], tb0[i] - ref, tb1[i] - ref, w_hi[i], w_lo[i])
        dist[i], out_ta[i], out_tb[i] = d, ta + ref, tb + ref
    return dist, out_ta, out_tb


@njit(cache=True)
def _clearing_shifts(a0, va, ta0, ta1, b0, vb, tb0, tb1, w_hi, w_lo, separation, upper):
    """Per pair: the smallest shift s in [0, upper] with A later by s at least `separation` from B,
    by bisection (valid because the conflicting shifts form one interval that contains 0)."""
    n = len(ta0)
    out = np.empty(n)
    for i in range(n):
        lo, hi = 0.0, upper[i]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            ref = ta0[i] + mid
            d, _, _ = _pair_min(a0[i], va[i], 0.0, ta1[i] - ta0[i], b0[i], vb[i], tb0[i] - ref, tb1[i] - ref, w_hi[i], w_lo[i])
            if d >= separation:
                hi = mid
            else:
                lo = mid
            if hi - lo < 1e-7:
                break
        out[i] = hi
    return out


def windows_s(a: Pieces, b: Pieces, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pair (w_hi, w_lo): A's scheduled time may be up to w_hi after or w_lo before B's
    when the two are at the same place at the same moment (module docstring)."""
    return window_s + a.early_s + b.late_s, window_s + a.late_s + b.early_s


def _prepared(a: Pieces, b: Pieces, window_s: float):
    w_hi, w_lo = windows_s(a, b, window_s)
    ta0, ta1, tb0, tb1 = _finite_times(a, b, np.maximum(w_hi, w_lo))
    va = _velocity(a.p0_m, a.p1_m, ta0, ta1)
    vb = _velocity(b.p0_m, b.p1_m, tb0, tb1)
    return (np.ascontiguousarray(a.p0_m, dtype=float), va, ta0, ta1, np.ascontiguousarray(b.p0_m, dtype=float), vb, tb0, tb1,
            np.ascontiguousarray(w_hi, dtype=float), np.ascontiguousarray(w_lo, dtype=float))


def closest_approach(a: Pieces, b: Pieces, window_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each pair (a[i], b[i]): (distance_m, tA_s, tB_s) of the closest approach; inf where the
    two motions never share a moment within the window."""
    if window_s < 0:
        raise ValueError(f"window_s must be >= 0, got {window_s}")
    if len(a) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return _all_pairs(*_prepared(a, b, window_s), np.zeros(len(a)))


def clearing_shifts_s(a: Pieces, b: Pieces, window_s: float, separation_m: float, upper_s: np.ndarray) -> np.ndarray:
    """For each pair: how much later a[i] must run (at most upper_s[i]) to stay separation_m from b[i];
    exact to 1e-7 s when a[i] conflicts with b[i] now and no longer conflicts at upper_s[i]."""
    if len(a) == 0:
        return np.zeros(0)
    return _clearing_shifts(*_prepared(a, b, window_s), float(separation_m), np.asarray(upper_s, dtype=float))
