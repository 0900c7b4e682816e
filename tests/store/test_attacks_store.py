"""Replays of the attacks on stores and skill files of issue 12 (items 5, 6 and 8).

Targets: 0 raw exceptions (every damaged or hostile file gives a StoreError or a ValueError
that says what is wrong), 0 silent damage (every flipped byte in a record is reported, by id;
a file that opens holds exactly what was written), 0 lost acknowledged items across SIGKILL,
also when the WAL is deleted or damaged afterwards.
"""

import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_replays_as_written, smooth_trajectory
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.cli import main
from teachable.store import FORMAT_VERSION, SkillStore, StoreError

WRITER = Path(__file__).with_name("store_writer.py")
DATA = Path(__file__).with_name("data")


def make_config(**overrides):
    settings = dict(n_basis=6, n_steps=30, kernel=ConstantKernel(1.0, "fixed") * RBF(0.7, "fixed"))
    settings.update(overrides)
    return Skill(**settings).get_config()


def fill(path, n_items=12):
    """A store with records, a refinement, an undo and goals; returns what it holds."""
    with SkillStore.create(path, make_config()) as store:
        ids = [store.record_demonstration([0.1 * i, 0.05 * i],
                                          smooth_trajectory([0.1 * i, 1.0], 40 + i))
               for i in range(n_items)]
        store.record_refinement(ids[2], 0.9 * smooth_trajectory([0.2, 1.0], 33))
        store.undo()
        store.add_goals([[0.1, 0.2], [0.3, 0.4]])
        return snapshot(store)


def snapshot(store):
    """Everything a store holds, as plain values."""
    return {"config": store.config,
            "items": [(i.id, i.source, i.replaces, i.context.tobytes(), i.trajectory.tobytes(),
                       None if i.times is None else i.times.tobytes())
                      for i in store.items(active_only=False)],
            "events": [(e.id, e.kind, e.undoes, e.created) for e in store.history()],
            "goals": [(g.id, g.context.tobytes()) for g in store.goals()]}


def raw_sql(path, *statements):
    """Run statements on the file with a plain connection, triggers dropped (a hostile edit)."""
    connection = sqlite3.connect(path, isolation_level=None)
    for name in ("events_no_update", "events_no_delete", "meta_no_update", "goals_no_update",
                 "goals_no_delete", "checksums_no_update", "checksums_no_delete"):
        connection.execute(f"DROP TRIGGER IF EXISTS {name}")
    for statement in statements:
        connection.execute(statement)
    connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    connection.close()


# ---------------------------------------------------------------------------- silent damage
def test_every_flipped_byte_in_a_record_is_reported_by_id(tmp_path):
    path = tmp_path / "s.db"
    fill(path)
    clean = path.read_bytes()
    with SkillStore.open(path) as store:
        records = {item.id: item for item in store.items(active_only=False)}
    flipped = 0
    for item_id, item in records.items():
        start = clean.find(item.trajectory.astype("<f8").tobytes())
        assert start > 0, "the trajectory blob is stored as is"
        size = len(item.trajectory.tobytes())
        for offset in (0, 7, size // 2, size - 1):
            data = bytearray(clean)
            data[start + offset] ^= 0x10          # one bit: a valid float, a changed value
            path.write_bytes(bytes(data))
            with pytest.raises(StoreError, match=rf"event {item_id}: its content does not match"):
                SkillStore.open(path)
            flipped += 1
    path.write_bytes(clean)
    assert flipped == 4 * len(records)


def test_random_byte_flips_are_reported_or_harmless(tmp_path):
    """Flip 1-4 random bytes anywhere in the file (40 files): every file that opens holds
    exactly what was written; every other one gives a StoreError, nothing else."""
    path = tmp_path / "s.db"
    original = fill(path)
    clean = path.read_bytes()
    rng = np.random.default_rng(12)
    outcomes = {"reported": 0, "harmless": 0}
    for _ in range(40):
        data = bytearray(clean)
        for position in rng.integers(100, len(data), size=rng.integers(1, 5)):
            data[position] ^= int(rng.integers(1, 256))
        path.write_bytes(bytes(data))
        for suffix in ("-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
        try:
            with SkillStore.open(path) as store:
                assert snapshot(store) == original, "a damaged store opened with other content"
            outcomes["harmless"] += 1
        except StoreError:
            outcomes["reported"] += 1
    assert outcomes["reported"] >= 5, outcomes      # most flips hit records or pages


def test_a_damaged_store_opens_read_only_up_to_the_last_good_record(tmp_path):
    path = tmp_path / "s.db"
    fill(path)
    with SkillStore.open(path) as store:
        target = store.item(5)
    clean = path.read_bytes()
    start = clean.find(target.trajectory.astype("<f8").tobytes())
    data = bytearray(clean)
    data[start + 3] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"damaged \(event 5: .*recover=True"):
        SkillStore.open(path)
    with SkillStore.open(path, recover=True) as store:
        assert store.read_only and [d.row_id for d in store.verification.damage] == [5]
        assert store.item_ids == (1, 2, 3, 4)         # the log before event 5
        assert store.goals() == []                    # the goals were written after it
        with pytest.raises(StoreError, match="read-only"):
            store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 1.0], 20))
    assert path.read_bytes() == bytes(data)           # recovering never writes


