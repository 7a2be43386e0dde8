"""Flying exported missions: where a vehicle really is when its autopilot flies the mission items.

The deconfliction times each route at constant speed; a multicopter does not fly like that. This
simulator flies the items a `.plan` holds (the same `MissionItem`s `plan --plan-out` writes) the
way PX4's and ArduPilot's mission navigators do, to the level that matters for separation:

* motion along the straight legs between the items' positions, the speed along a leg limited so
  that neither the horizontal limit (the cruise speed, `DO_CHANGE_SPEED` param2) nor the vertical
  one (`climb_mps`: takeoff, climb, descent, landing) is passed, as in `timing.SpeedModel`;
* acceleration and braking at `accel_mps2` along the path (no jerk limit: a jerk limit only adds
  lateness, which the margin model bounds per leg anyway, see `margins.py`);
* corner speed: at a waypoint the vehicle turns on an arc tangent to both legs at the acceptance
  radius R, so it may pass the corner at sqrt(a R / tan(deflection / 2)) (a straight pass keeps
  its speed, a reversal stops). PX4 takes R from the item's param2 (0 = `NAV_ACC_RAD`);
  ArduPilot Copter ignores param2 and uses `WPNAV_RADIUS`. The position is taken on the legs
  themselves: the corner cut (at most R off the legs) belongs to the position error that
  `separation_m` covers (docs/fleet.md);
* speed error: the vehicle flies every commanded speed times `speed_factor` (1 + its error);
* holds: `NAV_LOITER_TIME` and a waypoint's param1 stop at the point and wait the seconds from
  arrival; `NAV_DELAY` (param1 seconds) waits where the vehicle is; on the ground an armed
  vehicle that waits longer than the autopilot allows (PX4 `COM_DISARM_PRFLT`, ArduPilot
  `DISARM_DELAY`, 10 s by default) is disarmed: the flight records that problem;
* takeoff climbs vertically from the start to the item's altitude; land flies level to above the
  item's position, then descends to the ground.

The flight comes back as a `TimedRoute`: exact at every breakpoint, cruising stretches as single
straight motions and accelerating ones cut every `sample_s` (position error <= a sample_s^2 / 8),
so `conflicts.min_separation(flights, 0.0)` measures the separation actually flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from arrt_mav.autopilot_profile import ARDUPILOT, AUTOPILOTS, PX4, AutopilotProfile
from arrt_mav.fleet.timing import TimedRoute
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    MissionItem,
    has_home_item,
    items_to_stations,
)
from arrt_mav.world import Origin

CMD_NAV_LOITER_TIME = 19
CMD_NAV_DELAY = 93
CMD_DO_CHANGE_SPEED = 178
_TINY_M = 1e-6


PROFILES = AUTOPILOTS  # what of each autopilot changes the timing: arrt_mav.autopilot_profile


@dataclass(frozen=True)
class VehicleDynamics:
    accel_mps2: float = 2.5  # along the path, speeding up and braking
    speed_factor: float = 1.0  # flown speed / commanded speed: 1 + the vehicle's speed error
    cruise_mps: float = 5.0  # horizontal speed until a DO_CHANGE_SPEED (MPC_XY_CRUISE / WPNAV_SPEED)
    climb_mps: float = 2.0  # vertical speed, up and down (MPC_Z_V_AUTO_UP/DN, WPNAV_SPEED_UP/DN)

    def __post_init__(self) -> None:
        for name in ("accel_mps2", "speed_factor", "cruise_mps", "climb_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"VehicleDynamics.{name}: must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Flight:
    vehicle_id: str
    route: TimedRoute  # where the vehicle was when (standing at its start before, at its end after)
    problems: tuple[str, ...]  # what the autopilot would refuse or abort (an armed wait too long)


@dataclass(frozen=True)
class _Leg:
    start_m: np.ndarray
    end_m: np.ndarray
    speed_mps: float  # the fastest along the leg both axis limits allow
    stop_s: float | None  # wait at the end (0: a stop without a wait), None: fly on
    radius_m: float  # acceptance radius at the end


def _leg_speed(delta_m: np.ndarray, horizontal_mps: float, vertical_mps: float) -> float:
    length = float(np.linalg.norm(delta_m))
    h_frac = math.hypot(delta_m[0], delta_m[1]) / length
    v_frac = abs(delta_m[2]) / length
    limits = [s / f for s, f in ((horizontal_mps, h_frac), (vertical_mps, v_frac)) if f > 1e-12]
    return min(limits)


def _legs(items: Sequence[MissionItem], origin: Origin, start_m: np.ndarray, ground_z_m: float,
          profile: AutopilotProfile, dynamics: VehicleDynamics) -> tuple[list[_Leg | float], list[str]]:
    """The items as legs and ground waits (a float: seconds standing, armed, before the takeoff)."""
    body = list(items[1:]) if has_home_item(items) else list(items)
    factor = dynamics.speed_factor
    cruise, climb = dynamics.cruise_mps * factor, dynamics.climb_mps * factor
    here = np.asarray(start_m, dtype=float).copy()
    airborne = abs(here[2] - ground_z_m) > 0.05
    out: list[_Leg | float] = []
    problems: list[str] = []

    def fly(to_m: np.ndarray, stop_s: float | None, radius_m: float) -> None:
        nonlocal here
        delta = to_m - here
        if np.linalg.norm(delta) <= _TINY_M:
            if stop_s is not None and out and isinstance(out[-1], _Leg):
                last = out[-1]
                out[-1] = _Leg(last.start_m, last.end_m, last.speed_mps, (last.stop_s or 0.0) + stop_s, last.radius_m)
            return
        out.append(_Leg(here.copy(), to_m.copy(), _leg_speed(delta, cruise, climb), stop_s, radius_m))
        here = to_m.copy()

    for item in body:
        if item.command == CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:
                cruise = float(item.param2) * factor
            continue
        if item.command == CMD_NAV_DELAY:
            wait = max(float(item.param1), 0.0)
            if airborne:
                fly(here, wait, 0.0)
            else:
                out.append(wait)
            continue
        if not item.is_positional:
            continue
        target = items_to_stations([item], origin, skip_home=False)[0]
        if item.command == CMD_NAV_TAKEOFF:
            fly(np.array([here[0], here[1], target[2]]), None, profile.default_acceptance_radius_m)
            airborne = True
        elif item.command == CMD_NAV_LAND:
            fly(np.array([target[0], target[1], here[2]]), 0.0, 0.0)
            fly(np.array([target[0], target[1], ground_z_m]), 0.0, 0.0)
            airborne = False
        elif item.command == CMD_NAV_LOITER_TIME:
            fly(target, max(float(item.param1), 0.0), 0.0)
        elif item.command == CMD_NAV_LOITER_UNLIM:
            fly(target, 0.0, 0.0)
        else:
            hold = float(item.param1) if item.command == CMD_NAV_WAYPOINT and item.param1 > 0 else None
            fly(target, hold, profile.item_acceptance_radius_m(item.command, item.param2))
    for k, part in enumerate(out):
        if not isinstance(part, _Leg) and part > profile.disarm_on_ground_s:
            problems.append(f"waits {part:.1f} s armed on the ground before taking off; {profile.name} disarms after "
                            f"{profile.disarm_on_ground_s:g} s (give it a launch time instead)")
    return out, problems


def _corner_speed_mps(a: _Leg, b: _Leg, accel_mps2: float) -> float:
    if a.stop_s is not None:
        return 0.0
    da = (a.end_m - a.start_m) / np.linalg.norm(a.end_m - a.start_m)
    db = (b.end_m - b.start_m) / np.linalg.norm(b.end_m - b.start_m)
    deflection = math.acos(float(np.clip(np.dot(da, db), -1.0, 1.0)))
    limit = min(a.speed_mps, b.speed_mps)
    if deflection < 1e-6:
        return limit
    if deflection > math.pi - 1e-6 or a.radius_m <= 0:
        return 0.0
    return min(limit, math.sqrt(accel_mps2 * a.radius_m / math.tan(deflection / 2)))


def _profile(length_m: float, v0: float, v1: float, vmax: float, a: float, sample_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance along the leg (K,) at times from 0 (K,): accelerate, cruise, brake."""
    peak = min(vmax, math.sqrt(max((2 * a * length_m + v0 * v0 + v1 * v1) / 2, 0.0)))
    peak = max(peak, v0, v1)
    t_acc, t_dec = (peak - v0) / a, (peak - v1) / a
    d_acc, d_dec = (peak * peak - v0 * v0) / (2 * a), (peak * peak - v1 * v1) / (2 * a)
    d_cruise = max(length_m - d_acc - d_dec, 0.0)
    t_cruise = d_cruise / peak if peak > 0 else 0.0
    times, dists = [0.0], [0.0]
    for k in range(1, max(1, math.ceil(t_acc / sample_s)) + 1):
        t = t_acc * k / max(1, math.ceil(t_acc / sample_s))
        times.append(t)
        dists.append(v0 * t + a * t * t / 2)
    times.append(t_acc + t_cruise)
    dists.append(d_acc + d_cruise)
    n_dec = max(1, math.ceil(t_dec / sample_s))
    for k in range(1, n_dec + 1):
        t = t_dec * k / n_dec
        times.append(t_acc + t_cruise + t)
        dists.append(d_acc + d_cruise + peak * t - a * t * t / 2)
    dists_a = np.minimum(np.asarray(dists), length_m)
    dists_a[-1] = length_m
    times_a = np.asarray(times)
    keep = np.concatenate([[True], np.diff(times_a) > 1e-12])
    return times_a[keep], dists_a[keep]


