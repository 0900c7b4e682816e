"""Per-iteration records of the teaching loops (what the experiments aggregate)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["IterationRecord"]


@dataclass
class IterationRecord:
    """The state of a teaching loop at one iteration, and what it did next.

    Iteration 1 is the state after the initial demonstrations; each later iteration follows one
    more item (a human demonstration, a self-explored sample or a refinement).

    Attributes
    ----------
    iteration : int
    uncertainties : ndarray, shape (K,)
        ``unc`` of every candidate context at this iteration.
    human_demonstrations : int
        Human demonstrations used so far, initial ones included.
    explorations : int
        Self-explored samples added so far.
    action : str
        What the loop did after this state: "request", "explore", "refine" or "stop".
    chosen : int or None
        Index of the candidate acted on.
    metrics : dict
        Evaluation results (e.g. ``{"rmse": ...}``) from the loop's ``evaluate`` callback.
    """

    iteration: int
    uncertainties: np.ndarray
    human_demonstrations: int
    explorations: int = 0
    action: str = "stop"
    chosen: int | None = None
    metrics: dict[str, Any] = field(default_factory=dict)

    def n_uncertain(self, unc_max: float) -> int:
        """Candidates whose uncertainty is not below ``unc_max``."""
        return int(np.count_nonzero(~(self.uncertainties < unc_max)))
