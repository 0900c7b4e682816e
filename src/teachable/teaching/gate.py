"""The gate: the one object that decides what is certain, and the only road to the world.

Algorithm 1 of the thesis (§3.2.1) and its stopping rule (§3.2.2) in one place. A :class:`Gate`
holds everything "certain" depends on:

* the trigger ``unc_max``: only ``unc < unc_max`` may run at full speed (Alg. 1 line 2);
* trust in the skill's fit: a skill whose last hyperparameter fit ended at a bound that shrinks
  its band or unties it from the context (:attr:`Skill.untrusted_fit_`, beyond the thesis) is
  certain nowhere, since such a band no longer says what the data say;
* the workspace (:class:`~teachable.teaching.workspace.Bounds`): a predicted path that leaves it
  is refused whatever its uncertainty, and a box whose dimensions differ from the path's is an
  error, never a skip;
* the slow speed of uncertain and supervised executions, a real reduction (``0 < slow_speed <
  1``): an uncertain prediction never runs at full speed;
* the stopping rule: the candidates count as mastered when the *mean* ``unc`` is below
  ``unc_max`` (the thesis) or when *every* one is (Fig. 4.1's reading, ``"all"``).

:meth:`Gate.judge` answers "what would the gate do" for K uncertainties (and, given their paths,
the workspace too); :meth:`Gate.execute_prediction` predicts a context, decides from that very
prediction immediately before ``world.execute``, and executes. No other module of the package calls
``World.execute`` on a prediction or compares anything against ``unc_max`` (tests walk the
source), so no stale score and no caller's own comparison can give another answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validation import _scalar, check_positive
from ..skill import Prediction, Skill
from .protocols import Execution, World
from .workspace import Bounds, bounds_of

__all__ = ["Gate", "Verdict", "GatedExecution", "UncertainExecutionError", "Stopping",
           "check_slow_speed", "execute_prediction", "gate_of"]

Stopping = Literal["mean", "all"]


class UncertainExecutionError(RuntimeError):
    """Raised instead of executing a prediction the gate does not find certain."""


def check_slow_speed(value, name: str = "slow_speed") -> float:
    """``value`` as a float, raising unless it is a real number with ``0 < value < 1``.

    The speed (a fraction of full) of uncertain and slow executions must be a real reduction:
    1 would run an uncertain prediction at full speed, and more than 1 faster still.
    """
    number = _scalar(value, name)
    if not 0.0 < number < 1.0:
        raise ValueError(f"Expected {name} in (0, 1) (a fraction of full speed; 1 or more "
                         f"would run an uncertain prediction at full speed), got {value!r}")
    return number


@dataclass(frozen=True)
class Verdict:
    """What the gate would do with K predictions.

    Attributes
    ----------
    uncertainty : ndarray, shape (K,)
        ``unc`` of each prediction.
    below : ndarray of bool, shape (K,)
        ``unc < unc_max`` (the thesis' comparison, before trust and workspace).
    trusted : bool
        Whether the skill's fit is trusted (:attr:`Skill.untrusted_fit_` is empty).
    inside : ndarray of bool, shape (K,)
        Whether each path stays in the gate's workspace (all True when no paths were given
        or the gate has no bounds).
    mastered : bool
        The stopping rule over these K uncertainties (mean or every one below ``unc_max``;
        never while the fit is not trusted). The workspace does not enter it: a loop marks a
        refused candidate as visited instead.
    """

    uncertainty: np.ndarray
    below: np.ndarray
    trusted: bool
    inside: np.ndarray
    mastered: bool

    @property
    def certain(self) -> np.ndarray:
        """What the gate runs at full speed, shape (K,) of bool: below the trigger, on a
        trusted fit, inside the workspace."""
        return self.below & self.trusted & self.inside


@dataclass(frozen=True)
class GatedExecution:
    """One prediction executed through the gate.

    Attributes
    ----------
    prediction : Prediction
        The prediction whose mean was executed (its ``uncertainty`` decided the speed).
    execution : Execution
    certain : bool
        Whether the gate found it certain (below ``unc_max`` on a trusted fit): it ran at full
        speed unless it was asked for slow.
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


