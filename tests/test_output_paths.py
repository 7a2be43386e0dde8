"""Output paths: checked before work by one rule, and a write that fails later is exit 2 naming the path."""

import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from arrt_mav.cli import main
from arrt_mav.output_paths import OutputPathError, check_output_dir, check_output_file, write_atomically, writing

REPO = Path(__file__).resolve().parents[1]


def test_files(tmp_path):
    assert check_output_file(tmp_path / "a.plan", "--plan-out") == tmp_path / "a.plan"
    (tmp_path / "old.plan").write_text("x")
    assert check_output_file(tmp_path / "old.plan", "--plan-out") == tmp_path / "old.plan"  # replaced later
    with pytest.raises(OutputPathError, match=r"--plan-out: .* is a folder; give a file name, e.g. .*out.plan"):
        check_output_file(tmp_path, "--plan-out")
    with pytest.raises(OutputPathError, match=r"--png: .*/no/a.png: folder '.*/no' does not exist \(it is not created\)"):
        check_output_file(tmp_path / "no" / "a.png", "--png")
    with pytest.raises(OutputPathError, match=r"--png: /dev/full is not a regular file"):
        check_output_file(Path("/dev/full"), "--png")
    assert not (tmp_path / "no").exists()


def test_folders(tmp_path):
    assert check_output_dir(tmp_path / "out", "--out").is_dir()  # created
    assert check_output_dir(tmp_path / "out", "--out").is_dir()  # and kept
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match=r"--out: .*/f is a file; give a folder"):
        check_output_dir(tmp_path / "f", "--out")
    with pytest.raises(OutputPathError, match=r"--out: .*/a/b: folder '.*/a' does not exist"):
        check_output_dir(tmp_path / "a" / "b", "--out")


def test_writing_names_the_option_and_path():
    with pytest.raises(OutputPathError, match=r"--png: /x.png: cannot write: No space left on device"):
        with writing("--png", Path("/x.png")):
            raise OSError(28, "No space left on device")


def test_writing_names_the_file_that_failed_not_the_option_value():
    with pytest.raises(OutputPathError, match=r"--plan-out: /d/q-uav2: cannot write: Is a directory"):
        with writing("--plan-out", Path("/d/q")):
            raise IsADirectoryError(21, "Is a directory", "/d/q-uav2")


def _fail(temporary: Path) -> None:
    temporary.write_text("half")
    raise OSError(28, "No space left on device")


def test_a_failed_write_keeps_every_old_file_and_leaves_no_temporary(tmp_path):
    first, second = tmp_path / "a.plan", tmp_path / "b.plan"
    first.write_text("good a")
    second.write_text("good b")
    with pytest.raises(OSError) as caught:
        write_atomically([(first, lambda t: t.write_text("new a")), (second, _fail)])
    assert caught.value.filename == str(second) and caught.value.strerror == "No space left on device"
    assert first.read_text() == "good a" and second.read_text() == "good b"  # none of the set replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.plan", "b.plan"]
    write_atomically([(first, lambda t: t.write_text("new a")), (second, lambda t: t.write_text("new b"))])
    assert first.read_text() == "new a" and second.read_text() == "new b"
    assert oct(first.stat().st_mode & 0o777) != oct(0o600)  # an ordinary file, not mkstemp's private one


def test_every_per_vehicle_plan_file_is_checked_before_planning(tmp_path, capsys, monkeypatch):
    """--plan-out FILE with three vehicles writes FILE-<id>; one of them a folder is refused before any work."""
    import arrt_mav.fleet.plan_command as plan_command

    monkeypatch.setattr(plan_command, "plan_vehicles", lambda *a: pytest.fail("planned before checking the outputs"))
    (tmp_path / "q-uav2").mkdir()
    code = main(["plan", "paper-small", "--plan-out", str(tmp_path / "q")])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.splitlines() == [f"arrt-mav plan: --plan-out: {tmp_path / 'q-uav2'} is a folder; "
                                f"give a file name, e.g. {tmp_path / 'q-uav2' / 'out.plan'}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q-uav2"]


def _small_files_only() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead of killing
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


def test_a_write_that_fails_after_planning_is_exit_2_naming_the_path(tmp_path):
    """A PNG larger than the process may write (as on a full disk): one line, exit 2, no traceback."""
    png = tmp_path / "big.png"
    png.write_bytes(b"the good picture of an earlier run")
    proc = subprocess.run([sys.executable, "-m", "arrt_mav.cli", "plan", str(REPO / "missions" / "paper-small.yaml"),
                           "--vehicle", "uav1", "--population", "4", "--iterations", "1", "--png", str(png)],
                          capture_output=True, text=True, preexec_fn=_small_files_only, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [f"arrt-mav plan: --png: {png}: cannot write: File too large"]
    assert png.read_bytes() == b"the good picture of an earlier run"  # not truncated
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.png"]  # no temporary left


def test_a_late_plan_out_failure_names_the_vehicle_file_and_writes_none_of_the_set(tmp_path):
    target = tmp_path / "q"
    proc = subprocess.run([sys.executable, "-m", "arrt_mav.cli", "plan", str(REPO / "missions" / "paper-small.yaml"),
                           "--population", "4", "--iterations", "1", "--plan-out", str(target)],
                          capture_output=True, text=True, preexec_fn=_small_files_only, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [f"arrt-mav plan: --plan-out: {tmp_path / 'q-uav1'}: cannot write: File too large"]
    assert list(tmp_path.iterdir()) == []
