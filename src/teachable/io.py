"""Import and export: demonstrations from CSV / NPZ, predictions to CSV / JSON, and the vendored
real demonstrations (``teachable/data/``).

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
    so a prediction written by ``teachable export`` reads back as a demonstration.
Demonstrations, NPZ
    ``trajectories`` (n_demos, n_samples, D) when all have the same length, or ``trajectory_0``,
    ``trajectory_1``, ... each (n_samples_i, D); optional ``times`` (n_demos, n_samples) or
    ``times_0``, ...; optional ``contexts`` (n_demos, K); optional ``labels`` (n_demos,) strings.
    A ``.npy`` file holding one (n_demos, n_samples, D) array (like the vendored data) works too.
    Read without pickle.
Predictions, CSV
    One row per phase step: ``step, phase[, time], x0 .. x{D-1}, std_x0 .. std_x{D-1},
    uncertainty, c0 .. c{K-1}`` (the last two are the same on every row, so that each row is
    self-contained for a controller that streams the file). ``time = phase * duration`` when a
    duration is given. Other dimension names than ``x0 ..`` can be passed.
Predictions, JSON
    ``{"format": "teachable.prediction", "format_version": 1, "context": [K], "uncertainty": u,
    "weight_variance": s2, "n_steps": T, "n_dims": D, "dims": [D names], "duration": float or
    null, "phase": [T], "time": [T] or null, "mean": [T][D], "std": [T][D]}``.
"""

from __future__ import annotations

import csv
import json
import os
import re
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ._config import array_header, npz_headers
from ._validation import check_context, check_positive, check_times, check_trajectory
from .basis import phase as phase_grid
from .skill import Prediction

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

PREDICTION_FORMAT_VERSION = 1

#: Dimension names of the vendored datasets (SOURCE.md) and how many leading dims are positions.
_REAL_DATASETS = {
    "helloworld_kinesthetic": (("x", "y"), 2),
    "robottasks9": (("px", "py", "pz", "qw", "qx", "qy", "qz"), 3),
}


@dataclass(frozen=True)
class RawDemonstration:
    """A demonstration as recorded (before resampling onto a skill's phase).

    Attributes
    ----------
    trajectory : ndarray, shape (n_samples, n_dims)
    context : ndarray, shape (n_context_dims,), or None
        None when the file has no context; choose one (e.g. :meth:`start`) before recording.
    times : ndarray, shape (n_samples,), or None
    label : str
    dim_names : tuple of str, or None
    """

    trajectory: np.ndarray = field(repr=False)
    context: np.ndarray | None = None
    times: np.ndarray | None = field(default=None, repr=False)
    label: str = ""
    dim_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        trajectory = check_trajectory(self.trajectory)
        object.__setattr__(self, "trajectory", trajectory)
        if self.context is not None:
            object.__setattr__(self, "context", check_context(self.context))
        if self.times is not None:
            object.__setattr__(self, "times", check_times(self.times, trajectory.shape[0]))
        if self.dim_names is not None and len(self.dim_names) != trajectory.shape[1]:
            raise ValueError(f"Expected {trajectory.shape[1]} dim_names, got "
                             f"{len(self.dim_names)}")

    @property
    def n_samples(self) -> int:
        return self.trajectory.shape[0]

    @property
    def n_dims(self) -> int:
        return self.trajectory.shape[1]

    def start(self, n_dims: int | None = None) -> np.ndarray:
        """The first sample (its first ``n_dims`` dimensions), e.g. as a context."""
        return self.trajectory[0, :n_dims].copy()

    def end(self, n_dims: int | None = None) -> np.ndarray:
        """The last sample (its first ``n_dims`` dimensions), e.g. the goal as a context."""
        return self.trajectory[-1, :n_dims].copy()


# ---------------------------------------------------------------------------- CSV
_X = re.compile(r"x(\d+)")
_C = re.compile(r"c(\d+)")


def _numbered(header: list[str], pattern: re.Pattern, prefix: str, path) -> list[int]:
    found = {int(m.group(1)): i for i, name in enumerate(header)
             if (m := pattern.fullmatch(name))}
    if sorted(found) != list(range(len(found))):
        raise ValueError(f"Expected columns {prefix}0 .. {prefix}{len(found) - 1} in {path}, got "
                         f"{[f'{prefix}{k}' for k in sorted(found)]}")
    return [found[k] for k in range(len(found))]


