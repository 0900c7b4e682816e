"""A simulated 7-DoF KUKA iiwa on a table (thesis §4.2, Darias' right arm), in PyBullet.

Install the optional extra first: ``pip install 'teachable[sim]'``. Everything runs in
``p.DIRECT`` mode (no display); each :class:`ArmWorld` owns one physics client and disconnects it
on :meth:`ArmWorld.close` (or at the end of a ``with`` block).

Units are metres, radians and seconds. The world frame: the robot base at the origin, x pointing
away from the robot over the table, y to its left, z up; the table top is the plane ``z = 0``.

The scene (:class:`ArmScene`)
    The iiwa (``kuka_iiwa/model.urdf`` from ``pybullet_data``, fixed base) on a pedestal beside a
    table; goal marks on the table top; a pole (a static cylinder) standing on the table. The
    controlled point (the "end effector", EE) is the frame of the last link (joint 7), held
    pointing down; a goal's context is the EE position that reaches it, ``hover`` above the mark.

Execution (:meth:`ArmWorld.execute`)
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

The kinesthetic teacher (:class:`KinestheticTeacher`)
    Stands in for the human who guides the compliant arm. Its intended EE path from the home
    position h to a goal g, for phase u in [0, 1] (s = 10u^3 - 15u^4 + 6u^5, minimum jerk):

        xy(u) = h_xy + s (g_xy - h_xy) + b(g) sin(pi s) n       (n: the path's left normal)
        z(u)  = g_z + (h_z - g_z) (1 - s^2) + lift sin(pi s)    (the hand stays high, descends late)

    with a bow ``b(g)`` that depends nonlinearly on the goal. Where the path would pass closer
    than ``clearance`` to the pole's axis, a smooth bump in phase pushes it round the pole on the
    robot's side (so the forearm stays clear too). A demonstration is that intended path, with
    human imperfection (smooth random perturbations that vanish at both ends, a random time warp,
    a random number of samples), *moved on the simulated arm*: what is returned is what the arm
    recorded (FK of the measured joints, or the joints themselves in joint space). A refinement
    pushes the executed path ``correction_gain`` of the way towards the teacher's own path (plus
    imperfection) and records the pushed movement the same way; the teacher accepts an execution
    that is close to its path, ends at the goal and neither touched the pole nor came closer than
    ``clearance`` to its axis.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Literal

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
from .drawing import minimum_jerk

__all__ = ["import_pybullet", "ArmScene", "ArmWorld", "KinestheticTeacher", "N_JOINTS",
           "path_length", "Space"]

N_JOINTS = 7
#: Joint targets beyond a URDF limit by more than this (rad) count as limit violations (all are
#: clipped); IK solutions that sit on a limit come back up to ~1e-10 rad outside it.
LIMIT_TOLERANCE = 1e-3
Space = Literal["cartesian", "joint"]
INSTALL_HINT = "pip install 'teachable[sim]'"


@contextlib.contextmanager
def _quiet_c_stdout():
    """Silence what C code writes to the process' stdout (PyBullet prints ``argv[0]=`` on every
    connect and its build time on import, which would break progress bars and CLI output)."""
    fd = 1                                  # C writes to file descriptor 1, whatever sys.stdout is
    try:
        saved = os.dup(fd)
    except OSError:                         # no descriptor 1 at all: nothing to silence
        yield
        return
    with contextlib.suppress(AttributeError, OSError, ValueError):
        sys.stdout.flush()
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        with contextlib.suppress(AttributeError, OSError, ValueError):
            sys.stdout.flush()
        _flush_c_stdio()      # C's stdio buffers a pipe: flush it while it still goes nowhere
        os.dup2(saved, fd)
        os.close(saved)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):   # no C library to flush (non-POSIX): nothing to do
        pass


def import_pybullet():
    """Import PyBullet lazily.

    Returns
    -------
    (pybullet, pybullet_data, bullet_client)

    Raises
    ------
    ImportError
        Naming the optional extra, when PyBullet is not installed.
    """
    try:
        with _quiet_c_stdout():          # PyBullet prints its build time on import
            import pybullet
            import pybullet_data
            from pybullet_utils import bullet_client
    except ImportError as error:
        raise ImportError("The simulated arm (teachable.worlds.arm) needs PyBullet, an optional "
                          f"extra: {INSTALL_HINT}") from error
    return pybullet, pybullet_data, bullet_client


def path_length(path) -> float:
    """Sum of the Euclidean lengths of the steps of ``path`` (n_samples, n_dims)."""
    path = np.asarray(path, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


@dataclass(frozen=True)
class ArmScene:
    """Geometry of the table scene (metres).

    Attributes
    ----------
    home : tuple of float
        EE position the arm starts every movement from.
    hover : float
        Height of the EE above the table at a goal (the hand's palm is a few cm lower).
    goals : tuple of (x, y)
        Goal marks on the table (thesis §4.2.1: six; the experiments execute goals 1-3 and
        demonstrate 4-6). Their contexts are ``(x, y, hover)``.
    pole : tuple (x, y, radius, height) or None
        The pole standing on the table.
    grid_low, grid_high : tuple of (x, y)
        Corners of the self-exploration grid (thesis §4.2.2).
    table_center, table_half_extents : tuple of float
        The table box; its top is at z = 0.
    rest_joints : tuple of 7 floats
        Rest pose of the IK null space (elbow up, wrist pointing down).
    n_highlighted : int
        The first goals, drawn blue in pictures (the executed contexts); the others green.
    """

    home: tuple[float, float, float] = (0.45, -0.30, 0.30)
    hover: float = 0.10
    goals: tuple[tuple[float, float], ...] = ((0.66, -0.17), (0.40, -0.04), (0.67, 0.34),
                                              (0.49, 0.31), (0.50, -0.14), (0.40, 0.11))
    pole: tuple[float, float, float, float] | None = (0.57, 0.12, 0.025, 0.25)
    grid_low: tuple[float, float] = (0.40, -0.30)
    grid_high: tuple[float, float] = (0.70, 0.30)
    table_center: tuple[float, float, float] = (0.62, 0.0, -0.025)
    table_half_extents: tuple[float, float, float] = (0.38, 0.55, 0.025)
    rest_joints: tuple[float, ...] = (0.0, 0.6, 0.0, -1.5, 0.0, 1.05, 0.0)
    n_highlighted: int = 3

    def context(self, xy) -> np.ndarray:
        """The context (EE target position) of a goal mark ``(x, y)``, shape (3,)."""
        xy = np.asarray(xy, dtype=float)
        return np.array([xy[0], xy[1], self.hover])

    def goal_contexts(self) -> np.ndarray:
        """Contexts of :attr:`goals`, shape (n_goals, 3)."""
        return np.array([self.context(g) for g in self.goals])

    def grid(self, n_per_side: int) -> np.ndarray:
        """An ``n x n`` grid of contexts over the grid region, shape (n^2, 3), row-major in y
        then x."""
        n_per_side = check_int(n_per_side, "n_per_side", 2)
        xs = np.linspace(self.grid_low[0], self.grid_high[0], n_per_side)
        ys = np.linspace(self.grid_low[1], self.grid_high[1], n_per_side)
        gx, gy = np.meshgrid(xs, ys)
        return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, self.hover)])

    def random_contexts(self, n: int, random_state=None) -> np.ndarray:
        """``n`` contexts uniformly over the grid region, shape (n, 3)."""
        rng = check_random_state(random_state)
        xy = rng.uniform(self.grid_low, self.grid_high, size=(check_int(n, "n", 1), 2))
        return np.column_stack([xy, np.full(len(xy), self.hover)])

    def pole_distance(self, points) -> np.ndarray:
        """Horizontal distance of EE points (n, 3) to the pole's axis (inf without a pole;
        points above the pole's top count as far)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if self.pole is None:
            return np.full(len(points), np.inf)
        x, y, _, height = self.pole
        distance = np.hypot(points[:, 0] - x, points[:, 1] - y)
        return np.where(points[:, 2] <= height, distance, np.inf)


class _BoundClient:
    """A ``BulletClient`` whose functions are bound to the client once, not at every call.

    ``BulletClient.__getattr__`` builds a new ``functools.partial`` (after an
    ``inspect.isbuiltin`` check) at every attribute access: with some 10^6 calls per arm
    experiment seed (a physics step and two contact queries per 1/240 s) that was 1.1 of 14.6 s
    of one seed of ``arm-refinement``. The bound functions are the same, so are the results.
    """

    def __init__(self, client) -> None:
        self._client = client            # kept alive: its __del__ disconnects

    def __getattr__(self, name: str):
        value = getattr(self._client, name)
        setattr(self, name, value)       # later lookups find it in the instance dict
        return value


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


class ArmWorld:
    """The simulated arm: executes Cartesian or joint trajectories with physics and reports what
    happened (see the module docstring).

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
        self.duration = check_positive(duration, "duration")
        self.time_step = check_positive(time_step, "time_step")
        self.settle_time = check_nonnegative(settle_time, "settle_time")
        self.observation_noise = check_nonnegative(observation_noise, "observation_noise")
        self.position_gain = check_positive(position_gain, "position_gain")
        self.velocity_gain = check_positive(velocity_gain, "velocity_gain")
        self.ik_iterations = check_int(ik_iterations, "ik_iterations", 1)
        self.rng = check_random_state(random_state)
        self._p = p
        with _quiet_c_stdout():
            self.client = _BoundClient(bullet_client.BulletClient(connection_mode=p.DIRECT))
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
        info = [c.getJointInfo(self.robot, j) for j in range(N_JOINTS)]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        self.max_force = np.array([i[10] for i in info])
        self.ee_link = N_JOINTS - 1
        half = scene.table_half_extents
        self.table = c.createMultiBody(
            0, c.createCollisionShape(p.GEOM_BOX, halfExtents=half),
            c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.72, 0.56, 0.38, 1]),
            list(scene.table_center))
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

    # ------------------------------------------------------------------ context manager
    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if getattr(self, "client", None) is not None:
            try:
                self.client.disconnect()
            except Exception:   # already gone (e.g. interpreter shutdown)
                pass
            self.client = None

    def __enter__(self) -> ArmWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    def _check_open(self) -> None:
        if self.client is None:
            raise RuntimeError("this ArmWorld was closed: create a new one")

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
            the safety report (see the module docstring).
        """
        self._check_open()
        n_dims = 3 if self.space == "cartesian" else N_JOINTS
        commanded = check_trajectory(trajectory, n_dims, "trajectory")
        speed = check_positive(speed, "speed")
        if speed > 1:
            raise ValueError(f"Expected speed in (0, 1], got {speed}")
        n = len(commanded)
        substeps = max(1, int(round(self.duration / speed / n / self.time_step)))
        pole, table = _Contacts(), _Contacts()
        ee_path, joint_path = np.empty((n, 3)), np.empty((n, N_JOINTS))
        targets_path = np.empty((n, N_JOINTS))
        limit_violations, limit_joints = 0, set()
        min_margin, peak_velocity = np.inf, 0.0
        pole_distances = np.empty(n)
        self.reset()
        for t in range(n):
            targets = self._ik(commanded[t]) if self.space == "cartesian" else commanded[t]
            outside = ((targets < self.lower - LIMIT_TOLERANCE)
                       | (targets > self.upper + LIMIT_TOLERANCE))
            if outside.any():
                limit_violations += int(outside.sum())
                limit_joints.update(int(j) for j in np.flatnonzero(outside))
            targets = np.clip(targets, self.lower, self.upper)
            targets_path[t] = targets
            self._command(targets)
            for _ in range(substeps):
                self._step(pole, table)
            joint_path[t] = self.joint_positions()
            ee_path[t] = self.ee_position()
            min_margin = min(min_margin, float(np.min(np.minimum(joint_path[t] - self.lower,
                                                                 self.upper - joint_path[t]))))
            pole_distances[t] = self._pole_distance()
            peak_velocity = max(peak_velocity, float(np.max(np.abs(self._joint_velocities()))))
        settle_steps = int(round(self.settle_time / self.time_step))
        for k in range(settle_steps):
            if self.space == "cartesian" and k % 20 == 0:
                # closed-loop IK while holding the end point: the null-space IK of one call is
                # only accurate to a few mm; re-solving from the measured state removes that
                targets = np.clip(self._ik(commanded[-1]), self.lower, self.upper)
                self._command(targets)
            self._step(pole, table)
        # the movement ends where the arm came to rest: the last sample is taken after settling
        joint_path[-1] = self.joint_positions()
        ee_path[-1] = self.ee_position()
        reached = ee_path[-1].copy()
        if self.observation_noise > 0:
            reached = reached + self.rng.normal(0.0, self.observation_noise, 3)
        step_seconds = substeps * self.time_step
        ee_speeds = np.linalg.norm(np.diff(ee_path, axis=0), axis=1) / step_seconds
        info: dict[str, Any] = {
            "space": self.space, "source": source, "speed": speed,
            "duration": n * step_seconds, "substeps": substeps,
            "ee_path": ee_path, "joint_path": joint_path, "joint_targets": targets_path,
            **pole.report("pole"), **table.report("table"),
            "pole_min_distance": float(pole_distances.min()),
            "pole_distances": pole_distances,
            "joint_limit_violations": limit_violations,
            "joint_limit_joints": sorted(limit_joints),
            "joint_limit_margin": min_margin,
            "peak_joint_velocity": peak_velocity,
            "peak_ee_speed": float(ee_speeds.max()) if len(ee_speeds) else 0.0,
            "joint_path_length": path_length(joint_path),
            "ee_path_length": path_length(ee_path),
        }
        if self.space == "cartesian":
            info["tracking_error"] = float(np.max(np.linalg.norm(ee_path - commanded, axis=1)))
        info["collision"] = bool(info["pole_contact"] or info["table_contact"])
        for value in info.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        measured = ee_path if self.space == "cartesian" else joint_path
        execution = Execution(commanded=commanded, trajectory=measured.copy(),
                              reached=reached, speed=speed, info=info)
        self.last_execution = execution
        self.log.append({key: info[key] for key in (
            "source", "speed", "duration", "pole_contact", "pole_contact_steps",
            "pole_max_penetration", "pole_min_distance", "table_contact",
            "joint_limit_violations", "joint_limit_margin", "peak_joint_velocity")}
            | {"reached": reached.copy()})
        return execution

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
        view = c.computeViewMatrixFromYawPitchRoll(list(cam["target"]), cam["distance"],
                                                   cam["yaw"], cam["pitch"], 0.0, 2)
        projection = c.computeProjectionMatrixFOV(45.0, width / height, 0.05, 6.0)
        _, _, rgba, _, _ = c.getCameraImage(width, height, view, projection,
                                            renderer=p.ER_TINY_RENDERER,
                                            lightDirection=[0.6, -0.4, 1.0], shadow=1)
        for body in added:
            c.removeBody(body)
        self._set_joints(saved)
        image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        return image[:, :, :3].copy()


class KinestheticTeacher:
    """A simulated human who guides the compliant arm (see the module docstring).

    Parameters
    ----------
    world : ArmWorld
        The arm the teacher moves; recordings are executions with ``source="teacher"``.
    imperfection : float
        Size of the smooth human perturbation relative to the path length (0: ideal paths).
    random_state : int, Generator or None
    correction_gain : float
        Fraction of the way a correction pushes the executed path towards the teacher's own.
    tolerance : float
        Path RMSE (m) from the teacher's path below which an execution is accepted ...
    goal_tolerance : float
        ... if it also ends within this distance (m) of the goal ...
    clearance : float
        ... and its EE stays this far (m) from the pole's axis without touching the pole. The
        teacher's own paths keep ``clearance + margin``.
    margin : float
        Extra distance (m) the teacher's own path keeps from the pole.
    lift : float
        Height (m) of the arc of the teacher's paths.
    demo_speed : float
        Speed at which the teacher moves the arm while recording.
    """

    def __init__(self, world: ArmWorld, imperfection: float = 0.01,
                 random_state: int | np.random.Generator | None = None, *,
                 correction_gain: float = 0.6, tolerance: float = 0.012,
                 goal_tolerance: float = 0.015, clearance: float = 0.12,
                 margin: float = 0.03, lift: float = 0.04, demo_speed: float = 0.5) -> None:
        self.world = world
        self.scene = world.scene
        self.imperfection = check_nonnegative(imperfection, "imperfection")
        self.rng = check_random_state(random_state)
        self.correction_gain = check_positive(correction_gain, "correction_gain")
        self.tolerance = check_positive(tolerance, "tolerance")
        self.goal_tolerance = check_positive(goal_tolerance, "goal_tolerance")
        self.clearance = check_nonnegative(clearance, "clearance")
        self.margin = check_nonnegative(margin, "margin")
        self.lift = check_nonnegative(lift, "lift")
        self.demo_speed = check_positive(demo_speed, "demo_speed")
        self.recordings: list[Execution] = []

    # ------------------------------------------------------------------ the teacher's own path
    def ideal_path(self, goal, n_samples: int = 50, phase=None) -> np.ndarray:
        """The teacher's noise-free EE path from home to ``goal``, shape (n_samples, 3)."""
        goal = check_context(goal, 3, "goal")
        u = np.linspace(0.0, 1.0, n_samples) if phase is None else np.asarray(phase, float)
        home = np.asarray(self.world.home_position)
        s = minimum_jerk(u)
        d = goal[:2] - home[:2]
        length = max(float(np.linalg.norm(d)), 1e-9)
        normal = np.array([-d[1], d[0]]) / length
        bow = length * (0.06 + 0.08 * np.tanh((goal[0] - 0.55) / 0.1))
        xy = home[:2] + s[:, None] * d + (bow * np.sin(np.pi * s))[:, None] * normal
        z = goal[2] + (home[2] - goal[2]) * (1 - s**2) + self.lift * np.sin(np.pi * s)
        return self._detour(np.column_stack([xy, z]), u)

    def _detour(self, path: np.ndarray, u: np.ndarray) -> np.ndarray:
        pole = self.scene.pole
        if pole is None:
            return path
        centre = np.asarray(pole[:2])
        keep = self.clearance + self.margin
        to_base = -centre / np.linalg.norm(centre)          # the robot's side of the pole
        for _ in range(6):   # each bump may bring another part of the path closer
            distance = self.scene.pole_distance(path)
            k = int(np.argmin(distance))
            if distance[k] >= keep or k in (0, len(path) - 1):
                break
            tangent = path[min(k + 1, len(path) - 1), :2] - path[max(k - 1, 0), :2]
            tangent /= max(float(np.linalg.norm(tangent)), 1e-9)
            side = np.array([-tangent[1], tangent[0]])           # across the path
            offset = path[k, :2] - centre
            across = float(offset @ side)
            if abs(across) < 0.3 * keep:      # nearly through the pole: pass on the robot's side
                side = side if float(to_base @ side) >= 0 else -side
            elif across < 0:                  # otherwise keep to the side the path is on
                side = -side
            needed = keep - float(offset @ side)   # push until `keep` from the axis
            bump = np.exp(-((u - u[k]) ** 2) / (2 * 0.14**2)) * np.sin(np.pi * u)
            path = path.copy()
            path[:, :2] += (1.05 * needed * bump / max(bump[k], 1e-9))[:, None] * side
        return path

    # ------------------------------------------------------------------ teaching
    def _record(self, path: np.ndarray) -> Execution:
        """Move the arm along ``path`` (EE positions) and record it."""
        world = self.world
        commanded = path if world.space == "cartesian" else world.inverse_kinematics(path)
        execution = world.execute(commanded, speed=self.demo_speed, source="teacher")
        self.recordings.append(execution)
        return execution

    def intended_demonstration(self, context) -> np.ndarray:
        """The path the teacher means to show for ``context`` (imperfection included, not yet
        moved on the arm), shape (n_samples, 3)."""
        goal = check_context(context, 3, "context")
        n_samples = int(self.rng.integers(60, 151))
        u = np.linspace(0.0, 1.0, n_samples)
        if self.imperfection == 0:
            return self.ideal_path(goal, n_samples)
        warp = self.rng.uniform(-0.25, 0.25) / np.pi
        path = self.ideal_path(goal, phase=u + warp * np.sin(np.pi * u))
        length = float(np.linalg.norm(goal - np.asarray(self.world.home_position)))
        for k in (1, 2, 3):
            a = self.rng.normal(0.0, self.imperfection * length / k, size=3)
            a[2] *= 0.5
            path = path + np.sin(k * np.pi * u)[:, None] * a[None, :]
        return path

    def record_demonstration(self, context) -> Execution:
        """A kinesthetic demonstration for ``context``: the execution of the teacher's guided
        movement (``info`` holds both ``ee_path`` and ``joint_path``)."""
        return self._record(self.intended_demonstration(context))

    def demonstrate(self, context) -> np.ndarray:
        """A kinesthetic demonstration for ``context``, as the arm recorded it, in the world's
        space: shape (n_samples, 3) or (n_samples, 7)."""
        return self.record_demonstration(context).trajectory

    def _ee(self, executed: np.ndarray) -> np.ndarray:
        if self.world.space == "cartesian":
            return check_trajectory(executed, 3, "executed")
        return self.world.forward_kinematics(check_trajectory(executed, N_JOINTS, "executed"))

    def judge(self, context, executed) -> dict[str, Any]:
        """What the teacher sees in an execution: path RMSE to its own path, goal error, the
        EE's clearance from the pole's axis, and whether the arm touched the pole (known when
        ``executed`` is the world's last execution)."""
        goal = check_context(context, 3, "context")
        ee = self._ee(executed)
        ideal = self.ideal_path(goal, len(ee))
        last = self.world.last_execution
        touched = bool(last is not None and last.trajectory.shape == np.shape(executed)
                       and np.array_equal(last.trajectory, executed)
                       and last.info["pole_contact"])
        return {"rmse": float(np.sqrt(np.mean(np.sum((ee - ideal) ** 2, axis=1)))),
                "goal_error": float(np.linalg.norm(ee[-1] - goal)),
                "clearance": float(np.min(self.scene.pole_distance(ee))),
                "touched": touched}

    def accepts(self, context, executed) -> bool:
        """Whether the teacher is content with ``executed`` (see :meth:`judge`)."""
        j = self.judge(context, executed)
        return (j["rmse"] < self.tolerance and j["goal_error"] < self.goal_tolerance
                and j["clearance"] >= self.clearance and not j["touched"])

    def correct(self, context, executed) -> np.ndarray | None:
        """Push the executed path ``correction_gain`` of the way towards the teacher's own path
        (plus imperfection) on the arm and return what the arm recorded, or None if the
        execution is acceptable."""
        goal = check_context(context, 3, "context")
        if self.accepts(goal, executed):
            return None
        ee = self._ee(executed)
        ideal = self.ideal_path(goal, len(ee))
        pushed = ee + self.correction_gain * (ideal - ee)
        if self.imperfection > 0:
            u = np.linspace(0.0, 1.0, len(ee))
            length = float(np.linalg.norm(goal - np.asarray(self.world.home_position)))
            a = self.rng.normal(0.0, 0.3 * self.imperfection * length, size=3)
            pushed = pushed + np.sin(np.pi * u)[:, None] * a[None, :]
        # the human guides the arm round the pole, not into it
        pushed = self._detour(pushed, np.linspace(0.0, 1.0, len(pushed)))
        return self._record(pushed).trajectory
