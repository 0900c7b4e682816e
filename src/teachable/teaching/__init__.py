"""Teaching a skill: the four behaviours of thesis chapter 3 behind one safety gate.

The session and its gate:

* :class:`TeachingSession` — the one owner of a teaching loop's state; its methods are the
  steps: :meth:`~TeachingSession.next_request` / :meth:`~TeachingSession.demonstrate` (Alg. 2),
  :meth:`~TeachingSession.next_exploration` / :meth:`~TeachingSession.explore` (Alg. 3),
  :meth:`~TeachingSession.execute_prediction` (Alg. 1), :meth:`~TeachingSession.correct`
  (Alg. 4), :meth:`~TeachingSession.undo`;
* :class:`Gate` — what is certain (the trigger ``unc_max``, trust in the skill's fit, the
  workspace :class:`Bounds`, the stopping rule) and the only road from a prediction to a world
  (:meth:`Gate.execute_prediction`, at :attr:`Gate.slow_speed` when uncertain);
  :meth:`Gate.judge` gives its :class:`Verdict` without executing; :class:`GatedExecution` is
  what it executed; :class:`UncertainExecutionError` and :class:`OutsideWorkspaceError` are its
  refusals.

The loops over a session: :func:`active_request` (Alg. 2), :func:`self_explore` (Alg. 3),
:func:`refine` (Alg. 4, one :class:`RefinementStep` per execution) and :class:`SafeExecutor`
(Alg. 1, a :class:`SafeExecutionResult` per context).

What plugs in:

* :class:`Teacher`, :class:`World` and :class:`Execution` — the protocols a teacher and a robot
  (or a simulation) implement; a teacher may answer with a :class:`TimedDemonstration` (the
  samples and their time stamps), whose duration the items keep;
* request strategies (:data:`REQUEST_STRATEGIES`, :class:`RequestStrategy`) and exploration
  rules (:data:`EXPLORATION_RULES`, :class:`ExplorationRule`) are :class:`CandidateChooser` s,
  ``choose(session, available) -> int | None`` over a :class:`SessionView`;
* learn rules (:data:`LEARN_RULES`, :func:`make_learn_rule`, :class:`LearnRule`): what the robot
  learns from its own execution; :class:`RefineWorst`: the robot asks for a correction of its
  worst self-explored sample;
* :class:`SessionObserver` (and :class:`Evaluate`) — the one way to watch a session, which
  records :class:`IterationRecord` s and adds :class:`SessionItem` s, into the skill or a store
  (:class:`StoreRecorder`).

Calibrating the gate: :class:`AcceptanceTest` (what a human would accept),
:func:`acceptance_threshold` (``unc_max`` calibrated to a test), :func:`averaging_threshold`
(``unc_max`` below which a prediction averages k demonstrations) and :func:`false_certainty`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:   # the names as type checkers and the API reference see them
    from .acceptance import (
        AcceptanceTest,
        acceptance_threshold,
        averaging_threshold,
        false_certainty,
    )
    from .choosers import CandidateChooser, SessionView
    from .exploration import EXPLORATION_RULES, ExplorationRule, RefineWorst, self_explore
    from .gate import Gate, GatedExecution, UncertainExecutionError, Verdict
    from .learn_rules import LEARN_RULES, LearnRule, make_learn_rule
    from .observers import Evaluate, SessionObserver
    from .protocols import Execution, Teacher, TimedDemonstration, World
    from .recorders import StoreRecorder
    from .records import IterationRecord, SessionItem
    from .refinement import RefinementStep, refine
    from .requests import REQUEST_STRATEGIES, RequestStrategy, active_request
    from .safe_execution import SafeExecutionResult, SafeExecutor
    from .session import TeachingSession
    from .workspace import Bounds, OutsideWorkspaceError

__all__ = [
    "TeachingSession", "Gate", "Verdict", "GatedExecution", "UncertainExecutionError",
    "Bounds", "OutsideWorkspaceError",
    "active_request", "self_explore", "refine", "RefinementStep",
    "SafeExecutor", "SafeExecutionResult",
    "Teacher", "World", "Execution", "TimedDemonstration",
    "CandidateChooser", "SessionView", "RequestStrategy", "REQUEST_STRATEGIES",
    "ExplorationRule", "EXPLORATION_RULES",
    "LearnRule", "LEARN_RULES", "make_learn_rule", "RefineWorst",
    "SessionObserver", "Evaluate", "IterationRecord", "SessionItem", "StoreRecorder",
    "AcceptanceTest", "acceptance_threshold", "averaging_threshold", "false_certainty",
]

#: Where each name lives (imported when first used: the protocols, the workspace and the gate's
#: types need no skill, and so no scikit-learn).
_LAZY = {"AcceptanceTest": "acceptance", "acceptance_threshold": "acceptance",
         "averaging_threshold": "acceptance", "false_certainty": "acceptance",
         "CandidateChooser": "choosers", "SessionView": "choosers",
         "EXPLORATION_RULES": "exploration", "ExplorationRule": "exploration",
         "RefineWorst": "exploration", "self_explore": "exploration", "Gate": "gate",
         "GatedExecution": "gate", "UncertainExecutionError": "gate", "Verdict": "gate",
         "LEARN_RULES": "learn_rules", "LearnRule": "learn_rules",
         "make_learn_rule": "learn_rules", "Evaluate": "observers",
         "SessionObserver": "observers", "Execution": "protocols", "Teacher": "protocols",
         "TimedDemonstration": "protocols", "World": "protocols", "StoreRecorder": "recorders",
         "IterationRecord": "records", "SessionItem": "records", "RefinementStep": "refinement",
         "refine": "refinement", "REQUEST_STRATEGIES": "requests", "RequestStrategy": "requests",
         "active_request": "requests", "SafeExecutionResult": "safe_execution",
         "SafeExecutor": "safe_execution", "TeachingSession": "session", "Bounds": "workspace",
         "OutsideWorkspaceError": "workspace"}

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
