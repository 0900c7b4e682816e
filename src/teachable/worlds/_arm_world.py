"""The arm's executor: :class:`ArmWorld` builds the scene in PyBullet and executes
trajectories with physics, reporting what happened (see :mod:`teachable.worlds.arm`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import (
    check_context,
    check_contexts,
    check_int,
    check_nonnegative,
    check_positive,
    check_random_state,
    check_trajectory,
)
from ..teaching.protocols import Execution
from ..teaching.workspace import Bounds
from ._arm_scene import N_JOINTS, ArmScene, Space, path_length
from ._pybullet import (
    BoundClient,
    ClientOwner,
    add_table,
    camera_image,
    import_pybullet,
    joint_limits,
    quiet_c_stdout,
)

__all__ = ["ArmWorld", "LIMIT_TOLERANCE"]

#: Joint targets beyond a URDF limit by more than this (rad) count as limit violations (all are
#: clipped); IK solutions that sit on a limit come back up to ~1e-10 rad outside it.
LIMIT_TOLERANCE = 1e-3


@dataclass
class _Contacts:
    steps: int = 0
    max_penetration: float = 0.0
    max_force: float = 0.0
    links: set = field(default_factory=set)

    def add(self, points) -> None:
        if not points:
            return
        self.steps += 1
        for point in points:
            self.links.add(int(point[3]))
            self.max_penetration = max(self.max_penetration, -float(point[8]))
            self.max_force = max(self.max_force, float(point[9]))

    def report(self, prefix: str) -> dict[str, Any]:
        return {f"{prefix}_contact": self.steps > 0, f"{prefix}_contact_steps": self.steps,
                f"{prefix}_max_penetration": self.max_penetration,
                f"{prefix}_max_force": self.max_force,
                f"{prefix}_links": sorted(self.links)}


@dataclass
class _Trace:
    """What one execution measured, waypoint by waypoint."""

    ee_path: np.ndarray
    joint_path: np.ndarray
    targets_path: np.ndarray
    pole_distances: np.ndarray
    pole: _Contacts = field(default_factory=_Contacts)
    table: _Contacts = field(default_factory=_Contacts)
    limit_violations: int = 0
    limit_joints: set = field(default_factory=set)
    min_margin: float = np.inf
    peak_velocity: float = 0.0

    @classmethod
    def empty(cls, n: int) -> _Trace:
        return cls(np.empty((n, 3)), np.empty((n, N_JOINTS)), np.empty((n, N_JOINTS)),
                   np.empty(n))


#: Where a Cartesian end-effector path may go (metres, robot base at the origin, table top at
#: z = 0): the iiwa's reach (about 0.8 m) with room to spare, nothing 10 cm into the table.
ARM_BOUNDS = Bounds((-1.3, -1.3, -0.10), (1.3, 1.3, 1.5))


class ArmWorld(ClientOwner):
    """The simulated arm: executes Cartesian or joint trajectories with physics and reports what
    happened (see :mod:`teachable.worlds.arm`).

    Parameters
    ----------
    scene : ArmScene, optional
    space : {"cartesian", "joint"}
        What :meth:`execute` takes and what ``Execution.trajectory`` holds: EE positions (T, 3)
        or joint angles (T, 7). Both are always in ``Execution.info`` (``ee_path``,
        ``joint_path``).
    duration : float
        Seconds one trajectory takes at full speed (any number of waypoints).
    time_step : float
        Physics step (seconds).
    settle_time : float
        Seconds the final target is held before the reached position is observed.
    observation_noise : float
        Standard deviation (m) of the motion-capture noise on the reached position.
    position_gain, velocity_gain : float
        Gains of PyBullet's joint position control.
    ik_iterations : int
        Iterations of PyBullet's IK per waypoint.
    random_state : int, Generator or None
        Seeds the observation noise; the physics itself is deterministic.

    Attributes
    ----------
    log : list of dict
        One summary per execution (source, speed, contacts, limit violations, goal reached).
    last_execution : Execution or None
    """

    def __init__(self, scene: ArmScene | None = None, space: Space = "cartesian", *,
                 duration: float = 2.5, time_step: float = 1 / 240, settle_time: float = 0.25,
                 observation_noise: float = 0.0, position_gain: float = 0.3,
                 velocity_gain: float = 1.0, ik_iterations: int = 50,
                 random_state: int | np.random.Generator | None = None) -> None:
        p, pybullet_data, bullet_client = import_pybullet()
        if space not in ("cartesian", "joint"):
            raise ValueError(f"Expected space 'cartesian' or 'joint', got {space!r}")
        self.scene = scene or ArmScene()
        self.space: Space = space
        #: Whether the gate keeps Cartesian paths inside :data:`ARM_BOUNDS` (True by default;
        #: the thesis' reproduction runs without, as the thesis' robot did).
        self.workspace_limit = True
        self.duration = check_positive(duration, "duration")
        self.time_step = check_positive(time_step, "time_step")
        self.settle_time = check_nonnegative(settle_time, "settle_time")
        self.observation_noise = check_nonnegative(observation_noise, "observation_noise")
        self.position_gain = check_positive(position_gain, "position_gain")
        self.velocity_gain = check_positive(velocity_gain, "velocity_gain")
        self.ik_iterations = check_int(ik_iterations, "ik_iterations", 1)
        self.rng = check_random_state(random_state)
        self._p = p
        with quiet_c_stdout():
            self.client = BoundClient(bullet_client.BulletClient(connection_mode=p.DIRECT))
        self.client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(self.time_step)
        self._build()
        self.log: list[dict[str, Any]] = []
        self.last_execution: Execution | None = None

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        c, p, scene = self.client, self._p, self.scene
        self.robot = c.loadURDF("kuka_iiwa/model.urdf", [0, 0, 0], useFixedBase=True)
        self.lower, self.upper, self.max_force = joint_limits(c, self.robot, N_JOINTS)
        self.ee_link = N_JOINTS - 1
        self.table = add_table(c, p, scene)
        # pedestal under the robot and the floor: pictures only (no collision shape)
        c.createMultiBody(0, -1, c.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.12, 0.12, 0.375], rgbaColor=[0.35, 0.35, 0.38, 1]),
            [-0.02, 0, -0.375])
        c.createMultiBody(0, -1, c.createVisualShape(
            p.GEOM_BOX, halfExtents=[2, 2, 0.005], rgbaColor=[0.85, 0.85, 0.85, 1]),
            [0.4, 0, -0.755])
        self.pole = None
        if scene.pole is not None:
            x, y, radius, height = scene.pole
            self.pole = c.createMultiBody(
                0, c.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height),
                c.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=height,
                                    rgbaColor=[0.85, 0.15, 0.1, 1]),
                [x, y, height / 2])
        for k, goal in enumerate(scene.goals):
            color = [0.1, 0.3, 0.9, 1] if k < scene.n_highlighted else [0.1, 0.65, 0.2, 1]
            c.createMultiBody(0, -1, c.createVisualShape(
                p.GEOM_CYLINDER, radius=0.018, length=0.002, rgbaColor=color),
                [goal[0], goal[1], 0.001])
        self._down = c.getQuaternionFromEuler([0.0, np.pi, 0.0])
        self._ranges = list(self.upper - self.lower)
        self._set_joints(scene.rest_joints)
        # home configuration: IK towards the home position from the rest pose (deterministic)
        for _ in range(20):
            self._set_joints(self._ik(scene.home))
        self.home_joints = self.joint_positions()
        self.home_position = self.ee_position()
        self.home_position.flags.writeable = False
        self.home_joints.flags.writeable = False

    # ------------------------------------------------------------------ kinematics
    def _set_joints(self, joints) -> None:
        for j, q in enumerate(joints):
            self.client.resetJointState(self.robot, j, float(q), 0.0)

    def joint_positions(self) -> np.ndarray:
        """Measured joint angles, shape (7,)."""
        states = self.client.getJointStates(self.robot, range(N_JOINTS))
        return np.array([s[0] for s in states])

    def _joint_velocities(self) -> np.ndarray:
        states = self.client.getJointStates(self.robot, range(N_JOINTS))
        return np.array([s[1] for s in states])

    def ee_position(self) -> np.ndarray:
        """EE position by forward kinematics of the current joint angles, shape (3,)."""
        state = self.client.getLinkState(self.robot, self.ee_link, computeForwardKinematics=True)
        return np.array(state[4])

    def _ik(self, target, refinements: int = 2) -> np.ndarray:
        """Joint angles that put the EE at ``target`` (pointing down), from the current state.

        One null-space solve (limits, ranges, rest poses: keeps the elbow up) is accurate to a
        few mm only, so it is refined by ``refinements`` plain solves started from it (kept
        only while they stay within the limits and near the null-space solution). The physics
        state (positions and velocities) is restored afterwards.
        """
        c = self.client
        target = [float(v) for v in target]
        states = c.getJointStates(self.robot, range(N_JOINTS))
        q = np.array(c.calculateInverseKinematics(
            self.robot, self.ee_link, target, self._down,
            lowerLimits=list(self.lower), upperLimits=list(self.upper),
            jointRanges=self._ranges, restPoses=list(self.scene.rest_joints),
            maxNumIterations=self.ik_iterations, residualThreshold=1e-5)[:N_JOINTS])
        if refinements:
            start = q
            for _ in range(refinements):
                self._set_joints(q)
                refined = np.array(c.calculateInverseKinematics(
                    self.robot, self.ee_link, target, self._down,
                    maxNumIterations=self.ik_iterations, residualThreshold=1e-6)[:N_JOINTS])
                if (np.any(refined < self.lower) or np.any(refined > self.upper)
                        or np.max(np.abs(refined - start)) > 0.1):
                    break
                q = refined
            for j, (position, velocity, *_) in enumerate(states):
                c.resetJointState(self.robot, j, position, velocity)
        return q

    def forward_kinematics(self, joints) -> np.ndarray:
        """EE positions of joint configurations (kinematics only; the arm's state is restored).

        Parameters
        ----------
        joints : array-like, shape (n_samples, 7) or (7,)

        Returns
        -------
        positions : ndarray, shape (n_samples, 3) (or (3,) for one configuration)
        """
        self._check_open()
        array = np.asarray(joints, dtype=float)
        single = array.ndim == 1
        joints = check_trajectory(array.reshape(1, -1) if single else array, N_JOINTS, "joints",
                                  min_steps=1)
        saved = self.joint_positions()
        out = np.empty((len(joints), 3))
        for t, q in enumerate(joints):
            self._set_joints(q)
            out[t] = self.ee_position()
        self._set_joints(saved)
        return out[0] if single else out

    def inverse_kinematics(self, path) -> np.ndarray:
        """Joint angles that follow an EE path, solved sequentially from the home configuration
        (kinematics only, no physics; the arm's state is restored), shape (n_samples, 7)."""
        self._check_open()
        path = check_trajectory(path, 3, "path", min_steps=1)
        saved = self.joint_positions()
        self._set_joints(self.home_joints)
        out = np.empty((len(path), N_JOINTS))
        for t, target in enumerate(path):
            for _ in range(3):
                self._set_joints(self._ik(target))
            out[t] = self.joint_positions()
        self._set_joints(saved)
        return out

    # ------------------------------------------------------------------ execution
    def reset(self) -> None:
        """Put the arm back in the home configuration, at rest."""
        self._check_open()
        self._set_joints(self.home_joints)
        self.client.setJointMotorControlArray(
            self.robot, list(range(N_JOINTS)), self._p.POSITION_CONTROL,
            targetPositions=list(self.home_joints), forces=list(self.max_force))

    def _command(self, targets: np.ndarray) -> None:
        self.client.setJointMotorControlArray(
            self.robot, list(range(N_JOINTS)), self._p.POSITION_CONTROL,
            targetPositions=[float(q) for q in targets], forces=list(self.max_force),
            positionGains=[self.position_gain] * N_JOINTS,
            velocityGains=[self.velocity_gain] * N_JOINTS)

    def _step(self, pole: _Contacts, table: _Contacts) -> None:
        self.client.stepSimulation()
        if self.pole is not None:
            pole.add(self.client.getContactPoints(self.robot, self.pole))
        table.add(self.client.getContactPoints(self.robot, self.table))

    def _pole_distance(self) -> float:
        if self.pole is None:
            return float("inf")
        points = self.client.getClosestPoints(self.robot, self.pole, 0.5)
        return min((float(pt[8]) for pt in points), default=float("inf"))

    @property
    def bounds(self) -> Bounds | None:
        """The workspace the gate keeps every Cartesian path in: :data:`ARM_BOUNDS` (metres,
        the iiwa's reach above the table, whose top is z = 0). None for joint paths (their
        limits are reported by every execution) or without :attr:`workspace_limit`."""
        if not self.workspace_limit:
            return None
        return ARM_BOUNDS if self.space == "cartesian" else None

    def execute(self, trajectory, speed: float = 1.0, *, source: str = "robot") -> Execution:
        """Execute a trajectory from the home configuration with physics.

        Parameters
        ----------
        trajectory : array-like, shape (n_steps, 3) or (n_steps, 7)
            EE positions (``space="cartesian"``) or joint angles (``space="joint"``).
        speed : float
            Fraction of full speed, in (0, 1]: the movement takes ``duration / speed`` seconds.
        source : str
            Who moved the arm: "robot" (an execution) or "teacher" (a kinesthetic recording);
            stored in :attr:`log`.

        Returns
        -------
        Execution
            ``trajectory`` is the measured path in this world's space, sampled at the
            waypoints; ``reached`` the observed EE position after ``settle_time``; ``info`` holds
            the safety report (see :mod:`teachable.worlds.arm`).
        """
        self._check_open()
        n_dims = 3 if self.space == "cartesian" else N_JOINTS
        commanded = check_trajectory(trajectory, n_dims, "trajectory")
        speed = check_positive(speed, "speed")
        if speed > 1:
            raise ValueError(f"Expected speed in (0, 1], got {speed}")
        substeps = max(1, int(round(self.duration / speed / len(commanded) / self.time_step)))
        trace = _Trace.empty(len(commanded))
        self.reset()
        for t in range(len(commanded)):
            self._track(commanded[t], t, substeps, trace)
        self._settle(commanded[-1], trace)
        reached = trace.ee_path[-1].copy()
        if self.observation_noise > 0:
            reached = reached + self.rng.normal(0.0, self.observation_noise, 3)
        info = self._report(trace, commanded, speed, source, substeps)
        measured = trace.ee_path if self.space == "cartesian" else trace.joint_path
        execution = Execution(commanded=commanded, trajectory=measured.copy(),
                              reached=reached, speed=speed, info=info)
        self.last_execution = execution
        self.log.append({key: info[key] for key in (
            "source", "speed", "duration", "pole_contact", "pole_contact_steps",
            "pole_max_penetration", "pole_min_distance", "table_contact",
            "joint_limit_violations", "joint_limit_margin", "peak_joint_velocity")}
            | {"reached": reached.copy()})
        return execution

    def _track(self, waypoint: np.ndarray, t: int, substeps: int, trace: _Trace) -> None:
        """Command one waypoint (IK in Cartesian space; targets clipped to the limits) and
        step the physics ``substeps`` times, recording the measured state."""
        targets = self._ik(waypoint) if self.space == "cartesian" else waypoint
        outside = ((targets < self.lower - LIMIT_TOLERANCE)
                   | (targets > self.upper + LIMIT_TOLERANCE))
        if outside.any():
            trace.limit_violations += int(outside.sum())
            trace.limit_joints.update(int(j) for j in np.flatnonzero(outside))
        targets = np.clip(targets, self.lower, self.upper)
        trace.targets_path[t] = targets
        self._command(targets)
        for _ in range(substeps):
            self._step(trace.pole, trace.table)
        joints = trace.joint_path[t] = self.joint_positions()
        trace.ee_path[t] = self.ee_position()
        trace.min_margin = min(trace.min_margin, float(np.min(np.minimum(joints - self.lower,
                                                                         self.upper - joints))))
        trace.pole_distances[t] = self._pole_distance()
        trace.peak_velocity = max(trace.peak_velocity,
                                  float(np.max(np.abs(self._joint_velocities()))))

    def _settle(self, end: np.ndarray, trace: _Trace) -> None:
        """Hold the end point for ``settle_time``; the last sample is where the arm came to
        rest."""
        settle_steps = int(round(self.settle_time / self.time_step))
        for k in range(settle_steps):
            if self.space == "cartesian" and k % 20 == 0:
                # closed-loop IK while holding the end point: the null-space IK of one call is
                # only accurate to a few mm; re-solving from the measured state removes that
                targets = np.clip(self._ik(end), self.lower, self.upper)
                self._command(targets)
            self._step(trace.pole, trace.table)
        trace.joint_path[-1] = self.joint_positions()
        trace.ee_path[-1] = self.ee_position()

    def _report(self, trace: _Trace, commanded: np.ndarray, speed: float, source: str,
                substeps: int) -> dict[str, Any]:
        """The safety report of an execution (``Execution.info``), arrays read-only."""
        step_seconds = substeps * self.time_step
        ee_speeds = np.linalg.norm(np.diff(trace.ee_path, axis=0), axis=1) / step_seconds
        info: dict[str, Any] = {
            "space": self.space, "source": source, "speed": speed,
            "duration": len(commanded) * step_seconds, "substeps": substeps,
            "ee_path": trace.ee_path, "joint_path": trace.joint_path,
            "joint_targets": trace.targets_path,
            **trace.pole.report("pole"), **trace.table.report("table"),
            "pole_min_distance": float(trace.pole_distances.min()),
            "pole_distances": trace.pole_distances,
            "joint_limit_violations": trace.limit_violations,
            "joint_limit_joints": sorted(trace.limit_joints),
            "joint_limit_margin": trace.min_margin,
            "peak_joint_velocity": trace.peak_velocity,
            "peak_ee_speed": float(ee_speeds.max()) if len(ee_speeds) else 0.0,
            "joint_path_length": path_length(trace.joint_path),
            "ee_path_length": path_length(trace.ee_path),
        }
        if self.space == "cartesian":
            info["tracking_error"] = float(np.max(np.linalg.norm(trace.ee_path - commanded,
                                                                 axis=1)))
        info["collision"] = bool(info["pole_contact"] or info["table_contact"])
        for value in info.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        return info

    # ------------------------------------------------------------------ pictures
    def render(self, width: int = 640, height: int = 480, *, joints=None, paths=(),
               points=None, camera: dict | None = None) -> np.ndarray:
        """A camera image of the scene from PyBullet's software renderer (no display needed).

        Parameters
        ----------
        width, height : int
        joints : array-like, shape (7,), optional
            Arm configuration to show (default: the current one; restored afterwards).
        paths : sequence of (array (n, 3), rgba)
            EE paths drawn as strings of small spheres (visual only, removed afterwards).
        points : array-like, shape (k, 3), optional
            Extra markers (e.g. training contexts), drawn as small dark spheres.
        camera : dict, optional
            ``target``, ``distance``, ``yaw``, ``pitch`` (degrees) of the camera.

        Returns
        -------
        image : ndarray of uint8, shape (height, width, 3)
        """
        self._check_open()
        c, p = self.client, self._p
        width, height = check_int(width, "width", 16), check_int(height, "height", 16)
        cam = {"target": (0.45, 0.0, 0.1), "distance": 1.55, "yaw": 58.0, "pitch": -32.0,
               **(camera or {})}
        saved = self.joint_positions()
        if joints is not None:
            self._set_joints(check_context(joints, N_JOINTS, "joints"))
        added = []
        for path, rgba in paths:
            path = check_trajectory(path, 3, "path", min_steps=1)
            shape = c.createVisualShape(p.GEOM_SPHERE, radius=0.007, rgbaColor=list(rgba))
            step = max(1, len(path) // 40)
            for point in path[::step]:
                added.append(c.createMultiBody(0, -1, shape, list(point)))
        if points is not None:
            shape = c.createVisualShape(p.GEOM_SPHERE, radius=0.012,
                                        rgbaColor=[0.1, 0.1, 0.1, 1])
            for point in check_contexts(points, 3, "points"):
                added.append(c.createMultiBody(0, -1, shape, list(point)))
        image = camera_image(c, p, cam, width, height, added)
        self._set_joints(saved)
        return image
