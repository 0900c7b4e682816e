"""The gripper as a step: when it switches, and how far it opens.

A gripper's opening is piecewise constant: open, then closed at the grasp, open again at the
release. A ProMP would smooth each switch into a ramp, so the skill learns the switches as
events instead. Every demonstration's gripper column (on the skill's phase grid) gives the
phases of its k switches (where the opening crosses the midpoint of its range, interpolated
between samples) and its k + 1 levels (the median opening between switches). A Gaussian
process over the contexts (scikit-learn's, with a fitted squared-exponential kernel and white
noise) predicts each switch phase and each level with its standard deviation; the predicted
opening switches exactly once per event, at the predicted phase.

With the switch phase z_j ~ N(mu_j, sigma_j^2) (independent) and the levels a_i ~ N(a_i,
sigma_a,i^2), the opening at phase z is level i with probability P_i(z) = p_i(z) - p_{i+1}(z),
p_i(z) = Phi((z - mu_i) / sigma_i) (p_0 = 1, p_{k+1} = 0), so its standard deviation is that of
the mixture: ``sum_i P_i (a_i^2 + sigma_a,i^2) - (sum_i P_i a_i)^2``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

__all__ = ["gripper_events", "GripperModel", "GripperPrediction"]

#: A gripper column whose range is below this (data units) never switches.
_MIN_RANGE = 1e-9


def gripper_events(opening: np.ndarray, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The switches of one demonstration's gripper.

    Parameters
    ----------
    opening : ndarray, shape (T,)
        The opening on the phase grid.
    phases : ndarray, shape (T,)

    Returns
    -------
    switch_phases : ndarray, shape (k,)
        Where the opening crosses the midpoint of its range (linear between samples).
    levels : ndarray, shape (k + 1,)
        The median opening before, between and after the switches.
    """
    low, high = float(np.min(opening)), float(np.max(opening))
    if high - low <= _MIN_RANGE * max(1.0, abs(high)):
        return np.zeros(0), np.array([float(np.median(opening))])
    above = opening >= 0.5 * (low + high)
    crossings = np.flatnonzero(above[1:] != above[:-1])
    middle = 0.5 * (low + high)
    a, b = opening[crossings], opening[crossings + 1]
    fraction = (middle - a) / (b - a)
    switches = phases[crossings] + fraction * (phases[crossings + 1] - phases[crossings])
    bounds = np.concatenate([[0], crossings + 1, [len(opening)]])
    levels = np.array([float(np.median(opening[i:j]))
                       for i, j in zip(bounds[:-1], bounds[1:], strict=True)])
    return switches, levels


@dataclass(frozen=True)
class GripperPrediction:
    """The predicted gripper of one context.

    Attributes
    ----------
    switch_phases, switch_std : ndarray, shape (k,)
        Each switch's phase (sorted) and its standard deviation.
    levels, level_std : ndarray, shape (k + 1,)
        The opening before, between and after the switches, and their standard deviations.
    """

    switch_phases: np.ndarray
    switch_std: np.ndarray
    levels: np.ndarray
    level_std: np.ndarray

    def opening(self, phases: np.ndarray, switch_phases: np.ndarray | None = None,
                levels: np.ndarray | None = None) -> np.ndarray:
        """The step: the level of as many switches as lie at or before each phase, (T,)."""
        switches = self.switch_phases if switch_phases is None else switch_phases
        levels = self.levels if levels is None else levels
        return levels[np.searchsorted(np.sort(switches), phases, side="right")]

    def std(self, phases: np.ndarray) -> np.ndarray:
        """The opening's standard deviation per phase (the mixture of the module), (T,)."""
        sigma = np.maximum(self.switch_std, 1e-12)
        passed = ndtr((phases[:, None] - self.switch_phases[None, :]) / sigma[None, :])
        p = np.concatenate([np.ones((len(phases), 1)), passed,
                            np.zeros((len(phases), 1))], axis=1)
        weight = np.clip(p[:, :-1] - p[:, 1:], 0.0, 1.0)
        mean = weight @ self.levels
        second = weight @ (self.levels ** 2 + self.level_std ** 2)
        return np.sqrt(np.maximum(second - mean ** 2, 0.0))

    def sample(self, phases: np.ndarray, n_samples: int,
               rng: np.random.Generator) -> np.ndarray:
        """Steps drawn with their switch phases and levels, shape (n_samples, T)."""
        k = len(self.switch_phases)
        switches = self.switch_phases + self.switch_std * rng.standard_normal((n_samples, k))
        levels = self.levels + self.level_std * rng.standard_normal((n_samples, k + 1))
        return np.array([self.opening(phases, s, a) for s, a in zip(switches, levels, strict=True)])


class GripperModel:
    """Switch phases and levels as functions of the context (one scikit-learn GP over all).

    Parameters
    ----------
    contexts : ndarray, shape (m, n_context_dims)
    openings : ndarray, shape (m, T)
        The demonstrations' gripper columns on the phase grid ``phases`` (T,).
    phases : ndarray, shape (T,)
    """

    def __init__(self, contexts: np.ndarray, openings: np.ndarray, phases: np.ndarray) -> None:
        events = [gripper_events(opening, phases) for opening in openings]
        counts = sorted({len(switches) for switches, _ in events})
        if len(counts) != 1:
            raise ValueError(f"Expected every demonstration's gripper to switch the same "
                             f"number of times, got {counts} switches")
        self.n_switches = counts[0]
        self._resolution = float(phases[1] - phases[0]) / np.sqrt(12.0)
        self._targets = np.array([np.concatenate([s, a]) for s, a in events])   # (m, 2k + 1)
        # targets standardized here: a target every demonstration shares has no spread
        self._offset = self._targets.mean(axis=0)
        self._spread = self._targets.std(axis=0)
        self._gp = None
        if len(contexts) >= 2 and np.ptp(contexts, axis=0).max() > 0 and self._spread.max() > 0:
            # scikit-learn's GP, imported only when a pose+gripper skill fits its gripper
            from sklearn.exceptions import ConvergenceWarning
            from sklearn.gaussian_process import GaussianProcessRegressor
            from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

            scale = np.where(np.std(contexts, axis=0) > 0, np.std(contexts, axis=0), 1.0)
            self._scale = scale
            kernel = (ConstantKernel(1.0, (1e-3, 1e3))
                      * RBF(np.ones(contexts.shape[1]), (1e-2, 1e2))
                      + WhiteKernel(0.1, (1e-6, 1e1)))
            self._gp = GaussianProcessRegressor(kernel, random_state=0)
            with warnings.catch_warnings():        # a length scale at a bound: a flat trend
                warnings.simplefilter("ignore", ConvergenceWarning)
                self._gp.fit(contexts / scale, (self._targets - self._offset)
                             / np.where(self._spread > 0, self._spread, 1.0))

    def predict(self, context: np.ndarray) -> GripperPrediction:
        """The gripper at ``context`` (n_context_dims,)."""
        k = self.n_switches
        if self._gp is None:
            mean = self._offset
            std = (self._targets.std(axis=0, ddof=1) if len(self._targets) > 1
                   else np.zeros_like(mean))
        else:
            mean, std = self._gp.predict((context / self._scale)[None, :], return_std=True)
            mean = self._offset + self._spread * mean.reshape(-1)
            std = self._spread * std.reshape(-1)
        switch_std = np.maximum(std[:k], self._resolution)
        order = np.argsort(mean[:k])
        return GripperPrediction(mean[:k][order], switch_std[order], mean[k:], std[k:])
