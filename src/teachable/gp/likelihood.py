"""The marginal likelihood of a :class:`~teachable.gp.regressor.SharedKernelGP` and its fit.

``log p(Y)`` sums over all P outputs (thesis §3.1: every weight is an output with the shared
kernel); with a :class:`~teachable.gp.coregionalization.WeightCovariancePrior` it is the
matrix-t likelihood of the learned weight covariance. Both come with their gradients
(Rasmussen & Williams eq. 5.9), which L-BFGS-B uses to fit the hyperparameters.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import cho_solve
from scipy.optimize import minimize

from .._validation import check_random_state
from .coregionalization import WeightCovariancePrior, matrix_t_log_likelihood

__all__ = ["LikelihoodMixin", "HyperparameterFit", "NOISE_BOUNDS", "PSEUDO_COUNT_BOUNDS"]

#: Default bounds of the noise when it is fitted by marginal likelihood.
NOISE_BOUNDS = (1e-10, 1e2)

#: Default bounds of the weight prior's pseudo-count when it is fitted.
PSEUDO_COUNT_BOUNDS = (1e-2, 1e4)


class LikelihoodMixin:
    """The likelihood methods of :class:`~teachable.gp.regressor.SharedKernelGP` (it provides
    ``_kernel``, ``_noise``, ``_input_scale``, ``X_``, ``Y_``, ``noise_scale_``,
    ``mean_vector()`` and ``set_hyperparameters()``)."""

    def hyperparameter_names(self, fit_noise: bool = False,
                             fit_pseudo_count: bool = False) -> list[str]:
        """Names of the entries of the log-hyperparameter vector ``theta``: the kernel's free
        hyperparameters (one per element, ``k2__length_scale[1]``), then ``noise`` and
        ``pseudo_count`` if fitted."""
        names = []
        for hyperparameter in self._kernel.hyperparameters:
            if hyperparameter.fixed:
                continue
            if hyperparameter.n_elements == 1:
                names.append(hyperparameter.name)
            else:
                names += [f"{hyperparameter.name}[{i}]"
                          for i in range(hyperparameter.n_elements)]
        return names + (["noise"] if fit_noise else []) + (
            ["pseudo_count"] if fit_pseudo_count else [])

    def _theta(self, fit_noise: bool, prior: WeightCovariancePrior | None = None,
               fit_pseudo_count: bool = False) -> np.ndarray:
        theta = self._kernel.theta
        if fit_noise:
            theta = np.append(theta, np.log(max(self._noise, 1e-300)))
        if fit_pseudo_count:
            theta = np.append(theta, np.log(prior.pseudo_count))
        return theta

    def log_marginal_likelihood(self, theta: np.ndarray | None = None, eval_gradient: bool = False,
                                fit_noise: bool = False,
                                weight_prior: WeightCovariancePrior | None = None,
                                fit_pseudo_count: bool = False):
        """Log marginal likelihood of all P outputs.

        Without ``weight_prior`` (the thesis' model, ``B = I``):
        ``log p(Y) = -1/2 tr(Y_c^T A^-1 Y_c) - P/2 log|A| - m P/2 log 2 pi`` with ``Y_c`` the
        outputs minus the prior mean (for "mean" the data mean is held fixed at its value).
        With it, the matrix-t likelihood of the learned weight covariance
        (:func:`.coregionalization.matrix_t_log_likelihood`).

        Parameters
        ----------
        theta : ndarray, optional
            Log-hyperparameters: ``kernel_.theta``, then ``log(noise)`` if ``fit_noise``, then
            ``log(pseudo_count)`` if ``fit_pseudo_count``. Default: the current ones.
        eval_gradient : bool
            Also return the gradient with respect to ``theta``.
        fit_noise : bool
            Whether ``theta`` includes ``log(noise)``.
        weight_prior : WeightCovariancePrior, optional
            The inverse-Wishart prior of the learned weight covariance.
        fit_pseudo_count : bool
            Whether ``theta`` ends with ``log(pseudo_count)`` (needs ``weight_prior``).
        """
        if self.n_samples == 0:
            raise ValueError("the log marginal likelihood needs data: add a demonstration first")
        if fit_pseudo_count and weight_prior is None:
            raise ValueError("fit_pseudo_count needs a weight_prior")
        theta = (self._theta(fit_noise, weight_prior, fit_pseudo_count) if theta is None
                 else np.asarray(theta, dtype=float))
        kernel, noise, weight_prior = self._unpack(theta, fit_noise, weight_prior,
                                                   fit_pseudo_count)
        X = self.X_ if self._input_scale is None else self.X_ / self._input_scale
        Y = self.centred_outputs()
        m, P = Y.shape
        if eval_gradient:
            K, K_gradient = kernel(X, eval_gradient=True)
        else:
            K = kernel(X)
        scale = self.noise_scale_
        A = K + noise * np.diag(scale)
        failed = (-np.inf, np.zeros_like(theta)) if eval_gradient else -np.inf
        try:
            L = np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            return failed
        if weight_prior is not None:
            if eval_gradient and fit_noise:
                K_gradient = np.concatenate([K_gradient, noise * np.diag(scale)[:, :, None]],
                                            axis=2)
            try:
                return matrix_t_log_likelihood(L, Y, weight_prior,
                                               K_gradient if eval_gradient else None,
                                               fit_pseudo_count)
            except np.linalg.LinAlgError:
                return failed
        return _isotropic_log_likelihood(L, Y, K_gradient if eval_gradient else None,
                                         (noise, scale) if fit_noise else None)

    def _unpack(self, theta: np.ndarray, fit_noise: bool,
                weight_prior: WeightCovariancePrior | None, fit_pseudo_count: bool):
        """The kernel, sigma_s^2 and weight prior that ``theta`` stands for."""
        n_kernel = len(self._kernel.theta)
        kernel = self._kernel.clone_with_theta(theta[:n_kernel])
        noise = float(np.exp(theta[n_kernel])) if fit_noise else self._noise
        if fit_pseudo_count:
            weight_prior = replace(weight_prior, pseudo_count=float(np.exp(theta[-1])))
        return kernel, noise, weight_prior

    def _default_bounds(self, fit_noise: bool, fit_pseudo_count: bool) -> np.ndarray:
        """The kernel's own bounds, then :data:`NOISE_BOUNDS` and :data:`PSEUDO_COUNT_BOUNDS`
        (log space), shape (n_theta, 2)."""
        parts = [self._kernel.bounds.reshape(-1, 2)]
        if fit_noise:
            parts.append(np.log([NOISE_BOUNDS]))
        if fit_pseudo_count:
            parts.append(np.log([PSEUDO_COUNT_BOUNDS]))
        return np.vstack(parts)

    def fit_hyperparameters(self, fit_noise: bool = True, n_restarts: int = 0,
                            random_state: int | np.random.Generator | None = None, *,
                            bounds: np.ndarray | None = None, starts=(),
                            weight_prior: WeightCovariancePrior | None = None,
                            fit_pseudo_count: bool = False,
                            log_prior=None) -> HyperparameterFit:
        """Maximise the log marginal likelihood over the kernel's free hyperparameters (and the
        noise, and the weight prior's pseudo-count) with L-BFGS-B; refactor with the optimum.

        Parameters
        ----------
        fit_noise : bool
            Also fit sigma_s^2.
        n_restarts : int
            Further starts drawn uniformly (in log space) within the bounds.
        random_state : int or Generator, optional
            Seeds the restarts.
        bounds : ndarray, shape (n_theta, 2), optional
            Bounds of the log-hyperparameters in the order of :meth:`hyperparameter_names`
            (default: the kernel's own, :data:`NOISE_BOUNDS`, :data:`PSEUDO_COUNT_BOUNDS`).
        starts : sequence of ndarray, shape (n_theta,)
            Starting points tried besides the current hyperparameters (clipped into the bounds).
        weight_prior : WeightCovariancePrior, optional
            Fit the matrix-t likelihood of the learned weight covariance.
        fit_pseudo_count : bool
            Also fit the prior's pseudo-count.
        log_prior : callable, optional
            ``log_prior(theta) -> (value, gradient)``, a hyperprior added to the likelihood
            (the fit is then a maximum a posteriori).

        Returns
        -------
        HyperparameterFit
            The optimum, its bounds and the names of its entries.
        """
        if self.n_samples == 0:
            raise ValueError("fit_hyperparameters needs data: add a demonstration first")
        rng = check_random_state(random_state)
        names = self.hyperparameter_names(fit_noise, fit_pseudo_count)
        bounds = (self._default_bounds(fit_noise, fit_pseudo_count) if bounds is None
                  else np.asarray(bounds, dtype=float).reshape(-1, 2))
        if len(bounds) != len(names):
            raise ValueError(f"Expected bounds with shape ({len(names)}, 2), got {bounds.shape}")
        current = self._theta(fit_noise, weight_prior, fit_pseudo_count)
        if len(names) == 0:
            value = self.log_marginal_likelihood(weight_prior=weight_prior)
            return HyperparameterFit(value, current, bounds, names)

        def objective(theta):
            return self._negative_log_posterior(theta, fit_noise, weight_prior,
                                                fit_pseudo_count, log_prior)

        candidates = [current, *[np.asarray(start, dtype=float) for start in starts]]
        candidates = [np.clip(start, bounds[:, 0], bounds[:, 1]) for start in candidates]
        candidates += [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(n_restarts)]
        best = min((minimize(objective, start, jac=True, method="L-BFGS-B", bounds=bounds)
                    for start in candidates), key=lambda result: result.fun)
        n_kernel = len(self._kernel.theta)
        kernel = self._kernel.clone_with_theta(best.x[:n_kernel])
        noise = float(np.exp(best.x[n_kernel])) if fit_noise else None
        self.set_hyperparameters(kernel=kernel, noise=noise)
        return HyperparameterFit(float(-best.fun), best.x.copy(), bounds, names)

    def _negative_log_posterior(self, theta, fit_noise, weight_prior, fit_pseudo_count,
                                log_prior):
        """The optimiser's objective and its gradient: minus the LML (plus ``log_prior``);
        1e25 where the kernel matrix fails."""
        value, gradient = self.log_marginal_likelihood(theta, True, fit_noise, weight_prior,
                                                       fit_pseudo_count)
        if not np.isfinite(value):
            return 1e25, np.zeros_like(theta)
        if log_prior is not None:
            prior, prior_gradient = log_prior(theta)
            value, gradient = value + prior, gradient + prior_gradient
        return -value, -gradient


def _isotropic_log_likelihood(L: np.ndarray, Y: np.ndarray, K_gradient: np.ndarray | None,
                              noise: tuple[float, np.ndarray] | None):
    """``-1/2 tr(Y^T A^-1 Y) - P/2 log|A| - m P/2 log 2 pi`` from the factor L of A, and with
    ``K_gradient`` its gradient (then that of ``log noise`` too if ``noise``, the pair
    (sigma_s^2, each item's noise scale), is given)."""
    m, P = Y.shape
    alpha = cho_solve((L, True), Y)
    value = (-0.5 * np.sum(Y * alpha) - P * np.sum(np.log(np.diag(L)))
             - 0.5 * m * P * np.log(2 * np.pi))
    if K_gradient is None:
        return float(value)
    # d/dtheta_j = 1/2 tr((alpha alpha^T - P A^-1) dA/dtheta_j)   (Rasmussen & Williams 5.9)
    inner = alpha @ alpha.T - P * cho_solve((L, True), np.eye(m))
    gradient = 0.5 * np.einsum("ij,jik->k", inner, K_gradient)
    if noise is not None:
        level, scale = noise
        gradient = np.append(gradient, 0.5 * level * np.sum(np.diag(inner) * scale))
    return float(value), gradient


@dataclass(frozen=True)
class HyperparameterFit:
    """The result of :meth:`SharedKernelGP.fit_hyperparameters`.

    Attributes
    ----------
    log_marginal_likelihood : float
    theta : ndarray, shape (n_theta,)
        The log-hyperparameters at the optimum.
    bounds : ndarray, shape (n_theta, 2)
    names : list of str
        What each entry of ``theta`` is (:meth:`SharedKernelGP.hyperparameter_names`).
    """

    log_marginal_likelihood: float
    theta: np.ndarray
    bounds: np.ndarray
    names: list[str]

    def at_bounds(self, tolerance: float = 1e-3) -> list[tuple[str, str, float]]:
        """``(name, "lower" | "upper", value)`` of every entry within ``tolerance`` (in log
        space) of a bound."""
        out = []
        for name, value, (low, high) in zip(self.names, self.theta, self.bounds, strict=True):
            if low == high:
                continue
            if value - low <= tolerance:
                out.append((name, "lower", float(np.exp(value))))
            elif high - value <= tolerance:
                out.append((name, "upper", float(np.exp(value))))
        return out
