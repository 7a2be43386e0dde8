"""Seeded fuzzing of the daemon's two links, one phase after the other: at least 10,000 frames at
the GCS link, then 10,000 from another local sender at the UDP autopilot port claiming to be the
vehicle (random message types with random fields, NaN and inf included, garbage, truncated
frames, bad CRCs, AUTOPILOT_VERSION). The daemon must stay up, every ACCEPTED meanwhile must be a
mission the vehicle holds, and after each phase a valid request is ACCEPTED with the vehicle
holding what was planned."""

from __future__ import annotations

import math
import os
import socket
import threading
import time

import numpy as np
from daemon_rig import ROOT, differences, log_events, map_goal, spawn_daemon, stop_daemon
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.gcs_client import GcsClient, GcsError
from arrt_mav.mavlink.requests import Reason
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
FRAMES_PER_LINK = 10_000
TIMEOUT_S = 60.0

_INTERESTING = ["COMMAND_INT", "COMMAND_LONG", "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST",
                "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_REQUEST_LIST", "HEARTBEAT", "GLOBAL_POSITION_INT",
                "HOME_POSITION", "EXTENDED_SYS_STATE", "STATUSTEXT", "AUTOPILOT_VERSION", "PROTOCOL_VERSION"]
_INT_RANGES = {"uint8_t": (0, 2**8), "int8_t": (-2**7, 2**7), "uint16_t": (0, 2**16), "int16_t": (-2**15, 2**15),
               "uint32_t": (0, 2**32), "int32_t": (-2**31, 2**31), "uint64_t": (0, 2**63), "int64_t": (-2**63, 2**63)}


def goal(enu):
    return map_goal(enu, MISSION.origin)


class Fuzzer:
    """Random frames from a seeded generator."""

    def __init__(self, seed: int, src_systems: list[int], reach_autopilot: bool) -> None:
        self.rng = np.random.default_rng(seed)
        self.src_systems = src_systems
        # False: never address the autopilot (1, 1) nor broadcast, so the fuzz cannot change the
        # vehicle's mission behind the daemon's back; the daemon itself is still fuzzed fully.
        self.reach_autopilot = reach_autopilot
        self.classes = sorted(mavlink.mavlink_map.values(), key=lambda c: c.msgname)
        self.interesting = [c for c in self.classes if c.msgname in _INTERESTING]
        self.valid = 0

    def _value(self, ftype: str) -> object:
        rng = self.rng
        if ftype in ("float", "double"):
            return float(rng.choice([math.nan, math.inf, -math.inf, 0.0, rng.normal() * 1e7, rng.normal()]))
        low, high = _INT_RANGES[ftype]
        if rng.random() < 0.3:
            return int(rng.choice([low, high - 1, 0, 1]))
        return int(rng.integers(low, high, dtype=np.int64 if high <= 2**63 else np.uint64))

    def message(self) -> object:
        pool = self.interesting if self.rng.random() < 0.5 else self.classes
        cls = pool[int(self.rng.integers(len(pool)))]
        args = []
        for name, ftype, length in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths):
            if ftype == "char":
                args.append(bytes(self.rng.integers(0, 256, size=max(length, 1), dtype=np.uint8)))
            elif length:
                args.append([self._value(ftype) for _ in range(length)])
            elif name == "target_system":
                others = int(self.rng.integers(2, 256))
                args.append(int(self.rng.choice([1, 1, 1, 0, others] if self.reach_autopilot else [1, 1, 1, others])))
            elif name == "target_component":
                args.append(int(self.rng.choice([195, 195, 1, 0, int(self.rng.integers(256))]
                                                if self.reach_autopilot else [195])))
            else:
                args.append(self._value(ftype))
        return cls(*args)

    def frame(self) -> bytes:
        mav = mavlink.MAVLink(None, int(self.rng.choice(self.src_systems)), int(self.rng.integers(256)))
        mav.seq = int(self.rng.integers(256))
        while True:
            try:
                raw = self.message().pack(mav)
                break
            except Exception:  # a random value pymavlink cannot pack: draw another message
                continue
        kind = self.rng.random()
        if kind < 0.6:
            self.valid += 1
            return raw
        if kind < 0.7:  # truncated
            return raw[:int(self.rng.integers(1, len(raw)))]
        if kind < 0.8:  # bad CRC / corrupted payload
            b = bytearray(raw)
            i = int(self.rng.integers(1, len(b)))
            b[i] ^= int(self.rng.integers(1, 256))
            return bytes(b)
        if kind < 0.9:  # garbage
            return bytes(self.rng.integers(0, 256, size=int(self.rng.integers(1, 300)), dtype=np.uint8))
        self.valid += 1  # a frame with garbage around it
        return bytes(self.rng.integers(0, 256, size=5, dtype=np.uint8)) + raw + b"\xfd\x09"


