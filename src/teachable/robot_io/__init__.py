"""Robot data in and out (extra ``robot``): demonstrations from ROS 1 / ROS 2 bags, LeRobot
datasets and robomimic HDF5 files; predictions time-parameterized under joint limits and written
as a ROS 2 ``JointTrajectory`` bag or a ``FollowJointTrajectory`` goal.

The optional packages (``rosbags``, ``pyarrow``, ``h5py``, ``mcap``, ``ruckig``) are imported
when a function first needs them, so importing this package never fails without them;
its own names are imported when first used.
"""

from .._lazy import lazy_attributes

__all__ = ["read_rosbag", "read_lerobot", "read_robomimic", "POSE_DIMS", "Limits",
           "TimedTrajectory", "time_parameterize", "Duration", "DurationModel", "ExecutionPlan",
           "plan_execution", "write_joint_trajectory_bag", "write_follow_joint_trajectory_goal"]

#: Where each name lives (imported when first used: the readers need the demonstrations'
#: record, the timing and writing names the skill and the gate).
_LAZY = {"read_rosbag": "rosbag", "POSE_DIMS": "rosbag", "read_lerobot": "lerobot",
         "read_robomimic": "robomimic", "Limits": "timing", "TimedTrajectory": "timing",
         "time_parameterize": "timing", "Duration": "duration", "DurationModel": "duration",
         "ExecutionPlan": "plan", "plan_execution": "plan",
         "write_joint_trajectory_bag": "ros2", "write_follow_joint_trajectory_goal": "ros2"}

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
