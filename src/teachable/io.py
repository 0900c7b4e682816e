"""Import and export: demonstrations from CSV / NPZ, predictions to CSV / JSON, and the vendored
real demonstrations (``teachable/data/``).

The parts live in their own modules (:mod:`teachable.raw_demonstration`,
:mod:`teachable.demonstration_csv`, :mod:`teachable.demonstration_npz`,
:mod:`teachable.prediction_export`, :mod:`teachable.real_data`, the pose columns in
:mod:`teachable.pose_io`); this module gives every public name of them.

Formats (also in ``docs/store.md``):

Demonstrations, CSV
    A header row, then one row per recorded sample. Columns: ``demo`` (required; any label, the
    rows of one demonstration are contiguous and in time order), ``t`` (optional time stamps,
    strictly increasing within a demonstration; without it the samples are equally spaced),
    ``x0 .. x{D-1}`` (required, the trajectory), ``c0 .. c{K-1}`` (optional, the context; the same
    on every row of a demonstration). No other columns. Or the dimensions named as the data
    name them (``px, py, pz``, joint names; no ``x0..``): then every other column is a
    dimension except ``demo`` (optional: without it the file is one demonstration named after
    it), ``t`` or ``time``, ``c0..`` and the ignored ``step, phase, uncertainty, std_<dim>``,
    so a prediction written by ``teachable export`` reads back as a demonstration. Dimensions
    that every demonstration names alike are written under their names.
Demonstrations, NPZ
    ``trajectories`` (n_demos, n_samples, D) when all have the same length, or ``trajectory_0``,
    ``trajectory_1``, ... each (n_samples_i, D); optional ``times`` (n_demos, n_samples) or
    ``times_0``, ...; optional ``contexts`` (n_demos, K); optional ``labels`` (n_demos,) strings;
    optional ``dim_names`` (D,) strings. A ``.npy`` file holding one (n_demos, n_samples, D)
    array (like the vendored data) works too. Read without pickle.
Poses
    Dimensions named ``px, py, pz, qw, qx, qy, qz`` (CSV columns or NPZ ``dim_names``; a
    scalar-first quaternion, either sign) and optionally ``gripper`` last are a pose
    trajectory, for ``Skill(space="pose")`` or ``"pose+gripper"`` (:mod:`teachable.pose_io`):
    every quaternion must be finite and of unit norm to 1 %, or the error names the file and
    the row (the CSV line, the NPZ demonstration and sample).
Predictions, CSV
    One row per phase step: ``step, phase[, time], x0 .. x{D-1}, std_x0 .. std_x{D-1},
    uncertainty, c0 .. c{K-1}`` (the last two are the same on every row, so that each row is
    self-contained for a controller that streams the file). ``time = phase * duration`` when a
    duration is given. Other dimension names than ``x0 ..`` can be passed. A pose skill's
    prediction: ``px, py, pz, qw, qx, qy, qz [, gripper]``, then the standard deviations of
    :meth:`~teachable.pose_prediction.PosePrediction.tangent_std`, ``std_px, std_py, std_pz,
    std_rx, std_ry, std_rz [, std_gripper]`` (orientation in radians about the mean
    orientation's axes).
Predictions, JSON
    ``{"format": "teachable.prediction", "format_version": 1, "context": [K], "uncertainty": u,
    "weight_variance": s2, "n_steps": T, "n_dims": D, "dims": [D names], "duration": float or
    null, "phase": [T], "time": [T] or null, "mean": [T][D], "std": [T][D]}``; a pose skill's
    adds ``"space"`` and ``"std_dims"``, and its ``"std"`` has D - 1 numbers per step
    (``tangent_std``).
"""

from __future__ import annotations

import os

from .demonstration_csv import load_demonstrations_csv, save_demonstrations_csv
from .demonstration_npz import load_demonstrations_npz, save_demonstrations_npz
from .prediction_export import (
    PREDICTION_FORMAT_VERSION,
    export_prediction_csv,
    export_prediction_json,
    prediction_to_dict,
)
from .raw_demonstration import RawDemonstration, readable_file
from .real_data import load_real_task, real_tasks

__all__ = [
    "RawDemonstration",
    "load_demonstrations",
    "load_demonstrations_csv",
    "load_demonstrations_npz",
    "save_demonstrations_csv",
    "save_demonstrations_npz",
    "prediction_to_dict",
    "export_prediction_csv",
    "export_prediction_json",
    "real_tasks",
    "load_real_task",
    "PREDICTION_FORMAT_VERSION",
]

#: Readers of robot data, from :mod:`teachable.robot_io` (imported when first used).
_ROBOT_READERS = ("read_rosbag", "read_lerobot", "read_robomimic")


def __getattr__(name: str):
    if name in _ROBOT_READERS:
        from . import robot_io
        return getattr(robot_io, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def load_demonstrations(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from ``.csv``, ``.npz`` or ``.npy`` (chosen by the suffix)."""
    path = readable_file(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return load_demonstrations_csv(path)
    if suffix in (".npz", ".npy"):
        return load_demonstrations_npz(path)
    raise ValueError(f"Expected a .csv, .npz or .npy file of demonstrations, got {path}")
