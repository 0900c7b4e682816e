"""The context as points of the path: ``Skill(context_phase=...)`` (beyond the thesis).

When the context *is* where the movement must pass -- its goal (phase 1), its start (phase 0),
a via-point, or several of them -- a prediction is conditioned to pass through it exactly
(:meth:`Prediction.condition`, the ProMP's via-point of Paraschos et al. 2013, eqs. 5-6), so
that it heads for its goal however uncertain the skill is.

``context_phase`` is one phase, or a sequence of distinct phases: the context is then the
points at those phases one after the other, each of ``n_context_dims / len(phases)``
dimensions (the trajectory's first ones), e.g. ``context_phase=(0.0, 0.5)`` with a 4-D
context ``[start_x, start_y, mid_x, mid_y]``.
"""

from __future__ import annotations

import numpy as np

from ._validation import check_unit_interval

__all__ = ["check_context_phase", "context_phases", "via_points", "condition_on_context",
           "check_context_fits", "exact_gain"]


def check_context_phase(value) -> float | tuple[float, ...] | None:
    """``None``, one phase in [0, 1] (a float) or a tuple of distinct phases in [0, 1]."""
    if value is None:
        return None
    if isinstance(value, (list, tuple, np.ndarray)):
        phases = tuple(check_unit_interval(v, "context_phase") for v in np.asarray(
            value, dtype=object).ravel())
        if not phases or len(set(phases)) != len(phases):
            raise ValueError(f"Expected context_phase as one phase or distinct phases in "
                             f"[0, 1], got {value!r}")
        return phases[0] if len(phases) == 1 else phases
    return check_unit_interval(value, "context_phase")


def context_phases(context_phase) -> tuple[float, ...]:
    """The phases of ``context_phase`` as a tuple (empty for ``None``)."""
    if context_phase is None:
        return ()
    return tuple(context_phase) if isinstance(context_phase, tuple) else (context_phase,)


def check_context_fits(context_phase, n_context_dims: int, n_dims: int) -> None:
    """Refuse a context that cannot be ``len(phases)`` points of a D-dimensional path."""
    phases = context_phases(context_phase)
    if not phases:
        return
    per_point, rest = divmod(n_context_dims, len(phases))
    if rest or per_point == 0 or per_point > n_dims:
        raise ValueError(f"Expected a context of {len(phases)} point(s) of at most {n_dims} "
                         f"dimensions each (context_phase {context_phase!r}: it is a "
                         f"position), got {n_context_dims} dimensions")


def via_points(context_phase, context: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """``(phase, point)`` of each point of ``context`` (shape (n_context_dims,))."""
    phases = context_phases(context_phase)
    return list(zip(phases, np.split(np.asarray(context), len(phases)), strict=True))


def condition_on_context(prediction, context_phase, context: np.ndarray):
    """``prediction`` conditioned to pass exactly through every point of ``context``."""
    for phase, point in via_points(context_phase, context):
        prediction = prediction.condition(phase, point, dims=list(range(point.shape[0])))
    return prediction


def exact_gain(prediction, context_phase, n_context_dims: int):
    """``H`` (n_context_dims, P) and the exact via-points' joint gain (P, n_context_dims):
    conditioning moves flattened weights ``w`` by ``gain (context - H w)``. The gain depends
    on the weight covariance's shape alone (:meth:`Prediction.exact_via_point_gain`)."""
    phases = context_phases(context_phase)
    dims = range(n_context_dims // len(phases))
    return prediction.exact_via_point_gain(phases, dims)
