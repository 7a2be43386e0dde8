"""Planning among prisms: small polygon maps with analytic optimal paths, every checker agreeing,
an independent distance check of every leg, and boxes written as prisms planning exactly as boxes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arrt_mav.collision import FclChecker, GridChecker, NumpyChecker, path_collision_free
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, Problem, path_length_m
from arrt_mav.world import Box, Prism, World

R = 1.0  # clearance of the analytic maps
SQ2 = math.sqrt(2.0)


def _prism(name, outer, z0, z1, holes=()):
    from arrt_mav.prism_geometry import oriented

    return Prism(name, oriented(tuple(map(tuple, outer)), True), tuple(oriented(tuple(map(tuple, h)), False) for h in holes),
                 float(z0), float(z1))


# Each case: world, start, goal, the analytic optimum (metres) with clearance R, mitred.
def _rotated_square():
    # A square turned 45° (half-diagonal 10) that pierces the map's top: around it in the plane z = 10.
    # Mitred, its walls move out by R and its corners by R·√2: the way round bends on the top corner.
    diamond = _prism("diamond", [[40, 50], [50, 40], [60, 50], [50, 60]], 0, 100)
    world = World((0, 0, 0), (100, 100, 40), (), R, (diamond,))
    return world, (30, 50, 10), (70, 50, 10), 2 * math.hypot(20, 10 + SQ2 * R)


def _l_shape():
    # Start in the notch of an L, goal beyond its corner: round either arm's end (the map is
    # symmetric about y = x), two bends: (10 + R, 30 + R) and (-R, 30 + R).
    ell = _prism("ell", [[0, 0], [30, 0], [30, 10], [10, 10], [10, 30], [0, 30]], 0, 100)
    world = World((-20, -20, 0), (60, 60, 30), (), R, (ell,))
    optimum = math.hypot(20 - 11, 31 - 20) + 12 + math.hypot(-1 + 10, 31 + 10)
    return world, (20, 20, 5), (-10, -10, 5), optimum


def _courtyard():
    # From inside a courtyard, below the roof, out: up the (shrunk) courtyard wall, over the roof,
    # down outside, in the plane x = 20: bends (y 16, z 21) and (y -1, z 21).
    court = _prism("court", [[0, 0], [40, 0], [40, 40], [0, 40]], 0, 20, holes=[[[15, 15], [25, 15], [25, 25], [15, 25]]])
    world = World((-30, -30, 0), (70, 70, 60), (), R, (court,))
    optimum = math.hypot(20 - 16, 21 - 5) + 17 + math.hypot(-1 + 20, 21 - 5)
    return world, (20, 20, 5), (20, -20, 5), optimum


def _tower_on_podium():
    # Over a low podium (roof + R = 11 below the flight level 12), round a tower that pierces the map's top.
    podium = _prism("podium", [[0, 0], [40, 0], [40, 40], [0, 40]], 0, 10)
    tower = _prism("tower", [[15, 15], [25, 15], [25, 25], [15, 25]], 10, 50)
    world = World((-20, -20, 0), (60, 60, 30), (), R, (podium, tower))
    return world, (20, -10, 12), (20, 50, 12), 2 * math.hypot(6, 24) + 12


CASES = {"rotated-square": _rotated_square, "l-shape": _l_shape, "courtyard": _courtyard, "tower-on-podium": _tower_on_podium}


def _min_clearance_m(world: World, path_m: np.ndarray) -> float:
    """Independent check: for each leg and prism, the part of the leg within the prism's heights
    widened by the clearance, its 2D distance (GEOS) to the raw footprint (not the offset one).
    Mitred offsets contain the rounded one, so a leg honouring the clearance keeps >= R."""
    best = math.inf
    for a, b in zip(path_m[:-1], path_m[1:]):
        for prism in world.prisms:
            footprint = shapely.Polygon(prism.polygon_m, prism.holes_m)
            z0, z1 = prism.z_min_m - world.clearance_m, prism.z_max_m + world.clearance_m
            dz = b[2] - a[2]
            if dz == 0:
                if not z0 <= a[2] <= z1:
                    continue
                t0, t1 = 0.0, 1.0
            else:
                t0, t1 = sorted(((z0 - a[2]) / dz, (z1 - a[2]) / dz))
                t0, t1 = max(t0, 0.0), min(t1, 1.0)
                if t0 > t1:
                    continue
            p, q = a + t0 * (b - a), a + t1 * (b - a)
            piece = shapely.LineString([p[:2], q[:2]]) if np.any(p[:2] != q[:2]) else shapely.Point(p[:2])
            distance = footprint.distance(piece)
            if dz != 0 and distance < world.clearance_m:  # inside the footprint's shadow: the height decides
                inside_z = max(prism.z_min_m - p[2], p[2] - prism.z_max_m, prism.z_min_m - q[2], q[2] - prism.z_max_m)
                distance = max(distance, inside_z)
            best = min(best, distance)
    return best


def _solve(name: str, world: World, start, goal):
    problem = Problem(world, np.array(start, float), np.array(goal, float))
    return problem, registry.get(name).solve(problem, PlannerSettings(), np.random.default_rng(7))


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("planner", ["visibility", "adapted-rrt-exgwo"])
def test_planned_cost_is_the_analytic_optimum_and_every_leg_keeps_the_clearance(case, planner):
    world, start, goal, optimum = CASES[case]()
    problem, result = _solve(planner, world, start, goal)
    assert result.status == "ok", result.stats
    path = result.path_m
    np.testing.assert_array_equal(path[0], problem.start_m)
    np.testing.assert_array_equal(path[-1], problem.goal_m)
    assert result.cost_m == pytest.approx(path_length_m(path), abs=1e-9)
    assert optimum - 1e-6 <= result.cost_m <= optimum + 1e-3, (result.cost_m, optimum)
    assert path_collision_free(world, path)
    assert _min_clearance_m(world, path) >= R - 1e-9


@pytest.mark.parametrize("case", list(CASES))
def test_the_three_checkers_agree_on_random_segments_near_prisms(case):
    world = CASES[case]()[0]
    rng = np.random.default_rng(3)
    lo, hi = np.array(world.bounds_min_m), np.array(world.bounds_max_m)
    a = rng.uniform(lo, hi, (600, 3))
    b = a + rng.normal(0.0, 8.0, (600, 3))
    numpy_free = NumpyChecker(world).segments_free(a, b)
    grid_free = GridChecker.of_world(world).segments_free(a, b)
    fcl = FclChecker(world)
    fcl_free = np.array([fcl.segment_free(x, y) for x, y in zip(a, b)])
    assert 0.2 < numpy_free.mean() < 0.98  # both kinds of answer occur
    np.testing.assert_array_equal(numpy_free, grid_free)
    np.testing.assert_array_equal(numpy_free, fcl_free)
    points = rng.uniform(lo, hi, (600, 3))
    np.testing.assert_array_equal(GridChecker.of_world(world).points_free(points),
                                  [NumpyChecker(world).point_free(p) for p in points])


def test_touching_an_inflated_prism_is_a_collision_and_the_margin_holds():
    world = _rotated_square()[0]
    grid = GridChecker.of_world(world)
    wall = np.array([45.0, 45.0]) + (R / SQ2) * np.array([-1.0, -1.0])  # on the offset wall x + y = 90 - R·√2
    assert not grid.point_free(np.array([*wall, 5.0]))
    assert not NumpyChecker(world).point_free(np.array([*wall, 5.0]))
    out = wall - 1e-7
    assert grid.point_free(np.array([*out, 5.0])) and NumpyChecker(world).point_free(np.array([*out, 5.0]))
    # a leg along the offset wall touches it
    a, b = np.array([*(wall + [-2, 2]), 5.0]), np.array([*(wall + [2, -2]), 5.0])
    assert not grid.segment_free(a, b) and not NumpyChecker(world).segment_free(a, b)


boxes_strategy = st.lists(
    st.tuples(st.integers(0, 80), st.integers(0, 80), st.integers(0, 20), st.integers(2, 20), st.integers(2, 20),
              st.integers(2, 25)),
    min_size=1, max_size=5,
)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(boxes=boxes_strategy, clearance=st.sampled_from([0.0, 0.5, 2.0]))
def test_a_box_written_as_a_prism_plans_and_checks_exactly_as_the_box(boxes, clearance):
    as_boxes = tuple(Box(f"b{i}", (x, y, z), (x + w, y + d, z + h)) for i, (x, y, z, w, d, h) in enumerate(boxes))
    as_prisms = tuple(_prism(b.name, [[b.min_m[0], b.min_m[1]], [b.max_m[0], b.min_m[1]], [b.max_m[0], b.max_m[1]],
                                      [b.min_m[0], b.max_m[1]]], b.min_m[2], b.max_m[2]) for b in as_boxes)
    world_b = World((0, 0, 0), (100, 100, 50), as_boxes, clearance)
    world_p = World((0, 0, 0), (100, 100, 50), (), clearance, as_prisms)
    rng = np.random.default_rng(11)
    a = rng.uniform(0, 100, (300, 3)) * [1, 1, 0.5]
    b = a + rng.normal(0, 15, (300, 3))
    np.testing.assert_array_equal(NumpyChecker(world_b).segments_free(a, b), NumpyChecker(world_p).segments_free(a, b))
    np.testing.assert_array_equal(GridChecker.of_world(world_b).segments_free(a, b),
                                  GridChecker.of_world(world_p).segments_free(a, b))
    start, goal = np.array([1.0, 1.0, 1.0]), np.array([99.0, 99.0, 30.0])
    if world_b.boxes_containing(start) or world_b.boxes_containing(goal):
        return
    _, by_box = _solve("visibility", world_b, start, goal)
    _, by_prism = _solve("visibility", world_p, start, goal)
    assert by_box.status == by_prism.status
    if by_box.status == "ok":
        assert by_prism.cost_m == pytest.approx(by_box.cost_m, abs=1e-6)
        assert path_collision_free(world_b, by_prism.path_m) and path_collision_free(world_p, by_box.path_m)


def test_plots_draw_prisms_in_3d_and_from_above(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from arrt_mav import plots

    world = _courtyard()[0]
    (court,) = world.prisms
    faces = plots.prism_faces_m(court)
    assert len(faces) == 4 + 4 + 2  # outer and courtyard walls, floor, roof
    fig = plt.figure()
    ax3d = fig.add_subplot(1, 2, 1, projection="3d")
    plots.plot_world_3d(world, ax3d)
    assert len(ax3d.collections) == 1
    ax = fig.add_subplot(1, 2, 2)
    plots.plot_world_top(world, {"p": np.array([[20.0, 20.0, 5.0], [20.0, -20.0, 5.0]])}, ax=ax)
    (patches,) = [c for c in ax.collections if hasattr(c, "get_paths") and len(c.get_paths()) == 1 and c.get_array() is not None]
    path = patches.get_paths()[0]
    assert list(path.codes).count(path.MOVETO) == 2  # the outer ring and the courtyard, filled by winding
    plt.close(fig)


def test_prism_edges_sit_on_convex_vertices_roof_and_floor_outlines():
    from arrt_mav.planners.checker import world_checker

    world = World((-20, -20, 0), (60, 60, 30), (), R, (_prism("ell", [[0, 0], [30, 0], [30, 10], [10, 10], [10, 30], [0, 30]], 5, 20),))
    edges = world_checker(world).edges
    vertical = np.all(edges.vector_m[:, :2] == 0.0, axis=1)
    assert vertical.sum() == 5  # the reflex corner (10, 10) carries none: no shortest path bends there
    assert (~vertical).sum() == 12  # roof and floor outlines, 6 edges each
    top = edges.start_m[~vertical][:, 2]
    inflate = R + 2e-6  # clearance + margin + node offset
    assert set(np.round(top, 9)) == {round(5 - inflate, 9), round(20 + inflate, 9)}


@pytest.mark.parametrize("case", list(CASES))
def test_the_tangency_screen_on_prism_nodes_changes_no_shortest_path(case, monkeypatch):
    """Nodes on prism edges are screened by their walls' normals; without any screen the graph's
    shortest path is the same length."""
    from arrt_mav.planners import visibility

    world, start, goal, _ = CASES[case]()
    screened = visibility.shortest_path_m(world, np.array(start, float), np.array(goal, float), optimise=False)
    original = visibility.graph_nodes

    def unscreened(*args, **kwargs):
        nodes = original(*args, **kwargs)
        return visibility.GraphNodes(nodes.edges, nodes.points_m, nodes.node_edge, nodes.node_t, nodes.node_sides,
                                     np.zeros_like(nodes.node_normals))

    monkeypatch.setattr(visibility, "graph_nodes", unscreened)
    visibility.visibility_graph.cache_clear()
    plain = visibility.shortest_path_m(world, np.array(start, float), np.array(goal, float), optimise=False)
    visibility.visibility_graph.cache_clear()
    assert path_length_m(screened) == pytest.approx(path_length_m(plain), abs=1e-9)


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), vertices=st.integers(3, 40), clearance=st.sampled_from([0.0, 0.3, 2.0]),
       hole=st.booleans())
def test_random_footprints_the_compiled_check_and_the_independent_ones_agree(seed, vertices, clearance, hole):
    """Star-shaped footprints (convex or not, some with collinear runs and a courtyard): the broad phase's
    convex pieces, GEOS on the footprint itself and FCL's convexes give the same answer on every segment."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, vertices))
    radii = rng.uniform(6, 20, vertices)
    radii[rng.random(vertices) < 0.2] = 20.0  # some equal radii: near-collinear and repeated shapes
    outer = np.column_stack([50 + radii * np.cos(angles), 50 + radii * np.sin(angles)]).round(3)
    holes = []
    if hole:
        ring = np.column_stack([50 + 3 * np.cos(np.linspace(0, 2 * np.pi, 7)[:-1]), 50 + 3 * np.sin(np.linspace(0, 2 * np.pi, 7)[:-1])])
        holes = [ring.round(3).tolist()]
    footprint = shapely.Polygon(outer.tolist(), holes)
    if not footprint.is_valid or footprint.area < 1.0:
        return
    world = World((0, 0, 0), (100, 100, 40), (), clearance, (_prism("p", outer.tolist(), 5, 25, holes),))
    a = rng.uniform([0, 0, 0], [100, 100, 40], (400, 3))
    b = a + rng.normal(0, 12, (400, 3))
    grid_free = GridChecker.of_world(world).segments_free(a, b)
    np.testing.assert_array_equal(grid_free, NumpyChecker(world).segments_free(a, b))
    fcl = FclChecker(world)
    np.testing.assert_array_equal(grid_free[:80], [fcl.segment_free(x, y) for x, y in zip(a[:80], b[:80])])


