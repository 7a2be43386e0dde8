"""Fig. 9 panels (bench/figures.py paths_figure): labelled axes and text readable at the saved size."""

from __future__ import annotations

from pathlib import Path

import pytest

from arrt_mav import plots
from arrt_mav.bench import figures
from arrt_mav.bench.runner import run_bench
from arrt_mav.world import load_mission
from test_bench import MISSION_YAML, THIS_MODULE  # registers the throwaway planners


@pytest.fixture()
def result(tmp_path: Path):
    path = tmp_path / "bench-test.yaml"
    path.write_text(MISSION_YAML)
    return run_bench([load_mission(path)], ["test-jitter", "test-wide"], [(4, 3)], runs=1, jobs=1,
                     out_dir=tmp_path / "out", refine=False, time_limit_s=None, progress=False, figures=False,
                     planner_modules=[THIS_MODULE])


def test_paths_panels_have_axis_labels_and_readable_text(result, tmp_path, monkeypatch):
    saved = []
    real_save = plots.save_figure

    def keep(fig, path_png, dpi=110):
        saved.append((fig, dpi))
        return real_save(fig, path_png, dpi)

    monkeypatch.setattr(plots, "save_figure", keep)
    out = figures.paths_figure(result, "bench-test", (4, 3), tmp_path / "paths.png")
    assert out is not None and out.stat().st_size > 5000
    (fig, dpi), = saved
    panels = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(panels) == 2 and dpi >= 100
    for ax in panels:
        assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x east (m)", "y north (m)", "z up (m)")
        sizes = [ax.xaxis.label.get_fontsize(), ax.title.get_fontsize()]
        sizes += [t.get_fontsize() for t in ax.get_legend().get_texts()]
        sizes += [t.get_fontsize() for t in ax.get_xticklabels()]
        assert min(sizes) >= 8


def test_a_map_of_many_boxes_gets_a_top_down_view_under_each_3d_panel(tmp_path, monkeypatch):
    # 24 pillars (more than plots.TOP_VIEW_MIN_BOXES): routes would hide behind them in 3D alone.
    pillars = "\n".join(f"  - {{name: p{i}, min: [{4 + 5 * (i % 6)}, {8 + 6 * (i // 6)}, 0], "
                        f"max: [{6 + 5 * (i % 6)}, {10 + 6 * (i // 6)}, {4 + i % 5}]}}" for i in range(24))
    path = tmp_path / "pillars.yaml"
    path.write_text(MISSION_YAML.replace("name: bench-test", "name: pillars").replace(
        "obstacles:\n  - {name: pillar, min: [30, 2, 0], max: [34, 6, 20]}", "obstacles:\n" + pillars))
    mission = load_mission(path)
    assert len(mission.world.boxes) > plots.TOP_VIEW_MIN_BOXES
    result = run_bench([mission], ["test-jitter", "test-wide"], [(4, 3)], runs=1, jobs=1, out_dir=tmp_path / "out",
                       refine=False, time_limit_s=None, progress=False, figures=False, planner_modules=[THIS_MODULE])
    saved = []
    real_save = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda fig, path_png, dpi=110: saved.append(fig) or real_save(fig, path_png, dpi))
    out = figures.paths_figure(result, "pillars", (4, 3), tmp_path / "paths.png")
    fig, = saved
    panels_3d = [ax for ax in fig.axes if ax.name == "3d"]
    tops = [ax for ax in fig.axes if ax.name != "3d" and ax.get_title().endswith("from above")]
    assert out is not None and len(panels_3d) == 2 and len(tops) == 2
    for top, panel in zip(tops, panels_3d):
        assert (top.get_xlabel(), top.get_ylabel()) == ("x east (m)", "y north (m)")
        assert top.get_position().y1 < panel.get_position().y0  # beneath its 3D panel, not overlapping it
    assert [len(top.get_lines()) for top in tops] == [1, 0]  # test-jitter finds b's route, test-wide none here
