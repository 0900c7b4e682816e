"""Tests of the SQLite skill store: rebuild equality, history, validation, corrupt and foreign
files, and real crashes (SIGKILL) and concurrent writers in separate processes."""

import os
import signal
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import smooth_trajectory
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import NotPositiveDefiniteError, Skill
from teachable.store import APPLICATION_ID, FORMAT_VERSION, SkillStore, StoreError

WRITER = Path(__file__).with_name("store_writer.py")
GRID = np.array([[x, y] for x in np.linspace(-0.5, 1.5, 5) for y in np.linspace(-0.5, 1.5, 5)])


def make_config(**overrides):
    settings = dict(n_basis=6, n_steps=30, ridge=1e-4,
                    kernel=ConstantKernel(1.0, "fixed") * RBF(0.7, "fixed"))
    settings.update(overrides)
    return Skill(**settings).get_config()


@pytest.fixture
def store(tmp_path):
    with SkillStore.create(tmp_path / "skill.db", make_config()) as opened:
        yield opened


def n_rows(path) -> int:
    """Events in the file, read with a separate, plain sqlite3 connection."""
    with sqlite3.connect(path) as connection:
        return connection.execute("SELECT count(*) FROM events").fetchone()[0]


def assert_same_predictions(skill_a, skill_b, atol):
    assert len(skill_a) == len(skill_b)
    for context in GRID:
        a, b = skill_a.predict(context), skill_b.predict(context)
        np.testing.assert_allclose(a.mean, b.mean, rtol=0, atol=atol)
        np.testing.assert_allclose(a.variance, b.variance, rtol=0, atol=atol)
        assert abs(a.uncertainty - b.uncertainty) <= atol


def teach(store, rng):
    """A session with every kind of event; returns the same calls made on a plain Skill."""
    live = Skill.from_config(store.config)
    raw = {}

    def demo(context, source="human", n=None):
        trajectory = smooth_trajectory(context, n_samples=n or int(rng.integers(25, 80)))
        times = np.sort(rng.uniform(0, 3, len(trajectory))) if n == 33 else None
        item = store.record_demonstration(context, trajectory, times=times, source=source)
        live.add_demonstration(context, trajectory, times=times)
        raw[item] = (np.asarray(context, float), trajectory, times)
        return item

    first = demo([0.0, 0.0])
    second = demo([1.0, 0.2], n=33)
    third = demo([0.3, 1.0], source="exploration")
    # Refinement keeping the context, then one with a new context (where the movement ended).
    corrected = 0.9 * smooth_trajectory([1.0, 0.2], 41)
    refined = store.record_refinement(second, corrected)
    live.replace_demonstration(1, corrected)
    raw[refined] = (raw[second][0], corrected, None)
    moved = smooth_trajectory([0.4, 1.1], 50)
    refined_again = store.record_refinement(third, moved, context=[0.4, 1.1])
    live.replace_demonstration(2, moved, context=[0.4, 1.1])
    raw[refined_again] = (np.array([0.4, 1.1]), moved, None)
    # Undo the second refinement (third is back), then the undo walks further back.
    assert store.undo().id == refined_again
    live.replace_demonstration(2, raw[third][1], context=raw[third][0])
    fourth = demo([0.8, 0.9])
    assert store.undo().id == fourth
    live.remove_demonstration(3)
    fifth = demo([0.5, 0.5])
    return live, raw, dict(first=first, second=second, third=third, refined=refined,
                           refined_again=refined_again, fourth=fourth, fifth=fifth)


