"""Beyond the thesis: a simulated Franka Panda taught to pick a box up and place it.

The context is the box's pose on the table ``(x, y, yaw)``; a skill is a pose+gripper
trajectory (``Skill(space="pose+gripper")``: the grasp frame's position, its orientation as a
scalar-first quaternion, the gripper's opening), taught by the kinesthetic teacher of
:mod:`teachable.worlds.panda` and executed in PyBullet, where success is judged by the physics
(the box lifted by the gripper, released within 2 cm and 10° of the target).

Per seed and request strategy (max-uncertainty, random): ``initial`` demonstrations at random
poses, then requests over the grid poses the gate does not call certain, a pose again while it
is (:class:`~teachable.teaching.TeachingSession` and its strategies) with the calibrated model
(learned weight covariance, ``normalize``, hyperparameters fitted every ``refit_every`` items)
and the project's
:class:`~teachable.teaching.gate.Gate`, its ``unc_max`` from
:func:`~teachable.teaching.acceptance_threshold` of a pose test (positions in metres, the
orientation in degrees, each against its own tolerance).
Every iteration records the certain fraction and the human items; every ``evaluate_every``
iterations (and at the end) every certain grid pose is executed through the gate at full speed
in the physics: the success rate and the false certainty (certain but failed) of certain
executions. The loop stops when every grid pose is certain (the human items it took) or after
``max_requests`` requests. A refinement (thesis Alg. 4, :func:`~teachable.teaching.refine`)
corrects the grasp orientation of the initial skill where its predicted grasp is turned the
most from the box among poses whose predicted grasp position is right.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.skill import Skill
from teachable.teaching import AcceptanceTest, TeachingSession, acceptance_threshold, refine
from teachable.teaching.gate import Gate
from teachable.worlds.panda import (
    PandaScene,
    PandaTeacher,
    PandaWorld,
    grasp_index,
    quaternion_yaw,
    wrap_quarter,
)

from .common import clipped_mean_ci, seed_rng, write_csv

__all__ = ["run_seed", "summarize", "write_outputs", "report", "grid_poses", "grasp_of"]

STRATEGIES = ("max-uncertainty", "random")

#: The columns of ``executions.csv`` (one row per execution of a certain pose).
EXECUTION_COLUMNS = ["seed", "strategy", "iteration", "pose", "success", "lifted",
                     "place_error", "place_angle_error_deg"]


def grid_poses(config: dict) -> np.ndarray:
    """The object poses to master: an n x n x n grid over the scene's context space."""
    return PandaScene().grid(config["grid"]["n"])


def _test(config: dict) -> AcceptanceTest:
    """The gate's pose test: position tolerances in metres, the orientation's in degrees."""
    t = config["test"]
    return AcceptanceTest(end_tolerance=t["end_tolerance"],
                          path_rmse_tolerance=t["path_rmse_tolerance"], max_length_ratio=None,
                          unit="m", orientation_tolerance_deg=t["orientation_tolerance_deg"])


def _skill(config: dict) -> Skill:
    s = config["skill"]
    return Skill(n_basis=s["n_basis"], n_steps=s["n_steps"], ridge=s["ridge"],
                 kernel=ConstantKernel(1.0) * RBF(np.ones(3)), space="pose+gripper",
                 weight_covariance="learned", normalize=True)


