"""A demonstration as recorded, before a skill resamples it onto its phase: what the importers
(:mod:`teachable.io`, :mod:`teachable.robot_io`) hand to a skill or a store."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._validation import check_context, check_dim_names, check_times, check_trajectory

__all__ = ["RawDemonstration", "check_collection", "readable_file"]


@dataclass(frozen=True)
class RawDemonstration:
    """A demonstration as recorded (before resampling onto a skill's phase).

    Attributes
    ----------
    trajectory : ndarray, shape (n_samples, n_dims)
    context : ndarray, shape (n_context_dims,), or None
        None when the file has no context; choose one (e.g. :meth:`start`) before recording.
    times : ndarray, shape (n_samples,), or None
    label : str
    dim_names : tuple of str, or None
    """

    trajectory: np.ndarray = field(repr=False)
    context: np.ndarray | None = None
    times: np.ndarray | None = field(default=None, repr=False)
    label: str = ""
    dim_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        trajectory = check_trajectory(self.trajectory)
        object.__setattr__(self, "trajectory", trajectory)
        if self.context is not None:
            object.__setattr__(self, "context", check_context(self.context))
        if self.times is not None:
            object.__setattr__(self, "times", check_times(self.times, trajectory.shape[0]))
        if not isinstance(self.label, str):
            raise ValueError(f"Expected label to be a str, got {self.label!r} of type "
                             f"{type(self.label).__name__}")
        if self.dim_names is not None:
            names = check_dim_names(self.dim_names, None)
            if len(names) != trajectory.shape[1]:
                raise ValueError(f"Expected {trajectory.shape[1]} dim_names, got "
                                 f"{len(names)}")
            object.__setattr__(self, "dim_names", names)

    @property
    def n_samples(self) -> int:
        return self.trajectory.shape[0]

    @property
    def n_dims(self) -> int:
        return self.trajectory.shape[1]

    def start(self, n_dims: int | None = None) -> np.ndarray:
        """The first sample (its first ``n_dims`` dimensions), e.g. as a context."""
        return self.trajectory[0, :n_dims].copy()

    def end(self, n_dims: int | None = None) -> np.ndarray:
        """The last sample (its first ``n_dims`` dimensions), e.g. the goal as a context."""
        return self.trajectory[-1, :n_dims].copy()


def check_collection(demonstrations) -> list[RawDemonstration]:
    """``demonstrations`` as a list, if they can be written to one file: every one a
    :class:`RawDemonstration` with the same number of dimensions, and all or none with time
    stamps and contexts (of one size); else a ValueError."""
    demonstrations = list(demonstrations)
    if not demonstrations or not all(isinstance(d, RawDemonstration) for d in demonstrations):
        raise ValueError("Expected a non-empty list of RawDemonstration")
    first = demonstrations[0]
    for demo in demonstrations:
        if demo.n_dims != first.n_dims:
            raise ValueError(f"Expected every trajectory with {first.n_dims} dims, got "
                             f"{demo.n_dims} ({demo.label!r})")
        if (demo.times is None) != (first.times is None):
            raise ValueError("Expected times for all demonstrations or for none")
        if (demo.context is None) != (first.context is None) or (
                demo.context is not None and demo.context.size != first.context.size):
            raise ValueError("Expected contexts of one size for all demonstrations or none")
    return demonstrations


def readable_file(path: str | os.PathLike) -> Path:
    """``path`` as a Path, or a ValueError if it is a folder (a missing file is the open's
    FileNotFoundError; a ``path`` that is not a str or an os.PathLike is a TypeError)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"Expected path to be a str or an os.PathLike (a file of "
                        f"demonstrations), got {path!r}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"Expected a file of demonstrations, got {path}, which is a folder")
    return path
