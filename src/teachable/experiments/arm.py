"""The robot experiments of thesis §4.2 on a simulated KUKA iiwa (PyBullet, extra ``sim``).

* ``arm-refinement`` (§4.2.1, Table 4.6, Fig. 4.6-4.10): three kinesthetic demonstrations (goals
  4-6), then contexts 1, 2, 3 are executed and refined (Alg. 4) in turn; a pole stands before
  context 3. Run with fixed hyperparameters and, on the same seed, with hyperparameters re-fitted
  by marginal likelihood after every item; plus a sensitivity sweep over the length scale and the
  prior mean.
* ``arm-exploration`` (§4.2.2, Table 4.7, Fig. 4.11-4.13): self-exploration (Alg. 3) of a 10 x 10
  grid of goals on the table from three demonstrations.
* ``arm-joint-space`` (beyond the thesis, its §5 "Learning in Joint Space"): the same kinesthetic
  demonstrations learned as Cartesian EE paths (executed through IK) and as 7-D joint paths
  (executed directly); goal error, joint path length, pole contacts, uncertainty; and the
  refinement protocol of ``arm-refinement`` in both spaces.

Units: metres (contexts are EE target positions, trajectories EE positions), radians (joints).
RMSE (the thesis leaves it undefined): root of the mean over time steps (and contexts) of the
squared Euclidean distance between the predicted mean EE path and the teacher's noise-free path to
that goal. *Goal error*: distance from the end of a path (predicted, or executed and observed by
FK) to the goal. Iteration 1 is the state after the initial demonstrations; each later iteration
follows one more item (a refinement, a self-explored sample or a human demonstration).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace

import numpy as np

from ..skill import Skill
from ..teaching import (
    ARM_ACCEPTANCE,
    RefineWorst,
    SessionObserver,
    TeachingSession,
    active_request,
    execute_prediction,
    false_certainty,
    make_learn_rule,
    refine,
    self_explore,
)
from ..teaching.workspace import OutsideWorkspaceError
from ..worlds.arm import ArmScene, ArmWorld, KinestheticTeacher, path_length
from .arm_figures import write_outputs  # noqa: F401  (the registry finds it here)
from .arm_report import (  # noqa: F401  (the registry finds the reports here)
    report_exploration,
    report_joint_space,
    report_refinement,
)
from .arm_setup import (
    FINE_GRID,
    ee_paths,
    execution_row,
    joint_settings,
    kernel_parameters,
    make_scene,
    make_teacher,
    make_world,
    path_rmse,
    speed_counts,
)
from .arm_summary import summarize  # noqa: F401  (the registry finds it here)
from .common import make_skill, seed_rng, variant_threshold

#: Offset of the evaluation arm's seed: its observation noise never meets the teaching's.
EVALUATION_STREAM = 1_000_003


# ------------------------------------------------------------------------------ refinement
class _SkillStates(SessionObserver):
    """The skill's state after the initial demonstrations and after every correction:
    per-goal path RMSE, goal error, uncertainty and kernel (with ``refit``, the
    hyperparameters are re-fitted first, timed)."""

    def __init__(self, world: ArmWorld, goals: np.ndarray, reference: np.ndarray, *,
                 refit: bool, keep_paths: bool) -> None:
        self.world, self.goals, self.reference = world, goals, reference
        self.refit, self.keep_paths = refit, keep_paths
        self.states: list[dict] = []
        self.refit_seconds: list[float] = []

    def refit_now(self, skill: Skill) -> None:
        if self.refit:
            t0 = time.perf_counter()
            skill.fit_hyperparameters(fit_promp_noise=False)   # the thesis: fixed sigma_ProMP
            self.refit_seconds.append(time.perf_counter() - t0)

    def record(self, skill: Skill, refined: int | None) -> None:
        ee = ee_paths(self.world, skill.predict_mean(self.goals))
        state = {"refined": refined, "rmse": path_rmse(ee, self.reference),
                 "goal_error": np.linalg.norm(ee[:, -1] - self.goals, axis=1),
                 "uncertainty": skill.uncertainty(self.goals), "kernel": kernel_parameters(skill)}
        if self.keep_paths:
            state["means"] = ee
        self.states.append(state)

    def on_item(self, session, item) -> None:
        if item.source == "refinement":      # Alg. 4: a correction of candidate goal c
            self.refit_now(session.skill)
            self.record(session.skill, item.candidate)


def _refine_each(session: TeachingSession, teacher: KinestheticTeacher, states: _SkillStates,
                 config: dict, judge=None) -> tuple[list[dict], dict, list, list]:
    """Execute and refine (Alg. 4) the goals ``config["execute"]`` in turn.

    Returns the execution rows, per context the first and last state index of its refinement,
    and the refinement steps and the teacher's corrected EE paths of the last context.
    """
    goals, unc_max = session.candidates, session.unc_max
    executions: list[dict] = []
    bounds: dict[int, tuple[int, int]] = {}
    steps: list = []
    for c in config["execute"]:
        before, recorded = len(states.states) - 1, len(teacher.recordings)
        steps = refine(session, teacher, goals[c], max_refinements=config["max_refinements"])
        bounds[c] = (before, len(states.states) - 1)
        if judge is not None:
            judge(f"after context {c + 1}")
        for k, step in enumerate(steps):
            row = execution_row(step.execution, goals[c], step.uncertainty, unc_max)
            judged = teacher.judge(goals[c], step.execution.trajectory)
            row.update(context=c + 1, attempt=k, corrected=step.corrected,
                       teacher_rmse=judged["rmse"], clearance=judged["clearance"])
            executions.append(row)
    corrections = [r.info["ee_path"] for r in teacher.recordings[recorded:]]
    return executions, bounds, steps, corrections


def _final_executions(session: TeachingSession, executed) -> list[dict]:
    """One execution through the gate per executed goal (Alg. 1 semantics: uncertain ->
    slow)."""
    rows = []
    for c in executed:
        gated = session.execute_prediction(session.candidates[c])
        row = execution_row(gated.execution, gated.context, gated.uncertainty, session.unc_max)
        row["context"] = c + 1
        rows.append(row)
    return rows


def _moves(states: list[dict], bounds: dict, keep_paths: bool) -> dict:
    """How refining each context moved the predictions of all goals."""
    moves = {}
    for c, (i0, i1) in bounds.items():
        a, b = states[i0], states[i1]
        entry = {"goal_error_before": a["goal_error"], "goal_error_after": b["goal_error"],
                 "uncertainty_before": a["uncertainty"],
                 "uncertainty_after": b["uncertainty"], "items": i1 - i0}
        if keep_paths:
            entry["displacement"] = path_rmse(a["means"], b["means"])
        moves[str(c + 1)] = entry
    return moves


def refinement_protocol(config: dict, seed: int, settings: dict, *, refit: bool = False,
                        space: str = "cartesian", keep_paths: bool = False,
                        images: bool = False, certainty: bool = False) -> dict:
    """Thesis §4.2.1: demonstrate goals ``initial``, then execute and refine the goals ``execute``
    one after the other; the state of the skill is recorded after every item.

    Returns a JSON-able dict: ``states`` (per iteration: per-goal path RMSE, goal error,
    uncertainty, kernel), ``executions`` (every robot execution with its uncertainty, speed,
    contacts, ...), ``final`` (one gated execution per executed context at the end),
    ``moves`` (how refining one context moved the predictions of the others), timings.
    """
    scene = make_scene(config, seed)
    goals = scene.goal_contexts()
    unc_max = config["unc_max"]
    if space == "joint":
        settings, unc_max = joint_settings(config, settings)
    started = time.perf_counter()
    with make_world(config, scene, seed, space) as world, \
            _evaluation_world(config, scene, seed, certainty) as judge_world:
        teacher = make_teacher(config, world, seed)
        reference = np.array([teacher.ideal_path(g, settings["n_steps"]) for g in goals])
        skill = make_skill(settings)
        states = _SkillStates(world, goals, reference, refit=refit, keep_paths=keep_paths)
        for i in config["initial"]:
            skill.add_demonstration(goals[i], teacher.demonstrate(goals[i]))
            states.refit_now(skill)
        n_demo_recordings = len(teacher.recordings)
        states.record(skill, None)
        session = TeachingSession(skill, goals, unc_max=unc_max, world=world,
                                  slow_speed=config["slow_speed"], observers=[states])
        certainty_points: list[dict] = []

        def judge(when: str) -> None:      # issue 13: false certainty over the six goals
            certainty_points.append({"after": when, **judge_certain(
                skill, judge_world, goals, reference, unc_max),
                "human_items": len(config["initial"]) + session.refinements})

        if certainty:
            judge("initial demonstrations")
        executions, bounds, last_steps, corrections = _refine_each(
            session, teacher, states, config, judge if certainty else None)
        final = _final_executions(session, config["execute"])
        out = {"states": states.states, "executions": executions, "final": final,
               "moves": _moves(states.states, bounds, keep_paths),
               "teacher_contacts": sum(r.info["pole_contact"] for r in teacher.recordings),
               "refit_seconds": states.refit_seconds, "seconds": time.perf_counter() - started,
               "unc_max": unc_max, "goals": goals}
        if certainty:
            out["certainty"] = certainty_points
        first_c3, last_c3 = last_steps[0].execution, last_steps[-1].execution
        if keep_paths:
            out["paths"] = {"demonstrations": [r.info["ee_path"]
                                               for r in teacher.recordings[:n_demo_recordings]],
                            "c3_before": first_c3.info["ee_path"],
                            "c3_corrections": corrections,
                            "c3_after": last_c3.info["ee_path"], "reference": reference}
        if images:
            out["images"] = _refinement_images(world, first_c3, last_c3)
    return out


def _refinement_images(world: ArmWorld, before, after) -> dict:
    k = int(np.argmin(before.info["pole_distances"]))
    orange, blue = (1.0, 0.55, 0.0, 1.0), (0.1, 0.3, 1.0, 1.0)
    return {
        "scene": world.render(640, 480),
        "c3_contact": world.render(640, 480, joints=before.info["joint_path"][k],
                                   paths=[(before.info["ee_path"], orange)]),
        "c3_refined": world.render(640, 480,
                                   joints=after.info["joint_path"][
                                       int(np.argmin(after.info["pole_distances"]))],
                                   paths=[(before.info["ee_path"], orange),
                                          (after.info["ee_path"], blue)]),
    }


def _protocol_digest(result: dict, config: dict) -> dict:
    """The few numbers of one protocol run the sweeps compare."""
    executed = config["execute"]
    first = result["states"][0]
    rows = result["executions"]
    last_context = executed[-1] + 1
    c3 = [r for r in rows if r["context"] == last_context]
    return {
        "initially_uncertain": int(sum(first["uncertainty"][c] >= result["unc_max"]
                                       for c in executed)),
        "refinements": {str(c + 1): sum(r["corrected"] for r in rows if r["context"] == c + 1)
                        for c in executed},
        "c3_first_contact": bool(c3[0]["pole_contact"]),
        "c3_last_contact": bool(c3[-1]["pole_contact"]),
        "c3_contact_free_after": next((r["attempt"] for r in c3 if not r["pole_contact"]), None),
        "final_goal_error": {str(r["context"]): r["goal_error"] for r in result["final"]},
        "final_contacts": sum(r["pole_contact"] for r in result["final"]),
        "speed": speed_counts(rows + result["final"]),
        "seconds": result["seconds"],
    }


def run_refinement(config: dict, seed: int) -> dict:
    """One seed of ``arm-refinement``: fixed and re-fitted hyperparameters on the same
    demonstrations' random streams, and the sensitivity sweep."""
    snap = seed == config["snapshot_seed"]
    out: dict = {"seed": seed, "modes": {}, "sensitivity": {}}
    fixed = refinement_protocol(config, seed, config["skill"], keep_paths=snap, images=snap,
                                certainty=True)
    out["images"] = fixed.pop("images", None)
    out["modes"]["fixed"] = fixed
    if config.get("refit", True):
        settings = {**config["skill"], "fit_hyperparameters": True}
        out["modes"]["refit"] = refinement_protocol(config, seed, settings, refit=True)
    sweep = config.get("sensitivity", {})
    for scale in sweep.get("length_scale", []):
        if scale == config["skill"]["length_scale"]:
            result = fixed
        else:
            result = refinement_protocol(config, seed, {**config["skill"], "length_scale": scale})
        out["sensitivity"][f"l={scale:g}"] = _protocol_digest(result, config)
    for prior in sweep.get("prior_mean", []):
        result = refinement_protocol(config, seed, {**config["skill"], "prior_mean": prior})
        out["sensitivity"][f"prior={prior}"] = _protocol_digest(result, config)
    out["digest"] = {mode: _protocol_digest(r, config) for mode, r in out["modes"].items()}
    return out


