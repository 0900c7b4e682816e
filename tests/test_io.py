"""Tests of teachable.io: CSV/NPZ demonstrations, CSV/JSON predictions, the vendored real data."""

import csv
import hashlib
import json
from importlib import resources

import numpy as np
import pytest
from conftest import smooth_trajectory
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.io import (
    RawDemonstration,
    export_prediction_csv,
    export_prediction_json,
    load_demonstrations,
    load_demonstrations_csv,
    load_demonstrations_npz,
    load_real_task,
    prediction_to_dict,
    real_tasks,
    save_demonstrations_csv,
    save_demonstrations_npz,
)
from teachable.store import SkillStore


def ragged(rng, with_times=True, with_context=True):
    demos = []
    for i, n in enumerate((17, 40, 23)):
        goal = rng.uniform(-1, 1, 2)
        demos.append(RawDemonstration(
            trajectory=smooth_trajectory(goal, n, n_dims=3) + 1e-3 * rng.standard_normal((n, 3)),
            context=goal if with_context else None,
            times=np.cumsum(rng.uniform(0.01, 0.1, n)) if with_times else None,
            label=f"take {i}"))
    return demos


def assert_same_demonstrations(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.label == y.label
        np.testing.assert_array_equal(x.trajectory, y.trajectory)  # exact: floats as repr
        for first, second in ((x.context, y.context), (x.times, y.times)):
            if first is None:
                assert second is None
            else:
                np.testing.assert_array_equal(first, second)


# ---------------------------------------------------------------------------- CSV
@pytest.mark.parametrize("with_times, with_context", [(True, True), (False, False),
                                                      (True, False)])
def test_csv_round_trip(tmp_path, rng, with_times, with_context):
    demos = ragged(rng, with_times, with_context)
    path = save_demonstrations_csv(demos, tmp_path / "demos.csv")
    assert_same_demonstrations(load_demonstrations_csv(path), demos)
    assert_same_demonstrations(load_demonstrations(path), demos)


def test_csv_written_by_hand(tmp_path):
    path = tmp_path / "hand.csv"
    path.write_text("demo,t,x0,x1,c0\n"
                    "a,0.0,0,0,5\n"
                    "a,0.5,1,2,5\n"
                    "a,2.0,3,4,5\n"
                    "\n"
                    "b,10,1,1,6\n"
                    "b,11,2,2,6\n")
    a, b = load_demonstrations_csv(path)
    assert (a.label, b.label) == ("a", "b")
    np.testing.assert_array_equal(a.trajectory, [[0, 0], [1, 2], [3, 4]])
    np.testing.assert_array_equal(a.times, [0.0, 0.5, 2.0])
    np.testing.assert_array_equal(b.context, [6.0])
    # Columns may come in any order.
    path.write_text("x1,c0,x0,demo\n2,9,1,z\n4,9,3,z\n")
    (z,) = load_demonstrations_csv(path)
    np.testing.assert_array_equal(z.trajectory, [[1, 2], [3, 4]])
    assert z.times is None and z.context.tolist() == [9.0]


@pytest.mark.parametrize("text, message", [
    ("", "header row with a 'demo' column"),
    ("t,x0\n0,1\n", "'demo' column"),
    ("demo,t\na,0\n", r"trajectory columns x0"),
    ("demo,x0,x2\na,1,2\na,2,3\n", r"columns x0 \.\. x1 .*got \['x0', 'x2'\]"),
    ("demo,x0,speed\na,1,2\n", "unknown or repeated columns"),
    ("demo,x0,x0\na,1,2\n", "unknown or repeated columns"),
    ("demo,x0\na,1\na,oops\n", r"number in column 'x0' on line 3 .*'oops'"),
    ("demo,x0\na,1\na,2,3\n", "2 values on line 3"),
    ("demo,x0\na,1\na,2\nb,1\nb,2\na,3\n", "demo 'a' to be contiguous.*line 6"),
    ("demo,x0,c0\na,1,0\na,2,1\n", "same context on every row of demo 'a'.*line 3"),
    ("demo,x0\na,1\na,nan\n", r"demo 'a' \(from line 2.*finite"),
    ("demo,t,x0\na,0,1\na,0,2\n", "strictly increasing"),
    ("demo,x0\na,1\n", "at least 2 steps"),
    ("demo,x0\n", "at least one demonstration"),
], ids=["empty", "no-demo", "no-x", "gap", "unknown", "repeated", "not-a-number", "ragged-row",
        "not-contiguous", "context-changes", "nan", "times", "one-sample", "no-rows"])
def test_csv_errors(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_demonstrations_csv(path)


@pytest.mark.parametrize("text", ["px,py,,pz\n1,2,99,3\n2,3,99,4\n",
                                  "demo,px,py,\na,1,2,3\na,2,3,4\n",
                                  "demo,x0,,x1\na,1,5,2\na,2,,3\n"],
                         ids=["named", "trailing", "numbered"])
def test_csv_column_without_a_name_but_with_values_is_refused(tmp_path, text):
    path = tmp_path / "unnamed.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"Expected a name in the header row for column \d+ "
                                         r"of .*unnamed\.csv.*got an empty name"):
        load_demonstrations_csv(path)


def test_csv_empty_column_without_a_name_is_ignored(tmp_path):
    path = tmp_path / "trailing.csv"          # e.g. a spreadsheet's trailing comma
    path.write_text("demo,px,py,\na,1,2,\na,2,3,\n")
    (demo,) = load_demonstrations_csv(path)
    assert demo.dim_names == ("px", "py")
    np.testing.assert_array_equal(demo.trajectory, [[1, 2], [2, 3]])


def test_csv_that_is_not_utf8_is_refused_by_name_and_a_bom_is_accepted(tmp_path):
    latin = tmp_path / "latin.csv"
    latin.write_bytes("demo,x0\nb\u00e9,1\nb\u00e9,2\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"Expected a UTF-8 text file of demonstrations, got "
                                         r".*latin\.csv, whose byte 9 \(line 2\)"):
        load_demonstrations_csv(latin)
    excel = tmp_path / "excel.csv"
    excel.write_bytes("\ufeffdemo,x0\na,1\na,2\n".encode("utf-8"))
    (demo,) = load_demonstrations_csv(excel)
    assert demo.label == "a" and demo.trajectory.tolist() == [[1.0], [2.0]]


@pytest.mark.parametrize("labels", [("a", "a"), (" a", "a"), ("1", "")],
                         ids=["equal", "spaces", "default"])
def test_csv_writer_refuses_labels_that_would_merge(tmp_path, labels):
    demos = [RawDemonstration(np.full((3, 2), float(i)), label=label)
             for i, label in enumerate(labels)]
    path = tmp_path / "merged.csv"
    with pytest.raises(ValueError, match="Expected a distinct label for every demonstration"):
        save_demonstrations_csv(demos, path)
    assert not path.exists()
    # The NPZ format keeps them apart.
    back = load_demonstrations_npz(save_demonstrations_npz(demos, tmp_path / "kept.npz"))
    assert [d.n_samples for d in back] == [3, 3]


def test_csv_writer_strips_labels_as_the_reader_does(tmp_path):
    demos = [RawDemonstration(np.ones((3, 2)), label=" b "), RawDemonstration(np.zeros((3, 2)))]
    back = load_demonstrations_csv(save_demonstrations_csv(demos, tmp_path / "d.csv"))
    assert [(d.label, d.n_samples) for d in back] == [("b", 3), ("1", 3)]


def test_raw_demonstration_copies_inputs(rng):
    trajectory = rng.standard_normal((10, 2))
    context = np.array([1.0, 2.0])
    demo = RawDemonstration(trajectory, context)
    trajectory[:] = 0.0
    context[:] = 0.0
    assert np.all(demo.trajectory != 0.0) and demo.context.tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match=r"Expected trajectory with shape \(n_steps, n_dims\)"):
        RawDemonstration(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="Expected 2 dim_names, got 3"):
        RawDemonstration(np.zeros((5, 2)), dim_names=("a", "b", "c"))


