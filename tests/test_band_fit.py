"""The learned model with few demonstrations (teachable.band_fit): a fit that uses the context
when the data say so, says when it does not, and a gate that trusts no thin evidence."""

import warnings

import numpy as np
import pytest
from conftest import smooth_trajectory
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

import teachable.teaching.acceptance as acceptance
from teachable import HyperparameterBoundWarning, Skill
from teachable.band_fit import CONTEXT_USE_LIMIT, PSEUDO_COUNTS, fit_band, minimum_evidence
from teachable.teaching import AcceptanceTest, TeachingSession, acceptance_threshold


def reach(goal, rng, noise=0.01):
    """A goal-conditioned path (nonlinear in the goal) with a person's small smooth error."""
    path = smooth_trajectory(goal, n_samples=int(rng.integers(50, 70)))
    s = np.linspace(0, 1, len(path))[:, None]
    return path + noise * np.sin(np.pi * s) * rng.standard_normal(path.shape[1])


def learned(n_context: int = 2, **kwargs) -> Skill:
    return Skill(n_basis=6, n_steps=40, weight_covariance="learned", normalize=True,
                 kernel=ConstantKernel(1.0) * RBF(np.ones(n_context)), **kwargs)


def fitted(skill: Skill) -> tuple[Skill, list]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", HyperparameterBoundWarning)
        skill.fit_hyperparameters(n_restarts=1, random_state=0)
    return skill, [w for w in caught if issubclass(w.category, HyperparameterBoundWarning)]


def goal_skill(m: int, seed: int = 0, **kwargs) -> tuple[Skill, np.random.Generator]:
    rng = np.random.default_rng(seed)
    skill = learned(**kwargs)
    for goal in rng.uniform(-1, 1, (m, 2)):
        skill.add_demonstration(goal, reach(goal, rng))
    return skill, rng


def path_error(skill: Skill, goals) -> float:
    return float(np.mean([np.sqrt(np.mean((skill.predict(g).mean - smooth_trajectory(
        g, n_samples=skill.n_steps)) ** 2)) for g in goals]))


@pytest.mark.slow
def test_goal_conditioned_paths_keep_their_context_and_the_fit_is_trusted():
    skill, rng = goal_skill(14)
    skill, caught = fitted(skill)
    assert skill.untrusted_fit_ == () and caught == []
    band = fit_band(skill)
    assert band.uses_context and band.error_ratio < 0.5 * CONTEXT_USE_LIMIT
    # the mean follows the goal: far better than the average demonstration, and not worse
    # than the thesis' model on the same data
    held_out = rng.uniform(-0.8, 0.8, (10, 2))
    thesis = Skill(n_basis=6, n_steps=40, kernel=ConstantKernel(1.0) * RBF(np.ones(2)))
    for d in skill.demonstrations:
        thesis.add_demonstration(d.context, d.trajectory)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        thesis.fit_hyperparameters(n_restarts=1, random_state=0)
    mean_path = np.mean([d.trajectory for d in skill.demonstrations], axis=0)
    mean_error = float(np.mean([np.sqrt(np.mean((mean_path - smooth_trajectory(
        g, n_samples=40)) ** 2)) for g in held_out]))
    assert path_error(skill, held_out) < 0.3 * mean_error
    assert path_error(skill, held_out) <= 1.1 * path_error(thesis, held_out)


@pytest.mark.slow
def test_contexts_that_explain_nothing_are_untrusted_with_one_warning_a_user_can_act_on():
    rng = np.random.default_rng(3)
    skill = learned()
    for context in rng.uniform(-1, 1, (14, 2)):
        skill.add_demonstration(context, reach(rng.uniform(-1, 1, 2), rng))   # unrelated
    skill, caught = fitted(skill)
    assert any("does not predict the paths" in r for r in skill.untrusted_fit_)
    assert len(caught) == 1
    message = str(caught[0].message)
    assert "safety gate will certify nothing" in message
    assert "Skill(kernel=" in message and "--length-scale" in message
    session = TeachingSession(skill, rng.uniform(-1, 1, (30, 2)), unc_max=1e9)
    assert not session.certain.any()


