"""``teachable demo``: teach a 2-D skill from a few drawn paths and draw what it learned (the
figures need ``teachable[plots]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The uncertainty trigger the demo's session asks by.
UNC_MAX = 0.2


def demo_path(goal: np.ndarray, n_samples: int = 80) -> np.ndarray:
    """A smooth bowed path from the origin to ``goal`` with minimum-jerk timing."""
    s = np.linspace(0.0, 1.0, n_samples)
    progress = 10 * s**3 - 15 * s**4 + 6 * s**5
    normal = np.array([-goal[1], goal[0]]) / max(np.linalg.norm(goal), 1e-9)
    bow = 0.25 * np.linalg.norm(goal) * np.sin(np.pi * progress)
    return progress[:, None] * goal[None, :] + bow[:, None] * normal[None, :]


def run_demo(out: Path) -> list[Path]:
    """Teach from three demonstrations through a teaching session, write the two figures (the
    goal the session would ask a demonstration for next is marked), return their paths.

    Raises
    ------
    ImportError
        matplotlib is not installed (``pip install 'teachable[plots]'``).
    """
    from .gp.numpy_kernels import RBF, ConstantKernel
    from .plotting import plot_basis, plot_prediction_band, plt, save
    from .skill import Skill
    from .teaching import TeachingSession

    # The context is the goal (context_phase=1.0): every prediction ends at its goal, however
    # uncertain, with its band pinched there; the uncertainty still says how well it is known.
    skill = Skill(n_basis=20, n_steps=50, ridge=1e-4, context_phase=1.0,
                  kernel=ConstantKernel(1.0, "fixed") * RBF(1.5, "fixed"))
    goals = np.array([[4.0, 1.0], [3.0, 3.0], [1.0, 4.0]])
    probes = np.array([[3.5, 2.0], [2.0, 5.5], [6.0, -1.0]])
    session = TeachingSession(skill, probes, unc_max=UNC_MAX)
    for goal in goals:
        session.demonstrate(goal, demo_path(goal))
    asked = session.next_request()
    first = skill.demonstrations[0]
    paths = [save(plot_basis(skill.encoder.basis, first.weights[:, 0], first.trajectory[:, 0]),
                  out / "basis.png")]
    figure, ax = plt.subplots(figsize=(6, 6))
    for goal in goals:
        path = demo_path(goal)
        ax.plot(path[:, 0], path[:, 1], color="0.6", lw=3)
    for k, (goal, color) in enumerate(zip(probes, ["C0", "C1", "C3"], strict=True)):
        prediction = skill.predict(goal)
        note = ", asked for next" if k == asked else ""
        plot_prediction_band(ax, prediction.mean, prediction.std, color=color,
                             label=f"goal {goal.tolist()}: unc = {prediction.uncertainty:.3f}"
                             f"{note}")
        ax.plot(*goal, "x", color=color, ms=10)
    ax.plot(0, 0, "ko", label="start")
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"Predicted paths to each goal (x), 2-sigma bands (grey: the three "
                 f"demonstrations; unc_max = {UNC_MAX:g})", fontsize=10)
    paths.append(save(figure, out / "prediction.png"))
    return paths


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="teach a 2-D skill from 3 demonstrations and write figures",
        description="Teach a 2-D reaching skill from 3 synthetic demonstrations and write two "
                    "figures to --out: the basis functions (basis.png) and the predicted paths "
                    "with their 2-sigma bands for new goals (prediction.png).")
    parser.add_argument("--out", type=Path, default=Path("results/demo"),
                        help="output folder (default: results/demo)")
    parser.set_defaults(func=lambda args: [print(f"wrote {p}") for p in run_demo(args.out)]
                        and 0)
