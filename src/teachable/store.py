"""A skill store: everything a skill was taught, as an append-only event log in SQLite.

Every demonstration, refinement and self-explored sample is one row of the ``events`` table, written
in its own transaction, with its context, the raw trajectory *as recorded* (before resampling onto
the phase), optional time stamps, its source, its UTC creation time and, for a refinement, the id
of the item it replaces. Nothing is ever overwritten: a refinement is a new row that points at the
item it supersedes, an undo is a new row that points at the event it reverts, and a redo records
the undone item again as a new row (triggers in the schema refuse ``UPDATE`` and ``DELETE``). A
teaching page's goal set lives beside the log in the same way (an optional ``goals`` table).
The skill's settings (:meth:`Skill.get_config`) live in the ``meta`` table, so the log alone
rebuilds the skill, by replaying it through the same ``add_demonstration`` /
``replace_demonstration`` / ``remove_demonstration`` calls.

Durability (see ``docs/store.md``): WAL journal, ``synchronous=FULL``, one ``BEGIN IMMEDIATE``
transaction per recorded item, and ``record_*`` returns the new id only after ``COMMIT`` returned.
A process killed at any instant therefore loses at most the item it had not yet acknowledged, and
the next open recovers the store from the WAL. Several processes may write at once: SQLite
serialises the writers, and each writer first replays the events the others committed, so the ids
are the commit order and every process's skill equals the one the log rebuilds.

The file is a plain SQLite 3 database (``sqlite3 teachable.db .schema`` shows the tables), marked
with ``PRAGMA application_id`` and ``PRAGMA user_version`` so that a foreign or newer file is
refused with a :class:`StoreError` rather than misread.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ._validation import check_context, check_contexts, check_times, check_trajectory
from .skill import Skill

__all__ = ["SkillStore", "StoreError", "Item", "Event", "Goal", "SOURCES", "FORMAT_VERSION",
           "APPLICATION_ID"]

#: ``PRAGMA application_id`` of a teachable store: the ASCII bytes "TCHB".
APPLICATION_ID = 0x54434842
#: ``PRAGMA user_version`` and ``meta.format_version`` of the files this module writes and reads.
FORMAT_VERSION = 1
#: Where a recorded item came from.
SOURCES = ("human", "refinement", "exploration")

_SQLITE_MAGIC = b"SQLite format 3\x00"

# One statement per entry (executescript would commit on its own, outside our transaction).
_SCHEMA = (
    """CREATE TABLE meta (
        key   TEXT PRIMARY KEY NOT NULL,
        value TEXT NOT NULL
    )""",
    # kind 'record': a demonstration / refinement / exploration sample (an "item"); its id is the
    #   item id. context, trajectory and times are little-endian float64 blobs of the shapes
    #   (n_context_dims,), (n_samples, n_dims) and (n_samples,).
    # kind 'undo': reverts the record event `undoes` (the latest one not yet undone).
    """CREATE TABLE events (
        id             INTEGER PRIMARY KEY AUTOINCREMENT,
        kind           TEXT NOT NULL CHECK (kind IN ('record', 'undo')),
        created        TEXT NOT NULL,
        source         TEXT CHECK (source IN ('human', 'refinement', 'exploration')),
        replaces       INTEGER REFERENCES events (id),
        undoes         INTEGER UNIQUE REFERENCES events (id),
        n_context_dims INTEGER CHECK (n_context_dims >= 1),
        context        BLOB,
        n_samples      INTEGER CHECK (n_samples >= 2),
        n_dims         INTEGER CHECK (n_dims >= 1),
        trajectory     BLOB,
        times          BLOB,
        CHECK ((kind = 'record' AND source IS NOT NULL AND undoes IS NULL
                AND typeof(context) = 'blob' AND length(context) = 8 * n_context_dims
                AND typeof(trajectory) = 'blob'
                AND length(trajectory) = 8 * n_samples * n_dims
                AND (times IS NULL OR (typeof(times) = 'blob'
                                       AND length(times) = 8 * n_samples)))
            OR (kind = 'undo' AND undoes IS NOT NULL AND source IS NULL AND replaces IS NULL
                AND context IS NULL AND trajectory IS NULL AND times IS NULL))
    )""",
    """CREATE TRIGGER events_no_update BEFORE UPDATE ON events
       BEGIN SELECT RAISE(ABORT, 'teachable store: events are append-only'); END""",
    """CREATE TRIGGER events_no_delete BEFORE DELETE ON events
       BEGIN SELECT RAISE(ABORT, 'teachable store: events are append-only'); END""",
    """CREATE TRIGGER meta_no_update BEFORE UPDATE ON meta
       BEGIN SELECT RAISE(ABORT, 'teachable store: meta is write-once'); END""",
)

_COLUMNS = ("id, kind, created, source, replaces, undoes, n_context_dims, context, n_samples, "
            "n_dims, trajectory, times")

# The goal set of a teaching page (the contexts it asks about), append-only like the events:
# kind 'add' adds the goal `context`, kind 'remove' removes the goal added by event `removes`.
# Created when the first goal is written, so that stores without goals keep their old schema
# (and teachable versions that do not know the table still open the file).
_GOALS_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS goals (
        id             INTEGER PRIMARY KEY AUTOINCREMENT,
        kind           TEXT NOT NULL CHECK (kind IN ('add', 'remove')),
        created        TEXT NOT NULL,
        n_context_dims INTEGER CHECK (n_context_dims >= 1),
        context        BLOB,
        removes        INTEGER UNIQUE REFERENCES goals (id),
        CHECK ((kind = 'add' AND removes IS NULL AND typeof(context) = 'blob'
                AND length(context) = 8 * n_context_dims)
            OR (kind = 'remove' AND removes IS NOT NULL AND context IS NULL
                AND n_context_dims IS NULL))
    )""",
    """CREATE TRIGGER IF NOT EXISTS goals_no_update BEFORE UPDATE ON goals
       BEGIN SELECT RAISE(ABORT, 'teachable store: goals are append-only'); END""",
    """CREATE TRIGGER IF NOT EXISTS goals_no_delete BEFORE DELETE ON goals
       BEGIN SELECT RAISE(ABORT, 'teachable store: goals are append-only'); END""",
)


