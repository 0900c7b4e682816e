"""The 2-D drawing world of thesis §4.1: draw a path from a start point to a goal.

Units are centimetres on a 10 x 10 sheet: the pen starts at ``start = (5, 0)`` and goals lie in a
goal region above it (default x in [1, 9], y in [4, 9]).

The simulated teacher stands in for the thesis' human. Its family of paths, for a goal g and
phase u in [0, 1] (d = g - start, L = |d|, n = d rotated by +90 degrees / L):

    p(u) = start + sigma(u) d + b(g) sin(pi sigma(u)) n  [+ detour(u) around the obstacle]

* ``sigma(u) = 10u^3 - 15u^4 + 6u^5`` — minimum-jerk timing (slow start and end);
* ``b(g) = L (0.12 + 0.18 tanh((g_x - start_x) / 3))`` — a bow whose size and side depend
  nonlinearly on the goal (right-hand goals bow strongly, left-hand ones slightly), so the
  trajectory is not a linear function of the goal;
* obstacle variant: where the path would pass within ``radius + margin`` of the obstacle, a
  smooth Gaussian bump in phase pushes it out, away from the obstacle centre.

Human imperfection (``imperfection > 0``, the model of :mod:`._imperfection`, shared with the
kinesthetic teacher): a smooth perturbation ``sum_k a_k sin(k pi u)`` (k = 1..3,
``a_k ~ N(0, (imperfection L / k)^2)``, zero at both ends, so demonstrations still reach the
goal), a random monotone time warp, and a random number of samples (60-120).

Execution starts with the pen at the start point (where it really is, whatever the commanded
path's first sample says), follows the commanded path with a small, smooth tracking error (a
first-order lag plus low-pass noise of ``tracking_noise`` cm) and reports the reached end point as
the context.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_context, check_nonnegative, check_random_state, check_trajectory
from ..teaching.protocols import Execution
from ..teaching.workspace import Bounds
from ._imperfection import HumanImperfection

__all__ = ["DrawingWorkspace", "DrawingTeacher", "DrawingWorld", "minimum_jerk"]


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """``10u^3 - 15u^4 + 6u^5``: position profile of a minimum-jerk movement."""
    return 10 * u**3 - 15 * u**4 + 6 * u**5


@dataclass(frozen=True)
class DrawingWorkspace:
    """The sheet: the start point, the goal region and an optional round obstacle.

    Attributes
    ----------
    start : tuple of float
    goal_low, goal_high : tuple of float
        Corners of the goal region.
    obstacle : tuple (x, y, radius) or None
    margin : float
        Clearance the teacher keeps from the obstacle.
    sheet_low, sheet_high : tuple of float
        Corners of the sheet; paths may go at most ``sheet_margin`` beyond them
        (:attr:`bounds`, the world's safety limit; ``sheet_margin=None``: no limit, as in the
        thesis).
    """

    start: tuple[float, float] = (5.0, 0.0)
    goal_low: tuple[float, float] = (1.0, 4.0)
    goal_high: tuple[float, float] = (9.0, 9.0)
    obstacle: tuple[float, float, float] | None = None
    margin: float = 0.3
    sheet_low: tuple[float, float] = (0.0, 0.0)
    sheet_high: tuple[float, float] = (10.0, 10.0)
    sheet_margin: float | None = 1.0

    @property
    def bounds(self) -> Bounds | None:
        """Where a path may go: the sheet and ``sheet_margin`` around it (None: anywhere)."""
        if self.sheet_margin is None:
            return None
        return Bounds(tuple(np.subtract(self.sheet_low, self.sheet_margin)),
                      tuple(np.add(self.sheet_high, self.sheet_margin)))

    def random_goals(self, n: int, random_state=None) -> np.ndarray:
        """``n`` goals uniformly in the goal region, shape (n, 2)."""
        rng = check_random_state(random_state)
        return rng.uniform(self.goal_low, self.goal_high, size=(n, 2))

    def grid(self, n_per_side: int) -> np.ndarray:
        """An ``n_per_side`` x ``n_per_side`` grid over the goal region, shape (n^2, 2), row-major
        in y then x."""
        xs = np.linspace(self.goal_low[0], self.goal_high[0], n_per_side)
        ys = np.linspace(self.goal_low[1], self.goal_high[1], n_per_side)
        gx, gy = np.meshgrid(xs, ys)
        return np.column_stack([gx.ravel(), gy.ravel()])

    def hits_obstacle(self, trajectory: np.ndarray) -> bool:
        """Whether any sample lies inside the obstacle."""
        if self.obstacle is None:
            return False
        ox, oy, radius = self.obstacle
        return bool(np.any(np.hypot(trajectory[:, 0] - ox, trajectory[:, 1] - oy) < radius))


class DrawingTeacher:
    """A simulated human who draws bowed, minimum-jerk paths to goals (see module docstring).

    Parameters
    ----------
    workspace : DrawingWorkspace
    imperfection : float
        :attr:`HumanImperfection.size <._imperfection.HumanImperfection>` of its paths (0:
        ideal paths, 60-120 samples).
    random_state : int, Generator or None
    correction_gain : float
        Fraction of the way a correction moves an executed path towards the teacher's own.
    tolerance : float
        A path whose RMSE from the ideal is below this (cm), and that does not hit the obstacle,
        is accepted without correction.
    """

    def __init__(self, workspace: DrawingWorkspace | None = None, imperfection: float = 0.0,
                 random_state: int | np.random.Generator | None = None,
                 correction_gain: float = 0.7, tolerance: float = 0.05) -> None:
        self.workspace = workspace or DrawingWorkspace()
        self._human = HumanImperfection(check_nonnegative(imperfection, "imperfection"),
                                        (60, 120))
        self.rng = check_random_state(random_state)
        self.correction_gain = correction_gain
        self.tolerance = tolerance

    @property
    def imperfection(self) -> float:
        """Size of the human perturbation relative to the path length."""
        return self._human.size

    def ideal_path(self, goal, n_samples: int = 50, phase: np.ndarray | None = None) -> np.ndarray:
        """The teacher's noise-free path to ``goal``, shape (n_samples, 2)."""
        goal = check_context(goal, 2, "goal")
        u = np.linspace(0.0, 1.0, n_samples) if phase is None else np.asarray(phase, float)
        start = np.asarray(self.workspace.start)
        d = goal - start
        length = max(float(np.linalg.norm(d)), 1e-9)
        normal = np.array([-d[1], d[0]]) / length
        s = minimum_jerk(u)
        bow = length * (0.12 + 0.18 * np.tanh((goal[0] - start[0]) / 3.0))
        path = start + s[:, None] * d + (bow * np.sin(np.pi * s))[:, None] * normal
        return self._detour(path, u)

    def _detour(self, path: np.ndarray, u: np.ndarray) -> np.ndarray:
        obstacle = self.workspace.obstacle
        if obstacle is None:
            return path
        centre, clearance = np.asarray(obstacle[:2]), obstacle[2] + self.workspace.margin
        for _ in range(4):   # a few passes: each bump may bring another part of the path closer
            offsets = path - centre
            distance = np.linalg.norm(offsets, axis=1)
            k = int(np.argmin(distance))
            if distance[k] >= clearance or k in (0, len(path) - 1):
                break
            away = offsets[k] / max(distance[k], 1e-9)
            bump = np.exp(-((u - u[k]) ** 2) / (2 * 0.12**2))
            bump *= np.sin(np.pi * u)          # keep start and end where they are
            path = path + ((clearance - distance[k]) * 1.15 * bump)[:, None] * away
        return path

    def demonstrate(self, context) -> np.ndarray:
        """A human-like demonstration to ``context`` (see module docstring), shape (n, 2)."""
        goal = check_context(context, 2, "context")
        length = np.linalg.norm(goal - np.asarray(self.workspace.start))
        return self._human.demonstration(lambda u: self.ideal_path(goal, phase=u), length,
                                         self.rng)

    def correct(self, context, executed) -> np.ndarray | None:
        """Push the executed path ``correction_gain`` of the way towards the teacher's own path
        (plus human imperfection), or accept it (None) if it is close and collision-free."""
        goal = check_context(context, 2, "context")
        executed = check_trajectory(executed, 2, "executed")
        ideal = self.ideal_path(goal, len(executed))
        error = float(np.sqrt(np.mean(np.sum((executed - ideal) ** 2, axis=1))))
        if error < self.tolerance and not self.workspace.hits_obstacle(executed):
            return None
        corrected = executed + self.correction_gain * (ideal - executed)
        return self._human.nudge(corrected, self.imperfection * 0.2, self.rng)


