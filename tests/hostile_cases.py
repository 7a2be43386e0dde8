"""Hostile inputs for every command that reads a file or writes one, generated from a seed.

Each case is a folder of files and an `arrt-mav` command line; what it must end with is exit 2
and one line on stderr that names the file (or the option) and the field. Used by
tests/test_hostile_input.py (in process) and benchmarks/bench_hostile_input.py (one process per
case, timed and measured).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GOOD_BOX = "{name: b, min: [4, 4, 0], max: [6, 6, 6]}"


@dataclass(frozen=True)
class HostileCase:
    name: str
    files: dict[str, str]  # relative name -> text
    argv: tuple[str, ...]  # {dir} stands for the case's folder
    expect: tuple[str, ...]  # fragments the one stderr line holds ({dir} likewise)
    big_file: tuple[str, int] | None = None  # (name, bytes) written as a comment block: a file over the size limit
    fifo: str | None = None  # a named pipe made under this name: opening it to read would wait for a writer
    sparse_file: tuple[str, int] | None = None  # (name, bytes): a file over a size limit made in no time (a hole)

    def materialise(self, folder: Path) -> tuple[list[str], list[str]]:
        """Write the files into `folder`; the command line and the expected fragments with it filled in."""
        fill = lambda s: s.replace("{dir}", str(folder))  # noqa: E731
        for rel, text in self.files.items():
            (folder / rel).write_text(fill(text))
        if self.big_file:
            rel, size = self.big_file
            with open(folder / rel, "w") as f:
                line = "# " + "x" * 1021 + "\n"
                for _ in range(size // len(line) + 1):
                    f.write(line)
        if self.fifo:
            os.mkfifo(folder / self.fifo)
        if self.sparse_file:
            rel, size = self.sparse_file
            with open(folder / rel, "wb") as f:
                f.truncate(size)
        return [fill(a) for a in self.argv], [fill(e) for e in self.expect]


def mission(name: str = "m", bounds: str = "{min: [0, 0, 0], max: [10, 10, 10]}", obstacles: str = f"[{GOOD_BOX}]",
            vid: str = "uav1", start: str = "[1, 1, 0]", goal: str = "[9, 9, 5]", planner: str = "{population: 4}",
            extra: str = "") -> str:
    return (f"name: {name}\nbounds: {bounds}\nobstacles: {obstacles}\nvehicles:\n"
            f"  - {{id: {vid}, start: {start}, goal: {goal}}}\nplanner: {planner}\n{extra}")


def alias_bomb(levels: int) -> str:
    """The billion laughs: each anchor a list of nine aliases of the one before."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def nested(depth: int) -> str:
    return "[" * depth + "1" + "]" * depth


def compact_boxes(n: int) -> str:
    return "[" + ", ".join(["{min: [1, 1, 1], max: [2, 2, 2]}"] * n) + "]"


PLAN = ("plan", "{dir}/m.yaml")
SHOW = ("show", "{dir}/m.yaml")
BENCH = ("bench", "--maps", "{dir}/m.yaml", "--algorithms", "gwo", "--configs", "4x1", "--runs", "1", "--jobs", "1",
         "--no-figures", "--quiet", "--out", "{dir}/bench")
MISSION_COMMANDS = {"plan": PLAN, "show": SHOW, "bench": BENCH}
SERVE = ("serve", "--config", "{dir}/d.yaml")


def _config(extra: str, map_path: str = "m.yaml") -> str:
    return f"autopilot_url: udpin://127.0.0.1:14599\nmap_path: {map_path}\n{extra}"