class StoreError(Exception):
    """A skill store could not be created, opened, read or written (the message says why)."""


@dataclass(frozen=True)
class Event:
    """One row of the log, without its arrays.

    Attributes
    ----------
    id : int
    kind : {"record", "undo"}
    created : str
        UTC time, ISO 8601.
    source : {"human", "refinement", "exploration"} or None
        For a record; None for an undo.
    replaces : int or None
        For a refinement: the item it supersedes.
    undoes : int or None
        For an undo: the record event it reverts.
    redoes : int or None
        For a record made by :meth:`SkillStore.redo`: the undone item it records again (read
        from the log, not stored in the row).
    """

    id: int
    kind: str
    created: str
    source: str | None = None
    replaces: int | None = None
    undoes: int | None = None
    redoes: int | None = None

    def describe(self) -> str:
        """One line for people, e.g. ``"7 refinement (replaces 3)"``."""
        if self.kind == "undo":
            return f"{self.id} undo of {self.undoes}"
        notes = ([f"replaces {self.replaces}"] if self.replaces is not None else []) + (
            [f"redo of {self.redoes}"] if self.redoes is not None else [])
        return f"{self.id} {self.source}" + (f" ({', '.join(notes)})" if notes else "")


@dataclass(frozen=True)
class Item:
    """A recorded demonstration, refinement or exploration sample.

    Attributes
    ----------
    id : int
    source : {"human", "refinement", "exploration"}
    created : str
        UTC time, ISO 8601.
    context : ndarray, shape (n_context_dims,)
    trajectory : ndarray, shape (n_samples, n_dims)
        As recorded, before resampling onto the skill's phase.
    times : ndarray, shape (n_samples,), or None
    replaces : int or None
        The item this one superseded (refinements).
    replaced_by : int or None
        The (not undone) item that supersedes this one, if any.
    undone_by : int or None
        The undo event that reverted this item, if any.
    """

    id: int
    source: str
    created: str
    context: np.ndarray
    trajectory: np.ndarray = field(repr=False)
    times: np.ndarray | None = field(repr=False)
    replaces: int | None = None
    replaced_by: int | None = None
    undone_by: int | None = None

    @property
    def active(self) -> bool:
        """Whether the item is part of the skill now (neither replaced nor undone)."""
        return self.replaced_by is None and self.undone_by is None


@dataclass(frozen=True)
class Goal:
    """A goal of the store's goal set (the contexts a teaching page asks about).

    Attributes
    ----------
    id : int
    created : str
        UTC time, ISO 8601.
    context : ndarray, shape (n_context_dims,)
    """

    id: int
    created: str
    context: np.ndarray


# ---------------------------------------------------------------------------- encoding
def _to_blob(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array, dtype="<f8").tobytes()


def _from_blob(blob: bytes, shape: tuple[int, ...]) -> np.ndarray:
    array = np.frombuffer(blob, dtype="<f8").reshape(shape).astype(float)  # a writable copy
    return array


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


@dataclass
class _Row:
    """A decoded event row (arrays only for records)."""

    id: int
    kind: str
    created: str
    source: str | None
    replaces: int | None
    undoes: int | None
    context: np.ndarray | None = None
    trajectory: np.ndarray | None = None
    times: np.ndarray | None = None

    @classmethod
    def from_sql(cls, row: tuple, path: Path) -> _Row:
        (id_, kind, created, source, replaces, undoes, n_context_dims, context, n_samples, n_dims,
         trajectory, times) = row
        if kind == "undo":
            return cls(id_, kind, created, None, None, undoes)
        try:
            return cls(id_, kind, created, source, replaces, None,
                       context=_from_blob(context, (n_context_dims,)),
                       trajectory=_from_blob(trajectory, (n_samples, n_dims)),
                       times=None if times is None else _from_blob(times, (n_samples,)))
        except (TypeError, ValueError) as error:
            raise StoreError(f"{path}: event {id_} is unreadable ({error}); the store is "
                             f"damaged") from None

    def event(self) -> Event:
        return Event(self.id, self.kind, self.created, self.source, self.replaces, self.undoes)


