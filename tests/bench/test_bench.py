"""The benchmark grid: determinism across job counts, outputs, tables, ranking, paper numbers, CLI errors.

Two throwaway planners live here (registered on import; the spawn workers import this module
through `planner_modules`), so the grid tests do not depend on the real planners' speed.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
import pytest

from arrt_mav.bench import paper_tables as paper
from arrt_mav.bench.cli import add_bench_arguments, bench_main, resolve_algorithms
from arrt_mav.bench.outputs import CSV_COLUMNS
from arrt_mav.bench.records import BenchResult, RunRecord
from arrt_mav.bench.runner import parse_config, run_bench
from arrt_mav.bench.seeds import run_seed
from arrt_mav.bench.tables import ranking, render_map_table, render_ranking
from arrt_mav.planners import registry
from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, path_length_m
from arrt_mav.world import load_mission

THIS_MODULE = __name__
REPO = Path(__file__).resolve().parents[2]


class _JitterPlanner:
    """Start, one random station near the midpoint, goal; the best of `iterations` draws."""

    name = "test-jitter"
    spread_m = 3.0

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        best, curve = None, []
        for _ in range(settings.iterations):
            mid = (problem.start_m + problem.goal_m) / 2 + rng.normal(0.0, self.spread_m, 3)
            path = np.array([problem.start_m, problem.world.clamp(mid), problem.goal_m])
            if best is None or path_length_m(path) < path_length_m(best):
                best = path
            curve.append(path_length_m(best))
        return PlanResult("ok", best, path_length_m(best), tuple(curve), 0.0)


class _WidePlanner(_JitterPlanner):
    name = "test-wide"
    spread_m = 8.0


registry.register("test-jitter", _JitterPlanner)
registry.register("test-wide", _WidePlanner)

MISSION_YAML = """
name: bench-test
bounds: {min: [0, 0, 0], max: [40, 40, 20]}
obstacles:
  - {name: pillar, min: [30, 2, 0], max: [34, 6, 20]}
vehicles:
  - {id: a, start: [2, 2, 2], goal: [38, 30, 10]}
  - {id: b, start: [2, 38, 5], goal: [20, 2, 15]}
