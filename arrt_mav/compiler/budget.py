"""The clearance budget: every inflation of the map's boxes, named and added in one place.

A leg is planned in the map whose boxes grow by

    map clearance            the mission's planner.clearance_m (or --clearance)
  + airframe corridor        vehicle_radius_m + position_uncertainty_m (arrt_mav.airframe)
  + corner room              one acceptance radius, so no corner cut needs a smaller one
                             (then the smallest radius, where that finds no path)
  + planning margin          PLANNING_MARGIN_M (0.1 m): the items' 1e-7 degree rounding (~1 cm)
                             cannot move a leg along an inflated face into it
  + ε                        EPS_MARGIN_M (1e-6 m, inside the planners: independent exact
                             checkers agree on a path that keeps it)

and is checked, as flown, against map clearance + airframe corridor (+ ε). `PlanningWorlds`
builds each inflated World once per mission and hands the same object to every leg, so the
caches keyed by a world's identity (broad phase, edge graph) are built once, not per leg.

An end of a leg that lies inside the margin (but outside the corridor) keeps the margin
everywhere else: the leg starts with a straight escape of at most the margin to the nearest
point outside it, checked against the corridor (`escape_margin`), instead of dropping the
margin for the whole leg. An end inside the corner room of even the smallest radius (a takeoff
point under a ceiling) escapes the room and the margin the same way, at most their sum away.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arrt_mav.collision import path_collision_free
from arrt_mav.flight_defaults import PLANNING_MARGIN_M
from arrt_mav.flown_route import BOUNDS_TOLERANCE_M
from arrt_mav.planners.offsets import EPS_MARGIN_M
from arrt_mav.world import Box, Prism, World

__all__ = ["PLANNING_MARGIN_M", "EPS_MARGIN_M", "ClearanceBudget", "PlanningWorlds"]



@dataclass(frozen=True)
class ClearanceBudget:
    """Each inflation of the boxes, metres (the module docstring)."""

    map_m: float
    vehicle_radius_m: float
    position_uncertainty_m: float
    corner_room_m: float
    margin_m: float
    eps_m: float = EPS_MARGIN_M

    @property
    def airframe_m(self) -> float:
        return self.vehicle_radius_m + self.position_uncertainty_m

    @property
    def checked_m(self) -> float:
        """What the flown route is checked with: map + airframe."""
        return self.map_m + self.airframe_m

    @property
    def planned_m(self) -> float:
        """What the first-choice world of a leg is planned with (ε is added by the planners)."""
        return self.checked_m + self.corner_room_m + self.margin_m

    def as_json(self) -> dict:
        return {"map": self.map_m, "airframe": round(self.airframe_m, 9), "vehicle_radius": self.vehicle_radius_m,
                "position_uncertainty": self.position_uncertainty_m, "corner_room": self.corner_room_m,
                "margin": self.margin_m, "eps": self.eps_m}


@dataclass(frozen=True)
class LegWorld:
    """A world to plan a leg in, the ends to plan between, and the escapes that join them to the true ends."""

    world: World
    corner_room_m: float
    a_m: np.ndarray  # = the leg's start, or its escape out of the margin
    b_m: np.ndarray


class PlanningWorlds:
    """The inflated worlds of one map and budget, each built once (see the module docstring)."""

    def __init__(self, world: World, budget: ClearanceBudget, min_corner_room_m: float) -> None:
        self.map = world
        self.budget = budget
        self.checked = world.with_clearance(budget.checked_m)  # the corridor: what the flown route must keep
        rooms = [budget.corner_room_m] + ([min_corner_room_m] if min_corner_room_m < budget.corner_room_m else [])
        self.corner_rooms = tuple(rooms)
        self._worlds: dict[float, World] = {}
        # the items as written are checked with the map's edge widened by the 1e-7 degree rounding
        edge = BOUNDS_TOLERANCE_M
        self.as_written = replace(world, bounds_min_m=tuple(np.subtract(world.bounds_min_m, edge)),
                                  bounds_max_m=tuple(np.add(world.bounds_max_m, edge)))
        self.as_written_corridor = self.as_written.with_clearance(budget.checked_m)

    def world(self, clearance_m: float) -> World:
        """The map inflated to `clearance_m`, the same object every time."""
        key = round(float(clearance_m), 9)
        if key not in self._worlds:
            self._worlds[key] = self.map.with_clearance(key)
        return self._worlds[key]

    def for_leg(self, a_m: np.ndarray, b_m: np.ndarray) -> list[LegWorld]:
        """The worlds to try the leg a -> b in, in turn until one gives a path: with room for the full
        corner cut, then for the smallest one. An end inside a world's corner room skips it; in the
        last world an end inside the room or the margin escapes them straight (`escape_margin`), so
        the rest of the leg keeps both. The ends themselves must be outside the corridor."""
        legs: list[LegWorld] = []
        margin = self.budget.margin_m
        for k, room in enumerate(self.corner_rooms):
            without_margin = self.world(self.budget.checked_m + room)
            swallowed = bool(without_margin.boxes_containing(a_m) or without_margin.boxes_containing(b_m))
            if swallowed and k < len(self.corner_rooms) - 1:
                continue  # that much corner room swallows an end of the leg: try the smallest
            planned = self.world(self.budget.checked_m + room + margin)
            ends = [escape_margin(planned, self.checked if swallowed else without_margin, p, room + margin if swallowed
                                  else margin) for p in (a_m, b_m)]
            if ends[0] is None or ends[1] is None:  # no straight way out: the leg keeps no extras
                legs.append(LegWorld(self.checked, 0.0, np.asarray(a_m, float), np.asarray(b_m, float)))
            else:
                legs.append(LegWorld(planned, room, ends[0], ends[1]))
        return legs


def escape_margin(planned: World, segment_world: World, point_m: np.ndarray, max_m: float) -> np.ndarray | None:
    """`point_m` itself when it is outside the planned world's boxes; else the nearest point straight out
    of them along one axis, at most `max_m` away, whose segment from `point_m` keeps `segment_world`
    clear; None when there is none."""
    p = np.asarray(point_m, dtype=float)
    inside = planned.boxes_containing(p)
    if not inside:
        return p
    boxes = tuple(o for o in inside if isinstance(o, Box))
    lo, hi = World(planned.bounds_min_m, planned.bounds_max_m, boxes, planned.clearance_m).box_arrays()
    candidates = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            faces = [*(lo[:, axis] if sign < 0 else hi[:, axis])]
            faces += [prism.exit_m(p, axis, sign, planned.clearance_m) for prism in inside if isinstance(prism, Prism)]
            q = p.copy()
            q[axis] = (min(faces) if sign < 0 else max(faces)) + sign * 2 * EPS_MARGIN_M
            candidates.append((abs(q[axis] - p[axis]), axis, q))
    for distance_m, _, q in sorted(candidates, key=lambda c: (c[0], c[1])):
        if distance_m > max_m + 4 * EPS_MARGIN_M:
            break  # not the last centimetres
        if (planned.in_bounds(q) and not planned.boxes_containing(q)
                and path_collision_free(segment_world, np.array([p, q]))):
            return q
    return None
