"""Normalized Gaussian basis functions over a phase (thesis §2.3, "Gaussian Basis Functions").

``b_i(z) = exp(-(z - c_i)^2 / (2 h))`` and ``phi_i(z) = b_i(z) / sum_j b_j(z)``, with the phase
``z`` in [0, 1] decoupling the movement from its duration.
"""

from __future__ import annotations

import numpy as np

from ._validation import check_int, check_positive

__all__ = ["phase", "default_width", "gaussian_basis"]


def phase(n_steps: int) -> np.ndarray:
    """Return ``n_steps`` equally spaced phase values in [0, 1].

    Returns
    -------
    z : ndarray, shape (n_steps,)
    """
    n_steps = check_int(n_steps, "n_steps", 2)
    return np.linspace(0.0, 1.0, n_steps)


def default_centers(n_basis: int) -> np.ndarray:
    """Centres equally spaced over [0, 1] (one basis at each end), shape (n_basis,)."""
    n_basis = check_int(n_basis, "n_basis", 1)
    if n_basis == 1:
        return np.array([0.5])
    return np.linspace(0.0, 1.0, n_basis)


def default_width(n_basis: int) -> float:
    """The default width ``h`` (a variance in phase units): half the squared centre spacing.

    With ``h = Δ² / 2`` two neighbouring unnormalized bases cross at ``exp(-1/4) ≈ 0.78`` of their
    peak, so the normalized bases overlap smoothly and ridge regression can follow a stroke
    without ringing. The thesis does not print ``h``; Fig. 2.2 shows this degree of overlap.
    """
    n_basis = check_int(n_basis, "n_basis", 1)
    spacing = 1.0 / max(n_basis - 1, 1)
    return 0.5 * spacing**2


def gaussian_basis(z: np.ndarray, n_basis: int, width: float | None = None,
                   centers: np.ndarray | None = None) -> np.ndarray:
    """Evaluate the normalized Gaussian basis at phases ``z``.

    Parameters
    ----------
    z : array-like, shape (n_steps,)
        Phase values, normally in [0, 1].
    n_basis : int
        Number of basis functions N.
    width : float, optional
        The width ``h`` of the thesis (a variance in phase units). Default :func:`default_width`.
    centers : array-like, shape (n_basis,), optional
        Centres ``c_i``. Default: equally spaced over [0, 1].

    Returns
    -------
    phi : ndarray, shape (n_steps, n_basis)
        Rows sum to one.
    """
    z = np.asarray(z, dtype=float).reshape(-1)
    n_basis = check_int(n_basis, "n_basis", 1)
    width = default_width(n_basis) if width is None else check_positive(width, "width")
    if centers is None:
        centers = default_centers(n_basis)
    else:
        centers = np.array(centers, dtype=float).reshape(-1)
        if centers.shape != (n_basis,):
            raise ValueError(f"Expected centers with shape ({n_basis},), got {centers.shape}")
    # Subtract the row maximum of the exponent before normalising: identical result, no underflow
    # to 0/0 for narrow widths far from every centre.
    exponent = -((z[:, None] - centers[None, :]) ** 2) / (2.0 * width)
    exponent -= exponent.max(axis=1, keepdims=True)
    b = np.exp(exponent)
    return b / b.sum(axis=1, keepdims=True)
