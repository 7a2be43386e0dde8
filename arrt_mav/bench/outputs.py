"""The files a benchmark grid writes: runs.csv, the tables, the ranking, best paths, figures, summary."""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Sequence
from pathlib import Path

from arrt_mav.bench import tables
from arrt_mav.bench.records import BenchResult, RunRecord

CSV_COLUMNS: tuple[str, ...] = (
    "map", "vehicle", "algorithm", "population", "iterations", "run", "seed", "status",
    "cost", "time_s", "collision_free", "endpoints_ok", "optimum", "ratio",
    "cost_reported", "path_points", "refine", "time_limit_s", "error",
)  # fmt: skip


def _num(x: float | None) -> str:
    if x is None:
        return ""
    return repr(float(x)) if math.isfinite(x) else ("inf" if x > 0 else "nan" if math.isnan(x) else "-inf")


def csv_row(r: RunRecord) -> dict[str, str]:
    return {
        "map": r.map_name,
        "vehicle": r.vehicle_id,
        "algorithm": r.algorithm,
        "population": str(r.population),
        "iterations": str(r.iterations),
        "run": str(r.run),
        "seed": str(r.seed),
        "status": r.status,
        "cost": _num(r.cost_m),
        "time_s": f"{r.time_s:.6f}",
        "collision_free": str(r.collision_free).lower(),
        "endpoints_ok": str(r.endpoints_ok).lower(),
        "optimum": _num(r.optimum_m),
        "ratio": _num(r.ratio),
        "cost_reported": _num(r.cost_reported_m),
        "path_points": str(r.path_points),
        "refine": "" if r.refine is None else str(r.refine).lower(),
        "time_limit_s": "" if r.time_limit_s is None else f"{r.time_limit_s:.6f}",
        "error": r.error,
    }


def write_runs_csv(records: Sequence[RunRecord], path: Path) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        for r in records:
            writer.writerow(csv_row(r))
    return path


def write_outputs(result: BenchResult, out_dir: Path, figures: bool = True, progress: bool = False) -> list[Path]:
    """runs.csv, table_<map>.md, ranking.md, summary.md, best_paths.json and (optionally) figures/."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_runs_csv(result.records, out_dir / "runs.csv")]
    for map_name in result.maps:
        path = out_dir / f"table_{map_name}.md"
        path.write_text(tables.render_map_table(result, map_name))
        files.append(path)
    (out_dir / "ranking.md").write_text(tables.render_ranking(result))
    files.append(out_dir / "ranking.md")
    files.append(tables.write_best_paths_json(result, out_dir / "best_paths.json"))
    if figures:
        # Lazy for start-up: figures loads matplotlib, which a --no-figures run never needs.
        from arrt_mav.bench import figures as figs

        t0 = time.perf_counter()
        files += figs.write_all_figures(result, out_dir / "figures")
        figures_s = time.perf_counter() - t0
    else:
        figures_s = 0.0
    result.out_dir = out_dir
    result.files = files
    summary = out_dir / "summary.md"
    summary.write_text(tables.render_summary(result, figures_s))
    result.files.append(summary)
    return result.files
