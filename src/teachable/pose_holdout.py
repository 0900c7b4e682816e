"""Leave one out on the real pose data: orientation and position of pose skills against baselines.

Each vendored RoboTasks9 task (:func:`teachable.io.load_real_task` with ``space="pose"``: 9
kinesthetic demonstrations on a Franka Panda) is split leave-one-out; the context is the start
position. Every method predicts the held-out pose path on the phase grid from the other eight:

* teachable's pose skills (``Skill(space="pose")``, fitted): the thesis' isotropic model, and
  the learned weight covariance on standardized data;
* scikit-learn's GPR on the flattened ``[position, quaternion]`` paths (quaternions sign-aligned
  to the training mean orientation, the prediction's renormalized);
* movement_primitives' ProMP on the same paths, conditioned on the start position;
* the context-free mean of the training paths (renormalized) and the nearest demonstration.

Scores per held-out demonstration: the geodesic orientation error (degrees, mean over the
steps), the position error (data units, mean Euclidean distance over the steps), the largest
departure of a predicted quaternion's norm from 1, and for teachable's skills the coverage of
the held-out tangent coordinates (orientation, radians, about the skill's reference
orientation) by the predictive band at 1.96 sigma. On the first fold the calibrated skill is
also learned from the same demonstrations with the quaternions of every other one, and of a
tenth of the samples of all, negated: ``sign_flip_change`` is the largest change of its
predicted mean (quaternions compared up to their sign). ``python -m teachable.pose_holdout
--out result.json`` runs every task.
"""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from .io import load_real_task, real_tasks
from .pose import geodesic_angle, mean_orientation, sign_align, to_tangent
from .promp import resample
from .skill import Skill

__all__ = ["pose_tasks", "holdout_task", "holdout_all", "METHODS", "available_methods",
           "sign_flip_change", "Z_95"]

#: The band's half-width in standard deviations whose coverage is reported.
Z_95 = 1.96


def pose_tasks() -> list[str]:
    """The vendored tasks with orientations (``robottasks9/*``)."""
    return [name for name in real_tasks() if name.startswith("robottasks9/")]


def _renormalized(paths: np.ndarray) -> np.ndarray:
    out = np.array(paths, dtype=float)
    out[..., 3:7] /= np.linalg.norm(out[..., 3:7], axis=-1, keepdims=True)
    return out


def _on_grid(raw: list[np.ndarray], n_steps: int, reference: np.ndarray) -> np.ndarray:
    """Paths resampled onto the phase grid, quaternions turned towards ``reference``."""
    paths = []
    for trajectory in raw:
        aligned = trajectory.copy()
        aligned[:, 3:7] = sign_align(trajectory[:, 3:7], reference)
        paths.append(resample(aligned, n_steps))
    return _renormalized(np.array(paths))


def _skill(settings: dict, contexts, raw, **kwargs) -> Skill:
    skill = Skill(settings["n_basis"], settings["n_steps"], settings["ridge"],
                  kernel=ConstantKernel(1.0) * RBF(np.ones(contexts.shape[1])), space="pose",
                  **kwargs)
    for context, trajectory in zip(contexts, raw, strict=True):
        skill.add_demonstration(context, trajectory)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skill.fit_hyperparameters(n_restarts=settings["n_restarts"], random_state=0)
    return skill


def _flipped(raw: list[np.ndarray], seed: int = 0) -> list[np.ndarray]:
    """The paths with the quaternions of every other one, and of a tenth of the samples of
    all, negated (the same orientations)."""
    rng = np.random.default_rng(seed)
    flipped = []
    for i, trajectory in enumerate(raw):
        trajectory = trajectory.copy()
        trajectory[rng.random(len(trajectory)) < 0.1, 3:7] *= -1
        if i % 2:
            trajectory[:, 3:7] *= -1
        flipped.append(trajectory)
    return flipped


