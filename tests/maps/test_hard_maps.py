"""The hard-map suite: generated from a seed, the repo's files are the generator's, every case is usable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arrt_mav.bench.cli import resolve_maps
from arrt_mav.maps import hard
from arrt_mav.world import load_mission

REPO = Path(__file__).resolve().parents[2]
SMALL = [c.name for c in hard.hard_cases(small_only=True)]


def test_suite_has_every_kind_of_case():
    names = set(hard.CASE_NAMES)
    for w in (1, 2, 12):
        assert {f"hard-enclosure-roof-{w}", f"hard-enclosure-side-{w}"} <= names
    assert {"hard-window-1", "hard-window-4", "hard-window-1-clear", "hard-warehouse", "hard-pillar-forest", "hard-corridors"} <= names
    assert {len(hard.hard_case(f"hard-city-{n}").boxes) for n in (100, 1000, 10000)} == {100, 1000, 10000}


@pytest.mark.parametrize("name", SMALL)
def test_repo_files_are_the_generators(name):
    case = hard.hard_case(name)
    assert (REPO / "missions" / f"{name}.yaml").read_text() == hard.mission_yaml(case, f"../obstacles/{name}.yaml")
    assert (REPO / "obstacles" / f"{name}.yaml").read_text() == hard.obstacles_yaml(case)


def test_generation_is_seeded_and_deterministic():
    a, b = hard.hard_case("hard-city-1000", seed=3), hard.hard_case("hard-city-1000", seed=3)
    assert a == b
    assert a.boxes != hard.hard_case("hard-city-1000", seed=4).boxes


@pytest.mark.parametrize("name", SMALL)
def test_small_cases_load_with_free_endpoints(name):
    mission = load_mission(REPO / "missions" / f"{name}.yaml")  # load_mission refuses a start/goal in a box
    assert mission.name == name and len(mission.vehicles) >= 2
    lo, hi = mission.world.box_arrays()
    for v in mission.vehicles:
        for p in (v.start_m, v.goal_m):
            assert not np.any(np.all((np.array(p) >= lo) & (np.array(p) <= hi), axis=1))


def test_city_streets_stay_open_with_the_clearance():
    case = hard.hard_case("hard-city-10000")
    lo = np.array([b.min_m for b in case.boxes]) - case.clearance_m
    hi = np.array([b.max_m for b in case.boxes]) + case.clearance_m
    cell = 10.0  # 100 x 100 grid: inflated buildings stay strictly inside their cells
    assert np.all(lo[:, :2] % cell > 0.0) and np.all(np.floor(lo[:, :2] / cell) == np.floor(hi[:, :2] / cell))


def test_bench_maps_hard_resolves_small_and_generated_cases(tmp_path):
    missions = resolve_maps(["hard-small"], tmp_path)
    assert [m.name for m in missions] == SMALL
    assert all(Path(m.source).parent == REPO / "missions" for m in missions)
    [big] = [p for p in hard.ensure_mission_files(["hard-city-1000"], tmp_path)]
    assert big.parent == tmp_path / "missions" and len(load_mission(big).world.boxes) == 1000
