"""The 2-D drawing experiments of thesis §4.1: active request (Tab. 4.1/4.2, Fig. 4.1/4.2),
self-exploration of given goals (Tab. 4.3/4.4, Fig. 4.3) and of an 18 x 18 grid (Tab. 4.5,
Fig. 4.4).

RMSE (the thesis leaves it undefined): the root of the mean, over evaluation goals and time
steps, of the squared Euclidean distance between the predicted mean path and the teacher's
ideal (noise-free) path to that goal. Iteration 1 is the state after the initial demonstrations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import plt, save
from ..skill import Skill
from ..teaching import (
    SHEET_ACCEPTANCE,
    IterationRecord,
    RefineWorst,
    SessionObserver,
    TeachingSession,
    active_request,
    false_certainty,
    make_learn_rule,
    self_explore,
)
from ..worlds.drawing import DrawingTeacher, DrawingWorkspace, DrawingWorld
from .common import curve_stats, make_skill, mean_ci, seed_rng, variant_threshold, write_csv
from .drawing_report import (  # noqa: F401  (the registry finds the reports here)
    report_active_request,
    report_grid_exploration,
    report_self_exploration,
)
from .tradeoff import tradeoff_figure, tradeoff_points

STRATEGY_COLORS = {"max-uncertainty": "C3", "random": "C0", "integrated-variance": "C2",
                   "self-exploration": "C1", "active-request": "C3",
                   "self-exploration, zero prior": "C4",
                   "self-exploration, certain-area rule": "C2"}


# ---------------------------------------------------------------------------------------- setup
def workspace(config: dict) -> DrawingWorkspace:
    w = config.get("workspace", {})
    obstacle = w.get("obstacle")
    return DrawingWorkspace(start=tuple(w.get("start", (5.0, 0.0))),
                            goal_low=tuple(w.get("goal_low", (1.0, 4.0))),
                            goal_high=tuple(w.get("goal_high", (9.0, 9.0))),
                            obstacle=tuple(obstacle) if obstacle else None,
                            # the thesis' sheet had no limit: its reproduction keeps none
                            sheet_margin=1.0 if w.get("workspace_limit", False) else None)


class PathErrors(SessionObserver):
    """Metrics of every recorded state: the path RMSE against the teacher's ideal paths to the
    session's candidates (all of them, and only those the skill is certain about, i.e. would
    execute), the mean distance from each predicted end point to its goal (what
    self-exploration can improve without a teacher), and the false-certainty rate: of the
    certain goals, the fraction whose path fails the sheet's acceptance test
    (:data:`~teachable.teaching.SHEET_ACCEPTANCE`, on the commanded path: the sheet's pen
    follows it to a few hundredths of a cm). The means come from the session's candidate set
    (O(K m) per state).

    Parameters
    ----------
    teacher : DrawingTeacher
    goals : ndarray, shape (K, 2)
        The session's candidates.
    n_steps : int
    """

    def __init__(self, teacher: DrawingTeacher, goals: np.ndarray, n_steps: int) -> None:
        self.goals = np.asarray(goals, dtype=float)
        self.reference = np.array([teacher.ideal_path(g, n_steps) for g in self.goals])
        self.workspace = teacher.workspace

    def on_state(self, session: TeachingSession, record: IterationRecord) -> dict:
        if not np.array_equal(session.candidates, self.goals):
            raise ValueError("Expected a session whose candidates are the goals PathErrors "
                             "was made for")
        means = session.predicted_means()
        squared = np.mean(np.sum((means - self.reference) ** 2, axis=-1), axis=1)   # per goal
        certain = record.uncertainties < session.unc_max
        hits = [self.workspace.hits_obstacle(m) for m in means]
        verdicts = SHEET_ACCEPTANCE.judge(means, self.goals, self.reference, hits)
        fc = false_certainty(verdicts, certain)
        return {"false_certainty": fc["rate"], "false_certain": fc["failed"],
                "refinements": session.refinements,
                "refused": session.refused_explorations,
                "rmse": float(np.sqrt(np.mean(squared))),
                "rmse_certain": float(np.sqrt(np.mean(squared[certain]))) if certain.any()
                else float("nan"),
                "goal_error": float(np.mean(np.linalg.norm(means[:, -1] - self.goals,
                                                           axis=1)))}


class _Pictures(SessionObserver):
    """``function(skill)`` appended to :attr:`shots` at every recorded state (figures)."""

    def __init__(self, function) -> None:
        self.function = function
        self.shots: list = []

    def on_state(self, session, record) -> None:
        self.shots.append(self.function(session.skill))


def initial_skill(config: dict, teacher: DrawingTeacher, initial_goals: np.ndarray,
                  skill_settings: dict | None = None) -> Skill:
    skill = make_skill(skill_settings or config["skill"])
    for goal in initial_goals:
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill


def series(records: list[IterationRecord], unc_max: float, stopping: str) -> dict:
    """The per-iteration curves of one run, and the iteration at which it became certain."""
    last = records[-1]
    certain = (np.all(last.uncertainties < unc_max) if stopping == "all"
               else np.mean(last.uncertainties) < unc_max)
    return {
        "rmse": [r.metrics["rmse"] for r in records],
        "goal_error": [r.metrics["goal_error"] for r in records],
        "rmse_certain": [r.metrics["rmse_certain"] for r in records],
        "n_uncertain": [r.n_uncertain(unc_max) for r in records],
        "n_certain": [int(np.count_nonzero(r.uncertainties < unc_max)) for r in records],
        "certain_fraction": [float(np.mean(r.uncertainties < unc_max)) for r in records],
        "mean_uncertainty": [float(np.mean(r.uncertainties)) for r in records],
        "human_demonstrations": [r.human_demonstrations for r in records],
        "false_certainty": [r.metrics["false_certainty"] for r in records],
        "false_certain": [r.metrics["false_certain"] for r in records],
        "refinements": [r.metrics["refinements"] for r in records],
        "refused": [r.metrics["refused"] for r in records],
        "human_items": [r.human_demonstrations + r.metrics["refinements"] for r in records],
        "explorations": [r.explorations for r in records],
        "actions": [r.action for r in records],
        "iterations_to_certain": len(records) if certain else None,
    }


def snapshot(skill: Skill, goals: np.ndarray, unc_max: float) -> dict:
    """What a Fig. 4.1-style panel needs: predicted paths, their uncertainty, the data."""
    return {"means": skill.predict_mean(goals), "uncertainty": skill.uncertainty(goals),
            "demonstrations": [d.trajectory for d in skill.demonstrations],
            "contexts": skill.contexts, "goals": goals, "unc_max": unc_max}


def _setup(config: dict, seed: int):
    ws = workspace(config)
    rng = seed_rng(seed, 0)
    goals = ws.random_goals(config["n_goals"], rng)
    initial = ws.random_goals(config["n_initial"], rng)
    return ws, goals, initial


def _teacher(config, ws, seed):
    return DrawingTeacher(ws, imperfection=config["teacher"]["imperfection"],
                          random_state=seed_rng(seed, 1))


def _world(config, ws, seed):
    w = config.get("world", {})
    return DrawingWorld(ws, tracking_noise=w.get("tracking_noise", 0.02), lag=w.get("lag", 0.1),
                        random_state=seed_rng(seed, 3))


def _run(config: dict, seed: int, teacher: DrawingTeacher, skill: Skill, goals: np.ndarray, *,
         world: DrawingWorld | None = None, strategy: str = "max-uncertainty",
         rule: str = "max-uncertainty-below-trigger", pictures=None, learn=None,
         refine: dict | None = None, unc_max: float | None = None):
    """One teaching session over ``goals``: active request (no world) or self-exploration
    (with a learn rule spec and a :class:`~teachable.teaching.RefineWorst` spec, issue 13);
    returns its per-iteration series and the pictures taken at every state (or None).
    ``unc_max``: the gate's threshold (default: the config's)."""
    unc_max = config["unc_max"] if unc_max is None else unc_max
    observers = [PathErrors(teacher, goals, config["skill"]["n_steps"])]
    if pictures is not None:
        observers.insert(0, _Pictures(pictures))
    session = TeachingSession(skill, goals, unc_max=unc_max, world=world,
                              strategy=strategy, rule=rule, stopping=config["stopping"],
                              random_state=seed_rng(seed, 2), observers=observers)
    if world is None:
        records = active_request(session, teacher, max_iterations=config["max_iterations"])
    else:
        records = self_explore(session, teacher, max_iterations=config["max_iterations"],
                               learn=None if learn is None else make_learn_rule(learn),
                               refine=None if refine is None else RefineWorst(**refine))
    shots = observers[0].shots if pictures is not None else None
    return series(records, unc_max, config["stopping"]), shots


def _snapshots(goals: np.ndarray, unc_max: float, enabled: bool):
    """Fig. 4.1-style panels at every state, when ``enabled``."""
    return (lambda skill: snapshot(skill, goals, unc_max)) if enabled else None


# ------------------------------------------------------------------------------ active request
def run_active_request(config: dict, seed: int) -> dict:
    """One seed of the active-request experiment: every strategy on the same goals, initial
    demonstrations and teacher noise; plus the length-scale sensitivity sweep."""
    ws, goals, initial = _setup(config, seed)
    out: dict = {"seed": seed, "strategies": {}, "sensitivity": {}}
    pictures = _snapshots(goals, config["unc_max"], seed == config["snapshot_seed"])
    for name in config["strategies"]:
        teacher = _teacher(config, ws, seed)
        skill = initial_skill(config, teacher, initial)
        out["strategies"][name], shots = _run(config, seed, teacher, skill, goals,
                                              strategy=name, pictures=pictures)
        if shots:
            out.setdefault("snapshots", {})[name] = shots
    for scale in config.get("sensitivity", {}).get("length_scale", []):
        settings = {**config["skill"], "length_scale": scale}
        row = {}
        for name in config["sensitivity"]["strategies"]:
            teacher = _teacher(config, ws, seed)
            skill = initial_skill(config, teacher, initial, settings)
            row[name], _ = _run(config, seed, teacher, skill, goals, strategy=name)
        out["sensitivity"][str(scale)] = row
    return out


# ---------------------------------------------------------------------------- self-exploration
def run_self_exploration(config: dict, seed: int) -> dict:
    """One seed: self-exploration of the given goals vs active request alone (max-uncertainty),
    on the same goals and initial demonstrations."""
    ws, goals, initial = _setup(config, seed)
    out: dict = {"seed": seed, "strategies": {}}
    pictures = _snapshots(goals, config["unc_max"], seed == config["snapshot_seed"])
    for name in ("active-request", "self-exploration"):
        teacher = _teacher(config, ws, seed)
        skill = initial_skill(config, teacher, initial)
        world = _world(config, ws, seed) if name == "self-exploration" else None
        out["strategies"][name], shots = _run(config, seed, teacher, skill, goals, world=world,
                                              pictures=pictures)
        if shots:
            out.setdefault("snapshots", {})[name] = shots
    _run_variants(config, seed, ws, initial, goals, out)
    return out


def _run_variants(config: dict, seed: int, ws: DrawingWorkspace, initial: np.ndarray,
                  goals: np.ndarray, out: dict) -> None:
    """The config's ``variants`` (issue 13: self-exploration that keeps quality), each a
    ``{learn: <learn rule spec>, refine: {max_cost, budget}}`` on the thesis' rule and prior;
    optionally with ``skill:`` settings over the config's, ``gate: acceptance`` (unc_max
    calibrated to the sheet's acceptance test, :func:`~teachable.teaching.acceptance_threshold`,
    on the initial skill) and ``request: true`` (active request alone instead of Alg. 3)."""
    for name, spec in (config.get("variants") or {}).items():
        teacher = _teacher(config, ws, seed)
        skill = initial_skill(config, teacher, initial,
                              {**config["skill"], **spec.get("skill", {})})
        unc_max = variant_threshold(spec, skill, SHEET_ACCEPTANCE)
        request = spec.get("request", False)
        label = name if request else f"self-exploration, {name}"
        out["strategies"][label], _ = _run(
            config, seed, teacher, skill, goals,
            world=None if request else _world(config, ws, seed),
            learn=spec.get("learn"), refine=spec.get("refine"), unc_max=unc_max)
        if unc_max is not None:
            out["strategies"][label]["unc_max"] = unc_max


# --------------------------------------------------------------------------- grid exploration
def run_grid_exploration(config: dict, seed: int) -> dict:
    """One seed: self-exploration of an n x n grid of goals (thesis §4.1.3)."""
    ws = workspace(config)
    grid = ws.grid(config["grid_size"])
    initial = ws.random_goals(config["n_initial"], seed_rng(seed, 0))
    out: dict = {"seed": seed, "strategies": {}}
    prior_mean, thesis_rule = config["skill"]["prior_mean"], "max-uncertainty-below-trigger"
    variants = {"self-exploration": (prior_mean, thesis_rule)}
    for prior in config.get("compare_prior_means", []):
        variants[f"self-exploration, {prior} prior"] = (prior, thesis_rule)
    for rule in config.get("compare_rules", []):
        variants[f"self-exploration, {rule} rule"] = (prior_mean, rule)
    for name, (prior, rule) in variants.items():
        teacher = _teacher(config, ws, seed)
        skill = initial_skill(config, teacher, initial, {**config["skill"], "prior_mean": prior})
        maps = name == "self-exploration" and seed == config["snapshot_seed"]
        out["strategies"][name], shots = _run(
            config, seed, teacher, skill, grid, world=_world(config, ws, seed), rule=rule,
            pictures=(lambda s: {"uncertainty": s.uncertainty(grid), "contexts": s.contexts})
            if maps else None)
        if maps:
            out["maps"], out["grid"] = shots, grid
            out["final_paths"] = {"means": skill.predict_mean(grid),
                                  "uncertainty": skill.uncertainty(grid),
                                  "demonstrations": [d.trajectory for d in skill.demonstrations]}
    if config.get("compare_active_request"):
        teacher = _teacher(config, ws, seed)
        skill = initial_skill(config, teacher, initial)
        out["strategies"]["active-request"], _ = _run(config, seed, teacher, skill, grid)
    _run_variants(config, seed, ws, initial, grid, out)
    return out


# ------------------------------------------------------------------------------- statistics
def summarize(runs: list[dict], config: dict) -> dict:
    """Per strategy and iteration: mean and 95 % CI of RMSE, uncertain goals, human
    demonstrations; and the distribution of iterations until certain."""
    length = config["max_iterations"]
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "unc_max": config["unc_max"], "stopping": config["stopping"],
                     "strategies": {}}
    for name in runs[0]["strategies"]:
        per_seed = [r["strategies"][name] for r in runs]
        iterations = [s["iterations_to_certain"] for s in per_seed]
        reached = [i for i in iterations if i is not None]
        entry = {key: curve_stats([s[key] for s in per_seed], length)
                 for key in ("rmse", "rmse_certain", "goal_error", "n_uncertain",
                             "certain_fraction", "human_demonstrations", "explorations",
                             "mean_uncertainty", "false_certainty", "human_items")}
        entry["iterations_to_certain"] = {**mean_ci(reached),
                                          "median": float(np.median(reached)) if reached
                                          else None,
                                          "reached": len(reached), "runs": len(iterations),
                                          "values": iterations}
        finals = [s["rmse"][-1] for s in per_seed]
        entry["final_rmse"] = mean_ci(finals)
        entry["final_goal_error"] = mean_ci([s["goal_error"][-1] for s in per_seed])
        entry["final_human_demonstrations"] = mean_ci(
            [s["human_demonstrations"][-1] for s in per_seed])
        entry.update(_certainty_finals(per_seed))
        if "unc_max" in per_seed[0]:        # a variant with its own (calibrated) gate
            entry["unc_max"] = mean_ci([s["unc_max"] for s in per_seed])
        summary["strategies"][name] = entry
    if runs[0].get("sensitivity"):
        sensitivity = {}
        for scale in runs[0]["sensitivity"]:
            sensitivity[scale] = {}
            for name in runs[0]["sensitivity"][scale]:
                per_seed = [r["sensitivity"][scale][name] for r in runs]
                iterations = [s["iterations_to_certain"] for s in per_seed]
                reached = [i for i in iterations if i is not None]
                sensitivity[scale][name] = {
                    "iterations_to_certain": mean_ci(reached), "reached": len(reached),
                    "initial_uncertain": mean_ci([s["n_uncertain"][0] for s in per_seed]),
                    "final_rmse": mean_ci([s["rmse"][-1] for s in per_seed])}
        summary["sensitivity"] = sensitivity
    return summary


def _certainty_finals(per_seed: list[dict]) -> dict:
    """Issue 13's final numbers of one strategy: false certainty (mean over seeds, and pooled
    over all certain goals), human items (demonstrations + refinements), the path RMSE over
    the certain goals, and how far its mean curve rose above iteration 1."""
    failed = sum(s["false_certain"][-1] for s in per_seed)
    tested = sum(s["n_certain"][-1] for s in per_seed)
    length = max(len(s["rmse_certain"]) for s in per_seed)
    curve = curve_stats([s["rmse_certain"] for s in per_seed], length)["mean"]
    return {"final_false_certainty": mean_ci([s["false_certainty"][-1] for s in per_seed]),
            "final_pooled": {"tested": int(tested), "failed": int(failed),
                             "rate": failed / tested if tested else None},
            "final_human_items": mean_ci([s["human_items"][-1] for s in per_seed]),
            "final_refinements": mean_ci([s["refinements"][-1] for s in per_seed]),
            "refused_explorations": int(sum(s["refused"][-1] for s in per_seed)),
            "final_rmse_certain": mean_ci([s["rmse_certain"][-1] for s in per_seed]),
            "final_certain_fraction": mean_ci([s["certain_fraction"][-1] for s in per_seed]),
            "all_certain": int(sum(s["certain_fraction"][-1] >= 1.0 for s in per_seed)),
            "rmse_certain_rise": float(np.nanmax(curve) - curve[0])}


# ---------------------------------------------------------------------------------- outputs
def write_outputs(summary: dict, runs: list[dict], config: dict, out: Path) -> list[Path]:
    files = [write_csv(_long_rows(runs), out / "runs.csv"),
             write_csv(_summary_rows(summary), out / "curves.csv")]
    files.append(save(_curves_figure(summary, config), out / "curves.png"))
    files.append(save(_certainty_figure(summary), out / "false_certainty.png"))
    if config["name"] != "active-request":
        rmse_key = ("final_rmse_certain" if config["name"] == "grid-exploration"
                    else "final_rmse")
        files.append(save(tradeoff_figure(
            tradeoff_points(summary["strategies"], rmse_key),
            f"{config['name']}: the end of every strategy, mean and 95% CI over "
            f"{len(summary['seeds'])} seeds",
            "final path RMSE over the certain goals [cm]" if rmse_key == "final_rmse_certain"
            else "final path RMSE [cm]"), out / "tradeoff.png"))
    if "sensitivity" in summary:
        files.append(save(_sensitivity_figure(summary), out / "sensitivity.png"))
    snap_run = next((r for r in runs if "snapshots" in r), None)
    if snap_run is not None:
        for name, shots in snap_run["snapshots"].items():
            files.append(save(_snapshot_figure(shots, name, config, snap_run["seed"]),
                              out / f"paths_{name}.png"))
    map_run = next((r for r in runs if "maps" in r), None)
    if map_run is not None:
        files.append(save(_maps_figure(map_run, config), out / "certainty_maps.png"))
        files.append(save(_grid_paths_figure(map_run, config), out / "grid_paths.png"))
    return files


def _grid_paths_figure(run, config, every: int = 3):
    """Predicted paths to every ``every``-th grid goal at the end of one seed's exploration
    (all of them would hide each other), over the training data and all the grid's goals."""
    paths, grid = run["final_paths"], np.asarray(run["grid"])
    figure, ax = plt.subplots(figsize=(6, 6.4), layout="constrained")
    for demo in paths["demonstrations"]:
        ax.plot(demo[:, 0], demo[:, 1], color="0.75", lw=0.8)
    drawn = range(0, len(grid), every)
    for k in drawn:
        certain = paths["uncertainty"][k] < config["unc_max"]
        mean = np.asarray(paths["means"][k])
        ax.plot(mean[:, 0], mean[:, 1], color="C0" if certain else "C3", lw=0.8)
    ax.plot(grid[:, 0], grid[:, 1], "k.", ms=2)
    handles = [plt.Line2D([], [], color="C0", lw=1.5, label="predicted, certain (unc < "
                          f"unc_max = {config['unc_max']})"),
               plt.Line2D([], [], color="C3", lw=1.5, label="predicted, uncertain"),
               plt.Line2D([], [], color="0.75", lw=1.5,
                          label="training data (demonstrated and self-explored)"),
               plt.Line2D([], [], color="k", marker=".", ls="", label="grid goals (all)")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2,
              fontsize=7, frameon=False)
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    prior = "data mean" if config["skill"]["prior_mean"] == "mean" else "zero"
    nth = {1: "", 2: "second ", 3: "third "}.get(every, f"{every}th ")
    ax.set_title(f"grid exploration, seed {run['seed']}, final model (prior mean: {prior}):\n"
                 f"predicted paths to every {nth}grid goal ({len(drawn)} of {len(grid)} goals "
                 "drawn)", fontsize=9)
    return figure


