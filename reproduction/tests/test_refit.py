"""The experiments' refits (``refit:`` of a variant): what they fit, and the fits that end at a
bound counted instead of hidden."""

import warnings

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import HyperparameterBoundWarning, Skill
from teachable.worlds import DrawingTeacher

from .helpers import taught


@pytest.mark.parametrize("spec, fit_noise", [(True, True), ("kernel", False)])
def test_a_variants_refit_fits_the_kernel_with_or_without_the_noise(spec, fit_noise):
    from teachable_reproduction.common import Refit

    refit = Refit.from_spec(spec)
    assert refit.fit_noise is fit_noise
    rng = np.random.default_rng(2)
    teacher = DrawingTeacher(random_state=2)
    skill = Skill(n_basis=5, n_steps=50, noise=2.5e-3)
    for c in rng.uniform(2, 8, (6, 2)):
        skill.add_demonstration(c, teacher.demonstrate(c))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        refit.fit(skill)
    assert (skill.noise_ != 2.5e-3) is fit_noise and refit.fits == 1


def test_a_variants_refit_spec_is_checked():
    from teachable_reproduction.common import Refit

    assert Refit.from_spec(None) is None and Refit.from_spec(False) is None
    with pytest.raises(ValueError, match="refit to be true, false or 'kernel', got 'noise'"):
        Refit.from_spec("noise")


def test_refit_counts_fits_that_end_at_a_bound_instead_of_hiding_them():
    from teachable_reproduction.common import Refit, refit_stats

    taught_skill, _, _ = taught()
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, (0.5, 2.0)) * RBF(4.0, (3.9, 4.1)),
                  noise=2.5e-3, promp_noise=1e-4, prior_mean="mean")       # l nearly pinned
    for d in taught_skill.demonstrations:
        skill.add_demonstration(d.context, d.trajectory)
    refit = Refit()
    refit.fit(skill)
    refit.fit(skill)
    digest = refit.digest(skill)
    assert digest["fits"] == 2
    assert any("length_scale" in key for key in digest["at_bound"]), digest["at_bound"]
    assert digest["length_scale"] == pytest.approx(3.9) or digest["length_scale"] == \
        pytest.approx(4.1)
    stats = refit_stats([digest, digest])
    assert stats["fits"] == 4
    assert sum(stats["at_bound"].values()) == 2 * sum(digest["at_bound"].values())
