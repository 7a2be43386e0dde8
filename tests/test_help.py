"""Help a drone engineer can act on: every subcommand lists its exit codes, every option is described and
says its default, and no help names a path that a wheel install does not have."""

import argparse
import re

import pytest

from arrt_mav.cli import build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser(full=True)
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


SUBCOMMANDS = _subparsers()


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_lists_exit_codes_and_describes_every_option(name):
    sub = SUBCOMMANDS[name]
    text = sub.format_help()
    assert "exit codes: 0" in text, name
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction) or not action.option_strings and action.dest == "help":
            continue
        label = action.option_strings[0] if action.option_strings else action.dest
        assert action.help and len(action.help) > 10, f"{name} {label}: no description"
        flag = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._AppendAction,
                                   argparse._VersionAction))
        if action.option_strings and not flag and action.default not in (None, False):
            assert "default" in action.help, f"{name} {label}: default {action.default!r} not stated"


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_help_names_no_checkout_path(name):
    """systemd/, docs/ and missions/ exist in a checkout only; help points at commands instead."""
    text = SUBCOMMANDS[name].format_help()
    assert not re.search(r"(?<![\w/])(systemd|docs|missions|obstacles)/", text), name


def test_show_prints_a_map_in_words(capsys):
    from arrt_mav.cli import main

    assert main(["show", "paper-small"]) == 0
    out = capsys.readouterr().out
    assert "Origin(" not in out and "np.float" not in out
    assert "origin     47.3977419° N, 8.5455938° E, 488 m AMSL" in out
    assert "bounds     x 0..50 m, y 0..50 m, z 0..50 m" in out
    assert "obstacles  4 boxes, clearance 0 m" in out
    assert "b1           5 x 12.5 x 11 m from (5, 7.5, 4)" in out
    assert "planner    adapted-rrt-exgwo, population 25, iterations 40, stations 5" in out
    assert "uav1         (0, 0, 0) -> (50, 50, 50), straight 86.6 m" in out


def test_bench_takes_shipped_map_names_and_prints_progress_lines_when_piped(tmp_path, capfd):
    from arrt_mav.cli import main

    out = tmp_path / "bench"
    assert main(["bench", "--maps", "paper-small", "--algorithms", "gwo", "--configs", "4x1", "--runs", "1",
                 "--jobs", "1", "--no-figures", "--out", str(out)]) == 0
    err = capfd.readouterr().err.splitlines()
    assert "bench [1/6] reference optima: paper-small uav1" in err
    assert "bench [4/6] planning: small uav1 gwo 4x1" in err
    assert err[-1] == "bench [6/6] planning: small uav3 gwo 4x1"
    assert (out / "ranking.md").is_file()
