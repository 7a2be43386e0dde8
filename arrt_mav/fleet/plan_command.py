"""What `arrt-mav plan` does with several vehicles, in the pieces cli.py calls (docs/fleet.md).

cli.py parses the options (`fleet.options.add_fleet_options`), plans every vehicle alone, then calls `run_fleet`
to time and deconflict them; the other helpers extend its outputs: --json (`extend_json`), the
.plan items (`fleet_items`), --intents-out (`write_intents`), the table (`summary_lines`) and
--png (`figure_panel`).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from arrt_mav.fleet.mission_fleet import MissionFleet, fleet_for_mission, fleet_json, fleet_vehicle_json, replanner
from arrt_mav.fleet.resolve import FleetConflictError
from arrt_mav.mission import MissionItem
from arrt_mav.output_paths import write_atomically
from arrt_mav.planners.base import PlannerSettings
from arrt_mav.planning import FlightOptions, VehiclePlan
from arrt_mav.world import Mission


def plan_vehicles(args: argparse.Namespace, mission: Mission, algorithm: str, settings: PlannerSettings,
                  flight: FlightOptions) -> list[VehiclePlan]:
    """Every vehicle planned alone: here, or one task per vehicle on a Dask cluster (--jobs, --scheduler)."""
    from arrt_mav.fleet.distributed import cluster, plan_vehicles as on_cluster

    with cluster(args.jobs, args.scheduler) as client:
        return on_cluster(client, mission, algorithm, settings, args.seed, args.vehicle, flight)


@dataclass(frozen=True)
class FleetRun:
    fleet: MissionFleet | None  # None when a pair cannot be kept apart
    conflict: FleetConflictError | None

    @property
    def scheduled(self) -> bool:
        """True when the missions must fly a schedule (deconflicted, not independent)."""
        return self.fleet is not None and self.fleet.deconflicted is not None


def check_intents_options(args: argparse.Namespace) -> None:
    """--intents-out needs a folder that exists, the launch time and the geoid height (before planning)."""
    if args.intents_out is None:
        return
    if args.intents_out.is_dir():
        raise ValueError(f"--intents-out: {str(args.intents_out)!r} is a folder; give a file name")
    if args.intents_out.parent and not args.intents_out.parent.is_dir():
        raise ValueError(f"--intents-out: folder {str(args.intents_out.parent)!r} does not exist")
    if args.launch_time is None:
        raise ValueError("--intents-out: F3548 intents carry absolute times: give --launch-time (e.g. 2026-12-18T16:00:00Z)")
    if args.geoid_height_m is None or not math.isfinite(args.geoid_height_m) or abs(args.geoid_height_m) > 150:
        raise ValueError("--intents-out: F3548 altitudes are W84 (ellipsoidal) heights: give --geoid-height-m N, the geoid "
                         "height at the map origin in metres (|N| < 150; EGM96 from GeographicLib's GeoidEval)")


def run_fleet(args: argparse.Namespace, mission: Mission, algorithm: str, settings: PlannerSettings,
              flight: FlightOptions, plans: list[VehiclePlan]) -> FleetRun:
    """Time the planned vehicles and, unless --independent, deconflict them (re-planning as `plan` planned)."""
    check_intents_options(args)
    try:
        fleet = fleet_for_mission(mission, plans, replanner(mission, algorithm, settings, args.seed, flight),
                                  independent=args.independent, volumes=args.strategic,
                                  hold_after_takeoff=args.hold_after_takeoff)
    except FleetConflictError as exc:
        return FleetRun(None, exc)
    return FleetRun(fleet, None)


def extend_json(document: dict, run: FleetRun) -> dict:
    """--json: times_s (and the flown route with its waits) per vehicle, min_separation_m, makespan_s, fleet."""
    if run.fleet is not None:
        for entry in document["vehicles"]:
            if entry.get("status") == "ok":
                entry.update(fleet_vehicle_json(run.fleet, entry["id"]))
            else:
                entry["times_s"] = []
        document.update(fleet_json(run.fleet))
    if run.conflict is not None:
        c = run.conflict
        document["conflict"] = {"vehicles": [c.vehicle_a, c.vehicle_b], "point_m": list(c.point_m), "time_s": c.time_s, "reason": c.reason}
    return document


def fleet_items(run: FleetRun, vehicle_id: str, items: Sequence[MissionItem], mission: Mission) -> list[MissionItem]:
    """The vehicle's mission items with the schedule (cruise speed, later start, waits), when there is one."""
    from arrt_mav.fleet.mission_items import scheduled_items

    if not run.scheduled or vehicle_id not in run.fleet.routes:
        return list(items)
    return scheduled_items(items, run.fleet.routes[vehicle_id], mission.origin, run.fleet.vehicles[vehicle_id].speed.speed_mps)


