"""A prediction made ready for a robot: the gate decides the speed, the limits the timing.

:func:`plan_execution` predicts a context, asks the gate
(:meth:`teachable.teaching.gate.Gate.judge`: ``unc < unc_max`` and a trusted fit) whether it is
certain, and times the mean path: certain → the learned duration, uncertain (or no
``unc_max`` given) → the learned duration over the slow speed; never faster than the limits
allow (:func:`~teachable.robot_io.timing.time_parameterize`). The plan says which and why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_positive
from ..teaching.gate import Gate, check_slow_speed
from .duration import Duration, DurationModel
from .timing import Limits, TimedTrajectory, time_parameterize

__all__ = ["ExecutionPlan", "plan_execution", "SLOW_SPEED"]

#: The gate's default slow speed (:class:`~teachable.teaching.gate.Gate`'s ``slow_speed``).
SLOW_SPEED: float = Gate.slow_speed


@dataclass(frozen=True)
class ExecutionPlan:
    """What to send to a controller, and why at this speed.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    trajectory : TimedTrajectory
    certain : bool
        The gate's decision: full speed.
    uncertainty : float
        ``unc(c)`` of the prediction (thesis §3.1.1).
    unc_max : float or None
    speed : float
        1 when certain, else the slow speed.
    nominal_duration : float
        The learned (or given) duration of the movement at full speed.
    learned_duration : Duration or None
    reason : str
        One sentence: the decision, the duration chosen, and whether the limits set it.
    """

    context: np.ndarray
    trajectory: TimedTrajectory
    certain: bool
    uncertainty: float
    unc_max: float | None
    speed: float
    nominal_duration: float
    learned_duration: Duration | None
    reason: str

    def describe(self) -> dict:
        """The decision as JSON-able values (written beside the trajectory)."""
        learned = self.learned_duration
        return {"certain": self.certain, "speed": self.speed,
                "uncertainty": self.uncertainty, "unc_max": self.unc_max,
                "context": self.context.tolist(), "nominal_duration": self.nominal_duration,
                "learned_duration": None if learned is None else learned.seconds,
                "learned_duration_log_std": None if learned is None else learned.log_std,
                "path_duration": self.trajectory.path_duration,
                "fastest_path_duration": self.trajectory.fastest_path_duration,
                "approach_duration": self.trajectory.approach_duration,
                "duration": self.trajectory.duration, "reason": self.reason}


def plan_execution(skill, context, limits: Limits, *, unc_max: float | None = None,
                   slow_speed: float = SLOW_SPEED, duration_model: DurationModel | None = None,
                   duration: float | None = None, current=None,
                   period: float = 0.01) -> ExecutionPlan:
    """Predict ``context`` and time its mean path for a controller.

    Parameters
    ----------
    skill : Skill
    context : array-like, shape (n_context_dims,)
    limits : Limits
    unc_max : float, optional
        The gate's threshold; without it nothing is certain (the plan runs slowly).
    slow_speed : float
        Fraction of full speed of an uncertain plan, in (0, 1).
    duration_model : DurationModel, optional
        The learned durations (e.g. :meth:`DurationModel.from_items` of a store's items).
    duration : float, optional
        Seconds at full speed, given instead of the learned duration.
    current : array-like, shape (n_dims,), optional
        The robot's state, at rest (default: the path's start).
    period : float
        Seconds between samples.
    """
    slow_speed = check_slow_speed(slow_speed)
    prediction = skill.predict(context)
    unc = float(prediction.uncertainty)
    learned = None if duration_model is None else duration_model.predict(prediction.context)
    if duration is not None:
        nominal, source = check_positive(duration, "duration"), "the given duration"
    elif learned is not None:
        nominal = learned.seconds
        source = (f"the learned duration (from {learned.n_demonstrations} timed "
                  f"demonstrations, ±{100 * (np.exp(learned.log_std) - 1):.0f} %)")
    else:
        raise ValueError("Expected time-stamped demonstrations to learn the duration from, or "
                         "a duration (--duration), got neither")
    if unc_max is None:
        certain, why = False, f"uncertain: no unc_max was given (unc = {unc:.4g})"
    else:
        gate = Gate(unc_max, slow_speed)
        unc_max = gate.unc_max
        verdict = gate.judge([unc], skill=skill)
        certain = bool(verdict.certain[0])
        why = (f"certain: unc = {unc:.4g} < unc_max = {gate.unc_max:.4g}" if certain
               else f"uncertain: the skill's fit is not trusted ({'; '.join(skill.untrusted_fit_)})"
               if not verdict.trusted
               else f"uncertain: unc = {unc:.4g} >= unc_max = {gate.unc_max:.4g}")
    speed = 1.0 if certain else slow_speed
    wanted = nominal / speed
    trajectory = time_parameterize(prediction.mean, wanted, limits, current, period)
    timing = (f"full speed, {source} {nominal:.4g} s" if certain else
              f"slowed to speed {speed:g}: {source} {nominal:.4g} s / {speed:g} = {wanted:.4g} s")
    if trajectory.path_duration > wanted:
        timing += (f"; the limits allow no faster than {trajectory.path_duration:.4g} s, so it "
                   f"takes that")
    if trajectory.approach_duration:
        timing += (f"; first {trajectory.approach_duration:.4g} s from rest at the current "
                   f"state into the path")
    if trajectory.stop_duration:
        timing += f"; then {trajectory.stop_duration:.4g} s to rest at the path's end"
    return ExecutionPlan(prediction.context, trajectory, certain, unc, unc_max, speed, nominal,
                         learned, f"{why}; {timing}")
