"""``arm-refinement`` (thesis §4.2.1, Table 4.6, Fig. 4.6-4.10) on the simulated KUKA iiwa.

Three kinesthetic demonstrations (goals 4-6), then contexts 1, 2, 3 are executed and refined
(Alg. 4) in turn; a pole stands before context 3. Run with fixed hyperparameters and, on the same
seed, with hyperparameters re-fitted by marginal likelihood after every item; plus a sensitivity
sweep over the length scale and the prior mean. :func:`refinement_protocol` is also run, in both
spaces, by ``arm-joint-space`` (:mod:`.arm_joint_space`); its false certainty is judged by
:func:`~.arm.judge_certain`. Units, RMSE and goal error as in :mod:`.arm`.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.skill import Skill
from teachable.teaching import SessionObserver, TeachingSession, refine
from teachable.worlds.arm import ArmWorld, KinestheticTeacher

from .arm import _evaluation_world, judge_certain
from .arm_figures import write_outputs  # noqa: F401  (the registry finds it here)
from .arm_report import report_refinement  # noqa: F401  (the registry finds it here)
from .arm_setup import (
    ee_paths,
    execution_row,
    joint_settings,
    make_scene,
    make_teacher,
    make_world,
    path_rmse,
    speed_counts,
)
from .arm_summary import summarize  # noqa: F401  (the registry finds it here)
from .common import kernel_parameters, make_skill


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
            with warnings.catch_warnings():
                # A bound the fit reaches is in the states' kernel; its advice is for a user's
                # own data, not for this run.
                warnings.simplefilter("ignore", HyperparameterBoundWarning)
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

        def judge(when: str) -> None:      # false certainty over the six goals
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
