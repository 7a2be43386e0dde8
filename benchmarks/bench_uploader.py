"""Uploader cost on loopback: a 200-item mission through MAVSDK to the PX4- and ArduPilot-accurate mocks.

For each autopilot, in one run: a bare MAVSDK MissionRaw upload + download of the same items,
then ``upload_verified`` without the backup (``on_failure="none"``) and with it (the default
"restore": one more download before the upload). Prints p50 / p95 and the ratio to the bare
transfer, and writes ``out/bench-uploader.json``.

    .venv/bin/python benchmarks/bench_uploader.py [--runs 10] [--items 200]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import time
from pathlib import Path

import numpy as np

from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "missions" / "paper-small.yaml"


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q))


async def bench(autopilot: str, runs: int, n_items: int) -> dict:
    from mavsdk import log_subscribe
    from mavsdk.asyncio import Configuration, Mavsdk

    from arrt_mav.mavlink.uploader import MavsdkMissionTransport, Tolerance, UploadPolicy, upload_verified
    from arrt_mav.mission import EndAction, ItemOptions, stations_to_items

    log_subscribe(lambda *a: True)
    origin = load_mission(MAP).origin
    ap = autopilot == "ardupilot"
    stations = np.linspace([0, 0, 0], [50, 50, 50], n_items - 1 - int(ap))
    items = stations_to_items(stations, origin, ItemOptions(end_action=EndAction.LAND, ardupilot_home=ap))
    port = free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{port}", autopilot=autopilot)).start()
    sdk = Mavsdk(Configuration.create_manual(1, 191, True))
    times: dict[str, list[float]] = {"bare": [], "verified": [], "verified_with_backup": []}
    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=30)
        transport = MavsdkMissionTransport(system)
        tolerance = Tolerance.for_autopilot(autopilot)
        from arrt_mav.mavlink.uploader import precheck

        wire = precheck(items, 1000, autopilot)
        try:
            for _ in range(runs):
                t = time.perf_counter()
                await transport.upload(wire)
                await transport.download()
                times["bare"].append(time.perf_counter() - t)
                for key, on_failure in (("verified", "none"), ("verified_with_backup", "restore")):
                    t = time.perf_counter()
                    await upload_verified(transport, items, UploadPolicy(deadline_s=60, on_failure=on_failure,
                                                                         tolerance=tolerance))
                    times[key].append(time.perf_counter() - t)
        finally:
            transport.close()
    finally:
        sdk.destroy()
        vehicle.stop()
    bare = percentile(times["bare"], 50)
    return {"autopilot": autopilot, "items": len(items), "runs": runs,
            **{f"{k}_p50_ms": 1e3 * percentile(v, 50) for k, v in times.items()},
            **{f"{k}_p95_ms": 1e3 * percentile(v, 95) for k, v in times.items()},
            "ratio_verified": percentile(times["verified"], 50) / bare,
            "ratio_verified_with_backup": percentile(times["verified_with_backup"], 50) / bare}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--items", type=int, default=200)
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench-uploader.json")
    args = parser.parse_args()
    results = [asyncio.run(bench(ap, args.runs, args.items)) for ap in ("px4", "ardupilot")]
    for r in results:
        print(f"{r['autopilot']:9s} {r['items']} items x {r['runs']}: bare upload+download p50 "
              f"{r['bare_p50_ms']:.1f} ms; upload_verified p50 {r['verified_p50_ms']:.1f} ms "
              f"({r['ratio_verified']:.2f}x); with backup p50 {r['verified_with_backup_p50_ms']:.1f} ms "
              f"({r['ratio_verified_with_backup']:.2f}x)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
