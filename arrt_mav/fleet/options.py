"""The fleet's `plan` options: argparse only, so building `plan`'s parser imports no planner,
numba or numpy (a bad mission file is refused before any of them is loaded)."""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path


def add_fleet_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--independent", action="store_true",
                        help="plan each vehicle alone, as the paper does: no waits, no re-plans, the .plan as before "
                             "(--json still says how close they come)")
    parser.add_argument("--strategic", action="store_true",
                        help="also keep the vehicles' 4D volumes of --intents-out apart, not only their distance")
    parser.add_argument("--hold-after-takeoff", action="store_true",
                        help="fly a vehicle's wait before leaving as a timed loiter above its start, after the takeoff, "
                             "instead of a later launch time (an armed vehicle may not wait on the ground)")
    parser.add_argument("--intents-out", type=Path, metavar="FILE.json",
                        help="write each vehicle's ASTM F3548-21 operational intent (4D volumes, W84 altitudes, RFC 3339 "
                             "times; needs --launch-time and --geoid-height-m)")
    parser.add_argument("--launch-time", type=_rfc3339, metavar="RFC3339",
                        help="when the mission starts (t = 0), e.g. 2026-12-18T16:00:00Z: the intents' absolute times")
    parser.add_argument("--geoid-height-m", type=float, metavar="N",
                        help="geoid height (EGM96 undulation) at the map origin, metres: the intents' W84 altitude "
                             "= AMSL + N (e.g. 47.4 at the PX4 SITL home in Zurich; GeographicLib's GeoidEval gives it)")
    parser.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                        help="plan the vehicles on a local Dask cluster of N worker processes (127.0.0.1 only); the plans "
                             "are the serial ones (default 1: here)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="plan the vehicles on a running Dask cluster instead (every worker with this arrt-mav "
                             "installed)")


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of worker processes, got {text!r}") from None
    if not 1 <= value <= 256:
        raise argparse.ArgumentTypeError(f"must be within [1, 256], got {value}")
    return value


def _rfc3339(text: str) -> datetime:
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an RFC 3339 time such as 2026-12-18T16:00:00Z, got {text!r}") from None
    if moment.tzinfo is None:
        raise argparse.ArgumentTypeError(f"give the time zone (Z for UTC or +HH:MM), got {text!r}")
    return moment
