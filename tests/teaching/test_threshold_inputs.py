"""The gate's calibration and the via-points refuse what they cannot answer, by name.

``acceptance_threshold`` with no draws, an acceptance test with infinite tolerances, an
averaging threshold of a boolean or a string, and a via-point whose variance is near the float
range each once gave an IndexError, a nan threshold, a silently accepted value or a NaN mean.
"""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import AcceptanceTest, acceptance_threshold, averaging_threshold
from teachable.worlds import DrawingTeacher

#: An acceptance test of the sheet's size (centimetres).
SHEET_ACCEPTANCE = AcceptanceTest(end_tolerance=0.5, path_rmse_tolerance=1.0,
                                  max_length_ratio=None, unit="cm")


def taught_skill() -> Skill:
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                  noise=2.5e-3, promp_noise=1e-4)
    teacher = DrawingTeacher(random_state=0)
    for goal in ([3.0, 6.0], [7.0, 6.0]):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill


@pytest.mark.parametrize("n_samples", [0, -1, 2.5, True, "4000", None])
def test_acceptance_threshold_refuses_a_bad_number_of_draws(n_samples):
    with pytest.raises(ValueError, match="n_samples"):
        acceptance_threshold(taught_skill(), SHEET_ACCEPTANCE, n_samples=n_samples)


def test_acceptance_threshold_with_one_draw_is_finite():
    assert np.isfinite(acceptance_threshold(taught_skill(), SHEET_ACCEPTANCE, n_samples=1))


@pytest.mark.parametrize("field", ["end_tolerance", "path_rmse_tolerance", "max_length_ratio"])
@pytest.mark.parametrize("value", [float("inf"), float("nan"), 0.0, -1.0, True, "1"])
def test_an_acceptance_test_refuses_tolerances_that_are_not_finite_and_positive(field, value):
    settings = {"end_tolerance": 0.5, "path_rmse_tolerance": 1.0, "max_length_ratio": 1.5,
                "unit": "cm", field: value}
    with pytest.raises(ValueError, match=field):
        AcceptanceTest(**settings)


def test_an_acceptance_test_with_large_tolerances_gives_a_finite_threshold():
    loose = AcceptanceTest(end_tolerance=1e6, path_rmse_tolerance=1e6, max_length_ratio=None,
                           unit="cm")
    skill = taught_skill()
    assert np.isfinite(acceptance_threshold(skill, loose))
    assert acceptance_threshold(skill, loose) > acceptance_threshold(skill, SHEET_ACCEPTANCE)


@pytest.mark.parametrize("kwargs, name", [({"confidence": "0.9"}, "confidence"),
                                          ({"confidence": True}, "confidence"),
                                          ({"margin": "0.1"}, "margin"),
                                          ({"random_state": 1.5}, "random_state")])
def test_acceptance_threshold_refuses_strings_and_booleans(kwargs, name):
    with pytest.raises(ValueError, match=name):
        acceptance_threshold(taught_skill(), SHEET_ACCEPTANCE, **kwargs)


def test_acceptance_threshold_refuses_a_test_that_is_not_one():
    with pytest.raises(ValueError, match="AcceptanceTest"):
        acceptance_threshold(taught_skill(), {"end_tolerance": 0.5})


@pytest.mark.parametrize("n_averaged", [True, False, "2", None, float("inf"), float("nan"), 0,
                                        -2, 1 + 1j])
def test_averaging_threshold_refuses_what_is_not_a_positive_real(n_averaged):
    with pytest.raises(ValueError, match="n_averaged"):
        averaging_threshold(taught_skill(), n_averaged)


def test_averaging_threshold_of_a_numpy_number_equals_the_float():
    skill = taught_skill()
    assert averaging_threshold(skill, np.int64(2)) == averaging_threshold(skill, 2.0)


@pytest.mark.parametrize("variance", [1e308, 1.79e308, 1e200, [1e308, 1e308]])
def test_a_via_point_with_a_huge_variance_leaves_the_prediction_as_it_is(variance):
    prediction = taught_skill().predict([5.0, 6.0])
    vague = prediction.condition(0.5, [5.0, 3.0], variance=variance)
    for band in (vague.mean, vague.variance, vague.predictive_variance):
        assert np.all(np.isfinite(band))
    np.testing.assert_allclose(vague.mean, prediction.mean, atol=1e-12)
    np.testing.assert_allclose(vague.variance, prediction.variance, rtol=1e-9)


def test_a_huge_variance_in_one_dimension_conditions_only_the_other():
    prediction = taught_skill().predict([5.0, 6.0])
    exact_x = prediction.condition(0.5, [5.0, 3.0], variance=[0.0, 1e308])
    both = prediction.condition(0.5, [5.0, 3.0], variance=0.0)
    assert np.all(np.isfinite(exact_x.mean)) and np.all(np.isfinite(exact_x.variance))
    middle = 25                                          # the step at phase 0.5 of 50
    assert abs(exact_x.mean[middle, 0] - both.mean[middle, 0]) < 1e-9    # x fixed as asked
    assert abs(exact_x.mean[middle, 1] - prediction.mean[middle, 1]) < 1e-9  # y as it was
