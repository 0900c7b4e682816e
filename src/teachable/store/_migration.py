"""Migration of an older store to the current format, in one transaction.

Format 1 → 2 chains every row as it is (:func:`._chain.chain_all`); format 2 → 3 rebuilds the
event log's table with the kind ``'fit'`` and the columns ``noise_scale`` and ``fitted`` (SQLite
cannot widen a ``CHECK`` in place): the rows are copied as they are, so their checksums still
match, and the highest id ever handed out (``sqlite_sequence``) is kept. A killed migration
leaves the store as it was (the transaction is not committed); another process may have
migrated it first.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from . import _chain
from ._records import StoreError
from ._schema import EVENT_TRIGGERS, FORMAT_2_EVENT_COLUMNS, FORMAT_VERSION, events_table, now

__all__ = ["migrate"]


def migrate(connection: sqlite3.Connection, path: Path) -> bool:
    """Bring a format-1 or -2 store to the current format; False if another process did it
    first. Foreign keys are off meanwhile (the table is rebuilt), and checked before the
    commit."""
    connection.execute("PRAGMA foreign_keys = OFF")
    try:
        connection.execute("BEGIN IMMEDIATE")
        try:
            if not _migrate_in_transaction(connection, path):
                connection.execute("ROLLBACK")
                return False
            connection.execute("COMMIT")
        except BaseException:
            if connection.in_transaction:
                connection.execute("ROLLBACK")
            raise
    finally:
        connection.execute("PRAGMA foreign_keys = ON")
    return True


def _migrate_in_transaction(connection: sqlite3.Connection, path: Path) -> bool:
    version = connection.execute("PRAGMA user_version").fetchone()[0]
    if version >= FORMAT_VERSION:
        return False
    if version == 1:
        connection.execute("INSERT INTO meta (key, value) VALUES ('format_2_since', ?)",
                           (now(),))
        _chain.chain_all(connection)
    _rebuild_events(connection)
    row_id = connection.execute("INSERT INTO meta (key, value) VALUES ('format_3_since', ?)",
                                (now(),)).lastrowid
    _chain.append(connection, "meta", row_id)
    connection.execute(f"PRAGMA user_version = {FORMAT_VERSION}")
    problems = connection.execute("PRAGMA foreign_key_check").fetchall()
    if problems:
        raise StoreError(f"cannot migrate {path}: references between its events are broken "
                         f"({problems[:3]}); it is left as it was")
    return True


def _rebuild_events(connection: sqlite3.Connection) -> None:
    """The events table of format 3, with the rows of the old one (ids, types and bytes kept)."""
    sequence = connection.execute("SELECT seq FROM sqlite_sequence WHERE name = 'events'"
                                  ).fetchone()
    connection.execute(events_table("events_format_3"))
    connection.execute(f"INSERT INTO events_format_3 ({FORMAT_2_EVENT_COLUMNS}) "
                       f"SELECT {FORMAT_2_EVENT_COLUMNS} FROM events ORDER BY id")
    connection.execute("DROP TABLE events")
    connection.execute("ALTER TABLE events_format_3 RENAME TO events")
    for statement in EVENT_TRIGGERS:
        connection.execute(statement)
    if sequence is not None:     # ids handed out and removed later stay detectable
        connection.execute("UPDATE sqlite_sequence SET seq = ? WHERE name = 'events'",
                           (sequence[0],))
