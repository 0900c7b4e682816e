"""Algorithm 1 of the thesis (§3.2.1) as a loop: execute only when certain, otherwise ask first.

:class:`SafeExecutor` drives a :class:`~teachable.teaching.session.TeachingSession`: it
requests demonstrations for a context until the skill is certain there, then executes through
the session's gate (which refuses anything at or above ``unc_max``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .._validation import check_context, check_int
from .protocols import Execution, Teacher

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["SafeExecutor", "SafeExecutionResult"]


@dataclass(frozen=True)
class SafeExecutionResult:
    """Outcome of one safe execution.

    Attributes
    ----------
    execution : Execution
    uncertainty_before : float
        ``unc(c)`` before any request.
    uncertainty : float
        ``unc(c)`` of the executed prediction (< unc_max).
    demonstrations_requested : int
        Human demonstrations requested first (0 when the skill was already certain).
    """

    execution: Execution
    uncertainty_before: float
    uncertainty: float
    demonstrations_requested: int


class SafeExecutor:
    """Safe execution with active request (thesis Alg. 1), over a session.

    Parameters
    ----------
    session : TeachingSession
        With a world; its observers see each demonstration (``on_item``) and execution.
    teacher : Teacher
    max_requests : int
        Demonstrations requested for one context before giving up (Alg. 1 asks once; with a
        threshold below the noise floor one request may not be enough).
    """

    def __init__(self, session: TeachingSession, teacher: Teacher,
                 max_requests: int = 3) -> None:
        self.session = session
        self.teacher = teacher
        self.max_requests = check_int(max_requests, "max_requests", 1)

    def run(self, context) -> SafeExecutionResult:
        """Alg. 1: predict; if uncertain, request a demonstration for ``context`` and retrain;
        then execute the (now certain) mean prediction through the gate.

        Raises
        ------
        UncertainExecutionError
            If ``max_requests`` demonstrations did not make the skill certain at ``context``, or
            the skill's last fit is not trusted (:attr:`Skill.untrusted_fit_`: the gate runs
            nothing then; more demonstrations alone do not change that, a new fit does).
        """
        session = self.session
        skill = session.skill
        context = check_context(context, skill.n_context_dims)
        before = float(skill.uncertainty(context[None])[0])
        requested = 0
        uncertainty = before
        # more demonstrations lower unc; they cannot restore trust in a fit (the gate says why)
        while not session.gate.judge(uncertainty).below[0] and requested < self.max_requests:
            session.demonstrate(context, self.teacher.demonstrate(context))
            requested += 1
            uncertainty = float(skill.uncertainty(context[None])[0])
        gated = session.execute_prediction(context, require_certain=True)
        return SafeExecutionResult(gated.execution, before, gated.uncertainty, requested)


