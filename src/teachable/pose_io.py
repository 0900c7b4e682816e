"""Pose trajectories in files: the column names of a pose, which space they make, and the check
of every imported quaternion.

A file holds a pose trajectory when its dimensions are named ``px, py, pz, qw, qx, qy, qz``
(``"pose"``) or those and ``gripper`` (``"pose+gripper"``), the names ``teachable export``
writes for a pose skill. Its standard deviations are those of
:meth:`~teachable.pose_prediction.PosePrediction.tangent_std`: ``std_px, std_py, std_pz``,
then ``std_rx, std_ry, std_rz`` (radians about the mean orientation's own axes) and
``std_gripper``.

Quaternions are scalar-first and either sign (q and -q are one orientation: the skill aligns
them). An imported one must be finite and of unit norm to within
:data:`teachable.pose.NORM_TOLERANCE` (recorded data are often stored to 3-4 digits); the error
names the file and the row.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .pose import NORM_TOLERANCE

__all__ = ["POSE_COLUMNS", "GRIPPER_COLUMN", "ORIENTATION_STD_COLUMNS", "space_of_columns",
           "pose_columns", "std_columns", "check_pose_rows"]

#: The columns of a pose trajectory, scalar-first quaternion.
POSE_COLUMNS = ("px", "py", "pz", "qw", "qx", "qy", "qz")
#: The gripper's opening, the last column of a ``"pose+gripper"`` trajectory.
GRIPPER_COLUMN = "gripper"
#: The orientation's three tangent axes, as the standard deviations name them.
ORIENTATION_STD_COLUMNS = ("std_rx", "std_ry", "std_rz")


def space_of_columns(dim_names: Sequence[str] | None) -> str | None:
    """``"pose"`` or ``"pose+gripper"`` for the pose columns (exactly, in order), else None."""
    if dim_names is None:
        return None
    names = tuple(dim_names)
    if names == POSE_COLUMNS:
        return "pose"
    if names == (*POSE_COLUMNS, GRIPPER_COLUMN):
        return "pose+gripper"
    return None


def pose_columns(space: str) -> tuple[str, ...]:
    """The column names of a trajectory of ``space`` (``"pose"`` or ``"pose+gripper"``)."""
    return POSE_COLUMNS + ((GRIPPER_COLUMN,) if space == "pose+gripper" else ())


def std_columns(space: str, dim_names: Sequence[str] | None = None) -> tuple[str, ...]:
    """The names of the standard deviations of a pose prediction (``tangent_std``'s):
    ``std_<name>`` of the position's and the gripper's columns (``dim_names``, default
    :func:`pose_columns`), :data:`ORIENTATION_STD_COLUMNS` for the orientation."""
    names = tuple(pose_columns(space) if dim_names is None else dim_names)
    gripper = (f"std_{names[7]}",) if space == "pose+gripper" else ()
    return (*(f"std_{name}" for name in names[:3]), *ORIENTATION_STD_COLUMNS, *gripper)


def check_pose_rows(trajectory: np.ndarray, where: Callable[[int], str]) -> None:
    """Refuse a pose trajectory with a quaternion that is not a finite unit quaternion.

    Parameters
    ----------
    trajectory : ndarray, shape (n_samples, 7) or (n_samples, 8)
        ``[px, py, pz, qw, qx, qy, qz (, gripper)]`` as read.
    where : callable
        ``where(i)`` names sample ``i`` in its file (e.g. ``"line 7 of demos.csv"``).

    Raises
    ------
    ValueError
        Naming the first bad sample, its values and its norm (a trajectory of other numbers
        or shape is left to :class:`~teachable.raw_demonstration.RawDemonstration`'s check).
    """
    try:
        rows = np.asarray(trajectory, dtype=float)
    except (TypeError, ValueError):
        return                          # not numbers: the trajectory's own check says so
    if rows.ndim != 2 or rows.shape[1] < len(POSE_COLUMNS):
        return                          # the wrong shape: likewise
    finite = np.all(np.isfinite(rows), axis=1)
    norms = np.linalg.norm(np.where(finite[:, None], rows[:, 3:7], 0.0), axis=1)
    bad = np.flatnonzero(~finite | (np.abs(norms - 1.0) > NORM_TOLERANCE))
    if bad.size == 0:
        return
    i = int(bad[0])
    values = ", ".join(f"{v:.6g}" for v in rows[i, 3:7])
    got = (f"non-finite values [{values}]" if not finite[i]
           else f"[{values}] of norm {norms[i]:.6g}")
    raise ValueError(f"Expected a unit quaternion qw, qx, qy, qz (norm within "
                     f"{NORM_TOLERANCE} of 1) on {where(i)}, got {got}")
