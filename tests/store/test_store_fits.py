"""Fits and per-item noise in a skill store, against real SQLite files and real ``teachable``
processes: a fit is an event of the log (reopening replays the fitted skill, so the gate
decides as it did), noise scales round-trip, a format-2 store written by the previous
teachable is migrated, a SIGKILL while a fit is recorded leaves the old fit or the new one.
"""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_replays_as_written, smooth_trajectory
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.store import FORMAT_VERSION, SkillStore, StoreError
from teachable.teaching import Gate, TeachingSession
from teachable.teaching.learn_rules import ExploredNoise
from teachable.teaching.recorders import StoreRecorder
from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld

#: Real SQLite stores, real teachable subprocesses and kills: the slow tier.
pytestmark = pytest.mark.slow

DATA = Path(__file__).with_name("data")
WRITER = Path(__file__).with_name("store_writer.py")
GRID = np.array([[x, y] for x in np.linspace(0.0, 1.0, 7) for y in np.linspace(0.0, 1.0, 7)])


def _goals(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 1.0, (n, 2))


def _taught(path: Path, n: int = 8, **settings) -> Path:
    with SkillStore.create(path, Skill(n_basis=5, n_steps=30, **settings)) as store:
        store.record_demonstrations([(g, smooth_trajectory(g, 25 + i), None)
                                     for i, g in enumerate(_goals(n))])
    return path


def _fit(skill: Skill) -> Skill:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        return skill.fit_hyperparameters()


def _predictions(skill: Skill) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    means = np.array([skill.predict(c).mean for c in GRID])
    variances = np.array([skill.predict(c).variance for c in GRID])
    return means, variances, skill.uncertainty(GRID)


def _assert_same_skill(a: Skill, b: Skill) -> None:
    for x, y in zip(_predictions(a), _predictions(b), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-14)
    assert a.get_config() == b.get_config()
    gate = Gate(unc_max=float(np.median(a.uncertainty(GRID))))
    verdicts = [gate.judge(s.uncertainty(GRID), skill=s) for s in (a, b)]
    np.testing.assert_array_equal(verdicts[0].certain, verdicts[1].certain)
    assert verdicts[0].certain.any() and not verdicts[0].certain.all()


# ---------------------------------------------------------------------------- fit events
@pytest.mark.parametrize("settings", [{}, {"weight_covariance": "learned", "normalize": True}])
def test_a_fit_is_an_event_and_reopening_rebuilds_the_fitted_skill(tmp_path, settings):
    path = _taught(tmp_path / "s.db", **settings)
    with SkillStore.open(path) as store:
        created_kernel = store.skill.kernel_
        expected = _fit(store.build_skill())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HyperparameterBoundWarning)
            event = store.fit_hyperparameters()
        assert store.history()[-1].kind == "fit" and store.history()[-1].id == event
        _assert_same_skill(store.skill, expected)
        # items recorded after the fit are learned with the fitted hyperparameters
        store.record_demonstration([0.5, 0.45], smooth_trajectory([0.5, 0.45], 40))
        expected.add_demonstration([0.5, 0.45], smooth_trajectory([0.5, 0.45], 40))
        live = store.skill
        assert str(live.kernel_) != str(created_kernel)
        with SkillStore.open(path) as reopened:
            _assert_same_skill(reopened.skill, live)
            _assert_same_skill(reopened.build_skill(), live)
            assert reopened.config == store.config        # the settings at creation stay
        np.testing.assert_allclose(_predictions(live)[0], _predictions(expected)[0],
                                   rtol=1e-9, atol=1e-12)


def test_a_fit_recorded_by_another_process_reaches_the_live_skill(tmp_path):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        before = store.skill.uncertainty(GRID)
        result = subprocess.run([sys.executable, "-m", "teachable", "store-fit", "--store",
                                 str(path), "--in-place"], capture_output=True, text=True,
                                timeout=300)
        assert result.returncode == 0, result.stderr
        assert store.refresh() == 1
        assert not np.allclose(store.skill.uncertainty(GRID), before)
        with SkillStore.open(path) as reopened:
            _assert_same_skill(store.skill, reopened.skill)


