"""The global stage's fast searches give what the full visibility graph gives."""

from __future__ import annotations

import numpy as np
import pytest

from arrt_mav.maps import hard
from arrt_mav.planners.base import path_length_m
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
    from arrt_mav.planners.edge_geometry import exact_checker

    raw = graph_path_m(world, start, goal, **COARSE)
    if raw is None:
        return
    slid = graph_path_m(world, start, goal, optimise=True, **COARSE)
    assert exact_checker(world).path_free(slid)
    assert path_length_m(slid) <= path_length_m(raw) + 1e-9
