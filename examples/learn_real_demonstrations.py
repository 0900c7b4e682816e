"""Learn a real kinesthetic task through the skill store, and check it on held-out demonstrations.

The data are vendored in ``teachable/data/`` (MIT, S. Auddy et al.; see its ``SOURCE.md``): a
human guided a Franka Panda by hand through a task 8-9 times. Every demonstration of a task ends
at the same point, and the start varies, so the context is the start position.

    python examples/learn_real_demonstrations.py                 # robottasks9/scoop
    python examples/learn_real_demonstrations.py --task h        # the letter h (2-D)

Steps: (1) import the task into a fresh SQLite store (one committed item per demonstration, the
raw 1000-sample trajectory as recorded); (2) reopen the store and rebuild the skill from the log;
(3) leave-one-out: for each demonstration, learn from the others and predict it from its start,
and compare with the simplest alternative, the average of the other demonstrations; (4) write
``loo.csv`` and ``loo.png`` under ``--out`` (the figure needs ``teachable[plots]``).

Hyperparameters are set from the data, not tuned on the held-out errors: the kernel length scale
is the median distance between the start positions, sigma_k^2 the average variance of the ProMP
weights across demonstrations, and sigma_s^2 = 1e-2 sigma_k^2. (The predicted *mean* depends only
on the length scale and the ratio sigma_s^2 / sigma_k^2, so sigma_k^2, computed from all
trajectories, only sets the scale of the uncertainty.)
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from scipy.spatial.distance import pdist

from teachable import Skill
from teachable.gp.kernels import squared_exponential
from teachable.io import load_real_task
from teachable.plotting import plt, save
from teachable.promp import ProMPEncoder
from teachable.store import SkillStore
from teachable.teaching import StoreRecorder, TeachingSession

N_BASIS, N_STEPS, RIDGE = 25, 100, 1e-4


def skill_config(demonstrations) -> dict:
    starts = np.array([demo.context for demo in demonstrations])
    encoder = ProMPEncoder(n_basis=N_BASIS, n_steps=N_STEPS, ridge=RIDGE)
    weights = np.array([encoder.encode(demo.trajectory) for demo in demonstrations])
    signal_variance = float(weights.var(axis=0).mean())
    return Skill(n_basis=N_BASIS, n_steps=N_STEPS, ridge=RIDGE, prior_mean="mean",
                 kernel=squared_exponential(signal_variance, float(np.median(pdist(starts)))),
                 noise=1e-2 * signal_variance).get_config()


def leave_one_out(store: SkillStore, fit: bool = False) -> list[dict]:
    """Learn from all items but one, predict that one from its start; ``fit``: re-fit the
    hyperparameters on the training items of each fold (marginal likelihood)."""
    items = store.items()
    rows = []
    for held_out in items:
        others = [item for item in items if item.id != held_out.id]
        skill = Skill.from_config(store.config)
        for item in others:
            skill.add_demonstration(item.context, item.trajectory, times=item.times)
        if fit:
            skill.fit_hyperparameters(n_restarts=2, random_state=0)
        truth = skill.encoder.to_phase(held_out.trajectory)
        prediction = skill.predict(held_out.context)
        average = np.mean([skill.encoder.to_phase(item.trajectory) for item in others], axis=0)
        rows.append({
            "item": held_out.id,
            "rmse_skill": float(np.sqrt(np.mean((prediction.mean - truth) ** 2))),
            "rmse_average": float(np.sqrt(np.mean((average - truth) ** 2))),
            "predicted_std": float(np.sqrt(prediction.variance.mean())),
            "uncertainty_held_out": prediction.uncertainty,
            "uncertainty_training": float(skill.uncertainty(skill.contexts).mean()),
            "prediction": prediction, "truth": truth, "average": average, "skill": skill,
        })
    return rows


def plot(rows, dim_names, task: str):
    figure, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    worst = max(rows, key=lambda row: row["rmse_skill"])
    best = min(rows, key=lambda row: row["rmse_skill"])
    phase = np.linspace(0, 1, len(worst["truth"]))
    panels = [(axes[0, 0], best, 0), (axes[0, 1], worst, 0), (axes[1, 0], best, 1)]
    for ax, row, d in panels:
        mean, std = row["prediction"].mean[:, d], row["prediction"].std[:, d]
        ax.fill_between(phase, mean - 2 * std, mean + 2 * std, color="C0", alpha=0.25,
                        label="skill, 2 sigma")
        ax.plot(phase, mean, color="C0", label=f"skill (RMSE {row['rmse_skill']:.2f})")
        ax.plot(phase, row["average"][:, d], color="C1", ls="--",
                label=f"average of others (RMSE {row['rmse_average']:.2f})")
        ax.plot(phase, row["truth"][:, d], color="k", lw=1, label="held-out demonstration")
        ax.set_xlabel("phase")
        ax.set_ylabel(dim_names[d])
        ax.set_title(f"item {row['item']} held out ({'best' if row is best else 'worst'})",
                     fontsize=10)
        ax.legend(fontsize=7)
    ax = axes[1, 1]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["rmse_skill"] for r in rows], 0.4, label="skill from start position")
    ax.bar(x + 0.2, [r["rmse_average"] for r in rows], 0.4, label="average of the others")
    ax.plot(x, [r["predicted_std"] for r in rows], "k_", ms=14, mew=2,
            label="predicted std (mean over steps)")
    ax.set_xticks(x, [str(r["item"]) for r in rows])
    ax.set_xlabel("held-out item")
    ax.set_ylabel("RMSE over steps and dims (data units, ~cm)")
    ax.legend(fontsize=7)
    figure.suptitle(f"{task}: leave-one-out, context = start position", fontsize=11)
    figure.tight_layout()
    return figure


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="robottasks9/scoop")
    parser.add_argument("--out", type=Path, default=Path("results/real_demonstrations"))
    args = parser.parse_args(argv)
    demonstrations = load_real_task(args.task, positions_only=True)
    name = args.task.replace("/", "_")
    args.out.mkdir(parents=True, exist_ok=True)
    store_path = args.out / f"{name}.db"
    for suffix in ("", "-wal", "-shm"):  # this example's own store, recreated on every run
        Path(f"{store_path}{suffix}").unlink(missing_ok=True)

    # (1) Import: one committed item per demonstration, context = start position, through a
    # teaching session that records into the store.
    with SkillStore.create(store_path, skill_config(demonstrations)) as store:
        session = TeachingSession(store.skill, unc_max=1.0,   # no requests here: unc_max unused
                                  recorder=StoreRecorder(store))
        ids = [session.demonstrate(demo.context, demo.trajectory).id for demo in demonstrations]
        live = store.skill
        print(f"recorded {len(ids)} demonstrations of {args.task} into {store_path}: "
              f"kernel {live.kernel}, noise {live.noise:.3g}")
        probe = np.array([demo.context for demo in demonstrations]).mean(axis=0)
        live_mean = live.predict(probe).mean

    # (2) Reopen: the log rebuilds the same skill.
    with SkillStore.open(store_path) as store:
        difference = np.abs(store.skill.predict(probe).mean - live_mean).max()
        print(f"reopened: {len(store)} items, max |difference| of the rebuilt prediction "
              f"{difference:.1e}")
        # (3) Leave-one-out.
        rows = leave_one_out(store)

    fields = ["item", "rmse_skill", "rmse_average", "predicted_std", "uncertainty_held_out",
              "uncertainty_training"]
    with (args.out / f"{name}_loo.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fields)
        writer.writeheader()
        writer.writerows([{key: row[key] for key in fields} for row in rows])
    print(f"{'item':>5} {'RMSE skill':>10} {'RMSE avg':>9} {'pred std':>9} "
          f"{'unc held-out':>12} {'unc train':>9}")
    for row in rows:
        print(f"{row['item']:>5} {row['rmse_skill']:>10.3f} {row['rmse_average']:>9.3f} "
              f"{row['predicted_std']:>9.3f} {row['uncertainty_held_out']:>12.3f} "
              f"{row['uncertainty_training']:>9.3f}")
    mean = {key: np.mean([row[key] for row in rows]) for key in fields[1:]}
    print(f"{'mean':>5} {mean['rmse_skill']:>10.3f} {mean['rmse_average']:>9.3f} "
          f"{mean['predicted_std']:>9.3f} {mean['uncertainty_held_out']:>12.3f} "
          f"{mean['uncertainty_training']:>9.3f}")
    print(f"held-out RMSE / predicted std = {mean['rmse_skill'] / mean['predicted_std']:.1f} "
          f"(1 would be calibrated)")
    with SkillStore.open(store_path) as store:
        fitted = leave_one_out(store, fit=True)
    print(f"with hyperparameters fitted per fold by marginal likelihood: RMSE "
          f"{np.mean([r['rmse_skill'] for r in fitted]):.3f}, predicted std "
          f"{np.mean([r['predicted_std'] for r in fitted]):.3f}, length scales "
          f"{sorted(round(float(r['skill'].kernel_.k2.length_scale), 3) for r in fitted)}")
    path = save(plot(rows, demonstrations[0].dim_names, args.task),
                args.out / f"{name}_loo.png")
    print(f"wrote {args.out / f'{name}_loo.csv'} and {path}")


if __name__ == "__main__":
    main()
