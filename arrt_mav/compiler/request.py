"""What a mission is compiled from: the vehicle, how it flies, and where it goes.

`FlightOptions` are the settings a user or the daemon's configuration gives (the same defaults
for `arrt-mav plan` and `serve`); `MissionRequest` adds one vehicle's start and goals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from arrt_mav.airframe import Airframe
from arrt_mav.autopilot_profile import PX4, AutopilotProfile, VehicleKind, profile_for
from arrt_mav.flight_defaults import ACCEPTANCE_RADIUS_M as DEFAULT_ACCEPTANCE_RADIUS_M
from arrt_mav.flight_defaults import MIN_ACCEPTANCE_RADIUS_M as DEFAULT_MIN_ACCEPTANCE_RADIUS_M
from arrt_mav.flight_defaults import PLANNING_MARGIN_M, ROVER_HEIGHT_M
from arrt_mav.mission import EndAction
from arrt_mav.world import DEFAULT_TAKEOFF_ALT_M, Origin

__all__ = ["DEFAULT_ACCEPTANCE_RADIUS_M", "DEFAULT_MIN_ACCEPTANCE_RADIUS_M", "FlightOptions", "MissionRequest",
           "ROVER_HEIGHT_M"]



@dataclass(frozen=True)
class FlightOptions:
    """How the vehicle flies: takeoff None = when the start is on the ground (the floor or a roof)."""

    takeoff: bool | None = None
    takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M
    end_action: EndAction = EndAction.LAND
    planning_margin_m: float = PLANNING_MARGIN_M
    airframe: Airframe = field(default_factory=Airframe)
    acceptance_radius_m: float = DEFAULT_ACCEPTANCE_RADIUS_M
    min_acceptance_radius_m: float = DEFAULT_MIN_ACCEPTANCE_RADIUS_M
    autopilot: AutopilotProfile = PX4
    vehicle: VehicleKind = VehicleKind.MULTIROTOR

    def __post_init__(self) -> None:
        object.__setattr__(self, "end_action", EndAction(self.end_action))
        object.__setattr__(self, "vehicle", VehicleKind(self.vehicle))
        object.__setattr__(self, "autopilot", profile_for(self.autopilot))
        for name in ("acceptance_radius_m", "min_acceptance_radius_m", "planning_margin_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 100):
                raise ValueError(f"{name}: must be within [0, 100] m, got {value!r}")
        if self.min_acceptance_radius_m > self.acceptance_radius_m:
            raise ValueError(f"min_acceptance_radius_m ({self.min_acceptance_radius_m:g}) must not exceed "
                             f"acceptance_radius_m ({self.acceptance_radius_m:g})")

    def __getstate__(self) -> dict:  # a profile travels by name, so `is` still holds in a worker process
        state = dict(self.__dict__)
        state["autopilot"] = self.autopilot.name
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        state["autopilot"] = profile_for(state["autopilot"])
        self.__dict__.update(state)

    @property
    def corner_radius_m(self) -> float:
        """How far before a bend the vehicle turns: the acceptance radius, at least what the autopilot cuts."""
        return self.autopilot.corner_radius_m(self.acceptance_radius_m)


@dataclass(frozen=True)
class MissionRequest:
    """One vehicle's mission to compile (map frame, ENU metres from `origin`)."""

    start_m: tuple[float, float, float]
    goals_m: tuple[tuple[float, float, float], ...]
    origin: Origin
    flight: FlightOptions = field(default_factory=FlightOptions)
    #: Map z of the vehicle's home, from which the items' altitudes count (the daemon places it,
    #: arrt_mav.home_placement). None: the surface under the start (a .plan's plannedHomePosition).
    home_z_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_m", tuple(float(v) for v in np.asarray(self.start_m).reshape(3)))
        goals = tuple(tuple(float(v) for v in np.asarray(g).reshape(3)) for g in self.goals_m)
        if not goals:
            raise ValueError("goals_m: at least one goal is needed")
        object.__setattr__(self, "goals_m", goals)
