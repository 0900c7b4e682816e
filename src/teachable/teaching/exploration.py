"""Algorithm 3 of the thesis (§3.3): self-exploration.

Each iteration executes the mean prediction of the candidate with the *highest uncertainty still
below the trigger*, observes where the execution really ended, and adds (reached context,
executed trajectory) as training data. A human demonstration is requested only when no candidate
is below the trigger (§4.1.2, §4.1.3).

Two seams go beyond the thesis (its §5, "Improving Self-Exploration"):

* the *exploration rule* that picks the candidate among those below the trigger:
  :class:`MostUncertainBelowTrigger` (the thesis) or :class:`LargestCertainGain`, which picks the
  one whose execution would make the most still-uncertain candidates certain — known before the
  execution from the closed-form hypothetical variance (assuming it ends at the candidate);
* a ``learn`` filter that decides from an execution's report whether the robot may learn from it
  (e.g. not from one that touched an obstacle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..skill import Skill
from .protocols import Execution, Teacher, World
from .records import IterationRecord
from .requests import MaxUncertainty, RequestStrategy, Stopping, is_certain, loop_inputs
from .safety import execute_if_certain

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


class ExplorationRule(Protocol):
    """Picks the candidate to execute among those below the trigger (None: there is none)."""

    name: str

    def choose(self, skill: Skill, scores, uncertainties: np.ndarray, available: np.ndarray,
               unc_max: float) -> int | None:
        """Index into the candidates; ``scores`` is the skill's candidate set for them."""
        ...


class MostUncertainBelowTrigger:
    """The thesis' rule (Alg. 3): the most uncertain candidate still below the trigger."""

    name = "max-uncertainty"

    def choose(self, skill, scores, uncertainties, available, unc_max) -> int | None:
        return choose_exploration(uncertainties, available, unc_max)


class LargestCertainGain:
    """Beyond the thesis: among the candidates below the trigger, the one whose sample would
    bring the most still-uncertain candidates below ``unc_max`` (ties: the more uncertain).

    The effect of a sample at candidate j is known in closed form before the execution,
    ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)`` (it assumes the execution ends at the
    candidate; it ends near it). O(K m) per candidate scored.
    """

    name = "certain-area"

    def choose(self, skill, scores, uncertainties, available, unc_max) -> int | None:
        below = np.flatnonzero(available & (uncertainties < unc_max))
        if below.size == 0:
            return None
        uncertain = ~(uncertainties < unc_max)
        gains = [int(np.count_nonzero(uncertain & (skill.uncertainty_from_weight_variance(
            scores.hypothetical_variance(j)) < unc_max))) for j in below]
        order = np.lexsort((-uncertainties[below], -np.asarray(gains)))
        return int(below[order[0]])


EXPLORATION_RULES: dict[str, type] = {MostUncertainBelowTrigger.name: MostUncertainBelowTrigger,
                                      LargestCertainGain.name: LargestCertainGain}


def make_exploration_rule(name: str) -> ExplorationRule:
    """The exploration rule called ``name`` (one of :data:`EXPLORATION_RULES`)."""
    if name not in EXPLORATION_RULES:
        raise ValueError(f"Expected exploration rule in {sorted(EXPLORATION_RULES)}, got {name!r}")
    return EXPLORATION_RULES[name]()


def self_explore(skill: Skill, world: World, teacher: Teacher, candidates, unc_max: float, *,
                 stopping: Stopping = "all", max_iterations: int = 50,
                 request_strategy: RequestStrategy | None = None,
                 random_state: int | np.random.Generator | None = None,
                 evaluate: Callable[[Skill], dict] | None = None,
                 initial_demonstrations: int | None = None,
                 on_item: Callable[[str, np.ndarray, np.ndarray], None] | None = None,
                 on_execution: Callable[[int, Execution], None] | None = None,
                 rule: ExplorationRule | None = None,
                 learn: Callable[[Execution], bool] | None = None,
                 ) -> list[IterationRecord]:
    """Self-exploration of candidate contexts (thesis Alg. 3), with human requests as fallback.

    Parameters
    ----------
    skill : Skill
        Initialised with a few demonstrations (modified in place).
    world : World
        Executes trajectories; ``Execution.reached`` becomes the new training context.
    teacher : Teacher
        Asked for a demonstration only when no candidate is below the trigger.
    candidates : array-like, shape (K, n_context_dims)
    unc_max : float
        The trigger: only predictions with ``unc < unc_max`` are executed.
    stopping : {"all", "mean"}
    max_iterations : int
    request_strategy : RequestStrategy, optional
        Which candidate the human is asked for (default: :class:`MaxUncertainty`).
    evaluate : callable, optional
        ``evaluate(skill) -> dict`` of metrics stored with each iteration.
    on_item : callable, optional
        ``f(source, context, trajectory)`` for each item added, source "human" or "exploration".
    on_execution : callable, optional
        ``f(candidate_index, execution)`` for each execution (called before it is learned).
    rule : ExplorationRule, optional
        Which candidate below the trigger to execute (default: the thesis'
        :class:`MostUncertainBelowTrigger`).
    learn : callable, optional
        ``learn(execution) -> bool``: whether to add the execution as training data (default:
        always). The candidate counts as used either way.

    Returns
    -------
    records : list of IterationRecord
    """
    candidates, unc_max, max_iterations, rng, humans = loop_inputs(
        skill, candidates, unc_max, max_iterations, random_state, initial_demonstrations)
    strategy = request_strategy or MaxUncertainty()
    rule = rule or MostUncertainBelowTrigger()
    explorations = 0
    used = np.zeros(len(candidates), dtype=bool)
    records = []
    scores = skill.candidate_set(candidates)   # V = L^-1 K(C, X*) kept: O(K m) per new item
    for iteration in range(1, max_iterations + 1):
        uncertainties = scores.uncertainty()
        record = IterationRecord(iteration, uncertainties, humans, explorations,
                                 metrics=evaluate(skill) if evaluate else {})
        records.append(record)
        available = ~used
        if (is_certain(uncertainties, unc_max, stopping) or not available.any()
                or iteration == max_iterations):
            break
        j = rule.choose(skill, scores, uncertainties, available, unc_max)
        if j is not None:
            execution, _ = execute_if_certain(skill, world, candidates[j], unc_max)
            if on_execution is not None:
                on_execution(j, execution)
            if learn is None or learn(execution):
                skill.add_demonstration(execution.reached, execution.trajectory)
                if on_item is not None:
                    on_item("exploration", execution.reached, execution.trajectory)
                explorations += 1
            record.action = "explore"
        else:
            j = strategy.choose(skill, candidates, uncertainties, available, rng)
            trajectory = teacher.demonstrate(candidates[j])
            skill.add_demonstration(candidates[j], trajectory, candidates=scores)
            if on_item is not None:
                on_item("human", candidates[j], trajectory)
            humans += 1
            record.action = "request"
        used[j] = True
        record.chosen = j
    return records