#: Columns of a named-column CSV (e.g. ``teachable export``'s) that are not trajectory dims.
_NOT_DIMS = ("demo", "t", "time", "step", "phase", "uncertainty")


def _named_columns(header: list[str], c_columns: list[int]) -> list[int]:
    """The trajectory columns of a CSV that names them as its data do (``px, py, pz``...):
    every column but ``demo, t | time, step, phase, uncertainty``, ``c0..`` and the
    ``std_<dim>`` of a dimension present."""
    return [i for i, name in enumerate(header)
            if name and name not in _NOT_DIMS and i not in c_columns
            and not (name.startswith("std_") and name[4:] in header)]


def load_demonstrations_csv(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from a CSV file (columns ``demo, [t,] x0.., [c0..]``, or named
    dimensions; see the module docstring).

    Returns
    -------
    demonstrations : list of RawDemonstration
        In the order of the file; ``context`` is None when there are no ``c`` columns.
    """
    path = _readable_file(path)
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        try:
            return _read_csv_rows(reader, path)
        except csv.Error as error:
            raise ValueError(f"Expected a CSV file of demonstrations, got {path}, which the "
                             f"CSV reader refuses on line {reader.line_num}: {error}") from None


def _readable_file(path: str | os.PathLike) -> Path:
    """``path`` as a Path, or a ValueError if it is a folder (a missing file is the open's
    FileNotFoundError)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"Expected a file of demonstrations, got {path}, which is a folder")
    return path


def _csv_columns(header: list[str], path: Path):
    """The ``demo`` column's position (None: one demonstration named after the file), the
    time column's (None if absent), the trajectory and the ``c`` columns', and the dimension
    names (None for ``x0..``), of a CSV header row."""
    x_columns = _numbered(header, _X, "x", path)
    c_columns = _numbered(header, _C, "c", path)
    named = [] if x_columns else _named_columns(header, c_columns)
    if "demo" not in header and not named:
        raise ValueError(f"Expected a header row with a 'demo' column in {path}, got "
                         f"{header}")
    if not x_columns and not named:
        raise ValueError(f"Expected trajectory columns x0 .. x{{D-1}} (or named ones, e.g. "
                         f"px, py, pz) in {path}, got {header}")
    known = ({"demo", "t"} | {header[i] for i in x_columns + c_columns} if x_columns
             else set(header))
    unknown = [name for name in header if name not in known]
    if unknown or len(set(header)) != len(header):
        raise ValueError(f"Expected only the columns demo, t, x0.., c0.. in {path}, got "
                         f"unknown or repeated columns {unknown or header}")
    dim_names = tuple(header[i] for i in named) if named else None
    time_name = "t" if "t" in header or not named else "time"
    t_column = header.index(time_name) if time_name in header else None
    demo_column = header.index("demo") if "demo" in header else None
    return demo_column, t_column, x_columns or named, c_columns, dim_names


def _read_csv_rows(reader, path: Path) -> list[RawDemonstration]:
    """The demonstrations of a CSV file's rows (see :func:`load_demonstrations_csv`)."""
    header = [name.strip() for name in next(reader, [])]
    demo_column, t_column, x_columns, c_columns, dim_names = _csv_columns(header, path)
    groups: dict[str, dict] = {}
    current = None
    for line_number, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"Expected {len(header)} values on line {line_number} of "
                             f"{path}, got {len(row)}")
        label = path.stem if demo_column is None else row[demo_column].strip()
        if label != current and label in groups:
            raise ValueError(f"Expected the rows of demo {label!r} to be contiguous in "
                             f"{path}, but it appears again on line {line_number}")
        current = label
        group = groups.setdefault(label, {"x": [], "t": [], "c": None, "line": line_number})

        def number(column: int, line_number: int = line_number, row: list = row) -> float:
            try:
                return float(row[column])
            except ValueError:
                raise ValueError(f"Expected a number in column {header[column]!r} on line "
                                 f"{line_number} of {path}, got {row[column]!r}") from None

        group["x"].append([number(i) for i in x_columns])
        if t_column is not None:
            group["t"].append(number(t_column))
        if c_columns:
            context = [number(i) for i in c_columns]
            if group["c"] is None:
                group["c"] = context
            elif context != group["c"]:
                raise ValueError(f"Expected the same context on every row of demo "
                                 f"{label!r} in {path}, got {context} on line "
                                 f"{line_number} after {group['c']}")
    if not groups:
        raise ValueError(f"Expected at least one demonstration in {path}, got none")
    demonstrations = []
    for label, group in groups.items():
        try:
            demonstrations.append(RawDemonstration(
                trajectory=np.array(group["x"]), label=label,
                context=None if group["c"] is None else np.array(group["c"]),
                times=np.array(group["t"]) if t_column is not None else None,
                dim_names=dim_names))
        except ValueError as error:
            raise ValueError(f"demo {label!r} (from line {group['line']} of {path}): "
                             f"{error}") from None
    return demonstrations