def mission_cases(rng: np.random.Generator) -> list[tuple[str, dict[str, str], tuple[str, ...], tuple[str, ...]]]:
    """(name, files, expected fragments) of bad mission files; the field each payload lands in is drawn."""
    m = "{dir}/m.yaml"
    levels = int(rng.integers(6, 10))
    bomb_field = str(rng.choice(["goal", "start", "name", "vid", "bounds"]))  # where the bomb goes off
    bomb = alias_bomb(levels) + mission(**{bomb_field: f"*a{levels - 1}"})
    depth = int(rng.choice([33, 100, 5_000, 20_000]))
    deep_field = str(rng.choice(["goal", "bounds", "planner"]))
    box_count = int(rng.integers(100_001, 200_002))
    long_name = int(rng.integers(4_097, 100_000))
    huge = float(rng.choice([1e9, 1e12, 1e300]))
    return [
        ("alias bomb", {"m.yaml": bomb}, (m, "line 1 (a0)", "anchors (&a0) and aliases are not allowed")),
        ("alias in a field", {"m.yaml": mission(goal="&g [9, 9, 5]", extra="x: *g\n")}, (m, "vehicles[0].goal", "anchors")),
        ("deep nesting", {"m.yaml": mission(**{deep_field: nested(depth)})}, (m, "nest")),
        ("boxes beyond the limit", {"m.yaml": mission(obstacles=compact_boxes(box_count))}, (m, "obstacles", "the limit")),
        ("duplicate name", {"m.yaml": mission(extra="name: again\n")}, (m, "duplicate key 'name' (first at line 1)")),
        ("second planner block", {"m.yaml": mission(extra="planner: {population: 8}\n")},
         (m, "duplicate key 'planner'")),
        ("duplicate key in a vehicle", {"m.yaml": mission(goal="[9, 9, 5], id: other")}, (m, "vehicles[0]", "duplicate key 'id'")),
        ("id is a list", {"m.yaml": mission(vid="[a, b]")}, (m, "vehicles[0].id", "expected a non-empty name")),
        ("id is empty", {"m.yaml": mission(vid="''")}, (m, "vehicles[0].id", "expected a non-empty name")),
        ("id names other folders", {"m.yaml": mission(vid="'../../x'")}, (m, "vehicles[0].id", "it names files")),
        ("goal within 1e-12 m of the start", {"m.yaml": mission(goal="[1, 1, 1.0e-12]")}, (m, "vehicles[0].goal", "within 0.01 m")),
        ("number in quotes", {"m.yaml": mission(goal="[9, '9', 5]")}, (m, "vehicles[0].goal[1]", "without quotes")),
        ("start is text", {"m.yaml": mission(start="here")}, (m, "vehicles[0].start", "expected a list of 3 numbers")),
        ("bounds is text", {"m.yaml": mission(bounds="big")}, (m, "bounds", "expected a mapping")),
        ("population is text", {"m.yaml": mission(planner="{population: many}")}, (m, "planner.population", "whole number")),
        ("huge bounds", {"m.yaml": mission(bounds=f"{{min: [0, 0, 0], max: [{huge:.0e}, 10, 10]}}")},
         (m, "bounds.max[0]", "beyond the limit of 100000")),
        ("huge clearance", {"m.yaml": mission(planner=f"{{population: 4, clearance_m: {huge:.1e}}}")},
         (m, "planner.clearance_m", "must be within [0, 100]")),
        ("huge population", {"m.yaml": mission(planner="{population: 1000000000}")}, (m, "planner.population", "above the limit")),
        ("a name over the scalar limit", {"m.yaml": mission(name="n" * long_name)}, (m, "line 1 (name)", "characters is above the limit")),
        ("a long name", {"m.yaml": mission(name="n" * 300)}, (m, "name", "300 characters is above the limit of 200")),
        ("explicit python tag", {"m.yaml": mission(name="!!python/object/apply:os.system ['true']")}, (m, "line 1 (name)", "tag")),
        ("unknown key", {"m.yaml": mission(extra="vehicels: []\n")}, (m, "vehicels", "did you mean 'vehicles'")),
        ("a file over 8 MiB", {}, (m, "bytes is above the limit")),
    ]


def bad_option_cases() -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """(name, extra plan arguments, expected fragments) for `plan` options and output paths."""
    return [
        ("--plan-out a folder", ("--plan-out", "{dir}"), ("--plan-out", "is a folder")),
        ("--plan-out in a missing folder", ("--plan-out", "{dir}/no/x.plan"), ("--plan-out", "does not exist")),
        ("--png into a missing folder", ("--png", "{dir}/no/x.png"), ("--png", "does not exist")),
        ("--png a device", ("--png", "/dev/full"), ("--png", "/dev/full", "not a regular file")),
        ("--intents-out a folder", ("--intents-out", "{dir}"), ("--intents-out", "is a folder")),
        ("--takeoff-alt 1e9", ("--takeoff-alt", "1e9"), ("--takeoff-alt", "within (0, 1000]")),
        ("--takeoff-alt above the map", ("--takeoff-alt", "50"), ("--takeoff-alt", "above the map's height")),
        ("--clearance 1e9", ("--clearance", "1e9"), ("--clearance", "within [0, 100]")),
        ("--population 1e9", ("--population", "1000000000"), ("--population", "within [4, 1000]")),
    ]


