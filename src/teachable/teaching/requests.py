"""Algorithm 2 of the thesis (§3.2.2): the robot asks for the demonstration it needs most.

Request strategies choose the next context among candidates:

* :class:`MaxUncertainty` — the thesis: the candidate with the highest ``unc``;
* :class:`RandomRequest` — the baseline of Fig. 4.2: uniformly among those not demonstrated yet;
* :class:`IntegratedVarianceReduction` — beyond the thesis (its §5, "Optimizing Active
  Request"): the candidate whose demonstration would most reduce the *total* uncertainty over
  all candidates. For a GP the effect is known before the demonstration is given: after a point
  at candidate j every candidate's weight variance becomes
  ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)``.

Stopping (§3.2.2): when the *mean* uncertainty over the candidates is below ``unc_max`` (the
thesis), or when *every* candidate is (Fig. 4.1's reading, ``stopping="all"``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, Protocol

import numpy as np

from .._validation import check_contexts, check_int, check_positive, check_random_state
from ..gp.candidates import CandidateSet
from ..skill import Skill
from .protocols import Teacher
from .records import IterationRecord

__all__ = ["RequestStrategy", "MaxUncertainty", "RandomRequest", "IntegratedVarianceReduction",
           "STRATEGIES", "make_strategy", "is_certain", "active_request", "Stopping"]

Stopping = Literal["mean", "all"]


class RequestStrategy(Protocol):
    """Chooses the next candidate to request a demonstration for."""

    name: str

    def choose(self, skill: Skill, candidates: np.ndarray, uncertainties: np.ndarray,
               available: np.ndarray, rng: np.random.Generator) -> int:
        """Index into ``candidates`` of the next request.

        Parameters
        ----------
        candidates : ndarray, shape (K, n_context_dims)
        uncertainties : ndarray, shape (K,)
            Current ``unc`` of each candidate.
        available : ndarray of bool, shape (K,)
            Candidates not demonstrated yet (at least one is True).
        """
        ...


class MaxUncertainty:
    """The thesis' rule: request where the uncertainty is highest (``maxVar`` of Alg. 2)."""

    name = "max-uncertainty"

    def choose(self, skill, candidates, uncertainties, available, rng) -> int:
        scores = np.where(available, uncertainties, -np.inf)
        return int(np.argmax(scores))


class RandomRequest:
    """Baseline: a context not demonstrated yet, uniformly at random (thesis Fig. 4.2)."""

    name = "random"

    def choose(self, skill, candidates, uncertainties, available, rng) -> int:
        return int(rng.choice(np.flatnonzero(available)))


class IntegratedVarianceReduction:
    """Request where a demonstration would reduce the total uncertainty over the candidates most.

    For each available candidate j, ``s_i'^2`` of every candidate i after a demonstration at j is
    computed in closed form (exact for a GP with fixed hyperparameters, whose variance does not
    depend on the demonstrated trajectory), and the score is ``sum_i unc(s_i^2) - unc(s_i'^2)``
    (:meth:`teachable.gp.candidates.CandidateSet.uncertainty_reduction`).

    The strategy holds a :class:`~teachable.gp.candidates.CandidateSet` of the skill and the
    candidates it last saw, so in a loop each request after a new
    demonstration costs O(K m) to bring the solves up to date plus O(K^2 (m + T)) for the
    scores, in blocks (no K x K matrix is held); a new skill or new candidates build a new set,
    O(K m^2).
    """

    name = "integrated-variance"

    def __init__(self) -> None:
        self._candidate_set: CandidateSet | None = None

    def choose(self, skill, candidates, uncertainties, available, rng) -> int:
        held = self._candidate_set
        if (held is None or held.gp is not skill.gp or held.candidates.shape != candidates.shape
                or not np.array_equal(held.candidates, candidates)):
            held = self._candidate_set = skill.candidate_set(candidates)
        candidate_set = held
        options = np.flatnonzero(available)
        scores = np.full(len(candidates), -np.inf)
        scores[options] = candidate_set.uncertainty_reduction(options)
        return int(np.argmax(scores))


