"""The few-demonstrations experiment: its quick form end to end, its teacher, and that its
numbers are the ones its per-goal rows give."""

import csv

import numpy as np
import pytest

from teachable.basis import phase
from teachable_reproduction.common import load_config
from teachable_reproduction.few_demonstrations import ReachTeacher, grid_goals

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
        for method in entry["methods"].values():
            assert method["path_rmse"]["low"] >= 0
    assert "Few demonstrations" in result["report"]


def test_with_three_demonstrations_of_a_3d_goal_the_gate_certifies_nothing(result):
    calibrated = result["summary"]["by_m"]["3"]["methods"]["calibrated"]
    assert calibrated["n_certain"] == 0
    assert calibrated["untrusted"] == len(result["summary"]["seeds"])
