"""Files of the arm experiments: CSV tables and figures, drawn from the per-seed results and the
summary (camera images, 3-D and top views, RMSE and uncertainty curves, certainty maps)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachable.plotting import plt, save
from teachable.worlds.arm import N_JOINTS

from .arm_certainty import certainty_figures
from .arm_setup import CONTEXT_COLORS, make_scene
from .common import write_csv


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


def _band(ax, curve, color, label, ls="-", high: float = np.inf):
    """A mean curve with its 95 % interval clipped to the quantity's range ``[0, high]``
    (every curve of these figures is non-negative)."""
    x = np.asarray(curve["iteration"])
    ax.plot(x, curve["mean"], color=color, marker="o", ms=3, label=label, ls=ls)
    ax.fill_between(x, np.clip(np.asarray(curve["low"], float), 0.0, high),
                    np.clip(np.asarray(curve["high"], float), 0.0, high), color=color,
                    alpha=0.15, lw=0)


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
    files = certainty_figures(summary, config, out)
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
    _band(axes[0], c["certain_fraction"], "C0", "certain area", high=1.0)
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
    figure, axes = plt.subplots(1, len(picks), figsize=(2.7 * len(picks), 3.6), squeeze=False,
                                layout="constrained")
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
    figure.colorbar(image, ax=axes[0].tolist(), shrink=0.9, pad=0.01, aspect=20, label="unc")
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