@dataclass(frozen=True)
class Gate:
    """The safety gate: what is certain, and the only road from a prediction to a world.

    Parameters
    ----------
    unc_max : float
        The trigger: only ``unc < unc_max`` may run at full speed (> 0).
    slow_speed : float
        Speed (fraction of full, in (0, 1)) of uncertain and ``slow`` executions.
    stopping : {"all", "mean"}
        When a set of candidates counts as mastered (:attr:`Verdict.mastered`).
    bounds : Bounds, optional
        The workspace every executed path must stay in (a world's own ``bounds`` are checked
        as well when executing).
    """

    unc_max: float
    slow_speed: float = 0.25
    stopping: Stopping = "all"
    bounds: Bounds | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "unc_max", check_positive(self.unc_max, "unc_max"))
        object.__setattr__(self, "slow_speed", check_slow_speed(self.slow_speed))
        if self.stopping not in ("all", "mean"):
            raise ValueError(f"Expected stopping 'mean' or 'all', got {self.stopping!r}")
        if self.bounds is not None and not isinstance(self.bounds, Bounds):
            raise ValueError(f"Expected bounds to be a Bounds or None, got "
                             f"{type(self.bounds).__name__}")

    # ------------------------------------------------------------------ deciding
    def judge(self, uncertainties, *, skill: Skill | None = None, trusted: bool = True,
              paths=None) -> Verdict:
        """What the gate would do with K predictions (nothing is executed).

        Parameters
        ----------
        uncertainties : array-like, shape (K,)
            ``unc`` of the K predictions.
        skill : Skill, optional
            Their skill: its fit is trusted unless :attr:`Skill.untrusted_fit_` names a reason.
        trusted : bool
            Trust in the fit when no skill is given (e.g. a recorded state's).
        paths : array-like, shape (K, n_steps, n_dims), optional
            Their mean paths, checked against :attr:`bounds`.

        Returns
        -------
        Verdict
        """
        unc = np.atleast_1d(np.asarray(uncertainties, dtype=float))
        if unc.ndim != 1:
            raise ValueError(f"Expected uncertainties of shape (K,), got shape {unc.shape}")
        trusted = bool(trusted) and not (skill is not None and skill.untrusted_fit_)
        below = unc < self.unc_max
        inside = np.ones(len(unc), dtype=bool)
        if paths is not None and self.bounds is not None:
            paths = np.asarray(paths, dtype=float)
            if paths.ndim != 3 or len(paths) != len(unc):
                raise ValueError(f"Expected paths of shape ({len(unc)}, n_steps, n_dims), got "
                                 f"shape {paths.shape}")
            samples = self.bounds.contains(paths.reshape(-1, paths.shape[2]))   # O(K T), at once
            inside = samples.reshape(paths.shape[:2]).all(axis=1)
        if len(unc) == 0:
            rule = True                         # nothing left to master
        elif self.stopping == "mean":
            rule = bool(np.mean(unc) < self.unc_max)
        else:
            rule = bool(np.all(below))
        return Verdict(unc, below, trusted, inside, bool(trusted and rule))

    def certain(self, uncertainties, *, skill: Skill | None = None,
                trusted: bool = True) -> np.ndarray:
        """:attr:`Verdict.certain` of :meth:`judge` (no paths: the workspace is left to the
        execution), shape (K,) of bool."""
        return self.judge(uncertainties, skill=skill, trusted=trusted).certain

    def trusts(self, skill: Skill) -> bool:
        """Whether the gate trusts ``skill``'s fit (none of it is certain otherwise)."""
        return not skill.untrusted_fit_

    def check_inside(self, trajectory, what: str, world: World | None = None) -> None:
        """Raise :class:`~teachable.teaching.workspace.OutsideWorkspaceError` if ``trajectory``
        (n, n_dims) leaves the gate's workspace or ``world``'s (``what`` names it)."""
        for box in self._boxes(world):
            box.check(trajectory, what)

    def _boxes(self, world: World | None) -> list[Bounds]:
        boxes = [] if self.bounds is None else [self.bounds]
        own = bounds_of(world)
        if own is not None and own != self.bounds:
            boxes.append(own)
        return boxes

    # ------------------------------------------------------------------ executing
    def execute_prediction(self, skill: Skill, world: World, context, *, slow: bool = False,
                require_certain: bool = False, candidate: int | None = None) -> GatedExecution:
        """Predict ``context``, decide the speed from that prediction's ``unc``, execute its
        mean: full speed only if certain and not ``slow``, else :attr:`slow_speed`.

        Parameters
        ----------
        skill : Skill
        world : World
        context : array-like, shape (n_context_dims,)
        slow : bool
            Run slowly even when certain (e.g. an execution a teacher is refining).
        require_certain : bool
            Refuse (raise) instead of running an uncertain prediction slowly.
        candidate : int, optional
            The caller's candidate index of ``context``, kept in the result.

        Returns
        -------
        GatedExecution

        Raises
        ------
        UncertainExecutionError
            With ``require_certain``, if ``unc(context) >= unc_max`` or the skill's fit is not
            trusted (nothing is executed).
        OutsideWorkspaceError
            If the predicted path leaves the gate's or the world's bounds, whatever its
            uncertainty (nothing is executed).
        """
        prediction = skill.predict(context)
        self.check_inside(prediction.mean, "the predicted path", world)
        certain = bool(self.certain(prediction.uncertainty, skill=skill)[0])
        if require_certain and not certain:
            raise UncertainExecutionError(self._refusal(skill, prediction.uncertainty))
        speed = 1.0 if certain and not slow else self.slow_speed
        return GatedExecution(prediction, world.execute(prediction.mean, speed=speed), certain,
                              candidate)

    def _refusal(self, skill: Skill, uncertainty: float) -> str:
        untrusted = skill.untrusted_fit_
        if untrusted:
            return (f"refusing to execute: the last hyperparameter fit is not trusted "
                    f"({'; '.join(untrusted)}), so no band is certain; fit again with more "
                    f"demonstrations, or fix those hyperparameters")
        return (f"refusing to execute: unc = {uncertainty:.4g} is not below unc_max = "
                f"{self.unc_max:.4g}; request a demonstration first")


