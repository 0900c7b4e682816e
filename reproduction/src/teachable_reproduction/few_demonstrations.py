"""Beyond the thesis: what few demonstrations can promise.

A new user's 3-D reach, the context its goal. A simulated teacher demonstrates at random goals
(:class:`ReachTeacher`: a minimum-jerk reach from a fixed start whose lift and sideways bow
depend on the goal, with a person's smooth deviations and timing), and the calibrated recipe
(docs/calibration.md) learns it: learned weight covariance, ``normalize``,
``context_phase=1.0``, the prior's basis-function correlation ``prior_correlation`` (the
config's, 0.95), fitted, the gate's ``unc_max`` from ``acceptance_threshold`` of the user's
test. For m = 3, 5, 8, 12 demonstrations, on a 3 x 3 x 3 grid of goals: how many the gate
certifies, how many of those fail the user's test against the teacher's ideal path (false
certainty), and every method's path error against the same ideal paths -- the thesis' model
(fitted, through the goal, its gate from the same test), scikit-learn's GPR on the flattened
trajectories, movement_primitives' ProMP conditioned on the goal, and the context-free mean. The
teacher's own demonstrations of the grid goals are judged by the same test (its floor). Every
method's predictive band (where a new demonstration is expected) is judged against a new
demonstration of the teacher at every grid goal: the share of its coordinates inside the band
at 1.96 sigma (95 % coverage) and the Gaussian negative log predictive density per coordinate
(NLPD, in metres).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from teachable.basis import phase as phase_grid
from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.plotting import plt, save
from teachable.promp import ProMPEncoder
from teachable.skill import Skill
from teachable.teaching import AcceptanceTest, acceptance_threshold
from teachable.teaching.gate import Gate

from .common import clipped_mean_ci, format_interval, seed_rng, write_csv
from .holdout_methods import scores

__all__ = ["ReachTeacher", "run_seed", "summarize", "write_outputs", "report"]

#: Random streams of the new demonstrations that judge the bands: this plus m (the training
#: draws use the stream m, the teacher's floor 0).
NEW_DEMONSTRATION_STREAM = 1000

#: The methods whose path error is compared; the first two have a gate.
METHODS = ("calibrated", "thesis", "GPR, flat", "ProMP, goal", "mean")
GATED = ("calibrated", "thesis")
COLORS = {"calibrated": "C3", "thesis": "C0", "GPR, flat": "C2", "ProMP, goal": "C4",
          "mean": "0.5"}


@dataclass(frozen=True)
class ReachTeacher:
    """A person reaching from ``start`` to a goal (metres).

    The ideal path is a minimum-jerk line to the goal lifted by
    ``(0.05 + 0.3 y^2 + 0.2 (x - 0.3)) sin(pi u)`` and bowed sideways by
    ``0.15 z sin^2(pi u)`` (goal ``(x, y, z)``, phase ``u``): the goal decides the shape. A
    demonstration is sampled at a random number of phases, time-warped by
    ``u + w sin(pi u)`` with ``w ~ U(-warp, warp) / pi``, and moved by
    ``sum_k a_k sin(k pi u)``, ``a_k ~ N(0, (size L / k)^2)`` per axis (L: start to goal).
    """

    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: float = 0.01
    warp: float = 0.05
    n_samples: tuple[int, int] = (80, 120)

    def ideal(self, goal, u: np.ndarray) -> np.ndarray:
        """The noise-free path to ``goal`` at phases ``u``, shape (len(u), 3)."""
        goal, start = np.asarray(goal, dtype=float), np.asarray(self.start, dtype=float)
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        path = start + s[:, None] * (goal - start)
        path[:, 2] += (0.05 + 0.3 * goal[1] ** 2 + 0.2 * (goal[0] - 0.3)) * np.sin(np.pi * u)
        path[:, 1] += 0.15 * goal[2] * np.sin(np.pi * u) ** 2
        return path

    def demonstrate(self, goal, rng: np.random.Generator) -> np.ndarray:
        """One demonstration of ``goal``, shape (n, 3)."""
        goal = np.asarray(goal, dtype=float)
        length = float(np.linalg.norm(goal - np.asarray(self.start)))
        u = np.linspace(0.0, 1.0, int(rng.integers(self.n_samples[0], self.n_samples[1] + 1)))
        warp = rng.uniform(-self.warp, self.warp) / np.pi
        path = self.ideal(goal, u + warp * np.sin(np.pi * u))
        for k in (1, 2, 3):
            path = path + np.sin(k * np.pi * u)[:, None] * rng.normal(
                0.0, self.size * length / k, size=3)[None, :]
        return path


def _teacher(config: dict) -> ReachTeacher:
    t = config["teacher"]
    return ReachTeacher(tuple(config["start"]), t["size"], t["warp"], tuple(t["n_samples"]))


def _test(config: dict) -> AcceptanceTest:
    t = config["test"]
    return AcceptanceTest(end_tolerance=t["end_tolerance"],
                          path_rmse_tolerance=t["path_rmse_tolerance"], max_length_ratio=None,
                          unit="m")


def grid_goals(config: dict) -> np.ndarray:
    """The evaluation goals: a regular grid inside the workspace, shape (n^3, 3)."""
    low, high = np.asarray(config["workspace"]["low"]), np.asarray(config["workspace"]["high"])
    inset = config["grid"]["inset"]
    axes = [np.linspace(a + inset, b - inset, config["grid"]["n"]) for a, b in zip(low, high,
                                                                                     strict=True)]
    return np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T


def _skill(config: dict, learned: bool) -> Skill:
    s = config["skill"]
    extra = ({"weight_covariance": "learned", "normalize": True,
              "prior_correlation": config["prior_correlation"]} if learned else {})
    return Skill(n_basis=s["n_basis"], n_steps=s["n_steps"], ridge=s["ridge"],
                 kernel=ConstantKernel(1.0) * RBF(np.ones(3)), context_phase=1.0, **extra)


def _fit_skill(config: dict, learned: bool, goals, demonstrations) -> tuple[Skill, int]:
    skill = _skill(config, learned)
    for goal, demonstration in zip(goals, demonstrations, strict=True):
        skill.add_demonstration(goal, demonstration)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", HyperparameterBoundWarning)
        skill.fit_hyperparameters(**config["fit"])
    return skill, sum(issubclass(w.category, HyperparameterBoundWarning) for w in caught)


def _gated(config, skill: Skill, grid: np.ndarray) -> dict:
    """The gate of ``skill`` on the grid: its threshold, what it certifies, the mean paths
    and the predictive bands' variances (where a new demonstration is expected)."""
    unc_max = acceptance_threshold(skill, _test(config))
    certain = Gate(unc_max).judge(skill.uncertainty(grid), skill=skill).certain
    predictions = [skill.predict(goal) for goal in grid]
    return {"unc_max": unc_max, "certain": np.asarray(certain, dtype=bool),
            "paths": np.array([p.mean for p in predictions]),
            "variances": np.array([p.predictive_variance for p in predictions]),
            "untrusted": bool(skill.untrusted_fit_)}


