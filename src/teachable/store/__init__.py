"""A skill store: everything a skill was taught, as an append-only event log in SQLite.

Every demonstration, refinement and self-explored sample is one row of the ``events`` table, written
in its own transaction (or several in one, ``record_demonstrations``: all or none), with its
context, the raw trajectory *as recorded* (before resampling onto the phase), optional time
stamps, its source, its noise scale (its multiplier of sigma_s^2), its UTC creation time and, for
a refinement, the id of the item it replaces. A hyperparameter fit is a row too (kind ``'fit'``,
the fitted hyperparameters): from it on the log is replayed with them.
Nothing is ever overwritten: a refinement is a new row that points at the
item it supersedes, an undo is a new row that points at the event it reverts, and a redo records
the undone item again as a new row (triggers in the schema refuse ``UPDATE`` and ``DELETE``). A
teaching page's goal set lives beside the log in the same way (an optional ``goals`` table).
The skill's settings (:meth:`Skill.get_config`) live in the ``meta`` table, so the log alone
rebuilds the skill, by replaying it through the same ``add_demonstration`` /
``replace_demonstration`` / ``remove_demonstration`` / ``set_fitted`` calls.

Every row carries a checksum chained to the previous row's (the ``checksums`` table), checked
when the store is opened: a changed, removed or reordered record is reported by id, never
replayed silently; ``SkillStore.open(path, recover=True)`` reads the log up to the first damaged
record, read-only.

Durability (see ``docs/store.md``): WAL journal, ``synchronous=FULL``, one ``BEGIN IMMEDIATE``
transaction per recorded item, and ``record_*`` returns the new id only after ``COMMIT`` returned
(and the commit was checkpointed into the main file, unless a full disk refused the checkpoint:
the commit is then in the fsynced WAL). A process killed at any instant therefore loses at most
the item it had not yet acknowledged. A new store (``create``, ``copy_to``) is built under a
temporary name and appears at its path only complete. Several processes may write at once: SQLite
serialises the writers, and each writer first replays the events the others committed, so the ids
are the commit order and every process's skill equals the one the log rebuilds.

The file is a plain SQLite 3 database (``sqlite3 teachable.db .schema`` shows the tables), marked
with ``PRAGMA application_id`` and ``PRAGMA user_version`` so that a foreign or newer file is
refused with a :class:`StoreError` rather than misread.

Modules: ``_schema`` (the tables and the array encoding), ``_database`` (connections,
transactions, creation), ``_migration`` (older formats to this one), ``_chain`` (checksums),
``_log`` (the replay, undo, redo and fit state machine), ``_event_log`` (:class:`EventLog`, a
file's log and its replayed state: the interface the other modules use), ``_recording`` (the
writes), ``_checks`` (input checks), ``_goals`` (the goal set), ``_opening`` (identify, check,
migrate, verify, replay), ``_copy`` (copies and backups), ``_publish`` (new files built under a
temporary name, then moved into place), ``_store`` (the :class:`SkillStore` facade).
"""

from ._chain import Damage, Verification
from ._records import Event, Goal, Item, StoreError
from ._schema import APPLICATION_ID, FORMAT_VERSION, READABLE_VERSIONS, SOURCES
from ._store import SkillStore

__all__ = ["SkillStore", "StoreError", "Item", "Event", "Goal", "Damage", "Verification",
           "SOURCES", "FORMAT_VERSION", "READABLE_VERSIONS", "APPLICATION_ID"]
