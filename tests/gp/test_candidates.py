"""CandidateSet: incremental solves against fixed candidates equal fresh computations.

References: a freshly fitted SharedKernelGP and scikit-learn's GaussianProcessRegressor on the
same data (variances and means), actually adding the point (hypothetical variance), the sum of
the hypothetical drops (integrated variance reduction), Skill.uncertainty (scores).
Tolerance 1e-8 (the issue's): both sides compute the same solves with different round-off;
observed differences are ~1e-14.
"""

import copy
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.gp import regressor
from teachable.gp.candidates import CandidateSet
from teachable.gp.kernels import kernel_to_dict
from teachable.gp.regressor import SharedKernelGP

sys.path.insert(0, str(Path(__file__).parents[1]))        # tests/: conftest
from conftest import smooth_trajectory  # noqa: E402

ATOL = 1e-8
NOISE = 1e-3


def kernel():
    return ConstantKernel(1.3) * RBF(0.7)


def assert_matches_fresh(candidates: CandidateSet, gp: SharedKernelGP, sklearn: bool = True):
    X = candidates.candidates
    if gp.n_samples == 0:
        np.testing.assert_allclose(candidates.variance(), gp.kernel_diag(X), atol=ATOL)
        return
    fresh = SharedKernelGP(gp.kernel_, gp.noise_, gp.prior_mean)
    fresh.set_hyperparameters(input_scale=gp.input_scale_)
    fresh.fit(gp.X_, gp.Y_)
    mean, variance = fresh.predict(X)
    np.testing.assert_allclose(candidates.variance(), variance, atol=ATOL)
    np.testing.assert_allclose(candidates.mean(), mean, atol=ATOL)
    assert candidates.solves.shape == (gp.n_samples, len(X))
    if sklearn and gp.prior_mean == "zero":
        scale = 1.0 if gp.input_scale_ is None else gp.input_scale_
        reference = GaussianProcessRegressor(gp.kernel_, alpha=gp.noise_, optimizer=None)
        ref_mean, ref_std = reference.fit(gp.X_ / scale, gp.Y_).predict(X / scale,
                                                                         return_std=True)
        np.testing.assert_allclose(candidates.variance(), ref_std[:, 0] ** 2, atol=ATOL)
        np.testing.assert_allclose(candidates.mean(), ref_mean, atol=ATOL)


OPERATIONS = st.lists(
    st.tuples(st.sampled_from(["add", "add", "remove", "remove_last", "replace_x", "replace_y",
                               "sync"]),
              st.integers(0, 10**6)),
    min_size=1, max_size=20)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), operations=OPERATIONS,
       prior_mean=st.sampled_from(["zero", "mean"]), chunk_size=st.sampled_from([1, 7, 2048]))
@pytest.mark.slow
def test_random_edits_match_fresh_and_sklearn(seed, operations, prior_mean, chunk_size):
    rng = np.random.default_rng(seed)
    gp = SharedKernelGP(kernel(), noise=NOISE, prior_mean=prior_mean)
    m0 = int(rng.integers(0, 6))
    if m0:
        gp.fit(rng.uniform(-1, 1, (m0, 2)), rng.normal(size=(m0, 4)))
    X_star = rng.uniform(-1.5, 1.5, (23, 2))
    if m0:
        X_star[:2] = gp.X_[:2] if m0 >= 2 else gp.X_[:1]   # candidates at training inputs too
    candidates = CandidateSet(gp, X_star, chunk_size=chunk_size)
    for kind, number in operations:
        m = gp.n_samples
        if kind == "add" or m == 0:
            gp.add(rng.uniform(-1, 1, 2), rng.normal(size=4))   # on an empty GP: a fit
        elif kind == "remove":
            gp.remove(number % m)
        elif kind == "remove_last":                             # an undo: its own O(K) path
            gp.remove(m - 1)
        elif kind == "replace_x":
            gp.replace(number % m, rng.uniform(-1, 1, 2), rng.normal(size=4))
        elif kind == "replace_y":
            gp.replace(number % m, None, rng.normal(size=4))
        else:
            candidates.sync()
            assert_matches_fresh(candidates, gp, sklearn=False)
    assert_matches_fresh(candidates, gp)


