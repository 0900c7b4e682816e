"""Pose trajectories in files: CSV / NPZ import with q / -q and unit-norm checks, export, and the
round trip export -> import through the real ``teachable`` command (teachable.pose_io)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from teachable import Skill
from teachable.io import (
    RawDemonstration,
    export_prediction_csv,
    load_demonstrations,
    load_real_task,
    prediction_to_dict,
    save_demonstrations_csv,
    save_demonstrations_npz,
)
from teachable.pose_io import POSE_COLUMNS, space_of_columns, std_columns
from teachable.store import SkillStore


def teachable(*arguments, ok=True):
    """``teachable ARGUMENTS`` in a subprocess; its completed process."""
    result = subprocess.run([sys.executable, "-m", "teachable", *map(str, arguments)],
                            capture_output=True, text=True, timeout=300)
    assert (result.returncode == 0) == ok, result.stderr
    return result


def scoop(n=5, every=5, flip=False):
    """The first ``n`` demonstrations of the real scoop task as recorded (every ``every``-th
    sample), optionally with the quaternions of every other one and of scattered samples
    negated (q and -q are one orientation)."""
    rng = np.random.default_rng(4)
    demos = []
    for i, d in enumerate(load_real_task("scoop")[:n]):
        trajectory = d.trajectory[::every].copy()
        if flip:
            trajectory[rng.random(len(trajectory)) < 0.2, 3:7] *= -1
            if i % 2:
                trajectory[:, 3:7] *= -1
        demos.append(RawDemonstration(trajectory, d.context, label=d.label,
                                      dim_names=d.dim_names))
    return demos


def same_up_to_sign(a, b):
    sign = np.sign(np.sum(a[:, 3:7] * b[:, 3:7], axis=1))[:, None]
    return max(np.abs(a[:, :3] - b[:, :3]).max(), np.abs(a[:, 3:7] - sign * b[:, 3:7]).max())


def test_pose_columns_name_the_space():
    assert space_of_columns(POSE_COLUMNS) == "pose"
    assert space_of_columns([*POSE_COLUMNS, "gripper"]) == "pose+gripper"
    assert space_of_columns(["px", "py", "pz"]) is None and space_of_columns(None) is None
    assert space_of_columns(["px", "py", "pz", "qx", "qy", "qz", "qw"]) is None  # scalar last
    assert std_columns("pose+gripper") == ("std_px", "std_py", "std_pz", "std_rx", "std_ry",
                                           "std_rz", "std_gripper")


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_pose_files_keep_their_columns_and_values(tmp_path, suffix):
    demos = scoop(flip=True)
    save = save_demonstrations_csv if suffix == ".csv" else save_demonstrations_npz
    loaded = load_demonstrations(save(demos, tmp_path / f"poses{suffix}"))
    for a, b in zip(demos, loaded, strict=True):
        assert b.dim_names == POSE_COLUMNS and b.label == a.label
        np.testing.assert_array_equal(b.trajectory, a.trajectory)   # signs as recorded
        np.testing.assert_array_equal(b.context, a.context)
    if suffix == ".csv":
        header = (tmp_path / "poses.csv").read_text().splitlines()[0]
        assert header == "demo,px,py,pz,qw,qx,qy,qz,c0,c1,c2"


def _bad_rows(tmp_path, value):
    """A pose CSV whose demo 'b' has ``value`` as qx on its third row (line 5 of the file)."""
    path = tmp_path / "bad.csv"
    rows = [["demo", *POSE_COLUMNS]]
    for label in ("a", "b"):
        for step in range(3):
            rows.append([label, step, 0, 0, 1, 0, 0, 0])
    rows[6][5] = value
    with path.open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    return path


@pytest.mark.parametrize("value, message", [
    ("1.5", r"line 7 of .*bad.csv \(demo 'b'\), got \[1, 1.5, 0, 0\] of norm 1.80278"),
    ("nan", r"line 7 of .*bad.csv \(demo 'b'\), got non-finite values \[1, nan, 0, 0\]")])
def test_a_bad_quaternion_in_a_csv_names_its_line(tmp_path, value, message):
    with pytest.raises(ValueError, match="Expected a unit quaternion qw, qx, qy, qz") as error:
        load_demonstrations(_bad_rows(tmp_path, value))
    assert error.match(message)
    # within 1 % of unit (recorded data are stored to 3-4 digits) it reads
    assert len(load_demonstrations(_bad_rows(tmp_path, "0.1"))) == 2


@pytest.mark.parametrize("value, message", [(2.0, r"\[2, 0, 0, 0\] of norm 2"),
                                            (np.nan, r"non-finite values \[nan, 0, 0, 0\]")])
def test_a_bad_quaternion_in_an_npz_names_its_demonstration_and_sample(tmp_path, value,
                                                                       message):
    demos = scoop(n=2)
    trajectories = {f"trajectory_{i}": d.trajectory.copy() for i, d in enumerate(demos)}
    trajectories["trajectory_1"][17, 3:7] = [value, 0, 0, 0]
    path = tmp_path / "bad.npz"
    np.savez(path, **trajectories, dim_names=np.array(POSE_COLUMNS))
    with pytest.raises(ValueError, match=r"demonstration 1 of .*bad.npz: Expected a unit "
                                         r"quaternion .* on sample 17, got " + message):
        load_demonstrations(path)
    np.savez(path, **trajectories, dim_names=np.array([1, 2, 3]))
    with pytest.raises(ValueError, match="dim_names as a 1-D array of strings"):
        load_demonstrations(path)


def test_export_of_a_pose_prediction(tmp_path):
    skill = Skill(10, 40, space="pose")
    for d in scoop():
        skill.add_demonstration(d.context, d.trajectory)
    prediction = skill.predict(scoop()[0].context + 1.0)
    description = prediction_to_dict(prediction)
    assert description["dims"] == list(POSE_COLUMNS) and description["space"] == "pose"
    np.testing.assert_array_equal(description["mean"], prediction.mean)
    np.testing.assert_array_equal(description["std"], prediction.tangent_std())
    path = export_prediction_csv(prediction, tmp_path / "p.csv")
    with path.open(newline="") as handle:
        header = next(csv.reader(handle))
    assert header == ["step", "phase", *POSE_COLUMNS, *std_columns("pose"), "uncertainty",
                      "c0", "c1", "c2"]
    back = load_demonstrations(path)[0]          # the standard deviations are not dimensions
    assert back.dim_names == POSE_COLUMNS
    np.testing.assert_array_equal(back.trajectory, prediction.mean)


@pytest.fixture(scope="module")
def pose_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    source = save_demonstrations_csv(scoop(flip=True), folder / "scoop.csv")
    teachable("import", source, "--store", folder / "s.db")
    return folder


@pytest.mark.slow
def test_import_of_a_pose_csv_makes_a_pose_store_blind_to_quaternion_signs(pose_store):
    info = teachable("store-info", "--store", pose_store / "s.db").stdout
    assert "trajectory dims 7 (pose)" in info
    with SkillStore.open(pose_store / "s.db") as store:
        skill = store.skill
        assert skill.space == "pose" and store.config["dim_names"] == list(POSE_COLUMNS)
        assert "fitted" in store.config
        direct = Skill.from_config(store.config)          # the same fitted settings
    for d in scoop(flip=False):                       # the signs as they were recorded
        direct.add_demonstration(d.context, d.trajectory)
    for context in (scoop()[0].context, scoop()[2].context + [3.0, -2.0, 1.0]):
        assert same_up_to_sign(direct.predict(context).mean, skill.predict(context).mean) < 1e-6


@pytest.mark.slow
def test_export_then_import_is_the_same_pose_path(pose_store):
    context = scoop()[1].context + [2.0, 1.0, -1.0]
    out = pose_store / "plan.csv"
    teachable("export", "--store", pose_store / "s.db", "--context", *context, "--out", out)
    teachable("export", "--store", pose_store / "s.db", "--context", *context,
              "--out", pose_store / "plan.json")
    plan = json.loads((pose_store / "plan.json").read_text())
    assert plan["space"] == "pose" and np.array(plan["std"]).shape == (100, 6)
    mean = np.array(plan["mean"])
    assert np.abs(np.linalg.norm(mean[:, 3:7], axis=1) - 1).max() < 1e-9
    np.testing.assert_allclose(mean[0, :3], context, atol=1e-9)    # through the start
    teachable("import", out, "--store", pose_store / "back.db", "--no-fit")
    with SkillStore.open(pose_store / "back.db") as store:
        assert store.skill.space == "pose" and len(store) == 1
        item = store.item(store.item_ids[0])
        np.testing.assert_array_equal(item.context, context)
        assert same_up_to_sign(item.trajectory, mean) == 0.0       # as written, exactly
        on_phase = store.skill._frame.decode(store.skill.demonstrations[0].trajectory)
        assert same_up_to_sign(on_phase, mean) < 1e-9


@pytest.mark.slow
def test_the_command_refuses_a_bad_quaternion_and_records_nothing(tmp_path):
    demos = scoop(n=3)
    bad = demos[2].trajectory.copy()
    bad[40, 3:7] *= 1.2
    demos[2] = RawDemonstration(bad, demos[2].context, label="take-3",
                                dim_names=POSE_COLUMNS)
    source = save_demonstrations_csv(demos, tmp_path / "three.csv")
    result = teachable("import", source, "--store", tmp_path / "s.db", ok=False)
    line = 2 + 2 * len(demos[0].trajectory) + 40
    assert result.stderr.strip().splitlines()[-1].startswith("teachable import: error: ")
    assert f"line {line} of {source} (demo 'take-3')" in result.stderr
    assert "norm 1.2" in result.stderr and not (tmp_path / "s.db").exists()


@pytest.mark.slow
def test_pose_and_gripper_columns_make_a_pose_gripper_store(tmp_path):
    demos = []
    for d in scoop(n=4):
        opening = np.where(np.linspace(0, 1, len(d.trajectory)) < 0.6, 0.08, 0.0)
        demos.append(RawDemonstration(np.column_stack([d.trajectory, opening]), d.context,
                                      label=d.label, dim_names=(*POSE_COLUMNS, "gripper")))
    source = save_demonstrations_npz(demos, tmp_path / "grip.npz")
    teachable("import", source, "--store", tmp_path / "g.db", "--no-fit")
    teachable("export", "--store", tmp_path / "g.db", "--context", *demos[0].context,
              "--out", tmp_path / "g.csv")
    with (tmp_path / "g.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[2:10] == [*POSE_COLUMNS, "gripper"] and "std_gripper" in rows[0]
    opening = np.array([float(row["gripper"]) for row in rows])
    levels = np.unique(np.round(opening, 9))
    assert len(levels) == 2 and np.allclose(levels, [0.0, 0.08], atol=1e-6)  # a step
    with SkillStore.open(tmp_path / "g.db") as store:
        assert store.skill.space == "pose+gripper"


@pytest.mark.slow
@pytest.mark.parametrize("where", ["start", "end"])
def test_a_pose_import_from_the_start_or_end_takes_its_position_as_the_context(tmp_path, where):
    demos = scoop(n=4)
    source = save_demonstrations_csv(demos, tmp_path / "scoop.csv")
    teachable("import", source, "--store", tmp_path / "s.db", "--context", where, "--no-fit")
    row = 0 if where == "start" else -1
    with SkillStore.open(tmp_path / "s.db") as store:
        assert store.n_context_dims == 3
        assert store.skill.context_phase == (0.0 if where == "start" else 1.0)
        for item_id, demo in zip(store.item_ids, demos, strict=True):
            np.testing.assert_array_equal(store.item(item_id).context, demo.trajectory[row, :3])
    teachable("import", source, "--store", tmp_path / "q.db", "--context", where,
              "--context-dims", "7", "--no-fit", ok=False)
    assert not (tmp_path / "q.db").exists()
