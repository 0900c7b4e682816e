"""The workspace as a safety limit: where a world's trajectories may go (issue: hardening).

A world may have ``bounds`` (:class:`Bounds`, an axis-aligned box in the trajectory's units).
The gate refuses to execute a prediction that leaves them, whatever its uncertainty, and a
teaching session refuses demonstrations, corrections and explored samples outside them: one
demonstration far off the sheet would otherwise make a neighbouring goal look certain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Bounds", "OutsideWorkspaceError", "bounds_of"]


class OutsideWorkspaceError(ValueError):
    """A trajectory leaves the workspace (the message names the sample and the bounds)."""


@dataclass(frozen=True)
class Bounds:
    """An axis-aligned box.

    Attributes
    ----------
    low, high : tuple of float
        Its corners, one entry per trajectory dimension.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]

    def __post_init__(self) -> None:
        low, high = np.asarray(self.low, float), np.asarray(self.high, float)
        if low.shape != high.shape or low.ndim != 1 or not np.all(low < high):
            raise ValueError(f"Expected bounds with low < high in every dimension, got "
                             f"{self.low} and {self.high}")

    @property
    def n_dims(self) -> int:
        return len(self.low)

    def contains(self, points) -> np.ndarray:
        """Which of ``points`` (n, n_dims) lie inside (bounds included), shape (n,)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        return np.all((points >= self.low) & (points <= self.high), axis=1)

    def check(self, trajectory, name: str) -> None:
        """Raise :class:`OutsideWorkspaceError` if any sample of ``trajectory`` (n, n_dims)
        lies outside, naming the first one."""
        points = np.atleast_2d(np.asarray(trajectory, dtype=float))
        if points.shape[1] != self.n_dims:
            return                      # another space (e.g. joint angles): not this box
        inside = self.contains(points)
        if not inside.all():
            first = int(np.argmin(inside))
            raise OutsideWorkspaceError(
                f"Expected {name} inside the workspace (from {list(self.low)} to "
                f"{list(self.high)}), got sample {first} at "
                f"{np.round(points[first], 4).tolist()} outside it "
                f"({int((~inside).sum())} of {len(points)} samples outside)")


def bounds_of(world) -> Bounds | None:
    """The world's :class:`Bounds`, or None if it has none."""
    bounds = getattr(world, "bounds", None)
    return bounds if isinstance(bounds, Bounds) else None
