"""Algorithm 4 of the thesis (§3.4): human refinement of an executed trajectory.

The skill executes its prediction for a context; the teacher corrects the execution; the
corrected trajectory replaces that context's data (or is added if the context has none); repeat
until the teacher accepts. An uncertain prediction (``unc >= unc_max``) and every execution being
refined run slowly (§4.2.1): the session's gate decides. :func:`refine` is the loop, a thin
driver over :meth:`TeachingSession.execute_prediction` and :meth:`TeachingSession.correct`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .._validation import check_context, check_int
from .protocols import Execution, Teacher

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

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
    """

    uncertainty: float
    execution: Execution
    corrected: bool
    replaced: int | None = None


def refine(session: TeachingSession, teacher: Teacher, context, *,
           max_refinements: int = 10) -> list[RefinementStep]:
    """The refinement loop (thesis Alg. 4) for one context, driving ``session``.

    Parameters
    ----------
    session : TeachingSession
        With a world; its skill is modified in place.
    teacher : Teacher
        ``teacher.correct(context, executed)`` returns the corrected trajectory, or None.
    context : array-like, shape (n_context_dims,)
    max_refinements : int
        Most corrections accepted before the loop stops anyway.

    Returns
    -------
    steps : list of RefinementStep
        One per execution; the last is the accepted one unless ``max_refinements`` ran out.
    """
    context = check_context(context, session.skill.n_context_dims)
    max_refinements = check_int(max_refinements, "max_refinements", 0)
    steps: list[RefinementStep] = []
    for attempt in range(max_refinements + 1):
        # §4.2.1: an execution being refined runs slowly; the gate decides the rest
        gated = session.execute_prediction(context, slow=attempt > 0)
        executed = gated.execution.trajectory
        corrected = teacher.correct(context, executed) if attempt < max_refinements else None
        step = RefinementStep(gated.uncertainty, gated.execution, corrected is not None)
        steps.append(step)
        if corrected is None:
            break
        step.replaced = session.correct(context, corrected).replaced
    return steps
