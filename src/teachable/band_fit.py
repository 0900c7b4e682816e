"""The learned band's strength and scale, chosen by exact leave-one-out (beyond the thesis).

With ``weight_covariance="learned"`` the weights' covariance at a context is ``s^2(c)`` times

    gamma * E[B | Y] = gamma * (kappa diag(b0) + S) / (kappa + m)

(:mod:`teachable.gp.coregionalization`): ``kappa`` says how far the few demonstrations' own
scatter ``S`` is trusted against the diagonal ``b0``, ``gamma`` (:attr:`Skill.band_scale_`) how
wide the band is. Both are chosen to minimise the mean negative log predictive density of the
demonstrations held out one at a time, each predicted -- through its own context where
``context_phase`` says the context is a point of the path -- by the skill without it: its own
standardization, its own ``E[B | Y]``, the hyperparameters of the mean held. Nothing that is
scored has seen the demonstration it scores, so with three demonstrations the band is as wide
as predicting one of them from the other two showed it must be.

The same folds give the fit's leave-one-out path error against that of the context-free mean
(the average of the other demonstrations): when the first is not clearly below the second, the
prediction does not use the context, and the safety gate must not certify it
(:attr:`Skill.untrusted_fit_`).

``kappa`` is searched on :data:`PSEUDO_COUNTS`, ``gamma`` by a bounded scalar search for each.
A skill with more than :data:`MAX_FOLDS` demonstrations holds out that many, evenly spread.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["BandFit", "fit_band", "PSEUDO_COUNTS", "BAND_SCALE_BOUNDS", "MAX_FOLDS",
           "CONTEXT_USE_LIMIT"]

#: The pseudo-counts kappa searched (log-spaced over the prior's range).
PSEUDO_COUNTS = np.logspace(-2.0, 4.0, 13)

#: Factors tried on the fitted length scales (the marginal likelihood of a few demonstrations
#: cannot tell how fast the paths change between them; the held-out ones can).
LENGTH_SCALE_FACTORS = (1.0, 0.7, 0.5, 0.35, 0.25)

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
    kernel : sklearn Kernel
        The kernel with the chosen length scales.
    """

    pseudo_count: float
    band_scale: float
    nlpd: float
    error_ratio: float
    n_folds: int
    kernel: object = None

    @property
    def uses_context(self) -> bool:
        """Whether the held-out paths show that the prediction uses the context."""
        return bool(self.error_ratio < CONTEXT_USE_LIMIT)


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


def _fold_predictions(skill, held: np.ndarray, pseudo_count: float):
    """Per held-out item: its path on the phase grid, the prediction's mean, the band's part
    that scales with gamma, and the observation noise; shapes (n, T, D) and (n, D)."""
    truths, means, parts, observations = [], [], [], []
    for index, fold in held:
        fold._set_band(pseudo_count, 1.0)
        demonstration = skill.demonstrations[index]
        prediction = fold.predict(demonstration.context)
        observation = prediction.observation_noise
        truths.append(demonstration.trajectory)
        means.append(prediction.mean)
        parts.append(np.maximum(prediction.predictive_variance - observation[None, :], 0.0))
        observations.append(observation)
    return np.array(truths), np.array(means), np.array(parts), np.array(observations)


def _nlpd(squared_errors, parts, observations, band_scale: float) -> float:
    variance = band_scale * parts + observations[:, None, :]
    return float(np.mean(0.5 * np.log(2.0 * np.pi * variance) + 0.5 * squared_errors / variance))


def _best_scale(squared_errors, parts, observations) -> tuple[float, float]:
    low, high = np.log(BAND_SCALE_BOUNDS)
    result = minimize_scalar(
        lambda log_scale: _nlpd(squared_errors, parts, observations, float(np.exp(log_scale))),
        bounds=(low, high), method="bounded", options={"xatol": 1e-3})
    return float(np.exp(result.x)), float(result.fun)


def fit_band(skill) -> BandFit:
    """Choose kappa and gamma of a learned-covariance skill by exact leave-one-out.

    Parameters
    ----------
    skill : Skill
        With ``weight_covariance="learned"``, at least three demonstrations and the mean's
        hyperparameters (kernel, sigma_s^2, sigma_ProMP^2) already fitted; it is not changed.

    Returns
    -------
    BandFit
    """
    m = skill.n_demonstrations
    if m < 3:
        raise ValueError(f"Expected at least 3 demonstrations to hold one out, got {m}")
    indices = _held_out(m)
    best = None
    for factor in LENGTH_SCALE_FACTORS:
        kernel = _scaled_length_scales(skill.kernel_, factor)
        held = []
        for index in indices:
            fold = copy.deepcopy(skill)
            fold.gp.set_hyperparameters(kernel=kernel)
            fold.remove_demonstration(int(index))
            held.append((int(index), fold))
        for pseudo_count in PSEUDO_COUNTS:
            truths, means, parts, observations = _fold_predictions(skill, held,
                                                                   float(pseudo_count))
            squared_errors = (truths - means) ** 2
            scale, value = _best_scale(squared_errors, parts, observations)
            if best is None or value < best[0]:
                best = (value, float(pseudo_count), scale, squared_errors, kernel)
    value, pseudo_count, scale, squared_errors, kernel = best
    trajectories = np.array([d.trajectory for d in skill.demonstrations])
    others_mean = (trajectories.sum(axis=0)[None] - trajectories[indices]) / (m - 1)
    free_errors = (trajectories[indices] - others_mean) ** 2
    ratio = float(squared_errors.sum() / max(free_errors.sum(), 1e-300))
    return BandFit(pseudo_count, scale, value, ratio, len(indices), kernel)