def save_demonstrations_csv(demonstrations, path: str | os.PathLike) -> Path:
    """Write demonstrations in the CSV format :func:`load_demonstrations_csv` reads.

    All must have the same number of dimensions, and all or none a context / time stamps.
    Labels default to the position in the list.
    """
    demonstrations = _check_collection(demonstrations)
    n_dims = demonstrations[0].n_dims
    with_times = demonstrations[0].times is not None
    n_context = None if demonstrations[0].context is None else demonstrations[0].context.size
    header = (["demo"] + (["t"] if with_times else []) + [f"x{d}" for d in range(n_dims)]
              + [f"c{k}" for k in range(n_context or 0)])
    path = Path(path)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for index, demo in enumerate(demonstrations):
            label = demo.label or str(index)
            context = [] if demo.context is None else [repr(float(v)) for v in demo.context]
            for step in range(demo.n_samples):
                writer.writerow([label] + ([repr(float(demo.times[step]))] if with_times else [])
                                + [repr(float(v)) for v in demo.trajectory[step]] + context)
    return path


def _check_collection(demonstrations) -> list[RawDemonstration]:
    demonstrations = list(demonstrations)
    if not demonstrations or not all(isinstance(d, RawDemonstration) for d in demonstrations):
        raise ValueError("Expected a non-empty list of RawDemonstration")
    first = demonstrations[0]
    for demo in demonstrations:
        if demo.n_dims != first.n_dims:
            raise ValueError(f"Expected every trajectory with {first.n_dims} dims, got "
                             f"{demo.n_dims} ({demo.label!r})")
        if (demo.times is None) != (first.times is None):
            raise ValueError("Expected times for all demonstrations or for none")
        if (demo.context is None) != (first.context is None) or (
                demo.context is not None and demo.context.size != first.context.size):
            raise ValueError("Expected contexts of one size for all demonstrations or none")
    return demonstrations


# ---------------------------------------------------------------------------- NPZ
_NPZ_KEY = re.compile(r"(trajectory|times)_(\d+)")


