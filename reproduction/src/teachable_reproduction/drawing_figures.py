"""Files of the 2-D drawing experiments (thesis §4.1): CSV tables and figures drawn from the
per-seed results and the summary of :mod:`.drawing` (curves with 95 % CI, false certainty,
trade-off, length-scale sensitivity, Fig. 4.1-style path panels, certainty maps and the grid's
predicted paths).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachable.plotting import plt, save

from .common import write_csv
from .tradeoff import (
    OTHERS_COLOR,
    dominating,
    labelled_strategies,
    tradeoff_figure,
    tradeoff_points,
)

STRATEGY_COLORS = {"max-uncertainty": "C3", "random": "C0", "integrated-variance": "C2",
                   "self-exploration": "C1", "active-request": "C3",
                   "self-exploration, zero prior": "C4",
                   "self-exploration, certain-area rule": "C2"}


def write_outputs(summary: dict, runs: list[dict], config: dict, out: Path) -> list[Path]:
    files = [write_csv(_long_rows(runs), out / "runs.csv"),
             write_csv(_summary_rows(summary), out / "curves.csv")]
    files.append(save(_curves_figure(summary, config), out / "curves.png"))
    files.append(save(_certainty_figure(summary, config), out / "false_certainty.png"))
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


def _band(ax, curve, style, low: float = 0.0, high: float = np.inf):
    """A strategy's mean curve with its 95 % interval clipped to ``[low, high]``; a strategy
    the legend does not name as one thin grey line."""
    color, label, named = style
    x = np.asarray(curve["iteration"])
    mean = np.array([np.nan if v is None else v for v in curve["mean"]], float)
    if not named:
        ax.plot(x, mean, color=color, lw=0.8, alpha=0.7, zorder=1, label=label)
        return
    ax.plot(x, mean, color=color, marker="o", ms=3, label=label, zorder=3)
    bounds = [np.clip(np.array([np.nan if v is None else v for v in curve[k]], float),
                      low, high) for k in ("low", "high")]
    ax.fill_between(x, *bounds, color=color, alpha=0.2, lw=0)


def _styles(summary: dict, config: dict) -> dict[str, tuple]:
    """``name -> (colour, legend label or None, named)``: the strategies of
    :func:`~.tradeoff.labelled_strategies` in colour, the others grey under one entry."""
    strategies = summary["strategies"]
    key = "final_rmse_certain" if config["name"] == "grid-exploration" else "final_rmse"
    named = labelled_strategies(strategies, dominating(tradeoff_points(strategies, key)))
    others = [n for n in strategies if n not in named]
    spare = iter(c for c in ("C5", "C6", "C8", "C9", "C2", "C4", "C0")
                 if c not in {STRATEGY_COLORS.get(n) for n in named})
    styles = {name: (STRATEGY_COLORS.get(name) or next(spare), name, True) for name in named}
    for name in others:
        styles[name] = (OTHERS_COLOR, f"{len(others)} other strategies (the report's table)"
                        if name == others[0] else None, False)
    return styles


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
    styles = _styles(summary, config)
    for ax, key in zip(axes, keys, strict=True):
        for name, entry in summary["strategies"].items():
            _band(ax, entry[key], styles[name], high=1.0 if key == "certain_fraction" else np.inf)
        ax.set_title(titles[key])
        ax.set_xlabel("iteration")
        if key in ("rmse", "rmse_certain", "goal_error"):
            ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"{summary['experiment']}: mean and 95% CI over {n} seeds")
    figure.tight_layout()
    return figure


def _certainty_figure(summary, config):
    """False certainty and human items per iteration, every strategy."""
    figure, axes = plt.subplots(1, 2, figsize=(12, 3.8), layout="constrained")
    styles = _styles(summary, config)
    for name, entry in summary["strategies"].items():
        _band(axes[0], entry["false_certainty"], styles[name], high=1.0)
        _band(axes[1], entry["human_items"], styles[name])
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