def daemon_cases(rng: np.random.Generator) -> list[tuple[str, dict[str, str], tuple[str, ...]]]:
    d = "{dir}/d.yaml"
    good = mission()
    levels = int(rng.integers(6, 10))
    return [
        ("alias bomb in map_path", {"d.yaml": alias_bomb(levels) + f"autopilot_url: udpin://127.0.0.1:14599\nmap_path: *a{levels - 1}\n",
                                    "m.yaml": good}, (d, "line 1 (a0)", "anchors")),
        ("duplicate setting", {"d.yaml": _config("plan_timeout_s: 10\nplan_timeout_s: 20\n"), "m.yaml": good},
         (d, "duplicate key 'plan_timeout_s'")),
        ("deep nesting", {"d.yaml": _config(f"population: {nested(int(rng.choice([40, 20_000])))}\n"), "m.yaml": good},
         (d, "nest")),
        ("population above the CLI's limit", {"d.yaml": _config("population: 5000\n"), "m.yaml": good},
         (d, "population", "4..1000")),
        ("system id is a list", {"d.yaml": _config("system_id: [1, 2]\n"), "m.yaml": good}, (d, "system_id")),
        ("unknown setting", {"d.yaml": _config("upload_atempts: 3\n"), "m.yaml": good}, (d, "did you mean 'upload_attempts'")),
        ("bad map", {"d.yaml": _config(""), "m.yaml": mission(vid="[a, b]")}, ("{dir}/m.yaml", "vehicles[0].id")),
        ("a missing serial device", {"d.yaml": _config("").replace("udpin://127.0.0.1:14599", "serial:///dev/ttyNOPE0:921600"),
                                     "m.yaml": good}, ("autopilot link", "/dev/ttyNOPE0 does not exist")),
        ("state_dir is a file", {"d.yaml": _config("state_dir: {dir}/m.yaml\n"), "m.yaml": good}, ("state_dir", "is a file")),
        ("a config over 8 MiB", {"m.yaml": good}, (d, "bytes is above the limit")),
        # the daemon's limits are the CLI's (--takeoff-alt), and every numeric setting has a maximum
        ("takeoff_alt_m 1e9", {"d.yaml": _config("takeoff_alt_m: 1.0e9\n"), "m.yaml": good},
         (d, "takeoff_alt_m", "within (0, 1000]")),
        ("takeoff_alt_m above the map", {"d.yaml": _config("takeoff_alt_m: 50\n"), "m.yaml": good},
         ("takeoff_alt_m", "50 m is above the map's height of 10 m", "{dir}/m.yaml")),
        ("plan_timeout_s 1e9", {"d.yaml": _config("plan_timeout_s: 1.0e9\n"), "m.yaml": good},
         (d, "plan_timeout_s", "within (0, 3600]")),
        ("upload_attempts 1e9", {"d.yaml": _config("upload_attempts: 1000000000\n"), "m.yaml": good},
         (d, "upload_attempts", "1..100")),
        ("max_items 1e6", {"d.yaml": _config("max_items: 1000000\n"), "m.yaml": good}, (d, "max_items", "1..65535")),
    ]


