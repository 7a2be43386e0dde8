"""Benchmark figures, after the paper's Figs. 9 and 11-14, one PNG per map and config.

- convergence_<map>_<config>.png: per UAV, each algorithm's median best-so-far cost per
  iteration over its valid runs (Figs. 11-13), with the reference optimum dashed.
- boxplot_<map>_<config>.png: per UAV (one row each), box plots of the valid runs' costs per algorithm
  (Fig. 14), the reference optimum dashed and the paper's best marked x.
- paths_<map>_<config>.png: per algorithm, its best run for each UAV in 3D (Fig. 9).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from arrt_mav import plots
from arrt_mav.bench import paper_tables as paper
from arrt_mav.bench.records import BenchResult, Config
from arrt_mav.bench.tables import config_label, group_cells, is_paper_map, label

PATHS_GRID_COLUMNS = 4
PANEL_TEXT_PT = 8  # ticks, axis labels and legends of the Fig. 9 panels
PANEL_TITLE_PT = 11


def _algorithm_colors(result: BenchResult) -> dict[str, object]:
    return dict(zip((label(a) for a in result.algorithms), plots.series_colors(len(result.algorithms))))


def algorithm_linestyle(algorithm: str) -> str:
    """Solid: Adapted-RRT; dashed: waypoint metaheuristics; dotted: RRT family; dash-dot: OMPL and others."""
    if algorithm.startswith("adapted-rrt"):
        return "-"
    if algorithm in ("gwo", "igwo", "exgwo", "pso", "woa", "iba"):
        return "--"
    if algorithm in ("bpib-rrt-star", "tgsrt", "rrt-star"):
        return ":"
    return "-."


def median_convergence(curves: list[tuple[float, ...]]) -> np.ndarray:
    """Per-iteration median over runs of best-so-far cost; inf (nothing feasible yet) counts as missing."""
    curves = [c for c in curves if len(c)]
    if not curves:
        return np.zeros(0)
    length = min(len(c) for c in curves)
    stack = np.array([c[:length] for c in curves], dtype=float)
    stack[~np.isfinite(stack)] = np.nan
    out = np.full(length, np.nan)
    has_value = ~np.all(np.isnan(stack), axis=0)
    out[has_value] = np.nanmedian(stack[:, has_value], axis=0)
    return out


def convergence_figure(result: BenchResult, map_name: str, config: Config, path_png: Path) -> Path | None:
    vehicles = result.vehicles[map_name]
    colors = _algorithm_colors(result)
    fig, axes = plt.subplots(1, len(vehicles), figsize=(5.6 * len(vehicles), 4.6), squeeze=False)
    drawn = False
    for ax, v in zip(axes[0], vehicles):
        curves, post = {}, {}
        for a in result.algorithms:
            runs = [r.convergence for r in result.records if r.case == (map_name, v) and r.algorithm == a and r.config == config and r.valid]
            curve = median_convergence(runs)
            if len(curve) > 1:
                curves[label(a)] = curve
                post[label(a)] = len(curve) == config[1] + 1  # one past the iterations: the post-optimised cost
        drawn |= bool(curves)
        plots.plot_convergence(
            curves, ax=ax, optimum_m=result.optima_m.get((map_name, v)), title=f"{v}", colors=colors,
            linestyles={label(a): algorithm_linestyle(a) for a in result.algorithms}, post_optimised=post,
        )
        if math.isfinite(result.optima_m.get((map_name, v), math.nan)):
            ax.set_title(f"{v} (optimum {result.optima_m[(map_name, v)]:.2f} m)")
    if not drawn:
        plt.close(fig)
        return None
    by_label: dict[str, object] = {}
    for ax in axes[0]:
        for handle, text in zip(*ax.get_legend_handles_labels()):
            if not text.startswith("reference"):
                by_label.setdefault(text, handle)
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    fig.legend(list(by_label.values()) + [plt.Line2D([], [], color="black", ls="--")], list(by_label) + ["reference optimum"],
               loc="center left", bbox_to_anchor=(0.87, 0.5), fontsize="small")
    fig.tight_layout(rect=(0.0, 0.0, 0.87, 0.95))
    fig.suptitle(f"{result.missions[map_name].name}: median convergence over {result.runs} runs, "
                 f"population {config[0]}, iterations {config[1]}")
    return plots.save_figure(fig, path_png)


def _cost_range(values: list[float]) -> tuple[float, float]:
    """y-limits around our costs and the optimum, so the boxes stay readable."""
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if not len(finite):
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    pad = max(0.06 * (hi - lo), 0.01 * abs(hi), 0.5)
    return lo - pad, hi + pad


def _mark_paper_best(ax: plt.Axes, positions: np.ndarray, paper_best: np.ndarray, top_m: float) -> None:
    """The paper's best cost: an x when it fits the axis, else a caret at the top with its value."""
    inside = np.isfinite(paper_best) & (paper_best <= top_m)
    above = np.isfinite(paper_best) & (paper_best > top_m)
    if inside.any():
        ax.scatter(positions[inside], paper_best[inside], marker="x", color="tab:blue", zorder=3, label="paper best")
    if above.any():
        ax.scatter(positions[above], np.full(above.sum(), top_m), marker="^", color="tab:blue", zorder=3,
                   clip_on=False, label="paper best (above, value shown)")
        for x, value in zip(positions[above], paper_best[above]):
            ax.annotate(f"{value:g}", (x, top_m), textcoords="offset points", xytext=(0, -12), ha="center",
                        fontsize="x-small", color="tab:blue")


