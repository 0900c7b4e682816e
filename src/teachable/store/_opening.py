"""Opening a store: identify the file, check it, migrate an old format, verify the checksums,
replay the log."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from . import _chain
from ._database import (
    Database,
    check_identity,
    connect,
    describe_open_error,
    read_header,
    set_pragmas,
)
from ._event_log import EventLog
from ._migration import migrate
from ._records import StoreError
from ._schema import FORMAT_VERSION

__all__ = ["open_log"]


def open_log(path: Path, *, check: bool, recover: bool, busy_timeout: float) -> EventLog:
    """The checked, replayed log of the store at ``path`` (:meth:`SkillStore.open`)."""
    read_header(path)
    try:
        connection = connect(path, busy_timeout)
    except sqlite3.Error as error:
        raise StoreError(f"cannot open {path}: {error}") from None
    try:
        return _open_connection(connection, path, check, recover, busy_timeout)
    except StoreError:
        connection.close()
        raise
    except sqlite3.DatabaseError as error:
        connection.close()
        raise StoreError(describe_open_error(path, error)) from None


def _open_connection(connection: sqlite3.Connection, path: Path, check: bool, recover: bool,
                     busy_timeout: float) -> EventLog:
    meta, version = check_identity(connection, path)
    problems = []
    if check:
        problems = [row[0] for row in connection.execute("PRAGMA quick_check")]
        if problems != ["ok"] and not recover:
            raise StoreError(f"{path} is damaged (SQLite quick_check: "
                             f"{'; '.join(problems[:3])})")
    set_pragmas(connection)
    database = Database(connection, path, busy_timeout)
    if version < FORMAT_VERSION and not recover and _intact(database, version):
        migrate(connection, path)
        meta, version = check_identity(connection, path)
    with database.read():
        verification = _chain.verify(connection)
    limits = _readable_part(verification, [p for p in problems if p != "ok"], path, recover)
    log = EventLog(database, meta, read_only=recover, verification=verification,
                   limits=limits)
    log.open_replay()
    return log


def _intact(database: Database, version: int) -> bool:
    """Whether an old store may be migrated: a format-2 store only with every checksum
    matching (a damaged one is reported as it is, not rebuilt)."""
    if version < 2:
        return True
    with database.read():
        return _chain.verify(database.connection()).ok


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
