"""The parts a teaching loop talks to: a *teacher* and a *world* (thesis ch. 3).

A simulated teacher and a human one (the browser) plug into the same loops, as do the 2-D drawing
world and the simulated arm. Both are structural protocols: any object with these methods works.

A teacher answers with the samples of a path (an array), or with a :class:`TimedDemonstration`:
the samples and when they were taken. A session records those time stamps with the item, so that
the demonstrations' durations (the phase-to-time map,
:class:`teachable.robot_io.DurationModel`) are learned from taught items as from imported ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._validation import check_positive, check_times, check_trajectory

__all__ = ["Teacher", "World", "Execution", "TimedDemonstration", "trajectory_and_times"]


@dataclass(frozen=True)
class TimedDemonstration:
    """A demonstration with its time stamps: what a teacher answers when it knows how long the
    movement took (a robot's recording, a person's stroke).

    Attributes
    ----------
    trajectory : ndarray, shape (n_samples, n_dims)
    times : ndarray, shape (n_samples,)
        Seconds, strictly increasing (any origin).

    Raises
    ------
    ValueError
        A trajectory that is not a finite (n_samples, n_dims) array of at least two samples, or
        times of another length, not finite or not strictly increasing.
    """

    trajectory: np.ndarray
    times: np.ndarray

    def __post_init__(self) -> None:
        trajectory = check_trajectory(self.trajectory)
        times = check_times(self.times, trajectory.shape[0])
        for array in (trajectory, times):
            array.flags.writeable = False
        object.__setattr__(self, "trajectory", trajectory)
        object.__setattr__(self, "times", times)

    @classmethod
    def lasting(cls, trajectory, seconds: float) -> TimedDemonstration:
        """Samples taken at a constant rate over ``seconds`` (> 0): times 0 .. ``seconds``."""
        trajectory = check_trajectory(trajectory)
        seconds = check_positive(seconds, "seconds")
        return cls(trajectory, np.linspace(0.0, seconds, trajectory.shape[0]))

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.times[-1] - self.times[0])


def trajectory_and_times(answer, times=None) -> tuple[np.ndarray, np.ndarray | None]:
    """A teacher's answer as ``(trajectory, times)``.

    Parameters
    ----------
    answer : array-like, shape (n_samples, n_dims), or TimedDemonstration
    times : array-like, shape (n_samples,), optional
        Time stamps given beside an array (a :class:`TimedDemonstration` has its own).

    Returns
    -------
    trajectory : ndarray, shape (n_samples, n_dims)
    times : ndarray, shape (n_samples,), or None
        None when the answer has none (a teacher that returns an array).
    """
    if isinstance(answer, TimedDemonstration):
        if times is not None:
            raise ValueError("Expected the time stamps once: got a TimedDemonstration (which "
                             "has its own) and times")
        return answer.trajectory, answer.times
    return np.asarray(answer), times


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
    """Gives demonstrations and corrections: each an array of samples, shape (n_samples,
    n_dims), or a :class:`TimedDemonstration` that also says when they were taken (its
    duration is learned with the item)."""

    def demonstrate(self, context: np.ndarray) -> np.ndarray | TimedDemonstration:
        """A demonstration for ``context``."""
        ...

    def correct(self, context: np.ndarray,
                executed: np.ndarray) -> np.ndarray | TimedDemonstration | None:
        """A corrected version of the executed trajectory, or None if it is acceptable."""
        ...


@runtime_checkable
class World(Protocol):
    """Executes trajectories and reports what happened."""

    def execute(self, trajectory: np.ndarray, speed: float = 1.0) -> Execution:
        """Execute ``trajectory`` (n_steps, n_dims) at a fraction ``speed`` of full speed."""
        ...
