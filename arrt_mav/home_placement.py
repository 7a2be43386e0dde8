"""Where the vehicle's home is in the map, so relative altitudes mean map heights.

An autopilot measures every relative altitude it reports (GLOBAL_POSITION_INT.relative_alt)
and every one it flies (frame 6 / 3 mission items) from its *home*, not from the map origin.
Home is seldom at the origin's altitude: GPS altitudes drift by metres, and a vehicle may be
switched on on a rooftop or a hill. So the map z of home (``home_z_m``) is decided first, and

    map z = home_z_m + altitude relative to home,   altitude relative to home = map z - home_z_m.

How home is placed:

* **Landed** (the vehicle stands on something): the vehicle is on a surface of the map under it,
  the floor (bounds min z) or the top of a box whose footprint holds it. Its AMSL-based height
  (home AMSL - origin AMSL + its relative altitude) picks the nearest such surface; that surface
  is the vehicle's true map z, and home_z_m = surface - relative altitude. The map's geometry is
  exact where GPS is not, so a home 2 m "above" the origin on flat ground is the floor, and a
  home 25 m up beside a 25 m roof is the roof. The AMSL height must be within
  ``surface_tolerance_m`` of a surface, else the map and the vehicle disagree (wrong origin
  altitude, wrong map, bad GPS): implausible, refused.
* **Airborne** (or landed state unknown and above the ground): nothing to stand on, so the AMSL
  difference is all there is: home_z_m = home AMSL - origin AMSL; more than
  ``max_home_offset_m`` either way is implausible (a wrong map or an unset origin), refused.
* **No HOME_POSITION** received: home is taken to be at the origin's altitude (offset 0), then
  placed as above.

Pure functions over the world; no MAVLink here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrt_mav.world import Box, World

__all__ = ["HomeImplausible", "HomePlacement", "pad_under", "place_home", "surfaces_under"]

#: A point this close to a box's top face (or above it, within the clearance) stands on it.
PAD_TOLERANCE_M = 0.05


class HomeImplausible(ValueError):
    """Home cannot be placed in the map; the message says why and what to check."""


@dataclass(frozen=True)
class HomePlacement:
    """The map z of the vehicle's home and how it was found."""

    home_z_m: float  # map z from which the vehicle's relative altitudes count
    method: str  # "surface" (landed, snapped to the map) | "amsl" (AMSL difference) | "origin" (no home reported)
    amsl_offset_m: float | None = None  # home AMSL - origin AMSL as reported; None = no HOME_POSITION
    surface: str = ""  # "floor" or the box the vehicle stands on (method "surface")

    def z_from_alt_rel(self, alt_rel_m: float) -> float:
        return self.home_z_m + float(alt_rel_m)

    def alt_rel_from_z(self, z_m: float) -> float:
        return float(z_m) - self.home_z_m

    def describe(self) -> str:
        where = f"on {self.surface}" if self.method == "surface" else self.method
        offset = "none reported" if self.amsl_offset_m is None else f"{self.amsl_offset_m:+.1f} m AMSL vs origin"
        return f"home at map z {self.home_z_m:.2f} m ({where}; {offset})"


def _in_footprint(box: Box, xy_m: np.ndarray) -> bool:
    return bool(box.min_m[0] <= xy_m[0] <= box.max_m[0] and box.min_m[1] <= xy_m[1] <= box.max_m[1])


def surfaces_under(world: World, xy_m: np.ndarray) -> list[tuple[float, str]]:
    """(map z, name) of what a vehicle at `xy_m` could stand on: the floor and the tops of the
    boxes whose footprint (not inflated) holds it, lowest first."""
    xy = np.asarray(xy_m, dtype=float).reshape(-1)[:2]
    found = [(float(world.bounds_min_m[2]), "floor")]
    found += [(float(b.max_m[2]), f"box {b.name}") for b in world.boxes if _in_footprint(b, xy)]
    return sorted(found)


def pad_under(world: World, point_m: np.ndarray, tolerance_m: float = PAD_TOLERANCE_M) -> Box | None:
    """The box on whose top face `point_m` stands (z from top - tolerance to top + clearance), if any.

    A vehicle standing there is inside the box inflated by the clearance: the one place where
    that is expected, since its takeoff climbs out of it vertically.
    """
    p = np.asarray(point_m, dtype=float).reshape(3)
    for box in world.boxes:
        top = float(box.max_m[2])
        if _in_footprint(box, p) and top - tolerance_m <= p[2] <= top + world.clearance_m + tolerance_m:
            return box
    return None


def place_home(
    world: World,
    *,
    home_amsl_offset_m: float | None,
    vehicle_xy_m: np.ndarray,
    vehicle_alt_rel_m: float,
    landed: bool,
    surface_tolerance_m: float = 10.0,
    max_home_offset_m: float = 1000.0,
) -> HomePlacement:
    """Place home in the map (see the module docstring); raises HomeImplausible.

    home_amsl_offset_m: HOME_POSITION altitude - map origin altitude (m); None = not reported.
    vehicle_xy_m: the vehicle's map x, y now; vehicle_alt_rel_m: its altitude above home now.
    """
    for name, value in (("vehicle_alt_rel_m", vehicle_alt_rel_m), ("surface_tolerance_m", surface_tolerance_m),
                        ("max_home_offset_m", max_home_offset_m)):
        if not math.isfinite(float(value)):
            raise HomeImplausible(f"{name} is {value}; need a finite number")
    if home_amsl_offset_m is not None and not math.isfinite(float(home_amsl_offset_m)):
        raise HomeImplausible(f"home altitude is {home_amsl_offset_m} m from the origin's; need a finite number")
    offset = 0.0 if home_amsl_offset_m is None else float(home_amsl_offset_m)
    if abs(offset) > max_home_offset_m:
        raise HomeImplausible(f"home is {offset:+.0f} m from the map origin's altitude (more than {max_home_offset_m:g} m): "
                              "wrong map or origin altitude")
    if not landed:
        method = "origin" if home_amsl_offset_m is None else "amsl"
        return HomePlacement(offset, method, home_amsl_offset_m)
    height_m = offset + float(vehicle_alt_rel_m)  # where GPS and baro put the vehicle in the map
    z, name = min(surfaces_under(world, vehicle_xy_m), key=lambda s: abs(s[0] - height_m))
    if abs(z - height_m) > surface_tolerance_m:
        raise HomeImplausible(
            f"landed at map z {height_m:.1f} m by its home altitude, but the nearest surface under it is {name} at "
            f"{z:.1f} m ({abs(z - height_m):.1f} m off, more than {surface_tolerance_m:g} m): check the map origin's altitude")
    return HomePlacement(z - float(vehicle_alt_rel_m), "surface", home_amsl_offset_m, name)
