"""Prioritised planning: each vehicle in turn is made conflict-free against those before it.

Order: every higher `priority` before a lower one (default 0); within a priority the planner
tries several orders (`candidate_orders`: the longest flight first, the file's order, the shortest
first, seeded shuffles) and keeps the plan with the fewest grounded vehicles, then the smallest
makespan, then the smallest sum of arrivals, within a budget of exact pair tests (work, not time:
the same input gives the same plan). Vehicles not planned yet are taken to stand at their start
for ever (they have not left), so a route planned earlier never runs over a start the later
vehicle cannot leave in time; vehicles that failed to plan (`standing`) stand there all along.

For each vehicle, on its own (independent) route:
1. Delay. Repeatedly take the earliest conflict with a fixed vehicle and add the smallest hold
   that clears it: at the point where the conflicting leg begins (at the start: a later
   departure), or, when the conflict is with the vehicle's arrival, before its last leg. A
   vehicle hit while it waits at a point moves that wait one point earlier.
2. Re-plan. When holds cannot resolve it (the other vehicle stands there for ever, e.g. at its
   goal; the total delay would pass `max_delay_s`; or too many rounds), the blocking vehicle's
   pieces that conflict become boxes (grown by the separation) in the map, with the stands that
   never leave (others' goals, starts not planned yet) within 3 x the
   separation of the route (dropped again when they leave no way through); boxes over the
   vehicle's own start or goal are left out. The route is planned again with the leg planner and
   step 1 runs on the new route. Up to `max_replans` times. A vehicle that must wait long
   (`_detour_threshold_s`) also tries a route around what its own schedule met, and flies
   whichever arrives first.
3. Reorder: when neither works and the two have the same priority, the blocked vehicle goes just
   before the one that blocked it and the fleet is planned again (up to `max_reorders` times).
4. Fail with `FleetConflictError` naming the pair and the place (or, with `ground_unresolved`,
   keep the vehicle at its start and name it in `FleetPlan.grounded`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Literal, Sequence

import numpy as np

from arrt_mav.fleet.conflicts import DEFAULT_PIECE_M, Approach, FleetChecker, Hits, find_conflicts, min_separation
from arrt_mav.fleet.closest_approach import clearing_shifts_s
from arrt_mav.fleet.segments import HOLD, LEG, PRE, Pieces, concat, route_pieces
from arrt_mav.fleet.timing import SpeedModel, TimedRoute, distinct_points, schedule
from arrt_mav.world import Box, World

RoutePlanner = Callable[[World, np.ndarray, np.ndarray], np.ndarray]
"""plan_route(world, start_m, goal_m) -> the flown route (N, 3), first = start, last = goal.

