"""QGroundControl `.plan` files of planned vehicles (the export behind `arrt-mav plan --plan-out`).

Each vehicle's compiled mission (arrt_mav.compiler: the items checked as written, the corridor
and the corner fits) goes into the file, with the fleet's timing items when there is a schedule,
which are checked again as written; a vehicle whose items fail that check gets no file and is
reported failed with the reason. plannedHomePosition is the vehicle's home: its start, on the
surface under it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from arrt_mav.flown_route import NoRoomError, check_flown_items
from arrt_mav.geofence import map_geofence, merged_geofence
from arrt_mav.mission import FIRMWARE_TYPES, VEHICLE_TYPES, MissionItem, plan_document, plan_json
from arrt_mav.output_paths import plan_file_path, write_atomically
from arrt_mav.planning import VehiclePlan
from arrt_mav.world import Mission


@dataclass(frozen=True)
class PlanFileStyle:
    """What a drawn plan's file says beyond its items (None: the drawn plan's own); a planned vehicle's
    file takes its firmware and vehicle type from the flight options it was compiled with."""

    firmware: str | None = None
    vehicle_type: str | None = None
    fence: bool = False  # the map bounds as an inclusion geofence too (the map's own zones are always written)


def _with_geofence(document: dict, mission: Mission, style: PlanFileStyle) -> dict:
    """The map's stay-out zones and inclusion boundary (and the bounds, with `style.fence`) in the document's
    geoFence, added to any zones it has (arrt_mav.geofence)."""
    document["geoFence"] = merged_geofence(document.get("geoFence"),
                                           map_geofence(mission.world, mission.origin, style.fence))
    return document


def export_plans(target: Path, mission: Mission, plans: list[VehiclePlan],
                 style: PlanFileStyle = PlanFileStyle(),
                 schedule: Callable[[str, list[MissionItem]], list[MissionItem]] | None = None,
                 speed_mps: Callable[[str], float | None] | None = None,
                 ) -> tuple[list[VehiclePlan], list[Path]]:
    """Write a .plan per vehicle with a route (every file, or none when a write fails); returns (the plans, failed ones marked so, the files written).

    `schedule(vehicle_id, items)` adds a fleet's timing items (arrt_mav.fleet.plan_command.fleet_items);
    `speed_mps(vehicle_id)` is the vehicle's cruise speed for the file's header (None: QGC's defaults)."""
    written, checked, files = [], [], []
    for plan in plans:
        if not plan.ok:
            checked.append(plan)
            continue
        compiled = plan.compiled
        items = list(compiled.items)
        if schedule is not None:
            scheduled = schedule(plan.vehicle.id, items)
            if scheduled != items:  # the fleet's timing items: checked again as written
                try:
                    check_flown_items(mission.world, compiled.flown.start_m, scheduled, mission.origin)
                except NoRoomError as exc:
                    checked.append(replace(plan, flown=None, reason=f"as written to the .plan: {exc.reason}"))
                    continue
            items = scheduled
        path = plan_file_path(target, plan.vehicle.id, len(plans))
        speed = speed_mps(plan.vehicle.id) if speed_mps is not None else None
        header = {} if speed is None else {"cruise_speed_m_s": speed, "hover_speed_m_s": speed}
        flight = compiled.request.flight
        text = plan_json(_with_geofence(plan_document(items, compiled.home, firmware=flight.autopilot.name,
                                                      vehicle_type=flight.vehicle.value, **header),
                                        mission, style))
        files.append((path, lambda temporary, text=text: temporary.write_text(text, encoding="utf-8")))
        written.append(path)
        checked.append(plan)
    write_atomically(files)  # all of the set or none of it
    return checked, written


def restyle_drawn(document: dict, mission: Mission, style: PlanFileStyle) -> dict:
    """A planned drawn plan with what `style` asks for; the drawn plan's firmware and vehicle type otherwise."""
    if style.firmware:
        document["mission"]["firmwareType"] = FIRMWARE_TYPES[style.firmware]
    if style.vehicle_type:
        document["mission"]["vehicleType"] = VEHICLE_TYPES[style.vehicle_type]
    return _with_geofence(document, mission, style)
