"""Operational intents: each vehicle's flight as ASTM F3548-21 4D volumes, and the check that no two intersect.

Each vehicle's intent is an F3548-21 `OperationalIntentDetails` built with the `uas-standards`
package's types (`uas_standards.astm.f3548.v21.api`): a list of `Volume4D`, one per piece of the
timed route (legs cut into pieces of at most `piece_m`, holds, and the stands before the first and
after the last time, bounded by the mission's first and last times):

  box       = the piece's end points' box grown by separation_m / 2 on every side
  interval  = [t0 - time_margin_s - early, t1 + time_margin_s + late]  (the piece's timing tube,
              arrt_mav.fleet.timing, and the launch spread)

as `outline_polygon` (the box's four corners, degrees), `altitude_lower` / `altitude_upper` with
`reference: "W84"` (height above the WGS-84 ellipsoid = the map's AMSL altitude + the geoid
height N at the origin, which the caller states: F3548 has no AMSL reference), and RFC 3339 UTC
`time_start` / `time_end` from the mission's launch time. A vehicle that keeps to its tube is
inside its own volumes, so fleets whose volumes do not intersect keep separation_m in every axis
at once: sufficient and conservative (boxes are wider than the route inside, an axis gap is more
than a distance). `FleetSettings(volumes=True)` (`plan --strategic`) keeps the volumes apart.

Document:
{
  "format": "arrt-mav operational intents 2",
  "standard": "ASTM F3548-21 OperationalIntentDetails",
  "mission", "separation_m", "time_margin_s",
  "launch_time": RFC 3339 (the mission start, t = 0),
  "geoid": {"height_m": N, "source": str},                  # W84 = AMSL + N
  "origin": {"lat_deg", "lon_deg", "alt_amsl_m"},
  "vehicles": [{"id", "launch_time_s", "launch_time",
      "operational_intent": OperationalIntentDetails,       # {volumes: [Volume4D], off_nominal_volumes: [], priority: 0}
      "map_volumes": [{"min": [x, y, z], "max": [x, y, z], "time_start_s", "time_end_s"}]}]   # the same volumes, map frame (ENU m), seconds from the launch time
}
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np

from arrt_mav.fleet.broad_phase import GridShape, SpaceTimeGrid
from arrt_mav.fleet.conflicts import DEFAULT_PIECE_M, grid_shape, overlapping_volumes
from arrt_mav.fleet.segments import HOLD, POST, PRE, Pieces, fleet_pieces
from arrt_mav.fleet.timing import TimedRoute
from arrt_mav.frames import enu_to_geodetic
from arrt_mav.world import Origin

FORMAT = "arrt-mav operational intents 2"


def volume_overlaps(routes: list[TimedRoute], separation_m: float, time_margin_s: float, piece_m: float = DEFAULT_PIECE_M) -> list[tuple[str, str]]:
    """Pairs of vehicles (ids, each pair once) whose volumes intersect."""
    pieces = fleet_pieces(routes, piece_m)
    grid = SpaceTimeGrid(grid_shape(pieces, separation_m, time_margin_s, piece_m), pieces)
    qi, fi = grid.query(pieces)
    qi, fi = overlapping_volumes(pieces, qi, pieces, fi, separation_m, time_margin_s)
    pairs = {tuple(sorted((int(pieces.vehicle[a]), int(pieces.vehicle[b])))) for a, b in zip(qi, fi)}
    return sorted((routes[a].vehicle_id, routes[b].vehicle_id) for a, b in pairs)


def rfc3339(moment: datetime) -> str:
    """UTC, to the millisecond, with a Z: what F3548's Time.value holds."""
    return moment.astimezone(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def operational_intents(
    routes: list[TimedRoute],
    origin: Origin,
    separation_m: float,
    time_margin_s: float,
    mission: str = "",
    piece_m: float = DEFAULT_PIECE_M,
    *,
    launch_time: datetime,
    geoid_height_m: float,
    geoid_source: str = "given (--geoid-height-m)",
) -> dict:
    """The intents document of a fleet's timed routes; `launch_time` (aware) is t = 0."""
    from uas_standards.astm.f3548.v21.api import (
        Altitude, AltitudeReference, AltitudeUnits, LatLngPoint, OperationalIntentDetails, Polygon, Time, TimeFormat,
        Volume3D, Volume4D,
    )
    from implicitdict import StringBasedDateTime

    from arrt_mav.fleet.mission_items import departure_time_s

    if launch_time.tzinfo is None:
        raise ValueError("launch_time must carry its time zone (RFC 3339, e.g. 2026-12-18T16:00:00Z)")
    if not np.isfinite(geoid_height_m) or abs(geoid_height_m) > 150:
        raise ValueError(f"geoid_height_m must be the geoid height in metres (|N| < 150), got {geoid_height_m}")
    begin_s = min(r.start_time_s for r in routes)
    end_s = max(r.end_time_s for r in routes)
    pieces = fleet_pieces(routes, piece_m)
    t0 = np.where(pieces.kind == PRE, begin_s, pieces.t0_s) - time_margin_s - pieces.early_s
    t1 = np.where(pieces.kind == POST, end_s, pieces.t1_s) + time_margin_s + pieces.late_s
    lo = pieces.lo_m - separation_m / 2
    hi = pieces.hi_m + separation_m / 2
    corners = np.stack([lo, np.column_stack([hi[:, 0], lo[:, 1:]]), np.column_stack([hi[:, :2], lo[:, 2]]), np.column_stack([lo[:, 0], hi[:, 1], lo[:, 2]])], axis=1)
    lat, lon, _ = enu_to_geodetic(corners.reshape(-1, 3), origin)
    lat, lon = np.asarray(lat).reshape(-1, 4), np.asarray(lon).reshape(-1, 4)
    w84_m = origin.alt_amsl_m + geoid_height_m  # height of the map's z = 0 above the ellipsoid

    def when(seconds: float) -> Time:
        return Time(value=StringBasedDateTime(rfc3339(launch_time + timedelta(seconds=float(seconds)))), format=TimeFormat.RFC3339)

    def height(z_m: float) -> Altitude:
        return Altitude(value=round(w84_m + float(z_m), 3), reference=AltitudeReference.W84, units=AltitudeUnits.M)

    vehicles = []
    for v, route in enumerate(routes):
        mine = np.flatnonzero(pieces.vehicle == v)
        volumes = [
            Volume4D(
                volume=Volume3D(
                    outline_polygon=Polygon(vertices=[LatLngPoint(lat=float(a), lng=float(b)) for a, b in zip(lat[i], lon[i])]),
                    altitude_lower=height(lo[i, 2]), altitude_upper=height(hi[i, 2])),
                time_start=when(t0[i]), time_end=when(t1[i]))
            for i in mine
        ]
        launch_s = departure_time_s(route)
        vehicles.append({
            "id": route.vehicle_id,
            "launch_time_s": round(launch_s, 3),
            "launch_time": rfc3339(launch_time + timedelta(seconds=launch_s)),
            "operational_intent": OperationalIntentDetails(volumes=volumes, off_nominal_volumes=[], priority=0),
            "map_volumes": [
                {"min": [round(float(x), 4) for x in lo[i]], "max": [round(float(x), 4) for x in hi[i]],
                 "time_start_s": round(float(t0[i]), 4), "time_end_s": round(float(t1[i]), 4)}
                for i in mine
            ],
        })
    return {
        "format": FORMAT,
        "standard": "ASTM F3548-21 OperationalIntentDetails",
        "mission": mission,
        "separation_m": separation_m,
        "time_margin_s": time_margin_s,
        "launch_time": rfc3339(launch_time),
        "geoid": {"height_m": geoid_height_m, "source": geoid_source},
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_amsl_m": origin.alt_amsl_m},
        "vehicles": vehicles,
    }


def intersecting_volumes(document: dict) -> list[tuple[str, int, str, int]]:
    """Every pair of volumes of two different vehicles that intersect (open boxes and intervals):
    (id_a, volume index, id_b, volume index). Reads only the document's map boxes and times."""
    owner, index, lo, hi, ts, te = [], [], [], [], [], []
    ids = [v["id"] for v in document["vehicles"]]
    for v, vehicle in enumerate(document["vehicles"]):
        for k, volume in enumerate(vehicle["map_volumes"]):
            owner.append(v)
            index.append(k)
            lo.append(volume["min"])
            hi.append(volume["max"])
            ts.append(volume["time_start_s"])
            te.append(volume["time_end_s"])
    if not owner:
        return []
    n = len(owner)
    boxes = Pieces(np.array(owner), np.full(n, HOLD), np.zeros(n, int), np.array(lo, float), np.array(hi, float), np.array(ts, float), np.array(te, float))
    durations = boxes.t1_s - boxes.t0_s
    grid = SpaceTimeGrid(GridShape(cell_m=max(float(np.median(boxes.hi_m - boxes.lo_m)), 1e-3), bin_s=max(float(np.median(durations)), 0.25), reach_m=0.0, margin_s=0.0), boxes)
    qi, fi = grid.query(boxes)
    keep = (qi < fi) & np.all(boxes.lo_m[qi] < boxes.hi_m[fi], axis=1) & np.all(boxes.lo_m[fi] < boxes.hi_m[qi], axis=1)
    keep &= (boxes.t0_s[qi] < boxes.t1_s[fi]) & (boxes.t0_s[fi] < boxes.t1_s[qi])
    return [(ids[owner[a]], index[a], ids[owner[b]], index[b]) for a, b in zip(qi[keep], fi[keep])]
