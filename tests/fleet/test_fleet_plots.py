"""The fleet's pictures: separation over time and the closest-approach marks."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from arrt_mav.fleet.plots import draw_fleet, separation_over_time
from arrt_mav.fleet.timing import SpeedModel, schedule


def _crossing(delay_s):
    a = schedule("a", np.array([[0, 50, 10], [100, 50, 10.0]]), SpeedModel(5.0, 2.0))
    b = schedule("b", np.array([[50, 0, 10], [50, 100, 10.0]]), SpeedModel(5.0, 2.0), delay_s)
    return [a, b]


def test_separation_over_time_is_the_pairwise_distance_on_schedule():
    t, smallest = separation_over_time(_crossing(0.0), samples=201)
    # both reach the centre at t = 10 s; at time t they are |(5t - 50, 50 - 5t)| apart
    expected = np.hypot(5 * np.minimum(t, 20) - 50, 50 - 5 * np.minimum(t, 20))
    assert smallest == pytest.approx(expected, abs=1e-9)


def test_draw_fleet_marks_both_vehicles_and_draws_the_panel(tmp_path):
    fig = plt.figure()
    ax3d = fig.add_subplot(1, 2, 1, projection="3d")
    ax = fig.add_subplot(1, 2, 2)
    draw_fleet(ax3d, ax, _crossing(3.0), separation_m=5.0, time_margin_s=1.0)
    assert len(ax3d.collections) == 2  # one cross per vehicle
    labels = [line.get_label() for line in ax.get_lines()]
    assert any(label.startswith("separation_m") for label in labels) and any("margin" in label for label in labels)
    fig.savefig(tmp_path / "fleet.png")
    plt.close(fig)
    assert (tmp_path / "fleet.png").stat().st_size > 0