def test_store_fit_in_place_records_the_fit_and_leaves_everything_else(tmp_path):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        store.undo()
        store.add_goals([[0.2, 0.3]])
        history, expected = store.history(), _fit(store.build_skill())
    result = subprocess.run([sys.executable, "-m", "teachable", "store-fit", "--store",
                             str(path), "--in-place"], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"recorded the fit in {path} as event {len(history) + 1}" in result.stdout
    with SkillStore.open(path) as store:
        assert store.history()[:-1] == history and store.history()[-1].kind == "fit"
        assert len(store.goals()) == 1 and store.verification.ok
        _assert_same_skill(store.skill, expected)
    info = subprocess.run([sys.executable, "-m", "teachable", "store-info", "--store",
                           str(path)], capture_output=True, text=True, timeout=120)
    assert f"(fitted; noise_ {expected.noise_:.3g}; by event {len(history) + 1})" in info.stdout
    assert "1 undo, 1 fit" in info.stdout


def test_store_fit_out_of_a_store_with_fits_ends_with_the_new_fit(tmp_path):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HyperparameterBoundWarning)
            store.fit_hyperparameters()
        store.record_demonstration([0.9, 0.1], smooth_trajectory([0.9, 0.1], 30),
                                   noise_scale=2.0)
        history = store.history()
        expected = _fit(store.build_skill())
    out = tmp_path / "copy.db"
    result = subprocess.run([sys.executable, "-m", "teachable", "store-fit", "--store",
                             str(path), "--keep-noise", "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    expected = _fit_keep_noise(path)
    with SkillStore.open(out) as copy:
        assert copy.history()[:-1] == history and copy.history()[-1].kind == "fit"
        assert copy.items()[-1].noise_scale == 2.0
        _assert_same_skill(copy.skill, expected)


def _fit_keep_noise(path: Path) -> Skill:
    with SkillStore.open(path) as store, warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        return store.build_skill().fit_hyperparameters(fit_noise=False)


def test_undo_skips_a_fit_and_redo_works_across_one(tmp_path):
    path = _taught(tmp_path / "s.db", n=5)
    with SkillStore.open(path) as store:
        undone = store.undo()
        fit = store.record_fit(_fit(store.build_skill()))
        assert store.redoable == undone.id
        redone = store.redo()
        assert store.history()[-1].redoes == undone.id and len(store) == 5
        assert store.undo().id == redone.id          # the record, not the fit
        assert store.undo().id == 4 and store.history()[fit - 1].kind == "fit"
        live = store.skill
        with SkillStore.open(path) as reopened:
            assert reopened.redoable == 4
            _assert_same_skill(reopened.skill, live)


def test_a_fit_made_in_place_on_the_live_skill_must_be_recorded(tmp_path):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        _fit(store.skill)                                   # behind the store's back
        fitted = _predictions(store.skill)
        n_events = len(store.history())
        with pytest.raises(StoreError, match=r"fitted in place.*store.record_fit\(\)"):
            store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
        assert len(store.history()) == n_events
        store.record_fit()
        store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))
        live = store.skill
        with SkillStore.open(path) as reopened:
            _assert_same_skill(reopened.skill, live)
    assert not np.allclose(fitted[2], _predictions(live)[2])   # the new item counts


def test_a_session_over_a_store_records_its_fit(tmp_path):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        session = TeachingSession(store.skill, GRID, unc_max=0.1,
                                  recorder=StoreRecorder(store))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HyperparameterBoundWarning)
            session.fit_hyperparameters(n_restarts=1, random_state=0)
        assert store.history()[-1].kind == "fit"
        # the session's candidate set follows the refit (its own solves: to round-off)
        np.testing.assert_allclose(session.uncertainties, store.skill.uncertainty(GRID),
                                   rtol=1e-9)
        with SkillStore.open(path) as reopened:
            _assert_same_skill(reopened.skill, session.skill)


