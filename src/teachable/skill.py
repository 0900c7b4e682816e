"""A context-dependent movement skill with uncertainty (thesis §3.1 and §3.1.1).

``Skill`` = ProMP encoder (trajectory ⇄ weights) + a shared-kernel GP from context to every weight.
Its prediction for a context c is Gaussian (:class:`~teachable.prediction.Prediction`); with the
thesis' model (``weight_covariance="isotropic"``), per dimension d:

    mu_tau,d = Phi mu_w,d(c)            Sigma_tau,d = sigma_ProMP^2 I + s^2(c) Phi Phi^T

(the weights' posterior covariance is ``s^2(c) I`` because all weights share the kernel), and the
uncertainty of §3.1.1 is ``unc(c) = 1/T sum_t sqrt(sum_d sigma^2_{d,t})``
``= mean_t sqrt(D (sigma_ProMP^2 + s^2(c) |phi_t|^2))``: one scalar ``s^2`` per context, so
scoring many candidates never builds a T x T matrix. With ``weight_covariance="learned"`` the
weights' covariance is ``s^2(c) B`` with ``B`` learned from the demonstrations
(:mod:`teachable.gp.coregionalization`): still one scalar per context.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from sklearn.gaussian_process.kernels import Kernel

from ._config import check_skill_arrays, check_skill_config, parse_skill_config
from ._validation import (
    check_context,
    check_contexts,
    check_index,
    check_int,
    check_nonnegative,
    check_positive,
    check_random_state,
    check_trajectory,
)
from .bands import Bands, compute_bands
from .basis import default_width
from .gp.candidates import CandidateSet
from .gp.coregionalization import WeightCovariancePrior, diagonal_base
from .gp.kernels import kernel_from_dict, kernel_to_dict
from .gp.regressor import PriorMean, SharedKernelGP
from .gp.solver import NotPositiveDefiniteError
from .hyperparameters import fit_skill
from .normalization import Standardization, estimate_standardization
from .prediction import Prediction
from .promp import ProMPEncoder, mean_step_std

__all__ = ["Skill", "Prediction", "Demonstration"]

FORMAT_VERSION = 1

WeightCovariance = Literal["isotropic", "learned"]

#: Default pseudo-count kappa of the learned covariance's prior before it is fitted.
DEFAULT_PSEUDO_COUNT = 2.0


@dataclass(frozen=True)
class Demonstration:
    """One training item of a skill.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    trajectory : ndarray, shape (n_steps, n_dims)
        The demonstration resampled onto the skill's phase grid.
    weights : ndarray, shape (n_basis, n_dims)
    noise_scale : float
        Its multiplier of sigma_s^2 (1 for a human demonstration; larger counts for less).
    """

    context: np.ndarray
    trajectory: np.ndarray
    weights: np.ndarray
    noise_scale: float = 1.0


class Skill:
    """Learn trajectories as a function of a context, and know how uncertain it is.

    Parameters
    ----------
    n_basis : int
        Gaussian basis functions per dimension N (thesis: 5 for the 2-D toy, 20 on the arm).
    n_steps : int
        Phase samples T of every trajectory (thesis: 50).
    ridge : float
        Ridge factor lambda of the weight regression (thesis: 1e-4 toy, 0.01 arm).
    kernel : sklearn Kernel, optional
        Covariance over contexts shared by all weights. Default: the thesis' squared
        exponential ``ConstantKernel(1.0) * RBF(1.0)``: sigma_k^2 = 1, l = 1 in context units
        (in standard deviations of the contexts with ``normalize=True``). Never changed: the
        kernel in use is :attr:`kernel_`.
    noise : float
        sigma_s^2, variance of the weights' observation noise (default 1e-4: demonstrations are
        matched closely, and duplicate contexts still keep the kernel matrix positive definite).
    promp_noise : float
        sigma_ProMP^2, variance of the trajectory noise around ``Phi w`` (default 1e-4: the
        floor of the per-step variance, so ``unc`` never falls below ``sqrt(D * 1e-4)``);
        :meth:`fit_hyperparameters` fits it per dimension (:attr:`promp_noise_`).
    prior_mean : {"zero", "mean"}, optional
        "zero" is the thesis' prior (far from the data the skill predicts the zero trajectory,
        with high uncertainty); "mean" predicts the average demonstration there instead.
        Default: "zero" for the thesis' model, "mean" with ``normalize=True`` or
        ``weight_covariance="learned"`` (where zero would be a constant path at the data's
        mean position).
    width : float, optional
        Basis width h (variance in phase units); default half the squared centre spacing.
    n_dims : int, optional
        Trajectory dimensions D, if known before the first demonstration (used for the prior
        prediction of an empty skill; otherwise D = 1 until the first demonstration).
    weight_covariance : {"isotropic", "learned"}
        "isotropic" is the thesis' model: the weights' covariance is ``s^2(c) I``, every band
        has the same shape in every dimension. "learned" gives them ``s^2(c) B`` with ``B``
        (all weights of all dimensions) learned from the demonstrations under an
        inverse-Wishart prior with mean ``diag`` of the weights' spread and the strength of
        ``pseudo_count`` demonstrations (:mod:`teachable.gp.coregionalization`): the bands
        follow where and how people vary. The mean and the cost of scoring are the same.
    normalize : bool
        Standardize contexts and trajectories internally (:mod:`teachable.normalization`), so
        that the defaults serve any units; predictions, bands and uncertainty stay in data
        units. Every edit then refactors (O(m^3)): the standardization follows the data.
    context_phase : float, optional
        The context is the position at this phase (1: the goal, 0: the start) of the first
        ``n_context_dims`` trajectory dimensions: predictions are conditioned to pass through
        it (:meth:`Prediction.condition`), so they head for their goal however uncertain.
    pseudo_count : float
        kappa of the learned covariance's prior until :meth:`fit_hyperparameters` fits it.
    dim_names : sequence of str, optional
        Names of the trajectory dimensions (e.g. ``("px", "py", "pz")``), kept with the skill
        for exports.

    Notes
    -----
    The thesis never prints sigma_k, l, sigma_s or sigma_ProMP. The defaults suit contexts and
    trajectories in units of order one; for other units pass ``normalize=True``, a kernel with a
    matching length scale, or call :meth:`fit_hyperparameters`. The experiments set them in their
    configs and keep the thesis' model.
    """

    def __init__(self, n_basis: int = 5, n_steps: int = 50, ridge: float = 1e-4, *,
                 kernel: Kernel | None = None, noise: float = 1e-4, promp_noise: float = 1e-4,
                 prior_mean: PriorMean | None = None, width: float | None = None,
                 n_dims: int | None = None, weight_covariance: WeightCovariance = "isotropic",
                 normalize: bool = False, context_phase: float | None = None,
                 pseudo_count: float = DEFAULT_PSEUDO_COUNT,
                 dim_names: tuple[str, ...] | list[str] | None = None) -> None:
        self.encoder = ProMPEncoder(n_basis=n_basis, n_steps=n_steps, ridge=ridge, width=width)
        if prior_mean is None:
            prior_mean = ("mean" if normalize is True or weight_covariance == "learned"
                          else "zero")
        self.gp = SharedKernelGP(kernel=kernel, noise=noise, prior_mean=prior_mean)
        self.promp_noise = check_nonnegative(promp_noise, "promp_noise")
        self._n_dims = None if n_dims is None else check_int(n_dims, "n_dims", 1)
        if weight_covariance not in ("isotropic", "learned"):
            raise ValueError(f"Expected weight_covariance 'isotropic' or 'learned', got "
                             f"{weight_covariance!r}")
        self.weight_covariance = weight_covariance
        if not isinstance(normalize, (bool, np.bool_)):
            raise ValueError(f"Expected normalize to be True or False, got {normalize!r}")
        self.normalize = bool(normalize)
        self.context_phase = (None if context_phase is None
                              else _check_unit_interval(context_phase, "context_phase"))
        self.pseudo_count = check_positive(pseudo_count, "pseudo_count")
        self.dim_names = _check_dim_names(dim_names, self._n_dims)
        self._pseudo_count = self.pseudo_count
        self._promp_noise: np.ndarray | None = None     # fitted, per dimension, model units
        self._standardization: Standardization | None = None
        self._demonstrations: list[Demonstration] = []
        self._cache: tuple | None = None                 # (key, B, step levels)

    # ------------------------------------------------------------------ properties
    @property
    def n_basis(self) -> int:
        return self.encoder.n_basis

    @property
    def n_steps(self) -> int:
        return self.encoder.n_steps

    @property
    def ridge(self) -> float:
        return self.encoder.ridge

    @property
    def kernel(self) -> Kernel:
        """The kernel as passed (never changed)."""
        return self.gp.kernel

    @property
    def kernel_(self) -> Kernel:
        """The kernel in use (fitted by :meth:`fit_hyperparameters`)."""
        return self.gp.kernel_

    @property
    def noise(self) -> float:
        """sigma_s^2 as passed."""
        return self.gp.noise

    @property
    def noise_(self) -> float:
        """sigma_s^2 in use."""
        return self.gp.noise_

    @property
    def promp_noise_(self) -> np.ndarray:
        """sigma_ProMP^2 in use per dimension, shape (n_dims,) (model units)."""
        if self._promp_noise is not None and len(self._promp_noise) == self._output_dims():
            return self._promp_noise.copy()
        return np.full(self._output_dims(), self.promp_noise)

    @property
    def pseudo_count_(self) -> float:
        """kappa in use (the learned covariance's prior strength)."""
        return self._pseudo_count

    @property
    def standardization_(self) -> Standardization | None:
        """The standardization in use (``normalize=True``, with data), else None."""
        return self._standardization

    @property
    def prior_mean(self) -> str:
        return self.gp.prior_mean

    @property
    def n_dims(self) -> int | None:
        """Trajectory dimensions D (None until known)."""
        return self._n_dims

    @property
    def n_context_dims(self) -> int | None:
        """Context size (None before the first demonstration)."""
        return None if self.gp.X_ is None else self.gp.X_.shape[1]

    @property
    def n_demonstrations(self) -> int:
        return len(self._demonstrations)

    def __len__(self) -> int:
        return len(self._demonstrations)

    @property
    def demonstrations(self) -> tuple[Demonstration, ...]:
        """The training items, in index order."""
        return tuple(self._demonstrations)

    @property
    def contexts(self) -> np.ndarray:
        """Training contexts, shape (m, n_context_dims) (empty (0, 0) before any)."""
        if not self._demonstrations:
            return np.zeros((0, 0))
        return np.array([d.context for d in self._demonstrations])

    def __repr__(self) -> str:
        return (f"Skill(n_basis={self.n_basis}, n_steps={self.n_steps}, ridge={self.ridge:g}, "
                f"kernel_={self.kernel_}, noise_={self.noise_:g}, "
                f"weight_covariance={self.weight_covariance!r}, normalize={self.normalize}, "
                f"prior_mean={self.prior_mean!r}, n_demonstrations={self.n_demonstrations})")

    # ------------------------------------------------------------------ data
    def _make_demonstration(self, context, trajectory, times,
                            noise_scale: float = 1.0) -> Demonstration:
        context = check_context(context, self.n_context_dims)
        trajectory = check_trajectory(trajectory, self._n_dims if self._demonstrations else None)
        if self._n_dims is not None and trajectory.shape[1] != self._n_dims:
            raise ValueError(f"Expected trajectory with shape (n_steps, {self._n_dims}), "
                             f"got {trajectory.shape}")
        if self.dim_names is not None and trajectory.shape[1] != len(self.dim_names):
            raise ValueError(f"Expected trajectory with {len(self.dim_names)} dims (dim_names "
                             f"{list(self.dim_names)}), got {trajectory.shape}")
        if self.context_phase is not None and context.shape[0] > trajectory.shape[1]:
            raise ValueError(f"Expected a context of at most {trajectory.shape[1]} dimensions "
                             f"(context_phase: it is a position), got {context.shape}")
        on_phase = self.encoder.to_phase(trajectory, times)
        weights = self.encoder.encode_on_phase(on_phase)
        for array in (context, on_phase, weights):
            array.flags.writeable = False
        return Demonstration(context, on_phase, weights, _check_noise_scale(noise_scale))

    def _outputs(self, weights: np.ndarray) -> np.ndarray:
        """The GP's outputs of data-unit weights (n_basis, n_dims): flattened model units."""
        if self._standardization is None:
            return weights.ravel()
        return self._standardization.to_model(weights).ravel()

    def _restandardize(self, demonstrations: list[Demonstration]) -> None:
        """Refit the GP on ``demonstrations`` with their standardization (normalize=True);
        the skill is unchanged if the kernel matrix is not positive definite."""
        if not demonstrations:
            self._standardization = None
            self.gp.set_hyperparameters(input_scale=None)
            self.gp.fit(np.zeros((0, 1)), np.zeros((0, 1)))
            return
        contexts = np.array([d.context for d in demonstrations])
        standardization = estimate_standardization(
            contexts, np.array([d.trajectory for d in demonstrations]),
            self.encoder.encode_on_phase(np.ones((self.n_steps, 1)))[:, 0])
        old_standardization, old_scale = self._standardization, self.gp.input_scale_
        self._standardization = standardization
        Y = np.array([self._outputs(d.weights) for d in demonstrations])
        scales = np.array([d.noise_scale for d in demonstrations])
        try:
            self.gp.set_hyperparameters(input_scale=standardization.context_scale)
            self._gp_call(self.gp.fit, contexts, Y, scales)
        except NotPositiveDefiniteError:
            self._standardization = old_standardization
            self.gp.set_hyperparameters(input_scale=old_scale)
            raise

    def add_demonstration(self, context, trajectory, times=None, *,
                          candidates: CandidateSet | None = None,
                          noise_scale: float = 1.0) -> int:
        """Add a demonstration; O(m^2) (one new row of the Cholesky factor).

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)
            E.g. the goal position the demonstration reaches.
        trajectory : array-like, shape (n_samples, n_dims)
            The recorded samples, any number >= 2; resampled onto ``n_steps`` phase values.
        times : array-like, shape (n_samples,), optional
            Time stamps of the samples (default: equally spaced).
        candidates : CandidateSet, optional
            A candidate set of this skill (from :meth:`candidate_set`) that holds ``context``
            among its candidates, e.g. the set a request was chosen from: the new factor row
            is then read from its solves, O(m) instead of O(m^2). Ignored if it does not hold
            the context.
        noise_scale : float
            This item's multiplier of sigma_s^2 (> 0): a self-explored sample can be given a
            larger noise than a human demonstration so that it counts for less (exact; only
            its diagonal entry of the kernel matrix changes, still O(m^2)).

        Returns
        -------
        index : int
            Position of the demonstration (indices shift down when an earlier one is removed).
        """
        demonstration = self._make_demonstration(context, trajectory, times, noise_scale)
        if self.normalize:
            self._restandardize([*self._demonstrations, demonstration])
        else:
            self._gp_call(self.gp.add, demonstration.context, demonstration.weights.ravel(),
                          self._held_factor_row(demonstration.context, candidates),
                          demonstration.noise_scale)
        self._demonstrations.append(demonstration)
        self._n_dims = demonstration.trajectory.shape[1]
        return len(self._demonstrations) - 1

    def replace_demonstration(self, index: int, trajectory, context=None, times=None, *,
                              noise_scale: float | None = None) -> None:
        """Replace demonstration ``index`` (thesis §3.4, refinement), exactly, in O(m^2).

        Parameters
        ----------
        index : int
        trajectory : array-like, shape (n_samples, n_dims)
            The corrected trajectory.
        context : array-like, shape (n_context_dims,), optional
            A new context (e.g. where the corrected movement really ended); default: keep it.
        times : array-like, shape (n_samples,), optional
        noise_scale : float, optional
            The item's new multiplier of sigma_s^2 (a human correction of an explored sample:
            1); default: keep it.
        """
        index = check_index(index, len(self._demonstrations))
        old = self._demonstrations[index]
        if context is None:
            context = old.context
        demonstration = self._make_demonstration(
            context, trajectory, times, old.noise_scale if noise_scale is None else noise_scale)
        if self.normalize:
            updated = list(self._demonstrations)
            updated[index] = demonstration
            self._restandardize(updated)
        else:
            self._gp_call(self.gp.replace, index, demonstration.context,
                          demonstration.weights.ravel(), demonstration.noise_scale)
        self._demonstrations[index] = demonstration

    def remove_demonstration(self, index: int) -> Demonstration:
        """Remove demonstration ``index`` and return it; later indices shift down by one."""
        index = check_index(index, len(self._demonstrations))
        if self.normalize:
            self._restandardize(self._demonstrations[:index] + self._demonstrations[index + 1:])
        else:
            self.gp.remove(index)
        return self._demonstrations.pop(index)

    def find_demonstration(self, context, tolerance: float = 1e-9) -> int | None:
        """Index of the demonstration whose context is within ``tolerance``, or None."""
        if not self._demonstrations:
            return None
        context = check_context(context, self.n_context_dims)
        distances = np.linalg.norm(self.contexts - context[None, :], axis=1)
        best = int(np.argmin(distances))
        return best if distances[best] <= tolerance else None

    def _gp_call(self, method, *args) -> None:
        try:
            method(*args)
        except NotPositiveDefiniteError as error:
            raise NotPositiveDefiniteError(
                f"{error}. The skill is unchanged (noise_={self.noise_:g}, "
                f"kernel_={self.kernel_}).") from None

    # ------------------------------------------------------------------ the model's bands
    def _output_dims(self) -> int:
        return self._n_dims if self._n_dims is not None else 1

    def _data_scale(self) -> np.ndarray:
        """sigma_d per dimension (ones unless normalized), shape (n_dims,)."""
        if self._standardization is None:
            return np.ones(self._output_dims())
        return self._standardization.scale

    def _thesis_model(self) -> bool:
        """The thesis' isotropic model in data units with one sigma_ProMP^2: the scores then
        take the fast path of :func:`mean_step_std` over the basis-norm levels."""
        return (self.weight_covariance == "isotropic" and self._standardization is None
                and self._promp_noise is None)

    def weight_scale_matrix(self) -> np.ndarray:
        """``B`` in the model's units, shape (P, P): the identity for "isotropic", else the
        posterior mean ``E[B | Y]`` (recomputed when the data change)."""
        return self._bands().B

    def _bands(self) -> Bands:
        """The covariance structure of the current data (cached per change)."""
        key = (self.gp.revision, id(self._standardization), self._pseudo_count,
               None if self._promp_noise is None else self._promp_noise.tobytes(),
               self._output_dims())
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, compute_bands(
                self.gp, self.encoder.basis, self._output_dims(), self.weight_covariance,
                self._pseudo_count, self._data_scale(), self.promp_noise_))
        return self._cache[1]

    def _uncertainty_from_variance(self, weight_variance: np.ndarray) -> np.ndarray:
        if self._thesis_model():
            levels, counts = self.encoder.basis_sq_norm_levels
            return mean_step_std(weight_variance, levels, counts / self.n_steps,
                                 self.promp_noise, self._output_dims())
        bands = self._bands()
        return mean_step_std(weight_variance, bands.levels, bands.level_weights,
                             bands.constant, 1)

    # ------------------------------------------------------------------ prediction
    def predict(self, context) -> Prediction:
        """The predicted trajectory distribution for one context, in data units.

        With no demonstration yet this is the prior (as scikit-learn's unfitted GP answers).
        With ``context_phase`` set it is conditioned to pass through the context there.

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)

        Returns
        -------
        Prediction
            ``variance`` (the mean path's band, which ``uncertainty`` and the safety gate
            use), ``predictive_variance`` (where a new demonstration is expected), the weight
            covariances and :meth:`Prediction.condition`.
        """
        context = check_context(context, self.n_context_dims)
        D = self._output_dims()
        mean, variance = self.gp.predict(context[None, :], n_outputs=self.n_basis * D)
        s2 = float(variance[0])
        weight_mean = mean[0].reshape(self.n_basis, D)
        if self._standardization is not None:
            weight_mean = self._standardization.to_data(weight_mean)
        noise = self.noise_
        total = s2 + noise
        ratio = s2 / total if total > 0 else 1.0
        if self._thesis_model():
            norms = self.encoder.basis_sq_norms
            band = np.repeat((self.promp_noise + s2 * norms)[:, None], D, axis=1)
            predictive = np.repeat((self.promp_noise + total * norms)[:, None], D, axis=1)
            covariance = total * np.eye(self.n_basis * D)
            observation = np.full(D, self.promp_noise)
        else:
            bands = self._bands()
            observation = bands.observation
            band = s2 * bands.quadratic + observation[None, :]
            predictive = total * bands.quadratic + observation[None, :]
            covariance = total * bands.scaled
        covariance.flags.writeable = False
        prediction = Prediction(
            context=context, mean=self.encoder.decode(weight_mean), variance=band,
            predictive_variance=predictive,
            uncertainty=float(self._uncertainty_from_variance(variance)[0]),
            weight_mean=weight_mean, weight_variance=s2, basis=self.encoder.basis,
            predictive_weight_covariance=covariance, epistemic_ratio=ratio,
            observation_noise=observation, basis_width=self._basis_width())
        if self.context_phase is not None and self._demonstrations:
            prediction = prediction.condition(self.context_phase, context,
                                              dims=list(range(context.shape[0])))
        return prediction

    def predict_mean(self, contexts) -> np.ndarray:
        """Mean trajectories for many contexts, shape (K, n_steps, n_dims) (before any
        ``context_phase`` conditioning)."""
        contexts = check_contexts(contexts, self.n_context_dims)
        D = self._output_dims()
        mean, _ = self.gp.predict(contexts, n_outputs=self.n_basis * D)
        weights = mean.reshape(len(contexts), self.n_basis, D)
        if self._standardization is not None:
            weights = self._standardization.to_data(weights)
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights)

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

    def weight_posterior(self, context) -> tuple[np.ndarray, float]:
        """Posterior of the weights: mean, shape (n_basis, n_dims), and the scalar variance
        ``s^2`` (the covariance of the flattened weights is ``s^2 B``, see
        :meth:`weight_scale_matrix`)."""
        prediction = self.predict(context)
        return prediction.weight_mean, prediction.weight_variance

    def sample(self, context, n_samples: int = 1,
               random_state: int | np.random.Generator | None = None,
               predictive: bool = False) -> np.ndarray:
        """Sample trajectories: of the mean path's distribution (``variance``), or with
        ``predictive=True`` of a new demonstration's (``predictive_variance``).

        Returns
        -------
        samples : ndarray, shape (n_samples, n_steps, n_dims)
        """
        n_samples = check_int(n_samples, "n_samples", 1)
        rng = check_random_state(random_state)
        prediction = self.predict(context)
        if self._thesis_model() and self.context_phase is None and not predictive:
            weights = (prediction.weight_mean[None]
                       + np.sqrt(prediction.weight_variance)
                       * rng.standard_normal((n_samples, *prediction.weight_mean.shape)))
        else:
            covariance = (prediction.predictive_weight_covariance if predictive
                          else prediction.weight_covariance)
            values, vectors = np.linalg.eigh(covariance)
            root = vectors * np.sqrt(np.maximum(values, 0.0))[None, :]
            draws = rng.standard_normal((n_samples, root.shape[0])) @ root.T
            weights = prediction.weight_mean[None] + draws.reshape(
                n_samples, *prediction.weight_mean.shape)
        noise = np.sqrt(prediction.observation_noise) * rng.standard_normal(
            (n_samples, *prediction.mean.shape))
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights) + noise

    def _basis_width(self) -> float:
        return (default_width(self.n_basis) if self.encoder.width is None
                else float(self.encoder.width))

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

    def _held_factor_row(self, context: np.ndarray,
                         candidates: CandidateSet | None) -> np.ndarray | None:
        """``L^-1 k(C, context)`` if ``candidates`` follows this skill's GP and holds
        ``context``: the GP then appends its factor row in O(m) instead of O(m^2)."""
        if candidates is None or self.gp.n_samples == 0:
            return None
        if not isinstance(candidates, CandidateSet):
            raise ValueError(f"Expected candidates to be a CandidateSet, got "
                             f"{type(candidates).__name__}")
        if candidates.gp is not self.gp:
            raise ValueError("Expected candidates from this skill's candidate_set(), got a set "
                             "that follows another model")
        index = candidates.index_of(context)
        return None if index is None else candidates.factor_row(index)

    # ------------------------------------------------------------------ hyperparameters
    def fit_hyperparameters(self, fit_noise: bool = True, n_restarts: int = 0,
                            random_state: int | np.random.Generator | None = None, *,
                            fit_promp_noise: bool = True) -> Skill:
        """Fit the hyperparameters by maximising the log marginal likelihood of all weights
        (O(m^3) per optimiser step); see :mod:`teachable.hyperparameters`. Returns ``self``.

        The kernel's hyperparameters, and with ``fit_noise`` sigma_s^2 (:attr:`kernel_`,
        :attr:`noise_`); with ``weight_covariance="learned"`` the matrix-t likelihood and the
        prior's pseudo-count (:attr:`pseudo_count_`); with ``fit_promp_noise`` sigma_ProMP^2 per
        dimension from the ridge residuals (:attr:`promp_noise_`). Kernels with scikit-learn's
        default bounds get bounds and a start relative to the data. Every hyperparameter that
        ends at a bound raises a :class:`~teachable.hyperparameters.HyperparameterBoundWarning`.

        Parameters
        ----------
        fit_noise : bool
        n_restarts : int
            Further random starts within the bounds.
        random_state : int or Generator, optional
            Seeds the restarts.
        fit_promp_noise : bool
        """
        if not self._demonstrations:
            raise ValueError("fit_hyperparameters needs data: call add_demonstration(...) first")
        fitted = fit_skill(self, fit_noise, check_int(n_restarts, "n_restarts", 0),
                           random_state, fit_promp_noise)
        if fitted.pseudo_count is not None:
            self._pseudo_count = fitted.pseudo_count
        if fitted.promp_noise is not None:
            self._promp_noise = fitted.promp_noise
        self._fitted = True
        return self

    def log_marginal_likelihood(self) -> float:
        """Log marginal likelihood of the weights under the current hyperparameters (the
        matrix-t likelihood with ``weight_covariance="learned"``)."""
        prior = None
        if self.weight_covariance == "learned" and self.gp.n_samples:
            Y_centred = self.gp.Y_ - self.gp.mean_vector()[None, :]
            prior = WeightCovariancePrior(diagonal_base(Y_centred), self._pseudo_count)
        return self.gp.log_marginal_likelihood(weight_prior=prior)

    # ------------------------------------------------------------------ persistence
    def get_config(self) -> dict:
        """The settings (JSON-able) that rebuild an empty skill of the same kind.

        The hyperparameters as passed are at the top level (``kernel``, ``noise``,
        ``promp_noise``, ``pseudo_count``); after :meth:`fit_hyperparameters` the fitted ones
        in use are under ``"fitted"`` (``kernel_``, ``noise_``, ``promp_noise_``,
        ``pseudo_count_``), and :meth:`from_config` restores both.
        """
        config = {
            "n_basis": self.n_basis, "n_steps": self.n_steps, "ridge": self.ridge,
            "width": self.encoder.width, "noise": self.noise, "promp_noise": self.promp_noise,
            "prior_mean": self.prior_mean, "n_dims": self._n_dims,
            "kernel": kernel_to_dict(self.kernel),
            "weight_covariance": self.weight_covariance, "normalize": self.normalize,
            "context_phase": self.context_phase, "pseudo_count": self.pseudo_count,
        }
        if self.dim_names is not None:
            config["dim_names"] = list(self.dim_names)
        if getattr(self, "_fitted", False):
            config["fitted"] = {
                "kernel_": kernel_to_dict(self.kernel_), "noise_": self.noise_,
                "promp_noise_": None if self._promp_noise is None else self._promp_noise.tolist(),
                "pseudo_count_": self._pseudo_count}
        return config

    @classmethod
    def from_config(cls, config: dict) -> Skill:
        """A skill with the settings (and fitted hyperparameters) of :meth:`get_config`, and
        no demonstrations."""
        config = check_skill_config(config)   # ValueError naming a bad key, type or size
        kernel = kernel_from_dict(config.pop("kernel"))
        fitted = config.pop("fitted", None)
        skill = cls(kernel=kernel, **config)
        if fitted is not None:
            skill.gp.set_hyperparameters(kernel=kernel_from_dict(fitted["kernel_"]),
                                         noise=fitted["noise_"])
            if fitted.get("promp_noise_") is not None:
                values = np.array(fitted["promp_noise_"], dtype=float)
                if values.ndim != 1 or not np.all(np.isfinite(values)) or np.any(values < 0):
                    raise ValueError(f"Expected fitted promp_noise_ as non-negative numbers, "
                                     f"got {fitted['promp_noise_']!r}")
                skill._promp_noise = values
            skill._pseudo_count = check_positive(fitted.get("pseudo_count_",
                                                            skill.pseudo_count),
                                                 "pseudo_count_")
            skill._fitted = True
        return skill

    def save(self, path: str | Path) -> None:
        """Write the skill to a ``.npz`` file (no pickle: arrays and a JSON header)."""
        path = Path(path)
        arrays = {
            "config": np.array(json.dumps({"format_version": FORMAT_VERSION,
                                           **self.get_config()})),
            "contexts": self.contexts,
            "trajectories": (np.array([d.trajectory for d in self._demonstrations])
                             if self._demonstrations else np.zeros((0, self.n_steps, 0))),
        }
        scales = np.array([d.noise_scale for d in self._demonstrations])
        if np.any(scales != 1.0):            # written only when used: older readers still read
            arrays["noise_scales"] = scales
        with path.open("wb") as handle:
            np.savez(handle, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Skill:
        """Read a skill written by :meth:`save`."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                config = parse_skill_config(str(data["config"]), extra=("format_version",))
                check_skill_arrays(data, config)   # sizes from the headers, before reading
                contexts = data["contexts"]
                trajectories = data["trajectories"]
                scales = (data["noise_scales"] if "noise_scales" in data.files
                          else np.ones(len(contexts)))
        except (OSError, KeyError, ValueError) as error:
            raise ValueError(f"Expected a skill file written by Skill.save, could not read "
                             f"{path}: {error}") from None
        version = config.pop("format_version", None)
        if version != FORMAT_VERSION:
            raise ValueError(f"Expected skill format version {FORMAT_VERSION}, got {version}")
        skill = cls.from_config(config)
        for context, trajectory, scale in zip(contexts, trajectories, scales, strict=True):
            skill.add_demonstration(context, trajectory, noise_scale=float(scale))
        return skill


def _check_dim_names(names, n_dims: int | None) -> tuple[str, ...] | None:
    if names is None:
        return None
    if isinstance(names, str) or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"Expected dim_names as a sequence of non-empty strings, got {names!r}")
    names = tuple(names)
    if len(set(names)) != len(names) or (n_dims is not None and len(names) != n_dims):
        raise ValueError(f"Expected {n_dims or 'n_dims'} distinct dim_names, got {list(names)}")
    return names


def _check_noise_scale(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"Expected noise_scale to be a positive number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"Expected noise_scale to be a positive number, got {value}")
    return value


def _check_unit_interval(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"Expected {name} to be a number in [0, 1], got {value!r}")
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"Expected {name} in [0, 1], got {value}")
    return value
