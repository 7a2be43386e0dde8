"""Markdown tables from a BenchResult, in the layout of the paper's Tables 7-11.

Statistics per (map, vehicle, algorithm, config) are over the *valid* runs only (a path was
returned, it is collision-free and joins start to goal); the "Valid" column says how many of
the runs that was. Std is the sample standard deviation (ddof = 1, MATLAB's `std`).
Time is the mean wall-clock plan time of one run (one UAV), in this process.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arrt_mav.bench import paper_tables as paper
from arrt_mav.bench.records import BenchResult, Config, RunRecord

TIE_TOLERANCE_M = 0.005  # best costs within 5 mm of the lowest tie (bold, shared ranking cell): the tables show cm


@dataclass(frozen=True)
class CellStats:
    n_runs: int
    n_valid: int
    best: float
    worst: float
    mean: float
    std: float
    median: float
    mean_time_s: float
    median_time_s: float
    best_record: RunRecord | None


def cell_stats(records: Sequence[RunRecord]) -> CellStats:
    costs = np.array([r.cost_m for r in records if r.valid], dtype=float)
    times = np.array([r.time_s for r in records], dtype=float)
    valid = [r for r in records if r.valid]
    best_record = min(valid, key=lambda r: (r.cost_m, r.run)) if valid else None
    nan = math.nan
    return CellStats(
        n_runs=len(records),
        n_valid=len(costs),
        best=float(costs.min()) if len(costs) else nan,
        worst=float(costs.max()) if len(costs) else nan,
        mean=float(costs.mean()) if len(costs) else nan,
        std=float(costs.std(ddof=1)) if len(costs) > 1 else (0.0 if len(costs) else nan),
        median=float(np.median(costs)) if len(costs) else nan,
        mean_time_s=float(times.mean()) if len(times) else nan,
        median_time_s=float(np.median(times)) if len(times) else nan,
        best_record=best_record,
    )


def group_cells(result: BenchResult) -> dict[tuple[str, str, str, int, int], CellStats]:
    """(map, vehicle, algorithm, population, iterations) -> statistics of its runs."""
    groups: dict[tuple[str, str, str, int, int], list[RunRecord]] = {}
    for r in result.records:
        groups.setdefault((r.map_name, r.vehicle_id, r.algorithm, r.population, r.iterations), []).append(r)
    return {k: cell_stats(v) for k, v in groups.items()}


def is_paper_map(result: BenchResult, map_name: str) -> bool:
    """Only the paper's own missions get the paper's numbers beside ours."""
    mission = result.missions.get(map_name)
    return mission is not None and mission.name == f"paper-{map_name}" and map_name in paper.PAPER_MAPS


def label(algorithm: str) -> str:
    return paper.PAPER_LABELS.get(algorithm, algorithm)


def _f(x: float | None, digits: int = 2) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:.{digits}f}"


def _paper_num(x: float | None) -> str:
    if x is None:
        return "—"
    return f"{x:g}"


def _is_min(value: float, candidates: Sequence[float]) -> bool:
    finite = [c for c in candidates if math.isfinite(c)]
    return bool(finite) and math.isfinite(value) and value <= min(finite) + TIE_TOLERANCE_M


def render_map_table(result: BenchResult, map_name: str) -> str:
    """One map's table: per algorithm and config, best/worst/mean/std per UAV, best/optimum, paper best, time."""
    cells = group_cells(result)
    vehicles = result.vehicles[map_name]
    with_paper = is_paper_map(result, map_name)
    mission = result.missions[map_name]
    lines = [f"# {mission.name}: costs over {result.runs} runs (metres, Eq. 3)", ""]
    if with_paper:
        lines.append(
            f"Paper columns: Kiani et al. 2021, Table {paper.PAPER_TABLE_NUMBER[map_name]} (10 runs; Java on an i7-5500U)."
        )
    optima = ", ".join(f"{v} {_f(result.optima_m.get((map_name, v)))}" for v in vehicles)
    lines += [
        f"Reference optimum (visibility graph): {optima}.",
        f"Mode: {_mode(result)}. Bold: lowest best cost of its UAV and config.",
        "",
    ]
    head = ["Algorithm", "Pop", "Iter"]
    for v in vehicles:
        head += [f"{v} best", "worst", "mean", "std", "best/opt"] + (["paper best"] if with_paper else [])
    head += ["time (s)"] + (["paper time (s)"] if with_paper else []) + ["valid"]
    lines += ["| " + " | ".join(head) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(head))) + "|"]
    for config in result.configs:
        bests = {
            v: [cells[(map_name, v, a, *config)].best for a in result.algorithms if (map_name, v, a, *config) in cells]
            for v in vehicles
        }
        for algorithm in result.algorithms:
            row = [label(algorithm), str(config[0]), str(config[1])]
            stats = [cells.get((map_name, v, algorithm, *config)) for v in vehicles]
            if any(s is None for s in stats):
                continue
            paper_row = paper.paper_row(map_name, algorithm, *config) if with_paper else None
            for v, s in zip(vehicles, stats):
                best = _f(s.best)
                if _is_min(s.best, bests[v]):
                    best = f"**{best}**"
                opt = result.optima_m.get((map_name, v), math.nan)
                ratio = s.best / opt if math.isfinite(opt) and opt > 0 else math.nan
                row += [best, _f(s.worst), _f(s.mean), _f(s.std), _f(ratio, 3)]
                if with_paper:
                    pc = paper_row.cost(v) if paper_row else None
                    row.append(_paper_num(pc.best if pc else None))
            times = [r.time_s for r in result.records if r.map_name == map_name and r.algorithm == algorithm and r.config == config]
            row.append(_f(float(np.mean(times)), 3))
            if with_paper:
                row.append(_paper_num(paper_row.time_s if paper_row else None))
            row.append(f"{sum(s.n_valid for s in stats)}/{sum(s.n_runs for s in stats)}")
            lines.append("| " + " | ".join(row) + " |")
    lines += ["", "best/opt = our best over the reference optimum. Time = mean plan time of one run (one UAV)."]
    lines += _invalid_notes(result, map_name)
    return "\n".join(lines) + "\n"