def _long_rows(runs):
    rows = []
    for run in runs:
        for name, s in run["strategies"].items():
            for i, rmse in enumerate(s["rmse"]):
                rows.append({"seed": run["seed"], "strategy": name, "iteration": i + 1,
                             "rmse": rmse, "rmse_certain": s["rmse_certain"][i],
                             "goal_error": s["goal_error"][i],
                             "n_uncertain": s["n_uncertain"][i],
                             "certain_fraction": s["certain_fraction"][i],
                             "mean_uncertainty": s["mean_uncertainty"][i],
                             "human_demonstrations": s["human_demonstrations"][i],
                             "explorations": s["explorations"][i], "action": s["actions"][i]})
    return rows


def _summary_rows(summary):
    rows = []
    for name, entry in summary["strategies"].items():
        for i, it in enumerate(entry["rmse"]["iteration"]):
            row = {"strategy": name, "iteration": it}
            for key in ("rmse", "goal_error", "n_uncertain", "certain_fraction",
                        "human_demonstrations"):
                for stat in ("mean", "low", "high"):
                    row[f"{key}_{stat}"] = entry[key][stat][i]
            rows.append(row)
    return rows


def _band(ax, curve, color, label):
    x = np.asarray(curve["iteration"])
    ax.plot(x, curve["mean"], color=color, marker="o", ms=3, label=label)
    ax.fill_between(x, curve["low"], curve["high"], color=color, alpha=0.2, lw=0)


