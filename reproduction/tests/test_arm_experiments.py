"""The arm experiments' quick forms (arm-refinement, arm-exploration, arm-joint-space), read from
the suite's one quick reproduction, with real PyBullet physics."""

import pytest

pytest.importorskip("pybullet")

from teachable_reproduction import EXPERIMENTS  # noqa: E402

from .helpers import quick_result  # noqa: E402

ARM_EXPERIMENTS = [n for n, e in EXPERIMENTS.items() if e.requires == "sim"]


def test_arm_experiments_are_registered_as_sim():
    assert {"arm-refinement", "arm-exploration", "arm-joint-space"} <= set(ARM_EXPERIMENTS)


def _pngs(folder):
    return sorted(p.name for p in folder.glob("*.png"))


def test_quick_arm_refinement(quick_reproduction):
    result = quick_result(quick_reproduction, "arm-refinement")
    tmp_path = quick_reproduction
    summary = result["summary"]
    fixed = summary["modes"]["fixed"]
    d = fixed["digest"]
    assert d["c3_first_contact"] >= 1                 # the pole is hit before refinement ...
    assert d["c3_last_contact"] == 0                  # ... and not after it
    assert all(v is not None and v <= 3 for v in d["c3_contact_free_after"])
    assert d["final_contacts"] == 0
    for context in ("1", "2"):                        # the others still reach their goals
        assert d["final_goal_error_max"][context] < 0.03
    assert d["speed"]["above"] > 0 and d["speed"]["above_full_speed"] == 0
    assert d["initially_uncertain"]["mean"] >= 2      # 3 demos leave most contexts uncertain
    # fixed hyperparameters: a replacement never changes the uncertainty; refitted: it can rise
    assert fixed["replacements"] > 0 and fixed["replacement_uncertainty_change_max"] < 1e-12
    assert fixed["largest_uncertainty_rise_max"] < 1e-12
    refit = summary["modes"]["refit"]
    assert refit["runs_with_rise"] >= 1 and refit["refit_seconds"]["mean"] > 0
    assert refit["digest"]["speed"]["above_full_speed"] == 0
    folder = tmp_path / "arm-refinement"
    assert {"camera_scene.png", "camera_c3_contact.png", "predictions_3d.png",
            "refinement_c3.png", "rmse_per_context.png", "uncertainty.png"} <= set(_pngs(folder))
    assert (folder / "summary.json").exists() and (folder / "states.csv").exists()
    assert "full speed" in result["report"] and "thesis" in result["report"]


def test_quick_arm_exploration(quick_reproduction):
    result = quick_result(quick_reproduction, "arm-exploration")
    tmp_path = quick_reproduction
    s = result["summary"]
    assert s["area_never_fell"] == len(s["seeds"])
    assert s["final_area"]["mean"] > s["initial_area"]["mean"] + 0.2
    assert s["humans_after_initial"]["mean"] == 0
    assert s["speed"]["executions"] > 0 and s["speed"]["above"] == 0
    assert s["speed"]["above_full_speed"] == 0
    folder = tmp_path / "arm-exploration"
    assert {"certainty_maps.png", "grid_rmse.png", "curves.png",
            "camera_explored.png"} <= set(_pngs(folder))
    # issue 13: paths through their goals under the gate calibrated to the acceptance test
    strategies = s["strategies"]
    through = strategies["self-exploration, through-goal"]
    assert through["unc_max"]["mean"] < s["unc_max"]             # stricter than the thesis'
    assert strategies["active-request, through-goal"]["unc_max"] == through["unc_max"]
    assert "unc_max" not in strategies["self-exploration"]
    first = {name: strategies[name]["false_certainty"]["mean"][0]
             for name in ("self-exploration", "self-exploration, through-goal")}
    assert first["self-exploration, through-goal"] < first["self-exploration"]
    assert through["final_pooled"]["end"] == 0         # every path ends at its goal
    assert "| gate (unc_max) |" in result["report"]
    # the floor: the teacher's own demonstrations at the evaluation cells, judged by the test
    floor = s["teacher_floor"]
    assert floor["pooled"]["tested"] == 16 * len(s["seeds"])
    assert 0 < floor["pooled"]["path"] <= floor["pooled"]["failed"] < floor["pooled"]["tested"]
    assert 0.01 < floor["path_rmse"] < 0.06          # metres: about the 3 cm tolerance
    assert "The teacher's own demonstrations" in result["report"]
    # ... and the average of k of them at the cell itself: averaging shrinks the path error
    averaged = s["averaged_floor"]
    assert set(averaged) == {"1", "3"}
    assert all(f["pooled"]["tested"] == 16 * len(s["seeds"]) for f in averaged.values())
    assert averaged["3"]["path_rmse"] < 0.8 * averaged["1"]["path_rmse"]
    assert averaged["3"]["pooled"]["end"] == 0       # the average of paths to g ends at g
    assert "The floor of a model that averages" in result["report"]
    fitted = strategies["active-request, through-goal, fitted kernel"]
    assert fitted["refit"]["noise"]["mean"] == s["config"]["skill"]["noise"]   # kept


def test_quick_arm_joint_space(quick_reproduction):
    result = quick_result(quick_reproduction, "arm-joint-space")
    tmp_path = quick_reproduction
    s = result["summary"]
    n = s["spaces"]["cartesian"]["executions"]
    assert n == s["spaces"]["joint"]["executions"] > 0
    assert s["same_normalised_variance"] == f"{n}/{n}"
    for space in ("cartesian", "joint"):
        assert s["spaces"][space]["speed"]["above_full_speed"] == 0
        assert s["refinement"][space]["speed"]["above_full_speed"] == 0
        assert s["spaces"][space]["certain"]["goal_error"]["mean"] < 0.05
    # the ridge pulls encoded joint angles' end point further than encoded EE positions'
    assert s["encoding_end_error"]["joint"]["mean"] > s["encoding_end_error"]["cartesian"]["mean"]
    assert {"comparison.png", "joints.png", "paths_3d.png"} <= set(
        _pngs(tmp_path / "arm-joint-space"))
