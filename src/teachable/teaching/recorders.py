"""Where a session's items go: straight into its skill, or into a skill store.

A recorder writes one item and says which id it got; the session keeps the bookkeeping (which
candidate, counts, undo order). :class:`SkillRecorder` changes the skill directly;
:class:`StoreRecorder` records into a :class:`~teachable.store.SkillStore` (acknowledged on
disk), whose live skill the session then teaches, with each item's noise scale and the fits
made through the recorder.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..gp.candidates import CandidateSet
from ..skill import Skill

__all__ = ["Recorder", "SkillRecorder", "StoreRecorder"]


class Recorder(Protocol):
    """Writes a session's items; ids are whatever the recorder uses (index, item id)."""

    @property
    def skill(self) -> Skill:
        """The skill the items end up in."""
        ...

    def add(self, context: np.ndarray, trajectory: np.ndarray, source: str, times=None,
            candidates: CandidateSet | None = None, noise_scale: float = 1.0) -> int:
        """Add a new item; ``candidates`` holding ``context`` lets the skill reuse its solve;
        ``noise_scale`` multiplies the item's sigma_s^2 (self-explored items may count for
        less)."""
        ...

    def replace(self, index: int, trajectory: np.ndarray, context: np.ndarray,
                times=None, noise_scale: float | None = None) -> int:
        """Replace the skill's demonstration ``index`` (a correction, Alg. 4); ``noise_scale``
        sets the item's multiplier of sigma_s^2 (None: keep it)."""
        ...

    def undo(self) -> None:
        """Take back the latest item written through this recorder."""
        ...

    def fit_hyperparameters(self, **kwargs) -> None:
        """Fit the skill's hyperparameters (:meth:`Skill.fit_hyperparameters` with
        ``kwargs``) where the items are kept (a store records the fit)."""
        ...


class SkillRecorder:
    """Writes into the skill itself; ids are skill indices.

    Parameters
    ----------
    skill : Skill
    """

    def __init__(self, skill: Skill) -> None:
        self._skill = skill
        self._undo: list[tuple[int, object]] = []   # (index, replaced Demonstration or None)

    @property
    def skill(self) -> Skill:
        return self._skill

    def add(self, context, trajectory, source, times=None, candidates=None,
            noise_scale=1.0) -> int:
        index = self._skill.add_demonstration(context, trajectory, times, candidates=candidates,
                                              noise_scale=noise_scale)
        self._undo.append((index, None))
        return index

    def replace(self, index, trajectory, context, times=None, noise_scale=None) -> int:
        previous = self._skill.demonstrations[index]
        self._skill.replace_demonstration(index, trajectory, context=context, times=times,
                                          noise_scale=noise_scale)
        self._undo.append((index, previous))
        return index

    def undo(self) -> None:
        if not self._undo:
            raise ValueError("nothing to undo: this recorder wrote no item that is not undone")
        index, previous = self._undo.pop()
        if previous is None:
            self._skill.remove_demonstration(index)
        else:   # the replaced demonstration back, from its on-phase samples
            self._skill.replace_demonstration(index, previous.trajectory,
                                              context=previous.context,
                                              noise_scale=previous.noise_scale)

    def fit_hyperparameters(self, **kwargs) -> None:
        self._skill.fit_hyperparameters(**kwargs)


class StoreRecorder:
    """Records into a skill store; ids are the store's item ids.

    Parameters
    ----------
    store : SkillStore
        Open for writing; the session teaches ``store.skill``.
    """

    def __init__(self, store) -> None:
        self.store = store
        self._undo: list[int] = []

    @property
    def skill(self) -> Skill:
        return self.store.skill

    def add(self, context, trajectory, source, times=None, candidates=None,
            noise_scale=1.0) -> int:
        item_id = self.store.record_demonstration(context, trajectory, times, source=source,
                                                  noise_scale=noise_scale)
        self._undo.append(item_id)
        return item_id

    def replace(self, index, trajectory, context, times=None, noise_scale=None) -> int:
        replaces = self.store.item_ids[index]
        item_id = self.store.record_refinement(replaces, trajectory, context=context,
                                               times=times, noise_scale=noise_scale)
        self._undo.append(item_id)
        return item_id

    def fit_hyperparameters(self, **kwargs) -> None:
        """Fit and record the fit in the store (:meth:`SkillStore.fit_hyperparameters`)."""
        self.store.fit_hyperparameters(**kwargs)

    def undo(self) -> None:
        if not self._undo:
            raise ValueError("nothing to undo: this recorder wrote no item that is not undone")
        if self.store.undoable != self._undo[-1]:
            raise ValueError(f"cannot undo item {self._undo[-1]}: the store's latest item not "
                             f"undone is {self.store.undoable} (recorded elsewhere)")
        self.store.undo()
        self._undo.pop()