def vehicle_speed_mps(run: FleetRun, vehicle_id: str) -> float | None:
    """The vehicle's cruise speed (mission key speed_mps), for the .plan header's cruise and hover speeds."""
    vehicle = run.fleet.vehicles.get(vehicle_id) if run.fleet is not None else None
    return None if vehicle is None else vehicle.speed.speed_mps


def write_intents(path: Path, run: FleetRun, mission: Mission, args: argparse.Namespace) -> list[str]:
    """Write --intents-out; returns the lines to print (what was written, and any volumes that meet)."""
    from arrt_mav.fleet.intents import intersecting_volumes, operational_intents

    if run.fleet is None or not run.fleet.routes:
        return []
    s = run.fleet.settings
    document = operational_intents(list(run.fleet.routes.values()), mission.origin, s.separation_m, s.time_margin_s, mission.name,
                                   launch_time=args.launch_time, geoid_height_m=args.geoid_height_m)
    text = json.dumps(document, indent=1) + "\n"
    write_atomically([(path, lambda temporary: temporary.write_text(text))])  # a failed write keeps the old file
    lines = [f"wrote {path}"]
    meeting = intersecting_volumes(document)
    if meeting:
        a, _, b, _ = meeting[0]
        lines.append(f"warning: {len(meeting)} pairs of volumes of different vehicles intersect (first {a} and {b}): "
                     "the vehicles keep separation_m, but their conservative boxes meet; --strategic keeps them apart")
    return lines


def standing_lines(run: FleetRun, plans: Sequence[VehiclePlan]) -> list[str]:
    """What became of the vehicles that failed to plan: obstacles for the others where they stand,
    or (the others could not be kept apart from them) no file for anyone."""
    failed = [p.vehicle for p in plans if not p.ok]
    if not failed or not any(p.ok for p in plans) or (run.fleet is not None and run.fleet.deconflicted is None):
        return []
    where = ", ".join(f"{v.id} at ({v.start_m[0]:g}, {v.start_m[1]:g}, {v.start_m[2]:g})" for v in failed)
    if run.conflict is not None:
        return [f"no vehicle gets a .plan: the others cannot be kept apart from each other or from the vehicles "
                f"that failed, standing at their starts ({where})"]
    return [f"the other vehicles keep separation_m from the vehicles that failed, standing at their starts: {where}"]


def summary_lines(run: FleetRun) -> list[str]:
    """A few lines under the table: the separation kept, the makespan, who waited or re-planned."""
    fleet = run.fleet
    if fleet is None or len(fleet.routes) < 2:
        return []
    s = fleet.settings
    how = "planned alone (--independent)" if fleet.deconflicted is None else "deconflicted"
    closest = fleet.closest
    lines = [f"fleet {how}: min separation {closest.distance_m:.2f} m ({closest.vehicle_a}-{closest.vehicle_b}; "
             f"separation_m {s.separation_m:g}, time_margin_s {s.time_margin_s:g}), makespan {fleet.makespan_s:.1f} s"]
    if fleet.deconflicted is not None:
        for o in fleet.deconflicted.outcomes:
            if o.method != "none":
                lines.append(f"  {o.vehicle_id}: {o.method}, +{o.delay_s:.1f} s of waits, {o.conflicts} conflict(s) resolved")
    return lines


def figure_panel(run: FleetRun) -> Callable | None:
    """--png: draw(ax3d, ax) marking closest approaches and plotting separation over time, or None."""
    from arrt_mav.fleet.plots import draw_fleet

    fleet = run.fleet
    if fleet is None or len(fleet.routes) < 2:
        return None
    routes = list(fleet.routes.values())
    return lambda ax3d, ax: draw_fleet(ax3d, ax, routes, fleet.settings.separation_m, fleet.settings.time_margin_s)
