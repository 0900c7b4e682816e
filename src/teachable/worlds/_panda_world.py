"""The Panda's executor: :class:`PandaWorld` builds the pick-and-place scene in PyBullet and
executes pose+gripper trajectories with physics, judging the pick and the place by contacts and
poses (see :mod:`teachable.worlds.panda`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import (
    check_context,
    check_int,
    check_nonnegative,
    check_positive,
)
from ..pose import sign_align
from ..teaching.protocols import Execution
from ..teaching.workspace import Bounds
from ._panda_scene import PandaScene, box_orientation_error, down_quaternion, wxyz, xyzw
from ._pybullet import (
    BoundClient,
    ClientOwner,
    add_table,
    camera_image,
    import_pybullet,
    joint_limits,
    quiet_c_stdout,
)

__all__ = ["PandaWorld", "PANDA_BOUNDS", "N_ARM_JOINTS", "FINGER_JOINTS", "GRASP_LINK",
           "MAX_OPENING", "check_pose_trajectory"]

N_ARM_JOINTS = 7
FINGER_JOINTS = (9, 10)
#: ``panda_grasptarget``: the point between the finger pads, the controlled frame.
GRASP_LINK = 11
#: The widest opening of the two fingers together (m).
MAX_OPENING = 0.08

#: Where a pose+gripper path may go: the grasp frame within the Panda's reach above the table
#: (never below its top, z = 0), any unit quaternion, an opening from closed to fully open.
PANDA_BOUNDS = Bounds((-0.3, -0.85, 0.0, -1.0, -1.0, -1.0, -1.0, -0.005),
                      (0.9, 0.85, 0.9, 1.0, 1.0, 1.0, 1.0, MAX_OPENING + 0.005))


def check_pose_trajectory(trajectory, name: str = "trajectory") -> np.ndarray:
    """``trajectory`` as a finite float64 (T, 8) pose+gripper path with unit quaternions (norms
    within 1 % of 1, renormalized) and at least two samples; a ValueError naming ``name``."""
    array = np.asarray(trajectory, dtype=float) if not isinstance(trajectory, str) else None
    if array is None or array.ndim != 2 or array.shape[1] != 8 or len(array) < 2:
        shape = None if array is None else array.shape
        raise ValueError(f"Expected {name} with shape (n_samples >= 2, 8) [px, py, pz, qw, qx, "
                         f"qy, qz, opening], got shape {shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"Expected {name} with finite values, got NaN or inf at sample "
                         f"{int(np.argmin(np.all(np.isfinite(array), axis=1)))}")
    norms = np.linalg.norm(array[:, 3:7], axis=1)
    if np.any(np.abs(norms - 1.0) > 0.01):
        raise ValueError(f"Expected {name} with unit quaternions in columns 3-6, got a norm of "
                         f"{float(norms[np.argmax(np.abs(norms - 1.0))]):.4g}")
    array = array.copy()
    array[:, 3:7] /= norms[:, None]
    return array


@dataclass
class _Trace:
    """What one execution measured, waypoint by waypoint."""

    poses: np.ndarray
    openings: np.ndarray
    box_poses: np.ndarray
    grasped: np.ndarray
    lifted_steps: int = 0
    max_lift: float = 0.0
    table_contact_steps: int = 0
    links_on_table: set = field(default_factory=set)

    @classmethod
    def empty(cls, n: int) -> _Trace:
        return cls(np.empty((n, 7)), np.empty(n), np.empty((n, 7)), np.zeros(n, bool))


class PandaWorld(ClientOwner):
    """The simulated Panda: executes (T, 8) pose+gripper trajectories with physics and judges
    the pick and the place (see :mod:`teachable.worlds.panda`).

    Parameters
    ----------
    scene : PandaScene, optional
    duration : float
        Seconds one trajectory takes at full speed (any number of waypoints).
    time_step : float
        Physics step (seconds).
    settle_time : float
        Seconds the last target is held before the placement is judged.
    grip_force : float
        Force limit (N) of each finger's position control (the Panda hand's continuous force
        is 70 N; 20 N holds the box without crushing the contact).
    ik_iterations : int
        Iterations of PyBullet's IK per waypoint.

    Attributes
    ----------
    log : list of dict
        One summary per execution (source, speed, success and its parts).
    last_execution : Execution or None
    """

    def __init__(self, scene: PandaScene | None = None, *, duration: float = 5.0,
                 time_step: float = 1 / 240, settle_time: float = 0.5, grip_force: float = 20.0,
                 ik_iterations: int = 30) -> None:
        p, pybullet_data, bullet_client = import_pybullet()
        self.scene = scene or PandaScene()
        self.duration = check_positive(duration, "duration")
        self.time_step = check_positive(time_step, "time_step")
        self.settle_time = check_nonnegative(settle_time, "settle_time")
        self.grip_force = check_positive(grip_force, "grip_force")
        self.ik_iterations = check_int(ik_iterations, "ik_iterations", 1)
        self._p = p
        with quiet_c_stdout():
            self.client = BoundClient(bullet_client.BulletClient(connection_mode=p.DIRECT))
        self.client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(self.time_step)
        # contact pairs in a fixed order: the same execution gives the same physics whatever
        # ran before it
        self.client.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
        self._object_pose: np.ndarray | None = None
        self._build()
        self.log: list[dict[str, Any]] = []
        self.last_execution: Execution | None = None

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        c, p, scene = self.client, self._p, self.scene
        self.robot = c.loadURDF("franka_panda/panda.urdf", [0, 0, 0], useFixedBase=True)
        self.lower, self.upper, self.max_force = joint_limits(c, self.robot, N_ARM_JOINTS)
        self.table = add_table(c, p, scene)
        box_half = [scene.box_side / 2, scene.box_side / 2, scene.box_height / 2]
        self._box_shapes = (
            c.createCollisionShape(p.GEOM_BOX, halfExtents=box_half),
            c.createVisualShape(p.GEOM_BOX, halfExtents=box_half, rgbaColor=[0.85, 0.2, 0.15, 1]))
        self.box = None
        self._new_box()
        for link in FINGER_JOINTS:
            c.changeDynamics(self.robot, link, lateralFriction=scene.friction)
        x, y, yaw = scene.place
        self._place_mark = c.createMultiBody(0, -1, c.createVisualShape(
            p.GEOM_BOX, halfExtents=[scene.box_side / 2, scene.box_side / 2, 0.0005],
            rgbaColor=[0.1, 0.55, 0.2, 1]), [x, y, 0.0006],
            p.getQuaternionFromEuler([0.0, 0.0, yaw]))
        # IK over the nine movable joints (the arm's seven and the two fingers)
        self._ik_lower = list(self.lower) + [0.0, 0.0]
        self._ik_upper = list(self.upper) + [MAX_OPENING / 2] * 2
        self._ik_ranges = [u - lo for u, lo in zip(self._ik_upper, self._ik_lower, strict=True)]
        self._ik_rest = list(scene.rest_joints) + [MAX_OPENING / 2] * 2
        self._set_arm(scene.rest_joints, MAX_OPENING)
        home = np.concatenate([scene.home, down_quaternion(0.0)])
        for _ in range(20):
            self._set_arm(self._ik(home), MAX_OPENING)
        self.home_joints = self.joint_positions()
        self.home_joints.flags.writeable = False
        self.home_pose = self.grasp_pose()
        self.home_pose.flags.writeable = False

    # ------------------------------------------------------------------ state
    def _set_arm(self, joints, opening: float) -> None:
        for j, q in enumerate(joints):
            self.client.resetJointState(self.robot, j, float(q), 0.0)
        for j in FINGER_JOINTS:
            self.client.resetJointState(self.robot, j, opening / 2, 0.0)

    def joint_positions(self) -> np.ndarray:
        """Measured arm joint angles, shape (7,)."""
        states = self.client.getJointStates(self.robot, range(N_ARM_JOINTS))
        return np.array([s[0] for s in states])

    def finger_opening(self) -> float:
        """Measured distance between the finger pads (m)."""
        states = self.client.getJointStates(self.robot, FINGER_JOINTS)
        return float(states[0][0] + states[1][0])

    def grasp_pose(self) -> np.ndarray:
        """The grasp frame's pose [px, py, pz, qw, qx, qy, qz] by forward kinematics of the
        measured joints, shape (7,)."""
        state = self.client.getLinkState(self.robot, GRASP_LINK, computeForwardKinematics=True)
        return np.concatenate([state[4], wxyz(state[5])])

    def box_pose(self) -> np.ndarray:
        """The box's pose [x, y, z, qw, qx, qy, qz] (its centre), shape (7,)."""
        position, orientation = self.client.getBasePositionAndOrientation(self.box)
        return np.concatenate([position, wxyz(orientation)])

    @property
    def object_pose(self) -> np.ndarray | None:
        """The context ``(x, y, yaw)`` every execution starts the box at (None: not placed)."""
        return None if self._object_pose is None else self._object_pose.copy()

    def place_object(self, context) -> None:
        """Lay the box at ``context = (x, y, yaw)`` for this and every later execution.

        Raises
        ------
        ValueError
            If ``context`` is not three finite numbers inside the scene's context space.
        """
        self._check_open()
        self._object_pose = self.scene.check_object_pose(context)
        self._reset_box()

    def _new_box(self) -> None:
        """A fresh box body (no contact or solver state carried over from earlier executions,
        which PyBullet's ``restoreState`` does not clear)."""
        c, scene = self.client, self.scene
        if self.box is not None:
            c.removeBody(self.box)
        self.box = c.createMultiBody(scene.box_mass, *self._box_shapes,
                                     list(scene.box_position(scene.context_low[:2])))
        c.changeDynamics(self.box, -1, lateralFriction=scene.friction)

    def _reset_box(self) -> None:
        x, y, yaw = self._object_pose
        upright = self._p.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        self.client.resetBasePositionAndOrientation(
            self.box, list(self.scene.box_position((x, y))), upright)
        self.client.resetBaseVelocity(self.box, [0, 0, 0], [0, 0, 0])

    # ------------------------------------------------------------------ kinematics
    def _ik(self, pose: np.ndarray) -> np.ndarray:
        """Arm joint angles that put the grasp frame at ``pose`` (7,), from the current state
        (null space towards the rest pose)."""
        q = self.client.calculateInverseKinematics(
            self.robot, GRASP_LINK, [float(v) for v in pose[:3]],
            [float(v) for v in xyzw(pose[3:7])], lowerLimits=self._ik_lower,
            upperLimits=self._ik_upper, jointRanges=self._ik_ranges, restPoses=self._ik_rest,
            maxNumIterations=self.ik_iterations, residualThreshold=1e-5)
        return np.clip(np.array(q[:N_ARM_JOINTS]), self.lower, self.upper)

    @property
    def bounds(self) -> Bounds:
        """The workspace the gate keeps every path in: :data:`PANDA_BOUNDS` (8-D: position in
        metres, the quaternion, the opening)."""
        return PANDA_BOUNDS

    # ------------------------------------------------------------------ execution
    def reset(self) -> None:
        """The arm at home with the gripper open, a fresh box at :attr:`object_pose`, at
        rest."""
        self._check_open()
        self._new_box()
        self._set_arm(self.home_joints, MAX_OPENING)
        self._command(self.home_joints, MAX_OPENING)
        if self._object_pose is not None:
            self._reset_box()

    def _command(self, joints: np.ndarray, opening: float) -> None:
        c, p = self.client, self._p
        c.setJointMotorControlArray(self.robot, list(range(N_ARM_JOINTS)), p.POSITION_CONTROL,
                                    targetPositions=[float(q) for q in joints],
                                    forces=list(self.max_force))
        finger = float(np.clip(opening, 0.0, MAX_OPENING)) / 2
        c.setJointMotorControlArray(self.robot, list(FINGER_JOINTS), p.POSITION_CONTROL,
                                    targetPositions=[finger, finger],
                                    forces=[self.grip_force] * 2)

    def execute(self, trajectory, speed: float = 1.0, *, source: str = "robot") -> Execution:
        """Execute a pose+gripper trajectory from the home configuration with physics.

        Parameters
        ----------
        trajectory : array-like, shape (n_steps, 8)
            Grasp-frame poses ``[px, py, pz, qw, qx, qy, qz]`` and the commanded opening (m,
            0 closed .. 0.08 open).
        speed : float
            Fraction of full speed, in (0, 1]: the movement takes ``duration / speed`` seconds.
        source : str
            Who moved the arm: "robot" or "teacher" (a kinesthetic recording); in :attr:`log`.

        Returns
        -------
        Execution
            ``trajectory``: the measured grasp-frame poses at the waypoints with the commanded
            opening (T, 8); ``reached``: the object pose the execution started from;
            ``info``: the judgement (``success``, ``lifted``, ``released``, ``place_error``,
            ``place_angle_error``, ...; see :mod:`teachable.worlds.panda`).

        Raises
        ------
        ValueError
            For a trajectory that is not (T, 8) finite with unit quaternions, a speed outside
            (0, 1], or when no object was placed (:meth:`place_object`).
        """
        self._check_open()
        commanded = check_pose_trajectory(trajectory)
        speed = check_positive(speed, "speed")
        if speed > 1:
            raise ValueError(f"Expected speed in (0, 1], got {speed}")
        if self._object_pose is None:
            raise ValueError("Expected an object on the table: call place_object(context) "
                             "before execute")
        substeps = max(1, int(round(self.duration / speed / len(commanded) / self.time_step)))
        trace = _Trace.empty(len(commanded))
        self.reset()
        for t, waypoint in enumerate(commanded):
            self._command(self._ik(waypoint), waypoint[7])
            for _ in range(substeps):
                self.client.stepSimulation()
            self._observe(t, trace)
        self._settle(commanded[-1])
        info = self._judge(trace, commanded, speed, source, substeps)
        measured = np.column_stack([trace.poses, commanded[:, 7]])
        measured[:, 3:7] = sign_align(measured[:, 3:7])
        execution = Execution(commanded=commanded, trajectory=measured,
                              reached=self._object_pose.copy(), speed=speed, info=info)
        self.last_execution = execution
        self.log.append({key: info[key] for key in (
            "source", "speed", "success", "lifted", "released", "place_error",
            "place_angle_error", "robot_table_contact")})
        return execution

    def _contacts(self, link: int) -> bool:
        return bool(self.client.getContactPoints(self.robot, self.box, link))

    def _observe(self, t: int, trace: _Trace) -> None:
        """Record the waypoint's measured state and whether the box hangs in the gripper."""
        c = self.client
        trace.poses[t] = self.grasp_pose()
        trace.openings[t] = self.finger_opening()
        box = trace.box_poses[t] = self.box_pose()
        both = self._contacts(FINGER_JOINTS[0]) and self._contacts(FINGER_JOINTS[1])
        on_table = bool(c.getContactPoints(self.box, self.table))
        trace.grasped[t] = both
        lift = float(box[2] - self.scene.box_height / 2)
        if both and not on_table:
            trace.max_lift = max(trace.max_lift, lift)
            if lift >= self.scene.lift_height:
                trace.lifted_steps += 1
        touching = c.getContactPoints(self.robot, self.table)
        if touching:
            trace.table_contact_steps += 1
            trace.links_on_table.update(int(point[3]) for point in touching)

    def _settle(self, end: np.ndarray) -> None:
        """Hold the last waypoint (closed-loop IK) for ``settle_time``."""
        for k in range(int(round(self.settle_time / self.time_step))):
            if k % 20 == 0:
                self._command(self._ik(end), end[7])
            self.client.stepSimulation()

    def _judge(self, trace: _Trace, commanded: np.ndarray, speed: float, source: str,
               substeps: int) -> dict[str, Any]:
        """The execution's judgement and report (``Execution.info``), arrays read-only."""
        scene = self.scene
        final = self.box_pose()
        released = not (self._contacts(FINGER_JOINTS[0]) or self._contacts(FINGER_JOINTS[1]))
        resting = bool(self.client.getContactPoints(self.box, self.table))
        place_error = float(np.hypot(final[0] - scene.place[0], final[1] - scene.place[1]))
        angle_error = box_orientation_error(final[3:7], scene.place[2])
        lifted = trace.lifted_steps > 0
        placed = (released and resting and place_error <= scene.place_tolerance
                  and angle_error <= scene.place_angle_tolerance)
        info: dict[str, Any] = {
            "source": source, "speed": speed, "substeps": substeps,
            "duration": len(commanded) * substeps * self.time_step,
            "success": bool(lifted and placed), "lifted": lifted, "placed": bool(placed),
            "released": released, "resting": resting, "max_lift": trace.max_lift,
            "lifted_steps": trace.lifted_steps, "place_error": place_error,
            "place_angle_error": angle_error,
            "place_angle_error_deg": float(np.degrees(angle_error)),
            "final_box_pose": final, "box_path": trace.box_poses,
            "finger_opening": trace.openings, "grasped": trace.grasped,
            "robot_table_contact": trace.table_contact_steps > 0,
            "robot_table_contact_steps": trace.table_contact_steps,
            "robot_table_links": sorted(trace.links_on_table),
            "tracking_error": float(np.max(np.linalg.norm(trace.poses[:, :3]
                                                          - commanded[:, :3], axis=1))),
        }
        for value in info.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        return info

    # ------------------------------------------------------------------ pictures
    def joints_for(self, pose) -> np.ndarray:
        """Arm joint angles that put the grasp frame at ``pose`` (7,) [px, py, pz, qw, qx,
        qy, qz], solved from the home configuration (kinematics only; the state is restored),
        shape (7,)."""
        self._check_open()
        pose = np.asarray(pose, dtype=float).ravel()
        if pose.shape != (7,):
            raise ValueError(f"Expected pose with shape (7,) [px, py, pz, qw, qx, qy, qz], got "
                             f"shape {pose.shape}")
        pose = check_pose_trajectory(np.tile(np.append(pose, 0.0), (2, 1)), "pose")[0, :7]
        saved, opening = self.joint_positions(), self.finger_opening()
        self._set_arm(self.home_joints, MAX_OPENING)
        for _ in range(20):
            self._set_arm(self._ik(pose), MAX_OPENING)
        joints = self.joint_positions()
        self._set_arm(saved, opening)
        return joints

    def render(self, width: int = 640, height: int = 480, *, joints=None, object_pose=None,
               bars=(), discs=(), camera: dict | None = None) -> np.ndarray:
        """A camera image of the scene from PyBullet's software renderer (TinyRenderer, no
        display needed).

        Parameters
        ----------
        width, height : int
        joints : array-like, shape (7,), optional
            Arm configuration to show (default: the current one; restored afterwards).
        object_pose : array-like (x, y, yaw), optional
            Where to show the box, anywhere on the table (default: where it is; restored
            afterwards).
        bars : sequence of (position (3,), quaternion (4,) [qw, qx, qy, qz], half extents (3,),
            rgba)
            Visual-only boxes (e.g. a grasp's closing axis), removed afterwards.
        discs : sequence of (position (3,), radius, rgba)
            Visual-only flat discs 1 mm high (e.g. a position band), removed afterwards.
        camera : dict, optional
            ``target``, ``distance``, ``yaw``, ``pitch`` (degrees) of the camera.

        Returns
        -------
        image : ndarray of uint8, shape (height, width, 3)
        """
        self._check_open()
        c, p = self.client, self._p
        width, height = check_int(width, "width", 16), check_int(height, "height", 16)
        cam = {"target": (0.45, 0.0, 0.1), "distance": 1.3, "yaw": 50.0, "pitch": -35.0,
               **(camera or {})}
        saved, opening, box = self.joint_positions(), self.finger_opening(), self.box_pose()
        if joints is not None:
            self._set_arm(np.asarray(joints, dtype=float), MAX_OPENING)
        if object_pose is not None:
            x, y, yaw = check_context(object_pose, 3, "object_pose")
            c.resetBasePositionAndOrientation(self.box, list(self.scene.box_position((x, y))),
                                              p.getQuaternionFromEuler([0.0, 0.0, yaw]))
        added = []
        for position, quaternion, half, rgba in bars:
            shape = c.createVisualShape(p.GEOM_BOX, halfExtents=list(half), rgbaColor=list(rgba))
            added.append(c.createMultiBody(0, -1, shape, list(position),
                                           list(xyzw(np.asarray(quaternion, float)))))
        for position, radius, rgba in discs:
            shape = c.createVisualShape(p.GEOM_CYLINDER, radius=float(radius), length=0.001,
                                        rgbaColor=list(rgba))
            added.append(c.createMultiBody(0, -1, shape, list(position)))
        image = camera_image(c, p, cam, width, height, added)
        self._set_arm(saved, opening)
        c.resetBasePositionAndOrientation(self.box, list(box[:3]), list(xyzw(box[3:7])))
        return image