# ---------------------------------------------------------------------------- rebuild
@pytest.mark.slow
def test_rebuild_equals_live_skill(store, rng):
    live, raw, ids = teach(store, rng)
    assert store.item_ids == (ids["first"], ids["refined"], ids["third"], ids["fifth"])
    # The same calls in the same order: the arithmetic is identical, 1e-12 is generous.
    assert_same_predictions(store.skill, live, atol=1e-12)
    assert_same_predictions(store.build_skill(), live, atol=1e-12)
    path = store.path
    store.close()
    with SkillStore.open(path) as reopened:
        assert_same_predictions(reopened.skill, live, atol=1e-12)
        assert reopened.item_ids == (ids["first"], ids["refined"], ids["third"], ids["fifth"])
        # Independent reference: a fresh skill from the active items only (adds, no replace or
        # remove), i.e. a different sequence of Cholesky updates; equal up to rounding.
        fresh = Skill.from_config(reopened.config)
        for item in reopened.items():
            fresh.add_demonstration(item.context, item.trajectory, times=item.times)
        assert_same_predictions(reopened.skill, fresh, atol=1e-9)


def test_build_skill_is_independent_copy(store):
    store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    copy = store.build_skill()
    copy.add_demonstration([1.0, 1.0], smooth_trajectory([1.0, 1.0]))
    assert len(store.skill) == 1 and len(copy) == 2


def test_skill_index_mapping(store, rng):
    _, _, ids = teach(store, rng)
    items = store.items()
    assert [item.id for item in items] == list(store.item_ids)
    for index, item in enumerate(items):
        assert store.skill_index(item.id) == index
        np.testing.assert_array_equal(store.skill.demonstrations[index].context, item.context)
    with pytest.raises(ValueError, match=f"replaced by item {ids['refined']}"):
        store.skill_index(ids["second"])


# ---------------------------------------------------------------------------- history
def test_history_kept_on_refinement_and_undo(store, rng):
    _, raw, ids = teach(store, rng)
    everything = {item.id: item for item in store.items(active_only=False)}
    assert set(everything) == set(raw)  # nothing is lost, undone and replaced items included
    for item_id, (context, trajectory, times) in raw.items():
        item = everything[item_id]
        # The raw trajectory as recorded (its own length, not the skill's n_steps).
        np.testing.assert_array_equal(item.trajectory, trajectory)
        np.testing.assert_array_equal(item.context, context)
        if times is None:
            assert item.times is None
        else:
            np.testing.assert_array_equal(item.times, times)
    assert everything[ids["second"]].replaced_by == ids["refined"]
    assert everything[ids["refined"]].replaces == ids["second"]
    assert everything[ids["refined"]].source == "refinement"
    assert not everything[ids["second"]].active and everything[ids["refined"]].active
    # The undone refinement stays in the log and its target is active again.
    assert everything[ids["refined_again"]].undone_by is not None
    assert everything[ids["third"]].active and everything[ids["third"]].replaced_by is None
    assert everything[ids["third"]].source == "exploration"
    assert everything[ids["fourth"]].undone_by is not None
    kinds = [(event.kind, event.undoes) for event in store.history()]
    assert kinds.count(("record", None)) == 7
    assert ("undo", ids["refined_again"]) in kinds and ("undo", ids["fourth"]) in kinds
    assert [event.id for event in store.history()] == sorted(e.id for e in store.history())
    assert all(event.created.endswith("+00:00") for event in store.history())
    assert n_rows(store.path) == 9


def test_undo_everything_then_nothing(store):
    first = store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    second = store.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 0.0]))
    assert store.undo().id == second
    assert store.undo().id == first
    assert len(store) == 0 and len(store.skill) == 0
    before = n_rows(store.path)
    assert store.undo() is None  # nothing to undo: nothing written
    assert n_rows(store.path) == before == 4
    # The store keeps its shapes after everything was undone.
    with pytest.raises(ValueError, match=r"shape \(2,\) like the store's earlier items"):
        store.record_demonstration([1.0], smooth_trajectory([1.0, 0.0]))
    third = store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
    assert third > second and store.item_ids == (third,)


