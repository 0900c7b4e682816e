"""Issue 13 on the arm: the report section and the figures of false certainty and the
trade-off of ``arm-exploration`` (numbers from ``summary["strategies"]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachable.plotting import plt, save

from .acceptance import ARM_ACCEPTANCE
from .drawing_report import (
    CERTAINTY_COLUMNS,
    certainty_row,
    floor_lines,
    fmt,
    fmt_rate,
    front_sentence,
    refit_lines,
    through_goal_note,
)
from .tradeoff import (
    OTHERS_COLOR,
    dominating,
    labelled_strategies,
    tradeoff_figure,
    tradeoff_points,
)

__all__ = ["certainty_report", "certainty_figures", "targets", "refinement_certainty_report",
           "averaged_floor_lines", "floor_at", "target_budget"]


def refinement_certainty_report(summary: dict) -> list[str]:
    """``arm-refinement``'s false certainty over its six goals after each refined context."""
    fc = summary.get("false_certainty")
    if not fc:
        return []
    lines = ["### False certainty (beyond the thesis)", "",
             "Of the six goals, those certain (unc < unc_max) executed on a second arm and "
             f"judged by the fixed acceptance test ({ARM_ACCEPTANCE.describe()}, no contact, "
             "no joint-limit violation); fixed hyperparameters. Human items = the 3 "
             "demonstrations + the corrections so far.", "",
             "| after | false certainty | failed/certain (end, path, length, unsafe) | "
             "human items |", "|---|---|---|---|"]
    for when, e in fc.items():
        lines.append(f"| {when} | {fmt_rate(e['rate'], 2)} | {e['failed']}/{e['tested']} "
                     f"({e['end']}, {e['path']}, {e['length']}, {e['unsafe']}) | "
                     f"{fmt(e['human_items'], 1)} |")
    return [*lines, ""]


def _cm(stat: dict) -> dict:
    return {k: (None if v is None else v * 100) for k, v in stat.items() if k != "n"}


#: Active request alone on the through-goal skill with the calibrated gate (its effort is what
#: the other through-goal strategies are compared with).
SAME_GATE_REQUEST = "active-request, through-goal"


def target_budget(strategies: dict) -> float | None:
    """The target's budget of human items: a third of active request alone's (mean over
    seeds), or None when active request alone was not run."""
    ar = strategies.get("active-request")
    return None if ar is None else ar["final_human_items"]["mean"] / 3


def targets(strategies: dict, n_initial: int) -> dict[str, dict]:
    """Per strategy, which of the issue's arm targets it met at the end: mean false certainty
    <= 5 %, grid path RMSE <= 3 cm, length ratio of certain cells <= 1.2, no learned execution
    with a contact or limit violation, every cell certain in every seed, human items at most a
    third of active request alone's (counted in all, and beyond the initial demonstrations;
    for the through-goal strategies also a third of :data:`SAME_GATE_REQUEST`'s)."""
    ar, budget = strategies.get("active-request"), target_budget(strategies)
    out = {}
    for name, e in strategies.items():
        if name == "active-request":
            continue
        humans = e["final_human_items"]["mean"]
        checks = {"false_certainty": e["final_false_certainty"]["mean"] is not None
                  and e["final_false_certainty"]["mean"] <= 0.05,
                  "rmse": e["final_rmse"]["mean"] <= 0.03,
                  "length": e["final_length_ratio_certain"]["mean"] is not None
                  and e["final_length_ratio_certain"]["mean"] <= 1.2,
                  "learned_unsafe": e["learned_unsafe"] == 0,
                  "all_certain": e["all_certain"] == e["runs"]}
        if ar is not None:
            total = ar["final_human_items"]["mean"]
            checks["third_of_items"] = humans <= budget
            checks["third_of_extra_items"] = humans - n_initial <= (total - n_initial) / 3
        same = strategies.get(SAME_GATE_REQUEST)
        if same is not None and "through-goal" in name and name != SAME_GATE_REQUEST:
            # the same skill and gate: what active request needs to certify that grid
            checks["third_of_items_same_gate"] = humans <= same["final_human_items"]["mean"] / 3
        out[name] = checks
    return out


