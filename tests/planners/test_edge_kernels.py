"""The compiled bend moves (`_edge_kernels.py` behind `edge_geometry`) against the numpy code
they replaced, kept below as the reference: the same outputs (to 1e-9) and the same accept /
reject decisions, on seeded random inputs and on real paths of the hard and paper maps."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from arrt_mav import broad_phase
from arrt_mav.maps.hard import hard_cases
from arrt_mav.planners import edge_geometry as eg
from arrt_mav.planners import refine
from arrt_mav.planners.checker import world_checker
from arrt_mav.planners.edge_geometry import EdgeBends, EdgeSet
from arrt_mav.planners.global_stage import global_shortest_path
from arrt_mav.planners.obstacle_management import ObstacleManager
from arrt_mav.world import World, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
TOL = 1e-9


# ----------------------------------------------------- reference: the numpy implementation


def ref_best_t_on_lines(start_m, vector_m, a_m, b_m):
    length2 = np.einsum("ij,ij->i", vector_m, vector_m)
    safe = np.where(length2 > 0.0, length2, 1.0)
    ta = np.einsum("ij,ij->i", a_m - start_m, vector_m) / safe
    tb = np.einsum("ij,ij->i", b_m - start_m, vector_m) / safe
    ra = np.linalg.norm(a_m - (start_m + ta[:, None] * vector_m), axis=1)
    rb = np.linalg.norm(b_m - (start_m + tb[:, None] * vector_m), axis=1)
    total = ra + rb
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(total > 0.0, ta + (tb - ta) * ra / np.where(total > 0.0, total, 1.0), 0.5 * (ta + tb))
    return np.clip(np.where(length2 > 0.0, t, 0.0), 0.0, 1.0)


def ref_leg_lengths_m(path_m):
    return np.linalg.norm(np.diff(path_m, axis=0), axis=1)


def ref_length_m(bends):
    return float(ref_leg_lengths_m(bends.path_m).sum())


def ref_points_m(edges, edge_ids, t):
    return edges.start_m[edge_ids] + np.asarray(t, dtype=float)[..., None] * edges.vector_m[edge_ids]


def ref_legs_free(checker, a_m, p_m, b_m):
    n = len(p_m)
    free = checker.segments_free(np.concatenate([a_m, p_m]), np.concatenate([p_m, b_m]))
    return free[:n] & free[n:]


def ref_coordinate_sweep(bends, edges, checker, halvings=5):
    before = ref_length_m(bends)
    for parity in (1, 0):
        idx = np.flatnonzero((bends.edge >= 0) & (np.arange(len(bends.edge)) % 2 == parity))
        if len(idx) == 0:
            continue
        e = bends.edge[idx]
        a = bends.path_m[idx - 1]
        b = bends.path_m[idx + 1]
        t_old = bends.t[idx]
        t_new = ref_best_t_on_lines(edges.start_m[e], edges.vector_m[e], a, b)
        pending = np.ones(len(idx), dtype=bool)
        for _ in range(halvings + 1):
            sel = np.flatnonzero(pending)
            if len(sel) == 0:
                break
            p = ref_points_m(edges, e[sel], t_new[sel])
            ok = ref_legs_free(checker, a[sel], p, b[sel])
            old_cost = np.linalg.norm(bends.path_m[idx[sel]] - a[sel], axis=1) + np.linalg.norm(b[sel] - bends.path_m[idx[sel]], axis=1)
            new_cost = np.linalg.norm(p - a[sel], axis=1) + np.linalg.norm(b[sel] - p, axis=1)
            ok &= new_cost <= old_cost
            done = sel[ok]
            bends.t[idx[done]] = t_new[done]
            bends.path_m[idx[done]] = p[ok]
            pending[done] = False
            t_new[sel] = 0.5 * (t_new[sel] + t_old[sel])
    return before - ref_length_m(bends)


def _rowdot(x, y):
    return np.einsum("ij,ij->i", x, y)


def ref_newton_direction(bends, edges, movable):
    legs = np.diff(bends.path_m, axis=0)
    norms = np.maximum(np.sqrt(_rowdot(legs, legs)), 1e-12)
    unit = legs / norms[:, None]
    d = edges.vector_m[bends.edge[movable]]
    ud_before = _rowdot(unit[movable - 1], d)
    ud_after = _rowdot(unit[movable], d)
    dd = _rowdot(d, d)
    grad = ud_before - ud_after
    hess = np.diag((dd - ud_before**2) / norms[movable - 1] + (dd - ud_after**2) / norms[movable])
    pair = np.flatnonzero(movable[1:] == movable[:-1] + 1)
    if len(pair):
        i, j = pair, pair + 1
        off = -(_rowdot(d[i], d[j]) - ud_after[i] * ud_before[j]) / norms[movable[i]]
        hess[i, j] = off
        hess[j, i] = off
    t = bends.t[movable]
    free = ~(((t <= 0.0) & (grad > 0.0)) | ((t >= 1.0) & (grad < 0.0)))
    step = np.zeros(len(movable))
    if free.any():
        h = hess[np.ix_(free, free)]
        h[np.diag_indices_from(h)] += 1e-9 * max(float(np.abs(np.diag(h)).max()), 1e-9)
        try:
            step[free] = -np.linalg.solve(h, grad[free])
        except np.linalg.LinAlgError:
            step[free] = -grad[free]
    return grad, step


def ref_newton_polish(bends, edges, checker, iterations=30, tol_m=1e-9):
    before = ref_length_m(bends)
    movable = np.flatnonzero(bends.edge >= 0)
    if len(movable) == 0:
        return 0.0, True
    for _ in range(iterations):
        current = ref_length_m(bends)
        grad, step = ref_newton_direction(bends, edges, movable)
        if -0.5 * float(grad @ step) < tol_m:
            return before - ref_length_m(bends), True
        accepted = False
        alpha = 1.0
        collisions = 0
        for _ in range(20):
            t_try = np.clip(bends.t[movable] + alpha * step, 0.0, 1.0)
            trial = bends.path_m.copy()
            trial[movable] = ref_points_m(edges, bends.edge[movable], t_try)
            if float(ref_leg_lengths_m(trial).sum()) < current - 1e-13:
                if checker.path_free(trial):
                    bends.t[movable] = t_try
                    bends.path_m = trial
                    accepted = True
                    break
                collisions += 1
                if collisions >= 3:
                    break
            alpha *= 0.5
        if not accepted or bool(np.any(ref_leg_lengths_m(bends.path_m) < 1e-7)):
            return before - ref_length_m(bends), False
        if current - ref_length_m(bends) < tol_m:
            return before - ref_length_m(bends), True
    return before - ref_length_m(bends), False


def ref_move_to_best_edges(bends, edges, checker, idx, options):
    owner = np.repeat(np.arange(len(idx)), [len(m) for m in options])
    if len(owner) == 0:
        return False
    option = np.concatenate(options).astype(int)
    keep = option != bends.edge[idx[owner]]
    owner, option = owner[keep], option[keep]
    if len(option) == 0:
        return False
    a = bends.path_m[idx[owner] - 1]
    b = bends.path_m[idx[owner] + 1]
    t = ref_best_t_on_lines(edges.start_m[option], edges.vector_m[option], a, b)
    p = ref_points_m(edges, option, t)
    cost = np.linalg.norm(p - a, axis=1) + np.linalg.norm(b - p, axis=1)
    here = bends.path_m[idx[owner]]
    old = np.linalg.norm(here - a, axis=1) + np.linalg.norm(b - here, axis=1)
    better = np.flatnonzero(cost < old - 1e-12)
    if len(better) == 0:
        return False
    better = better[ref_legs_free(checker, a[better], p[better], b[better])]
    if len(better) == 0:
        return False
    better = better[np.lexsort((cost[better], owner[better]))]
    first = np.concatenate([[True], owner[better][1:] != owner[better][:-1]])
    for k in better[first]:
        i = idx[owner[k]]
        bends.edge[i], bends.t[i], bends.path_m[i] = option[k], t[k], p[k]
    return True


def ref_switch_box_edges(bends, edges, checker):
    switched = False
    positions = np.arange(len(bends.edge))
    for parity in (1, 0):
        idx = np.flatnonzero((bends.edge >= 0) & (positions % 2 == parity))
        if len(idx):
            options = [edges.of_box(edges.box_index[e]) for e in bends.edge[idx]]
            switched = ref_move_to_best_edges(bends, edges, checker, idx, options) or switched
    return switched


def ref_visible_later(path_m, checker):
    k = len(path_m)
    iu, ju = np.triu_indices(k, k=1)
    visible = np.zeros((k, k), dtype=bool)
    visible[iu, ju] = checker.segments_free(path_m[iu], path_m[ju])
    return visible


def ref_greedy_shortcut_indices(visible):
    k = len(visible)
    kept = [0]
    while kept[-1] != k - 1:
        i = kept[-1]
        seen = np.flatnonzero(visible[i, i + 1 :])
        kept.append(i + 1 + int(seen[-1]) if len(seen) else i + 1)
    return np.array(kept)


def ref_drop_removable(bends, checker):
    if len(bends.path_m) <= 2:
        return False
    kept = ref_greedy_shortcut_indices(ref_visible_later(bends.path_m, checker))
    if len(kept) == len(bends.path_m):
        return False
    bends.path_m, bends.edge, bends.t = bends.path_m[kept], bends.edge[kept], bends.t[kept]
    return True


def ref_insertion_trials(bends, edges, checker, limit=3, free_options=None):
    """edge_geometry.insertion_trials before its compiled gain screen: every bound bend tried."""
    if len(checker.lo_m) == 0:
        return []
    min_gain_m = eg._INSERTION_MIN_GAIN * ref_length_m(bends)
    trials = []
    for i in np.flatnonzero(bends.edge >= 0):
        trials += eg._edge_bound_trials(bends, int(i), edges, checker, min_gain_m)
    for i, options in (free_options or {}).items():
        for target in eg._free_targets(bends, i, options, edges, min_gain_m)[: eg._FREE_TARGET_TRIES]:
            trial = eg._bridge(bends, i, *target, edges, checker)
            if trial is not None:
                trials.append(trial)
                break
    trials.sort(key=ref_length_m)
    return trials[:limit]


def ref_edge_distances_m(point_m, edges, ids):
    rel = point_m[None, :] - edges.start_m[ids]
    vec = edges.vector_m[ids]
    length2 = np.einsum("ij,ij->i", vec, vec)
    s = np.clip(np.einsum("ij,ij->i", rel, vec) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(rel - s[:, None] * vec, axis=1)


def ref_nearest_edges(point_m, edges, checker, k):
    grid = checker.grid
    radius = 1.0 / float(grid.inv_cell.max())
    scratch = np.empty(len(grid.lo), dtype=np.int64)
    while True:
        count = broad_phase.boxes_near_point(point_m, grid, radius + 2 * eg.NODE_OFFSET_M, scratch)
        ids = edges.of_boxes(np.sort(scratch[:count]))
        dist = ref_edge_distances_m(point_m, edges, ids)
        order = np.argsort(dist, kind="stable")[:k]
        if (len(order) == k and dist[order[-1]] <= radius) or count == len(grid.lo):
            return ids[order]
        radius *= 2.0


# ------------------------------------------------------------------------ inputs


def _small_worlds() -> list[tuple[str, World, list[tuple[np.ndarray, np.ndarray]]]]:
    out = []
    for case in hard_cases(small_only=True):
        world = World(case.bounds_min_m, case.bounds_max_m, case.boxes, case.clearance_m)
        out.append((case.name, world, [(np.array(v.start_m, float), np.array(v.goal_m, float)) for v in case.vehicles]))
    for name in ("paper-small", "paper-crowded"):
        mission = load_mission(MISSIONS / f"{name}.yaml")
        out.append((name, mission.world, [(np.array(v.start_m, float), np.array(v.goal_m, float)) for v in mission.vehicles]))
    return out


WORLDS = _small_worlds()


def _input_paths(world: World, pairs, seed: int = 5) -> list[np.ndarray]:
    """Real input paths: each straight start-goal line mended with Algorithm 2's detours (where
    that succeeds), and the global stage's path with random free detour vertices on every leg."""
    checker = world_checker(world)
    manager = ObstacleManager(world, checker)
    rng = np.random.default_rng(seed)
    paths = []
    for s, g in pairs:
        mended = manager.detour_path(np.stack([s, g]))
        if mended is not None:
            paths.append(mended)
        found = global_shortest_path(world, s, g).path_m
        if found is not None:
            paths.append(_detoured(found, world, rng))
    return paths


