"""Benchmarks after the paper's Section 4: the run grid, its tables and figures, the paper's numbers.

`run_bench(...)` runs missions x vehicles x algorithms x configs x runs in parallel and writes
runs.csv, table_<map>.md (Tables 7-10), ranking.md (Table 11) and figures (Figs. 9, 11-14).
`add_bench_arguments` / `bench_main` are the `arrt-mav bench` command.
"""

from arrt_mav.bench.cli import add_bench_arguments, bench_main
from arrt_mav.bench.records import BenchResult, RunRecord
from arrt_mav.bench.runner import BenchInputError, RunTask, run_bench

__all__ = ["BenchInputError", "BenchResult", "RunRecord", "RunTask", "add_bench_arguments", "bench_main", "run_bench"]
