"""The shared-kernel GP against scikit-learn's GaussianProcessRegressor (the oracle)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

from teachable.gp.kernels import kernel_from_dict, kernel_to_dict
from teachable.gp.regressor import SharedKernelGP

KERNELS = [
    ConstantKernel(1.3) * RBF(0.7),
    ConstantKernel(0.5) * RBF([0.4, 1.5]),               # ARD length scales
    Matern(length_scale=0.8, nu=1.5),
    ConstantKernel(2.0) * RBF(1.0) + ConstantKernel(0.1) * Matern(0.3, nu=2.5),
]


def oracle(kernel, noise, X, Y, Xs):
    """scikit-learn's GP with the same kernel (teachable's own kernels as their namesakes)."""
    kernel = kernel.to_sklearn() if hasattr(kernel, "to_sklearn") else kernel
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=noise, optimizer=None).fit(X, Y)
    mean, std = gpr.predict(Xs, return_std=True)
    return mean, std[:, 0] ** 2, gpr


@pytest.mark.parametrize("kernel", KERNELS, ids=str)
def test_matches_sklearn(kernel, rng):
    X = rng.uniform(-1, 1, (12, 2))
    Y = rng.normal(size=(12, 9))
    Xs = rng.uniform(-2, 2, (30, 2))
    gp = SharedKernelGP(kernel, noise=1e-3).fit(X, Y)
    mean, var = gp.predict(Xs)
    ref_mean, ref_var, gpr = oracle(kernel, 1e-3, X, Y, Xs)
    np.testing.assert_allclose(mean, ref_mean, atol=1e-8)
    np.testing.assert_allclose(var, ref_var, atol=1e-8)
    # full covariance of one output, and its diagonal equals the variance
    _, ref_cov = gpr.predict(Xs[:5], return_cov=True)
    cov = gp.posterior_covariance(Xs[:5], Xs[:5])
    np.testing.assert_allclose(cov, ref_cov[..., 0], atol=1e-8)
    np.testing.assert_allclose(np.diag(cov), var[:5], atol=1e-10)


def test_multi_output_equals_single_outputs(rng):
    X = rng.uniform(-1, 1, (8, 1))
    Y = rng.normal(size=(8, 4))
    Xs = np.linspace(-2, 2, 11)[:, None]
    mean, var = SharedKernelGP(noise=1e-2).fit(X, Y).predict(Xs)
    for j in range(4):
        m_j, v_j = SharedKernelGP(noise=1e-2).fit(X, Y[:, [j]]).predict(Xs)
        np.testing.assert_allclose(mean[:, j], m_j[:, 0], atol=1e-12)
        np.testing.assert_allclose(var, v_j, atol=1e-12)


def test_data_mean_prior_matches_sklearn_on_centred_data(rng):
    X = rng.uniform(-1, 1, (7, 2))
    Y = rng.normal(3.0, 1.0, size=(7, 5))
    Xs = rng.uniform(-4, 4, (10, 2))
    gp = SharedKernelGP(noise=1e-3, prior_mean="mean").fit(X, Y)
    mean, var = gp.predict(Xs)
    ref_mean, ref_var, _ = oracle(gp.kernel, 1e-3, X, Y - Y.mean(0), Xs)
    np.testing.assert_allclose(mean, ref_mean + Y.mean(0), atol=1e-8)
    np.testing.assert_allclose(var, ref_var, atol=1e-8)
    far, _ = gp.predict(np.array([[100.0, 100.0]]))
    np.testing.assert_allclose(far[0], Y.mean(0), atol=1e-10)


def test_interpolates_training_points_with_small_noise(rng):
    X = np.linspace(-1, 1, 6)[:, None]   # well separated: K is well conditioned for l = 0.3
    Y = rng.normal(size=(6, 2))
    mean, var = SharedKernelGP(ConstantKernel(1.0) * RBF(0.3), noise=1e-10).fit(X, Y).predict(X)
    np.testing.assert_allclose(mean, Y, atol=1e-6)
    assert np.all(var < 1e-8)


def test_empty_model_predicts_the_prior():
    gp = SharedKernelGP(ConstantKernel(2.0) * RBF(1.0))
    mean, var = gp.predict(np.zeros((3, 2)), n_outputs=4)
    np.testing.assert_array_equal(mean, np.zeros((3, 4)))
    np.testing.assert_allclose(var, 2.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31),
       ops=st.lists(st.sampled_from(["add", "remove", "remove_last", "replace_y", "replace_xy"]),
                    min_size=1, max_size=15),
       prior=st.sampled_from(["zero", "mean"]))
def test_incremental_equals_batch(seed, ops, prior):
    rng = np.random.default_rng(seed)
    gp = SharedKernelGP(ConstantKernel(1.0) * RBF(0.5), noise=1e-4, prior_mean=prior)
    X = np.zeros((0, 2))
    Y = np.zeros((0, 6))
    for op in ops:
        if op == "add" or len(X) == 0:
            x, y = rng.uniform(-1, 1, 2), rng.normal(size=6)
            gp.add(x, y)
            X, Y = np.vstack([X, x]), np.vstack([Y, y])
        elif op in ("remove", "remove_last"):
            # The last point has its own O(m P) path (the factor's other rows stay as they are).
            i = len(X) - 1 if op == "remove_last" else int(rng.integers(len(X)))
            gp.remove(i)
            X, Y = np.delete(X, i, 0), np.delete(Y, i, 0)
        else:
            i = int(rng.integers(len(X)))
            x = rng.uniform(-1, 1, 2) if op == "replace_xy" else None
            y = rng.normal(size=6)
            gp.replace(i, x, y)
            X, Y = X.copy(), Y.copy()
            if x is not None:
                X[i] = x
            Y[i] = y
    Xs = rng.uniform(-1.5, 1.5, (20, 2))
    if len(X) == 0:
        assert gp.n_samples == 0
        return
    batch = SharedKernelGP(ConstantKernel(1.0) * RBF(0.5), noise=1e-4, prior_mean=prior).fit(X, Y)
    m1, v1 = gp.predict(Xs)
    m2, v2 = batch.predict(Xs)
    np.testing.assert_allclose(m1, m2, atol=1e-10)
    np.testing.assert_allclose(v1, v2, atol=1e-10)


def test_log_marginal_likelihood_matches_sklearn_and_gradient(rng):
    kernel = ConstantKernel(1.5) * RBF([0.6, 1.2])
    X = rng.uniform(-1, 1, (10, 2))
    Y = rng.normal(size=(10, 3))
    gp = SharedKernelGP(kernel, noise=0.05).fit(X, Y)
    gpr = GaussianProcessRegressor(kernel, alpha=0.05, optimizer=None).fit(X, Y)
    assert np.isclose(gp.log_marginal_likelihood(), gpr.log_marginal_likelihood_value_,
                      rtol=1e-10)
    theta = np.append(kernel.theta, np.log(0.05))
    value, grad = gp.log_marginal_likelihood(theta, eval_gradient=True, fit_noise=True)
    eps = 1e-6
    numeric = [(gp.log_marginal_likelihood(theta + eps * e, fit_noise=True)
                - gp.log_marginal_likelihood(theta - eps * e, fit_noise=True)) / (2 * eps)
               for e in np.eye(len(theta))]
    # central differences: error O(eps^2) plus round-off O(1e-16 / eps) relative
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-6)


def test_fit_hyperparameters_increases_likelihood_and_agrees_with_sklearn(rng):
    X = rng.uniform(-2, 2, (25, 1))
    Y = np.column_stack([np.sin(2 * X[:, 0]), np.cos(2 * X[:, 0])])
    Y += 0.05 * rng.normal(size=(25, 2))
    gp = SharedKernelGP(ConstantKernel(1.0) * RBF(5.0), noise=1.0).fit(X, Y)
    before = gp.log_marginal_likelihood()
    given = kernel_to_dict(gp.kernel)
    after = gp.fit_hyperparameters(fit_noise=True, n_restarts=2, random_state=0)
    after = after.log_marginal_likelihood
    assert after > before + 10
    assert after == pytest.approx(gp.log_marginal_likelihood())
    assert kernel_to_dict(gp.kernel) == given and gp.noise == 1.0   # what the user passed
    assert kernel_to_dict(gp.kernel_) != given and gp.noise_ < 0.1   # what was fitted
    # scikit-learn maximising the same objective (noise as a WhiteKernel) reaches the same value
    ref = GaussianProcessRegressor(ConstantKernel(1.0) * RBF(5.0) + WhiteKernel(1.0), alpha=0.0,
                                   n_restarts_optimizer=2, random_state=0).fit(X, Y)
    assert after == pytest.approx(ref.log_marginal_likelihood_value_, abs=1e-3)


def test_kernel_serialisation_round_trip():
    for kernel in KERNELS:
        rebuilt = kernel_from_dict(kernel_to_dict(kernel))
        X = np.random.default_rng(1).normal(size=(5, 2))
        np.testing.assert_allclose(rebuilt(X), kernel(X))
    with pytest.raises(ValueError, match="kernel class"):
        kernel_from_dict({"kernel": "os.system", "params": {}})


def test_training_arrays_are_read_only_and_never_change_under_later_edits(rng):
    gp = SharedKernelGP(noise=1e-3).fit(rng.uniform(size=(3, 2)), rng.normal(size=(3, 4)))
    X_before, Y_before = gp.X_, gp.Y_
    copies = X_before.copy(), Y_before.copy()
    with pytest.raises(ValueError, match="read-only"):
        X_before[0, 0] = 5.0
    for _ in range(40):                       # appends grow the buffers in place and by copying
        gp.add(rng.uniform(size=2), rng.normal(size=4))
    gp.remove(gp.n_samples - 1)
    gp.replace(0, rng.uniform(size=2), rng.normal(size=4))
    np.testing.assert_array_equal(X_before, copies[0])
    np.testing.assert_array_equal(Y_before, copies[1])
    assert gp.X_.shape == (42, 2) and gp.Y_.shape == (42, 4)
