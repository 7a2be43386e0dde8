"""Figures of worlds, paths and convergence curves (matplotlib, Agg backend, no display).

`plot_paths_3d` draws the paper's Fig. 9 view: boxes as translucent cuboids (zero-thickness
plates as flat rectangles), each path as a line through its stations, starts as balls and
goals as stars. `plot_convergence` draws best-cost-per-iteration curves (Figs. 11-13).
`plot_world_top` draws the map from above (boxes shaded by height, routes as lines), which
shows what hides behind buildings in the 3D view. `save_plan_figure` puts them in one PNG for
`arrt-mav plan --png`: the 3D view, the top-down view when the map has more than
TOP_VIEW_MIN_BOXES boxes, the convergence curves (the post-optimisation step marked) and an
optional extra panel (the fleet's separation).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from arrt_mav.output_paths import write_atomically  # noqa: E402
from arrt_mav.world import Box, World  # noqa: E402

OBSTACLE_FACE_RGBA = (0.45, 0.50, 0.58, 0.16)
OBSTACLE_EDGE_RGBA = (0.25, 0.28, 0.35, 0.55)
PATH_LINE_WIDTH = 1.8
TOP_VIEW_MIN_BOXES = 20  # above this many boxes the routes hide behind buildings in 3D: add a top-down view
MIN_VERTICAL_SHARE = 0.35  # a flat map's z axis drawn at least this share of its widest side (readable ticks)

PointsLike = Mapping[str, Sequence[float] | np.ndarray] | Sequence[Sequence[float] | np.ndarray] | None


def series_colors(count: int) -> list[Any]:
    """`count` distinguishable colours: tab10; beyond ten, tab20's dark shades first, then its light ones."""
    if count <= 10:
        cmap = plt.get_cmap("tab10")
        return [cmap(i) for i in range(count)]
    cmap = plt.get_cmap("tab20")
    order = list(range(0, 20, 2)) + list(range(1, 20, 2))
    return [cmap(order[i % 20]) for i in range(count)]


def box_faces_m(box: Box) -> list[np.ndarray]:
    """The 6 faces of a box as (4, 3) corner loops; a plate's two faces coincide and still show."""
    (x0, y0, z0), (x1, y1, z1) = box.min_m, box.max_m
    return [
        np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]),  # bottom
        np.array([[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]),  # top
        np.array([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]),  # south
        np.array([[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]]),  # north
        np.array([[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]]),  # west
        np.array([[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]]),  # east
    ]


def _as_point_list(points: PointsLike, keys: Sequence[str]) -> list[np.ndarray | None]:
    """Starts/goals given per path name (mapping) or in path order (sequence)."""
    if points is None:
        return [None] * len(keys)
    if isinstance(points, Mapping):
        return [None if points.get(k) is None else np.asarray(points[k], dtype=float) for k in keys]
    listed = [np.asarray(p, dtype=float) for p in points]
    return listed + [None] * (len(keys) - len(listed))


def _new_3d_axes() -> Axes:
    fig = plt.figure(figsize=(7.5, 6.5))
    return fig.add_subplot(1, 1, 1, projection="3d")


def prism_faces_m(prism, z_range_m: tuple[float, float] | None = None) -> list[np.ndarray]:
    """The faces of a prism: one wall quad per edge of every ring (holes too), the floor and the roof
    (a roof with holes is drawn as its outer ring's polygon with the courtyard walls inside it);
    `z_range_m`: heights to clip to (the map's)."""
    z0, z1 = prism.z_min_m, prism.z_max_m
    if z_range_m is not None:
        z0, z1 = max(z0, z_range_m[0]), min(z1, z_range_m[1])
    faces = []
    for ring in (prism.polygon_m, *prism.holes_m):
        xy = np.asarray(ring, dtype=float)
        nxt = np.roll(xy, -1, axis=0)
        faces += [np.array([[*p, z0], [*q, z0], [*q, z1], [*p, z1]]) for p, q in zip(xy, nxt)]
    outer = np.asarray(prism.polygon_m, dtype=float)
    faces += [np.column_stack([outer, np.full(len(outer), z)]) for z in (z0, z1)]
    return faces


