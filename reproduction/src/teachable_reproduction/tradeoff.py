"""The trade-off between human effort and false certainty, one figure per grid experiment:
human effort (demonstrations +
refinements, x) against the final false-certainty rate and the final path RMSE (y), one point per
strategy (active request alone, the thesis' Alg. 3, each variant), with 95 % CIs over seeds; and
the reading of which strategy dominates."""

from __future__ import annotations

import numpy as np

from teachable.plotting import plt

__all__ = ["tradeoff_points", "tradeoff_figure", "dominating"]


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
    # the legend goes below both panels: with 15-19 strategies it would hide the points
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.6 + 0.14 * len(points)),
                                layout="constrained")
    for k, (name, p) in enumerate(points.items()):
        color = plt.get_cmap("tab20")(k % 20)
        marker = "os^Dv"[k % 5]
        for ax, key in zip(axes, ("false_certainty", "rmse"), strict=True):
            x, y = p["humans"], p[key]
            if y["mean"] is None or not np.isfinite(y["mean"]):
                continue
            ax.errorbar([x["mean"]], [y["mean"]],
                        xerr=[[x["mean"] - x["low"]], [x["high"] - x["mean"]]],
                        yerr=[[y["mean"] - y["low"]], [y["high"] - y["mean"]]],
                        fmt=marker, color=color, capsize=3,
                        label=f"{name} (certain at the end {p['certain']['mean']:.0%})")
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
    figure.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=7)
    figure.suptitle(title, fontsize=10)
    return figure
