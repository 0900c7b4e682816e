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

from ._config import check_basis_size
from ._validation import check_array, check_int, check_nonnegative, check_times, check_trajectory
from .basis import default_width, gaussian_basis, phase

__all__ = ["resample", "weights_from_trajectory", "trajectory_from_weights", "mean_step_std",
           "distinct_levels", "ProMPEncoder"]

#: Entries of the (L, block) buffer of :func:`mean_step_std` (8 MiB): a block holds
#: ``SCORE_BUFFER // L`` variances (at least :data:`MIN_SCORE_BLOCK`), so the 10^4 candidates of
#: a learned band's 50 levels are one block, and long step grids do not grow the buffer.
SCORE_BUFFER = 2 ** 20

#: The fewest variances per block of :func:`mean_step_std` (long enough to hide numpy's
#: per-call cost).
MIN_SCORE_BLOCK = 1024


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
    return cho_solve(_gram_factor(basis, ridge), basis.T @ trajectory, check_finite=False)


def _gram_factor(basis: np.ndarray, ridge: float) -> tuple[np.ndarray, bool]:
    """Cholesky factor of ``Phi^T Phi + lambda I`` (as :func:`scipy.linalg.cho_factor`).

    Raises
    ------
    ValueError
        If the matrix is not positive definite (numerically): more basis functions than the
        phase samples determine, with too small a ridge factor.
    """
    n_steps, n_basis = basis.shape
    try:
        return cho_factor(basis.T @ basis + ridge * np.eye(n_basis))
    except np.linalg.LinAlgError:
        raise ValueError(f"Expected ridge large enough that Phi^T Phi + ridge I is positive "
                         f"definite (n_basis {n_basis} is not well determined by n_steps "
                         f"{n_steps} phase samples), got ridge {ridge!r}: raise ridge (e.g. "
                         f"1e-4), or use fewer basis functions or more phase samples") from None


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


