"""Tamper evidence: a hash chain over every row of a store.

Each row of ``meta``, ``events`` and ``goals`` gets one row in ``checksums``, written in the
same transaction, in commit order::

    digest_0 = SHA-256("teachable skill store checksum chain 1")
    digest_k = SHA-256(digest_{k-1} || table || encoded row k)

where the encoding gives every column a type tag and a length, so that no two different rows
encode alike. The columns format 3 added to ``events`` (``noise_scale``, ``fitted``) are hashed
only when one of them is not NULL, so the rows of a format-2 store keep their checksums when it
is migrated (and changing one of them from or to NULL still changes the digest). A changed
byte in a row, in its checksum, a row added or removed without its checksum, or rows put in
another order, make :func:`verify` report the rows concerned by id.
(SQLite's own page checksums do not exist: ``PRAGMA integrity_check`` sees a broken B-tree,
not a changed value.)
"""

from __future__ import annotations

import hashlib
import sqlite3
import struct
from dataclasses import dataclass, field

from ._schema import (
    CHECKSUMS_SCHEMA,
    EVENT_COLUMNS,
    FORMAT_3_EVENT_COLUMNS,
    GOAL_COLUMNS,
    LEGACY_EVENT_COLUMNS,
    META_COLUMNS,
)

__all__ = ["GENESIS", "Damage", "Verification", "row_digest", "append", "verify", "chain_all",
           "has_table", "event_columns"]

GENESIS = hashlib.sha256(b"teachable skill store checksum chain 1").digest()
_COLUMNS = {"meta": META_COLUMNS, "goals": GOAL_COLUMNS}
_NAMES = {"meta": "setting", "events": "event", "goals": "goal event"}


def _encode(value) -> bytes:
    if value is None:
        return b"N"
    if isinstance(value, int):
        return b"I" + struct.pack("<q", value)
    if isinstance(value, float):
        return b"F" + struct.pack("<d", value)
    if isinstance(value, str):
        value = value.encode("utf-8", "surrogatepass")
        return b"S" + struct.pack("<Q", len(value)) + value
    if isinstance(value, bytes):
        return b"B" + struct.pack("<Q", len(value)) + value
    raise TypeError(f"cannot encode a {type(value).__name__} column")


def row_digest(previous: bytes, table: str, row: tuple) -> bytes:
    """SHA-256 of the previous checksum, the table name and the row's typed columns (an event's
    format-3 columns only when one of them is not NULL)."""
    n_new = len(FORMAT_3_EVENT_COLUMNS)
    if table == "events" and all(value is None for value in row[-n_new:]):
        row = row[:-n_new]
    h = hashlib.sha256(previous)
    h.update(_encode(table))
    for value in row:
        h.update(_encode(value))
    return h.digest()


def has_table(connection: sqlite3.Connection, name: str) -> bool:
    """Whether the database has a table ``name``."""
    return connection.execute("SELECT EXISTS (SELECT 1 FROM sqlite_schema WHERE type = 'table' "
                              "AND name = ?)", (name,)).fetchone()[0] == 1


def event_columns(connection: sqlite3.Connection) -> str:
    """The columns to select from ``events``: format 3's, or format 1 and 2's with NULL for the
    columns they lack (a store opened read-only is not migrated)."""
    names = {row[1] for row in connection.execute("PRAGMA table_info(events)")}
    return EVENT_COLUMNS if set(FORMAT_3_EVENT_COLUMNS) <= names else LEGACY_EVENT_COLUMNS


def _columns(connection: sqlite3.Connection, table: str) -> str:
    return event_columns(connection) if table == "events" else _COLUMNS[table]


def append(connection: sqlite3.Connection, table: str, row_id: int) -> None:
    """Chain the row ``row_id`` of ``table`` (just inserted, in the open transaction)."""
    row = connection.execute(f"SELECT {_columns(connection, table)} FROM {table} WHERE rowid = ?",
                             (row_id,)).fetchone()
    last = connection.execute("SELECT digest FROM checksums ORDER BY seq DESC LIMIT 1"
                              ).fetchone()
    digest = row_digest(GENESIS if last is None else last[0], table, row)
    connection.execute("INSERT INTO checksums (tbl, row_id, digest) VALUES (?, ?, ?)",
                       (table, row_id, digest))