# ------------------------------------------------------------------------------ false certainty
def judge_certain(skill: Skill, world: ArmWorld, contexts: np.ndarray, reference: np.ndarray,
                  unc_max: float) -> dict:
    """The false certainty of ``skill`` on ``contexts`` (issue 13): every context with
    ``unc < unc_max`` is executed through the gate (full speed) in ``world`` — a world apart
    from the teaching one, so that the teaching's random streams do not move — and judged by
    :data:`~teachable.teaching.ARM_ACCEPTANCE` against the teacher's own paths ``reference``
    (K, n_steps, 3); end point and path from forward kinematics of the measured joints. A
    certain prediction the gate refuses for leaving the workspace counts as failed (unsafe)."""
    unc = skill.uncertainty(contexts)
    certain = np.flatnonzero(unc < unc_max)
    if certain.size == 0:
        return {"rate": None, "tested": 0, "failed": 0, "end": 0, "path": 0, "length": 0,
                "unsafe": 0}
    paths, unsafe = [], []
    for k in certain:
        try:
            info = execute_prediction(skill, world, contexts[k], unc_max).execution.info
        except OutsideWorkspaceError:       # refused by the gate: certain, and unsafe
            paths.append(skill.predict_mean(contexts[k][None])[0])
            unsafe.append(True)
            continue
        paths.append(info["ee_path"])
        unsafe.append(bool(info["collision"] or info["joint_limit_violations"]))
    verdicts = ARM_ACCEPTANCE.judge(np.array(paths), contexts[certain], reference[certain],
                                    unsafe)
    out = false_certainty(verdicts, np.ones(len(certain), bool))
    out["path_rmse"] = float(np.sqrt(np.mean(verdicts.path_rmse ** 2)))
    out["length_ratio"] = float(np.mean(verdicts.length_ratio))
    return out