def test_events_are_append_only(store):
    store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    with sqlite3.connect(store.path) as connection:
        with pytest.raises(sqlite3.IntegrityError, match="append-only"):
            connection.execute("UPDATE events SET source = 'exploration'")
        with pytest.raises(sqlite3.IntegrityError, match="append-only"):
            connection.execute("DELETE FROM events")
        with pytest.raises(sqlite3.IntegrityError, match="write-once"):
            connection.execute("UPDATE meta SET value = '{}' WHERE key = 'skill_config'")
    assert n_rows(store.path) == 1


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize("call, message", [
    (lambda s, ids: s.record_demonstration([0.0, np.nan], smooth_trajectory([0.0, 0.0])),
     "context with finite values"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.full((20, 2), np.inf)),
     "trajectory with finite values"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0, 2.0], smooth_trajectory([0.0, 1.0])),
     r"context with shape \(2,\) like the store's earlier items, got \(3,\)"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((20, 3))),
     r"trajectory with shape \(n_samples, 2\) like the store's earlier items, got \(20, 3\)"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((1, 2))),
     r"at least 2 steps, got \(1, 2\)"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((20, 2)), times=np.ones(20)),
     "times strictly increasing"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((20, 2)),
                                           times=np.arange(19.0)),
     r"times with shape \(20,\)"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((20, 2)), source="robot"),
     "source 'human' or 'exploration', got 'robot'"),
    (lambda s, ids: s.record_demonstration([0.0, 1.0], np.zeros((20, 2)), source="refinement"),
     "record_refinement"),
    (lambda s, ids: s.record_refinement(999, np.zeros((20, 2))),
     "id of an active item, got 999"),
    (lambda s, ids: s.record_refinement(ids["second"], np.zeros((20, 2))),
     "replaced by item 4: refine item 4 instead"),
    (lambda s, ids: s.record_refinement(ids["undone"], np.zeros((20, 2))),
     "which was undone by event 6"),
    (lambda s, ids: s.record_refinement(True, np.zeros((20, 2))),
     "replaces to be an item id"),
    (lambda s, ids: s.record_refinement(ids["first"], np.zeros((20, 2)), source="teacher"),
     "source in"),
], ids=["nan-context", "inf-trajectory", "context-size", "n-dims", "one-sample",
        "times-flat", "times-length", "source", "refinement-source", "unknown-id",
        "replaced-id", "undone-id", "bool-id", "refine-source"])
@pytest.mark.slow
def test_rejected_input_writes_nothing(store, call, message):
    first = store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    second = store.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 0.0]))
    store.record_demonstration([0.0, 1.0], smooth_trajectory([0.0, 1.0]))
    assert store.record_refinement(second, smooth_trajectory([1.0, 0.1])) == 4
    undone = store.record_demonstration([1.0, 1.0], smooth_trajectory([1.0, 1.0]))
    assert store.undo().id == undone == 5
    before_rows, before_ids = n_rows(store.path), store.item_ids
    before = store.skill.predict([0.4, 0.6]).mean
    with pytest.raises(ValueError, match=message):
        call(store, dict(first=first, second=second, undone=undone))
    assert n_rows(store.path) == before_rows == 6
    assert store.item_ids == before_ids
    np.testing.assert_array_equal(store.skill.predict([0.4, 0.6]).mean, before)
    # The next item gets the next id: the rejected one did not even consume an id.
    assert store.record_demonstration([0.2, 0.2], smooth_trajectory([0.2, 0.2])) == 7


def test_item_the_skill_refuses_writes_nothing(tmp_path):
    # noise = 0 and a duplicate context: the kernel matrix is singular; the GP refuses the item
    # after it was inserted, so this exercises the rollback, not the validation before it.
    with SkillStore.create(tmp_path / "s.db", make_config(noise=0.0)) as store:
        store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
        with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
            store.record_demonstration([0.5, 0.5], 2 * smooth_trajectory([0.5, 0.5]))
        assert n_rows(store.path) == 1 and len(store) == 1
        assert store.record_demonstration([0.9, 0.1], smooth_trajectory([0.9, 0.1])) == 2
        assert len(store.skill) == 2


