"""The learned weight covariance, normalization, the two bands, via-points and the fit (issue 10).

References are independent: scipy's multivariate t for the matrix-t likelihood, finite
differences for its gradient, scikit-learn's GPR for the mean, Gaussian conditioning of the
joint trajectory distribution built naively in trajectory space.
"""

import copy
import warnings

import numpy as np
import pytest
from conftest import smooth_trajectory
from scipy.stats import multivariate_t
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import HyperparameterBoundWarning, Skill
from teachable.bands import spread_factor
from teachable.gp.coregionalization import (
    WeightCovariancePrior,
    diagonal_base,
    matrix_t_log_likelihood,
    posterior_weight_covariance,
)
from teachable.gp.regressor import SharedKernelGP


def varied(context, rng, n_samples=60):
    """A demonstration with human-like variability: the smooth path plus a random bump."""
    path = smooth_trajectory(context, n_samples=n_samples)
    s = np.linspace(0, 1, n_samples)[:, None]
    return path + 0.05 * rng.normal(size=(1, path.shape[1])) * np.sin(np.pi * s)


def learned_skill(rng, n=8, **kwargs):
    kwargs = {"n_basis": 6, "n_steps": 40, "weight_covariance": "learned",
              "noise": 1e-2, **kwargs}
    skill = Skill(**kwargs)
    contexts = rng.uniform(-1, 1, (n, 2))
    for c in contexts:
        skill.add_demonstration(c, varied(c, rng))
    return skill, contexts


# ---------------------------------------------------------------------------- the likelihood
def test_matrix_t_likelihood_equals_the_multivariate_t_for_one_output(rng):
    """P = 1: B ~ IW(nu, psi) and y | B ~ N(0, B A) give y ~ t_nu(0, psi A / nu)."""
    X = rng.uniform(size=(6, 1))
    A = ConstantKernel(1.0)(X) * np.exp(-((X - X.T) ** 2) / 0.5) + 0.1 * np.eye(6)
    y = rng.normal(size=(6, 1))
    prior = WeightCovariancePrior(np.array([0.7]), pseudo_count=3.0)
    nu, psi = 1 + 1 + 3.0, 3.0 * 0.7
    expected = multivariate_t(np.zeros(6), psi * A / nu, df=nu).logpdf(y[:, 0])
    value = matrix_t_log_likelihood(np.linalg.cholesky(A), y, prior)
    assert value == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("prior", [
    WeightCovariancePrior(np.array([0.5, 1.0, 2.0, 0.3]), pseudo_count=4.0),
    WeightCovariancePrior(np.array([0.5, 1.0, 2.0, 0.3, 0.8, 1.5]), pseudo_count=4.0,
                          correlation=0.7, n_dims=3)], ids=["diagonal", "correlated"])
def test_matrix_t_gradient_matches_finite_differences(rng, prior):
    X = rng.uniform(-1, 1, (7, 2))
    Y = rng.normal(size=(7, prior.base.size))
    gp = SharedKernelGP(ConstantKernel(1.0, "fixed") * RBF([0.6, 0.9]), noise=0.05).fit(X, Y)
    theta = np.append(gp._theta(True), np.log(4.0))
    value, gradient = gp.log_marginal_likelihood(theta, True, True, prior, True)
    eps = 1e-6
    numeric = [(gp.log_marginal_likelihood(theta + eps * e, False, True, prior, True)
                - gp.log_marginal_likelihood(theta - eps * e, False, True, prior, True))
               / (2 * eps) for e in np.eye(len(theta))]
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-6)
    assert value == pytest.approx(gp.log_marginal_likelihood(theta, False, True, prior, True))


