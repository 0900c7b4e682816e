"""Algorithm 4 of the thesis (§3.4): human refinement of an executed trajectory.

The skill executes its prediction for a context; the teacher corrects the execution; the
corrected trajectory replaces that context's data (or is added if the context has none); repeat
until the teacher accepts. An uncertain prediction (``unc >= unc_max``) and every execution being
refined run slowly (§4.2.1), never at full speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import check_context, check_int, check_positive
from ..skill import Skill
from .protocols import Execution, Teacher, World

__all__ = ["RefinementStep", "refine"]


@dataclass
class RefinementStep:
    """One execution of the refinement loop.

    Attributes
    ----------
    uncertainty : float
        ``unc(c)`` of the executed prediction.
    execution : Execution
    corrected : bool
        Whether the teacher corrected it (False: accepted, the loop ends).
    replaced : int or None
        Index of the demonstration the correction replaced (None: it was added).
    metrics : dict
        ``evaluate(skill)`` before this execution.
    """

    uncertainty: float
    execution: Execution
    corrected: bool
    replaced: int | None = None
    metrics: dict[str, Any] = field(default_factory=dict)


def refine(skill: Skill, world: World, teacher: Teacher, context, *, unc_max: float,
           slow_speed: float = 0.25, max_refinements: int = 10,
           evaluate: Callable[[Skill], dict] | None = None,
           on_refinement: Callable[[np.ndarray, np.ndarray, int | None], None] | None = None,
           ) -> list[RefinementStep]:
    """The refinement loop (thesis Alg. 4) for one context.

    Parameters
    ----------
    skill : Skill
        Modified in place.
    world : World
    teacher : Teacher
        ``teacher.correct(context, executed)`` returns the corrected trajectory, or None.
    context : array-like, shape (n_context_dims,)
    unc_max : float
        Predictions at or above it run at ``slow_speed``.
    slow_speed : float
        Speed (fraction of full) of uncertain and to-be-refined executions.
    max_refinements : int
        Most corrections accepted before the loop stops anyway.
    on_refinement : callable, optional
        ``f(context, corrected, replaced_index_or_None)`` for each correction.

    Returns
    -------
    steps : list of RefinementStep
        One per execution; the last is the accepted one unless ``max_refinements`` ran out.
    """
    context = check_context(context, skill.n_context_dims)
    unc_max = check_positive(unc_max, "unc_max")
    slow_speed = check_positive(slow_speed, "slow_speed")
    max_refinements = check_int(max_refinements, "max_refinements", 0)
    steps: list[RefinementStep] = []
    for attempt in range(max_refinements + 1):
        metrics = evaluate(skill) if evaluate else {}
        prediction = skill.predict(context)
        certain = prediction.uncertainty < unc_max
        speed = 1.0 if certain and attempt == 0 else min(slow_speed, 1.0)
        execution = world.execute(prediction.mean, speed=speed)
        corrected = teacher.correct(context, execution.trajectory) \
            if attempt < max_refinements else None
        step = RefinementStep(prediction.uncertainty, execution, corrected is not None,
                              metrics=metrics)
        steps.append(step)
        if corrected is None:
            break
        index = skill.find_demonstration(context)
        if index is None:
            skill.add_demonstration(context, corrected)
        else:
            skill.replace_demonstration(index, corrected)
        step.replaced = index
        if on_refinement is not None:
            on_refinement(context, corrected, index)
    return steps
