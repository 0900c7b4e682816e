"""The SQLite side of a store: connecting, identifying the file, creating one, and its
transactions."""

from __future__ import annotations

import os
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from . import _chain
from ._records import StoreError
from ._schema import (
    APPLICATION_ID,
    CHECKSUMS_SCHEMA,
    FORMAT_VERSION,
    READABLE_VERSIONS,
    SQLITE_MAGIC,
)

__all__ = ["Database", "connect", "read_header", "check_identity", "describe_open_error",
           "unreachable"]

#: Seconds a writer waits for another process's transaction before giving up.
BUSY_TIMEOUT = 10.0


def connect(path: Path, busy_timeout: float = BUSY_TIMEOUT) -> sqlite3.Connection:
    """An autocommit connection to an existing file (``mode=rw``: never creates one, so a typo in
    a path cannot give an empty store)."""
    uri = path.resolve().as_uri() + "?mode=rw"
    connection = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=busy_timeout,
                                 check_same_thread=False)
    connection.execute(f"PRAGMA busy_timeout = {int(busy_timeout * 1000)}")
    return connection


def set_pragmas(connection: sqlite3.Connection) -> None:
    """WAL journal, ``synchronous=FULL``, foreign keys (see docs/store.md, Durability)."""
    # WAL: a commit appends to the -wal file; readers never block the writer, and a crash at
    # any point leaves the last committed state recoverable.
    mode = connection.execute("PRAGMA journal_mode = WAL").fetchone()[0]
    if mode.lower() != "wal":
        raise StoreError(f"SQLite refused WAL journal mode (got {mode!r})")
    # FULL: fsync the WAL at every commit, so that an acknowledged item also survives a power
    # cut or an OS crash (NORMAL survives a killed process only).
    connection.execute("PRAGMA synchronous = FULL")
    connection.execute("PRAGMA foreign_keys = ON")


def read_header(path: Path) -> None:
    """Refuse a path that is no file or whose first bytes are not SQLite's."""
    try:
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise StoreError(f"no skill store at {path}: it {what} (create one with "
                             f"SkillStore.create(path, skill_config) or `teachable import`)")
        with path.open("rb") as handle:
            header = handle.read(len(SQLITE_MAGIC))
    except OSError as error:
        raise StoreError(f"cannot read the skill store {path}: {unreachable(path, error)}"
                         ) from None
    if header and header != SQLITE_MAGIC:
        raise StoreError(f"{path} is not a teachable skill store: it is not an SQLite "
                         f"database (its first bytes are {header[:8]!r})")


def unreachable(path: Path, error: OSError) -> str:
    """Why ``path`` cannot be reached, naming the folder a user may not search or read."""
    if isinstance(error, PermissionError):
        for folder in path.absolute().parents:
            if os.access(folder, os.F_OK) and not os.access(folder, os.X_OK):
                return (f"permission denied: the folder {folder} cannot be searched by this "
                        f"user (it needs the x permission)")
        folder = path.absolute().parent
        if not os.access(folder, os.W_OK):
            return f"permission denied: the folder {folder} is not writable by this user"
        return "permission denied: this user may not read or write it"
    return error.strerror or str(error)


def check_identity(connection: sqlite3.Connection, path: Path) -> tuple[dict, int]:
    """Refuse files that are not teachable stores of a readable format; return the meta table
    and the format version."""
    application_id = connection.execute("PRAGMA application_id").fetchone()[0]
    if application_id != APPLICATION_ID:
        tables = [row[0] for row in connection.execute(
            "SELECT name FROM sqlite_schema WHERE type = 'table' ORDER BY name")]
        what = (f"an SQLite database with tables {tables}" if tables
                else "an empty SQLite database")
        raise StoreError(f"{path} is not a teachable skill store: it is {what} "
                         f"(application_id {application_id:#x}, expected {APPLICATION_ID:#x})")
    version = connection.execute("PRAGMA user_version").fetchone()[0]
    if version not in READABLE_VERSIONS:
        newer = " (written by a newer teachable: upgrade)" if version > FORMAT_VERSION else ""
        readable = ", ".join(map(str, READABLE_VERSIONS))
        raise StoreError(f"{path} is a teachable skill store of format version {version}; this "
                         f"teachable reads versions {readable}{newer}")
    from .._config import parse_skill_config

    try:
        meta = dict(connection.execute("SELECT key, value FROM meta"))
        written = meta.get("format_version")
        if written not in [str(v) for v in READABLE_VERSIONS if v <= version]:
            raise ValueError(f"meta format_version {written!r} with user_version {version}")
        parse_skill_config(meta["skill_config"])
    except (sqlite3.DatabaseError, KeyError, ValueError) as error:
        raise StoreError(f"{path} is a damaged teachable skill store: its settings are "
                         f"unreadable ({type(error).__name__}: {error})") from None
    return meta, version