def fly_items(
    vehicle_id: str,
    items: Sequence[MissionItem],
    origin: Origin,
    start_m: Sequence[float],
    *,
    launch_time_s: float = 0.0,
    ground_z_m: float = 0.0,
    profile: AutopilotProfile = PX4,
    dynamics: VehicleDynamics = VehicleDynamics(),
    sample_s: float = 0.1,
) -> Flight:
    """Fly `items` from `start_m` (map frame), the mission started at `launch_time_s`."""
    if not (math.isfinite(sample_s) and sample_s > 0):
        raise ValueError(f"sample_s must be > 0, got {sample_s!r}")
    parts, problems = _legs(items, origin, np.asarray(start_m, dtype=float), ground_z_m, profile, dynamics)
    legs = [p for p in parts if isinstance(p, _Leg)]
    a = dynamics.accel_mps2
    # speed at the end of each leg: corner limits, then what braking and speeding up allow
    ends = [(_corner_speed_mps(legs[k], legs[k + 1], a) if k + 1 < len(legs) else 0.0) for k in range(len(legs))]
    lengths = [float(np.linalg.norm(leg.end_m - leg.start_m)) for leg in legs]
    for k in range(len(legs) - 2, -1, -1):
        ends[k] = min(ends[k], math.sqrt(ends[k + 1] ** 2 + 2 * a * lengths[k + 1]))
    for k in range(len(legs)):
        before = ends[k - 1] if k > 0 else 0.0
        ends[k] = min(ends[k], math.sqrt(before ** 2 + 2 * a * lengths[k]))
    clock = float(launch_time_s)
    points = [np.asarray(start_m, dtype=float)]
    times = [clock]
    k = 0
    for part in parts:
        if not isinstance(part, _Leg):
            clock += part
            if part > 0:
                points.append(points[-1])
                times.append(clock)
            continue
        leg = part
        v0 = ends[k - 1] if k > 0 else 0.0
        t, d = _profile(lengths[k], v0, ends[k], leg.speed_mps, a, sample_s)
        direction = (leg.end_m - leg.start_m) / lengths[k]
        for tk, dk in zip(t[1:], d[1:]):
            points.append(leg.start_m + dk * direction)
            times.append(clock + tk)
        points[-1] = leg.end_m.copy()
        clock += float(t[-1])
        if leg.stop_s:
            clock += leg.stop_s
            points.append(leg.end_m.copy())
            times.append(clock)
        k += 1
    return Flight(vehicle_id, TimedRoute(vehicle_id, np.array(points), np.array(times)), tuple(problems))


