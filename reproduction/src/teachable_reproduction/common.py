"""What every experiment shares: configs, seeds, parallel runs, statistics, output files.

An experiment module provides

* ``run_seed(config: dict, seed: int) -> dict`` — one independent run, JSON-able results;
* ``summarize(runs: list[dict], config: dict) -> dict`` — the statistics over seeds;
* ``write_outputs(summary: dict, runs: list[dict], config: dict, out: Path) -> list[Path]`` —
  CSV and PNG files drawn from the results (figures read the summary, never recompute);
* ``report(summary: dict, config: dict) -> str`` — a Markdown section beside the thesis' numbers.

Seeds run in parallel through joblib; results do not depend on the number of jobs, because each
seed derives all its randomness from ``numpy.random.default_rng([seed, stream])``.
"""

from __future__ import annotations

import copy
import json
import re
import time
import warnings
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from joblib import Parallel, delayed
from scipy import stats
from sklearn.gaussian_process.kernels import RBF, ConstantKernel
from tqdm.auto import tqdm

from teachable.hyperparameters import HyperparameterBoundWarning
from teachable.skill import Skill
from teachable.teaching.acceptance import (
    Verdicts,
    acceptance_threshold,
    averaging_threshold,
    false_certainty,
)
from teachable.teaching.observers import SessionObserver

__all__ = ["load_config", "make_skill", "seed_rng", "run_seeds", "mean_ci", "format_interval",
           "pad", "curve_stats", "write_json", "write_csv", "paired_ratio_interval"]


def load_config(name: str, overrides: dict | None = None, quick: bool = False) -> dict:
    """Read ``configs/<name>.yaml``; with ``quick`` apply its ``quick:`` block; then overrides."""
    text = resources.files("teachable_reproduction").joinpath("configs", f"{name}.yaml")
    config = yaml.safe_load(text.read_text())
    quick_block = config.pop("quick", {}) or {}
    if quick:
        config = deep_update(config, quick_block)
    config = deep_update(config, overrides or {})
    config["name"], config["quick"] = name, quick
    return config