def evaluation_cells(grid_size: int, per_side: int) -> np.ndarray:
    """Indices of an evenly spaced ``per_side`` x ``per_side`` sub-grid (corners included) of
    a row-major ``grid_size`` x ``grid_size`` grid."""
    picks = np.unique(np.round(np.linspace(0, grid_size - 1, per_side)).astype(int))
    return np.array([r * grid_size + c for r in picks for c in picks])


class _CertaintyWatch(SessionObserver):
    """False certainty (:func:`judge_certain`) on the evaluation cells at iteration 1 and every
    ``every`` iterations; the loop's driver adds the final state."""

    def __init__(self, world: ArmWorld, cells: np.ndarray, reference: np.ndarray,
                 every: int, first: dict | None = None) -> None:
        self.world, self.cells, self.reference, self.every = world, cells, reference, every
        self.first = first          # iteration 1 is shared by every strategy of a seed
        self.points: list[dict] = []

    def judge(self, session, iteration: int) -> None:
        if self.points and self.points[-1]["iteration"] == iteration:
            return
        result = judge_certain(session.skill, self.world, session.candidates[self.cells],
                               self.reference[self.cells], session.unc_max)
        self.points.append({"iteration": iteration, **result,
                            "human_items": session.human_demonstrations + session.refinements})

    def on_state(self, session, record) -> None:
        if record.iteration == 1 and self.first is not None:
            self.points.append(dict(self.first))
        elif record.iteration == 1 or record.iteration % self.every == 0:
            self.judge(session, record.iteration)


