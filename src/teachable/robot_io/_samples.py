"""What every robot-data reader checks before it hands out a demonstration: time stamps that
increase, finite samples, segments that hold samples; and the optional packages, imported when
first used with an install hint.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

import numpy as np

from ..io import RawDemonstration

__all__ = ["require", "check_increasing", "check_finite_samples", "cut_segments",
           "relative_seconds"]

INSTALL_HINT = "pip install 'teachable[robot]'"


def require(module: str):
    """Import an optional package of the ``robot`` extra, or raise ImportError saying how to
    install it."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise ImportError(f"reading and writing robot data needs {module.split('.')[0]!r} "
                          f"({INSTALL_HINT}): {error}") from None


def check_increasing(stamps: np.ndarray, what: str) -> None:
    """Raise ValueError naming the first sample whose stamp does not increase.

    Parameters
    ----------
    stamps : ndarray, shape (n_samples,)
        Time stamps (any unit; integers or floats).
    what : str
        The data they belong to, for the message (e.g. ``"topic /joint_states of run.mcap"``).
    """
    steps = np.diff(stamps)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"Expected strictly increasing time stamps in {what}, got sample {i} "
                         f"at {stamps[i]} after {stamps[i - 1]} ({bad.size} such step(s))")


def check_finite_samples(values: np.ndarray, names: Sequence[str], stamps: np.ndarray,
                         what: str) -> None:
    """Raise ValueError naming the first sample and dimension that is NaN or infinite.

    Parameters
    ----------
    values : ndarray, shape (n_samples, n_dims)
    names : sequence of str, length n_dims
    stamps : ndarray, shape (n_samples,)
    what : str
    """
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        sample, dim = (int(v) for v in bad[0])
        raise ValueError(f"Expected finite samples in {what}, got {values[sample, dim]} for "
                         f"{names[dim]!r} at sample {sample} (stamp {stamps[sample]}); "
                         f"{len(bad)} such value(s)")


def relative_seconds(stamps_ns: np.ndarray) -> np.ndarray:
    """Nanosecond stamps (int64) as float seconds from the first: exact differences first, so
    no precision is lost to the epoch's large offset."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    return (stamps_ns - stamps_ns[0]).astype(float) * 1e-9


def cut_segments(trajectory: np.ndarray, stamps_ns: np.ndarray, segments, label: str,
                 dim_names: tuple[str, ...],
                 contexts: Sequence[np.ndarray | None]) -> list[RawDemonstration]:
    """One demonstration per ``(start, end)`` segment, in seconds from the first stamp, or one
    of everything when ``segments`` is None.

    Parameters
    ----------
    trajectory : ndarray, shape (n_samples, n_dims)
    stamps_ns : ndarray, shape (n_samples,)
        Nanosecond stamps (int64).
    segments : sequence of (float, float), or None
        Closed intervals of seconds from the first stamp; each must hold at least two samples.
    label : str
    dim_names : tuple of str
    contexts : sequence of (ndarray or None)
        One per segment (one in all when ``segments`` is None).

    Returns
    -------
    list of RawDemonstration
        Times start at 0 in each (a demonstration's own timing).
    """
    times = relative_seconds(stamps_ns)
    if segments is None:
        return [RawDemonstration(trajectory, contexts[0], times, label, dim_names)]
    demonstrations = []
    for (start, end), context in zip(segments, contexts, strict=True):
        keep = (times >= start) & (times <= end)
        if np.count_nonzero(keep) < 2:
            raise ValueError(f"Expected at least 2 samples in segment [{start}, {end}] s of "
                             f"{label}, got {np.count_nonzero(keep)} (its samples span "
                             f"0 .. {times[-1]:.6g} s)")
        demonstrations.append(RawDemonstration(
            trajectory[keep], context, relative_seconds(stamps_ns[keep]),
            f"{label}[{start:g}-{end:g}s]", dim_names))
    return demonstrations


def check_segments(segments) -> list[tuple[float, float]] | None:
    """``segments`` as a list of (start, end) floats with start < end, or None."""
    if segments is None:
        return None
    checked = []
    for segment in segments:
        try:
            start, end = (float(v) for v in segment)
        except (TypeError, ValueError):
            raise ValueError(f"Expected segments as (start, end) pairs of seconds, got "
                             f"{segment!r}") from None
        if not start < end:
            raise ValueError(f"Expected start < end in segment {segment!r}")
        checked.append((start, end))
    if not checked:
        raise ValueError("Expected at least one segment, got none")
    return checked
