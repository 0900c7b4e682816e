"""The parts a teaching loop talks to: a *teacher* and a *world* (thesis ch. 3).

A simulated teacher and a human one (the browser) plug into the same loops, as do the 2-D drawing
world and the simulated arm. Both are structural protocols: any object with these methods works.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Teacher", "World", "Execution"]


@dataclass(frozen=True)
class Execution:
    """What happened when a world executed a trajectory.

    Attributes
    ----------
    commanded : ndarray, shape (n_steps, n_dims)
        The trajectory that was sent.
    trajectory : ndarray, shape (n_samples, n_dims)
        The trajectory actually executed (as measured).
    reached : ndarray, shape (n_context_dims,)
        The context actually reached (e.g. the observed end position), the new training context
        of self-exploration (thesis §3.3).
    speed : float
        Fraction of full speed the world ran at (uncertain trajectories run slowly, §4.2.1).
    info : dict
        World-specific reports (collisions, joint-limit violations, ...).
    """

    commanded: np.ndarray
    trajectory: np.ndarray
    reached: np.ndarray
    speed: float = 1.0
    info: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Teacher(Protocol):
    """Gives demonstrations and corrections."""

    def demonstrate(self, context: np.ndarray) -> np.ndarray:
        """A demonstration for ``context``, shape (n_samples, n_dims)."""
        ...

    def correct(self, context: np.ndarray, executed: np.ndarray) -> np.ndarray | None:
        """A corrected version of the executed trajectory, or None if it is acceptable."""
        ...


@runtime_checkable
class World(Protocol):
    """Executes trajectories and reports what happened."""

    def execute(self, trajectory: np.ndarray, speed: float = 1.0) -> Execution:
        """Execute ``trajectory`` (n_steps, n_dims) at a fraction ``speed`` of full speed."""
        ...
