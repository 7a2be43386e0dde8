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
