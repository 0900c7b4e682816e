"""The store's file format: its identity, its tables and how arrays are stored in them.

Format 2 is format 1 plus the ``checksums`` table (a hash chain over every row, see
:mod:`._chain`). Format 3 adds to ``events`` the kind ``'fit'`` (fitted hyperparameters, the
``fitted`` column) and the per-item ``noise_scale``. An older file is migrated to format 3 when
it is first opened for writing (:mod:`._migration`).
"""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np

__all__ = ["APPLICATION_ID", "FORMAT_VERSION", "READABLE_VERSIONS", "SOURCES", "SCHEMA",
           "GOALS_SCHEMA", "CHECKSUMS_SCHEMA", "EVENT_COLUMNS", "LEGACY_EVENT_COLUMNS",
           "FORMAT_2_EVENT_COLUMNS", "FORMAT_3_EVENT_COLUMNS",
           "GOAL_COLUMNS", "META_COLUMNS", "events_table",
           "EVENT_TRIGGERS", "to_blob", "from_blob", "now"]

#: ``PRAGMA application_id`` of a teachable store: the ASCII bytes "TCHB".
APPLICATION_ID = 0x54434842
#: ``PRAGMA user_version`` and ``meta.format_version`` of the files this package writes.
FORMAT_VERSION = 3
#: Format versions this package opens (older ones are migrated when opened for writing).
READABLE_VERSIONS = (1, 2, 3)
#: Where a recorded item came from.
SOURCES = ("human", "refinement", "exploration")

SQLITE_MAGIC = b"SQLite format 3\x00"



def events_table(name: str) -> str:
    """The ``CREATE TABLE`` of the event log (format 3) under the table name ``name`` (the
    migration builds it beside the old table, then renames it).

    kind 'record': a demonstration / refinement / exploration sample (an "item"); its id is the
    item id. context, trajectory and times are little-endian float64 blobs of the shapes
    (n_context_dims,), (n_samples, n_dims) and (n_samples,); noise_scale multiplies the item's
    sigma_s^2 (NULL: 1). kind 'undo': reverts the record event `undoes` (the latest one not yet
    undone). kind 'fit': the fitted hyperparameters in use from this event on (`fitted`, JSON of
    the ``"fitted"`` part of Skill.get_config()).
    """
    return f"""CREATE TABLE {name} (
        id             INTEGER PRIMARY KEY AUTOINCREMENT,
        kind           TEXT NOT NULL CHECK (kind IN ('record', 'undo', 'fit')),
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
        noise_scale    REAL CHECK (noise_scale IS NULL OR (typeof(noise_scale) = 'real'
                                                          AND noise_scale > 0)),
        fitted         TEXT,
        CHECK ((kind = 'record' AND source IS NOT NULL AND undoes IS NULL AND fitted IS NULL
                AND typeof(context) = 'blob' AND length(context) = 8 * n_context_dims
                AND typeof(trajectory) = 'blob'
                AND length(trajectory) = 8 * n_samples * n_dims
                AND (times IS NULL OR (typeof(times) = 'blob'
                                       AND length(times) = 8 * n_samples)))
            OR (kind = 'undo' AND undoes IS NOT NULL AND source IS NULL AND replaces IS NULL
                AND context IS NULL AND trajectory IS NULL AND times IS NULL
                AND noise_scale IS NULL AND fitted IS NULL)
            OR (kind = 'fit' AND typeof(fitted) = 'text' AND source IS NULL
                AND replaces IS NULL AND undoes IS NULL AND n_context_dims IS NULL
                AND context IS NULL AND n_samples IS NULL AND n_dims IS NULL
                AND trajectory IS NULL AND times IS NULL AND noise_scale IS NULL))
    )"""


#: The triggers that keep the event log append-only.
EVENT_TRIGGERS = (
    """CREATE TRIGGER events_no_update BEFORE UPDATE ON events
       BEGIN SELECT RAISE(ABORT, 'teachable store: events are append-only'); END""",
    """CREATE TRIGGER events_no_delete BEFORE DELETE ON events
       BEGIN SELECT RAISE(ABORT, 'teachable store: events are append-only'); END""",
)

# One statement per entry (executescript would commit on its own, outside our transaction).
SCHEMA = (
    """CREATE TABLE meta (
        key   TEXT PRIMARY KEY NOT NULL,
        value TEXT NOT NULL
    )""",
    events_table("events"),
    *EVENT_TRIGGERS,
    """CREATE TRIGGER meta_no_update BEFORE UPDATE ON meta
       BEGIN SELECT RAISE(ABORT, 'teachable store: meta is write-once'); END""",
)

# The goal set of a teaching page (the contexts it asks about), append-only like the events:
# kind 'add' adds the goal `context`, kind 'remove' removes the goal added by event `removes`.
# Created when the first goal is written, so that stores without goals keep the tables above.
GOALS_SCHEMA = (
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

# Format 2: one checksum per row of meta, events and goals, in commit order (`seq`); each is
# SHA-256 of the previous row's checksum and the row's content (see _chain.py).
CHECKSUMS_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS checksums (
        seq    INTEGER PRIMARY KEY AUTOINCREMENT,
        tbl    TEXT NOT NULL CHECK (tbl IN ('meta', 'events', 'goals')),
        row_id INTEGER NOT NULL,
        digest BLOB NOT NULL CHECK (typeof(digest) = 'blob' AND length(digest) = 32),
        UNIQUE (tbl, row_id)
    )""",
    """CREATE TRIGGER IF NOT EXISTS checksums_no_update BEFORE UPDATE ON checksums
       BEGIN SELECT RAISE(ABORT, 'teachable store: checksums are append-only'); END""",
    """CREATE TRIGGER IF NOT EXISTS checksums_no_delete BEFORE DELETE ON checksums
       BEGIN SELECT RAISE(ABORT, 'teachable store: checksums are append-only'); END""",
)

#: The columns of format 1 and 2's events, the row id first (the order the checksums hash them
#: in).
FORMAT_2_EVENT_COLUMNS = ("id, kind, created, source, replaces, undoes, n_context_dims, context, "
                          "n_samples, n_dims, trajectory, times")
#: The columns format 3 added to the events: a row whose are all NULL hashes as before.
FORMAT_3_EVENT_COLUMNS = ("noise_scale", "fitted")
#: The columns read from each table, the row id first (the order the checksums hash them in).
EVENT_COLUMNS = FORMAT_2_EVENT_COLUMNS + ", " + ", ".join(FORMAT_3_EVENT_COLUMNS)
#: The same columns read from a format-1 or -2 store not migrated (opened read-only).
LEGACY_EVENT_COLUMNS = FORMAT_2_EVENT_COLUMNS + ", NULL, NULL"
GOAL_COLUMNS = "id, kind, created, n_context_dims, context, removes"
META_COLUMNS = "rowid, key, value"


def to_blob(array: np.ndarray) -> bytes:
    """Little-endian float64 bytes of ``array`` (C order)."""
    return np.ascontiguousarray(array, dtype="<f8").tobytes()


def from_blob(blob: bytes, shape: tuple[int, ...]) -> np.ndarray:
    """A writable float64 array of ``shape`` from :func:`to_blob`'s bytes."""
    return np.frombuffer(blob, dtype="<f8").reshape(shape).astype(float)


def now() -> str:
    """The UTC time, ISO 8601 with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")
