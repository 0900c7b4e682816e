"""Pose skills: orientation in the tangent space of a reference (teachable.pose)."""

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teachable import NotPositiveDefiniteError, Skill
from teachable._config import check_skill_config
from teachable.pose import from_tangent, geodesic_angle, sign_align, to_tangent
from teachable.pose_prediction import PosePrediction

T = 60
PHASE = np.linspace(0.0, 1.0, T)


def pose_demo(context, rng=None, turn=np.pi / 2):
    """Moves from the origin towards the context while turning about a tilted axis."""
    noise = 0 if rng is None else 0.01 * rng.standard_normal((T, 3))
    position = np.stack([PHASE * context[0], PHASE * context[1],
                         0.1 * np.sin(np.pi * PHASE)], axis=1) + noise
    rotvec = np.stack([turn * PHASE * (1 + 0.2 * context[0]), 0.3 * PHASE,
                       0.2 + 0.1 * context[1] * PHASE], axis=1)
    quaternion = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    return np.concatenate([position, quaternion], axis=1)


def pose_skill(space="pose", n=8, seed=0, flip=None, **kwargs):
    rng = np.random.default_rng(seed)
    contexts = rng.uniform(-1, 1, (n, 2))
    skill = Skill(8, 50, space=space, **kwargs)
    for i, context in enumerate(contexts):
        demo = pose_demo(context, np.random.default_rng([seed, i]))
        if flip is not None:
            demo[flip[i], 3:7] *= -1
        skill.add_demonstration(context, demo)
    return skill, contexts


def same_up_to_sign(a, b):
    """Max difference of two pose paths, each quaternion compared up to its sign."""
    sign = np.sign(np.sum(a[:, 3:7] * b[:, 3:7], axis=1))[:, None]
    return max(np.abs(a[:, :3] - b[:, :3]).max(), np.abs(a[:, 3:7] - sign * b[:, 3:7]).max())