# ---------------------------------------------------------------------------- noise scales
def test_noise_scales_round_trip_through_records_refinements_undo_and_redo(tmp_path):
    goals = _goals(4, seed=3)
    with SkillStore.create(tmp_path / "s.db", Skill(n_basis=5, n_steps=30)) as store:
        a = store.record_demonstration(goals[0], smooth_trajectory(goals[0]), noise_scale=4.0)
        b, c = store.record_demonstrations(
            [(goals[1], smooth_trajectory(goals[1]), None, 2.5),
             (goals[2], smooth_trajectory(goals[2]), None)], source="exploration")
        r = store.record_refinement(a, 0.9 * smooth_trajectory(goals[0]))   # keeps 4.0
        h = store.record_refinement(b, 0.9 * smooth_trajectory(goals[1]), noise_scale=1.0)
        assert [store.item(i).noise_scale for i in (a, b, c, r, h)] == [4.0, 2.5, 1.0, 4.0, 1.0]
        store.undo()                                         # b (2.5) is back
        assert [d.noise_scale for d in store.skill.demonstrations] == [4.0, 2.5, 1.0]
        redone = store.redo()
        assert redone.noise_scale == 1.0 and store.history()[-1].redoes == h
        live = store.skill
        with sqlite3.connect(store.path) as raw:
            stored = raw.execute("SELECT id, noise_scale FROM events WHERE kind = 'record'"
                                 ).fetchall()
        assert stored == [(a, 4.0), (b, 2.5), (c, None), (r, 4.0), (h, None),
                          (redone.id, None)]
        with SkillStore.open(store.path) as reopened:
            assert ([d.noise_scale for d in reopened.skill.demonstrations]
                    == [d.noise_scale for d in live.demonstrations] == [4.0, 1.0, 1.0])
            _assert_predictions_equal(reopened.skill, live)
        plain = Skill(n_basis=5, n_steps=30)
        for item in store.items():
            plain.add_demonstration(item.context, item.trajectory, noise_scale=item.noise_scale)
        _assert_predictions_equal(plain, live, rtol=1e-9)


def _assert_predictions_equal(a: Skill, b: Skill, rtol: float = 1e-12) -> None:
    for x, y in zip(_predictions(a), _predictions(b), strict=True):
        np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-14)


def test_the_noise_scaling_learn_rules_work_over_a_store(tmp_path):
    workspace, rng = DrawingWorkspace(), np.random.default_rng(0)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    path = tmp_path / "drawing.db"
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                  noise=2.5e-3, promp_noise=1e-4, prior_mean="mean")
    with SkillStore.create(path, skill) as store:
        for goal in workspace.random_goals(3, rng):
            store.record_demonstration(goal, teacher.demonstrate(goal))
        session = TeachingSession(store.skill, workspace.grid(5), unc_max=0.2,
                                  world=DrawingWorld(workspace, random_state=1),
                                  recorder=StoreRecorder(store))
        _, item = session.explore(session.next_exploration(), learn=ExploredNoise(8.0))
        assert store.items()[-1].noise_scale == 8.0 and store.items()[-1].id == item.id
        session.undo()
        assert len(store) == 3
        _, item = session.explore(session.next_exploration(), learn=ExploredNoise(8.0))
        live = store.skill
        with SkillStore.open(path) as reopened:
            assert reopened.skill.demonstrations[-1].noise_scale == 8.0
            _assert_predictions_equal(reopened.skill, live)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf"), True, "2"])
def test_a_bad_noise_scale_records_nothing(tmp_path, scale):
    path = _taught(tmp_path / "s.db", n=2)
    with SkillStore.open(path) as store:
        with pytest.raises(ValueError, match="noise_scale"):
            store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]),
                                       noise_scale=scale)
        with pytest.raises(ValueError, match="item 1 of 2: .*noise_scale"):
            store.record_demonstrations([([0.1, 0.9], smooth_trajectory([0.1, 0.9]), None),
                                         ([0.5, 0.5], smooth_trajectory([0.5, 0.5]), None,
                                          scale)])
        with pytest.raises(ValueError, match="noise_scale"):
            store.record_refinement(1, smooth_trajectory([0.5, 0.5]), noise_scale=scale)
        assert len(store.history()) == 2


def test_bad_fits_record_nothing(tmp_path):
    path = _taught(tmp_path / "s.db", n=4)
    with SkillStore.open(path) as store:
        with pytest.raises(ValueError, match="never fitted"):
            store.record_fit(store.build_skill())
        with pytest.raises(ValueError, match="never fitted"):
            store.record_fit()
        other = Skill(n_basis=7, n_steps=30)
        for item in store.items():
            other.add_demonstration(item.context, item.trajectory)
        with pytest.raises(ValueError, match="store's settings.*n_basis"):
            store.record_fit(_fit(other))
        fitted = _fit(store.build_skill()).get_config()["fitted"]
        with pytest.raises(ValueError, match="promp_noise_ with 2 values"):
            store.record_fit({**fitted, "promp_noise_": [1e-4, 1e-4, 1e-4]})
        with pytest.raises(ValueError, match="unknown keys"):
            store.record_fit({**fitted, "shape": 3})
        with pytest.raises(ValueError, match="not positive definite"):
            store.record_fit({**fitted, "noise_": 0.0, "kernel_": json.loads(json.dumps(
                {"kernel": "RBF", "params": {"length_scale": 1e6}}))})
        assert [e.kind for e in store.history()] == ["record"] * 4
        assert store.skill.get_config() == Skill.from_config(store.config).get_config() | {
            "n_dims": 2}


