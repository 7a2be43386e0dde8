"""Daemon benchmark on loopback: request -> ACCEPTED latency, a 200-item upload + verify beside
plain MAVSDK (mission_raw.upload_mission + download_mission of its asyncio API), and the success
rate on a lossy vehicle link.

    .venv/bin/python benchmarks/bench_daemon.py [--requests 50] [--lossy-requests 30] [--planner NAME]
                                                [--upload-runs 10] [--losses 0.2,0.4] [--upload-deadline S]
                                                [--fault-seed 11]
                                                [--out out/bench_daemon.json]

(0 skips a part: --requests 0 --upload-runs 0 runs only the lossy requests.)

1. Starts the mock vehicle (PX4 flavour) and `arrt-mav serve` (as `python -m
   arrt_mav.mavlink.daemon`) on free loopback ports, and a pymavlink GCS; after one warm-up
   request it sends `--requests` planning requests on the small paper map (goals cycled over
   free points, the vehicle on the ground at the origin) one after the other and times each
   from sending the COMMAND_INT to receiving the final COMMAND_ACK ACCEPTED (planning, mission
   build, upload and read-back included; the backup download runs beside planning, and what
   the upload still waited for it is read from the daemon's log, `backup_wait_s`).
2. Uploads a 200-item mission straight to a mock vehicle, `--upload-runs` times, alternating
   the daemon's upload stage and plain MAVSDK (``MissionRawAsync.upload_mission`` +
   ``download_mission``, as a MAVSDK user calls them: the same items,
   nothing else), and reports both and their ratio. The daemon's stage is what it does: the
   backup download (`download_mission`, which the job pipeline runs beside planning; timed on
   its own) then `upload_verified(backup=...)` (MissionRaw upload, download, compare; timed as
   the upload + verify stage).
3. The same as 1 with the mock vehicle dropping each packet it receives and sends with
   probability 0.2, then 0.4 (seeded), `--lossy-requests` requests each: how many end ACCEPTED.

Prints the figures and writes them as JSON (default out/bench_daemon.json); docs/daemon.md
records a run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from arrt_mav.frames import enu_to_geodetic  # noqa: E402
from arrt_mav.mavlink.gcs_client import GcsClient  # noqa: E402
from arrt_mav.sim.config import MockVehicleConfig  # noqa: E402
from arrt_mav.sim.endpoint import free_udp_port  # noqa: E402
from arrt_mav.sim.vehicle import MockVehicle  # noqa: E402
from arrt_mav.world import load_mission  # noqa: E402

MAP = ROOT / "missions" / "paper-small.yaml"
GOALS = [(50, 50, 50), (46, 10, 10), (15, 40, 20), (50, 25, 50), (50, 0, 50), (5, 45, 30), (30, 48, 40), (12, 25, 10)]


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def bench_requests(n: int, planner: str | None, loss: float = 0.0, seed: int = 0,
                   upload_deadline_s: float | None = None) -> dict:
    from arrt_mav.sim.faults import FaultSettings

    mission = load_mission(MAP)
    ap, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap}")).start()
    tmp = Path(tempfile.mkdtemp(prefix="arrt-bench-"))
    args = [sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot", f"udpin://127.0.0.1:{ap}",
            "--gcs", f"udpin://127.0.0.1:{gcs_port}", "--map", str(MAP), "--log-format", "json"]
    if planner:
        args += ["--planner", planner]
    if upload_deadline_s is not None:
        (tmp / "daemon.yaml").write_text(f"upload_deadline_s: {upload_deadline_s}\n")
        args += ["--config", str(tmp / "daemon.yaml")]
    log = (tmp / "daemon.log").open("w")
    daemon = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log)
    latencies: list[float] = []
    failures: list[str] = []
    try:
        with GcsClient(f"udpout://127.0.0.1:{gcs_port}") as gcs:
            gcs.wait_heartbeat(1, 195, 60)
            gcs.wait_heartbeat(1, 1, 60)

            def goal(enu):
                lat, lon, alt = enu_to_geodetic(np.asarray(enu, dtype=float), mission.origin)
                return float(lat), float(lon), float(alt)

            # warm-up: position known, planner imported and compiled (an empty numba cache takes minutes)
            gcs.request_plan_when_vehicle_known(goal(GOALS[1]), wait_s=900, timeout_s=120)
            if loss:
                vehicle.set_faults(FaultSettings(seed=seed, drop_in=loss, drop_out=loss))
            for i in range(n):
                r = gcs.request_plan(goal(GOALS[i % len(GOALS)]), timeout_s=120)
                if r.accepted:
                    latencies.append(r.latency_s)
                else:
                    failures.append(f"{GOALS[i % len(GOALS)]}: {r.result_name} {r.reason_name()}")
    finally:
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.wait(timeout=20)
        except subprocess.TimeoutExpired:
            daemon.kill()
        vehicle.stop()
        log.close()
    verified = [json.loads(line) for line in (tmp / "daemon.log").read_text().splitlines()
                if '"mission_verified"' in line]
    waits = [v["backup_wait_s"] for v in verified if v.get("backup_wait_s") is not None]
    downloads = [v["backup_download_s"] for v in verified if v.get("backup_download_s") is not None]
    return {"requests": n, "loss": loss, "accepted": len(latencies), "failures": failures,
            "backup_download_p50_ms": 1e3 * percentile(downloads, 50) if downloads else None,
            "backup_wait_p50_ms": 1e3 * percentile(waits, 50) if waits else None,
            "backup_wait_p95_ms": 1e3 * percentile(waits, 95) if waits else None,
            "p50_ms": 1e3 * percentile(latencies, 50) if latencies else None,
            "p95_ms": 1e3 * percentile(latencies, 95) if latencies else None,
            "mean_ms": 1e3 * statistics.fmean(latencies) if latencies else None,
            "max_ms": 1e3 * max(latencies) if latencies else None,
            "planner": planner or mission.planner.algorithm}


async def _bench_upload(runs: int, n_items: int) -> dict:
    from mavsdk import log_subscribe
    from mavsdk.asyncio import Configuration, Mavsdk

    from arrt_mav.mavlink.uploader import (
        MavsdkMissionTransport,
        Tolerance,
        UploadPolicy,
        download_mission,
        precheck,
        upload_verified,
    )
    from arrt_mav.mission import EndAction, ItemOptions, stations_to_items

    log_subscribe(lambda *a: True)
    mission = load_mission(MAP)
    # takeoff + waypoints + land = n_items
    stations = np.linspace([0, 0, 0], [50, 50, 50], n_items - 1)
    items = stations_to_items(stations, mission.origin, ItemOptions(end_action=EndAction.LAND))
    assert len(items) == n_items, len(items)
    wire = precheck(items, n_items)
    port = free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{port}")).start()
    from mavsdk.asyncio.plugins.mission_raw.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    sdk = Mavsdk(Configuration.create_manual(1, 195, True))
    totals, uploads, verifies, backups, bare, bare_uploads = [], [], [], [], [], []
    policy = UploadPolicy(deadline_s=60, tolerance=Tolerance.for_autopilot("px4"))
    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=30)
        transport = MavsdkMissionTransport(system)
        plain = MissionRawAsync(system)  # plain MAVSDK, as a user of its asyncio API calls it
        raw_items = [RawItem(**{k: getattr(w, k) for k in ("seq", "frame", "command", "current", "autocontinue",
                                                           "param1", "param2", "param3", "param4", "x", "y", "z",
                                                           "mission_type")}) for w in wire]
        try:
            await transport.upload(wire)  # the vehicle holds a 200-item mission from here on (the backup's size)
            for _ in range(runs):
                t0 = time.perf_counter()
                backup = await download_mission(transport, 60)  # the daemon: beside planning
                backups.append(time.perf_counter() - t0)
                t0 = time.perf_counter()  # wall time: the pre-check and the comparison count too
                report = await upload_verified(transport, items, policy, backup=backup)
                totals.append(time.perf_counter() - t0)
                assert report.backup_s < 1e-3, report  # the backup was not downloaded again
                uploads.append(report.upload_s)
                verifies.append(report.verify_s)
                t0 = time.perf_counter()
                await plain.upload_mission(raw_items)
                t1 = time.perf_counter()
                got = await plain.download_mission()
                bare.append(time.perf_counter() - t0)
                bare_uploads.append(t1 - t0)
                assert len(got) == n_items
        finally:
            transport.close()
    finally:
        sdk.destroy()
        vehicle.stop()
    return {"items": n_items, "runs": runs,
            "total_p50_ms": 1e3 * percentile(totals, 50), "total_p95_ms": 1e3 * percentile(totals, 95),
            "upload_p50_ms": 1e3 * percentile(uploads, 50), "verify_p50_ms": 1e3 * percentile(verifies, 50),
            "backup_p50_ms": 1e3 * percentile(backups, 50),
            "plain_mavsdk_p50_ms": 1e3 * percentile(bare, 50), "plain_mavsdk_p95_ms": 1e3 * percentile(bare, 95),
            "plain_mavsdk_upload_p50_ms": 1e3 * percentile(bare_uploads, 50),
            "ratio_p50": percentile(totals, 50) / percentile(bare, 50),
            "ratio_with_backup_in_line_p50": percentile([b + t for b, t in zip(backups, totals)], 50)
            / percentile(bare, 50)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=50)
    parser.add_argument("--lossy-requests", type=int, default=30, help="requests at each loss rate (0: skip)")
    parser.add_argument("--planner", default=None, help="planner name (default: the map file's)")
    parser.add_argument("--upload-items", type=int, default=200)
    parser.add_argument("--upload-deadline", type=float, default=None, metavar="S",
                        help="the daemon's upload_deadline_s in the lossy runs (default: its own, 30 s)")
    parser.add_argument("--losses", default="0.2,0.4", help="loss rates of the lossy runs (default 0.2,0.4)")
    parser.add_argument("--upload-runs", type=int, default=30)
    parser.add_argument("--fault-seed", type=int, default=11,
                        help="seed of the first lossy run's packet drops (the next runs count up; default 11)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_daemon.json"), metavar="OUT.json",
                        help="where the results go as JSON (default out/bench_daemon.json)")
    args = parser.parse_args(argv)
    req = bench_requests(args.requests, args.planner) if args.requests else {"requests": 0, "accepted": 0}
    if args.requests:
        print(f"request -> ACCEPTED, {req['accepted']}/{req['requests']} requests on paper-small, planner {req['planner']}:")
    if req["accepted"]:
        print(f"  p50 {req['p50_ms']:.0f} ms   p95 {req['p95_ms']:.0f} ms   mean {req['mean_ms']:.0f} ms   max {req['max_ms']:.0f} ms")
        if req["backup_wait_p50_ms"] is not None:
            print(f"  backup download beside planning p50 {req['backup_download_p50_ms']:.1f} ms; the upload waited "
                  f"for it p50 {req['backup_wait_p50_ms']:.2f} ms, p95 {req['backup_wait_p95_ms']:.2f} ms")
    for f in req.get("failures", []):
        print(f"  not accepted: {f}")
    up = asyncio.run(_bench_upload(args.upload_runs, args.upload_items)) if args.upload_runs else None
    if up is not None:
        print(f"upload + verify of a {up['items']}-item mission, loopback, {up['runs']} runs:")
        print(f"  daemon's upload + verify stage (upload_verified with the backup given) p50 {up['total_p50_ms']:.1f} ms"
              f"  p95 {up['total_p95_ms']:.1f} ms  (upload p50 {up['upload_p50_ms']:.1f} ms,"
              f" read-back p50 {up['verify_p50_ms']:.1f} ms)")
        print(f"  plain MAVSDK mission_raw.upload_mission + download_mission p50 {up['plain_mavsdk_p50_ms']:.1f} ms  "
              f"p95 {up['plain_mavsdk_p95_ms']:.1f} ms  (upload p50 {up['plain_mavsdk_upload_p50_ms']:.1f} ms)")
        print(f"  ratio (p50) {up['ratio_p50']:.2f}x")
        print(f"  backup download (the daemon runs it beside planning) p50 {up['backup_p50_ms']:.1f} ms; were it in line "
              f"before the upload, the ratio would be {up['ratio_with_backup_in_line_p50']:.2f}x")
    lossy = []
    losses = [float(v) for v in args.losses.split(",") if v.strip()]
    for i, loss in enumerate(losses if args.lossy_requests else ()):
        r = bench_requests(args.lossy_requests, args.planner, loss=loss, seed=args.fault_seed + i,
                           upload_deadline_s=args.upload_deadline)
        lossy.append(r)
        line = f"  p50 {r['p50_ms']:.0f} ms  p95 {r['p95_ms']:.0f} ms" if r["accepted"] else ""
        print(f"{loss:.0%} loss on the vehicle link (both ways): {r['accepted']}/{r['requests']} ACCEPTED{line}")
        if r["backup_wait_p50_ms"] is not None:
            print(f"  backup download p50 {r['backup_download_p50_ms']:.0f} ms; the upload waited for it p50 "
                  f"{r['backup_wait_p50_ms']:.0f} ms, p95 {r['backup_wait_p95_ms']:.0f} ms")
        for f in r["failures"]:
            print(f"  not accepted: {f}")
    print(f"  machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"requests": req, "upload": up, "lossy": lossy}, indent=2))
    print(f"wrote {out}")
    return 0 if req["accepted"] == req["requests"] else 1


if __name__ == "__main__":
    sys.exit(main())