def _invalid_notes(result: BenchResult, map_name: str) -> list[str]:
    bad = [r for r in result.records if r.map_name == map_name and not r.valid]
    if not bad:
        return ["All runs returned a collision-free path from start to goal."]
    counts: dict[tuple[str, str], int] = {}
    for r in bad:
        why = r.status if r.status != "ok" else ("collides" if not r.collision_free else "wrong endpoints")
        counts[(r.algorithm, why)] = counts.get((r.algorithm, why), 0) + 1
    notes = ["", "Runs left out of the statistics:"]
    notes += [f"- {label(a)}: {n} × {why}" for (a, why), n in sorted(counts.items())]
    errors = sorted({r.error for r in bad if r.error})
    notes += [f"  - error: `{e}`" for e in errors[:5]]
    return notes


def _mode(result: BenchResult) -> str:
    mode = {None: "planner defaults", True: "refine on", False: "--paper (no post-optimisation)"}[result.refine]
    return mode + (f"; {result.time_limit_note}" if result.time_limit_note else "")


@dataclass(frozen=True)
class RankRow:
    algorithm: str
    wins: float  # cells won, a tie shared
    percent: float
    rank: int
    mean_best_ratio: float  # mean over cells of best / optimum


def ranking(result: BenchResult, algorithms: Sequence[str]) -> tuple[list[RankRow], int]:
    """Table 11: percent of (map, UAV, config) cells where an algorithm had the lowest best cost.

    A tie (within TIE_TOLERANCE_M) shares the cell (k winners get 1/k each), as the paper's
    Table 11 does with its integer costs. Returns the
    rows in rank order (competition ranking: 1, 2, 2, 4) and the number of cells.
    """
    cells = group_cells(result)
    wins = {a: 0.0 for a in algorithms}
    ratios: dict[str, list[float]] = {a: [] for a in algorithms}
    n_cells = 0
    for map_name in result.maps:
        for v in result.vehicles[map_name]:
            opt = result.optima_m.get((map_name, v), math.nan)
            for config in result.configs:
                bests = {a: cells[(map_name, v, a, *config)].best for a in algorithms if (map_name, v, a, *config) in cells}
                for a, b in bests.items():
                    if math.isfinite(b) and math.isfinite(opt) and opt > 0:
                        ratios[a].append(b / opt)
                values = list(bests.values())
                winners = [a for a, b in bests.items() if _is_min(b, values)]
                if not winners:
                    continue
                n_cells += 1
                for a in winners:
                    wins[a] += 1.0 / len(winners)
    percent = {a: 100.0 * w / n_cells if n_cells else 0.0 for a, w in wins.items()}
    ordered = sorted(algorithms, key=lambda a: (-round(percent[a], 6), list(algorithms).index(a)))
    rows = []
    for a in ordered:
        rank = 1 + sum(1 for b in algorithms if round(percent[b], 6) > round(percent[a], 6))
        mean_ratio = float(np.mean(ratios[a])) if ratios[a] else math.nan
        rows.append(RankRow(a, wins[a], percent[a], rank, mean_ratio))
    return rows, n_cells


