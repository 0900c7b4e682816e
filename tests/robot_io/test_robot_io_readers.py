"""The robot data readers against real files written by independent writers: rosbags (rosbag2
SQLite / MCAP, ROS 1), mcap + mcap-ros2-support, pyarrow (LeRobot's layout), h5py (robomimic)."""

import json

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from robot_bags import (
    ARM_JOINTS,
    GRIPPER,
    recording,
    seconds,
    write_mcap_joint_states,
    write_rosbag1,
    write_rosbag2,
)

from teachable.io import read_lerobot, read_robomimic, read_rosbag
from teachable.robot_io import POSE_DIMS


@pytest.fixture(scope="module")
def arm():
    return recording(3)


def _bag(kind, tmp_path, recordings, **kwargs):
    if kind == "ros1":
        return write_rosbag1(tmp_path / "demo.bag", recordings)
    if kind == "bare-mcap":
        return write_mcap_joint_states(tmp_path / "demo.mcap", recordings[0])
    if kind == "bare-db3":
        folder = write_rosbag2(tmp_path / "demo", recordings, storage="sqlite3", **kwargs)
        return next(folder.glob("*.db3"))
    return write_rosbag2(tmp_path / "demo", recordings, storage=kind, **kwargs)


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1", "bare-mcap", "bare-db3"])
@pytest.mark.slow
def test_joint_states_every_sample_name_and_stamp(kind, tmp_path, arm):
    path = _bag(kind, tmp_path, [arm])
    (demo,) = read_rosbag(path, "/joint_states", joints=ARM_JOINTS, gripper=GRIPPER)
    assert demo.dim_names == ARM_JOINTS + (GRIPPER,)
    np.testing.assert_array_equal(demo.trajectory[:, :7], arm.joints)
    np.testing.assert_array_equal(demo.trajectory[:, 7], arm.gripper)
    np.testing.assert_array_equal(demo.times, seconds(arm.stamps))
    assert demo.label == path.name and demo.context is None
    # Without joints: every joint of the first message, in its order.
    (everything,) = read_rosbag(path, "/joint_states")
    assert everything.dim_names == ARM_JOINTS + (GRIPPER,)
    np.testing.assert_array_equal(everything.trajectory, demo.trajectory)


@pytest.mark.slow
def test_joints_chosen_by_name_whatever_the_message_order(tmp_path, arm):
    order = [7, 3, 0, 6, 1, 5, 2, 4]
    path = _bag("sqlite3", tmp_path, [arm], joint_order=order)
    chosen = ("iiwa_joint_5", "iiwa_joint_1")
    (demo,) = read_rosbag(path, "/joint_states", joints=chosen)
    np.testing.assert_array_equal(demo.trajectory, arm.joints[:, [4, 0]])
    assert demo.dim_names == chosen


def test_a_gripper_from_another_topic_is_interpolated_onto_the_joint_stamps(tmp_path, arm):
    path = _bag("mcap", tmp_path, [arm])
    rows = np.arange(1, len(arm.stamps), 3)
    expected = np.interp((arm.stamps - arm.stamps[0]).astype(float),
                         (arm.stamps[rows] + 1 - arm.stamps[0]).astype(float), arm.gripper[rows])
    for topic in ("/gripper/joint_states", "/gripper/command"):     # JointState, Float64
        (demo,) = read_rosbag(path, "/joint_states", ARM_JOINTS, gripper=GRIPPER,
                              gripper_topic=topic, stamps="header" if "joint" in topic
                              else "bag")
        assert demo.dim_names == ARM_JOINTS + (GRIPPER,)
        np.testing.assert_array_equal(demo.trajectory[:, :7], arm.joints)
        np.testing.assert_allclose(demo.trajectory[:, 7], expected, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"joint\(s\) \['finger'\]"):
        read_rosbag(path, "/joint_states", ARM_JOINTS, gripper="finger",
                    gripper_topic="/gripper/joint_states")
    with pytest.raises(ValueError, match="JointState or Float64 gripper topic"):
        read_rosbag(path, "/joint_states", ARM_JOINTS, gripper=GRIPPER, gripper_topic="/ee_pose")