@pytest.mark.parametrize("kwargs, message", [
    (dict(dim_names="ab"), "Expected dim_names as a sequence of non-empty strings, got 'ab'"),
    (dict(dim_names=[1, 2]), r"Expected dim_names as a sequence of non-empty strings, got \[1"),
    (dict(dim_names=("a", "a")), r"Expected n_dims distinct dim_names, got \['a', 'a'\]"),
    (dict(label=5), "Expected label to be a str, got 5 of type int"),
], ids=["string", "ints", "repeated", "label"])
def test_raw_demonstration_checks_names_and_label(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RawDemonstration(np.zeros((5, 2)), **kwargs)
    assert RawDemonstration(np.zeros((5, 2)), dim_names=["a", "b"]).dim_names == ("a", "b")


# ---------------------------------------------------------------------------- NPZ
@pytest.mark.parametrize("with_times, with_context", [(True, True), (False, False)])
def test_npz_round_trip(tmp_path, rng, with_times, with_context):
    demos = ragged(rng, with_times, with_context)
    path = save_demonstrations_npz(demos, tmp_path / "demos.npz")
    assert_same_demonstrations(load_demonstrations_npz(path), demos)
    assert_same_demonstrations(load_demonstrations(path), demos)


def test_npz_stacked_and_npy(tmp_path, rng):
    stacked = rng.standard_normal((4, 30, 2))
    contexts = rng.standard_normal((4, 3))
    np.savez(tmp_path / "s.npz", trajectories=stacked, contexts=contexts,
             times=np.tile(np.linspace(0, 1, 30), (4, 1)))
    demos = load_demonstrations_npz(tmp_path / "s.npz")
    assert [d.label for d in demos] == ["0", "1", "2", "3"]
    np.testing.assert_array_equal(np.array([d.trajectory for d in demos]), stacked)
    np.testing.assert_array_equal(np.array([d.context for d in demos]), contexts)
    np.save(tmp_path / "s.npy", stacked)
    demos = load_demonstrations(tmp_path / "s.npy")
    np.testing.assert_array_equal(np.array([d.trajectory for d in demos]), stacked)
    assert all(d.context is None and d.times is None for d in demos)


@pytest.mark.parametrize("arrays, message", [
    (dict(trajectories=np.zeros((2, 5, 1)), extra=np.zeros(2)), r"unknown keys \['extra'\]"),
    (dict(trajectories=np.zeros((5, 1))), r"shape \(n_demos, n_samples, n_dims\)"),
    (dict(trajectories=np.zeros((2, 5, 1)), contexts=np.zeros((3, 1))),
     "contexts for 2 demonstrations"),
    (dict(trajectory_0=np.zeros((5, 1)), trajectory_2=np.zeros((5, 1))),
     r"trajectory_0 \.\. trajectory_<n-1>.*\[0, 2\]"),
    (dict(trajectories=np.zeros((1, 5, 1)), trajectory_0=np.zeros((5, 1))), "got both"),
    (dict(trajectories=np.array([[[1.0], [np.inf]]])), "demonstration 0 .* finite"),
    (dict(trajectories=np.array([np.zeros((2, 1)), np.zeros((3, 1))], dtype=object)),
     "numeric arrays"),
], ids=["unknown-key", "2-d", "count", "gap", "both", "inf", "pickle"])
def test_npz_errors(tmp_path, arrays, message):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=message):
        load_demonstrations_npz(path)


