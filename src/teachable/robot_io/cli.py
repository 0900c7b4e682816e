"""The robot sources of ``teachable import`` and the timed formats of ``teachable export``: the
arguments they add and what they do, called from :mod:`teachable.store_import_cli` and
:mod:`teachable.store_cli`.

    teachable import run1/ run2.mcap --store S --topic /joint_states --joints j1,j2 \\
        --context-value 0.4 0.1 --context-value 0.5 0.2
    teachable import lerobot_dataset/ --store S --columns observation.state
    teachable import lift.hdf5 --store S --keys robot0_eef_pos --context end
    teachable export --store S --context 0.4 0.1 --format ros2-bag --out plan.mcap \
        --joint-names j1,j2 --max-velocity 1 --max-acceleration 2 --current 0,0 --unc-max 0.05

A FILE is a ROS bag (a rosbag2 directory, ``.mcap``, ``.db3`` or ROS 1 ``.bag``: one
demonstration per bag), a LeRobot dataset folder (``meta/info.json``: one per episode) or a
robomimic ``.hdf5`` / ``.h5`` file (one per ``demo_N``); anything else is left to the CSV / NPZ
readers.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:       # the readers (and through them the skill) are imported when used
    from ..io import RawDemonstration

__all__ = ["add_import_arguments", "load_source", "with_context_values", "source_kind",
           "add_export_arguments", "run_export", "EXPORT_FORMATS"]

_BAG_SUFFIXES = (".mcap", ".db3", ".bag")
_HDF5_SUFFIXES = (".hdf5", ".h5")


def _names(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def _segments(text: str) -> list[tuple[float, float]]:
    try:
        return [tuple(float(v) for v in part.split(":", 1)) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END,START:END,... in seconds, got "
                                         f"{text!r}") from None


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
    group.add_argument("--segments", type=_segments, metavar="START:END,...",
                       help="ROS bags: several demonstrations per bag, cut at these seconds "
                            "from its first sample (default: one per bag)")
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
        from .rosbag import read_rosbag

        if not args.topic:
            raise ValueError(f"Expected --topic for the ROS bag {source} (e.g. --topic "
                             f"/joint_states)")
        return read_rosbag(source, args.topic, args.joints, frames=args.frames,
                           gripper=args.gripper, gripper_topic=args.gripper_topic,
                           context_topic=args.context_topic, segments=args.segments,
                           stamps=args.stamps)
    if kind == "lerobot":
        from .lerobot import read_lerobot

        return read_lerobot(source, args.columns, context_columns=args.context_columns)
    if kind == "robomimic":
        from .robomimic import read_robomimic

        return read_robomimic(source, args.keys, context_keys=args.context_keys,
                              rate=args.rate)
    return None


def with_context_values(demonstrations: list[tuple[str, RawDemonstration]], args
                        ) -> list[tuple[str, RawDemonstration]]:
    """``(source, demonstration)`` pairs with the ``--context-value`` contexts (one per
    demonstration, in order), or as they are when none was given."""
    given = getattr(args, "context_value", None)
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


# ---------------------------------------------------------------------------- export
#: ``teachable export --format`` values this module writes (csv and json stay the store's).
EXPORT_FORMATS = ("ros2-bag", "ros2-goal")


def _numbers(text: str) -> list[float]:
    try:
        return [float(value) for value in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got "
                                         f"{text!r}") from None


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--format`` and the timed trajectories' options to ``teachable export``."""
    parser.add_argument("--format", choices=("csv", "json") + EXPORT_FORMATS, default=None,
                        help="csv, json (default: by --out's suffix), ros2-bag (a "
                             "trajectory_msgs/JointTrajectory in a rosbag2 MCAP file) or "
                             "ros2-goal (a control_msgs/FollowJointTrajectory goal as YAML)")
    group = parser.add_argument_group("timed trajectories (--format ros2-bag | ros2-goal; "
                                      "docs/robots.md)")
    group.add_argument("--joint-names", type=_names,
                       help="the joints, comma-separated, in the skill's dimension order "
                            "(default: the store's dimension names)")
    group.add_argument("--max-velocity", type=_numbers, metavar="V",
                       help="rad/s (or m/s): one number, or one per joint")
    group.add_argument("--max-acceleration", type=_numbers, metavar="A",
                       help="rad/s^2: one number, or one per joint")
    group.add_argument("--max-jerk", type=_numbers, metavar="J",
                       help="rad/s^3: one number, or one per joint (default: none)")
    group.add_argument("--current", type=_numbers, metavar="Q1,...",
                       help="the robot's joint positions now, at rest (default: the path's "
                            "start)")
    group.add_argument("--unc-max", type=float, default=None,
                       help="the gate's threshold: below it the movement runs at full speed "
                            "(the learned duration); without it, or above it, slowly")
    group.add_argument("--slow-speed", type=float, default=None,
                       help="speed of an uncertain movement, a fraction of full (default the "
                            "gate's, 0.25)")
    group.add_argument("--period", type=float, default=0.01,
                       help="seconds between trajectory points (default 0.01)")
    group.add_argument("--trajectory-topic", default=None,
                       help="ros2-bag: the topic (default /joint_trajectory, or "
                            "/pose_trajectory for a Cartesian skill)")
    group.add_argument("--frame-id", default="base_link",
                       help="ros2-bag of a Cartesian skill (dimensions px, py, pz[, qw, qx, "
                            "qy, qz]): the poses' frame (default base_link)")


