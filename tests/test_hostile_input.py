"""Hostile input, generated from a seed (tests/hostile_cases.py): alias bombs, deep nesting, huge files,
duplicate keys, wrong types, huge values and bad output paths under `plan`, `show`, `bench`,
`serve --config` and `import` (tests/hostile_import_cases.py). Every case ends with exit 2 and one line on stderr naming the file (or option) and
the field, with no traceback and nothing on stdout. Time and memory per case are measured by
benchmarks/bench_hostile_input.py (one process per case), not here.
"""

import pytest

from arrt_mav.cli import main
from hostile_cases import hostile_cases

CASES = hostile_cases(seed=19)


def test_the_cases_cover_every_command_and_kind():
    commands = {c.argv[0] for c in CASES}
    assert commands == {"plan", "show", "bench", "serve", "import"}
    names = " ".join(c.name for c in CASES)
    for kind in ("alias bomb", "deep nesting", "over 8 MiB", "duplicate", "is a list", "huge", "--png a device",
                 "--out a file", "state_dir", "named pipe"):
        assert kind in names, kind


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_input_is_one_line_and_exit_2(case, tmp_path, capsys):
    argv, expect = case.materialise(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals (bad option values) exit from parse_args
        code = exc.code
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err and out == ""
    assert lines[0].startswith(f"arrt-mav {argv[0]}: ")
    for fragment in expect:
        assert fragment in lines[0], (fragment, lines[0])
    assert len(lines[0]) < 400
    if argv[0] == "bench":  # a refused run creates no output folder
        assert not (tmp_path / "bench").exists()
    if argv[0] == "import":  # a refused import writes no map
        assert not (tmp_path / "map.yaml").exists()
