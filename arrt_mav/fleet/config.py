"""The fleet keys of a mission file, checked like every other field (file, field, what to fix).

Top level: `separation_m` (default 5.0) and `time_margin_s` (default 2.0, how far each vehicle may
run off its schedule at the launch). Per vehicle: `speed_mps` (5.0), `climb_mps` (2.0),
`accel_mps2` (2.5, speeding up and braking along the path), `speed_error` (0.1, the fraction its
speeds may be off by; with accel_mps2 they make the timing tube of arrt_mav.fleet.timing),
`start_time_s` (0) and `priority` (0; higher plans first, ties in file order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from arrt_mav.fleet.resolve import FleetSettings, FleetVehicle
from arrt_mav.fleet.timing import SpeedModel
from arrt_mav.world import Mission, MissionError

FLEET_KEYS = ("separation_m", "time_margin_s")
VEHICLE_KEYS = ("speed_mps", "climb_mps", "accel_mps2", "speed_error", "start_time_s", "priority")
DEFAULT_ACCEL_MPS2 = 2.5
DEFAULT_SPEED_ERROR = 0.1


@dataclass(frozen=True)
class VehicleTiming:
    speed: SpeedModel = SpeedModel(accel_mps2=DEFAULT_ACCEL_MPS2, speed_error=DEFAULT_SPEED_ERROR)
    start_time_s: float = 0.0
    priority: float = 0.0


def _number(source: str, field: str, value: Any, minimum: float, strict: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MissionError(f"{source}: {field}: expected a finite number, got {value!r}")
    if value < minimum or (strict and value == minimum):
        raise MissionError(f"{source}: {field}: must be {'>' if strict else '>='} {minimum}, got {value}")
    return float(value)


def parse_fleet_settings(data: dict, source: str) -> FleetSettings:
    defaults = FleetSettings()
    return FleetSettings(
        separation_m=_number(source, "separation_m", data.get("separation_m", defaults.separation_m), 0.0, True),
        time_margin_s=_number(source, "time_margin_s", data.get("time_margin_s", defaults.time_margin_s), 0.0, False),
    )


def parse_vehicle_timing(raw: dict, source: str, field: str) -> VehicleTiming:
    defaults = VehicleTiming()
    number = lambda key, strict: _number(source, f"{field}.{key}", raw.get(key, getattr(defaults.speed, key)), 0.0, strict)  # noqa: E731
    speed_error = number("speed_error", False)
    if speed_error >= 0.5:
        raise MissionError(f"{source}: {field}.speed_error: a fraction below 0.5 (0.1 = speeds off by up to 10 %), got {speed_error}")
    speed = SpeedModel(number("speed_mps", True), number("climb_mps", True), number("accel_mps2", True), speed_error)
    start = _number(source, f"{field}.start_time_s", raw.get("start_time_s", 0.0), 0.0, False)
    priority = raw.get("priority", 0)
    if isinstance(priority, bool) or not isinstance(priority, (int, float)) or not math.isfinite(priority):
        raise MissionError(f"{source}: {field}.priority: expected a number (higher plans first), got {priority!r}")
    return VehicleTiming(speed, start, float(priority))


def fleet_from_mission(mission: Mission, data: dict) -> tuple[FleetSettings, list[FleetVehicle]]:
    """The fleet settings and vehicles of a mission, `data` being its parsed YAML."""
    settings = parse_fleet_settings(data, mission.source)
    raw_vehicles = data.get("vehicles") or []
    by_id = {str(raw.get("id")): (i, raw) for i, raw in enumerate(raw_vehicles) if isinstance(raw, dict)}
    vehicles = []
    for v in mission.vehicles:
        index, raw = by_id.get(v.id, (0, {}))
        timing = parse_vehicle_timing(raw, mission.source, f"vehicles[{index}]")
        vehicles.append(FleetVehicle(v.id, v.start_m, v.goal_m, timing.speed, timing.start_time_s, timing.priority))
    return settings, vehicles