def _curves_figure(summary, config):
    grid = config["name"] == "grid-exploration"
    keys = (["certain_fraction", "rmse_certain", "goal_error", "human_demonstrations"] if grid
            else ["rmse", "goal_error", "n_uncertain", "human_demonstrations"])
    titles = {"rmse": "path RMSE vs the teacher [cm]",
              "rmse_certain": "path RMSE over certain goals [cm]",
              "goal_error": "end point to goal [cm]",
              "n_uncertain": f"goals with unc >= {summary['unc_max']}",
              "certain_fraction": f"certain area (unc < {summary['unc_max']})",
              "human_demonstrations": "human demonstrations used"}
    figure, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    n = len(summary["seeds"])
    for ax, key in zip(axes, keys, strict=True):
        for name, entry in summary["strategies"].items():
            _band(ax, entry[key], STRATEGY_COLORS.get(name, "k"), name)
        ax.set_title(titles[key])
        ax.set_xlabel("iteration")
        if key in ("rmse", "rmse_certain", "goal_error"):
            ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"{summary['experiment']}: mean and 95% CI over {n} seeds")
    figure.tight_layout()
    return figure


def _certainty_figure(summary):
    """False certainty and human items per iteration, every strategy."""
    figure, axes = plt.subplots(1, 2, figsize=(12, 3.8), layout="constrained")
    for k, (name, entry) in enumerate(summary["strategies"].items()):
        color = plt.get_cmap("tab20")(k % 20)       # one colour per strategy (up to 20)
        _band(axes[0], entry["false_certainty"], color, name)
        _band(axes[1], entry["human_items"], color, name)
    axes[0].set_title(f"false certainty: certain goals (unc < {summary['unc_max']}) failing "
                      "the acceptance test", fontsize=9)
    axes[1].set_title("human items (demonstrations + refinements)", fontsize=9)
    for ax in axes:
        ax.set_xlabel("iteration")
    axes[0].legend(fontsize=7)
    figure.suptitle(f"{summary['experiment']}: mean and 95% CI over {len(summary['seeds'])} "
                    "seeds", fontsize=10)
    return figure