def _detoured(path_m: np.ndarray, world: World, rng: np.random.Generator, extra: int = 3) -> np.ndarray:
    """`path_m` with up to `extra` random free vertices near each leg (every new leg free)."""
    checker = world_checker(world).planning
    scale_m = 0.05 * float(np.linalg.norm(np.subtract(world.bounds_max_m, world.bounds_min_m)))
    out = [path_m[0]]
    for a, b in zip(path_m[:-1], path_m[1:]):
        for k in range(extra):
            p = world.clamp(a + (k + 1) / (extra + 1) * (b - a) + rng.normal(scale=scale_m, size=3))
            if checker.segment_free(out[-1], p) and checker.segment_free(p, b):
                out.append(p)
        out.append(b)
    return np.array(out)


def _snapped_bends(world: World, path_m: np.ndarray) -> EdgeBends:
    """refine's first steps on a real path: shortcut, subdivide, pull, drop, snap to edges."""
    wc = world_checker(world)
    start = refine.shortcut_path(refine._drop_duplicates(path_m), world, wc.planning)
    bends = EdgeBends(start, np.full(len(start), -1), np.zeros(len(start)))
    bends = refine._subdivide(bends, 16)
    refine._pull_free_vertices(bends, wc.planning, 12)
    eg.drop_removable(bends, wc.planning)
    refine._snap_free_vertices(bends, wc.edges, wc.planning)
    return bends