def hostile_cases(seed: int = 19) -> list[HostileCase]:
    """Every case: the bad mission files under plan, show and bench, the bad options and output paths
    under plan (and bench --out), the bad daemon configs under serve --config."""
    rng = np.random.default_rng(seed)
    cases = []
    for name, files, expect in mission_cases(rng):
        big = ("m.yaml", 9 * 1024 * 1024) if not files else None
        for command, argv in MISSION_COMMANDS.items():
            cases.append(HostileCase(f"{command}: {name}", files, argv, expect, big))
    for name, extra, expect in bad_option_cases():
        cases.append(HostileCase(f"plan: {name}", {"m.yaml": mission()}, (*PLAN, *extra), expect))
    cases.append(HostileCase("bench: --out a file", {"m.yaml": mission()},
                             tuple(a if a != "{dir}/bench" else "{dir}/m.yaml" for a in BENCH), ("--out", "is a file")))
    cases.append(HostileCase("bench: --out in a missing folder", {"m.yaml": mission()},
                             tuple(a if a != "{dir}/bench" else "{dir}/no/bench" for a in BENCH), ("--out", "does not exist")))
    cases.append(HostileCase("bench: --runs 0", {"m.yaml": mission()},
                             tuple(a if a != "1" or i != BENCH.index("--runs") + 1 else "0" for i, a in enumerate(BENCH)),
                             ("--runs", "got 0")))
    cases.append(HostileCase("bench: --maps nosuch", {}, tuple(a if a != "{dir}/m.yaml" else "nosuch" for a in BENCH),
                             ("nosuch", "not found")))
    depth = int(rng.choice([10_000, 100_000]))
    plans = [
        ("a .plan nested deep", {"p.plan": "[" * depth + "]" * depth}, ("{dir}/p.plan", "nested too deep")),
        ("a .plan that is no plan", {"p.plan": '{"fileType": "Mission"}'}, ("{dir}/p.plan", "fileType")),
        ("a .plan with bad items", {"p.plan": '{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], '
                                    '"items": [{"type": "SimpleItem", "command": 16, "frame": 3, "params": []}, 7]}}'},
         ("{dir}/p.plan", "2 items cannot be read", "item 1 (mission.items[0].params)", "item 2 (mission.items[1])")),
        ("a .plan with bad values", {"p.plan": '{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], '
                                     '"items": [{"type": "SimpleItem", "command": 22, "frame": 3, "params": [0, 0, 0, 0], '
                                     '"coordinate": [47.0, 8.0, 10]}, '
                                     '{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0], '
                                     '"coordinate": [47.0001, 8.0, "x"]}, '
                                     '{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0], '
                                     '"coordinate": [47.0001, 8.0, NaN]}, '
                                     '{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 470.0, 8.0, 10]}]}}'},
         ("{dir}/p.plan", "3 items cannot be read", "item 2 (mission.items[1].coordinate): altitude expected a number",
          "item 3 (mission.items[2].coordinate): altitude", "item 4 (mission.items[3].params): latitude 470 is not within")),
    ]
    for name, files, expect in plans:
        cases.append(HostileCase(f"show: {name}", files, ("show", "{dir}/p.plan"), expect))
        cases.append(HostileCase(f"plan --plan-in: {name}", {**files, "m.yaml": mission()},
                                 (*PLAN, "--plan-in", "{dir}/p.plan"), expect))
    cases.append(HostileCase("show: a .plan over 8 MiB", {}, ("show", "{dir}/p.plan"), ("{dir}/p.plan", "bytes is above"),
                             ("p.plan", 9 * 1024 * 1024)))
    cases.append(HostileCase("plan: a named pipe", {}, PLAN, ("{dir}/m.yaml", "not a regular file"), fifo="m.yaml"))
    cases.append(HostileCase("show: a named pipe .plan", {}, ("show", "{dir}/p.plan"), ("{dir}/p.plan", "not a regular file"),
                             fifo="p.plan"))
    cases.append(HostileCase("plan --plan-in: a named pipe", {"m.yaml": mission()}, (*PLAN, "--plan-in", "{dir}/p.plan"),
                             ("{dir}/p.plan", "not a regular file"), fifo="p.plan"))
    cases.append(HostileCase("serve: a named pipe config", {}, SERVE, ("{dir}/d.yaml", "not a regular file"), fifo="d.yaml"))
    for name, files, expect in daemon_cases(rng):
        big = ("d.yaml", 9 * 1024 * 1024) if "d.yaml" not in files else None
        cases.append(HostileCase(f"serve: {name}", files, SERVE, expect, big))
    from hostile_import_cases import import_cases

    return cases + import_cases(rng)
