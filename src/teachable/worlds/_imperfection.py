"""The human imperfection of the simulated teachers (drawing, §4.1, and kinesthetic, §4.2).

A person never draws or guides the same path twice. The teachers model that with three
effects on their ideal path ``p(u)``, phase u in [0, 1]:

* a random number of samples, uniform over ``n_samples`` (a person records for as long as
  it takes);
* a random monotone time warp ``u -> u + w sin(pi u)``, ``w ~ U(-0.25, 0.25) / pi`` (faster or
  slower in the middle, the same start and end);
* a smooth perturbation ``sum_k a_k sin(k pi u)``, k = 1..3, ``a_k ~ N(0, (size L / k)^2)`` per
  axis (times ``axis_scale``), with L the path's length: it vanishes at both ends, so a
  demonstration still starts at the start and reaches the goal.

A correction is pushed by ``sin(pi u) a`` with one ``a ~ N(0, scale^2)`` per axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import check_nonnegative

__all__ = ["HumanImperfection"]


@dataclass(frozen=True)
class HumanImperfection:
    """How imperfect a simulated teacher is (see the module docstring).

    Attributes
    ----------
    size : float
        Standard deviation of the first perturbation mode relative to the path length (0:
        ideal paths, only the number of samples varies).
    n_samples : (int, int)
        Smallest and largest number of samples of a demonstration (inclusive).
    axis_scale : tuple of float, optional
        Factor of the perturbation per axis (e.g. the arm's hand moves less up and down).
    """

    size: float
    n_samples: tuple[int, int]
    axis_scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        check_nonnegative(self.size, "imperfection")

    def demonstration(self, ideal_path: Callable[[np.ndarray], np.ndarray], length: float,
                      rng: np.random.Generator) -> np.ndarray:
        """A demonstration: ``ideal_path(phase)`` (shape (n, n_dims)) sampled at a random number
        of warped phases and perturbed.

        Parameters
        ----------
        ideal_path : callable
            The teacher's noise-free path at given phases, shape (n,) -> (n, n_dims).
        length : float
            L, the size of the movement (start to goal).
        rng : Generator

        Returns
        -------
        path : ndarray, shape (n_samples, n_dims)
        """
        n_samples = int(rng.integers(self.n_samples[0], self.n_samples[1] + 1))
        u = np.linspace(0.0, 1.0, n_samples)
        if self.size == 0:
            return ideal_path(u)
        warp = rng.uniform(-0.25, 0.25) / np.pi
        path = ideal_path(u + warp * np.sin(np.pi * u))
        for k in (1, 2, 3):
            a = rng.normal(0.0, self.size * length / k, size=path.shape[1])
            if self.axis_scale is not None:
                a = a * np.asarray(self.axis_scale)
            path = path + np.sin(k * np.pi * u)[:, None] * a[None, :]
        return path

    def nudge(self, path: np.ndarray, scale: float, rng: np.random.Generator) -> np.ndarray:
        """``path`` (n, n_dims) plus the smooth push ``sin(pi u) a`` of a correction,
        ``a ~ N(0, scale^2)`` per axis (``path`` itself when ``size`` is 0)."""
        if self.size == 0:
            return path
        u = np.linspace(0.0, 1.0, len(path))
        a = rng.normal(0.0, scale, size=path.shape[1])
        return path + np.sin(np.pi * u)[:, None] * a[None, :]
