"""`arrt-mav` command line: parses arguments and calls the rest.

Exit codes: 0 done; 2 bad input (one line on stderr, no traceback); 3 no path found.
"""

from __future__ import annotations

import argparse
import difflib
import json
import sys
from pathlib import Path

from arrt_mav.output_paths import writing

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_PATH = 3


EXIT_CODES_HELP = "exit codes: 0 done; 2 bad input (one line on stderr, no traceback); 3 no path / no room to fly"


class BadInput(Exception):
    """A user error: printed as one line, exit code 2."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = _non_negative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


# ---------------------------------------------------------------------------- plan


def _bounded_int(name: str, minimum: int, maximum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be within [{minimum}, {maximum}], got {value}")
        return value

    parse.__name__ = name  # argparse names the type in its messages
    return parse


def _bounded_float(low: float, high: float, low_open: bool = False):
    """A number of metres within [low, high] ((low, high] when low_open); exit 2 outside, never a clamp."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text[:40]!r}") from None
        if not (low < value if low_open else low <= value) or not value <= high:
            raise argparse.ArgumentTypeError(f"must be within {'(' if low_open else '['}{low:g}, {high:g}], got {text}")
        return value

    parse.__name__ = "metres"
    return parse


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (numpy seeds are non-negative), got {value}")
    return value


