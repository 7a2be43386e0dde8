"""The files that ship with arrt-mav: mission maps, obstacle files and the systemd unit and config.

In an installed wheel they are package data, `arrt_mav/_data/{missions,obstacles,systemd}/`
(setup.py copies the repository's top-level folders there at build time), found with
importlib.resources. In a checkout or an editable install they are those top-level folders.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

DATA_FOLDERS = ("missions", "obstacles", "systemd")
UNIT_FILE = "arrt-mav.service"
CONFIG_FILE = "arrt-mav.yaml"


def data_dir(folder: str) -> Path:
    """The folder of shipped files: "missions", "obstacles" or "systemd"."""
    if folder not in DATA_FOLDERS:
        raise ValueError(f"data folder: expected one of {', '.join(DATA_FOLDERS)}, got {folder!r}")
    packaged = resources.files("arrt_mav").joinpath("_data", folder)
    if packaged.is_dir():
        return Path(str(packaged))  # wheels install unzipped: a real folder (map files refer to ../obstacles/)
    checkout = Path(__file__).resolve().parents[1] / folder
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(2, "shipped data folder not found (a broken install?)", str(packaged))


def shipped_mission(name: str) -> Path:
    """A shipped mission map by name, e.g. "paper-small" -> .../missions/paper-small.yaml."""
    return data_dir("missions") / f"{name.removesuffix('.yaml')}.yaml"


def mission_path(path: Path) -> Path:
    """The path itself, or a shipped map when a bare name like `paper-small` is no file here."""
    if path.exists() or len(path.parts) != 1:
        return path
    shipped = shipped_mission(path.name)
    return shipped if shipped.is_file() else path


def shipped_missions() -> list[str]:
    """The names of the shipped mission maps, sorted."""
    return sorted(p.stem for p in data_dir("missions").glob("*.yaml"))


def systemd_file(name: str) -> Path:
    return data_dir("systemd") / name


def unit_text(executable: Path) -> str:
    """The shipped systemd unit with ExecStart running `executable` (an installed arrt-mav)."""
    lines = []
    for line in systemd_file(UNIT_FILE).read_text().splitlines(keepends=True):
        if line.startswith("ExecStart="):
            _, _, arguments = line.removeprefix("ExecStart=").partition(" ")
            line = f"ExecStart={Path(executable).absolute()} {arguments or chr(10)}"
        lines.append(line)
    return "".join(lines)
