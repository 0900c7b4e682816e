"""What ``teachable import`` and a store refuse leaves nothing behind, and every refusal from
the command line is one ``error:`` line with status 1, never a traceback.

- A refused import leaves an existing store as it was and creates no new one: a file whose
  second demonstration the skill refuses (a sample of 1e308, finite but overflowing when
  resampled; two demonstrations of one context with ``--noise 0``); the fixed file imports.
- A finite trajectory whose ProMP weights overflow is refused before anything is written, by
  a store as by ``Skill.load``.
- Hostile import files: a small ``.npy`` (also inside an ``.npz``) declaring a huge shape, a
  CSV field over the CSV reader's limit, a folder named like a CSV file.
- Permissions, as an unprivileged user (uid 65534, the commands run with ``setuid`` in the
  child): ``store-info``, ``export`` and ``serve`` on a store in a folder the user cannot
  search, ``export --out`` and ``import`` into a folder the user cannot write.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import smooth_trajectory

from teachable import Skill
from teachable.cli import main
from teachable.store import SkillStore

NOBODY = 65534


def _csv(path: Path, demos: dict[str, np.ndarray], contexts: dict | None = None) -> Path:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["demo", "x0", "x1"] + (["c0"] if contexts else []))
        for label, trajectory in demos.items():
            for row in trajectory:
                writer.writerow([label, *(repr(float(v)) for v in row)]
                                + ([contexts[label]] if contexts else []))
    return path


def _ramp(offset: float, n: int = 30) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([s + offset, 0.5 * s + offset ** 2])


def _contents(path: Path) -> tuple:
    with SkillStore.open(path) as store:
        return (len(store.history()), [item.trajectory.tobytes() for item in store.items()],
                store.config)


def _import(capsys, *arguments) -> tuple[int, str]:
    capsys.readouterr()
    status = main(["import", *map(str, arguments)])
    return status, capsys.readouterr().err


def _one_error(status: int, err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert status == 1 and len(lines) == 1 and ": error: " in lines[0], err
    assert "Traceback" not in err and all(word in err for word in words), err


# ---------------------------------------------------------------------------- all or nothing
def test_an_import_the_skill_refuses_in_part_records_nothing(tmp_path, capsys):
    store = tmp_path / "s.db"
    first = _csv(tmp_path / "first.csv", {"z": _ramp(0.0)})
    assert _import(capsys, first, "--store", store, "--model", "thesis", "--n-steps", 50)[0] == 0
    before = _contents(store)
    huge = _ramp(0.6)
    huge[5, 0] = 1e308                      # finite: the reader accepts it
    bad = _csv(tmp_path / "ab.csv", {"a": _ramp(0.3), "b": huge})
    _one_error(*_import(capsys, bad, "--store", store), "demo 'b' of", "nothing is recorded")
    assert _contents(store) == before       # demo a is not in the store
    fixed = _csv(tmp_path / "ab.csv", {"a": _ramp(0.3), "b": _ramp(0.6)})
    assert _import(capsys, fixed, "--store", store)[0] == 0
    assert _contents(store)[0] == before[0] + 3     # the two items, then the fit to all three


def test_an_import_of_one_context_twice_without_noise_records_nothing(tmp_path, capsys):
    store = tmp_path / "s.db"
    one = _csv(tmp_path / "one.csv", {"z": _ramp(0.0)}, {"z": 0.1})
    assert _import(capsys, one, "--store", store, "--model", "thesis", "--noise", 0)[0] == 0
    before = _contents(store)
    same = _csv(tmp_path / "same.csv", {"a": _ramp(0.2), "b": _ramp(0.4)}, {"a": 0.5, "b": 0.5})
    _one_error(*_import(capsys, same, "--store", store), "demo 'b' of", "positive definite")
    assert _contents(store) == before
    for extra in ([], ["--no-fit"]):                  # a new store: none is created
        new = tmp_path / f"new{len(extra)}.db"
        _one_error(*_import(capsys, same, "--store", new, "--model", "thesis", "--noise", 0,
                            *extra), "demo 'b' of")
        assert sorted(p.name for p in tmp_path.iterdir()) == ["one.csv", "s.db", "same.csv"]


def test_a_store_refuses_a_trajectory_whose_weights_overflow(tmp_path):
    path = tmp_path / "s.db"
    with SkillStore.create(path, Skill(n_basis=5, n_steps=50).get_config()) as store:
        store.record_demonstration([0.0], smooth_trajectory([0.0], 50))
        store.record_demonstration([1.0], smooth_trajectory([1.0], 50))
        for value in (1e308, 1e200, -1e160):
            with pytest.raises(ValueError, match="encode with finite ProMP weights"):
                store.record_demonstration([0.5], np.full((50, 2), value))
        with pytest.raises(ValueError, match="item 1 of 2: .*finite ProMP weights"):
            store.record_demonstrations([([0.3], smooth_trajectory([0.3], 50), None),
                                         ([0.6], np.full((50, 2), 1e308), None)])
        assert len(store.history()) == 2 and np.all(np.isfinite(store.skill.predict([0.5]).mean))
    with SkillStore.open(path) as store:
        assert len(store) == 2
        assert np.all(np.isfinite(store.skill.predict([0.0]).mean))


@pytest.mark.parametrize("model", [{}, {"weight_covariance": "learned", "normalize": True}])
def test_skill_load_refuses_a_file_whose_weights_overflow(tmp_path, model):
    skill = Skill(n_basis=5, n_steps=50, **model)
    skill.add_demonstration([0.0], smooth_trajectory([0.0], 50))
    path = tmp_path / "s.npz"
    skill.save(path)
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["trajectories"] = np.full((1, 50, 2), 1e308)
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="demonstration 0 the skill refuses.*finite ProMP"):
        Skill.load(path)
    with pytest.raises(ValueError, match="finite ProMP weights"):
        skill.add_demonstration([1.0], np.full((50, 2), 1e200))
    assert len(skill) == 1 and np.all(np.isfinite(skill.predict([0.5]).mean))


# ---------------------------------------------------------------------------- hostile files
def _npy_header(shape, size: int = 128) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buffer, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buffer.getvalue().ljust(size, b"\0")


def _hostile_files(folder: Path) -> dict[str, Path]:
    files = {"npy": folder / "big.npy", "npz": folder / "big.npz", "csv": folder / "wide.csv",
             "folder": folder / "demos.csv", "zip": folder / "fake.npz"}
    files["npy"].write_bytes(_npy_header((2**36, 100, 2)))
    with zipfile.ZipFile(files["npz"], "w") as archive:
        archive.writestr("trajectories.npy", _npy_header((2**36, 100, 2)))
    files["csv"].write_text("demo,x0,x1\na,1," + "1" * 140_000 + "\n")
    files["folder"].mkdir()
    files["zip"].write_bytes(b"PK\x03\x04" + bytes(200))
    return files


@pytest.mark.parametrize("kind, words", [
    ("npy", "at most 134217728 values"), ("npz", "'trajectories' of shape (68719476736"),
    ("csv", "field larger than field limit"), ("folder", "which is a folder"),
    ("zip", "could not read")])
def test_hostile_import_files_are_one_error_line_and_no_store(tmp_path, capsys, kind, words):
    path = _hostile_files(tmp_path)[kind]
    store = tmp_path / "s.db"
    _one_error(*_import(capsys, path, "--store", store), words)
    assert not store.exists() and not list(tmp_path.glob(".s.db*"))


# ---------------------------------------------------------------------------- permissions
def _cli_as_unprivileged_user(arguments: list[str], cwd: Path) -> tuple[int, str]:
    """Run ``teachable ARGUMENTS`` in a forked child that dropped root's powers (root ignores
    file permissions; this interpreter is not reachable by another user, so the child runs
    the CLI's ``main`` itself, not a new program): its status and what it wrote to stderr."""
    import uvicorn  # noqa: F401

    import teachable.web.app  # noqa: F401  (imported here: the child may not read the stdlib)
    from teachable.cli import build_parser

    build_parser()              # imports every command's module

    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:               # the child: never returns into pytest
        status = 2
        try:
            os.close(read)
            os.dup2(write, 2)
            sys.stderr = os.fdopen(2, "w", buffering=1)
            if os.geteuid() == 0:
                os.setgroups([])
                os.setgid(NOBODY)
                os.setuid(NOBODY)
            os.chdir(cwd)
            status = main(arguments)
        except BaseException:           # noqa: BLE001  (a traceback: what the test refuses)
            import traceback

            traceback.print_exc()
        finally:
            sys.stderr.flush()
            os._exit(status)
    os.close(write)
    with os.fdopen(read) as pipe:
        err = pipe.read()
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), err