def test_poses_from_pose_stamped_and_tf_with_an_object_context(tmp_path, arm):
    path = _bag("mcap", tmp_path, [arm])
    (pose,) = read_rosbag(path, "/ee_pose", context_topic="/object_pose")
    (tf,) = read_rosbag(path, "/tf", frames=("base_link", "tool0"))
    for demo in (pose, tf):
        assert demo.dim_names == POSE_DIMS
        np.testing.assert_array_equal(demo.trajectory, arm.pose)
        np.testing.assert_array_equal(demo.times, seconds(arm.stamps))
    np.testing.assert_array_equal(pose.context, arm.object_position)
    with pytest.raises(ValueError, match=r"from 'base_link' to 'hand'.*\('world', 'base_link'\)"):
        read_rosbag(path, "/tf", frames=("base_link", "hand"))
    with pytest.raises(ValueError, match="frames=\\(parent, child\\)"):
        read_rosbag(path, "/tf")


def test_several_demonstrations_cut_at_stated_times(tmp_path):
    recordings = [recording(seed) for seed in range(3)]     # a minute apart in one bag
    path = _bag("mcap", tmp_path, recordings)
    starts = [seconds(np.array([recordings[0].stamps[0], r.stamps[0]]))[1] for r in recordings]
    segments = [(start - 0.5, start + 10.0) for start in starts]
    demos = read_rosbag(path, "/joint_states", joints=ARM_JOINTS, segments=segments,
                        context_topic="/object_pose")
    assert len(demos) == 3
    for demo, rec, segment in zip(demos, recordings, segments, strict=True):
        np.testing.assert_array_equal(demo.trajectory, rec.joints)
        np.testing.assert_array_equal(demo.times, seconds(rec.stamps))
        np.testing.assert_array_equal(demo.context, rec.object_position)
        assert demo.label == f"demo[{segment[0]:g}-{segment[1]:g}s]"
    with pytest.raises(ValueError, match="at least 2 samples in segment"):
        read_rosbag(path, "/joint_states", segments=[(1000.0, 1001.0)])


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1"])
def test_bad_bags_are_refused_naming_what_is_wrong(kind, tmp_path, arm):
    path = _bag(kind, tmp_path, [arm])
    with pytest.raises(ValueError, match=r"topic\(s\) \['/joint_state'\].*/joint_states"):
        read_rosbag(path, "/joint_state")
    with pytest.raises(ValueError, match=r"joint\(s\) \['iiwa_joint_8'\].*iiwa_joint_7"):
        read_rosbag(path, "/joint_states", joints=["iiwa_joint_1", "iiwa_joint_8"])
    with pytest.raises(ValueError, match="context topic"):
        read_rosbag(path, "/joint_states", context_topic="/joint_states")
    # Truncated: the file cut in half.
    data = path if path.is_file() else next(p for p in path.iterdir() if p.suffix != ".yaml")
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(ValueError, match="readable ROS bag.*truncated"):
        read_rosbag(path, "/joint_states")


def test_non_monotonic_stamps_and_nan_samples_are_refused(tmp_path, arm):
    swapped = recording(3)
    swapped.recorded = swapped.stamps.copy()            # recorded in order, stamped out of it
    swapped.stamps[[40, 41]] = swapped.stamps[[41, 40]]
    path = write_rosbag2(tmp_path / "swapped", [swapped], storage="sqlite3")
    with pytest.raises(ValueError, match="strictly increasing time stamps in topic "
                                         "/joint_states.*sample 41"):
        read_rosbag(path, "/joint_states")
    (by_arrival,) = read_rosbag(path, "/joint_states", joints=ARM_JOINTS, stamps="bag")
    np.testing.assert_array_equal(by_arrival.times, seconds(swapped.recorded))
    np.testing.assert_array_equal(by_arrival.trajectory, swapped.joints)
    broken = recording(3)
    broken.joints[17, 2] = np.nan
    path = write_rosbag2(tmp_path / "nan", [broken], storage="mcap")
    with pytest.raises(ValueError, match="finite samples.*'iiwa_joint_3' at sample 17"):
        read_rosbag(path, "/joint_states")
    # A missing path, a foreign file.
    with pytest.raises(ValueError, match="no such file"):
        read_rosbag(tmp_path / "absent.mcap", "/joint_states")
    (tmp_path / "notes.mcap").write_text("not a bag")
    with pytest.raises(ValueError, match="readable ROS bag"):
        read_rosbag(tmp_path / "notes.mcap", "/joint_states")