def boxplot_figure(result: BenchResult, map_name: str, config: Config, path_png: Path) -> Path | None:
    vehicles = result.vehicles[map_name]
    with_paper = is_paper_map(result, map_name)
    width = max(6.0, 0.6 * len(result.algorithms) + 2.0)
    fig, axes = plt.subplots(len(vehicles), 1, figsize=(width, 3.0 * len(vehicles) + 1.2), squeeze=False, sharex=True)
    drawn = False
    for ax, v in zip(axes[:, 0], vehicles):
        data, names, paper_best = [], [], []
        for a in result.algorithms:
            costs = [r.cost_m for r in result.records if r.case == (map_name, v) and r.algorithm == a and r.config == config and r.valid]
            data.append(costs if costs else [math.nan])
            names.append(label(a))
            pc = paper.paper_cost(map_name, v, a, *config) if with_paper else None
            paper_best.append(pc.best if pc else math.nan)
        drawn |= any(np.isfinite(d).any() for d in map(np.asarray, data))
        positions = np.arange(1, len(data) + 1)
        ax.boxplot(data, positions=positions, widths=0.6, medianprops={"color": "red"}, showfliers=True)
        opt = result.optima_m.get((map_name, v), math.nan)
        if math.isfinite(opt):
            ax.axhline(opt, color="black", ls="--", lw=1.0, label=f"reference optimum {opt:.2f} m")
        lo_m, hi_m = _cost_range([c for d in data for c in d] + [opt])
        ax.set_ylim(lo_m, hi_m)
        if with_paper:
            _mark_paper_best(ax, positions, np.asarray(paper_best, dtype=float), hi_m)
        ax.set_xticks(positions, names, rotation=45, ha="right", fontsize="small")
        ax.set_ylabel(f"{v} cost (m)")
        ax.grid(True, axis="y", alpha=0.3)
        if ax is axes[0][0] and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if not drawn:
        plt.close(fig)
        return None
    fig.suptitle(f"{result.missions[map_name].name}: costs of {result.runs} runs, "
                 f"population {config[0]}, iterations {config[1]}")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))
    return plots.save_figure(fig, path_png)


def paths_figure(result: BenchResult, map_name: str, config: Config, path_png: Path) -> Path | None:
    """Fig. 9: each algorithm's best run per vehicle in 3D; on a map of more than
    `plots.TOP_VIEW_MIN_BOXES` boxes, where routes hide behind buildings, each 3D panel has the
    same routes seen from above beneath it."""
    cells = group_cells(result)
    mission = result.missions[map_name]
    vehicles = result.vehicles[map_name]
    algorithms = [a for a in result.algorithms if any((map_name, v, a, *config) in cells for v in vehicles)]
    if not algorithms:
        return None
    top_view = len(mission.world.boxes) > plots.TOP_VIEW_MIN_BOXES
    views = 2 if top_view else 1  # figure rows per row of algorithms
    cols = min(PATHS_GRID_COLUMNS, len(algorithms))
    rows = math.ceil(len(algorithms) / cols)
    fig = plt.figure(figsize=(5.4 * cols, 5.0 * rows * views))
    starts = {v.id: v.start_m for v in mission.vehicles}
    goals = {v.id: v.goal_m for v in mission.vehicles}
    for i, a in enumerate(algorithms):
        ax = fig.add_subplot(rows * views, cols, (i // cols) * views * cols + i % cols + 1, projection="3d")
        paths, s_by, g_by = {}, {}, {}
        for v in vehicles:
            stats = cells.get((map_name, v, a, *config))
            rec = stats.best_record if stats else None
            name = f"{v} {rec.cost_m:.1f} m" if rec else f"{v} none"
            paths[name] = np.array(rec.path_m) if rec else None
            s_by[name], g_by[name] = starts[v], goals[v]
        plots.plot_paths_3d(mission.world, paths, starts=s_by, goals=g_by, title=label(a), ax=ax)
        # readable at the saved size: axis labels kept (x east, y north, z up, metres), text >= 8 pt
        ax.title.set_fontsize(PANEL_TITLE_PT)
        for axis_label in (ax.xaxis.label, ax.yaxis.label, ax.zaxis.label):
            axis_label.set_fontsize(PANEL_TEXT_PT)
        ax.tick_params(labelsize=PANEL_TEXT_PT, pad=1)
        for text in ax.get_legend().get_texts():
            text.set_fontsize(PANEL_TEXT_PT)
        if top_view:
            ax_top = fig.add_subplot(rows * views, cols, (i // cols) * views * cols + cols + i % cols + 1)
            plots.plot_world_top(mission.world, paths, starts=s_by, goals=g_by, ax=ax_top,
                                 title=f"{label(a)}, from above")
            ax_top.title.set_fontsize(PANEL_TITLE_PT)
            for axis_label in (ax_top.xaxis.label, ax_top.yaxis.label):
                axis_label.set_fontsize(PANEL_TEXT_PT)
            ax_top.tick_params(labelsize=PANEL_TEXT_PT)
    fig.suptitle(f"{mission.name}: best run of each algorithm, population {config[0]}, iterations {config[1]}",
                 fontsize=PANEL_TITLE_PT + 2)
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.04, top=1.0 - 0.8 / fig.get_figheight(), wspace=0.12,
                        hspace=0.18 + 0.1 * (views - 1))
    return plots.save_figure(fig, path_png, dpi=110)


def write_all_figures(result: BenchResult, fig_dir: Path) -> list[Path]:
    written: list[Path] = []
    for map_name in result.maps:
        for config in result.configs:
            tag = f"{map_name}_{config_label(config)}"
            for make, stem in ((convergence_figure, "convergence"), (boxplot_figure, "boxplot"), (paths_figure, "paths")):
                path = make(result, map_name, config, fig_dir / f"{stem}_{tag}.png")
                if path is not None:
                    written.append(path)
    return written
