"""Time-parameterised routes: when a vehicle is where along its flown route.

Speed model (after how PX4's and ArduPilot's mission navigators limit each axis): a leg is a
straight line flown at constant velocity, as fast as the horizontal limit `speed_mps` and the
vertical limit `climb_mps` both allow, so a leg takes max(horizontal length / speed_mps,
|height change| / climb_mps). A vertical climb or descent runs at climb_mps, a level leg at
speed_mps and a mixed leg at whichever limit binds (its 3D speed may exceed either). Acceleration
is not in the schedule: it, and a speed error, are in its uncertainty.

Timing uncertainty (the tube around the schedule): a vehicle whose every speed is off by at most
`speed_error` (a fraction) and that speeds up and brakes at `accel_mps2` along its path reaches
the point it is scheduled at after F seconds of flying (holds not counted) between

    early = F x speed_error / (1 + speed_error)                      (flying faster, never braking)
    late  = F x speed_error / (1 - speed_error) + sum over the legs flown of (1 + speed_error) v / a

seconds before or after its scheduled time, v being a leg's speed: a leg flown at speed u from
any entry speed to any exit speed in [0, u] takes at most L / u + u / a (a full stop at each end;
a leg too short to reach u takes 2 sqrt(L / a) <= L / u + u / a). Corner speeds from the
acceptance radius only make it earlier than that bound, so the bound holds for any radius. Holds
are durations: lateness carries through them. The fleet's `time_margin_s` (the spread of the
launches) is added on top by the conflict checks.

A hold is two consecutive equal points with two times: the vehicle waits there. Before its first
time a vehicle stands at its first point, after its last time at its last point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_SAME_POINT_M = 1e-9


@dataclass(frozen=True)
class SpeedModel:
    speed_mps: float = 5.0
    climb_mps: float = 2.0
    accel_mps2: float = np.inf  # along the path; inf: reaches every speed at once (no tube from it)
    speed_error: float = 0.0  # fraction each speed may be off by

    def __post_init__(self) -> None:
        for name in ("speed_mps", "climb_mps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite speed > 0 m/s, got {value}")
        if not self.accel_mps2 > 0:
            raise ValueError(f"accel_mps2 must be > 0 m/s^2, got {self.accel_mps2}")
        if not 0 <= self.speed_error < 1:
            raise ValueError(f"speed_error must be a fraction in [0, 1), got {self.speed_error}")

    def uncertainty_s(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(early, late) seconds at each point of a route without holds (module docstring)."""
        legs_s = self.leg_durations_s(points_m)
        lengths = np.linalg.norm(np.diff(np.asarray(points_m, dtype=float), axis=0), axis=1)
        speeds = np.divide(lengths, legs_s, out=np.zeros_like(lengths), where=legs_s > 0)
        e = self.speed_error
        flying = np.concatenate([[0.0], np.cumsum(legs_s)])
        braking = np.concatenate([[0.0], np.cumsum((1 + e) * speeds / self.accel_mps2)])
        return flying * e / (1 + e), flying * e / (1 - e) + braking

    def leg_durations_s(self, points_m: np.ndarray) -> np.ndarray:
        """Duration of each leg between consecutive points, shape (N - 1,)."""
        delta = np.diff(np.asarray(points_m, dtype=float), axis=0)
        horizontal_s = np.hypot(delta[:, 0], delta[:, 1]) / self.speed_mps
        vertical_s = np.abs(delta[:, 2]) / self.climb_mps
        return np.maximum(horizontal_s, vertical_s)


