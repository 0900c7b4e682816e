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
* a ``learn`` rule (:mod:`~teachable.teaching.learn_rules`) that decides from an execution's
  report whether, and with how much observation noise, the robot learns from it;
* :class:`RefineWorst`: the robot asks the human to refine (Alg. 4) the self-explored sample
  whose path shape it judges worst (:func:`~teachable.teaching.learn_rules.shape_cost`),
  instead of learning convoluted paths silently (thesis §5).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .._validation import check_int, check_positive
from .choosers import CandidateChooser, SessionView
from .learn_rules import LearnRule, shape_cost
from .protocols import Execution, Teacher
from .records import IterationRecord, SessionItem
from .workspace import OutsideWorkspaceError

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["choose_exploration", "self_explore", "ExplorationRule", "MostUncertainBelowTrigger",
           "LargestCertainGain", "EXPLORATION_RULES", "make_exploration_rule", "RefineWorst"]


def choose_exploration(uncertainties: np.ndarray, available: np.ndarray,
                       certain: np.ndarray) -> int | None:
    """``maxVarPredictionBelowTrigger`` of Alg. 3: the most uncertain available candidate the
    gate finds ``certain`` (shape (K,) of bool, :meth:`~teachable.teaching.gate.Gate.certain`),
    or None when there is none."""
    below = available & certain
    if not below.any():
        return None
    return int(np.argmax(np.where(below, uncertainties, -np.inf)))


class ExplorationRule(CandidateChooser):
    """Picks the candidate to execute among those below the trigger (None: there is none)."""


class MostUncertainBelowTrigger(ExplorationRule):
    """The thesis' rule (Alg. 3): the most uncertain candidate still below the trigger."""

    name = "max-uncertainty-below-trigger"

    def choose(self, session: SessionView, available: np.ndarray) -> int | None:
        return choose_exploration(session.uncertainties, available, session.certain)


class LargestCertainGain(ExplorationRule):
    """Beyond the thesis: among the candidates below the trigger, the one whose sample would
    bring the most still-uncertain candidates below ``unc_max`` (ties: the more uncertain).

    The effect of a sample at candidate j is known in closed form before the execution,
    ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)`` (it assumes the execution ends at the
    candidate; it ends near it). O(K m) per candidate scored.
    """

    name = "certain-area"

    def choose(self, session: SessionView, available: np.ndarray) -> int | None:
        uncertainties, skill, gate = session.uncertainties, session.skill, session.gate
        certain = session.certain
        below = np.flatnonzero(available & certain)
        if below.size == 0:
            return None
        score = skill.uncertainty_from_weight_variance
        scores = session.candidate_set
        gains = [int(np.count_nonzero(~certain & gate.certain(
            score(scores.hypothetical_variance(j)), skill=skill))) for j in below]
        order = np.lexsort((-uncertainties[below], -np.asarray(gains)))
        return int(below[order[0]])


#: The exploration rules by name (``TeachingSession(rule=name)``): the thesis'
#: ``max-uncertainty-below-trigger`` and ``certain-area``.
EXPLORATION_RULES: dict[str, type[ExplorationRule]] = {
    MostUncertainBelowTrigger.name: MostUncertainBelowTrigger,
    LargestCertainGain.name: LargestCertainGain}


def make_exploration_rule(name: str) -> ExplorationRule:
    """The exploration rule called ``name`` (one of :data:`EXPLORATION_RULES`)."""
    if name not in EXPLORATION_RULES:
        raise ValueError(f"Expected exploration rule in {sorted(EXPLORATION_RULES)}, got "
                         f"{name!r}")
    return EXPLORATION_RULES[name]()