def render_ranking(result: BenchResult) -> str:
    lines = ["# Ranking by best cost (the paper's Table 11)", "", f"Mode: {_mode(result)}.", ""]
    paper_algs = [a for a in result.algorithms if a in paper.PAPER_ALGORITHMS]
    extra = [a for a in result.algorithms if a not in paper.PAPER_ALGORITHMS]
    all_paper_maps = all(is_paper_map(result, m) for m in result.maps)
    groups = []
    if paper_algs:
        groups.append(("The paper's algorithms", paper_algs, True))
    if extra:
        groups.append(("All algorithms run", list(result.algorithms), False))
    for title, algs, show_paper in groups:
        rows, n_cells = ranking(result, algs)
        lines += [
            f"## {title}",
            "",
            f"Success rate = percent of the {n_cells} (map, UAV, config) cells where the algorithm had the lowest "
            "best cost (costs within 5 mm tie and share the cell). best/opt = mean over cells of best cost / reference optimum.",
            "",
        ]
        head = ["Algorithm", "Success rate (%)", "Rank", "Cells won", "best/opt"]
        if show_paper:
            head += ["paper success rate (%)", "paper rank"]
        lines += ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
        for r in rows:
            row = [label(r.algorithm), f"{r.percent:.2f}", str(r.rank), f"{r.wins:.2f}", _f(r.mean_best_ratio, 3)]
            if show_paper:
                p = paper.PAPER_TABLE11.get(r.algorithm)
                row += [f"{p[0]:.2f}", str(p[1])] if p else ["—", "—"]
            lines.append("| " + " | ".join(row) + " |")
        if show_paper and not (all_paper_maps and set(paper_algs) == set(paper.PAPER_ALGORITHMS)):
            lines += ["", "The paper ranked all 11 algorithms over 36 cells; this grid differs, so compare with care."]
        lines.append("")
    lines += render_ratio_comparison(result)
    return "\n".join(lines) + "\n"