def _sensitivity_figure(summary):
    figure, ax = plt.subplots(figsize=(5, 3.5))
    scales = sorted(summary["sensitivity"], key=float)
    names = list(summary["sensitivity"][scales[0]])
    for name in names:
        means = [summary["sensitivity"][s][name]["iterations_to_certain"]["mean"]
                 for s in scales]
        lows = [summary["sensitivity"][s][name]["iterations_to_certain"]["low"] for s in scales]
        highs = [summary["sensitivity"][s][name]["iterations_to_certain"]["high"]
                 for s in scales]
        x = [float(s) for s in scales]
        ax.errorbar(x, means, yerr=[np.subtract(means, lows), np.subtract(highs, means)],
                    marker="o", capsize=3, color=STRATEGY_COLORS.get(name, "k"), label=name)
    ax.set_xlabel("kernel length scale l [cm]")
    ax.set_ylabel("iterations until every goal certain")
    ax.set_title("How the thesis' threshold 0.2 moves with l")
    ax.legend(fontsize=8)
    figure.tight_layout()
    return figure


def _draw_panel(ax, shot, workspace_start, title):
    for demo in shot["demonstrations"]:
        ax.plot(demo[:, 0], demo[:, 1], color="0.7", lw=2)
    order = np.argsort(-np.asarray(shot["uncertainty"]))   # 1 = most uncertain (thesis)
    rank = np.empty(len(order), int)
    rank[order] = np.arange(1, len(order) + 1)
    for mean, unc, goal, r in zip(shot["means"], shot["uncertainty"], shot["goals"], rank,
                                  strict=True):
        color = "C3" if unc >= shot["unc_max"] else "C0"
        ax.plot(mean[:, 0], mean[:, 1], color=color, lw=1)
        ax.plot(*goal, "o", color=color, ms=4)
        ax.annotate(str(r), goal, textcoords="offset points", xytext=(3, 3), fontsize=7)
    ax.plot(*workspace_start, "ks", ms=4)
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-1, 11)
    ax.set_ylim(-1, 11)


