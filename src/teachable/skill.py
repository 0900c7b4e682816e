"""A context-dependent movement skill with uncertainty (thesis §3.1 and §3.1.1).

``Skill`` = ProMP encoder (trajectory ⇄ weights) + a shared-kernel GP from context to every weight.
Its prediction for a context c is Gaussian, per dimension d:

    mu_tau,d = Phi mu_w,d(c)            Sigma_tau,d = sigma_ProMP^2 I + s^2(c) Phi Phi^T

(the weights' posterior covariance is ``s^2(c) I`` because all weights share the kernel), and the
uncertainty of §3.1.1 is ``unc(c) = 1/T sum_t sqrt(sum_d sigma^2_{d,t})``
``= mean_t sqrt(D (sigma_ProMP^2 + s^2(c) |phi_t|^2))``: one scalar ``s^2`` per context, so
scoring many candidates never builds a T x T matrix.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import Kernel

from ._validation import (
    check_context,
    check_contexts,
    check_index,
    check_int,
    check_nonnegative,
    check_random_state,
    check_trajectory,
)
from .gp.candidates import CandidateSet
from .gp.kernels import kernel_from_dict, kernel_to_dict
from .gp.regressor import PriorMean, SharedKernelGP
from .gp.solver import NotPositiveDefiniteError
from .promp import ProMPEncoder, mean_step_std

__all__ = ["Skill", "Prediction", "Demonstration"]

FORMAT_VERSION = 1


@dataclass(frozen=True)
class Demonstration:
    """One training item of a skill.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    trajectory : ndarray, shape (n_steps, n_dims)
        The demonstration resampled onto the skill's phase grid.
    weights : ndarray, shape (n_basis, n_dims)
    """

    context: np.ndarray
    trajectory: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class Prediction:
    """The predicted trajectory distribution for one context.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    mean : ndarray, shape (n_steps, n_dims)
        ``mu_tau = Phi mu_w``.
    variance : ndarray, shape (n_steps, n_dims)
        Diagonal of ``Sigma_tau`` per dimension, ``sigma_ProMP^2 + s^2 |phi_t|^2``.
    uncertainty : float
        ``unc(c)`` of thesis §3.1.1.
    weight_mean : ndarray, shape (n_basis, n_dims)
        Posterior mean of the weights.
    weight_variance : float
        ``s^2(c)``: the weights' posterior covariance is ``s^2(c) I``.
    basis : ndarray, shape (n_steps, n_basis)
    promp_noise : float
        sigma_ProMP^2.
    """

    context: np.ndarray
    mean: np.ndarray
    variance: np.ndarray
    uncertainty: float
    weight_mean: np.ndarray
    weight_variance: float
    basis: np.ndarray
    promp_noise: float

    @property
    def std(self) -> np.ndarray:
        """Per-step, per-dimension standard deviation, shape (n_steps, n_dims)."""
        return np.sqrt(self.variance)

    @property
    def covariance(self) -> np.ndarray:
        """``Sigma_tau`` of one dimension, shape (n_steps, n_steps) (the same for every d; the
        dimensions are independent)."""
        n_steps = self.basis.shape[0]
        return (self.promp_noise * np.eye(n_steps)
                + self.weight_variance * self.basis @ self.basis.T)


class Skill:
    """Learn trajectories as a function of a context, and know how uncertain they are.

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
        exponential ``ConstantKernel(1.0) * RBF(1.0)``: sigma_k^2 = 1, l = 1 in context units.
    noise : float
        sigma_s^2, variance of the weights' observation noise (default 1e-4: demonstrations are
        matched closely, and duplicate contexts still keep the kernel matrix positive definite).
    promp_noise : float
        sigma_ProMP^2, variance of the trajectory noise around ``Phi w`` (default 1e-4: the
        floor of the per-step variance, so ``unc`` never falls below ``sqrt(D * 1e-4)``).
    prior_mean : {"zero", "mean"}
        "zero" is the thesis' prior (far from the data the skill predicts the zero trajectory,
        with high uncertainty); "mean" predicts the average demonstration there instead.
    width : float, optional
        Basis width h (variance in phase units); default half the squared centre spacing.
    n_dims : int, optional
        Trajectory dimensions D, if known before the first demonstration (used for the prior
        prediction of an empty skill; otherwise D = 1 until the first demonstration).

    Notes
    -----
    The thesis never prints sigma_k, l, sigma_s or sigma_ProMP. The defaults suit contexts and
    trajectories in units of order one; for other units pass a kernel with a matching length
    scale, or call :meth:`fit_hyperparameters`. The experiments set them in their configs.
    """

    def __init__(self, n_basis: int = 5, n_steps: int = 50, ridge: float = 1e-4, *,
                 kernel: Kernel | None = None, noise: float = 1e-4, promp_noise: float = 1e-4,
                 prior_mean: PriorMean = "zero", width: float | None = None,
                 n_dims: int | None = None) -> None:
        self.encoder = ProMPEncoder(n_basis=n_basis, n_steps=n_steps, ridge=ridge, width=width)
        self.gp = SharedKernelGP(kernel=kernel, noise=noise, prior_mean=prior_mean)
        self.promp_noise = check_nonnegative(promp_noise, "promp_noise")
        self._n_dims = None if n_dims is None else check_int(n_dims, "n_dims", 1)
        self._demonstrations: list[Demonstration] = []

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
        """The (possibly fitted) kernel."""
        return self.gp.kernel

    @property
    def noise(self) -> float:
        """sigma_s^2."""
        return self.gp.noise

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
                f"kernel={self.kernel}, noise={self.noise:g}, promp_noise={self.promp_noise:g}, "
                f"prior_mean={self.prior_mean!r}, n_demonstrations={self.n_demonstrations})")

    # ------------------------------------------------------------------ data
    def _make_demonstration(self, context, trajectory, times) -> Demonstration:
        context = check_context(context, self.n_context_dims)
        trajectory = check_trajectory(trajectory, self._n_dims if self._demonstrations else None)
        if self._n_dims is not None and trajectory.shape[1] != self._n_dims:
            raise ValueError(f"Expected trajectory with shape (n_steps, {self._n_dims}), "
                             f"got {trajectory.shape}")
        on_phase = self.encoder.to_phase(trajectory, times)
        weights = self.encoder.encode_on_phase(on_phase)
        for array in (context, on_phase, weights):
            array.flags.writeable = False
        return Demonstration(context, on_phase, weights)

    def add_demonstration(self, context, trajectory, times=None, *,
                          candidates: CandidateSet | None = None) -> int:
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

        Returns
        -------
        index : int
            Position of the demonstration (indices shift down when an earlier one is removed).
        """
        demonstration = self._make_demonstration(context, trajectory, times)
        self._gp_call(self.gp.add, demonstration.context, demonstration.weights.ravel(),
                      self._held_factor_row(demonstration.context, candidates))
        self._demonstrations.append(demonstration)
        self._n_dims = demonstration.trajectory.shape[1]
        return len(self._demonstrations) - 1

    def replace_demonstration(self, index: int, trajectory, context=None, times=None) -> None:
        """Replace demonstration ``index`` (thesis §3.4, refinement), exactly, in O(m^2).

        Parameters
        ----------
        index : int
        trajectory : array-like, shape (n_samples, n_dims)
            The corrected trajectory.
        context : array-like, shape (n_context_dims,), optional
            A new context (e.g. where the corrected movement really ended); default: keep it.
        times : array-like, shape (n_samples,), optional
        """
        index = check_index(index, len(self._demonstrations))
        if context is None:
            context = self._demonstrations[index].context
        demonstration = self._make_demonstration(context, trajectory, times)
        self._gp_call(self.gp.replace, index, demonstration.context,
                      demonstration.weights.ravel())
        self._demonstrations[index] = demonstration

    def remove_demonstration(self, index: int) -> Demonstration:
        """Remove demonstration ``index`` and return it; later indices shift down by one."""
        index = check_index(index, len(self._demonstrations))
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
                f"{error}. The skill is unchanged (noise={self.noise:g}, kernel={self.kernel})."
            ) from None

    # ------------------------------------------------------------------ prediction
    def _output_dims(self) -> int:
        return self._n_dims if self._n_dims is not None else 1

    def _uncertainty_from_variance(self, weight_variance: np.ndarray) -> np.ndarray:
        levels, counts = self.encoder.basis_sq_norm_levels
        return mean_step_std(weight_variance, levels, counts / self.n_steps, self.promp_noise,
                             self._output_dims())

    def predict(self, context) -> Prediction:
        """The predicted trajectory distribution for one context.

        With no demonstration yet this is the prior (as scikit-learn's unfitted GP answers).

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)

        Returns
        -------
        Prediction
        """
        context = check_context(context, self.n_context_dims)
        n_dims = self._output_dims()
        mean, variance = self.gp.predict(context[None, :], n_outputs=self.n_basis * n_dims)
        weight_mean = mean[0].reshape(self.n_basis, n_dims)
        s2 = float(variance[0])
        trajectory_variance = self.promp_noise + s2 * self.encoder.basis_sq_norms
        return Prediction(
            context=context,
            mean=self.encoder.decode(weight_mean),
            variance=np.repeat(trajectory_variance[:, None], n_dims, axis=1),
            uncertainty=float(self._uncertainty_from_variance(variance)[0]),
            weight_mean=weight_mean,
            weight_variance=s2,
            basis=self.encoder.basis,
            promp_noise=self.promp_noise,
        )

    def predict_mean(self, contexts) -> np.ndarray:
        """Mean trajectories for many contexts, shape (K, n_steps, n_dims)."""
        contexts = check_contexts(contexts, self.n_context_dims)
        n_dims = self._output_dims()
        mean, _ = self.gp.predict(contexts, n_outputs=self.n_basis * n_dims)
        weights = mean.reshape(len(contexts), self.n_basis, n_dims)
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights)

    def weight_variance(self, contexts) -> np.ndarray:
        """``s^2(c)`` of each context, shape (K,) (no means, no T x T matrices)."""
        contexts = check_contexts(contexts, self.n_context_dims)
        return self.gp.predict(contexts, return_mean=False)[1]

    def uncertainty(self, contexts) -> np.ndarray:
        """``unc(c)`` of thesis §3.1.1 for K contexts, shape (K,), in O(K m^2 + K T).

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
        ``s^2`` (the covariance of the flattened weights is ``s^2 I``)."""
        prediction = self.predict(context)
        return prediction.weight_mean, prediction.weight_variance

    def sample(self, context, n_samples: int = 1,
               random_state: int | np.random.Generator | None = None) -> np.ndarray:
        """Sample trajectories from the predictive distribution ``N(mu_tau, Sigma_tau)``.

        Returns
        -------
        samples : ndarray, shape (n_samples, n_steps, n_dims)
        """
        n_samples = check_int(n_samples, "n_samples", 1)
        rng = check_random_state(random_state)
        prediction = self.predict(context)
        weights = (prediction.weight_mean[None]
                   + np.sqrt(prediction.weight_variance)
                   * rng.standard_normal((n_samples, *prediction.weight_mean.shape)))
        noise = np.sqrt(self.promp_noise) * rng.standard_normal(
            (n_samples, *prediction.mean.shape))
        return np.einsum("tn,knd->ktd", self.encoder.basis, weights) + noise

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
            ``uncertainty()`` and ``weight_variance()``, shape (K,); also ``mean(n_outputs)``,
            ``hypothetical_variance(j)``, ``variance_reduction()``, ``uncertainty_reduction()``.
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
                            random_state: int | np.random.Generator | None = None) -> Skill:
        """Fit the kernel hyperparameters (and sigma_s^2) by maximising the log marginal
        likelihood summed over all weights (O(m^3) per optimiser step). Returns ``self``."""
        if not self._demonstrations:
            raise ValueError("fit_hyperparameters needs data: call add_demonstration(...) first")
        self.gp.fit_hyperparameters(fit_noise=fit_noise, n_restarts=n_restarts,
                                    random_state=random_state)
        return self

    def log_marginal_likelihood(self) -> float:
        """Log marginal likelihood of the weights under the current hyperparameters."""
        return self.gp.log_marginal_likelihood()

    # ------------------------------------------------------------------ persistence
    def get_config(self) -> dict:
        """The settings (JSON-able) that rebuild an empty skill of the same kind."""
        return {
            "n_basis": self.n_basis, "n_steps": self.n_steps, "ridge": self.ridge,
            "width": self.encoder.width, "noise": self.noise, "promp_noise": self.promp_noise,
            "prior_mean": self.prior_mean, "n_dims": self._n_dims,
            "kernel": kernel_to_dict(self.kernel),
        }

    @classmethod
    def from_config(cls, config: dict) -> Skill:
        """An empty skill with the settings of :meth:`get_config`."""
        config = dict(config)
        kernel = kernel_from_dict(config.pop("kernel"))
        return cls(kernel=kernel, **config)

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
        with path.open("wb") as handle:
            np.savez(handle, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Skill:
        """Read a skill written by :meth:`save`."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                config = json.loads(str(data["config"]))
                contexts = data["contexts"]
                trajectories = data["trajectories"]
        except (OSError, KeyError, ValueError) as error:
            raise ValueError(f"Expected a skill file written by Skill.save, could not read "
                             f"{path}: {error}") from None
        version = config.pop("format_version", None)
        if version != FORMAT_VERSION:
            raise ValueError(f"Expected skill format version {FORMAT_VERSION}, got {version}")
        skill = cls.from_config(config)
        for context, trajectory in zip(contexts, trajectories, strict=True):
            skill.add_demonstration(context, trajectory)
        return skill
