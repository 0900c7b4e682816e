"""Copies of a store: the whole log replayed with other settings, and single-file backups."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import _chain, _goals
from ._checks import check_config
from ._records import StoreError

if TYPE_CHECKING:
    from ..skill import Skill
    from ._store import SkillStore

__all__ = ["CopiesMixin", "copy_store", "backup_store"]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def copy_store(store: SkillStore, path: Path, config: dict) -> SkillStore:
    """:meth:`SkillStore.copy_to`: a new store at ``path`` with ``store``'s whole log (same ids
    and times, goals too) replayed with the settings ``config``."""
    if _same_file(store.path, path):
        raise StoreError(f"cannot copy {store.path} onto itself: choose a new file for the copy "
                         f"(a store is never overwritten)")
    with store.lock, store._database.read():
        rows = store._rows(0)
        goals = _goals.goal_rows(store._db(), store._limits["goals"])

    def replay(target: SkillStore) -> None:
        try:
            with target.lock, target._write() as state:
                for row in rows:
                    _replay_row(store, target, state, row)
                _goals.copy_goal_rows(target._db(), goals)
        except (StoreError, ValueError, IndexError, np.linalg.LinAlgError) as error:
            raise StoreError(f"cannot copy {store.path} to {path} with these settings: "
                             f"{error}") from None

    # Built under a temporary name: a copy killed meanwhile leaves no store at ``path``.
    return type(store).create(path, config, fill=replay)


def _replay_row(store: SkillStore, target: SkillStore, state, row) -> None:
    """Write ``row`` of ``store``'s log into ``target`` in its open transaction, same id."""
    if row.kind == "record":
        new_id = target._insert(state, row.source, row.replaces, row.context, row.trajectory,
                                row.times, created=row.created)
    else:
        if not state.stack or state.stack[-1] != row.undoes:
            raise StoreError(f"{store.path}: event {row.id} undoes {row.undoes}, which is not "
                             f"the latest event not yet undone")
        new_id = target._insert_undo(state, created=row.created)
    if new_id != row.id:   # ids are the commit order: a copy keeps them
        raise StoreError(f"{store.path}: event ids are not consecutive ({row.id} became "
                         f"{new_id} in the copy)")


def backup_store(store: SkillStore, path: Path) -> Path:
    """:meth:`SkillStore.backup`: a consistent single-file copy at ``path``."""
    if path.exists():
        raise StoreError(f"{path} already exists: choose a new file for the backup")
    with store.lock:
        source = store._db()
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


class CopiesMixin:
    """Copies and checks of a :class:`SkillStore` (copy_to, backup, integrity_check, verify)."""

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
            Must not exist yet, and not be this store.
        skill_config : dict or Skill, optional
            Default: this store's settings (a plain copy).

        Raises
        ------
        StoreError
            If ``path`` exists, or the log cannot be replayed with the new settings (e.g. a
            kernel matrix that is not positive definite); then no file is left at ``path``.
        """
        return copy_store(self, Path(path), self.config if skill_config is None
                          else check_config(skill_config))

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` or the problems found."""
        with self.lock, self._database.errors():
            return "; ".join(row[0] for row in self._db().execute("PRAGMA integrity_check"))

    def verify(self) -> _chain.Verification:
        """Check every record against its checksum now (as :meth:`open` did): what is damaged."""
        with self.lock, self._database.read():
            return _chain.verify(self._db())

    def backup(self, path: str | os.PathLike) -> Path:
        """Write a consistent copy of the store to ``path`` (a single file, safe while other
        processes write; for downloads and backups). Returns the path."""
        return backup_store(self, Path(path))
