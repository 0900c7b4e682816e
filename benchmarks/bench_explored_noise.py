"""One self-exploration iteration with a per-item noise (issue 13) costs what one with a human's
noise costs: O(m^2) for the factor's append, O(K m) for the candidate set's update.

An iteration = add the explored sample to a skill holding m items (``Skill.add_demonstration``
with ``noise_scale`` r, reading the factor row from the candidate set when the sample's context
is a candidate) and read the K candidates' uncertainty from the :class:`CandidateSet`; the item
is then removed again (untimed). Timed for r = 1 (the thesis) and r = 10 (an explored item),
median of repeats, at several m; the answers are checked against a fresh skill built from the
same items (variances equal to 1e-9 relative).

Run:  python benchmarks/bench_explored_noise.py --out benchmarks/measurements/explored_noise
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF, ConstantKernel
from threadpoolctl import threadpool_limits

from teachable import Skill


def make_skill() -> Skill:
    return Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                 noise=2.5e-3, promp_noise=1e-4, prior_mean="zero")


def path(goal: np.ndarray) -> np.ndarray:
    u = np.linspace(0, 1, 50)[:, None]
    return np.array([5.0, 0.0]) + u * (goal - [5.0, 0.0]) + 0.3 * np.sin(np.pi * u)


def measure(m: int, K: int, scale: float, repeats: int, rng) -> dict:
    skill = make_skill()
    contexts = rng.uniform([1, 4], [9, 9], size=(m, 2))
    for c in contexts:
        skill.add_demonstration(c, path(c), noise_scale=float(rng.choice([1.0, scale])))
    candidates = rng.uniform([1, 4], [9, 9], size=(K, 2))
    cset = skill.candidate_set(candidates)
    cset.uncertainty()
    times = []
    for r in range(repeats):
        j = r % K
        t0 = time.perf_counter()
        skill.add_demonstration(candidates[j], path(candidates[j]), candidates=cset,
                                noise_scale=scale)
        unc = cset.uncertainty()
        times.append(time.perf_counter() - t0)
        if r == 0:      # the answer against a skill built from scratch with the same items
            fresh = make_skill()
            for d in skill.demonstrations:
                fresh.add_demonstration(d.context, d.trajectory, noise_scale=d.noise_scale)
            error = float(np.max(np.abs(fresh.uncertainty(candidates) - unc)
                                 / np.abs(unc)))
        skill.remove_demonstration(len(skill.demonstrations) - 1)
        cset.uncertainty()
    return {"m": m, "K": K, "noise_scale": scale, "median_s": float(np.median(times)),
            "repeats": repeats, "max_relative_error": error}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/measurements/"
                                                         "explored_noise"))
    parser.add_argument("--m", type=int, nargs="+", default=[100, 400, 1600])
    parser.add_argument("--K", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    with threadpool_limits(1):
        for m in args.m:
            for scale in (1.0, 10.0):
                rows.append(measure(m, args.K, scale, args.repeats, rng))
                print(rows[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.platform(), "python": platform.python_version(),
            "threads": 1, "note": "shared 2-core machine; medians"}
    (args.out / "results.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    lines = ["| m | K | noise_scale | median iteration [ms] | max relative error of unc |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['m']} | {r['K']} | {r['noise_scale']:g} | {1000 * r['median_s']:.2f} | "
              f"{r['max_relative_error']:.1e} |" for r in rows]
    (args.out / "results.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
