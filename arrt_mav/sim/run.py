"""``arrt-mav mock-vehicle``: one mock vehicle in the foreground until SIGINT / SIGTERM."""

from __future__ import annotations

import signal
import sys
import threading
from typing import Any

from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.vehicle import MockVehicle

__all__ = ["run_mock_vehicle"]


def run_mock_vehicle(config: MockVehicleConfig, *, stop_event: threading.Event | None = None) -> int:
    """Run a mock vehicle until SIGINT/SIGTERM (or ``stop_event``); returns an exit code.

    0 after a clean stop; 2 for a bad configuration; 1 if the socket cannot be opened or
    the vehicle thread fails. Messages go to stderr.
    """
    stop = stop_event or threading.Event()
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        # Installed before the vehicle starts, so that a signal sent as soon as the
        # first heartbeat is seen still ends it cleanly.
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    code = 0
    vehicle: MockVehicle | None = None
    try:
        try:
            vehicle = MockVehicle(config)
            vehicle.start()
        except ValueError as exc:
            print(f"arrt-mav mock-vehicle: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            print(f"arrt-mav mock-vehicle: cannot open {config.connect_url}: {exc}",
                  file=sys.stderr)
            return 1
        lat, lon, alt = vehicle.home
        print(f"arrt-mav mock-vehicle: {config.autopilot} sysid {config.sysid} on "
              f"{config.connect_url} (clients use {vehicle.peer_url}), home {lat:.7f},"
              f"{lon:.7f},{alt:.1f} m; Ctrl-C stops", file=sys.stderr, flush=True)
        while not stop.wait(0.2):
            if not vehicle.running:
                print(f"arrt-mav mock-vehicle: stopped on an error: {vehicle.error!r}",
                      file=sys.stderr)
                code = 1
                break
    finally:
        if vehicle is not None:
            vehicle.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