def plot_world_3d(world: World, ax: Axes) -> Axes:
    """Obstacles as translucent cuboids and prisms, and the map bounds as the axis limits."""
    faces = [face for box in world.boxes for face in box_faces_m(box)]
    z_range = (float(world.bounds_min_m[2]), float(world.bounds_max_m[2]))
    faces += [face for prism in world.prisms if prism.z_min_m <= z_range[1] for face in prism_faces_m(prism, z_range)]
    if faces:
        ax.add_collection3d(
            Poly3DCollection(faces, facecolors=OBSTACLE_FACE_RGBA, edgecolors=OBSTACLE_EDGE_RGBA, linewidths=0.6)
        )
    lo, hi = np.asarray(world.bounds_min_m, dtype=float), np.asarray(world.bounds_max_m, dtype=float)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    extent = hi - lo
    ax.set_box_aspect((extent[0], extent[1], max(extent[2], MIN_VERTICAL_SHARE * max(extent[0], extent[1]))))
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)", labelpad=2)
    ax.view_init(elev=22, azim=-58)
    return ax


def plot_paths_3d(
    world: World,
    paths: Mapping[str, np.ndarray | None],
    starts: PointsLike = None,
    goals: PointsLike = None,
    title: str = "",
    ax: Axes | None = None,
    colors: Mapping[str, Any] | None = None,
) -> Axes:
    """The world and each named path; starts as balls, goals as stars (default: path ends).

    A path that is None or empty (no path found) draws only its start and goal, if given.
    """
    ax = ax if ax is not None else _new_3d_axes()
    plot_world_3d(world, ax)
    names = list(paths)
    palette = dict(zip(names, series_colors(len(names))))
    if colors:
        palette.update(colors)
    start_list, goal_list = _as_point_list(starts, names), _as_point_list(goals, names)
    for name, start, goal in zip(names, start_list, goal_list):
        path = paths[name]
        path = np.zeros((0, 3)) if path is None else np.asarray(path, dtype=float).reshape(-1, 3)
        color = palette[name]
        if len(path):
            ax.plot(path[:, 0], path[:, 1], path[:, 2], color=color, lw=PATH_LINE_WIDTH, label=name)
            ax.scatter(path[1:-1, 0], path[1:-1, 1], path[1:-1, 2], color=color, s=9, depthshade=False)
        start = start if start is not None else (path[0] if len(path) else None)
        goal = goal if goal is not None else (path[-1] if len(path) else None)
        label = None if len(path) else name
        if start is not None:
            ax.scatter(*start, color=color, s=70, marker="o", edgecolors="black", depthshade=False, label=label)
        if goal is not None:
            ax.scatter(*goal, color=color, s=150, marker="*", edgecolors="black", linewidths=0.6, depthshade=False)
    if title:
        ax.set_title(title)
    if names:
        handles, labels = ax.get_legend_handles_labels()
        handles += [
            Line2D([], [], ls="", marker="o", color="white", markeredgecolor="black", markersize=8),
            Line2D([], [], ls="", marker="*", color="white", markeredgecolor="black", markersize=11),
        ]
        labels += ["start", "goal"]
        ax.legend(handles, labels, loc="upper left", fontsize="small", framealpha=0.85)
    return ax