def test_sync_rebuilds_only_the_affected_rows(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (8, 2)),
                                                   rng.normal(size=(8, 3)))
    candidates = CandidateSet(gp, rng.uniform(-1, 1, (40, 2)))
    assert candidates.sync() == 0                          # nothing changed
    gp.add(rng.uniform(-1, 1, 2), rng.normal(size=3))
    assert candidates.sync() == 1                          # one new row: O(K m)
    assert_matches_fresh(candidates, gp)
    gp.remove(6)                                           # m = 9 -> 8: rows 6, 7
    assert candidates.sync() == 2
    assert_matches_fresh(candidates, gp)
    gp.remove(gp.n_samples - 1)                            # the last row only goes away
    assert candidates.sync() == 0
    assert_matches_fresh(candidates, gp)
    gp.replace(2, None, rng.normal(size=3))                # outputs only: V unchanged
    assert candidates.sync() == 0
    assert_matches_fresh(candidates, gp)
    gp.replace(3, rng.uniform(-1, 1, 2), rng.normal(size=3))   # rows 3..6
    assert candidates.sync() == 4
    assert_matches_fresh(candidates, gp)
    for _ in range(3):                                     # several appends, one sync
        gp.add(rng.uniform(-1, 1, 2), rng.normal(size=3))
    assert candidates.sync() == 3
    assert_matches_fresh(candidates, gp)
    gp.add(rng.uniform(-1, 1, 2), rng.normal(size=3))
    gp.remove(gp.n_samples - 1)                            # add, then undo it
    assert candidates.sync() == 0
    assert_matches_fresh(candidates, gp)
    gp.fit(gp.X_, gp.Y_)                                   # a refit: everything
    assert candidates.sync() == gp.n_samples
    assert_matches_fresh(candidates, gp)


def test_removing_every_point_gives_the_prior(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (3, 2)),
                                                   rng.normal(size=(3, 2)))
    candidates = CandidateSet(gp, rng.uniform(-1, 1, (10, 2)))
    for _ in range(3):
        gp.remove(0)
    np.testing.assert_allclose(candidates.variance(), gp.kernel_diag(candidates.candidates))
    assert candidates.solves.shape == (0, 10)
    np.testing.assert_array_equal(candidates.mean(n_outputs=2), np.zeros((10, 2)))
    gp.fit(rng.uniform(-1, 1, (1, 2)), rng.normal(size=(1, 2)))
    assert_matches_fresh(candidates, gp)


def test_hyperparameter_changes_are_detected(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (10, 2)),
                                                   rng.normal(size=(10, 3)))
    candidates = CandidateSet(gp, rng.uniform(-1, 1, (30, 2)))
    gp.fit_hyperparameters(fit_noise=True)
    assert_matches_fresh(candidates, gp)
    # The kernel the user passed is never changed; new hyperparameters come in through
    # set_hyperparameters, which refactors, and the set rebuilds every row.
    given = kernel_to_dict(gp.kernel)
    gp.kernel.set_params(k2__length_scale=0.3)            # the given object: no effect
    assert candidates.sync() == 0
    gp.set_hyperparameters(kernel=gp.kernel_.clone_with_theta(np.log([1.0, 0.3])),
                           input_scale=np.array([2.0, 0.5]))
    assert candidates.sync() == gp.n_samples
    np.testing.assert_allclose(candidates.variance(), gp.predict(candidates.candidates)[1],
                               atol=ATOL)
    assert given != kernel_to_dict(gp.kernel_)
    assert_matches_fresh(candidates, gp)


def test_a_change_log_that_overflowed_forces_a_rebuild(rng, monkeypatch):
    monkeypatch.setattr(regressor, "CHANGE_LOG_LENGTH", 3)
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (4, 2)),
                                                   rng.normal(size=(4, 2)))
    candidates = CandidateSet(gp, rng.uniform(-1, 1, (12, 2)))
    old = gp.revision
    for _ in range(2):
        gp.add(rng.uniform(-1, 1, 2), rng.normal(size=2))
    assert gp.first_changed_row(old) == 4
    for _ in range(3):
        gp.add(rng.uniform(-1, 1, 2), rng.normal(size=2))
    assert gp.first_changed_row(old) is None               # forgotten
    assert candidates.sync() == gp.n_samples
    assert_matches_fresh(candidates, gp)


def test_change_log_of_the_gp(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE)
    assert gp.revision == 0 and gp.first_changed_row(0) == 0
    gp.fit(rng.uniform(-1, 1, (5, 2)), rng.normal(size=(5, 2)))
    r = gp.revision
    assert r == 1 and gp.first_changed_row(0) == 0 and gp.first_changed_row(r) == 5
    gp.add(rng.uniform(-1, 1, 2), rng.normal(size=2))
    assert gp.first_changed_row(r) == 5
    gp.replace(2, rng.uniform(-1, 1, 2), rng.normal(size=2))
    assert gp.first_changed_row(r) == 2 and gp.first_changed_row(r + 1) == 2
    before = gp.revision
    gp_zero = SharedKernelGP(kernel(), noise=0.0).fit(gp.X_[:2], gp.Y_[:2])
    with pytest.raises(regressor.NotPositiveDefiniteError):
        gp_zero.add(gp.X_[0], gp.Y_[0])
    assert gp_zero.revision == 1                           # a failed add is not a change
    assert gp.revision == before


