"""The leave-one-out folds of :func:`teachable.band_fit.fit_band`, predicted for every kappa at
once.

Each fold is the skill without one item, its GP refactored with the mean's setting being
scored. What a fold predicts at the held-out item's context splits into a part that does not
depend on the learned band's strength kappa -- the GP's weight mean, ``s^2(c)``, the residual
scatter ``S`` and the prior's diagonal ``b0`` -- and the band, which does:

    E[B | Y](kappa) = (kappa diag(b0) + S) / (kappa + m - 1)

(:func:`teachable.gp.coregionalization.posterior_weight_covariance`). The first part is
computed once per fold; the band, and with ``context_phase`` the exact via-points (the mean
then depends on kappa through the gain), for all folds at once per kappa. The numbers are those
of ``fold.predict_model(context)`` with the band of kappa and gamma = 1 (the tests compare them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bands import spread_factor
from .basis import default_width
from .context_points import via_points
from .gp.coregionalization import diagonal_base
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


def _condition_all(covariances: np.ndarray, weight_means: np.ndarray, H: np.ndarray,
                   points: np.ndarray, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Every fold's weights conditioned on its exact via-point (``H w = point``), as
    :meth:`Prediction.condition` does; shapes (F, P, P) and (F, P)."""
    SH = covariances @ H.T                                             # (F, P, d)
    S = H @ SH                                                         # (F, d, d)
    values, vectors = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
    diagonals = np.abs(np.diagonal(covariances, axis1=1, axis2=2)).max(axis=1)
    scales = np.maximum(np.abs(S).max(axis=(1, 2)), diagonals)
    innovations = points - np.einsum("dp,fp->fd", H, weight_means)
    if np.any(values <= 1e-12 * np.maximum(scales, np.finfo(float).tiny)[:, None]):
        # a direction the prediction already fixes: the exact update (and its check) per fold
        updates = [_gaussian_update(c, H, np.zeros(H.shape[0]), v, phase)
                   for c, v in zip(covariances, innovations, strict=True)]
        gains = np.array([gain for gain, _ in updates])
        covariances = np.array([covariance for _, covariance in updates])
    else:
        inverses = (vectors / values[:, None, :]) @ np.swapaxes(vectors, 1, 2)
        gains = SH @ inverses                                          # (F, P, d)
        covariances = covariances - gains @ np.swapaxes(SH, 1, 2)
        covariances = 0.5 * (covariances + np.swapaxes(covariances, 1, 2))
    return covariances, weight_means + np.einsum("fpd,fd->fp", gains, innovations)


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
    outer = fixed.scales[:, :, None] * fixed.scales[:, None, :]
    diagonal = np.arange(fixed.bases.shape[1])
    answers = []
    for pseudo_count in pseudo_counts:
        kappa = float(pseudo_count)
        B = fixed.scatters.copy()
        B[:, diagonal, diagonal] += kappa * fixed.bases
        B /= kappa + (m - 1)
        scaled = spread * B * outer
        weight_means = fixed.weight_means
        if skill.context_phase is None:
            quadratic = np.maximum(_step_quadratics(basis, scaled, D), 0.0)
            variance = fixed.totals[:, None, None] * quadratic
        else:
            covariances = fixed.totals[:, None, None] * scaled
            for position, (phase, _) in enumerate(via_points(skill.context_phase,
                                                             fixed.contexts[0])):
                points = np.array([via_points(skill.context_phase, c)[position][1]
                                   for c in fixed.contexts])
                H = _via_point_rows(float(phase), n_basis, width, D,
                                    tuple(range(points.shape[1])))
                covariances, weight_means = _condition_all(covariances, weight_means, H,
                                                           points, float(phase))
            variance = np.maximum(_step_quadratics(basis, covariances, D), 0.0)
        predictive = variance + fixed.observations[:, None, :]
        parts = to_skill * np.maximum(predictive - fixed.observations[:, None, :], 0.0)
        means = basis @ weight_means.reshape(-1, n_basis, D)
        answers.append(FoldPredictions(fixed.truths, means, parts, fixed.observations))
    return answers
