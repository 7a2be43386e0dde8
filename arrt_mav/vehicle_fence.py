"""The autopilot's own fence (MAV_MISSION_TYPE_FENCE items, as downloaded) as fence zones and map prisms.

No transport here: the daemon downloads the items (arrt_mav.mavlink.daemon) and hands them in.

The items, as PX4 (``mavlink_mission.cpp``, dataman ``mission_fence_point_s``) and ArduPilot
(``MissionItemProtocol_Fence`` / ``AC_PolyFence_loader``) store and report them:

* MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001) / _EXCLUSION (5002): one item per vertex,
  x / y = latitude / longitude · 1e7, param1 = the polygon's vertex count, repeated on every
  vertex; a polygon is `count` consecutive items of one command. ArduPilot keeps the count in a
  uint8 (it refuses a count above 255) and reports frame 0 with z = 0; PX4 keeps the frame.
* MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION (5003) / _EXCLUSION (5004): one item, param1 = radius in metres.
* MAV_CMD_NAV_FENCE_RETURN_POINT (5000): where to go on a breach; not a zone (skipped).

Height: both autopilots treat a fence polygon or circle as 2D, i.e. at every altitude. PX4's
``Geofence::insidePolygon`` / ``insideCircle`` test latitude and longitude only (the altitude limit
is a separate parameter, GF_MAX_VER_DIST); ArduPilot's AC_Fence polygon and circle fences are
horizontal too (its ceiling and floor are FENCE_ALT_MAX / FENCE_ALT_MIN). So an exclusion zone is
a prism from the map's floor to its ceiling, and everything outside the inclusion zones is one
too: the conversion is the importer's (arrt_mav.importers: circles become polygons that never give
airspace away), named ``vehicle fence: ...``. A fence with one zone that cannot be read is refused
whole, each bad zone named (a fence read in part would be a wrong fence).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterable, Sequence

from arrt_mav.geofence import FenceZone, MAX_RADIUS_M, MAX_ZONE_VERTICES
from arrt_mav.world import Mission, Prism

POLYGON_INCLUSION = 5001
POLYGON_EXCLUSION = 5002
CIRCLE_INCLUSION = 5003
CIRCLE_EXCLUSION = 5004
RETURN_POINT = 5000
FENCE_COMMANDS = (RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION)
#: The name every prism of the vehicle's fence starts with (a goal in one is outside the fence).
PRISM_PREFIX = "vehicle fence: "


@dataclasses.dataclass(frozen=True)
class VehicleFence:
    """The fence as downloaded: its zones, or the problems that refuse it (then no zone)."""

    zones: tuple[FenceZone, ...] = ()
    problems: tuple[str, ...] = ()
    items: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def describe(self) -> str:
        if self.problems:
            return f"fence of {self.items} items refused: " + "; ".join(self.problems)
        if not self.zones:
            return "no fence"
        return f"fence of {len(self.zones)} zone{'s' if len(self.zones) != 1 else ''}: " + "; ".join(
            z.describe() for z in self.zones)


def _where(first: int, last: int) -> str:
    return f"fence item {first}" if first == last else f"fence items {first}-{last}"


def _lat_lon(item: Any) -> tuple[float, float] | None:
    lat, lon = int(item.x) * 1e-7, int(item.y) * 1e-7
    return (lat, lon) if abs(lat) <= 90 and abs(lon) <= 180 else None


def fence_from_items(items: Sequence[Any]) -> VehicleFence:
    """The zones of downloaded fence items (anything with seq, command, param1, x, y: a MAVSDK MissionRaw
    item, a MISSION_ITEM_INT), in their order; every zone that cannot be read is a problem naming its items."""
    zones: list[FenceZone] = []
    problems: list[str] = []
    i = 0
    while i < len(items):
        item = items[i]
        command, param1 = int(item.command), float(item.param1)
        if command == RETURN_POINT:
            i += 1
            continue
        if command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            center = _lat_lon(item)
            if center is None:
                problems.append(f"{_where(i, i)}: circle centre {item.x}, {item.y} is not a latitude/longitude · 1e7")
            elif not (math.isfinite(param1) and 0 < param1 <= MAX_RADIUS_M):
                problems.append(f"{_where(i, i)}: circle radius (param1) {param1:g} m is not within (0, {MAX_RADIUS_M:g}]")
            else:
                zones.append(FenceZone(_where(i, i), command == CIRCLE_INCLUSION, center_deg=center, radius_m=param1))
            i += 1
            continue
        if command not in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            problems.append(f"{_where(i, i)}: command {command} is not a fence item (5000-5004)")
            i += 1
            continue
        count = int(param1) if math.isfinite(param1) and param1 == int(param1) else -1
        if not 3 <= count <= MAX_ZONE_VERTICES:
            problems.append(f"{_where(i, i)}: polygon vertex count (param1) {param1:g}; a polygon needs at least 3")
            i += 1
            continue
        run = items[i:i + count]
        bad = next((k for k, v in enumerate(run) if int(v.command) != command or float(v.param1) != param1), None)
        if len(run) < count or bad is not None:
            end = i + (bad if bad is not None else len(run))
            problems.append(f"{_where(i, end - 1)}: a polygon of {count} vertices ends after {end - i}")
            i = max(end, i + 1)
            continue
        vertices = [_lat_lon(v) for v in run]
        if any(v is None for v in vertices):
            problems.append(f"{_where(i, i + count - 1)}: a vertex is not a latitude/longitude · 1e7")
        else:
            zones.append(FenceZone(_where(i, i + count - 1), command == POLYGON_INCLUSION,
                                   polygon_deg=tuple(vertices)))  # type: ignore[arg-type]
        i += count
    if problems:
        return VehicleFence((), tuple(problems), len(items))
    return VehicleFence(tuple(zones), (), len(items))


def fence_prisms(fence: VehicleFence, mission: Mission) -> tuple[tuple[Prism, ...], tuple[str, ...]]:
    """(prisms, problems) of the fence in the map's frame and bounds, through the importer's conversion:
    exclusion zones and everything outside the inclusion zones, from the map's floor to its ceiling."""
    from arrt_mav.importers.footprints import SourceError
    from arrt_mav.importers.map_builder import MapOptions, build_prisms
    from arrt_mav.importers.qgc_fence import fence_source

    if not fence.zones:
        return (), ()
    world = mission.world
    options = MapOptions("vehicle fence", origin=mission.origin,
                         bounds=(tuple(world.bounds_min_m), tuple(world.bounds_max_m)))  # type: ignore[arg-type]
    try:
        built = build_prisms([fence_source("vehicle fence", list(fence.zones))], options)
    except SourceError as exc:
        return (), (str(exc),)
    prisms = tuple(Prism(PRISM_PREFIX + p.name, p.outer, p.holes, p.z_min_m, p.z_max_m) for p in built.prisms)
    return prisms, tuple(built.refused)


def fenced_mission(mission: Mission, prisms: Iterable[Prism]) -> Mission:
    """The mission with the fence's prisms added to its world (the map's own obstacles first)."""
    world = mission.world
    own = tuple(p for p in world.prisms if not p.name.startswith(PRISM_PREFIX))
    return dataclasses.replace(mission, world=dataclasses.replace(world, prisms=own + tuple(prisms)))


def is_fence_prism(obstacle: Any) -> bool:
    return getattr(obstacle, "name", "").startswith(PRISM_PREFIX)