def mean_step_std(weight_variance: np.ndarray, levels: np.ndarray, level_weights: np.ndarray,
                  promp_noise: float, n_dims: int) -> np.ndarray:
    """The uncertainty of thesis §3.1.1 for many weight variances at once, shape (K,).

    ``unc = 1/T sum_t sqrt(sum_d sigma^2_{d,t})`` with ``sigma^2_{d,t} = sigma_ProMP^2 +
    s^2 |phi_t|^2`` for every d, summed over the distinct values ``lambda_l`` of ``|phi_t|^2``
    with their shares ``w_l`` of the T steps, and written with one addition per root:

        unc = sum_l w_l sqrt(D lambda_l) sqrt(s^2 + sigma_ProMP^2 / lambda_l)

    (levels ``lambda_l = 0`` add the constant ``w_l sqrt(D sigma_ProMP^2)``).

    Parameters
    ----------
    weight_variance : ndarray, shape (K,)
        ``s^2`` of each context (the weights' posterior covariance is ``s^2 I``).
    levels, level_weights : ndarray, shape (L,)
        The distinct ``|phi_t|^2`` and their share of the T steps
        (:attr:`ProMPEncoder.basis_sq_norm_levels`, counts divided by T).
    promp_noise : float
        ``sigma_ProMP^2``.
    n_dims : int
        D.

    Notes
    -----
    Works level-major in blocks of variances with one reused (L, block) buffer of at most
    :data:`SCORE_BUFFER` entries: one addition, one root and one matrix-vector product per
    block, instead of forming every ``sigma^2_{d,t}`` first (``docs/performance.md`` has the
    timings). It agrees with the direct formula to round-off (a few 1e-16, relative).
    """
    weight_variance = np.asarray(weight_variance, dtype=float)
    n = weight_variance.shape[0]
    positive = levels > 0.0
    constant = float(level_weights[~positive].sum() * np.sqrt(n_dims * promp_noise))
    scale = level_weights[positive] * np.sqrt(n_dims * levels[positive])
    offset = (promp_noise / levels[positive])[:, None]
    out = np.empty(n)
    size = max(MIN_SCORE_BLOCK, SCORE_BUFFER // max(len(scale), 1))
    buffer = np.empty((len(scale), min(n, size)))
    for start in range(0, n, size):
        block = weight_variance[start:start + size]
        roots = buffer[:, : block.shape[0]]
        np.add(offset, block[None, :], out=roots)       # s^2 + sigma_ProMP^2 / lambda_l
        np.sqrt(roots, out=roots)
        out[start:start + block.shape[0]] = scale @ roots
    if constant:
        out += constant
    return out


def distinct_levels(totals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of per-step levels ``totals`` (equal to 1e-12, as rounded to 12
    decimals), each the mean of the steps it stands for, ascending, and how many steps each
    stands for (int): :func:`mean_step_std` scores equal levels once, weighted by their count.
    One sort and one reduction: what ``np.unique(..., return_inverse=True,
    return_counts=True)`` and ``np.bincount`` give, with less overhead on each new item."""
    rounded = np.round(totals, 12)
    order = np.argsort(rounded, kind="stable")
    rounded = rounded[order]
    starts = np.flatnonzero(np.concatenate(([True], rounded[1:] != rounded[:-1])))
    counts = np.diff(np.append(starts, totals.shape[0]))
    return np.add.reduceat(totals[order], starts) / counts, counts


@dataclass(frozen=True)
class ProMPEncoder:
    """Encode trajectories as ProMP weights and decode them back.

    Parameters
    ----------
    n_basis : int
        Number of normalized Gaussian basis functions N per dimension, in [1, 1000].
    n_steps : int
        Number of phase samples T of every encoded and decoded trajectory, in [2, 100000];
        ``n_basis * n_steps`` is at most 2**24 (the bounds a skill file is read with).
    ridge : float
        Ridge factor lambda of the weight regression (>= 0; > 0 where T samples do not
        determine N weights, so that ``Phi^T Phi + lambda I`` is positive definite).
    width : float, optional
        Basis width h (a variance in phase units); default half the squared centre spacing.

    Raises
    ------
    ValueError
        For sizes out of those bounds (refused before the basis is allocated), a negative
        ridge, or a ridge too small for ``Phi^T Phi + lambda I`` to be positive definite.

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
        check_basis_size(self.n_basis, self.n_steps)   # before the basis is allocated
        check_nonnegative(self.ridge, "ridge")
        width = default_width(self.n_basis) if self.width is None else self.width
        basis = gaussian_basis(phase(self.n_steps), self.n_basis, width)
        basis.flags.writeable = False
        object.__setattr__(self, "basis", basis)
        # ||phi_t||^2 takes each value about twice (the phase grid and the centres are symmetric
        # about 1/2): scoring works on the distinct values with their counts. Values equal to
        # 1e-12 relative are merged, which changes a score by less than 1e-12 relative.
        levels, counts = distinct_levels(np.einsum("tn,tn->t", basis, basis))
        object.__setattr__(self, "_norm_levels", (levels, counts.astype(float)))
        # The ridge system is the same for every trajectory: factor it once.
        object.__setattr__(self, "_ridge_factor", _gram_factor(basis, self.ridge))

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
        return self.encode_on_phase(self.to_phase(trajectory, times))

    def encode_on_phase(self, on_phase: np.ndarray) -> np.ndarray:
        """Weights of a trajectory already on the phase grid (as :meth:`to_phase` returns it),
        shape (n_basis, n_dims): the ridge regression of :func:`weights_from_trajectory`, with
        the factor of ``Phi^T Phi + lambda I`` computed once per encoder."""
        on_phase = check_trajectory(on_phase)
        if on_phase.shape[0] != self.n_steps:
            raise ValueError(f"Expected on_phase with shape ({self.n_steps}, n_dims), "
                             f"got {on_phase.shape}")
        return cho_solve(self._ridge_factor, self.basis.T @ on_phase, check_finite=False)

    def decode(self, weights) -> np.ndarray:
        """Trajectory of weights, shape (n_steps, n_dims)."""
        return trajectory_from_weights(weights, self.basis)
