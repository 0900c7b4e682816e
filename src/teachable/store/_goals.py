"""The goal set of a teaching page, as an append-only log beside the events.

Kind ``add`` adds the goal ``context``; kind ``remove`` removes the goal that the event
``removes`` added. The set is what is added and not removed, in the order it was added.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np

from .._validation import check_contexts, describe_value
from . import _chain
from ._event_log import EventLog
from ._records import Goal, StoreError
from ._schema import GOAL_COLUMNS, GOALS_SCHEMA, from_blob, now, to_blob

__all__ = ["GoalSet", "active_goals", "goals_written", "check_new_goals", "insert_goals",
           "insert_removal", "goal_rows", "copy_goal_rows"]


def goal_rows(connection: sqlite3.Connection, limit: int | None = None) -> list[tuple]:
    """The raw rows of the goal log in id order (up to id ``limit``; [] without a goal table)."""
    if not _chain.has_table(connection, "goals"):
        return []
    return connection.execute(f"SELECT {GOAL_COLUMNS} FROM goals WHERE id <= ? ORDER BY id",
                              (2**62 if limit is None else limit,)).fetchall()


def active_goals(connection: sqlite3.Connection, path: Path,
                 limit: int | None = None) -> list[Goal]:
    """The goals added and not removed (by the goal events up to id ``limit``)."""
    goals: dict[int, Goal] = {}
    for id_, kind, created, n_context_dims, context, removes in goal_rows(connection, limit):
        if kind == "add":
            try:
                goals[id_] = Goal(id_, created, from_blob(context, (n_context_dims,)))
            except (TypeError, ValueError) as error:
                raise StoreError(f"{path}: goal event {id_} is unreadable ({error}); the store "
                                 f"is damaged") from None
        elif goals.pop(removes, None) is None:
            raise StoreError(f"{path}: the goal log is inconsistent: event {id_} "
                             f"removes {removes}, which is not in the goal set")
    return list(goals.values())


def goals_written(connection: sqlite3.Connection, limit: int | None = None) -> bool:
    """Whether a goal was ever written."""
    return bool(goal_rows(connection, limit)[:1])


def check_new_goals(contexts, goals: list[Goal], n_context_dims: int | None) -> np.ndarray:
    """Validate goals to add to ``goals``: shape (n_goals, K) with K the store's context size,
    finite, and new (not in the set, not twice)."""
    try:
        ndim = np.ndim(contexts)
    except ValueError:     # ragged
        ndim = None
    if ndim != 2:
        what = ("a ragged sequence" if ndim is None else str(np.shape(contexts))
                if isinstance(contexts, (list, tuple, np.ndarray)) else describe_value(contexts))
        raise ValueError(f"Expected contexts with shape (n_goals, n_context_dims), got {what}")
    contexts = check_contexts(contexts, name="contexts")
    sizes = {g.context.shape[0] for g in goals} | (
        {n_context_dims} if n_context_dims is not None else set())
    if sizes and sizes != {contexts.shape[1]}:
        raise ValueError(f"Expected contexts with shape (n_goals, {sizes.pop()}) like the "
                         f"store's items and goals, got {contexts.shape}")
    existing = np.array([g.context for g in goals]).reshape(-1, contexts.shape[1])
    for i, context in enumerate(contexts):
        others = np.vstack([existing, contexts[:i]])
        if len(others) and np.any(np.all(others == context, axis=1)):
            raise ValueError(f"Expected new goals, got {context.tolist()} twice (or "
                             f"already in the goal set)")
    return contexts


def insert_goals(connection: sqlite3.Connection, contexts: np.ndarray) -> list[int]:
    """Append one 'add' event per context (in the open write transaction); their ids."""
    for statement in GOALS_SCHEMA:
        connection.execute(statement)
    created, ids = now(), []
    for context in contexts:
        ids.append(connection.execute(
            "INSERT INTO goals (kind, created, n_context_dims, context) VALUES ('add', ?, ?, ?)",
            (created, len(context), to_blob(context))).lastrowid)
        _chain.append(connection, "goals", ids[-1])
    return ids


def insert_removal(connection: sqlite3.Connection, goal_id: int) -> None:
    """Append the 'remove' event of goal ``goal_id`` (in the open write transaction)."""
    row_id = connection.execute("INSERT INTO goals (kind, created, removes) VALUES "
                                "('remove', ?, ?)", (now(), goal_id)).lastrowid
    _chain.append(connection, "goals", row_id)


def copy_goal_rows(connection: sqlite3.Connection, rows: list[tuple]) -> None:
    """Append the rows of another store's goal log, ids and times kept (in the open write
    transaction)."""
    if not rows:
        return
    for statement in GOALS_SCHEMA:
        connection.execute(statement)
    for row in rows:
        connection.execute(f"INSERT INTO goals ({GOAL_COLUMNS}) VALUES (?, ?, ?, ?, ?, ?)", row)
        _chain.append(connection, "goals", row[0])


class GoalSet:
    """The goal set of a store's log (the facade's ``goals``, ``add_goals``, ...).

    Parameters
    ----------
    log : EventLog
    """

    def __init__(self, log: EventLog) -> None:
        self.log = log

    def goals(self) -> list[Goal]:
        """The goals added and not removed, in the order they were added."""
        log = self.log
        with log.lock, log.database.read(), log.database.errors():
            return active_goals(log.connection(), log.path, log.limits["goals"])

    def written(self) -> bool:
        """Whether a goal was ever written."""
        log = self.log
        with log.lock, log.database.read():
            return goals_written(log.connection(), log.limits["goals"])

    def add(self, contexts) -> list[int]:
        """Add goals in one transaction; their ids."""
        check_new_goals(contexts, [], None)      # the shape, before taking the lock
        log = self.log
        with log.lock, log.write() as state:
            contexts = check_new_goals(
                contexts, active_goals(log.connection(), log.path), state.n_context_dims)
            return insert_goals(log.connection(), contexts)

    def remove(self, goal_id: int) -> None:
        """Append the 'remove' event of a goal in the set."""
        log = self.log
        with log.lock, log.write():
            active = [g.id for g in active_goals(log.connection(), log.path)]
            if isinstance(goal_id, bool) or goal_id not in active:
                raise ValueError(f"Expected goal_id to be the id of a goal in the set, got "
                                 f"{goal_id!r} (goals: {active})")
            insert_removal(log.connection(), int(goal_id))
