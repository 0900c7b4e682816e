"""A simulated 7-DoF KUKA iiwa on a table (thesis §4.2, Darias' right arm), in PyBullet.

Install the optional extra first: ``pip install 'teachable[sim]'``. Everything runs in
``p.DIRECT`` mode (no display); each :class:`ArmWorld` owns one physics client and disconnects it
on :meth:`ArmWorld.close` (or at the end of a ``with`` block).

Units are metres, radians and seconds. The world frame: the robot base at the origin, x pointing
away from the robot over the table, y to its left, z up; the table top is the plane ``z = 0``.

The scene (:class:`ArmScene`, ``_arm_scene.py``)
    The iiwa (``kuka_iiwa/model.urdf`` from ``pybullet_data``, fixed base) on a pedestal beside a
    table; goal marks on the table top; a pole (a static cylinder) standing on the table. The
    controlled point (the "end effector", EE) is the frame of the last link (joint 7), held
    pointing down; a goal's context is the EE position that reaches it, ``hover`` above the mark.

Execution (:meth:`ArmWorld.execute`, ``_arm_world.py``)
    The arm starts each execution from the home configuration. A Cartesian trajectory (T, 3) of
    EE positions is executed waypoint by waypoint: PyBullet's damped-least-squares inverse
    kinematics (with joint limits, ranges and rest poses, so the null space keeps the elbow up and
    the wrist near its rest) gives joint targets from the *current* joint state; joint position
    control (per-joint force limits of the URDF) tracks them while the physics steps. A joint
    trajectory (T, 7) is sent to position control directly. A trajectory lasts ``duration``
    seconds at full speed; ``speed`` < 1 stretches it (more physics steps per waypoint, so the
    controller tracks more closely). The reached EE position is *observed* by forward kinematics
    of the measured joint angles (the motion-capture stand-in, optional Gaussian noise).

Safety checks on every execution (reported in ``Execution.info``)
    contacts of any robot link with the pole and with the table (``getContactPoints`` after every
    physics step; penetration depth, normal force, links), the closest distance between arm and
    pole (``getClosestPoints``), joint targets outside the URDF limits (clipped, and counted when
    more than :data:`LIMIT_TOLERANCE` outside), the
    smallest margin of the measured joints to their limits, the speed used, peak joint and EE
    speeds. Which executions run slowly is decided by the teaching loops (uncertain or
    to-be-refined ones, thesis §4.2.1); the world records the speed it was given.

The kinesthetic teacher (:class:`KinestheticTeacher`, ``_kinesthetic.py``)
    Stands in for the human who guides the compliant arm. Its intended EE path from the home
    position h to a goal g, for phase u in [0, 1] (s = 10u^3 - 15u^4 + 6u^5, minimum jerk):

        xy(u) = h_xy + s (g_xy - h_xy) + b(g) sin(pi s) n       (n: the path's left normal)
        z(u)  = g_z + (h_z - g_z) (1 - s^2) + lift sin(pi s)    (the hand stays high, descends late)

    with a bow ``b(g)`` that depends nonlinearly on the goal. Where the path would pass closer
    than ``clearance`` to the pole's axis, a smooth bump in phase pushes it round the pole on the
    robot's side (so the forearm stays clear too). A demonstration is that intended path, with
    human imperfection (``_imperfection.py``, shared with the drawing teacher: smooth random
    perturbations that vanish at both ends, a random time warp, a random number of samples),
    *moved on the simulated arm*: what is returned is what the arm recorded (FK of the measured
    joints, or the joints themselves in joint space). A refinement pushes the executed path
    ``correction_gain`` of the way towards the teacher's own path (plus imperfection) and
    records the pushed movement the same way; the teacher accepts an execution that is close to
    its path, ends at the goal and neither touched the pole nor came closer than ``clearance``
    to its axis.
"""

from ._arm_scene import N_JOINTS, ArmScene, Space, path_length
from ._arm_world import LIMIT_TOLERANCE, ArmWorld
from ._kinesthetic import KinestheticTeacher
from ._pybullet import INSTALL_HINT, import_pybullet

__all__ = ["import_pybullet", "ArmScene", "ArmWorld", "KinestheticTeacher", "N_JOINTS",
           "path_length", "Space", "LIMIT_TOLERANCE", "INSTALL_HINT"]
