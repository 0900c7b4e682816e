"""Robot data in and out (extra ``robot``): demonstrations from ROS 1 / ROS 2 bags, LeRobot
datasets and robomimic HDF5 files; predictions time-parameterized under joint limits and written
as a ROS 2 ``JointTrajectory`` bag or a ``FollowJointTrajectory`` goal.

The optional packages (``rosbags``, ``pyarrow``, ``h5py``, ``mcap``, ``ruckig``) are imported
when a function first needs them, so importing this package never fails without them.
"""

from .lerobot import read_lerobot
from .robomimic import read_robomimic
from .rosbag import POSE_DIMS, read_rosbag

__all__ = ["read_rosbag", "read_lerobot", "read_robomimic", "POSE_DIMS", "Limits",
           "TimedTrajectory", "time_parameterize", "Duration", "DurationModel", "ExecutionPlan",
           "plan_execution", "write_joint_trajectory_bag", "write_follow_joint_trajectory_goal"]

#: Where the timing and writing names live (imported when first used: they need the skill
#: and the gate, which reading does not).
_LAZY = {"Limits": "timing", "TimedTrajectory": "timing", "time_parameterize": "timing",
         "Duration": "duration", "DurationModel": "duration", "ExecutionPlan": "plan",
         "plan_execution": "plan", "write_joint_trajectory_bag": "ros2",
         "write_follow_joint_trajectory_goal": "ros2"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
