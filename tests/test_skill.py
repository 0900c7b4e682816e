import json

import numpy as np
import pytest
from conftest import smooth_trajectory
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, DotProduct

from teachable import NotPositiveDefiniteError, Skill


def taught_skill(rng, n=6, **kwargs):
    skill = Skill(n_basis=5, n_steps=50, ridge=1e-4, **kwargs)
    contexts = rng.uniform(-1, 1, (n, 2))
    for c in contexts:
        skill.add_demonstration(c, smooth_trajectory(c, n_samples=int(rng.integers(30, 90))))
    return skill, contexts


def test_prediction_matches_sklearn_and_naive_trajectory_covariance(rng):
    kernel = ConstantKernel(0.8) * RBF(0.6)
    skill, contexts = taught_skill(rng, kernel=kernel, noise=1e-3, promp_noise=2e-3)
    W = np.array([d.weights.ravel() for d in skill.demonstrations])
    gpr = GaussianProcessRegressor(kernel, alpha=1e-3, optimizer=None).fit(contexts, W)
    for c in rng.uniform(-1.5, 1.5, (5, 2)):
        p = skill.predict(c)
        mean_w, std_w = gpr.predict(c[None], return_std=True)
        np.testing.assert_allclose(p.weight_mean.ravel(), mean_w[0], atol=1e-8)
        assert p.weight_variance == pytest.approx(std_w[0, 0] ** 2, abs=1e-8)
        # thesis §3.1: Sigma_tau = sigma_ProMP^2 I + Phi Sigma_w Phi^T, built naively per dim
        phi = skill.encoder.basis
        sigma_w = np.diag(std_w[0].reshape(5, 2)[:, 0] ** 2)
        naive = 2e-3 * np.eye(50) + phi @ sigma_w @ phi.T
        np.testing.assert_allclose(p.covariance, naive, atol=1e-8)
        np.testing.assert_allclose(p.variance, np.repeat(np.diag(naive)[:, None], 2, 1),
                                   atol=1e-8)
        np.testing.assert_allclose(p.mean, phi @ mean_w[0].reshape(5, 2), atol=1e-8)
        naive_unc = np.mean(np.sqrt(np.sum(p.variance, axis=1)))
        assert p.uncertainty == pytest.approx(naive_unc, rel=1e-12)


def test_batch_uncertainty_equals_single_predictions(rng):
    skill, _ = taught_skill(rng)
    X = rng.uniform(-2, 2, (40, 2))
    batch = skill.uncertainty(X)
    single = [skill.predict(x).uncertainty for x in X]
    np.testing.assert_allclose(batch, single, rtol=1e-12)
    means = skill.predict_mean(X[:3])
    np.testing.assert_allclose(means[1], skill.predict(X[1]).mean, atol=1e-12)


def test_uncertainty_low_at_demonstrations_and_prior_far_away(rng):
    skill, contexts = taught_skill(rng)
    at_demo = skill.uncertainty(contexts)
    far = skill.uncertainty(np.array([[50.0, 50.0], [-40.0, 10.0]]))
    prior = Skill(n_basis=5, n_steps=50, n_dims=2).uncertainty(np.zeros((1, 2)))
    assert np.all(at_demo < 0.05)
    np.testing.assert_allclose(far, prior[0], rtol=1e-9)
    # and it rises monotonically along a ray leaving the data
    ray = np.outer(np.linspace(1.5, 3.0, 10), [1.0, 1.0])
    assert np.all(np.diff(skill.uncertainty(ray)) > 0)


def test_empty_skill_predicts_prior():
    skill = Skill(n_basis=4, n_steps=20, n_dims=3)
    p = skill.predict([0.0, 1.0])
    assert p.mean.shape == (20, 3)
    np.testing.assert_array_equal(p.mean, 0.0)
    assert p.weight_variance == pytest.approx(1.0)