def blast(port: int, fuzzer: Fuzzer, count: int, stop: threading.Event) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for i in range(count):
            if stop.is_set():
                return
            sock.sendto(fuzzer.frame(), ("127.0.0.1", port))
            if i % 25 == 24:
                time.sleep(0.004)  # paced, so the kernel's socket buffer does not drop most of it
    finally:
        sock.close()


def accept_after(gcs: GcsClient, vehicle: MockVehicle, state_dir, log_path, phase: str) -> None:
    """After a fuzz phase a valid request ends ACCEPTED and the vehicle holds what was planned."""
    time.sleep(1.5)  # the real vehicle's next home, landed state and position replace any fuzzed ones
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        r = gcs.request_plan(goal((15, 40, 20)), timeout_s=TIMEOUT_S)
        if r.accepted or time.monotonic() > deadline:
            break
        assert r.reason in (Reason.NO_POSITION, Reason.NO_VEHICLE, Reason.START_INVALID, Reason.BUSY,
                            Reason.UPLOAD_FAILED, Reason.UPLOAD_TIMEOUT, Reason.VERIFY_MISMATCH), (phase, r)
        time.sleep(0.5)
    assert r.accepted, (phase, r, log_path.read_text(errors="replace")[-3000:])
    assert not differences(vehicle, state_dir), phase


def test_fuzzed_links_never_crash_nor_accept_a_mission_not_held(tmp_path):
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{ap_port}")).start()
    log_path = tmp_path / "daemon.log"
    state_dir = tmp_path / "state"
    daemon = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{ap_port}", "--gcs", f"udpin://127.0.0.1:{gcs_port}",
                           "--map", str(MAP), "--planner", "visibility"], log_path,
                          env={**os.environ, "STATE_DIRECTORY": str(state_dir)})
    gcs = GcsClient(f"udpout://127.0.0.1:{gcs_port}").start()
    stop = threading.Event()
    try:
        gcs.wait_heartbeat(1, 195, TIMEOUT_S)
        gcs.wait_heartbeat(1, 1, TIMEOUT_S)
        gcs_fuzz = Fuzzer(2026, [255, 254, 1, 42, 0], reach_autopilot=False)
        # Another local program on the UDP autopilot port, claiming to be the vehicle: dropped by address.
        hostile = Fuzzer(7, [1], reach_autopilot=True)
        for phase, port, fuzzer in (("gcs", gcs_port, gcs_fuzz), ("autopilot_foreign", ap_port, hostile)):
            thread = threading.Thread(target=blast, args=(port, fuzzer, FRAMES_PER_LINK, stop))
            thread.start()
            while thread.is_alive():  # requests while the fuzz runs
                try:
                    r = gcs.request_plan(goal((46, 10, 10)), timeout_s=10.0)
                except GcsError:
                    continue  # a lost final under the flood is no failure; a false ACCEPTED is
                if r.accepted:
                    diffs = differences(vehicle, state_dir)
                    assert not diffs, f"{phase}: ACCEPTED for a mission the vehicle does not hold: {diffs[:3]}"
            thread.join()
            assert daemon.poll() is None, log_path.read_text(errors="replace")[-3000:]
            accept_after(gcs, vehicle, state_dir, log_path, phase)
    finally:
        stop.set()
        gcs.close()
        rc = stop_daemon(daemon)
        vehicle.stop()
    assert rc == 0, log_path.read_text(errors="replace")[-3000:]
    stopping = log_events(log_path, "stopping")
    links = stopping[-1]["links"]
    # The daemon really read the fuzz: most of the valid frames sent arrived and were decoded.
    assert links["gcs"]["frames_in"] >= 0.8 * gcs_fuzz.valid, links
    assert links["gcs"]["bad_in"] > 1000 and links["autopilot"]["bad_in"] > 1000, links
    assert links["autopilot"]["frames_in"] >= 0.8 * hostile.valid, links
    # ... and every frame of the foreign sender was dropped by address, none believed.
    assert stopping[-1]["autopilot_frames_dropped"]["foreign_peer"] >= 0.8 * hostile.valid, stopping[-1]
    # Replies and logs stay bounded: refusals are limited per sender and for all, repeats folded.
    daemon_texts = [t for sysid, comp, t in gcs.statustexts if (sysid, comp) == (1, 195)]
    assert len(daemon_texts) < 2000, len(daemon_texts)
    assert stopping[-1]["replies_not_sent"] > 100, stopping[-1]
    text = log_path.read_text(errors="replace")
    refusal_lines = [e for e in log_events(log_path) if e.get("event") in ("request_final", "reply_not_sent")
                     and "job_id" not in e]
    assert len(refusal_lines) < 100, len(refusal_lines)
    assert "Traceback" not in text and "message_error" not in text
    assert "\ufffd" not in text  # nothing undecodable reached the log (hostile STATUSTEXT)