def _fit(skill: Skill, config: dict) -> int:
    """Fit the hyperparameters; the number of bound warnings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", HyperparameterBoundWarning)
        skill.fit_hyperparameters(**config["fit"])
    return sum(issubclass(w.category, HyperparameterBoundWarning) for w in caught)


def grasp_of(skill: Skill, context) -> dict:
    """The predicted grasp of ``context``: the grasp frame's pose at the predicted close, its
    position and yaw standard deviations there (the epistemic band) and the yaw error from
    the box (degrees, up to its 90° symmetry)."""
    prediction = skill.predict(np.asarray(context, dtype=float))
    mean = prediction.mean
    k = grasp_index(mean)
    std = prediction.tangent_std(predictive=False)[k]
    yaw = float(quaternion_yaw(mean[k, 3:7]))
    return {"context": list(map(float, context)), "index": k,
            "position": mean[k, :3].tolist(), "quaternion": mean[k, 3:7].tolist(),
            "position_std": std[:3].tolist(), "yaw_std": float(std[5]),
            "yaw_error_deg": float(np.degrees(wrap_quarter(yaw - context[2])))}


def _execute_certain(session: TeachingSession, world: PandaWorld, grid: np.ndarray,
                     certain: np.ndarray) -> list[dict]:
    """Execute every certain grid pose through the gate at full speed; what the physics said."""
    out = []
    for j in np.flatnonzero(certain):
        world.place_object(grid[j])
        info = session.execute_prediction(grid[j], require_certain=True).execution.info
        out.append({"pose": int(j), "success": bool(info["success"]),
                    "lifted": bool(info["lifted"]), "place_error": info["place_error"],
                    "place_angle_error_deg": info["place_angle_error_deg"]})
    return out


def _teach(config: dict, seed: int, strategy: str, initial: list, world: PandaWorld,
           teacher: PandaTeacher) -> dict:
    """One strategy's teaching loop from the shared initial demonstrations."""
    grid = grid_poses(config)
    skill = _skill(config)
    for context, demonstration in initial:
        skill.add_demonstration(context, demonstration)
    rng = seed_rng(seed, 1 + STRATEGIES.index(strategy))
    iterations, since_fit, warned = [], None, 0
    items_to_all = None
    for iteration in range(config["max_requests"] + 1):
        if since_fit is None or since_fit >= config["refit_every"]:
            warned += _fit(skill, config) > 0
            since_fit = 0
        unc_max = acceptance_threshold(skill, _test(config))
        gate = Gate(unc_max)
        session = TeachingSession(skill, grid, gate=gate, world=world, strategy=strategy,
                                  random_state=rng)
        verdict = gate.judge(session.uncertainties, skill=skill)
        # Requests go to the poses the gate does not call certain, a pose again while it is
        # (one demonstration at a corner of the grid may not make it certain).
        session.visited = verdict.certain
        done = bool(verdict.mastered)
        record = {"iteration": iteration, "human_items": skill.n_demonstrations,
                  "unc_max": unc_max, "certain": verdict.certain.tolist(),
                  "certain_fraction": float(np.mean(verdict.certain)), "executions": None}
        if done or iteration % config["evaluate_every"] == 0 or iteration == config[
                "max_requests"]:
            record["executions"] = _execute_certain(session, world, grid, verdict.certain)
        iterations.append(record)
        if verdict.mastered:
            items_to_all = skill.n_demonstrations
        if done or iteration == config["max_requests"]:
            break
        j = session.next_request()
        session.demonstrate(j, teacher.demonstrate(grid[j]))
        since_fit += 1
    return {"strategy": strategy, "iterations": iterations, "items_to_all_certain": items_to_all,
            "fits_warned": int(warned),
            "grasps": [grasp_of(skill, c) | {"certain": bool(c_ok)}
                       for c, c_ok in zip(grid, iterations[-1]["certain"], strict=True)]}


def _refinement_pose(config: dict, seed: int, skill: Skill) -> np.ndarray:
    """Among random poses, the one whose predicted grasp is turned the most from the box while
    its position is within ``max_offset`` of it (an orientation to correct); the pose of
    smallest offset if none is."""
    r = config["refinement"]
    poses = PandaScene().random_poses(r["candidates"], seed_rng(seed, 20))
    grasps = [grasp_of(skill, pose) for pose in poses]
    offsets = np.array([np.hypot(*(np.array(g["position"][:2]) - pose[:2]))
                        for g, pose in zip(grasps, poses, strict=True)])
    turned = np.array([abs(g["yaw_error_deg"]) for g in grasps])
    close = offsets <= r["max_offset"]
    if not close.any():
        return poses[int(np.argmin(offsets))]
    return poses[int(np.argmax(np.where(close, turned, -np.inf)))]