@pytest.mark.parametrize("edit, message", [
    ("DELETE FROM events WHERE id = 4", r"event 4: it is missing"),
    ("DELETE FROM checksums WHERE tbl = 'events' AND row_id = 4", r"event 4: it has no checksum"),
    ("INSERT INTO events (kind, created, source, n_context_dims, context, n_samples, n_dims, "
     "trajectory) SELECT kind, created, source, n_context_dims, context, n_samples, n_dims, "
     "trajectory FROM events WHERE id = 1", r"event 15: it has no checksum"),
    ("UPDATE events SET created = '2020-01-01' WHERE id = 2", r"event 2: its content"),
    ("UPDATE meta SET value = replace(value, '\"n_basis\": 6', '\"n_basis\": 7')",
     r"setting 2: its content"),
    ("UPDATE goals SET context = zeroblob(16) WHERE id = 1", r"goal event 1: its content"),
    ("UPDATE checksums SET digest = zeroblob(32) WHERE seq = 6", r"event 2: its content"),
], ids=["row-deleted", "checksum-deleted", "row-added", "time-changed", "setting-changed",
        "goal-changed", "checksum-changed"])
@pytest.mark.slow
def test_edits_behind_the_store_are_reported(tmp_path, edit, message):
    path = tmp_path / "s.db"
    fill(path)
    raw_sql(path, edit)
    with pytest.raises(StoreError, match=message):
        SkillStore.open(path)


def test_a_removed_tail_is_reported(tmp_path):
    """The last events and their checksums removed together: AUTOINCREMENT remembers them."""
    path = tmp_path / "s.db"
    fill(path)
    raw_sql(path, "DELETE FROM events WHERE id >= 13",
            "DELETE FROM checksums WHERE tbl = 'events' AND row_id >= 13")
    with pytest.raises(StoreError, match=r"event 13: ids 13..14 were written, but they"):
        SkillStore.open(path)


def test_verify_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "s.db"
    fill(path)
    assert main(["store-info", "--store", str(path), "--verify"]) == 0
    assert "checksums    ok (" in capsys.readouterr().out
    raw_sql(path, "UPDATE events SET created = 'x' WHERE id = 3",
            "UPDATE goals SET created = 'x' WHERE id = 2")
    assert main(["store-info", "--store", str(path)]) == 1
    err = capsys.readouterr().err
    assert "is damaged" in err and "--verify" in err and "Traceback" not in err
    assert main(["store-info", "--store", str(path), "--verify"]) == 1
    out, err = capsys.readouterr()
    assert "DAMAGED: 2 record(s); intact up to event 2" in out
    assert "damaged: event 3: its content" in err and "damaged: goal event 2: its content" in err


# ---------------------------------------------------------------------------- old stores
def test_a_format_1_store_opens_replays_the_same_skill_and_is_chained(tmp_path):
    """tests/store/data/store_v1.db was written by teachable at commit 41d5891 (format 1);
    store_v1_expected.npz holds that teachable's predictions from it."""
    path = tmp_path / "old.db"
    path.write_bytes((DATA / "store_v1.db").read_bytes())
    expected = np.load(DATA / "store_v1_expected.npz")
    with SkillStore.open(path, recover=True) as store:        # read-only: not migrated
        assert not store.verification.chained
    assert path.read_bytes() == (DATA / "store_v1.db").read_bytes()
    with SkillStore.open(path) as store:
        assert store.verification.chained and store.verification.ok
        assert store.item_ids == tuple(expected["item_ids"])
        assert_replays_as_written(store, expected)
        store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5], 30))
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION
    raw_sql(path, "UPDATE events SET created = 'x' WHERE id = 1")   # a migrated row
    with pytest.raises(StoreError, match="event 1: its content"):
        SkillStore.open(path)


