"""What a skill's model answers for contexts (thesis §3.1, §3.1.1, §3.2): one context's
Gaussian prediction, and for many at once mean paths, the weights' posterior variance
``s^2(c)``, ``unc(c)`` and candidate sets that keep those scores in step with every edit.

:class:`ContextPredictor` is the collaborator of :class:`teachable.Skill` that owns the band:
sigma_ProMP^2 as passed and as fitted, the learned covariance's prior strength kappa and scale
gamma in use, and the :class:`~teachable.bands.Bands` of the current data (cached per change).
One scalar ``s^2`` per context (the weights' covariance is ``s^2(c) B`` with one ``B``), so K
contexts never build a T x T matrix, and with ``context_phase`` one joint via-point gain moves every
mean through its context.
"""

from __future__ import annotations

import numpy as np

from ._validation import check_contexts, check_nonnegative_values, check_positive
from .band_fit import fit_band, minimum_evidence
from .bands import Bands, compute_bands
from .basis import default_width
from .context_points import exact_gain
from .demonstrations import TrainingSet, call_gp
from .gp.candidates import CandidateSet
from .prediction import Prediction
from .promp import mean_step_std

__all__ = ["ContextPredictor", "ManyContextQueries"]


class ContextPredictor:
    """The predictions of a skill's model (model coordinates; :class:`teachable.Skill` maps
    them to its space).

    Parameters
    ----------
    training : TrainingSet
        The skill's items, with its encoder, GP and standardization.
    weight_covariance : {"isotropic", "learned"}
    promp_noise : float
        sigma_ProMP^2 as passed (until a fit sets :attr:`fitted_promp_noise`).
    context_phase : float or None
        Where the paths pass through their contexts (None: nowhere).
    pseudo_count : float
        kappa of the learned covariance's prior until a fit sets it.
    prior_correlation : float
        rho of the learned covariance's prior (the basis functions' correlation).

    Attributes
    ----------
    pseudo_count : float
        kappa in use.
    band_scale : float
        gamma in use (1 until a fit).
    fitted_promp_noise : ndarray, shape (n_dims,), or None
        The fitted sigma_ProMP,d^2 (model units), None if never fitted.
    """

    def __init__(self, training: TrainingSet, weight_covariance: str, promp_noise: float,
                 context_phase: float | tuple[float, ...] | None,
                 pseudo_count: float, prior_correlation: float = 0.0) -> None:
        self.training = training
        self.encoder, self.gp = training.encoder, training.gp
        self.weight_covariance = weight_covariance
        self.promp_noise = promp_noise
        self.context_phase = context_phase
        self.pseudo_count = pseudo_count
        self.prior_correlation = prior_correlation
        self.band_scale = 1.0
        self.fitted_promp_noise: np.ndarray | None = None
        self._cache: tuple | None = None                 # (key, Bands)

    # ------------------------------------------------------------------ the band
    def set_band(self, pseudo_count: float, band_scale: float) -> None:
        """kappa and gamma in use (both > 0)."""
        self.pseudo_count = check_positive(pseudo_count, "pseudo_count")
        self.band_scale = check_positive(band_scale, "band_scale")

    def restore_band(self, promp_noise: np.ndarray | None, pseudo_count: float | None,
                     band_scale: float | None) -> None:
        """The band of a fit (as a stored config restores it); None keeps that part."""
        if promp_noise is not None:
            self.fitted_promp_noise = np.array(promp_noise, dtype=float)
        self.set_band(self.pseudo_count if pseudo_count is None else pseudo_count,
                      self.band_scale if band_scale is None else band_scale)

    def n_context_dims(self) -> int | None:
        """The contexts' size (None before the first item)."""
        return None if self.gp.X_ is None else self.gp.X_.shape[1]

    def n_outputs(self) -> int:
        """P = n_basis * n_dims, the GP's outputs."""
        return self.encoder.n_basis * self.output_dims()

    def output_dims(self) -> int:
        """D, 1 until known."""
        n_dims = self.training.n_dims
        return n_dims if n_dims is not None else 1

    def promp_noise_in_use(self) -> np.ndarray:
        """sigma_ProMP^2 in use per dimension, shape (n_dims,) (model units)."""
        fitted = self.fitted_promp_noise
        if fitted is not None and len(fitted) == self.output_dims():
            return fitted.copy()
        return np.full(self.output_dims(), self.promp_noise)

    def data_scale(self) -> np.ndarray:
        """sigma_d per dimension (ones unless normalized), shape (n_dims,)."""
        standardization = self.training.standardization
        if standardization is None:
            return np.ones(self.output_dims())
        return standardization.scale

    def thesis_model(self) -> bool:
        """The thesis' isotropic model in data units with one sigma_ProMP^2: the scores then
        take the fast path of :func:`mean_step_std` over the basis-norm levels."""
        return (self.weight_covariance == "isotropic" and self.training.standardization is None
                and self.fitted_promp_noise is None)

    def bands(self) -> Bands:
        """The covariance structure of the current data (cached per change)."""
        fitted = self.fitted_promp_noise
        key = (self.gp.revision, id(self.training.standardization), self.pseudo_count,
               None if fitted is None else fitted.tobytes(), self.output_dims(),
               self.band_scale)
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, compute_bands(
                self.gp, self.encoder.basis, self.output_dims(), self.weight_covariance,
                self.pseudo_count, self.data_scale(), self.promp_noise_in_use(),
                self.band_scale, self.prior_correlation))
        return self._cache[1]

    def fit_learned_band(self, skill, fit_noise: bool) -> tuple[str, ...]:
        """kappa and gamma of ``skill`` (whose predictor this is) by leave-one-out
        (:func:`~teachable.band_fit.fit_band`), with the length scales and sigma_s^2 it
        chooses; the reasons the gate must not trust the result.

        A skill whose context is a point of its path (``context_phase``) passes through it
        whatever the fit, so it cannot drop the context: its error against the context-free
        mean through the same points says only whether the kernel adds to the via-points, and
        is no reason to distrust it."""
        m, needed = len(self.training), minimum_evidence(skill.n_context_dims)
        too_few = () if m >= needed else (
            f"{m} demonstrations: fewer than {needed} cannot show how the paths change with a "
            f"{skill.n_context_dims}-dimensional context",)
        if m < 3:
            self.set_band(skill.pseudo_count, 1.0)
            return too_few
        band = fit_band(skill, search_noise=fit_noise)
        call_gp(self.gp, self.gp.set_hyperparameters, band.kernel, band.noise)
        self.set_band(band.pseudo_count, band.band_scale)
        if band.uses_context or skill.context_phase is not None:
            return too_few
        return too_few + (f"the context does not predict the paths (leave-one-out path error "
                          f"{band.error_ratio:.2f}x the context-free mean's)",)

    # ------------------------------------------------------------------ one context
    def predict(self, context: np.ndarray) -> Prediction:
        """The unconditioned prediction for one checked context (data units)."""
        D = self.output_dims()
        n_basis = self.encoder.n_basis
        mean, variance = self.gp.predict(context[None, :], n_outputs=n_basis * D)
        s2 = float(variance[0])
        weight_mean = mean[0].reshape(n_basis, D)
        if self.training.standardization is not None:
            weight_mean = self.training.standardization.to_data(weight_mean)
        total = s2 + self.gp.noise_
        ratio = s2 / total if total > 0 else 1.0
        if self.thesis_model():
            norms = self.encoder.basis_sq_norms
            band = np.repeat((self.promp_noise + s2 * norms)[:, None], D, axis=1)
            predictive = np.repeat((self.promp_noise + total * norms)[:, None], D, axis=1)
            covariance = total * np.eye(n_basis * D)
            promp_noise = np.full(D, self.promp_noise)
        else:
            bands = self.bands()
            promp_noise = bands.promp_noise
            band = s2 * bands.quadratic + promp_noise[None, :]
            predictive = total * bands.quadratic + promp_noise[None, :]
            covariance = total * bands.scaled
        covariance.flags.writeable = False
        width = (default_width(n_basis) if self.encoder.width is None
                 else float(self.encoder.width))
        return Prediction(
            context=context, mean=self.encoder.decode(weight_mean), variance=band,
            predictive_variance=predictive,
            uncertainty=float(self.uncertainty_from_variance(variance)[0]),
            weight_mean=weight_mean, weight_variance=s2, basis=self.encoder.basis,
            predictive_weight_covariance=covariance, epistemic_ratio=ratio,
            observation_noise=promp_noise, basis_width=width)

    def sample_weights(self, prediction: Prediction, n_samples: int,
                       rng: np.random.Generator, predictive: bool) -> np.ndarray:
        """Weights drawn from ``prediction``'s mean path (or with ``predictive`` a new
        demonstration's) distribution, shape (n_samples, n_basis, n_dims)."""
        if self.thesis_model() and self.context_phase is None and not predictive:
            return (prediction.weight_mean[None]
                    + np.sqrt(prediction.weight_variance)
                    * rng.standard_normal((n_samples, *prediction.weight_mean.shape)))
        covariance = (prediction.predictive_weight_covariance if predictive
                      else prediction.weight_covariance)
        values, vectors = np.linalg.eigh(covariance)
        root = vectors * np.sqrt(np.maximum(values, 0.0))[None, :]
        draws = rng.standard_normal((n_samples, root.shape[0])) @ root.T
        return prediction.weight_mean[None] + draws.reshape(n_samples,
                                                            *prediction.weight_mean.shape)

    # ------------------------------------------------------------------ many contexts
    def uncertainty_from_variance(self, weight_variance: np.ndarray) -> np.ndarray:
        """``unc`` of each ``s^2``, shape (K,)."""
        if self.thesis_model():
            levels, counts = self.encoder.basis_sq_norm_levels
            return mean_step_std(weight_variance, levels, counts / self.encoder.n_steps,
                                 self.promp_noise, self.output_dims())
        bands = self.bands()
        return mean_step_std(weight_variance, bands.levels, bands.level_weights,
                             bands.constant, 1)

    def mean_paths(self, contexts, gp_means: np.ndarray) -> np.ndarray:
        """Mean trajectories, shape (K, n_steps, n_dims), of the GP's posterior means of the
        weights (K, n_basis * n_dims) in the GP's units: to data units, through the contexts
        (``context_phase``), decoded."""
        weights = np.asarray(gp_means, dtype=float).reshape(len(contexts), self.encoder.n_basis,
                                                           self.output_dims())
        if self.training.standardization is not None:
            weights = self.training.standardization.to_data(weights)
        weights = self.through_contexts(contexts, weights)
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights)

    def through_contexts(self, contexts, weights: np.ndarray) -> np.ndarray:
        """Mean weights (K, n_basis, n_dims) moved to pass through their contexts at
        ``context_phase`` (unchanged without it).

        The weight covariance of every context is ``s^2(c) B`` with one ``B``, so the via-point's
        gain ``B H^T (H B H^T)^-1`` is the same for every context: K contexts cost one gain and
        O(K P d)."""
        if self.context_phase is None or not len(self.training):
            return weights
        contexts = check_contexts(contexts, self.gp.X_.shape[1])
        K, n_basis, D = weights.shape
        reference = self.predict(self.training[0].context)
        H, gain = exact_gain(reference, self.context_phase, contexts.shape[1])
        flat = weights.reshape(K, n_basis * D)
        flat = flat + (contexts - flat @ H.T) @ gain.T
        return flat.reshape(K, n_basis, D)

    def candidate_set(self, contexts: np.ndarray, chunk_size: int) -> CandidateSet:
        """A candidate set of checked contexts that follows the GP."""
        return CandidateSet(self.gp, contexts, self._uncertainty_of, chunk_size=chunk_size)

    def _uncertainty_of(self, weight_variance) -> np.ndarray:
        return self.uncertainty_from_variance(np.atleast_1d(np.asarray(weight_variance, float)))


