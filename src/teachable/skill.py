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

from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ._validation import (
    check_bool,
    check_context,
    check_dim_names,
    check_index,
    check_int,
    check_nonnegative,
    check_positive,
    check_random_state,
)
from .context_points import check_context_phase, condition_on_context
from .demonstrations import Demonstration, TrainingSet
from .gp.candidates import CandidateSet
from .gp.coregionalization import check_prior_correlation
from .gp.regressor import PriorMean, SharedKernelGP
from .many_contexts import ContextPredictor, ManyContextQueries
from .normalization import Standardization
from .persistence import load_skill, save_skill, skill_config, skill_from_config
from .pose import PoseFrame, check_space
from .pose_space import PoseSpaceMixin
from .prediction import Prediction
from .promp import ProMPEncoder
from .skill_fit import FittedHyperparameters

if TYPE_CHECKING:
    from .gp.numpy_kernels import Kernel

__all__ = ["Skill", "Prediction", "Demonstration"]


WeightCovariance = Literal["isotropic", "learned"]

#: Default pseudo-count kappa of the learned covariance's prior before it is fitted.
DEFAULT_PSEUDO_COUNT = 2.0


class Skill(FittedHyperparameters, ManyContextQueries, PoseSpaceMixin):
    """Learn trajectories as a function of a context, and know how uncertain they are.

    Parameters
    ----------
    n_basis : int
        Gaussian basis functions per dimension N (thesis: 5 for the 2-D toy, 20 on the arm),
        in [1, 1000].
    n_steps : int
        Phase samples T of every trajectory (thesis: 50), in [2, 100000]; ``n_basis *
        n_steps`` is at most 2**24.
    ridge : float
        Ridge factor lambda of the weight regression (thesis: 1e-4 toy, 0.01 arm); 0 only
        where the T phase samples determine the N weights (``Phi^T Phi`` positive definite).
    kernel : Kernel, optional
        Covariance over contexts shared by all weights: a kernel of
        :mod:`teachable.gp.numpy_kernels` or any scikit-learn kernel. Default: the thesis'
        squared exponential ``ConstantKernel(1.0) * RBF(1.0)``: sigma_k^2 = 1, l = 1 in
        context units (in standard deviations of the contexts with ``normalize=True``). Never
        changed: the kernel in use is :attr:`kernel_`.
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
        inverse-Wishart prior with mean the weights' spread (``diag``, or correlated by
        ``prior_correlation``) and the strength of ``pseudo_count`` demonstrations
        (:mod:`teachable.gp.coregionalization`): the bands
        follow where and how people vary. The mean and the cost of scoring are the same.
    normalize : bool
        Standardize contexts and trajectories internally (:mod:`teachable.normalization`), so
        that the defaults serve any units; predictions, bands and uncertainty stay in data
        units. Every edit then refactors (O(m^3)): the standardization follows the data.
    context_phase : float or sequence of float, optional
        The context is the position at this phase (1: the goal, 0: the start) of the first
        ``n_context_dims`` trajectory dimensions: predictions are conditioned to pass through
        it (:meth:`Prediction.condition`), so they head for their goal however uncertain.
        Several phases: the context is the points at those phases one after the other
        (:mod:`teachable.context_points`), e.g. ``(0.0, 0.5)`` for a start and a via-point.
    pseudo_count : float
        kappa of the learned covariance's prior until :meth:`fit_hyperparameters` fits it.
    prior_correlation : float
        rho in [0, 1) of the learned covariance's prior: the weights of basis functions i and j
        of one dimension correlate ``rho^|i - j|`` (:mod:`teachable.gp.coregionalization`), so
        a demonstration's deviation from the mean path is smooth and a via-point (the goal of
        ``context_phase=1.0``) moves the whole path. 0, the default, is the diagonal prior.
        With few demonstrations of a goal-conditioned skill 0.95 predicts far better
        (``docs/calibration.md``); "learned" only.
    dim_names : sequence of str, optional
        Names of the trajectory dimensions (e.g. ``("px", "py", "pz")``), kept with the skill
        for exports.
    space : {"position", "pose", "pose+gripper"}
        "position": trajectories of any D Euclidean columns. "pose": (T, 7) ``[px, py, pz, qw,
        qx, qy, qz]`` with scalar-first unit quaternions; "pose+gripper": (T, 8), the
        gripper's opening last. Poses are learned in the tangent space of a reference
        orientation (:mod:`teachable.pose`; the model's D, :attr:`n_dims`, is then 6 or 7),
        predictions are :class:`~teachable.pose_prediction.PosePrediction` and the gripper a
        step (:mod:`teachable.gripper`).
    reference_orientation : array-like, shape (4,), optional
        q_ref of a pose skill; default: the chordal mean orientation of the first
        demonstration it takes (a refused one fixes nothing), kept while the skill has data.

    Notes
    -----
    The thesis never prints sigma_k, l, sigma_s or sigma_ProMP. The defaults suit contexts and
    trajectories in units of order one; for other units pass ``normalize=True``, a kernel with a
    matching length scale, or call :meth:`fit_hyperparameters`. The experiments set them in their
    configs and keep the thesis' model.

    A skill composes two collaborators with their own state: its
    :class:`~teachable.demonstrations.TrainingSet` (the items, their weights and the
    standardization) and its :class:`~teachable.many_contexts.ContextPredictor` (the band in
    use and what the model answers for contexts).
    """

    def __init__(self, n_basis: int = 5, n_steps: int = 50, ridge: float = 1e-4, *,
                 kernel: Kernel | None = None, noise: float = 1e-4, promp_noise: float = 1e-4,
                 prior_mean: PriorMean | None = None, width: float | None = None,
                 n_dims: int | None = None, weight_covariance: WeightCovariance = "isotropic",
                 normalize: bool = False,
                 context_phase: float | tuple[float, ...] | None = None,
                 pseudo_count: float = DEFAULT_PSEUDO_COUNT, prior_correlation: float = 0.0,
                 dim_names: tuple[str, ...] | list[str] | None = None,
                 space: str = "position", reference_orientation=None) -> None:
        self._frame = PoseFrame(check_space(space), reference_orientation)
        if self._frame.is_pose:
            if n_dims is not None and n_dims != self._frame.n_tangent:
                raise ValueError(f"Expected n_dims {self._frame.n_tangent} (the tangent "
                                 f"dimensions of space {space!r}) or None, got {n_dims!r}")
            n_dims = self._frame.n_tangent
        self.encoder = ProMPEncoder(n_basis=n_basis, n_steps=n_steps, ridge=ridge, width=width)
        if prior_mean is None:
            prior_mean = ("mean" if normalize is True or weight_covariance == "learned"
                          else "zero")
        self.gp = SharedKernelGP(kernel=kernel, noise=noise, prior_mean=prior_mean)
        self.promp_noise = check_nonnegative(promp_noise, "promp_noise")
        n_dims = None if n_dims is None else check_int(n_dims, "n_dims", 1)
        if weight_covariance not in ("isotropic", "learned"):
            raise ValueError(f"Expected weight_covariance 'isotropic' or 'learned', got "
                             f"{weight_covariance!r}")
        self.weight_covariance = weight_covariance
        self.normalize = check_bool(normalize, "normalize")
        self.context_phase = check_context_phase(context_phase)
        self.pseudo_count = check_positive(pseudo_count, "pseudo_count")
        self.prior_correlation = check_prior_correlation(prior_correlation, weight_covariance)
        self.dim_names = check_dim_names(dim_names, self._frame.n_columns or n_dims)
        self._training = TrainingSet(self.encoder, self.gp, self.normalize, n_dims,
                                     self._frame.n_columns, self.dim_names, self.context_phase)
        self._predictor = ContextPredictor(self._training, weight_covariance, self.promp_noise,
                                           self.context_phase, self.pseudo_count,
                                           self.prior_correlation)
        self._fitted = False
        self._untrusted: tuple[str, ...] = ()            # why the gate must not trust the fit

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
    def standardization_(self) -> Standardization | None:
        """The standardization in use (``normalize=True``, with data), else None."""
        return self._training.standardization

    @property
    def prior_mean(self) -> str:
        return self.gp.prior_mean

    @property
    def n_dims(self) -> int | None:
        """Trajectory dimensions D (None until known)."""
        return self._training.n_dims

    @property
    def n_context_dims(self) -> int | None:
        """Context size (None before the first demonstration)."""
        return None if self.gp.X_ is None else self.gp.X_.shape[1]

    @property
    def n_demonstrations(self) -> int:
        return len(self._training)

    def __len__(self) -> int:
        return len(self._training)

    @property
    def demonstrations(self) -> tuple[Demonstration, ...]:
        """The training items, in index order."""
        return self._training.items

    @property
    def _demonstrations(self) -> TrainingSet:
        """The training set, for the space hooks (:class:`PoseSpaceMixin`)."""
        return self._training

    @property
    def contexts(self) -> np.ndarray:
        """Training contexts, shape (m, n_context_dims) (empty (0, 0) before any)."""
        return self._training.contexts

    def __repr__(self) -> str:
        return (f"Skill(n_basis={self.n_basis}, n_steps={self.n_steps}, ridge={self.ridge:g}, "
                f"kernel_={self.kernel_}, noise_={self.noise_:g}, "
                f"weight_covariance={self.weight_covariance!r}, normalize={self.normalize}, "
                f"prior_mean={self.prior_mean!r}, n_demonstrations={self.n_demonstrations})")

    # ------------------------------------------------------------------ demonstrations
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
        demonstration, reference = self._make_demonstration(context, trajectory, times,
                                                            noise_scale)
        index = self._training.add(demonstration, candidates)
        self._frame.adopt(reference)       # a refused demonstration leaves the frame as it is
        return index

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
        index = check_index(index, len(self._training))
        old = self._training[index]
        demonstration, reference = self._make_demonstration(
            old.context if context is None else context, trajectory, times,
            old.noise_scale if noise_scale is None else noise_scale)
        self._training.replace(index, demonstration)
        self._frame.adopt(reference)

    def remove_demonstration(self, index: int) -> Demonstration:
        """Remove demonstration ``index`` and return it; later indices shift down by one."""
        return self._training.remove(index)

    def find_demonstration(self, context, tolerance: float = 1e-9) -> int | None:
        """Index of the demonstration whose context is within ``tolerance`` (Euclidean
        distance; finite, >= 0), or None.

        Raises
        ------
        ValueError
            For a context that is not one of the skill's (checked even without
            demonstrations), or a tolerance that is not a finite number >= 0.
        """
        return self._training.find(context, tolerance)

    def _make_demonstration(self, context, trajectory, times, noise_scale: float = 1.0
                            ) -> tuple[Demonstration, np.ndarray | None]:
        """The item of a demonstration given in the skill's space, and the reference
        orientation to adopt once the skill has taken it (None: keep the reference)."""
        context = check_context(context, self.n_context_dims)
        tangent, reference = self._encode_space(trajectory)
        return self._training.make(context, tangent, times, noise_scale), reference

    # ------------------------------------------------------------------ prediction
    def predict(self, context) -> Prediction:
        """The predicted trajectory distribution for one context, in data units (a pose
        skill's: a :class:`~teachable.pose_prediction.PosePrediction`).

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
        return self._in_space(self.predict_model(context), context)

    def predict_model(self, context) -> Prediction:
        """:meth:`predict` in the model's coordinates (a pose skill's tangent space; the same
        as :meth:`predict` for ``space="position"``)."""
        context = check_context(context, self.n_context_dims)
        prediction = self._predictor.predict(context)
        if self.context_phase is not None and len(self._training):
            prediction = condition_on_context(prediction, self.context_phase, context)
        return prediction

    def weight_posterior(self, context) -> tuple[np.ndarray, float]:
        """Posterior of the weights: mean, shape (n_basis, n_dims), and the scalar variance
        ``s^2`` (the covariance of the flattened weights is ``s^2 B``, see
        :meth:`weight_scale_matrix`)."""
        prediction = self.predict_model(context)
        return prediction.weight_mean, prediction.weight_variance

    def sample(self, context, n_samples: int = 1,
               random_state: int | np.random.Generator | None = None,
               predictive: bool = False) -> np.ndarray:
        """Sample trajectories: of the mean path's distribution (``variance``), or with
        ``predictive=True`` of a new demonstration's (``predictive_variance``).

        Returns
        -------
        samples : ndarray, shape (n_samples, n_steps, n_dims)
            (a pose skill's: its 7 or 8 columns, the gripper a step at a sampled phase)
        """
        n_samples = check_int(n_samples, "n_samples", 1)
        rng = check_random_state(random_state)
        prediction = self.predict_model(context)
        weights = self._predictor.sample_weights(prediction, n_samples, rng, predictive)
        noise = np.sqrt(prediction.observation_noise) * rng.standard_normal(
            (n_samples, *prediction.mean.shape))
        samples = np.einsum("tn,knd->ktd", self.encoder.basis, weights) + noise
        return self._samples_in_space(samples, prediction.context, rng)

    # ------------------------------------------------------------------ persistence
    def get_config(self) -> dict:
        """The settings (JSON-able) that rebuild an empty skill of the same kind.

        The hyperparameters as passed are at the top level (``kernel``, ``noise``,
        ``promp_noise``, ``pseudo_count``); after :meth:`fit_hyperparameters` the fitted ones
        in use are under ``"fitted"`` (``kernel_``, ``noise_``, ``promp_noise_``,
        ``pseudo_count_``), and :meth:`from_config` restores both.
        """
        return skill_config(self)

    @classmethod
    def from_config(cls, config: dict) -> Skill:
        """A skill with the settings (and fitted hyperparameters) of :meth:`get_config`, and
        no demonstrations."""
        return skill_from_config(cls, config)

    def save(self, path: str | Path) -> None:
        """Write the skill to a ``.npz`` file (no pickle: arrays and a JSON header)."""
        save_skill(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Skill:
        """Read a skill written by :meth:`save`."""
        return load_skill(cls, path)
