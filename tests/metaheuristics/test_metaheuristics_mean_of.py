"""Eqs. 15 and 18 in both readings: the mean of the new positions (DESIGN.md decision 8) or, as
printed, of the current ones."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.metaheuristics import OPTIMIZERS
from arrt_mav.metaheuristics.exgwo import ExGWOOptimizer, exgwo_update
from arrt_mav.metaheuristics.igwo import IGWOOptimizer, cascade_mean_of_current, igwo_update


def test_current_reading_averages_the_current_positions():
    wolves = np.array([[0.0, 0.0], [2.0, 4.0], [4.0, 8.0], [10.0, 0.0]])
    new = np.full_like(wolves, np.nan)
    new[0] = [1.0, 1.0]
    cascade_mean_of_current(new, wolves, 1)
    np.testing.assert_allclose(new[1:], [[0.0, 0.0], [1.0, 2.0], [2.0, 4.0]])


def test_igwo_readings_differ_only_after_the_first_wolf():
    wolves = np.random.default_rng(0).uniform(0, 10, (6, 3))
    alpha = wolves[0] * 0.5
    new = igwo_update(wolves, alpha, 1.2, np.random.default_rng(1), "new")
    cur = igwo_update(wolves, alpha, 1.2, np.random.default_rng(1), "current")
    np.testing.assert_array_equal(new[0], cur[0])
    assert np.allclose(new[1:], new[0])  # the new-positions reading collapses the pack onto wolf 1
    np.testing.assert_allclose(cur[3], wolves[:3].mean(axis=0))  # the printed reading keeps its spread


def test_exgwo_current_reading_keeps_the_leaders_and_averages_current():
    wolves = np.random.default_rng(2).uniform(0, 10, (7, 2))
    leaders = wolves[:3] * 0.9
    new = exgwo_update(wolves, leaders, 0.8, np.random.default_rng(3), "new")
    cur = exgwo_update(wolves, leaders, 0.8, np.random.default_rng(3), "current")
    np.testing.assert_array_equal(new[:3], cur[:3])
    np.testing.assert_allclose(cur[5], wolves[:5].mean(axis=0))


def test_optimisers_default_to_the_printed_reading_and_accept_both():
    assert OPTIMIZERS["igwo"]().mean_of == "current" and OPTIMIZERS["exgwo"]().mean_of == "current"
    sphere = lambda x: np.sum((x - 1.0) ** 2, axis=1)  # noqa: E731
    lo, hi = np.full(4, -5.0), np.full(4, 5.0)
    for cls in (IGWOOptimizer, ExGWOOptimizer):
        best = {}
        for reading in ("new", "current"):
            result = cls(mean_of=reading).minimize(sphere, lo, hi, 10, 30, np.random.default_rng(0))
            assert result.best_f < sphere(np.zeros((1, 4)))[0]
            best[reading] = result.best_f
        assert best["new"] != best["current"]  # the reading reaches the pack: same seed, other search
    with pytest.raises(ValueError, match="mean_of"):
        IGWOOptimizer(mean_of="old")
    with pytest.raises(ValueError, match="mean_of"):
        igwo_update(np.zeros((4, 2)), np.zeros(2), 1.0, np.random.default_rng(0), "both")
