"""Pictures of a fleet: each vehicle's closest approach in the 3D view, and separation over time.

`draw_fleet(ax3d, ax, routes, separation_m, time_margin_s)` adds to a 3D axes a cross at each
vehicle's position at its closest approach to any other (a dotted line joins the mission's closest
pair) and draws on a 2D axes the smallest distance between any two vehicles against time, flown
exactly on schedule, beside separation_m and the closest approach with the margin applied.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib.axes import Axes

from arrt_mav.fleet.conflicts import closest_pairs, min_separation
from arrt_mav.fleet.timing import TimedRoute


def separation_over_time(routes: Sequence[TimedRoute], samples: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """(times_s, the smallest pairwise distance at each), on schedule, no margin."""
    begin = min(r.start_time_s for r in routes)
    end = max(r.end_time_s for r in routes)
    t = np.linspace(begin, end if end > begin else begin + 1.0, samples)
    positions = np.stack([r.positions_at(t) for r in routes])  # (V, T, 3)
    smallest = np.full(len(t), np.inf)
    for i in range(len(routes) - 1):
        gaps = np.linalg.norm(positions[i + 1 :] - positions[i], axis=2)  # (V - i - 1, T)
        smallest = np.minimum(smallest, gaps.min(axis=0))
    return t, smallest


def draw_fleet(ax3d: Axes, ax: Axes, routes: Sequence[TimedRoute], separation_m: float, time_margin_s: float) -> None:
    routes = list(routes)
    if len(routes) < 2:
        ax.text(0.5, 0.5, "one vehicle: no separation to show", ha="center", va="center", transform=ax.transAxes)
        return
    pairs = closest_pairs(routes, reach_m=10 * separation_m, time_margin_s=time_margin_s)
    marked: set[str] = set()
    for pair in pairs:  # nearest first: each vehicle marked at its own closest approach
        for vid, point in ((pair.vehicle_a, pair.point_a_m), (pair.vehicle_b, pair.point_b_m)):
            if vid not in marked:
                marked.add(vid)
                ax3d.scatter(*point, marker="x", s=40, color="crimson")
    closest = min_separation(routes, time_margin_s)
    if closest is not None:
        a, b = np.array(closest.point_a_m), np.array(closest.point_b_m)
        ax3d.plot(*np.stack([a, b]).T, linestyle=":", color="crimson", linewidth=1.5,
                  label=f"closest: {closest.vehicle_a}-{closest.vehicle_b} {closest.distance_m:.2f} m")
        ax3d.legend(loc="upper left", fontsize=7)
    t, smallest = separation_over_time(routes)
    ax.plot(t, smallest, color="tab:blue", label="closest pair, on schedule")
    ax.axhline(separation_m, color="crimson", linestyle="--", label=f"separation_m = {separation_m:g} m")
    if closest is not None:
        ax.axhline(closest.distance_m, color="tab:orange", linestyle=":",
                   label=f"closest with ±{time_margin_s:g} s margin: {closest.distance_m:.2f} m")
    ax.set_xlabel("time from mission start (s)")
    ax.set_ylabel("smallest distance between two vehicles (m)")
    ax.set_ylim(bottom=0)
    ax.set_title("separation over time")
    ax.legend(fontsize=7)