def floor_at(averaged: dict | None, humans: float) -> dict[int, dict]:
    """The averaged floor (``summary["averaged_floor"]``) at the measured k nearest to
    ``humans`` human items from below and from above (one k when ``humans`` is measured
    itself or lies beyond the measured ones), as ``{k: stats}``."""
    if not averaged:
        return {}
    measured = sorted(int(k) for k in averaged)
    below = [k for k in measured if k <= humans]
    above = [k for k in measured if k >= humans]
    picks = sorted({*(below[-1:]), *(above[:1])})
    return {k: averaged[str(k)] for k in picks}


def averaged_floor_lines(averaged: dict | None, budget: float | None) -> list[str]:
    """The floor of a model that averages (:func:`.arm.judge_averaged_teacher`), and where a
    target that allows ``budget`` human items (a mean over seeds) at 5 % false certainty
    stands against it."""
    if not averaged:
        return []
    rates = ", ".join(f"k = {k}: {fmt_rate(f['rate'], 3)} ({f['pooled']['failed']}/"
                      f"{f['pooled']['tested']}, path RMSE {100 * f['path_rmse']:.1f} cm)"
                      for k, f in averaged.items())
    lines = ["", "**The floor of a model that averages.** At the same cells, the plain average "
             "of k of the teacher's demonstrations of that very cell (a teacher with its own "
             "random stream), executed and judged by the same test, fails at a rate of: "
             + rates + ". The models here are linear in the human demonstrations (the ProMP's "
             "regression and the GP's mean; an explored item is the model's own mean, "
             "executed), so a prediction's share of the teacher's imperfection is smallest "
             "when k demonstrations of that very cell weigh the same: no strategy with k human "
             "items can be expected below this rate at any cell."]
    near = floor_at(averaged, budget) if budget is not None else {}
    if near:
        at = " and ".join(f"{fmt_rate(f['rate'], 3)} at k = {k}" for k, f in near.items())
        ks = sorted(near)
        rate = near[ks[0]]["rate"]["mean"]
        if len(ks) == 2:   # seeds with k1 or k2 items, in the proportion that makes the budget
            share = (budget - ks[0]) / (ks[1] - ks[0])
            rate += share * (near[ks[1]]["rate"]["mean"] - rate)
        lines.append(f"The target's budget, a third of active request alone's human items, is "
                     f"{budget:.2f} on average; the floor is {at}, so {rate:.1%} for seeds with "
                     f"{' or '.join(map(str, ks))} items that make that mean: "
                     + ("within" if rate <= 0.05 else "above")
                     + " the target's 5 % only for a model that had every one of its "
                     "demonstrations at every cell. The strategies above spread theirs over "
                     "the grid and interpolate between them.")
    return lines


