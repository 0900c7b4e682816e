"""Algorithm 1 of the thesis (§3.2.1): the safety gate, the only road from a prediction to the
world.

Every execution of a prediction goes through :func:`execute_prediction`: it predicts the exact
context it is about to execute, computes ``unc`` from that very prediction immediately before
``world.execute``, and decides the speed itself:

* ``require_certain=True`` (Alg. 1 after its requests, Alg. 3): anything at or above
  ``unc_max`` raises :class:`UncertainExecutionError` and nothing is executed;
* otherwise (a supervised run, thesis §4.2.1): a certain prediction runs at full speed, an
  uncertain one at ``slow_speed``, a real reduction (``0 < slow_speed < 1``: a slow speed of
  1 or more is refused, never clamped); a caller may ask for slow (e.g. an execution being
  refined), never for fast.

A skill whose last hyperparameter fit ended at a bound that shrinks its band or unties it from
the context (:attr:`Skill.untrusted_fit_`, beyond the thesis) is certain nowhere: the gate treats
every prediction as uncertain until a fit ends inside its bounds, since such a band no longer
says what the data say (a collapsed amplitude makes every path "certain").

No other module of the package calls ``World.execute`` on a prediction (a test walks the
source), so no stale score and no caller's own comparison can send an uncertain trajectory at
full speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import _scalar, check_positive
from ..skill import Prediction, Skill
from .protocols import Execution, World
from .workspace import bounds_of

__all__ = ["GatedExecution", "UncertainExecutionError", "gate_certain", "execute_prediction",
           "execute_if_certain", "check_slow_speed"]


def check_slow_speed(value, name: str = "slow_speed") -> float:
    """``value`` as a float, raising unless it is a real number with ``0 < value < 1``.

    The speed (a fraction of full) of uncertain and slow executions must be a real reduction:
    1 would run an uncertain prediction at full speed, and a value above 1 faster still.
    """
    number = _scalar(value, name)
    if not 0.0 < number < 1.0:
        raise ValueError(f"Expected {name} in (0, 1) (a fraction of full speed; 1 or more "
                         f"would run an uncertain prediction at full speed), got {value!r}")
    return number


class UncertainExecutionError(RuntimeError):
    """Raised instead of executing a trajectory whose uncertainty is not below the threshold."""


@dataclass(frozen=True)
class GatedExecution:
    """One prediction executed through the gate.

    Attributes
    ----------
    prediction : Prediction
        The prediction whose mean was executed (its ``uncertainty`` decided the speed).
    execution : Execution
    certain : bool
        ``prediction.uncertainty < unc_max`` (and the skill's fit trusted).
    candidate : int or None
        The session's candidate index of the context, when it was one.
    """

    prediction: Prediction
    execution: Execution
    certain: bool
    candidate: int | None = None

    @property
    def context(self) -> np.ndarray:
        """The context executed, shape (n_context_dims,)."""
        return self.prediction.context

    @property
    def uncertainty(self) -> float:
        """``unc(c)`` of the executed prediction."""
        return self.prediction.uncertainty


def gate_certain(skill: Skill, uncertainties, unc_max: float) -> np.ndarray:
    """What the gate runs at full speed, shape (K,) of bool: ``unc < unc_max`` (Alg. 1 line 2)
    and, beyond the thesis, nothing while the skill's fit is not trusted
    (:attr:`Skill.untrusted_fit_`). The rule of :func:`execute_prediction`, for callers that
    show or count certainty without executing (the session, the page, the experiments).

    Parameters
    ----------
    skill : Skill
    uncertainties : array-like, shape (K,)
        ``unc`` of K predictions of ``skill``.
    unc_max : float
    """
    return (np.atleast_1d(np.asarray(uncertainties, dtype=float)) < unc_max) & (
        not skill.untrusted_fit_)


def execute_prediction(skill: Skill, world: World, context, unc_max: float, *,
                       slow_speed: float = 0.25, slow: bool = False,
                       require_certain: bool = False) -> GatedExecution:
    """The gate: predict ``context``, decide the speed from its ``unc``, execute the mean.

    Parameters
    ----------
    skill : Skill
    world : World
    context : array-like, shape (n_context_dims,)
    unc_max : float
        The trigger: only ``unc < unc_max`` may run at full speed.
    slow_speed : float
        Speed (fraction of full, in (0, 1)) of uncertain or ``slow`` executions.
    slow : bool
        Run slowly even when certain (e.g. an execution a teacher is refining).
    require_certain : bool
        Refuse (raise) instead of running an uncertain prediction slowly.

    Returns
    -------
    GatedExecution

    Raises
    ------
    UncertainExecutionError
        With ``require_certain``, if ``unc(context) >= unc_max`` or the skill's fit is not
        trusted (:attr:`Skill.untrusted_fit_`; nothing is executed).
    OutsideWorkspaceError
        If the predicted path leaves the world's ``bounds``, whatever its uncertainty (nothing
        is executed).
    ValueError
        If ``slow_speed`` is not in (0, 1) (nothing is executed).
    """
    unc_max = check_positive(unc_max, "unc_max")
    slow_speed = check_slow_speed(slow_speed)
    prediction = skill.predict(context)
    bounds = bounds_of(world)
    if bounds is not None:                  # the workspace is a limit, certain or not
        bounds.check(prediction.mean, "the predicted path")
    certain = bool(gate_certain(skill, prediction.uncertainty, unc_max)[0])
    if require_certain and not certain:
        untrusted = skill.untrusted_fit_
        if untrusted:
            raise UncertainExecutionError(
                f"refusing to execute: the last hyperparameter fit is not trusted "
                f"({'; '.join(untrusted)}), so no band is certain; fit again with more "
                f"demonstrations, or fix those hyperparameters")
        raise UncertainExecutionError(
            f"refusing to execute: unc = {prediction.uncertainty:.4g} is not below "
            f"unc_max = {unc_max:.4g}; request a demonstration first")
    speed = 1.0 if certain and not slow else slow_speed
    return GatedExecution(prediction, world.execute(prediction.mean, speed=speed), certain)


def execute_if_certain(skill: Skill, world: World, context, unc_max: float,
                       slow: bool = False) -> tuple[Execution, float]:
    """Execute the mean prediction for ``context`` only if ``unc(context) < unc_max``.

    :func:`execute_prediction` with ``require_certain=True``; ``slow`` runs it at the default
    slow speed.

    Returns
    -------
    execution : Execution
    uncertainty : float

    Raises
    ------
    UncertainExecutionError
        If ``unc(context) >= unc_max`` (nothing is executed).
    """
    gated = execute_prediction(skill, world, context, unc_max, slow=slow, require_certain=True)
    return gated.execution, gated.uncertainty
