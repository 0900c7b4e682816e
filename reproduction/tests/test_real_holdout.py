"""The real-holdout experiment's quick form: it runs end to end on the vendored real data and its
numbers are the ones its per-fold rows give."""

import csv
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


# ---------------------------------------------------------------------- contexts on the path
from teachable.basis import gaussian_basis  # noqa: E402
from teachable.io import load_real_task  # noqa: E402
from teachable.promp import ProMPEncoder  # noqa: E402
from teachable_reproduction.holdout_curve import (  # noqa: E402
    context_r2,
    m_labels,
    mode_contexts,
    training_subset,
)
from teachable_reproduction.holdout_methods import (  # noqa: E402
    Fold,
    calibrated_through_context,
    promp_start,
)

SETTINGS = {"n_basis": 15, "n_steps": 100, "ridge": 1e-4, "n_restarts": 0, "random_state": 0}


@pytest.fixture(scope="module")
def letter_h():
    demonstrations = load_real_task("helloworld_kinesthetic/h", positions_only=True)
    encoder = ProMPEncoder(15, 100, 1e-4)
    return demonstrations, np.array([encoder.to_phase(d.trajectory) for d in demonstrations])


def test_mid_context_is_the_demonstrations_own_point_at_phase_half(letter_h):
    demonstrations, on_phase = letter_h
    mid = mode_contexts(on_phase, "mid", 2)
    # 100 steps: phase 0.5 lies half way between steps 49 and 50
    np.testing.assert_allclose(mid, 0.5 * (on_phase[:, 49] + on_phase[:, 50]))
    both = mode_contexts(on_phase, "start+mid", 2)
    assert both.shape == (len(demonstrations), 4)
    np.testing.assert_allclose(both[:, :2], [d.trajectory[0] for d in demonstrations])
    np.testing.assert_allclose(both[:, 2:], mid)
    with pytest.raises(ValueError, match="context mode"):
        mode_contexts(on_phase, "end", 2)


def _smooth_point(prediction, phase):
    phi = gaussian_basis(np.array([phase]), prediction.weight_mean.shape[0],
                         prediction.basis_width)[0]
    return phi @ prediction.weight_mean


@pytest.mark.parametrize("mode, phases", [("mid", (0.5,)), ("start+mid", (0.0, 0.5))])
def test_calibrated_and_promp_pass_through_the_context(letter_h, mode, phases):
    demonstrations, on_phase = letter_h
    contexts = mode_contexts(on_phase, mode, 2)
    train = np.arange(1, 6)
    fold = Fold(contexts[train], on_phase[train], [demonstrations[i].trajectory for i in train],
                contexts[0], SETTINGS, phases)
    answer = calibrated_through_context(fold)
    grid = np.linspace(0, 1, 100)
    for phase, point in fold.via_points():
        # the band pinches where the prediction is held: the mean path is at the point there
        predicted = np.array([np.interp(phase, grid, answer.mean[:, d]) for d in range(2)])
        np.testing.assert_allclose(predicted, point, atol=0.05 * np.ptp(on_phase))
    # held out: the context is not one the skill saw
    assert not np.any(np.all(np.isclose(fold.contexts, fold.context), axis=1))
    promp = promp_start(fold)
    for phase, point in fold.via_points():
        predicted = np.array([np.interp(phase, grid, promp.mean[:, d]) for d in range(2)])
        np.testing.assert_allclose(predicted, point, atol=0.05 * np.ptp(on_phase))


def test_the_skill_itself_passes_exactly_through_the_mid_point(letter_h):
    from teachable.skill import Skill

    demonstrations, on_phase = letter_h
    contexts = mode_contexts(on_phase, "mid", 2)
    skill = Skill(n_basis=15, n_steps=100, ridge=1e-4, weight_covariance="learned",
                  normalize=True, context_phase=0.5)
    for context, demonstration in zip(contexts[1:], demonstrations[1:], strict=True):
        skill.add_demonstration(context, demonstration.trajectory)
    skill.fit_hyperparameters(n_restarts=0, random_state=0)
    prediction = skill.predict(contexts[0])
    np.testing.assert_allclose(_smooth_point(prediction, 0.5), contexts[0], atol=1e-6)


def test_learning_curve_subsets():
    assert m_labels([3, 5, 8, "all"], 7) == ["3", "5", "all"]
    assert m_labels([3, "all"], 8) == ["3", "all"]
    for held in range(4):
        subset = training_subset("robottasks9/scoop", held, "3", 9)
        assert len(subset) == 3 and held not in subset and len(set(subset)) == 3
        # the same draw every time it is asked (so for every method and context mode)
        np.testing.assert_array_equal(subset, training_subset("robottasks9/scoop", held, "3", 9))
    assert list(training_subset("robottasks9/scoop", 2, "all", 9)) == [0, 1, 3, 4, 5, 6, 7, 8]