def test_tangent_maps_round_trip_and_sign_free():
    demo = pose_demo([0.5, -0.3])
    reference = demo[T // 2, 3:7]
    tangent = to_tangent(demo, reference)
    assert tangent.shape == (T, 6)
    back = from_tangent(tangent, reference)
    assert same_up_to_sign(back, demo) < 1e-12
    flipped = demo.copy()
    flipped[::3, 3:7] *= -1
    assert np.abs(to_tangent(flipped, reference) - tangent).max() < 1e-12


def test_rotation_through_pi_does_not_wrap():
    turn = np.linspace(0.0, 1.2 * np.pi, T)               # passes pi away from the reference
    quaternion = Rotation.from_rotvec(turn[:, None] * np.array([0, 0, 1.0])).as_quat(
        scalar_first=True)
    demo = np.concatenate([np.zeros((T, 3)), quaternion], axis=1)
    tangent = to_tangent(demo, [1.0, 0, 0, 0])
    steps = np.linalg.norm(np.diff(tangent[:, 3:6], axis=0), axis=1)
    assert steps.max() < 2 * (turn[1] - turn[0])          # no jump of 2 pi
    assert np.allclose(tangent[:, 5], turn, atol=1e-9)
    skill = Skill(10, 50, space="pose", reference_orientation=[1.0, 0, 0, 0])
    for shift in (-0.05, 0.0, 0.05):
        skill.add_demonstration([shift], demo + np.array([shift, 0, 0, 0, 0, 0, 0]))
    mean = skill.predict([0.0]).mean
    truth = Rotation.from_rotvec(np.linspace(0, 1.2 * np.pi, 50)[:, None] * [0, 0, 1.0])
    angle = geodesic_angle(mean[:, 3:7], truth.as_quat(scalar_first=True))
    assert np.degrees(angle).max() < 1.0


def test_predictions_and_samples_are_unit_quaternions_with_the_input_columns():
    skill, contexts = pose_skill()
    prediction = skill.predict([0.2, 0.1])
    assert isinstance(prediction, PosePrediction) and prediction.mean.shape == (50, 7)
    assert np.abs(np.linalg.norm(prediction.mean[:, 3:7], axis=1) - 1).max() < 1e-9
    assert prediction.tangent_std().shape == prediction.tangent_std(True).shape == (50, 6)
    assert np.all(prediction.tangent_std(True) >= prediction.tangent_std())
    samples = skill.sample([0.2, 0.1], 5, random_state=1, predictive=True)
    assert samples.shape == (5, 50, 7)
    assert np.abs(np.linalg.norm(samples[..., 3:7], axis=2) - 1).max() < 1e-9
    assert skill.n_dims == 6 and skill.space == "pose"


def test_quaternion_signs_of_any_demonstration_change_no_prediction():
    skill, contexts = pose_skill()
    rng = np.random.default_rng(5)
    flips = [rng.random(T) < 0.5 for _ in range(len(contexts))]
    flipped, _ = pose_skill(flip=flips)
    whole = [np.ones(T, bool) if i % 2 else np.zeros(T, bool) for i in range(len(contexts))]
    negated, _ = pose_skill(flip=whole)
    for context in ([0.2, 0.1], [-0.7, 0.9], [3.0, 3.0]):
        expected = skill.predict(context)
        for other in (flipped, negated):
            got = other.predict(context)
            assert same_up_to_sign(got.mean, expected.mean) < 1e-6
            assert np.abs(got.tangent_std(True) - expected.tangent_std(True)).max() < 1e-6


@pytest.mark.slow
def test_orientation_band_is_about_the_mean_orientation():
    skill, _ = pose_skill(weight_covariance="learned")
    context = [0.3, -0.2]
    prediction = skill.predict(context)
    samples = skill.sample(context, 4000, random_state=2, predictive=True)
    mean = Rotation.from_quat(prediction.mean[:, 3:7], scalar_first=True)
    local = np.array([(mean.inv() * Rotation.from_quat(s[:, 3:7], scalar_first=True))
                      .as_rotvec() for s in samples])                 # (n, T, 3)
    empirical = local.std(axis=0)
    predicted = prediction.tangent_std(True)[:, 3:6]
    assert np.abs(empirical / predicted - 1).max() < 0.1


def test_via_points_on_position_orientation_or_both():
    skill, _ = pose_skill()
    prediction = skill.predict([0.0, 0.5])
    target = Rotation.from_rotvec([0.4, -0.2, 1.0]).as_quat(scalar_first=True)
    for quaternion in (target, -target):
        through = prediction.condition(1.0, orientation=quaternion)
        assert np.degrees(geodesic_angle(through.mean[-1, 3:7], target)) < 1e-6
        assert through.tangent_std()[-1, 3:6].max() < prediction.tangent_std()[-1, 3:6].min()
    both = prediction.condition(0.0, position=[0.1, 0.2, 0.3], orientation=target)
    assert np.allclose(both.mean[0, :3], [0.1, 0.2, 0.3], atol=1e-6)
    assert np.degrees(geodesic_angle(both.mean[0, 3:7], target)) < 1e-6
    with pytest.raises(ValueError, match="position, orientation or both"):
        prediction.condition(0.5)


@pytest.mark.parametrize("settings", [{"normalize": True},
                                      {"weight_covariance": "learned", "normalize": True}])
@pytest.mark.slow
def test_learned_covariance_normalization_and_fit_on_poses(settings):
    skill, contexts = pose_skill(n=10, **settings)
    skill.fit_hyperparameters()
    prediction = skill.predict(contexts[0])
    assert np.abs(np.linalg.norm(prediction.mean[:, 3:7], axis=1) - 1).max() < 1e-9
    truth = pose_demo(contexts[0])[::1]
    on_grid = np.interp(np.linspace(0, 1, 50), PHASE, np.arange(T)).round().astype(int)
    error = np.degrees(geodesic_angle(prediction.mean[:, 3:7], truth[on_grid, 3:7]))
    assert error.max() < 3.0


@pytest.mark.slow
def test_save_and_load_keep_the_space_and_every_prediction(tmp_path):
    skill, _ = pose_skill(weight_covariance="learned")
    skill.fit_hyperparameters()
    path = tmp_path / "pose.npz"
    skill.save(path)
    loaded = Skill.load(path)
    assert loaded.space == "pose"
    assert np.array_equal(loaded.reference_orientation_, skill.reference_orientation_)
    with np.load(path) as data:
        assert data["trajectories"].shape[2] == 7
        assert json.loads(str(data["config"]))["space"] == "pose"
    for context in ([0.1, 0.1], [2.0, -1.0]):
        a, b = skill.predict(context), loaded.predict(context)
        assert same_up_to_sign(a.mean, b.mean) < 1e-9
        assert np.abs(a.tangent_std(True) - b.tangent_std(True)).max() < 1e-9


def test_bad_pose_input_is_a_clear_error():
    with pytest.raises(ValueError, match="space among"):
        Skill(space="quaternion")
    with pytest.raises(ValueError, match="n_dims 6"):
        Skill(space="pose", n_dims=7)
    skill = Skill(5, 20, space="pose")
    with pytest.raises(ValueError, match=r"shape \(n_samples, 7\)"):
        skill.add_demonstration([0.0], np.zeros((10, 3)))
    bad = pose_demo([0.1, 0.2])
    bad[4, 3:7] *= 1.5
    with pytest.raises(ValueError, match="unit quaternions"):
        skill.add_demonstration([0.0, 0.0], bad)
    assert len(skill) == 0
    config = Skill().get_config()
    with pytest.raises(ValueError, match="space 'position', 'pose'"):
        check_skill_config({**config, "space": "euler"})
    with pytest.raises(ValueError, match="reference_orientation"):
        check_skill_config({**config, "reference_orientation": [1, 0]})
    with pytest.raises(ValueError, match="reference_orientation"):
        Skill(space="pose", reference_orientation=[1.0, 0, 0])


def test_a_reference_orientation_is_refused_for_a_position_skill():
    with pytest.raises(ValueError, match=r"Expected reference_orientation None with space "
                                         r"'position' .*got \[1, 0, 0, 0\]"):
        Skill(space="position", reference_orientation=[1, 0, 0, 0])
    config = {**Skill().get_config(), "reference_orientation": [1.0, 0.0, 0.0, 0.0]}
    with pytest.raises(ValueError, match="Expected reference_orientation None with space"):
        Skill.from_config(config)
    assert Skill(space="position", reference_orientation=None).reference_orientation_ is None


def test_position_skills_are_unchanged():
    rng = np.random.default_rng(3)
    skill = Skill(5, 30)
    for _ in range(4):
        skill.add_demonstration(rng.normal(size=2), rng.normal(size=(25, 3)))
    prediction = skill.predict([0.0, 0.0])
    assert type(prediction).__name__ == "Prediction" and prediction.mean.shape == (30, 3)
    assert "space" not in skill.get_config() and skill.space == "position"


def test_sign_align_turns_a_path_towards_the_reference():
    quaternion = Rotation.from_rotvec(np.outer(PHASE, [0, 0.5, 0])).as_quat(scalar_first=True)
    mixed = quaternion * np.where(np.arange(T) % 2, -1.0, 1.0)[:, None]
    aligned = sign_align(mixed, [1.0, 0, 0, 0])
    assert np.abs(aligned - quaternion).max() < 1e-12


def test_a_store_records_and_rebuilds_a_pose_skill(tmp_path):
    from teachable.store import SkillStore

    contexts = [[0.1, 0.2], [0.5, -0.3], [-0.4, 0.6]]
    direct = Skill(8, 50, space="pose")
    store = SkillStore.create(tmp_path / "pose.db", Skill(8, 50, space="pose"))
    for context in contexts:
        demo = pose_demo(context)
        direct.add_demonstration(context, demo)
        flipped = demo.copy()
        flipped[:, 3:7] *= -1
        store.record_demonstration(context, flipped)
    store.close()
    reopened = SkillStore.open(tmp_path / "pose.db")
    skill = reopened.skill
    assert skill.space == "pose" and len(skill) == 3 and reopened.n_dims == 7
    assert same_up_to_sign(skill.predict([0.0, 0.0]).mean, direct.predict([0.0, 0.0]).mean) < 1e-9
    reopened.close()


def test_from_tangent_reads_a_read_only_array():
    tangent = to_tangent(pose_demo([0.3, 0.1]), [1.0, 0, 0, 0])
    tangent.flags.writeable = False                 # as a skill holds its demonstrations
    assert same_up_to_sign(from_tangent(tangent, [1.0, 0, 0, 0]), pose_demo([0.3, 0.1])) < 1e-12


def gripper_demo(context):
    """A pose demonstration with a gripper that closes half way."""
    return np.concatenate([pose_demo(context), np.where(PHASE < 0.5, 0.08, 0.01)[:, None]],
                          axis=1)


def skill_state(skill):
    """What a refused call must leave unchanged: data, reference, settings, prediction."""
    reference = skill.reference_orientation_
    return (len(skill), None if reference is None else reference.tolist(), skill.get_config(),
            skill.predict([0.2, 0.3]).mean.tolist())


def refused_by_the_training_set(skill, demo):
    """A refusal after the trajectory is encoded (as a kernel matrix that is not positive
    definite is refused)."""
    def refuse(*args, **kwargs):
        raise NotPositiveDefiniteError("refused by the training set")

    skill._training.add = refuse
    try:
        skill.add_demonstration([0.2, 0.3], demo)
    finally:
        del skill._training.add


REFUSED_FIRST = {
    "times": lambda skill, demo: skill.add_demonstration([0.2, 0.3], demo, times=np.zeros(T)),
    "one-sample": lambda skill, demo: skill.add_demonstration([0.2, 0.3], demo[:1]),
    "context-phase": lambda skill, demo: skill.add_demonstration(np.zeros(8), demo),
    "training-set": refused_by_the_training_set,
}


@pytest.mark.parametrize("space, make", [("pose", pose_demo), ("pose+gripper", gripper_demo)])
@pytest.mark.parametrize("refusal", sorted(REFUSED_FIRST))
def test_a_refused_first_demonstration_leaves_the_skill_unchanged(space, make, refusal):
    """The reference orientation is fixed only once the skill has taken the demonstration."""
    demo = make([0.4, -0.2])
    demo[:, 3:7] = Rotation.from_rotvec([[0.0, 0.0, 3.0]] * T).as_quat(scalar_first=True)
    settings = dict(context_phase=1.0) if refusal == "context-phase" else {}
    fresh = Skill(5, 20, space=space, **settings)
    emptied = Skill(5, 20, space=space, **settings)      # a derived reference, then no data
    emptied.add_demonstration([0.1, 0.1], make([0.1, 0.1]))
    emptied.remove_demonstration(0)
    for skill in (fresh, emptied):
        before = skill_state(skill)
        with pytest.raises(ValueError):
            REFUSED_FIRST[refusal](skill, demo)
        assert skill_state(skill) == before
    assert fresh.reference_orientation_ is None
    assert fresh.get_config()["reference_orientation"] is None
    np.testing.assert_array_equal(fresh.predict([0.2, 0.3]).mean[0, 3:7], [1.0, 0, 0, 0])


@pytest.mark.parametrize("space, make", [("pose", pose_demo), ("pose+gripper", gripper_demo)])
def test_bad_pose_trajectories_say_what_came(space, make):
    skill = Skill(5, 20, space=space)
    columns = 7 if space == "pose" else 8
    for trajectory in (make([0.1, 0.2])[:1], np.zeros((0, columns))):
        with pytest.raises(ValueError, match=re.escape(f"{space} trajectory with at least 2 "
                                                       f"samples, got {len(trajectory)}")):
            skill.add_demonstration([0.1, 0.2], trajectory)
    bad = make([0.1, 0.2])
    bad[4, 3] = np.nan
    bad[9, 1] = np.inf
    with pytest.raises(ValueError, match=r"of finite numbers, got nan at sample 4, column 3 "
                                         r"\(qw\); 2 non-finite values"):
        skill.add_demonstration([0.1, 0.2], bad)
    with pytest.raises(ValueError, match=r"with shape \(n_samples, \d\) of numbers .*got a "
                                         r"ragged sequence"):
        skill.add_demonstration([0.1, 0.2], [[0.0] * columns, [0.0]])
    assert len(skill) == 0 and skill.reference_orientation_ is None
    skill.add_demonstration([0.1, 0.2], make([0.1, 0.2]))
    before = skill_state(skill)
    with pytest.raises(ValueError, match="at least 2 samples, got 1"):
        skill.replace_demonstration(0, make([0.1, 0.2])[:1])
    assert skill_state(skill) == before


@pytest.mark.parametrize("reference, words", [
    ("abcd", "reference_orientation to be an array of numbers, got str 'abcd'"),
    ([True, False, False, False], "reference_orientation to be an array of numbers.*booleans"),
    ([1.0, 0.0, None, 0.0], "reference_orientation to be an array of numbers"),
    ([1.0, 0.0, np.nan, 0.0], "reference_orientation as 4 finite numbers"),
])
def test_a_reference_orientation_that_is_not_four_numbers_is_named(reference, words):
    with pytest.raises(ValueError, match=words):
        Skill(space="pose", reference_orientation=reference)


def test_a_given_reference_orientation_is_a_copy_kept_bit_for_bit():
    reference = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_quat(scalar_first=True)
    skill = Skill(5, 20, space="pose", reference_orientation=reference)
    kept = reference.copy()
    reference[:] = 0.0
    np.testing.assert_array_equal(skill.reference_orientation_, kept)