def render_ratio_comparison(result: BenchResult) -> list[str]:
    """Mean over the paper cases of best/optimum and mean/optimum, ours next to the paper's."""
    cells = group_cells(result)
    lines = [
        "## Best and mean cost over the reference optimum, averaged over cases",
        "",
        "| Algorithm | Pop | Iter | best/opt | mean/opt | paper best/opt | paper mean/opt | valid |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for config in result.configs:
        for a in result.algorithms:
            ours_b, ours_m, pap_b, pap_m, n_valid, n_runs = [], [], [], [], 0, 0
            for map_name in result.maps:
                for v in result.vehicles[map_name]:
                    s = cells.get((map_name, v, a, *config))
                    opt = result.optima_m.get((map_name, v), math.nan)
                    if s is None:
                        continue
                    n_valid += s.n_valid
                    n_runs += s.n_runs
                    if math.isfinite(opt) and opt > 0 and s.n_valid:
                        ours_b.append(s.best / opt)
                        ours_m.append(s.mean / opt)
                    pc = paper.paper_cost(map_name, v, a, *config) if is_paper_map(result, map_name) else None
                    if pc is not None and math.isfinite(opt) and opt > 0:
                        pap_b.append(pc.best / opt)
                        pap_m.append(pc.mean / opt)

            def mean(xs: list[float]) -> str:
                return _f(float(np.mean(xs)), 3) if xs else "—"

            lines.append(
                f"| {label(a)} | {config[0]} | {config[1]} | {mean(ours_b)} | {mean(ours_m)} | "
                f"{mean(pap_b)} | {mean(pap_m)} | {n_valid}/{n_runs} |"
            )
    return lines + [""]


def write_best_paths_json(result: BenchResult, path: Path) -> Path:
    """The best valid run of each (map, config, algorithm, vehicle), with its stations and seed."""
    cells = group_cells(result)
    out: dict[str, dict[str, dict[str, dict[str, object]]]] = {}
    for (map_name, v, a, pop, it), s in cells.items():
        rec = s.best_record
        entry: dict[str, object] = {"cost": None, "run": None, "seed": None, "stations": []}
        if rec is not None:
            entry = {"cost": rec.cost_m, "run": rec.run, "seed": rec.seed, "stations": [list(p) for p in rec.path_m]}
        out.setdefault(map_name, {}).setdefault(f"{pop}x{it}", {}).setdefault(a, {})[v] = entry
    path.write_text(json.dumps(out, indent=1))
    return path


def render_summary(result: BenchResult, figures_s: float = 0.0) -> str:
    n = len(result.records)
    n_valid = sum(r.valid for r in result.records)
    by_status: dict[str, int] = {}
    for r in result.records:
        key = r.status if r.status != "ok" or r.valid else "ok but invalid"
        by_status[key] = by_status.get(key, 0) + 1
    configs = ", ".join(f"{p}x{i}" for p, i in result.configs)
    lines = [
        "# Benchmark summary",
        "",
        f"- maps: {', '.join(result.maps)}; algorithms: {', '.join(result.algorithms)}",
        f"- configs: {configs}; runs per cell: {result.runs}; jobs: {result.jobs}; mode: {_mode(result)}",
        f"- runs: {n}, valid: {n_valid} ({', '.join(f'{k}: {v}' for k, v in sorted(by_status.items()))})",
        f"- wall time of the grid: {result.wall_time_s:.1f} s" + (f"; figures: {figures_s:.1f} s" if figures_s else "")
        + f"; 1-min load average {result.load_avg_1min[0]:.2f} at start, {result.load_avg_1min[1]:.2f} at end",
        "",
        "Files: runs.csv (one row per run), table_<map>.md (Tables 7-10 layout), ranking.md (Table 11), "
        "best_paths.json, figures/ (convergence, box plots, 3D paths).",
    ]
    lines += ["", "| Algorithm | runs | valid | summed plan time (s) | mean per run (s) |", "|---|---:|---:|---:|---:|"]
    for a in result.algorithms:
        mine = [r for r in result.records if r.algorithm == a]
        spent = sum(r.time_s for r in mine)
        lines.append(f"| {a} | {len(mine)} | {sum(r.valid for r in mine)} | {spent:.1f} | {spent / max(1, len(mine)):.3f} |")
    lines.append("")
    if result.time_limits_s:
        values = list(result.time_limits_s.values())
        lines.append(f"- time budgets: {min(values):.3f}-{max(values):.3f} s per run ({result.time_limit_note})")
    return "\n".join(lines) + "\n"


def config_label(config: Config) -> str:
    return f"{config[0]}x{config[1]}"