# ------------------------------------------------------------------------------ exploration
def clean_execution(execution) -> bool:
    """Learn only from executions that touched neither the pole nor the table and asked for no
    joint beyond its limits (beyond the thesis: the safety report decides what the robot may
    learn from itself); used as ``self_explore(..., learn=clean_execution)``."""
    info = execution.info
    return not (info["collision"] or info["joint_limit_violations"])


class _GridWatch(SessionObserver):
    """What ``arm-exploration`` measures at every state over the grid (certain fraction and
    fine-grid area, path RMSE, goal error, length ratio; uncertainty maps when ``snap``) and
    one row per execution (with the uncertainty the gate saw)."""

    def __init__(self, grid: np.ndarray, fine: np.ndarray, reference: np.ndarray,
                 unc_max: float, snap: bool) -> None:
        self.grid, self.fine, self.reference, self.unc_max = grid, fine, reference, unc_max
        self.reference_length = np.array([path_length(r) for r in reference])
        self.snap = snap
        self.maps: list[dict] = []
        self.cells: dict = {}
        self.rows: list[dict] = []

    def on_state(self, session, record) -> dict:
        s, grid, unc_max = session.skill, self.grid, self.unc_max
        means = s.predict_mean(grid)
        unc = s.uncertainty(grid)
        certain = unc < unc_max
        rmse = path_rmse(means, self.reference)
        goal_error = np.linalg.norm(means[:, -1] - grid, axis=1)
        length_ratio = np.array([path_length(m) for m in means]) / self.reference_length
        if self.snap:
            self.maps.append({"uncertainty": unc, "contexts": s.contexts.copy()})
        cells = {"rmse": rmse, "goal_error": goal_error, "uncertainty": unc}
        self.cells.setdefault("first", cells)
        self.cells["last"] = cells
        squared = _mean_over(rmse**2, certain)
        return {"certain_fraction": float(np.mean(certain)),
                "certain_area_fine": float(np.mean(s.uncertainty(self.fine) < unc_max)),
                "rmse": float(np.sqrt(np.mean(rmse**2))),
                "rmse_certain": None if squared is None else float(np.sqrt(squared)),
                "goal_error": float(np.mean(goal_error)),
                "goal_error_certain": _mean_over(goal_error, certain),
                "length_ratio_certain": _mean_over(length_ratio, certain),
                "refinements": session.refinements,
                "refused": session.refused_explorations}

    def on_execution(self, session, gated) -> None:
        # before the sample is learned: the uncertainty the gate saw
        row = execution_row(gated.execution, gated.context, gated.uncertainty, self.unc_max)
        row["cell"] = int(gated.candidate)
        self.rows.append(row)


