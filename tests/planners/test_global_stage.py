"""The global stage's fast searches give what the full visibility graph gives."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.maps import hard
from arrt_mav.planners.base import path_length_m
from arrt_mav.planners.termination import Termination
from arrt_mav.planners.visibility import graph_path_m, shortest_path_m
from arrt_mav.world import World

CASES = ["hard-enclosure-roof-1", "hard-enclosure-side-2", "hard-window-1", "hard-window-4-clear", "hard-warehouse", "hard-city-100"]
COARSE = dict(edge_spacing_m=1e9, gap_reach_m=0.0, max_pair_length_m=120.0)


def _pairs():
    for name in CASES:
        case = hard.hard_case(name)
        world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
        for v in case.vehicles:
            yield pytest.param(world, np.array(v.start_m, float), np.array(v.goal_m, float), id=f"{name}-{v.id}")


@pytest.mark.parametrize("world,start,goal", list(_pairs()))
@pytest.mark.parametrize("graph", ["exact", "coarse"])
def test_lazy_astar_finds_the_full_graphs_shortest_path(world, start, goal, graph):
    kw = {} if graph == "exact" else COARSE
    eager = shortest_path_m(world, start, goal, optimise=False, **kw)
    lazy = graph_path_m(world, start, goal, **kw)
    assert (eager is None) == (lazy is None)
    if eager is not None:
        assert path_length_m(lazy) == pytest.approx(path_length_m(eager), rel=1e-12)
        assert np.array_equal(lazy[0], start) and np.array_equal(lazy[-1], goal)


def test_lazy_astar_reports_no_path_when_the_graph_is_apart():
    case = hard.hard_case("hard-enclosure-roof-1")
    v = case.vehicles[0]
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    # a graph whose pairs are too short to cross the map connects nothing
    assert graph_path_m(world, np.array(v.start_m), np.array(v.goal_m), edge_spacing_m=1e9, gap_reach_m=0.0, max_pair_length_m=1e-3) is None


@pytest.mark.parametrize("world,start,goal", list(_pairs()))
def test_sliding_the_lazy_paths_bends_keeps_it_free_and_no_longer(world, start, goal):
    from arrt_mav.planners.checker import exact_checker

    raw = graph_path_m(world, start, goal, **COARSE)
    if raw is None:
        return
    slid = graph_path_m(world, start, goal, optimise=True, **COARSE)
    assert exact_checker(world).path_free(slid)
    assert path_length_m(slid) <= path_length_m(raw) + 1e-9


@pytest.mark.parametrize("world,start,goal", list(_pairs()))
@pytest.mark.parametrize("weight", [1.02, 1.5])
def test_weighted_astar_is_free_and_within_its_weight_of_the_shortest(world, start, goal, weight):
    from arrt_mav.planners.checker import exact_checker

    shortest = graph_path_m(world, start, goal, **COARSE)
    weighted = graph_path_m(world, start, goal, weight=weight, **COARSE)
    assert (shortest is None) == (weighted is None)
    if weighted is not None:
        assert exact_checker(world).path_free(weighted)
        assert path_length_m(shortest) - 1e-9 <= path_length_m(weighted) <= weight * path_length_m(shortest) + 1e-9


def test_lazy_astar_gives_up_once_its_deadline_has_passed():
    case = hard.hard_case("hard-city-100")
    v = case.vehicles[0]
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    start, goal = np.array(v.start_m, float), np.array(v.goal_m, float)
    assert graph_path_m(world, start, goal, **COARSE) is not None
    # the clock is read every DEADLINE_POPS_PER_SLICE pops: a search that pops fewer never looks
    nodes_kw = dict(edge_spacing_m=5.0, gap_reach_m=0.0, max_pair_length_m=400.0)
    assert graph_path_m(world, start, goal, termination=Termination(0.0), **nodes_kw) is None
    assert graph_path_m(world, start, goal, termination=Termination(float("inf")), **nodes_kw) is not None


@pytest.mark.parametrize("name", ["hard-city-100", "hard-warehouse", "hard-pillar-forest"])
def test_whole_world_coarse_search_is_free_and_never_beats_the_certified_optimum(name, monkeypatch):
    """The dense-map branch (forced here on maps where inclusion would stay small): its path is
    free in the whole world as found, so it cannot be shorter than the certified optimum."""
    from arrt_mav.planners import global_stage
    from arrt_mav.planners.checker import exact_checker

    case = hard.hard_case(name)
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    for v in case.vehicles:
        start, goal = np.array(v.start_m, float), np.array(v.goal_m, float)
        exact = global_stage.global_shortest_path(world, start, goal)
        monkeypatch.setattr(global_stage, "COARSE_ABOVE_BOXES", -1)
        coarse = global_stage.global_shortest_path(world, start, goal)
        monkeypatch.undo()
        assert exact.certified and not coarse.certified and coarse.connected
        if coarse.path_m is not None:
            assert exact_checker(world).path_free(coarse.path_m)
            assert np.array_equal(coarse.path_m[0], start) and np.array_equal(coarse.path_m[-1], goal)
            assert path_length_m(coarse.path_m) >= path_length_m(exact.path_m) - 1e-6


def test_coarse_pairs_are_shorter_on_denser_maps_and_capped():
    from arrt_mav.planners.global_stage import COARSE_PAIR_SPACINGS, coarse_pair_length_m
    from arrt_mav.planners.visibility import default_edge_spacing_m

    case = hard.hard_case("hard-city-100")
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    cap = COARSE_PAIR_SPACINGS * default_edge_spacing_m(world)
    lengths = [coarse_pair_length_m(world, n) for n in (10, 10_000, 100_000, 1_000_000)]
    assert lengths[0] == cap
    assert lengths[1] > lengths[2] > lengths[3] > 0


def test_the_whole_world_search_stops_on_its_pop_budget_with_the_reason():
    """A work budget, not a clock: too few pops end it with stopped = "budget", whatever the machine."""
    from arrt_mav.planners import global_stage

    case = hard.hard_case("hard-city-100")
    v = case.vehicles[0]
    world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
    start, goal = np.array(v.start_m, float), np.array(v.goal_m, float)
    found = global_stage.whole_world_search(world, start, goal)
    assert found.path_m is not None and found.stopped is None and 0 < found.pops <= global_stage.coarse_pop_budget(
        global_stage.coarse_nodes(world))
    starved = global_stage.whole_world_search(world, start, goal, max_pops=10)
    assert starved.path_m is None and starved.stopped == "budget" and starved.pops == 10
