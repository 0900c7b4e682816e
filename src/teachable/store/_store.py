"""The facade: :class:`SkillStore`, a skill kept in sync with its append-only log."""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from .._validation import check_bool, describe_value
from ..skill import Skill
from . import _chain, _recording
from ._checks import check_config, check_fit
from ._copy import backup_log, copy_log
from ._database import BUSY_TIMEOUT
from ._event_log import EventLog
from ._goals import GoalSet
from ._opening import open_log
from ._publish import publish_store
from ._records import Event, Goal, Item

__all__ = ["SkillStore"]

_CONSTRUCT = object()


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
    busy_timeout: float = BUSY_TIMEOUT

    def __init__(self, log: EventLog, *, _token: object = None) -> None:
        if _token is not _CONSTRUCT:
            raise TypeError("use SkillStore.create(path, skill_config) or SkillStore.open(path)")
        self._log = log
        self._goals = GoalSet(log)
        self.path = log.path

    @property
    def read_only(self) -> bool:
        """Whether writes are refused (opened with ``recover=True``)."""
        return self._log.read_only

    @property
    def verification(self) -> _chain.Verification:
        """What checking the checksums found on open (:class:`Verification`)."""
        return self._log.verification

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
            If ``skill_config`` does not describe a skill, or ``fill`` is neither None nor
            callable (nothing is created then).
        """
        path = Path(path)
        if fill is not None and not callable(fill):
            raise ValueError(f"Expected fill to be a callable fill(store) or None, got "
                             f"{describe_value(fill)}")
        config = check_config(skill_config)
        publish_store(path, config, None if fill is None
                      else lambda log: fill(cls(log, _token=_CONSTRUCT)))
        return cls.open(path)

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
        ValueError
            If ``check`` or ``recover`` is not True or False.
        """
        check, recover = check_bool(check, "check"), check_bool(recover, "recover")
        return cls(open_log(Path(path), check=check, recover=recover,
                            busy_timeout=cls.busy_timeout), _token=_CONSTRUCT)

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> dict:
        """The skill's settings (a copy of what :meth:`Skill.get_config` gave at creation; the
        fits recorded since are events of the log, :meth:`history`)."""
        return self._log.config

    @property
    def lock(self):
        """The (re-entrant) lock every method of this store holds while it runs."""
        return self._log.lock

    @property
    def meta(self) -> dict:
        """The ``meta`` table: ``format_version``, ``created`` (UTC), ``created_by``,
        ``skill_config`` (JSON text)."""
        return dict(self._log.meta)

    @property
    def skill(self) -> Skill:
        """The live skill, caught up with the log (also with other processes' writes).

        The store updates this object as items are recorded; treat it as read-only (record
        through the store) and use :meth:`build_skill` for an independent copy. When other
        threads record through the same store, hold :attr:`lock` while using the skill
        (``with store.lock: store.skill.predict(c)``) so that it does not change meanwhile.
        """
        with self.lock:
            return self._log.current().skill

    @property
    def item_ids(self) -> tuple[int, ...]:
        """Ids of the active items, in the skill's index order (``skill.demonstrations[i]`` is
        item ``item_ids[i]``)."""
        with self.lock:
            return tuple(self._log.current().heads)

    def skill_index(self, item_id: int) -> int:
        """Index in :attr:`skill` of an active item."""
        with self.lock:
            state = self._log.current()
            state.check_active(item_id, "item_id")
            return state.index_of(item_id)

    @property
    def n_context_dims(self) -> int | None:
        """Context size, fixed by the first item ever recorded (None before)."""
        with self.lock:
            return self._log.current().n_context_dims

    @property
    def n_dims(self) -> int | None:
        """Trajectory dimensions, fixed by the first item ever recorded (None before)."""
        with self.lock:
            return self._log.current().n_dims

    def __len__(self) -> int:
        """Number of active items."""
        with self.lock:
            return len(self._log.current().heads)

    def __repr__(self) -> str:
        if self._log.database.closed:
            return f"SkillStore({str(self.path)!r}, closed)"
        state = self._log.current()
        return (f"SkillStore({str(self.path)!r}, {len(state.heads)} active items, "
                f"{len(state.events)} events)")

    # ------------------------------------------------------------------ recording
    def record_demonstration(self, context, trajectory, times=None, source: str = "human",
                             noise_scale: float = 1.0) -> int:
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
        noise_scale : float
            The item's multiplier of sigma_s^2 (> 0; a learn rule may make a self-explored
            sample count for less, :mod:`teachable.teaching.learn_rules`).

        Returns
        -------
        item_id : int
        """
        return self.record_demonstrations([(context, trajectory, times, noise_scale)],
                                          source)[0]

    def record_demonstrations(self, items: Iterable[tuple], source: str = "human"
                              ) -> list[int]:
        """Record several new items in one transaction: all of them or none.

        Parameters
        ----------
        items : iterable of (context, trajectory, times) or (context, trajectory, times,
                noise_scale)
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
        return _recording.record_items(self._log, items, source)

    def record_refinement(self, replaces: int, trajectory, context=None, times=None,
                          source: str = "refinement", noise_scale: float | None = None) -> int:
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
        noise_scale : float, optional
            Default: the replaced item's (stored with the new item).

        Returns
        -------
        item_id : int
        """
        return _recording.record_refinement(self._log, replaces, trajectory, context, times,
                                            source, noise_scale)

    def undo(self) -> Item | None:
        """Revert the latest record not yet undone, by appending an undo event.

        An undone demonstration leaves the skill; an undone refinement puts the item it had
        replaced back. Repeated calls walk further back. History is kept: the undone item stays
        in the log with ``undone_by`` set. A fit is not undone (record another fit instead).

        Returns
        -------
        Item or None
            The item that was undone, or None if there was nothing to undo (nothing is written).
        """
        target = _recording.undo(self._log)
        return None if target is None else self.item(target)

    def redo(self) -> Item | None:
        """Record again the item the latest undo reverted (walking forward through a run of
        undos); possible until a new item is recorded.

        The item comes back as a new record with its data, source, noise scale and what it
        replaced (or that item's own redone copy): the log stays append-only and readers that
        do not know about redo replay it as an ordinary record.

        Returns
        -------
        Item or None
            The new item, or None if there is nothing to redo (nothing is written).
        """
        item_id = _recording.redo(self._log)
        return None if item_id is None else self.item(item_id)

    @property
    def undoable(self) -> int | None:
        """The item :meth:`undo` would revert, or None."""
        with self.lock:
            stack = self._log.current().stack
            return stack[-1] if stack else None

    @property
    def redoable(self) -> int | None:
        """The item :meth:`redo` would record again, or None."""
        with self.lock:
            redo = self._log.current().redo
            return redo[-1] if redo else None

    # ------------------------------------------------------------------ fits
    def record_fit(self, fitted: Skill | dict | None = None) -> int:
        """Record fitted hyperparameters as a fit event and use them in :attr:`skill`; returns
        the event's id after the commit.

        From this event on the log is replayed with them (a reopened store's skill predicts
        as the fitted one did), until a later fit. One transaction: the store holds the old
        fit or the new one, never part of it.

        Parameters
        ----------
        fitted : Skill or dict, optional
            A skill of this store's settings after :meth:`Skill.fit_hyperparameters` (e.g.
            ``store.build_skill()`` fitted), its :meth:`Skill.get_config`, or that config's
            ``"fitted"`` part. Default: :attr:`skill` itself, fitted in place.

        Raises
        ------
        ValueError
            If ``fitted`` holds no fit, is a skill of other settings, or the skill refuses the
            hyperparameters (a kernel matrix that is not positive definite); nothing is
            written then.
        """
        return _recording.record_fit(self._log, fitted)

    def fit_hyperparameters(self, fit_noise: bool = True, n_restarts: int = 0,
                            random_state: int | np.random.Generator | None = None, *,
                            fit_promp_noise: bool = True) -> int:
        """Fit the hyperparameters to the active items (:meth:`Skill.fit_hyperparameters` on
        :meth:`build_skill`, with these arguments) and record the fit (:meth:`record_fit`);
        returns the fit event's id. Items other processes record during the fit are not in it.
        """
        with self.lock:
            skill = self.build_skill()
            skill.fit_hyperparameters(fit_noise, n_restarts, random_state,
                                      fit_promp_noise=fit_promp_noise)
            return self.record_fit(skill)

    # ------------------------------------------------------------------ reading
    def item(self, item_id: int) -> Item:
        """One item (active or not), with its arrays.

        Raises
        ------
        ValueError
            If ``item_id`` is not an int, or not the id of an item of this store (an unknown
            id, or the id of an undo or a fit event), as :meth:`skill_index` for an item that
            is not active.
        """
        if isinstance(item_id, (bool, np.bool_)) or not isinstance(item_id, (int, np.integer)):
            raise ValueError(f"Expected item_id to be an item id (int), got "
                             f"{describe_value(item_id)}")
        with self.lock, self._log.database.read():
            state = self._log.current()
            event = state.events.get(item_id)
            if event is None or event.kind != "record":
                kind = ("" if event is None
                        else f" (an event of kind {event.kind!r}, not a record)")
                raise ValueError(f"Expected item_id to be the id of an item recorded in "
                                 f"{self.path}, got {item_id}{kind}")
            return state.make_item(self._log.fetch(int(item_id)))

    def items(self, active_only: bool = True) -> list[Item]:
        """The items with their arrays.

        Parameters
        ----------
        active_only : bool
            True (default): the items the skill holds now, in skill index order. False: every
            item ever recorded (replaced and undone ones included), in id order.

        Raises
        ------
        ValueError
            If ``active_only`` is not True or False.
        """
        active_only = check_bool(active_only, "active_only")
        with self.lock, self._log.database.read():
            state = self._log.current()
            if active_only:
                return [state.make_item(self._log.fetch(item_id)) for item_id in state.heads]
            return [state.make_item(row)
                    for row in self._log.rows(0, state.last_id, records=True)]

    def history(self) -> list[Event]:
        """Every event (records, undos and fits), in the order they were committed."""
        with self.lock:
            return list(self._log.current().events.values())

    def build_skill(self) -> Skill:
        """A fresh skill rebuilt by replaying the whole log (equal to :attr:`skill`)."""
        with self.lock, self._log.database.read():
            return self._log.replay().skill

    def refresh(self) -> int:
        """Catch up with events other processes committed; returns how many were applied."""
        with self.lock:
            self._log.connection()
            before = self._log.known_events()
            state = self._log.current()
            return sum(1 for event_id in state.events if event_id > before)

    # ------------------------------------------------------------------ goals
    def goals(self) -> list[Goal]:
        """The goal set: goals added and not removed, in the order they were added ([] for a
        store whose goals were never written)."""
        return self._goals.goals()

    @property
    def goals_written(self) -> bool:
        """Whether a goal was ever written (a page then takes its goals from the store)."""
        return self._goals.written()

    def add_goals(self, contexts) -> list[int]:
        """Add goals, all in one transaction, and return their ids (after the commit).

        Parameters
        ----------
        contexts : array-like, shape (n_goals, n_context_dims)
            Finite, of the store's context size; not equal to a goal in the set or to each
            other.
        """
        return self._goals.add(contexts)

    def remove_goal(self, goal_id: int) -> None:
        """Remove a goal of the set (by appending a 'remove' event; the goal stays in the log)."""
        self._goals.remove(goal_id)

    # ------------------------------------------------------------------ copies and checks
    def copy_to(self, path: str | os.PathLike, skill_config: dict | Skill | None = None, *,
                fit: Skill | dict | None = None) -> SkillStore:
        """A new store at ``path`` with this one's whole log, replayed with other settings.

        Every event (records, refinements, undos, fits) and every goal edit is copied in order,
        with the same ids and creation times, in one transaction; only the skill's settings
        differ (e.g. hyperparameters fitted to the data: ``teachable store-fit --out``). This
        store is only read.

        Parameters
        ----------
        path : str or path-like
            Must not exist yet, and not be this store.
        skill_config : dict or Skill, optional
            Default: this store's settings (a plain copy).
        fit : Skill or dict, optional
            Fitted hyperparameters (as :meth:`record_fit` takes them) recorded as the copy's
            last event, in the same transaction.

        Raises
        ------
        StoreError
            If ``path`` exists, or the log cannot be replayed with the new settings (e.g. a
            kernel matrix that is not positive definite); then no file is left at ``path``.
        """
        config = self.config if skill_config is None else check_config(skill_config)
        with self.lock:
            settings = None if fit is None else check_fit(fit, self._log.current().skill)
        copy_log(self._log, Path(path), config, settings)
        return type(self).open(path)

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` or the problems found."""
        with self.lock, self._log.database.errors():
            return "; ".join(row[0] for row in self._db().execute("PRAGMA integrity_check"))

    def verify(self) -> _chain.Verification:
        """Check every record against its checksum now (as :meth:`open` did): what is damaged."""
        with self.lock, self._log.database.read():
            return _chain.verify(self._db())

    def backup(self, path: str | os.PathLike) -> Path:
        """Write a consistent copy of the store to ``path`` (a single file, safe while other
        processes write; for downloads and backups). Returns the path."""
        return backup_log(self._log, Path(path))

    def close(self) -> None:
        """Close the database connection (idempotent)."""
        self._log.database.close()

    def __enter__(self) -> SkillStore:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _db(self) -> sqlite3.Connection:
        """The SQLite connection (for tools that set its pragmas or read it directly)."""
        return self._log.connection()

