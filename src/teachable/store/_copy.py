"""Copies of a store: the whole log replayed with other settings, and single-file backups."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

import numpy as np

from . import _goals
from ._event_log import EventLog
from ._publish import publish_store
from ._records import StoreError

__all__ = ["copy_log", "backup_log"]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def copy_log(source: EventLog, path: Path, config: dict, fit: dict | None = None) -> None:
    """A new store at ``path`` with ``source``'s whole log (same ids and times, goals too)
    replayed with the settings ``config``, and with ``fit`` (fitted hyperparameters) recorded
    as its last event, all in one transaction (:meth:`SkillStore.copy_to`)."""
    if _same_file(source.path, path):
        raise StoreError(f"cannot copy {source.path} onto itself: choose a new file for the "
                         f"copy (a store is never overwritten)")
    with source.lock, source.database.read():
        rows = source.rows(0)
        goals = _goals.goal_rows(source.connection(), source.limits["goals"])

    def replay(target: EventLog) -> None:
        try:
            with target.lock, target.write() as state:
                for row in rows:
                    _replay_row(source, target, state, row)
                _goals.copy_goal_rows(target.connection(), goals)
                if fit is not None:
                    target.insert_fit(state, fit)
        except (StoreError, ValueError, IndexError, np.linalg.LinAlgError) as error:
            raise StoreError(f"cannot copy {source.path} to {path} with these settings: "
                             f"{error}") from None

    # Built under a temporary name: a copy killed meanwhile leaves no store at ``path``.
    publish_store(path, config, replay)


def _replay_row(source: EventLog, target: EventLog, state, row) -> None:
    """Write ``row`` of ``source``'s log into ``target`` in its open transaction, same id."""
    if row.kind == "record":
        new_id = target.insert_record(state, row.source, row.replaces, row.context,
                                      row.trajectory, row.times, row.noise_scale,
                                      created=row.created)
    elif row.kind == "fit":
        new_id = target.insert_fit(state, row.fitted, created=row.created)
    else:
        if not state.stack or state.stack[-1] != row.undoes:
            raise StoreError(f"{source.path}: event {row.id} undoes {row.undoes}, which is not "
                             f"the latest event not yet undone")
        new_id = target.insert_undo(state, created=row.created)
    if new_id != row.id:   # ids are the commit order: a copy keeps them
        raise StoreError(f"{source.path}: event ids are not consecutive ({row.id} became "
                         f"{new_id} in the copy)")


def backup_log(log: EventLog, path: Path) -> Path:
    """:meth:`SkillStore.backup`: a consistent single-file copy at ``path``."""
    if path.exists():
        raise StoreError(f"{path} already exists: choose a new file for the backup")
    with log.lock:
        source = log.connection()
        try:
            target = sqlite3.connect(path)
        except sqlite3.Error as error:
            raise StoreError(_write_error(path, error)) from None
        try:
            source.backup(target)
            # A download should be one self-contained file, not a WAL database.
            target.execute("PRAGMA journal_mode = DELETE")
        except sqlite3.Error as error:
            target.close()
            path.unlink(missing_ok=True)
            raise StoreError(_write_error(path, error)) from None
        except BaseException:
            target.close()
            path.unlink(missing_ok=True)
            raise
        target.close()
    return path


def _write_error(path: Path, error: sqlite3.Error) -> str:
    """Name the file that could not be written, and its folder (a full disk or TMPDIR)."""
    return (f"cannot write the copy {path} (in {path.parent}): {error}; is that folder full "
            f"or not writable? (a download's copy goes to TMPDIR)")
