"""Beyond the thesis: is the skill's uncertainty calibrated on real human demonstrations?

Every vendored Franka task of ``tasks`` (the HelloWorld letters, RoboTasks9's openbox and
scoop; the context is the start position) is learned with one demonstration held out, for each
demonstration in turn. The tasks of ``context_tasks`` take contexts that determine the path
(the demonstration's point at phase 0.5, or its start and that point) and run a learning curve
over m demonstrations (:mod:`.holdout_curve`). For every method (:mod:`.holdout_methods`) and
held-out demonstration, on the skill's phase grid: per-coordinate coverage of the central band
of ``predictive_variance`` at nominal levels 50-99 % (95 % is the headline), per-step coverage,
the negative log predictive density per coordinate (Gaussian), the mean path error over the
position dimensions, and the scalar uncertainty, whose Spearman rank correlation with the error
over the folds says whether the skill knows when it is wrong. The tasks of ``pose_tasks`` (the
nine RoboTasks9 tasks) compare full poses, orientation and position (:mod:`.holdout_pose`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import stats

from teachable.io import load_real_task
from teachable.plotting import plt, save
from teachable.promp import ProMPEncoder

from .common import format_interval, mean_ci, write_csv
from .holdout_curve import curve_figure, report_curve, run_unit, summarize_curve
from .holdout_methods import METHODS, TEACHABLE, Fold, method_names, scores
from .holdout_pose import pose_rows, report_pose, run_pose_unit, summarize_pose

__all__ = ["run_task", "summarize", "write_outputs", "report"]

#: Position dimensions of each dataset (the context's dimensions).
POSITION_DIMS = {"helloworld_kinesthetic": 2, "robottasks9": 3}


def run_task(config: dict, seed: int) -> dict:
    """Leave-one-out over the demonstrations of task ``config["tasks"][seed]``; seeds past
    those are the entries of ``config["context_tasks"]``, each a learning curve, then those of
    ``config["pose_tasks"]``, each a pose comparison."""
    n_start, n_curve = len(config["tasks"]), len(config["context_tasks"])
    if seed >= n_start + n_curve:
        task = config.get("pose_tasks", [])[seed - n_start - n_curve]
        return {"seed": seed, **run_pose_unit(config, task)}
    if seed >= n_start:
        entry = config["context_tasks"][seed - n_start]
        return {"seed": seed, **run_unit(config, entry["task"], entry["context"])}
    task = config["tasks"][seed]
    demonstrations = load_real_task(task)
    n_position = POSITION_DIMS[task.split("/")[0]]
    settings = {**config["skill"], **config["fit"]}
    encoder = ProMPEncoder(settings["n_basis"], settings["n_steps"], settings["ridge"])
    on_phase = np.array([encoder.to_phase(d.trajectory) for d in demonstrations])
    contexts = np.array([d.context for d in demonstrations])
    folds = range(len(demonstrations)) if config["folds"] is None else range(config["folds"])
    results = {name: [] for name in method_names()}
    for held in folds:
        keep = np.arange(len(demonstrations)) != held
        fold = Fold(contexts[keep], on_phase[keep],
                    [d.trajectory for d, k in zip(demonstrations, keep, strict=True) if k],
                    contexts[held], settings)
        for name in results:
            answer = METHODS[name](fold)
            row = scores(on_phase[held], answer.mean, answer.variance, config["levels"],
                          n_position)
            row.update(held_out=held, uncertainty=answer.uncertainty, warnings=answer.warnings)
            results[name].append(row)
    return {"seed": seed, "task": task, "n_demonstrations": len(demonstrations),
            "n_dims": int(on_phase.shape[2]), "methods": results}


def _task_summary(rows: list[dict]) -> dict:
    coverage = np.array([r["coverage"] for r in rows])
    nlpd = np.array([r["nlpd"] for r in rows])
    errors = np.array([r["error"] for r in rows])
    uncertainty = np.array([r["uncertainty"] for r in rows])
    rho = (float(stats.spearmanr(uncertainty, errors).statistic)
           if len(rows) > 2 and np.ptp(uncertainty) > 0 else float("nan"))
    return {"coverage": coverage.mean(axis=0).tolist(),
            "coverage_per_step": np.mean([r["coverage_per_step"] for r in rows], 0).tolist(),
            "coverage_per_dim": np.mean([r["coverage_per_dim"] for r in rows], 0).tolist(),
            "nlpd_mean": float(nlpd.mean()), "nlpd_median": float(np.median(nlpd)),
            "error": float(errors.mean()), "spearman": rho,
            "warnings": int(sum(r["warnings"] for r in rows)), "folds": len(rows)}


def _start_runs(runs: list[dict]) -> list[dict]:
    """The runs of ``tasks`` (neither a learning curve nor a pose comparison)."""
    return [run for run in runs if "curve" not in run and "pose" not in run]


def summarize(runs: list[dict], config: dict) -> dict:
    curve_runs = [run for run in runs if "curve" in run]
    pose_runs = [run for run in runs if "pose" in run]
    summary = _summarize_start(_start_runs(runs), config)
    summary["curve_seeds"] = [r["seed"] for r in curve_runs]
    summary["learning_curve"] = summarize_curve(curve_runs, config["levels"])
    summary["pose_seeds"] = [r["seed"] for r in pose_runs]
    summary["pose"] = summarize_pose(pose_runs)
    return summary


def _summarize_start(runs: list[dict], config: dict) -> dict:
    levels = config["levels"]
    if not runs:                        # only context tasks (``tasks: []``)
        return {"experiment": config["name"], "seeds": [], "tasks": {}, "overall": {},
                "targets": {}, "levels": levels, "methods": []}
    at95 = levels.index(0.95)
    names = list(runs[0]["methods"])
    tasks = {run["task"]: {name: _task_summary(run["methods"][name]) for name in names}
             for run in runs}
    overall = {}
    for name in names:
        per_task = [tasks[t][name] for t in tasks]
        overall[name] = {
            "coverage": np.mean([s["coverage"] for s in per_task], axis=0).tolist(),
            "coverage95": mean_ci([s["coverage"][at95] for s in per_task]),
            "nlpd_mean": mean_ci([s["nlpd_mean"] for s in per_task]),
            "error": mean_ci([s["error"] for s in per_task]),
            "spearman": mean_ci([s["spearman"] for s in per_task]),
            "warnings": int(sum(s["warnings"] for s in per_task))}
    targets = {}
    for task, methods in tasks.items():
        mine = methods["calibrated"]
        baselines = {n: s for n, s in methods.items() if n not in TEACHABLE}
        targets[task] = {
            "coverage95_in_0.90_0.98": bool(0.90 <= mine["coverage"][at95] <= 0.98),
            "nlpd_below_every_baseline": bool(all(mine["nlpd_mean"] < s["nlpd_mean"]
                                                  for s in baselines.values())),
            "error_within_1.05_of_best_baseline": bool(
                mine["error"] <= 1.05 * min(s["error"] for s in baselines.values())),
            "spearman_positive": bool(mine["spearman"] > 0)}
    return {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
            "tasks": tasks, "overall": overall, "targets": targets, "levels": levels,
            "methods": names}


def _fold_row(r: dict, at95: int) -> dict:
    return {"held_out": r["held_out"], "coverage95": r["coverage"][at95], "nlpd": r["nlpd"],
            "error": r["error"], "uncertainty": r["uncertainty"], "warnings": r["warnings"]}


def write_outputs(summary, runs, config, out: Path) -> list[Path]:
    at95 = config["levels"].index(0.95)
    start = _start_runs(runs)
    rows = [{"task": run["task"], "method": name, **_fold_row(r, at95)}
            for run in start for name, results in run["methods"].items() for r in results]
    files = [write_csv(rows, out / "folds.csv")] if rows else []
    curve_rows = [{"task": run["task"], "context": run["mode"], "m": m, "method": name,
                   **_fold_row(r, at95), "train": " ".join(map(str, r["train"]))}
                  for run in runs if "curve" in run for m, methods in run["curve"].items()
                  for name, results in methods.items() for r in results]
    if curve_rows:
        files.append(write_csv(curve_rows, out / "curve_folds.csv"))
        files.append(save(curve_figure(summary["learning_curve"]), out / "learning_curve.png"))
    pose = [run for run in runs if "pose" in run]
    if pose:
        files.append(write_csv(pose_rows(pose), out / "pose_folds.csv"))
    if start:
        files.append(save(_calibration_figure(summary), out / "calibration.png"))
        files.append(save(_error_figure(start), out / "error_vs_uncertainty.png"))
    return files


def _calibration_figure(summary: dict):
    levels = np.array(summary["levels"])
    figure, ax = plt.subplots(figsize=(5.5, 4.6))
    ax.plot([0.45, 1.0], [0.45, 1.0], color="0.6", lw=1, ls="--", label="ideal (coverage = level)")
    for i, name in enumerate(summary["methods"]):
        style = "-" if name in TEACHABLE else ":"
        ax.plot(levels, summary["overall"][name]["coverage"], style, marker="o", ms=3,
                color=f"C{i}", label=name, lw=2 if name == "calibrated" else 1)
    ax.set_xlabel("nominal level of the central band")
    ax.set_ylabel("held-out coordinates inside (mean over tasks)")
    ax.set_title("Calibration on real demonstrations, leave one out", fontsize=10)
    ax.set_xlim(0.45, 1.0)
    ax.set_ylim(0.0, 1.0)
    ax.legend(fontsize=7, loc="lower right")
    figure.tight_layout()
    return figure


def _error_figure(runs: list[dict]):
    n = len(runs)
    columns = min(n, 3)
    figure, axes = plt.subplots((n + columns - 1) // columns, columns,
                                figsize=(3.3 * columns, 2.8 * ((n + columns - 1) // columns)),
                                squeeze=False)
    for ax, run in zip(axes.ravel(), runs, strict=False):
        rows = run["methods"]["calibrated"]
        ax.plot([r["uncertainty"] for r in rows], [r["error"] for r in rows], "o", ms=4)
        ax.set_title(run["task"].split("/")[1], fontsize=9)
        ax.set_xlabel("unc (calibrated)", fontsize=8)
        ax.set_ylabel("path error", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    figure.suptitle("Held-out path error against the skill's uncertainty, per task",
                    fontsize=10)
    figure.tight_layout()
    return figure


def report(summary: dict, config: dict) -> str:
    """Markdown: coverage, NLPD, error and rank correlation per method; the targets; the
    learning curve and the pose comparison where they ran."""
    pose = (report_pose(summary["pose"], config["quick"])
            if summary.get("pose", {}).get("tasks") else "")
    if not summary["tasks"]:
        curve = report_curve(summary["learning_curve"]) if summary["learning_curve"][
            "tasks"] or not pose else ""
        return "\n".join(part for part in (curve, pose) if part)
    at95 = summary["levels"].index(0.95)
    names = summary["methods"]
    lines = ["## Calibration on real demonstrations (beyond the thesis)", "",
             f"Leave one out on {len(summary['tasks'])} real tasks recorded on a Franka Panda "
             f"(context: the start position){' — quick form' if config['quick'] else ''}; "
             f"{config['skill']['n_basis']} basis functions, {config['skill']['n_steps']} steps. "
             "Coverage: share of held-out coordinates inside the central 95 % band of the "
             "predictive variance (ideal 0.95); NLPD per coordinate (lower is better); path "
             "error: RMS distance over the position dimensions; rho: Spearman correlation of "
             "the uncertainty with the error over the held-out demonstrations.", "",
             "| method | coverage 95 % | NLPD | path error | rho(unc, error) | bound warnings |",
             "|---|---|---|---|---|---|"]
    for name in names:
        o = summary["overall"][name]
        lines.append(f"| {name} | {format_interval(o['coverage95'], low=0.0, high=1.0)} | "
                     f"{format_interval(o['nlpd_mean'])} | {format_interval(o['error'], low=0.0)} "
                     f"| {format_interval(o['spearman'], low=-1.0, high=1.0)} | "
                     f"{o['warnings']} |")
    lines += ["", "Per task (coverage 95 % / mean NLPD / path error):", "",
              "| task | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for task, methods in summary["tasks"].items():
        cells = [f"{methods[n]['coverage'][at95]:.2f} / {methods[n]['nlpd_mean']:.2f} / "
                 f"{methods[n]['error']:.2f}" for n in names]
        lines.append(f"| {task.split('/')[1]} | " + " | ".join(cells) + " |")
    met = {key: sum(t[key] for t in summary["targets"].values())
           for key in next(iter(summary["targets"].values()))}
    n = len(summary["targets"])
    lines += ["", "Targets for the calibrated configuration, tasks met out of " + str(n) + ": "
              + "; ".join(f"{key.replace('_', ' ')}: {value}" for key, value in met.items())
              + ".", "", "Figures: `calibration.png` (coverage against the nominal level), "
              "`error_vs_uncertainty.png`.", ""]
    if summary["learning_curve"]["tasks"]:
        lines.append(report_curve(summary["learning_curve"]))
    if pose:
        lines.append(pose)
    return "\n".join(lines)