# ---------------------------------------------------------------------------- crash safety
@pytest.mark.parametrize("pause, outcome", [
    ("INSERT INTO events", "old"),       # inside the transaction, nothing written yet
    ("INSERT INTO checksums", "old"),    # the fit's row written, not yet chained
    ("COMMIT", "old"),                   # everything written, not committed
    ("PRAGMA wal_checkpoint", "new"),    # committed, not yet checkpointed
])
def test_a_sigkill_while_a_fit_is_recorded_leaves_the_old_fit_or_the_new(tmp_path, pause,
                                                                          outcome):
    path = _taught(tmp_path / "s.db")
    with SkillStore.open(path) as store:
        old, new = store.build_skill(), _fit(store.build_skill())
    writer = subprocess.Popen([sys.executable, str(WRITER), str(path), "--fit-pause", pause],
                              stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert writer.stdout.readline().strip() == "ready"
    assert writer.stdout.readline().startswith("paused")
    writer.send_signal(signal.SIGKILL)
    writer.wait(30)
    with SkillStore.open(path) as store:
        assert store.verification.ok and store.integrity_check() == "ok"
        kinds = [e.kind for e in store.history()]
        assert kinds == ["record"] * 8 + (["fit"] if outcome == "new" else [])
        _assert_same_skill(store.skill, new if outcome == "new" else old)
        store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5]))   # writable


# ---------------------------------------------------------------------------- migration
def test_a_format_2_store_of_the_previous_teachable_is_migrated(tmp_path):
    """tests/store/data/store_v2.db was written by teachable at commit d1c3014 (format 2);
    store_v2_expected.npz holds that teachable's predictions from it."""
    path = tmp_path / "old.db"
    path.write_bytes((DATA / "store_v2.db").read_bytes())
    expected = np.load(DATA / "store_v2_expected.npz")
    with sqlite3.connect(path) as raw:
        digests = raw.execute("SELECT seq, tbl, row_id, digest FROM checksums").fetchall()
    with SkillStore.open(path, recover=True) as store:        # read-only: not migrated
        assert store.verification.ok and store.read_only
        assert store.items()[0].noise_scale == 1.0
    assert path.read_bytes() == (DATA / "store_v2.db").read_bytes()
    with SkillStore.open(path) as store:
        assert store.verification.ok and store.item_ids == tuple(expected["item_ids"])
        assert store.meta["format_version"] == "2" and "format_3_since" in store.meta
        assert_replays_as_written(store, expected)
        assert store.redoable == 5                              # the undone exploration
        store.record_demonstration([0.4, 0.6], smooth_trajectory([0.4, 0.6], 20),
                                   noise_scale=3.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HyperparameterBoundWarning)
            store.fit_hyperparameters()
        live = store.skill
    with sqlite3.connect(path) as raw:
        assert raw.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION == 3
        after = raw.execute("SELECT seq, tbl, row_id, digest FROM checksums").fetchall()
        assert after[:len(digests)] == digests            # the old rows' checksums still hold
        assert raw.execute("SELECT seq FROM sqlite_sequence WHERE name = 'events'"
                           ).fetchone()[0] == 8
    with SkillStore.open(path) as store:
        _assert_same_skill(store.skill, live)
        assert store.items()[-1].noise_scale == 3.0
    _raw_sql(path, "UPDATE events SET created = 'x' WHERE id = 2")     # a migrated row
    with pytest.raises(StoreError, match="event 2: its content"):
        SkillStore.open(path)


def _raw_sql(path: Path, statement: str) -> None:
    """Edit the file with the append-only triggers dropped (as someone hostile would)."""
    with sqlite3.connect(path) as raw:
        triggers = raw.execute("SELECT sql FROM sqlite_schema WHERE type = 'trigger'"
                               ).fetchall()
        raw.execute("DROP TRIGGER events_no_update")
        raw.execute(statement)
        raw.execute(triggers[[t[0] for t in triggers].index(next(
            t[0] for t in triggers if "events_no_update" in t[0]))][0])


