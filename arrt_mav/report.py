"""What `arrt-mav plan` prints: the JSON contract of DESIGN.md §2 and a rich table."""

from __future__ import annotations

import math

import numpy as np
from rich.console import Console
from rich.table import Table

from arrt_mav.planning import VehiclePlan


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _points(points_m: np.ndarray) -> list[list[float]]:
    return [[float(c) for c in point] for point in points_m]


def vehicle_json(plan: VehiclePlan) -> dict:
    """One vehicle: `stations` = the planned route (first = the takeoff point, or the start when
    there is no takeoff; last = the goal), `flown` = every point flown through (start, takeoff point,
    stations, landing point), `reason` = why there is no route (None when ok)."""
    ok = plan.ok
    return {
        "id": plan.vehicle.id,
        "status": "ok" if ok else "no_path",
        "cost": _finite(plan.result.cost_m) if ok else None,
        "stations": _points(plan.flown.planned_m) if ok else [],
        "flown": _points(plan.flown.points_m) if ok else [],
        "takeoff_climb_m": plan.flown.takeoff.climb_m if ok and plan.flown.takeoff else None,
        "reason": None if ok else plan.reason,
        "no_path_reason": None if ok else plan.result.stats.get("no_path_reason"),  # disconnected | deadline | budget
        "time_s": float(plan.result.time_s),
        "convergence": [_finite(c) for c in plan.result.convergence],
        "winner": plan.result.stats.get("winner_source"),  # which candidate won: adapted-rrt | global | None
        **compiled_json(plan.compiled),
    }


def _item_values(item) -> list:
    return [None if isinstance(v, float) and not math.isfinite(v) else v for v in item.values()]


def compiled_json(compiled) -> dict:
    """What the compiler adds: the clearance budget, the items (MISSION_ITEM_INT fields in order, NaN as
    null), the corners given a smaller radius or a stop, the home, and what was changed from what was asked."""
    if compiled is None:
        return {"clearance_budget_m": None, "items": [], "corners_tightened": [], "home": None, "notes": []}
    home = compiled.home
    return {"clearance_budget_m": compiled.budget.as_json(), "items": [_item_values(i) for i in compiled.items],
            "corners_tightened": compiled.tightened, "home": [home.lat_deg, home.lon_deg, home.alt_amsl_m],
            "notes": list(compiled.notes)}


def plan_json(mission_name: str, algorithm: str, plans: list[VehiclePlan]) -> dict:
    return {"mission": mission_name, "algorithm": algorithm, "vehicles": [vehicle_json(plan) for plan in plans]}


def print_plan_table(console: Console, mission_name: str, algorithm: str, plans: list[VehiclePlan]) -> None:
    table = Table(title=f"{mission_name} — {algorithm}")
    for column, justify in (("vehicle", "left"), ("status", "left"), ("cost m", "right"), ("stations", "right"),
                            ("straight m", "right"), ("takeoff m", "right"), ("time ms", "right")):
        table.add_column(column, justify=justify)  # type: ignore[arg-type]
    for plan in plans:
        flown = plan.flown
        # from where the route is planned (the takeoff point) to where it ends
        ends = (flown.planned_m[0], flown.planned_m[-1]) if flown else (plan.vehicle.start_m, plan.vehicle.goal_m)
        straight = math.dist(*ends)
        table.add_row(
            plan.vehicle.id,
            "[green]ok[/green]" if flown else "[red]no path[/red]",
            f"{plan.result.cost_m:.2f}" if flown else "-",
            str(len(flown.planned_m)) if flown else "-",
            f"{straight:.2f}",
            f"{flown.takeoff.climb_m:.2f}" if flown and flown.takeoff else "-",
            f"{plan.result.time_s * 1e3:.1f}",
        )
    console.print(table)


def _obstacle_count(world) -> str:
    boxes = f"{len(world.boxes)} box{'es' if len(world.boxes) != 1 else ''}"
    if not world.prisms:
        return boxes
    return f"{boxes} and {len(world.prisms)} prism{'s' if len(world.prisms) != 1 else ''}"


def _prism_words(prism) -> str:
    """'prism of 6 vertices (1 hole), 120.5 m², z 0..12 m, x 3..20 y -4..9 m'."""
    from arrt_mav.prism_geometry import footprint

    holes = f", {len(prism.holes_m)} hole{'s' if len(prism.holes_m) != 1 else ''}" if prism.holes_m else ""
    (x0, y0, _), (x1, y1, _) = prism.bbox_min_m, prism.bbox_max_m
    area = footprint(prism.polygon_m, prism.holes_m).area
    return (f"prism of {len(prism.polygon_m)} vertices{holes}, {area:.6g} m², z {prism.z_min_m:g}..{prism.z_max_m:g} m, "
            f"within x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m")


def mission_summary_lines(mission, max_boxes: int = 10) -> list[str]:
    """What `arrt-mav show MAP` prints: the map in words (origin, bounds, obstacles, planner, vehicles)."""
    world, origin, planner = mission.world, mission.origin, mission.planner
    lo, hi = world.bounds_min_m, world.bounds_max_m
    lat = f"{abs(origin.lat_deg):.7f}° {'N' if origin.lat_deg >= 0 else 'S'}"
    lon = f"{abs(origin.lon_deg):.7f}° {'E' if origin.lon_deg >= 0 else 'W'}"
    lines = [
        f"{mission.name}  ({mission.source})",
        f"  origin     {lat}, {lon}, {origin.alt_amsl_m:g} m AMSL (map (0, 0, 0); x east, y north, z up, metres)",
        f"  bounds     x {lo[0]:g}..{hi[0]:g} m, y {lo[1]:g}..{hi[1]:g} m, z {lo[2]:g}..{hi[2]:g} m",
        f"  obstacles  {_obstacle_count(world)}, clearance {world.clearance_m:g} m (prisms: mitred offset)"
        if world.prisms else
        f"  obstacles  {_obstacle_count(world)}, clearance {world.clearance_m:g} m",
    ]
    for box in world.boxes[:max_boxes]:
        size = " x ".join(f"{b - a:g}" for a, b in zip(box.min_m, box.max_m))
        corner = ", ".join(f"{a:g}" for a in box.min_m)
        lines.append(f"    {box.name:<12} {size} m from ({corner})")
    if len(world.boxes) > max_boxes:
        lines.append(f"    ... and {len(world.boxes) - max_boxes} more boxes")
    for prism in world.prisms[:max_boxes]:
        lines.append(f"    {prism.name:<12} {_prism_words(prism)}")
    if len(world.prisms) > max_boxes:
        lines.append(f"    ... and {len(world.prisms) - max_boxes} more prisms")
    lines.append(f"  planner    {planner.algorithm}, population {planner.population}, iterations {planner.iterations}, "
                 f"stations {planner.stations}")
    lines.append(f"  vehicles   {len(mission.vehicles)}")
    for v in mission.vehicles:
        start = ", ".join(f"{c:g}" for c in v.start_m)
        goal = ", ".join(f"{c:g}" for c in v.goal_m)
        lines.append(f"    {v.id:<12} ({start}) -> ({goal}), straight {math.dist(v.start_m, v.goal_m):.1f} m")
    return lines