def sign_flip_change(fold: dict, **kwargs) -> float:
    """The largest change of a pose skill's predicted mean at the held-out context when the
    training quaternions' signs are flipped (:func:`_flipped`), quaternions up to their sign."""
    means = [_skill(fold["settings"], fold["contexts"], raw, **kwargs).predict(
        fold["context"]).mean for raw in (fold["raw"], _flipped(fold["raw"]))]
    a, b = means
    sign = np.sign(np.sum(a[:, 3:7] * b[:, 3:7], axis=1))[:, None]
    return float(max(np.abs(a[:, :3] - b[:, :3]).max(),
                     np.abs(a[:, 3:7] - sign * b[:, 3:7]).max()))


def _skill_method(**kwargs) -> Callable:
    def predict(fold: dict) -> dict:
        skill = _skill(fold["settings"], fold["contexts"], fold["raw"], **kwargs)
        prediction = skill.predict(fold["context"])
        truth = to_tangent(fold["truth"], skill.reference_orientation_)[:, 3:6]
        std = np.sqrt(prediction.predictive_variance[:, 3:6])
        inside = np.abs(truth - prediction.tangent.mean[:, 3:6]) <= Z_95 * std
        return {"mean": prediction.mean, "coverage": float(np.mean(inside))}
    return predict


