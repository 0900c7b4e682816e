"""The kinesthetic teacher: a simulated human who guides the compliant arm (thesis §4.2).

Its paths, its imperfection and how it judges and corrects an execution are described in
:mod:`teachable.worlds.arm`; the imperfection model is :mod:`._imperfection`'s, shared with the
drawing teacher.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import (
    check_context,
    check_nonnegative,
    check_positive,
    check_random_state,
    check_trajectory,
)
from ..teaching.protocols import Execution
from ._arm_scene import N_JOINTS
from ._arm_world import ArmWorld
from ._imperfection import HumanImperfection
from .drawing import minimum_jerk

__all__ = ["KinestheticTeacher"]


class KinestheticTeacher:
    """A simulated human who guides the compliant arm (see :mod:`teachable.worlds.arm`).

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
        self.rng = check_random_state(random_state)
        # how it moves the arm
        self.correction_gain = check_positive(correction_gain, "correction_gain")
        self.margin = check_nonnegative(margin, "margin")
        self.lift = check_nonnegative(lift, "lift")
        self.demo_speed = check_positive(demo_speed, "demo_speed")
        # the hand moves half as much up and down as across the table
        self._human = HumanImperfection(check_nonnegative(imperfection, "imperfection"),
                                        (60, 150), (1.0, 1.0, 0.5))
        # what it accepts
        self.tolerance = check_positive(tolerance, "tolerance")
        self.goal_tolerance = check_positive(goal_tolerance, "goal_tolerance")
        self.clearance = check_nonnegative(clearance, "clearance")
        self.recordings: list[Execution] = []

    @property
    def imperfection(self) -> float:
        """Size of the human perturbation relative to the path length."""
        return self._human.size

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
        length = float(np.linalg.norm(goal - np.asarray(self.world.home_position)))
        return self._human.demonstration(lambda u: self.ideal_path(goal, phase=u), length,
                                         self.rng)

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
        length = float(np.linalg.norm(goal - np.asarray(self.world.home_position)))
        pushed = self._human.nudge(pushed, 0.3 * self.imperfection * length, self.rng)
        # the human guides the arm round the pole, not into it
        pushed = self._detour(pushed, np.linspace(0.0, 1.0, len(pushed)))
        return self._record(pushed).trajectory