def plot_world_top(
    world: World,
    paths: Mapping[str, np.ndarray | None],
    starts: PointsLike = None,
    goals: PointsLike = None,
    ax: Axes | None = None,
    colors: Mapping[str, Any] | None = None,
    title: str = "from above",
) -> Axes:
    """The map seen from above: boxes as rectangles shaded by their top (darker = taller, lower ones
    drawn first), each path as a line, starts as balls and goals as stars."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import PathPatch, Rectangle
    from matplotlib.path import Path as PolygonPath

    ax = ax if ax is not None else plt.figure(figsize=(7, 7)).add_subplot(1, 1, 1)
    lo, hi = np.asarray(world.bounds_min_m, dtype=float), np.asarray(world.bounds_max_m, dtype=float)
    shapes = [(b.max_m[2], Rectangle((b.min_m[0], b.min_m[1]), b.max_m[0] - b.min_m[0], b.max_m[1] - b.min_m[1]))
              for b in world.boxes]
    for prism in world.prisms:  # footprint with its courtyards cut out (even-odd rings)
        rings = [np.asarray(r, dtype=float) for r in (prism.polygon_m, *prism.holes_m)]
        vertices = np.concatenate([np.vstack([r, r[:1]]) for r in rings])
        codes = np.concatenate([[PolygonPath.MOVETO] + [PolygonPath.LINETO] * (len(r) - 1) + [PolygonPath.CLOSEPOLY]
                                for r in rings])
        shapes.append((prism.z_max_m, PathPatch(PolygonPath(vertices, codes))))
    shapes.sort(key=lambda shape: shape[0])
    boxes = shapes
    if boxes:
        rects = [patch for _, patch in shapes]
        tops = np.array([top for top, _ in shapes])
        patches = PatchCollection(rects, cmap="Greys", edgecolor=OBSTACLE_EDGE_RGBA, linewidth=0.5, alpha=0.75)
        patches.set_array(tops)
        patches.set_clim(lo[2], max(hi[2], lo[2] + 1e-9))
        ax.add_collection(patches)
        ax.figure.colorbar(patches, ax=ax, shrink=0.8, pad=0.02, label="obstacle top, z up (m)")
    names = list(paths)
    palette = dict(zip(names, series_colors(len(names))))
    if colors:
        palette.update(colors)
    for name, start, goal in zip(names, _as_point_list(starts, names), _as_point_list(goals, names)):
        path = paths[name]
        path = np.zeros((0, 3)) if path is None else np.asarray(path, dtype=float).reshape(-1, 3)
        if len(path):
            ax.plot(path[:, 0], path[:, 1], color=palette[name], lw=PATH_LINE_WIDTH, label=name)
        start = start if start is not None else (path[0] if len(path) else None)
        goal = goal if goal is not None else (path[-1] if len(path) else None)
        if start is not None:
            ax.scatter(start[0], start[1], color=palette[name], s=60, marker="o", edgecolors="black", zorder=3)
        if goal is not None:
            ax.scatter(goal[0], goal[1], color=palette[name], s=130, marker="*", edgecolors="black", linewidths=0.6,
                       zorder=3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.grid(True, alpha=0.25)
    if title:
        ax.set_title(title)
    return ax


def _finite_or_nan(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(list(values), dtype=float)
    return np.where(np.isfinite(arr), arr, np.nan)


def plot_convergence(
    curves: Mapping[str, Sequence[float]],
    ax: Axes | None = None,
    optimum_m: float | None = None,
    title: str = "",
    colors: Mapping[str, Any] | None = None,
    linestyles: Mapping[str, str] | None = None,
    post_optimised: Mapping[str, bool] | None = None,
) -> Axes:
    """Best cost per iteration for each named curve; iterations without a feasible path are gaps.

    A curve named in `post_optimised` ends with the cost after post-optimisation (refine and the
    global stage, not an iteration): that last step is drawn dotted, ringed and labelled."""
    if ax is None:
        ax = plt.figure(figsize=(7, 4.5)).add_subplot(1, 1, 1)
    names = list(curves)
    palette = dict(zip(names, series_colors(len(names))))
    if colors:
        palette.update(colors)
    marked_at = None
    for name in names:
        y = _finite_or_nan(curves[name])
        if len(y) == 0:
            continue
        x = np.arange(1, len(y) + 1)
        style = (linestyles or {}).get(name, "-")
        if (post_optimised or {}).get(name) and len(y) >= 2:
            ax.plot(x[:-1], y[:-1], color=palette[name], lw=1.6, ls=style, label=name,
                    marker="." if len(y) == 2 else None)
            ax.plot(x[-2:], y[-2:], color=palette[name], lw=1.4, ls=":")
            ax.scatter(x[-1:], y[-1:], s=40, facecolors="none", edgecolors=palette[name], linewidths=1.4, zorder=3)
            marked_at = len(y)
        else:
            ax.plot(x, y, color=palette[name], lw=1.6, ls=style, label=name, marker="." if len(y) == 1 else None)
    if optimum_m is not None and np.isfinite(optimum_m):
        ax.axhline(optimum_m, color="black", ls="--", lw=1.0, label=f"reference optimum {optimum_m:.2f} m")
    if marked_at is not None:
        ax.axvline(marked_at - 0.5, color="0.55", ls="--", lw=0.9)
        ax.text(marked_at - 0.5, 1.0, "post-optimisation ", transform=ax.get_xaxis_transform(), ha="right",
                va="top", fontsize="small", color="0.35")
    ax.set_xlabel("iteration (the last step: post-optimisation, ringed)" if marked_at is not None else "iteration")
    ax.set_ylabel("best cost (m)")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", framealpha=0.85)
    return ax


def png_path(path_png: str | Path) -> Path:
    """The file a PNG is written to: the path itself when it ends in .png or exists (e.g. a device,
    which the output checks then refuse), else with .png appended."""
    path = Path(path_png)
    return path if path.suffix.lower() == ".png" or path.exists() else path.with_name(path.name + ".png")


def save_figure(fig: Figure, path_png: str | Path, dpi: int = 110) -> Path:
    """Write `fig` as a PNG (creating folders) and close it; returns the file written (see `png_path`)."""
    path = png_path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:  # atomically: a failed write keeps the PNG it was to replace
        write_atomically([(path, lambda temporary: fig.savefig(temporary, dpi=dpi, bbox_inches="tight", format="png"))])
    finally:
        plt.close(fig)
    return path


def save_plan_figure(
    path_png: str | Path,
    world: World,
    results_by_vehicle: Mapping[str, Any],
    title: str = "",
    starts: PointsLike = None,
    goals: PointsLike = None,
    routes: Mapping[str, np.ndarray] | None = None,
    extra_panel: Callable[[Axes, Axes], None] | None = None,
    post_optimised: Mapping[str, bool] | None = None,
) -> Path:
    """One PNG: the 3D view of every vehicle's path, from above too on a map of many boxes, and their
    convergence curves (`post_optimised` per vehicle id: the curve's last point is post-optimisation).

    `results_by_vehicle` maps a vehicle id to its PlanResult (anything with `path_m`,
    `cost_m`, `status` and `convergence`). Starts/goals default to each path's ends; give
    them for vehicles without a path so their endpoints still show. `routes` (per vehicle id)
    replaces the drawn path, e.g. by the flown route with its takeoff and landing.
    `extra_panel(ax3d, ax)` draws into the 3D view and a third panel (the fleet's separation).
    """
    top_view = len(world.obstacles) > TOP_VIEW_MIN_BOXES
    if top_view:  # two rows: the views above, the curves below
        fig = plt.figure(figsize=(15.0, 12.4))
        grid = fig.add_gridspec(2, 2, hspace=0.22, wspace=0.22)
        ax3d, ax_top = fig.add_subplot(grid[0, 0], projection="3d"), fig.add_subplot(grid[0, 1])
        ax_conv = fig.add_subplot(grid[1, 0])
        ax_extra = fig.add_subplot(grid[1, 1]) if extra_panel is not None else None
    else:
        panels = 3 if extra_panel is not None else 2
        fig = plt.figure(figsize=(7.5 * panels, 6.2))
        grid = fig.add_gridspec(1, panels, wspace=0.32)  # room for the 3D view's z label
        ax3d, ax_top = fig.add_subplot(grid[0, 0], projection="3d"), None
        ax_conv = fig.add_subplot(grid[0, 1])
        ax_extra = fig.add_subplot(grid[0, 2]) if extra_panel is not None else None
    names = list(results_by_vehicle)
    post = {}
    colors = dict(zip(names, series_colors(len(names))))
    paths: dict[str, np.ndarray | None] = {}
    curves: dict[str, Sequence[float]] = {}
    for vid in names:
        result = results_by_vehicle[vid]
        ok = getattr(result, "status", "ok") == "ok"
        cost = float(getattr(result, "cost_m", float("nan")))
        label = f"{vid}: {cost:.2f} m" if ok and np.isfinite(cost) else f"{vid}: no path"
        drawn = routes.get(vid) if routes is not None else result.path_m
        paths[label] = np.asarray(drawn) if ok and drawn is not None else None
        curves[label] = tuple(getattr(result, "convergence", ()) or ())
        post[label] = bool((post_optimised or {}).get(vid)) and ok
        colors[label] = colors.pop(vid)
    starts_l = _as_point_list(starts, names)
    goals_l = _as_point_list(goals, names)
    labels = list(paths)
    plot_paths_3d(
        world,
        paths,
        starts=dict(zip(labels, starts_l)),
        goals=dict(zip(labels, goals_l)),
        title="paths",
        ax=ax3d,
        colors=colors,
    )
    if ax_top is not None:
        plot_world_top(world, paths, dict(zip(labels, starts_l)), dict(zip(labels, goals_l)), ax=ax_top, colors=colors)
    plot_convergence(curves, ax=ax_conv, title="convergence", colors=colors, post_optimised=post)
    if extra_panel is not None:
        extra_panel(ax3d, ax_extra)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path_png)
