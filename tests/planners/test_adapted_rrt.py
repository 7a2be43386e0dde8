from pathlib import Path

import numpy as np
import pytest

from arrt_mav.collision import path_collision_free
from arrt_mav.planners import registry
from arrt_mav.planners.adapted_rrt import STEP_MAX_R, _pull_towards_r
from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
from arrt_mav.world import Box, World, load_mission

ROOT = Path(__file__).resolve().parents[2]
VARIANTS = ["adapted-rrt-gwo", "adapted-rrt-igwo", "adapted-rrt-exgwo"]
PAPER_MAPS = ["small", "medium", "crowded", "large"]
EXTRA_MAPS = ["window-wall", "pillars", "city"]


def cases(maps, prefix=""):
    for name in maps:
        mission = load_mission(ROOT / f"missions/{prefix}{name}.yaml")
        for vehicle in mission.vehicles:
            yield pytest.param(mission, vehicle, id=f"{name}-{vehicle.id}")


def check_result(mission, vehicle, result, refined=False):
    assert result.status == "ok", result.stats
    path = result.path_m
    np.testing.assert_array_equal(path[0], vehicle.start_m)
    np.testing.assert_array_equal(path[-1], vehicle.goal_m)
    assert path_collision_free(mission.world, path)  # both checkers and the bounds
    assert result.cost_m == pytest.approx(path_length_m(path))
    assert result.cost_m >= np.linalg.norm(np.subtract(vehicle.goal_m, vehicle.start_m)) - 1e-9
    curve = np.array(result.convergence)
    assert np.all(np.diff(curve[np.isfinite(curve)]) <= 1e-12)
    if refined:  # default mode: the 40 iterations, then the refined (reported) cost
        assert len(curve) == 41 and curve[-1] == pytest.approx(result.cost_m)
    else:
        assert len(curve) == 40


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("mission, vehicle", list(cases(PAPER_MAPS, "paper-")))
def test_paper_cases_at_25x40_paper_mode(variant, mission, vehicle):
    planner = registry.get(variant)
    result = planner.solve(Problem(mission.world, vehicle.start_m, vehicle.goal_m), PlannerSettings(refine=False), np.random.default_rng(1))
    check_result(mission, vehicle, result)
    assert result.cost_m == pytest.approx(result.stats["paper_cost_m"], rel=1e-12)  # no refinement


@pytest.mark.parametrize("mission, vehicle", list(cases(PAPER_MAPS, "paper-")) + list(cases(EXTRA_MAPS)))
def test_default_mode_with_refine(mission, vehicle):
    planner = registry.get("adapted-rrt-exgwo")
    result = planner.solve(Problem(mission.world, vehicle.start_m, vehicle.goal_m), PlannerSettings(), np.random.default_rng(2))
    check_result(mission, vehicle, result, refined=True)
    assert result.cost_m <= result.stats["paper_cost_m"] + 1e-9  # refinement never lengthens


@pytest.mark.parametrize("mission, vehicle", list(cases(EXTRA_MAPS)))
def test_hard_maps_paper_mode(mission, vehicle):
    result = registry.get("adapted-rrt-exgwo").solve(
        Problem(mission.world, vehicle.start_m, vehicle.goal_m), PlannerSettings(refine=False), np.random.default_rng(3))
    check_result(mission, vehicle, result)


def test_window_wall_route_passes_the_window():
    mission = load_mission(ROOT / "missions/window-wall.yaml")
    vehicle = mission.vehicles[0]
    result = registry.get("adapted-rrt-exgwo").solve(Problem(mission.world, vehicle.start_m, vehicle.goal_m), PlannerSettings(), np.random.default_rng(0))
    path = result.path_m
    # Where the path crosses the wall plane x = 30.5 it is inside the window opening.
    for a, b in zip(path[:-1], path[1:]):
        if (a[0] - 30.5) * (b[0] - 30.5) <= 0 and a[0] != b[0]:
            t = (30.5 - a[0]) / (b[0] - a[0])
            crossing = a + t * (b - a)
            assert 28 <= crossing[1] <= 32 and 13 <= crossing[2] <= 17


def test_same_seed_same_result_and_seeds_differ():
    mission = load_mission(ROOT / "missions/paper-small.yaml")
    v = mission.vehicles[0]
    problem = Problem(mission.world, v.start_m, v.goal_m)
    planner = registry.get("adapted-rrt-exgwo")
    one = planner.solve(problem, PlannerSettings(refine=False), np.random.default_rng(5))
    two = planner.solve(problem, PlannerSettings(refine=False), np.random.default_rng(5))
    other = planner.solve(problem, PlannerSettings(refine=False), np.random.default_rng(6))
    np.testing.assert_array_equal(one.path_m, two.path_m)
    assert one.convergence == two.convergence
    assert not np.array_equal(one.path_m, other.path_m)