def test_hypothetical_variance_equals_adding_the_point(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (9, 2)),
                                                   rng.normal(size=(9, 3)))
    X_star = rng.uniform(-1.5, 1.5, (50, 2))
    X_star[0] = gp.X_[4]                                   # a candidate at a training input
    candidates = CandidateSet(gp, X_star)
    for j in [0, 3, 17, 49, -1]:
        predicted = candidates.hypothetical_variance(j)
        after = copy.deepcopy(gp)
        after.add(X_star[j], rng.normal(size=3))
        np.testing.assert_allclose(predicted, after.predict(X_star)[1], atol=ATOL)
        assert np.all(predicted <= candidates.variance() + 1e-15)   # data never adds variance
        # the covariance is that of the GP
        np.testing.assert_allclose(candidates.covariance(j),
                                   gp.posterior_covariance(X_star, X_star[[j]])[:, 0], atol=ATOL)


@pytest.mark.parametrize("chunk_size", [1, 6, 2048])
def test_variance_reduction_is_the_summed_hypothetical_drop(rng, chunk_size):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (7, 2)),
                                                   rng.normal(size=(7, 2)))
    candidates = CandidateSet(gp, rng.uniform(-1.5, 1.5, (30, 2)), chunk_size=chunk_size)
    expected = np.array([np.sum(candidates.variance() - candidates.hypothetical_variance(j))
                         for j in range(30)])
    np.testing.assert_allclose(candidates.variance_reduction(), expected, atol=1e-10)
    np.testing.assert_allclose(candidates.variance_reduction([5, -1, 5]), expected[[5, 29, 5]],
                               atol=1e-10)
    assert candidates.variance_reduction([]).shape == (0,)
    # an empty GP: the prior covariance
    empty = CandidateSet(SharedKernelGP(kernel(), noise=NOISE), candidates.candidates)
    prior = kernel()(candidates.candidates)
    np.testing.assert_allclose(empty.variance_reduction(),
                               (prior**2).sum(0) / (np.diag(prior) + NOISE), atol=1e-10)


@pytest.mark.parametrize("chunk_size", [1, 6, 2048])
@pytest.mark.slow
def test_uncertainty_reduction_is_the_drop_of_the_summed_score(rng, chunk_size):
    skill = Skill(n_basis=5, n_steps=30, noise=1e-3)
    for c in rng.uniform(-1, 1, (6, 2)):
        skill.add_demonstration(c, smooth_trajectory(c))
    contexts = rng.uniform(-1.5, 1.5, (25, 2))
    candidates = skill.candidate_set(contexts, chunk_size=chunk_size)
    current = skill.uncertainty(contexts).sum()
    expected = []
    for j in range(25):                  # brute force: really add a demonstration at each j
        trial = Skill.from_config(skill.get_config())
        for d in skill.demonstrations:
            trial.add_demonstration(d.context, d.trajectory)
        trial.add_demonstration(contexts[j], smooth_trajectory(contexts[j]))
        expected.append(current - trial.uncertainty(contexts).sum())
    np.testing.assert_allclose(candidates.uncertainty_reduction(), expected, atol=1e-10)
    np.testing.assert_allclose(candidates.uncertainty_reduction([3, -1]),
                               np.array(expected)[[3, 24]], atol=1e-10)
    assert candidates.uncertainty_reduction([]).shape == (0,)
    with pytest.raises(ValueError, match="no uncertainty_from_variance"):
        CandidateSet(skill.gp, contexts).uncertainty_reduction()