class ManyContextQueries:
    """What :class:`teachable.Skill` answers for many contexts at once, each a check of the
    contexts and a call of the skill's :class:`ContextPredictor` (its one host attribute,
    ``_predictor``)."""

    _predictor: ContextPredictor

    def weight_scale_matrix(self) -> np.ndarray:
        """``B`` in the model's units, shape (P, P): the identity for "isotropic", else the
        posterior mean ``E[B | Y]`` (recomputed when the data change)."""
        return self._predictor.bands().B

    # ------------------------------------------------------------------ many contexts
    def predict_mean(self, contexts) -> np.ndarray:
        """Mean trajectories for many contexts, shape (K, n_steps, n_dims), each equal to
        ``predict_model(c).mean`` (with ``context_phase``, through its context): a position
        skill's ``predict(c).mean``, a pose skill's tangent coordinates (its poses:
        :meth:`tangent_to_poses`)."""
        contexts = check_contexts(contexts, self._predictor.n_context_dims())
        mean, _ = self._predictor.gp.predict(contexts, n_outputs=self._predictor.n_outputs())
        return self._predictor.mean_paths(contexts, mean)

    def mean_paths(self, contexts, gp_means: np.ndarray) -> np.ndarray:
        """Mean trajectories, shape (K, n_steps, n_dims), from the GP's posterior means of the
        weights (K, n_basis * n_dims) as the GP holds them (standardized with ``normalize``),
        e.g. a :class:`~teachable.gp.candidates.CandidateSet`'s: to data units, through the
        contexts (``context_phase``), decoded."""
        return self._predictor.mean_paths(contexts, gp_means)

    def through_contexts(self, contexts, weights: np.ndarray) -> np.ndarray:
        """Mean weights moved to pass through their contexts at ``context_phase`` (the exact
        via-point of :meth:`Prediction.condition`; unchanged without ``context_phase``); one
        gain serves every context (:meth:`ContextPredictor.through_contexts`).

        Parameters
        ----------
        contexts : array-like, shape (K, n_context_dims)
        weights : ndarray, shape (K, n_basis, n_dims)
            Posterior mean weights, in data units.

        Returns
        -------
        ndarray, shape (K, n_basis, n_dims)
        """
        return self._predictor.through_contexts(contexts, weights)

    def weight_variance(self, contexts) -> np.ndarray:
        """``s^2(c)`` of each context, shape (K,) (no means, no T x T matrices)."""
        contexts = check_contexts(contexts, self._predictor.n_context_dims())
        return self._predictor.gp.predict(contexts, return_mean=False)[1]

    def uncertainty(self, contexts) -> np.ndarray:
        """``unc(c)`` of thesis §3.1.1 for K contexts, shape (K,), in O(K m^2 + K T).

        The mean over steps of the standard deviation of the predicted mean path (the
        ``variance`` band, not ``predictive_variance``): how well the skill knows what to do
        there, which is what the safety gate asks.

        Parameters
        ----------
        contexts : array-like, shape (K, n_context_dims)
        """
        return self._predictor.uncertainty_from_variance(self.weight_variance(contexts))

    def uncertainty_from_weight_variance(self, weight_variance) -> np.ndarray:
        """``unc`` for given ``s^2`` values, shape (K,) (for strategies that update s^2 in
        closed form before a demonstration is given).

        Parameters
        ----------
        weight_variance : float or array-like, shape (K,)
            ``s^2`` of each context: finite and >= 0.

        Raises
        ------
        ValueError
            For anything but a number or a non-empty 1-D array of finite numbers >= 0.
        """
        return self._predictor.uncertainty_from_variance(
            check_nonnegative_values(weight_variance, "weight_variance"))

    def candidate_set(self, contexts, chunk_size: int = 2048) -> CandidateSet:
        """Fixed candidate contexts whose scores follow this skill incrementally.

        The set keeps ``V = L^-1 K(C, X*)`` (m x K) between calls; after
        :meth:`add_demonstration` its ``uncertainty()`` costs O(K m + K T) instead of the
        O(K m^2 + K T) of :meth:`uncertainty`, with the same values (see
        :mod:`teachable.gp.candidates`). The caller owns the set (the skill keeps no
        reference to it); pass it to :meth:`add_demonstration` as ``candidates=`` when a
        demonstration answers one of its candidates.

        Parameters
        ----------
        contexts : array-like, shape (K, n_context_dims)
        chunk_size : int
            Candidates per block (bounds every temporary).

        Returns
        -------
        CandidateSet
            ``uncertainty()`` and ``weight_variance()``, shape (K,); also ``mean(n_outputs)``
            (model units), ``hypothetical_variance(j)``, ``variance_reduction()``,
            ``uncertainty_reduction()``.
        """
        contexts = check_contexts(contexts, self._predictor.n_context_dims())
        return self._predictor.candidate_set(contexts, chunk_size)