def _refinement(config: dict, seed: int, initial: list, world: PandaWorld,
                teacher: PandaTeacher) -> dict:
    """Alg. 4 on the initial skill where its predicted grasp is turned the most."""
    skill = _skill(config)
    for context, demonstration in initial:
        skill.add_demonstration(context, demonstration)
    _fit(skill, config)
    context = _refinement_pose(config, seed, skill)
    before = grasp_of(skill, context)
    session = TeachingSession(skill, gate=Gate(acceptance_threshold(skill, _test(config))),
                              world=world)
    world.place_object(context)
    steps = refine(session, teacher, context,
                   max_refinements=config["refinement"]["max_refinements"])
    after = grasp_of(skill, context)
    last = steps[-1].execution
    return {"context": context.tolist(), "yaw_error_before_deg": before["yaw_error_deg"],
            "yaw_error_after_deg": after["yaw_error_deg"],
            "offset_before": float(np.hypot(*(np.array(before["position"][:2])
                                              - context[:2]))),
            "success_before": bool(steps[0].execution.info["success"]),
            "success_after": bool(last.info["success"]),
            "corrections": int(sum(s.corrected for s in steps)),
            "accepted": bool(teacher.accepts(context, last.trajectory)),
            "speeds": [float(s.execution.speed) for s in steps]}


def run_seed(config: dict, seed: int) -> dict:
    """Both strategies and the refinement of one seed, from the same initial demonstrations."""
    with PandaWorld() as world:
        teacher = PandaTeacher(world, random_state=seed_rng(seed, 0), **config["teacher"])
        poses = world.scene.random_poses(config["initial"], seed_rng(seed, 10))
        initial = [(pose, teacher.demonstrate(pose)) for pose in poses]
        initial_success = [bool(r.info["success"]) for r in teacher.recordings]
        runs = {s: _teach(config, seed, s, initial, world, teacher) for s in config["strategies"]}
        teacher_success = [bool(r.info["success"]) for r in teacher.recordings]
        refinement = _refinement(config, seed, initial, world, teacher)
    return {"seed": seed, "strategies": runs, "refinement": refinement,
            "teacher_success": float(np.mean(teacher_success)),
            "initial_success": float(np.mean(initial_success))}


def _executions(run: dict) -> list[dict]:
    return [e for it in run["iterations"] if it["executions"] for e in it["executions"]]


def _certain_falls(runs: list[dict], n_poses: int) -> dict:
    """How often (iterations, over every run) and by how much (grid poses, the largest) the
    certain fraction fell from one iteration to the next: a pose certain before and not after
    a fit or an item."""
    falls = [n_poses * (a["certain_fraction"] - b["certain_fraction"]) for r in runs
             for a, b in zip(r["iterations"][:-1], r["iterations"][1:], strict=True)]
    falls = [f for f in falls if f > 1e-9]
    return {"certain_falls": len(falls),
            "largest_certain_fall": int(round(max(falls))) if falls else 0}


