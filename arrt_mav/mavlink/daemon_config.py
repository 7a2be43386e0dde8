"""The daemon's settings: :class:`DaemonConfig` and loading it from YAML plus the command line.

Every setting is checked when the config is built, so `arrt-mav serve` refuses a bad one at
start (exit 2, one line naming the setting) before it reports ready, instead of failing each
request later. Unknown keys in the YAML are refused with the closest known name.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arrt_mav import flight_defaults
from arrt_mav.autopilot_profile import AUTOPILOT_NAMES
from arrt_mav.safe_yaml import YamlInputError, load_yaml_file
from arrt_mav.world import LIMITS

if TYPE_CHECKING:
    from arrt_mav.world import Mission

#: Upper bounds of the planner settings: the same as for mission files and `plan` options.
MAX_POPULATION = LIMITS.population
MAX_ITERATIONS = LIMITS.iterations
MAX_STATIONS = LIMITS.stations
# Upper bounds of the other numeric settings (README "Limits"): a typo such as 1.0e9 is refused, not
# waited out; takeoff_alt_m is `plan --takeoff-alt`'s bound (the map's height is checked with the map).
NUMBER_MAXIMA = {"plan_timeout_s": 3600.0, "upload_deadline_s": 3600.0, "progress_interval_s": 60.0,
                 "link_timeout_s": 600.0, "takeoff_alt_m": LIMITS.takeoff_alt_m, "acceptance_radius_m": 100.0,
                 "replay_window_s": 3600.0}
COUNT_MAXIMA = {"upload_attempts": 100, "max_items": 65535, "max_sparse_items": 65535}  # 65535: MAVLink's uint16 count
# The planner's own deadline when none is configured, as a share of plan_timeout_s: it returns its
# best path at the deadline, and the rest is for the refine under way, the final check and the
# reply, so the worker is stopped only when something hangs.
PLANNER_BUDGET_FRACTION = 0.8


class DaemonConfigError(ValueError):
    """A bad daemon setting; the message names it and what to fix."""


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class DaemonConfig:
    """Everything `arrt-mav serve` needs. URLs in MAVSDK's form (udpin://127.0.0.1:14540, serial:///dev/ttyACM0:921600)."""

    autopilot_url: str
    gcs_url: str | None  # None: no GCS link; requests come over the autopilot link (a router serves the GCS)
    map_path: str
    system_id: int = 1  # the vehicle's system id (the daemon shares it, as component_id)
    component_id: int = 195  # MAV_COMP_ID_PATHPLANNER; 191 (MAV_COMP_ID_ONBOARD_COMPUTER) as the first release
    autopilot: str = "auto"  # auto (from the heartbeat) | px4 | ardupilot
    # UDP autopilot link: the only sender address frames are taken from ("HOST:PORT"); None = the
    # first address that sends the autopilot's heartbeat (arrt_mav.mavlink.autopilot_pin)
    autopilot_peer: str | None = None
    # GCS link security
    signing_key_path: str | None = None  # MAVLink 2 signing key file (64 hex characters); None = unsigned
    allowed_gcs_system_ids: tuple[int, ...] | None = None  # None = any system id but the vehicle's
    # planning
    planner: str | None = None  # None: the map file's planner.algorithm
    population: int | None = None  # None: the map file's
    iterations: int | None = None
    stations: int | None = None
    planner_time_limit_s: float | None = None  # None: PLANNER_BUDGET_FRACTION of plan_timeout_s (planner_budget_s)
    seed: int = 0  # mixed with each request's content: the same request gets the same route
    plan_timeout_s: float = 60.0  # a leg that takes longer fails with INTERNAL_ERROR
    worker: str = "process"  # process | thread
    # mission items
    end_action: str = "land"  # land | loiter | rtl | none
    # climb above the start when on the ground, <= the map's height (lowered under an obstacle, min 2.5);
    # None: 5 m, or the map's height on a lower map (resolved with the map at start-up)
    takeoff_alt_m: float | None = None
    acceptance_radius_m: float = flight_defaults.ACCEPTANCE_RADIUS_M
    planning_margin_m: float = flight_defaults.PLANNING_MARGIN_M  # so 1e-7 deg rounding cannot graze a box
    # the airframe (arrt_mav.airframe): every flown leg and corner cut keeps radius + uncertainty
    # beyond the map's clearance; tight corners get a smaller acceptance radius, down to the minimum
    vehicle_radius_m: float = flight_defaults.VEHICLE_RADIUS_M  # half the span with propellers
    position_uncertainty_m: float = flight_defaults.POSITION_UNCERTAINTY_M  # GNSS + tracking error off the line
    min_acceptance_radius_m: float = flight_defaults.MIN_ACCEPTANCE_RADIUS_M
    # home (arrt_mav.home_placement): landed, the GPS height may be this far from a map surface under
    # the vehicle; a home further than max_home_offset_m from the origin's altitude is refused
    home_alt_tolerance_m: float = 10.0
    max_home_offset_m: float = 1000.0
    # a mission being flown (PX4 AUTO.MISSION, ArduPilot AUTO) is replaced only when the request asks
    # (param2 = 1; "on_request"), "never", or "always" (also sparse missions, which carry no param2)
    replace_in_flight: str = "on_request"
    # a mission a GCS uploads to the autopilot (QGroundControl's "Upload") is read back, planned leg by
    # leg between its waypoints and replaced by the checked mission; one that cannot be made safe is
    # cleared and refused in a STATUSTEXT (docs/daemon.md, "QGroundControl")
    plan_uploaded_missions: bool = False
    # upload
    upload_deadline_s: float = 30.0
    upload_attempts: int = 5  # inside upload_deadline_s; a lossy link stalls whole MAVSDK transfers
    max_items: int = 500
    on_failure: str = "restore"  # after a failed upload or verify: restore the previous mission, or clear
    # protocol
    progress_interval_s: float = 1.0
    link_timeout_s: float = 3.0  # nothing from the autopilot this long = link down (a running upload fails)
    max_sparse_items: int = 64
    replay_window_s: float = 60.0  # a finished request sent again this soon gets its final replayed
    # operation
    state_dir: str | None = None  # where last-mission.json/.plan go ($STATE_DIRECTORY if unset)
    log_format: str = "json"  # json | text
    log_level: str = "info"


    @property
    def planner_budget_s(self) -> float:
        """The time_limit_s the planner gets per leg: planner_time_limit_s, else
        PLANNER_BUDGET_FRACTION of plan_timeout_s (always below plan_timeout_s)."""
        if self.planner_time_limit_s is not None:
            return float(self.planner_time_limit_s)
        return PLANNER_BUDGET_FRACTION * float(self.plan_timeout_s)
    def __post_init__(self) -> None:
        from arrt_mav.mavlink.links import LinkUrlError, parse_link_url

        for name in ("autopilot_url", "gcs_url"):
            url = getattr(self, name)
            if url is None and name == "gcs_url":
                continue
            try:
                parse_link_url(url)
            except LinkUrlError as exc:
                raise DaemonConfigError(f"{name}: {exc}") from None
        if self.autopilot_url == self.gcs_url:
            raise DaemonConfigError(f"gcs_url: must differ from autopilot_url ({self.gcs_url}); each link needs its own port")
        if self.autopilot_peer is not None:
            from arrt_mav.mavlink.autopilot_pin import PeerAddress, PeerAddressError

            try:
                PeerAddress.parse(self.autopilot_peer)
            except PeerAddressError as exc:
                raise DaemonConfigError(f"autopilot_peer: {exc}") from None
        if not isinstance(self.map_path, (str, os.PathLike)):
            raise DaemonConfigError(f"map_path: expected a file name, got {self.map_path!r}")
        if not (_is_int(self.system_id) and 1 <= self.system_id <= 255):
            raise DaemonConfigError(f"system_id: must be a whole number 1..255, got {self.system_id!r}")
        if not (_is_int(self.component_id) and 2 <= self.component_id <= 255):
            raise DaemonConfigError(f"component_id: must be a whole number 2..255 (195 MAV_COMP_ID_PATHPLANNER, or 191 "
                                    f"MAV_COMP_ID_ONBOARD_COMPUTER; 1 is the autopilot), got {self.component_id!r}")
        if not isinstance(self.plan_uploaded_missions, bool):
            raise DaemonConfigError(f"plan_uploaded_missions: expected true or false, got {self.plan_uploaded_missions!r}")
        choices = {"autopilot": ("auto", *AUTOPILOT_NAMES), "worker": ("process", "thread"),
                   "end_action": ("land", "loiter", "rtl", "none"), "log_format": ("json", "text"),
                   "on_failure": ("restore", "clear"), "replace_in_flight": ("on_request", "never", "always"),
                   "log_level": ("debug", "info", "warning", "error")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise DaemonConfigError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name, high in NUMBER_MAXIMA.items():
            value = getattr(self, name)
            if name == "takeoff_alt_m" and value is None:
                continue  # the default, resolved with the map (Mission.default_takeoff_alt_m)
            if not (_is_number(value) and 0 < value <= high):
                raise DaemonConfigError(f"{name}: must be a number within (0, {high:g}], got {value!r}")
        if not (_is_number(self.planning_margin_m) and 0 <= self.planning_margin_m < 10):
            raise DaemonConfigError(f"planning_margin_m: must be within [0, 10) m, got {self.planning_margin_m!r}")
        for name, low, high in (("vehicle_radius_m", 0.0, 50.0), ("position_uncertainty_m", 0.0, 50.0),
                                ("min_acceptance_radius_m", 0.01, 100.0), ("home_alt_tolerance_m", 0.1, 1000.0),
                                ("max_home_offset_m", 1.0, 10000.0)):
            value = getattr(self, name)
            if not (_is_number(value) and low <= value <= high):
                raise DaemonConfigError(f"{name}: must be a number of metres within [{low:g}, {high:g}], got {value!r}")
        if self.min_acceptance_radius_m > self.acceptance_radius_m:
            raise DaemonConfigError(f"min_acceptance_radius_m: {self.min_acceptance_radius_m!r} exceeds "
                                    f"acceptance_radius_m {self.acceptance_radius_m!r}")
        for name, high in COUNT_MAXIMA.items():
            if not (_is_int(getattr(self, name)) and 1 <= getattr(self, name) <= high):
                raise DaemonConfigError(f"{name}: must be a whole number 1..{high}, got {getattr(self, name)!r}")
        for name, low, high in (("population", 4, MAX_POPULATION), ("iterations", 1, MAX_ITERATIONS),
                                ("stations", 1, MAX_STATIONS)):
            value = getattr(self, name)
            if value is not None and not (_is_int(value) and low <= value <= high):
                raise DaemonConfigError(f"{name}: must be a whole number {low}..{high} (or null for the map file's), "
                                        f"got {value!r}")
        if self.planner_time_limit_s is not None and not (_is_number(self.planner_time_limit_s)
                                                          and self.planner_time_limit_s > 0):
            raise DaemonConfigError(f"planner_time_limit_s: must be a positive number or null, got {self.planner_time_limit_s!r}")
        if self.planner_time_limit_s is not None and self.planner_time_limit_s >= self.plan_timeout_s:
            raise DaemonConfigError(f"planner_time_limit_s: must be below plan_timeout_s ({self.plan_timeout_s:g}), "
                                    f"got {self.planner_time_limit_s:g} (the planner must stop before its worker is stopped)")
        if not (_is_int(self.seed) and 0 <= self.seed < 2**63):
            raise DaemonConfigError(f"seed: must be a whole number >= 0, got {self.seed!r}")
        if self.planner is not None and not isinstance(self.planner, str):
            raise DaemonConfigError(f"planner: expected a planner name, got {self.planner!r}")
        if self.state_dir is not None and not isinstance(self.state_dir, str):
            raise DaemonConfigError(f"state_dir: expected a directory name, got {self.state_dir!r}")
        ids = self.allowed_gcs_system_ids
        if ids is not None:
            if not (isinstance(ids, tuple) and ids and all(_is_int(i) and 1 <= i <= 255 for i in ids)):
                raise DaemonConfigError(f"allowed_gcs_system_ids: expected system ids 1..255, got {ids!r}")
            if self.system_id in ids:
                raise DaemonConfigError(f"allowed_gcs_system_ids: {self.system_id} is the vehicle's own system id; "
                                        f"a GCS needs another (e.g. 255)")
        if self.signing_key_path is not None:
            from arrt_mav.mavlink.signing import SigningKeyError, load_key

            if not isinstance(self.signing_key_path, str):
                raise DaemonConfigError(f"signing_key_path: expected a file name, got {self.signing_key_path!r}")
            if self.gcs_url is None:
                raise DaemonConfigError("signing_key_path: signing is for the GCS link; set gcs_url too")
            try:
                load_key(self.signing_key_path)
            except SigningKeyError as exc:
                raise DaemonConfigError(f"signing_key_path: {exc}") from None


def parse_system_ids(value: Any) -> tuple[int, ...] | None:
    """'255,254' / [255, 254] / 255 -> (255, 254); None stays None. DaemonConfigError on anything else."""
    if value is None:
        return None
    items: list[Any]
    if isinstance(value, str):
        items = [v.strip() for v in value.split(",") if v.strip()]
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        items = [value]
    out = []
    for item in items:
        try:
            number = int(item) if not isinstance(item, (bool, float)) else None
        except (TypeError, ValueError):
            number = None
        if number is None:
            raise DaemonConfigError(f"allowed_gcs_system_ids: {item!r} is not a system id (1..255)")
        out.append(number)
    return tuple(out)


def load_daemon_config(path: str | os.PathLike | None, **overrides: Any) -> DaemonConfig:
    """DaemonConfig from a YAML file (keys = DaemonConfig fields; see systemd/arrt-mav.yaml),
    with `overrides` (e.g. the CLI's --autopilot/--gcs/--map) winning over the file; None values are ignored."""
    data: dict[str, Any] = {}
    file_keys: set[str] = set()
    known = [f.name for f in fields(DaemonConfig)]
    if path is not None:
        p = Path(path)
        try:
            raw = load_yaml_file(p)
        except YamlInputError as exc:
            raise DaemonConfigError(str(exc)) from None
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise DaemonConfigError(f"{p}: expected a mapping of settings, got {type(raw).__name__}")
        for key in raw:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(known)}"
                raise DaemonConfigError(f"{p}: unknown setting {str(key)[:60]!r}{hint}")
        data.update(raw)
        file_keys = set(raw)
        for name in ("map_path", "signing_key_path"):
            if isinstance(data.get(name), str) and not Path(data[name]).is_absolute():
                data[name] = str(p.parent / data[name])
    data.update({k: v for k, v in overrides.items() if v is not None})
    for name in ("autopilot_url", "map_path"):
        if name not in data:
            raise DaemonConfigError(f"{name}: missing; give it in the config file or on the command line")
    if isinstance(data.get("map_path"), str):  # a shipped map's name (`arrt-mav maps`) works as for `plan`
        from arrt_mav.resources import mission_path

        data["map_path"] = str(mission_path(Path(data["map_path"])))
    data.setdefault("gcs_url", None)
    if "allowed_gcs_system_ids" in data:
        data["allowed_gcs_system_ids"] = parse_system_ids(data["allowed_gcs_system_ids"])
    try:
        return DaemonConfig(**data)
    except TypeError as exc:
        raise DaemonConfigError(str(exc)) from None
    except DaemonConfigError as exc:  # one short line; a setting from the file names the file too
        message = str(exc) if len(str(exc)) <= 300 else str(exc)[:297] + "..."
        setting = message.split(":", 1)[0]
        if path is not None and setting in file_keys and overrides.get(setting) is None:
            message = f"{path}: {message}"
        raise DaemonConfigError(message) from None