def _mean_over(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.mean(values[mask])) if mask.any() else None


def _growth(series: dict) -> dict:
    """Whether and how steadily the certain area (grid cells and fine grid) grew."""
    certain = np.asarray(series["certain_fraction"])
    fine_area = np.asarray(series["certain_area_fine"])
    return {"area_never_fell": bool(np.all(np.diff(certain) >= -1e-12)),
            "area_grew_every_iteration": bool(np.all(np.diff(certain) > 0)),
            "growth_fraction": float(np.mean(np.diff(certain) > 0)) if len(certain) > 1
            else 0.0,
            "grew_first_5": bool(np.all(np.diff(certain[:6]) > 0)),
            "fine_area_never_fell": bool(np.all(np.diff(fine_area) >= -1e-12)),
            "fine_growth_fraction": (float(np.mean(np.diff(fine_area) > 0))
                                     if len(fine_area) > 1 else 0.0),
            # iterations from the start during which the area grew every time
            "fine_growth_streak": int(np.argmin(np.append(np.diff(fine_area) > 0, False)))}


def run_exploration(config: dict, seed: int, settings: dict | None = None,
                    max_iterations: int | None = None, snapshot: bool | None = None,
                    clean: bool = False, rule: str = "max-uncertainty-below-trigger", *,
                    learn=None, refine_worst: dict | None = None, request: bool = False,
                    certainty: bool = False, first_certainty: dict | None = None,
                    gate=None) -> dict:
    """One seed of ``arm-exploration``: Alg. 3 on an n x n grid of table goals (``clean``:
    learn only from executions without contacts or limit violations, :func:`clean_execution`;
    ``learn``: a learn rule spec, ``refine_worst``: a :class:`~teachable.teaching.RefineWorst`
    spec; ``request``: active request alone instead of Alg. 3; ``certainty``: measure the
    false certainty on the config's evaluation cells in a second world, issue 13;
    ``first_certainty``: the seed's iteration-1 judgement, the same for every strategy of the
    config's skill and gate; ``gate``: ``"acceptance"`` for unc_max calibrated to the arm's
    acceptance test on the initial skill, a number, or None for the config's)."""
    settings = settings or config["skill"]
    snap = seed == config["snapshot_seed"] if snapshot is None else snapshot
    scene = make_scene(config, seed)
    grid = scene.grid(config["grid_size"])
    # the grid cells are the goal marks of this scene (pictures only)
    scene = replace(scene, goals=tuple(tuple(g[:2]) for g in grid), n_highlighted=0)
    initial = scene.random_contexts(config["n_initial"], seed_rng(seed, 0))
    started = time.perf_counter()
    evaluate = config.get("evaluate", {})
    with make_world(config, scene, seed) as world, \
            _evaluation_world(config, scene, seed, certainty) as judge_world:
        teacher = make_teacher(config, world, seed)
        reference = np.array([teacher.ideal_path(g, settings["n_steps"]) for g in grid])
        skill = make_skill(settings)
        for g in initial:
            skill.add_demonstration(g, teacher.demonstrate(g))
        unc_max = variant_threshold({"gate": gate}, skill, ARM_ACCEPTANCE) or config["unc_max"]
        # the certain *area*: the fraction of the grid region (sampled on a fine 40 x 40 grid)
        # where unc < unc_max; the 10 x 10 cells only change in steps of 1 %
        watch = _GridWatch(grid, scene.grid(FINE_GRID), reference, unc_max, snap)
        observers: list[SessionObserver] = [watch]
        if certainty:
            cells = evaluation_cells(config["grid_size"], evaluate.get("cells_per_side", 4))
            observers.append(_CertaintyWatch(judge_world, cells, reference,
                                             evaluate.get("every", 30), first_certainty))
        session = TeachingSession(skill, grid, unc_max=unc_max, world=world, rule=rule,
                                  stopping=config["stopping"], random_state=seed_rng(seed, 2),
                                  observers=observers)
        n_iterations = max_iterations or config["max_iterations"]
        if request:
            records = active_request(session, teacher, max_iterations=n_iterations)
        else:
            rule_spec = make_learn_rule(learn) if learn is not None else None
            records = self_explore(session, teacher, max_iterations=n_iterations,
                                   learn=clean_execution if clean else rule_spec,
                                   refine=None if refine_worst is None
                                   else RefineWorst(**refine_worst))
        if certainty:
            observers[-1].judge(session, len(records))
        image = None
        if snap:
            image = world.render(640, 480, points=skill.contexts,
                                 camera={"yaw": 75.0, "pitch": -45.0, "distance": 1.45})
    series = {key: [r.metrics[key] for r in records] for key in records[0].metrics}
    series.update(human_demonstrations=[r.human_demonstrations for r in records],
                  explorations=[r.explorations for r in records],
                  actions=[r.action for r in records],
                  mean_uncertainty=[float(np.mean(r.uncertainties)) for r in records])
    out = {"seed": seed, "series": series, "executions": watch.rows,
           "speed": speed_counts(watch.rows), "cells": watch.cells, "initial": initial,
           "seconds": time.perf_counter() - started, "unc_max": unc_max, **_growth(series)}
    if certainty:
        out["certainty"] = observers[-1].points
        out["learned_unsafe"] = _learned_unsafe(session, watch.rows)
    if snap:
        out.update(maps=watch.maps, grid=grid, image=image,
                   final_means=skill.predict_mean(grid), reference=reference)
    return out


