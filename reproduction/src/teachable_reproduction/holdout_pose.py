"""Real-holdout on full poses: orientation and position of the nine RoboTasks9 tasks.

Every task of the config's ``pose_tasks`` is split leave one out by
:func:`teachable.pose_holdout.holdout_task` (the context is the start position): teachable's
pose skills (``Skill(space="pose")``, the thesis' isotropic model and the calibrated one)
against scikit-learn's GPR and movement_primitives' ProMP on the flattened ``[position,
sign-aligned quaternion]`` paths (renormalized), the context-free mean and the nearest
demonstration. Per task and method: the geodesic orientation error (degrees, mean over the
steps), the position error (mean Euclidean distance, data units), the largest departure of a
predicted quaternion's norm from 1, and for teachable's skills the share of the held-out
orientation tangent coordinates inside the predictive band at 1.96 sigma; per task, the
calibrated skill's largest change under flipped quaternion signs of its training data.
"""

from __future__ import annotations

import numpy as np

from teachable.pose_holdout import Z_95, holdout_task

from .common import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    clipped_mean_ci,
    paired_ratio_interval,
)

__all__ = ["HEADLINE", "BASELINE", "run_pose_unit", "summarize_pose", "pose_rows",
           "report_pose"]

#: The configuration the targets are for, and the baseline they compare against.
HEADLINE = "teachable pose (calibrated)"
BASELINE = "GPR, flat [position, quaternion]"

#: The scores of a fold, each with the range its confidence interval is clipped to.
SCORES = {"orientation_error_deg": (0.0, 180.0), "position_error": (0.0, np.inf),
          "max_norm_error": (0.0, np.inf), "orientation_coverage": (0.0, 1.0)}


def run_pose_unit(config: dict, task: str) -> dict:
    """Leave one out on the pose task ``task`` (its folds and fit as the config says)."""
    settings = {**config["skill"], **config["fit"]}
    result = holdout_task(task, n_basis=settings["n_basis"], n_steps=settings["n_steps"],
                          ridge=settings["ridge"], n_restarts=settings["n_restarts"],
                          folds=config["folds"], sign_check=True)
    return {"pose": True, "task": task, "folds": result["folds"],
            "methods": result["per_fold"], "sign_flip_change": result["sign_flip_change"]}


def _method_summary(rows: list[dict]) -> dict:
    return {key: float(np.mean([row[key] for row in rows])) for key in SCORES if key in rows[0]}


def _targets(methods: dict, sign_flip_change: float) -> dict:
    mine, gpr = methods[HEADLINE], methods[BASELINE]
    return {
        "orientation_error_within_1.05_of_gpr": bool(
            mine["orientation_error_deg"] <= 1.05 * gpr["orientation_error_deg"]),
        "position_error_within_1.05_of_gpr": bool(
            mine["position_error"] <= 1.05 * gpr["position_error"]),
        "orientation_coverage_in_0.85_0.99": bool(
            0.85 <= mine["orientation_coverage"] <= 0.99),
        "unit_quaternions_1e-9": bool(max(m["max_norm_error"] for m in methods.values())
                                      <= 1e-9),
        "sign_flips_change_nothing_1e-6": bool(sign_flip_change <= 1e-6)}


def summarize_pose(runs: list[dict]) -> dict:
    """Per task: every method's mean scores over the folds, the headline's ratios to the
    baseline and the targets; over the tasks: each score's mean and confidence interval."""
    if not runs:
        return {"tasks": {}, "overall": {}, "targets": {}, "methods": []}
    names = list(runs[0]["methods"])
    tasks = {}
    for run in runs:
        methods = {name: _method_summary(run["methods"][name]) for name in names}
        mine, gpr = methods[HEADLINE], methods[BASELINE]
        tasks[run["task"]] = {
            "methods": methods, "folds": run["folds"],
            "sign_flip_change": run["sign_flip_change"],
            "ratio_to_gpr": {
                "orientation": mine["orientation_error_deg"] / gpr["orientation_error_deg"],
                "position": mine["position_error"] / gpr["position_error"]},
            "ratio_to_gpr_interval": {
                what: paired_ratio_interval([row[key] for row in run["methods"][HEADLINE]],
                                            [row[key] for row in run["methods"][BASELINE]])
                for what, key in (("orientation", "orientation_error_deg"),
                                  ("position", "position_error"))}}
    overall = {name: {key: clipped_mean_ci([t["methods"][name][key] for t in tasks.values()],
                                           *SCORES[key])
                      for key in SCORES if key in tasks[runs[0]["task"]]["methods"][name]}
               for name in names}
    targets = {task: _targets(entry["methods"], entry["sign_flip_change"])
               for task, entry in tasks.items()}
    return {"tasks": tasks, "overall": overall, "targets": targets, "methods": names,
            "headline": HEADLINE, "baseline": BASELINE, "band_sigmas": Z_95}


