"""test_compiler.py drives the daemon's job pipeline with the scripted transport and job helpers of
tests/mavlink/ (test_job_pipeline.py, test_uploader.py): that folder is importable from here too."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "mavlink"))
