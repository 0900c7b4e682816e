"""Predictions out to a robot controller: CSV and JSON (the formats are described in
:mod:`teachable.io`)."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from ._validation import check_positive
from .basis import phase as phase_grid
from .pose_io import pose_columns, std_columns
from .pose_prediction import PosePrediction
from .prediction import Prediction

__all__ = ["PREDICTION_FORMAT_VERSION", "prediction_to_dict", "export_prediction_csv",
           "export_prediction_json"]

PREDICTION_FORMAT_VERSION = 1


def prediction_to_dict(prediction: Prediction | PosePrediction, duration: float | None = None,
                       dim_names=None) -> dict:
    """The JSON-able description of a prediction written by :func:`export_prediction_json`.

    Parameters
    ----------
    prediction : Prediction or PosePrediction
        A pose skill's (:class:`~teachable.pose_prediction.PosePrediction`) adds ``"space"``
        and ``"std_dims"``: its ``std`` is :meth:`~PosePrediction.tangent_std` (position in
        data units, orientation in radians about the mean orientation, the gripper), one column
        fewer than ``mean``.
    duration : float, optional
        Seconds the movement should take; adds ``time = phase * duration``.
    dim_names : sequence of str, optional
        Names of the dimensions (default ``x0 .. x{D-1}``; a pose's ``px, py, pz, qw, qx, qy,
        qz [, gripper]``).
    """
    if not isinstance(prediction, Prediction | PosePrediction):
        raise ValueError(f"Expected a Prediction (from Skill.predict), got "
                         f"{type(prediction).__name__}")
    mean = prediction.mean
    n_steps, n_dims = mean.shape
    pose = isinstance(prediction, PosePrediction)
    if pose and dim_names is None:
        dim_names = pose_columns(prediction.frame.space)
    names = _dim_names(dim_names, n_dims)
    phase = phase_grid(n_steps)  # the skill's phase grid
    duration = None if duration is None else check_positive(duration, "duration")
    description = {
        "format": "teachable.prediction",
        "format_version": PREDICTION_FORMAT_VERSION,
        "context": prediction.context.tolist(),
        "uncertainty": float(prediction.uncertainty),
        "weight_variance": float(prediction.weight_variance),
        "n_steps": n_steps,
        "n_dims": n_dims,
        "dims": names,
        "duration": duration,
        "phase": phase.tolist(),
        "time": None if duration is None else (phase * duration).tolist(),
        "mean": mean.tolist(),
        "std": (prediction.tangent_std() if pose else prediction.std).tolist(),
    }
    if pose:
        description["space"] = prediction.frame.space
        description["std_dims"] = list(std_columns(prediction.frame.space, names))
    return description


def _dim_names(dim_names, n_dims: int) -> list[str]:
    if dim_names is None:
        return [f"x{d}" for d in range(n_dims)]
    names = [str(name) for name in dim_names]
    if len(names) != n_dims or len(set(names)) != n_dims:
        raise ValueError(f"Expected {n_dims} distinct dim_names, got {names}")
    return names


def export_prediction_json(prediction: Prediction | PosePrediction, path: str | os.PathLike,
                           duration: float | None = None, dim_names=None) -> Path:
    """Write a predicted trajectory (mean, std per step and dimension, uncertainty, context) as
    JSON for a robot controller; see :func:`prediction_to_dict` for the keys."""
    description = prediction_to_dict(prediction, duration, dim_names)
    path = Path(path)
    path.write_text(json.dumps(description, indent=1, allow_nan=False) + "\n")
    return path


def export_prediction_csv(prediction: Prediction | PosePrediction, path: str | os.PathLike,
                          duration: float | None = None, dim_names=None) -> Path:
    """Write a predicted trajectory as CSV, one row per step: ``step, phase[, time], <dims>,
    std_<dims>, uncertainty, c0..`` (see :mod:`teachable.io`; a pose's standard deviations
    are ``std_px, std_py, std_pz, std_rx, std_ry, std_rz [, std_gripper]``)."""
    description = prediction_to_dict(prediction, duration, dim_names)
    names = description["dims"]
    stds = description.get("std_dims", [f"std_{name}" for name in names])
    n_context = len(description["context"])
    header = (["step", "phase"] + (["time"] if duration is not None else []) + names
              + stds + ["uncertainty"] + [f"c{k}" for k in range(n_context)])
    path = Path(path)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        constant = ([repr(description["uncertainty"])]
                    + [repr(v) for v in description["context"]])
        for step in range(description["n_steps"]):
            times = [] if duration is None else [repr(description["time"][step])]
            writer.writerow([step, repr(description["phase"][step])] + times
                            + [repr(v) for v in description["mean"][step]]
                            + [repr(v) for v in description["std"][step]] + constant)
    return path
