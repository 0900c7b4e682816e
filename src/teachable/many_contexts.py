"""What a skill answers for many contexts at once (thesis §3.1.1, §3.2): mean paths, the
weights' posterior variance ``s^2(c)``, ``unc(c)``, and candidate sets that keep those scores
in step with every edit.

:class:`ManyContextsMixin` holds that part of :class:`teachable.Skill`: one scalar ``s^2`` per
context (the weights' covariance is ``s^2(c) B`` with one ``B``), so K contexts never build a
T x T matrix, and with ``context_phase`` one via-point gain moves every mean through its
context.
"""

from __future__ import annotations

import numpy as np

from ._validation import check_contexts
from .gp.candidates import CandidateSet
from .promp import mean_step_std

__all__ = ["ManyContextsMixin"]


class ManyContextsMixin:
    """Scores and mean paths of many contexts of a :class:`teachable.Skill` (the skill provides
    ``encoder``, ``gp``, ``promp_noise``, ``context_phase``, ``n_context_dims``,
    ``_demonstrations``, ``_standardization``, ``_thesis_model``, ``_bands``,
    ``_output_dims`` and ``_unconditioned_prediction``)."""

    def _uncertainty_from_variance(self, weight_variance: np.ndarray) -> np.ndarray:
        if self._thesis_model():
            levels, counts = self.encoder.basis_sq_norm_levels
            return mean_step_std(weight_variance, levels, counts / self.n_steps,
                                 self.promp_noise, self._output_dims())
        bands = self._bands()
        return mean_step_std(weight_variance, bands.levels, bands.level_weights,
                             bands.constant, 1)

    def predict_mean(self, contexts) -> np.ndarray:
        """Mean trajectories for many contexts, shape (K, n_steps, n_dims), each equal to
        ``predict_model(c).mean`` (with ``context_phase``, through its context): a position
        skill's ``predict(c).mean``, a pose skill's tangent coordinates (its poses:
        :meth:`tangent_to_poses`)."""
        contexts = check_contexts(contexts, self.n_context_dims)
        D = self._output_dims()
        mean, _ = self.gp.predict(contexts, n_outputs=self.n_basis * D)
        return self.mean_paths(contexts, mean)

    def mean_paths(self, contexts, gp_means: np.ndarray) -> np.ndarray:
        """Mean trajectories, shape (K, n_steps, n_dims), from the GP's posterior means of the
        weights (K, n_basis * n_dims) as the GP holds them (standardized with ``normalize``),
        e.g. a :class:`~teachable.gp.candidates.CandidateSet`'s: to data units, through the
        contexts (``context_phase``), decoded."""
        weights = np.asarray(gp_means, dtype=float).reshape(len(contexts), self.n_basis,
                                                           self._output_dims())
        if self._standardization is not None:
            weights = self._standardization.to_data(weights)
        weights = self.through_contexts(contexts, weights)
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights)

    def through_contexts(self, contexts, weights: np.ndarray) -> np.ndarray:
        """Mean weights moved to pass through their contexts at ``context_phase`` (the exact
        via-point of :meth:`Prediction.condition`; unchanged without ``context_phase``).

        The weight covariance of every context is ``s^2(c) B`` with one ``B``, so the via-point's
        gain ``B H^T (H B H^T)^-1`` is the same for every context: K contexts cost one gain and
        O(K P d).

        Parameters
        ----------
        contexts : array-like, shape (K, n_context_dims)
        weights : ndarray, shape (K, n_basis, n_dims)
            Posterior mean weights, in data units.

        Returns
        -------
        ndarray, shape (K, n_basis, n_dims)
        """
        if self.context_phase is None or not self._demonstrations:
            return weights
        contexts = check_contexts(contexts, self.n_context_dims)
        K, n_basis, D = weights.shape
        reference = self._unconditioned_prediction(self._demonstrations[0].context)
        H, gain = reference.exact_via_point_gain(self.context_phase, range(contexts.shape[1]))
        flat = weights.reshape(K, n_basis * D)
        flat = flat + (contexts - flat @ H.T) @ gain.T
        return flat.reshape(K, n_basis, D)

    def weight_variance(self, contexts) -> np.ndarray:
        """``s^2(c)`` of each context, shape (K,) (no means, no T x T matrices)."""
        contexts = check_contexts(contexts, self.n_context_dims)
        return self.gp.predict(contexts, return_mean=False)[1]

    def uncertainty(self, contexts) -> np.ndarray:
        """``unc(c)`` of thesis §3.1.1 for K contexts, shape (K,), in O(K m^2 + K T).

        The mean over steps of the standard deviation of the predicted mean path (the
        ``variance`` band, not ``predictive_variance``): how well the skill knows what to do
        there, which is what the safety gate asks.

        Parameters
        ----------
        contexts : array-like, shape (K, n_context_dims)
        """
        return self._uncertainty_from_variance(self.weight_variance(contexts))

    def uncertainty_from_weight_variance(self, weight_variance) -> np.ndarray:
        """``unc`` for given ``s^2`` values, shape (K,) (for strategies that update s^2 in
        closed form before a demonstration is given)."""
        return self._uncertainty_from_variance(np.atleast_1d(np.asarray(weight_variance, float)))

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
        contexts = check_contexts(contexts, self.n_context_dims)
        return CandidateSet(self.gp, contexts, self.uncertainty_from_weight_variance,
                            chunk_size=chunk_size)
