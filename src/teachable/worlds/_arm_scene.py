"""The arm's table scene: its geometry, goals and grid (thesis §4.2, metres).

The iiwa (``kuka_iiwa/model.urdf`` from ``pybullet_data``, fixed base) on a pedestal beside a
table; goal marks on the table top; a pole (a static cylinder) standing on the table. The
controlled point (the "end effector", EE) is the frame of the last link (joint 7), held
pointing down; a goal's context is the EE position that reaches it, ``hover`` above the mark.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validation import check_int, check_random_state

__all__ = ["ArmScene", "N_JOINTS", "Space", "path_length"]

N_JOINTS = 7
Space = Literal["cartesian", "joint"]


def path_length(path) -> float:
    """Sum of the Euclidean lengths of the steps of ``path`` (n_samples, n_dims)."""
    path = np.asarray(path, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


@dataclass(frozen=True)
class ArmScene:
    """Geometry of the table scene (metres).

    Attributes
    ----------
    home : tuple of float
        EE position the arm starts every movement from.
    hover : float
        Height of the EE above the table at a goal (the hand's palm is a few cm lower).
    goals : tuple of (x, y)
        Goal marks on the table (thesis §4.2.1: six; the experiments execute goals 1-3 and
        demonstrate 4-6). Their contexts are ``(x, y, hover)``.
    pole : tuple (x, y, radius, height) or None
        The pole standing on the table.
    grid_low, grid_high : tuple of (x, y)
        Corners of the self-exploration grid (thesis §4.2.2).
    table_center, table_half_extents : tuple of float
        The table box; its top is at z = 0.
    rest_joints : tuple of 7 floats
        Rest pose of the IK null space (elbow up, wrist pointing down).
    n_highlighted : int
        The first goals, drawn blue in pictures (the executed contexts); the others green.
    """

    home: tuple[float, float, float] = (0.45, -0.30, 0.30)
    hover: float = 0.10
    goals: tuple[tuple[float, float], ...] = ((0.66, -0.17), (0.40, -0.04), (0.67, 0.34),
                                              (0.49, 0.31), (0.50, -0.14), (0.40, 0.11))
    pole: tuple[float, float, float, float] | None = (0.57, 0.12, 0.025, 0.25)
    grid_low: tuple[float, float] = (0.40, -0.30)
    grid_high: tuple[float, float] = (0.70, 0.30)
    table_center: tuple[float, float, float] = (0.62, 0.0, -0.025)
    table_half_extents: tuple[float, float, float] = (0.38, 0.55, 0.025)
    rest_joints: tuple[float, ...] = (0.0, 0.6, 0.0, -1.5, 0.0, 1.05, 0.0)
    n_highlighted: int = 3

    def context(self, xy) -> np.ndarray:
        """The context (EE target position) of a goal mark ``(x, y)``, shape (3,)."""
        xy = np.asarray(xy, dtype=float)
        return np.array([xy[0], xy[1], self.hover])

    def goal_contexts(self) -> np.ndarray:
        """Contexts of :attr:`goals`, shape (n_goals, 3)."""
        return np.array([self.context(g) for g in self.goals])

    def grid(self, n_per_side: int) -> np.ndarray:
        """An ``n x n`` grid of contexts over the grid region, shape (n^2, 3), row-major in y
        then x."""
        n_per_side = check_int(n_per_side, "n_per_side", 2)
        xs = np.linspace(self.grid_low[0], self.grid_high[0], n_per_side)
        ys = np.linspace(self.grid_low[1], self.grid_high[1], n_per_side)
        gx, gy = np.meshgrid(xs, ys)
        return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, self.hover)])

    def random_contexts(self, n: int, random_state=None) -> np.ndarray:
        """``n`` contexts uniformly over the grid region, shape (n, 3)."""
        rng = check_random_state(random_state)
        xy = rng.uniform(self.grid_low, self.grid_high, size=(check_int(n, "n", 1), 2))
        return np.column_stack([xy, np.full(len(xy), self.hover)])

    def pole_distance(self, points) -> np.ndarray:
        """Horizontal distance of EE points (n, 3) to the pole's axis (inf without a pole;
        points above the pole's top count as far)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if self.pole is None:
            return np.full(len(points), np.inf)
        x, y, _, height = self.pole
        distance = np.hypot(points[:, 0] - x, points[:, 1] - y)
        return np.where(points[:, 2] <= height, distance, np.inf)