def chain_all(connection: sqlite3.Connection) -> int:
    """Create the checksums table and chain every row there is (a format-1 store's migration,
    in the open transaction): meta, then events and goals in id order. Returns the rows
    chained."""
    for statement in CHECKSUMS_SCHEMA:
        connection.execute(statement)
    count = 0
    for table in ("meta", "events", "goals"):
        if not has_table(connection, table):
            continue
        ids = [r[0] for r in connection.execute(f"SELECT rowid FROM {table} ORDER BY rowid")]
        for row_id in ids:
            append(connection, table, row_id)
        count += len(ids)
    return count


@dataclass(frozen=True)
class Damage:
    """One row that does not match the chain.

    Attributes
    ----------
    table : {"meta", "events", "goals"}
    row_id : int
        The event id, goal event id, or rowid of the setting.
    problem : str
    """

    table: str
    row_id: int
    problem: str

    def describe(self) -> str:
        """One line for people, e.g. ``"event 7: its content does not match its checksum"``."""
        return f"{_NAMES[self.table]} {self.row_id}: {self.problem}"


@dataclass
class Verification:
    """What :func:`verify` found.

    Attributes
    ----------
    chained : bool
        Whether the store has checksums at all (format 2; a format-1 store has none).
    n_checked : int
        Rows whose checksum matched.
    damage : list of Damage
        In commit order of the first damaged row.
    good : dict
        For each table, the largest row id of the intact prefix of the chain (every row
        committed before the first damaged one); 0 for none.
    """

    chained: bool
    n_checked: int = 0
    damage: list[Damage] = field(default_factory=list)
    good: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.damage

    def describe(self, limit: int = 5) -> str:
        """The damaged rows, ``limit`` at most, in one line."""
        text = "; ".join(d.describe() for d in self.damage[:limit])
        more = len(self.damage) - limit
        return text + (f"; and {more} more" if more > 0 else "")


def _chain_rows(connection) -> list[tuple[int, str, int, bytes]]:
    return connection.execute("SELECT seq, tbl, row_id, digest FROM checksums ORDER BY seq"
                              ).fetchall()


def verify(connection: sqlite3.Connection) -> Verification:
    """Check every row against the chain (in the caller's read transaction).

    Each row is checked against its own checksum and the one before it, so that one changed
    row is reported alone (a changed checksum is reported with the row after it too).
    """
    if not has_table(connection, "checksums"):
        return Verification(chained=False)
    chain = _chain_rows(connection)
    report, first_bad = Verification(chained=True), None
    position = {(tbl, row_id): k for k, (_, tbl, row_id, _) in enumerate(chain)}

    def damaged(k: int | None, table: str, row_id: int, problem: str) -> None:
        nonlocal first_bad
        report.damage.append(Damage(table, row_id, problem))
        k = len(chain) if k is None else k
        first_bad = k if first_bad is None else min(first_bad, k)

    for table in ("meta", "events", "goals"):
        if not has_table(connection, table):
            continue
        last_k = -1
        columns = _columns(connection, table)
        for row in connection.execute(f"SELECT {columns} FROM {table} ORDER BY rowid"):
            k = position.pop((table, row[0]), None)
            if k is None:
                damaged(None, table, row[0], "it has no checksum (added outside teachable)")
                continue
            previous = GENESIS if k == 0 else chain[k - 1][3]
            if k < last_k:
                damaged(k, table, row[0], "it is out of order in the checksum chain")
            elif row_digest(previous, table, row) != chain[k][3]:
                damaged(k, table, row[0], "its content does not match its checksum")
            else:
                report.n_checked += 1
            last_k = k
    for (table, row_id), k in position.items():   # checksums whose row is gone
        damaged(k, table, row_id, "it is missing (its checksum remains)")
    _check_sequence(connection, chain, damaged)
    cut = len(chain) if first_bad is None else first_bad
    report.good = {t: max((r for _, tbl, r, _ in chain[:cut] if tbl == t), default=0)
                   for t in ("meta", "events", "goals")}
    report.damage.sort(key=lambda d: (d.table != "meta", d.row_id))
    return report


def _check_sequence(connection, chain, damaged) -> None:
    """A removed last row leaves its id in ``sqlite_sequence`` (AUTOINCREMENT never reuses
    one): report ids that were handed out but whose row and checksum are both gone."""
    sequence = dict(connection.execute("SELECT name, seq FROM sqlite_sequence"))
    for table in ("events", "goals"):
        chained = [r for _, tbl, r, _ in chain if tbl == table]
        top = max(chained, default=0)
        if sequence.get(table, 0) > top:
            damaged(len(chain), table, top + 1,
                    f"ids {top + 1}..{sequence[table]} were written, but they and their "
                    f"checksums are gone")
