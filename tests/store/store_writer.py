"""Helper process for tests/store/test_store.py: writes to a skill store and acknowledges each item.

    python tests/store/store_writer.py PATH --tag 0 [--count N] [--wait] [--hold]

Prints ``ready`` once the store is open; with ``--wait`` then waits for a line on stdin (so that
two writers start together). Each recorded item's id is printed *after* ``record_demonstration``
returned, i.e. after its commit: a printed id is an acknowledged item. ``--count 0`` writes until
killed. ``--hold`` instead opens a write transaction, inserts an item without committing, prints
``holding`` and sleeps (to be killed inside the transaction). Ends with ``done <n_demos>``.

    python tests/store_writer.py PATH --fit-pause "COMMIT"

fits the store's skill (``build_skill().fit_hyperparameters()``) and records the fit; when
SQLite is about to run the first statement of that recording that starts with the given text,
prints ``paused <statement>`` and sleeps (to be killed at that point of the transaction).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from teachable.store import SkillStore


def trajectory(tag: int, i: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, 20 + i % 7)
    return np.column_stack([s * (1 + 0.01 * i), np.sin(np.pi * s) * (tag + 1)])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("path")
    parser.add_argument("--tag", type=int, default=0)
    parser.add_argument("--count", type=int, default=0)
    parser.add_argument("--wait", action="store_true")
    parser.add_argument("--hold", action="store_true")
    parser.add_argument("--fit-pause", default=None)
    args = parser.parse_args()
    store = SkillStore.open(args.path)
    print("ready", flush=True)
    if args.fit_pause is not None:
        pause_in_fit_recording(store, args.fit_pause)
        return
    if args.wait:
        sys.stdin.readline()
    if args.hold:
        connection = store._db()  # the test kills us inside this open transaction
        connection.execute("BEGIN IMMEDIATE")
        connection.execute(
            "INSERT INTO events (kind, created, source, n_context_dims, context, n_samples, "
            "n_dims, trajectory) VALUES ('record', 'now', 'human', 1, ?, 2, 1, ?)",
            (np.zeros(1).tobytes(), np.zeros(2).tobytes()))
        print("holding", flush=True)
        time.sleep(60)
        return
    i = 0
    while args.count == 0 or i < args.count:
        context = [0.01 * i, float(args.tag)]
        item_id = store.record_demonstration(context, trajectory(args.tag, i))
        print(item_id, flush=True)  # acknowledged: the commit has returned
        i += 1
    print("done", len(store.skill), flush=True)
    store.close()


def pause_in_fit_recording(store: SkillStore, prefix: str) -> None:
    """Record a fit, sleeping when SQLite starts the first statement beginning with
    ``prefix`` from the fit event's INSERT on (SQLite's trace callback runs before the
    statement executes)."""
    skill = store.build_skill().fit_hyperparameters()
    inserted = []

    def pause(statement: str) -> None:
        statement = statement.lstrip()
        if statement.startswith("INSERT INTO events"):
            inserted.append(statement)
        if inserted and statement.startswith(prefix):
            print("paused", statement.split()[0], flush=True)
            time.sleep(60)

    store._db().set_trace_callback(pause)
    event = store.record_fit(skill)
    store._db().set_trace_callback(None)
    print("recorded", event, flush=True)


if __name__ == "__main__":
    main()