def test_caller_arrays_are_not_touched(store):
    context = np.array([0.3, 0.7])
    trajectory = smooth_trajectory(context, 40)
    times = np.linspace(0.0, 2.0, 40)
    copies = context.copy(), trajectory.copy(), times.copy()
    item_id = store.record_demonstration(context, trajectory, times=times)
    for array, copy in zip((context, trajectory, times), copies, strict=True):
        np.testing.assert_array_equal(array, copy)
    trajectory[:] = 0.0  # the store kept its own copy
    item = store.item(item_id)
    np.testing.assert_array_equal(item.trajectory, copies[1])
    item.trajectory[:] = 1.0  # and hands out copies
    np.testing.assert_array_equal(store.item(item_id).trajectory, copies[1])


def test_create_checks(tmp_path):
    path = tmp_path / "s.db"
    with pytest.raises(ValueError, match="empty Skill"):
        skill = Skill(n_basis=3)
        skill.add_demonstration([0.0], np.zeros((5, 1)))
        SkillStore.create(path, skill)
    with pytest.raises(ValueError, match="skill_config"):
        SkillStore.create(path, {"n_basis": 3, "kernel": "rbf"})
    assert not path.exists()  # a bad config creates no file
    SkillStore.create(path, Skill(n_basis=3)).close()
    with pytest.raises(StoreError, match="already exists"):
        SkillStore.create(path, make_config())
    with SkillStore.open(path) as store:
        assert store.config["n_basis"] == 3
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert connection.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_create_and_open_refuse_a_fill_or_flag_of_the_wrong_type(tmp_path):
    path = tmp_path / "s.db"
    with pytest.raises(ValueError, match=r"fill to be a callable fill\(store\) or None, "
                                         r"got int 5"):
        SkillStore.create(path, make_config(), fill=5)
    assert list(tmp_path.iterdir()) == []  # nothing created, not even the temporary file
    SkillStore.create(path, make_config()).close()
    for flag in ("check", "recover"):
        for value, shown in (("yes", "str 'yes'"), (1, "int 1"), (None, "None")):
            with pytest.raises(ValueError, match=f"Expected {flag} to be True or False, "
                                                 f"got {shown}"):
                SkillStore.open(path, **{flag: value})
    with SkillStore.open(path, check=np.bool_(False), recover=False) as store:
        assert len(store) == 0 and not store.read_only


def store_state(store):
    """What a refused call must leave unchanged: the rows, the items, the skill."""
    return (n_rows(store.path), store.item_ids, [e.kind for e in store.history()],
            store.skill.predict([0.4, 0.6]).mean.tolist())


@pytest.mark.parametrize("call, message", [
    (lambda s: s.record_fit({"kernel_": s.config["kernel"], "noise_": float("nan")}),
     r"Expected fitted\.noise_ to be finite and >= 0, got nan"),
    (lambda s: s.record_fit({"kernel_": s.config["kernel"], "noise_": 1e-4,
                             "promp_noise_": [1e-4, float("inf")]}),
     r"Expected fitted\.promp_noise_ to be finite and >= 0, got inf"),
    (lambda s: s.record_fit({"kernel_": s.config["kernel"], "noise_": 1e-4,
                             "promp_noise_": np.array([1e-4, 1e-4])}),
     r"Expected fitted\.promp_noise_ to be a list"),
    (lambda s: s.record_demonstrations(None),
     r"Expected items to be an iterable of \(context, trajectory, times.*got None"),
    (lambda s: s.record_demonstrations("abc"), r"Expected items to be an iterable.*got str"),
    (lambda s: s.record_demonstrations(5), r"Expected items to be an iterable.*got int 5"),
    (lambda s: s.items(active_only="no"), "Expected active_only to be True or False, got str"),
], ids=["fit-nan", "fit-inf", "fit-array", "items-none", "items-str", "items-int",
        "active-only"])
def test_bad_store_arguments_are_named_and_write_nothing(store, call, message):
    store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    store.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 0.0]))
    before = store_state(store)
    with pytest.raises(ValueError, match=message):
        call(store)
    assert store_state(store) == before
    assert store.record_demonstration([0.2, 0.2], smooth_trajectory([0.2, 0.2])) == 3


