"""The per-vehicle planning stage on a Dask LocalCluster (127.0.0.1): the same plans as the serial run."""

import json
from pathlib import Path

from arrt_mav.cli import main

SMALL = str(Path(__file__).resolve().parents[2] / "missions" / "paper-small.yaml")


def _routes(capsys, *extra):
    assert main(["plan", SMALL, "--json", "--seed", "5", *extra]) == 0
    out = json.loads(capsys.readouterr().out)
    return [(v["id"], v["stations"], v["flown"], v["times_s"]) for v in out["vehicles"]], out["makespan_s"]


def test_plan_on_a_local_cluster_gives_the_serial_plans(capsys):
    serial = _routes(capsys)
    assert _routes(capsys, "--jobs", "2") == serial


def test_jobs_is_checked(capsys):
    try:
        code = main(["plan", SMALL, "--jobs", "0"])
    except SystemExit as exc:
        code = exc.code
    assert code == 2 and "--jobs" in capsys.readouterr().err
