"""Robot data in and out (extra ``robot``): demonstrations from ROS 1 / ROS 2 bags, LeRobot
datasets and robomimic HDF5 files; predictions time-parameterized under joint limits and written
as a ROS 2 ``JointTrajectory`` bag or a ``FollowJointTrajectory`` goal.

The optional packages (``rosbags``, ``pyarrow``, ``h5py``, ``mcap``, ``ruckig``) are imported
when a function first needs them, so importing this package never fails without them.
"""

from .lerobot import read_lerobot
from .robomimic import read_robomimic
from .rosbag import POSE_DIMS, read_rosbag

__all__ = ["read_rosbag", "read_lerobot", "read_robomimic", "POSE_DIMS"]
