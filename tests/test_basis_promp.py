import numpy as np
import pytest

from teachable import Skill, promp
from teachable.basis import gaussian_basis, phase
from teachable.promp import (
    MIN_SCORE_BLOCK,
    ProMPEncoder,
    distinct_levels,
    mean_step_std,
    resample,
    trajectory_from_weights,
    weights_from_trajectory,
)


def test_basis_rows_sum_to_one_and_peak_at_centres():
    phi = gaussian_basis(phase(101), 5)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, atol=1e-14)
    assert phi.shape == (101, 5)
    # normalisation shifts interior peaks slightly; each stays within 2 % of its centre i / 4
    assert np.all(np.abs(np.argmax(phi, axis=0) - [0, 25, 50, 75, 100]) <= 2)


def test_basis_narrow_width_does_not_underflow():
    phi = gaussian_basis(phase(50), 20, width=1e-6)
    assert np.all(np.isfinite(phi))
    np.testing.assert_allclose(phi.sum(axis=1), 1.0)


def test_ridge_weights_match_closed_form(rng):
    enc = ProMPEncoder(n_basis=7, n_steps=40, ridge=1e-3)
    tau = rng.normal(size=(40, 3))
    phi = enc.basis
    expected = np.linalg.solve(phi.T @ phi + 1e-3 * np.eye(7), phi.T @ tau)
    np.testing.assert_allclose(weights_from_trajectory(tau, phi, 1e-3), expected, rtol=1e-10)


@pytest.mark.parametrize("n_dims", [1, 2, 3, 7])
def test_round_trip_smooth_trajectory(n_dims):
    enc = ProMPEncoder(n_basis=20, n_steps=50, ridge=1e-8)
    s = enc.phase
    tau = np.column_stack([np.sin(2 * s + d) + s**2 * d for d in range(n_dims)])
    decoded = enc.decode(enc.encode(tau))
    # 20 smooth bases reproduce a smooth stroke to well below 1 % of its range
    assert np.max(np.abs(decoded - tau)) < 5e-3 * np.ptp(tau)


def test_different_lengths_and_time_stamps_give_the_same_weights():
    enc = ProMPEncoder(n_basis=10, n_steps=50, ridge=1e-6)
    long = np.linspace(0, 1, 1000)
    short = np.linspace(0, 1, 80)
    f = lambda s: np.column_stack([np.sin(3 * s), s**2])  # noqa: E731
    w_long = enc.encode(f(long))
    w_short = enc.encode(f(short))
    # time stamps in seconds, non-uniform, with an offset
    t = 3.0 + 2.0 * np.sort(np.random.default_rng(0).uniform(0, 1, 300))
    t[0], t[-1] = 3.0, 5.0
    w_times = enc.encode(f((t - 3.0) / 2.0), times=t)
    np.testing.assert_allclose(w_long, w_short, atol=2e-3)
    np.testing.assert_allclose(w_long, w_times, atol=2e-3)


def test_resample_does_not_touch_input_and_checks_times():
    tau = np.arange(20.0).reshape(10, 2)
    before = tau.copy()
    out = resample(tau, 5)
    out[:] = -1
    np.testing.assert_array_equal(tau, before)
    with pytest.raises(ValueError, match="strictly increasing"):
        resample(tau, 5, times=np.zeros(10))
    with pytest.raises(ValueError, match=r"Expected times with shape \(10,\)"):
        resample(tau, 5, times=np.arange(3.0))


def test_decode_checks_shapes():
    enc = ProMPEncoder(n_basis=5, n_steps=10)
    expected = r"Expected weights with shape \(5, n_dims\), got \(4, 2\)"
    with pytest.raises(ValueError, match=expected):
        trajectory_from_weights(np.zeros((4, 2)), enc.basis)
    with pytest.raises(ValueError, match="finite"):
        enc.encode(np.array([[0.0, np.nan], [1.0, 1.0]]))


def direct_uncertainty(weight_variance, encoder, promp_noise, n_dims):
    """Thesis §3.1.1 written out: mean over t of sqrt(sum_d (sigma_ProMP^2 + s^2 |phi_t|^2))."""
    per_step = promp_noise + weight_variance[:, None] * encoder.basis_sq_norms[None, :]
    return np.sqrt(n_dims * per_step).mean(axis=1)


@pytest.mark.parametrize("n_basis, n_steps, promp_noise, n_dims",
                         [(20, 50, 1e-4, 3), (5, 101, 2e-3, 2), (1, 2, 0.0, 1), (8, 33, 0.5, 7)])