def _learned_unsafe(session: TeachingSession, rows: list[dict]) -> int:
    """Explorations learned although the world reported a contact or a limit violation (and
    not replaced by a human's correction since)."""
    corrected = [item.context for item in session.items if item.source == "refinement"]
    learned = {item.candidate for item in session.items if item.source == "exploration"
               and not any(np.allclose(item.context, c) for c in corrected)}
    return sum(1 for r in rows if r["cell"] in learned
               and (r["pole_contact"] or r["table_contact"] or r["joint_limit_violations"]))


@contextlib.contextmanager
def _evaluation_world(config: dict, scene: ArmScene, seed: int, needed: bool):
    """A second arm for the false-certainty executions (its own random stream), or None."""
    if not needed:
        yield None
        return
    with make_world(config, scene, seed + EVALUATION_STREAM) as world:
        yield world


def run_exploration_seed(config: dict, seed: int) -> dict:
    """``arm-exploration`` for one seed, with the length-scale sweep (shorter runs), and the
    strategies of issue 13 (active request alone, the variants of self-exploration), each with
    its false certainty."""
    out = run_exploration(config, seed, certainty=True)
    out["strategies"] = {}
    first = out["certainty"][0]
    if config.get("compare_active_request"):
        out["strategies"]["active-request"] = _strategy_digest(run_exploration(
            config, seed, snapshot=False, request=True, certainty=True,
            first_certainty=first))
    for name, spec in (config.get("variants") or {}).items():
        own_model = "skill" in spec or "gate" in spec     # its own iteration 1
        request = spec.get("request", False)
        digest = _strategy_digest(run_exploration(
            config, seed, {**config["skill"], **spec.get("skill", {})}, snapshot=False,
            certainty=True, learn=spec.get("learn"), refine_worst=spec.get("refine"),
            request=request, first_certainty=None if own_model else first,
            gate=spec.get("gate")))
        out["strategies"][name if request else f"self-exploration, {name}"] = digest
    sweep = config.get("sensitivity", {})
    out["sensitivity"] = {}
    thesis_rule = "max-uncertainty-below-trigger"
    variants = ([(f"l={v:g}", {"length_scale": v}, False, thesis_rule)
                 for v in sweep.get("length_scale", [])]
                + [(f"sigma_s^2={v:g}", {"noise": v}, False, thesis_rule)
                   for v in sweep.get("noise", [])]
                + ([("learn only clean executions", {}, True, thesis_rule)]
                   if sweep.get("clean") else [])
                + [(f"exploration rule {r}", {}, False, r) for r in sweep.get("rules", [])])
    for key, change, clean, rule in variants:
        full_length = clean or rule != thesis_rule     # compared with the main run
        result = run_exploration(config, seed, {**config["skill"], **change},
                                 max_iterations=(config["max_iterations"] if full_length
                                                 else sweep.get("max_iterations")),
                                 snapshot=False, clean=clean, rule=rule)
        s = result["series"]
        out["sensitivity"][key] = {
            "initial_area": s["certain_fraction"][0], "final_area": s["certain_fraction"][-1],
            "iterations": len(s["certain_fraction"]),
            "humans": s["human_demonstrations"][-1] - config["n_initial"],
            "goal_error_certain": s["goal_error_certain"][-1],
            "rmse": s["rmse"][-1], "length_ratio_certain": s["length_ratio_certain"][-1],
            "table_contacts": result["speed"]["table_contacts"],
            "joint_limit_violations": result["speed"]["joint_limit_violations"],
            "explorations": s["explorations"][-1],
            "growth_fraction": result["growth_fraction"],
            "fine_growth_fraction": result["fine_growth_fraction"]}
    return out


