"""Time and memory of refusing hostile input: every case of tests/hostile_cases.py in its own process.

Each case runs `arrt-mav ...` as a fresh process (the whole command: interpreter start, imports,
reading, refusing) under /usr/bin/time: wall seconds and peak RSS. Targets: <= 2 s and <= 300 MB per case. Writes
out/hostile-input.csv and out/hostile-input.md and prints the table.

    .venv/bin/python benchmarks/bench_hostile_input.py [--seed 19] [--filter TEXT]
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from hostile_cases import hostile_cases  # noqa: E402

TARGET_S = 2.0
TARGET_MB = 300.0


def run_case(case, folder: Path) -> dict:
    argv, expect = case.materialise(folder)
    measured = folder / "time.txt"
    command = ["/usr/bin/time", "-f", TIME_FORMAT, "-o", str(measured), sys.executable, "-m", "arrt_mav.cli", *argv]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=folder, timeout=120)
    wall_s, peak_kb, cpu_s = _measured(measured)
    lines = proc.stderr.splitlines()
    ok = (proc.returncode == 2 and len(lines) == 1 and all(e in lines[0] for e in expect)
          and "Traceback" not in proc.stderr and proc.stdout == "")
    return {"case": case.name, "exit": proc.returncode, "wall_s": wall_s, "cpu_s": cpu_s, "peak_mb": peak_kb / 1024.0,
            "one_line": ok, "message": lines[0][:160] if lines else ""}


TIME_FORMAT = "%e %M %U %S"  # wall s, peak RSS KiB, user s, system s


def _measured(path: Path) -> tuple[float, int, float]:
    wall, peak, user, system = path.read_text().split()[-4:]
    return float(wall), int(peak), float(user) + float(system)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=19, help="seed of the case generator (default 19)")
    parser.add_argument("--filter", default="", help="only cases whose name contains TEXT")
    parser.add_argument("--out", type=Path, default=REPO / "out", help="folder for the results (default out/)")
    args = parser.parse_args(argv)
    cases = [c for c in hostile_cases(args.seed) if args.filter in c.name]
    with tempfile.TemporaryDirectory() as tmp:  # the start-up alone: interpreter, imports, the parser
        measured = Path(tmp) / "time.txt"
        subprocess.run(["/usr/bin/time", "-f", TIME_FORMAT, "-o", str(measured), sys.executable, "-m", "arrt_mav.cli",
                        "--version"], capture_output=True, check=True)
        startup_s, startup_kb, startup_cpu_s = _measured(measured)
    startup = (f"start-up alone (`arrt-mav --version`): {startup_s:.2f} s wall, {startup_cpu_s:.2f} s CPU, "
               f"{startup_kb / 1024:.0f} MB; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(startup, file=sys.stderr)
    rows = []
    for i, case in enumerate(cases, 1):
        with tempfile.TemporaryDirectory() as tmp:
            row = run_case(case, Path(tmp))
        rows.append(row)
        print(f"[{i}/{len(cases)}] {row['wall_s']:.2f} s ({row['cpu_s']:.2f} s CPU) {row['peak_mb']:.0f} MB exit {row['exit']} "
              f"{'ok' if row['one_line'] else 'WRONG'}  {case.name}", file=sys.stderr, flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "hostile-input.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    walls = sorted(r["wall_s"] for r in rows)
    cpus = sorted(r["cpu_s"] for r in rows)
    peaks = sorted(r["peak_mb"] for r in rows)
    slow = [r for r in rows if r["wall_s"] > TARGET_S or r["peak_mb"] > TARGET_MB]
    wrong = [r for r in rows if not r["one_line"]]
    summary = (f"{len(rows)} cases (seed {args.seed}): wall median {walls[len(walls) // 2]:.2f} s, max {walls[-1]:.2f} s; "
               f"CPU median {cpus[len(cpus) // 2]:.2f} s, max {cpus[-1]:.2f} s; "
               f"peak RSS median {peaks[len(peaks) // 2]:.0f} MB, max {peaks[-1]:.0f} MB; "
               f"{len(slow)} over {TARGET_S:g} s or {TARGET_MB:g} MB; {len(wrong)} not exit 2 with one line")
    table = ["| case | exit | wall s | CPU s | peak MB | the line |", "|---|---|---|---|---|---|"]
    table += [f"| {r['case']} | {r['exit']} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {r['peak_mb']:.0f} | "
              f"{r['message'].replace('|', '/')} |" for r in rows]
    (args.out / "hostile-input.md").write_text(summary + "\n\n" + startup + "\n\n" + "\n".join(table) + "\n")
    print(summary)
    print(startup)
    for r in slow + wrong:
        print(f"  {r['case']}: {r['wall_s']:.2f} s ({r['cpu_s']:.2f} s CPU), {r['peak_mb']:.0f} MB, exit {r['exit']}: {r['message']}")
    return 0 if not wrong else 1


if __name__ == "__main__":
    sys.exit(main())
