"""The workspace as a safety limit: where a world's trajectories may go.

A world may have ``bounds`` (:class:`Bounds`, an axis-aligned box in the trajectory's units),
and a :class:`~teachable.teaching.gate.Gate` may hold its own. The gate refuses to execute a
prediction that leaves them, whatever its uncertainty, and a teaching session refuses
demonstrations, corrections and explored samples outside them: one demonstration far off the
sheet would otherwise make a neighbouring goal look certain. A box is checked only against
paths of its own dimension: any other path is an error, never a skip (a 3-D box says nothing
about a 7-D pose or joint path).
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
        object.__setattr__(self, "low", tuple(float(v) for v in low))
        object.__setattr__(self, "high", tuple(float(v) for v in high))

    @property
    def n_dims(self) -> int:
        return len(self.low)

    def contains(self, points) -> np.ndarray:
        """Which of ``points`` (n, n_dims) lie inside (bounds included), shape (n,).

        Raises
        ------
        ValueError
            If the points do not have this box's ``n_dims`` coordinates.
        """
        points = self._points(points, "points")
        return np.all((points >= self.low) & (points <= self.high), axis=1)

    def contains_path(self, trajectory) -> bool:
        """Whether every sample of ``trajectory`` (n, n_dims) lies inside."""
        return bool(self.contains(trajectory).all())

    def _points(self, points, name: str) -> np.ndarray:
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if points.ndim != 2 or points.shape[1] != self.n_dims:
            raise ValueError(f"Expected {name} with {self.n_dims} coordinates per sample (the "
                             f"workspace from {list(self.low)} to {list(self.high)}), got shape "
                             f"{points.shape}: a box of another space cannot check it")
        return points

    def check(self, trajectory, name: str) -> None:
        """Raise :class:`OutsideWorkspaceError` if any sample of ``trajectory`` (n, n_dims)
        lies outside, naming the first one (a ValueError if its dimension is not the box's)."""
        points = self._points(trajectory, name)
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
