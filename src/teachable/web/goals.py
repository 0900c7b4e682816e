"""The page's goal set: the server's goals until the first edit, the store's from then on.

The first time a goal is added or removed, the whole set moves into the store
(:meth:`SkillStore.add_goals`), so that a restart, another server on the same store and the
downloaded file all have the edited set. Another server may edit the set between two requests:
every request reads it again, and an edit that collides with another server's answers 409
naming what this request sent.
"""

from __future__ import annotations

import numpy as np

from ..store import SkillStore, StoreError
from .errors import Conflict
from .limits import MAX_GOALS

__all__ = ["PageGoals", "check_goals"]


def check_goals(goals, name: str = "goals", max_goals: int = MAX_GOALS) -> np.ndarray:
    """A float64 copy of ``goals`` after checking it is a real (K, 2) array, K <= max_goals.

    Raises
    ------
    ValueError
        For strings, booleans, complex numbers, non-finite values, another shape or too many
        goals, naming ``name``.
    """
    array = np.asarray(goals)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"Expected {name} to be real numbers, got an array of dtype "
                         f"{array.dtype} ({_kind(array.dtype.kind)})")
    array = array.astype(float)
    if array.ndim != 2 or array.shape[1] != 2 or not np.all(np.isfinite(array)):
        raise ValueError(f"Expected {name} with shape (n_goals, 2) and finite values, got "
                         f"shape {array.shape}")
    if len(array) > max_goals:
        raise ValueError(f"Expected {name} with at most {max_goals} goals, got {len(array)}")
    return array


def _kind(kind: str) -> str:
    return {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes",
            "O": "mixed objects"}.get(kind, "not real numbers")


class PageGoals:
    """The goals a page shows, over one store.

    Parameters
    ----------
    store : SkillStore
    initial : ndarray, shape (K, 2)
        The goals while the store's goal set was never written.
    max_goals : int
        Most goals the set may hold.

    Attributes
    ----------
    contexts : ndarray, shape (K, 2)
        The current goals, in order (a goal's index is its position).
    """

    def __init__(self, store: SkillStore, initial: np.ndarray,
                 max_goals: int = MAX_GOALS) -> None:
        self.store = store
        self.max_goals = max_goals
        self._initial = check_goals(initial, max_goals=max_goals)
        self.contexts = self._initial
        self._ids: list[int] | None = None   # ids in the store, once the goals live there
        self.sync()

    def __len__(self) -> int:
        return len(self.contexts)

    @property
    def revision(self) -> tuple[int, ...] | None:
        """The ids of the goals in the store (None while the set was never written): changes
        with every edit of the store's goal set."""
        return None if self._ids is None else tuple(self._ids)

    def sync(self) -> None:
        """Read the goal set again (another process may have edited it).

        Raises
        ------
        StoreError
            If the store's goal set is not one a page can show (a goal of another size, more
            than :attr:`max_goals` goals).
        """
        stored = self.store.goals()
        if not stored and not self.store.goals_written:   # asked only for an empty set
            self.contexts, self._ids = self._initial, None
            return
        if len(stored) > self.max_goals:
            raise StoreError(f"{self.store.path.name}: expected a goal set of at most "
                             f"{self.max_goals} goals, the store holds {len(stored)}")
        for goal in stored:
            if goal.context.shape != (2,):
                raise StoreError(f"{self.store.path.name}: expected 2-D goals (the page teaches "
                                 f"a 2-D drawing skill), got goal {goal.id} with "
                                 f"{goal.context.size} coordinates")
        self.contexts = np.array([g.context for g in stored], dtype=float).reshape(-1, 2)
        self._ids = [g.id for g in stored]

    def index_of(self, context: np.ndarray, radius: float) -> int | None:
        """The index of the goal nearest ``context`` if it lies within ``radius``, else None."""
        if len(self.contexts) == 0:
            return None
        distance = np.linalg.norm(self.contexts - context[None], axis=1)
        best = int(np.argmin(distance))
        return best if distance[best] <= radius else None

    def add(self, goal: np.ndarray) -> None:
        """Add ``goal`` (shape (2,)) at the end of the set.

        Raises
        ------
        Conflict
            If the set is full or holds the goal already (perhaps added by another server).
        """
        for attempt in range(2):
            self._check_addable(goal)
            try:
                if self._ids is None:   # the first edit: the whole set moves into the store
                    self.store.add_goals(np.vstack([self.contexts, goal[None]]))
                else:
                    self.store.add_goals(goal[None])
            except ValueError:
                # Another server edited the set since it was read: read it again and retry
                # once (the goal is named by its coordinates, so a retry cannot add another).
                self.sync()
                if attempt:
                    raise Conflict(f"context: goal {goal.tolist()} could not be added: the goal "
                                   f"set changed meanwhile (another server on this store?); "
                                   f"reload and retry") from None
                continue
            self.sync()
            return

    def _check_addable(self, goal: np.ndarray) -> None:
        if len(self.contexts) >= self.max_goals:
            raise Conflict(f"goals: expected at most {self.max_goals} goals, the page has "
                           f"{len(self.contexts)}: remove one first")
        if len(self.contexts) and np.min(np.linalg.norm(self.contexts - goal, axis=1)) < 1e-9:
            raise Conflict(f"context: goal {goal.tolist()} is already on the page")

    def remove(self, index: int) -> None:
        """Remove goal ``index`` (its items stay in the store).

        Raises
        ------
        Conflict
            If ``index`` is not a goal, or its goal was just removed by another server.
        """
        if not 0 <= index < len(self.contexts):
            raise Conflict(f"index: expected a goal index in [0, {len(self.contexts)}), "
                           f"got {index}")
        goal = self.contexts[index].tolist()
        try:
            if self._ids is None:   # the first edit: the rest of the set moves in
                remaining = np.delete(self.contexts, index, axis=0)
                if len(remaining):
                    self.store.add_goals(remaining)
                else:               # no goal left: store the one, then its removal
                    self.store.remove_goal(self.store.add_goals(self.contexts)[0])
            else:
                self.store.remove_goal(self._ids[index])
        except ValueError:
            # Not retried: after another server's edit, index may name another goal.
            self.sync()
            raise Conflict(f"index: goal {index} ({goal}) could not be removed: the goal set "
                           f"changed meanwhile (another server on this store?); reload and "
                           f"retry") from None
        self.sync()
