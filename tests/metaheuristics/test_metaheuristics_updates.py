"""One-step update rules: GWO (Eqs. 6-11), I-GWO (Eqs. 13-15), Ex-GWO (Eqs. 16-18).

Each rule gets a step worked out by hand with a scripted random source, and a replay of a
real seeded Generator against a loop written straight from the equations.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arrt_mav.metaheuristics.exgwo import exgwo_update
from arrt_mav.metaheuristics.gwo import gwo_update, select_leaders
from arrt_mav.metaheuristics.igwo import cascade_mean, igwo_update


class ScriptedRng:
    """Hands out preset arrays from ``random(shape)``, checking the documented shapes."""

    def __init__(self, *draws: np.ndarray) -> None:
        self._draws = [np.asarray(x, dtype=float) for x in draws]

    def random(self, size):
        draw = self._draws.pop(0)
        assert draw.shape == np.empty(size).shape, (draw.shape, size)
        return draw.copy()

    def exhausted(self) -> bool:
        return not self._draws


def _encircle_scalar(prey: float, x: float, a: float, r1: float, r2: float) -> float:
    big_a = 2 * a * r1 - a  # Eq. 6
    big_c = 2 * r2  # Eq. 7
    dist = abs(big_c * prey - x)  # Eq. 4 / 9 / 13 / 16
    return prey - big_a * dist  # Eq. 5 / 10 / 14 / 17


# ---------------------------------------------------------------- GWO


def test_gwo_hand_computed_step() -> None:
    # a = 1, r1 = 0.75 -> A = 0.5; r2 = 0.5 -> C = 1.
    # wolf 0: X1 = 1 - 0.5*|1-0| = 0.5, X2 = 2 - 0.5*|2-0| = 1, X3 = 4 - 0.5*|4-0| = 2
    # wolf 3: X1 = 1 - 0.5*|1-3| = 0,   X2 = 2 - 0.5*|2-3| = 1.5, X3 = 4 - 0.5*|4-3| = 3.5
    rng = ScriptedRng(np.full((3, 2, 1), 0.75), np.full((3, 2, 1), 0.5))
    new = gwo_update(np.array([[0.0], [3.0]]), np.array([[1.0], [2.0], [4.0]]), 1.0, rng)
    np.testing.assert_allclose(new, [[3.5 / 3], [5.0 / 3]])
    assert rng.exhausted()


def test_gwo_leader_axis_is_alpha_beta_delta() -> None:
    # Only beta's encircling moves (A = 1 for beta, 0 for alpha and delta):
    # a = 1, r1 = 1 -> A = 1; r1 = 0.5 -> A = 0. r2 = 0.5 -> C = 1.
    r1 = np.array([[[0.5]], [[1.0]], [[0.5]]])
    rng = ScriptedRng(r1, np.full((3, 1, 1), 0.5))
    new = gwo_update(np.array([[0.0]]), np.array([[3.0], [6.0], [9.0]]), 1.0, rng)
    # X1 = 3, X2 = 6 - 1*|6 - 0| = 0, X3 = 9 -> mean 4
    np.testing.assert_allclose(new, [[4.0]])


def test_gwo_replays_a_seeded_generator() -> None:
    positions = np.random.default_rng(11).uniform(-5, 5, (4, 3))
    leaders = np.random.default_rng(12).uniform(-5, 5, (3, 3))
    a = 1.3
    new = gwo_update(positions, leaders, a, np.random.default_rng(7))

    replay = np.random.default_rng(7)
    r1 = replay.random((3, 4, 3))
    r2 = replay.random((3, 4, 3))
    expected = np.empty((4, 3))
    for i in range(4):
        for j in range(3):
            xs = [
                _encircle_scalar(leaders[k, j], positions[i, j], a, r1[k, i, j], r2[k, i, j])
                for k in range(3)
            ]
            expected[i, j] = (xs[0] + xs[1] + xs[2]) / 3  # Eq. 11
    np.testing.assert_allclose(new, expected, rtol=1e-12, atol=1e-12)


def test_gwo_a_zero_lands_on_leader_mean() -> None:
    positions = np.random.default_rng(1).normal(size=(6, 4))
    leaders = np.random.default_rng(2).normal(size=(3, 4))
    new = gwo_update(positions, leaders, 0.0, np.random.default_rng(3))
    np.testing.assert_allclose(new, np.broadcast_to(leaders.mean(axis=0), (6, 4)))


def test_gwo_shapes_and_inputs_untouched() -> None:
    positions = np.random.default_rng(1).normal(size=(5, 2))
    leaders = positions[:3].copy()
    before = (positions.copy(), leaders.copy())
    new = gwo_update(positions, leaders, 1.0, np.random.default_rng(0))
    assert new.shape == (5, 2)
    assert new is not positions
    np.testing.assert_array_equal(positions, before[0])
    np.testing.assert_array_equal(leaders, before[1])
    again = gwo_update(positions, leaders, 1.0, np.random.default_rng(0))
    np.testing.assert_array_equal(new, again)


def test_gwo_rejects_bad_arguments() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="leaders must have shape"):
        gwo_update(np.zeros((4, 2)), np.zeros((2, 2)), 1.0, rng)
    with pytest.raises(ValueError, match="a must be"):
        gwo_update(np.zeros((4, 2)), np.zeros((3, 2)), -0.1, rng)
    with pytest.raises(ValueError, match="2-D"):
        gwo_update(np.zeros(4), np.zeros((3, 4)), 1.0, rng)
    with pytest.raises(ValueError, match="finite"):
        gwo_update(np.full((2, 2), np.nan), np.zeros((3, 2)), 1.0, rng)


def test_select_leaders_keeps_the_best_so_far() -> None:
    archive = np.array([[0.0], [1.0], [2.0]])
    archive_f = np.array([0.0, 1.0, 2.0])
    pack = np.array([[5.0], [0.5], [9.0]])
    pack_f = np.array([5.0, 0.5, 9.0])
    leaders, f = select_leaders(archive, archive_f, pack, pack_f)
    np.testing.assert_array_equal(leaders, [[0.0], [0.5], [1.0]])
    np.testing.assert_array_equal(f, [0.0, 0.5, 1.0])
    # Fewer than three candidates: the best ones repeat.
    leaders, f = select_leaders(pack[:0], pack_f[:0], pack[:2], pack_f[:2])
    np.testing.assert_array_equal(f, [0.5, 5.0, 0.5])


# ---------------------------------------------------------------- I-GWO


def test_igwo_hand_computed_step() -> None:
    # a = 1.5; r1 = [0.5, 1] -> A = [0, 1.5]; r2 = [0.25, 0.75] -> C = [0.5, 1.5].
    # wolf 1: D = |C*alpha - X1| = |[0.5, -3] - [0, 0]| = [0.5, 3]
    #         X1' = alpha - A*D = [1 - 0, -2 - 4.5] = [1, -6.5]
    # wolf 2 = mean(X1') = X1';  wolf 3 = mean(X1', X2') = X1'  (Eq. 15)
    rng = ScriptedRng([0.5, 1.0], [0.25, 0.75])
    wolves = np.array([[0.0, 0.0], [5.0, 5.0], [9.0, 9.0]])
    new = igwo_update(wolves, np.array([1.0, -2.0]), 1.5, rng)
    np.testing.assert_allclose(new, [[1.0, -6.5]] * 3)
    assert rng.exhausted()


def test_igwo_replays_a_seeded_generator() -> None:
    wolves = np.random.default_rng(21).uniform(-5, 5, (5, 2))
    alpha = np.random.default_rng(22).uniform(-5, 5, 2)
    a = 0.8
    new = igwo_update(wolves, alpha, a, np.random.default_rng(5))

    replay = np.random.default_rng(5)
    r1 = replay.random(2)
    r2 = replay.random(2)
    expected = [
        np.array([_encircle_scalar(alpha[j], wolves[0, j], a, r1[j], r2[j]) for j in range(2)])
    ]
    for n in range(2, 6):  # Eq. 15 with the new positions of wolves 1..n-1
        expected.append(sum(expected) / (n - 1))
    np.testing.assert_allclose(new, np.array(expected), rtol=1e-12, atol=1e-12)


def test_igwo_a_zero_puts_everyone_on_alpha() -> None:
    wolves = np.random.default_rng(1).normal(size=(7, 3))
    alpha = np.array([0.1, 0.2, 0.3])
    new = igwo_update(wolves, alpha, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(new, np.broadcast_to(alpha, (7, 3)))


def test_igwo_shapes_and_inputs_untouched() -> None:
    wolves = np.random.default_rng(3).normal(size=(4, 6))
    alpha = wolves[0].copy()
    before = (wolves.copy(), alpha.copy())
    new = igwo_update(wolves, alpha, 2.0, np.random.default_rng(1))
    assert new.shape == (4, 6)
    np.testing.assert_array_equal(wolves, before[0])
    np.testing.assert_array_equal(alpha, before[1])
    np.testing.assert_array_equal(new, igwo_update(wolves, alpha, 2.0, np.random.default_rng(1)))
    # A single wolf is just the encircling step.
    assert igwo_update(wolves[:1], alpha, 2.0, np.random.default_rng(1)).shape == (1, 6)
    with pytest.raises(ValueError, match="alpha must have shape"):
        igwo_update(wolves, alpha[:2], 1.0, np.random.default_rng(1))


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(2, 12),
    start=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
)
def test_cascade_mean_equals_mean_of_the_first_rows(n: int, start: int, seed: int) -> None:
    start = min(start, n)
    rows = np.random.default_rng(seed).normal(size=(n, 3))
    head = rows[:start].mean(axis=0)
    cascade_mean(rows, start)
    np.testing.assert_allclose(rows[start:], np.broadcast_to(head, (n - start, 3)), atol=1e-12)


# ---------------------------------------------------------------- Ex-GWO


def test_exgwo_hand_computed_step() -> None:
    # a = 1; r1 = [0.75, 0.25, 1] -> A = [0.5, -0.5, 1]; r2 = [0.5, 1, 0] -> C = [1, 2, 0].
    # wolf 1 (alpha 1): D = |1*1 - 0| = 1 -> X1' = 1 - 0.5 = 0.5
    # wolf 2 (beta 2):  D = |2*2 - 3| = 1 -> X2' = 2 + 0.5 = 2.5
    # wolf 3 (delta 4): D = |0*4 - 5| = 5 -> X3' = 4 - 5 = -1
    # wolf 4 = (0.5 + 2.5 - 1)/3 = 2/3;  wolf 5 = (0.5 + 2.5 - 1 + 2/3)/4 = 2/3   (Eq. 18)
    rng = ScriptedRng([[0.75], [0.25], [1.0]], [[0.5], [1.0], [0.0]])
    wolves = np.array([[0.0], [3.0], [5.0], [7.0], [8.0]])
    new = exgwo_update(wolves, np.array([[1.0], [2.0], [4.0]]), 1.0, rng)
    np.testing.assert_allclose(new, [[0.5], [2.5], [-1.0], [2 / 3], [2 / 3]])
    assert rng.exhausted()


def test_exgwo_replays_a_seeded_generator() -> None:
    wolves = np.random.default_rng(31).uniform(-5, 5, (6, 2))
    leaders = np.random.default_rng(32).uniform(-5, 5, (3, 2))
    a = 1.7
    new = exgwo_update(wolves, leaders, a, np.random.default_rng(9))

    replay = np.random.default_rng(9)
    r1 = replay.random((3, 2))
    r2 = replay.random((3, 2))
    expected = []
    for k in range(3):  # Eqs. 16-17: wolf k follows leader k
        step = [
            _encircle_scalar(leaders[k, j], wolves[k, j], a, r1[k, j], r2[k, j]) for j in (0, 1)
        ]
        expected.append(np.array(step))
    for n in range(4, 7):  # Eq. 18
        expected.append(sum(expected) / (n - 1))
    np.testing.assert_allclose(new, np.array(expected), rtol=1e-12, atol=1e-12)


def test_exgwo_a_zero_first_three_on_leaders_rest_on_their_mean() -> None:
    wolves = np.random.default_rng(1).normal(size=(6, 2))
    leaders = np.random.default_rng(2).normal(size=(3, 2))
    new = exgwo_update(wolves, leaders, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(new[:3], leaders)
    np.testing.assert_allclose(new[3:], np.broadcast_to(leaders.mean(axis=0), (3, 2)))


def test_exgwo_small_packs_and_inputs_untouched() -> None:
    wolves = np.random.default_rng(4).normal(size=(5, 3))
    leaders = np.random.default_rng(5).normal(size=(3, 3))
    before = (wolves.copy(), leaders.copy())
    new = exgwo_update(wolves, leaders, 1.0, np.random.default_rng(2))
    assert new.shape == (5, 3)
    np.testing.assert_array_equal(wolves, before[0])
    np.testing.assert_array_equal(leaders, before[1])
    again = exgwo_update(wolves, leaders, 1.0, np.random.default_rng(2))
    np.testing.assert_array_equal(new, again)
    # Two wolves follow alpha and beta only.
    two = exgwo_update(wolves[:2], leaders, 0.0, np.random.default_rng(2))
    np.testing.assert_allclose(two, leaders[:2])
    with pytest.raises(ValueError, match="leaders must have shape"):
        exgwo_update(wolves, leaders[:2], 1.0, np.random.default_rng(2))
