"""`arrt-mav request`: ask a running daemon for a plan from the command line, as a ground station.

One request, its progress and its final answer:

* a goal, ``--lat/--lon/--alt`` (degrees, metres above home: COMMAND_INT frame 3) or map
  metres ``--xyz X Y Z`` (ENU about the map origin: frame 1, LOCAL_NED), sent as
  ``MAV_CMD_NAV_PATHPLANNING`` (81; ``--command 31010`` for the first release's);
* with ``--via`` points (the same form as the goal: ``LAT,LON,ALT`` or ``X,Y,Z``) the points
  and the goal are uploaded as a sparse mission to the daemon's component instead, and every
  leg is planned.

It prints ``progress N %`` lines while the daemon works and one final line: the result, the
reason code's name and number, and the daemon's words. Exit codes: 0 ACCEPTED (the mission is on
the vehicle and read back equal); 1 any other final answer; 2 bad input; 4 no final answer
within ``--timeout``.

The link is the daemon's GCS link (``--url``, default ``udpout://127.0.0.1:14550``, any form
:func:`~arrt_mav.mavlink.links.parse_link_url` takes); ``--signing-key FILE`` signs what it
sends and takes only frames signed with that key, as the daemon's signed GCS link does.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from typing import Sequence

from pymavlink.dialects.v20 import common as mavlink

EXIT_ACCEPTED, EXIT_NOT_ACCEPTED, EXIT_BAD_INPUT, EXIT_NO_ANSWER = 0, 1, 2, 4
DEFAULT_URL = "udpout://127.0.0.1:14550"


@dataclass(frozen=True)
class RequestSpec:
    """A checked request: points in the goal's form, the goal last."""

    points: tuple[tuple[float, float, float], ...]
    geodetic: bool  # True: (lat, lon, alt above home); False: map (x east, y north, z up) metres

    @property
    def frame(self) -> int:
        return mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if self.geodetic else mavlink.MAV_FRAME_LOCAL_NED

    def wire(self, point: tuple[float, float, float]) -> tuple[float, float, float]:
        """A point as the frame carries it: (lat, lon, alt) or LOCAL_NED (north, east, down)."""
        if self.geodetic:
            return point
        x, y, z = point
        return (y, x, -z)


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value}")
    return float(value)


def _point(text: str, geodetic: bool) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    form = "LAT,LON,ALT" if geodetic else "X,Y,Z"
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise ValueError(f"--via {text!r}: expected {form} (three numbers, as the goal)")
    return _checked(values, geodetic, f"--via {text!r}")


def _checked(point: Sequence[float], geodetic: bool, label: str) -> tuple[float, float, float]:
    a, b, c = (_finite(label, v) for v in point)
    if geodetic and not (-90 <= a <= 90 and -180 <= b <= 180):
        raise ValueError(f"{label}: latitude must be within [-90, 90] and longitude within [-180, 180], got {a}, {b}")
    return (a, b, c)


