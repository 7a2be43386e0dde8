"""What the daemon's end-to-end tests share: start `arrt-mav serve` as a process (stopped with the
demo's :func:`~arrt_mav.mavlink.demo.stop_daemon`) and read its JSON log, so each test says only what
it checks. Waiting until the daemon knows the vehicle is
:meth:`~arrt_mav.mavlink.gcs_client.GcsClient.request_plan_when_vehicle_known`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.mavlink.demo import stop_daemon  # noqa: F401  (re-exported for the tests)

ROOT = Path(__file__).resolve().parents[1]


def map_goal(enu, origin) -> tuple[float, float, float]:
    """A map point (ENU, m) as the request's (lat, lon, alt AMSL)."""
    lat, lon, alt = enu_to_geodetic(np.asarray(enu, dtype=float), origin)
    return float(lat), float(lon), float(alt)


def spawn_daemon(args: list[str], log_path: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    """`python -m arrt_mav.mavlink.daemon ARGS` from the project root, its log (stderr) in `log_path`."""
    return subprocess.Popen([sys.executable, "-m", "arrt_mav.mavlink.daemon", *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=log_path.open("w"),
                            env=dict(os.environ) if env is None else env)


def log_events(log_path: Path, name: str | None = None) -> list[dict]:
    """The daemon's JSON log lines (those named `name`, or all); lines that are not JSON skipped."""
    out = []
    for line in log_path.read_text(errors="replace").splitlines():
        try:
            doc = json.loads(line)
        except ValueError:
            continue
        if name is None or doc.get("event") == name:
            out.append(doc)
    return out