def certainty_report(summary: dict, config: dict) -> list[str]:
    """The Markdown section: every strategy's false certainty, effort and quality, the
    trade-off's front and the targets."""
    s = summary.get("strategies") or {}
    if not s:
        return []
    lines = ["### False certainty and self-exploration that keeps quality (beyond the thesis)",
             "",
             f"A certain cell (unc < {config['unc_max']}: the gate runs it at full speed) is "
             "*falsely certain* when its execution fails the fixed acceptance test: "
             f"{ARM_ACCEPTANCE.describe()}, no contact, no joint-limit violation. Measured "
             "on an evenly spaced "
             f"{config.get('evaluate', {}).get('cells_per_side', 4)} x "
             f"{config.get('evaluate', {}).get('cells_per_side', 4)} sub-grid of the cells, "
             "executed on a second arm (the teaching's random streams untouched) at iteration "
             f"1, every {config.get('evaluate', {}).get('every', 30)} iterations and at the end. "
             "Human items = demonstrations + refinements, the 3 initial ones included. "
             "RMSE over the whole grid (predicted paths against the teacher's). Refused: "
             "explorations the gate refused for leaving the workspace (skipped). "
             + through_goal_note(thesis_gate_variants=False), "",
             "| strategy | gate (unc_max) | false certainty at the evaluated iterations | "
             + " | ".join(CERTAINTY_COLUMNS[:1] + ("pooled failed/certain (end, path, length, "
                                                  "unsafe)",) + CERTAINTY_COLUMNS[1:])
             + " | grid path RMSE [cm] | length ratio, certain cells | learned unsafe | "
             "refused |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in s.items():
        curve = e["false_certainty"]
        points = ", ".join(f"{it}: {m:.2f}" if m is not None and np.isfinite(m) else f"{it}: –"
                           for it, m in zip(curve["iteration"], curve["mean"], strict=True))
        p = e["final_pooled"]
        lines.append(certainty_row(
            name, e, config["unc_max"], e["runs"], [points],
            f"{p['failed']}/{p['tested']} ({p['end']}, {p['path']}, {p['length']}, "
            f"{p['unsafe']})",
            [fmt(_cm(e["final_rmse"]), 1), fmt(e["final_length_ratio_certain"], 2),
             str(e["learned_unsafe"])], 2))
    lines += refit_lines(s, ARM_ACCEPTANCE.unit)
    lines += floor_lines(summary.get("teacher_floor"), ARM_ACCEPTANCE.unit)
    lines += averaged_floor_lines(summary.get("averaged_floor"), target_budget(s))
    front = dominating(tradeoff_points(s, "final_rmse"))
    met = targets(s, config["n_initial"])
    full = [n for n, c in met.items() if all(c.values())]
    lines += ["", front_sentence(front, ""), "",
              "**Targets** (final false certainty <= 5 %, grid RMSE <= 3 cm, length ratio "
              "<= 1.2, 0 learned unsafe executions, every cell certain, at most a third of "
              "active request alone's human items): "
              + ("met by " + ", ".join(full) if full else "met by no strategy") + ". Per "
              "strategy, the checks passed: "
              + "; ".join(f"{n}: {', '.join(k for k, v in c.items() if v) or 'none'}"
                          for n, c in met.items()) + ".", ""]
    return lines


def certainty_figures(summary: dict, config: dict, out: Path) -> list[Path]:
    """``false_certainty.png`` (per evaluated iteration) and ``tradeoff.png``."""
    s = summary.get("strategies") or {}
    if not s:
        return []
    figure, ax = plt.subplots(figsize=(9, 5.2), layout="constrained")
    named = labelled_strategies(s, dominating(tradeoff_points(s, "final_rmse")))
    others = [n for n in s if n not in named]
    for name, e in s.items():
        c = e["false_certainty"]
        mean, low, high = (np.array([np.nan if v is None else v for v in c[key]], float)
                           for key in ("mean", "low", "high"))
        if name not in named:
            ax.plot(c["iteration"], mean, color=OTHERS_COLOR, lw=0.8, alpha=0.7, zorder=1,
                    label=(f"{len(others)} other strategies (the table)"
                           if name == others[0] else None))
            continue
        color = plt.get_cmap("tab10")(named.index(name))
        ax.plot(c["iteration"], mean, marker="o", color=color, label=name, zorder=3)
        ax.fill_between(c["iteration"], np.clip(low, 0, 1), np.clip(high, 0, 1), color=color,
                        alpha=0.12, lw=0)
    ax.set_xlabel("iteration")
    ax.set_ylabel("false-certainty rate")
    ax.set_title(f"arm-exploration: certain cells failing the acceptance test (mean, 95% CI, "
                 f"{len(summary['seeds'])} seeds)", fontsize=9)
    ax.set_ylim(-0.02, 1.02)          # a rate: a t-interval over few seeds may leave [0, 1]
    ax.grid(alpha=0.3)
    figure.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=2,
                  fontsize=8)
    files = [save(figure, out / "false_certainty.png")]
    points = tradeoff_points(s, "final_rmse")
    for p in points.values():
        p["rmse"] = _cm(p["rmse"])
    floor, budget = summary.get("averaged_floor"), target_budget(s)
    files.append(save(tradeoff_figure(
        points, f"arm-exploration, {config['grid_size']} x {config['grid_size']} grid: the end "
        f"of every strategy, mean and 95% CI over {len(summary['seeds'])} seeds",
        "final grid path RMSE [cm]",
        floor={int(k): f["rate"] for k, f in floor.items()} if floor else None,
        target=None if budget is None else (budget, 0.05)),
        out / "tradeoff.png"))
    return files
