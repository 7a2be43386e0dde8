"""Every ground station can ask: `arrt-mav request` and the MAVProxy module (MAVProxy 1.8.75 from
PyPI) end ACCEPTED against a daemon and the mock vehicle, with signing off and on; a refusal is
printed with its reason and is not exit 0."""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from daemon_rig import ROOT, differences, map_goal, spawn_daemon, stop_daemon

from arrt_mav.mavlink.gcs_client import GcsClient
from arrt_mav.mavlink.signing import passphrase_key
from arrt_mav.sim.config import MockVehicleConfig
from arrt_mav.sim.endpoint import free_udp_port
from arrt_mav.sim.vehicle import MockVehicle
from arrt_mav.world import load_mission

MAP = ROOT / "missions" / "paper-small.yaml"
MISSION = load_mission(MAP)
TIMEOUT_S = 120.0
PASSPHRASE = "arrt-test-passphrase"  # one word: MAVProxy's `signing key` takes its first argument only


class Rig:
    """Mock vehicle + daemon; served one request (warm, position known) before the clients ask."""

    def __init__(self, tmp: Path, signed: bool) -> None:
        self.ap_port, self.gcs_port = free_udp_port(), free_udp_port()
        self.tmp = tmp
        self.state_dir = tmp / "state"
        self.vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{self.ap_port}")).start()
        self.key_file = None
        extra = []
        if signed:
            self.key_file = tmp / "gcs.key"
            self.key_file.write_text(passphrase_key(PASSPHRASE).hex() + "\n")
            self.key_file.chmod(0o600)
            extra = ["--signing-key", str(self.key_file)]
        self.log_path = tmp / "daemon.log"
        self.proc = spawn_daemon(["--autopilot", f"udpin://127.0.0.1:{self.ap_port}", "--gcs",
                                  f"udpin://127.0.0.1:{self.gcs_port}", "--map", str(MAP), "--planner", "visibility",
                                  *extra], self.log_path, env={**os.environ, "STATE_DIRECTORY": str(self.state_dir)})
        key = passphrase_key(PASSPHRASE) if signed else None
        with GcsClient(f"udpout://127.0.0.1:{self.gcs_port}", system_id=250, signing_key=key) as gcs:
            r = gcs.request_plan_when_vehicle_known(self.goal((46, 10, 10)), wait_s=TIMEOUT_S, timeout_s=TIMEOUT_S)
        assert r.accepted, (r, self.log_path.read_text()[-2000:])

    def goal(self, enu):
        return map_goal(enu, MISSION.origin)

    def request(self, *args: str) -> subprocess.CompletedProcess:
        key = ["--signing-key", str(self.key_file)] if self.key_file else []
        return subprocess.run([sys.executable, "-m", "arrt_mav.cli", "request", "--url",
                               f"udpout://127.0.0.1:{self.gcs_port}", *key, *args],
                              cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S + 30)

    def stop(self) -> None:
        stop_daemon(self.proc)
        self.vehicle.stop()


@pytest.fixture(scope="module", params=[False, True], ids=["unsigned", "signed"])
def rig(request, tmp_path_factory):
    r = Rig(tmp_path_factory.mktemp("signed" if request.param else "unsigned"), request.param)
    yield r
    r.stop()


def test_request_cli_goal_in_degrees_is_accepted(rig):
    lat, lon, alt = rig.goal((50, 50, 50))
    done = rig.request("--lat", f"{lat:.8f}", "--lon", f"{lon:.8f}", "--alt", f"{alt:.3f}")
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert done.stdout.startswith("ACCEPTED OK 0") and "progress" in done.stderr
    assert differences(rig.vehicle, rig.state_dir) == []


def test_request_cli_map_goal_with_via_points_is_accepted(rig):
    done = rig.request("--xyz", "15", "40", "20", "--via", "46,10,10")
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert "ACCEPTED" in done.stdout
    assert differences(rig.vehicle, rig.state_dir) == []


def test_request_cli_refusal_says_why_and_is_not_exit_0(rig):
    done = rig.request("--xyz", "500", "500", "500")
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert done.stdout.startswith("DENIED OUT_OF_BOUNDS 4") and "outside map" in done.stdout


def test_request_cli_31010_to_component_191_of_an_old_daemon_is_refused_by_a_new_one(rig):
    # The new daemon is 195: a request to 191 is another component's and gets no answer (exit 4).
    done = rig.request("--xyz", "15", "40", "20", "--component", "191", "--command", "31010", "--timeout", "3")
    assert done.returncode == 4, (done.stdout, done.stderr)


# ------------------------------------------------------------------ MAVProxy


class MavProxy:
    """mavproxy.py on the daemon's GCS link, fed console commands on stdin."""

    def __init__(self, rig: Rig) -> None:
        cmds = ["module load arrt_mav.mavlink.mavproxy"]
        if rig.key_file is not None:
            cmds[:0] = ["module load signing", f"signing key {PASSPHRASE}"]  # MAVProxy's own signing
        exe = Path(sys.executable).with_name("mavproxy.py")
        self.proc = subprocess.Popen(
            [sys.executable, str(exe), f"--master=udpout:127.0.0.1:{rig.gcs_port}", "--source-system=254",
             "--target-system=1", "--default-modules=", "--nowait", f"--state-basedir={rig.tmp}",
             f"--logfile={rig.tmp / 'mav.tlog'}", f"--cmd={'; '.join(cmds)}"],
            cwd=rig.tmp, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)})
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def command(self, text: str) -> None:
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def wait_for(self, needle: str, timeout_s: float = TIMEOUT_S) -> str:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                continue
            self.seen.append(line)
            if needle in line:
                return line
        raise AssertionError(f"{needle!r} not printed; MAVProxy said:\n" + "\n".join(self.seen[-40:]))

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(timeout=20)


def test_mavproxy_module_plans_and_reports_status(rig):
    pytest.importorskip("MAVProxy")
    mp = MavProxy(rig)
    try:
        mp.wait_for("Loaded module arrt_mav.mavlink.mavproxy", 60)
        lat, lon, alt = rig.goal((15, 40, 20))
        mp.command(f"arrt plan {lat:.8f} {lon:.8f} {alt:.3f}")
        final = mp.wait_for(" ACCEPTED OK 0")
        assert final.startswith("arrt: req ")
        mp.command("arrt status")
        status = mp.wait_for("arrt: daemon")
        assert "heard" in status and "ACCEPTED OK 0" in status
        mp.command("arrt plan 0 0 nope")
        mp.wait_for("usage: arrt plan")
    finally:
        mp.close()
    assert differences(rig.vehicle, rig.state_dir) == []
