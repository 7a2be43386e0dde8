"""The a schedules: Eq. 8 (linear) and Eq. 12 (quadratic)."""

import pytest

from arrt_mav.metaheuristics.schedules import (
    A_SCHEDULES,
    linear_a,
    quadratic_a,
    resolve_schedule,
)


def test_linear_exact_values() -> None:
    assert linear_a(0, 40) == 2.0
    assert linear_a(20, 40) == 1.0
    assert linear_a(40, 40) == 0.0
    assert linear_a(10, 40) == 1.5


def test_quadratic_exact_values() -> None:
    assert quadratic_a(0, 40) == 2.0
    assert quadratic_a(20, 40) == 1.5  # 2 (1 - 1/4)
    assert quadratic_a(40, 40) == 0.0
    assert quadratic_a(10, 40) == 1.875  # 2 (1 - 1/16)


def test_quadratic_stays_above_linear_inside() -> None:
    for t in range(1, 40):
        assert quadratic_a(t, 40) > linear_a(t, 40)


def test_registry_names() -> None:
    assert A_SCHEDULES == {"linear": linear_a, "quadratic": quadratic_a}
    assert resolve_schedule("quadratic") is quadratic_a
    assert resolve_schedule(linear_a) is linear_a
    with pytest.raises(ValueError, match="unknown a schedule"):
        resolve_schedule("cubic")


@pytest.mark.parametrize("schedule", [linear_a, quadratic_a])
@pytest.mark.parametrize(("t", "t_max"), [(0, 0), (-1, 10), (11, 10), (0, -5)])
def test_out_of_range_rejected(schedule, t: int, t_max: int) -> None:
    with pytest.raises(ValueError):
        schedule(t, t_max)