def correlated_mean(base, n_dims, rho):
    """B0 written out entry by entry: rho^|i - j| between basis functions i, j of one
    dimension (weights flattened from (n_basis, n_dims) row-major), none across."""
    P = len(base)
    B0 = np.zeros((P, P))
    for p in range(P):
        for q in range(P):
            if p % n_dims == q % n_dims:
                B0[p, q] = rho ** abs(p // n_dims - q // n_dims) * np.sqrt(base[p] * base[q])
    return B0


def test_a_correlated_prior_is_the_diagonal_one_in_whitened_weights(rng):
    """Y ~ matrix-t with Psi = kappa B0 is Y L0^-T ~ matrix-t with Psi = kappa I (B0 = L0 L0^T),
    times the Jacobian |L0|^-m: the full-matrix likelihood checked by the diagonal one."""
    X = rng.uniform(size=(7, 1))
    A = np.exp(-((X - X.T) ** 2) / 0.5) + 0.1 * np.eye(7)
    Y = rng.normal(size=(7, 6))
    base = np.array([0.5, 1.0, 2.0, 0.3, 0.8, 1.5])
    correlated = WeightCovariancePrior(base, pseudo_count=4.0, correlation=0.8, n_dims=2)
    np.testing.assert_allclose(correlated.mean_matrix(), correlated_mean(base, 2, 0.8),
                               rtol=1e-14)
    L0 = np.linalg.cholesky(correlated.mean_matrix())
    assert correlated.log_det_mean() == pytest.approx(2 * np.sum(np.log(np.diag(L0))),
                                                      rel=1e-12)
    whitened = np.linalg.solve(L0, Y.T).T
    L = np.linalg.cholesky(A)
    expected = (matrix_t_log_likelihood(L, whitened, WeightCovariancePrior(np.ones(6), 4.0))
                - 7 * np.sum(np.log(np.diag(L0))))
    assert matrix_t_log_likelihood(L, Y, correlated) == pytest.approx(expected, rel=1e-10)


def test_a_skill_with_a_correlated_prior_uses_it_and_keeps_it(rng, tmp_path):
    skill, contexts = learned_skill(rng, prior_mean="zero", prior_correlation=0.9)
    W = np.array([d.weights.ravel() for d in skill.demonstrations])
    kappa, m = skill.pseudo_count_, len(contexts)
    B0 = correlated_mean(diagonal_base(W), skill.n_dims, 0.9)
    np.testing.assert_allclose(skill.weight_scale_matrix(),
                               (kappa * B0 + skill.gp.residual_scatter()) / (kappa + m),
                               atol=1e-12)
    config = skill.get_config()
    assert config["prior_correlation"] == 0.9
    assert "prior_correlation" not in learned_skill(rng)[0].get_config()
    skill.save(tmp_path / "s.npz")
    loaded = Skill.load(tmp_path / "s.npz")
    assert loaded.prior_correlation == 0.9
    np.testing.assert_array_equal(loaded.predict(contexts[0]).predictive_variance,
                                  skill.predict(contexts[0]).predictive_variance)


@pytest.mark.parametrize("value, weight_covariance, message", [
    (1.0, "learned", r"prior_correlation in \[0, 1\), got 1.0"),
    (-0.1, "learned", "prior_correlation >= 0, got -0.1"),
    (float("nan"), "learned", "prior_correlation"),
    (0.5, "isotropic", "prior_correlation 0 with weight_covariance 'isotropic'"),
])
def test_a_bad_prior_correlation_is_refused_by_name(value, weight_covariance, message):
    with pytest.raises(ValueError, match=message):
        Skill(weight_covariance=weight_covariance, prior_correlation=value)


def test_a_correlated_prior_moves_the_whole_path_to_its_goal(rng):
    """With the goal as context (context_phase=1.0) and three demonstrations, the diagonal
    prior bends only the end towards a new goal; the correlated one shifts the middle too."""
    def demonstration(goal):
        s = np.linspace(0, 1, 60)[:, None]
        return (10 * s**3 - 15 * s**4 + 6 * s**5) * goal[None, :]
    goals = np.array([[1.0, 0.2], [0.8, -0.3], [1.2, 0.1]])
    new = np.array([1.0, 0.6])
    truth = demonstration(new)
    middles = {}
    for rho in (0.0, 0.95):
        skill = Skill(n_basis=8, n_steps=60, weight_covariance="learned", normalize=True,
                      kernel=ConstantKernel(1.0) * RBF(np.ones(2)), context_phase=1.0,
                      prior_correlation=rho)
        for goal in goals:
            skill.add_demonstration(goal, demonstration(goal))
        prediction = skill.predict(new)
        np.testing.assert_allclose(prediction.mean[-1], new, atol=1e-9)
        middles[rho] = np.abs(prediction.mean[30] - truth[30]).max()
    assert middles[0.95] < 0.5 * middles[0.0]


def test_the_scatter_follows_every_edit(rng):
    """S = Y_c^T A^-1 Y_c kept by appends in O(P^2) equals a fresh computation."""
    for prior_mean in ("zero", "mean"):
        gp = SharedKernelGP(ConstantKernel(1.0) * RBF(0.7), noise=1e-2, prior_mean=prior_mean)
        for step in range(12):
            gp.add(rng.uniform(-1, 1, 2), rng.normal(size=5))
            if step in (4, 8):
                gp.remove(gp.n_samples - 1)         # an undo: O(P^2) on the kept terms
            if step == 6:
                gp.remove(2)
            if step == 9:
                gp.replace(0, None, rng.normal(size=5))
            A = gp.kernel_matrix(gp.X_) + gp.noise_ * np.eye(gp.n_samples)
            Yc = gp.Y_ - gp.mean_vector()
            np.testing.assert_allclose(gp.residual_scatter(), Yc.T @ np.linalg.solve(A, Yc),
                                       atol=1e-9)


# ---------------------------------------------------------------------------- the bands
def test_learned_skill_keeps_the_mean_and_s2_and_builds_both_bands(rng):
    skill, contexts = learned_skill(rng, prior_mean="zero")
    isotropic = Skill(n_basis=6, n_steps=40, noise=1e-2)
    for c, d in zip(contexts, skill.demonstrations, strict=True):
        isotropic.add_demonstration(c, d.trajectory)
    W = np.array([d.weights.ravel() for d in skill.demonstrations])
    gpr = GaussianProcessRegressor(skill.kernel_.to_sklearn(), alpha=skill.noise_,
                                   optimizer=None).fit(contexts, W)
    B = skill.weight_scale_matrix()
    S = skill.gp.residual_scatter()
    base = diagonal_base(W)
    np.testing.assert_allclose(B, posterior_weight_covariance(
        S, 8, WeightCovariancePrior(base, skill.pseudo_count_)), atol=1e-12)
    np.testing.assert_allclose(B, (skill.pseudo_count_ * np.diag(base) + S)
                               / (skill.pseudo_count_ + 8), atol=1e-12)
    phi = skill.encoder.basis
    f = spread_factor(8, "learned")                 # Student-t with m - 1 = 7 dof
    assert f == pytest.approx(7 / 5)
    for c in rng.uniform(-1.2, 1.2, (4, 2)):
        p, q = skill.predict(c), isotropic.predict(c)
        mean_w, std_w = gpr.predict(c[None], return_std=True)
        np.testing.assert_allclose(p.weight_mean.ravel(), mean_w[0], atol=1e-8)   # unchanged
        np.testing.assert_allclose(p.mean, q.mean, atol=1e-10)
        assert p.weight_variance == pytest.approx(q.weight_variance, abs=1e-12)
        s2 = p.weight_variance
        np.testing.assert_allclose(p.weight_covariance, s2 * f * B, atol=1e-12)
        np.testing.assert_allclose(p.predictive_weight_covariance, (s2 + 1e-2) * f * B,
                                   atol=1e-12)
        # naive per step and dimension: phi_t^T Sigma_dd phi_t + sigma_ProMP^2
        for d in range(2):
            block = B[d::2, d::2]
            naive = np.einsum("tn,nm,tm->t", phi, block, phi)
            np.testing.assert_allclose(p.variance[:, d], s2 * f * naive + 1e-4, atol=1e-12)
            np.testing.assert_allclose(p.predictive_variance[:, d],
                                       (s2 + 1e-2) * f * naive + 1e-4, atol=1e-12)
        full = p.trajectory_covariance(predictive=True)
        np.testing.assert_allclose(np.einsum("tdtd->td", full), p.predictive_variance,
                                   atol=1e-12)
        assert np.abs(full[:, 0, :, 1]).max() > 0           # the dimensions are coupled
        assert p.uncertainty == pytest.approx(np.mean(np.sqrt(p.variance.sum(1))), rel=1e-12)
        assert skill.uncertainty(c[None])[0] == pytest.approx(p.uncertainty, rel=1e-12)
    with pytest.raises(ValueError, match="trajectory_covariance"):
        _ = skill.predict(contexts[0]).covariance


def test_candidate_set_scores_follow_the_learned_covariance(rng):
    skill, contexts = learned_skill(rng, n=4)
    candidates = rng.uniform(-1, 1, (50, 2))
    scores = skill.candidate_set(candidates)
    for c in candidates[[3, 17, 30]]:
        skill.add_demonstration(c, varied(c, rng), candidates=scores)
        np.testing.assert_allclose(scores.uncertainty(), skill.uncertainty(candidates),
                                   rtol=1e-10)
        np.testing.assert_allclose(scores.uncertainty(), [skill.predict(x).uncertainty
                                                          for x in candidates], rtol=1e-10)


def test_learned_with_one_demonstration_has_the_identity_as_prior_mean(rng):
    learned, isotropic = Skill(weight_covariance="learned", prior_mean="zero"), Skill()
    c = np.array([0.3, 0.1])
    for skill in (learned, isotropic):
        skill.add_demonstration(c, smooth_trajectory(c))
    p, q = learned.predict([0.5, 0.5]), isotropic.predict([0.5, 0.5])
    kappa = learned.pseudo_count_
    # B = (kappa I + S) / (kappa + 1): the prior mean is the identity with one demonstration
    S = learned.gp.residual_scatter()
    np.testing.assert_allclose(learned.weight_scale_matrix(),
                               (kappa * np.eye(len(S)) + S) / (kappa + 1), atol=1e-12)
    np.testing.assert_allclose(p.mean, q.mean)
    assert spread_factor(1, "learned") == 3.0 and spread_factor(1, "isotropic") == 1.0


def test_sampling_follows_the_bands(rng):
    skill, contexts = learned_skill(rng)
    c = np.array([0.2, -0.3])
    p = skill.predict(c)
    for predictive, band in ((False, p.variance), (True, p.predictive_variance)):
        samples = skill.sample(c, n_samples=4000, random_state=1, predictive=predictive)
        np.testing.assert_allclose(samples.var(axis=0), band, rtol=0.15, atol=1e-6)


# ---------------------------------------------------------------------------- units
@pytest.mark.parametrize("weight_covariance", ["isotropic", "learned"])
def test_normalized_skill_gives_the_same_answer_in_any_units(rng, weight_covariance):
    """Contexts x 10 and trajectories x 100 + 7: every answer scales, nothing else moves."""
    contexts = rng.uniform(-1, 1, (7, 2))
    paths = [varied(c, rng) for c in contexts]
    skills = []
    for c_scale, t_scale, offset in ((1.0, 1.0, 0.0), (10.0, 100.0, 7.0)):
        skill = Skill(n_basis=6, n_steps=40, normalize=True, noise=1e-2,
                      weight_covariance=weight_covariance)
        for c, path in zip(contexts, paths, strict=True):
            skill.add_demonstration(c * c_scale, path * t_scale + offset)
        skills.append(skill)
    for c in rng.uniform(-1.2, 1.2, (3, 2)):
        a, b = skills[0].predict(c), skills[1].predict(c * 10)
        np.testing.assert_allclose(b.mean, a.mean * 100 + 7, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(b.variance, a.variance * 1e4, rtol=1e-9)
        np.testing.assert_allclose(b.predictive_variance, a.predictive_variance * 1e4,
                                   rtol=1e-9)
        assert b.uncertainty == pytest.approx(a.uncertainty * 100, rel=1e-9)
    # the model works on standardized weights; the skill equals a batch fit in any order
    other = Skill(n_basis=6, n_steps=40, normalize=True, noise=1e-2,
                  weight_covariance=weight_covariance)
    for i in (3, 0, 6, 1, 5, 2, 4):
        other.add_demonstration(contexts[i], paths[i])
    c = np.array([0.1, 0.4])
    np.testing.assert_allclose(other.predict(c).mean, skills[0].predict(c).mean, atol=1e-9)
    removed = copy.deepcopy(skills[0])
    removed.remove_demonstration(2)
    assert removed.standardization_.same_as(removed.standardization_)
    assert not removed.standardization_.same_as(skills[0].standardization_)


def test_normalize_with_a_constant_context_dimension_is_not_scaled(rng):
    skill = Skill(normalize=True)
    for x in (0.1, 0.5, 0.9):
        skill.add_demonstration([x, 3.0], smooth_trajectory([x, 3.0]))
    np.testing.assert_array_equal(skill.standardization_.context_scale[1], 1.0)
    assert np.isfinite(skill.predict([0.4, 3.0]).uncertainty)


# ---------------------------------------------------------------------------- via-points
def naive_conditioning(prediction, phase_index, position, variance):
    """Condition the joint Gaussian of (tau_{t*}, tau) built in trajectory space."""
    T, D = prediction.mean.shape
    Sigma = prediction.trajectory_covariance(predictive=True).reshape(T * D, T * D)
    noise = np.tile(prediction.observation_noise, T)
    smooth = Sigma - np.diag(noise)                     # Phi Sigma_w Phi^T, the path Phi w
    rows = phase_index * D + np.arange(D)
    S = smooth[np.ix_(rows, rows)] + np.diag(variance)
    gain = smooth[:, rows] @ np.linalg.inv(S)
    mean = prediction.mean.ravel() + gain @ (position - prediction.mean.ravel()[rows])
    covariance = smooth - gain @ smooth[rows, :] + np.diag(noise)
    return mean.reshape(T, D), np.diag(covariance).reshape(T, D)


def test_condition_equals_gaussian_conditioning_in_trajectory_space(rng):
    skill, contexts = learned_skill(rng)
    p = skill.predict([1.5, -1.4])                      # far from the data: wide bands
    T = p.n_steps
    for index, variance in ((T - 1, np.zeros(2)), (17, np.array([1e-3, 4e-3]))):
        phase = index / (T - 1)
        goal = np.array([1.4, -1.2])
        q = p.condition(phase, goal, variance)
        mean, band = naive_conditioning(p, index, goal, variance)
        np.testing.assert_allclose(q.mean, mean, atol=1e-8)
        np.testing.assert_allclose(q.predictive_variance, band, atol=1e-8)
        np.testing.assert_allclose(q.variance - q.observation_noise,
                                   p.epistemic_ratio * (band - q.observation_noise), atol=1e-8)
        assert q.uncertainty == p.uncertainty              # the gate's measure is unchanged
        assert q.band_uncertainty < p.band_uncertainty
    exact = p.condition(1.0, [1.4, -1.2])
    np.testing.assert_allclose(exact.mean[-1], [1.4, -1.2], atol=1e-9)
    assert np.all(exact.predictive_variance[-1] - exact.observation_noise < 1e-10)
    # chaining two via-points equals conditioning on both at once (order does not matter)
    a = p.condition(0.5, [0.7, -0.1], 1e-3).condition(1.0, [1.4, -1.2], 1e-3)
    b = p.condition(1.0, [1.4, -1.2], 1e-3).condition(0.5, [0.7, -0.1], 1e-3)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-9)
    np.testing.assert_allclose(a.predictive_variance, b.predictive_variance, atol=1e-9)
    assert len(a.via_points) == 2
    # a subset of the dimensions
    only_x = p.condition(1.0, [1.4], dims=[0])
    assert only_x.mean[-1, 0] == pytest.approx(1.4, abs=1e-9)


def test_condition_rejects_bad_via_points_and_keeps_the_prediction(rng):
    skill, _ = learned_skill(rng)
    p = skill.predict([0.2, 0.2])
    before = p.mean.copy()
    for kwargs, match in (({"phase": 1.2, "position": [0, 0]}, "phase in"),
                          ({"phase": -0.1, "position": [0, 0]}, "phase in"),
                          ({"phase": "end", "position": [0, 0]}, "phase to be a number"),
                          ({"phase": 0.5, "position": [0, 0, 0]}, "position with shape"),
                          ({"phase": 0.5, "position": [np.nan, 0]}, "finite"),
                          ({"phase": 0.5, "position": [0, 0], "variance": -1.0}, ">= 0"),
                          ({"phase": 0.5, "position": [0, 0], "variance": [1, 2, 3]},
                           "variance as a scalar"),
                          ({"phase": 0.5, "position": [0], "dims": [2]}, "dims")):
        with pytest.raises(ValueError, match=match):
            p.condition(**kwargs)
    np.testing.assert_array_equal(p.mean, before)
    exact = p.condition(1.0, [0.2, 0.2])
    again = exact.condition(1.0, [0.2, 0.2])                # compatible: nothing changes
    np.testing.assert_allclose(again.mean, exact.mean, atol=1e-9)
    with pytest.raises(ValueError, match="compatible"):
        exact.condition(1.0, [0.9, 0.2])                    # contradicts the first exactly


def test_condition_refuses_an_overflowing_mean_of_the_learned_model():
    skill = Skill(weight_covariance="learned")
    s = np.linspace(0, 1, 30)[:, None]
    for goal in ([1.0, 0.2], [0.6, 0.8], [0.1, 1.0]):
        skill.add_demonstration(goal, s * goal + 0.1 * np.sin(np.pi * s))
    p = skill.predict([0.5, 0.5])
    before = p.mean.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # one ValueError, no RuntimeWarning
        with pytest.raises(ValueError, match=r"Expected a position the conditioned prediction "
                                             r"can reach with finite numbers, got one \(largest "
                                             r"\|entry\| 1e\+308\) whose conditioned mean "
                                             r"overflows; the prediction is unchanged"):
            p.condition(0.5, [1e308, 1e308])
    np.testing.assert_array_equal(p.mean, before)
    far = p.condition(0.5, [1e3, -1e3])
    assert np.all(np.isfinite(far.mean)) and np.all(np.isfinite(far.variance))


def test_condition_of_the_isotropic_model_far_away_stays_finite(rng):
    skill = Skill(n_basis=5, n_steps=50, ridge=1e-4)
    for c in rng.uniform(-1, 1, (3, 2)):
        skill.add_demonstration(c, varied(c, rng))
    conditioned = skill.predict([0.5, 0.5]).condition(0.5, [1e308, 1e308])
    assert np.all(np.isfinite(conditioned.mean)) and np.all(np.isfinite(conditioned.variance))


@pytest.mark.parametrize("phase, message", [
    ([], r"Expected phase to be a number in \[0, 1\] or a non-empty sequence of them, got "
         r"list \[\]"),
    (np.zeros(0), r"non-empty sequence of them, got float64 array of shape \(0,\)"),
    ([[0.5]], r"non-empty sequence of them, got list \[\[0.5\]\]"),
    ([0.5, 1.5], r"Expected phase in \[0, 1\], got 1.5"),
])
def test_exact_via_point_gain_refuses_bad_phases(rng, phase, message):
    skill, _ = learned_skill(rng)
    with pytest.raises(ValueError, match=message):
        skill.predict([0.5, 0.5]).exact_via_point_gain(phase, [0])


def test_trajectory_covariance_takes_only_a_boolean(rng):
    skill, _ = learned_skill(rng)
    p = skill.predict([0.5, 0.5])
    with pytest.raises(ValueError, match="Expected predictive to be True or False, got str 'yes'"):
        p.trajectory_covariance("yes")
    with pytest.raises(ValueError, match="Expected predictive to be True or False, got int 1"):
        p.trajectory_covariance(1)
    np.testing.assert_array_equal(p.trajectory_covariance(np.True_),
                                  p.trajectory_covariance(predictive=True))


def test_context_phase_makes_predictions_end_at_their_goal(rng):
    skill, contexts = learned_skill(rng, context_phase=1.0)
    for goal in ([1.8, -1.6], [-0.4, 0.9]):
        p = skill.predict(goal)
        np.testing.assert_allclose(p.mean[-1], goal, atol=1e-9)
        assert p.uncertainty == pytest.approx(skill.uncertainty([goal])[0], rel=1e-12)
    with pytest.raises(ValueError, match="context_phase"):
        Skill(context_phase=1.5)


# ---------------------------------------------------------------------------- the fit
@pytest.mark.slow
def test_fit_keeps_the_given_kernel_fits_the_rest_and_round_trips(rng, tmp_path):
    skill, contexts = learned_skill(rng, n=10, normalize=True,
                                    kernel=ConstantKernel(1.0) * RBF(np.ones(2)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        skill.fit_hyperparameters(n_restarts=1, random_state=0)
    assert skill.kernel.get_params()["k2__length_scale"].tolist() == [1.0, 1.0]
    assert skill.kernel_.get_params()["k1__constant_value"] == 1.0     # B carries the scale
    assert skill.kernel_.get_params()["k2__length_scale"].tolist() != [1.0, 1.0]
    assert skill.promp_noise_.shape == (2,) and np.all(skill.promp_noise_ > 0)
    assert skill.pseudo_count_ != skill.pseudo_count
    path = tmp_path / "skill.npz"
    skill.save(path)
    loaded = Skill.load(path)
    for c in rng.uniform(-1, 1, (3, 2)):
        a, b = skill.predict(c), loaded.predict(c)
        np.testing.assert_allclose(b.mean, a.mean, atol=1e-10)
        np.testing.assert_allclose(b.predictive_variance, a.predictive_variance, rtol=1e-9)
    rebuilt = Skill.from_config(skill.get_config())
    assert rebuilt.pseudo_count_ == skill.pseudo_count_
    assert rebuilt.noise_ == skill.noise_ and rebuilt.noise == skill.noise


def test_a_fit_that_ends_at_a_bound_warns_and_names_it(rng):
    """Contexts that explain nothing: the amplitude runs to its lower bound, and says so."""
    skill = Skill(n_basis=4, n_steps=30, normalize=True)
    for c in rng.uniform(-1, 1, (12, 1)):
        skill.add_demonstration(c, smooth_trajectory(rng.uniform(-1, 1, 1)))
    with pytest.warns(HyperparameterBoundWarning, match=r"fitted k1__constant_value = .* is at "
                                                         r"its lower bound"):
        skill.fit_hyperparameters()


def test_noise_at_its_lower_bound_gets_advice_about_the_noise():
    """Paths that are an exact function of the context: sigma_s^2 runs to its lower bound, and
    the warning says how to keep it (not how to fix the kernel)."""
    skill = Skill(n_basis=5, n_steps=20)
    t = np.linspace(0.0, 1.0, 30)
    for c in np.linspace(0.0, 1.0, 6):
        skill.add_demonstration([c], np.column_stack([t * c, np.sin(3 * t) + c ** 2]))
    with pytest.warns(HyperparameterBoundWarning) as caught:
        skill.fit_hyperparameters()
    noise = [str(w.message) for w in caught if "fitted noise" in str(w.message)]
    assert len(noise) == 1 and "at its lower bound" in noise[0]
    assert "fit_noise=False" in noise[0] and "--keep-noise" in noise[0]
    assert "RBF(L, 'fixed')" not in noise[0]


def test_isotropic_fit_from_default_units_does_not_collapse(rng):
    """Trajectories in millimetres and contexts in mm, default kernel: data-relative bounds
    and start find the context dependence (the length scale stays inside its bounds)."""
    skill = Skill(n_basis=5, n_steps=40)
    for c in rng.uniform(-1, 1, (10, 2)):
        skill.add_demonstration(c * 300, smooth_trajectory(c) * 300)
    with warnings.catch_warnings():
        warnings.simplefilter("error", HyperparameterBoundWarning)
        skill.fit_hyperparameters()
    length = skill.kernel_.get_params()["k2__length_scale"]
    assert 30 < length < 3e4


def test_the_default_prior_mean_follows_the_model():
    assert Skill().prior_mean == "zero"                               # the thesis
    assert Skill(weight_covariance="learned").prior_mean == "mean"
    assert Skill(normalize=True).prior_mean == "mean"
    assert Skill(normalize=True, prior_mean="zero").prior_mean == "zero"


def test_bad_settings_are_refused():
    for kwargs, match in (({"weight_covariance": "full"}, "weight_covariance"),
                          ({"normalize": "yes"}, "normalize"),
                          ({"context_phase": -1}, "context_phase"),
                          ({"pseudo_count": 0.0}, "pseudo_count")):
        with pytest.raises(ValueError, match=match):
            Skill(**kwargs)


# ---------------------------------------------------------------------------- per-item noise
def test_per_item_noise_equals_scikit_learn_with_an_alpha_vector(rng, tmp_path):
    """Item i with noise sigma_s^2 * r_i: the skill (incrementally, through edits) equals
    scikit-learn's GPR with alpha = sigma_s^2 r; a candidate set follows; save/load keeps r."""
    kernel = ConstantKernel(0.9) * RBF(0.5)
    skill = Skill(n_basis=5, n_steps=30, kernel=kernel, noise=1e-3)
    contexts = rng.uniform(-1, 1, (7, 2))
    scales = np.array([1.0, 1.0, 50.0, 1.0, 8.0, 1.0, 3.0])
    candidates = skill.candidate_set(rng.uniform(-1, 1, (40, 2)))
    for c, r in zip(contexts, scales, strict=True):
        skill.add_demonstration(c, smooth_trajectory(c), noise_scale=r)
    skill.replace_demonstration(4, smooth_trajectory(contexts[4]) * 1.1, noise_scale=1.0)
    scales[4] = 1.0
    skill.remove_demonstration(1)
    contexts, scales = np.delete(contexts, 1, 0), np.delete(scales, 1)
    W = np.array([d.weights.ravel() for d in skill.demonstrations])
    gpr = GaussianProcessRegressor(kernel, alpha=1e-3 * scales, optimizer=None).fit(contexts, W)
    X = rng.uniform(-1.2, 1.2, (6, 2))
    mean, std = gpr.predict(X, return_std=True)
    np.testing.assert_allclose(skill.weight_variance(X), std[:, 0] ** 2, atol=1e-10)
    np.testing.assert_allclose([skill.predict(x).weight_mean.ravel() for x in X], mean,
                               atol=1e-8)
    np.testing.assert_allclose(candidates.uncertainty(),
                               skill.uncertainty(candidates.candidates), rtol=1e-10)
    path = tmp_path / "s.npz"
    skill.save(path)
    loaded = Skill.load(path)
    assert [d.noise_scale for d in loaded.demonstrations] == scales.tolist()
    np.testing.assert_allclose(loaded.weight_variance(X), skill.weight_variance(X), atol=1e-14)
    with pytest.raises(ValueError, match="noise_scale"):
        skill.add_demonstration(contexts[0], smooth_trajectory(contexts[0]), noise_scale=0.0)
    assert skill.n_demonstrations == 6


def test_the_fit_plan_is_relative_to_the_data_only_for_default_bounds(rng):
    from teachable.hyperparameters import plan_fit

    contexts = rng.uniform(0, 300, (10, 2))
    default = plan_fit(ConstantKernel(1.0) * RBF(np.ones(2)), 1e-4, contexts, 50.0, True)
    spread = contexts.std(axis=0)
    np.testing.assert_allclose(np.exp(default.bounds[1:3]), np.column_stack(
        [1e-2 * spread, 1e2 * spread]))                       # length scales: the data's scale
    assert default.log_prior is not None and len(default.starts) == 1
    value, gradient = default.log_prior(np.log([50.0, *spread, 5.0]))
    assert value == 0.0 and np.all(gradient == 0.0)           # centred on the spread
    chosen = plan_fit(ConstantKernel(1.0, (1e-3, 1e3)) * RBF(1.0, (1e-3, 1e3)), 1e-4, contexts,
                      50.0, True)
    assert chosen.bounds is None and chosen.log_prior is None and chosen.starts == []


@pytest.mark.parametrize("weight_covariance", ["learned", "isotropic"])
def test_a_refit_plans_like_a_first_fit_from_the_previous_values(rng, weight_covariance):
    """A fit after items were added keeps the data-relative bounds, the data-scaled start and
    the length scales' hyperprior of a first fit (the bounds the library chose are not taken
    for a user's): it finds what a first fit from the previous fit's values finds."""
    settings = {"n_basis": 6, "n_steps": 40, "weight_covariance": weight_covariance}
    contexts = rng.uniform(-1, 1, (12, 2))
    items = [(c, varied(c, rng)) for c in contexts]
    skill = Skill(**settings, kernel=ConstantKernel(1.0) * RBF(np.ones(2)), noise=1e-2)
    for c, path in items[:8]:
        skill.add_demonstration(c, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        skill.fit_hyperparameters()
        fresh = Skill(**settings, kernel=ConstantKernel(skill.kernel_.k1.constant_value)
                      * RBF(skill.kernel_.k2.length_scale), noise=skill.noise_)
        for c, path in items[8:]:
            skill.add_demonstration(c, path)
        for c, path in items:
            fresh.add_demonstration(c, path)
        skill.fit_hyperparameters()
        fresh.fit_hyperparameters()
    np.testing.assert_allclose(skill.kernel_.theta, fresh.kernel_.theta, rtol=1e-6, atol=1e-9)
    assert skill.noise_ == pytest.approx(fresh.noise_, rel=1e-6)
    bounds = skill.kernel_.k2.hyperparameter_length_scale.bounds     # the spread of all 12
    spread = contexts.std(axis=0)
    np.testing.assert_allclose(bounds, np.column_stack([1e-2 * spread, 1e2 * spread]))


@pytest.mark.parametrize("settings", [{}, {"weight_covariance": "isotropic", "noise": 1e-2},
                                      {"normalize": True}])
def test_predict_mean_and_candidate_means_pass_through_their_contexts(rng, settings):
    """With context_phase, the batch means (Skill.predict_mean, the session's candidate means)
    equal predict(c).mean for every context: one via-point gain serves every context."""
    from teachable.teaching import TeachingSession

    skill, _ = learned_skill(rng, context_phase=1.0, **settings)
    goals = rng.uniform(-1.5, 1.5, (7, 2))
    batch = skill.predict_mean(goals)
    single = np.array([skill.predict(g).mean for g in goals])
    np.testing.assert_allclose(batch, single, atol=1e-9)
    np.testing.assert_allclose(batch[:, -1], goals, atol=1e-9)
    session = TeachingSession(skill, goals, unc_max=1.0)
    np.testing.assert_allclose(session.predicted_means(), single, atol=1e-8)
    plain = Skill(**{k: getattr(skill, k) for k in ("n_basis", "n_steps")})
    assert plain.through_contexts(goals, np.ones((7, 6, 2))).tolist() == \
        np.ones((7, 6, 2)).tolist()                       # no context_phase: unchanged

