"""``arm-joint-space`` (beyond the thesis, its §5 "Learning in Joint Space") on the simulated
KUKA iiwa.

The same kinesthetic demonstrations learned as Cartesian EE paths (executed through IK) and as
7-D joint paths (executed directly); goal error, joint path length, pole contacts, uncertainty;
and the refinement protocol of ``arm-refinement`` (:mod:`.arm_refinement`) in both spaces.
Units, RMSE and goal error as in :mod:`.arm`.
"""

from __future__ import annotations

import numpy as np

from teachable.teaching import TeachingSession
from teachable.worlds.arm import ArmScene, ArmWorld, KinestheticTeacher

from . import arm_setup
from .arm_figures import write_outputs  # noqa: F401  (the registry finds it here)
from .arm_joint_space_report import report_joint_space  # noqa: F401  (the registry finds it)
from .arm_refinement import _protocol_digest, refinement_protocol
from .arm_summary import summarize  # noqa: F401  (the registry finds it here)
from .common import kernel_parameters, make_skill, seed_rng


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
        row = arm_setup.execution_row(gated.execution, g, gated.uncertainty, session.unc_max)
        row.update(test=k, certain=gated.certain,
                   weight_variance_ratio=gated.prediction.weight_variance / signal_variance,
                   joint_length_ratio=info["joint_path_length"] / reference_joint_length[k],
                   path_rmse=float(arm_setup.path_rmse(info["ee_path"][None],
                                                       reference[k][None])[0]),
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
    scene = arm_setup.make_scene(config, seed)
    goals = scene.goal_contexts()
    rng = seed_rng(seed, 0)
    train = np.vstack([goals[config["initial"]],
                       _free_contexts(scene, config["n_train_extra"], rng)])
    test = np.vstack([goals[config["execute"]], _free_contexts(scene, config["n_test"], rng)])
    settings_j, unc_max_j = arm_setup.joint_settings(config)
    settings_c, unc_max_c = config["skill"], config["unc_max"]
    snap, k_shown = seed == config["snapshot_seed"], config["execute"][-1]
    out: dict = {"seed": seed, "spaces": {}, "refinement": {}}
    with arm_setup.make_world(config, scene, seed) as world_c, \
            arm_setup.make_world(config, scene, seed, "joint") as world_j:
        teacher = arm_setup.make_teacher(config, world_c, seed)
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
            out["spaces"][space] = {"rows": rows, "speed": arm_setup.speed_counts(rows),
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