def describe_open_error(path: Path, error: sqlite3.Error) -> str:
    """A message for an SQLite error while opening ``path`` that says what the user can do."""
    text = str(error)
    if "readonly" in text or "read-only" in text or "unable to open" in text:
        folder = path.resolve().parent
        if not os.access(folder, os.W_OK):
            return (f"cannot open the skill store {path}: its folder {folder} is not writable, "
                    f"and SQLite keeps {path.name}-wal and {path.name}-shm beside the store "
                    f"(even to read it): make the folder writable or copy the store elsewhere")
        if not os.access(path, os.W_OK):
            return (f"cannot open the skill store {path}: the file is not writable ({text}); "
                    f"make it writable or copy it elsewhere")
    return f"{path} is not a readable teachable skill store: {text}"


class Database:
    """One connection to a store file, the lock that serialises its users, and transactions.

    Parameters
    ----------
    connection : sqlite3.Connection
        From :func:`connect`, pragmas set.
    path : Path
    busy_timeout : float
        Seconds a write transaction waits for another process's.
    """

    def __init__(self, connection: sqlite3.Connection, path: Path, busy_timeout: float) -> None:
        self._connection: sqlite3.Connection | None = connection
        self.path = path
        self.busy_timeout = busy_timeout
        self.lock = threading.RLock()
        self._file = self._identity()

    def _identity(self) -> tuple[int, int] | None:
        try:
            status = os.stat(self.path)
        except OSError:
            return None
        return status.st_dev, status.st_ino

    @property
    def closed(self) -> bool:
        return self._connection is None

    def connection(self) -> sqlite3.Connection:
        """The open connection (StoreError if closed)."""
        if self._connection is None:
            raise StoreError(f"the store {self.path} is closed")
        return self._connection

    def close(self) -> None:
        """Close the connection (idempotent)."""
        with self.lock:
            if self._connection is not None:
                self._connection.close()
                self._connection = None

    @contextmanager
    def errors(self) -> Iterator[None]:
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

    @contextmanager
    def read(self) -> Iterator[None]:
        """A read transaction: one consistent snapshot for several SELECTs."""
        connection = self.connection()
        if connection.in_transaction:
            yield
            return
        with self.errors():
            connection.execute("BEGIN")
            try:
                yield
            finally:
                connection.execute("COMMIT")

    @contextmanager
    def write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: commit if the body returns, roll back if it raises; then
        checkpoint, so that what was acknowledged is in the main file, not only in the WAL."""
        connection = self.connection()
        with self.errors():
            # IMMEDIATE takes the write lock now (waiting up to busy_timeout for another
            # writer); a deferred BEGIN would fail at once with "database is locked" when its
            # read snapshot cannot be upgraded after another process committed.
            connection.execute("BEGIN IMMEDIATE")
            try:
                self._check_same_file()
                yield connection
                connection.execute("COMMIT")  # the item is on disk when this returns
            except BaseException:
                if connection.in_transaction:
                    try:
                        connection.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
                raise
            self._checkpoint(connection)

    def _checkpoint(self, connection: sqlite3.Connection) -> None:
        """Copy the commits into the main file, so that a WAL deleted or damaged later loses
        nothing. PASSIVE does not wait: what a reader of an older snapshot still needs stays
        in the WAL until a later commit's checkpoint (docs/store.md, Durability)."""
        try:
            connection.execute("PRAGMA wal_checkpoint(PASSIVE)")
        except sqlite3.Error:
            # The commit returned: the item is in the WAL, fsynced, and a restart replays it,
            # so it is acknowledged. The main file could not grow (a full disk): the WAL
            # keeps it until a later checkpoint succeeds.
            pass

    def _check_same_file(self) -> None:
        """Refuse to write into a file that was deleted or replaced since the store was opened
        (the writes would go to a file no one can open again)."""
        if self._identity() != self._file:
            raise StoreError(f"{self.path} was deleted or replaced while the store was open: "
                             f"nothing more is written to it (restore the file from a backup, "
                             f"or create a new store)")


def create_file(path: Path, meta: list[tuple[str, str]], schema: tuple[str, ...],
                shown: Path | None = None) -> None:
    """Create a new store file at ``path`` with ``schema`` and the ``meta`` rows (chained), in
    one transaction; leave nothing behind if that fails. Messages name ``shown`` (default
    ``path``): the store a temporary file is built for."""
    shown = path if shown is None else shown
    try:
        # O_EXCL: two processes creating the same file cannot both succeed.
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
    except FileExistsError:
        raise StoreError(f"{path} already exists: open it with SkillStore.open(path) "
                         f"(a store is never overwritten)") from None
    except OSError as error:
        raise StoreError(f"cannot create a skill store at {shown}: "
                         f"{unreachable(shown, error)}") from None
    try:
        connection = connect(path)
        try:
            set_pragmas(connection)
            connection.execute("BEGIN IMMEDIATE")
            for statement in schema + CHECKSUMS_SCHEMA:
                connection.execute(statement)
            connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            connection.execute(f"PRAGMA user_version = {FORMAT_VERSION}")
            for key, value in meta:
                row_id = connection.execute("INSERT INTO meta (key, value) VALUES (?, ?)",
                                            (key, value)).lastrowid
                _chain.append(connection, "meta", row_id)
            connection.execute("COMMIT")
        finally:
            connection.close()
    except sqlite3.Error as error:
        for suffix in ("", "-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
        raise StoreError(f"cannot create a skill store at {shown}: {error}") from None
