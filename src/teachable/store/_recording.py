"""The writes of a store, each one transaction of its :class:`~._event_log.EventLog`: new
items, refinements, undo, redo and fits (checked before the write lock is taken)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .._validation import check_noise_scale, describe_value
from ..skill import Skill
from ._checks import at_position, check_fit, check_item, check_new_item
from ._event_log import EventLog
from ._schema import SOURCES

__all__ = ["record_items", "record_refinement", "undo", "redo", "record_fit"]


def record_items(log: EventLog, items: Iterable[tuple], source: str) -> list[int]:
    """:meth:`SkillStore.record_demonstrations`."""
    if source not in ("human", "exploration"):
        raise ValueError(f"Expected source 'human' or 'exploration', got {source!r}"
                         + ("; record a refinement with record_refinement(replaces, ...)"
                            if source == "refinement" else ""))
    try:   # a string is iterable, but never a sequence of items
        iterator = None if isinstance(items, (str, bytes)) else iter(items)
    except TypeError:
        iterator = None
    if iterator is None:
        raise ValueError(f"Expected items to be an iterable of (context, trajectory, times"
                         f"[, noise_scale]) tuples, got {describe_value(items)}")
    items = list(iterator)
    checked = [at_position(len(items), index, check_new_item, item)
               for index, item in enumerate(items)]
    with log.lock, log.write() as state:
        return [at_position(len(items), index, log.insert_record, state, source, None, *item)
                for index, item in enumerate(checked)]


def record_refinement(log: EventLog, replaces, trajectory, context, times, source: str,
                      noise_scale) -> int:
    """:meth:`SkillStore.record_refinement`."""
    if source not in SOURCES:
        raise ValueError(f"Expected source in {SOURCES}, got {source!r}")
    if isinstance(replaces, bool) or not isinstance(replaces, (int, np.integer)):
        raise ValueError(f"Expected replaces to be an item id (int), got {replaces!r}")
    context, trajectory, times = check_item(context, trajectory, times, context_optional=True)
    noise_scale = None if noise_scale is None else check_noise_scale(noise_scale)
    with log.lock, log.write() as state:
        return log.insert_record(state, source, int(replaces), context, trajectory, times,
                                 noise_scale)


def undo(log: EventLog) -> int | None:
    """:meth:`SkillStore.undo`: the id of the item undone, or None (nothing written)."""
    with log.lock, log.write() as state:
        if not state.stack:
            return None
        target = state.stack[-1]
        log.insert_undo(state)
    return target


def redo(log: EventLog) -> int | None:
    """:meth:`SkillStore.redo`: the id of the new record, or None (nothing written)."""
    with log.lock, log.write() as state:
        if not state.redo:
            return None
        earlier = log.fetch(state.redo[-1])
        replaces = None if earlier.replaces is None else state.current_id(earlier.replaces)
        return log.insert_record(state, earlier.source, replaces, earlier.context,
                                 earlier.trajectory, earlier.times, earlier.noise_scale)


def record_fit(log: EventLog, fitted: Skill | dict | None) -> int:
    """:meth:`SkillStore.record_fit`: the fit event's id."""
    with log.lock:
        live = log.current().skill
        settings = check_fit(live if fitted is None else fitted, live)
        with log.write(recording_fit=True) as state:
            return log.insert_fit(state, settings)
