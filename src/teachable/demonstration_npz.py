"""Demonstrations in ``.npz`` / ``.npy`` files, read without pickle (the format is described in
:mod:`teachable.io`)."""

from __future__ import annotations

import os
import re
import zipfile
from pathlib import Path

import numpy as np

from ._config import array_header, npz_headers
from .pose_io import check_pose_rows, space_of_columns
from .raw_demonstration import RawDemonstration, check_collection, readable_file

__all__ = ["load_demonstrations_npz", "save_demonstrations_npz"]

_NPZ_KEY = re.compile(r"(trajectory|times)_(\d+)")
_KEYS = ("trajectories", "times", "contexts", "labels", "dim_names")


def load_demonstrations_npz(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from ``.npz`` (keys ``trajectories`` or ``trajectory_<i>``, optional
    ``times``/``times_<i>``, ``contexts``, ``labels``, ``dim_names``) or from a ``.npy`` array
    of shape (n_demos, n_samples, n_dims). Never unpickles.

    With ``dim_names`` ``px, py, pz, qw, qx, qy, qz [, gripper]`` the trajectories are poses:
    every quaternion must be finite and of unit norm (to 1 %), either sign, or the error names
    the demonstration and the sample.
    """
    path = readable_file(path)
    arrays = _read_arrays(path)
    indexed: dict[str, dict[int, np.ndarray]] = {"trajectory": {}, "times": {}}
    for key in list(arrays):
        if match := _NPZ_KEY.fullmatch(key):
            indexed[match.group(1)][int(match.group(2))] = arrays.pop(key)
    unknown = set(arrays) - set(_KEYS)
    if unknown:
        raise ValueError(f"Expected keys trajectories | trajectory_<i>, times | times_<i>, "
                         f"contexts, labels, dim_names in {path}, got unknown keys "
                         f"{sorted(unknown)}")
    trajectories = _trajectories(arrays, indexed["trajectory"], path)
    n = len(trajectories)
    if n == 0:
        raise ValueError(f"Expected at least one demonstration in {path}, got none")
    times = _times(arrays, indexed["times"], n, path)
    contexts = ([None] * n if "contexts" not in arrays
                else list(_per_demonstration(arrays["contexts"], "contexts",
                                             "(n_demos, n_context_dims)", 1, path)))
    labels = ([str(v) for v in np.asarray(arrays["labels"]).ravel()] if "labels" in arrays
              else [str(i) for i in range(n)])
    for name, values in (("times", times), ("contexts", contexts), ("labels", labels)):
        if len(values) != n:
            raise ValueError(f"Expected {name} for {n} demonstrations in {path}, got "
                             f"{len(values)}")
    dim_names = _dim_names(arrays, path)
    demonstrations = []
    for i in range(n):
        try:
            if space_of_columns(dim_names) is not None:
                check_pose_rows(np.asarray(trajectories[i]), lambda s: f"sample {s}")
            demonstrations.append(RawDemonstration(trajectories[i], contexts[i], times[i],
                                                   labels[i], dim_names))
        except ValueError as error:
            raise ValueError(f"demonstration {i} of {path}: {error}") from None
    return demonstrations


def _trajectories(arrays: dict, indexed: dict[int, np.ndarray], path: Path) -> list:
    if "trajectories" not in arrays:
        return _indexed(indexed, "trajectory", path)
    if indexed:
        raise ValueError(f"Expected either 'trajectories' or 'trajectory_<i>' in {path}, "
                         f"got both")
    stacked = np.asarray(arrays["trajectories"])
    if stacked.ndim != 3:
        raise ValueError(f"Expected trajectories with shape (n_demos, n_samples, n_dims) in "
                         f"{path}, got {stacked.shape}")
    return list(stacked)


def _times(arrays: dict, indexed: dict[int, np.ndarray], n: int, path: Path) -> list:
    if "times" in arrays:
        if indexed:
            raise ValueError(f"Expected either 'times' or 'times_<i>' in {path}, got both")
        return list(_per_demonstration(arrays["times"], "times", "(n_demos, n_samples)", 2,
                                       path))
    return _indexed(indexed, "times", path) if indexed else [None] * n


def _per_demonstration(values, name: str, shape: str, ndim: int, path: Path) -> np.ndarray:
    """``values`` (the file's ``contexts`` or ``times``) as an array of one row per
    demonstration, at least ``ndim``-dimensional, or a ValueError naming ``name``."""
    values = np.asarray(values)
    if values.ndim < ndim:
        raise ValueError(f"Expected {name} with shape {shape}, one row per demonstration, in "
                         f"{path}, got shape {values.shape}")
    return values


def _dim_names(arrays: dict, path: Path) -> tuple[str, ...] | None:
    if "dim_names" not in arrays:
        return None
    names = np.asarray(arrays["dim_names"])
    if names.ndim != 1 or names.dtype.kind != "U":
        raise ValueError(f"Expected dim_names as a 1-D array of strings in {path}, got "
                         f"{names.dtype} of shape {names.shape}")
    return tuple(str(name) for name in names)


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file by name, or of an ``.npy`` file as ``trajectories``; every
    header is checked (:func:`teachable._config.array_header`) before an array is read."""
    try:
        zipped = zipfile.is_zipfile(path)
        if not zipped:
            with path.open("rb") as handle:
                if handle.read(2) == b"PK":     # how a zip archive's records start
                    raise ValueError("it starts like an .npz (zip) archive but is not a "
                                     "complete one: the file is damaged or truncated")
        if zipped:
            with zipfile.ZipFile(path) as archive:
                npz_headers(archive, str(path))
        else:
            with path.open("rb") as handle:
                array_header(handle, "the array", path.stat().st_size)
        loaded = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(f"Expected an .npz or .npy file of demonstrations, could not read "
                         f"{path}: {error}") from None
    if isinstance(loaded, np.ndarray):
        return {"trajectories": loaded}
    try:
        with loaded:
            return {key: loaded[key] for key in loaded.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(f"Expected numeric arrays in {path}: {error}") from None


def _indexed(arrays: dict[int, np.ndarray], name: str, path) -> list[np.ndarray]:
    if sorted(arrays) != list(range(len(arrays))) or not arrays:
        raise ValueError(f"Expected keys {name}_0 .. {name}_<n-1> in {path}, got indices "
                         f"{sorted(arrays)}")
    return [arrays[i] for i in range(len(arrays))]


def save_demonstrations_npz(demonstrations, path: str | os.PathLike) -> Path:
    """Write demonstrations in the ``.npz`` format :func:`load_demonstrations_npz` reads
    (``trajectory_<i>`` keys, so lengths may differ; ``dim_names`` when every demonstration
    names its dimensions alike)."""
    demonstrations = check_collection(demonstrations)
    arrays = {f"trajectory_{i}": d.trajectory for i, d in enumerate(demonstrations)}
    if demonstrations[0].times is not None:
        arrays.update({f"times_{i}": d.times for i, d in enumerate(demonstrations)})
    if demonstrations[0].context is not None:
        arrays["contexts"] = np.array([d.context for d in demonstrations])
    arrays["labels"] = np.array([d.label or str(i) for i, d in enumerate(demonstrations)])
    names = {d.dim_names for d in demonstrations}
    if len(names) == 1 and (shared := names.pop()) is not None:
        arrays["dim_names"] = np.array(shared, dtype=str)
    path = Path(path)
    with path.open("wb") as handle:
        np.savez(handle, **arrays)
    return path