# ---------------------------------------------------------------------------- LeRobot
def _lerobot(root, episodes, object_positions, fps=30):
    """LeRobot's v3 layout, written with pyarrow: two data files, episodes concatenated."""
    (root / "meta").mkdir(parents=True)
    features = {
        "observation.state": {"dtype": "float32", "shape": [7], "names": list(ARM_JOINTS)},
        "action": {"dtype": "float32", "shape": [7], "names": list(ARM_JOINTS)},
        "observation.object": {"dtype": "float32", "shape": [3], "names": ["x", "y", "z"]},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
    }
    info = {"codebase_version": "v3.0", "fps": fps, "total_episodes": len(episodes),
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "features": features}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    (root / "data" / "chunk-000").mkdir(parents=True)
    split = len(episodes) // 2 + 1
    index = 0
    for file_index, group in enumerate((range(split), range(split, len(episodes)))):
        columns = {name: [] for name in ("observation.state", "action", "observation.object",
                                         "timestamp", "frame_index", "episode_index", "index")}
        for e in group:
            state = episodes[e]
            n = len(state)
            columns["observation.state"] += state.tolist()
            columns["action"] += np.roll(state, -1, axis=0).tolist()
            columns["observation.object"] += [object_positions[e].tolist()] * n
            columns["timestamp"] += (np.arange(n) / fps).tolist()
            columns["frame_index"] += list(range(n))
            columns["episode_index"] += [e] * n
            columns["index"] += list(range(index, index + n))
            index += n
        vector = pa.list_(pa.float32())
        table = pa.table({
            "observation.state": pa.array(columns["observation.state"], vector),
            "action": pa.array(columns["action"], vector),
            "observation.object": pa.array(columns["observation.object"], vector),
            "timestamp": pa.array(columns["timestamp"], pa.float32()),
            "frame_index": pa.array(columns["frame_index"], pa.int64()),
            "episode_index": pa.array(columns["episode_index"], pa.int64()),
            "index": pa.array(columns["index"], pa.int64())})
        pq.write_table(table, root / "data" / "chunk-000" / f"file-{file_index:03d}.parquet")
    return root


@pytest.fixture
def lerobot_data(tmp_path):
    rng = np.random.default_rng(0)
    episodes = [recording(seed, 40 + 5 * seed).joints.astype(np.float32) for seed in range(5)]
    objects = rng.uniform(-1, 1, (5, 3)).astype(np.float32)
    return _lerobot(tmp_path / "dataset", episodes, objects), episodes, objects


def test_lerobot_episodes_columns_names_and_stamps(lerobot_data):
    root, episodes, objects = lerobot_data
    demos = read_lerobot(root, ["observation.state"], context_columns=["observation.object"])
    assert [d.label for d in demos] == [f"episode_{e}" for e in range(5)]
    for demo, state, obj in zip(demos, episodes, objects, strict=True):
        assert demo.dim_names == ARM_JOINTS
        np.testing.assert_array_equal(demo.trajectory, state.astype(float))
        np.testing.assert_array_equal(demo.times,
                                      (np.arange(len(state)) / 30).astype(np.float32))
        np.testing.assert_array_equal(demo.context, obj.astype(float))
    both = read_lerobot(root, ["observation.state", "action"], episodes=[3])
    assert len(both) == 1 and both[0].n_dims == 14
    assert both[0].dim_names[0] == "observation.state.iiwa_joint_1"
    np.testing.assert_array_equal(both[0].trajectory[:, 7:],
                                  np.roll(episodes[3], -1, axis=0).astype(float))


