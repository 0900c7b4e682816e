"""The predictors compared by ``real-holdout``: teachable's models and independent baselines.

Each method takes the training demonstrations (contexts (m, c), trajectories on the phase grid
(m, T, D)) and a held-out context, and returns the predicted mean (T, D), the variance where
the held-out demonstration is expected (T, D) and a scalar uncertainty. A context is one or
more points of the path, ``Fold.via_phases`` says where (the start, phase 0.5, or both).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from teachable.basis import phase as phase_grid
from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.skill import Skill

__all__ = ["Fold", "Answer", "METHODS", "CURVE_METHODS", "TEACHABLE", "method_names", "scores",
           "context_spread"]


@dataclass(frozen=True)
class Fold:
    """One leave-one-out split.

    Attributes
    ----------
    contexts : ndarray, shape (m, n_context_dims)
    trajectories : ndarray, shape (m, n_steps, n_dims)
        The training demonstrations on the phase grid.
    raw : list of ndarray
        The same demonstrations as recorded (any length), for the skills.
    context : ndarray, shape (n_context_dims,)
        The held-out demonstration's context: its points at ``via_phases``, concatenated.
    settings : dict
        ``n_basis``, ``n_steps``, ``ridge`` and the fit's ``n_restarts``, ``random_state``.
    via_phases : tuple of float
        The phases whose points make up a context, each ``n_context_dims / len(via_phases)``
        position dimensions (the first of the trajectory's).
    """

    contexts: np.ndarray
    trajectories: np.ndarray
    raw: list
    context: np.ndarray
    settings: dict
    via_phases: tuple = (0.0,)

    def via_points(self) -> list[tuple[float, np.ndarray]]:
        """``(phase, point)`` of the held-out context, each point shape (n_position,)."""
        points = np.split(self.context, len(self.via_phases))
        return list(zip(self.via_phases, points, strict=True))


@dataclass(frozen=True)
class Answer:
    """A method's prediction for the held-out context.

    Attributes
    ----------
    mean, variance : ndarray, shape (n_steps, n_dims)
    uncertainty : float
    warnings : int
        Hyperparameter-at-bound warnings of the fit.
    """

    mean: np.ndarray
    variance: np.ndarray
    uncertainty: float
    warnings: int = 0


def scores(truth: np.ndarray, mean: np.ndarray, variance: np.ndarray, levels,
           n_position: int) -> dict:
    """Coverage of the central bands at ``levels`` (overall, per step, per dimension at 95 %),
    the Gaussian NLPD per coordinate and the RMS path error over the first ``n_position``
    dimensions, of a held-out trajectory ``truth`` (T, D) under ``mean`` and ``variance``."""
    z = np.abs(truth - mean) / np.sqrt(variance)
    critical = stats.norm.ppf(0.5 + np.asarray(levels) / 2)
    nlpd = 0.5 * np.log(2 * np.pi * variance) + 0.5 * z ** 2
    error = np.linalg.norm((truth - mean)[:, :n_position], axis=1)
    return {"coverage": [float(np.mean(z <= c)) for c in critical],
            "coverage_per_step": np.mean(z <= stats.norm.ppf(0.975), axis=1).tolist(),
            "coverage_per_dim": np.mean(z <= stats.norm.ppf(0.975), axis=0).tolist(),
            "nlpd": float(np.mean(nlpd)), "error": float(np.sqrt(np.mean(error ** 2)))}


def context_spread(contexts: np.ndarray) -> np.ndarray:
    """Per-dimension standard deviation of the contexts (floored), shape (n_context_dims,):
    where scikit-learn's length scales start."""
    return np.maximum(contexts.std(axis=0), 1e-3)


def _spread(trajectories: np.ndarray) -> np.ndarray:
    """Per-step, per-dimension variance of the training demonstrations (ddof 1)."""
    return np.maximum(trajectories.var(axis=0, ddof=1), 1e-12)


def _mean_std(variance: np.ndarray) -> float:
    return float(np.mean(np.sqrt(variance.sum(axis=1))))


def _skill_answer(fold: Fold, condition_on_context: bool = False, **kwargs) -> Answer:
    """A fitted skill's prediction at the held-out context; with ``condition_on_context``
    conditioned to pass through each of the context's points (``Prediction.condition``)."""
    s = fold.settings
    n_context = fold.contexts.shape[1]
    skill = Skill(n_basis=s["n_basis"], n_steps=s["n_steps"], ridge=s["ridge"],
                  kernel=ConstantKernel(1.0) * RBF(np.ones(n_context)), **kwargs)
    for context, trajectory in zip(fold.contexts, fold.raw, strict=True):
        skill.add_demonstration(context, trajectory)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", HyperparameterBoundWarning)
        skill.fit_hyperparameters(n_restarts=s["n_restarts"], random_state=s["random_state"])
    prediction = skill.predict(fold.context)
    if condition_on_context:
        for phase, point in fold.via_points():
            prediction = prediction.condition(phase, point, dims=list(range(point.shape[0])))
    n_warnings = sum(issubclass(w.category, HyperparameterBoundWarning) for w in caught)
    return Answer(prediction.mean, prediction.predictive_variance, prediction.uncertainty,
                  n_warnings)


def thesis_isotropic(fold: Fold) -> Answer:
    """The thesis' model as a new user runs it: data units, fitted hyperparameters."""
    return _skill_answer(fold)


def calibrated(fold: Fold) -> Answer:
    """Learned weight covariance on standardized data, fitted."""
    return _skill_answer(fold, weight_covariance="learned", normalize=True)


def calibrated_start(fold: Fold) -> Answer:
    """The calibrated skill, its prediction conditioned to start at the context."""
    return _skill_answer(fold, condition_on_context=True, weight_covariance="learned",
                         normalize=True)


def calibrated_through_context(fold: Fold) -> Answer:
    """The calibrated skill whose prediction passes through its context's points: the skill's
    ``context_phase`` is their phases, so its leave-one-out fit scores the band it gives."""
    phases = fold.via_phases
    return _skill_answer(fold, weight_covariance="learned", normalize=True,
                         context_phase=phases[0] if len(phases) == 1 else tuple(phases))


def context_free_mean(fold: Fold) -> Answer:
    variance = _spread(fold.trajectories)
    return Answer(fold.trajectories.mean(axis=0), variance, _mean_std(variance))


def nearest_context(fold: Fold) -> Answer:
    nearest = int(np.argmin(np.linalg.norm(fold.contexts - fold.context, axis=1)))
    variance = _spread(fold.trajectories)
    return Answer(fold.trajectories[nearest], variance, _mean_std(variance))


def _gpr(n_context: int, length_scale: np.ndarray | None = None) -> GaussianProcessRegressor:
    """ARD RBF + white noise, the length scales started at ``length_scale`` (default 1)."""
    start = np.ones(n_context) if length_scale is None else length_scale
    kernel = ConstantKernel(1.0) * RBF(start) + WhiteKernel(1e-2, (1e-8, 1e1))
    return GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2,
                                    random_state=0)


