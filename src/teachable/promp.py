"""ProMP encoding of trajectories (thesis §2.3 and §3.1).

A trajectory ``tau`` of ``n_steps`` samples and ``D`` dimensions is represented as ``tau = Phi w``
with ``Phi`` the (n_steps, N) matrix of normalized Gaussian basis functions; the weights of each
dimension come from linear ridge regression, ``w_d = (Phi^T Phi + lambda I)^-1 Phi^T tau_d``.
Demonstrations of any length, or with any time stamps, are first resampled onto the phase.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ._validation import check_array, check_int, check_nonnegative, check_times, check_trajectory
from .basis import default_width, gaussian_basis, phase

__all__ = ["resample", "weights_from_trajectory", "trajectory_from_weights", "ProMPEncoder"]


def resample(trajectory, n_steps: int, times=None) -> np.ndarray:
    """Resample a trajectory onto ``n_steps`` equally spaced phase values by linear interpolation.

    Parameters
    ----------
    trajectory : array-like, shape (n_samples, n_dims)
        The recorded samples, at least two.
    n_steps : int
        Number of output samples.
    times : array-like, shape (n_samples,), optional
        Time stamps, strictly increasing (any unit and offset: they are mapped onto [0, 1]).
        Default: equally spaced.

    Returns
    -------
    resampled : ndarray, shape (n_steps, n_dims)
    """
    trajectory = check_trajectory(trajectory)
    n_steps = check_int(n_steps, "n_steps", 2)
    n_samples = trajectory.shape[0]
    if times is None:
        source = np.linspace(0.0, 1.0, n_samples)
    else:
        times = check_times(times, n_samples)
        source = (times - times[0]) / (times[-1] - times[0])
    target = phase(n_steps)
    if n_samples == n_steps and times is None:
        return trajectory
    return np.column_stack([np.interp(target, source, trajectory[:, d])
                            for d in range(trajectory.shape[1])])


def weights_from_trajectory(trajectory, basis: np.ndarray, ridge: float) -> np.ndarray:
    """Ridge-regression weights of each dimension (thesis §3.1, the ``w_traj,d`` equation).

    Parameters
    ----------
    trajectory : array-like, shape (n_steps, n_dims)
        Already on the basis' phase grid.
    basis : ndarray, shape (n_steps, n_basis)
    ridge : float
        The ridge factor lambda >= 0.

    Returns
    -------
    weights : ndarray, shape (n_basis, n_dims)
    """
    trajectory = check_trajectory(trajectory)
    if trajectory.shape[0] != basis.shape[0]:
        raise ValueError(f"Expected trajectory with shape ({basis.shape[0]}, n_dims) like the "
                         f"basis, got {trajectory.shape}")
    ridge = check_nonnegative(ridge, "ridge")
    gram = basis.T @ basis + ridge * np.eye(basis.shape[1])
    return cho_solve(cho_factor(gram), basis.T @ trajectory)


def trajectory_from_weights(weights, basis: np.ndarray) -> np.ndarray:
    """Decode weights into a trajectory, ``tau = Phi w``.

    Parameters
    ----------
    weights : array-like, shape (n_basis, n_dims)
    basis : ndarray, shape (n_steps, n_basis)

    Returns
    -------
    trajectory : ndarray, shape (n_steps, n_dims)
    """
    weights = check_array(weights, "weights", 2, "(n_basis, n_dims)")
    if weights.shape[0] != basis.shape[1]:
        raise ValueError(f"Expected weights with shape ({basis.shape[1]}, n_dims), "
                         f"got {weights.shape}")
    return basis @ weights


@dataclass(frozen=True)
class ProMPEncoder:
    """Encode trajectories as ProMP weights and decode them back.

    Parameters
    ----------
    n_basis : int
        Number of normalized Gaussian basis functions N per dimension.
    n_steps : int
        Number of phase samples T of every encoded and decoded trajectory.
    ridge : float
        Ridge factor lambda of the weight regression.
    width : float, optional
        Basis width h (a variance in phase units); default half the squared centre spacing.

    Attributes
    ----------
    basis : ndarray, shape (n_steps, n_basis)
        The matrix Phi.
    """

    n_basis: int = 5
    n_steps: int = 50
    ridge: float = 1e-4
    width: float | None = None
    basis: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_int(self.n_basis, "n_basis", 1)
        check_int(self.n_steps, "n_steps", 2)
        check_nonnegative(self.ridge, "ridge")
        width = default_width(self.n_basis) if self.width is None else self.width
        basis = gaussian_basis(phase(self.n_steps), self.n_basis, width)
        basis.flags.writeable = False
        object.__setattr__(self, "basis", basis)
        # ||phi_t||^2 takes each value about twice (the phase grid and the centres are symmetric
        # about 1/2): scoring works on the distinct values with their counts. Values equal to
        # 1e-12 relative are merged, which changes a score by less than 1e-12 relative.
        norms = np.einsum("tn,tn->t", basis, basis)
        levels, counts = np.unique(np.round(norms, 12), return_counts=True)
        representative = np.array([norms[np.round(norms, 12) == v].mean() for v in levels])
        object.__setattr__(self, "_norm_levels", (representative, counts.astype(float)))

    @property
    def phase(self) -> np.ndarray:
        """Phase values of the decoded samples, shape (n_steps,)."""
        return phase(self.n_steps)

    @property
    def basis_sq_norms(self) -> np.ndarray:
        """``||phi_t||^2`` per step, shape (n_steps,): the factor of the weight variance in the
        per-step trajectory variance ``sigma_ProMP^2 + s^2 ||phi_t||^2``."""
        return np.einsum("tn,tn->t", self.basis, self.basis)

    @property
    def basis_sq_norm_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct values of ``||phi_t||^2`` and how many steps take each, shapes (L,) and
        (L,) with ``sum(counts) == n_steps``: a mean over steps of any function of
        ``||phi_t||^2`` is ``f(levels) @ counts / n_steps``."""
        return self._norm_levels

    def to_phase(self, trajectory, times=None) -> np.ndarray:
        """Resample a raw demonstration onto the phase grid, shape (n_steps, n_dims)."""
        return resample(trajectory, self.n_steps, times)

    def encode(self, trajectory, times=None) -> np.ndarray:
        """Weights of a raw demonstration of any length, shape (n_basis, n_dims)."""
        return weights_from_trajectory(self.to_phase(trajectory, times), self.basis, self.ridge)

    def decode(self, weights) -> np.ndarray:
        """Trajectory of weights, shape (n_steps, n_dims)."""
        return trajectory_from_weights(weights, self.basis)
