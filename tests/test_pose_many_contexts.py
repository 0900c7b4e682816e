"""What a pose skill answers for many contexts at once is in its tangent coordinates, and equals
the single-context prediction of each context (teachable.many_contexts on poses)."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.io import load_real_task

SETTINGS = {
    "isotropic": {},
    "calibrated": {"weight_covariance": "learned", "normalize": True},
    "calibrated, through the start": {"weight_covariance": "learned", "normalize": True,
                                      "context_phase": 0.0},
}


@pytest.fixture(scope="module")
def pouring():
    return load_real_task("pouring", space="pose")


def skill_of(demonstrations, settings, space="pose"):
    skill = Skill(10, 40, kernel=ConstantKernel(1.0) * RBF(np.full(3, 20.0)), space=space,
                  **settings)
    for d in demonstrations:
        trajectory = d.trajectory[::10]
        if space == "pose+gripper":
            trajectory = np.column_stack([trajectory, np.where(
                np.arange(len(trajectory)) < 60, 0.08, 0.0)])
        skill.add_demonstration(d.context, trajectory)
    return skill


def contexts_around(demonstrations, n=12, seed=0):
    """Training contexts, and others between and beyond them."""
    rng = np.random.default_rng(seed)
    starts = np.array([d.context for d in demonstrations])
    spread = starts.std(axis=0)
    return np.vstack([starts[:3], starts.mean(axis=0) + rng.normal(size=(n, 3)) * 2 * spread])


@pytest.mark.parametrize("name", sorted(SETTINGS))
@pytest.mark.parametrize("space", ["pose", "pose+gripper"])
def test_many_contexts_equal_the_single_context_loop(pouring, name, space):
    skill = skill_of(pouring[:6], SETTINGS[name], space)
    contexts = contexts_around(pouring)
    singles = [skill.predict(c) for c in contexts]
    np.testing.assert_allclose(skill.uncertainty(contexts),
                               [p.uncertainty for p in singles], rtol=1e-10, atol=0)
    np.testing.assert_allclose(skill.weight_variance(contexts),
                               [p.weight_variance for p in singles], rtol=1e-10, atol=0)
    means = skill.predict_mean(contexts)                      # tangent coordinates
    assert means.shape == (len(contexts), 40, skill.n_dims)
    for mean, single in zip(means, singles, strict=True):
        np.testing.assert_allclose(mean, single.tangent.mean, rtol=0, atol=1e-10)
    poses = skill.tangent_to_poses(means, contexts)           # the poses of predict()
    assert poses.shape == (len(contexts), 40, 7 if space == "pose" else 8)
    for pose, single in zip(poses, singles, strict=True):
        np.testing.assert_allclose(pose, single.mean, rtol=0, atol=1e-10)
        assert np.abs(np.linalg.norm(pose[:, 3:7], axis=1) - 1).max() < 1e-12


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_a_candidate_set_follows_the_pose_skill(pouring, name):
    skill = skill_of(pouring[:4], SETTINGS[name])
    contexts = contexts_around(pouring, seed=1)
    candidates = skill.candidate_set(contexts)
    for d in pouring[4:7]:
        skill.add_demonstration(d.context, d.trajectory[::10], candidates=candidates)
        singles = [skill.predict(c) for c in contexts]
        np.testing.assert_allclose(candidates.uncertainty(), [p.uncertainty for p in singles],
                                   rtol=1e-10, atol=0)
        means = skill.mean_paths(contexts, candidates.mean(skill.n_basis * skill.n_dims))
        for mean, single in zip(means, singles, strict=True):
            np.testing.assert_allclose(mean, single.tangent.mean, rtol=0, atol=1e-10)


def test_flipped_signs_change_no_many_context_answer(pouring):
    skill = skill_of(pouring[:6], SETTINGS["calibrated"])
    flipped = Skill(10, 40, kernel=ConstantKernel(1.0) * RBF(np.full(3, 20.0)), space="pose",
                    **SETTINGS["calibrated"])
    for i, d in enumerate(pouring[:6]):
        trajectory = d.trajectory[::10].copy()
        trajectory[i % 2::3, 3:7] *= -1
        flipped.add_demonstration(d.context, trajectory)
    contexts = contexts_around(pouring, seed=2)
    np.testing.assert_allclose(flipped.uncertainty(contexts), skill.uncertainty(contexts),
                               rtol=1e-10, atol=0)
    np.testing.assert_allclose(flipped.predict_mean(contexts), skill.predict_mean(contexts),
                               rtol=0, atol=1e-10)


@pytest.mark.parametrize("space", ["pose", "pose+gripper"])
def test_a_session_judges_pose_paths_against_a_box_of_poses(pouring, space):
    """The session's candidate paths are poses (what predict(c).mean answers), so a workspace
    box of the skill's columns checks them: a box that excludes one candidate's path refuses
    exactly that one."""
    from teachable.teaching import Bounds, Gate, TeachingSession

    skill = skill_of(pouring[:6], SETTINGS["calibrated"], space)
    contexts = contexts_around(pouring, seed=3)
    session = TeachingSession(skill, contexts, unc_max=1e9)
    paths = session.predicted_means()
    np.testing.assert_allclose(paths, [skill.predict(c).mean for c in contexts], atol=1e-9)
    columns = paths.shape[2]
    low, high = paths.min(axis=(0, 1)) - 1e-6, paths.max(axis=(0, 1)) + 1e-6
    lowest = int(np.argmin(paths[:, :, 0].min(axis=1)))
    low[0] = np.sort(paths[:, :, 0].min(axis=1))[1] - 1e-9    # only `lowest` leaves the box
    gate = Gate(unc_max=1e9, bounds=Bounds(tuple(low), tuple(high)))
    verdict = gate.judge(skill.uncertainty(contexts), skill=skill, paths=paths)
    assert columns == (7 if space == "pose" else 8)
    assert np.flatnonzero(~verdict.inside).tolist() == [lowest]
