"""New store files built under a temporary name and moved into place only once complete.

A store that :meth:`SkillStore.create` or :meth:`SkillStore.copy_to` writes appears at its path
only after everything it starts with (an import's items, a copy's whole log) is committed and
in the main file: a failure removes the temporary file, and a process killed meanwhile leaves
no store at the path (at most a hidden ``.NAME.XXXXXXXX.partial`` file beside it, safe to
delete), so running the command again works.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Callable
from pathlib import Path

from ._database import BUSY_TIMEOUT, create_file
from ._event_log import EventLog
from ._opening import open_log
from ._records import StoreError
from ._schema import FORMAT_VERSION, SCHEMA, now

__all__ = ["refuse_existing", "publish_store", "build_and_publish", "PARTIAL_SUFFIX"]

#: Suffix of the temporary file a store is built in (``.NAME.XXXXXXXX.partial``).
PARTIAL_SUFFIX = ".partial"


def refuse_existing(path: Path) -> None:
    """StoreError if ``path`` (or a WAL left at its name) exists: a store is never
    overwritten."""
    if path.exists() or path.is_symlink():
        raise StoreError(f"{path} already exists: open it with SkillStore.open(path) "
                         f"(a store is never overwritten)")
    if Path(f"{path}-wal").exists():
        raise StoreError(f"{path}-wal exists but {path} does not (left over from a deleted "
                         f"store?): move it away before creating a store at {path}")


def publish_store(path: Path, config: dict, fill: Callable[[EventLog], None] | None) -> None:
    """A new store at ``path`` with the (checked) skill settings ``config``, its first contents
    written by ``fill(log)``, built as :func:`build_and_publish` does."""
    from .. import __version__

    meta = [("format_version", str(FORMAT_VERSION)),
            ("skill_config", json.dumps(config, sort_keys=True)),
            ("created", now()), ("created_by", f"teachable {__version__}")]
    build_and_publish(path, lambda at: create_file(at, meta, SCHEMA, path), fill)


def build_and_publish(path: Path, create: Callable[[Path], None],
                      fill: Callable[[EventLog], None] | None) -> None:
    """Create a store with ``create(temporary)``, let ``fill`` write its first contents into its
    log, move everything into the main file and give the file its name ``path``.

    Raises
    ------
    StoreError
        If ``path`` exists (also when another process created it meanwhile), or the file
        cannot be built; nothing is then left at ``path`` nor beside it. Whatever ``fill``
        raises is raised again, after the temporary file is removed.
    """
    refuse_existing(path)
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}{PARTIAL_SUFFIX}")
    create(temporary)
    try:
        log = open_log(temporary, check=True, recover=False, busy_timeout=BUSY_TIMEOUT)
        try:
            if fill is not None:
                fill(log)
            _checkpoint_all(log, path)
        except StoreError as error:     # name the store being created, not its temporary file
            text = str(error).removeprefix(f"{temporary}: ").replace(str(temporary), str(path))
            raise StoreError(text if str(path) in text
                             else f"cannot create the skill store {path}: {text}") from None
        finally:
            log.database.close()
        if Path(f"{temporary}-wal").exists() and os.path.getsize(f"{temporary}-wal"):
            raise StoreError(f"cannot create {path}: SQLite kept part of it in the WAL of "
                             f"{temporary.name} (is the disk full?)")
        _link(temporary, path)
    finally:
        for suffix in ("", "-wal", "-shm"):
            Path(f"{temporary}{suffix}").unlink(missing_ok=True)
    _sync_folder(path.parent)


def _checkpoint_all(log: EventLog, path: Path) -> None:
    """Copy every commit of the WAL into the main file (the file is moved without its WAL)."""
    with log.lock, log.database.errors():
        busy, _, _ = log.connection().execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()
    if busy:
        raise StoreError(f"cannot create {path}: another connection kept its temporary file "
                         f"busy")


def _link(temporary: Path, path: Path) -> None:
    """Give ``temporary`` the name ``path`` unless ``path`` exists (a hard link fails then;
    where the file system has none, a rename after a check)."""
    try:
        os.link(temporary, path)
    except FileExistsError:
        raise StoreError(f"{path} already exists: open it with SkillStore.open(path) "
                         f"(a store is never overwritten)") from None
    except OSError as link_error:
        if path.exists():
            raise StoreError(f"{path} already exists: open it with SkillStore.open(path) "
                             f"(a store is never overwritten)") from None
        try:
            os.rename(temporary, path)
        except OSError as error:
            raise StoreError(f"cannot create a skill store at {path}: {error} (and no hard "
                             f"link: {link_error})") from None


def _sync_folder(folder: Path) -> None:
    """fsync the folder, so that the new name survives a power cut."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
