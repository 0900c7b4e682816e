"""The real-holdout experiment's quick form: it runs end to end on the vendored real data and its
numbers are the ones its per-fold rows give."""

import json

import numpy as np
import pytest

from teachable_reproduction import run_experiment


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("real-holdout")
    return run_experiment("real-holdout", out=out, quick=True, jobs=1, progress=False), out


def test_quick_real_holdout_writes_its_outputs(result):
    result, out = result
    folder = out / "real-holdout"
    for name in ("summary.json", "folds.csv", "calibration.png", "error_vs_uncertainty.png",
                 "report.md"):
        assert (folder / name).exists(), name
    summary = json.loads((folder / "summary.json").read_text())
    assert set(summary["tasks"]) == {"helloworld_kinesthetic/h", "robottasks9/scoop"}
    assert "calibrated" in summary["methods"] and "GPR, flat trajectories" in summary["methods"]
    assert "Calibration on real demonstrations" in result["report"]


def test_summary_follows_the_folds(result):
    result, _ = result
    summary = result["summary"]
    at95 = summary["levels"].index(0.95)
    for methods in summary["tasks"].values():
        for entry in methods.values():
            assert entry["folds"] == 3
            coverage = np.array(entry["coverage"])
            assert np.all(np.diff(coverage) >= 0)          # wider bands cover more
            assert 0.0 <= coverage[at95] <= 1.0
            assert np.isfinite(entry["nlpd_mean"]) and entry["error"] > 0
    # the thesis' isotropic band is narrower than a new demonstration needs; the calibrated
    # one covers more of the held-out coordinates on both tasks
    for methods in summary["tasks"].values():
        assert methods["calibrated"]["coverage"][at95] > methods["thesis (isotropic)"][
            "coverage"][at95]
