"""Exact closest approach of two linear motions when their clocks may disagree.

Motion A is at pA(tA) = a0 + vA (tA - tA0) for tA in [tA0, tA1], motion B likewise. With each
vehicle allowed `time_margin_s` off its schedule, A's point at tA and B's point at tB can be there
at the same moment whenever |tA - tB| <= window_s = 2 x time_margin_s. The closest approach is

    min |pA(tA) - pB(tB)|  over  tA in [tA0, tA1], tB in [tB0, tB1], |tA - tB| <= window_s,

a convex quadratic in (tA, tB) over a convex polygon (with window_s = 0 it is the classic quadratic
in t over the common interval). Its minimum lies at the unconstrained stationary point when that
is feasible, or else on the polygon's edge, and every edge lies on one of six lines (tA = tA0,
tA = tA1, tB = tB0, tB = tB1, tA - tB = +window_s, tA - tB = -window_s). On each line clipped to the
polygon the distance is a 1D quadratic minimised in closed form, so the answer is exact, for
arrays of pairs at once.
"""

from __future__ import annotations

import numpy as np

from arrt_mav.fleet.segments import Pieces


def _velocity(p0: np.ndarray, p1: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    span = t1 - t0
    moving = np.isfinite(span) & (span > 0)
    v = np.zeros_like(p0)
    v[moving] = (p1[moving] - p0[moving]) / span[moving, None]
    return v


def _finite_times(a: Pieces, b: Pieces, window_s: float) -> tuple[np.ndarray, ...]:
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


def closest_approach(a: Pieces, b: Pieces, window_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each pair (a[i], b[i]): (distance_m, tA_s, tB_s) of the closest approach; inf where the
    two motions never share a moment within the window."""
    if window_s < 0:
        raise ValueError(f"window_s must be >= 0, got {window_s}")
    ta0, ta1, tb0, tb1 = _finite_times(a, b, window_s)
    va = _velocity(a.p0_m, a.p1_m, ta0, ta1)
    vb = _velocity(b.p0_m, b.p1_m, tb0, tb1)
    # Work in times relative to A's start, so large mission clocks lose no precision.
    ref = ta0.copy()
    ta0, ta1, tb0, tb1 = ta0 - ref, ta1 - ref, tb0 - ref, tb1 - ref
    # d(tA, tB) = c + vA tA - vB tB
    c = a.p0_m - b.p0_m - va * ta0[:, None] + vb * tb0[:, None]
    w = float(window_s)
    n = len(ref)
    best = np.full(n, np.inf)
    best_ta = np.full(n, np.nan)
    best_tb = np.full(n, np.nan)

    def consider(ta_0, ta_u, tb_0, tb_u, u0, u1):
        # (tA, tB) = (ta_0 + ta_u u, tb_0 + tb_u u) for u in [u0, u1]; d = e + f u.
        ok = u0 <= u1
        e = c + va * ta_0[:, None] - vb * tb_0[:, None]
        f = va * ta_u[:, None] - vb * tb_u[:, None]
        ff = np.einsum("ij,ij->i", f, f)
        ef = np.einsum("ij,ij->i", e, f)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(ff > 0, -ef / np.where(ff > 0, ff, 1.0), u0)
        u = np.clip(u, u0, np.maximum(u0, u1))
        dist = np.linalg.norm(e + f * u[:, None], axis=1)
        better = ok & (dist < best)
        best[better] = dist[better]
        best_ta[better] = (ta_0 + ta_u * u)[better]
        best_tb[better] = (tb_0 + tb_u * u)[better]

    zero, one = np.zeros(n), np.ones(n)
    for t_a in (ta0, ta1):  # tA fixed, u = tB
        consider(t_a, zero, zero, one, np.maximum(tb0, t_a - w), np.minimum(tb1, t_a + w))
    for t_b in (tb0, tb1):  # tB fixed, u = tA
        consider(zero, one, t_b, zero, np.maximum(ta0, t_b - w), np.minimum(ta1, t_b + w))
    for shift in (w, -w):  # tA = tB + shift, u = tB
        consider(np.full(n, shift), one, zero, one, np.maximum(tb0, ta0 - shift), np.minimum(tb1, ta1 - shift))

    # The unconstrained stationary point, when the motions are not parallel and it is feasible.
    aa = np.einsum("ij,ij->i", va, va)
    bb = np.einsum("ij,ij->i", vb, vb)
    ab = np.einsum("ij,ij->i", va, vb)
    det = aa * bb - ab * ab
    solvable = det > 1e-12 * np.maximum(aa * bb, 1e-300)
    if np.any(solvable):
        ca = np.einsum("ij,ij->i", va, c)
        cb = np.einsum("ij,ij->i", vb, c)
        safe = np.where(solvable, det, 1.0)
        # Normal equations: [aa, -ab; -ab, bb] [tA, tB] = [-ca, cb].
        ta = (-ca * bb + ab * cb) / safe
        tb = (aa * cb - ab * ca) / safe
        feasible = solvable & (ta >= ta0) & (ta <= ta1) & (tb >= tb0) & (tb <= tb1) & (np.abs(ta - tb) <= w)
        dist = np.linalg.norm(c + va * ta[:, None] - vb * tb[:, None], axis=1)
        better = feasible & (dist < best)
        best[better] = dist[better]
        best_ta[better] = ta[better]
        best_tb[better] = tb[better]
    return best, best_ta + ref, best_tb + ref
