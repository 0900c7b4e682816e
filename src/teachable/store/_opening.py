"""Opening a store: identify the file, check it, migrate an old format, verify the checksums."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING

from . import _chain
from ._database import (
    Database,
    check_identity,
    connect,
    describe_open_error,
    migrate,
    read_header,
    set_pragmas,
)
from ._records import StoreError
from ._schema import FORMAT_VERSION

if TYPE_CHECKING:
    from ._store import SkillStore

__all__ = ["open_store"]


def open_store(cls: type[SkillStore], path: Path, *, check: bool, recover: bool) -> SkillStore:
    """:meth:`SkillStore.open`."""
    read_header(path)
    try:
        connection = connect(path, cls.busy_timeout)
    except sqlite3.Error as error:
        raise StoreError(f"cannot open {path}: {error}") from None
    try:
        return _open_connection(cls, connection, path, check, recover)
    except StoreError:
        connection.close()
        raise
    except sqlite3.DatabaseError as error:
        connection.close()
        raise StoreError(describe_open_error(path, error)) from None


def _open_connection(cls, connection: sqlite3.Connection, path: Path, check: bool,
                     recover: bool) -> SkillStore:
    from ._store import _CONSTRUCT

    meta, version = check_identity(connection, path)
    problems = []
    if check:
        problems = [row[0] for row in connection.execute("PRAGMA quick_check")]
        if problems != ["ok"] and not recover:
            raise StoreError(f"{path} is damaged (SQLite quick_check: "
                             f"{'; '.join(problems[:3])})")
    set_pragmas(connection)
    if version < FORMAT_VERSION and not recover and migrate(connection, path):
        meta, version = check_identity(connection, path)
    store = cls(Database(connection, path, cls.busy_timeout), meta, _token=_CONSTRUCT)
    store.read_only = recover
    with store._database.read():
        store.verification = _chain.verify(connection)
    limits = _readable_part(store.verification, [p for p in problems if p != "ok"], path,
                            recover)
    if limits is not None:
        store._limits = limits
    store._state = store._replay()
    return store


def _readable_part(report: _chain.Verification, problems: list[str], path: Path,
                   recover: bool) -> dict[str, int] | None:
    """The largest event and goal ids that can be read (None: all), or StoreError for a damaged
    store opened without ``recover``."""
    if not report.damage and not problems:
        return None
    where = (f"SQLite quick_check: {'; '.join(problems[:3])}" if problems
             else report.describe())
    if not recover:
        raise StoreError(f"{path} is damaged ({where}); the log before the first damaged "
                         f"record is intact: read it with SkillStore.open(path, recover=True) "
                         f"or `teachable store-info --store {path} --verify`")
    if any(d.table == "meta" for d in report.damage):
        raise StoreError(f"{path} is damaged beyond recovery: its settings do not match their "
                         f"checksums ({where})")
    if not report.damage:
        return None
    return {"events": report.good["events"], "goals": report.good["goals"]}