def _strategy_digest(result: dict) -> dict:
    """What the trade-off of issue 13 needs of one strategy's run."""
    s = result["series"]
    return {"series": {k: s[k] for k in ("certain_fraction", "rmse", "rmse_certain",
                                         "length_ratio_certain", "goal_error_certain",
                                         "human_demonstrations", "refinements",
                                         "explorations", "refused")},
            "certainty": result["certainty"], "learned_unsafe": result["learned_unsafe"],
            "speed": result["speed"], "unc_max": result["unc_max"]}


# ------------------------------------------------------------------------------ joint space
def _ideal_teacher_runs(world: ArmWorld, teacher: KinestheticTeacher,
                        goals: np.ndarray, n_steps: int) -> list:
    """The noise-free teacher's own paths to ``goals`` moved on the arm at full speed (the
    reference the predictions are measured against: not a prediction, so not the gate's)."""
    return [world.execute(teacher.ideal_path(g, n_steps)) for g in goals]


def _test_rows(session: TeachingSession, test: np.ndarray, reference: np.ndarray,
               reference_joint_length: np.ndarray) -> tuple[list[dict], list]:
    """One execution through the gate per test goal (uncertain -> slow), with the joint-space
    comparison's measures; and the executions."""
    signal_variance = kernel_parameters(session.skill)["signal_variance"]
    rows, executions = [], []
    for k, g in enumerate(test):
        gated = session.execute_prediction(g)
        executions.append(gated.execution)
        info = gated.execution.info
        row = execution_row(gated.execution, g, gated.uncertainty, session.unc_max)
        row.update(test=k, certain=gated.certain,
                   weight_variance_ratio=gated.prediction.weight_variance / signal_variance,
                   joint_length_ratio=info["joint_path_length"] / reference_joint_length[k],
                   path_rmse=float(path_rmse(info["ee_path"][None], reference[k][None])[0]),
                   joint_reversals=_reversals(info["joint_path"]))
        rows.append(row)
    return rows, executions


def _paths_of(execution) -> dict:
    return {"joint_path": execution.info["joint_path"], "ee_path": execution.info["ee_path"]}


def _encoding_end_error(skills: dict, world: ArmWorld, reference_runs: list) -> dict:
    """What the ProMP encoding alone (ridge 0.01) does to the end point in each space."""
    encoder_c, encoder_j = skills["cartesian"].encoder, skills["joint"].encoder
    return {
        "cartesian": [float(np.linalg.norm(encoder_c.decode(encoder_c.encode(
            r.info["ee_path"]))[-1] - r.info["ee_path"][-1])) for r in reference_runs],
        "joint": [float(np.linalg.norm(world.forward_kinematics(encoder_j.decode(
            encoder_j.encode(r.info["joint_path"]))[-1]) - r.info["ee_path"][-1]))
            for r in reference_runs]}


