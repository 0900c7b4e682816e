"""The pick-and-place scene of the Franka Panda: its geometry, the object's poses and the
orientation algebra of a top-down grasp (metres, radians).

The Panda stands at the origin on the table, whose top is the plane ``z = 0`` (x away from the
robot, y to its left, z up). A square box (side :attr:`PandaScene.box_side`, 90° symmetric
about its vertical axis) lies on the table; its pose ``(x, y, yaw)`` is the context. The place
target is a fixed pose ``(x, y, yaw)`` on the table. The controlled frame is the Panda's
``panda_grasptarget`` link (between the finger pads); a top-down hand of yaw ``psi`` has the
orientation ``Rz(psi) Rx(pi)``: its fingers close along the world's ``(-sin psi, cos psi)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .._validation import check_context, check_int, check_random_state

__all__ = ["PandaScene", "down_quaternion", "wrap_quarter", "box_orientation_error",
           "quaternion_yaw", "xyzw", "wxyz"]

_QUARTER = np.pi / 2


def xyzw(quaternion) -> np.ndarray:
    """A scalar-first quaternion [qw, qx, qy, qz] in PyBullet's (and scipy's) [qx, qy, qz, qw]."""
    q = np.asarray(quaternion, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def wxyz(quaternion) -> np.ndarray:
    """A scalar-last quaternion [qx, qy, qz, qw] as scalar-first [qw, qx, qy, qz]."""
    q = np.asarray(quaternion, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def down_quaternion(yaw) -> np.ndarray:
    """The orientation [qw, qx, qy, qz] of a top-down hand turned by ``yaw`` about the vertical:
    ``Rz(yaw) Rx(pi)``; shape (4,) for a scalar, (n, 4) for an array."""
    yaw = np.asarray(yaw, dtype=float)
    rotation = Rotation.from_euler("z", yaw.reshape(-1, 1)) * Rotation.from_euler("x", np.pi)
    q = wxyz(rotation.as_quat())
    return q[0] if yaw.ndim == 0 else q


def quaternion_yaw(quaternion) -> np.ndarray:
    """The yaw of a top-down hand (the heading of its x axis about the vertical), radians;
    shapes (..., 4) -> (...)."""
    matrices = Rotation.from_quat(np.reshape(xyzw(quaternion), (-1, 4))).as_matrix()
    yaw = np.arctan2(matrices[:, 1, 0], matrices[:, 0, 0])
    return yaw.reshape(np.shape(quaternion)[:-1])


def wrap_quarter(angle) -> np.ndarray:
    """``angle`` modulo the box's symmetry (90°), into [-45°, 45°) (radians)."""
    angle = np.asarray(angle, dtype=float)
    return (angle + np.pi / 4) % _QUARTER - np.pi / 4


def box_orientation_error(quaternion, target_yaw: float) -> float:
    """The geodesic angle (radians) from a box's orientation [qw, qx, qy, qz] to the upright
    target of yaw ``target_yaw``, up to the box's 90° symmetry about its vertical axis (the
    smallest over the four equivalent targets; tilt counts in full)."""
    actual = Rotation.from_quat(xyzw(quaternion))
    errors = [(Rotation.from_euler("z", target_yaw + k * _QUARTER).inv() * actual).magnitude()
              for k in range(4)]
    return float(min(errors))


@dataclass(frozen=True)
class PandaScene:
    """Geometry of the pick-and-place scene (metres, radians).

    Attributes
    ----------
    home : tuple of float
        Grasp-frame position the arm starts every movement from (a top-down hand of yaw 0).
    rest_joints : tuple of 7 floats
        The arm's home configuration's seed and the rest pose of the IK null space.
    box_side, box_height, box_mass : float
        The square box (its side fits the open gripper, 8 cm; its diagonal does not).
    friction : float
        Lateral friction of the box and the finger pads (rubber on cardboard: about 1).
    x_range, y_range, yaw_range : (float, float)
        Where the box may lie: the context ``(x, y, yaw)`` space. The yaw stays inside
        (-45°, 45°), so the aligned grasp is one smooth function of the context.
    place : tuple (x, y, yaw)
        The place target on the table.
    place_tolerance, place_angle_tolerance : float
        A placement succeeds within this distance (m, horizontal) and angle (rad, geodesic up
        to the box's symmetry) of the target.
    lift_height : float
        The box counts as lifted when its bottom is this far above the table while both
        fingers touch it and the table does not.
    table_center, table_half_extents : tuple of float
        The table box; its top is at z = 0.
    """

    home: tuple[float, float, float] = (0.40, 0.0, 0.35)
    rest_joints: tuple[float, ...] = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785)
    box_side: float = 0.06
    box_height: float = 0.05
    box_mass: float = 0.1
    friction: float = 1.0
    x_range: tuple[float, float] = (0.45, 0.60)
    y_range: tuple[float, float] = (-0.05, 0.15)
    yaw_range: tuple[float, float] = (-0.6, 0.6)
    place: tuple[float, float, float] = (0.45, -0.25, 0.0)
    place_tolerance: float = 0.02
    place_angle_tolerance: float = float(np.radians(10.0))
    lift_height: float = 0.03
    table_center: tuple[float, float, float] = (0.45, 0.0, -0.025)
    table_half_extents: tuple[float, float, float] = (0.5, 0.6, 0.025)

    @property
    def context_low(self) -> np.ndarray:
        """The context space's lower corner ``(x, y, yaw)``, shape (3,)."""
        return np.array([self.x_range[0], self.y_range[0], self.yaw_range[0]])

    @property
    def context_high(self) -> np.ndarray:
        """The context space's upper corner ``(x, y, yaw)``, shape (3,)."""
        return np.array([self.x_range[1], self.y_range[1], self.yaw_range[1]])

    def check_object_pose(self, context, name: str = "context") -> np.ndarray:
        """``context`` as a finite ``(x, y, yaw)`` inside the context space, shape (3,); a
        ValueError naming ``name`` otherwise."""
        pose = check_context(context, 3, name)
        low, high = self.context_low, self.context_high
        if np.any(pose < low - 1e-9) or np.any(pose > high + 1e-9):
            raise ValueError(f"Expected {name} (x, y, yaw) inside {low.tolist()} .. "
                             f"{high.tolist()}, got {pose.tolist()}")
        return pose

    def grid(self, n_per_side: int) -> np.ndarray:
        """An ``n x n x n`` grid of object poses over the context space, shape (n^3, 3)."""
        n = check_int(n_per_side, "n_per_side", 2)
        axes = [np.linspace(a, b, n) for a, b in zip(self.context_low, self.context_high,
                                                     strict=True)]
        return np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T

    def random_poses(self, n: int, random_state=None) -> np.ndarray:
        """``n`` object poses uniformly over the context space, shape (n, 3)."""
        rng = check_random_state(random_state)
        return rng.uniform(self.context_low, self.context_high, size=(check_int(n, "n", 1), 3))

    def box_position(self, xy) -> np.ndarray:
        """The box's centre when it lies at ``(x, y)`` on the table, shape (3,)."""
        return np.array([float(xy[0]), float(xy[1]), self.box_height / 2])