def test_r2_is_computed_on_held_out_items_only():
    rng = np.random.default_rng(0)
    contexts = rng.normal(size=(12, 2))
    # weights a smooth function of the context along one direction: predictable
    direction = rng.normal(size=30)
    weights = np.outer(np.sin(contexts[:, 0]) * 5, direction) + 0.01 * rng.normal(size=(12, 30))
    assert context_r2(contexts, weights)["r2"][0] > 0.9
    # weights unrelated to the context: an in-sample fit could explain them, held out cannot
    noise = rng.normal(size=(12, 30))
    result = context_r2(contexts, noise)
    assert all(r < 0.3 for r in result["r2"])
    assert np.all(np.diff(result["variance_share"]) <= 0)


def test_quick_learning_curve_is_shared_by_every_method(result):
    result, out = result
    curve = result["summary"]["learning_curve"]
    entry = curve["tasks"]["mid"]["helloworld_kinesthetic/h"]
    assert list(entry["m"]) == ["3", "all"]
    assert len(entry["context_r2"]["r2"]) == 3
    with (out / "real-holdout" / "curve_folds.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert {r["method"] for r in rows} == set(curve["methods"])
    by_fold = {}
    for cells in rows:
        by_fold.setdefault((cells["m"], cells["held_out"]), set()).add(cells["train"])
        n_train = len(cells["train"].split())
        assert n_train == (3 if cells["m"] == "3" else 7)
        assert cells["held_out"] not in cells["train"].split()
    assert len(by_fold) == 6 and all(len(trains) == 1 for trains in by_fold.values())
    for methods in curve["by_mode"]["mid"].values():
        for stats in methods.values():
            assert 0.0 <= stats["coverage95"]["low"] <= stats["coverage95"]["high"] <= 1.0
            assert stats["error"]["low"] >= 0.0
    assert set(entry["targets"]["3"]) == {"coverage95_in_0.90_0.98", "nlpd_below_every_baseline",
                                          "error_within_1.05_of_gpr_and_promp"}
    for m, methods in entry["m"].items():
        best = min(methods[n]["error"]["mean"] for n in curve["path_baselines"])
        low, high = entry["error_ratio_interval"][m]
        assert low <= methods["calibrated"]["error"]["mean"] / best <= high
        assert entry["targets"][m]["error_within_1.05_of_gpr_and_promp"] == (
            methods["calibrated"]["error"]["mean"] <= 1.05 * best)
    assert "error ratio" in result["report"]
    assert "learning curve" in result["report"]
    assert (out / "real-holdout" / "learning_curve.png").exists()


# ---------------------------------------------------------------------- full poses
def test_quick_pose_comparison_follows_its_folds(result):
    result, out = result
    summary = result["summary"]
    pose = summary["pose"]
    assert summary["pose_seeds"] == [3] and set(pose["tasks"]) == {"robottasks9/scoop"}
    assert summary["seeds"] == [0, 1] and summary["curve_seeds"] == [2]   # as before
    with (out / "real-holdout" / "pose_folds.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert {r["method"] for r in rows} == set(pose["methods"])
    assert {"GPR, flat [position, quaternion]", "teachable pose (calibrated)"} <= set(
        pose["methods"])
    entry = pose["tasks"]["robottasks9/scoop"]
    for name, scores in entry["methods"].items():
        mine = [r for r in rows if r["method"] == name]
        assert [int(r["held_out"]) for r in mine] == [0, 1, 2]
        for key, value in scores.items():
            assert value == pytest.approx(np.mean([float(r[key]) for r in mine]), rel=1e-12)
        assert scores["max_norm_error"] < 1e-9 and 0 < scores["orientation_error_deg"] < 30
    coverage = entry["methods"]["teachable pose (calibrated)"]["orientation_coverage"]
    assert 0.0 <= coverage <= 1.0
    ratio = entry["ratio_to_gpr"]["orientation"]
    assert ratio == pytest.approx(
        entry["methods"]["teachable pose (calibrated)"]["orientation_error_deg"]
        / entry["methods"]["GPR, flat [position, quaternion]"]["orientation_error_deg"])
    low, high = entry["ratio_to_gpr_interval"]["orientation"]
    assert low <= ratio <= high
    assert pose["targets"]["robottasks9/scoop"]["orientation_error_within_1.05_of_gpr"] == (
        ratio <= 1.05)
    assert entry["sign_flip_change"] <= 1e-6
    assert pose["targets"]["robottasks9/scoop"]["sign_flips_change_nothing_1e-6"]
    assert "Full poses on real demonstrations" in result["report"]


def test_paired_ratio_interval_resamples_folds_in_pairs():
    from teachable_reproduction.common import paired_ratio_interval

    baseline = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    # The same errors: every resample's ratio is exactly 1.
    assert paired_ratio_interval(baseline, baseline) == (1.0, 1.0)
    # Twice as large in every fold, however the folds scatter: exactly 2.
    assert paired_ratio_interval(2 * baseline, baseline) == pytest.approx((2.0, 2.0))
    # Worse in one fold only: the interval holds the ratio of means and reaches down to 1.
    mine = baseline.copy()
    mine[4] = 10.0
    low, high = paired_ratio_interval(mine, baseline)
    assert low == pytest.approx(1.0) and low < mine.mean() / baseline.mean() < high
    assert paired_ratio_interval(mine, baseline) == (low, high)        # seeded
    with pytest.raises(ValueError, match="per-fold arrays"):
        paired_ratio_interval(mine, baseline[:3])