def deep_update(base: dict, update: dict) -> dict:
    """A copy of ``base`` with ``update`` merged in, recursively."""
    merged = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_update(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def make_skill(settings: dict) -> Skill:
    """A skill from a config's ``skill:`` block (fixed hyperparameters unless told otherwise;
    ``context_phase``, ``weight_covariance`` and ``normalize`` pass through when given)."""
    bounds = "fixed" if not settings.get("fit_hyperparameters", False) else (1e-3, 1e3)
    kernel = (ConstantKernel(settings.get("signal_variance", 1.0), bounds)
              * RBF(settings.get("length_scale", 1.0), bounds))
    return Skill(n_basis=settings["n_basis"], n_steps=settings["n_steps"],
                 ridge=settings["ridge"], kernel=kernel, noise=settings.get("noise", 1e-6),
                 promp_noise=settings.get("promp_noise", 1e-4),
                 prior_mean=settings.get("prior_mean", "zero"),
                 **{k: settings[k] for k in ("context_phase", "weight_covariance", "normalize")
                    if k in settings})


def kernel_parameters(skill: Skill) -> dict:
    """The fitted kernel of a config's skill (``ConstantKernel * RBF``): signal variance, mean
    length scale, and sigma_s^2."""
    kernel = skill.kernel_
    return {"signal_variance": float(kernel.k1.constant_value),
            "length_scale": float(np.mean(kernel.k2.length_scale)), "noise": float(skill.noise_)}


def seed_rng(seed: int, stream: int) -> np.random.Generator:
    """The generator of one random stream of one seed (independent of job scheduling)."""
    return np.random.default_rng([int(seed), int(stream)])


def run_seeds(run_seed: Callable[[dict, int], dict], config: dict, seeds: Sequence[int],
              jobs: int | None = None, progress: bool = True, label: str = "") -> list[dict]:
    """Run ``run_seed(config, seed)`` for every seed, in parallel, in seed order.

    The seeds go through :class:`joblib.Parallel` on the active joblib backend: the local one
    (processes on this machine) unless the caller selected another, e.g. a Dask cluster inside
    ``with joblib.parallel_config(backend="dask"):`` after connecting a
    ``dask.distributed.Client``, or ``"ray"`` (see docs/experiments.md and
    ``teachable experiment NAME --scheduler ADDRESS``). Results do not depend on the backend
    or on ``jobs``: every seed draws its randomness from :func:`seed_rng`.

    Parameters
    ----------
    run_seed : callable
        ``run_seed(config, seed) -> dict``, importable by the workers (a module-level function).
    config : dict
        The experiment's config, passed to every seed unchanged.
    seeds : sequence of int
        The seeds to run, shape (n_seeds,).
    jobs : int, optional
        Seeds run at once (joblib's ``n_jobs``; default ``-1``: every local core, or every
        worker thread of the selected cluster). ``1`` on the local backend runs them one after
        another in this process.
    progress : bool
        Show a progress bar over the seeds.
    label : str
        The progress bar's label (default: the config's name).

    Returns
    -------
    list of dict
        ``run_seed``'s results, one per seed, in the order of ``seeds``.
    """
    jobs = -1 if jobs is None else jobs
    tasks = (delayed(run_seed)(config, seed) for seed in seeds)
    iterator = Parallel(n_jobs=jobs, return_as="generator")(tasks)
    results = []
    for result in tqdm(iterator, total=len(seeds), desc=label or config["name"], unit="seed",
                       disable=not progress, leave=False):
        results.append(result)
    return results


def mean_ci(values, confidence: float = 0.95) -> dict[str, float]:
    """Mean and the t-distribution confidence interval of the mean, over the finite values
    (a metric undefined for some seeds, e.g. an RMSE over an empty set, is left out; ``n``
    counts the values used)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    n = len(values)
    mean = float(np.mean(values)) if n else float("nan")
    if n < 2:
        return {"mean": mean, "low": mean, "high": mean, "n": n}
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * stats.sem(values))
    if not np.isfinite(half):          # all values equal: no spread
        half = 0.0
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": n}


def clipped_mean_ci(values, low: float = -np.inf, high: float = np.inf) -> dict[str, float]:
    """:func:`mean_ci` with its interval clipped to the quantity's range ``[low, high]`` (a
    t-interval over few seeds can reach past what a rate or an error can be)."""
    entry = mean_ci(values)
    entry.update(low=float(np.clip(entry["low"], low, high)),
                 high=float(np.clip(entry["high"], low, high)))
    return entry


#: Resamples and seed of the paired bootstrap of the headline's ratio to the baseline.
BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED = 10_000, 0


def paired_ratio_interval(mine, baseline, *, level: float = 0.95,
                          n_resamples: int = BOOTSTRAP_RESAMPLES,
                          seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """Percentile interval of ``mean(mine) / mean(baseline)`` over the folds, resampled in
    pairs (the same held-out demonstrations for both), seeded.

    Parameters
    ----------
    mine, baseline : array-like, shape (n_folds,)
        Per-fold errors of two methods on the same folds.

    Returns
    -------
    (low, high) : tuple of float
    """
    mine, baseline = np.asarray(mine, dtype=float), np.asarray(baseline, dtype=float)
    if mine.shape != baseline.shape or mine.ndim != 1 or not mine.size:
        raise ValueError(f"Expected two per-fold arrays of one shape (n_folds,), got "
                         f"{mine.shape} and {baseline.shape}")
    draws = np.random.default_rng(seed).integers(0, mine.size, (n_resamples, mine.size))
    ratios = mine[draws].mean(axis=1) / baseline[draws].mean(axis=1)
    tail = 50.0 * (1.0 - level)
    low, high = np.percentile(ratios, [tail, 100.0 - tail])
    return float(low), float(high)


def format_interval(entry: dict | None, digits: int = 3, low: float = -np.inf,
                    high: float = np.inf, scale: float = 1.0, style: str = "f") -> str:
    """``mean [low, high]`` of a :func:`mean_ci` dictionary (times ``scale``, ``digits`` in
    format ``style``, "f" or "e"), the interval clipped to the quantity's range ``[low, high]``
    (in the scaled units); "–" when there is no mean."""
    if entry is None or entry.get("mean") is None or not np.isfinite(entry["mean"]):
        return "–"
    mean = scale * entry["mean"]
    bottom, top = (float(np.clip(scale * entry[k], low, high)) for k in ("low", "high"))
    return f"{mean:.{digits}{style}} [{bottom:.{digits}{style}}, {top:.{digits}{style}}]"


def pad(series: Sequence[float], length: int) -> list[float]:
    """Extend a per-iteration series to ``length`` with its last value (a run that stopped keeps
    its final model)."""
    series = list(series)
    return series + [series[-1]] * (length - len(series))


def curve_stats(curves: Sequence[Sequence[float]], length: int | None = None) -> dict[str, list]:
    """Per-iteration mean and 95 % CI over seeds of padded curves."""
    length = length or max(len(c) for c in curves)
    matrix = np.array([pad(c, length) for c in curves], dtype=float)
    per_step = [mean_ci(matrix[:, i]) for i in range(length)]
    return {"iteration": list(range(1, length + 1)),
            "mean": [s["mean"] for s in per_step],
            "low": [s["low"] for s in per_step],
            "high": [s["high"] for s in per_step]}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(data: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(data), indent=2))
    return path


def write_csv(rows: list[dict], path: Path, fieldnames: list[str] | None = None) -> Path:
    """Write dict rows (same keys) as CSV; ``fieldnames`` (default: the first row's keys) names
    the columns of a table that may have no rows."""
    import csv

    if fieldnames is None and not rows:
        raise ValueError(f"Expected rows or fieldnames for {path}, got neither")
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if fieldnames is None
                                else fieldnames)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _jsonable(v) for k, v in row.items()})
    return path


class Timer:
    """Wall-clock seconds of a block: ``with Timer() as t: ...; t.seconds``."""

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start


def variant_threshold(spec: dict, skill: Skill, test) -> float | None:
    """The gate's threshold of a variant: ``gate: acceptance`` calibrates it to the
    world's acceptance ``test`` on ``skill`` as it is
    (:func:`~teachable.teaching.acceptance_threshold`, 95 %), a number is taken as it is, no
    ``gate`` keeps the config's (None). ``averaged: k`` (with ``gate: acceptance``) also asks
    for k demonstrations' worth of averaging
    (:func:`~teachable.teaching.averaging_threshold`): the smaller threshold of the two."""
    gate, averaged = spec.get("gate"), spec.get("averaged")
    if averaged is not None and gate != "acceptance":
        raise ValueError(f"Expected a variant with 'averaged' to have gate: acceptance, got "
                         f"gate {gate!r}")
    if gate is None:
        return None
    if gate == "acceptance":
        threshold = acceptance_threshold(skill, test)
        if averaged is not None:
            threshold = min(threshold, averaging_threshold(skill, averaged))
        return threshold
    if isinstance(gate, (int, float)) and not isinstance(gate, bool) and gate > 0:
        return float(gate)
    raise ValueError(f"Expected a variant's gate to be 'acceptance' or a positive number, got "
                     f"{gate!r}")


class Refit(SessionObserver):
    """Re-fit the skill's hyperparameters by marginal likelihood after every item (the kernel,
    and with ``fit_noise`` sigma_s^2; sigma_ProMP^2 stays), as a user who fits as data come in
    would. Every fit that ends with a hyperparameter at a bound is counted (:attr:`at_bound`,
    from the warnings), not hidden; the gate trusts no band of a fit that collapsed
    (:attr:`Skill.untrusted_fit_`). The calibrated gate needs no update: it depends on ``B``
    and sigma_ProMP^2 only (:func:`~teachable.teaching.acceptance_threshold`), which this fit
    leaves as they are."""

    def __init__(self, fit_noise: bool = True) -> None:
        self.fit_noise = bool(fit_noise)
        self.fits = 0
        self.at_bound: dict[str, int] = {}

    @classmethod
    def from_spec(cls, spec) -> Refit | None:
        """A variant's ``refit:``: ``true`` (kernel and sigma_s^2), ``kernel`` (the kernel
        only: sigma_s^2 stays the config's, the demonstrations' stated imperfection), or
        ``false``/absent (None: fixed hyperparameters)."""
        if spec is None or spec is False:
            return None
        if spec is True or spec == "kernel":
            return cls(fit_noise=spec is True)
        raise ValueError(f"Expected a variant's refit to be true, false or 'kernel', got "
                         f"{spec!r}")

    def fit(self, skill: Skill) -> None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", HyperparameterBoundWarning)
            skill.fit_hyperparameters(fit_noise=self.fit_noise, fit_promp_noise=False)
        self.fits += 1
        for w in caught:
            if issubclass(w.category, HyperparameterBoundWarning):
                found = re.search(r"the fitted (\S+) = .* at its (lower|upper) bound",
                                  str(w.message))
                key = f"{found[1]} ({found[2]})" if found else str(w.message)
                self.at_bound[key] = self.at_bound.get(key, 0) + 1

    def on_item(self, session, item) -> None:
        self.fit(session.skill)

    def digest(self, skill: Skill) -> dict:
        """The fits' count, bound hits and the final kernel (for ``summary.json``)."""
        return {"fits": self.fits, "at_bound": dict(self.at_bound), **kernel_parameters(skill)}