def speed_factors(rng: np.random.Generator, count: int, speed_error: float) -> np.ndarray:
    """Per vehicle 1 + an error drawn uniformly within +-speed_error, the extremes half the time
    (the worst cases of a bound are its ends)."""
    if not (0 <= speed_error < 1):
        raise ValueError(f"speed_error must be in [0, 1), got {speed_error!r}")
    draw = rng.uniform(-speed_error, speed_error, count)
    extreme = rng.random(count) < 0.5
    return 1.0 + np.where(extreme, np.sign(draw) * speed_error, draw)


def fly_fleet(
    routes: Sequence[TimedRoute],
    cruise_mps: Sequence[float],
    climb_mps: Sequence[float],
    origin: Origin,
    *,
    speed_factor: Sequence[float],
    accel_mps2: float = 2.5,
    launch_offsets_s: Sequence[float] | None = None,
    ground_z_m: float = 0.0,
    profile: AutopilotProfile = PX4,
) -> list[Flight]:
    """Each timed route as `plan --plan-out` writes its items (`mission_items.route_items`), flown;
    a vehicle's mission starts at its launch time (`departure_time_s`) plus its launch offset
    (how late its operator started it; the fleet's time_margin_s bounds it)."""
    from arrt_mav.fleet.mission_items import departure_time_s, route_items

    flights = []
    for k, route in enumerate(routes):
        items = route_items(route, origin, float(cruise_mps[k]), ground_z_m)
        dynamics = VehicleDynamics(accel_mps2, float(speed_factor[k]), float(cruise_mps[k]), float(climb_mps[k]))
        launch = departure_time_s(route) + (0.0 if launch_offsets_s is None else float(launch_offsets_s[k]))
        flights.append(fly_items(route.vehicle_id, items, origin, route.points_m[0], launch_time_s=launch,
                                 ground_z_m=ground_z_m, profile=profile, dynamics=dynamics))
    return flights