def _perturbed(bends: EdgeBends, edges: EdgeSet, rng: np.random.Generator) -> EdgeBends:
    """The bends moved along their edges at random, some to an end (t exactly 0 or 1)."""
    out = bends.copy()
    bound = np.flatnonzero(out.edge >= 0)
    t = np.clip(out.t[bound] + rng.normal(scale=0.3, size=len(bound)), 0.0, 1.0)
    ends = rng.random(len(bound)) < 0.2
    t[ends] = rng.integers(0, 2, int(ends.sum()))
    out.t[bound] = t
    out.path_m[bound] = ref_points_m(edges, out.edge[bound], t)
    return out


@functools.cache
def _all_states(per_path: int = 3) -> tuple[tuple[World, EdgeBends], ...]:
    """(world, bends) pairs from real paths, as snapped and perturbed (built once)."""
    rng = np.random.default_rng(9)
    out = []
    for _, world, pairs in WORLDS:
        edges = world_checker(world).edges
        for path in _input_paths(world, pairs):
            bends = _snapped_bends(world, path)
            out.append((world, bends))
            if np.any(bends.edge >= 0):
                out += [(world, _perturbed(bends, edges, rng)) for _ in range(per_path)]
    return tuple(out)


def _states():
    for world, bends in _all_states():
        yield world, bends.copy()