def run_joint_space(config: dict, seed: int) -> dict:
    """One seed of ``arm-joint-space``: the same kinesthetic demonstrations learned in Cartesian
    and in joint space, evaluated on the same test goals; then the refinement protocol in both
    spaces."""
    scene = make_scene(config, seed)
    goals = scene.goal_contexts()
    rng = seed_rng(seed, 0)
    train = np.vstack([goals[config["initial"]],
                       _free_contexts(scene, config["n_train_extra"], rng)])
    test = np.vstack([goals[config["execute"]], _free_contexts(scene, config["n_test"], rng)])
    settings_j, unc_max_j = joint_settings(config)
    settings_c, unc_max_c = config["skill"], config["unc_max"]
    snap, k_shown = seed == config["snapshot_seed"], config["execute"][-1]
    out: dict = {"seed": seed, "spaces": {}, "refinement": {}}
    with make_world(config, scene, seed) as world_c, \
            make_world(config, scene, seed, "joint") as world_j:
        teacher = make_teacher(config, world_c, seed)
        recordings = [teacher.record_demonstration(g) for g in train]
        skills = {"cartesian": make_skill(settings_c), "joint": make_skill(settings_j)}
        for g, r in zip(train, recordings, strict=True):
            skills["cartesian"].add_demonstration(g, r.info["ee_path"])
            skills["joint"].add_demonstration(g, r.info["joint_path"])
        ideal = KinestheticTeacher(world_c, imperfection=0.0, **{
            k: v for k, v in config.get("teacher", {}).items() if k != "imperfection"})
        n_steps = settings_c["n_steps"]
        reference = np.array([ideal.ideal_path(g, n_steps) for g in test])
        reference_runs = _ideal_teacher_runs(world_c, ideal, test, n_steps)
        reference_joint_length = np.array([r.info["joint_path_length"] for r in reference_runs])
        examples = {}
        for space, world, unc_max in (("cartesian", world_c, unc_max_c),
                                      ("joint", world_j, unc_max_j)):
            session = TeachingSession(skills[space], unc_max=unc_max, world=world,
                                      slow_speed=config["slow_speed"])
            rows, executions = _test_rows(session, test, reference, reference_joint_length)
            if snap:
                examples[space] = _paths_of(executions[k_shown])
            out["spaces"][space] = {"rows": rows, "speed": speed_counts(rows),
                                    "unc_max": unc_max}
        if snap:
            examples["reference"] = _paths_of(reference_runs[k_shown])
            out["examples"], out["test"] = examples, test
        out["reference_reversals"] = [_reversals(r.info["joint_path"]) for r in reference_runs]
        out["encoding_end_error"] = _encoding_end_error(skills, world_c, reference_runs)
        out["reference_contacts"] = sum(r.info["pole_contact"] for r in reference_runs)
    for space in ("cartesian", "joint"):
        result = refinement_protocol(config, seed, config["skill"], space=space)
        out["refinement"][space] = _protocol_digest(result, config)
        joint_lengths = [r["joint_path_length"] for r in result["final"]]
        out["refinement"][space]["final_joint_path_length"] = joint_lengths
    return out


def _free_contexts(scene: ArmScene, n: int, rng, min_distance: float = 0.15) -> np.ndarray:
    """``n`` random table contexts at least ``min_distance`` (m) from the pole's axis."""
    out = np.empty((0, 3))
    while len(out) < n:
        candidates = scene.random_contexts(n, rng)
        out = np.vstack([out, candidates[scene.pole_distance(candidates) >= min_distance]])
    return out[:n]


def _reversals(joint_path: np.ndarray, threshold: float = 0.02) -> int:
    """Direction reversals summed over the joints (ignoring wiggles below ``threshold`` rad):
    a count of the 'convoluted joint motions' of thesis §4.2.1."""
    total = 0
    for q in np.asarray(joint_path).T:
        direction, anchor = 0, q[0]
        for value in q[1:]:
            step = value - anchor
            if abs(step) < threshold:
                continue
            sign = 1 if step > 0 else -1
            if direction and sign != direction:
                total += 1
            direction, anchor = sign, value
    return total