def refit_stats(digests: list[dict]) -> dict:
    """The final fitted hyperparameters over seeds (:meth:`Refit.digest`), and how often a fit
    ended at a bound (per hyperparameter and side, summed over seeds)."""
    at_bound: dict[str, int] = {}
    for d in digests:
        for key, count in d["at_bound"].items():
            at_bound[key] = at_bound.get(key, 0) + count
    return {"fits": int(sum(d["fits"] for d in digests)), "at_bound": at_bound,
            **{key: mean_ci([d[key] for d in digests])
               for key in ("signal_variance", "length_scale", "noise")}}


def judged(verdicts: Verdicts) -> dict:
    """Every judged path counted (:func:`~teachable.teaching.false_certainty` over all of
    them: rate and failures per criterion) and their pooled ``path_rmse``."""
    out = false_certainty(verdicts, np.ones(len(verdicts.path_rmse), bool))
    out["path_rmse"] = float(np.sqrt(np.mean(verdicts.path_rmse ** 2)))
    return out


def floor_stats(floors: list[dict]) -> dict:
    """The teacher's own demonstrations judged by the acceptance test, over seeds (each a
    ``false_certainty`` dict with ``path_rmse``): the failure rate (mean, 95 % CI), the pooled
    counts per criterion and the pooled path RMSE."""
    pooled = {k: int(sum(f[k] for f in floors))
              for k in ("tested", "failed", "end", "path", "length", "unsafe")}
    return {"rate": mean_ci([f["rate"] for f in floors]), "pooled": pooled,
            "path_rmse": float(np.sqrt(np.mean([f["path_rmse"] ** 2 for f in floors])))}
