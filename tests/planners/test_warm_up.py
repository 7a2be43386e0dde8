"""The warm-up compiles every kernel planning needs: after it, planning compiles nothing.

Checked in a fresh interpreter (so nothing compiled by other tests hides a missed path) by
comparing each kernel's compiled signatures before and after planning; with numba's cache warm
this takes seconds, and it holds whatever the cache holds (a signature loaded from the cache is
listed as one compiled)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from arrt_mav.planners.warm_up import STEPS, steps_for

ROOT = Path(__file__).resolve().parents[2]

_SCRIPT = r"""
import json, sys
import numpy as np
from arrt_mav.planners import warm_up
from arrt_mav.planners.base import PlannerSettings, Problem
from arrt_mav.planners import registry
from arrt_mav.world import load_mission

warm_up.warm(json.loads(sys.argv[1]))
before = warm_up.compiled_signatures()
for path, name, limit in json.loads(sys.argv[2]):
    mission = load_mission(path)
    for v in mission.vehicles:
        settings = PlannerSettings(population=6, iterations=3, stations=3, time_limit_s=limit)
        registry.get(name).solve(Problem(mission.world, v.start_m, v.goal_m), settings, np.random.default_rng(1))
after = warm_up.compiled_signatures()
print(json.dumps({k: sorted(v - before.get(k, frozenset())) for k, v in after.items() if v - before.get(k, frozenset())}))
"""


def _compiled_after_warm_up(planners: list[str] | None, problems: list[tuple[str, str, float | None]]) -> dict:
    out = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(planners), json.dumps(problems)], cwd=ROOT,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.timeout(900)
def test_the_default_planner_compiles_nothing_after_its_warm_up():
    missions = [str(ROOT / "missions" / f"{name}.yaml") for name in ("paper-small", "hard-warehouse", "hard-city-100")]
    problems = [(m, "adapted-rrt-exgwo", None) for m in missions] + [(missions[0], "adapted-rrt-exgwo", 30.0)]
    assert _compiled_after_warm_up(["adapted-rrt-exgwo"], problems) == {}


@pytest.mark.timeout(900)
def test_every_planner_compiles_nothing_after_the_whole_warm_up():
    small, warehouse = (str(ROOT / "missions" / f"{n}.yaml") for n in ("paper-small", "hard-warehouse"))
    names = ["rrt-star", "bpib-rrt-star", "tgsrt", "visibility", "exgwo", "straight-mended", "adapted-rrt-gwo"]
    problems = [(m, name, limit) for name in names for m in (small, warehouse) for limit in (None, 30.0)]
    assert _compiled_after_warm_up(None, problems) == {}


def test_steps_for_a_planner_are_the_shared_ones_and_its_own():
    assert steps_for(None) == STEPS
    shared = [s for s in STEPS if "*" in s.planners]
    assert list(steps_for(["adapted-rrt-exgwo"])) == shared
    assert [s.name for s in steps_for(["rrt-star"])] == [s.name for s in shared] + ["the sampling planners"]
