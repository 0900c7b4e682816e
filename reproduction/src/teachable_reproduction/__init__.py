"""The reproduction of the thesis: experiments that regenerate its figures and tables, over many
seeds, with their configs, reports and acceptance tests. A package of its own beside the library
(``pip install -e reproduction``); once installed, it adds ``teachable experiment NAME`` and
``teachable reproduce`` to the ``teachable`` command line (:mod:`.cli`).

Each experiment is registered in :data:`EXPERIMENTS` by name; see :mod:`.common` for the module
contract. ``run_experiment`` writes ``summary.json``, CSV files, PNG figures and ``report.md``.
"""

from __future__ import annotations

import importlib
import platform
from dataclasses import dataclass
from pathlib import Path

__all__ = ["EXPERIMENTS", "Experiment", "run_experiment", "experiment_names"]


@dataclass(frozen=True)
class Experiment:
    """Where an experiment's pieces live: ``module`` provides ``summarize`` and
    ``write_outputs``; ``run`` and ``report`` name its per-seed and report functions."""

    name: str
    module: str
    run: str
    report: str
    thesis: str
    requires: str | None = None     # an optional extra, e.g. "sim"

    def load(self):
        return importlib.import_module(self.module)


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("sine", "teachable_reproduction.sine", "run_seed", "report",
               "§3.2.2, Fig. 3.1-3.3"),
    Experiment("active-request", "teachable_reproduction.drawing", "run_active_request",
               "report_active_request", "§4.1.1, Tab. 4.1/4.2, Fig. 4.1/4.2"),
    Experiment("self-exploration", "teachable_reproduction.drawing", "run_self_exploration",
               "report_self_exploration", "§4.1.2, Tab. 4.3/4.4, Fig. 4.3"),
    Experiment("grid-exploration", "teachable_reproduction.drawing", "run_grid_exploration",
               "report_grid_exploration", "§4.1.3, Tab. 4.5, Fig. 4.4"),
    Experiment("arm-refinement", "teachable_reproduction.arm_refinement", "run_refinement",
               "report_refinement", "§4.2.1, Tab. 4.6, Fig. 4.6-4.10", requires="sim"),
    Experiment("arm-exploration", "teachable_reproduction.arm", "run_exploration_seed",
               "report_exploration", "§4.2.2, Tab. 4.7, Fig. 4.11-4.13", requires="sim"),
    Experiment("arm-joint-space", "teachable_reproduction.arm_joint_space", "run_joint_space",
               "report_joint_space", "§5, Learning in Joint Space (beyond the thesis)",
               requires="sim"),
    Experiment("real-holdout", "teachable_reproduction.real_holdout", "run_task", "report",
               "beyond the thesis: calibration on real demonstrations"),
    Experiment("few-demonstrations", "teachable_reproduction.few_demonstrations", "run_seed",
               "report", "beyond the thesis: what few demonstrations can promise"),
    Experiment("pick-and-place", "teachable_reproduction.pick_and_place", "run_seed", "report",
               "beyond the thesis: a simulated Panda picks and places, full-pose skills",
               requires="sim"),
]}


def experiment_names() -> list[str]:
    return list(EXPERIMENTS)


def run_experiment(name: str, seeds: int | None = None, out: Path | str = "results",
                   quick: bool = False, jobs: int | None = None, progress: bool = True,
                   overrides: dict | None = None) -> dict:
    """Run one experiment over its seeds and write its outputs under ``out / name``.

    Parameters
    ----------
    name : str
        One of :data:`EXPERIMENTS`.
    seeds : int, optional
        Number of seeds (0, 1, ..., seeds - 1); default from the config (50 for sine and the
        drawing skill's experiments, 6-28 for the others).
    quick : bool
        The config's quick form (few seeds, short runs) that the tests run.
    jobs : int, optional
        Parallel workers (joblib); default all cores. Results do not depend on it.

    Returns
    -------
    dict
        ``{"summary": ..., "files": [...], "seconds": ..., "report": markdown}``.
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"Expected experiment in {experiment_names()}, got {name!r}")
    from .common import Timer, load_config, run_seeds, write_json  # yaml, joblib: when run

    experiment = EXPERIMENTS[name]
    module = experiment.load()
    config = load_config(name, overrides, quick=quick)
    if seeds is not None:
        if seeds < 1:
            raise ValueError(f"Expected seeds >= 1, got {seeds}")
        config["seeds"] = seeds
    folder = Path(out) / name
    folder.mkdir(parents=True, exist_ok=True)
    with Timer() as timer:
        runs = run_seeds(getattr(module, experiment.run), config, range(config["seeds"]),
                         jobs=jobs, progress=progress, label=name)
        summary = module.summarize(runs, config)
    summary["config"] = config
    summary["seconds"] = timer.seconds
    summary["machine"] = {"python": platform.python_version(), "platform": platform.platform()}
    files = [write_json(summary, folder / "summary.json")]
    files += module.write_outputs(summary, runs, config, folder)
    report = getattr(module, experiment.report)(summary, config)
    (folder / "report.md").write_text(report)
    files.append(folder / "report.md")
    return {"summary": summary, "files": files, "seconds": timer.seconds, "report": report}
