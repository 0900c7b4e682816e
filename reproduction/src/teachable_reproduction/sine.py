"""Thesis §3.2.2, Fig. 3.1-3.3: learn sin(x) with a GP, choosing the next training point where
the variance is highest vs at random; RMSE over 100 iterations and many runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable.gp.candidates import CandidateSet
from teachable.gp.regressor import SharedKernelGP
from teachable.plotting import plt, save

from .common import curve_stats, format_interval, mean_ci, seed_rng, write_csv

COLORS = {"max-variance": "C3", "random": "C0"}


def _gp(config):
    k = config["kernel"]
    return SharedKernelGP(ConstantKernel(k["signal_variance"], "fixed")
                          * RBF(k["length_scale"], "fixed"), noise=config["noise"])


def run_seed(config: dict, seed: int) -> dict:
    """One run: both strategies from the same random first point."""
    low, high = config["domain"]
    test = np.linspace(low, high, config["n_test"])[:, None]
    pool = np.linspace(low, high, config["n_pool"])[:, None]
    first = seed_rng(seed, 0).uniform(low, high)
    out = {"seed": seed, "strategies": {}}
    for name in ("max-variance", "random"):
        rng = seed_rng(seed, 1)
        gp = _gp(config)
        x = first
        rmse, snaps = [], []
        test_set, pool_set = CandidateSet(gp, test), CandidateSet(gp, pool)  # O(K m) per point
        for iteration in range(config["iterations"]):
            gp.add(np.array([x]), np.array([np.sin(x)]))
            mean, var = test_set.mean(), test_set.variance()
            rmse.append(float(np.sqrt(np.mean((mean[:, 0] - np.sin(test[:, 0])) ** 2))))
            if seed == config["snapshot_seed"] and iteration + 1 in config["snapshot_iterations"]:
                snaps.append({"iteration": iteration + 1, "x": gp.X_[:, 0].copy(),
                              "mean": mean[:, 0], "std": np.sqrt(var)})
            if name == "max-variance":
                x = float(pool[np.argmax(pool_set.variance()), 0])
            else:
                x = float(rng.uniform(low, high))
        out["strategies"][name] = {"rmse": rmse}
        if snaps:
            out.setdefault("snapshots", {})[name] = snaps
    return out


def summarize(runs: list[dict], config: dict) -> dict:
    summary = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
               "strategies": {}}
    for name in runs[0]["strategies"]:
        curves = [r["strategies"][name]["rmse"] for r in runs]
        summary["strategies"][name] = {
            "rmse": curve_stats(curves),
            "rmse_at": {str(i): mean_ci([c[i - 1] for c in curves])
                        for i in (5, 10, 20, 50, 100) if i <= len(curves[0])}}
    return summary


def write_outputs(summary, runs, config, out: Path) -> list[Path]:
    rows = [{"seed": r["seed"], "strategy": name, "iteration": i + 1, "rmse": v}
            for r in runs for name, s in r["strategies"].items() for i, v in enumerate(s["rmse"])]
    files = [write_csv(rows, out / "runs.csv")]
    figure, ax = plt.subplots(figsize=(6, 4))
    for name, entry in summary["strategies"].items():
        c = entry["rmse"]
        ax.plot(c["iteration"], c["mean"], color=COLORS[name], label=name)
        ax.fill_between(c["iteration"], c["low"], c["high"], color=COLORS[name], alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("iteration (training points)")
    ax.set_ylabel("RMSE")
    ax.set_title(f"Fig. 3.3: learning sin(x), mean and 95% CI over {len(runs)} runs")
    ax.legend()
    files.append(save(figure, out / "rmse.png"))
    snap_run = next((r for r in runs if "snapshots" in r), None)
    if snap_run:
        names = list(snap_run["snapshots"])
        n = len(snap_run["snapshots"][names[0]])
        figure, axes = plt.subplots(len(names), n, figsize=(3.2 * n, 2.6 * len(names)),
                                    squeeze=False)
        low, high = config["domain"]
        test = np.linspace(low, high, config["n_test"])
        for row, name in enumerate(names):
            for ax, snap in zip(axes[row], snap_run["snapshots"][name], strict=True):
                ax.plot(test, np.sin(test), color="C0", lw=1)
                ax.plot(test, snap["mean"], color="C3", lw=1)
                ax.fill_between(test, snap["mean"] - 2 * snap["std"],
                                snap["mean"] + 2 * snap["std"], color="C3", alpha=0.2)
                ax.plot(snap["x"], np.sin(snap["x"]), "k.", ms=5)
                ax.set_title(f"{name}, {snap['iteration']} points", fontsize=9)
        figure.suptitle("Fig. 3.1/3.2: sin(x) (blue), GP mean and 2 std (red)", fontsize=10)
        figure.tight_layout()
        files.append(save(figure, out / "snapshots.png"))
    return files


def report(summary: dict, config: dict) -> str:
    """Markdown: RMSE after 5, 10, 20, 50, 100 points, max-variance beside random."""
    s = summary["strategies"]
    lines = ["## Learning sin(x): max-variance vs random (thesis §3.2.2, Fig. 3.3)", "",
             f"{len(summary['seeds'])} runs (seeds {summary['seeds'][0]}-{summary['seeds'][-1]})"
             f"{' — quick form' if config['quick'] else ''}; GP with sigma_k^2 = "
             f"{config['kernel']['signal_variance']:g}, l = {config['kernel']['length_scale']:g}"
             f", noise {config['noise']:g}; x in [0, 2 pi]; RMSE on {config['n_test']} test "
             "points; mean [95 % CI].", "",
             "| training points | max-variance | random | ratio random / max-variance |",
             "|---|---|---|---|"]
    for key in s["max-variance"]["rmse_at"]:
        a, b = s["max-variance"]["rmse_at"][key], s["random"]["rmse_at"][key]
        ratio = b["mean"] / a["mean"] if a["mean"] > 0 else float("inf")
        lines.append(f"| {key} | {format_interval(a, 2, 0.0, style='e')} | "
                     f"{format_interval(b, 2, 0.0, style='e')} | {ratio:.1f} |")
    lines += ["", "**Reading.** As in the thesis' Fig. 3.3, choosing the next point where the "
              "variance is highest lowers the RMSE faster than a random choice; with fixed "
              "hyperparameters the max-variance design is deterministic after the first point, "
              "so its spread over runs comes only from that first point.", ""]
    return "\n".join(lines)