def _strategy_summary(runs: list[dict], n_poses: int, max_items: int) -> dict:
    executions = [_executions(r) for r in runs]
    n = sum(len(e) for e in executions)
    ok = sum(x["success"] for e in executions for x in e)
    items = [r["items_to_all_certain"] for r in runs]
    reached = [i for i in items if i is not None]
    first = min(it["human_items"] for r in runs for it in r["iterations"])
    curves = np.full((len(runs), max_items + 1 - first), np.nan)
    for row, r in zip(curves, runs, strict=True):
        for it in r["iterations"]:
            row[it["human_items"] - first] = it["certain_fraction"]
        last = np.nan
        for k in range(len(row)):          # the fraction stays until the next item
            last = row[k] if not np.isnan(row[k]) else last
            row[k] = last
        if r["items_to_all_certain"] is not None:
            row[r["items_to_all_certain"] - first:] = 1.0
    return {"executions": n, "successes": ok,
            "success_rate": ok / n if n else None,
            "false_certainty": (n - ok) / n if n else None,
            "success_rate_per_seed": clipped_mean_ci(
                [np.mean([x["success"] for x in e]) if e else np.nan for e in executions],
                0.0, 1.0),
            "items_to_all_certain": items,
            "seeds_all_certain": len(reached),
            "items_to_all_certain_ci": clipped_mean_ci(reached, 0.0) if reached else None,
            "final_certain_fraction": clipped_mean_ci(
                [r["iterations"][-1]["certain_fraction"] for r in runs], 0.0, 1.0),
            "fits_warned": int(sum(r["fits_warned"] for r in runs)),
            **_certain_falls(runs, n_poses),
            "certain_curve": np.mean(curves, axis=0).tolist(), "curve_first_items": first,
            "n_poses": n_poses}


def summarize(runs: list[dict], config: dict) -> dict:
    n_poses = len(grid_poses(config))
    max_items = config["initial"] + config["max_requests"]
    strategies = {s: _strategy_summary([r["strategies"][s] for r in runs], n_poses, max_items)
                  for s in config["strategies"]}
    refinements = [r["refinement"] for r in runs]
    summary = {
        "experiment": config["name"], "seeds": [r["seed"] for r in runs], "n_poses": n_poses,
        "initial": config["initial"], "strategies": strategies,
        "teacher_success": clipped_mean_ci([r["teacher_success"] for r in runs], 0.0, 1.0),
        "refinement": {
            "yaw_error_before_deg": clipped_mean_ci(
                [abs(r["yaw_error_before_deg"]) for r in refinements], 0.0),
            "yaw_error_after_deg": clipped_mean_ci(
                [abs(r["yaw_error_after_deg"]) for r in refinements], 0.0),
            "success_before": int(sum(r["success_before"] for r in refinements)),
            "success_after": int(sum(r["success_after"] for r in refinements)),
            "accepted": int(sum(r["accepted"] for r in refinements)),
            "corrections": clipped_mean_ci([r["corrections"] for r in refinements], 0.0),
            "n": len(refinements)}}
    active = strategies.get("max-uncertainty")
    random = strategies.get("random")
    summary["targets"] = {
        "certain_success_at_least_0.95": bool(
            active and active["success_rate"] is not None and active["success_rate"] >= 0.95),
        "all_poses_certain_every_seed": bool(active and active["seeds_all_certain"]
                                             == len(runs))}
    if active and random and active["items_to_all_certain_ci"] and random[
            "items_to_all_certain_ci"]:
        summary["items_active_over_random"] = (active["items_to_all_certain_ci"]["mean"]
                                               / random["items_to_all_certain_ci"]["mean"])
    return summary


def write_outputs(summary, runs, config, out: Path) -> list[Path]:
    from .pick_and_place_figures import figures

    rows = [{"seed": r["seed"], "strategy": name, "iteration": it["iteration"],
             "human_items": it["human_items"], "unc_max": it["unc_max"],
             "certain_fraction": it["certain_fraction"],
             "executed": len(it["executions"]) if it["executions"] is not None else "",
             "succeeded": (sum(e["success"] for e in it["executions"])
                           if it["executions"] is not None else "")}
            for r in runs for name, run in r["strategies"].items() for it in run["iterations"]]
    files = [write_csv(rows, out / "iterations.csv")]
    executions = [{"seed": r["seed"], "strategy": name, "iteration": it["iteration"], **e}
                  for r in runs for name, run in r["strategies"].items()
                  for it in run["iterations"] if it["executions"] for e in it["executions"]]
    files.append(write_csv(executions, out / "executions.csv", EXECUTION_COLUMNS))
    return files + figures(summary, runs, config, out)


