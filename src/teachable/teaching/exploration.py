"""Algorithm 3 of the thesis (§3.3): self-exploration.

Each iteration executes the mean prediction of the candidate with the *highest uncertainty still
below the trigger*, observes where the execution really ended, and adds (reached context,
executed trajectory) as training data. A human demonstration is requested only when no candidate
is below the trigger (§4.1.2, §4.1.3). :func:`self_explore` is the loop, a thin driver over a
:class:`~teachable.teaching.session.TeachingSession`.

Two seams go beyond the thesis (its §5, "Improving Self-Exploration"):

* the *exploration rule* (a :class:`~teachable.teaching.choosers.CandidateChooser`) that picks
  the candidate among those below the trigger: :class:`MostUncertainBelowTrigger` (the thesis)
  or :class:`LargestCertainGain`, which picks the one whose execution would make the most
  still-uncertain candidates certain — known before the execution from the closed-form
  hypothetical variance (assuming it ends at the candidate);
* a ``learn`` filter that decides from an execution's report whether the robot may learn from it
  (e.g. not from one that touched an obstacle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .choosers import CandidateChooser, SessionView
from .protocols import Execution, Teacher
from .records import IterationRecord

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["choose_exploration", "self_explore", "ExplorationRule", "MostUncertainBelowTrigger",
           "LargestCertainGain", "EXPLORATION_RULES", "make_exploration_rule"]


def choose_exploration(uncertainties: np.ndarray, available: np.ndarray,
                       unc_max: float) -> int | None:
    """``maxVarPredictionBelowTrigger`` of Alg. 3: the most uncertain available candidate with
    ``unc < unc_max``, or None when there is none."""
    below = available & (uncertainties < unc_max)
    if not below.any():
        return None
    return int(np.argmax(np.where(below, uncertainties, -np.inf)))


class ExplorationRule(CandidateChooser):
    """Picks the candidate to execute among those below the trigger (None: there is none)."""


class MostUncertainBelowTrigger(ExplorationRule):
    """The thesis' rule (Alg. 3): the most uncertain candidate still below the trigger."""

    name = "max-uncertainty-below-trigger"

    def choose(self, session: SessionView, available: np.ndarray) -> int | None:
        return choose_exploration(session.uncertainties, available, session.unc_max)


class LargestCertainGain(ExplorationRule):
    """Beyond the thesis: among the candidates below the trigger, the one whose sample would
    bring the most still-uncertain candidates below ``unc_max`` (ties: the more uncertain).

    The effect of a sample at candidate j is known in closed form before the execution,
    ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)`` (it assumes the execution ends at the
    candidate; it ends near it). O(K m) per candidate scored.
    """

    name = "certain-area"

    def choose(self, session: SessionView, available: np.ndarray) -> int | None:
        uncertainties, unc_max = session.uncertainties, session.unc_max
        below = np.flatnonzero(available & (uncertainties < unc_max))
        if below.size == 0:
            return None
        uncertain = ~(uncertainties < unc_max)
        score = session.skill.uncertainty_from_weight_variance
        scores = session.candidate_set
        gains = [int(np.count_nonzero(uncertain & (score(scores.hypothetical_variance(j))
                                                   < unc_max))) for j in below]
        order = np.lexsort((-uncertainties[below], -np.asarray(gains)))
        return int(below[order[0]])


EXPLORATION_RULES: dict[str, type[ExplorationRule]] = {
    MostUncertainBelowTrigger.name: MostUncertainBelowTrigger,
    LargestCertainGain.name: LargestCertainGain}


def make_exploration_rule(name: str) -> ExplorationRule:
    """The exploration rule called ``name`` (one of :data:`EXPLORATION_RULES`)."""
    if name not in EXPLORATION_RULES:
        raise ValueError(f"Expected exploration rule in {sorted(EXPLORATION_RULES)}, got "
                         f"{name!r}")
    return EXPLORATION_RULES[name]()


def self_explore(session: TeachingSession, teacher: Teacher, *, max_iterations: int = 50,
                 learn: Callable[[Execution], bool] | None = None) -> list[IterationRecord]:
    """Self-exploration of the session's candidates (thesis Alg. 3), with human requests as
    fallback.

    Each iteration records the state and stops when the session is certain (or no candidate is
    left, or ``max_iterations`` states were recorded); otherwise it explores the candidate the
    session's rule picks, or, when none is below the trigger, asks ``teacher`` to demonstrate
    the candidate the session's request strategy picks.

    Parameters
    ----------
    session : TeachingSession
        With candidates and a world.
    teacher : Teacher
        Asked for a demonstration only when no candidate is below the trigger.
    max_iterations : int
    learn : callable, optional
        ``learn(execution) -> bool``: whether to add the execution as training data (default:
        always). The candidate counts as visited either way.

    Returns
    -------
    records : list of IterationRecord
        The states recorded by this call.
    """
    def step(s: TeachingSession) -> None:
        j = s.next_exploration()
        if j is None:
            s.request_demonstration(teacher)
        else:
            s.explore(j, learn=learn)

    return session.iterate(step, max_iterations)
