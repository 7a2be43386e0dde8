"""Output paths checked before any work, and write failures named: one rule for every file and folder we write.

Files (`plan --plan-out`, `--png`, `--intents-out`):
- an existing folder, device or pipe where a file is meant is an error (nothing is written into it);
- the parent folder must exist (it is never created) and be writable;
- an existing regular file is replaced.

Folders (`bench --out`, `demo --out`, the daemon's `state_dir`):
- an existing file is an error; the folder itself is created if missing, its parent must exist.

A write that fails later (disk full, removed folder) raises OutputPathError naming the option
and the path that failed, which the CLI prints as its one line with exit 2. Files are written
atomically (`write_atomically`): a failed write never truncates the file it was to replace.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the option and the path."""


def _writable_folder(folder: Path, option: str, path: Path) -> None:
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise OutputPathError(f"{option}: {path}: folder {str(folder)!r} {what} (it is not created)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option}: {path}: folder {str(folder)!r} is not writable")


def check_output_file(path: Path, option: str) -> Path:
    """`path` as given, after the checks above; raises OutputPathError."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OutputPathError(f"{option}: {path}: {exc.strerror or exc}") from None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise OutputPathError(f"{option}: {path} is a folder; give a file name, e.g. {path / ('out' + _suffix(option))}")
        if not stat.S_ISREG(info.st_mode):
            raise OutputPathError(f"{option}: {path} is not a regular file (a device or pipe); give a file name")
        if not os.access(path, os.W_OK):
            raise OutputPathError(f"{option}: {path} is not writable")
    _writable_folder(path.absolute().parent, option, path)
    return path


def check_output_dir(path: Path, option: str, create: bool = True) -> Path:
    """`path` as a folder, created if missing and `create` (its parent must exist); raises OutputPathError.
    create=False checks only, for a command that has more of its input to check before it writes."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{option}: {path} is a file; give a folder")
    if not path.is_dir():
        _writable_folder(path.absolute().parent, option, path)
        if not create:
            return path
        try:
            path.mkdir()
        except OSError as exc:
            raise OutputPathError(f"{option}: {path}: cannot create the folder: {exc.strerror or exc}") from None
    elif not os.access(path, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option}: {path}: folder is not writable")
    return path


def plan_file_path(target: Path, vehicle_id: str, vehicles: int) -> Path:
    """`--plan-out FILE`: FILE.plan for one vehicle, FILE-<id>.plan for each of several."""
    return target if vehicles == 1 else target.with_name(f"{target.stem}-{vehicle_id}{target.suffix}")


def _current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomically(files: Sequence[tuple[Path, Callable[[Path], None]]]) -> None:
    """Write each (path, write) pair: `write(temporary)` fills a temporary file in the path's own folder,
    and only when every one is written are they renamed into place. A failure leaves every existing file
    as it was and no temporary behind; the OSError raised names the path (not the temporary)."""
    temporaries: list[tuple[Path, Path]] = []
    try:
        for path, write in files:
            folder = path.absolute().parent
            try:
                if not folder.is_dir():
                    raise FileNotFoundError(2, "folder does not exist")
                fd, name = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
                os.close(fd)
                temporaries.append((Path(name), path))
                write(Path(name))
                os.chmod(name, 0o666 & ~_current_umask())  # mkstemp makes 0600; an output is an ordinary file
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        for temporary, path in temporaries:
            try:
                os.replace(temporary, path)
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        for temporary, _ in temporaries:
            temporary.unlink(missing_ok=True)


@contextmanager
def writing(option: str, path: Path) -> Iterator[None]:
    """Turn an OSError while writing into OutputPathError naming the option and the path that failed
    (`path`, or the file of several it stands for, e.g. FILE-uav2.plan of `--plan-out FILE`)."""
    try:
        yield
    except OSError as exc:
        failed = exc.filename or path
        raise OutputPathError(f"{option}: {failed}: cannot write: {exc.strerror or exc}") from None


def _suffix(option: str) -> str:
    return {"--plan-out": ".plan", "--png": ".png", "--intents-out": ".json"}.get(option, "")