def test_mean_step_std_equals_the_direct_formula(rng, monkeypatch, n_basis, n_steps,
                                                 promp_noise, n_dims):
    enc = ProMPEncoder(n_basis=n_basis, n_steps=n_steps)
    levels, counts = enc.basis_sq_norm_levels
    monkeypatch.setattr(promp, "SCORE_BUFFER", 1)       # blocks of MIN_SCORE_BLOCK
    # more than one block, zeros, tiny and large variances
    s2 = np.concatenate([[0.0, 1e-300, 1e-12], rng.uniform(0, 3, MIN_SCORE_BLOCK + 17),
                         10.0 ** rng.uniform(-12, 2, 50)])
    fast = mean_step_std(s2, levels, counts / n_steps, promp_noise, n_dims)
    direct = direct_uncertainty(s2, enc, promp_noise, n_dims)
    np.testing.assert_allclose(fast, direct, rtol=1e-13, atol=1e-300)
    # a context's score does not depend on the others scored with it
    np.testing.assert_allclose(mean_step_std(s2[5:6], levels, counts / n_steps, promp_noise,
                                             n_dims), fast[5:6], rtol=1e-15)


def test_mean_step_std_with_a_zero_level():
    levels, weights = np.array([0.0, 0.25, 1.0]), np.array([0.2, 0.5, 0.3])
    s2 = np.array([0.0, 0.5, 2.0])
    expected = (weights[None, :] * np.sqrt(2 * (0.1 + s2[:, None] * levels[None, :]))).sum(1)
    np.testing.assert_allclose(mean_step_std(s2, levels, weights, 0.1, 2), expected, rtol=1e-14)


def test_encode_on_phase_equals_the_ridge_regression(rng):
    enc = ProMPEncoder(n_basis=9, n_steps=30, ridge=1e-2)
    tau = rng.normal(size=(30, 4))
    np.testing.assert_array_equal(enc.encode_on_phase(tau),
                                  weights_from_trajectory(tau, enc.basis, 1e-2))
    np.testing.assert_array_equal(enc.encode(tau), enc.encode_on_phase(tau))
    with pytest.raises(ValueError, match=r"on_phase with shape \(30, n_dims\), got \(29, 4\)"):
        enc.encode_on_phase(tau[:29])


def test_distinct_levels_group_steps_as_unique_and_bincount_do():
    rng = np.random.default_rng(3)
    for totals in (rng.uniform(0, 1, 50), np.repeat(rng.uniform(0, 1, 10), 5)[rng.permutation(50)],
                   np.array([0.3]), np.array([1e-13, 0.0, 2e-13, 0.5, 0.5 + 1e-14, 0.25])):
        _, group, counts = np.unique(np.round(totals, 12), return_inverse=True,
                                     return_counts=True)
        levels, level_counts = distinct_levels(totals)
        np.testing.assert_array_equal(level_counts, counts)
        np.testing.assert_allclose(levels, np.bincount(group, weights=totals) / counts,
                                   rtol=1e-15, atol=1e-300)
        assert level_counts.sum() == totals.size


@pytest.mark.parametrize("settings, message", [
    (dict(n_basis=20, n_steps=10, ridge=0.0),
     r"Expected ridge large enough that Phi\^T Phi \+ ridge I is positive definite \(n_basis 20 "
     r"is not well determined by n_steps 10 phase samples\), got ridge 0.0"),
    (dict(n_basis=60, n_steps=50, ridge=0.0), r"n_basis 60 .* n_steps 50 .*got ridge 0.0"),
])
def test_a_singular_ridge_system_is_a_value_error_naming_ridge(settings, message):
    with pytest.raises(ValueError, match=message):
        ProMPEncoder(**settings)
    with pytest.raises(ValueError, match=message):
        Skill(**settings)
    with pytest.raises(ValueError, match=message):
        Skill.from_config({**Skill().get_config(), **settings})
    basis = ProMPEncoder(n_basis=settings["n_basis"], n_steps=settings["n_steps"]).basis
    with pytest.raises(ValueError, match=message):
        weights_from_trajectory(np.ones((settings["n_steps"], 1)), basis, 0.0)


def test_a_ridge_makes_the_underdetermined_system_solvable():
    encoder = ProMPEncoder(n_basis=20, n_steps=10, ridge=1e-4)
    assert np.all(np.isfinite(encoder.encode(np.ones((10, 2)))))


@pytest.mark.parametrize("settings, message", [
    (dict(n_basis=10**7), r"Expected n_basis in \[1, 1000\], got 10000000"),
    (dict(n_steps=10**9), r"Expected n_steps in \[2, 100000\], got 1000000000"),
    (dict(n_basis=1000, n_steps=100_000),
     r"Expected n_basis \* n_steps <= 16777216 \(the basis matrix's entries\), got 1000 \* "
     r"100000"),
])
def test_sizes_beyond_the_file_bounds_are_refused_before_allocating(settings, message):
    with pytest.raises(ValueError, match=message):
        ProMPEncoder(**settings)
    with pytest.raises(ValueError, match=message):
        Skill(**settings)