def test_item_of_an_id_that_is_not_a_record_is_a_value_error(store):
    first = store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    second = store.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 0.0]))
    assert store.undo().id == second                      # event 3 is the undo
    before = store_state(store)
    for item_id, message in [(999, "got 999$"), (3, r"got 3 \(an event of kind 'undo'"),
                             ("1", "an item id \\(int\\), got str '1'"), (None, "got None"),
                             (True, "got bool True"), (1.0, "got float 1.0")]:
        with pytest.raises(ValueError, match=f"Expected item_id to be .*{message}"):
            store.item(item_id)
    assert store_state(store) == before
    assert store.item(np.int64(first)).id == first and not store.item(second).active
    assert [item.id for item in store.items(active_only=np.bool_(False))] == [first, second]


def test_closed_store(store):
    store.close()
    store.close()  # idempotent
    with pytest.raises(StoreError, match="closed"):
        store.record_demonstration([0.0, 0.0], np.zeros((5, 2)))
    with pytest.raises(StoreError, match="closed"):
        len(store)


# ---------------------------------------------------------------------------- bad files
def foreign_database(path):
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE users (name TEXT)")
        connection.execute("INSERT INTO users VALUES ('ada')")
    return path


@pytest.mark.parametrize("make, message", [
    (lambda p: p, r"does not exist"),
    (lambda p: (p.mkdir(), p)[1], r"is not a file"),
    (lambda p: (p.write_bytes(np.random.default_rng(1).bytes(4096)), p)[1],
     r"not an SQLite database"),
    (lambda p: (p.write_text("demo,t,x0\n0,0,1\n"), p)[1], r"not an SQLite database"),
    (lambda p: (p.write_bytes(b""), p)[1], r"empty SQLite database"),
    (foreign_database, r"SQLite database with tables \['users'\]"),
], ids=["missing", "directory", "random-bytes", "csv-file", "empty-file", "foreign-sqlite"])
def test_open_refuses_non_stores(tmp_path, make, message):
    path = make(tmp_path / "file.db")
    before = path.read_bytes() if path.is_file() else None
    with pytest.raises(StoreError, match=message):
        SkillStore.open(path)
    if before is not None:
        assert path.read_bytes() == before  # refusing a file never changes it


def test_open_refuses_other_version(store):
    store.close()
    with sqlite3.connect(store.path) as connection:
        connection.execute("PRAGMA user_version = 7")
    with pytest.raises(StoreError, match="format version 7.*reads versions 1, 2.*newer"):
        SkillStore.open(store.path)


def test_open_refuses_damaged_store(tmp_path):
    path = tmp_path / "s.db"
    with SkillStore.create(path, make_config()) as store:
        for i in range(30):
            store.record_demonstration([0.1 * i, 0.0], smooth_trajectory([0.1 * i, 1.0], 200))
    with sqlite3.connect(path) as connection:  # move everything into the main file
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = bytearray(path.read_bytes())
    assert len(data) > 16 * 4096
    # Overwrite two pages in the middle with noise (as a bad disk would), header intact.
    data[8 * 4096:10 * 4096] = np.random.default_rng(2).bytes(2 * 4096)
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="damaged|malformed|not a readable"):
        SkillStore.open(path)
    truncated = tmp_path / "t.db"
    truncated.write_bytes(bytes(data[:5 * 4096]))
    with pytest.raises(StoreError, match="damaged|malformed|not a readable"):
        SkillStore.open(truncated)


# ---------------------------------------------------------------------------- several writers
def test_two_connections_see_each_other(store):
    other = SkillStore.open(store.path)
    try:
        a = store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
        b = other.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 0.0]))
        # `other` caught up with `a` before writing, so it can refine it.
        c = other.record_refinement(a, smooth_trajectory([0.0, 0.1]))
        assert (a, b, c) == (1, 2, 3)
        assert store.item_ids == other.item_ids == (c, b)
        assert store.undo().id == c  # the latest event overall, whoever wrote it
        assert other.item_ids == (a, b)
        assert_same_predictions(store.skill, other.skill, atol=0.0)
        assert store.refresh() == 0 and len(other.history()) == 4
    finally:
        other.close()