class RefineWorst:
    """Beyond the thesis (§5, refinement to correct convoluted paths): after an exploration,
    the robot asks the human to refine the self-explored sample it judges worst.

    :meth:`choose` returns the session's exploration item with the largest
    :func:`~teachable.teaching.learn_rules.shape_cost` above ``max_cost`` that was not refined
    yet, while fewer than ``budget`` refinements were asked; :meth:`refine` asks the teacher
    for one correction of it (Alg. 4), which replaces it as a human item.

    Parameters
    ----------
    max_cost : float
        Samples with a shape cost at most this are left as they are.
    budget : int
        Most corrections asked in one session (human effort).
    """

    name = "refine-worst"

    def __init__(self, max_cost: float, budget: int) -> None:
        self.max_cost = check_positive(max_cost, "max_cost")
        self.budget = check_int(budget, "budget", 0)
        self.asked = 0
        self._judged: list[np.ndarray] = []      # contexts shown to the teacher
        self._costs: dict[int, float] = {}      # item id -> cost, while the humans are the same
        self._humans = -1

    def choose(self, session: TeachingSession) -> SessionItem | None:
        """The exploration item to refine next, or None."""
        if self.asked >= self.budget:
            return None
        humans = session.human_demonstrations + session.refinements
        if humans != self._humans:          # the neighbours changed: every cost may have
            self._costs, self._humans = {}, humans
        worst, worst_cost = None, self.max_cost
        for item in session.items:
            if item.source != "exploration" or any(
                    np.allclose(item.context, c) for c in self._judged):
                continue
            if item.id not in self._costs:
                self._costs[item.id] = shape_cost(session, item.context, item.trajectory)
            if self._costs[item.id] > worst_cost:
                worst, worst_cost = item, self._costs[item.id]
        return worst

    def refine(self, session: TeachingSession, teacher: Teacher,
               item: SessionItem) -> SessionItem | None:
        """One correction of ``item`` by ``teacher`` (None: the teacher accepted it as is)."""
        self._judged.append(np.asarray(item.context))
        corrected = teacher.correct(item.context, item.trajectory)
        if corrected is None:
            return None
        self.asked += 1
        return session.correct(item.context, corrected)

    def __repr__(self) -> str:
        return f"RefineWorst(max_cost={self.max_cost!r}, budget={self.budget!r})"


def self_explore(session: TeachingSession, teacher: Teacher, *, max_iterations: int = 50,
                 learn: LearnRule | Callable[[Execution], bool] | None = None,
                 refine: RefineWorst | None = None) -> list[IterationRecord]:
    """Self-exploration of the session's candidates (thesis Alg. 3), with human requests as
    fallback.

    Each iteration records the state and stops when the session is certain (or no candidate is
    left, or ``max_iterations`` states were recorded); otherwise it explores the candidate the
    session's rule picks, or, when none is below the trigger, asks ``teacher`` to demonstrate
    the candidate the session's request strategy picks. A candidate whose certain prediction
    the gate refuses for leaving the world's workspace, or whose executed path left it, is
    skipped (visited, nothing learned; :attr:`TeachingSession.refused_explorations` counts
    them).

    Parameters
    ----------
    session : TeachingSession
        With candidates and a world.
    teacher : Teacher
        Asked for a demonstration only when no candidate is below the trigger.
    max_iterations : int
    learn : LearnRule or callable, optional
        Whether (and with which noise) to add an execution as training data
        (:meth:`TeachingSession.explore`; default: always, as a human item). The candidate
        counts as visited either way.
    refine : RefineWorst, optional
        When given, a step first asks it for a self-explored sample to refine; only when
        there is none does the step explore or request.

    Returns
    -------
    records : list of IterationRecord
        The states recorded by this call.
    """
    def step(s: TeachingSession) -> None:
        worst = refine.choose(s) if refine is not None else None
        if worst is not None:
            refine.refine(s, teacher, worst)
            return
        j = s.next_exploration()
        if j is None:
            s.request_demonstration(teacher)
            return
        try:
            s.explore(j, learn=learn)
        except OutsideWorkspaceError:
            pass    # a certain prediction (or its execution) left the workspace: skip it

    return session.iterate(step, max_iterations)
