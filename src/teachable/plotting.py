"""Figures. Every function takes arrays (or result files already written) and returns the
matplotlib Figure; nothing here computes a result. Uses the non-interactive Agg backend.
Needs matplotlib (``pip install 'teachable[plots]'``); importing this module without it raises
an ImportError that says so."""

from __future__ import annotations

from pathlib import Path

try:
    import matplotlib
except ImportError as error:
    raise ImportError("teachable.plotting: expected matplotlib to be installed, got none; "
                      "pip install 'teachable[plots]'") from error

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_basis", "plot_prediction_band", "save"]


def save(figure, path: str | Path, dpi: int = 120) -> Path:
    """Write ``figure`` to ``path`` (folders created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(figure)
    return path


def plot_basis(basis: np.ndarray, weights: np.ndarray, trajectory: np.ndarray | None = None):
    """Thesis Fig. 2.2: (a) normalized basis, (b) weighted basis, (c) their sum.

    Parameters
    ----------
    basis : ndarray, shape (n_steps, n_basis)
    weights : ndarray, shape (n_basis,)
        Weights of one dimension.
    trajectory : ndarray, shape (n_steps,), optional
        The demonstrated trajectory the weights were fitted to, drawn under the sum.
    """
    steps = np.arange(basis.shape[0])
    figure, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    axes[0].plot(steps, basis)
    axes[0].set_title(f"(a) {basis.shape[1]} normalized Gaussian basis functions")
    axes[1].plot(steps, basis * weights[None, :])
    axes[1].set_title("(b) basis functions times their weights")
    if trajectory is not None:
        axes[2].plot(steps, trajectory, color="0.6", lw=4, label="demonstration")
    axes[2].plot(steps, basis @ weights, color="C3", label=r"$\Phi w$")
    axes[2].set_title("(c) their sum: the encoded trajectory")
    axes[2].legend()
    for ax in axes:
        ax.set_xlabel("time step")
    figure.tight_layout()
    return figure


def plot_prediction_band(ax, mean: np.ndarray, std: np.ndarray, color="C0", label=None,
                         n_std: float = 2.0):
    """Draw a 2-D predicted path and a band of ``n_std`` standard deviations around it.

    Parameters
    ----------
    mean : ndarray, shape (n_steps, 2)
    std : ndarray, shape (n_steps, 2)
    """
    ax.plot(mean[:, 0], mean[:, 1], color=color, label=label)
    radius = n_std * np.sqrt(np.sum(std**2, axis=1))
    theta = np.linspace(0, 2 * np.pi, 24)
    for point, r in zip(mean, radius, strict=True):
        ax.fill(point[0] + r * np.cos(theta), point[1] + r * np.sin(theta), color=color,
                alpha=0.04, lw=0)
    return ax
