"""One active-request iteration at lifelong scale: teachable vs scikit-learn vs the naive formula.

An iteration = add the demonstration the teacher just gave, score K candidate contexts by their
uncertainty (thesis §3.1.1), pick the most uncertain one. Three ways, on identical data:

1. ``teachable``: ``Skill.add_demonstration`` (one new row of the Cholesky factor, O(m^2)) and a
   :class:`teachable.gp.candidates.CandidateSet` (one new row of ``V = L^-1 K(C, X*)``, O(K m)),
   then ``unc = mean_t sqrt(D (sigma_ProMP^2 + s^2 |phi_t|^2))`` (O(K T)).
2. ``sklearn``: what a user would write instead: ``GaussianProcessRegressor(optimizer=None)``
   refitted on all (context, weights) pairs, ``predict(X*, return_std=True)``, the same formula.
3. ``naive``: the thesis' formulas done literally: a fresh Cholesky of ``K(C, C) + sigma_s^2 I``,
   per candidate ``Sigma_w = s^2 I`` and the full ``Sigma_tau = sigma_ProMP^2 I + Phi Sigma_w
   Phi^T`` (TD x TD, Phi block-diagonal), ``unc`` from its diagonal (candidates in blocks).

Each grid cell (m initial demonstrations, K candidates) times every method at the same m: after
each timed iteration the added demonstration is taken away again, untimed (for teachable that is
``Skill.remove_demonstration`` of the last one, O(K) for the candidate set). The first iteration
of every method runs under ``tracemalloc`` (peak memory, not timed). The timed ones follow in
three rounds of one block per method (the order rotating), so that all three meet the same
machine: this one is shared, and its speed drifts by tens of percent over minutes. Blocks of
methods with iterations under a second start with 0.2 s of untimed warm-up. A method stops at a
time budget or an iteration cap (at least one timed iteration). The answers are compared in
the same run: variances s^2, uncertainties, the picked candidate and (scikit-learn) the
posterior means.

Run:  python benchmarks/bench_iteration.py --out benchmarks/measurements
Redraw the table and plot from the JSON:  python benchmarks/bench_iteration.py --report-only
"""

from __future__ import annotations

import argparse
import copy
import gc
import json
import os
import platform
import sys
import time
import tracemalloc
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import scipy
import sklearn
from scipy.linalg import solve_triangular
from sklearn.gaussian_process import GaussianProcessRegressor
from threadpoolctl import threadpool_limits

from teachable import Skill
from teachable.gp.kernels import squared_exponential

METHODS = ("teachable", "sklearn", "naive")
LABELS = {"teachable": "teachable (incremental)",
          "sklearn": "scikit-learn refit + predict",
          "naive": "naive full Σ_τ per candidate"}
TOLERANCE = 1e-8
#: Blocks of methods whose iterations take less than this start with untimed warm-up
#: iterations for WARM_UP_S seconds (see :func:`time_in_rounds`).
WARM_UP_BELOW_S = 1.0
WARM_UP_S = 0.2


# ---------------------------------------------------------------------------- the problem
def teacher(context: np.ndarray, n_samples: int = 60) -> np.ndarray:
    """A smooth 3-D demonstration from the origin to ``context`` (nonlinear in the context)."""
    s = np.linspace(0.0, 1.0, n_samples)[:, None]
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    bow = 0.2 * np.sin(np.pi * s) * np.cos(np.arange(3) + context.sum())[None, :]
    return shape * context[None, :] + bow


def make_skill(config: dict) -> Skill:
    return Skill(n_basis=config["n_basis"], n_steps=config["n_steps"], ridge=config["ridge"],
                 kernel=squared_exponential(config["signal_variance"], config["length_scale"]),
                 noise=config["noise"], promp_noise=config["promp_noise"],
                 n_dims=config["n_dims"], weight_covariance=config["weight_covariance"],
                 prior_mean="zero")