@pytest.fixture
def folders():
    """A folder any user can use, holding a store, ``locked/`` (a store the user cannot
    search for) and ``read-only/`` (a folder the user cannot write)."""
    folder = Path(tempfile.mkdtemp(dir="/tmp"))
    try:
        os.chmod(folder, 0o777)
        with SkillStore.create(folder / "s.db", Skill(n_basis=4, n_steps=20)) as store:
            store.record_demonstration([0.1], smooth_trajectory([0.1], 20))
            store.record_demonstration([0.9], smooth_trajectory([0.9], 20))
        os.chmod(folder / "s.db", 0o666)
        (folder / "locked").mkdir()
        shutil.copy(folder / "s.db", folder / "locked" / "s.db")
        os.chmod(folder / "locked", 0o666)        # readable, not searchable
        (folder / "read-only").mkdir(mode=0o555)
        os.chmod(folder / "read-only", 0o555)
        _csv(folder / "one.csv", {"z": _ramp(0.0)})
        yield folder
    finally:
        os.chmod(folder / "locked", 0o755)
        os.chmod(folder / "read-only", 0o755)
        shutil.rmtree(folder)


@pytest.mark.parametrize("arguments, words", [
    ("store-info --store locked/s.db", "locked cannot be searched"),
    ("export --store locked/s.db --context 0.5 --out x.json", "locked cannot be searched"),
    ("serve --store locked/s.db --port 0", "cannot search the folder locked"),
    ("export --store s.db --context 0.5 --out read-only/x.json", "read-only is not writable"),
    ("import one.csv --store read-only/new.db", "read-only is not writable"),
    ("import one.csv --store locked/new.db", "locked cannot be searched"),
    ("store-fit --store s.db --out read-only/fitted.db", "read-only is not writable"),
])
@pytest.mark.slow
def test_what_a_user_may_not_reach_is_one_error_line(folders, arguments, words):
    before = sorted(p.name for p in folders.iterdir())
    status, err = _cli_as_unprivileged_user(arguments.split(), folders)
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert status == 1 and "Traceback" not in err, err
    assert len(errors) == 1 and words in errors[0], err
    assert sorted(p.name for p in folders.iterdir() if p.suffix != ".json"
                  or p.name == "x.json") == [name for name in before if name != "x.json"]
    assert not os.listdir(folders / "read-only")


def test_a_file_twice_in_one_import_creates_no_store(tmp_path, capsys):
    one = _csv(tmp_path / "one.csv", {"z": _ramp(0.0)})
    store = tmp_path / "s.db"
    _one_error(*_import(capsys, one, one, "--store", store), "twice")
    assert not store.exists()
    assert _import(capsys, one, one, "--store", store, "--allow-duplicates", "--no-fit")[0] == 0
    assert _contents(store)[0] == 2