def _gpr(fold: dict) -> dict:
    paths = fold["paths"]
    m, T, D = paths.shape
    kernel = ConstantKernel(1.0) * RBF(np.ones(fold["contexts"].shape[1])) + WhiteKernel(
        1e-2, (1e-8, 1e1))
    model = GaussianProcessRegressor(kernel, normalize_y=True,
                                     n_restarts_optimizer=fold["settings"]["n_restarts"],
                                     random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(fold["contexts"], paths.reshape(m, T * D))
    return {"mean": _renormalized(model.predict(fold["context"][None])[0].reshape(T, D))}


def _promp(fold: dict) -> dict:
    from movement_primitives.promp import ProMP

    paths = fold["paths"]
    m, T, D = paths.shape
    grid = np.linspace(0.0, 1.0, T)
    promp = ProMP(n_dims=D, n_weights_per_dim=fold["settings"]["n_basis"])
    promp.imitate(np.tile(grid, (m, 1)), paths)
    start = np.zeros(D)
    start[:3] = fold["context"]
    covariance = np.diag([0.0] * 3 + [1e12] * (D - 3))
    conditioned = promp.condition_position(start, covariance, t=0.0, t_max=1.0)
    return {"mean": _renormalized(conditioned.mean_trajectory(grid))}


def _mean(fold: dict) -> dict:
    return {"mean": _renormalized(fold["paths"].mean(axis=0))}


def _nearest(fold: dict) -> dict:
    nearest = int(np.argmin(np.linalg.norm(fold["contexts"] - fold["context"], axis=1)))
    return {"mean": fold["paths"][nearest]}


#: The calibrated skill's settings (learned weight covariance on standardized data).
CALIBRATED = {"weight_covariance": "learned", "normalize": True}

METHODS: dict[str, Callable[[dict], dict]] = {
    "teachable pose (isotropic)": _skill_method(),
    "teachable pose (calibrated)": _skill_method(**CALIBRATED),
    "GPR, flat [position, quaternion]": _gpr,
    "ProMP (movement_primitives), start": _promp,
    "context-free mean": _mean,
    "nearest demonstration": _nearest,
}


def available_methods() -> list[str]:
    """The names of :data:`METHODS` that run here (the ProMP needs ``movement_primitives``)."""
    try:
        import movement_primitives.promp  # noqa: F401
    except ImportError:
        return [name for name in METHODS if not name.startswith("ProMP")]
    return list(METHODS)


def _scores(truth: np.ndarray, answer: dict) -> dict:
    mean = answer["mean"]
    scores = {
        "orientation_error_deg": float(np.degrees(geodesic_angle(mean[:, 3:7],
                                                                 truth[:, 3:7])).mean()),
        "position_error": float(np.linalg.norm(mean[:, :3] - truth[:, :3], axis=1).mean()),
        "max_norm_error": float(np.abs(np.linalg.norm(mean[:, 3:7], axis=1) - 1).max()),
    }
    if "coverage" in answer:
        scores["orientation_coverage"] = answer["coverage"]
    return scores


def holdout_task(task: str, *, n_basis: int = 15, n_steps: int = 100, ridge: float = 1e-4,
                 n_restarts: int = 0, folds: int | None = None,
                 methods: list[str] | None = None, sign_check: bool = False) -> dict:
    """Leave one out on one task.

    Parameters
    ----------
    task : str
        E.g. ``"robottasks9/scoop"`` (:func:`pose_tasks`).
    n_basis, n_steps, ridge : the skills' settings (the baselines use the same grid).
    n_restarts : int
        Further starts of every hyperparameter fit.
    folds : int, optional
        Hold out only the first ``folds`` demonstrations (default: each once).
    methods : list of str, optional
        Names from :data:`METHODS` (default: :func:`available_methods`).
    sign_check : bool
        Measure :func:`sign_flip_change` of the calibrated skill on the first fold.

    Returns
    -------
    result : dict
        ``{"task", "folds", "methods": {name: {score: mean over folds}}, "per_fold":
        {name: [scores per fold, with "held_out"]}, "sign_flip_change": float or None}``.
    """
    demonstrations = load_real_task(task, space="pose")
    raw = [d.trajectory for d in demonstrations]
    contexts = np.array([d.context for d in demonstrations])
    settings = {"n_basis": n_basis, "n_steps": n_steps, "ridge": ridge, "n_restarts": n_restarts}
    names = available_methods() if methods is None else methods
    held = range(len(raw) if folds is None else min(folds, len(raw)))
    per_fold: dict[str, list[dict]] = {name: [] for name in names}
    change = None
    for index in held:
        fold = _fold(raw, contexts, index, settings)
        for name in names:
            per_fold[name].append({**_scores(fold["truth"], METHODS[name](fold)),
                                   "held_out": index})
        if sign_check and change is None:
            change = sign_flip_change(fold, **CALIBRATED)
    summary = {name: {key: float(np.mean([row[key] for row in rows])) for key in rows[0]
                      if key != "held_out"} for name, rows in per_fold.items()}
    return {"task": task, "folds": len(held), "methods": summary, "per_fold": per_fold,
            "sign_flip_change": change}


def _fold(raw: list[np.ndarray], contexts: np.ndarray, index: int, settings: dict) -> dict:
    """Demonstration ``index`` held out: the others as recorded and on the phase grid (both
    sign-aligned towards the training orientations' mean), the held-out one on the grid."""
    train = [i for i in range(len(raw)) if i != index]
    reference = mean_orientation(np.concatenate([raw[i][:, 3:7] for i in train]))
    return {"settings": settings, "contexts": contexts[train],
            "raw": [raw[i] for i in train], "context": contexts[index],
            "paths": _on_grid([raw[i] for i in train], settings["n_steps"], reference),
            "truth": _on_grid([raw[index]], settings["n_steps"], reference)[0]}


def holdout_all(tasks: list[str] | None = None, **settings) -> dict:
    """:func:`holdout_task` of every task (default: :func:`pose_tasks`), by task name."""
    return {task: holdout_task(task, **settings) for task in (tasks or pose_tasks())}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", nargs="*", default=None)
    parser.add_argument("--folds", type=int, default=None)
    parser.add_argument("--n-restarts", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    result = holdout_all(args.tasks, folds=args.folds, n_restarts=args.n_restarts,
                         sign_check=True)
    text = json.dumps(result, indent=1)
    if args.out is None:
        print(json.dumps({task: r["methods"] for task, r in result.items()}, indent=1))
    else:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
