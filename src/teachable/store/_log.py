"""The event log's state machine: what replaying records, undos and fits does to a skill.

A record adds a demonstration with its noise scale (or, with ``replaces``, replaces one in
place); an undo reverts the latest record not yet undone; a fit sets the skill's fitted
hyperparameters (refactoring it); a record that repeats the latest undone item while only
undos, redos and fits followed it is a redo (read from the log, not stored). See docs/store.md,
"What the log means".
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._config import parse_fitted
from ..persistence import fitted_settings, restore_fitted
from ..skill import Skill
from ._records import Event, Item, StoreError
from ._schema import from_blob

__all__ = ["Row", "LogState", "fit_signature"]


def fit_signature(skill: Skill) -> str:
    """The skill's fitted hyperparameters (:func:`~teachable.persistence.fitted_settings`) as
    JSON text ("null" for a skill never fitted)."""
    return json.dumps(fitted_settings(skill), sort_keys=True)


@dataclass(frozen=True)
class Row(Event):
    """A decoded event row: the event and, for a record, its arrays and noise scale."""

    context: np.ndarray | None = None
    trajectory: np.ndarray | None = None
    times: np.ndarray | None = None
    noise_scale: float = 1.0

    @classmethod
    def from_sql(cls, row: tuple, path: Path) -> Row:
        """Decode a row of ``SELECT EVENT_COLUMNS FROM events``."""
        (id_, kind, created, source, replaces, undoes, n_context_dims, context, n_samples, n_dims,
         trajectory, times, noise_scale, fitted) = row
        try:
            if kind == "undo":
                return cls(id_, kind, created, None, None, undoes)
            if kind == "fit":
                return cls(id_, kind, created, fitted=parse_fitted(fitted))
            return cls(id_, kind, created, source, replaces, None,
                       context=from_blob(context, (n_context_dims,)),
                       trajectory=from_blob(trajectory, (n_samples, n_dims)),
                       times=None if times is None else from_blob(times, (n_samples,)),
                       noise_scale=1.0 if noise_scale is None else float(noise_scale))
        except (TypeError, ValueError) as error:
            raise StoreError(f"{path}: event {id_} is unreadable ({error}); the store is "
                             f"damaged") from None

    def event(self, redoes: int | None = None) -> Event:
        """The event without its arrays (``redoes`` as the log's replay found it)."""
        return Event(self.id, self.kind, self.created, self.source, self.replaces, self.undoes,
                     redoes, self.fitted)


@dataclass
class LogState:
    """What replaying the log up to ``last_id`` gives: the skill and the bookkeeping of items.

    Only metadata is kept in memory; the arrays stay in the database (an undone refinement fetches
    the item it had replaced, to put it back).
    """

    skill: Skill
    events: dict[int, Event] = field(default_factory=dict)
    heads: list[int] = field(default_factory=list)  # item id of each skill index
    replaced_by: dict[int, int] = field(default_factory=dict)
    undone_by: dict[int, int] = field(default_factory=dict)
    stack: list[int] = field(default_factory=list)  # record events not undone, in order
    # Items undone since the last record that was not a redo, the latest last (what redo
    # records again), and which record re-recorded an undone item.
    redo: list[int] = field(default_factory=list)
    redone_as: dict[int, int] = field(default_factory=dict)
    n_context_dims: int | None = None
    n_dims: int | None = None
    last_id: int = 0
    last_fit: int | None = None     # the latest fit event
    # The skill's fitted hyperparameters as the log set them (JSON), to tell a fit made on the
    # live skill in place, which the log does not hold.
    fit_signature: str = ""

    def __post_init__(self) -> None:
        self.fit_signature = fit_signature(self.skill)

    def fitted_in_place(self) -> bool:
        """Whether the skill's hyperparameters were changed outside the log (a fit made on the
        live skill and not recorded)."""
        return fit_signature(self.skill) != self.fit_signature

    def index_of(self, item_id: int) -> int:
        return self.heads.index(item_id)

    def current_id(self, item_id: int) -> int:
        """The item that stands for ``item_id`` now: itself, or its latest re-recorded copy."""
        while item_id in self.redone_as:
            item_id = self.redone_as[item_id]
        return item_id

    def repeats(self, row: Row, earlier: Row) -> bool:
        """Whether the record ``row`` records ``earlier`` again (a redo): same source, same data,
        and it replaces what ``earlier`` replaced (or that item's re-recorded copy)."""
        replaces = None if earlier.replaces is None else self.current_id(earlier.replaces)
        return (row.source == earlier.source and row.replaces == replaces
                and row.noise_scale == earlier.noise_scale
                and np.array_equal(row.context, earlier.context)
                and np.array_equal(row.trajectory, earlier.trajectory)
                and (row.times is None) == (earlier.times is None)
                and (row.times is None or np.array_equal(row.times, earlier.times)))

    def apply(self, row: Row, fetch: Callable[[int], Row]) -> None:
        """Apply one event to the skill, exactly as it was applied when it was recorded.

        ``fetch(item_id) -> Row`` reads an earlier record (needed to undo a refinement, and
        to tell a redo from a new record).
        """
        redoes = None
        if row.kind == "record":
            if self.redo and self.repeats(row, fetch(self.redo[-1])):
                redoes = self.redo[-1]
            self._apply_record(row, redoes)
        elif row.kind == "fit":
            restore_fitted(self.skill, row.fitted)
            self.last_fit = row.id
            self.fit_signature = fit_signature(self.skill)
        else:
            self._apply_undo(row, fetch)
        self.events[row.id] = row.event(redoes)
        self.last_id = row.id

    def _apply_record(self, row: Row, redoes: int | None) -> None:
        if row.replaces is None:
            self.skill.add_demonstration(row.context, row.trajectory, row.times,
                                         noise_scale=row.noise_scale)
            self.heads.append(row.id)
        else:
            index = self.index_of(row.replaces)
            self.skill.replace_demonstration(index, row.trajectory, context=row.context,
                                             times=row.times, noise_scale=row.noise_scale)
            self.heads[index] = row.id
            self.replaced_by[row.replaces] = row.id
        self.stack.append(row.id)
        if redoes is not None:
            self.redone_as[self.redo.pop()] = row.id
        else:
            self.redo.clear()       # a new record: what was undone before stays undone
        if self.n_context_dims is None:
            self.n_context_dims = row.context.shape[0]
            self.n_dims = row.trajectory.shape[1]

    def _apply_undo(self, row: Row, fetch: Callable[[int], Row]) -> None:
        if not self.stack or self.stack[-1] != row.undoes:
            raise StoreError(f"event {row.id} undoes {row.undoes}, which is not the latest "
                             f"event not yet undone")
        target = self.events[row.undoes]
        index = self.index_of(target.id)
        if target.replaces is None:
            self.skill.remove_demonstration(index)
            del self.heads[index]
        else:
            previous = fetch(target.replaces)
            self.skill.replace_demonstration(index, previous.trajectory,
                                             context=previous.context, times=previous.times,
                                             noise_scale=previous.noise_scale)
            self.heads[index] = previous.id
            del self.replaced_by[previous.id]
        self.stack.pop()
        self.undone_by[target.id] = row.id
        self.redo.append(target.id)

    def check_active(self, item_id, name: str) -> None:
        """Raise ValueError unless ``item_id`` is an active item (naming the argument)."""
        event = self.events.get(item_id)
        if event is None or event.kind != "record":
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id!r} "
                             f"(active items: {list(self.heads)})")
        if item_id in self.undone_by:
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id}, "
                             f"which was undone by event {self.undone_by[item_id]}")
        if item_id in self.replaced_by:
            newer = self.replaced_by[item_id]
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id}, "
                             f"which was replaced by item {newer}: refine item {newer} instead")

    def make_item(self, row: Row) -> Item:
        """The public :class:`Item` of a record row, with its bookkeeping."""
        return Item(id=row.id, source=row.source, created=row.created, context=row.context,
                    trajectory=row.trajectory, times=row.times,
                    noise_scale=row.noise_scale, replaces=row.replaces,
                    replaced_by=self.replaced_by.get(row.id),
                    undone_by=self.undone_by.get(row.id))
