"""Timed trajectories for ROS 2 controllers, without a ROS installation.

``write_joint_trajectory_bag``
    One ``trajectory_msgs/msg/JointTrajectory`` message on ``/joint_trajectory`` in a rosbag2
    MCAP file (written by ``rosbags``, with the message definitions embedded, so ``ros2 bag
    play`` and any MCAP reader decode it); every point has positions, velocities,
    accelerations and ``time_from_start``; the header stamp is zero ("start on receipt"). The
    plan's decision is kept in the bag's metadata (``custom_data["teachable.plan"]``, JSON).
``write_pose_trajectory_bag``
    A Cartesian skill's plan (dimensions ``px, py, pz[, qw, qx, qy, qz]``) as a
    ``geometry_msgs/msg/PoseStamped`` sequence on ``/pose_trajectory``, one message per point,
    stamped at its time from now on.
``write_follow_joint_trajectory_goal``
    A ``control_msgs/action/FollowJointTrajectory`` goal as YAML, the text ``ros2 action
    send_goal <action> control_msgs/action/FollowJointTrajectory "$(cat goal.yaml)"`` takes;
    the decision as comment lines at its top.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ._samples import require
from .plan import ExecutionPlan
from .rosbag import POSE_DIMS, POSE_STAMPED

__all__ = ["write_joint_trajectory_bag", "write_pose_trajectory_bag",
           "write_follow_joint_trajectory_goal", "follow_joint_trajectory_goal",
           "JOINT_TRAJECTORY", "TRAJECTORY_TOPIC", "POSE_TOPIC"]

JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
TRAJECTORY_TOPIC = "/joint_trajectory"
POSE_TOPIC = "/pose_trajectory"


def _check_names(plan: ExecutionPlan, joint_names) -> list[str]:
    names = [str(name) for name in joint_names]
    n_dims = plan.trajectory.positions.shape[1]
    if len(names) != n_dims or len(set(names)) != n_dims or not all(names):
        raise ValueError(f"Expected {n_dims} distinct joint names (one per dimension of the "
                         f"skill), got {names}")
    return names


def _duration(seconds: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``builtin_interfaces/Duration``, rounded to the nanosecond."""
    total = int(round(seconds * 1e9))
    return total // 1_000_000_000, total % 1_000_000_000


def _message(typestore, plan: ExecutionPlan, names: list[str]):
    types = typestore.types
    timed = plan.trajectory
    points = [types["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=timed.positions[k].copy(), velocities=timed.velocities[k].copy(),
        accelerations=timed.accelerations[k].copy(), effort=np.zeros(0),
        time_from_start=types["builtin_interfaces/msg/Duration"](*_duration(timed.times[k])))
        for k in range(timed.times.size)]
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](0, 0),
                                          frame_id="")
    return types[JOINT_TRAJECTORY](header=header, joint_names=names, points=points)


def write_joint_trajectory_bag(plan: ExecutionPlan, path: str | os.PathLike, joint_names,
                               topic: str = TRAJECTORY_TOPIC) -> Path:
    """Write the plan as one JointTrajectory message in a rosbag2 MCAP file.

    Parameters
    ----------
    plan : ExecutionPlan
    path : path
        ``F.mcap`` (a single MCAP file), or a folder name for a rosbag2 directory
        (``metadata.yaml`` beside the ``.mcap``). Must not exist.
    joint_names : sequence of str
        One per dimension of the trajectory, in its order.
    topic : str
    """
    typesys = require("rosbags.typesys")
    names = _check_names(plan, joint_names)
    typestore = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    message = typestore.serialize_cdr(_message(typestore, plan, names), JOINT_TRAJECTORY)
    return _write_bag(Path(path), plan, topic, JOINT_TRAJECTORY, typestore,
                      [(time.time_ns(), message)])


