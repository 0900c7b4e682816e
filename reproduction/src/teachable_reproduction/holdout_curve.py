"""Real-holdout with contexts that determine the path: a learning curve over m demonstrations.

A context is a point the demonstration itself passes through: ``mid`` its point at phase 0.5
on the phase grid (linear between the two nearest steps), ``start+mid`` its start and that
point (2 n_position context dimensions). For every held-out demonstration and every m of the
config's ``curve_m`` below the number of training demonstrations (and for all of them), the
training set is a seeded random subset of m of the other demonstrations, the same for every
method (:data:`.holdout_methods.CURVE_METHODS`). Each task also says what its context
predicts: the leave-one-out R^2 of the scores on the first principal directions of the
demonstrations' ProMP weights, each predicted from the context by scikit-learn's GPR.
"""

from __future__ import annotations

import warnings
import zlib

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from teachable.io import load_real_task
from teachable.promp import ProMPEncoder

from .common import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    clipped_mean_ci,
    format_interval,
    paired_ratio_interval,
)
from .holdout_methods import CURVE_METHODS, Fold, context_spread, scores

__all__ = ["CONTEXT_MODES", "mode_contexts", "training_subset", "context_r2", "run_unit",
           "m_labels", "clipped_ci", "summarize_curve", "report_curve", "curve_figure"]

#: The phases whose points make up each context mode.
CONTEXT_MODES = {"start": (0.0,), "mid": (0.5,), "start+mid": (0.0, 0.5)}


def point_at_phase(on_phase: np.ndarray, phase: float) -> np.ndarray:
    """Each demonstration's point at ``phase``, linear between the phase grid's steps.

    Parameters
    ----------
    on_phase : ndarray, shape (n, n_steps, n_dims)
    phase : float in [0, 1]

    Returns
    -------
    ndarray, shape (n, n_dims)
    """
    grid = np.linspace(0.0, 1.0, on_phase.shape[1])
    return np.stack([[np.interp(phase, grid, demo[:, d]) for d in range(demo.shape[1])]
                     for demo in on_phase])


def mode_contexts(on_phase: np.ndarray, mode: str, n_position: int) -> np.ndarray:
    """The contexts of context mode ``mode``: the points at its phases, concatenated.

    Returns
    -------
    ndarray, shape (n, n_position * len(CONTEXT_MODES[mode]))
    """
    if mode not in CONTEXT_MODES:
        raise ValueError(f"Expected a context mode in {list(CONTEXT_MODES)}, got {mode!r}")
    return np.hstack([point_at_phase(on_phase, phase)[:, :n_position]
                      for phase in CONTEXT_MODES[mode]])


def m_labels(curve_m: list, n_train: int) -> list[str]:
    """The learning curve's m for ``n_train`` training demonstrations: every number below it,
    then ``"all"`` (a number at or above it is ``"all"``)."""
    numbers = [int(m) for m in curve_m if m != "all" and int(m) < n_train]
    return [str(m) for m in sorted(set(numbers))] + ["all"]


def training_subset(task: str, held: int, m: str, n_demonstrations: int) -> np.ndarray:
    """The training demonstrations of fold ``held`` at ``m`` (a label of :func:`m_labels`):
    all the others, or m of them drawn by a generator seeded by the task, the fold and m (so
    every method and every context mode gets the same subset). Sorted indices, shape (m,)."""
    others = np.flatnonzero(np.arange(n_demonstrations) != held)
    if m == "all":
        return others
    rng = np.random.default_rng([zlib.crc32(task.encode()), held, int(m)])
    return np.sort(rng.choice(others, size=int(m), replace=False))


def _score_gpr(contexts: np.ndarray) -> GaussianProcessRegressor:
    kernel = (ConstantKernel(1.0) * RBF(context_spread(contexts), (1e-3, 1e5))
              + WhiteKernel(1e-1, (1e-6, 1e1)))
    return GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2,
                                    random_state=0)


