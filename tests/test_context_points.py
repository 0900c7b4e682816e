"""A context made of several points of the path: ``Skill(context_phase=(0.0, 0.5))``."""

import warnings

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import HyperparameterBoundWarning, Skill
from teachable.basis import gaussian_basis

PHASES = (0.0, 0.5)
T = 60


def bowed(start, mid_shift, rng):
    """A 2-D path from ``start`` bowed by ``mid_shift`` half way, with a person's noise."""
    s = np.linspace(0.0, 1.0, T)[:, None]
    path = start + s * np.array([1.0, 0.4]) + np.sin(np.pi * s) * mid_shift
    return path + rng.normal(0.0, 1e-3, path.shape)


def smooth_point(prediction, phase):
    """The smooth path ``Phi w`` at ``phase``."""
    phi = gaussian_basis(np.array([phase]), prediction.weight_mean.shape[0],
                         prediction.basis_width)[0]
    return phi @ prediction.weight_mean


def context_of(path):
    """The path's start and its point at phase 0.5 of the recording."""
    return np.r_[path[0], np.interp(0.5, np.linspace(0, 1, T), path[:, 0]),
                 np.interp(0.5, np.linspace(0, 1, T), path[:, 1])]


def skills(rng, n=7, **kwargs):
    """The same demonstrations in a skill with two context points and one without."""
    kernel = ConstantKernel(1.0) * RBF(np.ones(4), "fixed")
    settings = {"n_basis": 8, "n_steps": T, "kernel": kernel, "weight_covariance": "learned",
                "noise": 1e-2, **kwargs}
    through, plain = Skill(context_phase=PHASES, **settings), Skill(**settings)
    for _ in range(n):
        path = bowed(rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3, 2), rng)
        for skill in (through, plain):
            skill.add_demonstration(context_of(path), path)
    return through, plain


@pytest.mark.parametrize("normalize", [False, True])
def test_predictions_pass_through_every_point_as_chained_via_points(rng, normalize):
    through, plain = skills(rng, normalize=normalize)
    for context in rng.uniform(-0.6, 0.6, (4, 4)):
        p = through.predict(context)
        for phase, point in zip(PHASES, np.split(context, 2), strict=True):
            np.testing.assert_allclose(smooth_point(p, phase), point, atol=1e-9)
        chained = plain.predict(context).condition(0.0, context[:2], dims=[0, 1]) \
            .condition(0.5, context[2:], dims=[0, 1])
        np.testing.assert_allclose(p.mean, chained.mean, atol=1e-10)
        np.testing.assert_allclose(p.predictive_variance, chained.predictive_variance,
                                   rtol=1e-8, atol=1e-14)
        assert p.uncertainty == pytest.approx(through.uncertainty([context])[0], rel=1e-12)


def test_many_contexts_use_one_joint_gain_equal_to_single_predictions(rng):
    """``predict_mean`` and a session's candidate means: one joint gain of both points."""
    from teachable.teaching import TeachingSession

    through, _ = skills(rng, normalize=True)
    contexts = rng.uniform(-0.6, 0.6, (9, 4))
    single = np.array([through.predict(c).mean for c in contexts])
    np.testing.assert_allclose(through.predict_mean(contexts), single, atol=1e-9)
    session = TeachingSession(through, contexts, unc_max=1.0)
    np.testing.assert_allclose(session.predicted_means(), single, atol=1e-8)


def test_the_fit_holds_out_through_both_points_and_round_trips(rng, tmp_path):
    through, _ = skills(rng, n=12, normalize=True,
                        kernel=ConstantKernel(1.0) * RBF(np.ones(4)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        through.fit_hyperparameters(n_restarts=0, random_state=0)
    assert through.band_scale_ > 0
    path = tmp_path / "skill.npz"
    through.save(path)
    loaded = Skill.load(path)
    assert loaded.context_phase == PHASES
    context = rng.uniform(-0.5, 0.5, 4)
    np.testing.assert_allclose(loaded.predict(context).mean, through.predict(context).mean,
                               atol=1e-10)
    assert Skill.from_config(through.get_config()).context_phase == PHASES


@pytest.mark.parametrize("value", [(0.5, 0.5), (0.0, 1.5), (), ("a", 0.5), (True, 0.5)])
def test_bad_phases_are_refused(value):
    with pytest.raises(ValueError, match="context_phase"):
        Skill(context_phase=value)


def test_a_context_that_is_not_whole_points_is_refused_and_records_nothing(rng):
    skill = Skill(n_basis=6, n_steps=T, context_phase=PHASES)
    path = bowed(np.zeros(2), np.zeros(2), rng)
    for context in (np.zeros(3), np.zeros(6)):       # 1.5 points; two 3-D points of a 2-D path
        with pytest.raises(ValueError, match=r"2 point\(s\) of at most 2 dimensions"):
            skill.add_demonstration(context, path)
    assert skill.n_demonstrations == 0
    assert Skill(context_phase=[0.25]).context_phase == 0.25          # one phase: a float