def _fit(model: GaussianProcessRegressor, X: np.ndarray, Y: np.ndarray):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        model.fit(X, Y)
    return sum(issubclass(w.category, ConvergenceWarning) for w in caught)


def sklearn_flat(fold: Fold, length_scale: np.ndarray | None = None) -> Answer:
    """scikit-learn's GPR on the flattened resampled trajectories (ARD RBF + white noise)."""
    m, T, D = fold.trajectories.shape
    model = _gpr(fold.contexts.shape[1], length_scale)
    n_warnings = _fit(model, fold.contexts, fold.trajectories.reshape(m, T * D))
    mean, std = model.predict(fold.context[None], return_std=True)
    variance = np.maximum(std.reshape(T, D) ** 2, 1e-12)
    return Answer(mean.reshape(T, D), variance, _mean_std(variance), n_warnings)


def sklearn_flat_spread(fold: Fold) -> Answer:
    """:func:`sklearn_flat` with its length scales started at the contexts' spread."""
    return sklearn_flat(fold, context_spread(fold.contexts))


def sklearn_weights(fold: Fold) -> Answer:
    """scikit-learn's GPR on the ProMP weights, decoded (the weights independent)."""
    s = fold.settings
    skill = Skill(n_basis=s["n_basis"], n_steps=s["n_steps"], ridge=s["ridge"])
    weights = np.array([skill.encoder.encode_on_phase(t) for t in fold.trajectories])
    m, N, D = weights.shape
    model = _gpr(fold.contexts.shape[1])
    n_warnings = _fit(model, fold.contexts, weights.reshape(m, N * D))
    mean, std = model.predict(fold.context[None], return_std=True)
    basis = skill.encoder.basis
    variance = np.maximum(np.einsum("tn,nd->td", basis ** 2, std.reshape(N, D) ** 2), 1e-12)
    return Answer(basis @ mean.reshape(N, D), variance, _mean_std(variance), n_warnings)


def promp_start(fold: Fold) -> Answer:
    """A classic ProMP of ``movement_primitives`` (EM imitation), conditioned on the context's
    points (the start, by default)."""
    from movement_primitives.promp import ProMP

    m, T, D = fold.trajectories.shape
    times = np.tile(phase_grid(T), (m, 1))
    promp = ProMP(n_dims=D, n_weights_per_dim=fold.settings["n_basis"])
    promp.imitate(times, fold.trajectories)
    conditioned = promp
    for phase, point in fold.via_points():
        n_point = point.shape[0]
        position = np.zeros(D)
        position[:n_point] = point
        covariance = np.diag([0.0] * n_point + [1e12] * (D - n_point))   # free dims: unseen
        conditioned = conditioned.condition_position(position, covariance, t=phase, t_max=1.0)
    grid = phase_grid(T)
    noise = float(getattr(promp, "variance", 0.0))
    variance = np.maximum(conditioned.var_trajectory(grid) + noise, 1e-12)
    return Answer(conditioned.mean_trajectory(grid), variance, _mean_std(variance))


def _promp_available() -> bool:
    try:
        import movement_primitives.promp  # noqa: F401
    except ImportError:
        return False
    return True


METHODS: dict[str, Callable[[Fold], Answer]] = {
    "thesis (isotropic)": thesis_isotropic,
    "calibrated": calibrated,
    "calibrated, start": calibrated_start,
    "context-free mean": context_free_mean,
    "nearest context": nearest_context,
    "GPR, flat trajectories": sklearn_flat,
    "GPR, weights": sklearn_weights,
    "ProMP, start": promp_start,
}

#: The methods of the learning curve (contexts that are points of the path): the calibrated
#: skill and the ProMP pass through the context's points.
CURVE_METHODS: dict[str, Callable[[Fold], Answer]] = {
    "thesis (isotropic)": thesis_isotropic,
    "calibrated": calibrated_through_context,
    "context-free mean": context_free_mean,
    "nearest context": nearest_context,
    "GPR, flat trajectories": sklearn_flat_spread,
    "ProMP, through the context": promp_start,
}

#: teachable's own configurations; the rest are baselines.
TEACHABLE = ("thesis (isotropic)", "calibrated", "calibrated, start")


def method_names() -> list[str]:
    """The methods available here (the ProMP baseline needs ``movement_primitives``)."""
    return [name for name in METHODS if name != "ProMP, start" or _promp_available()]
