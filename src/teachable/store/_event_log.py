"""A store's event log on disk and in memory: the database, the state its replay gives, and the
writes that keep the two in step.

:class:`EventLog` is what the store's modules share (the facade :class:`SkillStore`, opening,
copies, the goal set): reading rows, replaying them, and appending records, undos and fits in a
write transaction that also applies them to the live skill.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from .._config import parse_skill_config
from ..skill import Skill
from . import _chain
from ._checks import check_shapes
from ._database import Database
from ._log import LogState, Row
from ._records import StoreError
from ._schema import now, to_blob

__all__ = ["EventLog", "NO_LIMIT"]

#: An id larger than any a store hands out (the readable part of an intact log: all of it).
NO_LIMIT = 2**62


class EventLog:
    """One store file's log and the live state replayed from it.

    Parameters
    ----------
    database : Database
        The open connection (pragmas set, migrated unless ``read_only``).
    meta : dict
        The ``meta`` table (``skill_config`` is what the log is replayed with).
    read_only : bool
        Refuse every write (a store opened with ``recover=True``).
    verification : Verification, optional
        What checking the checksums found on open.
    limits : dict, optional
        The largest readable ``"events"`` and ``"goals"`` ids (default: all).
    """

    def __init__(self, database: Database, meta: dict, *, read_only: bool = False,
                 verification: _chain.Verification | None = None,
                 limits: dict[str, int] | None = None) -> None:
        self.database = database
        self.path = database.path
        self.meta = meta
        self.read_only = read_only
        self.verification = verification or _chain.Verification(chained=False)
        self.limits = dict(limits or {"events": NO_LIMIT, "goals": NO_LIMIT})
        self._columns = _chain.event_columns(database.connection())
        self._state: LogState | None = None

    @property
    def lock(self):
        """The re-entrant lock that serialises this log's users."""
        return self.database.lock

    @property
    def config(self) -> dict:
        """The skill's settings at creation (a new dict each time)."""
        return json.loads(self.meta["skill_config"])

    def connection(self) -> sqlite3.Connection:
        """The open connection (StoreError if closed)."""
        return self.database.connection()

    # ------------------------------------------------------------------ reading
    def current(self) -> LogState:
        """The state, caught up with what other connections committed (rebuilt if a failed
        write left it unknown)."""
        with self.database.read():
            return self._catch_up()

    def known_events(self) -> int:
        """The last event id applied to the live state (0 before any, or when unknown)."""
        return 0 if self._state is None else self._state.last_id

    def rows(self, after: int, upto: int = NO_LIMIT, records: bool = False) -> list[Row]:
        """The event rows with ids in (after, upto], within the readable part of the log
        (only records if ``records``)."""
        upto = min(upto, self.limits["events"])
        kind = "AND kind = 'record'" if records else ""
        with self.database.errors():
            if self.read_only:      # an old store read without migrating: its columns
                self._columns = _chain.event_columns(self.connection())
            rows = self.connection().execute(
                f"SELECT {self._columns} FROM events WHERE id > ? AND id <= ? {kind} "
                f"ORDER BY id", (after, upto)).fetchall()
        return [Row.from_sql(row, self.path) for row in rows]

    def fetch(self, item_id: int) -> Row:
        """The record event ``item_id`` (StoreError if it is not a readable record)."""
        row = self.connection().execute(f"SELECT {self._columns} FROM events WHERE id = ?",
                                        (item_id,)).fetchone()
        if row is None or row[1] != "record" or item_id > self.limits["events"]:
            raise StoreError(f"{self.path}: item {item_id} is missing from the log")
        return Row.from_sql(row, self.path)

    def replay(self) -> LogState:
        """A fresh state: the skill of the store's settings, and every readable event applied."""
        state = LogState(Skill.from_config(parse_skill_config(self.meta["skill_config"])))
        for row in self.rows(0):
            self._apply(state, row, replaying=True)
        return state

    def open_replay(self) -> None:
        """Replay the log into the live state (on open)."""
        with self.database.read():
            self._state = self.replay()

    def _catch_up(self) -> LogState:
        state = self._state
        if state is None:
            state = self._state = self.replay()
            return state
        for row in self.rows(state.last_id):
            try:
                self._apply(state, row, replaying=True)
            except BaseException:
                self._state = None
                raise
        return state

    # ------------------------------------------------------------------ writing
    @contextmanager
    def write(self, recording_fit: bool = False) -> Iterator[LogState]:
        """One write transaction: take the write lock, catch up with other writers, yield the
        state; commit if the body returns, roll back (and forget the state) if it raises.

        Refused while the live skill holds a fit the log does not (fitted in place), unless
        this transaction records that fit (``recording_fit``)."""
        if self.read_only:
            raise StoreError(f"{self.path} was opened read-only (recover=True): nothing can "
                             f"be recorded through this SkillStore")
        if not recording_fit and self._state is not None and self._state.fitted_in_place():
            raise StoreError(f"the skill of {self.path} was fitted in place, and its log does "
                             f"not hold that fit: record it first with store.record_fit() (or "
                             f"fit with store.fit_hyperparameters()), so that the store "
                             f"replays the skill that is taught")
        committed = None
        try:
            with self.database.write():
                state = self._catch_up()
                committed = state.last_id
                yield state
        except BaseException:
            if self._state is not None and self._state.last_id != committed:
                self._state = None  # applied to the skill but not committed: rebuild later
            raise

    def insert_record(self, state: LogState, source: str, replaces: int | None, context,
                      trajectory, times, noise_scale: float | None = None,
                      created: str | None = None) -> int:
        """Write one record event in the open write transaction and apply it. A refinement's
        ``context`` and ``noise_scale`` default to the replaced item's."""
        if replaces is not None:
            state.check_active(replaces, "replaces")
            replaced = self.fetch(replaces)
            context = replaced.context if context is None else context
            noise_scale = replaced.noise_scale if noise_scale is None else noise_scale
        noise_scale = 1.0 if noise_scale is None else noise_scale
        check_shapes(state, context, trajectory)
        created = created or now()
        cursor = self.connection().execute(
            "INSERT INTO events (kind, created, source, replaces, n_context_dims, context, "
            "n_samples, n_dims, trajectory, times, noise_scale) "
            "VALUES ('record', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (created, source, replaces, context.shape[0], to_blob(context),
             trajectory.shape[0], trajectory.shape[1], to_blob(trajectory),
             None if times is None else to_blob(times),
             None if noise_scale == 1.0 else noise_scale))
        row = Row(cursor.lastrowid, "record", created, source, replaces, None,
                  context=context, trajectory=trajectory, times=times, noise_scale=noise_scale)
        return self._append(state, row)

    def insert_undo(self, state: LogState, created: str | None = None) -> int:
        """Write one undo event of the latest record not yet undone, in the open write
        transaction, and apply it."""
        target, created = state.stack[-1], created or now()
        cursor = self.connection().execute(
            "INSERT INTO events (kind, created, undoes) VALUES ('undo', ?, ?)",
            (created, target))
        return self._append(state, Row(cursor.lastrowid, "undo", created, None, None, target))

    def insert_fit(self, state: LogState, fitted: dict, created: str | None = None) -> int:
        """Write one fit event (the fitted hyperparameters ``fitted``, as
        :func:`~teachable.persistence.fitted_settings` gives them) in the open write
        transaction, and apply it."""
        created = created or now()
        cursor = self.connection().execute(
            "INSERT INTO events (kind, created, fitted) VALUES ('fit', ?, ?)",
            (created, json.dumps(fitted, sort_keys=True, allow_nan=False)))
        return self._append(state, Row(cursor.lastrowid, "fit", created, fitted=fitted))

    def _append(self, state: LogState, row: Row) -> int:
        """Chain the row just inserted and apply it to the state. The skill may still refuse
        (e.g. a kernel matrix that is not positive definite): then it is unchanged and the
        transaction rolls back, so nothing is written."""
        _chain.append(self.connection(), "events", row.id)
        self._apply(state, row)
        return row.id

    def _apply(self, state: LogState, row: Row, replaying: bool = False) -> None:
        try:
            if not replaying:
                # From here on the state holds an event that is not committed yet: if anything
                # fails before COMMIT, write() forgets the state (it is rebuilt from the log).
                state.last_id = -1
            state.apply(row, self.fetch)
        except StoreError as error:
            raise StoreError(f"{self.path}: the log is inconsistent: {error}") from None
        except (ValueError, IndexError, KeyError, np.linalg.LinAlgError) as error:
            if not replaying:
                raise
            raise StoreError(f"{self.path}: event {row.id} cannot be replayed into the skill "
                             f"({type(error).__name__}: {error})") from None
