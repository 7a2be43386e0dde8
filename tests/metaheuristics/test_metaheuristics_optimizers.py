"""Every optimiser in OPTIMIZERS: the Optimizer contract, convergence on the sphere,
determinism, bounds, seeding, and the baselines' own update steps."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.metaheuristics import (
    OPTIMIZERS,
    ExGWOOptimizer,
    GWOOptimizer,
    IGWOOptimizer,
    MinimizeResult,
    Optimizer,
)
from arrt_mav.metaheuristics.iba import IBAOptimizer, de_best_1_bin
from arrt_mav.metaheuristics.pso import PSOOptimizer, pso_update
from arrt_mav.metaheuristics.woa import WOAOptimizer, woa_update

DIM = 10
LOWER = np.full(DIM, -10.0)
UPPER = np.full(DIM, 10.0)

# best_f after 200 iterations, population 30, on the 10-D sphere (optimum 0; a random start
# is ~330). Margins of 10-100x over the worst of 20 seeds. I-GWO is weak by construction
# (Eq. 15 collapses the pack onto wolf 1, see igwo.py); IBA's loudness gating freezes the
# colony early (see iba.py).
SPHERE_THRESHOLD = {
    "gwo": 1e-20,
    "igwo": 1e-2,
    "exgwo": 1e-6,
    "pso": 1e-8,
    "woa": 1e-25,
    "iba": 5e-2,
}


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x * x, axis=1)


def test_registry_holds_the_six_algorithms() -> None:
    assert set(OPTIMIZERS) == {"gwo", "igwo", "exgwo", "pso", "woa", "iba"}
    assert set(SPHERE_THRESHOLD) == set(OPTIMIZERS)
    for name, factory in OPTIMIZERS.items():
        optimizer = factory()
        assert isinstance(optimizer, Optimizer)
        assert optimizer.name == name


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_converges_on_the_sphere(name: str) -> None:
    result = OPTIMIZERS[name]().minimize(
        sphere, LOWER, UPPER, 30, 200, np.random.default_rng(2024)
    )
    assert isinstance(result, MinimizeResult)
    assert result.best_x.shape == (DIM,)
    assert result.best_f < SPHERE_THRESHOLD[name]
    assert result.best_f == pytest.approx(float(sphere(result.best_x[None])[0]), rel=1e-12)
    curve = np.array(result.convergence)
    assert curve.shape == (200,)
    assert np.all(np.diff(curve) <= 0.0), "best-so-far must never get worse"
    assert curve[-1] == result.best_f
    assert curve[0] > curve[-1]


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_same_seed_same_result(name: str) -> None:
    runs = [
        OPTIMIZERS[name]().minimize(sphere, LOWER, UPPER, 12, 25, np.random.default_rng(99))
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].best_x, runs[1].best_x)
    assert runs[0].best_f == runs[1].best_f
    assert runs[0].convergence == runs[1].convergence
    other = OPTIMIZERS[name]().minimize(sphere, LOWER, UPPER, 12, 25, np.random.default_rng(100))
    assert other.convergence != runs[0].convergence


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_every_evaluated_position_is_inside_the_box(name: str) -> None:
    # The optimum (15, -15, ...) lies outside the box: the search presses on the bounds.
    lower = np.array([-3.0, -10.0, 0.0, -1.0])
    upper = np.array([7.0, 2.0, 0.0, 1.0])  # dimension 2 is pinned
    target = np.array([15.0, -15.0, 4.0, 0.5])
    seen: list[np.ndarray] = []

    def shifted(x: np.ndarray) -> np.ndarray:
        assert x.ndim == 2 and x.shape[1] == 4
        assert not x.flags.writeable
        seen.append(x.copy())
        return np.sum((x - target) ** 2, axis=1)

    result = OPTIMIZERS[name]().minimize(
        shifted, lower, upper, 15, 60, np.random.default_rng(5)
    )
    everything = np.concatenate(seen)
    assert np.all(everything >= lower) and np.all(everything <= upper)
    assert np.all(result.best_x >= lower) and np.all(result.best_x <= upper)
    # The constrained optimum is the clipped target (7, -10, 0, 0.5); the three coordinates
    # pressed on a bound must be found. (WOA's per-whale scalar A couples the dimensions
    # and may leave the free one behind in 60 iterations.)
    np.testing.assert_allclose(result.best_x[:3], [7.0, -10.0, 0.0], atol=0.2)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_initial_seed_is_used_and_never_lost(name: str) -> None:
    optimum = np.zeros((1, DIM))
    result = OPTIMIZERS[name]().minimize(
        sphere, LOWER, UPPER, 10, 5, np.random.default_rng(3), initial=optimum
    )
    assert result.best_f == 0.0
    np.testing.assert_array_equal(result.best_x, np.zeros(DIM))
    assert result.convergence == (0.0,) * 5


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_initial_is_clipped_and_counted_against_population(name: str) -> None:
    optimizer = OPTIMIZERS[name]()
    far = np.full((2, DIM), 50.0)
    first: list[np.ndarray] = []

    def spy(x: np.ndarray) -> np.ndarray:
        if not first:
            first.append(x.copy())
        return sphere(x)

    optimizer.minimize(spy, LOWER, UPPER, 4, 1, np.random.default_rng(0), initial=far)
    np.testing.assert_array_equal(first[0][:2], np.full((2, DIM), 10.0))
    with pytest.raises(ValueError, match="population is only 4"):
        optimizer.minimize(
            sphere, LOWER, UPPER, 4, 1, np.random.default_rng(0), initial=np.zeros((5, DIM))
        )


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_nan_and_inf_fitness_count_as_infeasible(name: str) -> None:
    def holes(x: np.ndarray) -> np.ndarray:
        f = sphere(x)
        f[x[:, 0] > 0] = np.nan
        f[x[:, 1] > 0] = np.inf
        return f

    result = OPTIMIZERS[name]().minimize(holes, LOWER, UPPER, 20, 30, np.random.default_rng(8))
    assert np.isfinite(result.best_f)
    assert result.best_x[0] <= 0 and result.best_x[1] <= 0

    nothing = OPTIMIZERS[name]().minimize(
        lambda x: np.full(x.shape[0], np.inf), LOWER, UPPER, 5, 3, np.random.default_rng(8)
    )
    assert nothing.best_f == np.inf and nothing.convergence == (np.inf,) * 3


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_tiny_populations_work(name: str) -> None:
    for population in (1, 2, 3):
        result = OPTIMIZERS[name]().minimize(
            sphere, LOWER[:2], UPPER[:2], population, 10, np.random.default_rng(population)
        )
        assert len(result.convergence) == 10 and np.isfinite(result.best_f)


def test_bad_arguments_are_rejected_with_reasons() -> None:
    optimizer = GWOOptimizer()
    rng = np.random.default_rng(0)
    cases = [
        ((sphere, UPPER, LOWER, 5, 5), "lower must not exceed upper"),
        ((sphere, LOWER[:3], UPPER, 5, 5), "same length"),
        ((sphere, LOWER, UPPER, 0, 5), "population must be"),
        ((sphere, LOWER, UPPER, 5, 0), "iterations must be"),
        ((lambda x: np.zeros(2), LOWER, UPPER, 5, 5), "one fitness per row"),
    ]
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            optimizer.minimize(*args, rng)
    with pytest.raises(ValueError, match="unknown a schedule"):
        GWOOptimizer(a_schedule="cubic")


def test_grey_wolf_schedules_are_configurable() -> None:
    assert GWOOptimizer().a_schedule == "linear"
    assert IGWOOptimizer().a_schedule == "quadratic"
    assert ExGWOOptimizer().a_schedule == "linear"
    calls: list[tuple[int, int]] = []

    def flat(t: int, t_max: int) -> float:
        calls.append((t, t_max))
        return 0.5

    for cls in (GWOOptimizer, IGWOOptimizer, ExGWOOptimizer):
        calls.clear()
        cls(a_schedule=flat).minimize(sphere, LOWER, UPPER, 6, 4, np.random.default_rng(1))
        assert calls == [(0, 4), (1, 4), (2, 4), (3, 4)]
        quad = cls(a_schedule="quadratic").minimize(
            sphere, LOWER, UPPER, 6, 4, np.random.default_rng(1)
        )
        assert len(quad.convergence) == 4


# ---------------------------------------------------------------- baseline steps


def test_table6_defaults() -> None:
    pso = PSOOptimizer()
    assert (pso.w, pso.c1, pso.c2) == (0.6, 1.7, 1.7)
    woa = WOAOptimizer()
    assert (woa.b, woa.p_spiral) == (1.0, 0.5)
    iba = IBAOptimizer()
    assert (iba.mutation_scale, iba.pulse_rate, iba.loudness) == (0.5, 0.5, 0.95)
    assert (iba.crossover_rate, iba.f_max) == (0.65, 0.5)


def test_pso_step_by_hand_and_velocity_clamp() -> None:
    x = np.array([[0.0, 0.0]])
    v = np.array([[1.0, -1.0]])
    p = np.array([[1.0, 2.0]])
    g = np.array([3.0, -4.0])
    rng = np.random.default_rng(4)
    new_x, new_v = pso_update(x, v, p, g, rng, w=0.6, c1=1.7, c2=1.7, v_max=np.array([10.0, 2.0]))
    replay = np.random.default_rng(4)
    r1, r2 = replay.random((1, 2)), replay.random((1, 2))
    raw = 0.6 * v + 1.7 * r1 * (p - x) + 1.7 * r2 * (g - x)
    expected_v = np.clip(raw, [-10.0, -2.0], [10.0, 2.0])
    np.testing.assert_allclose(new_v, expected_v)
    np.testing.assert_allclose(new_x, x + expected_v)
    assert abs(new_v[0, 1]) <= 2.0


def test_de_best_1_bin_changes_at_least_one_dimension() -> None:
    bats = np.arange(20.0).reshape(5, 4)
    best = np.full(4, 100.0)
    trial = de_best_1_bin(bats, best, np.random.default_rng(0), 0.5, 0.0)
    changed = trial != bats
    assert np.all(changed.sum(axis=1) == 1)
    full = de_best_1_bin(bats, best, np.random.default_rng(0), 0.5, 1.0)
    # every dimension is best + F (x_r1 - x_r2), with r1 != r2 so rows differ by multiples of 4
    steps = (full - best) / 0.5
    assert np.all(steps != 0.0) and np.all(steps % 4.0 == 0.0)


# ---------------------------------------------------------------- WOA


def test_woa_branches() -> None:
    whales = np.random.default_rng(1).normal(size=(8, 3))
    best = np.array([1.0, 2.0, 3.0])
    # a = 0 -> A = 0 -> |A| < 1: encircling lands on the best.
    encircled = woa_update(whales, best, 0.0, np.random.default_rng(0), p_spiral=1.0)
    np.testing.assert_allclose(encircled, np.broadcast_to(best, (8, 3)))
    # p_spiral = 0: always the spiral of Eq. 2.5, replayed by hand.
    spiral = woa_update(whales, best, 1.0, np.random.default_rng(3), b=1.0, p_spiral=0.0)
    replay = np.random.default_rng(3)
    replay.random(8), replay.random(8), replay.random(8)
    l = replay.uniform(-1.0, 1.0, 8)  # noqa: E741
    expected = np.abs(best - whales) * (np.exp(l) * np.cos(2 * np.pi * l))[:, None] + best
    np.testing.assert_allclose(spiral, expected, rtol=1e-12)
