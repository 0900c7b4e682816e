"""The candidate contexts of a teaching session and which of them were acted on.

:class:`CandidatePool` is the collaborator of
:class:`~teachable.teaching.session.TeachingSession` that owns the set C (read-only), the
:class:`~teachable.gp.candidates.CandidateSet` whose solves follow the skill (O(K m) per new
item instead of O(K m^2)) and the visited flags.
"""

from __future__ import annotations

import numpy as np

from .._validation import check_contexts
from ..gp.candidates import CandidateSet

__all__ = ["CandidatePool"]


class CandidatePool:
    """Fixed candidate contexts of a skill, their live scores and their visited flags.

    Parameters
    ----------
    skill : Skill
        The skill whose candidate set follows its GP.
    candidates : array-like, shape (K, n_context_dims), optional
        None: a session without candidates (every candidate step then raises a ValueError).
    visited : array-like of bool, shape (K,), optional
        Candidates that already have data (default: none).
    """

    def __init__(self, skill, candidates=None, visited=None) -> None:
        if candidates is None:
            self._contexts, self._set = None, None
            self._visited = np.zeros(0, dtype=bool)
            return
        self._contexts = check_contexts(candidates, skill.n_context_dims, "candidates")
        self._contexts.flags.writeable = False
        self._set = skill.candidate_set(self._contexts)
        K = len(self._contexts)
        self._visited = np.zeros(K, dtype=bool)
        if visited is not None:
            self.visited = visited

    def __len__(self) -> int:
        return 0 if self._contexts is None else len(self._contexts)

    def need(self, what: str) -> None:
        """Refuse ``what`` (a ValueError naming it) when there are no candidates."""
        if self._contexts is None:
            raise ValueError(f"this session has no candidates ({what} needs them): pass "
                             "candidates=")

    @property
    def contexts(self) -> np.ndarray:
        """The candidate contexts, shape (K, n_context_dims) (read-only)."""
        self.need("candidates")
        return self._contexts

    @property
    def candidate_set(self) -> CandidateSet:
        """The candidate set of :attr:`contexts`, in step with the skill."""
        self.need("candidate_set")
        return self._set

    @property
    def visited(self) -> np.ndarray:
        """Candidates demonstrated or explored, shape (K,) (a copy)."""
        return self._visited.copy()

    @visited.setter
    def visited(self, visited) -> None:
        visited = np.array(visited, dtype=bool)
        if visited.shape != self._visited.shape:
            raise ValueError(f"Expected visited with shape {self._visited.shape}, got "
                             f"{visited.shape}")
        self._visited = visited

    @property
    def available(self) -> np.ndarray:
        """Candidates not visited yet, shape (K,)."""
        return ~self._visited

    def mark(self, index: int, visited: bool = True) -> None:
        """Set candidate ``index``'s visited flag."""
        self._visited[index] = visited

    def index(self, candidate) -> int:
        """``candidate`` checked as an index in [0, K)."""
        self.need("this step")
        K = len(self._contexts)
        if isinstance(candidate, bool) or not isinstance(candidate, (int, np.integer)) \
                or not 0 <= candidate < K:
            raise ValueError(f"Expected candidate to be an index in [0, {K}), got {candidate!r}")
        return int(candidate)

    def index_of(self, context: np.ndarray) -> int | None:
        """The candidate equal to ``context``, or None (also without candidates)."""
        return None if self._set is None else self._set.index_of(context)

    def set_or_none(self) -> CandidateSet | None:
        """The candidate set, or None without candidates (for a recorder's fast path)."""
        return self._set
