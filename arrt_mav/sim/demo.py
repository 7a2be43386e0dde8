"""The daemon demo (`make demo`): mock vehicle + daemon + GCS on loopback, one request end to end.

    python -m arrt_mav.sim.demo [OUT_DIR]

Starts the mock vehicle (PX4 flavour) and the daemon (`python -m arrt_mav.mavlink.daemon`, as
`arrt-mav serve`) on free loopback ports, sends one planning request from a pymavlink GCS to
the far corner of the small paper map, shows the progress, waits for ACCEPTED, downloads the
mission from the autopilot through the daemon, prints it, writes OUT_DIR/demo-mission.plan
(and the daemon's log, demo-daemon.log) and shuts everything down. Returns 0 on success.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from arrt_mav.autopilot_profile import PX4
from arrt_mav.resources import shipped_mission

ROOT = Path(__file__).resolve().parents[2]
MAP = shipped_mission("paper-small")  # the checkout's missions/ or, installed, the wheel's copy
GOAL_ENU_M = (50.0, 50.0, 50.0)
#: How long the demo waits for the daemon's planner to warm up (a first start compiles it).
WARM_UP_WAIT_S = 900.0


def stop_daemon(proc: subprocess.Popen, timeout_s: float = 20.0) -> int:
    """SIGTERM (a clean stop exits 0), SIGKILL when it has not stopped within `timeout_s`; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            return proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def request_when_ready(gcs: Any, goal: tuple[float, float, float], **request_kw: Any) -> Any:
    """The request, asked again while the daemon warms its planner up (WARMING_UP: a first start
    compiles it; its steps are printed) or has not heard the vehicle yet, for up to
    WARM_UP_WAIT_S; the answer."""
    from arrt_mav.mavlink.requests import Reason

    deadline = time.monotonic() + WARM_UP_WAIT_S
    said = ""
    while True:
        result = gcs.request_plan(goal, timeout_s=120, **request_kw)
        waiting = result.reason in (Reason.WARMING_UP, Reason.NO_VEHICLE, Reason.NO_POSITION)
        if not waiting or time.monotonic() > deadline:
            return result
        text = re.sub(r"^(arrt: )?req \d+: ", "", result.texts[-1] if result.texts else result.reason_name())
        if text != said:
            print(f"  daemon: {text}", flush=True)
            said = text
        time.sleep(2.0 if result.reason == Reason.WARMING_UP else 0.5)  # a first start compiles for minutes


def run_demo(out_dir: str | os.PathLike = "out", *, map_path: str | os.PathLike = MAP, autopilot: str = PX4.name) -> int:
    from arrt_mav.collision import path_collision_free
    from arrt_mav.frames import enu_to_geodetic
    from arrt_mav.mavlink.gcs_client import GcsClient, GcsError
    from arrt_mav.mavlink.uploader import from_wire
    from arrt_mav.mission import commands_summary, items_to_stations, plan_document, write_plan
    from arrt_mav.sim.config import MockVehicleConfig
    from arrt_mav.sim.endpoint import free_udp_port
    from arrt_mav.sim.vehicle import MockVehicle
    from arrt_mav.world import World, load_mission

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mission = load_mission(map_path)
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    print(f"mock vehicle ({autopilot}) -> udp 127.0.0.1:{ap_port}; daemon GCS link udp 127.0.0.1:{gcs_port}")
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}", autopilot=autopilot)).start()
    log_path = out / "demo-daemon.log"
    log_file = log_path.open("w")
    daemon = subprocess.Popen(
        [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", f"udpin://127.0.0.1:{ap_port}",
         "--gcs", f"udpin://127.0.0.1:{gcs_port}", "--map", str(map_path), "--log-format", "text"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log_file)
    status = 1
    try:
        with GcsClient(f"udpout://127.0.0.1:{gcs_port}") as gcs:
            gcs.wait_heartbeat(1, 195, 60)
            gcs.wait_heartbeat(1, 1, 60)
            print("GCS hears the daemon (1, 195) and, through it, the autopilot (1, 1)")
            lat, lon, alt = (float(v) for v in enu_to_geodetic(np.asarray(GOAL_ENU_M), mission.origin))
            print(f"request: plan to map {GOAL_ENU_M} = lat {lat:.7f} lon {lon:.7f} alt {alt:.1f} m (frame 6)")
            shown: list[int] = []

            def show(percent: int) -> None:
                if not shown or percent != shown[-1]:
                    shown.append(percent)
                    print(f"  progress {percent:3d} %", flush=True)

            result = request_when_ready(gcs, (lat, lon, alt), on_progress=show)
            for text in result.texts:
                print(f"  STATUSTEXT {text}")
            print(f"final: {result.result_name} (reason {result.reason} {result.reason_name()}) "
                  f"after {result.latency_s * 1e3:.0f} ms")
            if not result.accepted:
                return 1
            downloaded = [from_wire(m) for m in gcs.download_mission()]
        print(f"mission downloaded from the autopilot: {len(downloaded)} items")
        for item, name in zip(downloaded, commands_summary(downloaded)):
            scale = 1e-7 if isinstance(item.x, int) else 1.0  # int frames carry degrees x 1e7
            where = (f"lat {item.x * scale:.7f} lon {item.y * scale:.7f} alt {item.z:6.2f} m (frame {item.frame})"
                     if item.is_positional else f"(frame {item.frame})")
            print(f"  {item.seq:3d} {name:<18} {where}")
        stations = items_to_stations(downloaded, mission.origin)
        w = mission.world
        edge = World(tuple(np.subtract(w.bounds_min_m, 0.05)), tuple(np.add(w.bounds_max_m, 0.05)), w.boxes, w.clearance_m,
                     w.prisms)
        free = path_collision_free(edge, np.vstack([[0.0, 0.0, 0.0], stations]))
        print(f"flown legs back in the map frame are collision-free: {free}")
        plan_path = out / "demo-mission.plan"
        write_plan(plan_path, plan_document(downloaded, mission.origin, firmware=autopilot))
        print(f"wrote {plan_path}")
        status = 0 if free else 1
    except GcsError as exc:
        print(f"demo failed: {exc} (daemon log: {log_path})", file=sys.stderr)
        status = 1
    finally:
        rc = stop_daemon(daemon)
        vehicle.stop()
        log_file.close()
        print(f"daemon stopped (exit {rc}); log in {log_path}")
    return status


if __name__ == "__main__":
    sys.exit(run_demo(sys.argv[1] if len(sys.argv) > 1 else "out"))