def _write(tmp_path, obstacles, vehicles, clearance_m=0.0, bounds=((0, 0, 0), (60, 60, 30))):
    import yaml

    doc = {"name": "t", "bounds": {"min": list(bounds[0]), "max": list(bounds[1])}, "obstacles": obstacles,
           "vehicles": vehicles, "planner": {"algorithm": "visibility", "clearance_m": clearance_m}}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


POINT = ["--vehicle-radius", "0", "--position-uncertainty", "0"]  # a point vehicle: the map's clearance alone


def test_a_prism_shelf_over_the_start_lowers_the_takeoff_and_names_it(tmp_path, capsys):
    import json

    from arrt_mav.cli import main

    shelf = {"name": "shelf", "polygon": [[0, 0], [6, 0], [2, 5]], "z_min_m": 3.8, "z_max_m": 4.0}
    path = _write(tmp_path, [shelf], [{"id": "u", "start": [2, 2, 0], "goal": [40, 40, 10]}], clearance_m=0.5)
    assert main(["plan", path, "--json", *POINT]) == 0
    out = json.loads(capsys.readouterr().out)["vehicles"][0]
    assert out["takeoff_climb_m"] == pytest.approx(3.2, abs=1e-4)  # 3.8 - 0.5 clearance - 0.1 margin
    assert any("takeoff lowered to 3.20 m" in note and "shelf" in note for note in out["notes"])
    assert main(["plan", path, "--json"]) == 3  # the daemon's airframe: no room, said so
    assert "no room to take off above the start [2, 2, 0]: obstacle 'shelf'" in capsys.readouterr().err