@pytest.mark.slow
def test_fewer_demonstrations_than_the_context_needs_are_untrusted():
    assert [minimum_evidence(d) for d in (1, 2, 3)] == [4, 6, 8]
    skill, rng = goal_skill(5)
    skill, caught = fitted(skill)
    assert skill.untrusted_fit_[0].startswith("5 demonstrations: fewer than 6")
    assert len(caught) == 1
    assert not TeachingSession(skill, rng.uniform(-1, 1, (20, 2)), unc_max=1e9).certain.any()
    two, _ = goal_skill(2)
    two, _ = fitted(two)                    # no held-out evidence: the band is not fitted
    assert two.band_scale_ == 1.0 and two.untrusted_fit_


@pytest.mark.slow
def test_the_band_fit_does_not_change_the_skill_and_its_result_round_trips(tmp_path):
    skill, rng = goal_skill(10)
    skill, _ = fitted(skill)
    context = rng.uniform(-1, 1, 2)
    before = skill.predict(context)
    band = fit_band(skill)                  # deep copies: the skill itself is untouched
    after = skill.predict(context)
    np.testing.assert_array_equal(after.mean, before.mean)
    np.testing.assert_array_equal(after.predictive_variance, before.predictive_variance)
    assert band.pseudo_count in PSEUDO_COUNTS and band.band_scale > 0
    assert skill.pseudo_count_ == pytest.approx(band.pseudo_count)
    assert skill.band_scale_ == pytest.approx(band.band_scale, rel=1e-3)
    path = tmp_path / "skill.npz"
    skill.save(path)
    loaded = Skill.load(path)
    assert loaded.band_scale_ == skill.band_scale_
    np.testing.assert_allclose(loaded.predict(context).predictive_variance,
                               before.predictive_variance, rtol=1e-9)
    config = skill.get_config()
    assert Skill.from_config(config).band_scale_ == skill.band_scale_
    config["fitted"]["band_scale_"] = -1.0
    with pytest.raises(ValueError, match="band_scale_"):
        Skill.from_config(config)


@pytest.mark.slow
def test_the_held_out_band_covers_held_out_demonstrations():
    """Coverage of the predictive band of demonstrations the fit never saw, at 95 %."""
    skill, rng = goal_skill(12, seed=5)
    skill, _ = fitted(skill)
    inside = []
    for goal in rng.uniform(-0.8, 0.8, (40, 2)):
        truth = skill.encoder.to_phase(reach(goal, rng))
        p = skill.predict(goal)
        inside.append(np.abs(truth - p.mean) <= 1.96 * np.sqrt(p.predictive_variance))
    assert 0.85 <= float(np.mean(inside)) <= 0.995


@pytest.mark.slow
def test_a_learned_band_from_few_items_gives_a_stricter_gate_than_a_gaussian(monkeypatch):
    skill, _ = goal_skill(8)
    skill, _ = fitted(skill)
    test = AcceptanceTest(end_tolerance=0.05, path_rmse_tolerance=0.05, max_length_ratio=None,
                          unit="m")
    student = acceptance_threshold(skill, test)
    monkeypatch.setattr(acceptance, "_degrees_of_freedom", lambda skill: None)
    gaussian = acceptance_threshold(skill, test)
    assert student < gaussian


