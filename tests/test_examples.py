"""The examples run as a user would run them, from the repository."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_learn_real_demonstrations_example(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "learn_real_demonstrations.py"), "--task", "h",
         "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "held-out RMSE" in result.stdout
    assert (tmp_path / "h_loo.png").stat().st_size > 10_000
    rows = (tmp_path / "h_loo.csv").read_text().splitlines()
    assert len(rows) == 1 + 8          # a header and one row per held-out demonstration