@dataclass(frozen=True)
class TimedRoute:
    """Points (N, 3) in the map frame and their times (N,) in seconds from the mission start;
    early_s / late_s (N,): how much earlier or later than its time the vehicle may be there (the
    timing tube; zeros when not given)."""

    vehicle_id: str
    points_m: np.ndarray
    times_s: np.ndarray
    early_s: np.ndarray | None = None
    late_s: np.ndarray | None = None

    def __post_init__(self) -> None:
        points = np.asarray(self.points_m, dtype=float).reshape(-1, 3)
        times = np.asarray(self.times_s, dtype=float).reshape(-1)
        if len(points) == 0 or len(points) != len(times):
            raise ValueError(f"{self.vehicle_id}: need as many times as points (>= 1), got {len(points)} points, {len(times)} times")
        if not (np.all(np.isfinite(points)) and np.all(np.isfinite(times))):
            raise ValueError(f"{self.vehicle_id}: points and times must be finite")
        step_s = np.diff(times)
        if np.any(step_s < 0):
            raise ValueError(f"{self.vehicle_id}: times must not decrease")
        jumps = (step_s == 0) & (np.linalg.norm(np.diff(points, axis=0), axis=1) > _SAME_POINT_M)
        if np.any(jumps):
            raise ValueError(f"{self.vehicle_id}: point {int(np.argmax(jumps)) + 1} is reached in no time (a jump)")
        object.__setattr__(self, "points_m", points)
        object.__setattr__(self, "times_s", times)
        for name in ("early_s", "late_s"):
            value = getattr(self, name)
            value = np.zeros(len(times)) if value is None else np.asarray(value, dtype=float).reshape(-1)
            if len(value) != len(times) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ValueError(f"{self.vehicle_id}: {name} needs one finite value >= 0 per point")
            object.__setattr__(self, name, value)

    @property
    def start_time_s(self) -> float:
        return float(self.times_s[0])

    @property
    def end_time_s(self) -> float:
        return float(self.times_s[-1])

    def positions_at(self, times_s: np.ndarray) -> np.ndarray:
        """Where the vehicle is at each time, (M, 3); standing at the ends outside its times."""
        t = np.asarray(times_s, dtype=float).reshape(-1)
        if len(self.points_m) == 1:
            return np.repeat(self.points_m, len(t), axis=0)
        # np.interp clamps outside the sample times: exactly the standing rule.
        return np.stack([np.interp(t, self.times_s, self.points_m[:, axis]) for axis in range(3)], axis=1)

    def holds(self) -> list[tuple[int, float]]:
        """(point index, seconds) of every wait: consecutive equal points with a time between."""
        same = np.linalg.norm(np.diff(self.points_m, axis=0), axis=1) <= _SAME_POINT_M
        waits = np.diff(self.times_s)
        return [(int(i), float(waits[i])) for i in np.flatnonzero(same & (waits > 0))]


def distinct_points(route_m: np.ndarray) -> np.ndarray:
    """The route without zero-length legs (a planner may repeat a station)."""
    route = np.asarray(route_m, dtype=float).reshape(-1, 3)
    if len(route) < 2:
        return route
    keep = np.concatenate([[True], np.linalg.norm(np.diff(route, axis=0), axis=1) > _SAME_POINT_M])
    return route[keep]


def schedule(
    vehicle_id: str,
    route_m: np.ndarray,
    speed: SpeedModel,
    start_time_s: float = 0.0,
    holds_s: np.ndarray | None = None,
) -> TimedRoute:
    """Time a route: depart route[0] at start_time_s (+ holds_s[0]), wait holds_s[i] at route[i].

    `route_m` must have no zero-length legs (see `distinct_points`); `holds_s` has one entry per
    point, >= 0, the last one 0 (after the last point the vehicle stands anyway).
    """
    route = np.asarray(route_m, dtype=float).reshape(-1, 3)
    holds = np.zeros(len(route)) if holds_s is None else np.asarray(holds_s, dtype=float).reshape(-1)
    if len(holds) != len(route):
        raise ValueError(f"{vehicle_id}: one hold per route point, got {len(holds)} for {len(route)} points")
    if np.any(holds < 0) or not np.all(np.isfinite(holds)):
        raise ValueError(f"{vehicle_id}: holds must be finite and >= 0 s")
    if holds[-1] != 0:
        raise ValueError(f"{vehicle_id}: no hold at the last point (the vehicle stands there anyway)")
    if not np.isfinite(start_time_s):
        raise ValueError(f"{vehicle_id}: start_time_s must be finite, got {start_time_s}")
    legs_s = speed.leg_durations_s(route)
    early, late = speed.uncertainty_s(route)
    points, times, index = [], [], []
    clock_s = float(start_time_s)
    for i, point in enumerate(route):
        if i > 0:
            clock_s += float(legs_s[i - 1])
        points.append(point)
        times.append(clock_s)
        index.append(i)
        if holds[i] > 0:
            clock_s += float(holds[i])
            points.append(point)
            times.append(clock_s)
            index.append(i)
    return TimedRoute(vehicle_id, np.array(points), np.array(times), early[index], late[index])