@pytest.mark.parametrize("arrays, message", [
    (dict(trajectories=np.ones((3, 10, 2)), contexts=np.array(1.0)),
     r"Expected contexts with shape \(n_demos, n_context_dims\).*got shape \(\)"),
    (dict(trajectories=np.ones((3, 10, 2)), times=np.array(1.0)),
     r"Expected times with shape \(n_demos, n_samples\).*got shape \(\)"),
    (dict(trajectories=np.zeros((0, 10, 2))), "Expected at least one demonstration in .*none"),
], ids=["scalar-contexts", "scalar-times", "no-demonstrations"])
def test_npz_scalars_and_no_demonstrations_are_refused(tmp_path, arrays, message):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=message):
        load_demonstrations_npz(path)
    np.save(tmp_path / "empty.npy", np.zeros((0, 10, 2)))
    with pytest.raises(ValueError, match="Expected at least one demonstration in .*empty.npy"):
        load_demonstrations_npz(tmp_path / "empty.npy")


def test_npz_one_context_number_per_demonstration_is_read(tmp_path):
    np.savez(tmp_path / "c.npz", trajectories=np.ones((3, 10, 2)), contexts=np.array([1., 2, 3]))
    assert [d.context.tolist() for d in load_demonstrations_npz(tmp_path / "c.npz")] == [
        [1.0], [2.0], [3.0]]


