"""The gripper of a "pose+gripper" skill: a step at a learned phase (teachable.gripper)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teachable import Skill
from teachable.gripper import gripper_events

T = 80
PHASE = np.linspace(0.0, 1.0, T)
OPEN, CLOSED = 0.08, 0.01


def demo(context, close_at, reopen_at=None):
    position = np.stack([PHASE * context[0], PHASE * context[1], 0.2 * PHASE], axis=1)
    quaternion = Rotation.from_rotvec(np.outer(PHASE, [0, 0, 0.5 + 0.2 * context[0]])).as_quat(
        scalar_first=True)
    opening = np.where(PHASE < close_at, OPEN, CLOSED)
    if reopen_at is not None:
        opening = np.where(PHASE >= reopen_at, OPEN, opening)
    return np.concatenate([position, quaternion, opening[:, None]], axis=1)


def taught(seed=0, n=10):
    rng = np.random.default_rng(seed)
    contexts = rng.uniform(-1, 1, (n, 2))
    close = 0.45 + 0.1 * contexts[:, 0] + 0.02 * rng.standard_normal(n)   # later to the right
    skill = Skill(8, 50, space="pose+gripper")
    for context, at in zip(contexts, close, strict=True):
        skill.add_demonstration(context, demo(context, at))
    return skill, contexts, close


def test_events_of_a_demonstration():
    switches, levels = gripper_events(demo([0, 0], 0.3, 0.7)[:, 7], PHASE)
    assert np.allclose(switches, [0.3, 0.7], atol=1.0 / (T - 1))
    assert np.allclose(levels, [OPEN, CLOSED, OPEN])


def test_prediction_is_one_step_at_a_phase_within_the_demonstrations_spread():
    skill, contexts, close = taught()
    for context in (contexts[3], [0.0, 0.0], [0.5, -0.5]):
        prediction = skill.predict(context)
        assert prediction.mean.shape == (50, 8) and prediction.tangent_std().shape == (50, 7)
        opening = prediction.mean[:, 7]
        switch = prediction.gripper.switch_phases
        assert switch.shape == (1,) and close.min() <= switch[0] <= close.max()
        intermediate = (opening < OPEN - 1e-3) & (opening > CLOSED + 1e-3)
        assert intermediate.sum() <= 1
        assert np.count_nonzero(np.diff(opening)) == 1        # switches exactly once
        phase = np.linspace(0, 1, 50)
        assert np.all(opening[phase < switch[0] - 0.03] > OPEN - 1e-3)
        assert np.all(opening[phase > switch[0] + 0.03] < CLOSED + 1e-3)
        std = prediction.tangent_std()[:, 6]
        assert np.argmax(std) == np.argmin(np.abs(phase - switch[0])) or \
            abs(phase[np.argmax(std)] - switch[0]) < 0.05   # unsure only around the switch
        assert std[0] < 1e-3 and std[-1] < 1e-3
    # the switch follows the context as the demonstrations' does
    left, right = (skill.predict([x, 0.0]).gripper.switch_phases[0] for x in (-0.8, 0.8))
    assert right - left > 0.08


def test_the_smooth_model_would_have_ramped():
    skill, contexts, _ = taught()
    tangent = skill.predict_model(contexts[0]).mean[:, 6]
    assert np.sum((tangent < OPEN - 5e-3) & (tangent > CLOSED + 5e-3)) > 1   # what a ProMP does
    assert np.sum(np.diff(skill.predict(contexts[0]).mean[:, 7]) != 0) == 1


def test_samples_are_steps_and_a_different_number_of_switches_is_refused():
    skill, contexts, _ = taught()
    samples = skill.sample(contexts[0], 20, random_state=0)
    assert samples.shape == (20, 50, 8)
    for sample in samples:
        assert np.count_nonzero(np.diff(sample[:, 7])) == 1
    with pytest.raises(ValueError, match="switches 1 times"):
        skill.add_demonstration([0.0, 0.0], demo([0.0, 0.0], 0.3, 0.7))
    assert len(skill) == len(contexts)


def test_a_too_short_trajectory_is_refused_for_its_length_not_its_switches():
    skill, contexts, _ = taught(n=3)
    before = skill.predict([0.0, 0.0]).mean
    for trajectory in (demo([0.0, 0.0], 0.5)[:1], np.zeros((0, 8))):
        with pytest.raises(ValueError, match=r"pose\+gripper trajectory with at least 2 "
                                             f"samples, got {len(trajectory)}"):
            skill.add_demonstration([0.0, 0.0], trajectory)
    assert len(skill) == len(contexts)
    np.testing.assert_array_equal(skill.predict([0.0, 0.0]).mean, before)


def test_pick_and_place_switches_twice_and_survives_save(tmp_path):
    rng = np.random.default_rng(1)
    skill = Skill(8, 50, space="pose+gripper")
    for _ in range(6):
        context = rng.uniform(-1, 1, 2)
        skill.add_demonstration(context, demo(context, 0.3 + 0.03 * rng.standard_normal(),
                                              0.75 + 0.03 * rng.standard_normal()))
    prediction = skill.predict([0.0, 0.0])
    assert np.count_nonzero(np.diff(prediction.mean[:, 7])) == 2
    skill.save(tmp_path / "pick.npz")
    loaded = Skill.load(tmp_path / "pick.npz")
    assert loaded.space == "pose+gripper"
    np.testing.assert_allclose(loaded.predict([0.0, 0.0]).mean, prediction.mean, atol=1e-9)