def pose_rows(runs: list[dict]) -> list[dict]:
    """One row per task, method and held-out demonstration (``pose_folds.csv``)."""
    return [{"task": run["task"], "method": name, "held_out": row["held_out"],
             **{key: row.get(key, float("nan")) for key in SCORES}}
            for run in runs for name, rows in run["methods"].items() for row in rows]


def _ci(entry: dict) -> str:
    return f"{entry['mean']:.2f} [{entry['low']:.2f}, {entry['high']:.2f}]"


def report_pose(summary: dict, quick: bool) -> str:
    """Markdown: the pose comparison per task and over the tasks, and the targets met."""
    names, tasks = summary["methods"], summary["tasks"]
    lines = ["## Full poses on real demonstrations (beyond the thesis)", "",
             f"Leave one out on {len(tasks)} RoboTasks9 tasks{' — quick form' if quick else ''}"
             " (context: the start position), pose skills (`Skill(space=\"pose\")`, orientation "
             "in the tangent space of a reference orientation) against scikit-learn's GPR and "
             "movement_primitives' ProMP on flattened [position, sign-aligned quaternion] paths "
             "(renormalized). Orientation error: geodesic angle in degrees, mean over the steps; "
             "position error: mean distance over the steps (data units); coverage: share of the "
             "held-out orientation tangent coordinates inside the predictive band at "
             f"{summary['band_sigmas']} sigma (ideal 0.95).", "",
             "| method | orientation error (deg) | position error | orientation coverage |",
             "|---|---|---|---|"]
    for name in names:
        o = summary["overall"][name]
        coverage = _ci(o["orientation_coverage"]) if "orientation_coverage" in o else "—"
        lines.append(f"| {name} | {_ci(o['orientation_error_deg'])} | "
                     f"{_ci(o['position_error'])} | {coverage} |")
    lines += ["", f"Per task (orientation error deg / position error; {HEADLINE}: also "
              "coverage), and the headline's ratio to the GPR with its 95 % interval (a "
              "paired bootstrap over the held-out demonstrations, "
              f"{BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}):", "",
              "| task | " + " | ".join(names) + " | ratio to GPR (orientation / position) |",
              "|---" * (len(names) + 2) + "|"]
    for task, entry in tasks.items():
        cells = []
        for name in names:
            m = entry["methods"][name]
            cell = f"{m['orientation_error_deg']:.2f} / {m['position_error']:.2f}"
            cells.append(cell + (f" / {m['orientation_coverage']:.2f}"
                                 if name == HEADLINE else ""))
        ratio, interval = entry["ratio_to_gpr"], entry["ratio_to_gpr_interval"]
        lines.append(f"| {task.split('/')[1]} | " + " | ".join(cells) + " | " + " / ".join(
            f"{ratio[what]:.3f} [{interval[what][0]:.3f}, {interval[what][1]:.3f}]"
            for what in ("orientation", "position")) + " |")
    met = {key: sum(t[key] for t in summary["targets"].values())
           for key in next(iter(summary["targets"].values()))}
    lines += ["", f"Targets for {HEADLINE}, tasks met out of {len(tasks)}: "
              + "; ".join(f"{key.replace('_', ' ')}: {value}" for key, value in met.items())
              + f". Largest change of a prediction under flipped quaternion signs: "
              f"{max(t['sign_flip_change'] for t in tasks.values()):.1e}.", ""]
    return "\n".join(lines)