def execute_prediction(skill: Skill, world: World, context, unc_max: float, *,
                       slow_speed: float = 0.25, slow: bool = False,
                       require_certain: bool = False) -> GatedExecution:
    """:meth:`Gate.execute_prediction` of ``Gate(unc_max, slow_speed)`` (the world's bounds
    checked)."""
    return Gate(unc_max, slow_speed).execute_prediction(
        skill, world, context, slow=slow, require_certain=require_certain)


def gate_of(gate: Gate | None, unc_max, slow_speed, stopping) -> Gate:
    """``gate`` as given, or ``Gate(unc_max, slow_speed, stopping)`` with the defaults for
    None; giving a gate and any of the settings is an error (the gate holds them)."""
    if gate is None:
        if unc_max is None:
            raise ValueError("Expected unc_max (or a gate), got neither")
        return Gate(unc_max, 0.25 if slow_speed is None else slow_speed,
                    "all" if stopping is None else stopping)
    if not isinstance(gate, Gate):
        raise ValueError(f"Expected gate to be a Gate, got {type(gate).__name__}")
    given = [name for name, value in (("unc_max", unc_max), ("slow_speed", slow_speed),
                                      ("stopping", stopping)) if value is not None]
    if given:
        raise ValueError(f"Expected either a gate or {', '.join(given)}, got both (the gate "
                         f"holds them)")
    return gate