class DrawingWorld:
    """Executes a 2-D path with a small smooth tracking error; reports the reached end point.

    Parameters
    ----------
    workspace : DrawingWorkspace
    tracking_noise : float
        Standard deviation (cm) of the low-pass tracking noise.
    lag : float
        First-order lag of the pen (0: none; the pen moves ``1 - lag`` of the way each step).
    random_state : int, Generator or None
    """

    def __init__(self, workspace: DrawingWorkspace | None = None, tracking_noise: float = 0.02,
                 lag: float = 0.1, random_state: int | np.random.Generator | None = None) -> None:
        self.workspace = workspace or DrawingWorkspace()
        self.tracking_noise = check_nonnegative(tracking_noise, "tracking_noise")
        if not 0 <= lag < 1:
            raise ValueError(f"Expected lag in [0, 1), got {lag}")
        self.lag = lag
        self.rng = check_random_state(random_state)
        self.executions = 0

    @property
    def bounds(self) -> Bounds | None:
        """The workspace the gate keeps every executed prediction in (the sheet + margin)."""
        return self.workspace.bounds

    def execute(self, trajectory, speed: float = 1.0) -> Execution:
        """Follow ``trajectory`` (n_steps, 2); ``speed`` only slows the pen (no effect on the path
        in this kinematic world)."""
        commanded = check_trajectory(trajectory, 2)
        n = len(commanded)
        executed = np.empty_like(commanded)
        executed[0] = self.workspace.start     # the pen is where it is, wherever the path begins
        for t in range(1, n):
            executed[t] = self.lag * executed[t - 1] + (1 - self.lag) * commanded[t]
        if self.tracking_noise > 0:
            noise = self.rng.normal(0.0, self.tracking_noise, size=(n, 2))
            kernel = np.exp(-0.5 * (np.arange(-6, 7) / 3.0) ** 2)
            kernel /= np.sqrt(np.sum(kernel**2))          # keeps the per-sample std
            noise = np.column_stack([np.convolve(noise[:, d], kernel, mode="same")
                                     for d in range(2)])
            executed = executed + noise
        self.executions += 1
        return Execution(commanded=commanded, trajectory=executed, reached=executed[-1].copy(),
                         speed=float(speed),
                         info={"collision": self.workspace.hits_obstacle(executed)})