@pytest.mark.slow
def test_threads_share_one_store(store):
    errors = []

    def write(tag):
        try:
            for i in range(15):
                store.record_demonstration([0.05 * i, tag], smooth_trajectory([0.05 * i, tag]))
        except Exception as error:  # pragma: no cover - reported below
            errors.append(error)

    threads = [threading.Thread(target=write, args=(tag,)) for tag in (0.0, 1.0)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    assert len(store) == 30 and store.integrity_check() == "ok"
    with store.lock:  # while held, another thread cannot record
        writer = threading.Thread(target=write, args=(2.0,))
        writer.start()
        writer.join(timeout=0.3)
        assert writer.is_alive() and len(store) == 30
    writer.join()
    assert len(store) == 45 and not errors


def start_writer(path, *args):
    process = subprocess.Popen([sys.executable, str(WRITER), str(path), *args],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, bufsize=1)
    line = process.stdout.readline().strip()
    assert line == "ready", process.stderr.read()
    return process


@pytest.mark.slow
def test_sigkill_loses_no_acknowledged_item(store):
    path = store.path
    store.close()
    acknowledged = []
    for round_, wanted in enumerate((25, 12)):  # the second round writes to a killed store
        process = start_writer(path, "--tag", str(round_))
        try:
            for _ in range(wanted):
                line = process.stdout.readline()
                assert line, process.stderr.read()
                acknowledged.append(int(line))
        finally:
            os.kill(process.pid, signal.SIGKILL)  # mid-loop: possibly mid-transaction
            rest, _ = process.communicate(timeout=30)
        assert process.returncode == -signal.SIGKILL
        # Ids printed before the kill that the test had not read yet were acknowledged too.
        acknowledged += [int(line) for line in rest.split()]
    with SkillStore.open(path) as reopened:
        assert reopened.integrity_check() == "ok"
        present = set(reopened.item_ids)
        assert set(acknowledged) <= present
        # At most one item per kill can be committed but not yet printed.
        assert len(present) - len(acknowledged) in (0, 1, 2)
        assert len(reopened.skill) == len(present)
        assert len(acknowledged) == len(set(acknowledged))


@pytest.mark.slow
def test_sigkill_inside_a_transaction(store):
    store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 0.0]))
    path = store.path
    store.close()
    process = start_writer(path, "--hold")
    assert process.stdout.readline().strip() == "holding"
    os.kill(process.pid, signal.SIGKILL)  # killed holding the write lock, row not committed
    process.communicate(timeout=30)
    with SkillStore.open(path) as reopened:
        assert reopened.integrity_check() == "ok"
        assert reopened.item_ids == (1,)
        assert n_rows(path) == 1
        # The lock died with the process: writing works at once.
        assert reopened.record_demonstration([1.0, 1.0], smooth_trajectory([1.0, 1.0])) == 2


@pytest.mark.slow
def test_two_processes_write_at_once(store):
    path = store.path
    store.close()
    n = 40
    # Released together, the two contend for the write lock (in one run the commits went
    # 19 x A, 40 x B, 21 x A: each waited in busy_timeout for the other). The order is not
    # asserted, as it depends on scheduling; what must hold is below.
    writers = [start_writer(path, "--tag", str(tag), "--count", str(n), "--wait")
               for tag in (0, 1)]
    for process in writers:  # both are open and waiting: release them together
        process.stdin.write("go\n")
        process.stdin.flush()
    outputs = []
    for process in writers:
        out, err = process.communicate(timeout=60)
        assert process.returncode == 0, err
        outputs.append(out.split())
    ids = [[int(token) for token in out[:-2]] for out in outputs]
    assert all(out[-2] == "done" for out in outputs)
    assert [len(each) for each in ids] == [n, n]
    assert all(each == sorted(each) for each in ids)
    # Each writer's live skill caught up with the other's items (ids are 1..2n, no undos).
    for out, each in zip(outputs, ids, strict=True):
        assert max(each) <= int(out[-1]) <= 2 * n
    with SkillStore.open(path) as reopened:
        assert reopened.integrity_check() == "ok"
        assert sorted(reopened.item_ids) == sorted(ids[0] + ids[1]) == list(range(1, 2 * n + 1))
        tags = {item.id: item.context[1] for item in reopened.items()}
        assert {tags[i] for i in ids[0]} == {0.0} and {tags[i] for i in ids[1]} == {1.0}
        assert len(reopened.build_skill()) == 2 * n


