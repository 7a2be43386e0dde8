"""The default planner on the small hard maps: a path whenever the reference has one, within
1.01x of it, with the guarantees of the paper maps (start, goal, bounds, both checkers, the
1e-6 m margin checked independently); and the pieces that make it so."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arrt_mav.collision import FclChecker, path_collision_free, segments_hit_boxes
from arrt_mav.maps import hard
from arrt_mav.maps.references import reference_for
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
from arrt_mav.planners.global_stage import global_shortest_path
from arrt_mav.planners.visibility import shortest_path_m
from arrt_mav.world import load_mission

REPO = Path(__file__).resolve().parents[2]
MARGIN_M = 1e-6  # every leg keeps this outside every inflated box
SMALL = [c.name for c in hard.hard_cases(small_only=True)]


def small_cases():
    for name in SMALL:
        mission = load_mission(REPO / "missions" / f"{name}.yaml")
        for vehicle in mission.vehicles:
            yield pytest.param(mission, vehicle, id=f"{name}-{vehicle.id}")


def check_path(mission, vehicle, path_m):
    path = np.asarray(path_m)
    np.testing.assert_array_equal(path[0], vehicle.start_m)
    np.testing.assert_array_equal(path[-1], vehicle.goal_m)
    world = mission.world
    assert np.all(path >= np.array(world.bounds_min_m) - 1e-9) and np.all(path <= np.array(world.bounds_max_m) + 1e-9)
    assert path_collision_free(world, path)  # both checkers and the bounds
    # The margin, independently: boxes grown by the clearance plus a bit less than the margin,
    # tested by the slab test and by FCL on their own.
    lo, hi = world.box_arrays(world.clearance_m + 0.9 * MARGIN_M)
    assert not segments_hit_boxes(path[:-1], path[1:], lo, hi).any()
    assert FclChecker(world, clearance_m=world.clearance_m + 0.9 * MARGIN_M).path_free(path)


@pytest.mark.parametrize("mission, vehicle", list(small_cases()))
def test_default_mode_finds_the_reference_path(mission, vehicle):
    ref = reference_for(mission.name, vehicle.id)
    assert ref is not None and np.isfinite(ref.cost_m), "every small hard case has a recorded reference path"
    result = registry.get("adapted-rrt-exgwo").solve(
        Problem(mission.world, vehicle.start_m, vehicle.goal_m), PlannerSettings(), np.random.default_rng(0)
    )
    assert result.status == "ok", result.stats
    check_path(mission, vehicle, result.path_m)
    assert result.cost_m <= 1.01 * ref.cost_m
    assert result.stats["winner_source"] in ("adapted-rrt", "global")
    assert result.convergence[-1] == pytest.approx(result.cost_m)  # the curve ends at the reported cost


def test_paper_mode_stays_the_papers_method_alone():
    mission = load_mission(REPO / "missions" / "hard-enclosure-roof-2.yaml")
    v = mission.vehicles[0]
    result = registry.get("adapted-rrt-exgwo").solve(
        Problem(mission.world, v.start_m, v.goal_m), PlannerSettings(refine=False), np.random.default_rng(0)
    )
    assert "global_stage" not in result.stats  # no global stage, no refine: the enclosure stays unsolved
    assert result.status == "no_path"


@pytest.mark.parametrize("name", ["hard-window-1", "hard-window-1-clear"])
def test_visibility_finds_windows_narrower_than_its_edge_spacing(name):
    mission = load_mission(REPO / "missions" / f"{name}.yaml")
    for v in mission.vehicles:
        path = shortest_path_m(mission.world, np.array(v.start_m), np.array(v.goal_m))  # default spacing 2.4 m > 1 m
        assert path is not None
        check_path(mission, v, path)
        # It crosses the wall plane inside the 1 m window (y 89.5-90.5, z 9.5-10.5).
        for a, b in zip(path[:-1], path[1:]):
            if (a[0] - 100.5) * (b[0] - 100.5) < 0:
                c = a + (100.5 - a[0]) / (b[0] - a[0]) * (b - a)
                assert 89.5 < c[1] < 90.5 and 9.5 < c[2] < 10.5


def test_global_stage_is_the_optimum_where_visibility_is_exact():
    mission = load_mission(REPO / "missions" / "hard-enclosure-side-1.yaml")
    for v in mission.vehicles:
        start, goal = np.array(v.start_m), np.array(v.goal_m)
        found = global_shortest_path(mission.world, start, goal)
        assert found.certified and found.boxes_included < len(mission.world.boxes)
        assert path_length_m(found.path_m) == pytest.approx(path_length_m(shortest_path_m(mission.world, start, goal)), rel=1e-6)


def test_global_stage_reports_a_closed_enclosure_as_unconnected():
    case = hard.hard_case("hard-enclosure-roof-1")
    from arrt_mav.world import World

    closed = [b for b in case.boxes if not b.name.startswith("roof")]
    from arrt_mav.world import Box

    closed.append(Box("roof", (20.0, 20.0, 12.0), (40.0, 40.0, 12.5)))
    world = World(case.bounds_min_m, case.bounds_max_m, tuple(closed), case.clearance_m)
    found = global_shortest_path(world, np.array(case.vehicles[0].start_m), np.array(case.vehicles[0].goal_m))
    assert found.path_m is None and not found.connected


def test_straight_mended_pipeline_is_registered_and_valid():
    mission = load_mission(REPO / "missions" / "hard-warehouse.yaml")
    v = mission.vehicles[0]
    result = registry.get("straight-mended").solve(Problem(mission.world, v.start_m, v.goal_m), PlannerSettings(), np.random.default_rng(0))
    assert result.status == "ok"
    check_path(mission, v, result.path_m)
    assert result.stats["winner_source"] in ("straight-mended", "global")