def test_truncated_npz_is_reported_as_a_damaged_archive(tmp_path, rng):
    whole = save_demonstrations_npz(ragged(rng), tmp_path / "whole.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(whole.read_bytes()[:200])
    with pytest.raises(ValueError, match=r"could not read .*cut\.npz: it starts like an \.npz "
                                         r"\(zip\) archive but is not a complete one"):
        load_demonstrations_npz(cut)


def test_load_demonstrations_errors(tmp_path):
    with pytest.raises(ValueError, match=r"\.csv, \.npz or \.npy"):
        load_demonstrations(tmp_path / "demos.txt")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="could not read"):
        load_demonstrations(tmp_path / "junk.npz")
    with pytest.raises(TypeError, match="Expected path to be a str or an os.PathLike"):
        load_demonstrations(None)


# ---------------------------------------------------------------------------- predictions
@pytest.fixture
def prediction():
    skill = Skill(n_basis=5, n_steps=20, kernel=ConstantKernel(1.0, "fixed") * RBF(1.0, "fixed"))
    for goal in ([1.0, 0.0], [0.0, 1.0], [1.0, 1.0]):
        skill.add_demonstration(goal, smooth_trajectory(goal))
    return skill.predict([0.6, 0.4])


def test_prediction_csv_parses_back(tmp_path, prediction):
    path = export_prediction_csv(prediction, tmp_path / "p.csv", duration=4.0)
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["step", "phase", "time", "x0", "x1", "std_x0", "std_x1",
                             "uncertainty", "c0", "c1"]
    assert len(rows) == 20
    column = lambda name: np.array([float(row[name]) for row in rows])  # noqa: E731
    np.testing.assert_array_equal(column("x0"), prediction.mean[:, 0])  # exact (repr floats)
    np.testing.assert_array_equal(column("std_x1"), prediction.std[:, 1])
    np.testing.assert_array_equal(column("phase"), np.linspace(0, 1, 20))
    np.testing.assert_allclose(column("time"), np.linspace(0, 4, 20), rtol=0, atol=1e-15)
    assert set(column("uncertainty")) == {prediction.uncertainty}
    assert set(column("c0")) == {0.6} and [int(row["step"]) for row in rows] == list(range(20))
    path = export_prediction_csv(prediction, tmp_path / "q.csv", dim_names=["px", "py"])
    with path.open(newline="") as handle:
        assert next(csv.reader(handle)) == ["step", "phase", "px", "py", "std_px", "std_py",
                                            "uncertainty", "c0", "c1"]


def test_prediction_json_parses_back(tmp_path, prediction):
    path = export_prediction_json(prediction, tmp_path / "p.json", dim_names=("a", "b"))
    data = json.loads(path.read_text())
    assert data["format"] == "teachable.prediction" and data["format_version"] == 1
    assert (data["n_steps"], data["n_dims"], data["dims"]) == (20, 2, ["a", "b"])
    np.testing.assert_array_equal(np.array(data["mean"]), prediction.mean)
    np.testing.assert_array_equal(np.array(data["std"]), prediction.std)
    assert data["uncertainty"] == prediction.uncertainty
    assert data["context"] == [0.6, 0.4] and data["time"] is None and data["duration"] is None
    assert data == prediction_to_dict(prediction, dim_names=("a", "b"))


