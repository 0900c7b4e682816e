"""Shared set-up of the arm experiments: scene, world, teacher, and per-execution records."""

from __future__ import annotations

import numpy as np

from teachable.teaching import Gate
from teachable.worlds.arm import N_JOINTS, ArmScene, ArmWorld, KinestheticTeacher

from .common import seed_rng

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
    world = ArmWorld(scene, space, duration=w.get("duration", 2.5),
                     observation_noise=w.get("observation_noise", 0.0),
                     random_state=seed_rng(seed, 3))
    # the thesis' robot had no workspace limit: its reproduction keeps none unless asked
    world.workspace_limit = bool(w.get("workspace_limit", False))
    return world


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


def execution_row(execution, context: np.ndarray, uncertainty: float, unc_max: float) -> dict:
    info = execution.info
    below = Gate(unc_max).judge(uncertainty).below[0]
    return {"uncertainty": float(uncertainty), "above": not bool(below),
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
