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
        "time_s": float(plan.result.time_s),
        "convergence": [_finite(c) for c in plan.result.convergence],
        "winner": plan.result.stats.get("winner_source"),  # which candidate won: adapted-rrt | global | None
    }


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