def learned_weight_covariance(W: np.ndarray, alpha: np.ndarray, kappa: float) -> np.ndarray:
    """The learned B of ``weight_covariance="learned"`` (zero prior mean), as a user would write
    it from a fitted GP: ``(kappa diag(b0) + W^T A^-1 W) / (kappa + m)`` times the Student-t
    factor (m - 1) / (m - 3), with ``b0`` each weight's mean square (floored at 1e-6 of their
    mean) and ``alpha = A^-1 W``."""
    m = len(W)
    base = np.mean(W ** 2, axis=0)
    base = np.maximum(base, 1e-6 * base.mean())
    B = W.T @ alpha
    B[np.diag_indices_from(B)] += kappa * base
    return B / (kappa + m) * ((m - 1) / (m - 3) if m >= 4 else 3.0)


def step_levels(B: np.ndarray, basis: np.ndarray, n_dims: int) -> np.ndarray:
    """``sum_d phi_t^T B_dd phi_t`` per step, shape (n_steps,)."""
    n = basis.shape[1]
    blocks = B.reshape(n, n_dims, n, n_dims)
    return sum(np.einsum("tn,nm,tm->t", basis, blocks[:, d, :, d], basis) for d in range(n_dims))


def uncertainty_from_variance(s2, basis_sq_norms, promp_noise, n_dims, chunk=8192):
    """Thesis §3.1.1 from s^2 (written out as a scikit-learn user would), in blocks."""
    out = np.empty(len(s2))
    for start in range(0, len(s2), chunk):
        block = s2[start:start + chunk]
        out[start:start + chunk] = np.sqrt(
            n_dims * (promp_noise + block[:, None] * basis_sq_norms[None, :])).mean(axis=1)
    return out


# ---------------------------------------------------------------------------- the three methods
class Teachable:
    name = "teachable"

    def __init__(self, base: Skill, X_star: np.ndarray, noise_scale: float = 1.0):
        self.noise_scale = noise_scale
        start = time.perf_counter()
        self.skill = copy.deepcopy(base)
        self.candidates = self.skill.candidate_set(X_star)
        self.first_pick = int(np.argmax(self.candidates.uncertainty()))
        self.setup_s = time.perf_counter() - start

    def iteration(self, context, trajectory):
        self.skill.add_demonstration(context, trajectory, candidates=self.candidates,
                                     noise_scale=self.noise_scale)               # O(m)
        unc = self.candidates.uncertainty()                      # O(K m) sync + O(K T)
        return int(np.argmax(unc)), unc

    def answers(self):
        return {"variance": self.candidates.variance(), "mean": self.candidates.mean()}

    def undo(self):
        self.skill.remove_demonstration(len(self.skill) - 1)
        self.candidates.sync()


class SklearnRefit:
    name = "sklearn"

    def __init__(self, base: Skill, X_star: np.ndarray, max_block_bytes: int,
                 noise_scale: float = 1.0):
        self.noise_scale = noise_scale
        self.learned = base.weight_covariance == "learned"
        self.kappa = base.pseudo_count_
        self.kernel, self.noise = base.kernel.to_sklearn(), base.noise   # sklearn's classes
        self.encoder, self.promp_noise, self.n_dims = base.encoder, base.promp_noise, base.n_dims
        self.basis_sq = base.encoder.basis_sq_norms
        self.C, self.W = base.gp.X_.copy(), base.gp.Y_.copy()
        self.X_star = X_star
        m1 = len(self.C) + 1
        # Predict in blocks of 10^4 candidates only where one K x m array would pass the limit.
        self.block = (10_000 if len(X_star) * m1 * 8 > max_block_bytes else len(X_star))
        self.setup_s = 0.0
        self._last = None

    def iteration(self, context, trajectory):
        weights = self.encoder.encode(self.encoder.to_phase(trajectory)).ravel()
        C = np.vstack([self.C, context])
        W = np.vstack([self.W, weights])
        alpha = self.noise * np.append(np.ones(len(C) - 1), self.noise_scale)  # per item
        gpr = GaussianProcessRegressor(kernel=self.kernel, alpha=alpha, optimizer=None).fit(C, W)
        means, variances = [], []
        for start in range(0, len(self.X_star), self.block):
            mean, std = gpr.predict(self.X_star[start:start + self.block], return_std=True)
            means.append(mean)
            variances.append(std[:, 0] ** 2)
        s2 = np.concatenate(variances)
        if self.learned:    # unc = mean_t sqrt(D sigma^2 + s^2 sum_d phi_t^T B_dd phi_t)
            levels = step_levels(learned_weight_covariance(W, gpr.alpha_, self.kappa),
                                 self.encoder.basis, self.n_dims)
            unc = np.empty(len(s2))
            for start in range(0, len(s2), 8192):
                block = s2[start:start + 8192]
                unc[start:start + 8192] = np.sqrt(self.n_dims * self.promp_noise
                                                  + block[:, None] * levels[None, :]).mean(1)
        else:
            unc = uncertainty_from_variance(s2, self.basis_sq, self.promp_noise, self.n_dims)
        self._last = {"variance": s2, "mean": np.concatenate(means)}
        return int(np.argmax(unc)), unc

    def answers(self):
        return self._last

    def undo(self):
        self._last = None   # the data arrays were never changed