#: Options that only timed formats use (set to something other than their default).
_TIMED_OPTIONS = ("joint_names", "max_velocity", "max_acceleration", "max_jerk", "current",
                  "unc_max", "slow_speed")


def run_export(args) -> int | None:
    """``teachable export --format ros2-bag | ros2-goal``: plan and write; None for the store's
    own csv / json (after checking that ``--format`` agrees with ``--out``)."""
    out = Path(args.out)
    if args.format in (None, "csv", "json"):
        _check_untimed(args, out)
        return None
    for name in ("max_velocity", "max_acceleration"):
        if getattr(args, name) is None:
            raise ValueError(f"Expected --{name.replace('_', '-')} for --format {args.format}")
    plan, names, cartesian = _plan(args)
    from .ros2 import (
        POSE_TOPIC,
        TRAJECTORY_TOPIC,
        write_follow_joint_trajectory_goal,
        write_joint_trajectory_bag,
        write_pose_trajectory_bag,
    )

    if args.format == "ros2-goal":
        write_follow_joint_trajectory_goal(plan, out, names)
    elif cartesian:
        write_pose_trajectory_bag(plan, out, names, topic=args.trajectory_topic or POSE_TOPIC,
                                  frame_id=args.frame_id)
    else:
        write_joint_trajectory_bag(plan, out, names,
                                   topic=args.trajectory_topic or TRAJECTORY_TOPIC)
    print(f"wrote {out}: {plan.trajectory.times.size} points over "
          f"{plan.trajectory.duration:.4g} s; {plan.reason}")
    return 0


def _check_untimed(args, out: Path) -> None:
    if args.format is not None and out.suffix.lower() != f".{args.format}":
        raise ValueError(f"Expected --out ending in .{args.format} for --format "
                         f"{args.format}, got {out}")
    timed = [f"--{name.replace('_', '-')}" for name in _TIMED_OPTIONS
             if getattr(args, name, None) is not None]
    if timed:
        raise ValueError(f"Expected {', '.join(timed)} only with --format ros2-bag or "
                         f"ros2-goal (csv and json are untimed), got them with "
                         f"{out.suffix.lower()[1:] or 'no format'}")


def _plan(args):
    """The store's prediction for ``--context``, planned: (plan, names, whether Cartesian)."""
    from ..store import SkillStore
    from .duration import DurationModel
    from .plan import SLOW_SPEED, plan_execution
    from .rosbag import POSE_DIMS
    from .timing import Limits

    with SkillStore.open(args.store) as store:
        skill = store.skill
        names = args.joint_names or skill.dim_names
        if names is None:
            raise ValueError(f"Expected --joint-names ({store.n_dims} names): {args.store} "
                             f"has no dimension names")
        if store.n_dims is not None and len(names) != store.n_dims:
            raise ValueError(f"Expected {store.n_dims} distinct joint names (one per dimension "
                             f"of {args.store}), got {list(names)}")
        cartesian = args.joint_names is None and tuple(names[:3]) == POSE_DIMS[:3]
        if cartesian and args.format == "ros2-goal":
            raise ValueError(f"Expected a joint-space skill for --format ros2-goal (a "
                             f"FollowJointTrajectory goal), got the Cartesian dimensions "
                             f"{list(names)}: write --format ros2-bag (PoseStamped), or name "
                             f"the dimensions' joints with --joint-names")
        limits = Limits.of(len(names), args.max_velocity, args.max_acceleration,
                           args.max_jerk)
        plan = plan_execution(skill, args.context, limits, unc_max=args.unc_max,
                              slow_speed=args.slow_speed or SLOW_SPEED,
                              duration_model=DurationModel.from_items(store.items()),
                              duration=args.duration, current=args.current,
                              period=args.period)
    return plan, list(names), cartesian
