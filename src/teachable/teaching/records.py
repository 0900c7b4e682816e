"""What a teaching session records: its states per iteration (what the experiments aggregate)
and the items it added."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .gate import Gate

__all__ = ["IterationRecord", "SessionItem"]


@dataclass
class IterationRecord:
    """The state of a teaching loop at one iteration, and what it did next.

    Iteration 1 is the state after the initial demonstrations; each later iteration follows one
    more item (a human demonstration, a self-explored sample or a refinement).

    Attributes
    ----------
    iteration : int
    uncertainties : ndarray, shape (K,)
        ``unc`` of every candidate context at this iteration.
    human_demonstrations : int
        Human demonstrations used so far, initial ones included.
    explorations : int
        Self-explored samples added so far.
    action : str
        What the loop did after this state: "request", "explore", "refine" or "stop".
    chosen : int or None
        Index of the candidate acted on.
    metrics : dict
        Evaluation results (e.g. ``{"rmse": ...}``) from the session's observers
        (:meth:`SessionObserver.on_state`).
    trusted : bool
        Whether the gate trusted the skill's fit at this state (``not
        Skill.untrusted_fit_``): if not, no candidate was certain, whatever its ``unc``.
    """

    iteration: int
    uncertainties: np.ndarray
    human_demonstrations: int
    explorations: int = 0
    action: str = "stop"
    chosen: int | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    trusted: bool = True

    def certain(self, gate: Gate | float) -> np.ndarray:
        """The candidates ``gate`` (or a gate with that ``unc_max``) would have run at full
        speed, shape (K,) of bool: none if the fit was not ``trusted``."""
        return _gate(gate).certain(self.uncertainties, trusted=self.trusted)

    def n_uncertain(self, gate: Gate | float) -> int:
        """Candidates the gate would not have run at full speed (:meth:`certain`)."""
        return int(np.count_nonzero(~self.certain(gate)))

    def mastered(self, gate: Gate) -> bool:
        """Whether ``gate``'s stopping rule held at this state."""
        return gate.judge(self.uncertainties, trusted=self.trusted).mastered


@dataclass(frozen=True)
class SessionItem:
    """One item a session added to its skill (or took back by undo).

    Attributes
    ----------
    source : {"human", "exploration", "refinement"}
        A demonstration, a self-explored sample (Alg. 3), or a correction (Alg. 4).
    context : ndarray, shape (n_context_dims,)
        The training context: for an exploration, where the execution really ended.
    trajectory : ndarray, shape (n_samples, n_dims)
        As given (a demonstration, a correction) or as executed (an exploration).
    id : int
        The recorder's id of the item (its index in the skill, or a store's item id).
    candidate : int or None
        The candidate it answered or explored, if any.
    replaced : int or None
        For a correction: the skill index of the demonstration it replaced (None: added).
    times : ndarray, shape (n_samples,), or None
        The samples' time stamps in seconds, when the teacher gave them (a
        :class:`~teachable.teaching.TimedDemonstration`, or ``times=``); None otherwise (and
        for an exploration).
    """

    source: str
    context: np.ndarray
    trajectory: np.ndarray
    id: int
    candidate: int | None = None
    replaced: int | None = None
    times: np.ndarray | None = None


def _gate(gate: Gate | float) -> Gate:
    return gate if isinstance(gate, Gate) else Gate(gate)
