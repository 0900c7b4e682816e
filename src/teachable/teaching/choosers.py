"""The one seam of the teaching loops: a rule that picks one candidate of a session.

Request strategies (Alg. 2, which context a human is asked for) and exploration rules (Alg. 3,
which certain prediction the robot executes on its own) are both *choosers*: given what a
:class:`~teachable.teaching.session.TeachingSession` knows, they return the index of one
available candidate, or None when they have nothing to propose.

A chooser implements one method, :meth:`CandidateChooser.choose`, and reads the session only
through the small read-only view :class:`SessionView` (the session itself satisfies it), so a
new rule needs neither the loops nor the world.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from ..gp.candidates import CandidateSet
from ..skill import Skill

if TYPE_CHECKING:  # pragma: no cover
    from .gate import Gate

__all__ = ["CandidateChooser", "SessionView"]


class SessionView(Protocol):
    """What a chooser may read of a session (all read-only)."""

    @property
    def skill(self) -> Skill:
        """The skill being taught."""
        ...

    @property
    def candidates(self) -> np.ndarray:
        """The candidate contexts C, shape (K, n_context_dims)."""
        ...

    @property
    def candidate_set(self) -> CandidateSet:
        """The session's :class:`~teachable.gp.candidates.CandidateSet` of the candidates,
        in step with the skill (closed-form hypothetical variances, means)."""
        ...

    @property
    def uncertainties(self) -> np.ndarray:
        """``unc`` of every candidate now, shape (K,)."""
        ...

    @property
    def unc_max(self) -> float:
        """The uncertainty trigger (:attr:`gate`'s)."""
        ...

    @property
    def gate(self) -> Gate:
        """The session's gate: what is certain (ask it, never compare with ``unc_max``)."""
        ...

    @property
    def certain(self) -> np.ndarray:
        """The candidates the gate finds certain now, shape (K,) of bool."""
        ...

    @property
    def rng(self) -> np.random.Generator:
        """The session's random stream (for randomised choosers)."""
        ...


class CandidateChooser(ABC):
    """Picks one available candidate of a session, or None.

    Subclasses set :attr:`name` (their key in a registry) and implement :meth:`choose`.
    """

    #: The chooser's name in its registry (unique across request strategies and exploration
    #: rules).
    name: ClassVar[str]

    @abstractmethod
    def choose(self, session: SessionView, available: np.ndarray) -> int | None:
        """The index of the candidate to act on next.

        Parameters
        ----------
        session : SessionView
            The state to decide from (not modified).
        available : ndarray of bool, shape (K,)
            Candidates that may be chosen (not demonstrated or explored yet); at least one is
            True.

        Returns
        -------
        int or None
            An index ``j`` with ``available[j]``, or None when the rule proposes nothing (e.g.
            no available candidate is certain enough to explore).
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