def request_spec(args: argparse.Namespace) -> RequestSpec:
    """The request the arguments describe; ValueError naming the option on bad input."""
    geodetic = args.xyz is None
    if geodetic:
        missing = [f"--{n}" for n in ("lat", "lon", "alt") if getattr(args, n) is None]
        if missing:
            raise ValueError(f"give the goal as --lat, --lon and --alt, or as --xyz X Y Z; missing {', '.join(missing)}")
        goal = _checked((args.lat, args.lon, args.alt), True, "goal")
    else:
        if any(getattr(args, n) is not None for n in ("lat", "lon", "alt")):
            raise ValueError("give the goal either as --lat/--lon/--alt or as --xyz, not both")
        goal = _checked(args.xyz, False, "--xyz")
    via = tuple(_point(v, geodetic) for v in args.via or ())
    return RequestSpec(via + (goal,), geodetic)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    goal = parser.add_argument_group("goal (one form)")
    goal.add_argument("--lat", type=float, help="goal latitude, degrees")
    goal.add_argument("--lon", type=float, help="goal longitude, degrees")
    goal.add_argument("--alt", type=float, help="goal altitude, metres above home")
    goal.add_argument("--xyz", type=float, nargs=3, metavar=("X", "Y", "Z"),
                      help="goal in the map frame, metres east, north, up from the map origin")
    parser.add_argument("--via", action="append", metavar="POINT",
                        help="a point to fly through first, in the goal's form (LAT,LON,ALT or X,Y,Z); repeat for more")
    parser.add_argument("--url", default=DEFAULT_URL, help=f"the daemon's GCS link (default {DEFAULT_URL})")
    parser.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (64 hex characters, mode 0600)")
    parser.add_argument("--sysid", type=int, default=255, help="this ground station's system id (default 255)")
    parser.add_argument("--target-sysid", type=int, default=1, help="the vehicle's system id (default 1)")
    parser.add_argument("--component", type=int, default=mavlink.MAV_COMP_ID_PATHPLANNER,
                        help="the daemon's component id (default 195; 191 for the first release)")
    parser.add_argument("--command", dest="mav_command", type=int, choices=(mavlink.MAV_CMD_NAV_PATHPLANNING, mavlink.MAV_CMD_USER_1),
                        default=mavlink.MAV_CMD_NAV_PATHPLANNING,
                        help="81 MAV_CMD_NAV_PATHPLANNING (default) or 31010 MAV_CMD_USER_1")
    parser.add_argument("--request-id", type=int, help="request id (default: a new one)")
    parser.add_argument("--replace-in-flight", action="store_true",
                        help="replace the mission even while the vehicle flies it")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the final answer (default 120)")


def run(args: argparse.Namespace, out=sys.stdout, err=sys.stderr) -> int:
    from arrt_mav.mavlink.gcs_client import GcsClient, GcsError
    from arrt_mav.mavlink.requests import Reason

    spec = request_spec(args)  # ValueError -> exit 2 in cli.main
    for name in ("sysid", "target_sysid", "component"):
        if not 1 <= getattr(args, name) <= 255:
            raise ValueError(f"--{name.replace('_', '-')} must be 1..255, got {getattr(args, name)}")
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ValueError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    key = None
    if args.signing_key:
        from arrt_mav.mavlink.signing import load_key

        key = load_key(args.signing_key)  # SigningKeyError is a ValueError: exit 2 with what to fix
    last = [-1]

    def progress(percent: int) -> None:
        if percent != last[0]:
            last[0] = percent
            print(f"progress {percent} %", file=err, flush=True)

    client = GcsClient(args.url, system_id=args.sysid, target_system=args.target_sysid,
                       target_component=args.component, signing_key=key)
    client.start()
    try:
        if len(spec.points) > 1:
            print(f"uploading {len(spec.points)} points to ({args.target_sysid}, {args.component}) on {args.url}",
                  file=err, flush=True)
            result = client.upload_sparse([spec.wire(p) for p in spec.points], frame=spec.frame,
                                          timeout_s=args.timeout, on_progress=progress)
        else:
            print(f"requesting a plan from ({args.target_sysid}, {args.component}) on {args.url}", file=err, flush=True)
            result = client.request_plan(spec.wire(spec.points[0]), frame=spec.frame, request_id=args.request_id,
                                         timeout_s=args.timeout, on_progress=progress, command=args.mav_command,
                                         replace_in_flight=args.replace_in_flight)
    except GcsError as exc:
        print(f"arrt-mav request: no answer: {exc}; is the daemon running with --gcs {args.url.replace('udpout', 'udpin')}"
              f"{' and the same signing key' if key else ''}?", file=err)
        return EXIT_NO_ANSWER
    finally:
        client.close()
    try:
        reason = Reason(result.reason).name
    except ValueError:
        reason = str(result.reason)
    words = "; ".join(result.texts) or "(no text)"
    print(f"{result.result_name} {reason} {result.reason}: {words}", file=out, flush=True)
    return EXIT_ACCEPTED if result.accepted else EXIT_NOT_ACCEPTED
