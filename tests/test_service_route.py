"""The README's service steps, run in a temporary root: the wheel in /opt/arrt-mav, the settings and the map
in /etc/arrt-mav, the unit in /etc/systemd/system, checked with `systemd-analyze verify --root` and
`security --offline=true` where systemd-analyze exists (no systemd needs to run).

Each step of the README block runs as written with its absolute paths moved under the root, except what
needs a live system: apt-get, useradd and systemctl are only checked for what they say (the user the unit
runs as, in dialout), `warm` (minutes of compiling) is checked for its cache folder, and the venv is
made as tests/test_wheel.py makes one (offline: its dependencies seen through a .pth). The example
settings are checked against the daemon's defaults.
"""

from __future__ import annotations

import dataclasses
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from test_wheel import build_wheel, install_wheel

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.wheel, pytest.mark.timeout(900)]
LIVE_SYSTEM_ONLY = ("apt-get", "useradd", "systemctl", "runuser")


def readme_steps() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- service-steps[^>]*-->\s*```sh\n(.*?)```\s*<!-- /service-steps -->", text, re.S)
    assert block, "README: the service steps block is missing"
    return [line.split("  #")[0].strip() for line in block.group(1).splitlines() if line.strip()]


def readme_wheel_folder() -> str:
    """The folder the README's build step (`pip wheel ... -w FOLDER .`) writes the wheel to."""
    build = re.search(r"pip wheel .*?-w (\S+) \.", (ROOT / "README.md").read_text())
    assert build, "README: the wheel build step is missing"
    return build.group(1)


def under(root: Path, command: str) -> str:
    """The command with its absolute system paths moved under `root`."""
    return re.sub(r"(?<![\w./-])/(opt|etc|var)/", lambda m: f"{root}/{m.group(1)}/", command)


def test_the_readme_steps_build_a_layout_systemd_accepts(tmp_path):
    steps = readme_steps()
    root = tmp_path / "root"
    (root / "etc" / "systemd" / "system").mkdir(parents=True)
    wheel = build_wheel(tmp_path)
    unit_user = None
    for step in steps:
        words = shlex.split(step)
        if words[0] in LIVE_SYSTEM_ONLY:
            if words[0] == "useradd":
                assert "--system" in words and "--groups" in words and words[words.index("--groups") + 1] == "dialout"
                unit_user = words[-1]
            if words[0] == "runuser":
                assert words[words.index("-u") + 1] == unit_user and words[-1] == "warm"
            continue
        if words[:3] == ["python3", "-m", "venv"]:
            (root / "opt").mkdir(exist_ok=True)
            install_wheel(wheel, Path(under(root, words[3])))
            continue
        if words[0].endswith("/pip") and words[1] == "install":
            # the path as written, from the clone where the README's build step put the wheel (here tmp_path)
            assert readme_wheel_folder() == wheel.parent.name
            assert (tmp_path / words[2]).resolve() == wheel.resolve(), (step, "is not where the build step writes")
            continue  # installed with the venv above
        if words[0] == "systemd-analyze":
            continue  # below, with --root
        command = under(root, step)
        if words[0] == "install":  # the service user does not exist here
            command = command.replace("-o arrt-mav -g arrt-mav ", "")
        done = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (step, done.stderr[-2000:])

    unit_path = root / "etc" / "systemd" / "system" / "arrt-mav.service"
    unit = unit_path.read_text().replace(str(root), "")  # what it says on the real system
    unit_path.write_text(unit)
    exec_start = next(line for line in unit.splitlines() if line.startswith("ExecStart="))
    assert exec_start == "ExecStart=/opt/arrt-mav/bin/arrt-mav serve --config /etc/arrt-mav/arrt-mav.yaml"
    assert f"User={unit_user}" in unit and "ProtectHome=yes" in unit
    assert (root / "opt" / "arrt-mav" / "bin" / "arrt-mav").is_file()
    assert (root / "var" / "cache" / "arrt-mav" / "numba").is_dir()

    from arrt_mav.mavlink.daemon_config import load_daemon_config
    from arrt_mav.world import load_mission

    settings = root / "etc" / "arrt-mav" / "arrt-mav.yaml"
    declared = yaml.safe_load(settings.read_text())["map_path"]
    assert declared == "/etc/arrt-mav/map.yaml"
    config = load_daemon_config(settings, map_path=str(root) + declared)
    assert load_mission(config.map_path).name == "paper-small"

    if shutil.which("systemd-analyze") is None:
        pytest.skip("systemd-analyze not installed (apt-get install systemd): the layout is built, not verified")
    # what systemd itself brings, for verify to resolve the unit's dependencies and ExecReload
    shutil.copytree("/usr/lib/systemd/system", root / "usr" / "lib" / "systemd" / "system")
    (root / "bin").mkdir()
    shutil.copy2(shutil.which("kill"), root / "bin" / "kill")
    verify = subprocess.run(["systemd-analyze", "verify", f"--root={root}", "arrt-mav.service"],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    security = subprocess.run(["systemd-analyze", "security", "--offline=true", f"--root={root}", "arrt-mav.service"],
                              capture_output=True, text=True, timeout=120)
    exposure = [line for line in security.stdout.splitlines() if "Overall exposure level" in line]
    assert exposure, security.stdout[-2000:] + security.stderr[-2000:]
    assert float(exposure[0].split(":")[1].split()[0]) <= 1.5, exposure


def test_the_example_settings_are_the_defaults():
    """Every setting is in the example, and each has its default value but the links and the map."""
    from arrt_mav.mavlink.daemon_config import DaemonConfig

    example = yaml.safe_load((ROOT / "systemd" / "arrt-mav.yaml").read_text())
    chosen = {"autopilot_url", "gcs_url", "map_path"}
    for f in dataclasses.fields(DaemonConfig):
        assert f.name in example, f"systemd/arrt-mav.yaml: {f.name} missing"
        if f.name not in chosen and f.default is not dataclasses.MISSING:
            assert example[f.name] == f.default, (f.name, example[f.name], f.default)


def test_the_unit_is_refused_for_an_arrt_mav_the_service_cannot_see(capsys):
    from arrt_mav.cli import main

    assert main(["systemd-unit", "--exec", "/home/pi/arrt/bin/arrt-mav"]) == 2
    assert "ProtectHome=yes" in capsys.readouterr().err
    assert main(["systemd-unit", "--exec", "/opt/arrt-mav/bin/arrt-mav"]) == 0
    assert "ExecStart=/opt/arrt-mav/bin/arrt-mav serve --config /etc/arrt-mav/arrt-mav.yaml" in capsys.readouterr().out


def test_serve_takes_a_shipped_map_by_name(tmp_path):
    from arrt_mav.mavlink.daemon_config import load_daemon_config
    from arrt_mav.resources import shipped_mission

    config = load_daemon_config(None, autopilot_url="udpin://127.0.0.1:14599", map_path="paper-small")
    assert config.map_path == str(shipped_mission("paper-small"))
    own = tmp_path / "own.yaml"
    own.write_text("x")
    assert load_daemon_config(None, autopilot_url="udpin://127.0.0.1:14599", map_path=str(own)).map_path == str(own)
