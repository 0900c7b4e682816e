"""A simulated Franka Panda that picks a box up and places it, in PyBullet.

Install the optional extra first: ``pip install 'teachable[sim]'``. Everything runs in
``p.DIRECT`` mode (no display); each :class:`PandaWorld` owns one physics client and disconnects
it on :meth:`PandaWorld.close` (or at the end of a ``with`` block).

Units are metres, radians and seconds; quaternions are scalar-first ``[qw, qx, qy, qz]`` as the
pose skills use them (PyBullet's own are scalar-last; the world converts). The world frame: the
Panda's base at the origin on the table, x away from the robot, y to its left, z up; the table
top is the plane ``z = 0``.

The scene (:class:`PandaScene`, ``_panda_scene.py``)
    ``franka_panda/panda.urdf`` from ``pybullet_data`` (fixed base, its two-finger hand); a
    table; a square box (6 cm side, 5 cm high, 100 g, friction 1 with the finger pads, 90°
    symmetric about the vertical: its diagonal, 8.5 cm, does not fit the open hand, 8 cm); a
    place target drawn on the table. The context is the box's pose on the table ``(x, y,
    yaw)``, inside a box of poses (``x_range``, ``y_range``, ``yaw_range``, yaw within ±45° so
    the aligned grasp is one smooth function of it). The controlled frame is
    ``panda_grasptarget``, the point between the finger pads.

Execution (:meth:`PandaWorld.execute`, ``_panda_world.py``)
    Trajectories are pose+gripper paths (T, 8): ``[px, py, pz, qw, qx, qy, qz, opening]``, the
    opening in metres (0 closed, 0.08 open), as ``Skill(space="pose+gripper")`` predicts them.
    :meth:`PandaWorld.place_object` lays the box at a context; every execution starts from the
    home configuration with a fresh box body there (no contact state carried over, so an
    execution does not depend on the ones before it). Each waypoint: PyBullet's
    damped-least-squares IK on the full pose (position and orientation, null space towards a
    rest pose) from the current joint state; joint position control with the URDF's force
    limits; the fingers under position control towards half the opening each, at most
    ``grip_force`` (20 N) each, so a closed command squeezes whatever is between them. A
    trajectory lasts ``duration`` seconds at full speed (``speed`` < 1 stretches it); the last
    target is held ``settle_time``.

Success, judged by the physics only (``Execution.info``)
    ``lifted``: at some waypoint both fingers touch the box, the table does not, and its bottom
    is at least ``lift_height`` (3 cm) above the table. ``placed``: after settling no finger
    touches the box, it rests on the table, its centre within ``place_tolerance`` (2 cm)
    horizontally of the target and its orientation within ``place_angle_tolerance`` (10°,
    geodesic, up to the box's 90° symmetry: a tilted box fails) of the target's.
    ``success = lifted and placed``. Also reported: the final box pose and its path, the
    measured finger opening, whether any robot link touched the table, the tracking error.

The kinesthetic teacher (:class:`PandaTeacher`, ``_panda_teacher.py``)
    Stands in for the person who guides the compliant arm. For a box at ``(x, y, yaw)`` it
    passes nine key poses: home; above the box (``hover``) with the hand turned to the box's
    yaw modulo 90° (the representative in [-45°, 45°), nearest the hand's home yaw); down to
    the box's middle; close; lift; above the target; down until the box's bottom is 5 mm above
    the table, the hand turned to the target's yaw; open; up. Minimum jerk between key poses
    in position, yaw and tilt; the gripper command is a step, switched part way through a
    segment in which the hand holds still (``SWITCHES``). A person's variability (seeded
    ``random_state``): the grasp and place positions (3 mm horizontally, 1.5 mm vertically),
    the transit poses (9 mm), the yaw at the grasp and at the place (2°), a tilt of the hand
    off the vertical (1°), each segment's duration (10 %) and the number of samples (150-220).
    The recording is that path moved on the arm: the measured grasp-frame poses with the
    teacher's gripper commands. A correction turns the hand of an execution back by the
    grasp's yaw error and pushes it onto the box (from half way to the grasp until the lift,
    blending out over the carry) and records it the same way; the teacher accepts an execution
    that succeeded with its grasp turned within 5° of the box.
"""

from ._panda_scene import (
    PandaScene,
    box_orientation_error,
    down_quaternion,
    quaternion_yaw,
    wrap_quarter,
)
from ._panda_teacher import SEGMENTS, SWITCHES, PandaTeacher, grasp_index
from ._panda_world import (
    FINGER_JOINTS,
    GRASP_LINK,
    MAX_OPENING,
    PANDA_BOUNDS,
    PandaWorld,
    check_pose_trajectory,
)

__all__ = ["PandaScene", "PandaWorld", "PandaTeacher", "PANDA_BOUNDS", "MAX_OPENING",
           "GRASP_LINK", "FINGER_JOINTS", "SEGMENTS", "SWITCHES", "down_quaternion",
           "quaternion_yaw", "wrap_quarter", "box_orientation_error", "grasp_index",
           "check_pose_trajectory"]
