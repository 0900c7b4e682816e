"""The 2-D drawing experiments of thesis §4.1: active request (Tab. 4.1/4.2, Fig. 4.1/4.2),
self-exploration of given goals (Tab. 4.3/4.4, Fig. 4.3) and of an 18 x 18 grid (Tab. 4.5,
Fig. 4.4): their protocols, per-state metrics and statistics over seeds. The CSV files and
figures are written by :mod:`.drawing_figures`, the reports by :mod:`.drawing_report`.

RMSE (the thesis leaves it undefined): the root of the mean, over evaluation goals and time
steps, of the squared Euclidean distance between the predicted mean path and the teacher's
ideal (noise-free) path to that goal. Iteration 1 is the state after the initial demonstrations.
"""

from __future__ import annotations

import numpy as np

from teachable.promp import resample
from teachable.skill import Skill
from teachable.teaching import (
    Gate,
    IterationRecord,
    RefineWorst,
    SessionObserver,
    TeachingSession,
    active_request,
    false_certainty,
    make_learn_rule,
    self_explore,
)
from teachable.worlds.drawing import DrawingTeacher, DrawingWorkspace, DrawingWorld

from .acceptance import SHEET_ACCEPTANCE
from .common import (
    Refit,
    curve_stats,
    floor_stats,
    judged,
    make_skill,
    mean_ci,
    refit_stats,
    seed_rng,
    variant_threshold,
)
from .drawing_figures import write_outputs  # noqa: F401  (the registry finds it here)
from .drawing_report import (  # noqa: F401  (the registry finds the reports here)
    report_active_request,
    report_grid_exploration,
    report_self_exploration,
)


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
    (:data:`~.acceptance.SHEET_ACCEPTANCE`, on the commanded path: the sheet's pen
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
        certain = record.certain(session.gate)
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
    gate = Gate(unc_max, stopping=stopping)
    certain = records[-1].mastered(gate)
    return {
        "rmse": [r.metrics["rmse"] for r in records],
        "goal_error": [r.metrics["goal_error"] for r in records],
        "rmse_certain": [r.metrics["rmse_certain"] for r in records],
        "n_uncertain": [r.n_uncertain(gate) for r in records],
        "n_certain": [int(np.count_nonzero(r.certain(gate))) for r in records],
        "certain_fraction": [float(np.mean(r.certain(gate))) for r in records],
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


#: The random stream of the teacher whose own demonstrations are judged (:func:`judge_teacher`).
FLOOR_STREAM = 5


def judge_teacher(config: dict, ws: DrawingWorkspace, goals: np.ndarray, seed: int) -> dict:
    """The floor of the sheet's test: the teacher's own demonstrations of ``goals`` (a teacher
    with its own random stream), on the skill's phase grid, judged by
    :data:`~.acceptance.SHEET_ACCEPTANCE` against its noise-free paths, as the
    certain predictions are."""
    n_steps = config["skill"]["n_steps"]
    teacher = DrawingTeacher(ws, imperfection=config["teacher"]["imperfection"],
                             random_state=seed_rng(seed, FLOOR_STREAM))
    paths = np.array([resample(teacher.demonstrate(g), n_steps) for g in goals])
    reference = np.array([teacher.ideal_path(g, n_steps) for g in goals])
    return judged(SHEET_ACCEPTANCE.judge(paths, goals, reference,
                                         [ws.hits_obstacle(p) for p in paths]))


def _world(config, ws, seed):
    w = config.get("world", {})
    return DrawingWorld(ws, tracking_noise=w.get("tracking_noise", 0.02), lag=w.get("lag", 0.1),
                        random_state=seed_rng(seed, 3))


def _run(config: dict, seed: int, teacher: DrawingTeacher, skill: Skill, goals: np.ndarray, *,
         world: DrawingWorld | None = None, strategy: str = "max-uncertainty",
         rule: str = "max-uncertainty-below-trigger", pictures=None, learn=None,
         refine: dict | None = None, unc_max: float | None = None,
         refitter: Refit | None = None):
    """One teaching session over ``goals``: active request (no world) or self-exploration
    (with a learn rule spec and a :class:`~teachable.teaching.RefineWorst` spec);
    returns its per-iteration series and the pictures taken at every state (or None).
    ``unc_max``: the gate's threshold (default: the config's); ``refitter``: fits the
    hyperparameters after every item."""
    unc_max = config["unc_max"] if unc_max is None else unc_max
    observers = [PathErrors(teacher, goals, config["skill"]["n_steps"])]
    if pictures is not None:
        observers.insert(0, _Pictures(pictures))
    if refitter is not None:
        observers.insert(0, refitter)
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
    """The config's ``variants`` (self-exploration that keeps quality), each a
    ``{learn: <learn rule spec>, refine: {max_cost, budget}}`` on the thesis' rule and prior;
    optionally with ``skill:`` settings over the config's, ``gate: acceptance`` (unc_max
    calibrated to the sheet's acceptance test, :func:`~teachable.teaching.acceptance_threshold`,
    on the initial skill), ``request: true`` (active request alone instead of Alg. 3) and
    ``refit: true`` or ``kernel`` (hyperparameters fitted after every item, with or without
    sigma_s^2, :meth:`~.common.Refit.from_spec`)."""
    for name, spec in (config.get("variants") or {}).items():
        if spec is None:                # switched off (the quick form may leave some out)
            continue
        teacher = _teacher(config, ws, seed)
        refitter = Refit.from_spec(spec.get("refit"))
        settings = {**config["skill"], **spec.get("skill", {})}
        if refitter is not None:
            settings["fit_hyperparameters"] = True
        skill = initial_skill(config, teacher, initial, settings)
        if refitter is not None:
            refitter.fit(skill)
        unc_max = variant_threshold(spec, skill, SHEET_ACCEPTANCE)
        request = spec.get("request", False)
        label = name if request else f"self-exploration, {name}"
        out["strategies"][label], _ = _run(
            config, seed, teacher, skill, goals,
            world=None if request else _world(config, ws, seed),
            learn=spec.get("learn"), refine=spec.get("refine"), unc_max=unc_max,
            refitter=refitter)
        if unc_max is not None:
            out["strategies"][label]["unc_max"] = unc_max
        if refitter is not None:
            out["strategies"][label]["refit"] = refitter.digest(skill)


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
    out["teacher_floor"] = judge_teacher(config, ws, grid, seed)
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
        if "refit" in per_seed[0]:          # hyperparameters fitted after every item
            entry["refit"] = refit_stats([s["refit"] for s in per_seed])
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
    if all("teacher_floor" in r for r in runs):
        summary["teacher_floor"] = floor_stats([r["teacher_floor"] for r in runs])
    return summary


def _certainty_finals(per_seed: list[dict]) -> dict:
    """The final numbers of one strategy: false certainty (mean over seeds, and pooled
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
