"""The update-rule seam gives Adapted-RRT each variant's rule with the ranking it needs."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.metaheuristics import exgwo_update, gwo_update, igwo_update
from arrt_mav.metaheuristics.update_rules import UPDATE_RULES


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