def test_a_damaged_format_2_store_is_reported_not_migrated(tmp_path):
    path = tmp_path / "old.db"
    path.write_bytes((DATA / "store_v2.db").read_bytes())
    _raw_sql(path, "UPDATE events SET created = 'x' WHERE id = 3")
    damaged = path.read_bytes()
    with pytest.raises(StoreError, match="event 3: its content does not match"):
        SkillStore.open(path)
    with sqlite3.connect(path) as raw:
        assert raw.execute("PRAGMA user_version").fetchone()[0] == 2
    with SkillStore.open(path, recover=True) as store:
        assert store.read_only and [e.id for e in store.history()] == [1, 2]
    assert path.read_bytes() == damaged


def test_a_migrated_store_checks_its_new_columns(tmp_path):
    path = tmp_path / "old.db"
    path.write_bytes((DATA / "store_v2.db").read_bytes())
    SkillStore.open(path).close()
    _raw_sql(path, "UPDATE events SET noise_scale = 0.5 WHERE id = 2")    # NULL -> 0.5
    with pytest.raises(StoreError, match="event 2: its content does not match"):
        SkillStore.open(path)
    with sqlite3.connect(path) as raw, pytest.raises(sqlite3.IntegrityError, match="CHECK"):
        raw.execute("INSERT INTO events (kind, created, fitted, context) VALUES "
                    "('fit', 'now', '{}', x'00')")


# ---------------------------------------------------------------------------- bad input
def test_store_fit_in_place_of_a_store_the_user_may_not_write_is_one_error(tmp_path):
    from test_store_refusals import _cli_as_unprivileged_user

    folder = Path(tempfile.mkdtemp(dir="/tmp"))      # a folder any user can search
    request_cleanup = shutil.rmtree
    os.chmod(folder, 0o777)
    path = _taught(folder / "s.db", n=4)
    os.chmod(path, 0o444)
    before = path.read_bytes()
    status, err = _cli_as_unprivileged_user(
        ["store-fit", "--store", "s.db", "--in-place"], folder)
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert status == 1 and "Traceback" not in err and len(errors) == 1, err
    assert "--in-place records the fit into s.db, which this user may not write" in errors[0]
    assert path.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["s.db"]
    result = subprocess.run([sys.executable, "-m", "teachable", "store-fit", "--store",
                             str(path), "--in-place", "--out", str(folder / "x.db")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "not allowed with argument" in result.stderr
    assert path.read_bytes() == before and not (folder / "x.db").exists()
    request_cleanup(folder)


# ---------------------------------------------------------------------------- the page
def test_the_page_answers_with_a_fit_recorded_in_its_store(tmp_path):
    """A running page (FastAPI's test client over a real store) and a real ``teachable
    store-fit --in-place`` on the same file: the page's next answers use the fitted skill."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*httpx2")
        from fastapi.testclient import TestClient

    from teachable.web.app import create_app

    path = tmp_path / "page.db"
    with TestClient(create_app(path), headers={"X-Teachable": "1"}) as client:
        goals = [g["context"] for g in client.get("/api/state").json()["goals"]]
        for k, goal in enumerate(goals[:5]):
            demo = DrawingTeacher(imperfection=0.01, random_state=k).demonstrate(goal)
            answer = client.post("/api/demonstrations",
                                 json={"context": goal, "trajectory": demo.tolist()})
            assert answer.status_code == 201, answer.text

        def page_uncertainties():
            state = client.get("/api/state").json()
            return np.array([g["uncertainty"] for g in state["goals"]])

        before = page_uncertainties()
        result = subprocess.run([sys.executable, "-m", "teachable", "store-fit", "--store",
                                 str(path), "--in-place"], capture_output=True, text=True,
                                timeout=300)
        assert result.returncode == 0, result.stderr
        after = page_uncertainties()
    with SkillStore.open(path) as store:
        assert store.history()[-1].kind == "fit"
        expected = store.skill.uncertainty(np.array(goals))
    np.testing.assert_allclose(after, expected, rtol=1e-9)
    assert not np.allclose(before, after, rtol=1e-3)