Raise NoRouteError (with a one-line reason) when the world has no route."""

Method = Literal["none", "delay", "replan"]


class NoRouteError(Exception):
    """The leg planner found no route; the message says why."""


class FleetConflictError(Exception):
    """Two vehicles cannot be kept apart within the map: the pair, the place and the time."""

    def __init__(self, vehicle_a: str, vehicle_b: str, point_m: Sequence[float], time_s: float | None, reason: str) -> None:
        self.vehicle_a, self.vehicle_b = vehicle_a, vehicle_b
        self.point_m = tuple(float(v) for v in point_m)
        self.time_s = time_s
        self.reason = reason
        x, y, z = self.point_m
        when = f" at t = {time_s:.1f} s" if time_s is not None and np.isfinite(time_s) else ""
        super().__init__(f"{vehicle_a} and {vehicle_b} cannot be kept apart near ({x:.1f}, {y:.1f}, {z:.1f}) m{when}: {reason}")


@dataclass(frozen=True)
class FleetVehicle:
    id: str
    start_m: tuple[float, float, float]
    goal_m: tuple[float, float, float]
    speed: SpeedModel = field(default_factory=SpeedModel)
    start_time_s: float = 0.0
    priority: float = 0.0


@dataclass(frozen=True)
class FleetSettings:
    separation_m: float = 5.0
    time_margin_s: float = 2.0
    max_delay_s: float = 600.0  # per vehicle: beyond it, re-plan instead of waiting longer
    max_replans: int = 5
    max_rounds: int = 300  # delay rounds per route before giving up on holds
    max_reorders: int = 5  # times a blocked vehicle may go before its blocker (equal priorities only)
    restarts: int = 4  # orders tried beyond the first (candidate_orders); the best makespan, then sum of arrivals, wins
    detour_if_wait_s: float = 10.0  # a vehicle that must wait longer (and over a fifth of its flight) also tries a route around what it met
    max_detour_boxes: int = 200
    work_budget_pairs: int = 20_000_000  # no new order once this many exact pair tests were made (deterministic, unlike time)
    piece_m: float = DEFAULT_PIECE_M
    volumes: bool = False  # also keep the operational intents' 4D volumes apart (arrt_mav.fleet.intents)
    hold_after_takeoff: bool = False  # a wait before leaving is flown in the air above the start, not as a later launch
    ground_unresolved: bool = False  # a vehicle that cannot be kept apart stays at its start (named) instead of failing all

    def __post_init__(self) -> None:
        if not (np.isfinite(self.separation_m) and self.separation_m > 0):
            raise ValueError(f"separation_m must be > 0 m, got {self.separation_m}")
        if not (np.isfinite(self.time_margin_s) and self.time_margin_s >= 0):
            raise ValueError(f"time_margin_s must be >= 0 s, got {self.time_margin_s}")
        if not self.max_delay_s > 0:
            raise ValueError(f"max_delay_s must be > 0 s, got {self.max_delay_s}")
        if self.max_replans < 0 or self.max_rounds < 1 or self.max_reorders < 0:
            raise ValueError("max_replans and max_reorders must be >= 0 and max_rounds >= 1")


@dataclass(frozen=True)
class VehicleOutcome:
    vehicle_id: str
    route: TimedRoute  # what it flies, holds included
    independent: TimedRoute  # its own route at its own start time, as planned alone
    method: Method  # what resolved its conflicts ("none": it had none)
    delay_s: float  # holds added (a later start included)
    conflicts: int  # vehicles (planned before it, or still at their starts) its independent schedule came too close to
    replans: int

    @property
    def arrival_delay_s(self) -> float:
        return self.route.end_time_s - self.independent.end_time_s


@dataclass(frozen=True)
class FleetPlan:
    outcomes: tuple[VehicleOutcome, ...]  # in the order of the vehicles given (those that fly)
    settings: FleetSettings
    closest: Approach | None  # the closest approach of any two vehicles, margin applied
    grounded: tuple[tuple[str, str], ...] = ()  # (id, why) of vehicles kept on the ground (ground_unresolved)

    @property
    def min_separation_m(self) -> float:
        return self.closest.distance_m if self.closest else float("inf")

    @property
    def makespan_s(self) -> float:
        return max(o.route.end_time_s for o in self.outcomes)

    @property
    def independent_makespan_s(self) -> float:
        return max(o.independent.end_time_s for o in self.outcomes)

    @property
    def arrivals_sum_s(self) -> float:
        return float(sum(o.route.end_time_s for o in self.outcomes))

    @property
    def independent_arrivals_sum_s(self) -> float:
        return float(sum(o.independent.end_time_s for o in self.outcomes))

    @property
    def score(self) -> tuple[int, float, float]:
        """What the planner minimises over the orders it tries: vehicles grounded, makespan, then the sum of arrivals."""
        return (len(self.grounded), round(self.makespan_s, 6), round(self.arrivals_sum_s, 6))

    @property
    def total_delay_s(self) -> float:
        return float(sum(o.delay_s for o in self.outcomes))

    def resolved_by(self) -> dict[str, int]:
        """Conflicts resolved per method (a vehicle's conflicts count for the method that resolved it)."""
        counts = {"delay": 0, "replan": 0}
        for o in self.outcomes:
            if o.method != "none":
                counts[o.method] += o.conflicts
        return counts


def priority_order(vehicles: Sequence[FleetVehicle]) -> list[int]:
    """Indices, highest priority first, ties in the given order."""
    return sorted(range(len(vehicles)), key=lambda i: (-vehicles[i].priority, i))


def check_endpoints(ids: Sequence[str], firsts_m: Sequence, lasts_m: Sequence, separation_m: float, boxes: bool = False) -> None:
    """Vehicles stand at their first point before leaving and at their last after arriving, so no
    two of those points (and no last point and another's first) may be closer than the separation.

    `boxes`: in the geometry of the 4D volumes (arrt_mav.fleet.intents), where two stands meet
    when they are closer than the separation along every axis at once. Every pair is found at
    once (a k-d tree); the first of the vehicles' order is reported."""
    from scipy.spatial import cKDTree

    n = len(ids)
    if n < 2:
        return
    points = np.vstack([np.asarray(firsts_m, dtype=float).reshape(n, 3), np.asarray(lasts_m, dtype=float).reshape(n, 3)])
    metric = np.inf if boxes else 2.0
    pairs = cKDTree(points).query_pairs(np.nextafter(separation_m, 0.0), p=metric, output_type="ndarray")
    if len(pairs) == 0:
        return
    owner = np.concatenate([np.arange(n), np.arange(n)])
    a, b = pairs[:, 0], pairs[:, 1]
    pairs = pairs[owner[a] != owner[b]]
    if len(pairs) == 0:
        return
    lo, hi = np.minimum(owner[pairs[:, 0]], owner[pairs[:, 1]]), np.maximum(owner[pairs[:, 0]], owner[pairs[:, 1]])
    k = int(np.lexsort((hi, lo))[0])
    pa, pb = (pairs[k] if owner[pairs[k, 0]] == lo[k] else pairs[k][::-1])
    i, j = int(lo[k]), int(hi[k])
    name = lambda index: "start" if index < n else "end"  # noqa: E731
    gap = float(np.linalg.norm(points[pa] - points[pb], ord=metric))
    how = "apart on every axis" if boxes else "apart"
    raise FleetConflictError(
        ids[i], ids[j], (points[pa] + points[pb]) / 2, None,
        f"{ids[i]}'s {name(pa)} and {ids[j]}'s {name(pb)} are {gap:.2f} m {how}, less than "
        f"separation_m = {separation_m} m, and a vehicle stands at both; move one",
    )


def _placeholder(start_m: np.ndarray, index: int) -> Pieces:
    """A vehicle not planned yet: standing at its start for all time."""
    p = np.asarray(start_m, dtype=float).reshape(1, 3)
    return Pieces(np.array([index]), np.array([PRE]), np.array([0]), p, p.copy(), np.array([-np.inf]), np.array([np.inf]))


def _clearing_delay_s(q: Pieces, f: Pieces, settings: FleetSettings) -> float:
    """The smallest shift later of the pieces q[i] (all shifted together) that keeps each one
    separated from its f[i], given that every pair conflicts now.

    For two linear motions the shifts that conflict form one interval (the image of a convex set
    under a linear map); each pair conflicts at shift 0, so the shifts that conflict for any pair
    are [0, the largest of the pairs' interval ends), found per pair by bisection.
    """
    window_s = 2 * settings.time_margin_s
    upper_s = np.maximum(f.t1_s + f.late_s + window_s + q.early_s - q.t0_s, 0.0) + 1e-3  # beyond: their times no longer meet
    return float(clearing_shifts_s(q, f, window_s, settings.separation_m, upper_s).max()) + 1e-6


@dataclass(frozen=True)
class _Blocked:
    timed: TimedRoute
    pieces: Pieces
    hits: Hits
    why: str
    first: int  # the hit that could not be cleared (the earliest)


def _delay_search(
    vehicle: FleetVehicle, index: int, route_m: np.ndarray, checker: FleetChecker, settings: FleetSettings
) -> tuple[TimedRoute, float] | _Blocked:
    holds = np.zeros(len(route_m))
    for _ in range(settings.max_rounds):
        timed = schedule(vehicle.id, route_m, vehicle.speed, vehicle.start_time_s, holds)
        pieces = route_pieces(timed, index, settings.piece_m)
        hits = checker.hits(pieces)
        by_volume = False
        if len(hits) == 0 and settings.volumes:
            hits, by_volume = checker.volume_hits(pieces), True
        if len(hits) == 0:
            return _hold_early(vehicle, index, route_m, holds, timed, checker, settings)
        order = np.lexsort((hits.query_time_s, pieces.t0_s[hits.query]))
        k = int(order[0])
        qi, fi = int(hits.query[k]), int(hits.fixed[k])
        kind, base = int(pieces.kind[qi]), int(pieces.base[qi])
        if not np.isfinite(checker.pieces.t1_s[fi]):
            return _Blocked(timed, pieces, hits, "the other vehicle stands there from then on", k)
        first_hold = _first_hold_point(route_m, settings)
        if kind == PRE or (kind == HOLD and base <= first_hold) or len(route_m) < 2:
            return _Blocked(timed, pieces, hits, "it comes too close while this vehicle is still at its start", k)
        if kind == HOLD:
            holds[base - 1] += holds[base]
            holds[base] = 0.0
            continue
        target = max(base if kind == LEG else len(route_m) - 2, first_hold)  # POST: arrive later
        # every hit on the same leg (or the same arrival) is cleared by this one hold
        same = (pieces.kind[hits.query] == kind) & (pieces.base[hits.query] == base) & np.isfinite(checker.pieces.t1_s[hits.fixed])
        q_same, f_same = hits.query[same], hits.fixed[same]
        if by_volume:  # start the volumes after the others' end
            f_late = checker.pieces.t1_s[f_same] + checker.pieces.late_s[f_same]
            wait_s = float(np.max(f_late - pieces.t0_s[q_same] + pieces.early_s[q_same])) + 2 * settings.time_margin_s + 1e-6
        else:
            wait_s = _clearing_delay_s(pieces.take(q_same), checker.pieces.take(f_same), settings)
        holds[target] += wait_s
        if holds.sum() > settings.max_delay_s:
            return _Blocked(timed, pieces, hits, f"waiting would take more than max_delay_s = {settings.max_delay_s} s", k)
    return _Blocked(timed, pieces, hits, f"no schedule found in {settings.max_rounds} rounds of holds", k)


def _first_hold_point(route_m: np.ndarray, settings: FleetSettings) -> int:
    """Where a wait before leaving is flown: at the start (a later launch), or with
    hold_after_takeoff at the takeoff point when the route begins with a vertical climb."""
    if settings.hold_after_takeoff and len(route_m) > 2 and np.hypot(*(route_m[1] - route_m[0])[:2]) <= 0.05 and route_m[1][2] > route_m[0][2]:
        return 1
    return 0


def _hold_early(
    vehicle: FleetVehicle, index: int, route_m: np.ndarray, holds: np.ndarray, timed: TimedRoute,
    checker: FleetChecker, settings: FleetSettings,
) -> tuple[TimedRoute, float]:
    """Move each hold to the point before it while the schedule stays clear: waiting on the ground
    (a later start) rather than hovering saves battery and keeps the air free."""
    moved = True
    first = _first_hold_point(route_m, settings)
    while moved:
        moved = False
        for i in np.flatnonzero(holds[first + 1:] > 0) + first + 1:
            trial = holds.copy()
            trial[i - 1] += trial[i]
            trial[i] = 0.0
            candidate = schedule(vehicle.id, route_m, vehicle.speed, vehicle.start_time_s, trial)
            pieces = route_pieces(candidate, index, settings.piece_m)
            if len(checker.hits(pieces)) == 0 and not (settings.volumes and len(checker.volume_hits(pieces))):
                holds, timed, moved = trial, candidate, True
    return timed, float(holds.sum())


def _error(blocked: _Blocked, checker: FleetChecker, ids: Sequence[str], vehicle: str, reason: str) -> FleetConflictError:
    k = blocked.first
    qi, fi = int(blocked.hits.query[k]), int(blocked.hits.fixed[k])
    point = blocked.pieces.take(np.array([qi])).positions_at(np.array([blocked.hits.query_time_s[k]]))[0]
    other = ids[int(checker.pieces.vehicle[fi])]
    return FleetConflictError(vehicle, other, point, float(blocked.hits.query_time_s[k]), reason)


def _blocking_pieces(blocked: _Blocked, checker: FleetChecker) -> np.ndarray:
    """The pieces of the vehicle that blocked, wherever this route comes too close to them."""
    culprit = checker.pieces.vehicle[blocked.hits.fixed[blocked.first]]
    fixed = blocked.hits.fixed
    return np.unique(fixed[checker.pieces.vehicle[fixed] == culprit])


def _distance_to_route_m(points_m: np.ndarray, route_m: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline (time left aside)."""
    if len(points_m) == 0:
        return np.zeros(0)
    if len(route_m) < 2:
        return np.linalg.norm(points_m - route_m[0], axis=1)
    a, b = route_m[:-1], route_m[1:]
    ab = b - a
    t = np.einsum("pij,ij->pi", points_m[:, None, :] - a[None], ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    nearest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points_m[:, None, :] - nearest, axis=2).min(axis=1)


def _free_boxes(pieces: Pieces, world: World, separation_m: float, ends_m: np.ndarray, tag: str) -> list[Box]:
    """The pieces' boxes, leaving out any over this vehicle's own start or goal (no way around those)."""
    boxes = _volume_boxes(pieces, world, separation_m, tag)
    return [b for b in boxes if not np.any(np.all((ends_m >= b.min_m) & (ends_m <= b.max_m), axis=1))]


def _volume_boxes(pieces: Pieces, world: World, separation_m: float, tag: str) -> list[Box]:
    """The pieces' space, grown so that with the map's clearance it keeps separation_m."""
    grow_m = max(separation_m - world.clearance_m, 0.0) + 1e-3
    return [
        Box(f"{tag}-{i}", tuple((lo - grow_m).tolist()), tuple((hi + grow_m).tolist()))
        for i, (lo, hi) in enumerate(zip(pieces.lo_m, pieces.hi_m))
    ]


def independent_routes(world: World, vehicles: Sequence[FleetVehicle], plan_route: RoutePlanner) -> list[np.ndarray]:
    """Each vehicle's route planned alone (raises NoRouteError naming the vehicle)."""
    routes = []
    for v in vehicles:
        try:
            routes.append(distinct_points(plan_route(world, np.asarray(v.start_m, float), np.asarray(v.goal_m, float))))
        except NoRouteError as exc:
            raise NoRouteError(f"{v.id}: {exc}") from None
    return routes


def deconflict(
    world: World,
    vehicles: Sequence[FleetVehicle],
    routes_m: Sequence[np.ndarray],
    plan_route: RoutePlanner,
    settings: FleetSettings = FleetSettings(),
    standing: Sequence[tuple[str, Sequence[float]]] = (),
) -> FleetPlan:
    """Schedule (and where needed re-plan) the vehicles' routes so no two come closer than the separation.

    `standing`: (id, point) of vehicles that do not fly (they failed to plan) and stand there for
    the whole mission: the others keep the separation from them too."""
    if len(routes_m) != len(vehicles):
        raise ValueError("one route per vehicle")
    routes_m = [distinct_points(r) for r in routes_m]
    still = [np.asarray(p, dtype=float).reshape(3) for _, p in standing]
    check_endpoints([v.id for v in vehicles] + [i for i, _ in standing], [r[0] for r in routes_m] + still,
                    [r[-1] for r in routes_m] + still, settings.separation_m, settings.volumes)
    work = [0]  # exact pair tests so far, over every order tried (the budget is work, not time)
    best: FleetPlan | None = None
    first_error: FleetConflictError | None = None
    for order in candidate_orders(vehicles, routes_m, settings.restarts):
        if best is not None and work[0] >= settings.work_budget_pairs:
            break
        try:
            plan = _deconflict_reordering(world, vehicles, routes_m, plan_route, settings, order, standing, work)
        except FleetConflictError as exc:
            first_error = first_error or exc
            continue
        if best is None or plan.score < best.score:
            best = plan
        if not best.grounded and best.makespan_s <= best.independent_makespan_s + 1e-6:
            break  # the makespan is at its bound: no order can do better on it
    if best is None:
        assert first_error is not None
        raise first_error
    return best


def candidate_orders(vehicles: Sequence[FleetVehicle], routes_m: Sequence[np.ndarray], restarts: int) -> list[list[int]]:
    """The orders to plan in, each keeping every higher `priority` before a lower one: the longest
    flight first (it has the most to lose by waiting), the file's order, the shortest first, then
    `restarts - 2` seeded shuffles within each priority."""
    arrival = [v.start_time_s + float(v.speed.leg_durations_s(r).sum()) for v, r in zip(vehicles, routes_m)]
    n = len(vehicles)
    orders = [
        sorted(range(n), key=lambda i: (-vehicles[i].priority, -arrival[i], i)),
        priority_order(vehicles),
        sorted(range(n), key=lambda i: (-vehicles[i].priority, arrival[i], i)),
    ]
    for k in range(max(restarts - 2, 0)):
        tie = np.random.default_rng([n, k]).permutation(n)
        orders.append(sorted(range(n), key=lambda i: (-vehicles[i].priority, tie[i])))
    unique: list[list[int]] = []
    for order in orders[: restarts + 1]:
        if order not in unique:
            unique.append(order)
    return unique


def _deconflict_reordering(
    world: World, vehicles: Sequence[FleetVehicle], routes_m: Sequence[np.ndarray], plan_route: RoutePlanner,
    settings: FleetSettings, order: list[int], standing: Sequence[tuple[str, Sequence[float]]], work: list[int],
) -> FleetPlan:
    """One order, and when a vehicle cannot be kept apart from one of the same priority planned
    before it, that vehicle just before the other, up to max_reorders times."""
    order = list(order)
    for _ in range(settings.max_reorders + 1):
        try:
            return _deconflict_in_order(world, vehicles, routes_m, plan_route, settings, order, standing, work)
        except FleetConflictError as exc:
            # among equal priorities the order is arbitrary: let the vehicle that could not be
            # kept apart go just before the one that blocked it, and start again
            ids = [v.id for v in vehicles]
            if exc.vehicle_a not in ids or exc.vehicle_b not in ids:
                raise
            late, early = ids.index(exc.vehicle_a), ids.index(exc.vehicle_b)
            if vehicles[late].priority != vehicles[early].priority or order.index(late) < order.index(early):
                raise
            order.remove(late)
            order.insert(order.index(early), late)
            last = exc
    raise last


def _detour_threshold_s(independent: TimedRoute, settings: FleetSettings) -> float:
    """A wait worth trying a route around: longer than detour_if_wait_s and than a fifth of the flight
    (a detour rarely saves more than that; each costs a route planning)."""
    return max(settings.detour_if_wait_s, 0.2 * (independent.end_time_s - independent.start_time_s))


def _detour(
    vehicle: FleetVehicle, index: int, route: np.ndarray, first_hits: Hits, others: Pieces, checker: FleetChecker,
    world: World, plan_route: RoutePlanner, settings: FleetSettings,
) -> tuple[TimedRoute, float] | None:
    """The route planned around the moving pieces its own schedule met, then delayed as needed;
    None when there is no such route or no schedule on it. A wait is not always the cheapest way."""
    met = np.unique(first_hits.fixed)
    met = met[np.isfinite(others.t0_s[met]) & np.isfinite(others.t1_s[met])][: settings.max_detour_boxes]
    ends = np.array([vehicle.start_m, vehicle.goal_m, route[0], route[-1]], dtype=float)
    boxes = _free_boxes(others.take(met), world, settings.separation_m, ends, "detour")
    if not boxes:
        return None
    try:
        detour = distinct_points(plan_route(replace(world, boxes=world.boxes + tuple(boxes)),
                                            np.asarray(vehicle.start_m, float), np.asarray(vehicle.goal_m, float)))
    except NoRouteError:
        return None
    found = _delay_search(vehicle, index, detour, checker, settings)
    return None if isinstance(found, _Blocked) else found


def _deconflict_in_order(
    world: World, vehicles: Sequence[FleetVehicle], routes_m: Sequence[np.ndarray], plan_route: RoutePlanner,
    settings: FleetSettings, order: Sequence[int], standing: Sequence[tuple[str, Sequence[float]]] = (),
    work: list[int] | None = None,
) -> FleetPlan:
    ids = [v.id for v in vehicles] + [i for i, _ in standing]
    starts = [r[0] for r in routes_m] + [np.asarray(p, dtype=float) for _, p in standing]
    fixed: dict[int, Pieces] = {i: _placeholder(start, i) for i, start in enumerate(starts)}
    outcomes: dict[int, VehicleOutcome] = {}
    grounded: list[tuple[str, str]] = []
    for index in order:
        others = concat([p for i, p in fixed.items() if i != index])
        try:
            outcomes[index] = _plan_vehicle(index, vehicles, routes_m, others, ids, world, plan_route, settings, work)
        except FleetConflictError as exc:
            if not settings.ground_unresolved:
                raise
            grounded.append((vehicles[index].id, str(exc)))  # it stays at its start, where the others took it to be
            continue
        fixed[index] = route_pieces(outcomes[index].route, index, settings.piece_m)
    final = [outcomes[i].route for i in range(len(vehicles)) if i in outcomes]
    still = [(i, p) for i, p in standing] + [(v.id, routes_m[k][0]) for k, v in enumerate(vehicles) if k not in outcomes]
    final_all = final + [TimedRoute(i, np.asarray(p, dtype=float).reshape(1, 3), np.zeros(1)) for i, p in still]
    left = find_conflicts(final_all, settings.separation_m, settings.time_margin_s)
    if left:  # the whole-fleet check disagrees with the per-vehicle one: a bug, never a result
        raise RuntimeError(f"fleet deconfliction left a conflict: {left[0].describe()}")
    if settings.volumes:
        from arrt_mav.fleet.intents import volume_overlaps

        overlaps = volume_overlaps(final, settings.separation_m, settings.time_margin_s, settings.piece_m)
        if overlaps:
            raise RuntimeError(f"fleet deconfliction left intersecting volumes of {overlaps[0][0]} and {overlaps[0][1]}")
    return FleetPlan(tuple(outcomes[i] for i in range(len(vehicles)) if i in outcomes), settings,
                     min_separation(final_all, settings.time_margin_s), tuple(grounded))


def _plan_vehicle(
    index: int, vehicles: Sequence[FleetVehicle], routes_m: Sequence[np.ndarray], others: Pieces, ids: Sequence[str],
    world: World, plan_route: RoutePlanner, settings: FleetSettings, work: list[int] | None,
) -> VehicleOutcome:
    """One vehicle made conflict-free against `others` (delays, re-plans, a detour); raises FleetConflictError."""
    vehicle = vehicles[index]
    checker = FleetChecker(others, settings.separation_m, settings.time_margin_s, settings.piece_m)
    route = distinct_points(routes_m[index])
    independent = schedule(vehicle.id, route, vehicle.speed, vehicle.start_time_s)
    first_hits = checker.hits(route_pieces(independent, index, settings.piece_m))
    conflicts = len(np.unique(others.vehicle[first_hits.fixed]))
    replan_world = world
    for replans in range(settings.max_replans + 1):
        found = _delay_search(vehicle, index, route, checker, settings)
        if not isinstance(found, _Blocked):
            break
        if replans == settings.max_replans:
            raise _error(found, checker, ids, vehicle.id, f"{found.why}, and {settings.max_replans} re-plans around the others did not help")
        ends = np.array([vehicle.start_m, vehicle.goal_m, route[0], route[-1]], dtype=float)
        blocking = _free_boxes(others.take(_blocking_pieces(found, checker)), world, settings.separation_m, ends, f"fleet{replans}")
        if not blocking:
            raise _error(found, checker, ids, vehicle.id, f"{found.why}, and the other's space covers this vehicle's start or goal")
        # with them the stands that never leave (others' goals, starts not planned yet)
        # near this route; without them when that leaves no way through
        stands = np.flatnonzero(~np.isfinite(others.t1_s))
        near = stands[_distance_to_route_m(others.p0_m[stands], route) < 3 * settings.separation_m]
        nearby = _free_boxes(others.take(near), world, settings.separation_m, ends, f"stand{replans}")
        start_m, goal_m = np.asarray(vehicle.start_m, float), np.asarray(vehicle.goal_m, float)
        attempts = [blocking + nearby, blocking] if nearby else [blocking]
        for k, extra in enumerate(attempts):
            try:
                route = distinct_points(plan_route(replace(replan_world, boxes=replan_world.boxes + tuple(extra)), start_m, goal_m))
            except NoRouteError as exc:
                if k == len(attempts) - 1:
                    raise _error(found, checker, ids, vehicle.id, f"{found.why}, and no route around the other: {exc}") from None
                continue
            replan_world = replace(replan_world, boxes=replan_world.boxes + tuple(extra))
            break
    timed, delay_s = found
    if replans < settings.max_replans and delay_s > _detour_threshold_s(independent, settings) and len(first_hits):
        detour = _detour(vehicle, index, route, first_hits, others, checker, world, plan_route, settings)
        if detour is not None and detour[0].end_time_s < timed.end_time_s - 1e-6:
            (timed, delay_s), replans = detour, replans + 1
    method: Method = "replan" if replans > 0 else ("delay" if conflicts else "none")
    if work is not None:
        work[0] += checker.pair_tests
    return VehicleOutcome(vehicle.id, timed, independent, method, delay_s, conflicts, replans)


def plan_fleet(
    world: World, vehicles: Sequence[FleetVehicle], plan_route: RoutePlanner, settings: FleetSettings = FleetSettings()
) -> FleetPlan:
    """Plan each vehicle alone, then deconflict them."""
    check_endpoints([v.id for v in vehicles], [v.start_m for v in vehicles], [v.goal_m for v in vehicles], settings.separation_m, settings.volumes)
    return deconflict(world, vehicles, independent_routes(world, vehicles, plan_route), plan_route, settings)
