"""Demonstrations from a LeRobot dataset on disk, read with ``pyarrow`` (no torch, no hub).

The layout (LeRobot's v3; v2's one-file-per-episode layout reads the same way)::

    meta/info.json                       {"codebase_version", "fps", "features": {name:
                                           {"dtype", "shape", "names"}}, ...}
    data/chunk-000/file-000.parquet      one row per frame: the features' columns,
                                           "timestamp", "frame_index", "episode_index", ...

One demonstration per episode: the named feature columns side by side (a vector feature gives
one dimension per entry, named from ``names`` in ``info.json``), ``timestamp`` as the time
stamps (seconds, from the episode's first frame), rows in file order.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..io import RawDemonstration
from ._samples import check_finite_samples, check_increasing, require

__all__ = ["read_lerobot"]


def read_lerobot(root: str | os.PathLike, columns=("observation.state",), *,
                 context_columns=None, episodes=None) -> list[RawDemonstration]:
    """Read one demonstration per episode of a LeRobot dataset.

    Parameters
    ----------
    root : path
        The dataset's folder (holding ``meta/info.json`` and ``data/``).
    columns : sequence of str
        Features that make the trajectory, e.g. ``["observation.state"]`` or
        ``["action"]``; their entries are concatenated in this order.
    context_columns : sequence of str, optional
        Features whose value at the episode's first frame is the context (e.g. an object
        pose); default: none (the caller chooses, e.g. the start or end sample).
    episodes : sequence of int, optional
        Which episodes (default all, in index order).

    Returns
    -------
    list of RawDemonstration
        Labels ``episode_<i>``, ``times`` from ``timestamp``, ``dim_names`` from ``info.json``.
    """
    root = Path(root)
    features = _features(root)
    columns, context_columns = list(columns), list(context_columns or [])
    for name in columns + context_columns:
        if name not in features:
            raise ValueError(f"Expected a feature named {name!r} in {root / 'meta/info.json'}, "
                             f"got {sorted(features)}")
    table = _read_frames(root, columns + context_columns)
    index = table["episode_index"].astype(np.int64)
    present = np.unique(index)
    wanted = present if episodes is None else [int(e) for e in episodes]
    unknown = sorted(set(wanted) - set(present.tolist()))
    if unknown:
        raise ValueError(f"Expected episodes {unknown} in {root}, got episodes "
                         f"{present.tolist()}")
    named = [(column, n) for column in columns
             for n in _dim_names(column, features[column], table[column].shape[1])]
    names = tuple(n for _, n in named)
    if len(set(names)) != len(names):       # two features share entry names
        names = tuple(f"{column}.{n}" for column, n in named)
    demonstrations = []
    for episode in wanted:
        rows = np.flatnonzero(index == episode)
        what = f"episode {episode} of {root}"
        if rows.size < 2:
            raise ValueError(f"Expected at least 2 frames in {what}, got {rows.size}")
        stamps = table["timestamp"][rows, 0]
        check_increasing(stamps, f"the timestamp column of {what}")
        trajectory = np.column_stack([table[column][rows] for column in columns])
        check_finite_samples(trajectory, names, stamps, what)
        context = None
        if context_columns:
            context = np.concatenate([table[column][rows[0]] for column in context_columns])
            check_finite_samples(context[None], [f"context {context_columns}"] * context.size,
                                 stamps[:1], what)
        demonstrations.append(RawDemonstration(trajectory, context, stamps - stamps[0],
                                               f"episode_{episode}", names))
    return demonstrations


def _features(root: Path) -> dict:
    info_path = root / "meta" / "info.json"
    try:
        info = json.loads(info_path.read_text())
        features = info["features"]
        if not isinstance(features, dict):
            raise TypeError("'features' is not an object")
    except FileNotFoundError:
        raise ValueError(f"Expected a LeRobot dataset with meta/info.json at {root}, got no "
                         f"such file") from None
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"Expected LeRobot's info.json with a 'features' object at "
                         f"{info_path}, could not read it ({type(error).__name__}: "
                         f"{error})") from None
    return features


def _read_frames(root: Path, columns: list[str]) -> dict[str, np.ndarray]:
    """The wanted columns of every data file, as float arrays (n_frames, width)."""
    parquet = require("pyarrow.parquet")
    pyarrow = require("pyarrow")
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        raise ValueError(f"Expected Parquet episode files under {root / 'data'}, got none")
    wanted = list(dict.fromkeys(columns + ["timestamp", "episode_index"]))
    parts: dict[str, list[np.ndarray]] = {name: [] for name in wanted}
    for file in files:
        try:
            table = parquet.read_table(file, columns=wanted)
        except (pyarrow.ArrowException, OSError) as error:
            raise ValueError(f"Expected a readable Parquet file with columns {wanted} at "
                             f"{file}, could not read it ({type(error).__name__}: {error}); is "
                             f"it truncated?") from None
        for name in wanted:
            parts[name].append(_as_matrix(table.column(name), name, file))
    return {name: np.concatenate(chunks) for name, chunks in parts.items()}


def _as_matrix(column, name: str, file: Path) -> np.ndarray:
    """A scalar or list column as floats, shape (n_rows, width)."""
    pyarrow = require("pyarrow")
    column = column.combine_chunks()
    if pyarrow.types.is_list(column.type) or pyarrow.types.is_fixed_size_list(
            column.type) or pyarrow.types.is_large_list(column.type):
        lengths = np.asarray(column.value_lengths().fill_null(-1))
        if column.null_count or lengths.size and np.any(lengths != lengths[0]):
            raise ValueError(f"Expected column {name!r} of {file} with one value of one length "
                             f"per frame, got lengths {sorted(set(lengths.tolist()))}")
        width = int(lengths[0]) if lengths.size else 0
        values = np.asarray(column.flatten().to_numpy(zero_copy_only=False), dtype=float)
        return values.reshape(len(column), width)
    if column.null_count:
        raise ValueError(f"Expected a value on every frame in column {name!r} of {file}, got "
                         f"{column.null_count} missing")
    return np.asarray(column.to_numpy(zero_copy_only=False), dtype=float)[:, None]


def _dim_names(column: str, feature: dict, width: int) -> list[str]:
    """The names of a feature's entries from ``info.json`` (a list, or a dict holding one), else
    ``<feature>_<i>``."""
    names = feature.get("names") if isinstance(feature, dict) else None
    if isinstance(names, dict):
        names = next((v for v in names.values() if isinstance(v, list)), None)
    if isinstance(names, list) and len(names) == width and all(isinstance(n, str)
                                                              for n in names):
        return names
    return [f"{column}_{i}" for i in range(width)]