def test_a_demonstration_at_a_held_candidate_reuses_its_solve(rng):
    """The caller owns its candidate sets; passing one as ``candidates=`` gives the GP the new
    factor row from V (O(m)), with the same model as a plain add."""
    contexts = rng.uniform(-1, 1, (30, 2))
    skill, plain = Skill(n_basis=4, n_steps=20), Skill(n_basis=4, n_steps=20)
    for c in contexts[:3]:
        skill.add_demonstration(c, smooth_trajectory(c))
        plain.add_demonstration(c, smooth_trajectory(c))
    first = skill.candidate_set(contexts)
    assert skill.candidate_set(contexts) is not first               # no registry: a new set
    held = first.factor_row(7)
    skill.add_demonstration(contexts[7], smooth_trajectory(contexts[7]), candidates=first)
    plain.add_demonstration(contexts[7], smooth_trajectory(contexts[7]))
    np.testing.assert_allclose(skill.gp.factor[-1, :-1], held, atol=1e-14)
    np.testing.assert_allclose(skill.gp.factor, plain.gp.factor, atol=1e-12)
    np.testing.assert_allclose(first.uncertainty(), plain.uncertainty(contexts), atol=ATOL)
    other = Skill(n_basis=4, n_steps=20)
    other.add_demonstration(contexts[0], smooth_trajectory(contexts[0]))
    with pytest.raises(ValueError, match="candidates"):
        other.add_demonstration(contexts[1], smooth_trajectory(contexts[1]), candidates=first)
    assert other.n_demonstrations == 1


def test_skill_candidate_set_follows_the_skill(rng):
    skill = Skill(n_basis=6, n_steps=30, noise=1e-3)
    contexts = rng.uniform(-1, 1, (200, 2))
    candidates = skill.candidate_set(contexts)
    np.testing.assert_allclose(candidates.uncertainty(), skill.uncertainty(contexts), atol=ATOL)
    for _ in range(6):                                     # active requests: the argmax
        j = int(np.argmax(candidates.uncertainty()))
        skill.add_demonstration(contexts[j], smooth_trajectory(contexts[j]))
        np.testing.assert_allclose(candidates.uncertainty(), skill.uncertainty(contexts),
                                   atol=ATOL)
    skill.replace_demonstration(2, smooth_trajectory(contexts[0]), context=contexts[0] + 0.05)
    skill.remove_demonstration(1)
    np.testing.assert_allclose(candidates.uncertainty(), skill.uncertainty(contexts), atol=ATOL)
    np.testing.assert_allclose(candidates.weight_variance(), skill.weight_variance(contexts),
                               atol=ATOL)
    mean = candidates.mean().reshape(200, skill.n_basis, skill.n_dims)
    np.testing.assert_allclose(np.einsum("tn,knd->ktd", skill.encoder.basis, mean),
                               skill.predict_mean(contexts), atol=ATOL)
    skill.fit_hyperparameters()
    np.testing.assert_allclose(candidates.uncertainty(), skill.uncertainty(contexts), atol=ATOL)
    j = 11
    np.testing.assert_allclose(
        skill.uncertainty_from_weight_variance(candidates.hypothetical_variance(j)),
        _after_adding(skill, contexts, j), atol=ATOL)


def _after_adding(skill, contexts, j):
    other = copy.deepcopy(skill)
    other.add_demonstration(contexts[j], smooth_trajectory(contexts[j]))
    return other.uncertainty(contexts)


def test_memory_is_K_m_not_K_T_T(rng):
    """The state is V (m x K) and K-vectors; scoring K candidates never allocates K x T x T."""
    n_steps, K = 50, 4000
    skill = Skill(n_basis=20, n_steps=n_steps, noise=1e-3)
    contexts = rng.uniform(-1, 1, (K, 3))
    for c in rng.uniform(-1, 1, (30, 3)):
        skill.add_demonstration(c, smooth_trajectory(c, n_dims=3))
    candidates = skill.candidate_set(contexts)
    candidates.uncertainty()
    for name, value in vars(candidates).items():
        if isinstance(value, np.ndarray):
            assert value.ndim <= 2, name
            assert value.size <= (30 + 16) * K, (name, value.shape)
    assert candidates.solves.shape == (30, K)
    assert candidates.nbytes <= (30 + 16) * K * 8 + 3 * K * 8 + contexts.nbytes
    tracemalloc.start()
    try:
        j = int(np.argmax(candidates.uncertainty()))
        skill.add_demonstration(contexts[j], smooth_trajectory(contexts[j], n_dims=3))
        candidates.uncertainty()
        candidates.hypothetical_variance(j)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    one_K_T_T = K * n_steps * n_steps * 8                  # 80 MB
    assert peak < one_K_T_T / 10, peak                     # measured: about 1.3 MB


