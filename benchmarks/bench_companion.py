"""The companion-computer benchmark: cold start, footprint and a run of requests on a slow CPU.

    python benchmarks/bench_companion.py                       # this tree, full core and 30 % of one
    python benchmarks/bench_companion.py --old /tmp/old        # the same figures for another checkout beside
    python benchmarks/bench_companion.py --quota 30 --requests 20 --json out/bench-companion.json

Measures, each in fresh processes started the way a user starts them:

* the CLI: `--version`, `--help`, a missing mission file (wall s, peak RSS MB), and
  `plan missions/paper-small.yaml --vehicle uav1` from an empty numba cache (cold) and again
  (warm): wall s, CPU s, peak RSS MB;
* the daemon beside the mock vehicle, both confined to one core (taskset) and to `--quota` % of
  it (a cgroup v1 CPU quota, DESIGN.md §5; 100 = no quota), from an empty numba cache: seconds
  to READY=1 (read from its NOTIFY_SOCKET), the first request's outcome (sent as soon as the
  daemon heartbeats) and latency, then `--requests` requests in a row (each must be ACCEPTED),
  then the daemon's and its worker's CPU over `--idle-s` idle seconds and their PSS.

`--old DIR` runs every figure for a second checkout (e.g. `git worktree add /tmp/old c06ec88`)
with this tree's Python packages, PYTHONPATH=DIR, side by side. Results go to out/ (JSON and a
markdown table). Requires root for the cgroup (without it the quota runs are skipped).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CGROUP_CPU = Path("/sys/fs/cgroup/cpu")
CGROUP_PERIOD_US = 100_000
GOALS_ENU_M = ((50.0, 50.0, 50.0), (46.0, 10.0, 10.0), (15.0, 40.0, 20.0), (5.0, 45.0, 10.0), (48.0, 30.0, 20.0))  # free, room to land below


@dataclass
class Run:
    wall_s: float
    cpu_s: float
    max_rss_mb: float
    returncode: int


def run_measured(cmd: list[str], env: dict, cwd: Path, timeout_s: float = 1800.0) -> Run:
    """One command's wall time, CPU (user + system, its children included) and peak RSS."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = t0 + timeout_s
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            proc.kill()
        time.sleep(0.005)
    return Run(time.perf_counter() - t0, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0,
               os.waitstatus_to_exitcode(status))