def test_lerobot_bad_data_is_refused(lerobot_data, tmp_path):
    root, episodes, objects = lerobot_data
    with pytest.raises(ValueError, match="feature named 'observation.joints'.*observation.state"):
        read_lerobot(root, ["observation.joints"])
    with pytest.raises(ValueError, match="meta/info.json"):
        read_lerobot(tmp_path, ["observation.state"])
    with pytest.raises(ValueError, match=r"episodes \[7\].*got episodes \[0, 1, 2, 3, 4\]"):
        read_lerobot(root, ["observation.state"], episodes=[1, 7])
    broken = [e.copy() for e in episodes]
    broken[2][5, 4] = np.nan
    root2 = _lerobot(tmp_path / "nan", broken, objects)
    with pytest.raises(ValueError, match="finite samples in episode 2.*'iiwa_joint_5' at "
                                         "sample 5"):
        read_lerobot(root2, ["observation.state"])
    data = root / "data" / "chunk-000" / "file-001.parquet"
    table = pq.read_table(data)
    stamps = table["timestamp"].to_numpy().copy()
    stamps[[3, 4]] = stamps[[4, 3]]
    pq.write_table(table.set_column(table.schema.get_field_index("timestamp"), "timestamp",
                                    pa.array(stamps, pa.float32())), data)
    with pytest.raises(ValueError, match="strictly increasing time stamps in the timestamp "
                                         "column of episode 3.*sample 4"):
        read_lerobot(root, ["observation.state"])
    data.write_bytes(data.read_bytes()[:200])
    with pytest.raises(ValueError, match="readable Parquet file.*truncated"):
        read_lerobot(root, ["observation.state"])


# ---------------------------------------------------------------------------- robomimic
def _robomimic(path, n_demos=11, control_freq=20, nan_at=None):
    rng = np.random.default_rng(1)
    stored = {}
    with h5py.File(path, "w") as handle:
        data = handle.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_name": "Lift", "type": 1,
                                             "env_kwargs": {"control_freq": control_freq}})
        for i in range(n_demos):
            n = 30 + i
            position = rng.normal(size=(n, 3))
            quaternion = rng.normal(size=(n, 4))
            if nan_at == i:
                position[7, 1] = np.nan
            group = data.create_group(f"demo_{i}")
            group["obs/robot0_eef_pos"] = position
            group["obs/robot0_eef_quat"] = quaternion
            group["obs/object"] = rng.normal(size=(n, 10))
            group["actions"] = rng.normal(size=(n, 7))
            stored[f"demo_{i}"] = (position, quaternion, group["obs/object"][0],
                                   group["actions"][()])
    return path, stored


def test_robomimic_demos_in_numeric_order_with_the_control_rate(tmp_path):
    path, stored = _robomimic(tmp_path / "lift.hdf5")
    demos = read_robomimic(path, ["robot0_eef_pos", "robot0_eef_quat"],
                           context_keys=["object"])
    assert [d.label for d in demos] == [f"demo_{i}" for i in range(11)]   # demo_10 last
    for demo in demos:
        position, quaternion, obj, _ = stored[demo.label]
        np.testing.assert_array_equal(demo.trajectory, np.column_stack([position, quaternion]))
        np.testing.assert_array_equal(demo.times, np.arange(len(position)) / 20)
        np.testing.assert_array_equal(demo.context, obj)
    assert demos[0].dim_names[:4] == ("robot0_eef_pos_0", "robot0_eef_pos_1",
                                      "robot0_eef_pos_2", "robot0_eef_quat_0")
    (actions,) = read_robomimic(path, ["actions"], demos=["demo_4"], rate=10)
    np.testing.assert_array_equal(actions.trajectory, stored["demo_4"][3])
    assert actions.times[1] == 0.1


def test_robomimic_bad_files_are_refused(tmp_path):
    path, _ = _robomimic(tmp_path / "lift.hdf5")
    with pytest.raises(ValueError, match="'robot0_joint_pos'.*robot0_eef_pos"):
        read_robomimic(path, ["robot0_joint_pos"])
    with pytest.raises(ValueError, match=r"groups \['demo_99'\]"):
        read_robomimic(path, demos=["demo_99"])
    nan_path, _ = _robomimic(tmp_path / "nan.hdf5", nan_at=6)
    with pytest.raises(ValueError, match="finite samples in demo_6.*'robot0_eef_pos_1' at "
                                         "sample 7"):
        read_robomimic(nan_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ValueError, match="readable HDF5 file.*truncated"):
        read_robomimic(path)
