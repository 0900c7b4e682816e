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

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..plotting import plt, save
from ..skill import Skill
from ..teaching import make_exploration_rule, refine, self_explore
from ..worlds.arm import N_JOINTS, ArmScene, ArmWorld, KinestheticTeacher, path_length
from .arm_report import (  # noqa: F401  (the registry finds the reports here)
    report_exploration,
    report_joint_space,
    report_refinement,
)
from .common import curve_stats, make_skill, mean_ci, seed_rng, write_csv

CONTEXT_COLORS = ["C0", "C2", "C3", "0.45", "0.45", "0.45"]
#: Points per side of the fine grid on which the exploration's certain area is measured.
FINE_GRID = 40


# ---------------------------------------------------------------------------------------- setup
def make_scene(config: dict, seed: int) -> ArmScene:
    """The scene of a config's ``scene:`` block (ArmScene defaults otherwise); goal marks jittered
    by ``goal_jitter`` (m, per seed) where the config asks."""
    settings = dict(config.get("scene", {}))
    kwargs = {}
    for key in ("home", "goal_low", "grid_low", "grid_high"):
        if key in settings:
            kwargs[key] = tuple(settings[key])
    if "hover" in settings:
        kwargs["hover"] = float(settings["hover"])
    if "pole" in settings:
        kwargs["pole"] = tuple(settings["pole"]) if settings["pole"] else None
    goals = np.array(settings.get("goals", ArmScene().goals), dtype=float)
    jitter = config.get("goal_jitter", 0.0)
    if jitter:
        goals = goals + seed_rng(seed, 4).normal(0.0, jitter, goals.shape)
    kwargs["goals"] = tuple(tuple(float(v) for v in g) for g in goals)
    return ArmScene(**kwargs)


def make_world(config: dict, scene: ArmScene, seed: int, space: str = "cartesian") -> ArmWorld:
    w = config.get("world", {})
    return ArmWorld(scene, space, duration=w.get("duration", 2.5),
                    observation_noise=w.get("observation_noise", 0.0),
                    random_state=seed_rng(seed, 3))


def make_teacher(config: dict, world: ArmWorld, seed: int) -> KinestheticTeacher:
    t = dict(config.get("teacher", {}))
    return KinestheticTeacher(world, random_state=seed_rng(seed, 1), **t)


def joint_settings(config: dict, settings: dict | None = None) -> tuple[dict, float]:
    """Skill settings and unc_max for joint space: sigma_k, sigma_s and sigma_ProMP scaled by
    ``joint_scale`` (rad per m), unc_max by ``joint_scale * sqrt(7 / 3)``. With the same length
    scale the posterior variance s^2(c) / sigma_k^2 is then identical in both spaces (it depends
    only on the contexts), so both gates take the same decisions."""
    scale = config.get("joint_scale", 2.0)
    base = dict(settings or config["skill"])
    for key in ("signal_variance", "noise", "promp_noise"):
        base[key] = base[key] * scale**2
    return base, config["unc_max"] * scale * np.sqrt(N_JOINTS / 3)


def ee_paths(world: ArmWorld, means: np.ndarray) -> np.ndarray:
    """EE paths (K, T, 3) of predicted means (K, T, 3) or (K, T, 7) (FK for joints)."""
    if means.shape[-1] == 3:
        return means
    return np.array([world.forward_kinematics(m) for m in means])


