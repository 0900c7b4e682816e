"""The active-request benchmark (``benchmarks/bench_iteration.py``) runs against scikit-learn
and agrees with it: a small cell of each weight covariance, as a subprocess."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARK = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_iteration.py"


@pytest.mark.slow
@pytest.mark.parametrize("weight_covariance", ["isotropic", "learned"])
def test_a_small_cell_agrees_with_scikit_learn(tmp_path, weight_covariance):
    subprocess.run([sys.executable, str(BENCHMARK), "--m", "30", "--K", "200", "--budget",
                    "0.05", "--max-iterations", "3", "--max-iterations-teachable", "3",
                    "--weight-covariance", weight_covariance, "--out", str(tmp_path)],
                   check=True, capture_output=True, text=True, timeout=300)
    cell, = json.loads((tmp_path / "results.json").read_text())["cells"]
    agreement = cell["agreement"]
    assert agreement["ok"] and agreement["picks_agree"]
    assert agreement["variance_sklearn"] < 1e-8 and agreement["uncertainty_sklearn"] < 1e-8
    assert set(cell["methods"]) == {"teachable", "sklearn", "naive"}
    assert (tmp_path / "results.md").read_text().startswith("# One active-request iteration")
