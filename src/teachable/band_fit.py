"""The learned band's strength and scale, chosen by exact leave-one-out (beyond the thesis).

With ``weight_covariance="learned"`` the weights' covariance at a context is ``s^2(c)`` times

    gamma * E[B | Y] = gamma * (kappa B0 + S) / (kappa + m)

(:mod:`teachable.gp.coregionalization`): ``kappa`` says how far the few demonstrations' own
scatter ``S`` is trusted against the prior mean ``B0``, ``gamma`` (:attr:`Skill.band_scale_`) how
wide the band is. Both are chosen to minimise the mean negative log predictive density of the
demonstrations held out one at a time, each predicted -- through its own context where
``context_phase`` says the context is a point of the path -- by the skill without it: its own
standardization, its own ``E[B | Y]``, the hyperparameters of the mean held. Nothing that is
scored has seen the demonstration it scores, so with three demonstrations the band is as wide
as predicting one of them from the other two showed it must be.

The same folds give the fit's leave-one-out path error against that of the context-free mean
(the average of the other demonstrations): when the first is not clearly below the second, the
prediction does not use the context, and the safety gate must not certify it
(:attr:`Skill.untrusted_fit_`) -- unless the context is a point of the path (``context_phase``),
through which every prediction passes whatever the fit.

``kappa`` is searched on :data:`PSEUDO_COUNTS`, ``gamma`` by a bounded scalar search for each.
The mean's length scales and sigma_s^2 stay the marginal likelihood's unless another setting of
:func:`_mean_settings` predicts the held-out items better by more than one standard error of the
per-fold difference (a few folds choosing among twenty settings would otherwise choose noise).
A skill with more than :data:`MAX_FOLDS` demonstrations holds out that many, evenly spread.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .band_folds import fold_predictions

__all__ = ["BandFit", "fit_band", "minimum_evidence", "PSEUDO_COUNTS", "BAND_SCALE_BOUNDS",
           "MAX_FOLDS", "CONTEXT_USE_LIMIT"]

#: The pseudo-counts kappa searched (log-spaced over the prior's range).
PSEUDO_COUNTS = np.logspace(0.0, 4.0, 5)

#: Factors tried on the fitted length scales (the marginal likelihood of a few demonstrations
#: cannot tell how fast the paths change between them; the held-out ones can).
LENGTH_SCALE_FACTORS = (6.0, 2.5, 1.0, 0.6, 0.35)

#: Levels of sigma_s^2 (in the model's units, where the kernel's amplitude is one) tried beside
#: the fitted one: a few demonstrations' marginal likelihood often explains a person's
#: imperfection as the context's doing, or the context's doing as noise.
NOISE_LEVELS = (1e-3, 1e-2, 1e-1)

#: The length-scale factor of the context-free reference: the kernel matrix is then constant
#: and the prediction the average of the other demonstrations whatever sigma_s^2 (through its
#: context with ``context_phase``).
FLAT_FACTOR = 1e4

#: Beyond this many demonstrations only the band is chosen (the mean keeps its fit).
MAX_SEARCHED = 200

#: Bounds of the band scale gamma.
BAND_SCALE_BOUNDS = (1e-3, 1e3)

#: At most this many demonstrations are held out (evenly spread over the items).
MAX_FOLDS = 40

#: The fit uses the context only if its leave-one-out path error is below this fraction of the
#: context-free mean's (mean squared errors).
CONTEXT_USE_LIMIT = 0.95


@dataclass(frozen=True)
class BandFit:
    """What :func:`fit_band` chose and measured.

    Attributes
    ----------
    pseudo_count : float
        kappa.
    band_scale : float
        gamma.
    nlpd : float
        Mean negative log predictive density per held-out coordinate at the optimum.
    error_ratio : float
        Leave-one-out mean squared path error of the skill over that of the context-free mean
        (below :data:`CONTEXT_USE_LIMIT`: the prediction uses the context).
    n_folds : int
        Demonstrations held out.
    kernel : Kernel
        The mean's kernel (the chosen length scales).
    noise : float
        The mean's sigma_s^2.
    """

    pseudo_count: float
    band_scale: float
    nlpd: float
    error_ratio: float
    n_folds: int
    kernel: object = None
    noise: float | None = None

    @property
    def uses_context(self) -> bool:
        """Whether the held-out paths show that the prediction uses the context."""
        return bool(self.error_ratio < CONTEXT_USE_LIMIT)


def minimum_evidence(n_context_dims: int) -> int:
    """The fewest demonstrations whose fit the gate trusts: ``2 (d + 1)`` for a d-dimensional
    context, twice what it takes to tell a path's change along every context direction from
    its offset (with fewer, the held-out items cannot show how fast the paths change between
    the demonstrations, and the band says nothing reliable there)."""
    return 2 * (int(n_context_dims) + 1)


def _scaled_length_scales(kernel, factor: float):
    """``kernel`` with every free length scale times ``factor``."""
    if factor == 1.0:
        return kernel
    theta = kernel.theta.copy()
    index = 0
    for hyperparameter in kernel.hyperparameters:
        if hyperparameter.fixed:
            continue
        if hyperparameter.name.endswith("length_scale"):
            theta[index:index + hyperparameter.n_elements] += np.log(factor)
        index += hyperparameter.n_elements
    return kernel.clone_with_theta(theta)


def _held_out(n_items: int) -> np.ndarray:
    if n_items <= MAX_FOLDS:
        return np.arange(n_items)
    return np.unique(np.linspace(0, n_items - 1, MAX_FOLDS).round().astype(int))


def _fold_nlpd(squared_errors, parts, observations, band_scale: float) -> np.ndarray:
    """Each fold's mean negative log predictive density per coordinate, shape (n_folds,)."""
    variance = band_scale * parts + observations[:, None, :]
    return np.mean(0.5 * np.log(2.0 * np.pi * variance) + 0.5 * squared_errors / variance,
                   axis=(1, 2))