def _ci(entry: dict | None, scale: float = 1.0, digits: int = 1) -> str:
    if entry is None:
        return "–"
    return (f"{scale * entry['mean']:.{digits}f} [{scale * entry['low']:.{digits}f}, "
            f"{scale * entry['high']:.{digits}f}]")


def _rate(s: dict) -> str:
    if s["success_rate"] is None:
        return "– (none certain)"
    return f"{100 * s['success_rate']:.1f} % ({s['successes']}/{s['executions']})"


def _per_seed_lines(summary: dict) -> list[str]:
    """Per strategy the human items to every pose certain of each seed, and how often the
    certain fraction fell."""
    lines = [""]
    for name, s in summary["strategies"].items():
        items = ", ".join("–" if i is None else str(i) for i in s["items_to_all_certain"])
        lines.append(f"{name}: human items to every pose certain per seed {items}; the "
                     f"certain fraction fell {s['certain_falls']} times, by at most "
                     f"{s['largest_certain_fall']} poses.")
    return lines


def report(summary: dict, config: dict) -> str:
    """Markdown: per strategy the success of certain executions and the human items to make
    every grid pose certain; the refinement."""
    seeds = summary["seeds"]
    test = _test(config)
    lines = ["## Pick and place: a simulated Franka Panda, the box's pose as context "
             "(beyond the thesis)", "",
             f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]})"
             f"{' — quick form' if config['quick'] else ''}; {summary['n_poses']} grid poses "
             f"(x, y, yaw); {summary['initial']} demonstrations at random poses first; the "
             "calibrated model (learned covariance, normalize, fitted every "
             f"{config['refit_every']} items), the gate's unc_max from `acceptance_threshold` "
             f"of a pose test ({test.describe()}). Success is the "
             "physics': the box lifted by the gripper and released within 2 cm and 10° of the "
             "target. The teacher's own demonstrations succeeded "
             f"{_ci(summary['teacher_success'], 100)} % of the time.", "",
             "| strategy | certain executions that succeeded | false certainty | seeds with "
             "every pose certain | human items to every pose certain | final certain "
             "fraction |", "|---|---|---|---|---|---|"]
    for name, s in summary["strategies"].items():
        fc = "–" if s["false_certainty"] is None else f"{100 * s['false_certainty']:.1f} %"
        lines.append(f"| {name} | {_rate(s)} | {fc} | {s['seeds_all_certain']} of "
                     f"{len(seeds)} | {_ci(s['items_to_all_certain_ci'])} | "
                     f"{_ci(s['final_certain_fraction'], 100)} % |")
    lines += _per_seed_lines(summary)
    ratio = summary.get("items_active_over_random")
    r = summary["refinement"]
    targets = summary["targets"]
    lines += ["", "Human items include the initial demonstrations; a seed that never made "
              "every pose certain within the requests is left out of the mean."
              + ("" if ratio is None else f" Active requests needed {ratio:.2f}x the human "
                 "items of random ones."), "",
              "Refinement (Alg. 4) of the initial skill where its grasp is turned the most "
              f"among poses whose grasp lies within {config['refinement']['max_offset']} m of "
              f"the box: grasp "
              f"yaw error {_ci(r['yaw_error_before_deg'])}° before, "
              f"{_ci(r['yaw_error_after_deg'])}° after {_ci(r['corrections'])} corrections; "
              f"succeeded {r['success_before']} of {r['n']} before, {r['success_after']} "
              f"after; accepted by the teacher {r['accepted']} of {r['n']}.", "",
              "Targets: certain executions succeed at least 95 % of the time: "
              f"{'met' if targets['certain_success_at_least_0.95'] else 'not met'}; every "
              "grid pose certain in every seed (max-uncertainty): "
              f"{'met' if targets['all_poses_certain_every_seed'] else 'not met'}.", ""]
    return "\n".join(lines)
