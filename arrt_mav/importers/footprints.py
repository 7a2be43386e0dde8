"""What every reader returns: footprints in WGS-84 degrees with their heights, and what it skipped.

A reader knows its format only; projection to the map frame, repair and the map file are
arrt_mav.importers.map_builder's. Rings are (lon, lat) pairs, in any orientation, closed or not.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

LonLat = tuple[float, float]
Ring = tuple[LonLat, ...]
Role = Literal["building", "part", "exclusion", "inclusion"]

MAX_RING_VERTICES = 10_000  # one ring; a building has tens, a fence polygon hundreds at most


class SourceError(ValueError):
    """A source that cannot be imported at all (unreadable, malformed, over a limit); one line naming
    the file and what is wrong."""


@dataclass(frozen=True)
class Footprint:
    """One obstacle (or boundary) as read.

    z_max_m None: as high as the map (a geofence zone, which autopilots treat as unbounded upward).
    role "inclusion": the area the route must stay inside (a fence), not an obstacle.
    """

    source_id: str  # how the user finds it in the source: "way/123", "features[4]", "geoFence.circles[0]"
    outer: Ring
    holes: tuple[Ring, ...]
    z_min_m: float
    z_max_m: float | None
    role: Role = "building"
    note: str | None = None  # a defaulted or unreadable height, said in the map file beside the obstacle
    defaulted: bool = False  # its height is the default


@dataclass(frozen=True)
class Skipped:
    source_id: str
    reason: str


@dataclass
class SourceResult:
    path: str
    footprints: list[Footprint] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # counts worth saying, e.g. "12 outlines replaced by their parts"

    def skip(self, source_id: str, reason: str) -> None:
        self.skipped.append(Skipped(source_id, reason))

    def add_building(self, source_id: str, rings: list, heights) -> None:
        """A building from its rings ((lon, lat) lists, the outer first) and its `heights.Heights`, or skipped
        saying which ring cannot be used."""
        problem = next((p for j, ring in enumerate(rings)
                        if (p := check_ring(ring, source_id, "outer ring" if j == 0 else f"hole {j}"))), None)
        if problem:
            self.skip(source_id, problem)
            return
        self.footprints.append(Footprint(source_id, tuple(rings[0]), tuple(tuple(r) for r in rings[1:]),
                                         heights.z_min_m, heights.z_max_m, "building", heights.note, heights.defaulted))


def parse_json(path, data: bytes, kind: str):
    """The JSON document of a file's bytes, or SourceError in one line (malformed, too deep, not UTF-8)."""
    import json

    try:
        return json.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise SourceError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise SourceError(f"{path}: malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise SourceError(f"{path}: JSON nested too deep to be a {kind}") from None


def check_ring(ring: list, source_id: str, what: str) -> str | None:
    """Why a ring of (lon, lat) cannot be used (too few or too many points, off the globe), or None."""
    if len(ring) > MAX_RING_VERTICES:
        return f"{what}: {len(ring):,} points, above the limit of {MAX_RING_VERTICES:,} (simplify it)"
    distinct = {tuple(p) for p in ring}
    if len(distinct) < 3:
        return f"{what}: fewer than 3 distinct points"
    for lon, lat in ring:
        if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
            return f"{what}: ({lon:g}, {lat:g}) is not a longitude, latitude in degrees"
    return None