# ---------------------------------------------------------------------------- backup
def test_backup_is_a_single_consistent_file(store, tmp_path):
    for i in range(5):
        store.record_demonstration([0.2 * i, 0.0], smooth_trajectory([0.2 * i, 1.0]))
    store.undo()
    copy = store.backup(tmp_path / "download.db")
    with pytest.raises(StoreError, match="already exists"):
        store.backup(copy)
    with sqlite3.connect(copy) as connection:
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    with SkillStore.open(copy) as restored:
        assert restored.item_ids == store.item_ids
        assert [e.describe() for e in restored.history()] == [
            e.describe() for e in store.history()]
        assert_same_predictions(restored.skill, store.skill, atol=0.0)


# ---------------------------------------------------------------------------- goals
def test_goals_are_an_append_only_set_kept_across_opens(store, rng):
    assert store.goals() == [] and not store.goals_written       # no table until the first goal
    assert store._db().execute("SELECT name FROM sqlite_schema WHERE name = 'goals'").fetchone() \
        is None
    ids = store.add_goals([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    store.remove_goal(ids[1])
    store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
    path = store.path
    store.close()
    with SkillStore.open(path) as reopened:
        goals = reopened.goals()
        assert [g.id for g in goals] == [ids[0], ids[2]] and reopened.goals_written
        np.testing.assert_array_equal(goals[1].context, [5.0, 6.0])
        with SkillStore.open(path) as other:                       # another connection's edit
            other.add_goals([[7.0, 8.0]])
        assert [g.context.tolist() for g in reopened.goals()][-1] == [7.0, 8.0]
        connection = sqlite3.connect(path)
        for statement in ("UPDATE goals SET kind = 'add'", "DELETE FROM goals"):
            with pytest.raises(sqlite3.DatabaseError, match="goals are append-only"):
                connection.execute(statement)
        connection.close()
        assert reopened.integrity_check() == "ok"


@pytest.mark.parametrize("contexts, message", [
    ([1.0, 2.0], r"shape \(n_goals, n_context_dims\), got \(2,\)"),
    ([[1.0, 2.0], [3.0]], "ragged"),
    ([[1.0, 2.0, 3.0]], r"shape \(n_goals, 2\) like the store's items and goals"),
    ([[1.0, np.nan]], "finite"),
    ([[1.0, 2.0], [1.0, 2.0]], "twice"),
    ([[9.0, 9.0]], "already in the goal set"),
])
@pytest.mark.slow
def test_bad_goals_are_refused_and_write_nothing(store, contexts, message):
    store.add_goals([[9.0, 9.0]])
    store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
    before = store._db().execute("SELECT COUNT(*) FROM goals").fetchone()[0]
    with pytest.raises(ValueError, match=message):
        store.add_goals(contexts)
    for goal_id in (99, True, "1"):
        with pytest.raises(ValueError, match="id of a goal in the set"):
            store.remove_goal(goal_id)
    assert store._db().execute("SELECT COUNT(*) FROM goals").fetchone()[0] == before


# ---------------------------------------------------------------------------- redo
@pytest.mark.slow
def test_redo_walks_forward_through_undos_and_the_log_replays_it(store, rng):
    contexts = [np.array([0.1, 0.2]), np.array([0.8, 0.3])]
    a = store.record_demonstration(contexts[0], smooth_trajectory(contexts[0]))
    b = store.record_demonstration(contexts[1], smooth_trajectory(contexts[1]),
                                   source="exploration")
    times = np.sort(rng.uniform(0, 2, 40))
    c = store.record_refinement(b, smooth_trajectory(contexts[1] + 0.05, n_samples=40), times=times)
    reference = store.build_skill()
    n_before = n_rows(store.path)
    assert store.redoable is None and store.redo() is None
    assert n_rows(store.path) == n_before                       # nothing to redo: nothing written
    assert store.undoable == c
    for _ in range(3):
        store.undo()
    assert len(store) == 0 and store.redoable == a and store.undoable is None
    first = store.redo()                                        # a again, as a new record
    assert first.id not in (a, b, c) and first.source == "human" and first.replaces is None
    np.testing.assert_array_equal(first.context, contexts[0])
    second = store.redo()                                       # b again
    assert second.source == "exploration"
    third = store.redo()                                        # c again: it replaces b's copy
    assert third.replaces == second.id and store.redoable is None and store.redo() is None
    assert store.history()[-1].describe() == f"{third.id} refinement (replaces {second.id}, " \
        f"redo of {c})"
    assert store.history()[-3].redoes == a
    np.testing.assert_array_equal(third.times, times)
    assert store.item_ids == (first.id, third.id)
    assert_same_predictions(store.skill, reference, atol=1e-12)
    assert store.undoable == third.id
    store.undo()                                                # undo and redo the redone copy
    assert store.redoable == third.id and store.undoable == second.id
    assert store.redo().replaces == second.id
    path = store.path
    store.close()
    with SkillStore.open(path) as reopened:                     # the replay agrees
        assert_same_predictions(reopened.skill, reference, atol=1e-12)
        assert reopened.redoable is None
        reopened.undo()
        reopened.undo()
        assert reopened.redoable == second.id


def test_a_new_record_ends_what_redo_can_bring_back(store):
    a = store.record_demonstration([0.1, 0.2], smooth_trajectory([0.1, 0.2]))
    store.undo()
    assert store.redoable == a
    store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
    assert store.redoable is None and store.redo() is None
    store.undo()                                                # only the new one comes back
    assert store.redo().context.tolist() == [0.5, 0.5]


# ---------------------------------------------------------------------------- copy_to
@pytest.mark.slow
def test_copy_to_replays_the_whole_log_with_new_settings(store, rng, tmp_path):
    reference, _, _ = teach(store, rng)            # records, refinements, undos of every kind
    store.add_goals([[0.2, 0.3], [0.9, 0.1]])
    store.remove_goal(store.goals()[0].id)
    plain = store.copy_to(tmp_path / "copy.db")
    assert [e for e in plain.history()] == store.history()          # same ids, kinds, times
    assert plain.item_ids == store.item_ids and plain.redoable == store.redoable
    assert [(g.id, g.context.tolist()) for g in plain.goals()] == \
        [(g.id, g.context.tolist()) for g in store.goals()]
    assert_same_predictions(plain.skill, store.skill, atol=0)
    assert_same_predictions(plain.skill, reference, atol=1e-9)
    plain.close()
    other = make_config(kernel=ConstantKernel(2.0, "fixed") * RBF(0.3, "fixed"), noise=1e-3)
    with store.copy_to(tmp_path / "other.db", other) as copied:
        assert copied.config == other and copied.item_ids == store.item_ids
        fresh = Skill.from_config(other)            # the active items, with the new settings
        for item in store.items():
            fresh.add_demonstration(item.context, item.trajectory, item.times)
        assert_same_predictions(copied.skill, fresh, atol=1e-9)
    with pytest.raises(StoreError, match="already exists"):
        store.copy_to(tmp_path / "other.db")


def test_copy_to_refuses_settings_the_log_cannot_be_replayed_with(store, tmp_path):
    context = np.array([0.4, 0.4])
    store.record_demonstration(context, smooth_trajectory(context))
    store.record_demonstration(context, smooth_trajectory(context, n_samples=31))  # same context
    with pytest.raises(StoreError, match="cannot copy .* with these settings"):
        store.copy_to(tmp_path / "bad.db", make_config(noise=0.0))
    assert not any(p.name.startswith("bad.db") for p in tmp_path.iterdir())
