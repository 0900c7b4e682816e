"""What a :class:`~teachable.Skill` holds of a fit: the hyperparameters in use, whether the
safety gate may trust them, fitting them (:meth:`FittedHyperparameters.fit_hyperparameters`)
and restoring a stored fit (:meth:`FittedHyperparameters.set_fitted`).

A mixin: it reads the skill only through its host attributes ``gp`` (the
:class:`~teachable.gp.regressor.SharedKernelGP`), ``_predictor`` (the
:class:`~teachable.many_contexts.ContextPredictor`), ``_training``, ``_fitted``,
``_untrusted``, ``weight_covariance``, ``prior_correlation`` and ``n_dims``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._validation import (
    check_array,
    check_bool,
    check_int,
    check_positive,
    check_random_state,
    describe_value,
)
from .demonstrations import call_gp
from .gp.coregionalization import WeightCovariancePrior
from .hyperparameters import fit_skill, warn_untrusted

if TYPE_CHECKING:
    from .gp.numpy_kernels import Kernel
    from .skill import Skill

__all__ = ["FittedHyperparameters"]


class FittedHyperparameters:
    """The fit's part of :class:`~teachable.Skill` (see the module notes)."""

    @property
    def promp_noise_(self) -> np.ndarray:
        """sigma_ProMP^2 in use per dimension, shape (n_dims,) (model units)."""
        return self._predictor.promp_noise_in_use()

    @property
    def pseudo_count_(self) -> float:
        """kappa in use (the learned covariance's prior strength)."""
        return self._predictor.pseudo_count

    @property
    def band_scale_(self) -> float:
        """gamma, the learned band's scale (1 until :meth:`fit_hyperparameters` fits it by
        leave-one-out, :mod:`teachable.band_fit`; always 1 for the thesis' model)."""
        return self._predictor.band_scale

    def _set_band(self, pseudo_count: float, band_scale: float) -> None:
        self._predictor.set_band(pseudo_count, band_scale)

    @property
    def fitted_(self) -> bool:
        """Whether :meth:`fit_hyperparameters` (or a fitted config) set the hyperparameters."""
        return self._fitted

    @property
    def untrusted_fit_(self) -> tuple[str, ...]:
        """Why the safety gate must not trust the last :meth:`fit_hyperparameters` (beyond the
        thesis): one reason per hyperparameter that ended at a bound that shrinks the band
        everywhere or unties it from the context (the amplitude at its lower bound, a length
        scale at either; :func:`~teachable.hyperparameters.untrusted_at_bounds`), or every
        demonstration at one context; with the learned covariance also too few demonstrations
        for the context's dimensions, or held-out paths that show no use of a context the path
        does not pass through.
        Empty (the gate may trust the band) when never fitted or fitted inside the bounds; it
        holds until the next fit, whatever is added meanwhile."""
        return self._untrusted

    @property
    def fitted_promp_noise_(self) -> np.ndarray | None:
        """The fitted sigma_ProMP,d^2 (model units), or None if it was never fitted."""
        fitted = self._predictor.fitted_promp_noise
        return None if fitted is None else fitted.copy()

    def set_fitted(self, kernel: Kernel, noise: float, promp_noise: np.ndarray | None = None,
                   pseudo_count: float | None = None, untrusted=(),
                   band_scale: float | None = None) -> None:
        """Use fitted hyperparameters (as a stored config restores them); refactors.

        Parameters
        ----------
        kernel : Kernel
            The fitted :attr:`kernel_` (checked as the constructor checks ``kernel``).
        noise : float
            The fitted :attr:`noise_` (finite, >= 0).
        promp_noise : array-like, shape (n_dims,), optional
            The fitted sigma_ProMP,d^2 in model units (finite, >= 0); default: keep them.
        pseudo_count : float, optional
            The fitted kappa (finite, > 0); default: keep it.
        untrusted : sequence of str
            The fit's :attr:`untrusted_fit_`.
        band_scale : float, optional
            The fitted gamma (finite, > 0); default: keep it.

        Raises
        ------
        ValueError
            For an argument out of range or of the wrong shape or type; the skill is then
            unchanged (as for a kernel matrix that is not positive definite).
        """
        promp_noise = self._checked_promp_noise(promp_noise)
        if pseudo_count is not None:
            check_positive(pseudo_count, "pseudo_count")
        if band_scale is not None:
            check_positive(band_scale, "band_scale")
        try:
            reasons = None if isinstance(untrusted, str) else tuple(untrusted)
        except TypeError:
            reasons = None
        if reasons is None or not all(isinstance(reason, str) for reason in reasons):
            raise ValueError(f"Expected untrusted to be a sequence of strings, got "
                             f"{describe_value(untrusted)}")
        call_gp(self.gp, self.gp.set_hyperparameters, kernel, noise)
        self._untrusted = reasons
        self._predictor.restore_band(promp_noise, pseudo_count, band_scale)
        self._fitted = True

    def _checked_promp_noise(self, promp_noise) -> np.ndarray | None:
        """``promp_noise`` of :meth:`set_fitted` as a float array of shape (n_dims,) (any
        length while D is unknown), finite and >= 0; None stays None."""
        if promp_noise is None:
            return None
        n_dims = self.n_dims
        values = check_array(promp_noise, "promp_noise", 1,
                             "(n_dims,)" if n_dims is None else f"({n_dims},)")
        if n_dims is not None and values.shape != (n_dims,):
            raise ValueError(f"Expected promp_noise with shape ({n_dims},) (one per "
                             f"dimension), got {values.shape}")
        if np.any(values < 0):
            raise ValueError(f"Expected promp_noise >= 0, got {values.tolist()}")
        return values

    # ------------------------------------------------------------------ hyperparameters
    def fit_hyperparameters(self, fit_noise: bool = True, n_restarts: int = 0,
                            random_state: int | np.random.Generator | None = None, *,
                            fit_promp_noise: bool = True) -> Skill:
        """Fit the hyperparameters by maximising the isotropic log marginal likelihood of all
        weights (O(m^3) per optimiser step; :mod:`teachable.hyperparameters`), and with the
        learned covariance the band by exact leave-one-out (:mod:`teachable.band_fit`). Returns
        ``self``.

        The kernel's hyperparameters, and with ``fit_noise`` sigma_s^2 (:attr:`kernel_`,
        :attr:`noise_`); with ``fit_promp_noise`` sigma_ProMP^2 per dimension from the ridge
        residuals (:attr:`promp_noise_`). With ``weight_covariance="learned"`` the amplitude is
        then one, and the demonstrations held out one at a time choose the prior's pseudo-count
        (:attr:`pseudo_count_`), the band's scale (:attr:`band_scale_`) and, where they predict
        another setting better by more than one standard error, the length scales and
        sigma_s^2. Kernels with scikit-learn's default bounds get bounds and a
        start relative to the data. What makes the fit untrustworthy is named in
        :attr:`untrusted_fit_` (a bound that shrinks the band or unties it from the context;
        with the learned covariance also fewer than ``2 (d + 1)`` demonstrations, or held-out
        paths that show no use of a context that is not a point of the path), with a
        :class:`~teachable.hyperparameters.HyperparameterBoundWarning` that says what to do;
        the safety gate runs nothing at full speed until a new fit is trusted.

        Parameters
        ----------
        fit_noise : bool
        n_restarts : int
            Further random starts within the bounds.
        random_state : int or Generator, optional
            Seeds the restarts.
        fit_promp_noise : bool
        """
        if not len(self._training):
            raise ValueError("fit_hyperparameters needs data: call add_demonstration(...) first")
        fit_noise = check_bool(fit_noise, "fit_noise")
        fit_promp_noise = check_bool(fit_promp_noise, "fit_promp_noise")
        n_restarts = check_int(n_restarts, "n_restarts", 0)
        check_random_state(random_state)        # refused before the fit changes anything
        fitted = fit_skill(self, fit_noise, n_restarts, random_state, fit_promp_noise)
        if fitted.promp_noise is not None:
            self._predictor.fitted_promp_noise = fitted.promp_noise
        self._fitted = True
        untrusted = fitted.untrusted
        if self.weight_covariance == "learned":        # the thesis' model warned per bound
            untrusted += self._predictor.fit_learned_band(self, fit_noise)
            warn_untrusted(untrusted, "Skill.fit_hyperparameters")
        self._untrusted = untrusted
        return self

    def log_marginal_likelihood(self) -> float:
        """Log marginal likelihood of the weights under the current hyperparameters (the
        matrix-t likelihood with ``weight_covariance="learned"``)."""
        prior = None
        if self.weight_covariance == "learned" and self.gp.n_samples:
            prior = WeightCovariancePrior.from_outputs(
                self.gp.centred_outputs(), self.pseudo_count_, self._predictor.output_dims(),
                self.prior_correlation)
        return self.gp.log_marginal_likelihood(weight_prior=prior)
