"""Time-parameterizing a predicted path under velocity, acceleration and jerk limits, and the
gate's decision of how fast (thesis §3.2.1, §4.2.1: certain → full speed, else slow).

The path (a prediction's mean, (T, D) on the phase grid z in [0, 1]) keeps the demonstrations'
timing: the phase is their normalized time. It is interpolated by a cubic spline q(z) through
every sample and run as t = z · T_path, so that

    velocity = q'(z) / T_path,  acceleration = q''(z) / T_path²,  jerk = q'''(z) / T_path³.

The fastest T_path within the limits follows from the largest |q'|, |q''|, |q'''| per joint,
exact for the piecewise cubic (:func:`spline_peaks`), with a margin of ``LIMIT_MARGIN``. The
wanted
duration is the learned one when the gate says certain and that duration over the slow speed
otherwise (a movement at speed s takes 1/s as long); the path takes the larger of the wanted
and the fastest. ``ruckig`` joins it to rest at both ends, time-optimally within the same
limits: from the current state (at rest, wherever it is) to the path's first position,
velocity and acceleration, and from its last ones to rest at its last position (a mean path
that ends moving overshoots a little and comes back). Where the path's first or last state
cannot be joined to rest within the jerk limit without exceeding the velocity limit, the path
runs slower (by factors of ``SLOWDOWN``) until it can. Positions, velocities and accelerations
are continuous throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from .._validation import check_positive, check_trajectory
from ._samples import require

__all__ = ["Limits", "TimedTrajectory", "time_parameterize", "LIMIT_MARGIN"]

#: Fraction of each limit the parameterized path stays below (against round-off).
LIMIT_MARGIN = 1e-3
#: How much slower the path is tried when ruckig cannot join it to rest, and how often.
SLOWDOWN, MAX_SLOWDOWNS = 1.25, 40
#: Positions closer than this to the path's start (per joint) need no approach.
START_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Limits:
    """Per-joint limits (scalars apply to every joint).

    Attributes
    ----------
    velocity, acceleration : ndarray, shape (n_dims,)
    jerk : ndarray, shape (n_dims,), or None
        None: no jerk limit.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None

    @classmethod
    def of(cls, n_dims: int, velocity, acceleration, jerk=None) -> Limits:
        """Limits for ``n_dims`` joints from scalars or sequences, checked positive."""
        def per_joint(value, name):
            array = np.broadcast_to(np.asarray(value, dtype=float), (n_dims,)).copy() if (
                np.ndim(value) == 0 or np.size(value) == 1) else np.asarray(value, float)
            if array.shape != (n_dims,) or not np.all(np.isfinite(array)) or np.any(
                    array <= 0):
                raise ValueError(f"Expected {name} as one positive number or {n_dims} (one "
                                 f"per joint), got {np.ravel(value).tolist()}")
            return array
        return cls(per_joint(velocity, "max velocity"),
                   per_joint(acceleration, "max acceleration"),
                   None if jerk is None else per_joint(jerk, "max jerk"))


