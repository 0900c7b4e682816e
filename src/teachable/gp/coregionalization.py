"""A learned covariance between all weights: the separable (matrix-normal) prior.

The thesis gives every weight the same kernel and no covariance between weights, so the weights'
posterior covariance is ``s^2(c) I`` and every band has the same shape. The separable prior of
intrinsic coregionalization keeps the kernel over contexts and adds a P x P covariance ``B`` over
the weights (all basis functions of all dimensions):

    Cov[w_p(c), w_q(c')] = k(c, c') B_pq,      Y ~ MN(1 m^T, K(C, C) + sigma_s^2 I, B)

so the posterior mean is the shared-kernel GP's, unchanged, and the posterior covariance of the
weights at c is ``s^2(c) B`` with the same scalar ``s^2(c)``: scoring candidates keeps its cost.

``B`` gets an inverse-Wishart prior with mean ``B0`` and the strength of ``kappa``
pseudo-demonstrations (``nu = P + 1 + kappa`` degrees of freedom, scale ``Psi = kappa B0``).
``B0 = diag(b0)^1/2 R diag(b0)^1/2``: each weight's variance ``b0`` from the data, and between
the weights of one dimension the correlation ``R_ij = rho^|i - j|`` of their basis functions'
distance (none across dimensions): a demonstration's deviation from the mean path is smooth,
so the weights of neighbouring basis functions move together, and a via-point (the goal of
``context_phase``) moves the whole path, not its last basis functions alone. ``rho = 0`` is the
diagonal ``diag(b0)``.
Integrating ``B`` out gives the matrix-t marginal likelihood (Gupta & Nagar, Matrix Variate
Distributions, Thm. 4.2.1), with ``S = Y_c^T A^-1 Y_c`` and ``A = K + sigma_s^2 I``:

    log p(Y) = log G_P((nu + m)/2) - log G_P(nu/2) - mP/2 log pi - P/2 log|A|
               + nu/2 log|Psi| - (nu + m)/2 log|Psi + S|

and the posterior mean of ``B`` is ``(kappa B0 + S) / (kappa + m)``: a shrinkage of the
maximum-likelihood ``S / m`` towards ``B0``, the more so the fewer demonstrations.
A new demonstration's weights at c then have covariance ``(s^2(c) + sigma_s^2) E[B | Y]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve
from scipy.special import digamma, multigammaln

from .._validation import check_nonnegative

__all__ = ["WeightCovariancePrior", "posterior_weight_covariance", "matrix_t_log_likelihood",
           "diagonal_base", "basis_correlation", "correlated_mean", "check_prior_correlation",
           "GOAL_PRIOR_CORRELATION"]


#: The ``prior_correlation`` a skill whose context is its goal (``context_phase=1.0``) should
#: use (``teachable import`` does): measured in ``docs/calibration.md``.
GOAL_PRIOR_CORRELATION = 0.95


def check_prior_correlation(value, weight_covariance: str) -> float:
    """``prior_correlation`` as a float in [0, 1), or ValueError naming it; only the learned
    covariance has a prior to correlate (the thesis' ``B = I`` has none)."""
    number = check_nonnegative(value, "prior_correlation")
    if not number < 1.0:
        raise ValueError(f"Expected prior_correlation in [0, 1), got {value!r}")
    if number and weight_covariance != "learned":
        raise ValueError(f"Expected prior_correlation 0 with weight_covariance "
                         f"{weight_covariance!r} (only 'learned' has a prior to correlate), "
                         f"got {value!r}")
    return number


def basis_correlation(n_weights: int, n_dims: int, correlation: float) -> np.ndarray:
    """``R``, shape (P, P), ``P = n_weights``: ``rho^|i - j|`` between the weights of basis
    functions i and j of one dimension, 0 across dimensions (weights flattened from
    (n_basis, n_dims), row-major)."""
    index = np.arange(n_weights)
    basis, dimension = index // n_dims, index % n_dims
    same = dimension[:, None] == dimension[None, :]
    return np.where(same, correlation ** np.abs(basis[:, None] - basis[None, :]), 0.0)


def correlated_mean(base: np.ndarray, n_dims: int, correlation: float) -> np.ndarray:
    """``B0 = diag(b0)^1/2 R diag(b0)^1/2`` of :func:`basis_correlation`, shape (..., P, P),
    for one ``base`` (P,) or a stack of them (..., P)."""
    root = np.sqrt(base)
    R = basis_correlation(base.shape[-1], n_dims, correlation)
    return root[..., :, None] * R * root[..., None, :]


@dataclass(frozen=True)
class WeightCovariancePrior:
    """The inverse-Wishart prior of the weight covariance ``B``.

    Attributes
    ----------
    base : ndarray, shape (P,)
        ``b0``, the prior mean's diagonal (positive).
    pseudo_count : float
        ``kappa > 0``: how many demonstrations the prior weighs.
    correlation : float
        ``rho`` in [0, 1) of :func:`basis_correlation` (0: the prior mean is ``diag(b0)``).
    n_dims : int
        D, to tell the dimensions of the flattened weights apart.
    """

    base: np.ndarray
    pseudo_count: float
    correlation: float = 0.0
    n_dims: int = 1

    @classmethod
    def from_outputs(cls, Y_centred: np.ndarray, pseudo_count: float, n_dims: int = 1,
                     correlation: float = 0.0) -> WeightCovariancePrior:
        """The prior whose mean has the data's diagonal (:func:`diagonal_base`) and the
        basis functions' correlation ``rho`` within each of the ``n_dims`` dimensions."""
        return cls(diagonal_base(Y_centred), pseudo_count, float(correlation), int(n_dims))

    def mean_matrix(self) -> np.ndarray:
        """``B0``, shape (P, P)."""
        if self.correlation == 0.0:
            return np.diag(self.base)
        return correlated_mean(self.base, self.n_dims, self.correlation)

    def log_det_mean(self) -> float:
        """``log |B0|``: an AR(1) correlation of n basis functions has determinant
        ``(1 - rho^2)^(n - 1)`` per dimension."""
        n_basis = self.base.size // self.n_dims
        return float(np.sum(np.log(self.base))
                     + self.n_dims * (n_basis - 1) * np.log1p(-self.correlation ** 2))


def diagonal_base(Y_centred: np.ndarray, floor: float = 1e-6) -> np.ndarray:
    """The prior mean's diagonal from the data: each weight's mean square about the prior mean.

    Parameters
    ----------
    Y_centred : ndarray, shape (m, P)
        Training weights minus the prior mean.
    floor : float
        Relative floor: no entry below ``floor`` times the mean entry (so that weights that never
        vary keep a positive variance).

    Returns
    -------
    base : ndarray, shape (P,)
        With fewer than two rows, or data that never vary, all ones (the thesis' ``B = I``).
    """
    if Y_centred.shape[0] < 2:
        return np.ones(Y_centred.shape[1])
    base = np.einsum("mp,mp->p", Y_centred, Y_centred) / Y_centred.shape[0]
    level = float(base.mean())
    if not np.isfinite(level) or level <= 0.0:
        return np.ones(Y_centred.shape[1])
    return np.maximum(base, floor * level)


def posterior_weight_covariance(scatter: np.ndarray, n_samples: int,
                                prior: WeightCovariancePrior) -> np.ndarray:
    """``E[B | Y] = (kappa B0 + S) / (kappa + m)``, shape (P, P).

    Parameters
    ----------
    scatter : ndarray, shape (P, P)
        ``S = Y_c^T A^-1 Y_c``.
    n_samples : int
        m.
    prior : WeightCovariancePrior
    """
    kappa = float(prior.pseudo_count)
    if prior.correlation == 0.0:
        out = scatter.copy()
        out[np.diag_indices_from(out)] += kappa * prior.base
    else:
        out = scatter + kappa * prior.mean_matrix()
    out /= kappa + n_samples
    return out


def _multidigamma(x: float, p: int) -> float:
    """d/dx log G_p(x) = sum_{j=1..p} digamma(x + (1 - j)/2)."""
    return float(digamma(x + 0.5 * (1 - np.arange(1, p + 1))).sum())


def matrix_t_log_likelihood(L: np.ndarray, Y_centred: np.ndarray, prior: WeightCovariancePrior,
                            dA: np.ndarray | None = None, fit_pseudo_count: bool = False):
    """The matrix-t log marginal likelihood of the module docstring, and its gradient.

    Parameters
    ----------
    L : ndarray, shape (m, m)
        Lower Cholesky factor of ``A = K + sigma_s^2 I``.
    Y_centred : ndarray, shape (m, P)
    prior : WeightCovariancePrior
    dA : ndarray, shape (m, m, n_theta), optional
        Derivatives of ``A`` with respect to each log-hyperparameter; if given, the gradient
        with respect to them is returned (followed by ``d/d log kappa`` if
        ``fit_pseudo_count``).
    fit_pseudo_count : bool

    Returns
    -------
    value : float
    gradient : ndarray, shape (n_theta [+ 1],)
        Only if ``dA`` is given.
    """
    m, P = Y_centred.shape
    kappa = float(prior.pseudo_count)
    nu = P + 1.0 + kappa
    alpha = cho_solve((L, True), Y_centred)                 # A^-1 Y_c, (m, P)
    B0 = prior.mean_matrix()
    M = Y_centred.T @ alpha + kappa * B0                    # S + Psi
    M_factor = np.linalg.cholesky(M)
    log_det_M = 2.0 * np.sum(np.log(np.diag(M_factor)))
    log_det_psi = P * np.log(kappa) + prior.log_det_mean()
    value = (multigammaln(0.5 * (nu + m), P) - multigammaln(0.5 * nu, P)
             - 0.5 * m * P * np.log(np.pi) - P * np.sum(np.log(np.diag(L)))
             + 0.5 * nu * log_det_psi - 0.5 * (nu + m) * log_det_M)
    if dA is None:
        return float(value)
    # d/dtheta_j = 1/2 tr(((nu + m) alpha M^-1 alpha^T - P A^-1) dA_j)
    W = cho_solve((M_factor, True), alpha.T)                # M^-1 alpha^T, (P, m)
    inner = (nu + m) * (alpha @ W) - P * cho_solve((L, True), np.eye(m))
    gradient = 0.5 * np.einsum("ij,jik->k", inner, dA)
    if fit_pseudo_count:
        trace = float(np.sum(cho_solve((M_factor, True), np.eye(P)) * B0))
        d_kappa = (0.5 * _multidigamma(0.5 * (nu + m), P) - 0.5 * _multidigamma(0.5 * nu, P)
                   + 0.5 * log_det_psi + 0.5 * nu * P / kappa - 0.5 * log_det_M
                   - 0.5 * (nu + m) * trace)                # tr(M^-1 B0)
        gradient = np.append(gradient, kappa * d_kappa)
    return float(value), gradient