def test_replace_and_remove_equal_fresh_skill(rng):
    skill, contexts = taught_skill(rng)
    new_traj = smooth_trajectory([0.3, -0.2], 45) + 0.1
    skill.replace_demonstration(2, new_traj)
    skill.replace_demonstration(4, new_traj, context=[0.9, 0.9])
    removed = skill.remove_demonstration(0)
    assert removed.context.shape == (2,)
    fresh = Skill(n_basis=5, n_steps=50, ridge=1e-4)
    for d in skill.demonstrations:
        fresh.add_demonstration(d.context, d.trajectory)
    X = rng.uniform(-1, 1, (10, 2))
    np.testing.assert_allclose(skill.predict_mean(X), fresh.predict_mean(X), atol=1e-10)
    np.testing.assert_allclose(skill.uncertainty(X), fresh.uncertainty(X), atol=1e-10)


def test_sample_statistics(rng):
    skill, _ = taught_skill(rng, n=3)
    p = skill.predict([2.0, 0.0])
    samples = skill.sample([2.0, 0.0], n_samples=4000, random_state=0)
    assert samples.shape == (4000, 50, 2)
    # 4000 samples: standard error of the mean ~ std / 63, of the variance ~ var * 0.022
    np.testing.assert_allclose(samples.mean(0), p.mean, atol=5 * p.std.max() / 63)
    np.testing.assert_allclose(samples.var(0), p.variance, rtol=0.1)
    np.testing.assert_array_equal(skill.sample([2.0, 0.0], 2, random_state=7),
                                  skill.sample([2.0, 0.0], 2, random_state=7))


def test_save_load_round_trip(tmp_path, rng):
    skill, _ = taught_skill(rng, kernel=ConstantKernel(0.7) * RBF([0.5, 0.9]), prior_mean="mean")
    skill.fit_hyperparameters()
    path = tmp_path / "skill.npz"
    skill.save(path)
    loaded = Skill.load(path)
    X = rng.uniform(-2, 2, (15, 2))
    np.testing.assert_allclose(loaded.predict_mean(X), skill.predict_mean(X), atol=1e-12)
    np.testing.assert_allclose(loaded.uncertainty(X), skill.uncertainty(X), atol=1e-12)
    assert loaded.get_config() == skill.get_config()
    (tmp_path / "junk.npz").write_bytes(b"not a skill")
    with pytest.raises(ValueError, match="Expected a skill file"):
        Skill.load(tmp_path / "junk.npz")


