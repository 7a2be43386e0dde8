"""What the daemon's end-to-end tests share: start `arrt-mav serve` as a process (stopped with the
demo's :func:`~arrt_mav.sim.demo.stop_daemon`) and read its JSON log, so each test says only what
it checks. Waiting until the daemon knows the vehicle is
:meth:`~arrt_mav.mavlink.gcs_client.GcsClient.request_plan_when_vehicle_known`."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from arrt_mav.frames import enu_to_geodetic
from arrt_mav.sim.demo import stop_daemon  # noqa: F401  (re-exported for the tests)

ROOT = Path(__file__).resolve().parents[1]


def map_goal(enu, origin) -> tuple[float, float, float]:
    """A map point (ENU, m) as the request's (lat, lon, alt AMSL)."""
    lat, lon, alt = enu_to_geodetic(np.asarray(enu, dtype=float), origin)
    return float(lat), float(lon), float(alt)


def differences(vehicle, state_dir: Path) -> list[str]:
    """Where the mission the vehicle holds differs from the one the daemon planned last."""
    from arrt_mav.mavlink.uploader import compare_items, to_wire
    from arrt_mav.mission import MissionItem

    doc = json.loads((state_dir / "last-mission.json").read_text())
    planned = [MissionItem(*(math.nan if v is None else v for v in values)) for values in doc["items"]]
    return compare_items([to_wire(i) for i in planned], vehicle.stored_items(0))


def spawn_daemon(args: list[str], log_path: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    """`python -m arrt_mav.mavlink.daemon ARGS` from the project root, its log (stderr) in `log_path`."""
    return subprocess.Popen([sys.executable, "-m", "arrt_mav.mavlink.daemon", *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=log_path.open("w"),
                            env=dict(os.environ) if env is None else env)


def spawn_loopback_daemon(tmp_path: Path, settings: dict, ap_port: int, gcs_port: int,
                          map_path: Path) -> tuple[subprocess.Popen, Path]:
    """The daemon on loopback (autopilot udpin `ap_port`, GCS udpin `gcs_port`) with `settings` as its config
    file, state in tmp_path/state; returns the process and its log file."""
    import yaml

    config = tmp_path / "daemon.yaml"
    config.write_text(yaml.safe_dump({"state_dir": str(tmp_path / "state"), **settings}))
    log_path = tmp_path / "daemon.log"
    return spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--gcs", f"udpin://127.0.0.1:{gcs_port}",
                         "--map", str(map_path), "--config", str(config)], log_path), log_path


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


class UdpHub:
    """A router in front of the daemon's autopilot link, as mavlink-router is: the vehicle and
    ground stations send to `port`; everything reaches the daemon from one address, and what the
    daemon sends goes to every sender heard."""

    def __init__(self, daemon_port: int) -> None:
        import select
        import socket
        import threading

        self._select = select.select
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self._daemon = ("127.0.0.1", daemon_port)
        self._senders: set = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = self._select([self.front, self.back], [], [], 0.1)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                    if sock is self.front:
                        self._senders.add(addr)
                        self.back.sendto(data, self._daemon)
                    else:
                        for sender in list(self._senders):
                            self.front.sendto(data, sender)
                except OSError:
                    continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.front.close()
        self.back.close()