def test_enclosed_goal_gives_no_path():
    walls = [((3, 3, 3), (7, 7, 3)), ((3, 3, 7), (7, 7, 7)), ((3, 3, 3), (3, 7, 7)),
             ((7, 3, 3), (7, 7, 7)), ((3, 3, 3), (7, 3, 7)), ((3, 7, 3), (7, 7, 7))]
    world = World((0, 0, 0), (10, 10, 10), tuple(Box(f"w{i}", lo, hi) for i, (lo, hi) in enumerate(walls)))
    result = registry.get("adapted-rrt-gwo").solve(Problem(world, (1, 1, 1), (5, 5, 5)), PlannerSettings(iterations=5), np.random.default_rng(0))
    assert result.status == "no_path" and result.path_m.shape == (0, 3) and np.isinf(result.cost_m)


def test_literal_eq24_keeps_station_height_until_the_last_leg():
    world = World((0, 0, 0), (50, 50, 50))
    settings = PlannerSettings(refine=False, options={"literal_eq24": True})
    result = registry.get("adapted-rrt-exgwo").solve(Problem(world, (0, 0, 0), (40, 40, 30)), settings, np.random.default_rng(0))
    assert np.all(result.path_m[1:-1, 2] == 0.0)


def test_unknown_option_is_refused():
    with pytest.raises(ValueError, match="unknown adapted-rrt options"):
        registry.get("adapted-rrt-gwo").solve(Problem(World((0, 0, 0), (1, 1, 1)), (0, 0, 0), (1, 1, 1)),
                                              PlannerSettings(options={"bogus": 1}), np.random.default_rng(0))


def test_eq20_pulls_towards_r():
    rng = np.random.default_rng(0)
    x = np.array([0.0, 5.0, 10.0, 30.0])
    y = _pull_towards_r(x, 10.0, rng)
    assert 0.0 <= y[0] <= 10.0 and 5.0 <= y[1] <= 10.0 and y[2] == 10.0 and 10.0 <= y[3] <= 30.0
    assert STEP_MAX_R > 1


@pytest.mark.parametrize("variant", VARIANTS)
def test_optimised_angles_stay_within_beta_a_and_plan(variant):
    mission = load_mission(ROOT / "missions/paper-medium.yaml")
    v = mission.vehicles[0]
    settings = PlannerSettings(refine=False, options={"angles": "optimised"})
    result = registry.get(variant).solve(Problem(mission.world, v.start_m, v.goal_m), settings, np.random.default_rng(4))
    check_result(mission, v, result)
    drawn = registry.get(variant).solve(
        Problem(mission.world, v.start_m, v.goal_m), PlannerSettings(refine=False, options={"angles": "drawn"}), np.random.default_rng(4))
    assert not np.array_equal(result.path_m, drawn.path_m)  # the option changes the search


def test_angle_offsets_are_clipped_to_beta_a(monkeypatch):
    from arrt_mav.planners import adapted_rrt

    seen = []
    original = adapted_rrt._PathGrower.grow

    def spy(self, positions, a, rng, dim):
        seen.append((np.abs(positions[:, dim:]).max(), self.beta_rad * a))
        return original(self, positions, a, rng, dim)

    monkeypatch.setattr(adapted_rrt._PathGrower, "grow", spy)
    world = World((0, 0, 0), (50, 50, 50), (Box("b", (20, 20, 0), (30, 30, 40)),))
    registry.get("adapted-rrt-exgwo").solve(Problem(world, (0, 0, 0), (50, 50, 50)),
                                            PlannerSettings(refine=False, options={"angles": "optimised"}), np.random.default_rng(0))
    assert len(seen) == 41 and all(m <= bound + 1e-12 for m, bound in seen)


def test_bad_angle_and_mean_options_are_refused():
    problem = Problem(World((0, 0, 0), (1, 1, 1)), (0, 0, 0), (1, 1, 1))
    for options, match in (({"angles": "random"}, "angles must be one of"), ({"mean_of": "old"}, "mean_of must be one of")):
        with pytest.raises(ValueError, match=match):
            registry.get("adapted-rrt-igwo").solve(problem, PlannerSettings(options=options), np.random.default_rng(0))
