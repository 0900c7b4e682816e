"""The Panda's kinesthetic teacher: a simulated person who guides the arm through a pick and
a place (see :mod:`teachable.worlds.panda`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .._validation import check_nonnegative, check_positive, check_random_state
from ..teaching.protocols import Execution
from ._panda_scene import down_quaternion, quaternion_yaw, wrap_quarter, wxyz, xyzw
from ._panda_world import MAX_OPENING, PandaWorld, check_pose_trajectory
from .drawing import minimum_jerk

__all__ = ["PandaTeacher", "SEGMENTS", "SWITCHES", "grasp_index"]

#: The demonstration's segments and their nominal share of its duration: to above the box, down,
#: close, lift, carry, down to the target, open, back up.
SEGMENTS = (("approach", 0.20), ("descend", 0.12), ("close", 0.12), ("lift", 0.10),
            ("carry", 0.18), ("lower", 0.12), ("open", 0.10), ("retreat", 0.06))
#: The segments in which the hand holds still and the gripper switches, and where in them.
SWITCHES = {"close": 0.4, "open": 0.4}


def grasp_index(trajectory: np.ndarray) -> int:
    """The first sample of a (T, 8) trajectory whose commanded opening is below half open (the
    grasp); the last sample if it never closes."""
    closed = np.flatnonzero(np.asarray(trajectory)[:, 7] < MAX_OPENING / 2)
    return int(closed[0]) if len(closed) else len(trajectory) - 1


@dataclass(frozen=True)
class _Key:
    """A key pose the hand passes: position (3,), yaw, tilt (roll, pitch) and opening."""

    position: np.ndarray
    yaw: float
    tilt: np.ndarray
    opening: float


class PandaTeacher:
    """A simulated person who shows the Panda a pick and a place by guiding it.

    Parameters
    ----------
    world : PandaWorld
        The arm the teacher moves; recordings are executions with ``source="teacher"``.
    imperfection : float
        Scales every human deviation below (0: the ideal path, only the number of samples
        varies).
    random_state : int, Generator or None
    position_noise : float
        Standard deviation (m) of where the hand grasps and places, per horizontal axis (half
        of it vertically); the transit key poses deviate three times as much.
    yaw_noise_deg, tilt_noise_deg : float
        Standard deviations (degrees) of the hand's yaw at the grasp and the place, and of its
        tilt off the vertical at every key pose.
    timing_noise : float
        Relative standard deviation of each segment's duration (:data:`SEGMENTS`).
    n_samples : (int, int)
        Smallest and largest number of samples of a recording.
    hover, grasp_height, carry_height, place_height : float
        Heights (m) of the grasp frame above the box, at the grasp (the box's middle), while
        carrying, and when releasing (the box's bottom 5 mm above the table).
    speed : float
        Speed at which the teacher moves the arm while recording.
    yaw_tolerance_deg : float
        The teacher accepts an execution that succeeded with its grasp yaw within this of the
        box's (up to the box's 90° symmetry).
    correction_gain : float
        Fraction of the grasp's yaw error a correction turns back.
    """

    def __init__(self, world: PandaWorld, imperfection: float = 1.0,
                 random_state: int | np.random.Generator | None = None, *,
                 position_noise: float = 0.003, yaw_noise_deg: float = 2.0,
                 tilt_noise_deg: float = 1.0, timing_noise: float = 0.10,
                 n_samples: tuple[int, int] = (150, 220), hover: float = 0.12,
                 grasp_height: float = 0.025, carry_height: float = 0.18,
                 place_height: float = 0.03, speed: float = 1.0,
                 yaw_tolerance_deg: float = 5.0, correction_gain: float = 1.0) -> None:
        self.world = world
        self.scene = world.scene
        self.rng = check_random_state(random_state)
        self.imperfection = check_nonnegative(imperfection, "imperfection")
        self.position_noise = check_nonnegative(position_noise, "position_noise")
        self.yaw_noise = np.radians(check_nonnegative(yaw_noise_deg, "yaw_noise_deg"))
        self.tilt_noise = np.radians(check_nonnegative(tilt_noise_deg, "tilt_noise_deg"))
        self.timing_noise = check_nonnegative(timing_noise, "timing_noise")
        if not (isinstance(n_samples, tuple) and len(n_samples) == 2
                and 2 <= int(n_samples[0]) <= int(n_samples[1])):
            raise ValueError(f"Expected n_samples (low, high) with 2 <= low <= high, got "
                             f"{n_samples!r}")
        self.n_samples = (int(n_samples[0]), int(n_samples[1]))
        self.hover = check_positive(hover, "hover")
        self.grasp_height = check_positive(grasp_height, "grasp_height")
        self.carry_height = check_positive(carry_height, "carry_height")
        self.place_height = check_positive(place_height, "place_height")
        self.speed = check_positive(speed, "speed")
        self.yaw_tolerance = np.radians(check_positive(yaw_tolerance_deg, "yaw_tolerance_deg"))
        self.correction_gain = check_positive(correction_gain, "correction_gain")
        self.recordings: list[Execution] = []

    # ------------------------------------------------------------------ the teacher's path
    def grasp_yaw(self, context) -> float:
        """The hand's yaw that aligns the fingers with the box at ``context``: the box's yaw
        up to its 90° symmetry, the representative nearest the hand's home yaw (0)."""
        pose = self.scene.check_object_pose(context)
        return float(wrap_quarter(pose[2]))

    def _keys(self, context, rng: np.random.Generator | None) -> list[_Key]:
        """The key poses of a pick and place at ``context`` (noise-free without ``rng``)."""
        pose = self.scene.check_object_pose(context)
        size = 0.0 if rng is None else self.imperfection

        def jitter(scale: float, n: int) -> np.ndarray:
            return np.zeros(n) if size == 0 else rng.normal(0.0, size * scale, n)

        grasp_yaw = self.grasp_yaw(pose) + jitter(self.yaw_noise, 1)[0]
        place_x, place_y, place_yaw = self.scene.place
        place_yaw = place_yaw + jitter(self.yaw_noise, 1)[0]
        axes = np.array([1.0, 1.0, 0.5])
        grasp = np.array([pose[0], pose[1], self.grasp_height]) + axes * jitter(
            self.position_noise, 3)
        place = np.array([place_x, place_y, self.place_height]) + axes * jitter(
            self.position_noise, 3)
        above_grasp = grasp + np.array([0, 0, self.hover]) + jitter(self.position_noise, 3)
        lifted = grasp + np.array([0, 0, self.carry_height - self.grasp_height]) + jitter(
            3 * self.position_noise, 3)
        above_place = place + np.array([0, 0, self.carry_height - self.place_height]) + jitter(
            3 * self.position_noise, 3)
        retreat = place + np.array([0, 0, self.hover]) + jitter(3 * self.position_noise, 3)
        stations = [(np.asarray(self.scene.home, float), 0.0, MAX_OPENING),
                    (above_grasp, grasp_yaw, MAX_OPENING), (grasp, grasp_yaw, MAX_OPENING),
                    (grasp, grasp_yaw, 0.0), (lifted, grasp_yaw, 0.0),
                    (above_place, place_yaw, 0.0), (place, place_yaw, 0.0),
                    (place, place_yaw, MAX_OPENING), (retreat, place_yaw, MAX_OPENING)]
        return [_Key(position, float(yaw), np.zeros(2) if k == 0 else jitter(self.tilt_noise, 2),
                     opening) for k, (position, yaw, opening) in enumerate(stations)]

    def _durations(self, rng: np.random.Generator | None) -> np.ndarray:
        """Each segment's share of the recording's duration, shape (8,), summing to 1."""
        shares = np.array([share for _, share in SEGMENTS])
        if rng is not None and self.imperfection > 0:
            factor = 1.0 + self.imperfection * self.timing_noise * rng.standard_normal(len(shares))
            shares = shares * np.clip(factor, 0.5, 1.5)
        return shares / shares.sum()

    def _path(self, keys: list[_Key], shares: np.ndarray, n_samples: int) -> np.ndarray:
        """The (n_samples, 8) path through ``keys``: minimum jerk between consecutive keys in
        position, yaw and tilt; the gripper switches part way through a segment in which the
        hand holds still (:data:`SWITCHES`)."""
        bounds = np.concatenate([[0.0], np.cumsum(shares)])
        time = np.linspace(0.0, 1.0, n_samples)
        segment = np.clip(np.searchsorted(bounds, time, side="right") - 1, 0, len(shares) - 1)
        fraction = np.clip((time - bounds[segment]) / shares[segment], 0.0, 1.0)
        s = minimum_jerk(fraction)
        switch_at = np.array([SWITCHES.get(name, 0.0) for name, _ in SEGMENTS])[segment]
        path = np.empty((n_samples, 8))
        for t, (k, u) in enumerate(zip(segment, s, strict=True)):
            a, b = keys[k], keys[k + 1]
            path[t, :3] = a.position + u * (b.position - a.position)
            yaw = a.yaw + u * (b.yaw - a.yaw)
            roll, pitch = a.tilt + u * (b.tilt - a.tilt)
            path[t, 3:7] = _tilted(down_quaternion(yaw), roll, pitch)
            path[t, 7] = b.opening if fraction[t] >= switch_at[t] else a.opening
        return path

    def ideal_path(self, context, n_samples: int = 200) -> np.ndarray:
        """The teacher's noise-free pick and place of the box at ``context``, shape
        (n_samples, 8)."""
        return self._path(self._keys(context, None), self._durations(None), int(n_samples))

    def intended_demonstration(self, context) -> np.ndarray:
        """The path the teacher means to show (its deviations included, not yet moved on the
        arm), shape (n_samples, 8)."""
        n = int(self.rng.integers(self.n_samples[0], self.n_samples[1] + 1))
        return self._path(self._keys(context, self.rng), self._durations(self.rng), n)

    # ------------------------------------------------------------------ teaching
    def _record(self, context, path: np.ndarray) -> Execution:
        """Lay the box at ``context``, guide the arm along ``path`` and record it."""
        self.world.place_object(context)
        execution = self.world.execute(path, speed=self.speed, source="teacher")
        self.recordings.append(execution)
        return execution

    def record_demonstration(self, context) -> Execution:
        """A kinesthetic demonstration at ``context``: the execution of the guided movement
        (``info`` says whether the pick and place succeeded)."""
        return self._record(context, self.intended_demonstration(context))

    def demonstrate(self, context) -> np.ndarray:
        """A kinesthetic demonstration at the object pose ``context = (x, y, yaw)``, as the arm
        recorded it: the measured grasp-frame poses and the teacher's gripper commands, shape
        (n_samples, 8)."""
        return self.record_demonstration(context).trajectory

    def judge(self, context, executed) -> dict[str, Any]:
        """What the teacher sees in an execution: the grasp's yaw error (radians, up to the
        box's symmetry) and horizontal offset from the box (m, (2,)), and whether the pick and
        place succeeded (known when ``executed`` is the world's last execution)."""
        pose = self.scene.check_object_pose(context)
        executed = check_pose_trajectory(executed, "executed")
        k = grasp_index(executed)
        yaw_error = float(wrap_quarter(quaternion_yaw(executed[k, 3:7]) - pose[2]))
        last = self.world.last_execution
        same = bool(last is not None and last.trajectory.shape == executed.shape
                    and np.allclose(last.trajectory, executed))
        return {"yaw_error": yaw_error, "offset": executed[k, :2] - pose[:2],
                "success": bool(same and last.info["success"]), "grasp_index": k}

    def accepts(self, context, executed) -> bool:
        """Whether the teacher is content with ``executed``: it succeeded and its grasp is
        turned within ``yaw_tolerance_deg`` of the box."""
        verdict = self.judge(context, executed)
        return verdict["success"] and abs(verdict["yaw_error"]) <= self.yaw_tolerance

    def correct(self, context, executed) -> np.ndarray | None:
        """Turn the hand of ``executed`` back by ``correction_gain`` of its grasp's yaw error
        and push it the same share of its horizontal offset onto the box (fully from half way
        to the grasp until the lift, blending out over the carry so the place is kept), guide
        the arm along it and return what the arm recorded; None if the teacher accepts
        ``executed``."""
        if self.accepts(context, executed):
            return None
        executed = check_pose_trajectory(executed, "executed")
        verdict = self.judge(context, executed)
        weight = _hold_weight(len(executed), verdict["grasp_index"])
        turn = -self.correction_gain * verdict["yaw_error"] * weight
        push = -self.correction_gain * weight[:, None] * verdict["offset"][None, :]
        if self.imperfection > 0:
            size = self.imperfection
            turn = turn + size * self.rng.normal(0.0, self.yaw_noise) * weight
            push = push + size * self.rng.normal(0.0, self.position_noise, 2) * weight[:, None]
        corrected = executed.copy()
        corrected[:, 3:7] = _turned(executed[:, 3:7], turn)
        corrected[:, :2] += push
        return self._record(context, corrected).trajectory


def _hold_weight(n: int, k: int) -> np.ndarray:
    """1 from half way to the grasp sample ``k`` until the lift is done, minimum-jerk ramps
    from 0 at the start and back to 0 over the carry, shape (n,)."""
    t = np.arange(n, dtype=float)
    rise = minimum_jerk(np.clip(t / max(0.5 * k, 1.0), 0.0, 1.0))
    hold_end = k + 0.3 * (n - k)
    fall_end = k + 0.6 * (n - k)
    fall = 1.0 - minimum_jerk(np.clip((t - hold_end) / max(fall_end - hold_end, 1.0), 0.0, 1.0))
    return rise * fall


def _turned(quaternions: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Orientations (n, 4) [qw, qx, qy, qz] turned about the world's vertical by ``yaw`` (n,)."""
    turned = Rotation.from_euler("z", yaw.reshape(-1, 1)) * Rotation.from_quat(xyzw(quaternions))
    return wxyz(turned.as_quat())


def _tilted(quaternion: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """``quaternion`` [qw, qx, qy, qz] tilted off the vertical by small world-frame ``roll``
    (about x) and ``pitch`` (about y), shape (4,)."""
    tilt = Rotation.from_euler("xy", [roll, pitch])
    return wxyz((tilt * Rotation.from_quat(xyzw(quaternion))).as_quat())
