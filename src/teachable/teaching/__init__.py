"""The four behaviours of thesis chapter 3 as composable pieces.

* :class:`SafeExecutor` / :func:`execute_if_certain` — Alg. 1, safe execution;
* :func:`active_request` with a :class:`RequestStrategy` — Alg. 2, active request;
* :func:`self_explore` — Alg. 3, self-exploration;
* :func:`refine` — Alg. 4, refinement.
"""

from .exploration import (
    EXPLORATION_RULES,
    ExplorationRule,
    LargestCertainGain,
    MostUncertainBelowTrigger,
    choose_exploration,
    make_exploration_rule,
    self_explore,
)
from .protocols import Execution, Teacher, World
from .records import IterationRecord
from .refinement import RefinementStep, refine
from .requests import (
    STRATEGIES,
    IntegratedVarianceReduction,
    MaxUncertainty,
    RandomRequest,
    RequestStrategy,
    active_request,
    is_certain,
    make_strategy,
)
from .safety import SafeExecutionResult, SafeExecutor, UncertainExecutionError, execute_if_certain

__all__ = [
    "Teacher", "World", "Execution", "IterationRecord",
    "SafeExecutor", "SafeExecutionResult", "UncertainExecutionError", "execute_if_certain",
    "RequestStrategy", "MaxUncertainty", "RandomRequest", "IntegratedVarianceReduction",
    "STRATEGIES", "make_strategy", "is_certain", "active_request",
    "choose_exploration", "self_explore", "ExplorationRule", "MostUncertainBelowTrigger",
    "LargestCertainGain", "EXPLORATION_RULES", "make_exploration_rule",
    "RefinementStep", "refine",
]