# ---------------------------------------------------------------------------- lost items
def _writer(path, *args):
    return subprocess.Popen([sys.executable, str(WRITER), str(path), *args],
                            stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})


def _kill_after(process, n_acknowledged: int) -> list[int]:
    """Read acknowledged ids until ``n_acknowledged``, then SIGKILL the writer."""
    assert process.stdout.readline().strip() == "ready"
    ids = [int(process.stdout.readline()) for _ in range(n_acknowledged)]
    process.send_signal(signal.SIGKILL)
    rest = process.stdout.read().split()             # printed before the kill landed
    process.wait(timeout=30)
    return ids + [int(x) for x in rest if x.isdigit()]


def _damage_wal(path: Path, how: str) -> None:
    wal = Path(f"{path}-wal")
    if how == "deleted":
        wal.unlink(missing_ok=True)
        Path(f"{path}-shm").unlink(missing_ok=True)
    elif how == "first-frame-flipped" and wal.exists() and wal.stat().st_size > 200:
        data = bytearray(wal.read_bytes())
        data[32 + 24 + 50] ^= 0xFF                # inside the first frame's page
        wal.write_bytes(bytes(data))
    elif how == "truncated" and wal.exists():
        os.truncate(wal, wal.stat().st_size // 3)


@pytest.mark.slow
def test_sigkill_then_wal_damage_loses_no_acknowledged_item(tmp_path):
    """A writer SIGKILLed four times; after each kill the WAL is kept, deleted, damaged in its
    first frame or truncated. Every acknowledged item is still there (each commit is
    checkpointed into the main file before it is acknowledged)."""
    path = tmp_path / "s.db"
    SkillStore.create(path, make_config()).close()
    acknowledged = []
    for round_, how in enumerate(["kept", "deleted", "first-frame-flipped", "truncated"]):
        acknowledged += _kill_after(_writer(path, "--tag", str(round_)), 12 + 5 * round_)
        _damage_wal(path, how)
        with SkillStore.open(path) as store:
            assert store.verification.ok
            missing = sorted(set(acknowledged) - set(store.item_ids))
            assert missing == [], f"after a kill and a WAL {how}: lost items {missing}"
            assert store.integrity_check() == "ok"


def test_a_store_deleted_while_open_refuses_to_acknowledge(tmp_path):
    path = tmp_path / "s.db"
    with SkillStore.create(path, make_config()) as store:
        store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 1.0], 20))
        for suffix in ("", "-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
        with pytest.raises(StoreError, match="was deleted or replaced while the store was open"):
            store.record_demonstration([1.0, 0.0], smooth_trajectory([1.0, 1.0], 20))
    with pytest.raises(StoreError, match="does not exist"):
        SkillStore.open(path)                         # gone is an error, not a new store


# ---------------------------------------------------------------------------- hostile settings
def nested_kernel(depth: int) -> dict:
    kernel = {"kernel": "RBF", "params": {"length_scale": 1.0}}
    for _ in range(depth):
        kernel = {"kernel": "Product", "params": {"k1": kernel, "k2": {"kernel": "RBF"}}}
    return kernel


class Deep:
    """A kernel nested ``depth`` levels deep, as JSON text (json.dumps itself cannot)."""

    def __init__(self, depth: int) -> None:
        self.depth = depth

    def text(self, config: dict) -> str:
        inner = '{"kernel": "RBF", "params": {"length_scale": 1.0}}'
        head = '{"kernel": "Product", "params": {"k1": ' * self.depth
        tail = ', "k2": {"kernel": "RBF"}}}' * self.depth
        rest = json.dumps({k: v for k, v in config.items() if k != "kernel"})
        return rest[:-1] + ', "kernel": ' + head + inner + tail + "}"


def settings_text(name: str, config: dict) -> str:
    change, _ = HOSTILE[name]
    changed = change(config)
    return changed.text(config) if isinstance(changed, Deep) else json.dumps(changed)


HOSTILE = {
    "nested-600": (lambda c: Deep(600), r"nested too deeply|deep"),
    "nested-40": (lambda c: {**c, "kernel": nested_kernel(40)}, r"at most 32 kernels deep"),
    "n_basis-1e9": (lambda c: {**c, "n_basis": 10**9}, r"n_basis in \[1, 1000\], got"),
    "unknown-key": (lambda c: {**c, "colour": "red"}, r"unknown keys \['colour'\]"),
    "abstract-kernel": (lambda c: {**c, "kernel": {"kernel": "Kernel", "params": {}}},
                        r"kernel class among .*got 'Kernel'"),
    "operator-kernel": (lambda c: {**c, "kernel": {"kernel": "KernelOperator"}},
                        r"got 'KernelOperator'"),
    "unknown-parameter": (lambda c: {**c, "kernel": {"kernel": "RBF", "params": {"gamma": 1}}},
                          r"parameters of RBF among .*got \['gamma'\]"),
    "not-a-kernel-class": (lambda c: {**c, "kernel": {"kernel": "os.system"}},
                           r"got 'os.system'"),
    "json-list": (lambda c: [1, 2], r"JSON object .*got list"),
    "string-noise": (lambda c: {**c, "noise": "1e-4"}, r"noise to be a number, got str"),
    "fitted-list": (lambda c: {**c, "fitted": [1, 2]}, r"fitted to be a dict with kernel_"),
    "fitted-deep": (lambda c: {**c, "fitted": {"kernel_": nested_kernel(40), "noise_": 0.1}},
                    r"at most 32 kernels deep"),
    "wide-kernel": (lambda c: {**c, "kernel": {"kernel": "Sum", "params": {
        "k1": nested_kernel(20), "k2": {"kernel": "Sum", "params": {
            "k1": nested_kernel(20), "k2": {"kernel": "Sum", "params": {
                "k1": nested_kernel(30), "k2": nested_kernel(30)}}}}}}},
                    r"at most 256 kernels|at most 32 kernels deep"),
}


def _store_with_settings(path, config_text: str) -> None:
    SkillStore.create(path, make_config()).close()
    with sqlite3.connect(path, isolation_level=None) as connection:
        connection.execute("DROP TRIGGER meta_no_update")
        connection.execute("UPDATE meta SET value = ? WHERE key = 'skill_config'",
                           (config_text,))
    # the checksum of the setting no longer matches either: the settings are refused first


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_settings_in_a_store_give_a_store_error(tmp_path, name, capsys):
    message = HOSTILE[name][1]
    path = tmp_path / "s.db"
    _store_with_settings(path, settings_text(name, make_config()))
    with pytest.raises(StoreError, match="settings are unreadable") as raised:
        SkillStore.open(path)
    assert raised.match(message)
    assert main(["store-info", "--store", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1


def _npz(path, members: dict) -> None:
    """Write an npz whose members are raw .npy bytes (headers may lie)."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(f"{name}.npy", data)


def _npy(array=None, header=None) -> bytes:
    buffer = io.BytesIO()
    if header is None:
        np.save(buffer, array)
    else:
        np.lib.format.write_array_header_1_0(buffer, header)
        buffer.write(np.zeros(8).tobytes())
    return buffer.getvalue()


def _skill_file(path, config_text: str) -> None:
    skill = Skill(n_basis=4, n_steps=20)
    skill.add_demonstration([0.0], smooth_trajectory([0.0], 20))
    skill.save(path)
    with np.load(path) as data:
        members = {name: _npy(data[name]) for name in data.files}
    members["config"] = _npy(np.array(config_text))
    _npz(path, members)


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_settings_in_a_skill_file_give_a_value_error(tmp_path, name):
    message = HOSTILE[name][1]
    config = {"format_version": 1, **Skill(n_basis=4, n_steps=20).get_config()}
    path = tmp_path / "s.npz"
    _skill_file(path, settings_text(name, config))
    with pytest.raises(ValueError, match=message):
        Skill.load(path)


def test_a_lying_npz_header_is_refused_before_anything_is_allocated(tmp_path):
    path = tmp_path / "s.npz"
    good = tmp_path / "good.npz"
    Skill(n_basis=4, n_steps=20).save(good)
    with np.load(good) as data:
        config = _npy(data["config"])
    _npz(path, {"config": config, "contexts": _npy(np.zeros((1, 1))),
                "trajectories": _npy(header={"descr": "<f8", "fortran_order": False,
                                             "shape": (10**6, 10**6, 2)})})
    with pytest.raises(ValueError, match=r"at most \d+ values .*'trajectories' of shape "
                                         r"\(1000000, 1000000, 2\)"):
        Skill.load(path)
    _npz(path, {"config": config, "contexts": _npy(np.zeros((3, 1))),
                "trajectories": _npy(np.zeros((2, 20, 1)))})
    with pytest.raises(ValueError, match=r"same n, got \(3, 1\) and \(2, 20, 1\)"):
        Skill.load(path)
    _npz(path, {"config": config, "contexts": _npy(np.array([["a"]])),
                "trajectories": _npy(np.zeros((1, 20, 1)))})
    with pytest.raises(ValueError, match=r"'contexts' to hold real numbers"):
        Skill.load(path)


# ---------------------------------------------------------------------------- unclear errors
def test_store_fit_onto_itself_does_not_blame_the_live_wal(tmp_path, capsys):
    path = tmp_path / "s.db"
    fill(path)
    assert main(["store-fit", "--store", str(path), "--out", str(path)]) == 1
    err = capsys.readouterr().err
    assert "is the store to fit itself" in err and "wal" not in err.lower()
    with SkillStore.open(path) as store:
        with pytest.raises(StoreError, match="onto itself"):
            store.copy_to(path)
        assert store.verification.ok


def _run_as_nobody(function) -> str:
    """Run ``function() -> str`` in a forked child without root's powers (root ignores file
    permissions); return what it returned."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:               # the child: never returns into pytest
        try:
            os.close(read)
            os.setgid(65534)
            os.setuid(65534)
            text = function()
        except BaseException as error:      # noqa: BLE001  (reported to the parent)
            text = f"{type(error).__name__}: {error}"
        os.write(write, text.encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    return text


def test_a_store_in_a_read_only_folder_says_so(tmp_path):
    folder = Path(tempfile.mkdtemp(dir="/tmp"))      # reachable by an unprivileged user
    try:
        fill(folder / "s.db")
        os.chmod(folder / "s.db", 0o666)
        os.chmod(folder, 0o555)

        def attempt() -> str:
            try:
                SkillStore.open(folder / "s.db").close()
                return "opened"
            except StoreError as error:
                return f"StoreError: {error}"

        text = attempt() if os.geteuid() != 0 else _run_as_nobody(attempt)
        assert text.startswith("StoreError: cannot open the skill store"), text
        assert f"its folder {folder.resolve()} is not writable" in text
    finally:
        os.chmod(folder, 0o755)
        for child in folder.iterdir():
            child.unlink()
        folder.rmdir()


@pytest.mark.slow
def test_a_full_temporary_folder_during_a_backup_names_it(tmp_path):
    """A child limited to small files (RLIMIT_FSIZE: writes beyond fail like a full disk)."""
    path = tmp_path / "s.db"
    fill(path, n_items=40)
    target = tmp_path / "tmp" / "download.db"
    target.parent.mkdir()
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "from teachable.store import SkillStore, StoreError\n"
            f"store = SkillStore.open({str(path)!r}, recover=True)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192))\n"
            f"try:\n    store.backup({str(target)!r})\nexcept StoreError as error:\n"
            "    print(error)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
                            timeout=60)
    assert result.stderr == ""
    assert f"cannot write the copy {target} (in {target.parent})" in result.stdout
    assert "full" in result.stdout and not target.exists()


def _hostile_skill_file(path: Path, kind: str) -> None:
    good = path.with_name("good.npz")
    Skill(n_basis=4, n_steps=20).save(good)
    with np.load(good) as data:
        members = {name: _npy(data[name]) for name in data.files}
    declared = {"config huge shape": ("config", "<U1", (2**38,)),
                "contexts product overflows": ("contexts", "<f8", (2**40,) * 8),
                "contexts 401 digits": ("contexts", "<f8", (10**400, 1))}
    if kind in declared:
        name, descr, shape = declared[kind]
        members[name] = _npy(header={"descr": descr, "fortran_order": False, "shape": shape})
    elif kind == "config of 20,000,000 characters, deflated":
        members["config"] = _npy(np.array("x" * 20_000_000))
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, data in members.items():
                archive.writestr(f"{name}.npy", data)
        return
    elif kind == "starts like a zip":
        path.write_bytes(b"PK\x03\x04" + bytes(300))
        return
    _npz(path, members)


@pytest.mark.parametrize("kind, message", [
    ("config huge shape", r"at most \d+ values in an array, got 'config'"),
    ("contexts product overflows", r"at most \d+ values in an array, got 'contexts'"),
    ("contexts 401 digits", r"'contexts' of shape \(1000000000000"),
    ("config of 20,000,000 characters, deflated", r"'config' to be one string of at most"),
    ("starts like a zip", r"not an .npz archive"),
])
def test_hostile_skill_files_are_refused_before_anything_large_is_read(tmp_path, kind,
                                                                        message):
    import tracemalloc

    path = tmp_path / "s.npz"
    _hostile_skill_file(path, kind)
    assert path.stat().st_size < 200_000
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=message):
            Skill.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000, f"{peak} bytes allocated while reading {kind}"