def _assert_same(new: EdgeBends, old: EdgeBends) -> None:
    assert new.path_m.shape == old.path_m.shape
    np.testing.assert_array_equal(new.edge, old.edge)
    np.testing.assert_allclose(new.t, old.t, rtol=0, atol=TOL)
    np.testing.assert_allclose(new.path_m, old.path_m, rtol=0, atol=TOL)


# ------------------------------------------------------------------------ tests


def test_best_t_on_lines_matches_numpy_on_random_and_degenerate_rows():
    rng = np.random.default_rng(7)
    n = 4000
    start = rng.normal(scale=50, size=(n, 3))
    vector = rng.normal(scale=20, size=(n, 3))
    vector[::7] = 0.0  # degenerate edges
    vector[1::11, :2] = 0.0  # axis-aligned, as box edges are
    a = rng.normal(scale=50, size=(n, 3))
    b = rng.normal(scale=50, size=(n, 3))
    a[2::13] = start[2::13] + 0.3 * vector[2::13]  # a on the line
    b[3::17] = a[3::17]
    np.testing.assert_allclose(eg.best_t_on_lines(start, vector, a, b), ref_best_t_on_lines(start, vector, a, b), rtol=0, atol=TOL)


def test_path_length_matches_numpy_sum_for_every_size():
    rng = np.random.default_rng(8)
    for k in [1, 2, 3, 8, 9, 16, 17, 100, 129, 130, 300, 1000]:
        path = rng.normal(scale=100, size=(k, 3))
        bends = EdgeBends(path, np.full(k, -1), np.zeros(k))
        assert bends.length_m == pytest.approx(ref_length_m(bends), abs=TOL)


