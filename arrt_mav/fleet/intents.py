"""Operational intents: each vehicle's flight as 4D volumes, and the check that no two intersect.

Our own JSON format, close to the Volume4D of ASTM F3548-21 (strategic deconfliction in UTM):
every volume is an axis-aligned box with a time interval. Per piece of the timed route (legs cut
into pieces of at most `piece_m`, holds, and the stands before the first and after the last time,
bounded by the mission's first and last times):

  box       = the piece's end points' box grown by separation_m / 2 on every side
  interval  = [t0 - time_margin_s, t1 + time_margin_s]  (each vehicle may be that early or late)

A vehicle is inside its own volumes whenever it keeps to its schedule within the margin, so two
fleets of volumes that do not intersect keep separation_m in every axis at once: a sufficient,
conservative condition (boxes are wider than the route they cover, and an axis gap of
separation_m is more than a straight-line distance of separation_m). Plans deconflicted only on
the exact distance may therefore still have touching volumes; `FleetSettings(volumes=True)` makes
the deconfliction keep the volumes apart too.

Document:
{
  "format": "arrt-mav operational intents 1",
  "mission": str, "separation_m": float, "time_margin_s": float,
  "time_reference": "seconds from the mission start (add the launch time, UTC, for absolute times)",
  "origin": {"lat_deg", "lon_deg", "alt_amsl_m"},
  "vehicles": [{"id": str, "volumes": [{
      "time_start_s", "time_end_s",
      "map_box_m": {"min": [x, y, z], "max": [x, y, z]},          # ENU metres from the origin
      "outline_polygon": {"vertices": [{"lat", "lng"} x 4]},       # the box's corners, degrees
      "altitude_lower": {"value", "reference": "AMSL", "units": "M"},
      "altitude_upper": {"value", "reference": "AMSL", "units": "M"}}]}]
}
"""

from __future__ import annotations

import numpy as np

from arrt_mav.fleet.broad_phase import GridShape, SpaceTimeGrid
from arrt_mav.fleet.conflicts import DEFAULT_PIECE_M, grid_shape, overlapping_volumes
from arrt_mav.fleet.segments import HOLD, POST, PRE, Pieces, fleet_pieces
from arrt_mav.fleet.timing import TimedRoute
from arrt_mav.frames import enu_to_geodetic
from arrt_mav.world import Origin

FORMAT = "arrt-mav operational intents 1"


def volume_overlaps(routes: list[TimedRoute], separation_m: float, time_margin_s: float, piece_m: float = DEFAULT_PIECE_M) -> list[tuple[str, str]]:
    """Pairs of vehicles (ids, each pair once) whose volumes intersect."""
    pieces = fleet_pieces(routes, piece_m)
    grid = SpaceTimeGrid(grid_shape(pieces, separation_m, time_margin_s, piece_m), pieces)
    qi, fi = grid.query(pieces)
    qi, fi = overlapping_volumes(pieces, qi, pieces, fi, separation_m, time_margin_s)
    pairs = {tuple(sorted((int(pieces.vehicle[a]), int(pieces.vehicle[b])))) for a, b in zip(qi, fi)}
    return sorted((routes[a].vehicle_id, routes[b].vehicle_id) for a, b in pairs)


def operational_intents(
    routes: list[TimedRoute],
    origin: Origin,
    separation_m: float,
    time_margin_s: float,
    mission: str = "",
    piece_m: float = DEFAULT_PIECE_M,
) -> dict:
    """The intents document of a fleet's timed routes."""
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
    vehicles = []
    for v, route in enumerate(routes):
        volumes = []
        for i in np.flatnonzero(pieces.vehicle == v):
            volumes.append(
                {
                    "time_start_s": round(float(t0[i]), 4),
                    "time_end_s": round(float(t1[i]), 4),
                    "map_box_m": {"min": [round(float(x), 4) for x in lo[i]], "max": [round(float(x), 4) for x in hi[i]]},
                    "outline_polygon": {"vertices": [{"lat": float(a), "lng": float(b)} for a, b in zip(lat[i], lon[i])]},
                    "altitude_lower": {"value": round(origin.alt_amsl_m + float(lo[i, 2]), 4), "reference": "AMSL", "units": "M"},
                    "altitude_upper": {"value": round(origin.alt_amsl_m + float(hi[i, 2]), 4), "reference": "AMSL", "units": "M"},
                }
            )
        vehicles.append({"id": route.vehicle_id, "volumes": volumes})
    return {
        "format": FORMAT,
        "mission": mission,
        "separation_m": separation_m,
        "time_margin_s": time_margin_s,
        "time_reference": "seconds from the mission start (add the launch time, UTC, for absolute times)",
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_amsl_m": origin.alt_amsl_m},
        "vehicles": vehicles,
    }


def intersecting_volumes(document: dict) -> list[tuple[str, int, str, int]]:
    """Every pair of volumes of two different vehicles that intersect (open boxes and intervals):
    (id_a, volume index, id_b, volume index). Reads only the document's map boxes and times."""
    owner, index, lo, hi, ts, te = [], [], [], [], [], []
    ids = [v["id"] for v in document["vehicles"]]
    for v, vehicle in enumerate(document["vehicles"]):
        for k, volume in enumerate(vehicle["volumes"]):
            owner.append(v)
            index.append(k)
            lo.append(volume["map_box_m"]["min"])
            hi.append(volume["map_box_m"]["max"])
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
