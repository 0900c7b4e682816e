"""Algorithm 1 of the thesis (§3.2.1): execute only when certain, otherwise ask first.

The only way the loops let a prediction reach ``world.execute`` at full speed is through
:func:`execute_if_certain`, which recomputes the uncertainty of the exact context it
is about to execute immediately before the call; anything at or above ``unc_max`` raises instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_context, check_int, check_positive
from ..skill import Skill
from .protocols import Execution, Teacher, World

__all__ = ["SafeExecutor", "SafeExecutionResult", "UncertainExecutionError", "execute_if_certain"]


class UncertainExecutionError(RuntimeError):
    """Raised instead of executing a trajectory whose uncertainty is not below the threshold."""


def execute_if_certain(skill: Skill, world: World, context: np.ndarray, unc_max: float,
                       speed: float = 1.0) -> tuple[Execution, float]:
    """The gate: execute the mean prediction for ``context`` only if ``unc(context) < unc_max``.

    The uncertainty is recomputed here, immediately before ``world.execute``, from the very
    prediction whose mean is executed, so no stale score can let an uncertain trajectory through.

    Returns
    -------
    execution : Execution
    uncertainty : float

    Raises
    ------
    UncertainExecutionError
        If ``unc(context) >= unc_max`` (nothing is executed).
    """
    prediction = skill.predict(context)
    if not prediction.uncertainty < unc_max:
        raise UncertainExecutionError(
            f"refusing to execute: unc = {prediction.uncertainty:.4g} is not below "
            f"unc_max = {unc_max:.4g}; request a demonstration first")
    return world.execute(prediction.mean, speed=speed), prediction.uncertainty


@dataclass(frozen=True)
class SafeExecutionResult:
    """Outcome of one safe execution.

    Attributes
    ----------
    execution : Execution
    uncertainty_before : float
        ``unc(c)`` before any request.
    uncertainty : float
        ``unc(c)`` of the executed prediction (< unc_max).
    demonstrations_requested : int
        Human demonstrations requested first (0 when the skill was already certain).
    """

    execution: Execution
    uncertainty_before: float
    uncertainty: float
    demonstrations_requested: int


class SafeExecutor:
    """Safe execution with active request (thesis Alg. 1).

    Parameters
    ----------
    skill : Skill
    world : World
    teacher : Teacher
    unc_max : float
        The uncertainty trigger; a prediction is executed only if ``unc(c) < unc_max``.
    max_requests : int
        Demonstrations requested for one context before giving up (Alg. 1 asks once; with a
        threshold below the noise floor one request may not be enough).
    on_demonstration : callable, optional
        ``f(context, trajectory)`` called with each demonstration received (e.g. to record it).
    """

    def __init__(self, skill: Skill, world: World, teacher: Teacher, unc_max: float,
                 max_requests: int = 3, on_demonstration=None) -> None:
        self.skill = skill
        self.world = world
        self.teacher = teacher
        self.unc_max = check_positive(unc_max, "unc_max")
        self.max_requests = check_int(max_requests, "max_requests", 1)
        self.on_demonstration = on_demonstration

    def run(self, context, speed: float = 1.0) -> SafeExecutionResult:
        """Alg. 1: predict; if uncertain, request a demonstration for ``context`` and retrain;
        then execute the (now certain) mean prediction.

        Raises
        ------
        UncertainExecutionError
            If ``max_requests`` demonstrations did not make the skill certain at ``context``.
        """
        context = check_context(context, self.skill.n_context_dims)
        before = float(self.skill.uncertainty(context[None])[0])
        requested = 0
        uncertainty = before
        while not uncertainty < self.unc_max and requested < self.max_requests:
            trajectory = self.teacher.demonstrate(context)
            self.skill.add_demonstration(context, trajectory)
            if self.on_demonstration is not None:
                self.on_demonstration(context, trajectory)
            requested += 1
            uncertainty = float(self.skill.uncertainty(context[None])[0])
        execution, uncertainty = execute_if_certain(self.skill, self.world, context,
                                                    self.unc_max, speed)
        return SafeExecutionResult(execution, before, uncertainty, requested)