def _gpr_paths(on_phase: np.ndarray, goals: np.ndarray,
               grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn's GPR on the flattened paths: mean paths and predictive variances (its
    white noise included), each (K, T, D)."""
    m, T, D = on_phase.shape
    spread = np.maximum(goals.std(axis=0), 1e-3)      # started at the data's scale: from
    kernel = (ConstantKernel(1.0) * RBF(spread)       # RBF(1.0) on metres it collapses
              + WhiteKernel(1e-2, (1e-8, 1e1)))
    model = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2,
                                     random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(goals, on_phase.reshape(m, T * D))
    mean, std = model.predict(grid, return_std=True)
    return mean.reshape(len(grid), T, D), np.maximum(std.reshape(len(grid), T, D) ** 2, 1e-12)


def _promp_paths(on_phase: np.ndarray, n_basis: int,
                 grid: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """movement_primitives' ProMP conditioned on each goal: mean paths and variances (the
    conditioned trajectory's plus the ProMP's own noise), each (K, T, D); None without the
    package."""
    try:
        from movement_primitives.promp import ProMP
    except ImportError:
        return None
    m, T, D = on_phase.shape
    times = np.tile(phase_grid(T), (m, 1))
    promp = ProMP(n_dims=D, n_weights_per_dim=n_basis)
    promp.imitate(times, on_phase)
    noise = float(getattr(promp, "variance", 0.0))
    conditioned = [promp.condition_position(goal, np.zeros((D, D)), t=1.0, t_max=1.0)
                   for goal in grid]
    return (np.array([c.mean_trajectory(phase_grid(T)) for c in conditioned]),
            np.array([np.maximum(c.var_trajectory(phase_grid(T)) + noise, 1e-12)
                      for c in conditioned]))


def band_scores(new: np.ndarray, mean: np.ndarray, variance: np.ndarray) -> dict:
    """Per goal: the share of a new demonstration's coordinates inside the band (mean +-
    1.96 sigma) and the Gaussian NLPD per coordinate, as real-holdout scores a held-out
    demonstration (:func:`.holdout_methods.scores`).

    Parameters
    ----------
    new, mean, variance : ndarray, shape (K, T, D)
        The new demonstrations (on the phase grid), the predicted mean paths and the
        predictive variances.

    Returns
    -------
    scores : dict
        ``coverage95`` and ``nlpd``, lists of K floats.
    """
    rows = [scores(truth, m, v, [0.95], truth.shape[1])
            for truth, m, v in zip(new, mean, variance, strict=True)]
    return {"coverage95": [row["coverage"][0] for row in rows],
            "nlpd": [row["nlpd"] for row in rows]}


def _verdict(paths: np.ndarray, ideal: np.ndarray, grid: np.ndarray, test: AcceptanceTest):
    """Per goal: path RMSE to the ideal path and whether the path fails the test."""
    rmse = np.sqrt(np.mean(np.sum((paths - ideal) ** 2, axis=-1), axis=-1))
    end = np.linalg.norm(paths[:, -1] - grid, axis=1)
    return rmse, (rmse > test.path_rmse_tolerance) | (end > test.end_tolerance)


def _one_m(config: dict, seed: int, m: int, grid: np.ndarray, ideal: np.ndarray) -> dict:
    teacher, test = _teacher(config), _test(config)
    rng = seed_rng(seed, m)
    low, high = config["workspace"]["low"], config["workspace"]["high"]
    goals = rng.uniform(low, high, (m, 3))
    demonstrations = [teacher.demonstrate(goal, rng) for goal in goals]
    s = config["skill"]
    encoder = ProMPEncoder(s["n_basis"], s["n_steps"], s["ridge"])
    on_phase = np.array([encoder.to_phase(d) for d in demonstrations])
    # A new demonstration at every grid goal, from a stream of its own (the training draws
    # above are those of the seed and m alone).
    new_rng = seed_rng(seed, NEW_DEMONSTRATION_STREAM + m)
    new = np.array([encoder.to_phase(teacher.demonstrate(goal, new_rng)) for goal in grid])
    out = {"m": m, "methods": {}}
    paths, bands = {}, {}
    for name, learned in (("calibrated", True), ("thesis", False)):
        skill, n_warnings = _fit_skill(config, learned, goals, demonstrations)
        gated = _gated(config, skill, grid)
        paths[name], bands[name] = gated["paths"], gated["variances"]
        out["methods"][name] = {"unc_max": gated["unc_max"], "untrusted": gated["untrusted"],
                                "warnings": n_warnings, "certain": gated["certain"].tolist()}
    paths["GPR, flat"], bands["GPR, flat"] = _gpr_paths(on_phase, goals, grid)
    promp = _promp_paths(on_phase, s["n_basis"], grid)
    if promp is not None:
        paths["ProMP, goal"], bands["ProMP, goal"] = promp
    paths["mean"] = np.repeat(on_phase.mean(axis=0)[None], len(grid), axis=0)
    bands["mean"] = np.repeat(np.maximum(on_phase.var(axis=0, ddof=1), 1e-12)[None],
                              len(grid), axis=0)
    for name, predicted in paths.items():
        rmse, failed = _verdict(predicted, ideal, grid, test)
        entry = out["methods"].setdefault(name, {})
        entry.update(rmse=rmse.tolist(), failed=failed.tolist(),
                     **band_scores(new, predicted, bands[name]))
    return out


def run_seed(config: dict, seed: int) -> dict:
    """Every m of one seed (each m its own random goals and demonstrations)."""
    grid = grid_goals(config)
    T = config["skill"]["n_steps"]
    teacher, test = _teacher(config), _test(config)
    ideal = np.array([teacher.ideal(goal, phase_grid(T)) for goal in grid])
    rng = seed_rng(seed, 0)
    encoder = ProMPEncoder(config["skill"]["n_basis"], T, config["skill"]["ridge"])
    own = np.array([encoder.to_phase(teacher.demonstrate(goal, rng)) for goal in grid])
    _, floor_failed = _verdict(own, ideal, grid, test)
    return {"seed": seed, "teacher_floor": float(np.mean(floor_failed)),
            "runs": [_one_m(config, seed, m, grid, ideal) for m in config["ms"]]}


def _method_summary(entries: list[dict], gated: bool) -> dict:
    rmse = [float(np.median(e["rmse"])) for e in entries]
    out = {"path_rmse": clipped_mean_ci(rmse, 0.0),
           "coverage95": clipped_mean_ci([np.mean(e["coverage95"]) for e in entries], 0.0, 1.0),
           "nlpd": clipped_mean_ci([np.mean(e["nlpd"]) for e in entries])}
    if gated:
        certain = [np.asarray(e["certain"]) for e in entries]
        failed = [np.asarray(e["failed"]) for e in entries]
        n_certain = int(sum(c.sum() for c in certain))
        n_false = int(sum((c & f).sum() for c, f in zip(certain, failed, strict=True)))
        certified = clipped_mean_ci([c.sum() for c in certain], 0.0, float(len(certain[0])))
        out.update(certified=certified, n_certain=n_certain,
                   n_false=n_false,
                   false_certainty=n_false / n_certain if n_certain else None,
                   false_certainty_per_seed=clipped_mean_ci(
                       [(c & f).sum() / c.sum() if c.sum() else np.nan
                        for c, f in zip(certain, failed, strict=True)], 0.0, 1.0),
                   untrusted=int(sum(e["untrusted"] for e in entries)),
                   fits_warned=int(sum(e["warnings"] > 0 for e in entries)))
    return out


def summarize(runs: list[dict], config: dict) -> dict:
    summary = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
               "n_goals": len(grid_goals(config)),
               "teacher_floor": clipped_mean_ci([r["teacher_floor"] for r in runs], 0.0, 1.0),
               "by_m": {}}
    for index, m in enumerate(config["ms"]):
        entries = [r["runs"][index] for r in runs]
        methods = {}
        for name in METHODS:
            if name in entries[0]["methods"]:
                methods[name] = _method_summary([e["methods"][name] for e in entries],
                                                name in GATED)
        calibrated, thesis = (methods[n]["path_rmse"]["mean"] for n in GATED)
        baselines = [methods[n]["path_rmse"]["mean"] for n in ("GPR, flat", "ProMP, goal")
                     if n in methods]
        nlpd = {n: e["nlpd"]["mean"] for n, e in methods.items()}
        summary["by_m"][str(m)] = {
            "methods": methods,
            "error_over_thesis": calibrated / thesis if thesis > 0 else None,
            "error_over_best_baseline": calibrated / min(baselines) if baselines else None,
            "nlpd_below_every_baseline": all(nlpd["calibrated"] < v for n, v in nlpd.items()
                                             if n != "calibrated")}
    by_m = summary["by_m"].values()
    summary["targets"] = {
        "false_certainty_at_most_0.05_at_every_m": all(
            (b["methods"]["calibrated"]["false_certainty"] or 0.0) <= 0.05 for b in by_m),
        "error_at_most_1.1x_thesis_at_every_m": all(
            b["error_over_thesis"] is not None and b["error_over_thesis"] <= 1.1 for b in by_m),
        "coverage95_in_0.90_0.98_at_every_m": all(
            0.90 <= b["methods"]["calibrated"]["coverage95"]["mean"] <= 0.98 for b in by_m),
        "nlpd_below_every_baseline_at_every_m": all(b["nlpd_below_every_baseline"]
                                                    for b in by_m)}
    return summary


def write_outputs(summary, runs, config, out: Path) -> list[Path]:
    rows = [{"seed": r["seed"], "m": run["m"], "method": name, "goal": g,
             "path_rmse": e["rmse"][g], "failed": e["failed"][g],
             "certain": e["certain"][g] if "certain" in e else "",
             "coverage95": e["coverage95"][g], "nlpd": e["nlpd"][g]}
            for r in runs for run in r["runs"] for name, e in run["methods"].items()
            for g in range(len(e["rmse"]))]
    files = [write_csv(rows, out / "goals.csv")]
    ms = [int(m) for m in summary["by_m"]]
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    for name in METHODS:
        entries = [summary["by_m"][str(m)]["methods"].get(name) for m in ms]
        if None in entries:
            continue
        mean = [1000 * e["path_rmse"]["mean"] for e in entries]
        low = [1000 * e["path_rmse"]["low"] for e in entries]
        high = [1000 * e["path_rmse"]["high"] for e in entries]
        left.plot(ms, mean, marker="o", color=COLORS[name], label=name)
        left.fill_between(ms, low, high, color=COLORS[name], alpha=0.15)
    left.set_xlabel("demonstrations m")
    left.set_ylabel("median path RMSE to the ideal path [mm]")
    left.set_yscale("log")
    left.legend(fontsize=8)
    n_goals = summary["n_goals"]
    for name in GATED:
        entries = [summary["by_m"][str(m)]["methods"][name] for m in ms]
        right.plot(ms, [e["certified"]["mean"] / n_goals for e in entries], marker="o",
                   color=COLORS[name], label=f"{name}: certified")
        right.plot(ms, [e["false_certainty"] if e["false_certainty"] is not None else np.nan
                        for e in entries], marker="x", ls="--", color=COLORS[name],
                   label=f"{name}: false certainty")
    right.axhline(0.05, color="0.6", lw=1, ls=":", label="5 %")
    right.set_ylim(0.0, 1.0)
    right.set_xlabel("demonstrations m")
    right.set_ylabel("fraction")
    right.legend(fontsize=8)
    figure.suptitle(f"A 3-D reach from few demonstrations ({len(runs)} seeds, "
                    f"{n_goals} goals)", fontsize=10)
    figure.tight_layout()
    files.append(save(figure, out / "few_demonstrations.png"))
    return files


def _ci(entry: dict, scale: float = 1.0, digits: int = 1) -> str:
    return format_interval(entry, digits, scale=scale)     # clipped in the summary


def report(summary: dict, config: dict) -> str:
    """Markdown: per m, the gate's certified goals and false certainty, and the path errors."""
    seeds = summary["seeds"]
    test = _test(config)
    lines = ["## Few demonstrations: a 3-D reach with the goal as context (beyond the thesis)", "",
             f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]})"
             f"{' — quick form' if config['quick'] else ''}; the calibrated recipe of "
             f"docs/calibration.md (learned covariance, normalize, context_phase 1, "
             f"prior_correlation {config['prior_correlation']}, fitted, "
             f"`acceptance_threshold`); the user's test: {test.describe()}, judged against the "
             f"teacher's ideal path on {summary['n_goals']} grid goals. The teacher's own "
             f"demonstrations fail it {_ci(summary['teacher_floor'], 100)} % of the time. "
             "Mean [95 % CI] over seeds; false certainty pooled over seeds.", "",
             "| m | calibrated: certified | false certainty | untrusted fits | thesis: certified "
             "| false certainty | path RMSE [mm]: calibrated | thesis | GPR, flat | ProMP, goal "
             "| mean |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for m, entry in summary["by_m"].items():
        methods = entry["methods"]
        cal, the = methods["calibrated"], methods["thesis"]

        def fc(e):
            return ("–" if e["false_certainty"] is None
                    else f"{100 * e['false_certainty']:.1f} % ({e['n_false']}/{e['n_certain']})")

        errors = [_ci(methods[n]["path_rmse"], 1000) if n in methods else "–"
                  for n in METHODS]
        lines.append(f"| {m} | {_ci(cal['certified'])} | {fc(cal)} | {cal['untrusted']} of "
                     f"{len(seeds)} | {_ci(the['certified'])} | {fc(the)} | "
                     + " | ".join(errors) + " |")
    lines += ["", "Each method's predictive band against a new demonstration of the teacher at "
              "every grid goal: 95 % coverage (ideal 0.95) / mean NLPD per coordinate (metres; "
              "lower is better), mean [95 % CI] over seeds:", "",
              "| m | " + " | ".join(METHODS) + " |", "|---" * (len(METHODS) + 1) + "|"]
    for m, entry in summary["by_m"].items():
        methods = entry["methods"]
        lines.append(f"| {m} | " + " | ".join(
            f"{_ci(methods[n]['coverage95'], digits=3)} / {_ci(methods[n]['nlpd'], digits=2)}"
            if n in methods else "–" for n in METHODS) + " |")
    targets = summary["targets"]

    def met(key: str) -> str:
        return "met" if targets[key] else "not met"
    lines += ["", "Targets: false certainty of the calibrated gate at most 5 % at every m: "
              f"{met('false_certainty_at_most_0.05_at_every_m')}; its path error at most 1.1x "
              f"the thesis model's at every m: {met('error_at_most_1.1x_thesis_at_every_m')}; "
              "its band's 95 % coverage in [0.90, 0.98] at every m: "
              f"{met('coverage95_in_0.90_0.98_at_every_m')}; its NLPD below every baseline's "
              f"at every m: {met('nlpd_below_every_baseline_at_every_m')}.", "",
              "The calibrated gate trusts no fit of fewer than 2 (d + 1) = 8 demonstrations of a "
              "3-D context (`Skill.untrusted_fit_`; the goal is a point of every predicted "
              "path, so the context cannot be dropped); its band's width comes from "
              "predicting each demonstration from the others.", ""]
    return "\n".join(lines)
