"""The room a real airframe needs along a route: its size, its position error, its corner cuts.

A planned route is a polyline of points; the vehicle flying it is neither a point nor on the
line. Three things widen what it sweeps:

* its size: ``vehicle_radius_m``, half its span with propellers (a 450-class quadcopter ~0.3 m);
* its position error: ``position_uncertainty_m``, how far from the commanded line it may be
  (GNSS error plus tracking error; ~1 m for a GNSS multicopter without RTK);
* its corners: an autopilot switches to the next waypoint as soon as it is within the
  acceptance radius R of the current one and turns toward the next, so it does not fly the
  corner but a cut. We model the cut as the chord from the point R before the bend (on the
  incoming leg) to the point R after it (on the outgoing leg); the flown turn stays inside the
  triangle the chord closes, whose other two sides are the legs, so the chord plus the legs
  bound it.

PX4 takes R from each NAV_WAYPOINT's param2 (0 = ``NAV_ACC_RAD``, 10 m by default; multicopter
trajectories also round the corner within it). ArduPilot Copter ignores param2: every corner is
an S-curve limited by ``WPNAV_RADIUS`` (200 cm by default) and the cornering acceleration
(``WPNAV_ACCEL_C``), and it stops at a waypoint that has a hold time (param1 > 0), which makes
no cut at all.

:func:`check_corridor` checks every leg with clearance ≥ radius + uncertainty (on top of the
map's own clearance), and every corner's cut the same way. Where the cut with the full R
grazes a box it tries smaller radii (halving, then ``min_acceptance_radius_m``): the route
is flyable with that radius at that waypoint (PX4: that item's param2), or with a stop there
(ArduPilot: a hold). When no radius fits, or a leg itself lacks room, it raises
:class:`NoRoom` with the reason. Planning layer: geometry only, no MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrt_mav.collision import NumpyChecker, path_collision_free
from arrt_mav.flight_defaults import POSITION_UNCERTAINTY_M, VEHICLE_RADIUS_M
from arrt_mav.world import Box, Prism, World

__all__ = ["Airframe", "CornerCut", "NoRoom", "check_corridor", "corner_chord", "corridor_world"]

#: A climb that moves this little sideways is vertical (lat/lon x 1e7 rounds positions by ~1 cm).
VERTICAL_TOLERANCE_M = 0.05


class NoRoom(ValueError):
    """The route has no room for the airframe; the message names the leg or corner and the box."""


@dataclass(frozen=True)
class Airframe:
    """Size and position error of the vehicle, metres. Defaults: a small GNSS quadcopter."""

    vehicle_radius_m: float = VEHICLE_RADIUS_M
    position_uncertainty_m: float = POSITION_UNCERTAINTY_M

    def __post_init__(self) -> None:
        for name in ("vehicle_radius_m", "position_uncertainty_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 50):
                raise ValueError(f"{name}: must be within [0, 50] m, got {value!r}")

    @property
    def corridor_m(self) -> float:
        """Clearance every flown segment needs beyond the map's own: radius + uncertainty."""
        return float(self.vehicle_radius_m + self.position_uncertainty_m)


@dataclass(frozen=True)
class CornerCut:
    """How the bend at route point `index` is flown."""

    index: int
    acceptance_radius_m: float  # the radius whose cut is free (<= the one asked for)
    reduced: bool  # True when it had to be smaller than asked (PX4: param2 of that item; ArduPilot: a stop)


def corridor_world(world: World, airframe: Airframe) -> World:
    """The world whose boxes are inflated by the map's clearance plus the airframe's corridor."""
    return world.with_clearance(world.clearance_m + airframe.corridor_m)


def corner_chord(before_m: np.ndarray, corner_m: np.ndarray, after_m: np.ndarray, radius_m: float) -> np.ndarray:
    """The cut at `corner_m`: (2, 3) points `radius_m` before and after it along the two legs
    (each clamped to its leg's length)."""
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (before_m, corner_m, after_m))
    d_in, d_out = p1 - p0, p2 - p1
    l_in, l_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
    a = p1 - d_in / l_in * min(radius_m, l_in) if l_in > 0 else p1
    b = p1 + d_out / l_out * min(radius_m, l_out) if l_out > 0 else p1
    return np.array([a, b])


def _blocking(checker: NumpyChecker, boxes: tuple, a: np.ndarray, b: np.ndarray) -> str:
    hit = checker.hits(a[None, :], b[None, :])[0]
    names = [obstacle.name for obstacle, h in zip(boxes, hit) if h]
    return names[0] if names else "the map edge"


