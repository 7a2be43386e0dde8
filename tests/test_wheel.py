"""The built wheel is a working tool: build it, install it into a fresh venv, run it from an empty folder.

What it does (~30 s, most of it the demo): `pip wheel --no-deps --no-build-isolation` of this
checkout (offline: setuptools and wheel come with the test extra), a new venv without pip whose
only view of the dependencies is a .pth line to this environment's site-packages (a plain path
line, so this checkout's editable-install hook there is not run and `arrt_mav` comes from the
wheel), `pip --python NEWVENV install --no-deps` of the wheel, then in an empty folder:
`arrt-mav --version`, `maps`, `plan` of a shipped map by name and of one's own mission file,
a one-run `bench` of the paper's maps, `systemd-unit`, and `demo`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a fresh install compiles the numba kernels on its first plan (~40 s of CPU; minutes on a busy machine): the
# timeouts here only stop a hang
pytestmark = [pytest.mark.wheel, pytest.mark.timeout(1800)]
SOURCE_FILES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "arrt_mav", "missions", "obstacles", "systemd")

OWN_MISSION = """name: own
bounds: {min: [0, 0, 0], max: [40, 30, 10]}
obstacles: [{name: mezzanine, min: [0, 0, 5.5], max: [4, 4, 5.7]}]
vehicles: [{id: u, start: [2, 2, 0], goal: [30, 20, 6.5]}]
planner: {population: 8, iterations: 5}
"""


def _run(args: list[str], cwd: Path, timeout_s: float = 900) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout_s, env=env)


def build_wheel(base: Path) -> Path:
    """The wheel of this checkout, built offline under `base`, its data folders checked."""
    source = base / "source"  # a copy, so the build's build/ and egg-info stay out of the checkout
    source.mkdir()
    for name in SOURCE_FILES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, source / name)
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                  "-w", str(base / "dist"), str(source)], cwd=base, timeout_s=300)
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (base / "dist").glob("arrt_mav-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for folder in ("missions", "obstacles", "systemd"):  # every file of the data folders ships
        shipped = {n.rsplit("/", 1)[1] for n in names if n.startswith(f"arrt_mav/_data/{folder}/")}
        assert shipped == {p.name for p in (ROOT / folder).iterdir() if p.is_file()}, folder
    beside_code = [p.relative_to(ROOT).as_posix() for p in (ROOT / "arrt_mav").rglob("*")
                   if p.suffix in (".json", ".yaml", ".yml")]
    assert all(name in names for name in beside_code), beside_code  # e.g. the hard maps' references
    return wheel


def install_wheel(wheel: Path, venv: Path) -> Path:
    """A new venv at `venv` with the wheel installed (its dependencies seen through a .pth); its bin/."""
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=venv.parent)
    assert made.returncode == 0, made.stderr
    new_site = Path(_run([str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                         cwd=venv.parent).stdout.strip())
    (new_site / "deps-from-test-env.pth").write_text(sysconfig.get_path("purelib") + "\n")
    install = _run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--no-deps",
                    "-q", str(wheel)], cwd=venv.parent, timeout_s=300)
    assert install.returncode == 0, install.stderr[-2000:]
    return venv / "bin"


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The bin/ folder of a fresh venv with the built wheel installed."""
    base = tmp_path_factory.mktemp("wheel")
    return install_wheel(build_wheel(base), base / "venv")


def test_the_wheel_works_from_an_empty_folder(installed, tmp_path):
    tool = str(installed / "arrt-mav")
    where = _run([str(installed / "python"), "-c", "import arrt_mav; print(arrt_mav.__file__)"], cwd=tmp_path)
    assert str(installed.parent) in where.stdout  # the wheel's copy, not this checkout

    version = _run([tool, "--version"], cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.strip() == "arrt-mav 0.1.0"
    maps = _run([tool, "maps"], cwd=tmp_path)
    assert maps.returncode == 0 and "paper-small" in maps.stdout and "_data/missions" in maps.stdout

    shipped = _run([tool, "plan", "paper-small", "--vehicle", "uav1", "--iterations", "3", "--json"], cwd=tmp_path)
    assert shipped.returncode == 0, shipped.stderr
    assert json.loads(shipped.stdout)["vehicles"][0]["status"] == "ok"

    (tmp_path / "own.yaml").write_text(OWN_MISSION)
    own = _run([tool, "plan", "own.yaml", "--plan-out", "own.plan", "--json"], cwd=tmp_path)
    assert own.returncode == 0, own.stderr
    # under the mezzanine: as high as keeps the airframe's 1.3 m corridor and the 0.1 m margin (5.5 - 1.4)
    climb_m = json.loads(own.stdout)["vehicles"][0]["takeoff_climb_m"]
    assert abs(climb_m - 4.1) < 1e-3 and (tmp_path / "own.plan").is_file()

    bench = _run([tool, "bench", "--maps", "paper", "--algorithms", "adapted-rrt-exgwo", "--configs", "4x1", "--runs", "1",
                  "--jobs", "1", "--no-figures", "--quiet", "--out", "bench"], cwd=tmp_path)
    assert bench.returncode == 0, bench.stderr[-1500:]
    assert {"table_small.md", "table_large.md"} <= {p.name for p in (tmp_path / "bench").iterdir()}

    unit = _run([tool, "systemd-unit"], cwd=tmp_path)
    assert unit.returncode == 0 and f"ExecStart={installed / 'arrt-mav'} serve" in unit.stdout
    config = _run([tool, "systemd-unit", "--config"], cwd=tmp_path)
    assert config.returncode == 0 and "autopilot_url:" in config.stdout


def test_the_wheel_runs_the_demo_from_an_empty_folder(installed, tmp_path):
    demo = _run([str(installed / "arrt-mav"), "demo", "--out", "out"], cwd=tmp_path)
    assert demo.returncode == 0, (demo.stdout[-1500:], demo.stderr[-1500:])
    assert (tmp_path / "out" / "demo-mission.plan").is_file()