# The `arrt-mav serve` options live here, not in daemon.py, so a bad setting is refused after reading
# the config alone, before the daemon's imports (pymavlink, numba, the planners: about 1.5 s).


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `arrt-mav serve` arguments (for cli.py)."""
    parser.add_argument("--autopilot", metavar="URL", help="autopilot link, MAVSDK form, e.g. udpin://127.0.0.1:14540")
    parser.add_argument("--gcs", metavar="URL", help="GCS link, MAVSDK form, e.g. udpin://127.0.0.1:14550; without "
                        "it requests are taken on the autopilot link (a router such as mavlink-router serves the GCS)")
    parser.add_argument("--map", metavar="MISSION.yaml", help="mission/map file whose world and origin are used "
                        "(config map_path; required in one of the two)")
    parser.add_argument("--config", metavar="FILE", help="daemon settings YAML; `arrt-mav systemd-unit --config` "
                        "prints an example with every setting and its default")
    parser.add_argument("--planner", metavar="NAME", help="planner name (default: the map file's planner.algorithm)")
    parser.add_argument("--system-id", type=int, metavar="N", help="the vehicle's MAVLink system id, 1..255 (default 1)")
    parser.add_argument("--component-id", type=int, metavar="N", help="the daemon's MAVLink component id (default 195, "
                        "MAV_COMP_ID_PATHPLANNER; 191 as the first release)")
    parser.add_argument("--log-format", choices=("json", "text"), help="log line format (default json)")
    parser.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key for the GCS link: 64 hex "
                        "characters on one line, file mode 0600 (default: unsigned)")
    parser.add_argument("--allow-gcs", metavar="SYSID[,SYSID...]", help="serve requests only from these GCS system "
                        "ids (default: any but the vehicle's own)")


def config_from_args(args: argparse.Namespace) -> DaemonConfig:
    return load_daemon_config(args.config, autopilot_url=args.autopilot, gcs_url=args.gcs, map_path=args.map,
                              planner=args.planner, system_id=args.system_id,
                              component_id=getattr(args, "component_id", None), log_format=args.log_format,
                              signing_key_path=args.signing_key, allowed_gcs_system_ids=args.allow_gcs)


def check_before_start(config: DaemonConfig) -> "Mission":
    """The map, read; raises DaemonConfigError for what must stop the daemon before any start-up:
    a bad map, a takeoff_alt_m above it, a missing serial device, a state folder that cannot be one."""
    from arrt_mav.mavlink.links import parse_link_url
    from arrt_mav.output_paths import OutputPathError, check_output_dir
    from arrt_mav.world import MissionError, load_mission

    try:
        mission = load_mission(config.map_path)
    except MissionError as exc:
        raise DaemonConfigError(str(exc)) from None
    # as `plan --takeoff-alt`: a climb set above the map is refused, not clamped (None: the map's default)
    if config.takeoff_alt_m is not None and (problem := mission.takeoff_alt_problem(config.takeoff_alt_m)):
        raise DaemonConfigError(f"takeoff_alt_m: {problem}")
    for name, url in (("autopilot", config.autopilot_url), ("gcs", config.gcs_url)):
        spec = parse_link_url(url) if url else None
        if spec is not None and spec.scheme == "serial" and not os.path.exists(spec.path):
            raise DaemonConfigError(f"cannot open the {name} link {url}: {spec.path} does not exist")
    state_dir = config.state_dir or os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    if state_dir:  # where last-mission.json/.plan go: checked before READY, not at the first request
        try:
            check_output_dir(Path(state_dir), "state_dir")
        except OutputPathError as exc:
            raise DaemonConfigError(str(exc)) from None
    return mission
