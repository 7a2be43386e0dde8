"""Plots write real PNGs without a display, for worlds with boxes, plates and missing paths."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from arrt_mav.planners.base import PlanResult, no_path
from arrt_mav.plots import box_faces_m, plot_convergence, plot_paths_3d, save_figure, save_plan_figure
from arrt_mav.world import Box, World

WORLD = World(
    (0.0, 0.0, 0.0),
    (50.0, 50.0, 30.0),
    (Box("block", (10.0, 10.0, 0.0), (20.0, 25.0, 18.0)), Box("plate", (30.0, 5.0, 0.0), (30.0, 40.0, 25.0))),
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _ok(path: list[list[float]]) -> PlanResult:
    p = np.array(path, dtype=float)
    cost = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return PlanResult("ok", p, cost, (cost + 20, cost + 5, cost, cost), 0.01)


def _is_png(path: Path) -> bool:
    return path.stat().st_size > 5000 and path.read_bytes()[:8] == PNG_MAGIC


def test_backend_is_headless() -> None:
    assert matplotlib.get_backend().lower() == "agg"


def test_plate_faces_are_flat_but_present() -> None:
    faces = box_faces_m(WORLD.boxes[1])
    assert len(faces) == 6 and all(f.shape == (4, 3) for f in faces)
    assert np.all(faces[4][:, 0] == 30.0) and np.all(faces[5][:, 0] == 30.0)


def test_paths_3d_and_convergence_write_pngs(tmp_path: Path) -> None:
    paths = {"uav1": np.array([[0, 0, 0], [25, 5, 25], [50, 50, 30]], dtype=float), "uav2": None}
    ax = plot_paths_3d(WORLD, paths, starts={"uav2": [0, 45, 0]}, goals={"uav2": [45, 0, 10]}, title="3D")
    assert ax.get_title() == "3D"
    assert _is_png(save_figure(ax.figure, tmp_path / "paths.png"))
    ax = plot_convergence({"a": [float("inf"), 90.0, 80.0], "b": [100.0, 85.0, 85.0], "empty": []}, optimum_m=75.0)
    assert len(ax.get_lines()) == 3  # two curves and the optimum
    assert _is_png(save_figure(ax.figure, tmp_path / "sub" / "conv.png"))
    assert plt.get_fignums() == []  # save_figure closes what it saved


def test_save_plan_figure_has_both_panels(tmp_path: Path) -> None:
    results = {"uav1": _ok([[0, 0, 0], [25, 30, 28], [50, 50, 30]]), "uav2": no_path(0.1)}
    out = save_plan_figure(
        tmp_path / "plan.png", WORLD, results, "test mission",
        starts={"uav1": [0, 0, 0], "uav2": [0, 45, 0]}, goals={"uav1": [50, 50, 30], "uav2": [45, 0, 10]},
    )
    assert out == tmp_path / "plan.png" and _is_png(out)


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("map_name, panels", [("paper-small", 2), ("hard-city-100", 3)])
def test_plan_figure_labels_do_not_overlap_and_many_boxes_add_a_top_view(tmp_path, map_name, panels):
    """The 3D view's z label stays clear of the convergence panel; a map of many boxes gets a view from above;
    the post-optimisation step is marked on the curve."""
    import matplotlib.pyplot as plt

    from arrt_mav import plots
    from arrt_mav.planners.base import PlanResult
    from arrt_mav.resources import shipped_mission
    from arrt_mav.world import load_mission

    mission = load_mission(shipped_mission(map_name))
    results = {v.id: PlanResult("ok", np.array([v.start_m, v.goal_m]), 1.0, (5.0, 4.0, 3.0, 2.0), 0.1)
               for v in mission.vehicles}
    seen = {}
    real_save = plots.save_figure

    def check_then_save(fig, path, dpi=110):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax3d = next(a for a in fig.axes if a.name == "3d")
        conv = next(a for a in fig.axes if a.get_title() == "convergence")
        seen["overlap"] = _overlap(ax3d.zaxis.label.get_window_extent(renderer), conv.get_tightbbox(renderer))
        seen["titles"] = [a.get_title() for a in fig.axes]
        seen["marked"] = any(t.get_text().startswith("post-optimisation") for t in conv.texts)
        return real_save(fig, path, dpi)

    plots.save_figure = check_then_save
    try:
        out = plots.save_plan_figure(tmp_path / "f.png", mission.world, results, "t",
                                     post_optimised={v.id: True for v in mission.vehicles})
    finally:
        plots.save_figure = real_save
    assert out.is_file()
    assert not seen["overlap"]
    assert ("from above" in seen["titles"]) == (panels == 3)
    assert seen["marked"]
