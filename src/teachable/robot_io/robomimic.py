"""Demonstrations from a robomimic HDF5 file, read with ``h5py``.

The layout::

    data                      attrs: env_args (JSON; env_kwargs.control_freq in Hz)
    data/demo_0/obs/robot0_eef_pos     (T, 3)
    data/demo_0/obs/robot0_eef_quat    (T, 4)   (x, y, z, w, robosuite's order)
    data/demo_0/actions                (T, A)
    data/demo_1/...

One demonstration per ``demo_N`` (in the order of N): the named arrays side by side; a name is
looked up under ``obs/`` first, then in the demo group itself (``actions``). robomimic stores no
time stamps: samples are ``1 / control_freq`` apart when ``env_args`` says so (or ``rate`` is
given), else they carry no times (equally spaced in phase).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np

from ..io import RawDemonstration
from ._samples import check_finite_samples, require

__all__ = ["read_robomimic"]

_DEMO = re.compile(r"demo_(\d+)")


def read_robomimic(path: str | os.PathLike, keys=("robot0_eef_pos",), *, context_keys=None,
                   rate: float | None = None, demos=None) -> list[RawDemonstration]:
    """Read one demonstration per ``data/demo_N`` of a robomimic HDF5 file.

    Parameters
    ----------
    path : path
    keys : sequence of str
        Arrays that make the trajectory (``obs/<key>`` or ``<key>``), each (T,) or (T, d),
        concatenated in this order.
    context_keys : sequence of str, optional
        Arrays whose first sample is the context (e.g. ``object``); default none.
    rate : float, optional
        Samples per second (default: ``control_freq`` from ``env_args``, else no times).
    demos : sequence of str, optional
        Which groups (e.g. ``["demo_3"]``; default all).

    Returns
    -------
    list of RawDemonstration
        Labels ``demo_N``, ``dim_names`` ``<key>_<i>``.
    """
    h5py = require("h5py")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Expected a robomimic HDF5 file at {path}, got no such file")
    try:
        with h5py.File(path, "r") as handle:
            return _read(handle, path, list(keys), list(context_keys or []), rate, demos)
    except OSError as error:
        raise ValueError(f"Expected a readable HDF5 file at {path}, could not read it "
                         f"({error}); is it truncated?") from None


def _read(handle, path: Path, keys: list[str], context_keys: list[str], rate, demos):
    if "data" not in handle:
        raise ValueError(f"Expected a 'data' group in {path}, got {sorted(handle)}")
    data = handle["data"]
    found = sorted((name for name in data if _DEMO.fullmatch(name)),
                   key=lambda name: int(name[5:]))
    names = found if demos is None else [str(d) for d in demos]
    unknown = [name for name in names if name not in found]
    if unknown or not names:
        raise ValueError(f"Expected demonstration groups {unknown or 'demo_N'} in {path}, got "
                         f"{found}")
    rate = _rate(data, path) if rate is None else float(rate)
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"Expected a positive rate (samples per second), got {rate}")
    demonstrations = []
    for name in names:
        what = f"{name} of {path}"
        parts = [_array(data[name], key, what) for key in keys]
        lengths = {part.shape[0] for part in parts}
        if len(lengths) != 1:
            raise ValueError(f"Expected arrays {keys} of one length in {what}, got lengths "
                             f"{[p.shape[0] for p in parts]}")
        trajectory = np.column_stack(parts)
        dim_names = tuple(f"{key}_{i}" for key, part in zip(keys, parts, strict=True)
                          for i in range(part.shape[1]))
        steps = np.arange(trajectory.shape[0])
        check_finite_samples(trajectory, dim_names, steps, what)
        context = (np.concatenate([_array(data[name], key, what)[0] for key in context_keys])
                   if context_keys else None)
        if context is not None:
            check_finite_samples(context[None], [f"context {context_keys}"] * context.size,
                                 steps[:1], what)
        times = None if rate is None else steps / rate
        demonstrations.append(RawDemonstration(trajectory, context, times, name, dim_names))
    return demonstrations


def _array(group, key: str, what: str) -> np.ndarray:
    for candidate in (f"obs/{key}", key):
        if candidate in group:
            array = np.asarray(group[candidate][()], dtype=float)
            if array.ndim == 1:
                array = array[:, None]
            if array.ndim != 2:
                raise ValueError(f"Expected {candidate} of {what} with shape (T,) or (T, d), "
                                 f"got {array.shape}")
            return array
    observed = sorted(group["obs"]) if "obs" in group else []
    raise ValueError(f"Expected an array {key!r} (obs/{key} or {key}) in {what}, got "
                     f"observations {observed} and {sorted(group)}")


def _rate(data, path: Path) -> float | None:
    """``control_freq`` from the ``env_args`` attribute, if it is there."""
    text = data.attrs.get("env_args")
    if text is None:
        return None
    try:
        frequency = json.loads(text).get("env_kwargs", {}).get("control_freq")
    except (ValueError, AttributeError):
        raise ValueError(f"Expected env_args of {path} to be a JSON object, got "
                         f"{str(text)[:80]!r}") from None
    return None if frequency is None else float(frequency)
