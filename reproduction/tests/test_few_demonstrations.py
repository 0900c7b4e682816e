"""The few-demonstrations experiment: its quick form end to end, its teacher, and that its
numbers are the ones its per-goal rows give."""

import csv

import numpy as np
import pytest

from teachable.basis import phase
from teachable_reproduction.common import load_config
from teachable_reproduction.few_demonstrations import ReachTeacher, band_scores, grid_goals

from .helpers import quick_result


@pytest.fixture(scope="module")
def result(quick_reproduction):
    return quick_result(quick_reproduction, "few-demonstrations")


def test_the_teacher_reaches_its_goal_from_its_start_and_varies_like_a_person():
    teacher = ReachTeacher(start=(0.3, -0.25, 0.3))
    goal = np.array([0.45, 0.0, 0.2])
    ideal = teacher.ideal(goal, phase(50))
    np.testing.assert_allclose(ideal[0], teacher.start, atol=1e-12)
    np.testing.assert_allclose(ideal[-1], goal, atol=1e-12)
    rng = np.random.default_rng(0)
    demonstrations = [teacher.demonstrate(goal, rng) for _ in range(5)]
    for d in demonstrations:
        np.testing.assert_allclose(d[-1], goal, atol=1e-9)    # the deviations vanish at the ends
    assert len({len(d) for d in demonstrations}) > 1           # a person records for as long
    other = teacher.ideal(goal + [0.0, 0.1, 0.0], phase(50))
    assert np.max(np.abs(other - ideal)) > 0.01                # the goal shapes the path


def test_quick_form_writes_its_outputs_and_its_counts_follow_the_rows(result):
    summary, folder = result["summary"], result["folder"]
    for name in ("goals.csv", "few_demonstrations.png", "report.md"):
        assert (folder / name).exists(), name
    config = load_config("few-demonstrations", quick=True)
    assert list(summary["by_m"]) == [str(m) for m in config["ms"]]
    assert summary["n_goals"] == len(grid_goals(config)) == 27
    with (folder / "goals.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["method"] == "calibrated"]
    for m, entry in summary["by_m"].items():
        mine = [r for r in rows if r["m"] == m]
        certain = [r["certain"] == "True" for r in mine]
        failed = [r["failed"] == "True" for r in mine]
        calibrated = entry["methods"]["calibrated"]
        assert calibrated["n_certain"] == sum(certain)
        assert calibrated["n_false"] == sum(c and f for c, f in zip(certain, failed, strict=True))
        assert 0 <= calibrated["certified"]["low"] <= calibrated["certified"]["high"] <= 27
        for name, method in entry["methods"].items():
            assert method["path_rmse"]["low"] >= 0
            assert 0.0 <= method["coverage95"]["low"] <= method["coverage95"]["high"] <= 1.0
            with (folder / "goals.csv").open() as handle:
                per_goal = [float(r["coverage95"]) for r in csv.DictReader(handle)
                            if r["method"] == name and r["m"] == m]
            assert method["coverage95"]["mean"] == pytest.approx(np.mean(per_goal), rel=1e-12)
        nlpd = {name: method["nlpd"]["mean"] for name, method in entry["methods"].items()}
        assert entry["nlpd_below_every_baseline"] == all(
            nlpd["calibrated"] < v for n, v in nlpd.items() if n != "calibrated")
    assert set(summary["targets"]) >= {"coverage95_in_0.90_0.98_at_every_m",
                                       "nlpd_below_every_baseline_at_every_m"}
    assert "Few demonstrations" in result["report"]
    assert "predictive band against a new demonstration" in result["report"]


def test_with_three_demonstrations_of_a_3d_goal_the_gate_certifies_nothing(result):
    calibrated = result["summary"]["by_m"]["3"]["methods"]["calibrated"]
    assert calibrated["n_certain"] == 0
    assert calibrated["untrusted"] == len(result["summary"]["seeds"])


def test_band_scores_count_coordinates_inside_the_band_and_their_density():
    mean = np.zeros((2, 4, 3))
    variance = np.full((2, 4, 3), 0.25)                     # sigma 0.5: the band is +-0.98
    new = np.zeros((2, 4, 3))
    new[0, 0, 0], new[0, 1, 1] = 0.97, 0.99                 # one inside, one outside
    scores = band_scores(new, mean, variance)
    assert scores["coverage95"] == pytest.approx([11 / 12, 1.0])
    z2 = new[0] ** 2 / 0.25
    expected = np.mean(0.5 * np.log(2 * np.pi * 0.25) + 0.5 * z2)
    assert scores["nlpd"][0] == pytest.approx(expected, rel=1e-12)
    assert scores["nlpd"][1] == pytest.approx(0.5 * np.log(2 * np.pi * 0.25), rel=1e-12)
