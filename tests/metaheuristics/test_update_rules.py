"""The update-rule seam gives Adapted-RRT each variant's rule with the ranking it needs."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.metaheuristics import exgwo_update, gwo_update, igwo_update
from arrt_mav.metaheuristics.variants import UPDATE_RULES


@pytest.mark.parametrize("variant", sorted(UPDATE_RULES))
def test_a_rule_is_its_variant_on_the_ranked_pack_in_the_callers_order(variant: str) -> None:
    rng = np.random.default_rng(1)
    positions, fitness = rng.random((9, 4)), rng.permutation(9).astype(float)
    leaders = positions[np.argsort(fitness)[:3]]
    got = UPDATE_RULES[variant](positions, fitness, leaders, 1.3, np.random.default_rng(5), "new")
    order = np.argsort(fitness, kind="stable")
    if variant == "gwo":
        expected = gwo_update(positions, leaders, 1.3, np.random.default_rng(5))
    else:
        ranked = igwo_update(positions[order], leaders[0], 1.3, np.random.default_rng(5)) if variant == "igwo" \
            else exgwo_update(positions[order], leaders, 1.3, np.random.default_rng(5))
        expected = np.empty_like(ranked)
        expected[order] = ranked
    np.testing.assert_array_equal(got, expected)


def test_one_table_names_every_variant_and_the_planners_follow_it():
    from arrt_mav.metaheuristics.variants import OPTIMIZERS, RULE_VARIANTS, VARIANTS
    from arrt_mav.planners import registry

    assert set(OPTIMIZERS) == set(VARIANTS) and set(UPDATE_RULES) == set(RULE_VARIANTS)
    names = set(registry.available())
    assert set(VARIANTS) <= names  # a waypoint planner per optimiser
    assert {n for n in names if n.startswith("adapted-rrt-")} == {f"adapted-rrt-{v}" for v in RULE_VARIANTS}


@pytest.mark.parametrize("variant", sorted(UPDATE_RULES))
def test_a_rule_variant_has_the_optimisers_default_schedule(variant):
    from arrt_mav.metaheuristics.variants import VARIANTS

    row = VARIANTS[variant]
    assert row.optimizer().a_schedule == row.a_schedule
    assert hasattr(row.optimizer(), "mean_of") == row.reads_mean_of
