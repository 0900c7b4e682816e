"""`teachable import` from ROS bags, LeRobot and robomimic data, and CSV files with the data's own
column names (`teachable export`'s included)."""

import csv

import numpy as np
import pytest
from robot_bags import (
    ARM_JOINTS,
    recording,
    seconds,
    write_mcap_joint_states,
    write_rosbag1,
    write_rosbag2,
)
from test_robot_io_readers import _lerobot, _robomimic

from teachable.cli import main
from teachable.io import load_demonstrations_csv
from teachable.store import SkillStore

JOINTS = ",".join(ARM_JOINTS)


@pytest.fixture
def bags(tmp_path):
    recordings = [recording(seed) for seed in range(4)]
    paths = [write_rosbag2(tmp_path / "first", [recordings[0]], storage="sqlite3"),
             write_rosbag2(tmp_path / "second", [recordings[1]], storage="mcap"),
             write_mcap_joint_states(tmp_path / "third.mcap", recordings[2]),
             write_rosbag1(tmp_path / "fourth.bag", [recordings[3]])]
    return recordings, paths


def test_one_demonstration_per_bag_with_given_contexts(tmp_path, bags, capsys):
    recordings, paths = bags
    store_path = tmp_path / "arm.db"
    contexts = [[0.1 * i, -0.2 * i] for i in range(4)]
    arguments = ["import", *map(str, paths), "--store", str(store_path), "--topic",
                 "/joint_states", "--joints", JOINTS, "--model", "thesis", "--no-fit"]
    for context in contexts:
        arguments += ["--context-value", *map(str, context)]
    assert main(arguments) == 0, capsys.readouterr().err
    assert "recorded 4 items" in capsys.readouterr().out
    with SkillStore.open(store_path) as store:
        items = store.items()
        assert store.config["dim_names"] == list(ARM_JOINTS)
    for item, rec, context in zip(items, recordings, contexts, strict=True):
        np.testing.assert_array_equal(item.trajectory, rec.joints)
        np.testing.assert_array_equal(item.times, seconds(rec.stamps))
        np.testing.assert_array_equal(item.context, context)


@pytest.mark.slow
def test_the_final_pose_as_context_and_the_calibrated_model(tmp_path, bags, capsys):
    recordings, paths = bags
    store_path = tmp_path / "arm.db"
    assert main(["import", *map(str, paths[:3]), "--store", str(store_path), "--topic",
                 "/joint_states", "--joints", JOINTS, "--context", "end",
                 "--restarts", "0"]) == 0, capsys.readouterr().err
    with SkillStore.open(store_path) as store:
        assert store.config["context_phase"] == 1.0
        for item, rec in zip(store.items(), recordings[:3], strict=True):
            np.testing.assert_array_equal(item.context, rec.joints[-1])


def test_a_bad_bag_imports_nothing(tmp_path, bags, capsys):
    recordings, paths = bags
    store_path = tmp_path / "arm.db"
    broken = recording(9)
    broken.joints[30, 6] = np.nan
    bad = write_rosbag2(tmp_path / "broken", [broken], storage="mcap")
    cases = [
        ([*map(str, paths), str(bad)], ["--joints", JOINTS], "'iiwa_joint_7' at sample 30"),
        (map(str, paths), ["--joints", "iiwa_joint_1,elbow"], r"joint\(s\) \['elbow'\]"),
        (map(str, paths), ["--context-value", "1", "2"], "one --context-value per "
                                                         "demonstration \\(4 read"),
    ]
    for files, extra, message in cases:
        assert main(["import", *files, "--store", str(store_path), "--topic", "/joint_states",
                     *extra]) == 1
        error = capsys.readouterr().err
        assert error.startswith("teachable import: error: ") and error.count("\n") == 1
        assert __import__("re").search(message, error), error
        assert not store_path.exists()
    assert main(["import", str(paths[0]), "--store", str(store_path)]) == 1
    assert "Expected --topic for the ROS bag" in capsys.readouterr().err
    assert main(["import", str(paths[0]), "--store", str(store_path), "--topic", "/nope"]) == 1
    assert "topic(s) ['/nope']" in capsys.readouterr().err
    # An existing store stays as it was.
    assert main(["import", str(paths[0]), "--store", str(store_path), "--topic",
                 "/joint_states", "--model", "thesis"]) == 0
    capsys.readouterr()
    assert main(["import", str(paths[1]), str(bad), "--store", str(store_path), "--topic",
                 "/joint_states"]) == 1
    with SkillStore.open(store_path) as store:
        assert len(store) == 1 and len(store.history()) == 1


