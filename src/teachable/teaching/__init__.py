"""The four behaviours of thesis chapter 3, as steps of one teaching session.

* :class:`TeachingSession` — the one owner of a teaching loop's state; its methods are the
  steps: :meth:`~TeachingSession.next_request` / :meth:`~TeachingSession.demonstrate` (Alg. 2),
  :meth:`~TeachingSession.next_exploration` / :meth:`~TeachingSession.explore` (Alg. 3),
  :meth:`~TeachingSession.execute_prediction` (Alg. 1, through the safety gate),
  :meth:`~TeachingSession.correct` (Alg. 4), :meth:`~TeachingSession.undo`;
* the loops over it: :func:`active_request` (Alg. 2), :func:`self_explore` (Alg. 3),
  :func:`refine` (Alg. 4), :class:`SafeExecutor` (Alg. 1);
* the seam: request strategies (:data:`REQUEST_STRATEGIES`) and exploration rules
  (:data:`EXPLORATION_RULES`) are :class:`CandidateChooser` s with one method,
  ``choose(session, available) -> int | None``;
* :class:`SessionObserver` — the one way to watch a session (metrics, executions, items);
* :func:`execute_prediction` — the gate, the only code that sends a prediction to a world;
* learn rules (:data:`LEARN_RULES`, ``noise_scale(session, gated) -> float | None``) and
  :class:`RefineWorst` — self-exploration that keeps quality; :class:`AcceptanceTest` — the
  user's fixed acceptance test that counts false certainties.
"""

from .acceptance import (
    AcceptanceTest,
    acceptance_threshold,
    averaging_threshold,
    false_certainty,
)
from .choosers import CandidateChooser, SessionView
from .exploration import (
    EXPLORATION_RULES,
    ExplorationRule,
    LargestCertainGain,
    MostUncertainBelowTrigger,
    RefineWorst,
    choose_exploration,
    make_exploration_rule,
    self_explore,
)
from .learn_rules import (
    LEARN_RULES,
    AllOf,
    EvidenceNoise,
    ExploredNoise,
    LearnAlways,
    LearnClean,
    LearnRule,
    ShapeFilter,
    make_learn_rule,
    shape_cost,
)
from .observers import Evaluate, SessionObserver
from .protocols import Execution, Teacher, World
from .recorders import Recorder, SkillRecorder, StoreRecorder
from .records import IterationRecord, SessionItem
from .refinement import RefinementStep, refine
from .requests import (
    REQUEST_STRATEGIES,
    IntegratedVarianceReduction,
    MaxUncertainty,
    RandomRequest,
    RequestStrategy,
    active_request,
    is_certain,
    make_request_strategy,
)
from .safe_execution import SafeExecutionResult, SafeExecutor
from .safety import (
    GatedExecution,
    UncertainExecutionError,
    execute_if_certain,
    execute_prediction,
    gate_certain,
)
from .session import TeachingSession

__all__ = [
    "TeachingSession", "SessionView", "CandidateChooser",
    "SessionObserver", "Evaluate", "Recorder", "SkillRecorder", "StoreRecorder",
    "Teacher", "World", "Execution", "IterationRecord", "SessionItem",
    "GatedExecution", "UncertainExecutionError", "execute_prediction", "execute_if_certain",
    "gate_certain", "SafeExecutor", "SafeExecutionResult",
    "RequestStrategy", "MaxUncertainty", "RandomRequest", "IntegratedVarianceReduction",
    "REQUEST_STRATEGIES", "make_request_strategy",
    "is_certain", "active_request",
    "ExplorationRule", "MostUncertainBelowTrigger", "LargestCertainGain", "EXPLORATION_RULES",
    "make_exploration_rule", "choose_exploration", "self_explore", "RefineWorst",
    "LearnRule", "LearnAlways", "LearnClean", "ExploredNoise", "EvidenceNoise", "ShapeFilter",
    "AllOf", "LEARN_RULES", "make_learn_rule", "shape_cost",
    "AcceptanceTest", "false_certainty",
    "acceptance_threshold",
    "averaging_threshold",
    "RefinementStep", "refine",
]