def _plan_epilog() -> str:
    from arrt_mav.planners import registry

    return ("planners (--algorithm): " + ", ".join(registry.available()) + "\n\n"
            "exit codes: 0 every vehicle planned; 2 bad input (one line on stderr naming the file and field);\n"
            "3 a vehicle has no path, or no room to take off, fly or land (the reason on stderr and in --json)")


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose epilog may be a function, called only when help is printed
    (the planner list imports every planner)."""

    def format_help(self) -> str:
        if callable(self.epilog):
            self.epilog = self.epilog()
        return super().format_help()

    def error(self, message: str):  # type: ignore[override]
        """Bad arguments: one line on stderr and exit 2, like every other bad input."""
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _add_plan(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.world import LIMITS

    p = sub.add_parser(
        "plan", help="plan a mission offline", epilog=_plan_epilog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Plan every vehicle of a mission file (or a shipped map's name, see `arrt-mav maps`): takeoff "
        "above a start on the ground, the route from there to the goal, the landing; every leg is checked. "
        "Options left out take the mission file's planner settings, then the defaults shown.")
    p.add_argument("mission", type=Path, help="mission YAML file, or the name of a shipped map")
    p.add_argument("--algorithm", metavar="NAME", help="planner name, listed below (default: the mission's, else adapted-rrt-exgwo)")
    p.add_argument("--population", type=_bounded_int("population", 4, LIMITS.population), metavar="N",
                   help=f"search agents, 4..{LIMITS.population} (default: the mission's, else 25)")
    p.add_argument("--iterations", type=_bounded_int("iterations", 1, LIMITS.iterations), metavar="N",
                   help=f"iterations, 1..{LIMITS.iterations} (default: the mission's, else 40)")
    p.add_argument("--stations", type=_bounded_int("stations", 1, LIMITS.stations), metavar="N",
                   help=f"intermediate stations per path, 1..{LIMITS.stations} (default: the mission's, else 5)")
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help="random seed, >= 0 (default 0)")
    p.add_argument("--clearance", type=_bounded_float(0.0, LIMITS.clearance_m), metavar="M",
                   help=f"vehicle clearance in metres, 0..{LIMITS.clearance_m:g} (default: the mission's "
                        "planner.clearance_m, else 0)")
    p.add_argument("--paper", action="store_true", help="the paper's method alone, no post-optimisation")
    p.add_argument("--vehicle", action="append", metavar="ID", help="plan only this vehicle (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plan-out", type=Path, metavar="FILE.plan",
                   help="write a QGroundControl .plan (FILE-<id>.plan for each of several vehicles)")
    p.add_argument("--png", type=Path, metavar="FILE.png",
                   help="write a 3D view and convergence plot (.png is appended when missing)")
    p.add_argument("--plan-in", type=Path, metavar="DRAWN.plan",
                   help="a mission drawn in QGroundControl: plan the legs between its positional items from the "
                        "vehicle's start (its goal in the mission file is not used), keep every other item in "
                        "order; write the result with --plan-out")
    from arrt_mav import flight_defaults as fd
    from arrt_mav.autopilot_profile import AUTOPILOT_NAMES, VehicleKind

    p.add_argument("--firmware", choices=AUTOPILOT_NAMES,
                   help="the autopilot the mission is built for: its corner handling (a tight corner gets a smaller "
                        "radius on px4, a stop on ardupilot), takeoff rules and the .plan's firmwareType (12 or 3; QGC "
                        "adds ArduPilot's home item itself when it uploads) (default px4; with --plan-in, the drawn "
                        "plan's firmwareType in the file)")
    p.add_argument("--vehicle-type", choices=[k.value for k in VehicleKind],
                   help="the vehicle (default multirotor; with --plan-in, the drawn plan's vehicleType in the file): a "
                        "rover drives on the ground (planned in 2D, items at ground level, no takeoff or landing); a "
                        "fixed-wing takes off along a 10 deg climb-out and lands along a 5 deg glide slope, or is "
                        "refused with the reason")
    p.add_argument("--vehicle-radius", type=_bounded_float(0.0, 50.0), default=fd.VEHICLE_RADIUS_M, metavar="M",
                   help="half the vehicle's span with propellers, 0..50 m: every flown leg and corner cut keeps it "
                        f"beyond the clearance (default {fd.VEHICLE_RADIUS_M:g}, as the daemon)")
    p.add_argument("--position-uncertainty", type=_bounded_float(0.0, 50.0), default=fd.POSITION_UNCERTAINTY_M,
                   metavar="M", help="how far off the commanded line the vehicle may fly (GNSS + tracking), 0..50 m "
                                     f"(default {fd.POSITION_UNCERTAINTY_M:g}, as the daemon)")
    p.add_argument("--acceptance-radius", type=_bounded_float(0.0, 100.0), default=fd.ACCEPTANCE_RADIUS_M,
                   metavar="M", help="NAV_WAYPOINT acceptance radius: the corner cut checked at every bend (a tight "
                                     f"corner gets down to {fd.MIN_ACCEPTANCE_RADIUS_M:g} m) (default "
                                     f"{fd.ACCEPTANCE_RADIUS_M:g}, as the daemon; ArduPilot cuts at least 2 m)")
    p.add_argument("--fence", action="store_true",
                   help="add the map bounds as a QGC inclusion geofence to the .plan (the map's obstacles that "
                        "span its whole height are always in its geoFence, as exclusion zones)")
    p.add_argument("--takeoff-alt", type=_bounded_float(0.0, LIMITS.takeoff_alt_m, low_open=True), default=None,
                   metavar="M", help="climb above a start on the ground when that is free, else the 2.5 m minimum; "
                   f"at most {LIMITS.takeoff_alt_m:g} and no more than the map's height (default 5, or the map's "
                   "height on a lower map)")
    p.add_argument("--airborne", action="store_true",
                   help="the vehicle is already in the air at the start: no takeoff, plan from the start itself")
    p.add_argument("--margin", type=_bounded_float(0.0, 10.0), default=0.1, metavar="M",
                   help="extra clearance while planning, so the .plan's 1e-7 deg rounding cannot graze a box; "
                        "the checks use the mission's clearance; 0..10 (default 0.1)")
    p.add_argument("--end", choices=["land", "loiter", "rtl", "none"],
                   help="after the goal: land below it (checked), loiter, return to launch (the autopilot's "
                        "own path, not checked) or nothing (default land; none for a rover)")
    from arrt_mav.fleet.options import add_fleet_options

    add_fleet_options(p)  # --independent, --strategic, --intents-out (docs/fleet.md)
    p.set_defaults(run=_run_plan)


def _mission_path(path: Path) -> Path:
    from arrt_mav.resources import mission_path

    return mission_path(path)


def _run_plan(args: argparse.Namespace) -> int:
    from arrt_mav.world import load_mission

    # the input and the outputs are checked before the planners are even imported
    _check_plan_outputs(args)
    mission = load_mission(_mission_path(args.mission))
    _check_vehicle_plan_files(args, mission)
    if args.takeoff_alt is None:  # the default fits every map; only a height the user asked for is refused
        args.takeoff_alt = mission.default_takeoff_alt_m()
    problem = mission.takeoff_alt_problem(args.takeoff_alt)
    if problem:
        raise BadInput(f"--takeoff-alt: {problem}")

    from rich.console import Console

    from arrt_mav.planners import registry
    from arrt_mav.planners.base import PlannerSettings
    from arrt_mav.planning import with_clearance
    from arrt_mav.report import plan_json, print_plan_table

    if args.clearance is not None:
        mission = with_clearance(mission, args.clearance)
    algorithm = args.algorithm or mission.planner.algorithm
    if algorithm not in registry.available():
        where = "--algorithm" if args.algorithm else f"{mission.source}: planner.algorithm"
        close = difflib.get_close_matches(algorithm, registry.available(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise BadInput(f"{where}: unknown {algorithm!r}{hint}; choose one of: {', '.join(registry.available())}")
    known_ids = [v.id for v in mission.vehicles]
    for vid in args.vehicle or []:
        if vid not in known_ids:
            raise BadInput(f"--vehicle: no vehicle {vid!r} in {args.mission}; it has: {', '.join(known_ids)}")
    settings = PlannerSettings(
        population=args.population or mission.planner.population,
        iterations=args.iterations or mission.planner.iterations,
        stations=args.stations or mission.planner.stations,
        refine=not args.paper,
    )
    flight = _flight_options(args)
    written: list[Path] = []
    fleet = None  # the vehicles flown together (arrt_mav.fleet.plan_command)
    if args.plan_in:
        plans, written = _plan_drawn(args, mission, algorithm, settings, flight)
    else:
        from arrt_mav.fleet.plan_command import check_intents_options, plan_vehicles, run_fleet

        check_intents_options(args)  # before planning: a missing option is said at once
        plans = plan_vehicles(args, mission, algorithm, settings, flight)  # here, or on a Dask cluster
        fleet = run_fleet(args, mission, algorithm, settings, flight, plans)
        plans = fleet.fleet.plans if fleet.fleet else plans
    if args.plan_out and not args.plan_in and not fleet.conflict:
        from arrt_mav.fleet.plan_command import fleet_items, vehicle_speed_mps
        from arrt_mav.plan_export import export_plans

        # before printing: a .plan whose rounded items leave no room marks its vehicle as failed
        with writing("--plan-out", args.plan_out):
            plans, written = export_plans(args.plan_out, mission, plans, _plan_style(args),
                                          lambda vid, items: fleet_items(fleet, vid, items, mission),
                                          lambda vid: vehicle_speed_mps(fleet, vid))
    if args.json:
        from arrt_mav.fleet.plan_command import extend_json

        document = plan_json(mission.name, algorithm, plans)
        print(json.dumps(extend_json(document, fleet) if fleet else document))
    else:
        from arrt_mav.fleet.plan_command import summary_lines

        print_plan_table(Console(), mission.name, algorithm, plans)
        for line in summary_lines(fleet) if fleet else []:
            print(line)
    for plan in plans:
        if not plan.ok:
            print(f"arrt-mav plan: {plan.vehicle.id}: {plan.reason}", file=sys.stderr)
        for note in plan.compiled.notes if plan.compiled is not None else ():
            print(f"arrt-mav plan: {plan.vehicle.id}: {note}", file=sys.stderr)
    if fleet:
        from arrt_mav.fleet.plan_command import standing_lines

        for line in standing_lines(fleet, plans):
            print(f"arrt-mav plan: {line}", file=sys.stderr)
    if fleet and fleet.conflict:
        print(f"arrt-mav plan: {fleet.conflict}", file=sys.stderr)
    if fleet and args.intents_out:
        from arrt_mav.fleet.plan_command import write_intents

        with writing("--intents-out", args.intents_out):
            lines = write_intents(args.intents_out, fleet, mission, args)
        for line in lines:
            print(line, file=sys.stderr)
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    if args.png:
        from arrt_mav.planners.base import no_path
        from arrt_mav.plots import save_plan_figure

        routes = {plan.vehicle.id: plan.flown.points_m for plan in plans if plan.ok}
        results = {plan.vehicle.id: plan.result if plan.ok else no_path(plan.result.time_s, plan.result.convergence)
                   for plan in plans}
        starts = {plan.vehicle.id: plan.vehicle.start_m for plan in plans}
        goals = {plan.vehicle.id: plan.vehicle.goal_m for plan in plans}
        from arrt_mav.fleet.plan_command import figure_panel

        with writing("--png", args.png):
            # a curve one longer than the iterations ends with the post-optimised cost (planners/adapted_rrt.py)
            post = {plan.vehicle.id: settings.refine and len(plan.result.convergence) == settings.iterations + 1
                    for plan in plans}
            png = save_plan_figure(args.png, mission.world, results, f"{mission.name} — {algorithm}", starts, goals,
                                   routes, figure_panel(fleet) if fleet else None, post)
        print(f"wrote {png}", file=sys.stderr)
    if fleet and fleet.conflict:
        return EXIT_NO_PATH
    return EXIT_OK if all(plan.ok for plan in plans) else EXIT_NO_PATH


def _check_plan_outputs(args: argparse.Namespace) -> None:
    """Every output of `plan` checked before anything is read or planned (arrt_mav.output_paths)."""
    from arrt_mav.output_paths import check_output_file

    if args.plan_out:
        check_output_file(args.plan_out, "--plan-out")
    if args.png:
        from arrt_mav.plots import png_path  # matplotlib (~1 s) only when a picture is asked for

        args.png = check_output_file(png_path(args.png), "--png")
    if args.intents_out:
        check_output_file(args.intents_out, "--intents-out")


def _check_vehicle_plan_files(args: argparse.Namespace, mission) -> None:
    """`--plan-out FILE` with several vehicles writes FILE-<id>.plan for each: every one checked before planning."""
    from arrt_mav.output_paths import check_output_file, plan_file_path

    if not args.plan_out or args.plan_in:
        return
    chosen = [v.id for v in mission.vehicles if not args.vehicle or v.id in args.vehicle]
    for vehicle_id in chosen:
        check_output_file(plan_file_path(args.plan_out, vehicle_id, len(chosen)), "--plan-out")


def _plan_drawn(args: argparse.Namespace, mission, algorithm: str, settings, flight) -> tuple[list, list[Path]]:
    """--plan-in: the legs of a mission drawn in QGroundControl, for one vehicle; --plan-out gets the result."""
    from arrt_mav.mission import write_plan
    from arrt_mav.plan_export import restyle_drawn
    from arrt_mav.planning import plan_drawn_mission
    from arrt_mav.qgc_plan import read_drawn_plan

    chosen = args.vehicle or ([mission.vehicles[0].id] if len(mission.vehicles) == 1 else [])
    if len(chosen) != 1:
        raise BadInput(f"--plan-in: the mission has {len(mission.vehicles)} vehicles; name the one that flies it "
                       "with one --vehicle")
    vehicle = next(v for v in mission.vehicles if v.id == chosen[0])
    drawn = read_drawn_plan(args.plan_in)
    plan, planned = plan_drawn_mission(mission, vehicle, drawn, algorithm, settings, args.seed, flight)
    written = []
    if planned is not None and args.plan_out:
        with writing("--plan-out", args.plan_out):
            write_plan(args.plan_out, restyle_drawn(planned.document, mission, _plan_style(args)))
        written.append(args.plan_out)
    return [plan], written


def _flight_options(args: argparse.Namespace):
    """How the vehicle flies, from plan's options (the daemon's defaults where none is given)."""
    from arrt_mav import flight_defaults as fd
    from arrt_mav.airframe import Airframe
    from arrt_mav.autopilot_profile import VehicleKind, profile_for
    from arrt_mav.compiler import FlightOptions
    from arrt_mav.mission import EndAction

    vehicle = VehicleKind(args.vehicle_type or "multirotor")
    try:
        return FlightOptions(takeoff=False if args.airborne or vehicle.on_ground else None,
                             takeoff_alt_m=args.takeoff_alt,
                             end_action=EndAction(args.end or ("none" if vehicle.on_ground else "land")),
                             planning_margin_m=args.margin, airframe=Airframe(args.vehicle_radius, args.position_uncertainty),
                             acceptance_radius_m=args.acceptance_radius,
                             min_acceptance_radius_m=min(args.acceptance_radius, fd.MIN_ACCEPTANCE_RADIUS_M),
                             autopilot=profile_for(args.firmware), vehicle=vehicle)
    except ValueError as exc:
        raise BadInput(f"plan: {exc}") from None


def _plan_style(args: argparse.Namespace):
    from arrt_mav.plan_export import PlanFileStyle

    return PlanFileStyle(firmware=args.firmware, vehicle_type=args.vehicle_type, fence=args.fence)


# ---------------------------------------------------------------------------- show


def _add_show(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="summarise a mission YAML or a .plan file",
                       description="Print a mission file's origin, bounds, boxes, planner settings and vehicles, or a "
                       "QGroundControl .plan's items (command, frame, position) as this tool reads them; nothing is "
                       "planned or written.", epilog="exit codes: 0 shown; 2 bad input (one line on stderr naming the "
                       "file and field, or every item of a .plan this tool cannot read)")
    p.add_argument("file", type=Path, help="mission .yaml (or a shipped map's name, see `arrt-mav maps`), or a "
                   "QGroundControl .plan (or older .mission) in any item layout QGC writes or loads")
    p.set_defaults(run=_run_show)


def _run_show(args: argparse.Namespace) -> int:
    if args.file.suffix in (".plan", ".mission"):
        from arrt_mav.qgc_plan import read_drawn_plan

        drawn = read_drawn_plan(args.file)
        home = drawn.home
        print(f"{args.file}: {len(drawn.items)} items, firmwareType {drawn.firmware_type}, vehicleType "
              f"{drawn.vehicle_type}, planned home {home.lat_deg:.7f}, {home.lon_deg:.7f}, {home.alt_amsl_m:.1f} m AMSL")
        for item in drawn.items:
            print(item.describe())
        inclusion = sum(zone.inclusion for zone in drawn.fence)
        zones = f"{len(drawn.fence)} zone{'s' if len(drawn.fence) != 1 else ''}"
        print(f"geoFence: {zones} ({len(drawn.fence) - inclusion} exclusion, {inclusion} inclusion), each held at "
              "every height" if drawn.fence else "geoFence: none")
        for zone in drawn.fence:
            print(f"  {zone.describe()}")
        return EXIT_OK
    from arrt_mav.world import load_mission

    mission = load_mission(_mission_path(args.file))  # a bad file is refused before the report's imports (numba)
    from arrt_mav.report import mission_summary_lines

    for line in mission_summary_lines(mission):
        print(line)
    return EXIT_OK


# ---------------------------------------------------------------------------- import


def _comma_numbers(count: tuple[int, ...], what: str):
    """A comma-separated list of `count` finite numbers (e.g. LAT,LON,ALT)."""
    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        if len(parts) not in count:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text[:60]!r}")
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} (numbers), got {text[:60]!r}") from None
        if not all(abs(v) < float("inf") for v in values):
            raise argparse.ArgumentTypeError(f"expected finite numbers, got {text[:60]!r}")
        return values

    parse.__name__ = what
    return parse


def _add_import(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.importers import FORMATS

    p = sub.add_parser(
        "import", help=SUMMARIES["import"], formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Read buildings and fences and write a map file whose obstacles are vertical prisms (map "
        "frame: metres east, north, up from the origin), for `plan`, `show` and `serve`.\n"
        "  OpenStreetMap: building and building:part ways and multipolygons; heights from height / min_height,\n"
        "    else building:levels x --level-height, else the default; parts replace their outline.\n"
        "  GeoJSON: Polygon / MultiPolygon features, heights from the same property names.\n"
        "  QGroundControl .plan geoFence: exclusion polygons and circles become obstacles at every height; an\n"
        "    inclusion polygon or circle becomes the boundary (the rest of the bounds is an obstacle).\n"
        "  KML: Polygon placemarks (extruded altitude or a height in ExtendedData).\n"
        "It prints what it read, which heights were defaulted (also marked in the map file) and what it skipped "
        "and why.",
        epilog="formats: " + FORMATS + "\nexit codes: 0 written; 2 bad input (one line on stderr naming the file and "
        "field, or the option)\nOpenStreetMap data is (c) OpenStreetMap contributors, under the ODbL.")
    p.add_argument("sources", nargs="+", type=Path, metavar="SOURCE", help="files to read, in any of the formats below")
    p.add_argument("--out", type=Path, required=True, metavar="MAP.yaml",
                   help="the map file to write (replaced if it exists; its folder must exist)")
    p.add_argument("--name", metavar="NAME", help="the map's name (default: the --out file's name without .yaml)")
    p.add_argument("--origin", type=_comma_numbers((2, 3), "LAT,LON[,ALT]"), metavar="LAT,LON,ALT",
                   help="the map's (0, 0, 0): degrees and metres AMSL (default: the data's south-west corner at 0 m)")
    p.add_argument("--bounds", type=_comma_numbers((6,), "XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX"),
                   metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
                   help="map bounds in metres from the origin (default: the data's extent plus --margin, from 0 to "
                        "the tallest obstacle plus --margin, or 120 m with no heights); obstacles outside are skipped")
    p.add_argument("--margin", type=_bounded_float(0.0, 1000.0), default=20.0, metavar="M",
                   help="room around the data in the default bounds, 0..1000 m (default 20)")
    heights = p.add_mutually_exclusive_group()
    heights.add_argument("--default-height", type=_bounded_float(0.0, 1000.0, low_open=True), metavar="M",
                         help="height of a building with no height or levels, (0, 1000] m (default 10)")
    heights.add_argument("--default-levels", type=_bounded_float(0.0, 250.0, low_open=True), metavar="N",
                         help="or: levels of such a building, times --level-height")
    p.add_argument("--level-height", type=_bounded_float(0.0, 20.0, low_open=True), default=3.0, metavar="M",
                   help="metres per building level, (0, 20] (default 3)")
    p.set_defaults(run=_run_import)


def _run_import(args: argparse.Namespace) -> int:
    from arrt_mav.output_paths import check_output_file, write_atomically
    from arrt_mav.world import LIMITS, Origin

    out = check_output_file(args.out, "--out")
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise BadInput(f"--out: {out}: give a .yaml file name (the map is a mission YAML file)")
    for source in args.sources:
        if source.exists() and out.exists() and source.resolve() == out.resolve():
            raise BadInput(f"--out: {out} is also a SOURCE; write the map to another file")
    origin = None
    if args.origin:
        lat, lon, alt = (*args.origin, 0.0)[:3]
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and abs(alt) <= LIMITS.coordinate_m):
            raise BadInput(f"--origin: {args.origin}: latitude within -90..90, longitude within -180..180, altitude "
                           f"within ±{LIMITS.coordinate_m:g} m")
        origin = Origin(lat, lon, alt)
    bounds = None
    if args.bounds:
        lo, hi = args.bounds[:3], args.bounds[3:]
        if not all(a < b for a, b in zip(lo, hi)) or max(map(abs, args.bounds)) > LIMITS.coordinate_m:
            raise BadInput(f"--bounds: each minimum below its maximum and within ±{LIMITS.coordinate_m:g} m, got "
                           f"{','.join(f'{v:g}' for v in args.bounds)}")
        bounds = (lo, hi)
    name = args.name if args.name is not None else out.stem
    if not name.strip() or len(name) > LIMITS.name_chars:
        raise BadInput(f"--name: expected a name of 1..{LIMITS.name_chars} characters, got {len(name)}")

    from arrt_mav.importers.heights import HeightRule
    from arrt_mav.importers.map_builder import MapOptions
    from arrt_mav.importers.pipeline import import_map

    rule = (HeightRule.from_levels(args.default_levels, args.level_height) if args.default_levels
            else HeightRule(args.level_height, args.default_height or 10.0))
    report = import_map(args.sources, MapOptions(name, origin, bounds, args.margin), rule)
    with writing("--out", out):
        write_atomically([(out, lambda temporary: temporary.write_text(report.text, encoding="utf-8"))])
    for line in report.lines:
        print(line)
    print(f"wrote {out}", file=sys.stderr)
    return EXIT_OK


# ---------------------------------------------------------------------------- mock-vehicle


def _probability(text: str) -> float:
    value = _non_negative_float(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"must be within [0, 1], got {text}")
    return value


def _add_mock_vehicle(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.autopilot_profile import AUTOPILOT_NAMES, PX4

    p = sub.add_parser("mock-vehicle", help="run the SITL-free mock autopilot on loopback",
                       description="A mock PX4/ArduPilot autopilot for tests and demos: heartbeats, telemetry, the "
                       "mission protocol and a simple flight model, on one UDP link; runs until Ctrl-C or SIGTERM.",
                       epilog="exit codes: 0 stopped cleanly; 1 the link cannot be opened or the vehicle failed; "
                       "2 bad input (one line on stderr)")
    p.add_argument("--connect", default="udpout://127.0.0.1:14540", metavar="URL",
                   help="udpout://127.0.0.1:PORT (send to a listener, e.g. the daemon's --autopilot udpin) or "
                   "udpin://127.0.0.1:PORT (listen) (default udpout://127.0.0.1:14540)")
    p.add_argument("--autopilot", choices=AUTOPILOT_NAMES, default=PX4.name,
                   help="which firmware to mimic: heartbeat, modes, mission storage (default px4)")
    p.add_argument("--home", metavar="LAT,LON,ALT", help="home position, degrees and m AMSL (default PX4 SITL's, "
                   "47.3977419,8.5455938,488)")
    p.add_argument("--sysid", type=_bounded_int("sysid", 1, 255), default=1, metavar="N",
                   help="the vehicle's MAVLink system id, 1..255 (default 1)")
    p.add_argument("--drop-in", type=_probability, default=0.0, metavar="P",
                   help="drop received packets with probability P, 0..1 (default 0)")
    p.add_argument("--drop-out", type=_probability, default=0.0, metavar="P",
                   help="drop sent packets with probability P, 0..1 (default 0)")
    p.add_argument("--capacity", type=_positive_int, default=1000, metavar="N",
                   help="most mission items the vehicle stores; a longer upload is refused with "
                   "MAV_MISSION_NO_SPACE (default 1000)")
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help="seed of the packet drops, >= 0 (default 0)")
    p.add_argument("--storage", choices=["firmware", "echo"], default="firmware",
                   help="store and report missions as the --autopilot firmware does, or echo every field "
                   "(default firmware)")
    p.add_argument("--speed", type=_positive_float, default=5.0, metavar="M_S",
                   help="the speed it flies a mission at, m/s (default 5)")
    p.set_defaults(run=_run_mock_vehicle)


def _run_mock_vehicle(args: argparse.Namespace) -> int:
    from arrt_mav.sim.config import DEFAULT_HOME, MockVehicleConfig, parse_home
    from arrt_mav.sim.faults import FaultSettings
    from arrt_mav.sim.run import run_mock_vehicle

    faults = FaultSettings(seed=args.seed, drop_in=args.drop_in, drop_out=args.drop_out, capacity=args.capacity)
    config = MockVehicleConfig(connect_url=args.connect, autopilot=args.autopilot, sysid=args.sysid,
                               home=parse_home(args.home) if args.home else DEFAULT_HOME, faults=faults,
                               storage=None if args.storage == "firmware" else "echo", speed_m_s=args.speed)
    return run_mock_vehicle(config)


# ---------------------------------------------------------------------------- serve, demo, bench


def _add_serve(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.mavlink.daemon_config import add_arguments

    p = sub.add_parser("serve", help="run the planning daemon beside an autopilot",
                       description="Companion-computer daemon: plans MAVLink requests and uploads verified missions; "
                       "runs until SIGTERM or Ctrl-C (SIGHUP reloads the map). Options win over --config; every "
                       "setting and its default: `arrt-mav systemd-unit --config`.",
                       epilog="exit codes: 0 stopped cleanly; 1 an internal task failed (systemd restarts it); "
                       "2 bad input: a setting, the map, a link URL or device, the state folder (one line on stderr, "
                       "before READY)")
    add_arguments(p)
    p.set_defaults(run=_run_serve)


def _run_serve(args: argparse.Namespace) -> int:
    from arrt_mav.mavlink.daemon_config import check_before_start, config_from_args

    config = config_from_args(args)  # a bad setting or map is refused before the daemon's imports
    mission = check_before_start(config)
    from arrt_mav.mavlink.daemon import run_daemon

    return run_daemon(config, mission)


def _add_request(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.mavlink.request_client import add_arguments

    p = sub.add_parser("request", help=SUMMARIES["request"],
                       description="Send one planning request to `arrt-mav serve` over its GCS link and wait for the "
                       "answer: progress lines on stderr, then the result, its reason and the daemon's words.",
                       epilog="exit codes: 0 ACCEPTED (mission uploaded and read back equal); 1 refused or failed "
                       "(the reason is printed); 2 bad input; 4 no answer within --timeout")
    add_arguments(p)
    p.set_defaults(run=_run_request)


def _run_request(args: argparse.Namespace) -> int:
    from arrt_mav.mavlink.request_client import run

    return run(args)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.autopilot_profile import AUTOPILOT_NAMES, PX4

    p = sub.add_parser("demo", help="mock vehicle + daemon + one request end to end on loopback",
                       description="Start the mock autopilot and the daemon on 127.0.0.1, send one planning request "
                       "as a GCS would, wait for the verified upload and write the downloaded mission as a .plan "
                       "(and the daemon's log) into --out.",
                       epilog="exit codes: 0 the mission was accepted, read back and its legs are free; 1 it was not; "
                       "2 bad input (one line on stderr)")
    p.add_argument("--out", type=Path, default=Path("demo-out"),
                   help="output folder, created if missing (its parent must exist; default demo-out)")
    p.add_argument("--autopilot", choices=AUTOPILOT_NAMES, default=PX4.name,
                   help="the mock vehicle's firmware (default px4)")
    p.set_defaults(run=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from arrt_mav.output_paths import check_output_dir
    from arrt_mav.sim.demo import run_demo

    return run_demo(check_output_dir(args.out, "--out"), autopilot=args.autopilot)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    from arrt_mav.bench.cli import add_bench_arguments

    from arrt_mav.bench.cli import EXIT_CODES_HELP as BENCH_EXIT_CODES

    p = sub.add_parser("bench", help="reproduce the paper's evaluation (tables, figures, CSV)",
                       description="Run maps x vehicles x algorithms x configurations x seeds in parallel and write "
                       "the tables, figures and raw CSV under --out; --paper plans with the paper's method alone, "
                       "as its Tables 7-11 did.", epilog=BENCH_EXIT_CODES)
    add_bench_arguments(p)
    p.set_defaults(run=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    from arrt_mav.bench.cli import bench_main

    return bench_main(args)


def _add_warm(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("warm", help="compile every planner kernel into numba's cache (run once after install)",
                       description="Compile (or load from numba's cache) every kernel the planners use, so no plan, "
                       "request or timed search pays a compile. `make` runs it after install; the daemon runs its "
                       "planner's part before READY=1. The cache is NUMBA_CACHE_DIR, else __pycache__ beside the "
                       "installed sources.", epilog="exit codes: 0 compiled (or loaded); 2 bad input (an unknown planner)")
    p.add_argument("--planner", action="append", metavar="NAME",
                   help="only what this planner needs (repeatable; default: every planner)")
    p.set_defaults(run=_run_warm)


def _run_warm(args: argparse.Namespace) -> int:
    import time

    from arrt_mav.planners import registry
    from arrt_mav.planners.warm_up import warm

    for name in args.planner or []:
        registry.get(name)  # an unknown name: exit 2 with the known ones
    t0 = time.process_time()
    seconds = warm(args.planner, lambda k, n, name: print(f"warm-up {k}/{n}: {name}", flush=True))
    print(f"planner kernels ready: {seconds:.1f} s ({time.process_time() - t0:.1f} s CPU)")
    return EXIT_OK


# ---------------------------------------------------------------------------- main


def _add_systemd_unit(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("systemd-unit", help="print the systemd unit (or the example daemon config) to install",
                       description="Print the shipped systemd unit with ExecStart pointing at this installation's "
                       "arrt-mav, or with --config the example settings, e.g.\n"
                       "  arrt-mav systemd-unit | sudo tee /etc/systemd/system/arrt-mav.service\n"
                       "  arrt-mav systemd-unit --config | sudo tee /etc/arrt-mav/arrt-mav.yaml",
                       epilog="exit codes: 0 printed", formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", action="store_true", help="print the example /etc/arrt-mav/arrt-mav.yaml instead")
    p.add_argument("--exec", dest="executable", type=Path, metavar="PATH",
                   help="the arrt-mav executable for ExecStart (default: the one beside this Python)")
    p.set_defaults(run=_run_systemd_unit)


def _run_systemd_unit(args: argparse.Namespace) -> int:
    from arrt_mav.resources import CONFIG_FILE, systemd_file, unit_text

    if args.config:
        sys.stdout.write(systemd_file(CONFIG_FILE).read_text())
        return EXIT_OK
    executable = (args.executable or Path(sys.executable).parent / "arrt-mav").absolute()
    if executable.parts[1:2] in (("home",), ("root",), ("run",)):  # the unit's ProtectHome=yes hides them
        raise BadInput(f"{executable} is under /{executable.parts[1]}, which the unit's ProtectHome=yes hides from "
                       "the service: install into a system location, e.g. python3 -m venv /opt/arrt-mav (README)")
    sys.stdout.write(unit_text(executable))
    return EXIT_OK


def _add_maps(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("maps", help="list the mission maps shipped with arrt-mav",
                       description="The shipped mission maps; `plan`, `show` and `bench --maps` take their names, e.g. "
                       "`arrt-mav plan paper-small`. --export writes one as a single file (its obstacles inline), "
                       "e.g. for the daemon: arrt-mav maps --export paper-small /etc/arrt-mav/map.yaml",
                       epilog="exit codes: 0 listed or written; 2 bad input (an unknown map, a bad output path)")
    p.add_argument("--export", nargs=2, metavar=("MAP", "FILE.yaml"),
                   help="write MAP (a shipped name or a mission file) to FILE.yaml with its obstacles inline")
    p.set_defaults(run=_run_maps)


def _run_maps(args: argparse.Namespace) -> int:
    from arrt_mav.resources import data_dir, shipped_missions

    if args.export:
        import yaml

        from arrt_mav.output_paths import check_output_file, write_atomically
        from arrt_mav.world import load_mission, self_contained_document

        source, target = Path(args.export[0]), check_output_file(Path(args.export[1]), "--export")
        document = self_contained_document(load_mission(_mission_path(source)))
        text = f"# arrt-mav map, from {source}\n" + yaml.safe_dump(document, sort_keys=False, default_flow_style=None)
        with writing("--export", target):
            write_atomically([(target, lambda temporary: temporary.write_text(text))])
        print(f"wrote {target}", file=sys.stderr)
        return EXIT_OK
    print(f"{data_dir('missions')}:")
    for name in shipped_missions():
        print(f"  {name}")
    return EXIT_OK


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("arrt-mav")
    except metadata.PackageNotFoundError:  # run from a checkout that is not installed
        from arrt_mav import __version__

        return __version__


#: The subcommands in --help order and their one-line help. Only the one named on the command
#: line gets its parser built (its options import numpy, numba or pymavlink); the others are
#: listed with this line alone, so `--help`, `--version` and a mistyped command stay light.
#: tests/test_cli.py checks each line is the one its full parser has.
SUMMARIES = {
    "plan": "plan a mission offline",
    "show": "summarise a mission YAML or a .plan file",
    "maps": "list the mission maps shipped with arrt-mav",
    "import": "make a map of prisms from OpenStreetMap, GeoJSON, a QGC .plan geofence or KML",
    "mock-vehicle": "run the SITL-free mock autopilot on loopback",
    "serve": "run the planning daemon beside an autopilot",
    "request": "ask a running daemon for a plan, as a ground station",
    "demo": "mock vehicle + daemon + one request end to end on loopback",
    "bench": "reproduce the paper's evaluation (tables, figures, CSV)",
    "systemd-unit": "print the systemd unit (or the example daemon config) to install",
    "warm": "compile every planner kernel into numba's cache (run once after install)",
}


def _adders() -> dict:
    return {"plan": _add_plan, "show": _add_show, "maps": _add_maps, "import": _add_import, "mock-vehicle": _add_mock_vehicle,
            "serve": _add_serve, "request": _add_request, "demo": _add_demo, "bench": _add_bench, "systemd-unit": _add_systemd_unit,
            "warm": _add_warm}


def _command_in(argv: list[str]) -> str | None:
    """The subcommand argv names (its first word that is no option), or None."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: list[str] | None = None, full: bool = False) -> argparse.ArgumentParser:
    """The parser; `full` builds every subcommand's, else only the one `argv` names."""
    parser = _Parser(prog="arrt-mav", description="MAVLink mission planner with Adapted-RRT.",
                                     epilog=EXIT_CODES_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"arrt-mav {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    wanted = _command_in(sys.argv[1:] if argv is None else argv)
    for name, add in _adders().items():
        if full or name == wanted:
            add(sub)
        else:
            sub.add_parser(name, help=SUMMARIES[name])
    return parser


def _bad_input_errors() -> tuple[type[BaseException], ...]:
    """What a subcommand raises for bad input (looked up only when something was raised)."""
    # MissionError, PlanFileError, MissionItemsError and the daemon's config errors are ValueErrors;
    # an unknown planner can only have been raised once the registry was imported
    registry = sys.modules.get("arrt_mav.planners.registry")
    return (BadInput, ValueError) + ((registry.UnknownPlannerError,) if registry is not None else ())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except _bad_input_errors() as exc:
        print(f"arrt-mav {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"arrt-mav {args.command}: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"arrt-mav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
