"""Every experiment in its --quick form: outputs exist and the thesis' directions hold."""

import json

import numpy as np
import pytest

from teachable.cli import main
from teachable_reproduction import run_experiment

from .helpers import quick_result


@pytest.fixture(scope="module")
def quick(quick_reproduction):
    """The 2-D experiments of the suite's one quick reproduction."""
    return quick_reproduction, {
        name: quick_result(quick_reproduction, name)
        for name in ("sine", "active-request", "self-exploration", "grid-exploration")}


def test_outputs_are_written(quick):
    out, results = quick
    for name in results:
        folder = out / name
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["seeds"] == list(range(len(summary["seeds"])))
        assert (folder / "report.md").read_text().startswith("## ")
        assert any(p.suffix == ".png" for p in folder.iterdir())
        assert any(p.suffix == ".csv" for p in folder.iterdir())


def test_sine_max_variance_beats_random(quick):
    s = quick[1]["sine"]["summary"]["strategies"]
    for key in ("10", "20"):
        assert s["max-variance"]["rmse_at"][key]["mean"] < s["random"]["rmse_at"][key]["mean"]


def test_active_request_directions(quick):
    s = quick[1]["active-request"]["summary"]["strategies"]
    mu, rnd = s["max-uncertainty"], s["random"]
    assert mu["iterations_to_certain"]["mean"] < rnd["iterations_to_certain"]["mean"]
    assert mu["rmse"]["mean"][1] < rnd["rmse"]["mean"][1]       # RMSE falls faster
    assert mu["rmse"]["mean"][1] < mu["rmse"]["mean"][0]
    assert "integrated-variance" in s


def test_self_exploration_needs_fewer_humans(quick):
    s = quick[1]["self-exploration"]["summary"]["strategies"]
    a, e = s["active-request"], s["self-exploration"]
    assert (e["final_human_demonstrations"]["mean"] < a["final_human_demonstrations"]["mean"])
    assert e["iterations_to_certain"]["reached"] == e["iterations_to_certain"]["runs"]


def test_grid_certain_area_grows(quick):
    area = np.array(quick[1]["grid-exploration"]["summary"]["strategies"]["self-exploration"]
                    ["certain_fraction"]["mean"])
    assert np.all(np.diff(area) >= -1e-12) and area[-1] > area[0] + 0.2


def test_grid_reports_the_teachers_own_demonstrations_against_the_test(quick):
    result = quick[1]["grid-exploration"]
    summary = result["summary"]
    floor = summary["teacher_floor"]
    assert floor["pooled"]["tested"] == summary["config"]["grid_size"] ** 2 * len(summary["seeds"])
    assert 0 < floor["path_rmse"] < 1.0        # imperfect, and well inside the 1 cm tolerance
    assert "The teacher's own demonstrations" in result["report"]


def test_an_ideal_teacher_passes_its_own_test():
    from teachable_reproduction.common import load_config
    from teachable_reproduction.drawing import judge_teacher, workspace

    config = load_config("grid-exploration", {"teacher": {"imperfection": 0.0}})
    ws = workspace(config)
    floor = judge_teacher(config, ws, ws.grid(5), seed=0)
    assert floor["tested"] == 25 and floor["failed"] == 0 and floor["path_rmse"] < 1e-2


def test_results_do_not_depend_on_jobs(tmp_path):
    a = run_experiment("active-request", quick=True, seeds=3, out=tmp_path / "a", jobs=1,
                       progress=False)["summary"]
    b = run_experiment("active-request", quick=True, seeds=3, out=tmp_path / "b", jobs=2,
                       progress=False)["summary"]
    assert a["strategies"] == b["strategies"]


def test_cli_experiment_and_errors(tmp_path, capsys):
    assert main(["experiment", "sine", "--quick", "--seeds", "2", "--out", str(tmp_path),
                 "--no-progress", "--jobs", "1"]) == 0
    assert (tmp_path / "sine" / "summary.json").exists()
    assert main(["experiment", "sine", "--quick", "--seeds", "0", "--out", str(tmp_path),
                 "--no-progress"]) == 1
    assert "Expected seeds >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["experiment", "no-such-experiment"])


def test_path_errors_read_the_sessions_candidate_set():
    """The drawing experiments' metrics come from the session's own candidate set and equal a
    fresh prediction; a session over other candidates is refused."""
    from teachable.teaching import TeachingSession
    from teachable.worlds import DrawingTeacher, DrawingWorkspace
    from teachable_reproduction.common import make_skill
    from teachable_reproduction.drawing import PathErrors

    workspace = DrawingWorkspace()
    rng = np.random.default_rng(0)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = make_skill({"n_basis": 5, "n_steps": 50, "ridge": 1e-4, "length_scale": 4.0,
                        "noise": 2.5e-3})
    for goal in workspace.random_goals(3, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    goals = workspace.random_goals(10, rng)
    errors = PathErrors(teacher, goals, 50)
    record = TeachingSession(skill, goals, unc_max=0.2, observers=[errors]).record_state()
    reference = np.array([teacher.ideal_path(g, 50) for g in goals])
    means = skill.predict_mean(goals)
    rmse = np.sqrt(np.mean(np.sum((means - reference) ** 2, axis=-1)))
    np.testing.assert_allclose(record.metrics["rmse"], rmse, rtol=1e-10)
    np.testing.assert_allclose(record.metrics["goal_error"],
                               np.mean(np.linalg.norm(means[:, -1] - goals, axis=1)), rtol=1e-10)
    with pytest.raises(ValueError, match="candidates are the goals"):
        TeachingSession(skill, goals[:5], unc_max=0.2, observers=[errors]).record_state()


def test_the_page_starts_with_the_drawing_experiments_skill_and_trigger():
    """The page's defaults (teachable.web.defaults, written out there) are the drawing
    experiments' config: the same unc_max and the same skill, for D = 2."""
    from teachable.web.defaults import UNC_MAX, default_skill
    from teachable_reproduction.common import load_config, make_skill

    config = load_config("active-request")
    assert UNC_MAX == config["unc_max"]
    experiments = make_skill(config["skill"]).get_config()       # D is set by its first item
    page = default_skill().get_config()
    # the page's kernels are teachable's own, the experiments' scikit-learn's: the same
    # classes and parameters (tests/gp/test_numpy_kernels.py: the same numbers)
    assert page["kernel"]["library"] == "teachable"
    assert {**page, "kernel": _without_library(page["kernel"])} == {**experiments, "n_dims": 2}


def _without_library(description):
    if isinstance(description, dict):
        return {key: _without_library(value) for key, value in description.items()
                if key != "library"}
    return description