def test_the_margin_escape_leaves_a_prism_through_its_nearest_wall(tmp_path, capsys):
    import json

    from arrt_mav.cli import main

    # a start 0.05 m from a turned wall (inside the 0.1 m margin): the escape is the last centimetres
    near = {"name": "near", "polygon": [[0, 0], [4.95, 0], [4.95, 10], [0, 10]], "z_min_m": 0, "z_max_m": 20}
    path = _write(tmp_path, [near], [{"id": "u", "start": [5, 5, 10], "goal": [25, 35, 10]}])
    assert main(["plan", path, "--airborne", "--end", "loiter", "--json", *POINT]) == 0
    route = np.array(json.loads(capsys.readouterr().out)["vehicles"][0]["flown"])
    assert np.linalg.norm(route[1] - route[0]) <= 0.3 + 1e-5
    world = World((0, 0, 0), (60, 60, 30), (), 0.1 - 1e-5, (_prism("near", near["polygon"], 0, 20),))
    assert path_collision_free(world, route[1:])


def test_a_narrow_window_in_a_turned_wall_of_prisms_is_found():
    """A 1 m window in a wall at 30° made of four prisms (left, right, below, above; the wall pierces the
    map's sides and top): both planners fly through it, no longer than through its centre."""
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))

    def slab(u0, u1):  # wall coordinates: u along the wall, v across it (1 m thick)
        return [[50 + u * c - v * s, 50 + u * s + v * c] for u, v in ((u0, 0), (u1, 0), (u1, 1), (u0, 1))]

    wall = (_prism("left", slab(-200, 0), 0, 100), _prism("right", slab(1, 200), 0, 100),
            _prism("below", slab(0, 1), 0, 10), _prism("above", slab(0, 1), 11, 100))
    world = World((0, 0, 0), (100, 100, 40), (), 0.0, wall)
    start = np.array([50 + 8 * c + 20 * s, 50 + 8 * s - 20 * c, 3.0])
    goal = np.array([50 - 6 * c - 20 * s, 50 - 6 * s + 20 * c, 25.0])
    centre = np.array([50 + 0.5 * c - 0.5 * s, 50 + 0.5 * s + 0.5 * c, 10.5])
    through_centre = np.linalg.norm(centre - start) + np.linalg.norm(goal - centre)
    costs = []
    for planner in ("visibility", "adapted-rrt-exgwo"):
        problem, result = _solve(planner, world, start, goal)
        assert result.status == "ok"
        assert path_collision_free(world, result.path_m)
        assert np.linalg.norm(goal - start) < result.cost_m <= through_centre
        costs.append(result.cost_m)
    assert costs[1] == pytest.approx(costs[0], abs=1e-3)
