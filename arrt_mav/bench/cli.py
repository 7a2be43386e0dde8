"""`arrt-mav bench`: argument parsing and the entry point; the work is in runner.py."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arrt_mav.bench.paper_tables import PAPER_ALGORITHMS, PAPER_MAPS
from arrt_mav.bench.records import Config
from arrt_mav.bench.runner import (
    BenchInputError,
    default_jobs,
    import_planner_modules,
    parse_config,
    run_bench,
)
from arrt_mav.output_paths import OutputPathError, check_output_dir
from arrt_mav.resources import mission_path
from arrt_mav.world import Mission, MissionError, load_mission

EXIT_CODES_HELP = ("exit codes: 0 the grid ran and its tables are written; 2 bad input (one line on stderr naming "
                   "the option or file)")

DEFAULT_CONFIGS = "25x40,50x100,100x100"
REFERENCE_ONLY = ("visibility",)  # exact reference planners: not competitors, left out of 'all'


def paper_mission_paths() -> list[Path]:
    """missions/paper-{small,medium,crowded,large}.yaml: the checkout's or, installed, the wheel's copies."""
    from arrt_mav.resources import data_dir

    root = data_dir("missions")
    return [root / f"paper-{m}.yaml" for m in PAPER_MAPS]


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--maps", nargs="+", default=["paper"], metavar="paper|hard|hard-small|NAME|FILE",
        help="mission files or shipped map names (`arrt-mav maps`, e.g. paper-small), 'paper' for the paper's "
        "four maps (default), 'hard' for the hard-map suite (the big cities are generated under OUT/maps), "
        "'hard-small' for its small cases",
    )
    parser.add_argument(
        "--algorithms", default="paper", metavar="A,B,...",
        help="comma-separated planner names; 'paper' = the paper's 11 algorithms (default), "
        "'ompl' = the registered OMPL peers, 'all' = every registered planner but the exact reference; "
        "may be mixed, e.g. paper,ompl",
    )
    parser.add_argument(
        "--configs", default=DEFAULT_CONFIGS, metavar="PxI,...",
        help=f"population x iterations, comma-separated (default: {DEFAULT_CONFIGS})",
    )
    parser.add_argument("--runs", type=int, default=10, help="runs per cell (default: 10, as the paper)")
    parser.add_argument("--jobs", type=int, default=default_jobs(), help="worker processes (default: CPU count)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"),
                        help="output folder, created if missing (its parent must exist; default: out/bench)")
    parser.add_argument("--paper", action="store_true", help="the paper's method alone: no post-optimisation")
    parser.add_argument(
        "--time-limit", type=float, default=None, metavar="S", dest="time_limit",
        help="budget per run of time-budget planners (OMPL); default: the median Adapted-RRT time of the same case and config",
    )
    parser.add_argument("--seed", type=int, default=0, help="base seed mixed into every run's seed (default: 0)")
    parser.add_argument("--no-figures", action="store_true", help="write tables and CSV only")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress (a bar on a terminal, else a line on stderr per map, vehicle and algorithm)")
    parser.add_argument(
        "--plugin", action="append", default=[], metavar="MODULE",
        help="import MODULE first (in every worker too): it registers more planners; repeatable",
    )


def resolve_algorithms(text: str) -> list[str]:
    from arrt_mav.planners import registry

    known = registry.available()
    out: list[str] = []
    for token in (t.strip() for t in text.split(",")):
        if not token:
            continue
        if token == "paper":
            names = list(PAPER_ALGORITHMS)
        elif token == "ompl":
            names = [n for n in known if n.startswith("ompl-")]
            if not names:
                raise BenchInputError("--algorithms: 'ompl' asked for the OMPL peers, but none is registered (install the 'ompl' package)")
        elif token == "all":
            names = [n for n in PAPER_ALGORITHMS if n in known] + [
                n for n in known if n not in PAPER_ALGORITHMS and n not in REFERENCE_ONLY
            ]
        else:
            names = [token]
        for name in names:
            if name not in known:
                raise BenchInputError(f"--algorithms: unknown algorithm {name!r}; registered: {', '.join(known) or '(none)'}")
            if name not in out:
                out.append(name)
    if not out:
        raise BenchInputError("--algorithms: give at least one algorithm")
    return out


MAP_SUITES = ("paper", "hard", "hard-small")


def read_named_maps(items: list[str]) -> dict[str, Mission]:
    """The mission files --maps names (suites aside), read and so checked: first of all, before any
    planner is imported or a suite's generated maps are written under --out."""
    return {item: load_mission(mission_path(Path(item))) for item in items if item not in MAP_SUITES}


def resolve_maps(items: list[str], out_dir: Path = Path("out/bench"), named: dict[str, Mission] | None = None) -> list[Mission]:
    """Mission files of --maps (`named`: those already read); the hard suite's generated cases go under out_dir/maps."""
    from arrt_mav.maps import hard

    named = read_named_maps(items) if named is None else named
    missions: list[Mission] = []
    for item in items:
        if item == "paper":
            missions += [load_mission(p) for p in paper_mission_paths()]
        elif item in ("hard", "hard-small"):
            names = [c.name for c in hard.hard_cases(small_only=True)] if item == "hard-small" else list(hard.CASE_NAMES)
            missions += [load_mission(p) for p in hard.ensure_mission_files(names, Path(out_dir) / "maps")]
        else:
            missions.append(named[item])
    return missions


def resolve_configs(text: str) -> list[Config]:
    configs = [parse_config(t) for t in text.split(",") if t.strip()]
    if not configs:
        raise BenchInputError("--configs: give at least one, e.g. 25x40")
    return configs


def bench_main(args: argparse.Namespace) -> int:
    """Run the grid from parsed arguments; 0 on success, 2 on bad input (message on stderr)."""
    try:
        check_output_dir(args.out, "--out", create=False)  # before any run, not after all of them
        if args.runs < 1:
            raise BenchInputError(f"--runs must be >= 1, got {args.runs}")
        if args.jobs < 1:
            raise BenchInputError(f"--jobs must be >= 1, got {args.jobs}")
        if args.time_limit is not None and not args.time_limit > 0:
            raise BenchInputError(f"--time-limit must be > 0 seconds, got {args.time_limit}")
        configs = resolve_configs(args.configs)
        named_maps = read_named_maps(args.maps)  # a bad file is refused before the planners are imported
        import_planner_modules(tuple(args.plugin))
        algorithms = resolve_algorithms(args.algorithms)
        missions = resolve_maps(args.maps, args.out, named_maps)
        check_output_dir(args.out, "--out")  # created only now, when every argument has been checked
        result = run_bench(
            missions, algorithms, configs, runs=args.runs, jobs=args.jobs, out_dir=args.out,
            refine=False if args.paper else None, time_limit_s=args.time_limit,
            progress=not args.quiet, base_seed=args.seed, figures=not args.no_figures,
            planner_modules=args.plugin,
        )
    except (BenchInputError, MissionError, OutputPathError) as exc:
        print(f"arrt-mav bench: {exc}", file=sys.stderr)
        return 2
    n_valid = sum(r.valid for r in result.records)
    print(f"{len(result.records)} runs ({n_valid} valid) in {result.wall_time_s:.1f} s; results in {args.out}/")
    print((Path(args.out) / "ranking.md").read_text())
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="arrt-mav bench", description="Run the paper's benchmark grid.")
    add_bench_arguments(parser)
    return bench_main(parser.parse_args(argv))