class NaiveFormula:
    name = "naive"

    def __init__(self, base: Skill, X_star: np.ndarray, block: int = 128,
                 noise_scale: float = 1.0):
        self.noise_scale = noise_scale
        self.learned = base.weight_covariance == "learned"
        self.kappa, self.W = base.pseudo_count_, base.gp.Y_.copy()
        self.kernel, self.noise = base.kernel, base.noise
        self.encoder, self.promp_noise, self.n_dims = base.encoder, base.promp_noise, base.n_dims
        self.C = base.gp.X_.copy()
        self.X_star, self.block = X_star, block
        # Phi of the flattened trajectory (t, d) -> weights (n, d): block-diagonal, TD x ND.
        self.Phi = np.kron(base.encoder.basis, np.eye(base.n_dims))
        self.setup_s = 0.0
        self._last = None

    def iteration(self, context, trajectory):
        # Only the uncertainty is scored: no weights, no means are needed for Sigma_tau.
        C = np.vstack([self.C, context])
        m = len(C)
        noise = self.noise * np.append(np.ones(m - 1), self.noise_scale)   # per item
        L = np.linalg.cholesky(self.kernel(C) + np.diag(noise))           # fresh, O(m^3)
        n_steps, P = self.encoder.n_steps, self.Phi.shape[1]
        eye_P = np.eye(P)
        if self.learned:    # Sigma_w = s^2 B, B from all m weights
            W = np.vstack([self.W, self.encoder.encode(trajectory).ravel()])
            alpha = np.linalg.solve(L.T, np.linalg.solve(L, W))
            eye_P = learned_weight_covariance(W, alpha, self.kappa)
        floor = self.promp_noise * np.eye(self.Phi.shape[0])
        s2_all, unc_all = np.empty(len(self.X_star)), np.empty(len(self.X_star))
        for start in range(0, len(self.X_star), self.block):
            X = self.X_star[start:start + self.block]
            V = solve_triangular(L, self.kernel(C, X), lower=True, check_finite=False)
            # thesis §3.1: Sigma_f(c*) = k(c*, c*) - K(c*, C) (K(C, C) + sigma_s^2 I)^-1 K(C, c*)
            s2 = np.maximum(self.kernel.diag(X) - np.einsum("mb,mb->b", V, V), 0.0)
            sigma_w = s2[:, None, None] * eye_P                         # (b, P, P)
            sigma_tau = floor + self.Phi @ sigma_w @ self.Phi.T         # (b, TD, TD)
            per_step = np.diagonal(sigma_tau, axis1=1, axis2=2).reshape(
                len(X), n_steps, self.n_dims).sum(axis=2)                # sum_d sigma^2_{d,t}
            s2_all[start:start + len(X)] = s2
            unc_all[start:start + len(X)] = np.sqrt(per_step).mean(axis=1)   # thesis §3.1.1
        self._last = {"variance": s2_all}
        return int(np.argmax(unc_all)), unc_all

    def answers(self):
        return self._last

    def undo(self):
        self._last = None


