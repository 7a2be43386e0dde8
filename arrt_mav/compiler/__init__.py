"""One transport-free mission compiler: a request and a map in, a checked mission out.

| module | job |
|---|---|
| `request.py` | `FlightOptions` (airframe, autopilot profile, vehicle kind, takeoff, end, radii, margin) and `MissionRequest` (one vehicle's start, goals, home) |
| `budget.py` | the clearance budget (map, airframe, corner room, margin, ε) and the inflated worlds, built once per map |
| `compile.py` | `compile_mission(request, world, plan_leg) -> CheckedMission`: takeoff, legs, end, items, the checks as written |

`arrt-mav plan` (`arrt_mav.planning`), `plan --plan-in` (`arrt_mav.qgc_plan.plan_drawn`), the
fleet's re-plans and the daemon (`arrt_mav.mavlink.job_pipeline`, in its worker process) all
call `compile_mission`; what each autopilot does with the items is `arrt_mav.autopilot_profile`.
Nothing here does I/O with a vehicle.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from arrt_mav.airframe import Airframe
from arrt_mav.compiler.budget import EPS_MARGIN_M, PLANNING_MARGIN_M, ClearanceBudget, PlanningWorlds
from arrt_mav.compiler.compile import CheckedMission, compile_mission, planning_worlds
from arrt_mav.compiler.request import FlightOptions, MissionRequest
from arrt_mav.flown_route import FlownRoute, LegPlanner
from arrt_mav.mission import EndAction
from arrt_mav.world import DEFAULT_TAKEOFF_ALT_M, PX4_SITL_HOME, World

__all__ = ["CheckedMission", "ClearanceBudget", "EPS_MARGIN_M", "FlightOptions", "MissionRequest", "PLANNING_MARGIN_M",
           "PlanningWorlds", "build_flown_route", "compile_mission", "planning_worlds"]


def build_flown_route(world: World, start_m: np.ndarray, goals_m: Sequence[np.ndarray], plan_leg: LegPlanner, *,
                      takeoff: bool | None = None, takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M,
                      end_action: EndAction | str = EndAction.LAND, planning_margin_m: float = PLANNING_MARGIN_M
                      ) -> FlownRoute:
    """The flown route of a point vehicle (no airframe, no corner cuts): `compile_mission`'s route alone."""
    flight = FlightOptions(takeoff=takeoff, takeoff_alt_m=takeoff_alt_m, end_action=EndAction(end_action),
                           planning_margin_m=planning_margin_m, airframe=Airframe(0.0, 0.0), acceptance_radius_m=0.0,
                           min_acceptance_radius_m=0.0)
    request = MissionRequest(tuple(start_m), tuple(tuple(g) for g in goals_m), PX4_SITL_HOME, flight)
    return compile_mission(request, world, plan_leg).flown