@pytest.mark.slow
def test_a_fit_that_keeps_the_noise_keeps_it():
    skill, _ = goal_skill(10)
    skill.gp.set_hyperparameters(noise=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        skill.fit_hyperparameters(fit_noise=False)
    assert skill.noise_ == 0.05


@pytest.mark.slow
def test_the_context_use_ratio_is_the_held_out_error_of_the_chosen_band_recomputed():
    """Recomputed fold by fold from scratch (a copy without the item, the chosen kernel,
    sigma_s^2 and kappa; through the goal with context_phase, whose gain depends on kappa):
    the ratio fit_band reports is the one of the band it chose."""
    import copy

    from teachable.band_fit import FLAT_FACTOR, _scaled_length_scales

    skill, _ = goal_skill(9, seed=3, context_phase=1.0)
    skill, _ = fitted(skill)
    band = fit_band(skill)

    def held_out_error(kernel, noise) -> float:
        total = 0.0
        for index, item in enumerate(skill.demonstrations):
            fold = copy.deepcopy(skill)
            fold.remove_demonstration(index)
            fold.gp.set_hyperparameters(kernel=kernel, noise=noise)
            fold._set_band(band.pseudo_count, 1.0)
            total += np.sum((fold.predict_model(item.context).mean - item.trajectory) ** 2)
        return total

    flat = _scaled_length_scales(skill.kernel_, FLAT_FACTOR)
    expected = held_out_error(band.kernel, band.noise) / held_out_error(flat, 1.0)
    assert band.error_ratio == pytest.approx(expected, rel=1e-9)


def scored(fold_nlpd, name):
    from teachable.band_fit import _Scored
    values = np.asarray(fold_nlpd, dtype=float)
    return _Scored(float(values.mean()), 1.0, 1.0, np.zeros((len(values), 2, 1)), values,
                   name, 0.1)


def test_the_fitted_setting_stays_unless_another_is_better_by_more_than_a_standard_error():
    from teachable.band_fit import _chosen
    fitted_setting = scored([1.0, 1.2, 0.8, 1.1], "fitted")
    # better on average (by 0.05) but the per-fold difference scatters by far more
    noisy = scored([0.5, 1.5, 0.6, 1.3], "noisy")
    assert _chosen([fitted_setting, noisy]).kernel == "fitted"
    # better by 0.1 in every fold: the standard error of the difference is zero
    clear = scored([0.9, 1.1, 0.7, 1.0], "clear")
    assert _chosen([fitted_setting, noisy, clear]).kernel == "clear"
    # the fitted setting itself the lowest: kept
    worse = scored([1.5, 1.6, 1.4, 1.5], "worse")
    assert _chosen([fitted_setting, worse]).kernel == "fitted"


def test_the_fitted_setting_is_the_first_the_folds_score():
    from teachable.band_fit import LENGTH_SCALE_FACTORS, NOISE_LEVELS, _mean_settings
    skill, _ = goal_skill(6)
    skill, _ = fitted(skill)
    settings = _mean_settings(skill, True)
    kernel, noise = settings[0]
    assert kernel is skill.kernel_ and noise == skill.noise_
    assert len(settings) == len(LENGTH_SCALE_FACTORS) * (1 + len(NOISE_LEVELS))
    assert _mean_settings(skill, False) == settings[: len(LENGTH_SCALE_FACTORS)]


def test_a_context_the_path_passes_through_cannot_be_dropped_and_is_no_reason_to_distrust():
    """The goal as a point of the path (context_phase=1.0), paths that are a ramp to it with a
    bump that has nothing to do with it: the context-free mean through the goal predicts the
    held-out paths as well as the fit (ratio near one), yet every prediction passes through
    its goal, so the fit is trusted."""
    rng = np.random.default_rng(1)
    skill = learned(context_phase=1.0)
    s = np.linspace(0, 1, 50)[:, None]
    for goal in rng.uniform(-1, 1, (10, 2)):
        skill.add_demonstration(goal, s * goal + 0.05 * rng.standard_normal(2) * np.sin(np.pi * s))
    skill, caught = fitted(skill)
    assert fit_band(skill).error_ratio >= CONTEXT_USE_LIMIT
    assert skill.untrusted_fit_ == () and not caught
    goal = np.array([0.3, -0.4])
    np.testing.assert_allclose(skill.predict(goal).mean[-1], goal, atol=1e-9)
