"""Standardization of contexts and trajectories, so that one set of defaults serves any units.

With ``Skill(normalize=True)`` the kernel sees contexts divided by their standard deviation per
dimension, and the GP regresses standardized weights ``w'_{n,d} = (w_{n,d} - mu_d) / sigma_d``
with ``mu_d``, ``sigma_d`` the mean and standard deviation of dimension d over every sample of
every demonstration: ``w'`` are the ridge weights of the standardized trajectory
``(tau_d - mu_d) / sigma_d``, that is ``(w_d - mu_d g) / sigma_d`` with ``g`` the ridge weights of
the constant 1 (the regression is linear). Because the normalized Gaussian basis sums to one at
every phase, a prediction ``w'`` decodes to ``Phi (sigma_d w'_d + mu_d 1) = sigma_d Phi w'_d +
mu_d``: answers scale exactly with the data's units (scikit-learn's ``normalize_y``, here for
every output dimension).

A standard deviation that is zero (one demonstration, or a dimension that never changes) is
replaced by one: that dimension is then not scaled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Standardization", "estimate_standardization"]


@dataclass(frozen=True)
class Standardization:
    """The affine map between data units and the model's units.

    Attributes
    ----------
    context_scale : ndarray, shape (n_context_dims,)
        Contexts are divided by it before the kernel sees them.
    offset : ndarray, shape (n_dims,)
        ``mu_d``.
    scale : ndarray, shape (n_dims,)
        ``sigma_d``.
    constant_weights : ndarray, shape (n_basis,)
        ``g``, the ridge weights of the constant trajectory 1.
    """

    context_scale: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    constant_weights: np.ndarray

    def to_model(self, weights: np.ndarray) -> np.ndarray:
        """Ridge weights of a data-unit trajectory (..., n_basis, n_dims) to model units."""
        return (weights - self.offset * self.constant_weights[:, None]) / self.scale

    def to_data(self, weights: np.ndarray) -> np.ndarray:
        """Model-unit weights (..., n_basis, n_dims) to data units."""
        return weights * self.scale + self.offset

    def same_as(self, other: Standardization | None) -> bool:
        return other is not None and all(
            np.array_equal(a, b) for a, b in zip(
                (self.context_scale, self.offset, self.scale, self.constant_weights),
                (other.context_scale, other.offset, other.scale, other.constant_weights),
                strict=True))


def _scale(values: np.ndarray, axis: int) -> np.ndarray:
    std = values.std(axis=axis)
    level = np.abs(values).max(axis=axis) + 1.0
    return np.where(std > 1e-12 * level, std, 1.0)


def estimate_standardization(contexts: np.ndarray, trajectories: np.ndarray,
                             constant_weights: np.ndarray) -> Standardization:
    """The standardization of a set of demonstrations.

    Parameters
    ----------
    contexts : ndarray, shape (m, n_context_dims)
    trajectories : ndarray, shape (m, n_steps, n_dims)
        The demonstrations on the skill's phase grid.
    constant_weights : ndarray, shape (n_basis,)
        The ridge weights of the constant trajectory 1.
    """
    samples = trajectories.reshape(-1, trajectories.shape[-1])
    return Standardization(context_scale=_scale(contexts, 0), offset=samples.mean(axis=0),
                           scale=_scale(samples, 0), constant_weights=constant_weights)
