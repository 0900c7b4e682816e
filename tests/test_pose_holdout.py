"""Pose skills on the real RoboTasks9 data (teachable.pose_holdout, teachable.io)."""

import numpy as np
import pytest

from teachable import Skill
from teachable.io import load_real_task
from teachable.pose import geodesic_angle
from teachable.pose_holdout import METHODS, holdout_task, pose_tasks


def test_all_nine_tasks_load_as_sign_aligned_unit_poses():
    assert len(pose_tasks()) == 9
    for task in pose_tasks():
        demonstrations = load_real_task(task, space="pose")
        assert len(demonstrations) == 9
        for d in demonstrations:
            q = d.trajectory[:, 3:7]
            assert d.trajectory.shape == (1000, 7)
            assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-12
            assert np.min(np.sum(q[1:] * q[:-1], axis=1)) > 0.99   # no sign flip along it
    with pytest.raises(ValueError, match="orientations"):
        load_real_task("h", space="pose")
    with pytest.raises(ValueError, match="space"):
        load_real_task("scoop", space="quaternion")


def test_flipped_signs_of_real_training_demonstrations_change_no_prediction():
    demonstrations = load_real_task("pouring", space="pose")
    rng = np.random.default_rng(0)
    flipped = []
    for i, d in enumerate(demonstrations[:8]):
        trajectory = d.trajectory.copy()
        if i % 3 == 0:
            trajectory[:, 3:7] *= -1
        trajectory[rng.random(len(trajectory)) < 0.1, 3:7] *= -1
        flipped.append(trajectory)
    predictions = []
    for trajectories in ([d.trajectory for d in demonstrations[:8]], flipped):
        skill = Skill(10, 50, space="pose", normalize=True)
        for d, trajectory in zip(demonstrations[:8], trajectories, strict=True):
            skill.add_demonstration(d.context, trajectory)
        predictions.append(skill.predict(demonstrations[8].context))
    a, b = (p.mean for p in predictions)
    sign = np.sign(np.sum(a[:, 3:7] * b[:, 3:7], axis=1))[:, None]
    assert np.abs(a[:, :3] - b[:, :3]).max() < 1e-6
    assert np.abs(a[:, 3:7] - sign * b[:, 3:7]).max() < 1e-6
    assert np.abs(np.linalg.norm(a[:, 3:7], axis=1) - 1).max() < 1e-9
    truth = demonstrations[8].trajectory[::20][:50, 3:7]
    assert np.degrees(geodesic_angle(a[:, 3:7], truth)).mean() < 20.0


@pytest.mark.slow
def test_leave_one_out_on_a_small_subset():
    names = ["teachable pose (isotropic)", "GPR, flat [position, quaternion]",
             "context-free mean", "nearest demonstration"]
    result = holdout_task("robottasks9/scoop", n_basis=10, n_steps=40, folds=2, methods=names)
    assert result["folds"] == 2 and set(result["methods"]) == set(names) <= set(METHODS)
    for name, rows in result["per_fold"].items():
        assert len(rows) == 2
        assert result["methods"][name]["position_error"] == pytest.approx(
            np.mean([row["position_error"] for row in rows]))
        for row in rows:
            assert row["max_norm_error"] < 1e-9
            assert 0.0 <= row["orientation_error_deg"] < 30.0
    ours = result["methods"]["teachable pose (isotropic)"]
    assert 0.0 <= ours["orientation_coverage"] <= 1.0
    assert ours["position_error"] < result["methods"]["context-free mean"]["position_error"]