# ---------------------------------------------------------------------------- replay
@dataclass
class _LogState:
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

    def index_of(self, item_id: int) -> int:
        return self.heads.index(item_id)

    def current_id(self, item_id: int) -> int:
        """The item that stands for ``item_id`` now: itself, or its latest re-recorded copy."""
        while item_id in self.redone_as:
            item_id = self.redone_as[item_id]
        return item_id

    def repeats(self, row: _Row, earlier: _Row) -> bool:
        """Whether the record ``row`` records ``earlier`` again (a redo): same source, same data,
        and it replaces what ``earlier`` replaced (or that item's re-recorded copy)."""
        replaces = None if earlier.replaces is None else self.current_id(earlier.replaces)
        return (row.source == earlier.source and row.replaces == replaces
                and np.array_equal(row.context, earlier.context)
                and np.array_equal(row.trajectory, earlier.trajectory)
                and (row.times is None) == (earlier.times is None)
                and (row.times is None or np.array_equal(row.times, earlier.times)))

    def apply(self, row: _Row, fetch) -> None:
        """Apply one event to the skill, exactly as it was applied when it was recorded.

        ``fetch(item_id) -> _Row`` reads an earlier record (needed to undo a refinement, and
        to tell a redo from a new record).
        """
        redoes = None
        if row.kind == "record":
            if self.redo and self.repeats(row, fetch(self.redo[-1])):
                redoes = self.redo[-1]
            if row.replaces is None:
                self.skill.add_demonstration(row.context, row.trajectory, row.times)
                self.heads.append(row.id)
            else:
                index = self.index_of(row.replaces)
                self.skill.replace_demonstration(index, row.trajectory, context=row.context,
                                                 times=row.times)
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
        else:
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
                                                 context=previous.context, times=previous.times)
                self.heads[index] = previous.id
                del self.replaced_by[previous.id]
            self.stack.pop()
            self.undone_by[target.id] = row.id
            self.redo.append(target.id)
        event = row.event()
        if redoes is not None:
            event = Event(event.id, event.kind, event.created, event.source, event.replaces,
                          redoes=redoes)
        self.events[row.id] = event
        self.last_id = row.id


