"""The weights' covariance of a skill and the per-step bands it gives (thesis §3.1, Sigma_tau).

The weights' posterior covariance at a context c is ``s^2(c)`` times one P x P matrix for every
context: the identity in the thesis' model, the learned ``E[B | Y]``
(:mod:`teachable.gp.coregionalization`) otherwise, widened by :func:`spread_factor` and scaled to
data units. :class:`Bands` holds that matrix per unit of ``s^2``, its per-step quadratic forms
``phi_t^T Sigma_dd phi_t`` and the levels with which :func:`teachable.promp.mean_step_std`
scores many ``s^2`` at once: ``unc(s^2) = mean_t sqrt(sum_d sigma_ProMP,d^2 + s^2 a_t)`` with
``a_t = sum_d phi_t^T Sigma_dd phi_t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gp.coregionalization import (
    WeightCovariancePrior,
    posterior_weight_covariance,
)
from .gp.regressor import SharedKernelGP
from .prediction import _step_quadratic
from .promp import distinct_levels

__all__ = ["Bands", "compute_bands", "spread_factor"]


def spread_factor(n_samples: int, weight_covariance: str) -> float:
    """How much wider a new demonstration's weights spread than ``E[B | Y]`` says, because
    ``B`` is estimated from m demonstrations: a Student-t with m - 1 degrees of freedom has
    (m - 1) / (m - 3) times the variance of its Gaussian (the matrix-t's own count, kappa + m +
    2, would count the data-derived prior mean as kappa more demonstrations). 1 for the
    thesis' fixed ``B = I``; capped at 3 below four demonstrations."""
    if weight_covariance == "isotropic":
        return 1.0
    if n_samples < 4:
        return 3.0
    return (n_samples - 1.0) / (n_samples - 3.0)


@dataclass(frozen=True)
class Bands:
    """The skill's covariance structure for its current data.

    Attributes
    ----------
    B : ndarray, shape (P, P)
        In the model's units (the identity for "isotropic").
    scaled : ndarray, shape (P, P)
        The weights' covariance per unit of ``s^2`` in data units.
    quadratic : ndarray, shape (n_steps, n_dims)
        ``phi_t^T scaled_dd phi_t``.
    promp_noise : ndarray, shape (n_dims,)
        sigma_ProMP,d^2 in data units.
    levels, level_weights : ndarray, shape (L,)
        The distinct ``a_t`` and their shares of the steps.
    constant : float
        ``sum_d sigma_ProMP,d^2``.
    """

    B: np.ndarray
    scaled: np.ndarray
    quadratic: np.ndarray
    promp_noise: np.ndarray
    levels: np.ndarray
    level_weights: np.ndarray
    constant: float


def compute_bands(gp: SharedKernelGP, basis: np.ndarray, n_dims: int, weight_covariance: str,
                  pseudo_count: float, data_scale: np.ndarray,
                  promp_noise: np.ndarray, band_scale: float = 1.0,
                  correlation: float = 0.0) -> Bands:
    """The :class:`Bands` of a skill.

    Parameters
    ----------
    gp : SharedKernelGP
        The skill's GP (its outputs in the model's units).
    basis : ndarray, shape (n_steps, n_basis)
    n_dims : int
    weight_covariance : {"isotropic", "learned"}
    pseudo_count : float
        kappa of the learned covariance's prior.
    data_scale : ndarray, shape (n_dims,)
        sigma_d of the standardization (ones without).
    promp_noise : ndarray, shape (n_dims,)
        sigma_ProMP,d^2 in the model's units.
    band_scale : float
        gamma.
    correlation : float
        rho of the prior's basis-function correlation
        (:class:`~teachable.gp.coregionalization.WeightCovariancePrior`).
    """
    n_steps, n_basis = basis.shape
    m = gp.n_samples
    if weight_covariance == "isotropic" or m == 0:
        B = np.eye(n_basis * n_dims)
    else:
        prior = WeightCovariancePrior.from_outputs(gp.centred_outputs(), pseudo_count, n_dims,
                                                   correlation)
        B = posterior_weight_covariance(gp.residual_scatter(), m, prior)
    scale = np.tile(data_scale, n_basis)
    factor = band_scale * spread_factor(m, weight_covariance)
    scaled = factor * B * scale[:, None] * scale[None, :]
    quadratic = np.maximum(_step_quadratic(basis, scaled, n_dims), 0.0)
    promp_noise_data = promp_noise * data_scale ** 2
    levels, counts = distinct_levels(quadratic.sum(axis=1))
    return Bands(B, scaled, quadratic, promp_noise_data, levels, counts / n_steps,
                 float(promp_noise_data.sum()))