def test_coordinate_sweep_matches_numpy():
    moved = 0
    for world, bends in _states():
        wc = world_checker(world)
        new, old = bends.copy(), bends.copy()
        gain_new = eg.coordinate_sweep(new, wc.edges, wc.planning)
        gain_old = ref_coordinate_sweep(old, wc.edges, wc.planning)
        _assert_same(new, old)
        assert gain_new == pytest.approx(gain_old, abs=TOL)
        moved += gain_old > 0
    assert moved > 10  # the inputs exercise accepted moves, not only rejections


def test_newton_direction_and_polish_match_numpy():
    outcomes = set()
    for world, bends in _states():
        wc = world_checker(world)
        movable = np.flatnonzero(bends.edge >= 0)
        if len(movable):
            grad_new, step_new = eg._newton_direction(bends.copy(), wc.edges, movable)
            grad_old, step_old = ref_newton_direction(bends.copy(), wc.edges, movable)
            np.testing.assert_allclose(grad_new, grad_old, rtol=0, atol=TOL)
            np.testing.assert_allclose(step_new, step_old, rtol=1e-9, atol=TOL)
        new, old = bends.copy(), bends.copy()
        gain_new, converged_new = eg.newton_polish(new, wc.edges, wc.planning)
        gain_old, converged_old = ref_newton_polish(old, wc.edges, wc.planning)
        _assert_same(new, old)
        assert converged_new == converged_old
        assert gain_new == pytest.approx(gain_old, abs=TOL)
        outcomes.add(converged_old)
    assert outcomes == {True, False}


def test_edge_switches_and_moves_to_candidate_edges_match_numpy():
    rng = np.random.default_rng(11)
    switched = moved = 0
    for world, bends in _states():
        wc = world_checker(world)
        edges = wc.edges
        new, old = bends.copy(), bends.copy()
        result = eg.switch_box_edges(new, edges, wc.planning)
        assert result == ref_switch_box_edges(old, edges, wc.planning)
        _assert_same(new, old)
        switched += result
        # Every odd vertex to random candidate edges (its own among them, and repeats).
        idx = np.arange(1, len(bends.edge) - 1, 2)
        options = [rng.integers(0, edges.count, rng.integers(0, 30)) for _ in idx]
        for k, i in enumerate(idx):
            if bends.edge[i] >= 0 and rng.random() < 0.5:
                options[k] = np.concatenate([options[k], [bends.edge[i]], edges.of_box(edges.box_index[bends.edge[i]])])
        new, old = bends.copy(), bends.copy()
        result = eg.move_to_best_edges(new, edges, wc.planning, idx, options)
        assert result == ref_move_to_best_edges(old, edges, wc.planning, idx, options)
        _assert_same(new, old)
        moved += result
    assert switched > 0 and moved > 0


