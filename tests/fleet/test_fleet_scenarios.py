"""The seeded fleet scenarios: same seed, same fleet; endpoints apart and outside every box."""

import numpy as np
import pytest

from arrt_mav.fleet.scenarios import NAMES, scenario


@pytest.mark.parametrize("name", NAMES)
def test_a_scenario_is_seeded_and_its_endpoints_are_free_and_apart(name):
    small = 8
    a, b = scenario(name, 4, small), scenario(name, 4, small)
    assert [(v.start_m, v.goal_m, v.speed, v.start_time_s) for v in a.vehicles] == [(v.start_m, v.goal_m, v.speed, v.start_time_s) for v in b.vehicles]
    ends = np.array([v.start_m for v in a.vehicles] + [v.goal_m for v in a.vehicles])
    gaps = np.linalg.norm(ends[:, None] - ends[None], axis=2) + np.eye(len(ends)) * 1e9
    assert gaps.min() >= 6.0
    assert all(not a.world.boxes_containing(np.asarray(p)) for p in ends)
    assert np.allclose(ends[:, 2], 0.0)  # every vehicle takes off and lands


def test_the_full_sizes_and_what_varies_with_the_seed():
    assert [len(scenario(n).vehicles) for n in ("corridor-20", "circle-50", "mixed-speed-40")] == [20, 50, 40]
    mixed = scenario("mixed-speed-40", 1)
    speeds = [v.speed.speed_mps for v in mixed.vehicles]
    assert 2.0 <= min(speeds) and max(speeds) <= 15.0 and max(speeds) - min(speeds) > 8
    assert max(v.start_time_s for v in mixed.vehicles) > 30
    assert scenario("city-10", 1).vehicles != scenario("city-10", 2).vehicles
    with pytest.raises(KeyError, match="unknown scenario"):
        scenario("plaza-3")
