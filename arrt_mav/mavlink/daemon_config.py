"""The daemon's settings: :class:`DaemonConfig` and loading it from YAML plus the command line.

Every setting is checked when the config is built, so `arrt-mav serve` refuses a bad one at
start (exit 2, one line naming the setting) instead of failing each request later.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml


class DaemonConfigError(ValueError):
    """A bad daemon setting; the message names it and what to fix."""





@dataclass(frozen=True)
class DaemonConfig:
    """Everything `arrt-mav serve` needs. URLs in MAVSDK's form (udpin://127.0.0.1:14540, serial:///dev/ttyACM0:921600)."""

    autopilot_url: str
    gcs_url: str
    map_path: str
    system_id: int = 1  # the vehicle's system id (the daemon shares it, as component 191)
    autopilot: str = "auto"  # auto (from the heartbeat) | px4 | ardupilot
    # planning
    planner: str | None = None  # None: the map file's planner.algorithm
    population: int | None = None  # None: the map file's
    iterations: int | None = None
    stations: int | None = None
    planner_time_limit_s: float | None = None
    seed: int = 0
    plan_timeout_s: float = 60.0  # a leg that takes longer fails with INTERNAL_ERROR
    worker: str = "process"  # process | thread
    # mission items
    end_action: str = "land"  # land | loiter | rtl | none
    takeoff_alt_m: float = 5.0  # climb above the start when on the ground (lowered to fit, min 2.5)
    acceptance_radius_m: float = 1.0
    planning_margin_m: float = 0.1  # extra clearance while planning, so 1e-7 deg rounding cannot graze a box
    # the airframe (arrt_mav.airframe): every flown leg and corner cut keeps radius + uncertainty
    # beyond the map's clearance; tight corners get a smaller acceptance radius, down to the minimum
    vehicle_radius_m: float = 0.3  # half the span with propellers (a small quadcopter)
    position_uncertainty_m: float = 1.0  # GNSS + tracking error off the commanded line
    min_acceptance_radius_m: float = 0.2
    # home (arrt_mav.home_placement): landed, the GPS height may be this far from a map surface under
    # the vehicle; a home further than max_home_offset_m from the origin's altitude is refused
    home_alt_tolerance_m: float = 10.0
    max_home_offset_m: float = 1000.0
    # a mission being flown (PX4 AUTO.MISSION, ArduPilot AUTO) is replaced only when the request asks
    # (param2 = 1; "on_request"), "never", or "always" (also sparse missions, which carry no param2)
    replace_in_flight: str = "on_request"
    # upload
    upload_deadline_s: float = 30.0
    upload_attempts: int = 3
    max_items: int = 500
    # protocol
    progress_interval_s: float = 1.0
    link_timeout_s: float = 3.0  # no autopilot heartbeat this long = link down (a running upload fails)
    max_sparse_items: int = 64
    # operation
    state_dir: str | None = None  # where last-mission.json/.plan go ($STATE_DIRECTORY if unset)
    log_format: str = "json"  # json | text
    log_level: str = "info"

    def __post_init__(self) -> None:
        for name in ("autopilot_url", "gcs_url"):
            url = getattr(self, name)
            if not isinstance(url, str) or "://" not in url:
                raise DaemonConfigError(f"{name}: expected a MAVSDK connection URL like udpin://127.0.0.1:14540, got {url!r}")
        if self.autopilot_url == self.gcs_url:
            raise DaemonConfigError(f"gcs_url: must differ from autopilot_url ({self.gcs_url}); each link needs its own port")
        if not 1 <= self.system_id <= 255:
            raise DaemonConfigError(f"system_id: must be 1..255, got {self.system_id}")
        choices = {"autopilot": ("auto", "px4", "ardupilot"), "worker": ("process", "thread"),
                   "end_action": ("land", "loiter", "rtl", "none"), "log_format": ("json", "text"),
                   "log_level": ("debug", "info", "warning", "error")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise DaemonConfigError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("plan_timeout_s", "upload_deadline_s", "progress_interval_s", "link_timeout_s", "takeoff_alt_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise DaemonConfigError(f"{name}: must be a positive number, got {value!r}")
        if not (isinstance(self.planning_margin_m, (int, float)) and 0 <= self.planning_margin_m < 10):
            raise DaemonConfigError(f"planning_margin_m: must be within [0, 10) m, got {self.planning_margin_m!r}")
        for name, low, high in (("vehicle_radius_m", 0.0, 50.0), ("position_uncertainty_m", 0.0, 50.0),
                                ("min_acceptance_radius_m", 0.01, 100.0), ("home_alt_tolerance_m", 0.1, 1000.0),
                                ("max_home_offset_m", 1.0, 10000.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and low <= value <= high):
                raise DaemonConfigError(f"{name}: must be a number of metres within [{low:g}, {high:g}], got {value!r}")
        if self.min_acceptance_radius_m > self.acceptance_radius_m:
            raise DaemonConfigError(f"min_acceptance_radius_m: {self.min_acceptance_radius_m!r} exceeds "
                                    f"acceptance_radius_m {self.acceptance_radius_m!r}")
        if self.replace_in_flight not in ("on_request", "never", "always"):
            raise DaemonConfigError(f"replace_in_flight: expected one of on_request, never, always, "
                                    f"got {self.replace_in_flight!r}")
        for name in ("upload_attempts", "max_items", "max_sparse_items"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise DaemonConfigError(f"{name}: must be a whole number >= 1, got {getattr(self, name)!r}")


def load_daemon_config(path: str | os.PathLike | None, **overrides: Any) -> DaemonConfig:
    """DaemonConfig from a YAML file (keys = DaemonConfig fields; see systemd/arrt-mav.yaml),
    with `overrides` (e.g. the CLI's --autopilot/--gcs/--map) winning over the file; None values are ignored."""
    data: dict[str, Any] = {}
    if path is not None:
        p = Path(path)
        try:
            raw = yaml.safe_load(p.read_text()) or {}
        except OSError as exc:
            raise DaemonConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
        except yaml.YAMLError as exc:
            raise DaemonConfigError(f"{p}: malformed YAML: {str(exc).splitlines()[0]}") from None
        if not isinstance(raw, dict):
            raise DaemonConfigError(f"{p}: expected a mapping of settings")
        known = {f.name for f in fields(DaemonConfig)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise DaemonConfigError(f"{p}: unknown setting {unknown[0]!r}; known: {', '.join(sorted(known))}")
        data.update(raw)
        if "map_path" in data and not Path(str(data["map_path"])).is_absolute():
            data["map_path"] = str(p.parent / str(data["map_path"]))
    data.update({k: v for k, v in overrides.items() if v is not None})
    for name in ("autopilot_url", "gcs_url", "map_path"):
        if name not in data:
            raise DaemonConfigError(f"{name}: missing; give it in the config file or on the command line")
    try:
        return DaemonConfig(**data)
    except TypeError as exc:
        raise DaemonConfigError(str(exc)) from None