class SlowCpu:
    """A cgroup v1 CPU quota (`percent` of one core) plus taskset to core 0 for the processes
    started through `wrap`; `percent` 100 = taskset alone."""

    def __init__(self, percent: int) -> None:
        self.percent = percent
        self.group: Path | None = None
        if percent < 100:
            self.group = CGROUP_CPU / f"arrt-bench-{os.getpid()}"
            self.group.mkdir()
            (self.group / "cpu.cfs_period_us").write_text(str(CGROUP_PERIOD_US))
            (self.group / "cpu.cfs_quota_us").write_text(str(CGROUP_PERIOD_US * percent // 100))

    def wrap(self, cmd: list[str]) -> list[str]:
        taskset = ["taskset", "-c", "0"]
        if self.group is None:
            return taskset + cmd
        return ["sh", "-c", f'echo $$ > {self.group}/tasks; exec "$@"', "sh", *taskset, *cmd]

    def close(self) -> None:
        if self.group is None:
            return
        for pid in (self.group / "tasks").read_text().split():
            try:
                (CGROUP_CPU / "tasks").write_text(pid)
            except OSError:
                pass  # already gone
        self.group.rmdir()


def tree_env(tree: Path, numba_cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NOTIFY_SOCKET", "PYTHONPATH")}
    env["NUMBA_CACHE_DIR"] = str(numba_cache)
    if tree != ROOT:
        env["PYTHONPATH"] = str(tree)
    return env


def cli_figures(tree: Path) -> dict:
    cache = Path(tempfile.mkdtemp(prefix="numba-cold-"))
    env = tree_env(tree, cache)
    cli = [sys.executable, "-m", "arrt_mav.cli"]
    out = {}
    for label, args in (("--version", ["--version"]), ("--help", ["--help"]),
                        ("missing mission file", ["plan", "no-such-mission.yaml"])):
        out[label] = asdict(run_measured(cli + args, env, tree))
    plan = cli + ["plan", "missions/paper-small.yaml", "--vehicle", "uav1"]
    out["plan cold (empty numba cache)"] = asdict(run_measured(plan, env, tree))
    out["plan warm"] = asdict(run_measured(plan, env, tree))
    shutil.rmtree(cache, ignore_errors=True)
    return out


@dataclass
class DaemonRun:
    quota_percent: int
    ready_s: float | None = None  # start -> READY=1
    first_reply: str = ""  # the reply to the request sent as soon as the daemon heartbeats
    first_reply_s: float | None = None  # its latency
    first_accepted_s: float | None = None  # start -> the first ACCEPTED request
    requests: list[dict] = field(default_factory=list)  # the run of requests after that
    idle_cpu_percent: float | None = None  # daemon + worker, of one core
    pss_mb: float | None = None  # daemon + worker, idle
    accepted: int = 0
    failed: int = 0


def _reply(r: object) -> dict:
    return {"reply": f"{r.result_name} {r.reason_name()}", "accepted": bool(r.accepted), "latency_s": r.latency_s,
            "text": r.texts[-1] if r.texts else ""}


def _pss_mb(pid: int) -> float:
    total_kb = 0
    for p in [pid, *_children(pid)]:
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total_kb += int(line.split()[1])
        except OSError:
            pass
    return total_kb / 1024.0


def _children(pid: int) -> list[int]:
    try:
        kids = [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []
    return kids + [g for k in kids for g in _children(k)]


def _cpu_s(pid: int) -> float:
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for p in [pid, *_children(pid)]:
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / ticks
        except OSError:
            pass
    return total


def daemon_component(tree: Path) -> int:
    """The MAVLink component id the tree's daemon answers as (195 now, 191 in older trees)."""
    text = (tree / "arrt_mav" / "mavlink" / "links.py").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("COMPONENT_ID"))
    return 195 if "PATHPLANNER" in line else 191


def daemon_figures(tree: Path, quota_percent: int, requests: int, idle_s: float, wait_s: float) -> DaemonRun:
    from arrt_mav.frames import enu_to_geodetic
    from arrt_mav.mavlink.gcs_client import GcsClient, GcsError
    from arrt_mav.mavlink.requests import Reason
    from arrt_mav.sim.endpoint import free_udp_port
    from arrt_mav.world import load_mission

    import numpy as np

    mission = load_mission(ROOT / "missions" / "paper-small.yaml")
    goals = [tuple(float(v) for v in enu_to_geodetic(np.asarray(g), mission.origin)) for g in GOALS_ENU_M]
    cache = Path(tempfile.mkdtemp(prefix="numba-cold-"))
    work = Path(tempfile.mkdtemp(prefix="bench-companion-"))
    notify_path = work / "notify.sock"
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(notify_path))
    notify.setblocking(False)
    env = tree_env(tree, cache)
    slow = SlowCpu(quota_percent)
    result = DaemonRun(quota_percent)
    ap, gcs_port = free_udp_port(), free_udp_port()
    vehicle = subprocess.Popen(slow.wrap([sys.executable, "-m", "arrt_mav.cli", "mock-vehicle", "--connect",
                                          f"udpout://127.0.0.1:{ap}"]), cwd=ROOT,
                               env=tree_env(ROOT, cache), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    daemon = subprocess.Popen(slow.wrap([sys.executable, "-m", "arrt_mav.mavlink.daemon", "--autopilot",
                                         f"udpin://127.0.0.1:{ap}", "--gcs", f"udpin://127.0.0.1:{gcs_port}",
                                         "--map", str(tree / "missions" / "paper-small.yaml")]),
                              cwd=tree, env={**env, "NOTIFY_SOCKET": str(notify_path)},
                              stdout=subprocess.DEVNULL, stderr=(work / "daemon.log").open("w"))

    def ready() -> bool:
        if result.ready_s is None:
            try:
                while True:
                    if b"READY=1" in notify.recv(4096):
                        result.ready_s = time.monotonic() - t0
            except BlockingIOError:
                pass
        return result.ready_s is not None

    try:
        component = daemon_component(tree)
        with GcsClient(f"udpout://127.0.0.1:{gcs_port}", target_component=component) as gcs:
            gcs.wait_heartbeat(1, component, wait_s)
            first = gcs.request_plan(goals[0], timeout_s=wait_s)
            result.first_reply = f"{first.result_name} {first.reason_name()}"
            result.first_reply_s = first.latency_s
            end = t0 + wait_s
            k = 0
            while time.monotonic() < end:  # until one is accepted: what a GCS retrying sees
                ready()
                r = gcs.request_plan(goals[k % len(goals)], timeout_s=wait_s)
                if r.accepted:
                    result.first_accepted_s = time.monotonic() - t0
                    break
                if r.reason not in (Reason.WARMING_UP, Reason.NO_VEHICLE, Reason.NO_POSITION):
                    result.requests.append(_reply(r))
                    k += 1
                time.sleep(1.0)
            for k in range(requests):
                try:
                    r = gcs.request_plan(goals[(k + 1) % len(goals)], timeout_s=wait_s)
                except GcsError as exc:
                    result.requests.append({"reply": f"no reply: {exc}", "accepted": False, "latency_s": None})
                    continue
                result.requests.append(_reply(r))
            ready()
            cpu0 = _cpu_s(daemon.pid)
            time.sleep(idle_s)
            result.idle_cpu_percent = 100.0 * (_cpu_s(daemon.pid) - cpu0) / idle_s
            result.pss_mb = _pss_mb(daemon.pid)
    except GcsError as exc:
        result.requests.append({"reply": f"no reply: {exc}", "accepted": False, "latency_s": None})
    finally:
        daemon.terminate()
        try:
            daemon.wait(30)
        except subprocess.TimeoutExpired:
            daemon.kill()
        vehicle.terminate()
        vehicle.wait(30)
        slow.close()
        notify.close()
        shutil.rmtree(cache, ignore_errors=True)
    result.accepted = sum(1 for r in result.requests if r["accepted"])
    result.failed = len(result.requests) - result.accepted
    return result


def _fmt(v: float | None, unit: str = "") -> str:
    return "-" if v is None else f"{v:.2f}{unit}"


def table(results: dict) -> str:
    trees = list(results)
    lines = ["| figure | " + " | ".join(trees) + " |", "|---|" + "---|" * len(trees)]
    for label in results[trees[0]]["cli"] if all(results[t]["cli"] for t in trees) else []:
        cells = []
        for t in trees:
            r = results[t]["cli"][label]
            cells.append(f"{r['wall_s']:.2f} s wall, {r['cpu_s']:.1f} s CPU, {r['max_rss_mb']:.0f} MB (exit {r['returncode']})")
        lines.append(f"| `{label}` | " + " | ".join(cells) + " |")
    for k, run in enumerate(results[trees[0]]["daemon"]):
        q = run["quota_percent"]
        rows = {
            f"daemon at {q} % of a core: READY=1 after": lambda d: _fmt(d["ready_s"], " s"),
            f"daemon at {q} %: reply to a request sent at once": lambda d: f"{d['first_reply']} ({_fmt(d['first_reply_s'], ' s')})",
            f"daemon at {q} %: first ACCEPTED after start": lambda d: _fmt(d["first_accepted_s"], " s"),
            f"daemon at {q} %: requests then accepted": lambda d: f"{d['accepted']} of {d['accepted'] + d['failed']}",
            f"daemon at {q} %: median request latency": lambda d: _fmt(_median([r['latency_s'] for r in d['requests'] if r['latency_s'] is not None]), " s"),
            f"daemon at {q} %: idle CPU, daemon + worker": lambda d: _fmt(d["idle_cpu_percent"], " %"),
            f"daemon at {q} %: PSS, daemon + worker": lambda d: _fmt(d["pss_mb"], " MB"),
        }
        for label, cell in rows.items():
            lines.append(f"| {label} | " + " | ".join(cell(results[t]["daemon"][k]) for t in trees) + " |")
    return "\n".join(lines) + "\n"


def _median(values: list[float]) -> float | None:
    values = sorted(values)
    return values[len(values) // 2] if values else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--old", type=Path, help="another checkout to measure beside this one (e.g. /tmp/old)")
    parser.add_argument("--quota", type=int, nargs="+", default=[100, 30], help="CPU quotas, %% of one core")
    parser.add_argument("--requests", type=int, default=20, help="requests in a row after the first accepted one")
    parser.add_argument("--idle-s", type=float, default=10.0, help="idle seconds over which CPU is measured")
    parser.add_argument("--wait-s", type=float, default=900.0, help="longest wait for the daemon (hang guard)")
    parser.add_argument("--no-cli", action="store_true", help="the daemon figures only")
    parser.add_argument("--json", type=Path, default=ROOT / "out" / "bench-companion.json")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a stop still removes the cgroup and the processes
    if os.geteuid() != 0:
        args.quota = [q for q in args.quota if q >= 100]
    trees = {"this tree": ROOT, **({f"old ({args.old})": args.old.resolve()} if args.old else {})}
    results: dict = {}
    for name, tree in trees.items():
        print(f"== {name}", flush=True)
        results[name] = {"cli": {} if args.no_cli else cli_figures(tree), "daemon": []}
        for label, r in results[name]["cli"].items():
            print(f"  {label}: {r}", flush=True)
        for q in args.quota:
            run = daemon_figures(tree, q, args.requests, args.idle_s, args.wait_s)
            print(f"  daemon at {q} %: {asdict(run)}", flush=True)
            results[name]["daemon"].append(asdict(run))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(results, indent=1))
    md = args.json.with_suffix(".md")
    md.write_text(table(results))
    print(table(results))
    print(f"wrote {args.json} and {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
