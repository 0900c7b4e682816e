"""The vendored real demonstrations (``teachable/data/``): kinesthetic teaching on a Franka
Panda, positions (HelloWorld letters) and poses (RoboTasks9)."""

from __future__ import annotations

from importlib import resources

import numpy as np

from .pose import mean_orientation, sign_align
from .raw_demonstration import RawDemonstration

__all__ = ["real_tasks", "load_real_task"]

#: Dimension names of the vendored datasets (SOURCE.md) and how many leading dims are positions.
_REAL_DATASETS = {
    "helloworld_kinesthetic": (("x", "y"), 2),
    "robottasks9": (("px", "py", "pz", "qw", "qx", "qy", "qz"), 3),
}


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