def test_drop_removable_matches_the_full_visibility_shortcut():
    rng = np.random.default_rng(12)
    dropped = 0
    for world, bends in _states():
        checker = world_checker(world).planning
        noisy = bends.copy()  # extra free vertices near the path, some removable
        if len(noisy.path_m) > 2:
            extra = noisy.path_m[1:-1] + rng.normal(scale=0.5, size=noisy.path_m[1:-1].shape)
            noisy = EdgeBends(np.vstack([noisy.path_m[:1], extra, noisy.path_m]), np.concatenate([[-1], np.full(len(extra), -1), noisy.edge]),
                              np.concatenate([[0.0], np.zeros(len(extra)), noisy.t]))
        for state in (bends, noisy):
            for edges in (None, world_checker(world).edges):  # without / with the bends' boxes screen
                new, old = state.copy(), state.copy()
                result = eg.drop_removable(new, checker, edges)
                assert result == ref_drop_removable(old, checker)
                _assert_same(new, old)
                dropped += result
    assert dropped > 0


def test_nearest_edges_and_distances_match_numpy():
    rng = np.random.default_rng(13)
    for name, world, _ in WORLDS:
        wc = world_checker(world)
        edges = wc.edges
        lo, hi = np.asarray(world.bounds_min_m, float), np.asarray(world.bounds_max_m, float)
        points = rng.uniform(lo, hi, size=(20, 3))
        corners = edges.start_m[rng.integers(0, edges.count, 5)] if edges.count else np.zeros((0, 3))
        for point in np.vstack([points, corners]):  # corners: equal distances, ties
            ids = np.arange(edges.count)
            np.testing.assert_allclose(refine._edge_distances_m(point, edges, ids), ref_edge_distances_m(point, edges, ids), rtol=0, atol=TOL)
            if edges.count:
                np.testing.assert_array_equal(refine._nearest_edges(point, edges, wc.planning, 4), ref_nearest_edges(point, edges, wc.planning, 4))


def test_insertion_trials_screen_skips_only_bends_without_trials():
    tried = 0
    for world, bends in _states():
        wc = world_checker(world)
        options = refine._free_vertex_options(bends, wc.edges, wc.planning)
        new = eg.insertion_trials(bends.copy(), wc.edges, wc.planning, free_options=options)
        old = ref_insertion_trials(bends.copy(), wc.edges, wc.planning, free_options=options)
        assert len(new) == len(old)
        for a, b in zip(new, old):
            _assert_same(a, b)
        tried += len(old)
    assert tried > 0


@pytest.fixture
def numpy_moves(monkeypatch):
    """edge_geometry and refine running the reference numpy moves instead of the kernels."""

    def use_reference():
        for name, fn in (
            ("best_t_on_lines", ref_best_t_on_lines), ("coordinate_sweep", ref_coordinate_sweep),
            ("newton_polish", ref_newton_polish), ("move_to_best_edges", ref_move_to_best_edges),
            ("switch_box_edges", ref_switch_box_edges),
            ("drop_removable", lambda bends, checker, edges=None: ref_drop_removable(bends, checker)),
        ):
            monkeypatch.setattr(eg, name, fn)
            if hasattr(refine, name):
                monkeypatch.setattr(refine, name, fn)
        monkeypatch.setattr(EdgeBends, "length_m", property(ref_length_m))

    return use_reference


@pytest.mark.parametrize("name", [name for name, _, _ in WORLDS])
def test_refine_paths_match_the_numpy_moves(name, numpy_moves):
    _, world, pairs = next(w for w in WORLDS if w[0] == name)
    paths = _input_paths(world, pairs)
    assert paths
    new = [refine.refine_path(p, world) for p in paths]
    numpy_moves()
    old = [refine.refine_path(p, world) for p in paths]
    for a, b in zip(new, old):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