def _snapshot_figure(shots, name, config, seed):
    n = min(len(shots), 8)
    figure, axes = plt.subplots(1, n, figsize=(2.6 * n, 3), squeeze=False)
    start = config.get("workspace", {}).get("start", (5.0, 0.0))
    for i, (ax, shot) in enumerate(zip(axes[0], shots[:n], strict=True)):
        n_unc = int(np.sum(np.asarray(shot["uncertainty"]) >= shot["unc_max"]))
        _draw_panel(ax, shot, start, f"iteration {i + 1}: {n_unc} uncertain")
    figure.suptitle(f"{name} (seed {seed}): red = unc >= {config['unc_max']}, blue = certain, "
                    "grey = data; numbers rank uncertainty (1 = highest)", fontsize=9)
    figure.tight_layout()
    return figure


def _maps_figure(run, config):
    maps, grid = run["maps"], np.asarray(run["grid"])
    n_side = config["grid_size"]
    picks = list(range(min(len(maps), 6)))
    if len(maps) > 6:
        picks[-1] = len(maps) - 1
    figure, axes = plt.subplots(1, len(picks), figsize=(2.6 * len(picks), 2.4), squeeze=False,
                                layout="constrained")
    low, high = grid.min(0), grid.max(0)
    for ax, i in zip(axes[0], picks, strict=True):
        unc = np.asarray(maps[i]["uncertainty"]).reshape(n_side, n_side)
        image = ax.imshow(unc, origin="lower", extent=[low[0], high[0], low[1], high[1]],
                          vmin=0, vmax=max(0.3, config["unc_max"] * 3), cmap="viridis")
        ax.contour(np.linspace(low[0], high[0], n_side), np.linspace(low[1], high[1], n_side),
                   unc, levels=[config["unc_max"]], colors="w", linewidths=1)
        contexts = np.asarray(maps[i]["contexts"])
        ax.plot(contexts[:, 0], contexts[:, 1], "r.", ms=4)
        ax.set_title(f"iteration {i + 1}: {np.mean(unc < config['unc_max']):.0%} certain",
                     fontsize=9)
    figure.colorbar(image, ax=axes[0].tolist(), shrink=0.9, pad=0.01, aspect=15, label="unc")
    figure.suptitle(f"grid exploration (seed {run['seed']}): white = unc_max "
                    f"{config['unc_max']}, red = training contexts", fontsize=9)
    return figure


