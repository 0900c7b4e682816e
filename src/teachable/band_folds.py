"""The leave-one-out folds of :func:`teachable.band_fit.fit_band`, predicted for every kappa at
once.

Each fold is the skill without one item, its GP refactored with the mean's setting being
scored. What a fold predicts at the held-out item's context splits into a part that does not
depend on the learned band's strength kappa -- the GP's weight mean, ``s^2(c)``, the residual
scatter ``S`` and the prior's mean ``B0`` (its diagonal ``b0`` and the basis functions'
correlation) -- and the band, which does:

    E[B | Y](kappa) = (kappa B0 + S) / (kappa + m - 1)

(:func:`teachable.gp.coregionalization.posterior_weight_covariance`). The first part is
computed once per fold and setting. The predictive weight covariance is then linear in kappa
up to a scalar (:class:`_Band`), so its per-step quadratic forms and its products with the
exact via-points' rows (with ``context_phase``: the mean then depends on kappa through the
gain) are formed once, and each kappa costs a K x K solve per fold. The numbers are those of
``fold.predict_model(context)`` with the band of kappa and gamma = 1, to round-off (the tests
compare them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bands import spread_factor
from .basis import default_width
from .context_points import via_points
from .gp.coregionalization import correlated_mean, diagonal_base
from .prediction import _gaussian_update, _via_point_rows

__all__ = ["FoldPredictions", "fold_predictions"]


@dataclass(frozen=True)
class FoldPredictions:
    """Every held-out item's path and its fold's prediction at one kappa.

    Attributes
    ----------
    truths, means : ndarray, shape (n_folds, n_steps, n_dims)
        The held-out paths on the phase grid and the predicted mean paths.
    parts : ndarray, shape (n_folds, n_steps, n_dims)
        The predictive band's part that scales with gamma, expressed with the whole skill's
        spread factor (m instead of m - 1 demonstrations estimate B).
    observations : ndarray, shape (n_folds, n_dims)
        sigma_ProMP,d^2 in data units.
    """

    truths: np.ndarray
    means: np.ndarray
    parts: np.ndarray
    observations: np.ndarray


@dataclass(frozen=True)
class _Fixed:
    """The kappa-independent part of every fold's prediction (stacked over the folds)."""

    truths: np.ndarray          # (F, T, D)
    weight_means: np.ndarray    # (F, P), data units, flattened (n_basis, D) row-major
    totals: np.ndarray          # (F,), s^2(c) + sigma_s^2
    scatters: np.ndarray        # (F, P, P), S in the model's units
    bases: np.ndarray           # (F, P), b0
    scales: np.ndarray          # (F, P), sigma_d tiled over the basis functions
    observations: np.ndarray    # (F, D)
    contexts: list


def _fixed_parts(skill, held: list) -> _Fixed:
    parts: dict[str, list] = {name: [] for name in _Fixed.__dataclass_fields__}
    for index, fold in held:
        predictor = fold._predictor
        gp = predictor.gp
        n_basis, D = predictor.encoder.n_basis, predictor.output_dims()
        demonstration = skill.demonstrations[index]
        mean, variance = gp.predict(demonstration.context[None, :], n_outputs=n_basis * D)
        weight_mean = mean[0].reshape(n_basis, D)
        if predictor.training.standardization is not None:
            weight_mean = predictor.training.standardization.to_data(weight_mean)
        data_scale = predictor.data_scale()
        parts["truths"].append(demonstration.trajectory)
        parts["weight_means"].append(weight_mean.ravel())
        parts["totals"].append(float(variance[0]) + gp.noise_)
        parts["scatters"].append(gp.residual_scatter())
        parts["bases"].append(diagonal_base(gp.centred_outputs()))
        parts["scales"].append(np.tile(data_scale, n_basis))
        parts["observations"].append(predictor.promp_noise_in_use() * data_scale ** 2)
        parts["contexts"].append(demonstration.context)
    return _Fixed(**{name: (values if name == "contexts" else np.array(values))
                     for name, values in parts.items()})


def _step_quadratics(basis: np.ndarray, covariances: np.ndarray, n_dims: int) -> np.ndarray:
    """``phi_t^T Sigma_dd phi_t`` of every covariance (F, P, P), shape (F, n_steps, n_dims)
    (:func:`teachable.prediction._step_quadratic` for a stack)."""
    out = np.empty((covariances.shape[0], basis.shape[0], n_dims))
    for d in range(n_dims):
        block = covariances[:, d::n_dims, d::n_dims]
        out[:, :, d] = np.einsum("ftn,tn->ft", basis @ block, basis)
    return out


def _joint_rows(context_phase, contexts: list, n_basis: int, width: float, n_dims: int):
    """The stacked rows ``H`` (K, P) of every exact via-point of ``context_phase`` and each
    fold's points ``H w`` must meet, shape (F, K): conditioning on them jointly equals one
    after the other (:meth:`Prediction.exact_via_point_gain`)."""
    first = via_points(context_phase, contexts[0])
    H = np.vstack([_via_point_rows(float(phase), n_basis, width, n_dims,
                                   tuple(range(point.shape[0]))) for phase, point in first])
    points = np.array([np.concatenate([point for _, point in via_points(context_phase, c)])
                       for c in contexts])
    return H, points, float(first[0][0])


def _one_at_a_time(covariances, weight_means, H, innovations, phase):
    """The exact update per fold (:func:`teachable.prediction._gaussian_update`, with its check
    of a direction a fold already fixes): gains (F, P, K) and covariances (F, P, P)."""
    updates = [_gaussian_update(c, H, np.zeros(H.shape[0]), v, phase)
               for c, v in zip(covariances, innovations, strict=True)]
    return np.array([gain for gain, _ in updates]), np.array([c for _, c in updates])