@dataclass(frozen=True)
class TimedTrajectory:
    """A path with its timing, sampled every ``period`` seconds.

    Attributes
    ----------
    times : ndarray, shape (N,)
        Seconds from the start, ``k * period``.
    positions, velocities, accelerations : ndarray, shape (N, n_dims)
    approach_duration : float
        Seconds spent reaching the path's start from the current state (0 if it was there).
    path_duration : float
        Seconds of the path itself.
    fastest_path_duration : float
        The shortest path duration the limits allow.
    stop_duration : float
        Seconds from the path's end velocity to rest at its end (0 if it ends at rest).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    approach_duration: float
    path_duration: float
    fastest_path_duration: float
    stop_duration: float = 0.0

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.times[-1])


def _path_spline(path: np.ndarray) -> CubicSpline:
    """The cubic spline through the path over z in [0, 1] (not-a-knot ends)."""
    return CubicSpline(np.linspace(0.0, 1.0, path.shape[0]), path, axis=0)


def spline_peaks(spline: CubicSpline) -> np.ndarray:
    """The exact largest |q'|, |q''|, |q'''| over z in [0, 1] per dimension, shape (3, n_dims).

    On each piece q = c0 s³ + c1 s² + c2 s + c3 (s from the piece's start, s in [0, h]):
    q''' = 6 c0 is constant, q'' is linear (largest at an end), and q' is quadratic (largest at
    an end or at its vertex s = -c1 / (3 c0) when that lies inside the piece).
    """
    c0, c1, c2 = spline.c[0], spline.c[1], spline.c[2]          # (n_pieces, n_dims)
    h = np.diff(spline.x)[:, None]
    safe = np.where(c0 != 0, 3 * c0, 1.0)
    vertex = np.where(c0 != 0, -c1 / safe, -1.0)
    at_vertex = np.where((vertex > 0) & (vertex < h), np.abs(c2 - c1**2 / safe), 0.0)
    velocity = np.max([np.abs(c2), np.abs(3 * c0 * h**2 + 2 * c1 * h + c2), at_vertex],
                      axis=0).max(axis=0)
    acceleration = np.maximum(np.abs(2 * c1), np.abs(6 * c0 * h + 2 * c1)).max(axis=0)
    return np.array([velocity, acceleration, np.abs(6 * c0).max(axis=0)])


def fastest_duration(spline: CubicSpline, limits: Limits) -> float:
    """The shortest T_path with every joint within its limits (module docstring)."""
    peaks = spline_peaks(spline)
    bounds = [peaks[0] / limits.velocity, np.sqrt(peaks[1] / limits.acceleration)]
    if limits.jerk is not None:
        bounds.append(np.cbrt(peaks[2] / limits.jerk))
    return float(np.max(bounds)) / (1.0 - LIMIT_MARGIN)


def time_parameterize(path, duration: float, limits: Limits, current=None,
                      period: float = 0.01) -> TimedTrajectory:
    """Time the path: ``duration`` seconds if the limits allow it, else the fastest they do.

    Parameters
    ----------
    path : array-like, shape (T, n_dims)
        Positions on the phase grid (e.g. ``Prediction.mean``).
    duration : float
        The wanted seconds of the path (the gate's choice).
    limits : Limits
    current : array-like, shape (n_dims,), optional
        Where the robot is, at rest; default: at the path's start.
    period : float
        Seconds between samples.

    Returns
    -------
    TimedTrajectory
        Starts at ``current`` (or the path's start) at rest, ends exactly at the path's end,
        at rest; samples every ``period`` (held at the end up to the last whole period).
    """
    path = check_trajectory(path, name="path")
    duration, period = check_positive(duration, "duration"), check_positive(period, "period")
    spline = _path_spline(path)
    fastest = fastest_duration(spline, limits)
    start = path[0] if current is None else np.asarray(current, dtype=float)
    if start.shape != path[0].shape or not np.all(np.isfinite(start)):
        raise ValueError(f"Expected the current state as {path.shape[1]} finite positions, got "
                         f"{np.ravel(current).tolist()}")
    path_time = max(duration, fastest)
    rest = np.zeros(path.shape[1])

    def on_path(z) -> np.ndarray:
        """(3, ..., n_dims): position, velocity, acceleration at phase z (scalar or array)."""
        return np.array([spline(z), spline(z, 1) / path_time, spline(z, 2) / path_time**2])

    # A path that starts or ends moving fast may be unreachable from rest within the jerk
    # limit; slower, its end states are gentler (velocity / k, acceleration / k²).
    for _ in range(MAX_SLOWDOWNS):
        try:
            _check_joinable(on_path(0.0), on_path(1.0), limits)
            approach = _ruckig_move(np.array([start, rest, rest]), on_path(0.0), limits)
            stop = _ruckig_move(on_path(1.0), np.array([path[-1], rest, rest]), limits)
            break
        except _Unreachable:
            path_time *= SLOWDOWN
    else:
        raise ValueError(f"Expected ruckig to join the path to rest within the limits, but it "
                         f"could not even at {path_time:.4g} s")
    lengths = [0.0 if approach is None else approach.duration, path_time,
               0.0 if stop is None else stop.duration]
    bounds = np.cumsum([0.0] + lengths)
    times = np.arange(int(np.ceil(bounds[-1] / period - 1e-9)) + 1) * period
    states = np.empty((times.size, 3, path.shape[1]))
    segment = np.searchsorted(bounds, times, side="right") - 1   # 3: held at rest at the end
    for index, moves in ((0, approach), (2, stop)):
        for k in np.flatnonzero(segment == index):
            states[k] = moves.at_time(times[k] - bounds[index])
    on = segment == 1
    states[on] = np.moveaxis(on_path(np.clip((times[on] - bounds[1]) / path_time, 0, 1)), 0, 1)
    states[segment >= 3] = [path[-1], rest, rest]
    states[-1] = [path[-1], rest, rest]
    return TimedTrajectory(times, states[:, 0].copy(), states[:, 1].copy(),
                           states[:, 2].copy(), float(bounds[1]), path_time, fastest,
                           float(lengths[2]))


def _ruckig_move(begin: np.ndarray, end: np.ndarray, limits: Limits):
    """ruckig's time-optimal, jerk-limited move between two states (each (3, n_dims):
    position, velocity, acceleration), a ``ruckig.Trajectory`` whose ``at_time(t)`` gives the
    three; None when they already agree."""
    if np.all(np.abs(begin - end) <= START_TOLERANCE):
        return None
    ruckig = require("ruckig")
    n_dims = begin.shape[1]
    otg, trajectory, request = (ruckig.Ruckig(n_dims), ruckig.Trajectory(n_dims),
                                ruckig.InputParameter(n_dims))
    request.current_position, request.current_velocity, request.current_acceleration = (
        begin.tolist())
    request.target_position, request.target_velocity, request.target_acceleration = (
        end.tolist())
    scale = 1.0 - LIMIT_MARGIN
    request.max_velocity = (limits.velocity * scale).tolist()
    request.max_acceleration = (limits.acceleration * scale).tolist()
    request.max_jerk = ([np.inf] * n_dims if limits.jerk is None
                        else (limits.jerk * scale).tolist())
    try:
        result = otg.calculate(request, trajectory)
    except ruckig.RuckigError as error:
        raise _Unreachable(str(error)) from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise _Unreachable(str(result))
    return trajectory


def _check_joinable(first: np.ndarray, last: np.ndarray, limits: Limits) -> None:
    """Raise _Unreachable when the path's first or last state (position, velocity,
    acceleration) forces a velocity beyond the limit within the jerk limit: arriving at
    velocity v with acceleration a took v - a|a| / (2 j) before, and stopping from it reaches
    v + a|a| / (2 j)."""
    if limits.jerk is None:
        return
    allowed = limits.velocity * (1.0 - LIMIT_MARGIN)
    for (_, velocity, acceleration), sign in ((first, -1.0), (last, 1.0)):
        inevitable = velocity + sign * acceleration * np.abs(acceleration) / (2 * limits.jerk)
        if np.any(np.abs(inevitable) > allowed):
            raise _Unreachable("the path's end states force a velocity beyond the limit")


class _Unreachable(Exception):
    """ruckig found no move between the two states within the limits."""