def load_demonstrations_npz(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from ``.npz`` (keys ``trajectories`` or ``trajectory_<i>``, optional
    ``times``/``times_<i>``, ``contexts``, ``labels``) or from a ``.npy`` array of shape
    (n_demos, n_samples, n_dims). Never unpickles."""
    path = _readable_file(path)
    arrays = _read_arrays(path)
    indexed: dict[str, dict[int, np.ndarray]] = {"trajectory": {}, "times": {}}
    for key in list(arrays):
        if match := _NPZ_KEY.fullmatch(key):
            indexed[match.group(1)][int(match.group(2))] = arrays.pop(key)
    unknown = set(arrays) - {"trajectories", "times", "contexts", "labels"}
    if unknown:
        raise ValueError(f"Expected keys trajectories | trajectory_<i>, times | times_<i>, "
                         f"contexts, labels in {path}, got unknown keys {sorted(unknown)}")
    if "trajectories" in arrays:
        if indexed["trajectory"]:
            raise ValueError(f"Expected either 'trajectories' or 'trajectory_<i>' in {path}, "
                             f"got both")
        stacked = np.asarray(arrays["trajectories"])
        if stacked.ndim != 3:
            raise ValueError(f"Expected trajectories with shape (n_demos, n_samples, n_dims) in "
                             f"{path}, got {stacked.shape}")
        trajectories = list(stacked)
    else:
        trajectories = _indexed(indexed["trajectory"], "trajectory", path)
    n = len(trajectories)
    if "times" in arrays:
        if indexed["times"]:
            raise ValueError(f"Expected either 'times' or 'times_<i>' in {path}, got both")
        times = list(np.asarray(arrays["times"]))
    elif indexed["times"]:
        times = _indexed(indexed["times"], "times", path)
    else:
        times = [None] * n
    contexts = list(np.asarray(arrays["contexts"])) if "contexts" in arrays else [None] * n
    labels = ([str(v) for v in np.asarray(arrays["labels"]).ravel()] if "labels" in arrays
              else [str(i) for i in range(n)])
    for name, values in (("times", times), ("contexts", contexts), ("labels", labels)):
        if len(values) != n:
            raise ValueError(f"Expected {name} for {n} demonstrations in {path}, got "
                             f"{len(values)}")
    demonstrations = []
    for i in range(n):
        try:
            demonstrations.append(RawDemonstration(trajectories[i], contexts[i], times[i],
                                                   labels[i]))
        except ValueError as error:
            raise ValueError(f"demonstration {i} of {path}: {error}") from None
    return demonstrations


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file by name, or of an ``.npy`` file as ``trajectories``; every
    header is checked (:func:`teachable._config.array_header`) before an array is read."""
    try:
        if zipfile.is_zipfile(path):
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
    (``trajectory_<i>`` keys, so lengths may differ)."""
    demonstrations = _check_collection(demonstrations)
    arrays = {f"trajectory_{i}": d.trajectory for i, d in enumerate(demonstrations)}
    if demonstrations[0].times is not None:
        arrays.update({f"times_{i}": d.times for i, d in enumerate(demonstrations)})
    if demonstrations[0].context is not None:
        arrays["contexts"] = np.array([d.context for d in demonstrations])
    arrays["labels"] = np.array([d.label or str(i) for i, d in enumerate(demonstrations)])
    path = Path(path)
    with path.open("wb") as handle:
        np.savez(handle, **arrays)
    return path


def load_demonstrations(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from ``.csv``, ``.npz`` or ``.npy`` (chosen by the suffix)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return load_demonstrations_csv(path)
    if suffix in (".npz", ".npy"):
        return load_demonstrations_npz(path)
    raise ValueError(f"Expected a .csv, .npz or .npy file of demonstrations, got {path}")


# ---------------------------------------------------------------------------- predictions
def prediction_to_dict(prediction: Prediction, duration: float | None = None,
                       dim_names=None) -> dict:
    """The JSON-able description of a prediction written by :func:`export_prediction_json`.

    Parameters
    ----------
    prediction : Prediction
    duration : float, optional
        Seconds the movement should take; adds ``time = phase * duration``.
    dim_names : sequence of str, optional
        Names of the dimensions (default ``x0 .. x{D-1}``).
    """
    if not isinstance(prediction, Prediction):
        raise ValueError(f"Expected a Prediction (from Skill.predict), got "
                         f"{type(prediction).__name__}")
    n_steps, n_dims = prediction.mean.shape
    names = _dim_names(dim_names, n_dims)
    phase = phase_grid(n_steps)  # the skill's phase grid
    duration = None if duration is None else check_positive(duration, "duration")
    return {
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
        "mean": prediction.mean.tolist(),
        "std": prediction.std.tolist(),
    }


def _dim_names(dim_names, n_dims: int) -> list[str]:
    if dim_names is None:
        return [f"x{d}" for d in range(n_dims)]
    names = [str(name) for name in dim_names]
    if len(names) != n_dims or len(set(names)) != n_dims:
        raise ValueError(f"Expected {n_dims} distinct dim_names, got {names}")
    return names


def export_prediction_json(prediction: Prediction, path: str | os.PathLike,
                           duration: float | None = None, dim_names=None) -> Path:
    """Write a predicted trajectory (mean, std per step and dimension, uncertainty, context) as
    JSON for a robot controller; see :func:`prediction_to_dict` for the keys."""
    description = prediction_to_dict(prediction, duration, dim_names)
    path = Path(path)
    path.write_text(json.dumps(description, indent=1, allow_nan=False) + "\n")
    return path


def export_prediction_csv(prediction: Prediction, path: str | os.PathLike,
                          duration: float | None = None, dim_names=None) -> Path:
    """Write a predicted trajectory as CSV, one row per step: ``step, phase[, time], <dims>,
    std_<dims>, uncertainty, c0..`` (see the module docstring)."""
    description = prediction_to_dict(prediction, duration, dim_names)
    names = description["dims"]
    n_context = len(description["context"])
    header = (["step", "phase"] + (["time"] if duration is not None else []) + names
              + [f"std_{name}" for name in names] + ["uncertainty"]
              + [f"c{k}" for k in range(n_context)])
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


# ---------------------------------------------------------------------------- real data
def _data_root():
    return resources.files("teachable") / "data"


def real_tasks() -> list[str]:
    """Names of the vendored real tasks, ``"<dataset>/<task>"`` (e.g. ``"robottasks9/scoop"``)."""
    names = []
    for dataset in sorted(_REAL_DATASETS):
        folder = _data_root() / dataset
        names += sorted(f"{dataset}/{entry.name[:-4]}" for entry in folder.iterdir()
                        if entry.name.endswith(".npy"))
    return names


def _aligned_pose(trajectory: np.ndarray) -> np.ndarray:
    """A pose path with unit quaternions, sign-aligned along it and towards its mean."""
    from .pose import mean_orientation, sign_align

    aligned = trajectory.copy()
    aligned[:, 3:7] = sign_align(trajectory[:, 3:7], mean_orientation(trajectory[:, 3:7]))
    return aligned


def load_real_task(name: str, *, context: str = "start", positions_only: bool = False,
                   space: str | None = None) -> list[RawDemonstration]:
    """Demonstrations of a vendored real task (kinesthetic teaching on a Franka Panda).

    Parameters
    ----------
    name : str
        ``"<dataset>/<task>"`` from :func:`real_tasks`, or just ``"<task>"`` (``"scoop"``,
        ``"h"``).
    context : {"start", "none"}
        "start" (default): the start position (x, y or px, py, pz), which is what varies
        between the demonstrations of a task (they all end at the same point).
    positions_only : bool
        Keep only the position dimensions (drop the quaternion of ``robottasks9``).
    space : {"position", "pose"}, optional
        "position": as ``positions_only``; "pose" (``robottasks9``): the quaternions
        renormalized and sign-aligned per demonstration (:func:`teachable.pose.sign_align`:
        continuous along the path, ``qw`` of the path's mean orientation >= 0), for
        ``Skill(space="pose")``. Default: the stored columns as they are.

    Returns
    -------
    demonstrations : list of RawDemonstration
        Each (1000, D) with ``dim_names``; no time stamps (the data have none: a phase in [0, 1]).

    Notes
    -----
    Units are not documented upstream; they look like centimetres. See the dataset's
    ``SOURCE.md`` (in ``teachable/data/``) for the citation and the MIT license.
    """
    if context not in ("start", "none"):
        raise ValueError(f"Expected context 'start' or 'none', got {context!r}")
    available = real_tasks()
    matches = [full for full in available if name in (full, full.split("/", 1)[1])]
    if len(matches) != 1:
        raise ValueError(f"Expected a real task in {available}, got {name!r}")
    dataset, task = matches[0].split("/", 1)
    dim_names, n_position = _REAL_DATASETS[dataset]
    with (_data_root() / dataset / f"{task}.npy").open("rb") as handle:
        data = np.load(handle, allow_pickle=False)
    if space not in (None, "position", "pose"):
        raise ValueError(f"Expected space None, 'position' or 'pose', got {space!r}")
    if space == "pose":
        if len(dim_names) != 7:
            raise ValueError(f"Expected a task with orientations for space='pose', got "
                             f"{name!r} with dims {list(dim_names)}")
        data = np.array([_aligned_pose(trajectory) for trajectory in data])
    if positions_only or space == "position":
        data, dim_names = data[..., :n_position], dim_names[:n_position]
    return [RawDemonstration(trajectory=trajectory, label=f"{task}-{i}", dim_names=dim_names,
                             context=trajectory[0, :n_position] if context == "start" else None)
            for i, trajectory in enumerate(data)]
