"""The band fit's folds predicted for every kappa at once (teachable.band_folds) give what each
fold's own ``predict_model`` gives with that band."""

import warnings

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel
from test_band_fit import reach

import teachable.band_fit as band_fit
from teachable import HyperparameterBoundWarning, Skill
from teachable.band_folds import _Band, _Fixed, _joint_rows, fold_predictions
from teachable.bands import spread_factor
from teachable.basis import default_width, gaussian_basis


def skill_with(context_phase, normalize: bool, m: int = 6, seed: int = 1,
               prior_correlation: float = 0.0) -> Skill:
    rng = np.random.default_rng(seed)
    n_context = 4 if isinstance(context_phase, tuple) else 2
    skill = Skill(n_basis=6, n_steps=40, weight_covariance="learned", normalize=normalize,
                  kernel=ConstantKernel(1.0) * RBF(np.ones(n_context)),
                  context_phase=context_phase, prior_correlation=prior_correlation)
    for goal in rng.uniform(-1, 1, (m, 2)):
        path = reach(goal, rng)
        if context_phase is None:
            context = goal
        elif context_phase == 1.0:
            context = path[-1]
        else:
            context = np.concatenate([path[0], path[len(path) // 2]])
        skill.add_demonstration(context, path)
    with warnings.catch_warnings():                     # too few for the gate: not tested here
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        skill.fit_hyperparameters(n_restarts=0, random_state=0)
    return skill


def one_fold_at_a_time(skill, held, pseudo_count: float):
    """The reference: each fold's public prediction with the band (kappa, gamma = 1)."""
    m = skill.n_demonstrations
    to_skill = spread_factor(m, "learned") / spread_factor(m - 1, "learned")
    truths, means, parts, observations = [], [], [], []
    for index, fold in held:
        fold._set_band(pseudo_count, 1.0)
        demonstration = skill.demonstrations[index]
        prediction = fold.predict_model(demonstration.context)
        observation = prediction.observation_noise
        truths.append(demonstration.trajectory)
        means.append(prediction.mean)
        parts.append(to_skill * np.maximum(prediction.predictive_variance
                                           - observation[None, :], 0.0))
        observations.append(observation)
    return np.array(truths), np.array(means), np.array(parts), np.array(observations)


@pytest.mark.parametrize("prior_correlation", [0.0, 0.9])
@pytest.mark.parametrize("normalize", [True, False])
@pytest.mark.parametrize("context_phase", [None, 1.0, (0.0, 0.5)])
def test_every_kappa_at_once_equals_each_fold_predicted_on_its_own(context_phase, normalize,
                                                                   prior_correlation):
    skill = skill_with(context_phase, normalize, prior_correlation=prior_correlation)
    held = band_fit._folds(skill, band_fit._held_out(skill.n_demonstrations))
    settings = band_fit._mean_settings(skill, True)
    for kernel, noise in (settings[0], settings[7], settings[-1]):
        band_fit._with(held, kernel, noise)
        at_once = fold_predictions(skill, held, band_fit.PSEUDO_COUNTS)
        assert len(at_once) == len(band_fit.PSEUDO_COUNTS)
        for kappa, folds in zip(band_fit.PSEUDO_COUNTS, at_once, strict=True):
            reference = one_fold_at_a_time(skill, held, float(kappa))
            for got, expected in zip((folds.truths, folds.means, folds.parts,
                                      folds.observations), reference, strict=True):
                assert got.shape == expected.shape
                np.testing.assert_allclose(got, expected, rtol=1e-10,
                                           atol=1e-12 * np.abs(expected).max())


def test_a_direction_a_fold_already_fixes_takes_the_exact_update():
    """A fold whose band cannot move along the via-point's rows (here no band at all) goes
    through the exact update: no innovation leaves its mean as it is, any is refused, as a
    single prediction's condition() refuses it."""
    n_basis, D, T = 4, 2, 9
    P = n_basis * D
    basis = gaussian_basis(np.linspace(0, 1, T), n_basis, default_width(n_basis))
    rng = np.random.default_rng(0)
    weights = rng.standard_normal((1, P))
    context = basis[-1] @ weights[0].reshape(n_basis, D)          # the fold's own end
    fixed = _Fixed(truths=np.zeros((1, T, D)), weight_means=weights, totals=np.ones(1),
                   scatters=np.zeros((1, P, P)), bases=np.zeros((1, P)),
                   scales=np.ones((1, P)), observations=np.ones((1, D)), contexts=[context])
    rows = _joint_rows(1.0, fixed.contexts, n_basis, default_width(n_basis), D)
    means, variance = _Band(fixed, basis, 1.0, rows).at(10.0, 3)
    np.testing.assert_allclose(means, weights, atol=1e-12)
    assert np.all(variance == 0.0)
    moved = _Fixed(**{**fixed.__dict__, "contexts": [context + 0.1]})
    rows = _joint_rows(1.0, moved.contexts, n_basis, default_width(n_basis), D)
    with pytest.raises(ValueError, match="compatible with what the prediction already fixes"):
        _Band(moved, basis, 1.0, rows).at(10.0, 3)