STRATEGIES: dict[str, type] = {
    MaxUncertainty.name: MaxUncertainty,
    RandomRequest.name: RandomRequest,
    IntegratedVarianceReduction.name: IntegratedVarianceReduction,
}


def make_strategy(name: str) -> RequestStrategy:
    """The strategy called ``name`` (one of :data:`STRATEGIES`)."""
    if name not in STRATEGIES:
        raise ValueError(f"Expected strategy in {sorted(STRATEGIES)}, got {name!r}")
    return STRATEGIES[name]()


def is_certain(uncertainties: np.ndarray, unc_max: float, stopping: Stopping) -> bool:
    """The stopping rule: mean (thesis §3.2.2) or every (Fig. 4.1) ``unc`` below ``unc_max``."""
    if stopping == "mean":
        return bool(np.mean(uncertainties) < unc_max)
    if stopping == "all":
        return bool(np.all(uncertainties < unc_max))
    raise ValueError(f"Expected stopping 'mean' or 'all', got {stopping!r}")


def loop_inputs(skill: Skill, candidates, unc_max: float, max_iterations: int,
                random_state, initial_demonstrations: int | None):
    """The checked inputs every teaching loop starts from: candidates (K, n_context_dims),
    unc_max, max_iterations, a Generator, and the human demonstrations counted so far."""
    humans = skill.n_demonstrations if initial_demonstrations is None else initial_demonstrations
    return (check_contexts(candidates, skill.n_context_dims, "candidates"),
            check_positive(unc_max, "unc_max"),
            check_int(max_iterations, "max_iterations", 1),
            check_random_state(random_state), humans)


def active_request(skill: Skill, teacher: Teacher, candidates, strategy: RequestStrategy,
                   unc_max: float, *, stopping: Stopping = "all", max_iterations: int = 50,
                   random_state: int | np.random.Generator | None = None,
                   evaluate: Callable[[Skill], dict] | None = None,
                   initial_demonstrations: int | None = None,
                   on_demonstration: Callable[[np.ndarray, np.ndarray], None] | None = None,
                   ) -> list[IterationRecord]:
    """Efficient training with active request (thesis Alg. 2).

    Each iteration scores every candidate, stops if certain, otherwise asks ``teacher`` for a
    demonstration at the candidate ``strategy`` picks and adds it.

    Parameters
    ----------
    skill : Skill
        Already initialised with a few demonstrations (modified in place).
    teacher : Teacher
    candidates : array-like, shape (K, n_context_dims)
        The set C of contexts the skill must master.
    strategy : RequestStrategy
    unc_max : float
    stopping : {"all", "mean"}
    max_iterations : int
        Most iterations recorded (the last one always stops).
    evaluate : callable, optional
        ``evaluate(skill) -> dict`` of metrics stored with each iteration.
    initial_demonstrations : int, optional
        Human demonstrations already in the skill (default: ``skill.n_demonstrations``).
    on_demonstration : callable, optional
        ``f(context, trajectory)`` for each demonstration received.

    Returns
    -------
    records : list of IterationRecord
    """
    candidates, unc_max, max_iterations, rng, humans = loop_inputs(
        skill, candidates, unc_max, max_iterations, random_state, initial_demonstrations)
    demonstrated = np.zeros(len(candidates), dtype=bool)
    records = []
    scores = skill.candidate_set(candidates)   # V = L^-1 K(C, X*) kept: O(K m) per new item
    for iteration in range(1, max_iterations + 1):
        uncertainties = scores.uncertainty()
        record = IterationRecord(iteration, uncertainties, humans,
                                 metrics=evaluate(skill) if evaluate else {})
        records.append(record)
        available = ~demonstrated
        if (is_certain(uncertainties, unc_max, stopping) or not available.any()
                or iteration == max_iterations):
            break
        j = strategy.choose(skill, candidates, uncertainties, available, rng)
        trajectory = teacher.demonstrate(candidates[j])
        skill.add_demonstration(candidates[j], trajectory, candidates=scores)
        if on_demonstration is not None:
            on_demonstration(candidates[j], trajectory)
        demonstrated[j] = True
        humans += 1
        record.action, record.chosen = "request", j
    return records