def write_pose_trajectory_bag(plan: ExecutionPlan, path: str | os.PathLike, dim_names,
                              topic: str = POSE_TOPIC, frame_id: str = "base_link") -> Path:
    """Write a Cartesian plan as a ``geometry_msgs/msg/PoseStamped`` sequence, one message per
    point, stamped (header and bag time) from now on at its ``times``.

    Parameters
    ----------
    plan : ExecutionPlan
        Dimensions ``px, py, pz`` first, optionally followed by ``qw, qx, qy, qz`` (each
        quaternion normalized; without them the orientation is the identity).
    path : path
        As :func:`write_joint_trajectory_bag`.
    dim_names : sequence of str
    topic, frame_id : str
    """
    typesys = require("rosbags.typesys")
    names = tuple(_check_names(plan, dim_names))
    if names not in (POSE_DIMS[:3], POSE_DIMS):
        raise ValueError(f"Expected the dimensions {list(POSE_DIMS[:3])} or {list(POSE_DIMS)} "
                         f"for a pose trajectory, got {list(names)}")
    typestore = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    types = typestore.types
    positions = plan.trajectory.positions
    quaternions = (positions[:, 3:] / np.linalg.norm(positions[:, 3:], axis=1, keepdims=True)
                   if len(names) == 7 else np.tile([1.0, 0, 0, 0], (len(positions), 1)))
    start = time.time_ns()
    messages = []
    for k, seconds in enumerate(plan.trajectory.times):
        stamp = start + int(round(seconds * 1e9))
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](*positions[k, :3]),
            orientation=types["geometry_msgs/msg/Quaternion"](
                x=quaternions[k, 1], y=quaternions[k, 2], z=quaternions[k, 3],
                w=quaternions[k, 0]))
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](stamp // 1_000_000_000,
                                                       stamp % 1_000_000_000),
            frame_id=frame_id)
        message = types[POSE_STAMPED](header=header, pose=pose)
        messages.append((stamp, typestore.serialize_cdr(message, POSE_STAMPED)))
    return _write_bag(Path(path), plan, topic, POSE_STAMPED, typestore, messages)


def _write_bag(path: Path, plan: ExecutionPlan, topic: str, msgtype: str, typestore,
               messages: list[tuple[int, bytes]]) -> Path:
    """A rosbag2 MCAP bag of one topic (a single ``.mcap`` file or a bag folder), the plan's
    decision in its ``custom_data``."""
    rosbag2 = require("rosbags.rosbag2")
    if path.exists():
        raise ValueError(f"Expected a new file for the bag, got {path}, which exists: a bag "
                         f"is never overwritten (it may be a recording); remove it or choose "
                         f"another name")
    single = path.suffix.lower() == ".mcap"
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        folder = Path(scratch) / (path.stem if single else path.name)
        with rosbag2.Writer(folder, version=9,
                            storage_plugin=rosbag2.StoragePlugin.MCAP) as writer:
            writer.set_custom_data("teachable.plan", json.dumps(plan.describe()))
            connection = writer.add_connection(topic, msgtype, typestore=typestore)
            for stamp, message in messages:
                writer.write(connection, stamp, message)
        if single:
            shutil.move(folder / f"{folder.name}.mcap", path)
        else:
            shutil.move(folder, path)
    return path


def follow_joint_trajectory_goal(plan: ExecutionPlan, joint_names) -> dict:
    """The ``FollowJointTrajectory`` goal's fields (``trajectory.joint_names``, ``points`` with
    positions, velocities, accelerations, ``time_from_start: {sec, nanosec}``)."""
    names = _check_names(plan, joint_names)
    timed = plan.trajectory
    points = []
    for k in range(timed.times.size):
        sec, nanosec = _duration(timed.times[k])
        points.append({"positions": timed.positions[k].tolist(),
                       "velocities": timed.velocities[k].tolist(),
                       "accelerations": timed.accelerations[k].tolist(),
                       "time_from_start": {"sec": sec, "nanosec": nanosec}})
    return {"trajectory": {"joint_names": names, "points": points}}


def write_follow_joint_trajectory_goal(plan: ExecutionPlan, path: str | os.PathLike,
                                       joint_names) -> Path:
    """Write the goal as YAML (see :func:`follow_joint_trajectory_goal`), the plan's reason as
    comments at the top."""
    goal = follow_joint_trajectory_goal(plan, joint_names)
    path = Path(path)
    header = (f"# control_msgs/action/FollowJointTrajectory goal written by teachable\n"
              f"# {plan.reason}\n"
              f"# teachable.plan: {json.dumps(plan.describe())}\n")
    path.write_text(header + yaml.safe_dump(goal, sort_keys=False, default_flow_style=None))
    return path