# ---------------------------------------------------------------------------- the store
class SkillStore:
    """An append-only SQLite log of a skill's demonstrations, refinements and exploration samples.

    Do not call the constructor: use :meth:`create` for a new file and :meth:`open` for an
    existing one. The store keeps a live :attr:`skill` in sync with the log (incrementally, one
    O(m^2) update per event), and :meth:`build_skill` replays the whole log into a fresh one.

    Examples
    --------
    >>> with SkillStore.create("reach.db", Skill(n_basis=5).get_config()) as store:
    ...     first = store.record_demonstration([1.0, 0.5], trajectory)     # human
    ...     better = store.record_refinement(first, corrected_trajectory)   # keeps `first`
    ...     store.undo()                                                   # `first` is back
    >>> SkillStore.open("reach.db").skill.predict([0.8, 0.6])
    """

    #: Seconds a writer waits for another process's transaction before giving up.
    busy_timeout: float = 10.0

    def __init__(self, connection: sqlite3.Connection, path: Path, meta: dict,
                 *, _token: object = None) -> None:
        if _token is not _CONSTRUCT:
            raise TypeError("use SkillStore.create(path, skill_config) or SkillStore.open(path)")
        self._connection: sqlite3.Connection | None = connection
        self.path = path
        self._meta = meta
        self._config = json.loads(meta["skill_config"])
        self._lock = threading.RLock()
        self._state: _LogState | None = None

    # ------------------------------------------------------------------ opening
    @classmethod
    def create(cls, path: str | os.PathLike, skill_config: dict | Skill) -> SkillStore:
        """Create a new, empty store for a skill with the given settings.

        Parameters
        ----------
        path : str or path-like
            Must not exist yet (a store is never overwritten).
        skill_config : dict or Skill
            :meth:`Skill.get_config` of the skill to teach, or an empty ``Skill``.

        Raises
        ------
        StoreError
            If the file exists or cannot be created.
        ValueError
            If ``skill_config`` does not describe a skill.
        """
        path = Path(path)
        config = _check_config(skill_config)
        if Path(f"{path}-wal").exists():
            raise StoreError(f"{path}-wal exists (left over from a deleted database?): remove it "
                             f"before creating a store at {path}")
        try:
            # O_EXCL: two processes creating the same store cannot both succeed.
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        except FileExistsError:
            raise StoreError(f"{path} already exists: open it with SkillStore.open(path) "
                             f"(a store is never overwritten)") from None
        except OSError as error:
            raise StoreError(f"cannot create a skill store at {path}: {error}") from None
        try:
            connection = _connect(path)
            try:
                _set_pragmas(connection)
                connection.execute("BEGIN IMMEDIATE")
                for statement in _SCHEMA:
                    connection.execute(statement)
                connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                connection.execute(f"PRAGMA user_version = {FORMAT_VERSION}")
                from . import __version__
                connection.executemany(
                    "INSERT INTO meta (key, value) VALUES (?, ?)",
                    [("format_version", str(FORMAT_VERSION)),
                     ("skill_config", json.dumps(config, sort_keys=True)),
                     ("created", _now()),
                     ("created_by", f"teachable {__version__}")])
                connection.execute("COMMIT")
            finally:
                connection.close()
        except sqlite3.Error as error:
            for suffix in ("", "-wal", "-shm"):
                Path(f"{path}{suffix}").unlink(missing_ok=True)
            raise StoreError(f"cannot create a skill store at {path}: {error}") from None
        return cls.open(path)

    @classmethod
    def open(cls, path: str | os.PathLike, *, check: bool = True) -> SkillStore:
        """Open an existing store and rebuild its skill from the log.

        Parameters
        ----------
        path : str or path-like
        check : bool
            Run SQLite's ``PRAGMA quick_check`` first (reads the whole file once; default True).

        Raises
        ------
        StoreError
            If the file is missing, is not an SQLite database, is an SQLite database of another
            application, has another format version, or is damaged.
        """
        path = Path(path)
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise StoreError(f"no skill store at {path}: it {what} (create one with "
                             f"SkillStore.create(path, skill_config) or `teachable import`)")
        try:
            with path.open("rb") as handle:
                header = handle.read(len(_SQLITE_MAGIC))
        except OSError as error:
            raise StoreError(f"cannot read {path}: {error}") from None
        if header and header != _SQLITE_MAGIC:
            raise StoreError(f"{path} is not a teachable skill store: it is not an SQLite "
                             f"database (its first bytes are {header[:8]!r})")
        try:
            connection = _connect(path)
        except sqlite3.Error as error:
            raise StoreError(f"cannot open {path}: {error}") from None
        try:
            meta = _check_identity(connection, path)
            if check:
                problems = [row[0] for row in connection.execute("PRAGMA quick_check")]
                if problems != ["ok"]:
                    raise StoreError(f"{path} is damaged (SQLite quick_check: "
                                     f"{'; '.join(problems[:3])})")
            _set_pragmas(connection)
            store = cls(connection, path, meta, _token=_CONSTRUCT)
            store._state = store._replay()
        except StoreError:
            connection.close()
            raise
        except sqlite3.DatabaseError as error:
            connection.close()
            raise StoreError(f"{path} is not a readable teachable skill store: {error}") from None
        return store

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> dict:
        """The skill's settings (a copy of what :meth:`Skill.get_config` gave at creation)."""
        return json.loads(json.dumps(self._config))

    @property
    def lock(self) -> threading.RLock:
        """The (re-entrant) lock every method of this store holds while it runs."""
        return self._lock

    @property
    def meta(self) -> dict:
        """The ``meta`` table: ``format_version``, ``created`` (UTC), ``created_by``,
        ``skill_config`` (JSON text)."""
        return dict(self._meta)

    @property
    def skill(self) -> Skill:
        """The live skill, caught up with the log (also with other processes' writes).

        The store updates this object as items are recorded; treat it as read-only (record
        through the store) and use :meth:`build_skill` for an independent copy. When other
        threads record through the same store, hold :attr:`lock` while using the skill
        (``with store.lock: store.skill.predict(c)``) so that it does not change meanwhile.
        """
        with self._lock:
            return self._current().skill

    @property
    def item_ids(self) -> tuple[int, ...]:
        """Ids of the active items, in the skill's index order (``skill.demonstrations[i]`` is
        item ``item_ids[i]``)."""
        with self._lock:
            return tuple(self._current().heads)

    def skill_index(self, item_id: int) -> int:
        """Index in :attr:`skill` of an active item."""
        with self._lock:
            state = self._current()
            self._check_active(state, item_id, "item_id")
            return state.index_of(item_id)

    @property
    def n_context_dims(self) -> int | None:
        """Context size, fixed by the first item ever recorded (None before)."""
        with self._lock:
            return self._current().n_context_dims

    @property
    def n_dims(self) -> int | None:
        """Trajectory dimensions, fixed by the first item ever recorded (None before)."""
        with self._lock:
            return self._current().n_dims

    def __len__(self) -> int:
        """Number of active items."""
        with self._lock:
            return len(self._current().heads)

    def __repr__(self) -> str:
        if self._connection is None:
            return f"SkillStore({str(self.path)!r}, closed)"
        state = self._current()
        return (f"SkillStore({str(self.path)!r}, {len(state.heads)} active items, "
                f"{len(state.events)} events)")

    # ------------------------------------------------------------------ recording
    def record_demonstration(self, context, trajectory, times=None,
                             source: str = "human") -> int:
        """Record a new item (a demonstration or a self-explored sample) and return its id.

        Returns only after the item was committed to disk ("acknowledged"). The input is
        validated first; a rejected item writes nothing.

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)
        trajectory : array-like, shape (n_samples, n_dims)
            As recorded, any number of samples >= 2 (stored as is, resampled by the skill).
        times : array-like, shape (n_samples,), optional
            Strictly increasing time stamps of the samples.
        source : {"human", "exploration"}
            Who produced it (a refinement goes through :meth:`record_refinement`).

        Returns
        -------
        item_id : int
        """
        if source not in ("human", "exploration"):
            raise ValueError(f"Expected source 'human' or 'exploration', got {source!r}"
                             + ("; record a refinement with record_refinement(replaces, ...)"
                                if source == "refinement" else ""))
        context, trajectory, times = _check_item(context, trajectory, times)
        return self._record(source, None, context, trajectory, times)

    def record_refinement(self, replaces: int, trajectory, context=None, times=None,
                          source: str = "refinement") -> int:
        """Record an item that supersedes the active item ``replaces`` (thesis §3.4).

        The replaced item stays in the log (``Item.replaced_by`` points at the new one); the skill
        replaces its demonstration in place. Returns after the commit, like
        :meth:`record_demonstration`.

        Parameters
        ----------
        replaces : int
            Id of an active item.
        trajectory : array-like, shape (n_samples, n_dims)
            The refined trajectory, as recorded.
        context : array-like, shape (n_context_dims,), optional
            Default: the replaced item's context (stored with the new item).
        times : array-like, shape (n_samples,), optional
        source : {"refinement", "human", "exploration"}

        Returns
        -------
        item_id : int
        """
        if source not in SOURCES:
            raise ValueError(f"Expected source in {SOURCES}, got {source!r}")
        if isinstance(replaces, bool) or not isinstance(replaces, (int, np.integer)):
            raise ValueError(f"Expected replaces to be an item id (int), got {replaces!r}")
        context, trajectory, times = _check_item(context, trajectory, times,
                                                 context_optional=True)
        return self._record(source, int(replaces), context, trajectory, times)

    def undo(self) -> Item | None:
        """Revert the latest record not yet undone, by appending an undo event.

        An undone demonstration leaves the skill; an undone refinement puts the item it had
        replaced back. Repeated calls walk further back. History is kept: the undone item stays
        in the log with ``undone_by`` set.

        Returns
        -------
        Item or None
            The item that was undone, or None if there was nothing to undo (nothing is written).
        """
        with self._lock, self._write() as state:
            if not state.stack:
                return None
            target = state.stack[-1]
            self._insert_undo(state)
        return self.item(target)

    def _insert_undo(self, state, created: str | None = None) -> int:
        """Write one undo event of the latest record not yet undone, in the open write
        transaction, and apply it."""
        target, created = state.stack[-1], created or _now()
        cursor = self._db().execute(
            "INSERT INTO events (kind, created, undoes) VALUES ('undo', ?, ?)",
            (created, target))
        self._apply(state, _Row(cursor.lastrowid, "undo", created, None, None, target))
        return cursor.lastrowid

    def redo(self) -> Item | None:
        """Record again the item the latest undo reverted (walking forward through a run of
        undos); possible until a new item is recorded.

        The item comes back as a new record with its data, source and what it replaced (or
        that item's own redone copy): the log stays append-only and readers that do not know
        about redo replay it as an ordinary record.

        Returns
        -------
        Item or None
            The new item, or None if there is nothing to redo (nothing is written).
        """
        with self._lock, self._write() as state:
            if not state.redo:
                return None
            earlier = self._fetch(state.redo[-1])
            replaces = None if earlier.replaces is None else state.current_id(earlier.replaces)
            item_id = self._insert(state, earlier.source, replaces, earlier.context,
                                   earlier.trajectory, earlier.times)
        return self.item(item_id)

    @property
    def undoable(self) -> int | None:
        """The item :meth:`undo` would revert, or None."""
        with self._lock:
            stack = self._current().stack
            return stack[-1] if stack else None

    @property
    def redoable(self) -> int | None:
        """The item :meth:`redo` would record again, or None."""
        with self._lock:
            redo = self._current().redo
            return redo[-1] if redo else None

    def _record(self, source, replaces, context, trajectory, times) -> int:
        with self._lock, self._write() as state:
            return self._insert(state, source, replaces, context, trajectory, times)

    def _insert(self, state, source, replaces, context, trajectory, times,
                created: str | None = None) -> int:
        """Write one record event in the open write transaction and apply it."""
        if replaces is not None:
            self._check_active(state, replaces, "replaces")
            if context is None:
                context = self._fetch(replaces).context
        if state.n_context_dims is not None:
            if context.shape != (state.n_context_dims,):
                raise ValueError(f"Expected context with shape ({state.n_context_dims},) "
                                 f"like the store's earlier items, got {context.shape}")
            if trajectory.shape[1] != state.n_dims:
                raise ValueError(f"Expected trajectory with shape (n_samples, "
                                 f"{state.n_dims}) like the store's earlier items, got "
                                 f"{trajectory.shape}")
        created = created or _now()
        cursor = self._db().execute(
            "INSERT INTO events (kind, created, source, replaces, n_context_dims, context, "
            "n_samples, n_dims, trajectory, times) "
            "VALUES ('record', ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (created, source, replaces, context.shape[0], _to_blob(context),
             trajectory.shape[0], trajectory.shape[1], _to_blob(trajectory),
             None if times is None else _to_blob(times)))
        row = _Row(cursor.lastrowid, "record", created, source, replaces, None,
                   context=context, trajectory=trajectory, times=times)
        # The skill may still refuse (e.g. a kernel matrix that is not positive definite):
        # then it is unchanged and the transaction rolls back, so nothing is written.
        self._apply(state, row)
        return row.id

    # ------------------------------------------------------------------ reading
    def item(self, item_id: int) -> Item:
        """One item (active or not), with its arrays."""
        with self._lock, self._read():
            state = self._current()
            event = state.events.get(item_id) if isinstance(item_id, (int, np.integer)) else None
            if event is None or event.kind != "record":
                raise KeyError(f"no item {item_id!r} in {self.path}")
            return self._make_item(state, self._fetch(int(item_id)))

    def items(self, active_only: bool = True) -> list[Item]:
        """The items with their arrays.

        Parameters
        ----------
        active_only : bool
            True (default): the items the skill holds now, in skill index order. False: every
            item ever recorded (replaced and undone ones included), in id order.
        """
        with self._lock, self._read():
            state = self._current()
            if active_only:
                return [self._make_item(state, self._fetch(item_id)) for item_id in state.heads]
            rows = self._db().execute(
                f"SELECT {_COLUMNS} FROM events WHERE kind = 'record' AND id <= ? ORDER BY id",
                (state.last_id,))
            return [self._make_item(state, _Row.from_sql(row, self.path)) for row in rows]

    def history(self) -> list[Event]:
        """Every event (records and undos), in the order they were committed."""
        with self._lock:
            return list(self._current().events.values())

    def build_skill(self) -> Skill:
        """A fresh skill rebuilt by replaying the whole log (equal to :attr:`skill`)."""
        with self._lock, self._read():
            return self._replay().skill

    def refresh(self) -> int:
        """Catch up with events other processes committed; returns how many were applied."""
        with self._lock:
            self._db()
            before = 0 if self._state is None else self._state.last_id
            state = self._current()
            return sum(1 for event_id in state.events if event_id > before)

    # ------------------------------------------------------------------ goals
    def goals(self) -> list[Goal]:
        """The goal set: goals added and not removed, in the order they were added ([] for a
        store whose goals were never written)."""
        with self._lock, self._read():
            return self._active_goals()

    @property
    def goals_written(self) -> bool:
        """Whether a goal was ever written (a page then takes its goals from the store)."""
        with self._lock, self._read():
            return self._has_goals_table() and self._db().execute(
                "SELECT EXISTS (SELECT 1 FROM goals)").fetchone()[0] == 1

    def add_goals(self, contexts) -> list[int]:
        """Add goals, all in one transaction, and return their ids (after the commit).

        Parameters
        ----------
        contexts : array-like, shape (n_goals, n_context_dims)
            Finite, of the store's context size; not equal to a goal in the set or to each
            other.
        """
        try:
            ndim = np.ndim(contexts)
        except ValueError:     # ragged
            ndim = None
        if ndim != 2:
            raise ValueError(f"Expected contexts with shape (n_goals, n_context_dims), got "
                             f"{'a ragged sequence' if ndim is None else np.shape(contexts)}")
        contexts = check_contexts(contexts, name="contexts")
        with self._lock, self._write() as state:
            goals = self._active_goals()
            sizes = {g.context.shape[0] for g in goals} | (
                {state.n_context_dims} if state.n_context_dims is not None else set())
            if sizes and sizes != {contexts.shape[1]}:
                raise ValueError(f"Expected contexts with shape (n_goals, {sizes.pop()}) like the "
                                 f"store's items and goals, got {contexts.shape}")
            existing = np.array([g.context for g in goals]).reshape(-1, contexts.shape[1])
            for i, context in enumerate(contexts):
                others = np.vstack([existing, contexts[:i]])
                if len(others) and np.any(np.all(others == context, axis=1)):
                    raise ValueError(f"Expected new goals, got {context.tolist()} twice (or "
                                     f"already in the goal set)")
            for statement in _GOALS_SCHEMA:
                self._db().execute(statement)
            created = _now()
            return [self._db().execute(
                "INSERT INTO goals (kind, created, n_context_dims, context) "
                "VALUES ('add', ?, ?, ?)", (created, len(c), _to_blob(c))).lastrowid
                for c in contexts]

    def remove_goal(self, goal_id: int) -> None:
        """Remove a goal of the set (by appending a 'remove' event; the goal stays in the log)."""
        with self._lock, self._write():
            active = [g.id for g in self._active_goals()]
            if isinstance(goal_id, bool) or goal_id not in active:
                raise ValueError(f"Expected goal_id to be the id of a goal in the set, got "
                                 f"{goal_id!r} (goals: {active})")
            self._db().execute("INSERT INTO goals (kind, created, removes) VALUES "
                               "('remove', ?, ?)", (_now(), int(goal_id)))

    def _has_goals_table(self) -> bool:
        return self._db().execute("SELECT EXISTS (SELECT 1 FROM sqlite_schema WHERE type = "
                                  "'table' AND name = 'goals')").fetchone()[0] == 1

    def _active_goals(self) -> list[Goal]:
        if not self._has_goals_table():
            return []
        with self._sqlite_errors():
            rows = self._db().execute(
                "SELECT id, kind, created, n_context_dims, context, removes FROM goals "
                "ORDER BY id").fetchall()
        goals: dict[int, Goal] = {}
        for id_, kind, created, n_context_dims, context, removes in rows:
            if kind == "add":
                goals[id_] = Goal(id_, created, _from_blob(context, (n_context_dims,)))
            elif goals.pop(removes, None) is None:
                raise StoreError(f"{self.path}: the goal log is inconsistent: event {id_} "
                                 f"removes {removes}, which is not in the goal set")
        return list(goals.values())

    def copy_to(self, path: str | os.PathLike, skill_config: dict | Skill | None = None
                ) -> SkillStore:
        """A new store at ``path`` with this one's whole log, replayed with other settings.

        Every event (records, refinements, undos) and every goal edit is copied in order, with
        the same ids and creation times, in one transaction; only the skill's settings differ
        (e.g. hyperparameters fitted to the data: ``teachable store-fit``). This store is only
        read.

        Parameters
        ----------
        path : str or path-like
            Must not exist yet.
        skill_config : dict or Skill, optional
            Default: this store's settings (a plain copy).

        Raises
        ------
        StoreError
            If ``path`` exists, or the log cannot be replayed with the new settings (e.g. a
            kernel matrix that is not positive definite); then no file is left at ``path``.
        """
        config = self.config if skill_config is None else _check_config(skill_config)
        with self._lock, self._read():
            rows = [_Row.from_sql(row, self.path) for row in self._db().execute(
                f"SELECT {_COLUMNS} FROM events ORDER BY id")]
            goals = (self._db().execute("SELECT id, kind, created, n_context_dims, context, "
                                        "removes FROM goals ORDER BY id").fetchall()
                     if self._has_goals_table() else [])
        target = SkillStore.create(path, config)
        try:
            with target._lock, target._write() as state:
                for row in rows:
                    if row.kind == "record":
                        new_id = target._insert(state, row.source, row.replaces, row.context,
                                                row.trajectory, row.times, created=row.created)
                    else:
                        if not state.stack or state.stack[-1] != row.undoes:
                            raise StoreError(f"{self.path}: event {row.id} undoes {row.undoes}, "
                                             f"which is not the latest event not yet undone")
                        new_id = target._insert_undo(state, created=row.created)
                    if new_id != row.id:   # ids are the commit order: a copy keeps them
                        raise StoreError(f"{self.path}: event ids are not consecutive "
                                         f"({row.id} became {new_id} in the copy)")
                if goals:
                    for statement in _GOALS_SCHEMA:
                        target._db().execute(statement)
                    target._db().executemany(
                        "INSERT INTO goals (id, kind, created, n_context_dims, context, removes) "
                        "VALUES (?, ?, ?, ?, ?, ?)", goals)
        except (StoreError, ValueError, IndexError, np.linalg.LinAlgError) as error:
            target.close()
            for suffix in ("", "-wal", "-shm"):
                Path(f"{path}{suffix}").unlink(missing_ok=True)
            raise StoreError(f"cannot copy {self.path} to {path} with these settings: "
                             f"{error}") from None
        return target

    # ------------------------------------------------------------------ maintenance
    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` or the problems found."""
        with self._lock, self._sqlite_errors():
            return "; ".join(row[0] for row in self._db().execute("PRAGMA integrity_check"))

    def backup(self, path: str | os.PathLike) -> Path:
        """Write a consistent copy of the store to ``path`` (a single file, safe while other
        processes write; for downloads and backups). Returns the path."""
        path = Path(path)
        if path.exists():
            raise StoreError(f"{path} already exists: choose a new file for the backup")
        with self._lock, self._sqlite_errors():
            source = self._db()
            target = sqlite3.connect(path)
            try:
                source.backup(target)
                # A download should be one self-contained file, not a WAL database.
                target.execute("PRAGMA journal_mode = DELETE")
            except BaseException:
                target.close()
                path.unlink(missing_ok=True)
                raise
            target.close()
        return path

    def close(self) -> None:
        """Close the database connection (idempotent)."""
        with self._lock:
            if self._connection is not None:
                self._connection.close()
                self._connection = None

    def __enter__(self) -> SkillStore:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _db(self) -> sqlite3.Connection:
        if self._connection is None:
            raise StoreError(f"the store {self.path} is closed")
        return self._connection

    def _current(self) -> _LogState:
        """The state, caught up with what other connections committed (rebuilt if a failed
        write left it unknown)."""
        with self._read():
            return self._catch_up()

    @contextmanager
    def _read(self) -> Iterator[None]:
        """A read transaction: one consistent snapshot for several SELECTs."""
        connection = self._db()
        if connection.in_transaction:
            yield
            return
        with self._sqlite_errors():
            connection.execute("BEGIN")
            try:
                yield
            finally:
                connection.execute("COMMIT")

    @contextmanager
    def _write(self) -> Iterator[_LogState]:
        """One write transaction: take the write lock, catch up with other writers, yield the
        state; commit if the body returns, roll back (and forget the state) if it raises."""
        connection = self._db()
        committed = None
        with self._sqlite_errors():
            # IMMEDIATE takes the write lock now (waiting up to busy_timeout for another
            # writer); a deferred BEGIN would fail at once with "database is locked" when its
            # read snapshot cannot be upgraded after another process committed.
            connection.execute("BEGIN IMMEDIATE")
            try:
                state = self._catch_up()
                committed = state.last_id
                yield state
                connection.execute("COMMIT")  # the item is on disk when this returns
            except BaseException:
                if connection.in_transaction:
                    try:
                        connection.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
                if self._state is not None and self._state.last_id != committed:
                    self._state = None  # applied to the skill but not committed: rebuild later
                raise

    @contextmanager
    def _sqlite_errors(self) -> Iterator[None]:
        """Turn sqlite3's exceptions into StoreErrors that name the file."""
        try:
            yield
        except sqlite3.OperationalError as error:
            if "locked" in str(error) or "busy" in str(error):
                raise StoreError(f"{self.path} is locked by another process (waited "
                                 f"{self.busy_timeout:g} s): {error}") from None
            raise StoreError(f"{self.path}: {error}") from None
        except sqlite3.DatabaseError as error:
            raise StoreError(f"{self.path}: {error}") from None

    def _catch_up(self) -> _LogState:
        state = self._state
        if state is None:
            state = self._state = self._replay()
            return state
        rows = self._db().execute(f"SELECT {_COLUMNS} FROM events WHERE id > ? ORDER BY id",
                                  (state.last_id,)).fetchall()
        for row in rows:
            try:
                self._apply(state, _Row.from_sql(row, self.path), replaying=True)
            except BaseException:
                self._state = None
                raise
        return state

    def _replay(self) -> _LogState:
        state = _LogState(Skill.from_config(self._config))
        with self._sqlite_errors():
            rows = self._db().execute(f"SELECT {_COLUMNS} FROM events ORDER BY id")
            for row in rows:
                self._apply(state, _Row.from_sql(row, self.path), replaying=True)
        return state

    def _apply(self, state: _LogState, row: _Row, replaying: bool = False) -> None:
        try:
            if not replaying:
                # From here on the state holds an event that is not committed yet: if anything
                # fails before COMMIT, _write forgets the state (it is rebuilt from the log).
                state.last_id = -1
            state.apply(row, self._fetch)
        except StoreError as error:
            raise StoreError(f"{self.path}: the log is inconsistent: {error}") from None
        except (ValueError, IndexError, KeyError, np.linalg.LinAlgError) as error:
            if not replaying:
                raise
            raise StoreError(f"{self.path}: event {row.id} cannot be replayed into the skill "
                             f"({type(error).__name__}: {error})") from None

    def _fetch(self, item_id: int) -> _Row:
        row = self._db().execute(f"SELECT {_COLUMNS} FROM events WHERE id = ?",
                                 (item_id,)).fetchone()
        if row is None or row[1] != "record":
            raise StoreError(f"{self.path}: item {item_id} is missing from the log")
        return _Row.from_sql(row, self.path)

    def _check_active(self, state: _LogState, item_id, name: str) -> None:
        event = state.events.get(item_id)
        if event is None or event.kind != "record":
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id!r} "
                             f"(active items: {list(state.heads)})")
        if item_id in state.undone_by:
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id}, "
                             f"which was undone by event {state.undone_by[item_id]}")
        if item_id in state.replaced_by:
            newer = state.replaced_by[item_id]
            raise ValueError(f"Expected {name} to be the id of an active item, got {item_id}, "
                             f"which was replaced by item {newer}: refine item {newer} instead")

    def _make_item(self, state: _LogState, row: _Row) -> Item:
        return Item(id=row.id, source=row.source, created=row.created, context=row.context,
                    trajectory=row.trajectory, times=row.times, replaces=row.replaces,
                    replaced_by=state.replaced_by.get(row.id),
                    undone_by=state.undone_by.get(row.id))


_CONSTRUCT = object()


# ---------------------------------------------------------------------------- helpers
def _connect(path: Path) -> sqlite3.Connection:
    # mode=rw: never create a file by accident (a typo in a path must not give an empty store).
    uri = path.resolve().as_uri() + "?mode=rw"
    connection = sqlite3.connect(uri, uri=True, isolation_level=None,
                                 timeout=SkillStore.busy_timeout, check_same_thread=False)
    connection.execute(f"PRAGMA busy_timeout = {int(SkillStore.busy_timeout * 1000)}")
    return connection


def _set_pragmas(connection: sqlite3.Connection) -> None:
    # WAL: a commit appends to the -wal file; readers never block the writer, and a crash at
    # any point leaves the last committed state recoverable (the WAL is replayed up to the last
    # valid commit frame on the next open).
    mode = connection.execute("PRAGMA journal_mode = WAL").fetchone()[0]
    if mode.lower() != "wal":
        raise StoreError(f"SQLite refused WAL journal mode (got {mode!r})")
    # synchronous=FULL: fsync the WAL at every commit, so an acknowledged item survives a power
    # cut or an OS crash too, not only a killed process. NORMAL in WAL mode would also survive
    # SIGKILL (the commit is in the WAL file, in the OS cache) but may lose the last commits on
    # power loss. One fsync (a few ms) per demonstration is nothing next to the seconds a human
    # takes to give one, and the acknowledgment is a promise to that human.
    connection.execute("PRAGMA synchronous = FULL")
    connection.execute("PRAGMA foreign_keys = ON")


def _check_identity(connection: sqlite3.Connection, path: Path) -> dict:
    """Refuse files that are not teachable stores of this format; return the meta table."""
    application_id = connection.execute("PRAGMA application_id").fetchone()[0]
    if application_id != APPLICATION_ID:
        tables = [row[0] for row in connection.execute(
            "SELECT name FROM sqlite_schema WHERE type = 'table' ORDER BY name")]
        what = (f"an SQLite database with tables {tables}" if tables
                else "an empty SQLite database")
        raise StoreError(f"{path} is not a teachable skill store: it is {what} "
                         f"(application_id {application_id:#x}, expected {APPLICATION_ID:#x})")
    version = connection.execute("PRAGMA user_version").fetchone()[0]
    if version != FORMAT_VERSION:
        newer = " (written by a newer teachable: upgrade)" if version > FORMAT_VERSION else ""
        raise StoreError(f"{path} is a teachable skill store of format version {version}; this "
                         f"teachable reads version {FORMAT_VERSION}{newer}")
    try:
        meta = dict(connection.execute("SELECT key, value FROM meta"))
        config = json.loads(meta["skill_config"])
        if meta.get("format_version") != str(FORMAT_VERSION):
            raise ValueError(f"meta format_version {meta.get('format_version')!r}")
        Skill.from_config(config)
    except (sqlite3.DatabaseError, KeyError, ValueError, TypeError) as error:
        raise StoreError(f"{path} is a damaged teachable skill store: its settings are "
                         f"unreadable ({type(error).__name__}: {error})") from None
    return meta


def _check_config(skill_config: dict | Skill) -> dict:
    if isinstance(skill_config, Skill):
        if len(skill_config):
            raise ValueError("Expected an empty Skill (or Skill.get_config()) as skill_config, "
                             f"got a skill with {len(skill_config)} demonstrations: record them "
                             f"with record_demonstration")
        skill_config = skill_config.get_config()
    if not isinstance(skill_config, dict):
        raise ValueError(f"Expected skill_config to be a dict from Skill.get_config() or a Skill, "
                         f"got {type(skill_config).__name__}")
    try:
        config = json.loads(json.dumps(skill_config, allow_nan=False))
        Skill.from_config(config)
    except (TypeError, ValueError, KeyError) as error:
        raise ValueError(f"Expected skill_config to be a JSON-able dict from Skill.get_config(), "
                         f"got one that fails: {type(error).__name__}: {error}") from None
    return config


def _check_item(context, trajectory, times, context_optional: bool = False):
    context = None if (context is None and context_optional) else check_context(context)
    trajectory = check_trajectory(trajectory)
    if times is not None:
        times = check_times(times, trajectory.shape[0])
    return context, trajectory, times
