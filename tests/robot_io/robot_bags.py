"""Real robot recordings for the robot_io tests and benchmark, written by independent writers:
``rosbags`` (rosbag2 with SQLite or MCAP storage, ROS 1 bags) and ``mcap`` + ``mcap-ros2-support``
(a bare MCAP file with its own message definitions).

A recording is a 7-joint arm's joint states with irregular, nanosecond stamps from a real epoch,
a gripper joint, the end effector's pose as PoseStamped and as /tf, and an object's pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

ARM_JOINTS = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
GRIPPER = "gripper_finger_joint"
EPOCH_NS = 1_766_361_600_123_456_789          # 2025-12-22, odd nanoseconds

JOINT_STATE_MSG = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


@dataclass
class Recording:
    """What a bag holds. stamps (n,) int64 ns (the header stamps); joints (n, 7); gripper (n,);
    pose (n, 7) as px, py, pz, qw, qx, qy, qz; object_position (3,); recorded (n,) int64 ns,
    when the bag recorded each sample (default: the stamps)."""

    stamps: np.ndarray
    joints: np.ndarray
    gripper: np.ndarray
    pose: np.ndarray
    object_position: np.ndarray
    recorded: np.ndarray | None = None


def recording(seed: int, n_samples: int = 120, goal=None) -> Recording:
    """A smooth reach of a 7-joint arm to a goal (joint space), with jittered stamps."""
    rng = np.random.default_rng(seed)
    goal = rng.uniform(-1, 1, 7) if goal is None else np.asarray(goal, float)
    s = np.linspace(0.0, 1.0, n_samples)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    joints = shape[:, None] * goal + 0.05 * np.sin(np.pi * s)[:, None] * np.arange(1, 8)
    steps = rng.integers(9_000_000, 11_000_000, n_samples - 1)      # about 100 Hz
    stamps = EPOCH_NS + seed * 60_000_000_000 + np.concatenate([[0], np.cumsum(steps)])
    angle = 0.3 * shape
    pose = np.column_stack([0.4 + 0.2 * shape, 0.1 * np.sin(np.pi * s), 0.3 - 0.1 * shape,
                            np.cos(angle / 2), np.zeros(n_samples), np.zeros(n_samples),
                            np.sin(angle / 2)])
    return Recording(stamps.astype(np.int64), joints, 0.04 * (1 - shape), pose,
                     np.array([0.5, -0.2, 0.02]) + 0.01 * seed)


def _messages(typestore, recording: Recording, ros1: bool, joint_order=None):
    """(topic, msgtype, stamp, message) of a recording, in time order."""
    types = typestore.types
    time_type, header_type = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    extra = {"seq": 0} if ros1 else {}

    def header(stamp: int, frame: str):
        return header_type(stamp=time_type(sec=int(stamp // 1_000_000_000),
                                           nanosec=int(stamp % 1_000_000_000)),
                           frame_id=frame, **extra)

    def pose(values):
        return types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=values[0], y=values[1], z=values[2]),
            orientation=types["geometry_msgs/msg/Quaternion"](w=values[3], x=values[4],
                                                              y=values[5], z=values[6]))

    names = list(ARM_JOINTS) + [GRIPPER]
    order = list(range(len(names))) if joint_order is None else list(joint_order)
    recorded = recording.stamps if recording.recorded is None else recording.recorded
    for i, stamp in enumerate(recording.stamps):
        values = np.append(recording.joints[i], recording.gripper[i])
        yield "/joint_states", "sensor_msgs/msg/JointState", recorded[i], types[
            "sensor_msgs/msg/JointState"](header=header(stamp, ""), name=[names[k] for k in order],
                                          position=values[order], velocity=np.zeros(0),
                                          effort=np.zeros(0))
        current = pose(recording.pose[i])
        yield "/ee_pose", "geometry_msgs/msg/PoseStamped", stamp, types[
            "geometry_msgs/msg/PoseStamped"](header=header(stamp, "base_link"), pose=current)
        transform = types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=recording.pose[i, 0],
                                                           y=recording.pose[i, 1],
                                                           z=recording.pose[i, 2]),
            rotation=current.orientation)
        stamped = types["geometry_msgs/msg/TransformStamped"](
            header=header(stamp, "base_link"), child_frame_id="tool0", transform=transform)
        other = types["geometry_msgs/msg/TransformStamped"](
            header=header(stamp, "world"), child_frame_id="base_link", transform=transform)
        if "tf2_msgs/msg/TFMessage" in types:      # not in rosbags' ROS 1 store
            yield "/tf", "tf2_msgs/msg/TFMessage", stamp, types["tf2_msgs/msg/TFMessage"](
                transforms=[other, stamped])
        if i % 3 == 1:                              # a gripper driver of its own, slower
            yield "/gripper/joint_states", "sensor_msgs/msg/JointState", recorded[i] + 1, types[
                "sensor_msgs/msg/JointState"](header=header(stamp + 1, ""), name=[GRIPPER],
                                              position=np.array([recording.gripper[i]]),
                                              velocity=np.zeros(0), effort=np.zeros(0))
            yield "/gripper/command", "std_msgs/msg/Float64", recorded[i] + 1, types[
                "std_msgs/msg/Float64"](data=recording.gripper[i])
        if i % 20 == 0:
            position = np.append(recording.object_position, [1.0, 0, 0, 0])
            yield "/object_pose", "geometry_msgs/msg/PoseStamped", stamp, types[
                "geometry_msgs/msg/PoseStamped"](header=header(stamp, "base_link"),
                                                 pose=pose(position))


def write_rosbag2(path: Path, recordings, storage: str = "mcap", joint_order=None) -> Path:
    """A rosbag2 directory (``storage`` "mcap" or "sqlite3"), the recordings one after the
    other, written by ``rosbags``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {}
        for rec in recordings:
            for topic, msgtype, stamp, message in _messages(typestore, rec, False, joint_order):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype,
                                                               typestore=typestore)
                writer.write(connections[topic], int(stamp),
                             typestore.serialize_cdr(message, msgtype))
    return path


def write_rosbag1(path: Path, recordings) -> Path:
    """A ROS 1 bag written by ``rosbags``."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS1_NOETIC)
    with Writer(path) as writer:
        connections = {}
        for rec in recordings:
            for topic, msgtype, stamp, message in _messages(typestore, rec, True):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype,
                                                               typestore=typestore)
                writer.write(connections[topic], int(stamp),
                             typestore.serialize_ros1(message, msgtype))
    return path


def write_mcap_joint_states(path: Path, recording: Recording) -> Path:
    """A bare ``.mcap`` file of /joint_states written by ``mcap`` + ``mcap-ros2-support`` from
    its own message definition (no rosbags involved)."""
    from mcap_ros2.writer import Writer

    names = list(ARM_JOINTS) + [GRIPPER]
    with path.open("wb") as handle:
        writer = Writer(handle)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSG)
        for i, stamp in enumerate(recording.stamps):
            stamp = int(stamp)
            message = {"header": {"stamp": {"sec": stamp // 1_000_000_000,
                                            "nanosec": stamp % 1_000_000_000},
                                  "frame_id": ""},
                       "name": names,
                       "position": np.append(recording.joints[i], recording.gripper[i]).tolist(),
                       "velocity": [], "effort": []}
            writer.write_message("/joint_states", schema, message, log_time=stamp,
                                 publish_time=stamp)
        writer.finish()
    return path


def seconds(stamps: np.ndarray) -> np.ndarray:
    """Stamps as seconds from the first, the way the readers keep them."""
    return (stamps - stamps[0]).astype(float) * 1e-9