def loo_predictions(contexts: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each item's value predicted by a GPR fitted to the other items alone, shape (n,)."""
    predictions = np.empty(len(values))
    for held in range(len(values)):
        keep = np.arange(len(values)) != held
        model = _score_gpr(contexts[keep])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            model.fit(contexts[keep], values[keep])
        predictions[held] = model.predict(contexts[held][None])[0]
    return predictions


def context_r2(contexts: np.ndarray, weights: np.ndarray, n_components: int = 3) -> dict:
    """What the context predicts: the leave-one-out R^2 of the first principal directions of
    the weights (PCA over all the items), each predicted from the context.

    Parameters
    ----------
    contexts : ndarray, shape (n, n_context_dims)
    weights : ndarray, shape (n, ...)
        Flattened per item.
    n_components : int

    Returns
    -------
    dict
        ``r2`` (n_components,): ``1 - sum (y_i - yhat_i)^2 / sum (y_i - ybar)^2`` with yhat_i
        from the other items only; ``variance_share`` (n_components,): the share of the
        weights' variance along each direction.
    """
    flat = weights.reshape(len(weights), -1)
    centred = flat - flat.mean(axis=0)
    _, singular, directions = np.linalg.svd(centred, full_matrices=False)
    k = min(n_components, len(singular))
    r2 = []
    for score in (centred @ directions[:k].T).T:
        predicted = loo_predictions(contexts, score)
        r2.append(float(1 - np.sum((score - predicted) ** 2)
                        / np.sum((score - score.mean()) ** 2)))
    share = singular ** 2 / np.sum(singular ** 2)
    return {"r2": r2, "variance_share": share[:k].tolist()}


def run_unit(config: dict, task: str, mode: str) -> dict:
    """The learning curve of one task in one context mode (leave one out at every m)."""
    demonstrations = load_real_task(task, positions_only=True)
    settings = {**config["skill"], **config["fit"]}
    encoder = ProMPEncoder(settings["n_basis"], settings["n_steps"], settings["ridge"])
    on_phase = np.array([encoder.to_phase(d.trajectory) for d in demonstrations])
    n, n_position = len(demonstrations), on_phase.shape[2]
    contexts = mode_contexts(on_phase, mode, n_position)
    weights = np.array([encoder.encode_on_phase(t) for t in on_phase])
    folds = range(n) if config["folds"] is None else range(config["folds"])
    curve = {}
    for m in m_labels(config["curve_m"], n - 1):
        curve[m] = {name: [] for name in CURVE_METHODS}
        for held in folds:
            train = training_subset(task, held, m, n)
            fold = Fold(contexts[train], on_phase[train],
                        [demonstrations[i].trajectory for i in train], contexts[held],
                        settings, CONTEXT_MODES[mode])
            for name, method in CURVE_METHODS.items():
                answer = method(fold)
                row = scores(on_phase[held], answer.mean, answer.variance, config["levels"],
                             n_position)
                row.update(held_out=held, train=train.tolist(),
                           uncertainty=answer.uncertainty, warnings=answer.warnings)
                curve[m][name].append(row)
    return {"task": task, "mode": mode, "n_demonstrations": n, "n_dims": n_position,
            "context_r2": context_r2(contexts, weights), "curve": curve}


# ---------------------------------------------------------------------- summary
#: The range of each quantity, where its confidence interval is clipped.
RANGES = {"coverage95": (0.0, 1.0), "nlpd_mean": (-np.inf, np.inf), "error": (0.0, np.inf)}

#: Baselines whose path error the calibrated model's must be within 1.05x of.
PATH_BASELINES = ("GPR, flat trajectories", "ProMP, through the context")


def clipped_ci(values, quantity: str) -> dict:
    """:func:`.common.clipped_mean_ci` within the quantity's range (:data:`RANGES`)."""
    return clipped_mean_ci(values, *RANGES[quantity])


def _fold_values(rows: list[dict], at95: int) -> dict[str, list[float]]:
    return {"coverage95": [r["coverage"][at95] for r in rows],
            "nlpd_mean": [r["nlpd"] for r in rows], "error": [r["error"] for r in rows]}


def _stats(rows: list[dict], at95: int) -> dict:
    values = _fold_values(rows, at95)
    return {**{q: clipped_ci(v, q) for q, v in values.items()}, "folds": len(rows),
            "warnings": int(sum(r["warnings"] for r in rows))}


def _targets(methods: dict) -> dict:
    """The issue's targets for the calibrated model on one task at one m (per-task means)."""
    mine = methods["calibrated"]
    baselines = [s for n, s in methods.items() if n not in ("calibrated", "thesis (isotropic)")]
    best_path = min(methods[n]["error"]["mean"] for n in PATH_BASELINES)
    return {"coverage95_in_0.90_0.98": bool(0.90 <= mine["coverage95"]["mean"] <= 0.98),
            "nlpd_below_every_baseline": bool(all(mine["nlpd_mean"]["mean"]
                                                  < s["nlpd_mean"]["mean"] for s in baselines)),
            "error_within_1.05_of_gpr_and_promp": bool(mine["error"]["mean"]
                                                       <= 1.05 * best_path)}


def summarize_curve(runs: list[dict], levels: list[float]) -> dict:
    """Per context mode and m, every method pooled over the tasks' folds; per task the same,
    the context's R^2 and the calibrated model's targets."""
    at95 = levels.index(0.95)
    tasks, pooled = {}, {}
    for run in runs:
        entry = {"n_demonstrations": run["n_demonstrations"], "context_r2": run["context_r2"],
                 "m": {}, "targets": {}}
        entry["error_ratio_interval"] = {}
        for m, methods in run["curve"].items():
            entry["m"][m] = {name: _stats(rows, at95) for name, rows in methods.items()}
            entry["targets"][m] = _targets(entry["m"][m])
            best, _ = _best_baseline(entry["m"][m], "error", PATH_BASELINES)
            entry["error_ratio_interval"][m] = paired_ratio_interval(
                [r["error"] for r in methods["calibrated"]], [r["error"] for r in methods[best]])
            for name, rows in methods.items():
                pooled.setdefault(run["mode"], {}).setdefault(m, {}).setdefault(
                    name, []).extend(rows)
        tasks.setdefault(run["mode"], {})[run["task"]] = entry
    by_mode = {mode: {m: {name: _stats(rows, at95) for name, rows in methods.items()}
                      for m, methods in curve.items()} for mode, curve in pooled.items()}
    return {"by_mode": by_mode, "tasks": tasks,
            "methods": list(CURVE_METHODS), "path_baselines": list(PATH_BASELINES)}


# ---------------------------------------------------------------------- report
def _cell(entry: dict) -> str:
    return format_interval(entry)       # clipped to the quantity's range by clipped_ci


def _mode_table(mode: str, curve: dict) -> list[str]:
    lines = [f"Context `{mode}`, every fold of every task pooled (mean [95 % CI], clipped to "
             "the quantity's range):", "",
             "| m | method | coverage 95 % | NLPD | path error |", "|---|---|---|---|---|"]
    for m, methods in curve.items():
        for name, s in methods.items():
            lines.append(f"| {m} | {name} | {_cell(s['coverage95'])} | {_cell(s['nlpd_mean'])} "
                         f"| {_cell(s['error'])} |")
    return lines + [""]


def _best_baseline(methods: dict, quantity: str, names) -> tuple[str, float]:
    name = min(names, key=lambda n: methods[n][quantity]["mean"])
    return name, methods[name][quantity]["mean"]


def _key_table(summary: dict) -> list[str]:
    lines = ["Calibrated against the best baseline, per task, mode and m (coverage / NLPD / "
             "path error; the NLPD's best among every baseline, the error's among GPR flat "
             "and the ProMP; error ratio: the calibrated error over the best path baseline's "
             "with its 95 % interval, a paired bootstrap over the folds "
             f"({BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}); targets: c coverage in "
             "0.90-0.98, n NLPD below every baseline, e error within 1.05x; a capital letter "
             "is met, '-' is not):", "",
             "| task | context | m | calibrated | best NLPD baseline | best path baseline "
             "| error ratio | R^2 of PC1-3 (variance share) | targets |",
             "|---|---|---|---|---|---|---|---|---|"]
    for mode, tasks in summary["tasks"].items():
        for task, entry in tasks.items():
            r2 = ", ".join(f"{r:.2f} ({v:.0%})" for r, v in zip(
                entry["context_r2"]["r2"], entry["context_r2"]["variance_share"], strict=True))
            for m, methods in entry["m"].items():
                mine = methods["calibrated"]
                baselines = [n for n in methods if n not in ("calibrated", "thesis (isotropic)")]
                nlpd_name, nlpd = _best_baseline(methods, "nlpd_mean", baselines)
                path_name, error = _best_baseline(methods, "error", summary["path_baselines"])
                met = "".join(letter.upper() if ok else "-" for letter, ok in
                              zip("cne", entry["targets"][m].values(), strict=True))
                low, high = entry["error_ratio_interval"][m]
                lines.append(
                    f"| {task.split('/')[1]} | {mode} | {m} | "
                    f"{mine['coverage95']['mean']:.2f} / {mine['nlpd_mean']['mean']:.2f} / "
                    f"{mine['error']['mean']:.2f} | {nlpd:.2f} ({nlpd_name}) | {error:.2f} "
                    f"({path_name}) | {mine['error']['mean'] / error:.3f} [{low:.2f}, "
                    f"{high:.2f}] | {r2} | {met} |")
    return lines + [""]


def report_curve(summary: dict) -> str:
    """Markdown: the learning curve per context mode, the per-task key table and targets."""
    lines = ["### Contexts that determine the path: learning curve", "",
             "The context is the held-out demonstration's own point at phase 0.5 (`mid`), or "
             "its start and that point (`start+mid`); positions only. For m below all, each "
             "fold trains on a seeded random subset of m of the other demonstrations, the "
             "same for every method. The calibrated skill passes through the context's points "
             "(`context_phase=0.5`, or `(0.0, 0.5)`: its fit scores the band it gives), the "
             "ProMP of `movement_primitives` is conditioned on them, scikit-learn's GPR on "
             "flattened trajectories starts its length scales at the contexts' spread. R^2: "
             "leave-one-out, of the scores on the first three principal directions of the "
             "ProMP weights (PCA over the task's demonstrations), each predicted from the "
             "context by scikit-learn's GPR (ARD RBF + WhiteKernel).", ""]
    for mode, curve in summary["by_mode"].items():
        lines += _mode_table(mode, curve)
    lines += _key_table(summary)
    counts = {}
    for tasks in summary["tasks"].values():
        for entry in tasks.values():
            for m, targets in entry["targets"].items():
                counts.setdefault(m, []).append(all(targets.values()))
    lines += ["Tasks (and modes) meeting all three targets: " + "; ".join(
        f"m = {m}: {sum(v)} of {len(v)}" for m, v in counts.items()) + ".", "",
              "Figure: `learning_curve.png` (every method against m, per context mode).", ""]
    return "\n".join(lines)


def curve_figure(summary: dict):
    """Coverage, NLPD and path error against m, per context mode, every method (pooled)."""
    from teachable.plotting import plt

    modes = list(summary["by_mode"])
    quantities = [("coverage95", "coverage 95 %"), ("nlpd_mean", "mean NLPD"),
                  ("error", "path error")]
    figure, axes = plt.subplots(len(modes), 3, figsize=(11, 3.0 * len(modes)), squeeze=False)
    for row, mode in zip(axes, modes, strict=True):
        curve = summary["by_mode"][mode]
        labels = list(curve)
        for ax, (quantity, title) in zip(row, quantities, strict=True):
            for i, name in enumerate(summary["methods"]):
                means = [curve[m][name][quantity]["mean"] for m in labels]
                ax.plot(labels, means, marker="o", ms=3, color=f"C{i}", label=name,
                        lw=2 if name == "calibrated" else 1)
            if quantity == "coverage95":
                ax.axhspan(0.90, 0.98, color="0.9")
            else:
                ax.set_yscale("symlog" if quantity == "nlpd_mean" else "log")
            ax.set_title(f"{title}, context {mode}", fontsize=9)
            ax.set_xlabel("m (training demonstrations)", fontsize=8)
    axes[0, 0].legend(fontsize=6)
    figure.tight_layout()
    return figure