def path_rmse(paths: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-path RMSE (K,) of EE paths (K, T, 3) against reference paths (K, T, 3)."""
    return np.sqrt(np.mean(np.sum((paths - reference) ** 2, axis=-1), axis=-1))


def kernel_parameters(skill: Skill) -> dict:
    kernel = skill.kernel
    return {"signal_variance": float(kernel.k1.constant_value),
            "length_scale": float(np.mean(kernel.k2.length_scale)), "noise": float(skill.noise)}


def execution_row(execution, context: np.ndarray, uncertainty: float, unc_max: float) -> dict:
    info = execution.info
    return {"uncertainty": float(uncertainty), "above": bool(uncertainty >= unc_max),
            "speed": float(execution.speed), "full_speed": bool(execution.speed >= 1.0),
            "pole_contact": bool(info["pole_contact"]),
            "pole_max_penetration": float(info["pole_max_penetration"]),
            "pole_min_distance": float(info["pole_min_distance"]),
            "table_contact": bool(info["table_contact"]),
            "joint_limit_violations": int(info["joint_limit_violations"]),
            "goal_error": float(np.linalg.norm(execution.reached - context)),
            "joint_path_length": float(info["joint_path_length"]),
            "ee_path_length": float(info["ee_path_length"])}


def speed_counts(rows: list[dict]) -> dict:
    """Robot executions, those at or above unc_max, and how many of those ran at full speed."""
    above = [r for r in rows if r["above"]]
    return {"executions": len(rows), "above": len(above),
            "above_full_speed": sum(r["full_speed"] for r in above),
            "full_speed": sum(r["full_speed"] for r in rows),
            "pole_contacts": sum(r["pole_contact"] for r in rows),
            "table_contacts": sum(r["table_contact"] for r in rows),
            "joint_limit_violations": sum(r["joint_limit_violations"] > 0 for r in rows)}


# ------------------------------------------------------------------------------ refinement
def refinement_protocol(config: dict, seed: int, settings: dict, *, refit: bool = False,
                        space: str = "cartesian", keep_paths: bool = False,
                        images: bool = False) -> dict:
    """Thesis §4.2.1: demonstrate goals ``initial``, then execute and refine the goals ``execute``
    one after the other; the state of the skill is recorded after every item.

    Returns a JSON-able dict: ``states`` (per iteration: per-goal path RMSE, goal error,
    uncertainty, kernel), ``executions`` (every robot execution with its uncertainty, speed,
    contacts, ...), ``final`` (one gated execution per executed context at the end),
    ``moves`` (how refining one context moved the predictions of the others), timings.
    """
    scene = make_scene(config, seed)
    goals = scene.goal_contexts()
    n_steps = settings["n_steps"]
    unc_max = config["unc_max"]
    if space == "joint":
        settings, unc_max = joint_settings(config, settings)
    slow = config["slow_speed"]
    started = time.perf_counter()
    refit_seconds: list[float] = []
    with make_world(config, scene, seed, space) as world:
        teacher = make_teacher(config, world, seed)
        reference = np.array([teacher.ideal_path(g, n_steps) for g in goals])
        skill = make_skill(settings)

        def refit_now():
            if refit:
                t0 = time.perf_counter()
                skill.fit_hyperparameters()
                refit_seconds.append(time.perf_counter() - t0)

        for i in config["initial"]:
            skill.add_demonstration(goals[i], teacher.demonstrate(goals[i]))
            refit_now()
        n_demo_recordings = len(teacher.recordings)
        states: list[dict] = []

        def record_state(refined: int | None):
            ee = ee_paths(world, skill.predict_mean(goals))
            state = {"refined": refined, "rmse": path_rmse(ee, reference),
                     "goal_error": np.linalg.norm(ee[:, -1] - goals, axis=1),
                     "uncertainty": skill.uncertainty(goals), "kernel": kernel_parameters(skill)}
            if keep_paths:
                state["means"] = ee
            states.append(state)

        record_state(None)
        executions: list[dict] = []
        bounds: dict[int, tuple[int, int]] = {}
        first_c3_execution = last_c3_execution = None
        for c in config["execute"]:
            before = len(states) - 1
            recordings_before = len(teacher.recordings)

            def on_refinement(context, corrected, index, c=c):
                refit_now()
                record_state(c)

            steps = refine(skill, world, teacher, goals[c], unc_max=unc_max, slow_speed=slow,
                           max_refinements=config["max_refinements"],
                           on_refinement=on_refinement)
            bounds[c] = (before, len(states) - 1)
            for k, step in enumerate(steps):
                row = execution_row(step.execution, goals[c], step.uncertainty, unc_max)
                judged = teacher.judge(goals[c], step.execution.trajectory)
                row.update(context=c + 1, attempt=k, corrected=step.corrected,
                           teacher_rmse=judged["rmse"], clearance=judged["clearance"])
                executions.append(row)
            if c == config["execute"][-1]:
                first_c3_execution, last_c3_execution = steps[0].execution, steps[-1].execution
                corrections = [r.info["ee_path"] for r in teacher.recordings[recordings_before:]]
        final = []
        for c in config["execute"]:          # Alg. 1 semantics: uncertain -> slow
            prediction = skill.predict(goals[c])
            speed = 1.0 if prediction.uncertainty < unc_max else slow
            execution = world.execute(prediction.mean, speed=speed)
            row = execution_row(execution, goals[c], prediction.uncertainty, unc_max)
            row["context"] = c + 1
            final.append(row)
        moves = {}
        for c, (i0, i1) in bounds.items():
            a, b = states[i0], states[i1]
            entry = {"goal_error_before": a["goal_error"], "goal_error_after": b["goal_error"],
                     "uncertainty_before": a["uncertainty"],
                     "uncertainty_after": b["uncertainty"], "items": i1 - i0}
            if keep_paths:
                entry["displacement"] = path_rmse(a["means"], b["means"])
            moves[str(c + 1)] = entry
        out = {"states": states, "executions": executions, "final": final, "moves": moves,
               "teacher_contacts": sum(r.info["pole_contact"] for r in teacher.recordings),
               "refit_seconds": refit_seconds, "seconds": time.perf_counter() - started,
               "unc_max": unc_max, "goals": goals}
        if keep_paths:
            out["paths"] = {"demonstrations": [r.info["ee_path"]
                                               for r in teacher.recordings[:n_demo_recordings]],
                            "c3_before": first_c3_execution.info["ee_path"],
                            "c3_corrections": corrections,
                            "c3_after": last_c3_execution.info["ee_path"],
                            "reference": reference}
        if images:
            out["images"] = _refinement_images(world, first_c3_execution, last_c3_execution)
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
    fixed = refinement_protocol(config, seed, config["skill"], keep_paths=snap, images=snap)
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


# ------------------------------------------------------------------------------ exploration
def clean_execution(execution) -> bool:
    """Learn only from executions that touched neither the pole nor the table and asked for no
    joint beyond its limits (beyond the thesis: the safety report decides what the robot may
    learn from itself); used as ``self_explore(..., learn=clean_execution)``."""
    info = execution.info
    return not (info["collision"] or info["joint_limit_violations"])


def run_exploration(config: dict, seed: int, settings: dict | None = None,
                    max_iterations: int | None = None, snapshot: bool | None = None,
                    clean: bool = False, rule: str = "max-uncertainty") -> dict:
    """One seed of ``arm-exploration``: Alg. 3 on an n x n grid of table goals (``clean``:
    learn only from executions without contacts or limit violations, :func:`clean_execution`)."""
    settings = settings or config["skill"]
    snap = seed == config["snapshot_seed"] if snapshot is None else snapshot
    scene = make_scene(config, seed)
    grid = scene.grid(config["grid_size"])
    # the grid cells are the goal marks of this scene (pictures only)
    scene = replace(scene, goals=tuple(tuple(g[:2]) for g in grid), n_highlighted=0)
    unc_max = config["unc_max"]
    initial = scene.random_contexts(config["n_initial"], seed_rng(seed, 0))
    started = time.perf_counter()
    with make_world(config, scene, seed) as world:
        teacher = make_teacher(config, world, seed)
        reference = np.array([teacher.ideal_path(g, settings["n_steps"]) for g in grid])
        # the certain *area*: the fraction of the grid region (sampled on a fine 40 x 40 grid)
        # where unc < unc_max; the 10 x 10 cells only change in steps of 1 %
        fine = scene.grid(FINE_GRID)
        reference_length = np.array([path_length(r) for r in reference])
        skill = make_skill(settings)
        for g in initial:
            skill.add_demonstration(g, teacher.demonstrate(g))
        maps: list[dict] = []
        cells: dict = {}

        def evaluate(s: Skill) -> dict:
            means = s.predict_mean(grid)
            unc = s.uncertainty(grid)
            certain = unc < unc_max
            rmse = path_rmse(means, reference)
            goal_error = np.linalg.norm(means[:, -1] - grid, axis=1)
            length_ratio = np.array([path_length(m) for m in means]) / reference_length
            if snap:
                maps.append({"uncertainty": unc, "contexts": s.contexts.copy()})
            cells.setdefault("first", {"rmse": rmse, "goal_error": goal_error,
                                       "uncertainty": unc})
            cells["last"] = {"rmse": rmse, "goal_error": goal_error, "uncertainty": unc}

            def over(values, mask):
                return float(np.mean(values[mask])) if mask.any() else None

            squared = over(rmse**2, certain)
            return {"certain_fraction": float(np.mean(certain)),
                    "certain_area_fine": float(np.mean(s.uncertainty(fine) < unc_max)),
                    "rmse": float(np.sqrt(np.mean(rmse**2))),
                    "rmse_certain": None if squared is None else float(np.sqrt(squared)),
                    "goal_error": float(np.mean(goal_error)),
                    "goal_error_certain": over(goal_error, certain),
                    "length_ratio_certain": over(length_ratio, certain)}

        rows: list[dict] = []

        def on_execution(j, execution):
            # called before the sample is added: the uncertainty the gate saw
            u = float(skill.uncertainty(grid[j][None])[0])
            row = execution_row(execution, grid[j], u, unc_max)
            row["cell"] = int(j)
            rows.append(row)

        records = self_explore(skill, world, teacher, grid, unc_max, stopping=config["stopping"],
                               max_iterations=max_iterations or config["max_iterations"],
                               random_state=seed_rng(seed, 2), evaluate=evaluate,
                               on_execution=on_execution,
                               learn=clean_execution if clean else None,
                               rule=make_exploration_rule(rule))
        image = None
        if snap:
            image = world.render(640, 480, points=skill.contexts,
                                 camera={"yaw": 75.0, "pitch": -45.0, "distance": 1.45})
    series = {key: [r.metrics[key] for r in records] for key in records[0].metrics}
    series.update(human_demonstrations=[r.human_demonstrations for r in records],
                  explorations=[r.explorations for r in records],
                  actions=[r.action for r in records],
                  mean_uncertainty=[float(np.mean(r.uncertainties)) for r in records])
    certain = np.asarray(series["certain_fraction"])
    fine_area = np.asarray(series["certain_area_fine"])
    out = {"seed": seed, "series": series, "executions": rows, "speed": speed_counts(rows),
           "cells": cells, "initial": initial, "seconds": time.perf_counter() - started,
           "area_never_fell": bool(np.all(np.diff(certain) >= -1e-12)),
           "area_grew_every_iteration": bool(np.all(np.diff(certain) > 0)),
           "growth_fraction": float(np.mean(np.diff(certain) > 0)) if len(certain) > 1 else 0.0,
           "grew_first_5": bool(np.all(np.diff(certain[:6]) > 0)),
           "fine_area_never_fell": bool(np.all(np.diff(fine_area) >= -1e-12)),
           "fine_growth_fraction": (float(np.mean(np.diff(fine_area) > 0))
                                    if len(fine_area) > 1 else 0.0),
           # iterations from the start during which the area grew every time
           "fine_growth_streak": int(np.argmin(np.append(np.diff(fine_area) > 0, False)))}
    if snap:
        out.update(maps=maps, grid=grid, image=image,
                   final_means=skill.predict_mean(grid), reference=reference)
    return out


def run_exploration_seed(config: dict, seed: int) -> dict:
    """``arm-exploration`` for one seed, with the length-scale sweep (shorter runs)."""
    out = run_exploration(config, seed)
    sweep = config.get("sensitivity", {})
    out["sensitivity"] = {}
    thesis_rule = "max-uncertainty"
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


# ------------------------------------------------------------------------------ joint space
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
    slow = config["slow_speed"]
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
        reference_runs = [world_c.execute(r) for r in reference]
        reference_joint_length = np.array([r.info["joint_path_length"] for r in reference_runs])
        examples = {}
        for space, world, unc_max in (("cartesian", world_c, unc_max_c),
                                      ("joint", world_j, unc_max_j)):
            skill = skills[space]
            rows = []
            for k, g in enumerate(test):
                prediction = skill.predict(g)
                speed = 1.0 if prediction.uncertainty < unc_max else slow
                execution = world.execute(prediction.mean, speed=speed)
                row = execution_row(execution, g, prediction.uncertainty, unc_max)
                row.update(test=k, certain=bool(prediction.uncertainty < unc_max),
                           weight_variance_ratio=prediction.weight_variance
                           / kernel_parameters(skill)["signal_variance"],
                           joint_length_ratio=execution.info["joint_path_length"]
                           / reference_joint_length[k],
                           path_rmse=float(path_rmse(execution.info["ee_path"][None],
                                                     reference[k][None])[0]),
                           joint_reversals=_reversals(execution.info["joint_path"]))
                rows.append(row)
                if k == config["execute"][-1] and seed == config["snapshot_seed"]:
                    examples[space] = {"joint_path": execution.info["joint_path"],
                                       "ee_path": execution.info["ee_path"]}
            out["spaces"][space] = {"rows": rows, "speed": speed_counts(rows),
                                    "unc_max": unc_max}
        if seed == config["snapshot_seed"]:
            k = config["execute"][-1]
            examples["reference"] = {"joint_path": reference_runs[k].info["joint_path"],
                                     "ee_path": reference_runs[k].info["ee_path"]}
            out["examples"] = examples
            out["test"] = test
        out["reference_reversals"] = [_reversals(r.info["joint_path"]) for r in reference_runs]
        # what the ProMP encoding alone (ridge 0.01) does to the end point in each space
        encoder_c, encoder_j = skills["cartesian"].encoder, skills["joint"].encoder
        out["encoding_end_error"] = {
            "cartesian": [float(np.linalg.norm(encoder_c.decode(encoder_c.encode(
                r.info["ee_path"]))[-1] - r.info["ee_path"][-1])) for r in reference_runs],
            "joint": [float(np.linalg.norm(world_c.forward_kinematics(encoder_j.decode(
                encoder_j.encode(r.info["joint_path"]))[-1]) - r.info["ee_path"][-1]))
                for r in reference_runs]}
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


# ------------------------------------------------------------------------------- statistics
def summarize(runs: list[dict], config: dict) -> dict:
    name = config["name"]
    if name == "arm-refinement":
        return _summarize_refinement(runs, config)
    if name == "arm-exploration":
        return _summarize_exploration(runs, config)
    return _summarize_joint_space(runs, config)


def _digest_stats(digests: list[dict]) -> dict:
    contexts = list(digests[0]["refinements"])
    return {
        "initially_uncertain": mean_ci([d["initially_uncertain"] for d in digests]),
        "refinements": {c: mean_ci([d["refinements"][c] for d in digests]) for c in contexts},
        "c3_first_contact": sum(d["c3_first_contact"] for d in digests),
        "c3_last_contact": sum(d["c3_last_contact"] for d in digests),
        "c3_contact_free_after": [d["c3_contact_free_after"] for d in digests],
        "final_goal_error": {c: mean_ci([d["final_goal_error"][c] for d in digests])
                             for c in contexts},
        "final_goal_error_max": {c: float(max(d["final_goal_error"][c] for d in digests))
                                 for c in contexts},
        "final_contacts": sum(d["final_contacts"] for d in digests),
        "speed": {k: sum(d["speed"][k] for d in digests) for k in digests[0]["speed"]},
        "seconds": mean_ci([d["seconds"] for d in digests]),
        "runs": len(digests),
    }


def _summarize_refinement(runs, config):
    executed = config["execute"]
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "unc_max": config["unc_max"], "modes": {}, "sensitivity": {}}
    for mode in runs[0]["modes"]:
        results = [r["modes"][mode] for r in runs]
        entry = {"digest": _digest_stats([r["digest"][mode] for r in runs])}
        length = max(len(res["states"]) for res in results)
        for key in ("rmse", "goal_error", "uncertainty"):
            entry[key] = {str(c + 1): curve_stats(
                [[float(s[key][c]) for s in res["states"]] for res in results], length)
                for c in range(len(results[0]["goals"]))}
        entry["iterations"] = mean_ci([len(res["states"]) for res in results])
        # uncertainty changes between consecutive iterations (at the executed contexts)
        rises, replacement_changes = [], []
        for res in results:
            unc = np.array([s["uncertainty"] for s in res["states"]])[:, executed]
            diffs = np.diff(unc, axis=0)
            rises.append(float(diffs.max()) if len(diffs) else 0.0)
            seen: set = set()
            for i, s in enumerate(res["states"][1:], start=1):
                if s["refined"] in seen:            # a replacement, not a new context
                    replacement_changes.append(float(np.max(np.abs(diffs[i - 1]))))
                seen.add(s["refined"])
        entry["largest_uncertainty_rise"] = mean_ci(rises)
        entry["largest_uncertainty_rise_max"] = float(max(rises))
        entry["runs_with_rise"] = int(sum(r > 1e-9 for r in rises))
        entry["replacement_uncertainty_change_max"] = (float(max(replacement_changes))
                                                       if replacement_changes else 0.0)
        entry["replacements"] = len(replacement_changes)
        entry["seconds"] = mean_ci([res["seconds"] for res in results])
        refits = [t for res in results for t in res["refit_seconds"]]
        if refits:
            entry["refit_seconds"] = mean_ci(refits)
            entry["refits_per_run"] = mean_ci([len(res["refit_seconds"]) for res in results])
            entry["refit_total_seconds"] = mean_ci([sum(res["refit_seconds"]) for res in results])
        final_kernels = [res["states"][-1]["kernel"] for res in results]
        entry["final_kernel"] = {k: mean_ci([fk[k] for fk in final_kernels])
                                 for k in final_kernels[0]}
        moves = {}
        for c in runs[0]["modes"][mode]["moves"]:
            m = [res["moves"][c] for res in results]
            moves[c] = {"goal_error_before": [mean_ci([x["goal_error_before"][g] for x in m])
                                              for g in range(len(m[0]["goal_error_before"]))],
                        "goal_error_after": [mean_ci([x["goal_error_after"][g] for x in m])
                                             for g in range(len(m[0]["goal_error_after"]))]}
        entry["moves"] = moves
        summary["modes"][mode] = entry
    for key in runs[0]["sensitivity"]:
        summary["sensitivity"][key] = _digest_stats([r["sensitivity"][key] for r in runs])
    summary["teacher_contacts"] = mean_ci([r["modes"]["fixed"]["teacher_contacts"]
                                           for r in runs])
    goals = np.asarray(runs[0]["modes"]["fixed"]["goals"])
    summary["nearest_demonstration"] = {
        str(c + 1): float(np.min(np.linalg.norm(goals[config["initial"]] - goals[c], axis=1)))
        for c in executed}
    return summary


def _summarize_exploration(runs, config):
    length = max(len(r["series"]["certain_fraction"]) for r in runs)
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "unc_max": config["unc_max"], "curves": {}}
    for key in ("certain_fraction", "rmse", "goal_error", "human_demonstrations",
                "explorations", "mean_uncertainty"):
        summary["curves"][key] = curve_stats([r["series"][key] for r in runs], length)
    for key in ("goal_error_certain", "rmse_certain", "length_ratio_certain"):
        curves = [[v for v in r["series"][key] if v is not None] for r in runs]
        if all(curves):
            summary["curves"][key] = curve_stats(curves, length)
    summary["speed"] = {k: sum(r["speed"][k] for r in runs) for k in runs[0]["speed"]}
    summary["area_never_fell"] = sum(r["area_never_fell"] for r in runs)
    summary["area_grew_every_iteration"] = sum(r["area_grew_every_iteration"] for r in runs)
    summary["growth_fraction"] = mean_ci([r["growth_fraction"] for r in runs])
    summary["grew_first_5"] = sum(r["grew_first_5"] for r in runs)
    summary["fine_area_never_fell"] = sum(r["fine_area_never_fell"] for r in runs)
    summary["fine_growth_fraction"] = mean_ci([r["fine_growth_fraction"] for r in runs])
    summary["fine_growth_streak"] = [r["fine_growth_streak"] for r in runs]
    summary["fine_grid"] = FINE_GRID
    summary["fine_area"] = {"initial": mean_ci([r["series"]["certain_area_fine"][0]
                                                for r in runs]),
                            "final": mean_ci([r["series"]["certain_area_fine"][-1]
                                              for r in runs])}
    degenerate = [r["seed"] for r in runs if r["series"]["length_ratio_certain"][-1] > 2]
    summary["degenerate_seeds"] = degenerate
    summary["iterations"] = mean_ci([len(r["series"]["certain_fraction"]) for r in runs])
    summary["humans_after_initial"] = mean_ci(
        [r["series"]["human_demonstrations"][-1] - config["n_initial"] for r in runs])
    summary["final_area"] = mean_ci([r["series"]["certain_fraction"][-1] for r in runs])
    summary["initial_area"] = mean_ci([r["series"]["certain_fraction"][0] for r in runs])
    summary["cells"] = {when: {key: np.mean([r["cells"][when][key] for r in runs], axis=0)
                               for key in ("rmse", "goal_error", "uncertainty")}
                        for when in ("first", "last")}
    summary["reach_error"] = mean_ci([row["goal_error"] for r in runs
                                      for row in r["executions"]])
    summary["seconds"] = mean_ci([r["seconds"] for r in runs])
    summary["sensitivity"] = {}
    for key in runs[0].get("sensitivity", {}):
        values = [r["sensitivity"][key] for r in runs]
        summary["sensitivity"][key] = {
            k: mean_ci([v[k] for v in values if v[k] is not None]) for k in values[0]}
    return summary


def _summarize_joint_space(runs, config):
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "spaces": {}, "refinement": {}}
    keys = ("goal_error", "joint_path_length", "joint_length_ratio", "ee_path_length",
            "path_rmse", "uncertainty", "weight_variance_ratio", "joint_reversals")
    for space in ("cartesian", "joint"):
        rows = [row for r in runs for row in r["spaces"][space]["rows"]]
        entry = {key: mean_ci([row[key] for row in rows]) for key in keys}
        certain = [row for row in rows if row["certain"]]
        entry["certain"] = {key: mean_ci([row[key] for row in certain]) for key in keys}
        entry["n_certain"] = len(certain)
        entry["goal_error_max"] = float(max(row["goal_error"] for row in rows))
        entry["pole_contacts"] = sum(row["pole_contact"] for row in rows)
        entry["table_contacts"] = sum(row["table_contact"] for row in rows)
        entry["joint_limit_violations"] = sum(row["joint_limit_violations"] > 0 for row in rows)
        entry["executions"] = len(rows)
        entry["speed"] = {k: sum(r["spaces"][space]["speed"][k] for r in runs)
                          for k in runs[0]["spaces"][space]["speed"]}
        entry["unc_max"] = runs[0]["spaces"][space]["unc_max"]
        summary["spaces"][space] = entry
        summary["refinement"][space] = _digest_stats([r["refinement"][space] for r in runs])
        summary["refinement"][space]["final_joint_path_length"] = mean_ci(
            [v for r in runs for v in r["refinement"][space]["final_joint_path_length"]])
    summary["reference_reversals"] = mean_ci([v for r in runs for v in r["reference_reversals"]])
    summary["reference_contacts"] = sum(r["reference_contacts"] for r in runs)
    summary["encoding_end_error"] = {
        space: mean_ci([v for r in runs for v in r["encoding_end_error"][space]])
        for space in ("cartesian", "joint")}
    same = [np.isclose(a["weight_variance_ratio"], b["weight_variance_ratio"], rtol=1e-6)
            for r in runs for a, b in zip(r["spaces"]["cartesian"]["rows"],
                                          r["spaces"]["joint"]["rows"], strict=True)]
    summary["same_normalised_variance"] = f"{sum(same)}/{len(same)}"
    return summary


# ---------------------------------------------------------------------------------- outputs
def write_outputs(summary: dict, runs: list[dict], config: dict, out: Path) -> list[Path]:
    name = config["name"]
    if name == "arm-refinement":
        return _outputs_refinement(summary, runs, config, out)
    if name == "arm-exploration":
        return _outputs_exploration(summary, runs, config, out)
    return _outputs_joint_space(summary, runs, config, out)


def _image(image: np.ndarray, title: str):
    figure, ax = plt.subplots(figsize=(image.shape[1] / 100, image.shape[0] / 100 + 0.3))
    ax.imshow(image)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)
    return figure


def _scene_axes(ax, scene_goals, pole):
    """Table, goal marks and the pole on a 3-D axis (viewed from behind the robot)."""
    xs, ys = np.meshgrid([0.3, 0.8], [-0.4, 0.45])
    ax.plot_surface(xs, ys, np.zeros_like(xs), color="tan", alpha=0.25)
    for k, g in enumerate(scene_goals):     # the context (EE target) above its table mark
        ax.scatter(*g, color=CONTEXT_COLORS[k], s=30, depthshade=False)
        ax.plot([g[0], g[0]], [g[1], g[1]], [0.0, g[2]], color=CONTEXT_COLORS[k], lw=0.8,
                ls=":")
        ax.text(g[0], g[1], g[2] + 0.015, f"{k + 1}", fontsize=8)
    if pole is not None:
        x, y, radius, height = pole
        theta, z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, height, 2))
        ax.plot_surface(x + radius * np.cos(theta), y + radius * np.sin(theta), z,
                        color="red", alpha=0.35)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_xlim(0.3, 0.8)
    ax.set_ylim(-0.4, 0.45)
    ax.set_zlim(0.0, 0.4)
    ax.view_init(elev=28, azim=-150)


def _top_axes(ax, scene_goals, pole, home=None):
    """Top view (x away from the robot, y to its left) with goals and the pole."""
    if pole is not None:
        x, y, radius, _ = pole
        ax.add_patch(plt.Circle((x, y), radius, color="red", alpha=0.7))
    for k, g in enumerate(scene_goals):
        ax.plot(g[0], g[1], "o", color=CONTEXT_COLORS[k], ms=6)
        ax.annotate(str(k + 1), g[:2], textcoords="offset points", xytext=(4, 4), fontsize=8)
    if home is not None:
        ax.plot(home[0], home[1], "ks", ms=5)
        ax.annotate("home", home[:2], textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.set_xlim(0.3, 0.8)
    ax.set_ylim(-0.38, 0.42)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _outputs_refinement(summary, runs, config, out):
    files = []
    rows = []
    for r in runs:
        for mode, res in r["modes"].items():
            for i, s in enumerate(res["states"]):
                for c in range(len(res["goals"])):
                    rows.append({"seed": r["seed"], "mode": mode, "iteration": i + 1,
                                 "refined_context": "" if s["refined"] is None
                                 else s["refined"] + 1, "goal": c + 1,
                                 "rmse": s["rmse"][c], "goal_error": s["goal_error"][c],
                                 "uncertainty": s["uncertainty"][c],
                                 **{f"kernel_{k}": v for k, v in s["kernel"].items()}})
    files.append(write_csv(rows, out / "states.csv"))
    files.append(write_csv([{"seed": r["seed"], "mode": mode, **row}
                            for r in runs for mode, res in r["modes"].items()
                            for row in res["executions"]], out / "executions.csv"))
    files.append(write_csv([{"seed": r["seed"], "variant": key, **{
        k: v for k, v in d.items() if not isinstance(v, dict)}}
        for r in runs for key, d in r["sensitivity"].items()], out / "sensitivity.csv"))
    snap = next((r for r in runs if r.get("images")), None)
    if snap is not None:
        titles = {"scene": "the scene: KUKA iiwa at home, goals 1-3 (blue) and 4-6 (green), "
                           "the pole",
                  "c3_contact": "context 3 before refinement: the arm at its closest approach "
                                "to the pole (orange: executed EE path)",
                  "c3_refined": "context 3 after refinement (blue) vs before (orange)"}
        for key, image in snap["images"].items():
            files.append(save(_image(np.asarray(image, dtype=np.uint8),
                                     f"{titles[key]} (seed {snap['seed']})"),
                              out / f"camera_{key}.png"))
        files.append(save(_predictions_figure(snap, config), out / "predictions_3d.png"))
        files.append(save(_refinement_figure(snap, config), out / "refinement_c3.png"))
    files.append(save(_per_context_figure(summary, config), out / "rmse_per_context.png"))
    files.append(save(_uncertainty_figure(summary, config), out / "uncertainty.png"))
    return files


def _predictions_figure(run, config):
    res = run["modes"]["fixed"]
    states = res["states"]
    executed = config["execute"]
    # (a) after the initial demos, (b) after the second context is done, (c) at the end
    last_of = {c: max([i for i, s in enumerate(states) if s["refined"] == c], default=0)
               for c in executed}
    picks = [("after the 3 initial demonstrations", 0),
             (f"after context {executed[1] + 1} was refined", last_of[executed[1]]),
             (f"after context {executed[2] + 1} was refined", len(states) - 1)]
    scene = make_scene(config, run["seed"])
    home = np.asarray(res["paths"]["demonstrations"][0])[0]
    figure = plt.figure(figsize=(15, 10))
    for k, (title, i) in enumerate(picks):
        ax = figure.add_subplot(2, 3, k + 1, projection="3d")
        top = figure.add_subplot(2, 3, k + 4)
        _scene_axes(ax, res["goals"], scene.pole)
        _top_axes(top, res["goals"], scene.pole, home)
        means = np.asarray(states[i]["means"])
        for demo in res["paths"]["demonstrations"]:
            demo = np.asarray(demo)
            ax.plot(*demo.T, color="0.6", lw=1.5)
            top.plot(demo[:, 0], demo[:, 1], color="0.6", lw=1.5)
        for c in executed:
            unc = states[i]["uncertainty"][c]
            style = {"color": CONTEXT_COLORS[c], "lw": 2,
                     "ls": "-" if unc < res["unc_max"] else "--"}
            ax.plot(*means[c].T, **style)
            top.plot(means[c][:, 0], means[c][:, 1], **style,
                     label=f"context {c + 1}: unc {unc:.3f}")
        ax.set_title(f"({'abc'[k]}) iteration {i + 1}: {title}", fontsize=9)
        top.legend(fontsize=7, loc="lower right")
    figure.suptitle(f"Fig. 4.7: predicted EE paths (dashed: unc >= {res['unc_max']}), grey: the "
                    f"3 demonstrations, red: the pole; seed {run['seed']}", fontsize=10)
    figure.tight_layout()
    return figure


def _refinement_figure(run, config):
    res = run["modes"]["fixed"]
    paths = res["paths"]
    c3 = config["execute"][-1]
    scene = make_scene(config, run["seed"])
    figure = plt.figure(figsize=(13, 5.5))
    ax = figure.add_subplot(1, 2, 1, projection="3d")
    _scene_axes(ax, res["goals"], scene.pole)
    top = figure.add_subplot(1, 2, 2)
    _top_axes(top, res["goals"], scene.pole, np.asarray(paths["c3_before"])[0])
    corrections = paths["c3_corrections"]
    for ax_, dims in ((ax, (0, 1, 2)), (top, (0, 1))):
        def draw(path, ax_=ax_, dims=dims, **kw):
            path = np.asarray(path)
            ax_.plot(*[path[:, d] for d in dims], **kw)
        draw(paths["c3_before"], color="C1", lw=2.5, label="executed before refinement")
        for k, p in enumerate(corrections):
            draw(p, color="C3", lw=1, alpha=0.4 + 0.6 * (k + 1) / len(corrections),
                 label="human refinements (recorded)" if k == 0 else None)
        draw(paths["c3_after"], color="C0", lw=2.5, label="executed after refinement")
        draw(paths["reference"][c3], color="k", lw=1, ls=":", label="teacher's own path")
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    top.set_title("top view", fontsize=9)
    ax.set_title(f"context {c3 + 1}", fontsize=9)
    figure.suptitle(f"Fig. 4.8: refinement of context {c3 + 1} around the pole "
                    f"(seed {run['seed']}, {len(corrections)} refinements)", fontsize=10)
    figure.tight_layout()
    return figure


def _band(ax, curve, color, label, ls="-"):
    x = np.asarray(curve["iteration"])
    ax.plot(x, curve["mean"], color=color, marker="o", ms=3, label=label, ls=ls)
    ax.fill_between(x, curve["low"], curve["high"], color=color, alpha=0.15, lw=0)


def _per_context_figure(summary, config):
    entry = summary["modes"]["fixed"]
    figure, axes = plt.subplots(1, 3, figsize=(16, 4))
    executed = [str(c + 1) for c in config["execute"]]
    for c in executed:
        color = CONTEXT_COLORS[int(c) - 1]
        _band(axes[1], entry["rmse"][c], color, f"context {c}")
        _band(axes[2], entry["goal_error"][c], color, f"context {c}")
    overall = {"iteration": entry["rmse"][executed[0]]["iteration"]}
    for stat in ("mean", "low", "high"):
        overall[stat] = list(np.sqrt(np.mean(
            [np.square(entry["rmse"][c][stat]) for c in executed], axis=0)))
    _band(axes[0], overall, "k", "contexts 1-3")
    axes[0].set_title("(a) path RMSE over contexts 1-3 [m]")
    axes[1].set_title("(b) path RMSE per context [m]")
    axes[2].set_title("(c) predicted end point to goal [m]")
    for ax in axes:
        ax.set_xlabel("iteration (1 = after the initial demos)")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    figure.suptitle(f"Fig. 4.10: fixed hyperparameters, mean and 95% CI over "
                    f"{len(summary['seeds'])} seeds (curves after a run's end keep its "
                    "last value)", fontsize=10)
    figure.tight_layout()
    return figure


def _uncertainty_figure(summary, config):
    modes = [m for m in ("fixed", "refit") if m in summary["modes"]]
    figure, axes = plt.subplots(1, len(modes), figsize=(6.5 * len(modes), 4), squeeze=False)
    for ax, mode in zip(axes[0], modes, strict=True):
        entry = summary["modes"][mode]
        for c in config["execute"]:
            _band(ax, entry["uncertainty"][str(c + 1)], CONTEXT_COLORS[c], f"context {c + 1}")
        ax.axhline(summary["unc_max"], color="k", ls=":", label="unc_max")
        ax.set_xlabel("iteration")
        ax.set_ylabel("unc")
        title = ("fixed hyperparameters" if mode == "fixed" else
                 "re-fitted by marginal likelihood after every item")
        if mode == "refit":
            title += f" ({entry['refit_seconds']['mean'] * 1e3:.1f} ms per refit)"
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=8)
    figure.suptitle("Fig. 4.9: uncertainty of contexts 1-3 per iteration, mean and 95% CI over "
                    f"{len(summary['seeds'])} seeds", fontsize=10)
    figure.tight_layout()
    return figure


def _outputs_exploration(summary, runs, config, out):
    files = []
    rows = [{"seed": r["seed"], "iteration": i + 1,
             **{k: r["series"][k][i] for k in r["series"]}}
            for r in runs for i in range(len(r["series"]["certain_fraction"]))]
    files.append(write_csv(rows, out / "runs.csv"))
    files.append(write_csv([{"seed": r["seed"], **row} for r in runs
                            for row in r["executions"]], out / "executions.csv"))
    grid_rows = []
    n = config["grid_size"]
    for when in ("first", "last"):
        for j in range(n * n):
            grid_rows.append({"state": when, "cell": j, "row": j // n, "col": j % n,
                              **{k: summary["cells"][when][k][j]
                                 for k in ("rmse", "goal_error", "uncertainty")}})
    files.append(write_csv(grid_rows, out / "grid_cells.csv"))
    files.append(save(_exploration_curves(summary, config), out / "curves.png"))
    files.append(save(_grid_figure(summary, config), out / "grid_rmse.png"))
    snap = next((r for r in runs if "maps" in r), None)
    if snap is not None:
        files.append(save(_certainty_maps(snap, config), out / "certainty_maps.png"))
        files.append(save(_image(np.asarray(snap["image"], dtype=np.uint8),
                                 f"explored contexts (black) after {len(snap['maps'])} "
                                 f"iterations, seed {snap['seed']}"),
                          out / "camera_explored.png"))
        files.append(save(_exploration_paths(snap, config), out / "predictions_3d.png"))
    return files


def _exploration_curves(summary, config):
    c = summary["curves"]
    figure, axes = plt.subplots(1, 4, figsize=(18, 3.8))
    _band(axes[0], c["certain_fraction"], "C0", "certain area")
    axes[0].set_title(f"(a) certain area (unc < {summary['unc_max']})")
    _band(axes[1], c["rmse"], "C3", "all cells")
    if "rmse_certain" in c:
        _band(axes[1], c["rmse_certain"], "C2", "certain cells", ls="--")
    axes[1].set_title("(b) grid path RMSE vs the teacher [m]")
    _band(axes[2], c["goal_error"], "C3", "all cells")
    if "goal_error_certain" in c:
        _band(axes[2], c["goal_error_certain"], "C2", "certain cells", ls="--")
    axes[2].set_title("(c) predicted end point to cell [m]")
    _band(axes[3], c["human_demonstrations"], "k", "human demonstrations")
    _band(axes[3], c["explorations"], "C1", "self-explored samples")
    axes[3].set_title("(d) items used")
    for ax in axes:
        ax.set_xlabel("iteration")
        ax.legend(fontsize=8)
    axes[1].set_yscale("log")
    axes[2].set_yscale("log")
    figure.suptitle(f"arm self-exploration of a {config['grid_size']}x{config['grid_size']} "
                    f"grid: mean and 95% CI over {len(summary['seeds'])} seeds", fontsize=10)
    figure.tight_layout()
    return figure


def _grid_extent(config):
    scene = make_scene(config, 0)
    return [scene.grid_low[1], scene.grid_high[1], scene.grid_low[0], scene.grid_high[0]]


def _grid_figure(summary, config):
    n = config["grid_size"]
    extent = _grid_extent(config)
    figure, axes = plt.subplots(1, 4, figsize=(17, 4))
    panels = [("first", "rmse", "path RMSE [m], iteration 1"),
              ("last", "rmse", "path RMSE [m], last iteration"),
              ("first", "goal_error", "end point error [m], iteration 1"),
              ("last", "goal_error", "end point error [m], last iteration")]
    for ax, (when, key, title) in zip(axes, panels, strict=True):
        values = np.asarray(summary["cells"][when][key]).reshape(n, n)   # rows: y, cols: x
        image = ax.imshow(values.T, origin="lower", extent=extent, cmap="magma_r", vmin=0,
                          vmax=0.25 if key == "rmse" else 0.3, aspect="auto")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("y [m] (robot's left to the left)")
        ax.set_ylabel("x [m] (away from the robot)")
        ax.invert_xaxis()
        figure.colorbar(image, ax=ax, shrink=0.8)
    figure.suptitle(f"Fig. 4.12: error per grid cell, mean over {len(summary['seeds'])} seeds",
                    fontsize=10)
    figure.tight_layout()
    return figure


def _certainty_maps(run, config):
    maps = run["maps"]
    n = config["grid_size"]
    picks = list(range(min(len(maps), 6)))
    if len(maps) > 6:
        picks = [0, 1, 2, 3, len(maps) // 2, len(maps) - 1]
    extent = _grid_extent(config)
    figure, axes = plt.subplots(1, len(picks), figsize=(3.1 * len(picks), 3.6), squeeze=False)
    grid = np.asarray(run["grid"])
    ys = np.unique(grid[:, 1])
    xs = np.unique(grid[:, 0])
    for ax, i in zip(axes[0], picks, strict=True):
        unc = np.asarray(maps[i]["uncertainty"]).reshape(n, n)   # [y index, x index]
        image = ax.imshow(unc.T, origin="lower", extent=extent, vmin=0.03, vmax=0.12,
                          cmap="viridis", aspect="auto")
        ax.contour(ys, xs, unc.T, levels=[config["unc_max"]], colors="w", linewidths=1.2)
        contexts = np.asarray(maps[i]["contexts"])
        ax.plot(contexts[:, 1], contexts[:, 0], "r.", ms=5)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_title(f"iteration {i + 1}: {np.mean(unc < config['unc_max']):.0%} certain",
                     fontsize=9)
        ax.set_xlabel("y [m]")
        ax.invert_xaxis()
    axes[0][0].set_ylabel("x [m]")
    figure.subplots_adjust(wspace=0.35)
    figure.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="unc")
    figure.suptitle(f"Fig. 4.13: certainty maps (seed {run['seed']}): white = unc_max "
                    f"{config['unc_max']}, red = training contexts (3 human, then explored)",
                    fontsize=9)
    return figure


def _exploration_paths(run, config):
    means = np.asarray(run["final_means"])
    reference = np.asarray(run["reference"])
    n = config["grid_size"]
    picks = [0, n - 1, n * n // 2 + n // 2, n * (n - 1), n * n - 1]
    scene = make_scene(config, run["seed"])
    figure = plt.figure(figsize=(7, 5.5))
    ax = figure.add_subplot(projection="3d")
    _scene_axes(ax, [], scene.pole)
    for k, j in enumerate(picks):
        ax.plot(*means[j].T, color=f"C{k}", lw=2)
        ax.plot(*reference[j].T, color=f"C{k}", lw=1, ls=":")
        ax.scatter(*np.asarray(run["grid"])[j], color=f"C{k}", s=25)
    ax.set_title(f"predicted EE paths at the end (solid) vs the teacher's (dotted), corner and "
                 f"centre cells, seed {run['seed']}", fontsize=8)
    return figure


def _outputs_joint_space(summary, runs, config, out):
    files = [write_csv([{"seed": r["seed"], "space": space, **row} for r in runs
                        for space in ("cartesian", "joint") for row in r["spaces"][space]["rows"]],
                       out / "executions.csv")]
    figure, axes = plt.subplots(1, 5, figsize=(18, 3.6))
    keys = [("goal_error", "goal error [m]"), ("joint_path_length", "joint path length [rad]"),
            ("joint_length_ratio", "joint path / teacher's"),
            ("path_rmse", "EE path RMSE vs teacher [m]"),
            ("weight_variance_ratio", "s^2(c) / sigma_k^2")]
    for ax, (key, title) in zip(axes, keys, strict=True):
        data = [[row[key] for r in runs for row in r["spaces"][s]["rows"]]
                for s in ("cartesian", "joint")]
        ax.boxplot(data, tick_labels=["Cartesian", "joint"])
        ax.set_title(title, fontsize=9)
    figure.suptitle(f"Cartesian vs joint space on the same demonstrations: "
                    f"{summary['spaces']['cartesian']['executions']} test executions each, "
                    f"{len(summary['seeds'])} seeds", fontsize=10)
    figure.tight_layout()
    files.append(save(figure, out / "comparison.png"))
    snap = next((r for r in runs if "examples" in r), None)
    if snap is not None:
        ex = snap["examples"]
        figure, axes = plt.subplots(1, N_JOINTS, figsize=(20, 3), sharex=True)
        styles = {"reference": ("k", ":", "teacher's path via IK"),
                  "cartesian": ("C0", "-", "Cartesian skill (IK)"),
                  "joint": ("C3", "-", "joint-space skill")}
        for key, (color, ls, label) in styles.items():
            q = np.asarray(ex[key]["joint_path"])
            for j, ax in enumerate(axes):
                ax.plot(q[:, j], color=color, ls=ls, label=label)
                ax.set_title(f"joint {j + 1} [rad]", fontsize=9)
        axes[0].legend(fontsize=7)
        figure.suptitle(f"joint trajectories executed for context "
                        f"{config['execute'][-1] + 1} (seed {snap['seed']})", fontsize=10)
        figure.tight_layout()
        files.append(save(figure, out / "joints.png"))
        scene = make_scene(config, snap["seed"])
        figure = plt.figure(figsize=(7, 5.5))
        ax = figure.add_subplot(projection="3d")
        _scene_axes(ax, scene.goal_contexts(), scene.pole)
        for key, (color, ls, label) in styles.items():
            ax.plot(*np.asarray(ex[key]["ee_path"]).T, color=color, ls=ls, label=label, lw=2)
        ax.legend(fontsize=7)
        ax.set_title(f"EE paths executed for context {config['execute'][-1] + 1}", fontsize=9)
        files.append(save(figure, out / "paths_3d.png"))
    return files
