"""The pick-and-place experiment's figures, drawn from the per-seed results and the summary:
the certain fraction against human items per strategy, and PyBullet's picture of the arm, the
box and the final skill's predicted grasps with their bands (first seed, max-uncertainty)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachable.plotting import plt, save
from teachable.worlds.panda import PandaWorld

__all__ = ["figures", "grasp_markers"]

COLORS = {"max-uncertainty": "C3", "random": "C0"}
_CERTAIN = (0.1, 0.7, 0.2, 1.0)
_UNCERTAIN = (0.95, 0.55, 0.05, 1.0)
_BAND = (0.2, 0.35, 0.95, 1.0)


def grasp_markers(grasps: list[dict], side: float, height: float) -> tuple[list, list]:
    """Bars and discs for :meth:`PandaWorld.render`, per grid pose: the box's outline on the
    table (grey), and at the height of the box's top, centred on the predicted grasp, a disc
    of radius 1.96 times the mean horizontal position band (pale blue), a bar along the
    fingers' closing axis (green: certain, orange: not) and two thin blue bars turned by ±1.96
    of the yaw band."""
    from teachable.worlds.panda import down_quaternion, quaternion_yaw

    bars, discs = [], []
    for g in grasps:
        x, y, box_yaw = g["context"]
        bars.append(((x, y, 0.0015), down_quaternion(box_yaw), (side / 2, side / 2, 0.0008),
                     (0.45, 0.45, 0.45, 1.0)))
        position = np.array([g["position"][0], g["position"][1], height + 0.004])
        radius = 1.96 * float(np.mean(g["position_std"][:2]))
        discs.append((position - [0, 0, 0.002], max(radius, 0.002), (0.7, 0.78, 1.0, 1.0)))
        yaw = float(quaternion_yaw(np.asarray(g["quaternion"])))
        bars.append((position + [0, 0, 0.002], down_quaternion(yaw), (0.003, 0.035, 0.002),
                     _CERTAIN if g["certain"] else _UNCERTAIN))
        for sign in (-1.0, 1.0):
            bars.append((position, down_quaternion(yaw + sign * 1.96 * g["yaw_std"]),
                         (0.0012, 0.035, 0.0012), _BAND))
    return bars, discs


def _render(summary: dict, runs: list[dict], out: Path) -> Path:
    run = runs[0]["strategies"].get("max-uncertainty") or next(iter(runs[0]["strategies"]
                                                                    .values()))
    grasps = run["grasps"]
    layers = sorted({g["context"][2] for g in grasps})
    with PandaWorld() as world:
        scene = world.scene
        bars, discs = grasp_markers(grasps, scene.box_side, scene.box_height)
        shown = grasps[len(grasps) // 2]
        joints = world.joints_for(np.concatenate([shown["position"], shown["quaternion"]]))
        views = [("the arm at one predicted grasp; every pose's grasp",
                  world.render(640, 480, joints=joints, object_pose=shown["context"],
                               bars=bars, discs=discs))]
        aside = np.array(world.home_joints)
        aside[0] += 1.6                      # the arm turned out of the top view
        for yaw in layers:
            layer = [g for g in grasps if g["context"][2] == yaw]
            bars, discs = grasp_markers(layer, scene.box_side, scene.box_height)
            views.append((f"from above, box yaw {np.degrees(yaw):.0f}°",
                          world.render(640, 480, joints=aside, object_pose=scene.place,
                                       bars=bars, discs=discs,
                                       camera={"target": (0.50, -0.05, 0.0), "distance": 0.7,
                                               "yaw": 90.0, "pitch": -89.0})))
    columns = 2
    rows = (len(views) + columns - 1) // columns
    figure, axes = plt.subplots(rows, columns, figsize=(11, 4.1 * rows))
    for ax, (title, image) in zip(np.ravel(axes), views, strict=False):
        ax.imshow(image)
        ax.set_title(title, fontsize=9)
    for ax in np.ravel(axes):
        ax.axis("off")
    n_certain = sum(g["certain"] for g in grasps)
    figure.suptitle(f"Predicted grasps of the {len(grasps)} grid poses after teaching (seed "
                    f"{runs[0]['seed']}, max-uncertainty; {n_certain} certain): box outlines "
                    "(grey), the fingers' closing axis (green certain, orange not), its yaw "
                    "band (blue, ±1.96 σ), the position band (pale disc, 1.96 σ); the box "
                    "stands on the place target", fontsize=9, wrap=True)
    figure.tight_layout()
    return save(figure, out / "pick_and_place_grasps.png")


def _curves(summary: dict, config: dict, out: Path) -> Path:
    figure, ax = plt.subplots(figsize=(6, 3.8))
    for name, s in summary["strategies"].items():
        curve = np.asarray(s["certain_curve"], dtype=float)
        items = s["curve_first_items"] + np.arange(len(curve))
        keep = ~np.isnan(curve)
        ax.plot(items[keep], curve[keep], color=COLORS.get(name, "0.4"), label=name)
    ax.set_xlabel("human items (demonstrations)")
    ax.set_ylabel("fraction of grid poses certain")
    ax.set_ylim(0.0, 1.02)
    ax.legend(fontsize=8)
    ax.set_title(f"Pick and place: {summary['n_poses']} object poses, "
                 f"{len(summary['seeds'])} seeds (mean)", fontsize=10)
    figure.tight_layout()
    return save(figure, out / "pick_and_place_certain.png")


def figures(summary: dict, runs: list[dict], config: dict, out: Path) -> list[Path]:
    """Both figures; the paths written."""
    return [_curves(summary, config, out), _render(summary, runs, out)]