def _fmt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in p) + ")"


def check_corridor(
    world: World,
    route_m: np.ndarray,
    airframe: Airframe,
    acceptance_radius_m: float,
    *,
    min_acceptance_radius_m: float = 0.2,
    pad: Box | Prism | None = None,
    landing_pad: Box | Prism | None = None,
    wide: World | None = None,
) -> list[CornerCut]:
    """Check the flown corridor of `route_m` (N >= 2 points, first = where the vehicle is).

    Returns one CornerCut per interior point (the bends), raises NoRoom. `pad`: a box the
    vehicle stands on at route_m[0] (a roof); the first leg, the climb off it, is not checked
    against that box below the height where it leaves the pad's corridor; `landing_pad` the same for
    the last leg, the descent onto a roof. `wide`: `corridor_world(world, airframe)` when the caller
    keeps one (its checkers are then not built again).
    """
    route = np.asarray(route_m, dtype=float).reshape(-1, 3)
    if len(route) < 2:
        raise ValueError(f"route_m: need at least 2 points, got {len(route)}")
    if not (math.isfinite(acceptance_radius_m) and acceptance_radius_m >= 0):
        raise ValueError(f"acceptance_radius_m: must be >= 0 m, got {acceptance_radius_m!r}")
    wide = corridor_world(world, airframe) if wide is None else wide
    checker = NumpyChecker(wide)
    corridor = wide.clearance_m
    for i, (a, b) in enumerate(zip(route[:-1], route[1:])):
        if i == 0 and pad is not None:
            a = _leave_pad(world, wide, pad, a, b)
            if a is None:
                continue
        if i == len(route) - 2 and landing_pad is not None:
            b = _leave_pad(world, wide, landing_pad, b, a)  # the descent, seen from the roof up
            if b is None:
                continue
        if not path_collision_free(wide, np.array([a, b])):
            raise NoRoom(f"leg {i + 1} {_fmt(a)} -> {_fmt(b)} comes within {corridor:.2f} m of "
                         f"{_blocking(checker, wide.obstacles, a, b)} (the airframe needs {airframe.corridor_m:.2f} m: "
                         f"vehicle_radius_m + position_uncertainty_m)")
    cuts: list[CornerCut] = []
    for i in range(1, len(route) - 1):
        radius = float(acceptance_radius_m)
        while True:
            chord = corner_chord(route[i - 1], route[i], route[i + 1], radius)
            if path_collision_free(wide, chord):
                cuts.append(CornerCut(i, radius, radius < acceptance_radius_m))
                break
            if radius <= min_acceptance_radius_m:
                raise NoRoom(f"the corner at {_fmt(route[i])} has no room for the turn: even a "
                             f"{radius:g} m acceptance radius (min_acceptance_radius_m) cuts within {corridor:.2f} m of "
                             f"{_blocking(checker, wide.obstacles, chord[0], chord[1])}")
            radius = max(radius / 2, min_acceptance_radius_m)  # halving, the minimum last
    return cuts


def _leave_pad(world: World, wide: World, pad: Box | Prism, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Where the climb from `a` off `pad` leaves the pad's corridor; the part below is checked
    against the other boxes only. None when the whole leg is within it (and free of the others)."""
    others = World(world.bounds_min_m, world.bounds_max_m, tuple(x for x in world.boxes if x is not pad),
                   wide.clearance_m, tuple(x for x in world.prisms if x is not pad))
    top_m = float(max(pad.min_m[2], pad.max_m[2])) if isinstance(pad, Box) else float(pad.z_max_m)
    exit_z = top_m + wide.clearance_m + 1e-6
    vertical = float(np.linalg.norm(np.subtract(a[:2], b[:2]))) <= VERTICAL_TOLERANCE_M
    if b[2] <= exit_z or not vertical:
        if not path_collision_free(others, np.array([a, b])):
            raise NoRoom(f"leg 1 {_fmt(a)} -> {_fmt(b)} off {pad.name} comes too close to another box")
        if vertical:
            return None
        raise NoRoom(f"leg 1 {_fmt(a)} -> {_fmt(b)} leaves {pad.name} sideways; climb above it first")
    lift = np.array([a[0], a[1], exit_z])
    if not path_collision_free(others, np.array([a, lift])):
        raise NoRoom(f"the climb off {pad.name} at {_fmt(a)} comes too close to another box")
    return lift