def test_lerobot_and_robomimic_sources(tmp_path, capsys):
    episodes = [recording(seed, 40 + seed).joints.astype(np.float32) for seed in range(3)]
    objects = np.arange(9, dtype=np.float32).reshape(3, 3)
    root = _lerobot(tmp_path / "dataset", episodes, objects)
    assert main(["import", str(root), "--store", str(tmp_path / "le.db"), "--columns",
                 "observation.state", "--context-columns", "observation.object", "--model",
                 "thesis", "--no-fit"]) == 0, capsys.readouterr().err
    with SkillStore.open(tmp_path / "le.db") as store:
        for item, state, obj in zip(store.items(), episodes, objects, strict=True):
            np.testing.assert_array_equal(item.trajectory, state)
            np.testing.assert_array_equal(item.context, obj)
    path, stored = _robomimic(tmp_path / "lift.hdf5", n_demos=3)
    assert main(["import", str(path), "--store", str(tmp_path / "rm.db"), "--keys",
                 "robot0_eef_pos", "--context", "end", "--model", "thesis",
                 "--no-fit"]) == 0, capsys.readouterr().err
    with SkillStore.open(tmp_path / "rm.db") as store:
        for item, name in zip(store.items(), ["demo_0", "demo_1", "demo_2"], strict=True):
            np.testing.assert_array_equal(item.trajectory, stored[name][0])
            np.testing.assert_array_equal(item.times, np.arange(len(stored[name][0])) / 20)


def test_csv_with_the_datas_own_column_names_and_the_export_reads_back(tmp_path, capsys):
    path = tmp_path / "named.csv"
    path.write_text("demo,time,px,py,pz,c0\na,0,0,0,0,5\na,0.5,1,2,3,5\na,2,2,4,6,5\n"
                    "b,0,1,1,1,6\nb,1,2,2,2,6\n")
    a, b = load_demonstrations_csv(path)
    assert a.dim_names == ("px", "py", "pz") and a.label == "a"
    np.testing.assert_array_equal(a.trajectory, [[0, 0, 0], [1, 2, 3], [2, 4, 6]])
    np.testing.assert_array_equal(a.times, [0, 0.5, 2])
    assert b.context.tolist() == [6.0]
    # teachable export's own CSV (step, phase, time, dims, std_dims, uncertainty, c..) is one
    # demonstration named after the file.
    store_path = tmp_path / "s.db"
    assert main(["import", str(path), "--store", str(store_path), "--model", "thesis",
                 "--no-fit"]) == 0
    out = tmp_path / "plan.csv"
    assert main(["export", "--store", str(store_path), "--context", "5.5", "--out", str(out),
                 "--duration", "3"]) == 0
    capsys.readouterr()
    with out.open(newline="") as handle:
        header = next(csv.reader(handle))
    assert header[:6] == ["step", "phase", "time", "px", "py", "pz"]
    (plan,) = load_demonstrations_csv(out)
    assert plan.label == "plan" and plan.dim_names == ("px", "py", "pz")
    with SkillStore.open(store_path) as store:
        np.testing.assert_array_equal(plan.trajectory, store.skill.predict([5.5]).mean)
    assert plan.times[-1] == 3.0 and plan.context.tolist() == [5.5]
    assert main(["import", str(out), "--store", str(store_path)]) == 0
    with SkillStore.open(store_path) as store:
        assert len(store) == 3


def test_several_demonstrations_per_bag_cut_at_stated_times(tmp_path, capsys):
    recordings = [recording(seed) for seed in range(3)]         # a minute apart
    bag = write_rosbag2(tmp_path / "session", recordings, storage="mcap")
    store_path = tmp_path / "s.db"
    assert main(["import", str(bag), "--store", str(store_path), "--topic", "/joint_states",
                 "--joints", JOINTS, "--segments", "0:10,59.5:70,119.5:130", "--context-topic",
                 "/object_pose", "--model", "thesis", "--no-fit"]) == 0, capsys.readouterr().err
    with SkillStore.open(store_path) as store:
        for item, rec in zip(store.items(), recordings, strict=True):
            np.testing.assert_array_equal(item.trajectory, rec.joints)
            np.testing.assert_array_equal(item.times, seconds(rec.stamps))
            np.testing.assert_array_equal(item.context, rec.object_position)
    with pytest.raises(SystemExit):                                 # argparse's own error
        main(["import", str(bag), "--store", str(tmp_path / "t.db"), "--topic",
              "/joint_states", "--segments", "0:1,x"])
    assert "START:END" in capsys.readouterr().err
    assert main(["import", str(bag), "--store", str(tmp_path / "t.db"), "--topic",
                 "/joint_states", "--segments", "5"]) == 1
    assert "(start, end) pairs" in capsys.readouterr().err and not (tmp_path / "t.db").exists()
