"""The trade-off between human effort and false certainty, one figure per grid experiment:
human effort (demonstrations +
refinements, x) against the final false-certainty rate and the final path RMSE (y), one point per
strategy (active request alone, the thesis' Alg. 3, each variant), with 95 % CIs over seeds; and
the reading of which strategy dominates."""

from __future__ import annotations

import numpy as np

from teachable.plotting import plt

__all__ = ["tradeoff_points", "tradeoff_figure", "dominating", "labelled_strategies",
           "MAX_LABELLED", "OTHERS_COLOR"]

#: Strategies a figure names in its legend at the most; the others are drawn in grey under one
#: entry (the report's table names them all).
MAX_LABELLED = 6
#: The references every figure names when they were run: active request alone, the thesis'
#: Alg. 3, and Alg. 3 with paths through their goals and the calibrated gate.
REFERENCES = ("active-request", "self-exploration", "self-exploration, through-goal")
OTHERS_COLOR = "0.65"


def labelled_strategies(names, front=()) -> list[str]:
    """The strategies a figure names: all of them up to :data:`MAX_LABELLED`, else the
    references that were run, then the Pareto front's, at most :data:`MAX_LABELLED`, in the
    order of ``names``."""
    names = list(names)
    if len(names) <= MAX_LABELLED:
        return names
    chosen = [n for n in REFERENCES if n in names]
    chosen += [n for n in front if n in names and n not in chosen]
    chosen = chosen[:MAX_LABELLED]
    return [n for n in names if n in chosen]


def clipped_errors(stat: dict, low: float = 0.0, high: float = np.inf) -> list[list[float]]:
    """Matplotlib's ``[[below], [above]]`` error bar of a mean/low/high dict, its interval
    clipped to the quantity's range ``[low, high]``."""
    mean = stat["mean"]
    return [[mean - float(np.clip(stat["low"], low, high))],
            [float(np.clip(stat["high"], low, high)) - mean]]


def tradeoff_points(strategies: dict, rmse_key: str) -> dict[str, dict]:
    """Per strategy: ``{"humans", "false_certainty", "rmse"}`` (each a mean/low/high dict)
    from a summary's strategy entries (keys ``final_human_items``, ``final_false_certainty``
    and ``rmse_key``)."""
    return {name: {"humans": e["final_human_items"], "false_certainty": e["final_false_certainty"],
                   "rmse": e[rmse_key], "certain": e["final_certain_fraction"]}
            for name, e in strategies.items() if "final_false_certainty" in e}


def dominating(points: dict[str, dict], min_certain: float = 0.99) -> list[str]:
    """Among the strategies that made the grid certain (mean final certain fraction at least
    ``min_certain``), those no other such strategy beats on all three means (as many or fewer
    human items, as low or lower false certainty and RMSE, strictly better in one): the Pareto
    front of the trade-off. A strategy that certified less is left out: its few certain goals
    being right does not make the grid usable."""
    def value(p, key):
        v = p[key]["mean"]
        return np.inf if v is None or not np.isfinite(v) else v

    keys = ("humans", "false_certainty", "rmse")
    eligible = {n: p for n, p in points.items() if value(p, "certain") >= min_certain}
    front = []
    for name, p in eligible.items():
        beaten = any(all(value(q, k) <= value(p, k) for k in keys)
                     and any(value(q, k) < value(p, k) for k in keys)
                     for other, q in eligible.items() if other != name)
        if not beaten:
            front.append(name)
    return front


def tradeoff_figure(points: dict[str, dict], title: str, rmse_label: str,
                    floor: dict[int, dict] | None = None,
                    target: tuple[float, float] | None = None):
    """Two panels: false certainty and RMSE against human items, with CIs as error bars;
    ``floor`` (k -> mean/low/high rate), when given, is drawn on the first panel as the false
    certainty of the average of k of the teacher's demonstrations at the goal itself, and
    ``target`` (most human items, largest false certainty) as a hatched box."""
    figure, axes = plt.subplots(1, 2, figsize=(12, 5.2), layout="constrained")
    named = labelled_strategies(points, dominating(points))
    others = [n for n in points if n not in named]
    ranges = {"false_certainty": (0.0, 1.0), "rmse": (0.0, np.inf)}
    others_shown = set()
    for name, p in points.items():
        labelled = name in named
        color = plt.get_cmap("tab10")(named.index(name)) if labelled else OTHERS_COLOR
        for ax, key in zip(axes, ("false_certainty", "rmse"), strict=True):
            x, y = p["humans"], p[key]
            if y["mean"] is None or not np.isfinite(y["mean"]):
                continue
            if labelled:
                label = f"{name} (certain at the end {p['certain']['mean']:.0%})"
            else:
                label = (None if key in others_shown
                         else f"{len(others)} other strategies (the report's table)")
                others_shown.add(key)
            ax.errorbar([x["mean"]], [y["mean"]], xerr=clipped_errors(x),
                        yerr=clipped_errors(y, *ranges[key]),
                        fmt="os^Dvp"[named.index(name)] if labelled else ".", color=color,
                        capsize=3 if labelled else 0, alpha=1.0 if labelled else 0.6,
                        zorder=3 if labelled else 2, label=label)
    if floor:
        k = sorted(floor)
        band = {key: [np.nan if floor[i][key] is None else floor[i][key] for i in k]
                for key in ("mean", "low", "high")}
        axes[0].fill_between(k, np.clip(band["low"], 0, 1), np.clip(band["high"], 0, 1),
                             color="0.5", alpha=0.2, lw=0)
        axes[0].plot(k, band["mean"], "k--", lw=1,
                     label="floor: the average of k of the teacher's demonstrations at the goal "
                           "itself (k = human items)")
    axes[0].set_ylabel("final false-certainty rate\n(certain, failing the acceptance test)")
    if target:
        axes[0].add_patch(plt.Rectangle((0, 0), target[0], target[1], fill=False, hatch="///",
                                        edgecolor="tab:red", lw=0.8,
                                        label=f"target: false certainty <= {target[1]:.0%} with "
                                              f"<= {target[0]:.1f} human items"))
    axes[0].set_ylim(-0.02, 1.02)     # a rate: a t-interval over few seeds may leave [0, 1]
    axes[1].set_ylabel(rmse_label + " (log)")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xlabel("human items (demonstrations + refinements)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8)
    figure.suptitle(title, fontsize=10)
    return figure