def test_prediction_export_errors(tmp_path, prediction):
    with pytest.raises(ValueError, match="Expected 2 distinct dim_names"):
        export_prediction_csv(prediction, tmp_path / "p.csv", dim_names=["x"])
    with pytest.raises(ValueError, match="duration > 0"):
        export_prediction_json(prediction, tmp_path / "p.json", duration=-1.0)
    with pytest.raises(ValueError, match="Expected a Prediction"):
        export_prediction_json(prediction.mean, tmp_path / "p.json")


# ---------------------------------------------------------------------------- real data
DATA = resources.files("teachable") / "data"


@pytest.mark.parametrize("dataset, year", [("helloworld_kinesthetic", 2022),
                                           ("robottasks9", 2023)])
def test_vendored_data_checksums_and_notice(dataset, year):
    folder = DATA / dataset
    sums = (folder / "SHA256SUMS").read_text().split("\n")
    listed = dict(reversed(line.split("  ")) for line in sums if line)
    npy = sorted(entry.name for entry in folder.iterdir() if entry.name.endswith(".npy"))
    assert sorted(listed) == npy  # every vendored file is listed, and only those
    for name, digest in listed.items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest
    assert f"Copyright (c) {year} Sayantan Auddy" in (folder / "LICENSE").read_text()
    assert "MIT License" in (folder / "LICENSE").read_text()
    assert "## Citation" in (folder / "SOURCE.md").read_text()


def test_real_tasks():
    names = real_tasks()
    assert "helloworld_kinesthetic/h" in names and "robottasks9/scoop" in names
    h = load_real_task("h")
    assert len(h) == 8 and h[0].trajectory.shape == (1000, 2) and h[0].dim_names == ("x", "y")
    scoop = load_real_task("robottasks9/scoop")
    assert len(scoop) == 9 and scoop[0].trajectory.shape == (1000, 7)
    np.testing.assert_allclose(np.linalg.norm(scoop[0].trajectory[:, 3:], axis=1), 1.0,
                               atol=1e-3)  # unit quaternions, as SOURCE.md says
    # The documented property that makes the start the context: common end, varying start.
    ends = np.array([d.end(3) for d in scoop])
    starts = np.array([d.context for d in scoop])
    assert np.ptp(ends, axis=0).max() == 0.0 and np.ptp(starts, axis=0).min() > 0.1
    np.testing.assert_array_equal(starts[4], scoop[4].trajectory[0, :3])
    positions = load_real_task("scoop", positions_only=True, context="none")
    assert positions[0].trajectory.shape == (1000, 3) and positions[0].context is None
    with pytest.raises(ValueError, match="Expected a real task in"):
        load_real_task("nope")
    with pytest.raises(ValueError, match="context 'start' or 'none'"):
        load_real_task("h", context="goal")


def test_real_task_into_store_and_learn(tmp_path):
    demos = load_real_task("h")
    config = Skill(n_basis=15, n_steps=50, ridge=1e-4, prior_mean="mean", noise=1e-4,
                   kernel=ConstantKernel(10.0, "fixed") * RBF(2.0, "fixed")).get_config()
    with SkillStore.create(tmp_path / "h.db", config) as store:
        ids = [store.record_demonstration(d.context, d.trajectory) for d in demos]
    with SkillStore.open(tmp_path / "h.db") as store:
        assert list(store.item_ids) == ids
        np.testing.assert_array_equal(store.item(ids[3]).trajectory, demos[3].trajectory)
        skill = store.skill
        # At a training context the skill reproduces that demonstration (up to the ProMP fit
        # with 15 basis functions and the GP noise): RMSE 0.044 here, against 1.06 for the
        # average demonstration, so 0.1 separates "learned it" from "predicts the mean".
        demo = store.skill.demonstrations[2].trajectory
        error = np.sqrt(np.mean((skill.predict(demos[2].context).mean - demo) ** 2))
        average = np.mean([d.trajectory for d in skill.demonstrations], axis=0)
        assert error < 0.1 < np.sqrt(np.mean((average - demo) ** 2))
        assert skill.uncertainty(demos[2].context[None])[0] < skill.uncertainty(
            (demos[2].context + 5.0)[None])[0]
