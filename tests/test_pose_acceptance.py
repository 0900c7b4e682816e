"""The user's acceptance test on poses: orientation judged on its own (geodesic, sign-free), and a
gate threshold that derives from the position and the orientation tolerances both."""

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.io import load_real_task
from teachable.pose import from_tangent
from teachable.teaching import AcceptanceTest, acceptance_threshold

LOOSE = 1e6           # a position tolerance no draw fails


@pytest.fixture(scope="module")
def pouring_skill():
    skill = Skill(10, 40, kernel=ConstantKernel(1e-2) * RBF(np.full(3, 0.2)), noise=1e-4,
                  space="pose")
    for d in load_real_task("pouring", space="pose")[:7]:
        skill.add_demonstration(d.context, d.trajectory[::10])
    return skill


def turned_paths(rng, K=5, T=30):
    """Pose paths and the teacher's, the teacher's turned about a random axis by a known angle."""
    teacher = np.zeros((K, T, 7))
    teacher[:, :, :3] = rng.normal(size=(K, T, 3))
    teacher[:, :, 3:7] = Rotation.random(K * T, rng).as_quat(scalar_first=True).reshape(K, T, 4)
    angles = rng.uniform(0.0, 0.3, (K, T))
    axes = Rotation.random(K * T, rng).apply([1.0, 0.0, 0.0]).reshape(K, T, 3)
    turn = Rotation.from_rotvec((angles[..., None] * axes).reshape(-1, 3))
    paths = teacher.copy()
    paths[:, :, 3:7] = (turn * Rotation.from_quat(teacher[:, :, 3:7].reshape(-1, 4),
                                                  scalar_first=True)).as_quat(
        scalar_first=True).reshape(K, T, 4)
    paths[:, :, :3] += 0.01
    return paths, teacher, np.degrees(np.sqrt(np.mean(angles ** 2, axis=1)))


def test_orientation_is_judged_by_the_geodesic_angle_whatever_the_quaternions_sign(rng):
    paths, teacher, rms_deg = turned_paths(rng)
    test = AcceptanceTest(0.1, 0.1, None, "m", orientation_tolerance_deg=float(np.median(rms_deg)))
    verdicts = test.judge(paths, teacher[:, -1, :3], teacher)
    np.testing.assert_allclose(verdicts.orientation_error, rms_deg, rtol=1e-9)
    assert verdicts.orientation_failed.tolist() == (rms_deg > np.median(rms_deg)).tolist()
    np.testing.assert_allclose(verdicts.path_rmse, 0.01 * np.sqrt(3), rtol=1e-9)  # position only
    flipped = paths.copy()
    flipped[:, ::2, 3:7] *= -1                                   # q and -q: one orientation
    again = test.judge(flipped, teacher[:, -1, :3], teacher)
    np.testing.assert_allclose(again.orientation_error, rms_deg, rtol=1e-9)
    assert again.counts()["orientation"] == int((rms_deg > np.median(rms_deg)).sum())
    assert "degrees RMS" in test.describe()


def test_a_pose_test_refuses_what_is_not_a_pose():
    test = AcceptanceTest(0.1, 0.1, None, "m", orientation_tolerance_deg=5.0)
    with pytest.raises(ValueError, match="7 or 8 columns"):
        test.judge(np.zeros((2, 5, 6)), np.zeros((2, 3)), np.zeros((2, 5, 6)))
    with pytest.raises(ValueError, match=r"goals with shape \(2, 3\)"):
        test.judge(np.zeros((2, 5, 7)), np.zeros((2, 7)), np.zeros((2, 5, 7)))
    for bad in (0.0, -1.0, 181.0, float("nan"), "5"):
        with pytest.raises(ValueError, match="orientation_tolerance_deg"):
            AcceptanceTest(0.1, 0.1, None, "m", orientation_tolerance_deg=bad)
    position_skill = Skill(5, 20)
    position_skill.add_demonstration([0.0], np.zeros((20, 2)))
    with pytest.raises(ValueError, match="pose skill"):
        acceptance_threshold(position_skill, test)


def test_the_threshold_follows_both_tolerances(pouring_skill):
    def threshold(position, degrees):
        return acceptance_threshold(pouring_skill, AcceptanceTest(
            position, position, None, "m", orientation_tolerance_deg=degrees))

    assert threshold(LOOSE, 2.0) < threshold(LOOSE, 8.0) < threshold(LOOSE, 32.0)
    assert threshold(0.002, 180.0) < threshold(0.01, 180.0)
    both = threshold(0.01, 4.0)
    assert both == pytest.approx(min(threshold(0.01, 180.0), threshold(LOOSE, 4.0)), rel=0.05)
    assert both <= min(threshold(0.01, 180.0), threshold(LOOSE, 4.0)) * (1 + 1e-9)


def test_at_the_threshold_the_model_passes_its_orientation_test_with_the_confidence(
        pouring_skill):
    """Choose the orientation tolerance whose threshold is this context's uncertainty; then
    mean paths drawn from the band there (exact geodesic angles, not the first-order map) pass
    the orientation test 95 % of the time."""
    skill = pouring_skill
    context = skill.demonstrations[2].context + np.array([0.02, -0.01, 0.01])
    p = skill.predict(context)

    def gap(degrees):
        return acceptance_threshold(skill, AcceptanceTest(
            LOOSE, LOOSE, None, "m", orientation_tolerance_deg=degrees)) - p.uncertainty

    degrees = brentq(gap, 0.01, 90.0, xtol=1e-6)
    rng = np.random.default_rng(7)
    n = 4000
    weights = rng.multivariate_normal(p.tangent.weight_mean.ravel(), p.tangent.weight_covariance,
                                      n).reshape(n, *p.tangent.weight_mean.shape)
    tangents = np.einsum("tn,snd->std", p.tangent.basis, weights)
    drawn = np.array([from_tangent(t, p.frame.active_reference) for t in tangents])
    test = AcceptanceTest(LOOSE, LOOSE, None, "m", orientation_tolerance_deg=degrees)
    mean = np.repeat(p.mean[None], n, axis=0)
    passed = test.judge(drawn, mean[:, -1, :3], mean).accepted.mean()
    assert passed == pytest.approx(0.95, abs=0.015), (degrees, passed)