# ---------------------------------------------------------------------------- measuring
def traced_iteration(method, context, trajectory):
    """One iteration under tracemalloc: (seconds, peak bytes incl. the method's state, answers).

    The method's state was built while tracing, so the peak counts it too."""
    tracemalloc.reset_peak()
    start = time.perf_counter()
    pick, unc = method.iteration(context, trajectory)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    answers = dict(method.answers())
    answers.update(pick=pick, uncertainty=unc)
    return seconds, peak, answers


def trace_first(method_factory, demonstration):
    """Build one method and run its first iteration under tracemalloc (untimed by the medians).

    Returns the method (its demonstration taken away again), the partial result (peak memory,
    the state it holds, its setup time) and its answers."""
    gc.collect()
    tracemalloc.start()
    try:
        method = method_factory()
        state_bytes = tracemalloc.get_traced_memory()[0]
        context, trajectory = demonstration(method)
        traced_s, peak, answers = traced_iteration(method, context, trajectory)
    finally:
        tracemalloc.stop()
    method.undo()
    result = {"traced_iteration_s": traced_s, "peak_bytes": int(peak),
              "state_bytes": int(state_bytes), "setup_s": method.setup_s,
              "times_s": [], "picks": [answers["pick"]]}
    if isinstance(method, SklearnRefit):
        result["predict_block"] = method.block
    return method, result, answers