"""


@pytest.fixture()
def mission(tmp_path: Path):
    path = tmp_path / "bench-test.yaml"
    path.write_text(MISSION_YAML)
    return load_mission(path)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _second_algorithm() -> str:
    """The real default planner when it is registered (its determinism matters most), else a stand-in."""
    return "adapted-rrt-exgwo" if "adapted-rrt-exgwo" in registry.available() else "test-wide"


def _grid(mission, out: Path, jobs: int, figures: bool = False) -> BenchResult:
    return run_bench(
        [mission], ["test-jitter", _second_algorithm()], [(4, 6)], runs=2, jobs=jobs, out_dir=out, refine=False,
        time_limit_s=None, progress=False, figures=figures, planner_modules=[THIS_MODULE],
    )


def test_jobs_do_not_change_results_and_outputs_are_written(mission, tmp_path: Path) -> None:
    one = _grid(mission, tmp_path / "j1", jobs=1, figures=True)
    two = _grid(mission, tmp_path / "j2", jobs=2)
    rows1, rows2 = _rows(tmp_path / "j1" / "runs.csv"), _rows(tmp_path / "j2" / "runs.csv")
    assert len(rows1) == 2 * 2 * 1 * 2  # vehicles x algorithms x configs x runs
    strip = lambda rows: [{k: v for k, v in r.items() if k != "time_s"} for r in rows]  # noqa: E731
    assert strip(rows1) == strip(rows2)
    assert set(CSV_COLUMNS) <= set(rows1[0])
    for column in ("map", "vehicle", "algorithm", "population", "iterations", "run", "seed", "cost", "time_s",
                   "collision_free", "optimum", "ratio", "status"):
        assert column in rows1[0]
    assert all(r["status"] == "ok" and r["collision_free"] == "true" for r in rows1)
    assert len({r["seed"] for r in rows1}) == len(rows1)  # every run its own seed
    for name in ("runs.csv", "table_bench-test.md", "ranking.md", "summary.md", "best_paths.json"):
        assert (tmp_path / "j1" / name).stat().st_size > 0
    pngs = sorted((tmp_path / "j1" / "figures").glob("*.png"))
    assert {p.name.split("_")[0] for p in pngs} == {"convergence", "boxplot", "paths"}
    assert all(p.stat().st_size > 5000 for p in pngs)
    assert [r.cost_m for r in one.records] == [r.cost_m for r in two.records]


def test_ratio_is_cost_over_optimum(mission, tmp_path: Path) -> None:
    result = _grid(mission, tmp_path / "out", jobs=1)
    for row in _rows(tmp_path / "out" / "runs.csv"):
        cost, optimum, ratio = float(row["cost"]), float(row["optimum"]), float(row["ratio"])
        if math.isfinite(optimum):
            assert ratio == pytest.approx(cost / optimum, rel=1e-12)
            assert ratio >= 1.0 - 1e-9  # nothing beats the exact optimum
        else:
            assert math.isnan(ratio)
    for record in result.records:
        assert record.cost_m == pytest.approx(path_length_m(np.array(record.path_m)))


def test_reference_optimum_joins_the_records_when_available(mission, tmp_path: Path) -> None:
    pytest.importorskip("arrt_mav.planners.visibility")
    result = _grid(mission, None, jobs=1)
    # b flies a straight segment clear of the pillar: its optimum is the straight-line distance
    b = mission.vehicles[1]
    assert result.optima_m[("bench-test", "b")] == pytest.approx(float(np.linalg.norm(np.subtract(b.goal_m, b.start_m))))


def test_seed_is_a_function_of_the_run_only() -> None:
    s = run_seed("small", "uav1", "gwo", 25, 40, 3)
    assert s == run_seed("small", "uav1", "gwo", 25, 40, 3)
    others = {run_seed("small", "uav1", "gwo", 25, 40, r) for r in range(10)} | {
        run_seed("small", "uav2", "gwo", 25, 40, 3), run_seed("small", "uav1", "pso", 25, 40, 3),
        run_seed("small", "uav1", "gwo", 50, 100, 3), run_seed("medium", "uav1", "gwo", 25, 40, 3),
        run_seed("small", "uav1", "gwo", 25, 40, 3, base_seed=1),
    }
    assert len(others) == 15
    assert 0 <= s < 2**63


# ------------------------------------------------------------------ tables and ranking, no processes


def _record(map_name: str, vehicle: str, algorithm: str, config: tuple[int, int], run: int, cost: float,
            optimum: float) -> RunRecord:
    return RunRecord(
        map_name=map_name, vehicle_id=vehicle, algorithm=algorithm, population=config[0], iterations=config[1],
        run=run, seed=run, status="ok", cost_m=cost, cost_reported_m=cost, time_s=0.01, collision_free=True,
        endpoints_ok=True, path_points=3, refine=False, time_limit_s=None, convergence=(cost + 1, cost),
        path_m=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2.0, 2.0, 2.0)), optimum_m=optimum,
    )


def _paper_small_result(costs: dict[tuple[str, str], list[float]]) -> BenchResult:
    mission = load_mission(REPO / "missions" / "paper-small.yaml")
    optima = {("small", "uav1"): 89.91, ("small", "uav2"): 74.29, ("small", "uav3"): 89.55}
    algorithms = sorted({a for a, _ in costs}, key=lambda a: paper.PAPER_ALGORITHMS.index(a))
    records = [
        _record("small", v, a, (25, 40), run, c, optima[("small", v)])
        for (a, v), cs in costs.items() for run, c in enumerate(cs)
    ]
    return BenchResult(
        records=records, optima_m=optima, maps=["small"], vehicles={"small": ["uav1", "uav2", "uav3"]},
        missions={"small": mission}, algorithms=algorithms, configs=[(25, 40)], runs=2, jobs=1, refine=False,
    )


def test_map_table_has_paper_layout_and_paper_best() -> None:
    costs = {(a, v): [100.0 + i, 110.0 + i] for i, a in enumerate(("adapted-rrt-exgwo", "gwo")) for v in ("uav1", "uav2", "uav3")}
    text = render_map_table(_paper_small_result(costs), "small")
    assert "Table 7" in text
    header = next(line for line in text.splitlines() if line.startswith("| Algorithm"))
    for col in ("uav1 best", "worst", "mean", "std", "best/opt", "paper best", "time (s)", "paper time (s)"):
        assert col in header
    exgwo = next(line for line in text.splitlines() if line.startswith("| Adapted-RRT(Ex-GWO) | 25 | 40"))
    cells = [c.strip() for c in exgwo.strip("|").split("|")]
    assert cells[3:9] == ["**100.00**", "110.00", "105.00", f"{np.std([100, 110], ddof=1):.2f}", f"{100 / 89.91:.3f}", "123"]
    assert cells[-3] == "0.010" and cells[-2] == "5.797" and cells[-1] == "6/6"


def test_ranking_splits_ties_and_uses_competition_ranks() -> None:
    costs = {
        ("adapted-rrt-exgwo", "uav1"): [100.0], ("gwo", "uav1"): [100.0], ("pso", "uav1"): [120.0],
        ("adapted-rrt-exgwo", "uav2"): [90.0], ("gwo", "uav2"): [95.0], ("pso", "uav2"): [99.0],
        ("adapted-rrt-exgwo", "uav3"): [91.0], ("gwo", "uav3"): [95.0], ("pso", "uav3"): [99.0],
    }
    result = _paper_small_result(costs)
    rows, n_cells = ranking(result, result.algorithms)
    assert n_cells == 3
    by = {r.algorithm: r for r in rows}
    assert by["adapted-rrt-exgwo"].wins == 2.5 and by["gwo"].wins == 0.5 and by["pso"].wins == 0.0
    assert (by["adapted-rrt-exgwo"].rank, by["gwo"].rank, by["pso"].rank) == (1, 2, 3)
    assert by["adapted-rrt-exgwo"].percent == pytest.approx(100 * 2.5 / 3)
    text = render_ranking(result)
    assert "27.78" in text  # the paper's Table 11 value beside ours


# ------------------------------------------------------------------ the paper's numbers


def test_paper_tables_are_complete_and_reproduce_table_11() -> None:
    assert len(paper.PAPER_ROWS) == 4 * 11 * 3
    for m in paper.PAPER_MAPS:
        for a in paper.PAPER_ALGORITHMS:
            for config in paper.PAPER_CONFIGS:
                assert paper.paper_row(m, a, *config) is not None
    cells: dict[tuple, list[str]] = {}
    for m, uav, p, i, a in paper.PAPER_BOLD_BEST:
        cells.setdefault((m, uav, p, i), []).append(a)
    assert len(cells) == 36
    shares = {a: 0.0 for a in paper.PAPER_ALGORITHMS}
    for winners in cells.values():
        for a in winners:
            shares[a] += 1 / len(winners)
    for a, (percent, _) in paper.PAPER_TABLE11.items():
        assert 100 * shares[a] / 36 == pytest.approx(percent, abs=0.011)
    # spot checks against the printed tables
    assert paper.paper_cost("small", "uav1", "igwo", 25, 40) == paper.PaperCost(107, 167, 137.7, 17.9)
    assert paper.paper_cost("large", "uav2", "igwo", 25, 40).std == 107.0
    assert paper.paper_row("crowded", "adapted-rrt-exgwo", 100, 100).time_s == 61.568


def test_paper_means_lie_between_best_and_worst_but_for_four_printed_slips() -> None:
    slips = {
        ("crowded", "adapted-rrt-gwo", 25, 40, 2), ("small", "gwo", 100, 100, 1),
        ("large", "gwo", 25, 40, 2), ("medium", "pso", 50, 100, 2),
    }
    found = set()
    for key, row in paper.PAPER_ROWS.items():
        for u, c in enumerate(row.uavs):
            assert c.best <= c.worst
            if not c.best <= c.mean <= c.worst:
                found.add((*key, u))
    assert found == slips


# ------------------------------------------------------------------ CLI input errors


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_bench_arguments(parser)
    return parser.parse_args(argv)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--algorithms", "no-such-planner"], "unknown algorithm"),
        (["--configs", "25by40"], "POPULATIONxITERATIONS"),
        (["--configs", "2x40"], "population must be >= 4"),
        (["--runs", "0"], "--runs"),
        (["--maps", "/nonexistent/mission.yaml", "--algorithms", "test-jitter"], "file not found"),
        (["--time-limit", "-1"], "--time-limit"),
    ],
)
def test_bad_input_is_one_message_and_exit_2(argv, needle, tmp_path, capsys) -> None:
    assert bench_main(_parse(argv + ["--out", str(tmp_path), "--quiet"])) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_runs_a_small_grid(mission, tmp_path, capsys) -> None:
    args = _parse(["--maps", mission.source, "--algorithms", "test-jitter", "--configs", "4x3", "--runs", "1",
                   "--jobs", "1", "--out", str(tmp_path / "o"), "--quiet", "--no-figures", "--plugin", THIS_MODULE])
    assert bench_main(args) == 0
    assert "Ranking" in capsys.readouterr().out
    assert len(_rows(tmp_path / "o" / "runs.csv")) == 2


def test_algorithm_keywords_and_configs() -> None:
    known = registry.available()
    assert resolve_algorithms("test-jitter,test-wide,test-jitter") == ["test-jitter", "test-wide"]
    everything = resolve_algorithms("all")
    assert "visibility" not in everything and "test-jitter" in everything
    assert set(everything) <= set(known)
    if set(paper.PAPER_ALGORITHMS) <= set(known):
        assert resolve_algorithms("paper") == list(paper.PAPER_ALGORITHMS)
    assert parse_config(" 50X100 ") == (50, 100)
