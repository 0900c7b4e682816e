"""Algorithm 2 of the thesis (§3.2.2): the robot asks for the demonstration it needs most.

Request strategies are :class:`~teachable.teaching.choosers.CandidateChooser` s that pick the
next candidate to request:

* :class:`MaxUncertainty` — the thesis: the candidate with the highest ``unc``;
* :class:`RandomRequest` — the baseline of Fig. 4.2: uniformly among those not demonstrated yet;
* :class:`IntegratedVarianceReduction` — beyond the thesis (its §5, "Optimizing Active
  Request"): the candidate whose demonstration would most reduce the *total* uncertainty over
  all candidates. For a GP the effect is known before the demonstration is given: after a point
  at candidate j every candidate's weight variance becomes
  ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)``.

When to stop (§3.2.2) is the gate's stopping rule
(:attr:`~teachable.teaching.gate.Verdict.mastered`). :func:`active_request` is the loop, a
thin driver over a :class:`~teachable.teaching.session.TeachingSession`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .choosers import CandidateChooser
from .protocols import Teacher
from .records import IterationRecord

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["RequestStrategy", "MaxUncertainty", "RandomRequest", "IntegratedVarianceReduction",
           "REQUEST_STRATEGIES", "make_request_strategy", "active_request"]


class RequestStrategy(CandidateChooser):
    """Chooses the candidate a human is asked to demonstrate next; never None while a
    candidate is available (``choose`` returns an int)."""


class MaxUncertainty(RequestStrategy):
    """The thesis' rule: request where the uncertainty is highest (``maxVar`` of Alg. 2)."""

    name = "max-uncertainty"

    def choose(self, session, available) -> int:
        scores = np.where(available, session.uncertainties, -np.inf)
        return int(np.argmax(scores))


class RandomRequest(RequestStrategy):
    """Baseline: a context not demonstrated yet, uniformly at random (thesis Fig. 4.2)."""

    name = "random"

    def choose(self, session, available) -> int:
        return int(session.rng.choice(np.flatnonzero(available)))


class IntegratedVarianceReduction(RequestStrategy):
    """Request where a demonstration would reduce the total uncertainty over the candidates most.

    For each available candidate j, ``s_i'^2`` of every candidate i after a demonstration at j is
    computed in closed form (exact for a GP with fixed hyperparameters, whose variance does not
    depend on the demonstrated trajectory), and the score is ``sum_i unc(s_i^2) - unc(s_i'^2)``
    (:meth:`teachable.gp.candidates.CandidateSet.uncertainty_reduction`) on the session's
    candidate set: O(K^2 (m + T)) per request, in blocks (no K x K matrix is held).
    """

    name = "integrated-variance"

    def choose(self, session, available) -> int:
        options = np.flatnonzero(available)
        scores = np.full(len(available), -np.inf)
        scores[options] = session.candidate_set.uncertainty_reduction(options)
        return int(np.argmax(scores))


#: The request strategies by name (``TeachingSession(strategy=name)``): the thesis'
#: ``max-uncertainty``, the ``random`` baseline and ``integrated-variance``.
REQUEST_STRATEGIES: dict[str, type[RequestStrategy]] = {
    MaxUncertainty.name: MaxUncertainty,
    RandomRequest.name: RandomRequest,
    IntegratedVarianceReduction.name: IntegratedVarianceReduction,
}


def make_request_strategy(name: str) -> RequestStrategy:
    """The request strategy called ``name`` (one of :data:`REQUEST_STRATEGIES`)."""
    if name not in REQUEST_STRATEGIES:
        raise ValueError(f"Expected request strategy in {sorted(REQUEST_STRATEGIES)}, got "
                         f"{name!r}")
    return REQUEST_STRATEGIES[name]()


def active_request(session: TeachingSession, teacher: Teacher, *,
                   max_iterations: int = 50) -> list[IterationRecord]:
    """Efficient training with active request (thesis Alg. 2), driving ``session``.

    Each iteration records the state, stops if the session is certain (or no candidate is
    left, or ``max_iterations`` states were recorded), otherwise asks ``teacher`` to
    demonstrate the candidate the session's strategy picks.

    Parameters
    ----------
    session : TeachingSession
        With candidates; its skill usually holds a few demonstrations already.
    teacher : Teacher
    max_iterations : int
        Most states recorded (the last one always stops).

    Returns
    -------
    records : list of IterationRecord
        The states recorded by this call.
    """
    return session.iterate(lambda s: s.request_demonstration(teacher), max_iterations)
