"""The facade: :class:`SkillStore`, a skill kept in sync with its append-only log."""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..skill import Skill
from . import _chain, _goals
from ._checks import at_position, check_config, check_item, check_shapes
from ._copy import CopiesMixin
from ._database import BUSY_TIMEOUT, Database, create_file
from ._log import LogState, Row
from ._records import Event, Item, StoreError
from ._schema import EVENT_COLUMNS, FORMAT_VERSION, SCHEMA, SOURCES, now, to_blob

__all__ = ["SkillStore"]

_CONSTRUCT = object()
_NO_LIMIT = 2**62


class SkillStore(_goals.GoalSetMixin, CopiesMixin):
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
    busy_timeout: float = BUSY_TIMEOUT

    def __init__(self, database: Database, meta: dict, *, _token: object = None) -> None:
        if _token is not _CONSTRUCT:
            raise TypeError("use SkillStore.create(path, skill_config) or SkillStore.open(path)")
        self._database = database
        self.path = database.path
        self._meta = meta
        self._config = json.loads(meta["skill_config"])
        self._state: LogState | None = None
        self._limits = {"events": _NO_LIMIT, "goals": _NO_LIMIT}
        #: Whether writes are refused (opened with ``recover=True``).
        self.read_only = False
        #: What checking the checksums found on open (:class:`Verification`).
        self.verification = _chain.Verification(chained=False)

    # ------------------------------------------------------------------ opening
    @classmethod
    def create(cls, path: str | os.PathLike, skill_config: dict | Skill,
               fill: Callable[[SkillStore], None] | None = None) -> SkillStore:
        """Create a new store for a skill with the given settings.

        The file is built under a temporary name beside ``path`` and moved into place once
        complete: a failure, or a process killed meanwhile, leaves no store at ``path``.

        Parameters
        ----------
        path : str or path-like
            Must not exist yet (a store is never overwritten).
        skill_config : dict or Skill
            :meth:`Skill.get_config` of the skill to teach, or an empty ``Skill``.
        fill : callable, optional
            ``fill(store)`` records the store's first contents (e.g. an import's items with
            :meth:`record_demonstrations`) before it appears at ``path``; if it raises, no
            store is created and its exception is raised again.

        Raises
        ------
        StoreError
            If the file exists or cannot be created.
        ValueError
            If ``skill_config`` does not describe a skill.
        """
        path = Path(path)
        config = check_config(skill_config)
        from .. import __version__
        from ._publish import build_and_publish

        meta = [("format_version", str(FORMAT_VERSION)),
                ("skill_config", json.dumps(config, sort_keys=True)),
                ("created", now()), ("created_by", f"teachable {__version__}")]
        return build_and_publish(cls, path, lambda at: create_file(at, meta, SCHEMA, path),
                                 fill)

    @classmethod
    def open(cls, path: str | os.PathLike, *, check: bool = True,
             recover: bool = False) -> SkillStore:
        """Open an existing store, check its checksums and rebuild its skill from the log.

        Parameters
        ----------
        path : str or path-like
        check : bool
            Run SQLite's ``PRAGMA quick_check`` first (reads the whole file once; default True).
        recover : bool
            Open read-only, and if records are damaged, only the log before the first damaged
            one (:attr:`verification` says what is damaged). Default False: a damaged store
            raises :class:`StoreError`.

        Raises
        ------
        StoreError
            If the file is missing, is not an SQLite database, is an SQLite database of another
            application, has another format version, or is damaged.
        """
        from ._opening import open_store

        return open_store(cls, Path(path), check=check, recover=recover)

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> dict:
        """The skill's settings (a copy of what :meth:`Skill.get_config` gave at creation)."""
        return json.loads(json.dumps(self._config))

    @property
    def lock(self):
        """The (re-entrant) lock every method of this store holds while it runs."""
        return self._database.lock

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
        with self.lock:
            return self._current().skill

    @property
    def item_ids(self) -> tuple[int, ...]:
        """Ids of the active items, in the skill's index order (``skill.demonstrations[i]`` is
        item ``item_ids[i]``)."""
        with self.lock:
            return tuple(self._current().heads)

    def skill_index(self, item_id: int) -> int:
        """Index in :attr:`skill` of an active item."""
        with self.lock:
            state = self._current()
            state.check_active(item_id, "item_id")
            return state.index_of(item_id)

    @property
    def n_context_dims(self) -> int | None:
        """Context size, fixed by the first item ever recorded (None before)."""
        with self.lock:
            return self._current().n_context_dims

    @property
    def n_dims(self) -> int | None:
        """Trajectory dimensions, fixed by the first item ever recorded (None before)."""
        with self.lock:
            return self._current().n_dims

    def __len__(self) -> int:
        """Number of active items."""
        with self.lock:
            return len(self._current().heads)

    def __repr__(self) -> str:
        if self._database.closed:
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
        return self.record_demonstrations([(context, trajectory, times)], source)[0]

    def record_demonstrations(self, items: Iterable[tuple], source: str = "human"
                              ) -> list[int]:
        """Record several new items in one transaction: all of them or none.

        Parameters
        ----------
        items : iterable of (context, trajectory, times)
            Each as :meth:`record_demonstration` takes them (``times`` may be None).
        source : {"human", "exploration"}

        Returns
        -------
        item_ids : list of int
            In the order of ``items``, after the one commit.

        Raises
        ------
        ValueError
            If any item is refused (by its checks or by the skill, e.g. a kernel matrix that
            is not positive definite); with several items the message starts with the
            refused one's position. Nothing is written then.
        """
        if source not in ("human", "exploration"):
            raise ValueError(f"Expected source 'human' or 'exploration', got {source!r}"
                             + ("; record a refinement with record_refinement(replaces, ...)"
                                if source == "refinement" else ""))
        items = list(items)
        checked = [at_position(len(items), index, check_item, *item)
                   for index, item in enumerate(items)]
        with self.lock, self._write() as state:
            return [at_position(len(items), index, self._insert, state, source, None, *item)
                    for index, item in enumerate(checked)]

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
        context, trajectory, times = check_item(context, trajectory, times,
                                                 context_optional=True)
        with self.lock, self._write() as state:
            return self._insert(state, source, int(replaces), context, trajectory, times)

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
        with self.lock, self._write() as state:
            if not state.stack:
                return None
            target = state.stack[-1]
            self._insert_undo(state)
        return self.item(target)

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
        with self.lock, self._write() as state:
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
        with self.lock:
            stack = self._current().stack
            return stack[-1] if stack else None

    @property
    def redoable(self) -> int | None:
        """The item :meth:`redo` would record again, or None."""
        with self.lock:
            redo = self._current().redo
            return redo[-1] if redo else None

    def _insert(self, state: LogState, source, replaces, context, trajectory, times,
                created: str | None = None) -> int:
        """Write one record event in the open write transaction and apply it."""
        if replaces is not None:
            state.check_active(replaces, "replaces")
            if context is None:
                context = self._fetch(replaces).context
        check_shapes(state, context, trajectory)
        created = created or now()
        cursor = self._db().execute(
            "INSERT INTO events (kind, created, source, replaces, n_context_dims, context, "
            "n_samples, n_dims, trajectory, times) "
            "VALUES ('record', ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (created, source, replaces, context.shape[0], to_blob(context),
             trajectory.shape[0], trajectory.shape[1], to_blob(trajectory),
             None if times is None else to_blob(times)))
        _chain.append(self._db(), "events", cursor.lastrowid)
        row = Row(cursor.lastrowid, "record", created, source, replaces, None,
                  context=context, trajectory=trajectory, times=times)
        # The skill may still refuse (e.g. a kernel matrix that is not positive definite):
        # then it is unchanged and the transaction rolls back, so nothing is written.
        self._apply(state, row)
        return row.id

    def _insert_undo(self, state: LogState, created: str | None = None) -> int:
        """Write one undo event of the latest record not yet undone, in the open write
        transaction, and apply it."""
        target, created = state.stack[-1], created or now()
        cursor = self._db().execute(
            "INSERT INTO events (kind, created, undoes) VALUES ('undo', ?, ?)",
            (created, target))
        _chain.append(self._db(), "events", cursor.lastrowid)
        self._apply(state, Row(cursor.lastrowid, "undo", created, None, None, target))
        return cursor.lastrowid

    # ------------------------------------------------------------------ reading
    def item(self, item_id: int) -> Item:
        """One item (active or not), with its arrays."""
        with self.lock, self._database.read():
            state = self._current()
            event = state.events.get(item_id) if isinstance(item_id, (int, np.integer)) else None
            if event is None or event.kind != "record":
                raise KeyError(f"no item {item_id!r} in {self.path}")
            return state.make_item(self._fetch(int(item_id)))

    def items(self, active_only: bool = True) -> list[Item]:
        """The items with their arrays.

        Parameters
        ----------
        active_only : bool
            True (default): the items the skill holds now, in skill index order. False: every
            item ever recorded (replaced and undone ones included), in id order.
        """
        with self.lock, self._database.read():
            state = self._current()
            if active_only:
                return [state.make_item(self._fetch(item_id)) for item_id in state.heads]
            return [state.make_item(row) for row in self._rows(0, state.last_id, records=True)]

    def history(self) -> list[Event]:
        """Every event (records and undos), in the order they were committed."""
        with self.lock:
            return list(self._current().events.values())

    def build_skill(self) -> Skill:
        """A fresh skill rebuilt by replaying the whole log (equal to :attr:`skill`)."""
        with self.lock, self._database.read():
            return self._replay().skill

    def refresh(self) -> int:
        """Catch up with events other processes committed; returns how many were applied."""
        with self.lock:
            self._db()
            before = 0 if self._state is None else self._state.last_id
            state = self._current()
            return sum(1 for event_id in state.events if event_id > before)

    def close(self) -> None:
        """Close the database connection (idempotent)."""
        self._database.close()

    def __enter__(self) -> SkillStore:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _db(self) -> sqlite3.Connection:
        return self._database.connection()

    def _current(self) -> LogState:
        """The state, caught up with what other connections committed (rebuilt if a failed
        write left it unknown)."""
        with self._database.read():
            return self._catch_up()

    @contextmanager
    def _write(self) -> Iterator[LogState]:
        """One write transaction: take the write lock, catch up with other writers, yield the
        state; commit if the body returns, roll back (and forget the state) if it raises."""
        if self.read_only:
            raise StoreError(f"{self.path} was opened read-only (recover=True): nothing can "
                             f"be recorded through this SkillStore")
        committed = None
        try:
            with self._database.write():
                state = self._catch_up()
                committed = state.last_id
                yield state
        except BaseException:
            if self._state is not None and self._state.last_id != committed:
                self._state = None  # applied to the skill but not committed: rebuild later
            raise

    def _rows(self, after: int, upto: int = _NO_LIMIT, records: bool = False) -> list[Row]:
        """The event rows with ids in (after, upto], within the readable part of the log
        (only records if ``records``)."""
        upto = min(upto, self._limits["events"])
        kind = "AND kind = 'record'" if records else ""
        with self._database.errors():
            rows = self._db().execute(f"SELECT {EVENT_COLUMNS} FROM events WHERE id > ? AND "
                                      f"id <= ? {kind} ORDER BY id", (after, upto)).fetchall()
        return [Row.from_sql(row, self.path) for row in rows]

    def _catch_up(self) -> LogState:
        state = self._state
        if state is None:
            state = self._state = self._replay()
            return state
        for row in self._rows(state.last_id):
            try:
                self._apply(state, row, replaying=True)
            except BaseException:
                self._state = None
                raise
        return state

    def _replay(self) -> LogState:
        from .._config import parse_skill_config

        state = LogState(Skill.from_config(parse_skill_config(self._meta["skill_config"])))
        for row in self._rows(0):
            self._apply(state, row, replaying=True)
        return state

    def _apply(self, state: LogState, row: Row, replaying: bool = False) -> None:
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

    def _fetch(self, item_id: int) -> Row:
        row = self._db().execute(f"SELECT {EVENT_COLUMNS} FROM events WHERE id = ?",
                                 (item_id,)).fetchone()
        if row is None or row[1] != "record" or item_id > self._limits["events"]:
            raise StoreError(f"{self.path}: item {item_id} is missing from the log")
        return Row.from_sql(row, self.path)
