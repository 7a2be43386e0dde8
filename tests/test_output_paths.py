"""Output paths: checked before work by one rule, and a write that fails later is exit 2 naming the path."""

import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from arrt_mav.output_paths import OutputPathError, check_output_dir, check_output_file, writing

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


def _small_files_only() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead of killing
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


def test_a_write_that_fails_after_planning_is_exit_2_naming_the_path(tmp_path):
    """A PNG larger than the process may write (as on a full disk): one line, exit 2, no traceback."""
    png = tmp_path / "big.png"
    proc = subprocess.run([sys.executable, "-m", "arrt_mav.cli", "plan", str(REPO / "missions" / "paper-small.yaml"),
                           "--vehicle", "uav1", "--population", "4", "--iterations", "1", "--png", str(png)],
                          capture_output=True, text=True, preexec_fn=_small_files_only, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == f"arrt-mav plan: --png: {png}: cannot write: File too large"
    assert "Traceback" not in proc.stderr