class _Band:
    """A setting's folds, the band in two parts linear in kappa: with ``c = (s^2 + sigma_s^2)
    / (kappa + m - 1)`` the predictive weight covariance is ``c (A + kappa A0)`` (``A`` the
    spread scatter in data units, ``A0`` the prior's mean: its diagonal ``a`` and, with a
    correlation, the full matrix), so its step quadratics and its products with the
    via-points' rows are computed once, and each kappa costs O(F P K)."""

    def __init__(self, fixed: _Fixed, basis: np.ndarray, spread: float, rows,
                 correlation: float = 0.0) -> None:
        F, P = fixed.bases.shape
        self.fixed, self.basis = fixed, basis
        self.n_basis, self.n_dims = basis.shape[1], P // basis.shape[1]
        outer = fixed.scales[:, :, None] * fixed.scales[:, None, :]
        self.scatter = spread * fixed.scatters * outer
        self.prior = spread * fixed.bases * fixed.scales ** 2           # the diagonal a
        self.prior_full = None
        if correlation:
            self.prior_full = correlated_mean(self.prior, self.n_dims, correlation)
            self.q_prior = _step_quadratics(basis, self.prior_full, self.n_dims)
        else:
            self.q_prior = (basis ** 2) @ self.prior.reshape(F, self.n_basis, self.n_dims)
        self.q_scatter = _step_quadratics(basis, self.scatter, self.n_dims)
        self.rows = rows
        if rows is not None:
            H, points, _ = rows
            self.SH_scatter = self.scatter @ H.T                       # (F, P, K)
            self.SH_prior = (self.prior[:, :, None] * H.T[None] if self.prior_full is None
                             else self.prior_full @ H.T)
            self.HSH_scatter, self.HSH_prior = H @ self.SH_scatter, H @ self.SH_prior
            self.innovations = points - fixed.weight_means @ H.T       # (F, K)

    def at(self, kappa: float, m_fold: int) -> tuple[np.ndarray, np.ndarray]:
        """The mean weights (F, P) and the predictive band less sigma_ProMP^2 (F, T, D)."""
        c = self.fixed.totals / (kappa + m_fold)
        quadratic = self.q_scatter + kappa * self.q_prior
        if self.rows is None:
            return self.fixed.weight_means, self.fixed.totals[:, None, None] * np.maximum(
                quadratic / (kappa + m_fold), 0.0)
        H, _, phase = self.rows
        SH = c[:, None, None] * (self.SH_scatter + kappa * self.SH_prior)
        S = c[:, None, None] * (self.HSH_scatter + kappa * self.HSH_prior)
        values, vectors = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
        diagonals = c * np.abs(np.diagonal(self.scatter, axis1=1, axis2=2)
                               + kappa * self.prior).max(axis=1)
        scales = np.maximum(np.abs(S).max(axis=(1, 2)), diagonals)
        if np.any(values <= 1e-12 * np.maximum(scales, np.finfo(float).tiny)[:, None]):
            covariances = c[:, None, None] * self.scatter
            if self.prior_full is None:
                index = np.arange(self.prior.shape[1])
                covariances[:, index, index] += (c[:, None] * kappa) * self.prior
            else:
                covariances += (c * kappa)[:, None, None] * self.prior_full
            gains, covariances = _one_at_a_time(covariances, self.fixed.weight_means, H,
                                                self.innovations, phase)
            variance = np.maximum(_step_quadratics(self.basis, covariances, self.n_dims), 0.0)
        else:
            gains = SH @ ((vectors / values[:, None, :]) @ np.swapaxes(vectors, 1, 2))
            shape = (-1, self.n_basis, self.n_dims, H.shape[0])
            taken = np.einsum("tn,fndk->ftdk", self.basis, gains.reshape(shape)) * np.einsum(
                "tn,fndk->ftdk", self.basis, SH.reshape(shape))
            variance = np.maximum(c[:, None, None] * quadratic - taken.sum(axis=3), 0.0)
        means = self.fixed.weight_means + np.einsum("fpk,fk->fp", gains, self.innovations)
        return means, variance


def fold_predictions(skill, held: list, pseudo_counts) -> list[FoldPredictions]:
    """Every held-out item's fold prediction, one :class:`FoldPredictions` per kappa.

    Parameters
    ----------
    skill : Skill
        With ``weight_covariance="learned"`` and at least three demonstrations.
    held : list of (int, Skill)
        ``(index, the skill without item index)``, each fold's GP set to the mean's setting.
    pseudo_counts : sequence of float
        The kappa values.
    """
    m = skill.n_demonstrations
    encoder = held[0][1]._predictor.encoder
    basis, n_basis = encoder.basis, encoder.n_basis
    width = default_width(n_basis) if encoder.width is None else float(encoder.width)
    fixed = _fixed_parts(skill, held)
    D = fixed.observations.shape[1]
    spread = spread_factor(m - 1, "learned")
    to_skill = spread_factor(m, "learned") / spread
    rows = (None if skill.context_phase is None else
            _joint_rows(skill.context_phase, fixed.contexts, n_basis, width, D))
    band = _Band(fixed, basis, spread, rows, skill.prior_correlation)
    observations = fixed.observations[:, None, :]
    answers = []
    for pseudo_count in pseudo_counts:
        weight_means, variance = band.at(float(pseudo_count), m - 1)
        # the band less sigma_ProMP^2, as (predictive - observation) of a Prediction
        parts = to_skill * np.maximum(variance + observations - observations, 0.0)
        means = basis @ weight_means.reshape(-1, n_basis, D)
        answers.append(FoldPredictions(fixed.truths, means, parts, fixed.observations))
    return answers
