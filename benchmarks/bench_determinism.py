"""Same mission, same seed, same route: on a quiet machine, beside busy processes, at 30 % of a core,
and from an empty numba cache.

    python benchmarks/bench_determinism.py                          # missions/hard-warehouse.yaml
    python benchmarks/bench_determinism.py --old /tmp/old --mission missions/hard-corridors.yaml

Each condition runs `arrt-mav plan MISSION --json` in a fresh process; the routes (every
vehicle's stations) are compared by a digest. Conditions: "quiet" (as the machine is), "2 busy
processes" (two `while 1: pass` beside it), "30 % of a core" (taskset + cgroup v1 quota, as in
bench_companion.py), "empty numba cache" (compiles while it plans). `--old DIR` runs the same for
another checkout. Writes out/bench-determinism.json and .md.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_companion import SlowCpu, tree_env  # noqa: E402

BURN = "while 1: pass"


def plan(tree: Path, mission: str, cache: Path, slow: SlowCpu | None = None, timeout_s: float = 1800.0) -> dict:
    cmd = [sys.executable, "-m", "arrt_mav.cli", "plan", mission, "--json"]
    if slow is not None:
        cmd = slow.wrap(cmd)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, env=tree_env(tree, cache), capture_output=True, text=True, timeout=timeout_s)
    wall = time.perf_counter() - t0
    try:
        doc = json.loads(proc.stdout)
    except json.JSONDecodeError:
        return {"wall_s": wall, "exit": proc.returncode, "digest": None, "vehicles": proc.stderr[-300:]}
    routes = [[v["id"], v["status"], v["stations"]] for v in doc["vehicles"]]
    digest = hashlib.sha256(json.dumps(routes).encode()).hexdigest()[:12]
    return {"wall_s": round(wall, 2), "exit": proc.returncode, "digest": digest,
            "vehicles": {v["id"]: {"status": v["status"], "cost": v["cost"], "no_path_reason": v.get("no_path_reason"),
                                   "reason": v["reason"]} for v in doc["vehicles"]}}


def conditions(tree: Path, mission: str, cold: bool = True) -> dict:
    warm_cache = Path(tempfile.mkdtemp(prefix="numba-warm-"))
    plan(tree, mission, warm_cache)  # fills the cache for the warm conditions
    out = {"quiet": plan(tree, mission, warm_cache)}
    burners = [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(2)]
    try:
        out["2 busy processes"] = plan(tree, mission, warm_cache)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    try:
        slow = SlowCpu(30)
    except OSError as exc:  # not root: no cgroup
        out["30 % of a core"] = {"skipped": str(exc)}
    else:
        try:
            out["30 % of a core"] = plan(tree, mission, warm_cache, slow)
        finally:
            slow.close()
    if cold:
        cold_cache = Path(tempfile.mkdtemp(prefix="numba-cold-"))
        out["empty numba cache"] = plan(tree, mission, cold_cache)
        shutil.rmtree(cold_cache, ignore_errors=True)
    shutil.rmtree(warm_cache, ignore_errors=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mission", default="missions/hard-warehouse.yaml")
    parser.add_argument("--old", type=Path, help="another checkout to run beside this one")
    parser.add_argument("--no-cold", action="store_true", help="leave out the empty-cache condition")
    parser.add_argument("--json", type=Path, default=ROOT / "out" / "bench-determinism.json")
    args = parser.parse_args(argv)
    trees = {"this tree": ROOT, **({f"old ({args.old})": args.old.resolve()} if args.old else {})}
    results = {}
    for name, tree in trees.items():
        results[name] = conditions(tree, args.mission, cold=not args.no_cold)
        print(name, json.dumps(results[name], indent=1), flush=True)
    lines = [f"`arrt-mav plan {args.mission} --json`, routes compared by digest", "",
             "| condition | " + " | ".join(trees) + " |", "|---|" + "---|" * len(trees)]
    for cond in results["this tree"]:
        cells = []
        for name in trees:
            r = results[name][cond]
            if "skipped" in r:
                cells.append("skipped")
                continue
            vehicles = ", ".join(f"{vid} {v['status']}" + (f" ({v['cost']:.2f} m)" if v["cost"] else
                                                           f" ({v.get('no_path_reason') or v['reason']})")
                                 for vid, v in r["vehicles"].items()) if isinstance(r["vehicles"], dict) else r["vehicles"]
            cells.append(f"route {r['digest']}: {vehicles}; {r['wall_s']} s")
        lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    for name in trees:
        digests = {r["digest"] for r in results[name].values() if "digest" in r}
        if None in digests:
            verdict = "no route in some condition (see the table)"
        else:
            verdict = "the same route in every condition" if len(digests) == 1 else f"{len(digests)} different routes"
        lines.append(f"\n{name}: {verdict}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(results, indent=1))
    args.json.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