def _nlpd(squared_errors, parts, observations, band_scale: float) -> float:
    return float(np.mean(_fold_nlpd(squared_errors, parts, observations, band_scale)))


def _best_scale(squared_errors, parts, observations) -> tuple[float, float]:
    low, high = np.log(BAND_SCALE_BOUNDS)
    result = minimize_scalar(
        lambda log_scale: _nlpd(squared_errors, parts, observations, float(np.exp(log_scale))),
        bounds=(low, high), method="bounded", options={"xatol": 1e-3})
    return float(np.exp(result.x)), float(result.fun)


def _folds(skill, indices: np.ndarray) -> list:
    """``(index, a copy of the skill without item index)`` for every held-out index."""
    held = []
    for index in indices:
        fold = copy.deepcopy(skill)
        fold.remove_demonstration(int(index))
        held.append((int(index), fold))
    return held


def _with(held: list, kernel, noise: float) -> list:
    """The folds, refactored with this kernel and sigma_s^2 (each keeps its standardization)."""
    for _, fold in held:
        fold.gp.set_hyperparameters(kernel=kernel, noise=noise)
    return held


def _squared_errors(truths, means) -> np.ndarray:
    return (truths - means) ** 2


@dataclass(frozen=True)
class _Scored:
    """One mean setting's best band on the folds."""

    nlpd: float
    pseudo_count: float
    band_scale: float
    squared_errors: np.ndarray      # (n_folds, n_steps, n_dims)
    fold_nlpd: np.ndarray           # (n_folds,)
    kernel: object
    noise: float


def _score(skill, held: list, kernel, noise: float) -> _Scored:
    """The best (kappa, gamma) of the folds refactored with this mean setting, with their
    squared errors and per-fold NLPD there (with ``context_phase`` the mean depends on kappa:
    the via-point's gain follows E[B | Y])."""
    best = None
    predictions = fold_predictions(skill, _with(held, kernel, noise), PSEUDO_COUNTS)
    for pseudo_count, folds in zip(PSEUDO_COUNTS, predictions, strict=True):
        squared_errors = _squared_errors(folds.truths, folds.means)
        scale, value = _best_scale(squared_errors, folds.parts, folds.observations)
        if best is None or value < best.nlpd:
            best = _Scored(value, float(pseudo_count), scale, squared_errors,
                           _fold_nlpd(squared_errors, folds.parts, folds.observations, scale),
                           kernel, noise)
    return best


def _mean_settings(skill, search_noise: bool) -> list[tuple]:
    """The (kernel, sigma_s^2) the held-out items choose among, the fitted pair first: the
    fitted length scales times each of :data:`LENGTH_SCALE_FACTORS`, with the fitted sigma_s^2
    and (``search_noise``) each of :data:`NOISE_LEVELS`; only the fitted pair beyond
    :data:`MAX_SEARCHED` items."""
    kernel, noise = skill.kernel_, skill.noise_
    if skill.n_demonstrations > MAX_SEARCHED:
        return [(kernel, noise)]
    levels = (noise, *(level for level in NOISE_LEVELS
                       if search_noise and not np.isclose(level, noise)))
    factors = (1.0, *(factor for factor in LENGTH_SCALE_FACTORS if factor != 1.0))
    return [(_scaled_length_scales(kernel, factor), level)
            for level in levels for factor in factors]


def _chosen(scored: list[_Scored]) -> _Scored:
    """The one-standard-error rule: the fitted setting (``scored[0]``) unless the lowest
    held-out NLPD beats it by more than the standard error of their per-fold difference."""
    fitted = scored[0]
    best = min(scored, key=lambda entry: entry.nlpd)
    difference = fitted.fold_nlpd - best.fold_nlpd
    if best is fitted or len(difference) < 2:
        return best
    standard_error = float(np.std(difference, ddof=1) / np.sqrt(len(difference)))
    return best if float(np.mean(difference)) > standard_error else fitted


def fit_band(skill, search_noise: bool = True) -> BandFit:
    """Choose the band (kappa, gamma) and, among :func:`_mean_settings`, the mean's length
    scales and sigma_s^2 of a learned-covariance skill by exact leave-one-out (the fitted
    ones unless another setting is better by more than a standard error, :func:`_chosen`);
    measure the context's use against the context-free mean (:data:`FLAT_FACTOR`).

    Parameters
    ----------
    skill : Skill
        With ``weight_covariance="learned"``, at least three demonstrations and the mean's
        hyperparameters (kernel, sigma_s^2, sigma_ProMP^2) already fitted; it is not changed.
    search_noise : bool
        Also choose sigma_s^2 (False keeps the skill's, as ``fit_noise=False`` asks).

    Returns
    -------
    BandFit
    """
    m = skill.n_demonstrations
    if m < 3:
        raise ValueError(f"Expected at least 3 demonstrations to hold one out, got {m}")
    indices = _held_out(m)
    held = _folds(skill, indices)
    choice = _chosen([_score(skill, held, kernel, noise)
                      for kernel, noise in _mean_settings(skill, search_noise)])
    flat = _scaled_length_scales(skill.kernel_, FLAT_FACTOR)     # sigma_s^2 = 1: well posed,
    folds, = fold_predictions(skill, _with(held, flat, 1.0), [choice.pseudo_count])  # the
    flat_errors = _squared_errors(folds.truths, folds.means)                    # mean is exact
    ratio = float(choice.squared_errors.sum() / max(flat_errors.sum(), 1e-300))
    return BandFit(choice.pseudo_count, choice.band_scale, choice.nlpd, ratio, len(indices),
                   choice.kernel, choice.noise)