def test_load_says_what_is_wrong_with_the_path_and_names_it(tmp_path, rng):
    with pytest.raises(FileNotFoundError, match="no file exists.*missing.npz"):
        Skill.load(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="got .* which is a folder"):
        Skill.load(tmp_path)
    with pytest.raises(TypeError, match="Expected path to be a str or an os.PathLike"):
        Skill.load(None)
    skill, _ = taught_skill(rng)
    skill.save(tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as data:
        arrays = {key: data[key] for key in data.files}
    config = json.loads(str(arrays["config"]))
    for name, change, message in (
            ("bad.npz", {"context_phase": "abc"}, "settings the skill refuses: .*context_phase"),
            ("old.npz", {"format_version": None}, "format version 1 in .*old.npz, got none")):
        edited = {key: value for key, value in {**config, **change}.items() if value is not None}
        np.savez(tmp_path / name, **{**arrays, "config": np.array(json.dumps(edited))})
        with pytest.raises(ValueError, match=message) as caught:
            Skill.load(tmp_path / name)
        assert str(tmp_path / name) in str(caught.value)


def test_never_writes_into_caller_arrays(rng):
    skill = Skill()
    context = np.array([0.2, 0.4])
    traj = smooth_trajectory(context, 50)
    c0, t0 = context.copy(), traj.copy()
    skill.add_demonstration(context, traj)
    skill.predict(context).mean[:] = 99.0
    np.testing.assert_array_equal(context, c0)
    np.testing.assert_array_equal(traj, t0)
    traj[:] = 5.0   # changing the caller's array afterwards does not change the skill
    assert not np.allclose(skill.demonstrations[0].trajectory, 5.0)
    with pytest.raises(ValueError):
        skill.demonstrations[0].trajectory[0, 0] = 1.0  # read-only


@pytest.mark.parametrize("context, trajectory, message", [
    ([0.0, np.nan], np.zeros((5, 2)), "Expected context with finite values"),
    ([0.0, 0.0, 0.0], np.zeros((5, 2)), r"Expected context with shape \(2,\)"),
    ([0.0, 0.0], np.zeros((5, 3)), r"Expected trajectory with shape \(n_steps, 2\), got \(5, 3\)"),
    ([0.0, 0.0], np.zeros((1, 2)), "at least 2 steps"),
    ([0.0, 0.0], np.zeros((5, 2, 1)), r"Expected trajectory with shape \(n_steps, n_dims\)"),
    ([0.0, 0.0], [[0.0, np.inf]] * 4, "Expected trajectory with finite values"),
    ("abc", np.zeros((5, 2)), "Expected context to be an array of numbers"),
])
def test_bad_input_is_rejected_and_loses_nothing(context, trajectory, message):
    skill = Skill()
    skill.add_demonstration([0.5, 0.5], np.ones((10, 2)))
    with pytest.raises(ValueError, match=message):
        skill.add_demonstration(context, trajectory)
    assert skill.n_demonstrations == 1


def test_bad_parameters():
    with pytest.raises(ValueError, match="Expected n_basis >= 1, got 0"):
        Skill(n_basis=0)
    with pytest.raises(ValueError, match="Expected noise >= 0"):
        Skill(noise=-1.0)
    with pytest.raises(ValueError, match="Expected kernel to be a teachable.gp.numpy_kern"):
        Skill(kernel="rbf")
    with pytest.raises(ValueError, match="prior_mean"):
        Skill(prior_mean="median")
    with pytest.raises(IndexError, match=r"Expected index in \[0, 0\)"):
        Skill().replace_demonstration(0, np.zeros((3, 2)))


@pytest.mark.parametrize("kernel, message", [
    (lambda k: k.ConstantKernel(0.0) * k.RBF(1.0),
     r"Expected kernel with ConstantKernel.constant_value finite and > 0 \(kernel parameter "
     r"k1__constant_value\), got 0.0"),
    (lambda k: k.ConstantKernel(-1.0) * k.RBF(1.0), r"constant_value finite and > 0.*got -1.0"),
    (lambda k: k.RBF(0.0), r"Expected kernel with RBF.length_scale finite and > 0, got 0.0"),
    (lambda k: k.RBF(-1.0), r"RBF.length_scale finite and > 0, got -1.0"),
    (lambda k: k.RBF(float("nan")), r"RBF.length_scale finite and > 0, got nan"),
    (lambda k: k.ConstantKernel() * k.RBF([1.0, 0.0]), r"RBF.length_scale .*got \[1.0, 0.0\]"),
    (lambda k: k.RBF("1"), r"RBF.length_scale finite and > 0, got '1'"),
    (lambda k: k.RBF(1.0) + k.WhiteKernel(-1e-3), r"WhiteKernel.noise_level finite and >= 0"),
])
@pytest.mark.parametrize("library", ["teachable", "sklearn"])
def test_kernels_with_bad_values_are_refused_when_the_skill_is_built(kernel, message, library):
    from sklearn.gaussian_process import kernels as sklearn_kernels

    from teachable.gp import numpy_kernels

    module = numpy_kernels if library == "teachable" else sklearn_kernels
    with pytest.raises(ValueError, match=message):
        Skill(kernel=kernel(module))


def test_kernels_with_valid_values_are_accepted():
    from teachable.gp.numpy_kernels import RBF, ConstantKernel, WhiteKernel

    skill = Skill(kernel=ConstantKernel(1e-3) * RBF([0.5, 2.0]) + WhiteKernel(0.0))
    skill.add_demonstration([0.0, 0.0], np.ones((5, 2)))
    assert np.isfinite(skill.uncertainty([[1.0, 1.0]])).all()


def test_set_fitted_refuses_a_bad_kernel_and_keeps_the_skill(rng):
    from teachable.gp.numpy_kernels import RBF, ConstantKernel

    skill, _ = taught_skill(rng)
    before = skill.predict([0.2, 0.1])
    with pytest.raises(ValueError, match="constant_value finite and > 0"):
        skill.set_fitted(ConstantKernel(0.0) * RBF(1.0), 1e-4)
    assert not skill.fitted_
    np.testing.assert_array_equal(skill.predict([0.2, 0.1]).variance, before.variance)


@pytest.mark.parametrize("arguments, message", [
    (dict(promp_noise=np.array([-1.0, -1.0])), r"Expected promp_noise >= 0, got \[-1.0, -1.0\]"),
    (dict(promp_noise=np.array([1e-4] * 3)),
     r"Expected promp_noise with shape \(2,\) \(one per dimension\), got \(3,\)"),
    (dict(promp_noise=np.array([[1e-4, 1e-4]])), r"Expected promp_noise with shape \(2,\)"),
    (dict(promp_noise=[np.nan, 1e-4]), "Expected promp_noise with finite values"),
    (dict(promp_noise="x"), "Expected promp_noise to be an array of numbers, got str 'x'"),
    (dict(noise=-1.0), r"Expected noise >= 0, got -1.0"),
    (dict(noise=float("nan")), r"Expected noise to be finite, got nan"),
    (dict(pseudo_count=0.0), r"Expected pseudo_count > 0, got 0.0"),
    (dict(band_scale=float("inf")), r"Expected band_scale to be finite, got inf"),
    (dict(band_scale="1"), r"Expected band_scale to be a real number, got str '1'"),
    (dict(untrusted="the contexts do not vary"),
     r"Expected untrusted to be a sequence of strings, got str 'the contexts"),
    (dict(untrusted=[1]), r"Expected untrusted to be a sequence of strings, got list \[1\]"),
    (dict(untrusted=5), r"Expected untrusted to be a sequence of strings, got int 5"),
])
def test_set_fitted_refuses_bad_arguments_and_keeps_the_skill(rng, arguments, message):
    from teachable.gp.numpy_kernels import RBF, ConstantKernel

    skill, _ = taught_skill(rng)
    before = skill.predict([0.2, 0.1])
    settings = {"kernel": ConstantKernel(2.0) * RBF(0.5), "noise": 1e-3, **arguments}
    with pytest.raises(ValueError, match=message):
        skill.set_fitted(**settings)
    assert not skill.fitted_ and skill.fitted_promp_noise_ is None
    assert skill.untrusted_fit_ == () and skill.band_scale_ == 1.0
    assert skill.noise_ == 1e-4 and skill.pseudo_count_ == skill.pseudo_count
    np.testing.assert_array_equal(skill.predict([0.2, 0.1]).variance, before.variance)


def test_set_fitted_accepts_valid_arguments(rng):
    from teachable.gp.numpy_kernels import RBF, ConstantKernel

    skill, _ = taught_skill(rng)
    skill.set_fitted(ConstantKernel(2.0) * RBF(0.5), 1e-3, [1e-4, 0.0], 3.0, ("why",), 1.5)
    np.testing.assert_array_equal(skill.promp_noise_, [1e-4, 0.0])
    assert skill.untrusted_fit_ == ("why",) and skill.band_scale_ == 1.5
    assert skill.pseudo_count_ == 3.0 and skill.noise_ == 1e-3 and skill.fitted_


def test_duplicate_contexts_keep_factor_positive_definite(rng):
    skill = Skill()
    for _ in range(3):
        skill.add_demonstration([0.1, 0.1], smooth_trajectory([0.1, 0.1]) + rng.normal(0, 0.01))
    p = skill.predict([0.1, 0.1])
    assert np.all(np.isfinite(p.mean)) and p.uncertainty < 0.05


def test_singular_kernel_is_reraised_with_hint_and_skill_unchanged():
    skill = Skill(kernel=DotProduct(sigma_0=0.0), noise=0.0)
    skill.add_demonstration([1.0], np.ones((5, 2)))
    with pytest.raises(NotPositiveDefiniteError, match="increase `noise`.*unchanged"):
        skill.add_demonstration([2.0], np.ones((5, 2)))  # rank-one kernel: singular
    assert skill.n_demonstrations == 1
    assert skill.predict([1.0]).mean.shape == (50, 2)


def test_fit_hyperparameters_on_empty_skill_says_what_to_call():
    with pytest.raises(ValueError, match="add_demonstration"):
        Skill().fit_hyperparameters()


def test_weight_posterior_is_the_predictions_weight_distribution(rng):
    skill, _ = taught_skill(rng)
    mean, variance = skill.weight_posterior([0.2, -0.3])
    p = skill.predict([0.2, -0.3])
    np.testing.assert_array_equal(mean, p.weight_mean)
    assert mean.shape == (5, 2) and variance == p.weight_variance
    np.testing.assert_allclose(skill.encoder.decode(mean), p.mean, atol=1e-12)


@pytest.mark.parametrize("tolerance, message", [
    ("x", "Expected tolerance to be a real number, got str 'x'"),
    (-1.0, r"Expected tolerance >= 0, got -1.0"),
    (float("nan"), "Expected tolerance to be finite, got nan"),
    (None, "Expected tolerance to be a real number, got None"),
])
def test_find_demonstration_refuses_a_bad_tolerance(rng, tolerance, message):
    skill, contexts = taught_skill(rng)
    with pytest.raises(ValueError, match=message):
        skill.find_demonstration(contexts[2], tolerance=tolerance)
    with pytest.raises(ValueError, match=message):
        Skill().find_demonstration([0.0, 0.0], tolerance=tolerance)
    assert skill.find_demonstration(contexts[2]) == 2
    assert skill.find_demonstration(contexts[2], tolerance=0) == 2


@pytest.mark.parametrize("context, message", [
    ("garbage", "Expected context to be an array of numbers, got str 'garbage'"),
    ([np.nan], "Expected context with finite values"),
    ([[0.0, 1.0]], r"Expected context with shape \(n_context_dims,\), got \(1, 2\)"),
])
def test_find_demonstration_checks_the_context_of_an_empty_skill(context, message):
    with pytest.raises(ValueError, match=message):
        Skill().find_demonstration(context)
    assert Skill().find_demonstration([0.0, 1.0]) is None


@pytest.mark.parametrize("value, message", [
    ([-1.0], r"Expected weight_variance >= 0, got 1 negative entries \(smallest -1\)"),
    (None, "Expected weight_variance to be an array of numbers, got None"),
    ([np.nan], "Expected weight_variance with finite values"),
    ([[1.0]], r"Expected weight_variance with shape \(K,\) \(or a number\), got \(1, 1\)"),
    ([], r"Expected weight_variance with shape \(K,\) \(or a number\), got \(0,\)"),
    ("x", "Expected weight_variance to be an array of numbers, got str 'x'"),
])
def test_uncertainty_from_weight_variance_refuses_bad_variances(rng, value, message):
    skill, _ = taught_skill(rng)
    with pytest.raises(ValueError, match=message):
        skill.uncertainty_from_weight_variance(value)


def test_uncertainty_from_weight_variance_takes_numbers_and_vectors(rng):
    skill, contexts = taught_skill(rng)
    s2 = skill.weight_variance(contexts[:3])
    np.testing.assert_array_equal(skill.uncertainty_from_weight_variance(s2),
                                  skill.uncertainty(contexts[:3]))
    one = float(skill.weight_variance(contexts[1:2])[0])
    np.testing.assert_array_equal(skill.uncertainty_from_weight_variance(one),
                                  skill.uncertainty(contexts[1:2]))


@pytest.mark.parametrize("normalize", [False, True])
def test_add_demonstration_refuses_candidates_that_are_not_a_set(rng, normalize):
    skill, _ = taught_skill(rng, normalize=normalize)
    before = skill.predict([0.2, 0.1]).mean
    with pytest.raises(ValueError, match="Expected candidates to be a CandidateSet, got object"):
        skill.add_demonstration([0.3, 0.3], smooth_trajectory([0.3, 0.3]), candidates=object())
    other = taught_skill(rng, normalize=normalize)[0].candidate_set([[0.3, 0.3]])
    with pytest.raises(ValueError, match="Expected candidates from this skill's candidate_set"):
        skill.add_demonstration([0.3, 0.3], smooth_trajectory([0.3, 0.3]), candidates=other)
    assert len(skill) == 6
    np.testing.assert_array_equal(skill.predict([0.2, 0.1]).mean, before)
    with pytest.raises(ValueError, match="Expected candidates to be a CandidateSet, got list"):
        Skill(normalize=normalize).add_demonstration([0.3, 0.3], np.ones((5, 2)),
                                                     candidates=[[0.3, 0.3]])
    own = skill.candidate_set([[0.3, 0.3]])
    assert skill.add_demonstration([0.3, 0.3], smooth_trajectory([0.3, 0.3]),
                                   candidates=own) == 6


@pytest.mark.parametrize("arguments, message", [
    (dict(fit_noise="no"), "Expected fit_noise to be True or False, got str 'no'"),
    (dict(fit_noise=1), "Expected fit_noise to be True or False, got int 1"),
    (dict(fit_promp_noise=None), "Expected fit_promp_noise to be True or False, got None"),
    (dict(n_restarts=1, random_state=-1), r"Expected random_state >= 0 \(a seed\), got -1"),
    (dict(n_restarts=1, random_state=True),
     "Expected random_state to be an int, a numpy Generator or None, got bool"),
])
@pytest.mark.parametrize("normalize", [False, True])
def test_fit_hyperparameters_refuses_bad_arguments_before_changing_anything(
        rng, arguments, message, normalize):
    skill, _ = taught_skill(rng, normalize=normalize)
    kernel, before = skill.kernel_, skill.predict([0.2, 0.1])
    with pytest.raises(ValueError, match=message):
        skill.fit_hyperparameters(**arguments)
    assert skill.kernel_ is kernel and not skill.fitted_
    np.testing.assert_array_equal(skill.predict([0.2, 0.1]).variance, before.variance)


def test_fit_hyperparameters_takes_numpy_booleans_and_seeds(rng):
    import warnings

    a, b = taught_skill(np.random.default_rng(1))[0], taught_skill(np.random.default_rng(1))[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a.fit_hyperparameters(np.True_, 1, 7, fit_promp_noise=np.False_)
        b.fit_hyperparameters(True, 1, np.random.default_rng(7), fit_promp_noise=False)
    np.testing.assert_array_equal(a.kernel_.theta, b.kernel_.theta)
    assert a.fitted_promp_noise_ is None


def test_sample_refuses_a_negative_seed(rng):
    skill, _ = taught_skill(rng)
    with pytest.raises(ValueError, match=r"Expected random_state >= 0 \(a seed\), got -1"):
        skill.sample([0.2, 0.1], random_state=-1)
    np.testing.assert_array_equal(skill.sample([0.2, 0.1], random_state=0),
                                  skill.sample([0.2, 0.1], random_state=np.random.default_rng(0)))
