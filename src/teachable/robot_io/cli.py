"""The robot sources of ``teachable import``: the arguments it adds and the demonstrations they
give, called from :mod:`teachable.store_cli`.

    teachable import run1/ run2.mcap --store S --topic /joint_states --joints j1,j2 \\
        --context-value 0.4 0.1 --context-value 0.5 0.2
    teachable import lerobot_dataset/ --store S --columns observation.state
    teachable import lift.hdf5 --store S --keys robot0_eef_pos --context end

A FILE is a ROS bag (a rosbag2 directory, ``.mcap``, ``.db3`` or ROS 1 ``.bag``: one
demonstration per bag), a LeRobot dataset folder (``meta/info.json``: one per episode) or a
robomimic ``.hdf5`` / ``.h5`` file (one per ``demo_N``); anything else is left to the CSV / NPZ
readers.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..io import RawDemonstration
from .lerobot import read_lerobot
from .robomimic import read_robomimic
from .rosbag import read_rosbag

__all__ = ["add_import_arguments", "load_source", "with_context_values", "source_kind"]

_BAG_SUFFIXES = (".mcap", ".db3", ".bag")
_HDF5_SUFFIXES = (".hdf5", ".h5")


def _names(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def add_import_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the robot sources' options to ``teachable import``."""
    group = parser.add_argument_group(
        "robot data (ROS bags, LeRobot datasets, robomimic files; docs/robots.md)")
    group.add_argument("--topic", help="ROS bags: the trajectory's topic (sensor_msgs/"
                                       "JointState, geometry_msgs/PoseStamped or /tf)")
    group.add_argument("--joints", type=_names, help="JointState: the joints to keep, "
                                                     "comma-separated (default: all)")
    group.add_argument("--frames", type=_names, metavar="PARENT,CHILD",
                       help="/tf: the frame pair, e.g. base_link,tool0")
    group.add_argument("--gripper", help="a gripper joint added as one more dimension")
    group.add_argument("--gripper-topic", help="where the gripper joint is published (default "
                                               "--topic; JointState or std_msgs/Float64)")
    group.add_argument("--context-topic", help="a PoseStamped topic: the object's position at "
                                               "each demonstration's start is its context")
    group.add_argument("--stamps", choices=("header", "bag"), default="header",
                       help="time stamps: the messages' header stamps (default) or when the "
                            "bag recorded them")
    group.add_argument("--columns", type=_names, default=["observation.state"],
                       help="LeRobot: the features that make the trajectory (default "
                            "observation.state)")
    group.add_argument("--context-columns", type=_names,
                       help="LeRobot: features whose first frame is the context")
    group.add_argument("--keys", type=_names, default=["robot0_eef_pos"],
                       help="robomimic: the arrays that make the trajectory (default "
                            "robot0_eef_pos)")
    group.add_argument("--context-keys", type=_names,
                       help="robomimic: arrays whose first sample is the context")
    group.add_argument("--rate", type=float, help="robomimic: samples per second (default: "
                                                  "the file's control_freq)")
    group.add_argument("--context-value", type=float, nargs="+", action="append",
                       metavar="C", help="the context as numbers, once per demonstration in "
                                         "the order read (repeat the option)")


def source_kind(source: str) -> str | None:
    """``"rosbag"``, ``"lerobot"``, ``"robomimic"`` or None (not a robot source)."""
    path = Path(source)
    if path.suffix.lower() in _BAG_SUFFIXES or (path / "metadata.yaml").is_file():
        return "rosbag"
    if (path / "meta" / "info.json").is_file():
        return "lerobot"
    if path.suffix.lower() in _HDF5_SUFFIXES:
        return "robomimic"
    return None


def load_source(source: str, args) -> list[RawDemonstration] | None:
    """The demonstrations of a robot source as the import's arguments ask, or None when
    ``source`` is not one (a CSV, NPZ or ``real:`` source)."""
    kind = source_kind(source)
    if kind == "rosbag":
        if not args.topic:
            raise ValueError(f"Expected --topic for the ROS bag {source} (e.g. --topic "
                             f"/joint_states)")
        return read_rosbag(source, args.topic, args.joints, frames=args.frames,
                           gripper=args.gripper, gripper_topic=args.gripper_topic,
                           context_topic=args.context_topic, stamps=args.stamps)
    if kind == "lerobot":
        return read_lerobot(source, args.columns, context_columns=args.context_columns)
    if kind == "robomimic":
        return read_robomimic(source, args.keys, context_keys=args.context_keys,
                              rate=args.rate)
    return None


def with_context_values(demonstrations: list[tuple[str, RawDemonstration]], args
                        ) -> list[tuple[str, RawDemonstration]]:
    """``(source, demonstration)`` pairs with the ``--context-value`` contexts (one per
    demonstration, in order), or as they are when none was given."""
    given = args.context_value
    if not given:
        return demonstrations
    if args.context not in ("auto", "file"):
        raise ValueError(f"Expected either --context-value or --context {args.context}, got "
                         f"both")
    if len(given) != len(demonstrations):
        raise ValueError(f"Expected one --context-value per demonstration ({len(demonstrations)}"
                         f" read from {len({s for s, _ in demonstrations})} file(s)), got "
                         f"{len(given)}")
    return [(source, replace(demo, context=np.array(values)))
            for (source, demo), values in zip(demonstrations, given, strict=True)]
