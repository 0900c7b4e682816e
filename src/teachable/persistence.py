"""A skill's settings and files: :meth:`Skill.get_config`, :meth:`Skill.from_config`,
:meth:`Skill.save` and :meth:`Skill.load` (no pickle: a JSON header and numpy arrays).

The settings keep the hyperparameters as passed at the top level and, after a fit, the fitted
ones in use under ``"fitted"``; files and stores written before a key existed still load (every
new key has the old behaviour as its default).
"""

from __future__ import annotations

import errno
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from ._config import (
    check_fitted,
    check_skill_arrays,
    check_skill_config,
    check_skill_headers,
    parse_skill_config,
)
from ._validation import check_positive
from .gp.kernels import kernel_from_dict, kernel_to_dict

__all__ = ["FORMAT_VERSION", "skill_config", "skill_from_config", "fitted_settings",
           "restore_fitted", "save_skill", "load_skill"]

#: Version of the ``.npz`` skill file.
FORMAT_VERSION = 1


def skill_config(skill) -> dict:
    """The JSON-able settings of ``skill`` (see :meth:`Skill.get_config`)."""
    config = {
        "n_basis": skill.n_basis, "n_steps": skill.n_steps, "ridge": skill.ridge,
        "width": skill.encoder.width, "noise": skill.noise, "promp_noise": skill.promp_noise,
        "prior_mean": skill.prior_mean, "n_dims": skill.n_dims,
        "kernel": kernel_to_dict(skill.kernel),
        "weight_covariance": skill.weight_covariance, "normalize": skill.normalize,
        "context_phase": skill.context_phase, "pseudo_count": skill.pseudo_count,
    }
    if skill.prior_correlation:
        config["prior_correlation"] = skill.prior_correlation
    if skill.dim_names is not None:
        config["dim_names"] = list(skill.dim_names)
    if skill.space != "position":
        config["space"] = skill.space
        reference = skill.reference_orientation_
        config["reference_orientation"] = None if reference is None else reference.tolist()
    fitted = fitted_settings(skill)
    if fitted is not None:
        config["fitted"] = fitted
    return config


def fitted_settings(skill) -> dict | None:
    """The fitted hyperparameters in use (the ``"fitted"`` part of :func:`skill_config`:
    ``kernel_``, ``noise_``, ``promp_noise_``, ``pseudo_count_``, ``band_scale_`` and, when
    the fit is not trusted, ``untrusted_``), or None for a skill never fitted."""
    if not skill.fitted_:
        return None
    noise = skill.fitted_promp_noise_
    fitted = {"kernel_": kernel_to_dict(skill.kernel_), "noise_": skill.noise_,
              "promp_noise_": None if noise is None else noise.tolist(),
              "pseudo_count_": skill.pseudo_count_, "band_scale_": skill.band_scale_}
    if skill.untrusted_fit_:
        fitted["untrusted_"] = list(skill.untrusted_fit_)
    return fitted


def restore_fitted(skill, fitted: dict) -> None:
    """Use the fitted hyperparameters of :func:`fitted_settings` (checked, or ValueError naming
    the key) on ``skill`` and refactor it (a kernel matrix that is not positive definite is a
    ValueError and leaves the skill as it was)."""
    fitted = check_fitted(fitted)     # promp_noise_: a list of finite numbers >= 0
    promp_noise = (None if fitted.get("promp_noise_") is None
                   else np.array(fitted["promp_noise_"], dtype=float))
    skill.set_fitted(kernel_from_dict(fitted["kernel_"]), fitted["noise_"], promp_noise,
                     check_positive(fitted.get("pseudo_count_", skill.pseudo_count),
                                    "pseudo_count_"), fitted.get("untrusted_", ()),
                     check_positive(fitted.get("band_scale_", 1.0), "band_scale_"))


def skill_from_config(cls, config: dict):
    """An empty skill of class ``cls`` with the settings (and fitted hyperparameters) of
    :func:`skill_config`; a bad key, type or size is a ValueError naming it."""
    config = check_skill_config(config)
    kernel = kernel_from_dict(config.pop("kernel"))
    fitted = config.pop("fitted", None)
    skill = cls(kernel=kernel, **config)
    if fitted is not None:
        restore_fitted(skill, fitted)
    return skill


def save_skill(skill, path: str | Path) -> None:
    """Write ``skill`` to a ``.npz`` file: its settings and its demonstrations on the phase
    grid, in the skill's space (a pose skill's as poses), with their noise scales when any is
    not 1 (so older readers still read the rest)."""
    demonstrations = skill.demonstrations
    trajectories = (skill._frame.decode(np.array([d.trajectory for d in demonstrations]))
                    if demonstrations else np.zeros((0, skill.n_steps, 0)))
    arrays = {
        "config": np.array(json.dumps({"format_version": FORMAT_VERSION,
                                       **skill_config(skill)})),
        "contexts": skill.contexts,
        "trajectories": trajectories,
    }
    scales = np.array([d.noise_scale for d in demonstrations])
    if np.any(scales != 1.0):
        arrays["noise_scales"] = scales
    with Path(path).open("wb") as handle:
        np.savez(handle, **arrays)


def load_skill(cls, path: str | Path):
    """Read a skill written by :func:`save_skill`; the arrays' sizes are checked from their
    headers before anything is read.

    Raises
    ------
    TypeError
        If ``path`` is not a str or an os.PathLike.
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        Naming ``path``: it is a folder, not a skill file, or one whose settings or
        demonstrations the skill refuses.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"Expected path to be a str or an os.PathLike (a skill file written by "
                        f"Skill.save), got {path!r}")
    if Path(path).is_dir():
        raise ValueError(f"Expected a skill file written by Skill.save, got {path}, which is "
                         f"a folder")
    if not Path(path).exists():
        raise FileNotFoundError(errno.ENOENT, "Expected a skill file written by Skill.save, "
                                "got a path where no file exists", str(path))
    try:
        if not zipfile.is_zipfile(path):
            raise ValueError("it is not an .npz archive (a zip file)")
        with np.load(Path(path), allow_pickle=False) as data:
            shapes = check_skill_headers(data.zip, str(path))
            config = parse_skill_config(str(data["config"]), extra=("format_version",))
            check_skill_arrays(shapes, config)
            contexts = data["contexts"]
            trajectories = data["trajectories"]
            scales = (data["noise_scales"] if "noise_scales" in data.files
                      else np.ones(len(contexts)))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(f"Expected a skill file written by Skill.save, could not read "
                         f"{path}: {error}") from None
    version = config.pop("format_version", None)
    if version != FORMAT_VERSION:
        raise ValueError(f"Expected skill format version {FORMAT_VERSION} in {path}, got "
                         + ("none (the file's config has no 'format_version')" if version is None
                            else repr(version)))
    try:
        skill = skill_from_config(cls, config)
    except ValueError as error:
        raise ValueError(f"Expected a skill file written by Skill.save, got {path} whose "
                         f"settings the skill refuses: {error}") from None
    for index, (context, trajectory, scale) in enumerate(
            zip(contexts, trajectories, scales, strict=True)):
        try:
            skill.add_demonstration(context, trajectory, noise_scale=float(scale))
        except ValueError as error:
            raise ValueError(f"Expected a skill file written by Skill.save, got {path} whose "
                             f"demonstration {index} the skill refuses: {error}") from None
    return skill