def time_in_rounds(methods: dict, results: dict, context, trajectory, budget_s: float,
                   caps: dict, n_rounds: int = 3) -> None:
    """Time the methods' iterations in ``n_rounds`` rounds of one block per method.

    The machine is shared and its speed drifts by tens of percent over minutes; timing each
    method once, one after the other, would let that drift into the ratios. Each round runs a
    block of every method (the order rotating), so that each method's iterations spread over
    the same minutes; within a block a method runs back to back, in its own steady state, as a
    user's loop would (interleaving single iterations made every method slower: each evicts the
    others' data from the caches). A block of a method whose iterations take under
    ``WARM_UP_BELOW_S`` starts with untimed warm-up iterations for ``WARM_UP_S``: on this
    machine a millisecond loop needs some 50 ms of work after any pause before it runs at full
    speed (measured: 8.8 ms falling to 4.3 ms over twelve iterations after a 2 s sleep), which
    a half-second iteration absorbs within itself. A method's share per round is a third of
    its cap and of ``budget_s``; it always gets at least one timed iteration.
    """
    for r in range(n_rounds):
        order = METHODS[r % len(METHODS):] + METHODS[: r % len(METHODS)]
        for name in order:
            method, times, picks = methods[name], results[name]["times_s"], results[name]["picks"]
            quota = -(-caps[name] * (r + 1) // n_rounds)
            budget = budget_s * (r + 1) / n_rounds
            if times and (len(times) >= quota or sum(times) >= budget):
                continue
            if results[name]["traced_iteration_s"] < WARM_UP_BELOW_S:
                warm_up_until = time.perf_counter() + WARM_UP_S
                while True:                                   # untimed
                    method.iteration(context, trajectory)
                    method.undo()
                    if time.perf_counter() >= warm_up_until:
                        break
            while not times or (len(times) < quota and sum(times) < budget):
                start = time.perf_counter()
                pick, _ = method.iteration(context, trajectory)
                times.append(time.perf_counter() - start)
                picks.append(pick)
                method.undo()
    for name in METHODS:
        times = results[name]["times_s"]
        results[name].update(n_timed=len(times), median_s=float(np.median(times)),
                             min_s=float(np.min(times)), max_s=float(np.max(times)))


def max_abs(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def run_cell(base: Skill, m: int, K: int, config: dict, rng: np.random.Generator) -> dict:
    X_star = rng.uniform(-1.0, 1.0, (K, 3))
    X_star.flags.writeable = False
    # The demonstration of every timed iteration is given at the candidate that the m-point
    # skill finds most uncertain (teachable's setup scores the candidates once, untimed).
    demo = {}

    def demonstration(method):
        if not demo:
            first = method.first_pick
            demo.update(first=first, context=X_star[first].copy(),
                        trajectory=teacher(X_star[first]))
        return demo["context"], demo["trajectory"]

    budget, cap = config["budget_s"], config["max_iterations"]
    factories = {
        "teachable": lambda: Teachable(base, X_star, config["noise_scale"]),
        "sklearn": lambda: SklearnRefit(base, X_star, config["max_block_bytes"],
                                        config["noise_scale"]),
        "naive": lambda: NaiveFormula(base, X_star, config["naive_block"],
                                      config["noise_scale"]),
    }
    caps = {"teachable": config["max_iterations_teachable"], "sklearn": cap, "naive": cap}
    cell = {"m": m, "K": K, "methods": {}}
    methods, all_answers = {}, {}
    for name in METHODS:         # build each and trace its first iteration (peak memory)
        print(f"  m={m:5d} K={K:6d} {name:9s} setup + traced iteration ...", end="", flush=True)
        methods[name], cell["methods"][name], all_answers[name] = trace_first(
            factories[name], demonstration)
        print(f" peak {cell['methods'][name]['peak_bytes'] / 2**20:.1f} MiB", flush=True)
    context, trajectory = demo["context"], demo["trajectory"]
    time_in_rounds(methods, cell["methods"], context, trajectory, budget, caps)
    for name in METHODS:
        r = cell["methods"][name]
        print(f"  m={m:5d} K={K:6d} {name:9s} {r['n_timed']:3d} it, median "
              f"{r['median_s']:.4g} s", flush=True)
    del methods
    gc.collect()
    reference = all_answers["teachable"]
    agreement = {}
    for name in METHODS[1:]:
        answers = all_answers[name]
        agreement[f"variance_{name}"] = max_abs(answers["variance"], reference["variance"])
        agreement[f"uncertainty_{name}"] = max_abs(answers["uncertainty"],
                                                   reference["uncertainty"])
        if "mean" in answers:
            agreement[f"mean_{name}"] = max_abs(answers["mean"], reference["mean"])
    del all_answers
    ref_pick = reference["pick"]
    agreement["picks_agree"] = all(p == ref_pick for r in cell["methods"].values()
                                   for p in r["picks"])
    agreement["pick"] = ref_pick
    cell["demonstration_at"] = demo["first"]
    agreement["ok"] = agreement["picks_agree"] and all(
        v <= TOLERANCE for k, v in agreement.items()
        if k.startswith(("variance_", "uncertainty_", "mean_")))
    cell["agreement"] = agreement
    return cell


def build_base(m: int, config: dict, rng: np.random.Generator) -> tuple[Skill, float]:
    skill = make_skill(config)
    start = time.perf_counter()
    for context in rng.uniform(-1.0, 1.0, (m, 3)):
        skill.add_demonstration(context, teacher(context))
    return skill, time.perf_counter() - start


# ---------------------------------------------------------------------------- machine
def machine_info() -> dict:
    info = {"nproc": len(os.sched_getaffinity(0)), "platform": platform.platform(),
            "python": sys.version.split()[0], "numpy": np.__version__,
            "scipy": scipy.__version__, "scikit-learn": sklearn.__version__}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["ram_gib"] = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    try:
        from threadpoolctl import threadpool_info
        info["blas"] = [{k: d.get(k) for k in ("internal_api", "version", "num_threads",
                                                "threading_layer")} for d in threadpool_info()]
    except ImportError:
        pass
    return info


# ---------------------------------------------------------------------------- reporting
def slope(ms, times) -> float | None:
    if len(ms) < 2:
        return None
    return float(np.polyfit(np.log(ms), np.log(times), 1)[0])


def compute_slopes(results: dict) -> dict:
    slopes = {}
    for K in results["config"]["K"]:
        for name in METHODS:
            cells = [c for c in results["cells"] if c["K"] == K]
            ms = [c["m"] for c in cells]
            ts = [c["methods"][name]["median_s"] for c in cells]
            big = [(mm, t) for mm, t in zip(ms, ts, strict=True) if mm >= 300]
            slopes[f"{name}/{K}"] = {
                "all_m": slope(ms, ts),
                "m_ge_300": slope([b[0] for b in big], [b[1] for b in big]) if big else None}
    return slopes


def fmt_time(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.0f} µs"
    if seconds < 1:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds:.2f} s"


def fmt_mib(n: int) -> str:
    return f"{n / 2**20:,.1f}"


def what_was_measured(name: str, r: dict, K: int) -> str:
    notes = [f"{r['n_timed']} timed"]
    if r["n_timed"] < 3:
        notes.append("time budget: fewer iterations")
    if name == "sklearn" and r.get("predict_block", K) < K:
        notes.append(f"predict in blocks of {r['predict_block']:,}")
    if name == "naive":
        notes.append("Σ_τ in blocks of 128")
    return "; ".join(notes)


def write_report(results: dict, out: Path) -> None:
    slopes = results["slopes"]
    info = results["machine"]
    lines = ["# One active-request iteration: teachable vs scikit-learn vs the naive formula", "",
             f"Measured {results['started']} – {results['finished']} on {info.get('cpu', '?')}, "
             f"{info['nproc']} cores, {info.get('ram_gib', '?')} GiB RAM "
             f"(load average before/after: {results['loadavg_start']} / "
             f"{results['loadavg_end']}; the machine was shared).  ",
             f"Python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
             f"scikit-learn {info['scikit-learn']}; thread pools: "
             + ", ".join(f"{b['internal_api']} {b['version'] or ''}".strip()
                         + f" (default {b['num_threads']} threads)"
                         for b in info.get("blas", []) if b.get("internal_api"))
             + f", all limited to **{results['config']['blas_threads']} thread(s)** for every "
             "method in this run (`threadpoolctl`).  ",
             f"Command: `{results['command']}`", "",
             "An iteration adds one demonstration, scores K candidate contexts by their "
             "uncertainty and picks the most uncertain one; every method is timed at the same m "
             "(the demonstration is taken away again, untimed, after each timed iteration). "
             "The timed iterations run in three rounds of one block per method (the order "
             "rotating), so that drifts of the shared machine's speed reach all three alike; "
             f"a block of a method whose iterations take under {WARM_UP_BELOW_S:g} s starts with "
             f"{WARM_UP_S:g} s of untimed warm-up iterations (a millisecond loop needs some "
             "50 ms of work after a pause to reach full speed here). "
             f"Contexts and candidates uniform in [-1, 1]^3; {results['config']['n_basis']} "
             f"basis × {results['config']['n_dims']} dims, T = {results['config']['n_steps']}, "
             f"kernel σ_k² = {results['config']['signal_variance']}, l = "
             f"{results['config']['length_scale']}, σ_s² = {results['config']['noise']}, "
             f"σ_ProMP² = {results['config']['promp_noise']}. Time: median over the timed "
             "iterations (wall clock, `time.perf_counter`). Peak memory: `tracemalloc` peak "
             "during one extra, untimed iteration, counting the method's state held between "
             "iterations (teachable: the skill and the candidate set; the others rebuild "
             "theirs each iteration) and numpy's allocations, not BLAS's internal buffers.", "",
             "| m | K | teachable | scikit-learn | naive | sklearn / teachable | "
             "naive / teachable | peak MiB (teachable / sklearn / naive) | "
             "max \\|Δs²\\| (sklearn, naive) | what was measured (teachable; sklearn; naive) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for c in results["cells"]:
        t = {n: c["methods"][n] for n in METHODS}
        a = c["agreement"]
        lines.append(
            f"| {c['m']:,} | {c['K']:,} | {fmt_time(t['teachable']['median_s'])} | "
            f"{fmt_time(t['sklearn']['median_s'])} | {fmt_time(t['naive']['median_s'])} | "
            f"{t['sklearn']['median_s'] / t['teachable']['median_s']:,.0f}× | "
            f"{t['naive']['median_s'] / t['teachable']['median_s']:,.0f}× | "
            f"{fmt_mib(t['teachable']['peak_bytes'])} / {fmt_mib(t['sklearn']['peak_bytes'])} / "
            f"{fmt_mib(t['naive']['peak_bytes'])} | "
            f"{a['variance_sklearn']:.1e}, {a['variance_naive']:.1e} | "
            + "; ".join(what_was_measured(n, t[n], c["K"]) for n in METHODS) + " |")
    lines += ["", "Log-log slope of the median time in m (least squares over the m measured; in "
              "brackets over m ≥ 300 only):", "",
              "| K | teachable | scikit-learn | naive |", "|---:|---:|---:|---:|"]
    for K in results["config"]["K"]:
        row = [f"| {K:,} "]
        for n in METHODS:
            s = slopes[f"{n}/{K}"]
            if s["all_m"] is None:           # a single m: no slope
                row.append(" – ")
            else:
                row.append(f" {s['all_m']:.2f} ({s['m_ge_300']:.2f}) "
                           if s["m_ge_300"] is not None else f" {s['all_m']:.2f} ")
        lines.append("|".join(row) + "|")
    ok = all(c["agreement"]["ok"] for c in results["cells"])
    worst = {k: max(c["agreement"][k] for c in results["cells"])
             for k in ("variance_sklearn", "variance_naive", "uncertainty_sklearn",
                       "uncertainty_naive", "mean_sklearn")}
    lines += ["", "Agreement, checked in the same run (largest difference over all cells): "
              + ", ".join(f"{k.replace('_', ' vs ')} {v:.1e}" for k, v in worst.items())
              + "; the picked candidate agrees in every iteration: "
              + ("yes" if all(c["agreement"]["picks_agree"] for c in results["cells"]) else "NO")
              + f". Tolerance {TOLERANCE:g}: " + ("**all agree**." if ok else "**MISMATCH**."),
              "", "Teachable's one-time setup (build the candidate set: O(K m²), "
              "one fresh set of solves) and the untimed cost of building the m-demonstration "
              "skill:", "", "| m | K | candidate-set setup | skill with m demonstrations |",
              "|---:|---:|---:|---:|"]
    for c in results["cells"]:
        lines.append(f"| {c['m']:,} | {c['K']:,} | "
                     f"{fmt_time(c['methods']['teachable']['setup_s'])} | "
                     f"{fmt_time(c['build_skill_s'])} |")
    lines.append("")
    (out / "results.md").write_text("\n".join(lines))


def plot(results: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Ks = results["config"]["K"]
    fig, axes = plt.subplots(1, len(Ks), figsize=(4.6 * len(Ks), 5.0), sharey=True)
    axes = np.atleast_1d(axes)
    styles = {"teachable": ("C0", "o"), "sklearn": ("C1", "s"), "naive": ("C3", "^")}
    for ax, K in zip(axes, Ks, strict=True):
        cells = [c for c in results["cells"] if c["K"] == K]
        ms = np.array([c["m"] for c in cells])
        for n in METHODS:
            ts = np.array([c["methods"][n]["median_s"] for c in cells])
            color, marker = styles[n]
            s = results["slopes"][f"{n}/{K}"]
            label = (f"{LABELS[n]} (slope {s['all_m']:.2f}" if s["all_m"] is not None
                     else f"{LABELS[n]} (one m")
            label += f"; m≥300: {s['m_ge_300']:.2f})" if s["m_ge_300"] is not None else ")"
            ax.loglog(ms, ts, marker=marker, color=color, label=label)
            few = [c["methods"][n]["n_timed"] < 3 for c in cells]
            if any(few):
                ax.loglog(ms[few], ts[few], linestyle="none", marker=marker, color=color,
                          markerfacecolor="white", markersize=9)
        ax.set_title(f"K = {K:,} candidates")
        ax.set_xlabel("m (demonstrations)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    axes[0].set_ylabel("median seconds per iteration")
    fig.suptitle("One active-request iteration (3-D contexts, 20 basis × 3 dims, T = 50); "
                 "open markers: < 3 timed iterations", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=130)
    plt.close(fig)


# ---------------------------------------------------------------------------- main
def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/measurements"))
    parser.add_argument("--m", type=int, nargs="+", default=[10, 100, 300, 1000, 3000])
    parser.add_argument("--K", type=int, nargs="+", default=[100, 10_000, 100_000])
    parser.add_argument("--budget", type=float, default=12.0,
                        help="seconds of timed iterations per method and cell (at least one)")
    parser.add_argument("--max-iterations", type=int, default=20,
                        help="cap of timed iterations for scikit-learn and naive")
    parser.add_argument("--max-iterations-teachable", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1,
                        help="BLAS/OpenMP threads for every method (default 1; see README)")
    parser.add_argument("--report-only", action="store_true",
                        help="redraw results.md and scaling.png from OUT/results.json")
    parser.add_argument("--weight-covariance", choices=["isotropic", "learned"],
                        default="isotropic",
                        help="the skill's weight covariance: the thesis' s^2 I, or the learned "
                             "s^2 B (every method then scores with B)")
    parser.add_argument("--noise-scale", type=float, default=1.0,
                        help="the added demonstration's multiplier of sigma_s^2 (a self-explored "
                             "item counting for less; every method uses it)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: m 10 100, K 100 1000, budget 0.5 s")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        results = json.loads((out / "results.json").read_text())
        write_report(results, out)
        plot(results, out)
        return 0
    if args.quick:
        args.m, args.K, args.budget = [10, 100], [100, 1000], 0.5
    config = {"m": sorted(args.m), "K": sorted(args.K), "n_basis": 20, "n_dims": 3,
              "n_steps": 50, "ridge": 1e-4, "signal_variance": 1.0, "length_scale": 1.0,
              "noise": 1e-4, "promp_noise": 1e-4, "budget_s": args.budget,
              "max_iterations": args.max_iterations,
              "max_iterations_teachable": args.max_iterations_teachable,
              "max_block_bytes": 2**30, "naive_block": 128, "seed": args.seed,
              "blas_threads": args.threads, "weight_covariance": args.weight_covariance,
              "noise_scale": args.noise_scale}
    results = {"config": config, "machine": machine_info(),
               "command": "python " + " ".join([sys.argv[0], *(argv or sys.argv[1:])]),
               "started": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
               "loadavg_start": [round(x, 2) for x in os.getloadavg()], "cells": []}
    print(json.dumps(results["machine"]), flush=True)
    with threadpool_limits(limits=args.threads):
        run_grid(results, config, out)
    results["finished"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    results["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    results["slopes"] = compute_slopes(results)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    write_report(results, out)
    plot(results, out)
    ok = all(c["agreement"]["ok"] for c in results["cells"])
    print(f"wrote {out}/results.md, results.json, scaling.png; answers agree: {ok}")
    return 0 if ok else 1


def run_grid(results: dict, config: dict, out: Path) -> None:
    for m in config["m"]:
        rng = np.random.default_rng([config["seed"], m])
        base, build_s = build_base(m, config, rng)
        print(f"skill with m={m}: built in {build_s:.2f} s", flush=True)
        for K in config["K"]:
            cell = run_cell(base, m, K, config, np.random.default_rng([config["seed"], m, K]))
            cell["build_skill_s"] = build_s
            results["cells"].append(cell)
            print(f"  agreement: {cell['agreement']}", flush=True)
            # Written after every cell, so an interrupted run keeps what it measured.
            (out / "results.json").write_text(json.dumps(results, indent=1))
        del base
        gc.collect()


if __name__ == "__main__":
    sys.exit(main())
