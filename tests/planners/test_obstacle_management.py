import numpy as np
from hypothesis import given, settings, strategies as st

from arrt_mav.collision import NumpyChecker, segments_hit_boxes
from arrt_mav.broad_phase import seg_hits_box
from arrt_mav.planners.checker import EPS_MARGIN_M
from arrt_mav.planners.obstacle_management import DETOUR_MARGIN_M, ObstacleManager
from arrt_mav.world import Box, World

WORLD = World(
    (0, 0, 0), (40, 40, 20),
    (Box("block", (10, 10, 0), (20, 20, 10)), Box("pillar", (25, 0, 0), (27, 30, 20)), Box("plate", (5, 30, 0), (5, 38, 15))),
)
MANAGER = ObstacleManager(WORLD)
coord = st.floats(0, 40, allow_nan=False).map(lambda v: round(v, 3))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord))
def test_compiled_slab_test_matches_numpy(a, b):
    a, b = np.array(a, float), np.array(b, float)
    expected = segments_hit_boxes(a[None], b[None], MANAGER.lo_m, MANAGER.hi_m)[0]
    got = [seg_hits_box(a, b, MANAGER.lo_m[i], MANAGER.hi_m[i]) for i in range(len(MANAGER.lo_m))]
    assert list(expected) == got


def test_relocation_moves_station_to_nearest_pushed_out_corner():
    out = MANAGER.relocate_stations(np.array([[11.0, 11.0, 9.0], [1.0, 1.0, 1.0]]))
    pushed = DETOUR_MARGIN_M + EPS_MARGIN_M  # from the planning boxes, which carry the 1e-6 m margin
    np.testing.assert_allclose(out[0], [10 - pushed, 10 - pushed, 10 + pushed], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1], [1, 1, 1])  # a free station stays
    assert NumpyChecker(WORLD).point_free(out[0])


def test_full_height_wall_detour_goes_around_at_leg_height():
    # The pillar spans the whole map in z: no corner above or below it, so the detour keeps the
    # leg's height and goes around in y.
    a, b = np.array([22.0, 5.0, 12.0]), np.array([32.0, 5.0, 12.0])
    path = MANAGER.detour_path(np.stack([a, b]))
    assert path is not None and len(path) > 2
    assert np.allclose(path[1:-1, 2], 12.0)
    assert NumpyChecker(WORLD).path_free(path)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.tuples(coord, coord, coord.map(lambda z: z / 2)), st.tuples(coord, coord, coord.map(lambda z: z / 2)))
def test_detoured_paths_are_free_or_reported_infeasible(a, b):
    a, b = np.array(a), np.array(b)
    checker = NumpyChecker(WORLD)
    if not (checker.point_free(a) and checker.point_free(b)):
        return
    path = MANAGER.detour_path(np.stack([a, b]))
    if path is not None:
        np.testing.assert_array_equal(path[0], a)
        np.testing.assert_array_equal(path[-1], b)
        assert checker.path_free(path)
        assert all(WORLD.in_bounds(p) for p in path)


def test_mend_paths_marks_unclearable_paths():
    # A start enclosed by a sealed room cannot be cleared.
    room = World((0, 0, 0), (10, 10, 10), tuple(
        Box(n, lo, hi) for n, lo, hi in [
            ("w1", (3, 3, 3), (7, 7, 3)), ("w2", (3, 3, 7), (7, 7, 7)), ("w3", (3, 3, 3), (3, 7, 7)),
            ("w4", (7, 3, 3), (7, 7, 7)), ("w5", (3, 3, 3), (7, 3, 7)), ("w6", (3, 7, 3), (7, 7, 7)),
        ]))
    paths, costs = ObstacleManager(room).mend_paths(np.array([[[5.0, 5, 5], [9, 9, 9]], [[1.0, 1, 1], [9, 1, 1]]]))
    assert paths[0] is None and np.isinf(costs[0])
    assert paths[1] is not None and costs[1] == 8.0