def test_candidates_are_copied_and_validated(rng):
    gp = SharedKernelGP(kernel(), noise=NOISE).fit(rng.uniform(-1, 1, (4, 2)),
                                                   rng.normal(size=(4, 2)))
    X_star = rng.uniform(-1, 1, (6, 2))
    original = X_star.copy()
    candidates = CandidateSet(gp, X_star)
    X_star[:] = 0.0                                        # the set kept its own copy
    np.testing.assert_array_equal(candidates.candidates, original)
    assert not candidates.candidates.flags.writeable
    variance = candidates.variance()
    variance[:] = -1.0                                     # answers are copies
    assert np.all(candidates.variance() >= 0)
    with pytest.raises(ValueError, match=r"Expected candidates with shape \(n_contexts, 2\)"):
        CandidateSet(gp, rng.uniform(size=(5, 3)))
    with pytest.raises(ValueError, match="Expected candidates with finite values"):
        CandidateSet(gp, [[0.0, np.nan]])
    with pytest.raises(ValueError, match="Expected gp to be a SharedKernelGP"):
        CandidateSet("gp", X_star)
    with pytest.raises(ValueError, match="Expected chunk_size >= 1"):
        CandidateSet(gp, X_star, chunk_size=0)
    with pytest.raises(ValueError, match="uncertainty_from_variance"):
        candidates.uncertainty()
    with pytest.raises(ValueError, match="Expected uncertainty_from_variance to be callable"):
        CandidateSet(gp, X_star, uncertainty_from_variance=3)
    with pytest.raises(IndexError, match=r"Expected index in \[0, 6\)"):
        candidates.hypothetical_variance(6)
    with pytest.raises(ValueError, match="Expected indices with shape"):
        candidates.variance_reduction([0.5])
    with pytest.raises(IndexError, match="Expected indices in"):
        candidates.variance_reduction([0, 7])
    # a set made before the GP has data checks the dimension when the data arrive
    late = CandidateSet(SharedKernelGP(kernel()), rng.uniform(size=(5, 3)))
    late.gp.fit(rng.uniform(size=(2, 2)), rng.normal(size=(2, 1)))
    with pytest.raises(ValueError, match=r"Expected candidates with shape \(n_candidates, 2\)"):
        late.variance()


def test_demonstration_at_a_candidate_reuses_its_solve_and_stays_exact(rng):
    """A demonstration answering a request for a candidate takes its factor row from the
    candidate set (no O(m^2) solve) and the skill equals one built without candidate sets."""
    from teachable.gp import solver as solver_module

    skill = Skill(n_basis=4, n_steps=20)
    plain = Skill(n_basis=4, n_steps=20)
    candidates_xy = rng.uniform(-1, 1, (30, 2))
    for c in rng.uniform(-1, 1, (5, 2)):
        trajectory = rng.normal(size=(20, 2))
        skill.add_demonstration(c, trajectory)
        plain.add_demonstration(c, trajectory)
    candidates = skill.candidate_set(candidates_xy)
    calls = []
    original = solver_module.IncrementalCholesky.solve_lower

    def counting(self, rhs):
        calls.append(np.shape(rhs))
        return original(self, rhs)

    solver_module.IncrementalCholesky.solve_lower = counting
    try:
        for j in (3, 17, 3):
            trajectory = rng.normal(size=(20, 2))
            calls.clear()
            skill.add_demonstration(candidates_xy[j], trajectory, candidates=candidates)
            # the factor row comes from the candidate set: no triangular solve at all
            assert not calls
            plain.add_demonstration(candidates_xy[j], trajectory)
    finally:
        solver_module.IncrementalCholesky.solve_lower = original
    np.testing.assert_allclose(skill.gp.factor, plain.gp.factor, atol=1e-12)
    X = rng.uniform(-1.5, 1.5, (40, 2))
    np.testing.assert_allclose(skill.predict_mean(X), plain.predict_mean(X), atol=1e-10)
    np.testing.assert_allclose(candidates.uncertainty(), plain.uncertainty(candidates_xy),
                               atol=1e-10)


def test_index_of_checks_the_context(rng):
    skill = Skill()
    for c in rng.uniform(-1, 1, (3, 2)):
        skill.add_demonstration(c, smooth_trajectory(c))
    candidates = skill.candidate_set([[0.1, 0.2], [0.3, 0.4]])
    with pytest.raises(ValueError, match="Expected context to be an array of numbers, got str"):
        candidates.index_of("ab")
    with pytest.raises(ValueError, match=r"Expected context with shape \(2,\) like the "
                                         r"candidates, got \(1,\)"):
        candidates.index_of([0.1])
    with pytest.raises(ValueError, match="Expected context with finite values"):
        candidates.index_of([np.nan, 0.2])
    assert candidates.index_of([0.3, 0.4]) == 1
    assert candidates.index_of(np.array([0.3, 0.41])) is None
