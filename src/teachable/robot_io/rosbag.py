"""Demonstrations from ROS bags: rosbag2 (SQLite ``.db3`` or MCAP storage, a bag directory or a
bare ``.mcap`` / ``.db3`` file) and ROS 1 ``.bag`` files, read with the pure-Python ``rosbags``
(no ROS installation).

What a topic gives
    ``sensor_msgs/msg/JointState``: the chosen joints' positions, by name (each message may
    list its joints in any order); ``geometry_msgs/msg/PoseStamped``: the pose as
    ``px, py, pz, qw, qx, qy, qz``; ``tf2_msgs/msg/TFMessage`` (``/tf``): the same pose of one
    named ``(parent, child)`` frame pair, as published (a direct transform, not a chain).
Time stamps
    The messages' ``header.stamp`` (or, with ``stamps="bag"``, when the bag recorded them),
    kept as seconds from the demonstration's first sample: the demonstration's own timing.
The gripper
    One more column from a joint of the same JointState topic or of another topic
    (JointState, or ``std_msgs/msg/Float64``, which has no header: the times the bag recorded
    it), linearly interpolated onto the main topic's stamps (held at its first / last value
    outside its own).
Contexts
    From an object-pose topic (PoseStamped: its position at the demonstration's start, the
    latest message at or before it, else the first), or left to the caller (the start or end
    sample, numbers given on the command line).

Anything that does not fit — a missing topic, an unknown joint or frame pair, stamps that do not
increase, NaN samples, a truncated or foreign file — is a ValueError naming it, and nothing is
returned.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import RawDemonstration
from ._samples import (
    check_finite_samples,
    check_increasing,
    check_segments,
    cut_segments,
    relative_seconds,
    require,
)

__all__ = ["read_rosbag", "POSE_DIMS", "JOINT_STATE", "POSE_STAMPED", "TF_MESSAGE"]

#: Dimension names of a pose (position, then the unit quaternion w first).
POSE_DIMS = ("px", "py", "pz", "qw", "qx", "qy", "qz")
JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
FLOAT64 = "std_msgs/msg/Float64"


@dataclass
class _Topic:
    """The messages of one topic: type, when the bag recorded each (ns), the messages."""

    name: str
    msgtype: str
    recorded: np.ndarray
    messages: list


@dataclass
class _Series:
    """Samples of one topic: stamps (ns, int64), values (n, d), dimension names."""

    stamps: np.ndarray
    values: np.ndarray
    names: tuple[str, ...]


def read_rosbag(path: str | os.PathLike, topic: str, joints=None, *, frames=None,
                gripper: str | None = None, gripper_topic: str | None = None,
                context_topic: str | None = None, segments=None,
                stamps: str = "header") -> list[RawDemonstration]:
    """Read demonstrations from a ROS 1 or ROS 2 bag.

    Parameters
    ----------
    path : path
        A rosbag2 directory (``metadata.yaml`` and its ``.db3`` / ``.mcap`` files), a bare
        ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag`` file.
    topic : str
        The trajectory's topic (JointState, PoseStamped or TFMessage).
    joints : sequence of str, optional
        JointState: the joints to keep, in this order (default: every joint of the first
        message, in its order).
    frames : (str, str), optional
        TFMessage: the ``(parent, child)`` frame pair, e.g. ``("base_link", "tool0")``.
    gripper : str, optional
        A joint whose position becomes one more dimension (named after it).
    gripper_topic : str, optional
        Where that joint is published (default ``topic``); a ``std_msgs/msg/Float64`` topic
        gives its ``data``.
    context_topic : str, optional
        A PoseStamped topic of the object: its position at each demonstration's start is the
        context (shape (3,)).
    segments : sequence of (float, float), optional
        Cut several demonstrations at these ``(start, end)`` seconds from the topic's first
        sample (default: the whole bag is one demonstration).
    stamps : {"header", "bag"}
        The messages' header stamps or the times the bag recorded them.

    Returns
    -------
    list of RawDemonstration
        ``trajectory`` (n_samples, n_dims), ``times`` in seconds from each demonstration's
        first sample, ``dim_names`` (the joint names, or :data:`POSE_DIMS`), ``label`` the
        bag's name (with the segment), ``context`` from ``context_topic`` or None.
    """
    path = Path(path)
    if stamps not in ("header", "bag"):
        raise ValueError(f"Expected stamps 'header' or 'bag', got {stamps!r}")
    segments = check_segments(segments)
    wanted = [name for name in (topic, gripper_topic, context_topic) if name is not None]
    topics = _read_topics(path, wanted)
    series = _series(topics[topic], joints, frames, stamps, path)
    if gripper is not None:
        source = _series(topics[gripper_topic or topic], [gripper], None, stamps, path)
        if source.values.shape[1] != 1:
            raise ValueError(f"Expected a JointState or Float64 gripper topic, got "
                             f"{topics[gripper_topic or topic].msgtype} on "
                             f"{gripper_topic or topic}")
        series = _with_gripper(series, _Series(source.stamps, source.values, (gripper,)), path)
    times = relative_seconds(series.stamps)
    starts = [series.stamps[0]] if segments is None else [
        series.stamps[np.searchsorted(times, start)] if start <= times[-1] else series.stamps[-1]
        for start, _ in segments]
    if context_topic is None:
        contexts = [None] * len(starts)
    else:
        contexts = _object_positions(_series(topics[context_topic], None, None, stamps, path),
                                     starts)
    return cut_segments(series.values, series.stamps, segments, path.name, series.names,
                        contexts)


def _read_topics(path: Path, wanted: list[str]) -> dict[str, _Topic]:
    """Every message of the ``wanted`` topics, deserialized; ValueError for a missing path or
    topic and for a file ``rosbags`` cannot read."""
    if not path.exists():
        raise ValueError(f"Expected a ROS bag at {path}, got no such file or directory")
    ros1 = path.suffix.lower() == ".bag"
    bag = require("rosbags.rosbag1" if ros1 else "rosbags.rosbag2")
    try:
        with bag.Reader(path) as reader:
            present = {c.topic: c.msgtype for c in reader.connections}
            missing = [name for name in wanted if name not in present]
            if missing:
                raise _TopicMissing(f"Expected topic(s) {missing} in {path}, got "
                                    f"{dict(sorted(present.items())) or 'no topics'}")
            topics = {name: _Topic(name, present[name], [], []) for name in wanted}
            connections = [c for c in reader.connections if c.topic in topics]
            typestore = _typestore(ros1, tuple(sorted(
                {(c.msgtype, c.msgdef.format.name, c.msgdef.data) for c in connections})))
            deserialize = typestore.deserialize_ros1 if ros1 else typestore.deserialize_cdr
            for connection, recorded, raw in reader.messages(connections=connections):
                entry = topics[connection.topic]
                entry.recorded.append(recorded)
                entry.messages.append(deserialize(raw, connection.msgtype))
    except _TopicMissing as error:
        raise ValueError(str(error)) from None
    except Exception as error:  # rosbags' many errors for damaged or foreign files
        raise ValueError(f"Expected a readable ROS bag at {path}, could not read it "
                         f"({type(error).__name__}: {error}); is it truncated?") from None
    for entry in topics.values():
        if not entry.messages:
            raise ValueError(f"Expected messages on topic {entry.name} of {path}, got none")
        entry.recorded = np.array(entry.recorded, dtype=np.int64)
    return topics


@functools.lru_cache(maxsize=32)
def _typestore(ros1: bool, definitions: tuple[tuple[str, str, str], ...]):
    """The message types of a bag's connections, from the definitions it embeds (``(msgtype,
    format, text)``; ROS 1 bags and most rosbag2 files carry them), else ROS 1 Noetic's or
    ROS 2 Humble's; cached, since generating the (de)serializers is most of a small bag's
    reading time."""
    typesys = require("rosbags.typesys")
    typestore = typesys.get_typestore(typesys.Stores.EMPTY)
    types: dict = {}
    for msgtype, form, text in definitions:
        if form == "MSG":
            types.update(typesys.get_types_from_msg(text, msgtype))
        elif form == "IDL":
            separator = "=" * 80 + "\n"
            for part in (text.split(separator)[1:] if text.startswith(f"{separator}IDL: ")
                         else [f"IDL: {msgtype}\n{text}"]):
                types.update(typesys.get_types_from_idl(part.split("\n", 1)[1]))
        else:
            default = typesys.get_typestore(typesys.Stores.ROS1_NOETIC if ros1
                                            else typesys.Stores.ROS2_HUMBLE)
            types.update(default.fielddefs)
    typestore.register(types)
    return typestore


class _TopicMissing(Exception):
    """A wanted topic is not in the bag (reported as a ValueError)."""


def _stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _series(topic: _Topic, joints, frames, stamps: str, path: Path) -> _Series:
    """The samples of a topic by its type, checked (stamps increase, values finite)."""
    what = f"topic {topic.name} ({topic.msgtype}) of {path}"
    if topic.msgtype == JOINT_STATE:
        series = _joint_series(topic, joints, what)
    elif topic.msgtype == POSE_STAMPED:
        series = _Series(np.array([_stamp(m.header) for m in topic.messages], dtype=np.int64),
                         np.array([_pose_values(m.pose.position, m.pose.orientation)
                                   for m in topic.messages]), POSE_DIMS)
    elif topic.msgtype == TF_MESSAGE:
        series = _tf_series(topic, frames, what, stamps)
    elif topic.msgtype == FLOAT64:
        series = _Series(topic.recorded, np.array([[m.data] for m in topic.messages]),
                         (topic.name,))
    else:
        raise ValueError(f"Expected {what} to be one of {JOINT_STATE}, {POSE_STAMPED}, "
                         f"{TF_MESSAGE} or {FLOAT64}, got {topic.msgtype}")
    if stamps == "bag" and topic.msgtype != TF_MESSAGE:
        series.stamps = topic.recorded
    if stamps == "header" and np.any(series.stamps == 0):
        raise ValueError(f"Expected header stamps in {what}, got zero stamps (unstamped "
                         f"messages): read it with stamps='bag' (--stamps bag)")
    check_increasing(series.stamps, what)
    check_finite_samples(series.values, series.names, series.stamps, what)
    return series


def _joint_series(topic: _Topic, joints, what: str) -> _Series:
    first = list(topic.messages[0].name)
    names = tuple(first) if joints is None else tuple(str(j) for j in joints)
    if not names or len(set(names)) != len(names):
        raise ValueError(f"Expected distinct joint names for {what}, got {list(names)}")
    values = np.empty((len(topic.messages), len(names)))
    for i, message in enumerate(topic.messages):
        index = {name: k for k, name in enumerate(message.name)}
        missing = [name for name in names if name not in index]
        if missing:
            raise ValueError(f"Expected joint(s) {missing} in {what}, got {list(message.name)} "
                             f"in message {i}")
        if len(message.position) != len(message.name):
            raise ValueError(f"Expected as many positions as joint names in message {i} of "
                             f"{what}, got {len(message.position)} for {len(message.name)}")
        values[i] = [message.position[index[name]] for name in names]
    stamps = np.array([_stamp(m.header) for m in topic.messages], dtype=np.int64)
    return _Series(stamps, values, names)


def _pose_values(position, orientation) -> list[float]:
    return [position.x, position.y, position.z, orientation.w, orientation.x, orientation.y,
            orientation.z]


def _tf_series(topic: _Topic, frames, what: str, stamps: str) -> _Series:
    if frames is None or len(frames) != 2:
        raise ValueError(f"Expected frames=(parent, child) for {what}, got {frames!r}")
    parent, child = (str(f) for f in frames)
    found_stamps, values, seen = [], [], set()
    for recorded, message in zip(topic.recorded, topic.messages, strict=True):
        for transform in message.transforms:
            pair = (transform.header.frame_id, transform.child_frame_id)
            seen.add(pair)
            if pair == (parent, child):
                found_stamps.append(recorded if stamps == "bag" else _stamp(transform.header))
                values.append(_pose_values(transform.transform.translation,
                                           transform.transform.rotation))
    if not values:
        raise ValueError(f"Expected transforms from {parent!r} to {child!r} in {what}, got "
                         f"only the frame pairs {sorted(seen)}")
    return _Series(np.array(found_stamps, dtype=np.int64), np.array(values), POSE_DIMS)


def _with_gripper(series: _Series, gripper: _Series, path: Path) -> _Series:
    """``series`` with the gripper's column, interpolated onto its stamps."""
    if gripper.names[0] in series.names:
        raise ValueError(f"Expected a gripper joint other than the trajectory's joints "
                         f"{list(series.names)} of {path}, got {gripper.names[0]!r}")
    origin = series.stamps[0]
    column = np.interp((series.stamps - origin).astype(float),
                       (gripper.stamps - origin).astype(float), gripper.values[:, 0])
    return _Series(series.stamps, np.column_stack([series.values, column]),
                   series.names + gripper.names)


def _object_positions(objects: _Series, starts: list[int]) -> list[np.ndarray]:
    """The object's position (px, py, pz) at each start stamp: the latest message at or before
    it, else the first."""
    if objects.names != POSE_DIMS:
        raise ValueError(f"Expected a PoseStamped or /tf context topic, got dimensions "
                         f"{list(objects.names)}")
    rows = [max(int(np.searchsorted(objects.stamps, start, side="right")) - 1, 0)
            for start in starts]
    return [objects.values[row, :3].copy() for row in rows]
