"""Markdown reports of the 2-D experiments, our numbers beside the thesis'."""

from __future__ import annotations

import numpy as np

from .acceptance import SHEET_ACCEPTANCE
from .common import format_interval
from .tradeoff import dominating, tradeoff_points

#: Thesis Table 4.2 (one run each).
THESIS_TABLE_4_2 = {"max-uncertainty": [2.8054, 0.0392, 0.0002],
                    "random": [1.2735, 0.6858, 0.0003, 0.0002, 0.0008, 0.0009, 0.0009]}
#: Thesis §4.1.1: iterations until every goal was certain (one run each).
THESIS_ITERATIONS = {"max-uncertainty": 3, "random": 6}
#: Thesis Table 4.4: self-exploration, one human demonstration requested.
THESIS_TABLE_4_4 = [1.943, 0.1163, 0.0004]


def fmt(stat: dict | None, digits: int = 3, high: float = np.inf) -> str:
    """``mean [low, high]`` of a :func:`mean_ci` dictionary, the interval clipped to the
    quantity's range ``[0, high]`` (every quantity these reports print is non-negative; a
    rate or a fraction passes ``high=1``); "–" when there is no mean."""
    return format_interval(stat, digits, 0.0, high)


def fmt_rate(stat: dict | None, digits: int = 3) -> str:
    """:func:`fmt` of a rate or a fraction (its interval within [0, 1])."""
    return fmt(stat, digits, high=1.0)


def _number(value, digits: int | None = None) -> str:
    """A number for prose: "–" for None or NaN."""
    if value is None or not np.isfinite(value):
        return "–"
    return f"{value:g}" if digits is None else f"{value:.{digits}f}"


def through_goal_note(thesis_gate_variants: bool) -> str:
    """What the *through-goal* strategies of a certainty table are."""
    return ("Strategies named *through-goal* use a skill whose paths end at their goals "
            "(`context_phase` 1) and" + (", unless they say *thesis gate*," if thesis_gate_variants
                                         else "") + " the gate calibrated to this test "
            "(`acceptance_threshold`: the unc_max below which the model's own band gives a "
            "path at least 95 % of passing its end and path criteria); the gate column gives "
            "each strategy's unc_max.")


#: The columns every certainty table shares, after its own first ones (see certainty_row).
CERTAINTY_COLUMNS = ("final false certainty", "human items", "certain at the end", "all certain")


def certainty_row(name: str, e: dict, default_gate: float, runs: int, first: list[str],
                  pooled: str, last: list[str], digits: int) -> str:
    """One strategy's row of a certainty table: name, gate, ``first``, the final false
    certainty, ``pooled``, human items, the certain fraction at the end and the runs that made
    everything certain, ``last``, the refused explorations."""
    gate = e["unc_max"]["mean"] if "unc_max" in e else default_gate
    cells = [name, f"{gate:.3g}", *first, fmt_rate(e["final_false_certainty"], digits), pooled,
             fmt(e["final_human_items"], digits - 1), fmt_rate(e["final_certain_fraction"], digits),
             f"{e['all_certain']}/{runs}", *last, str(e.get("refused_explorations", "–"))]
    return "| " + " | ".join(cells) + " |"


def front_sentence(front: list[str], figure: str) -> str:
    """The trade-off's Pareto front in one sentence (``figure``: what ``tradeoff.png``
    shows, or "")."""
    return (f"**Trade-off** (`tradeoff.png`{figure}). Among the strategies that made the grid "
            "certain (mean certain fraction >= 0.99), not beaten on human items, false "
            "certainty and RMSE together by another: "
            + ", ".join(f"*{n}*" for n in front) + ".")


def refit_lines(strategies: dict, unit: str) -> list[str]:
    """One line per strategy that fitted its hyperparameters after every item: the final
    hyperparameters (mean [95 % CI] over seeds) and the fits that ended at a bound."""
    lines = []
    for name, e in strategies.items():
        r = e.get("refit")
        if r is None:
            continue
        bounds = ", ".join(f"{k}: {v}" for k, v in r["at_bound"].items()) or "none"
        lines.append(f"- *{name}*: {r['fits']} fits; at the end sigma_k^2 "
                     f"{fmt(r['signal_variance'], 4)}, length scale {fmt(r['length_scale'], 3)} "
                     f"{unit}, sigma_s^2 {r['noise']['mean']:.3g}; fits that ended with a "
                     f"hyperparameter at a bound: {bounds}.")
    return ["", "Hyperparameters fitted after every item:", "", *lines] if lines else []


def floor_lines(floor: dict | None, unit: str) -> list[str]:
    """The teacher's own demonstrations judged by the same test (the floor a model that copies
    one demonstration inherits), or nothing when not measured."""
    if not floor:
        return []
    p = floor["pooled"]
    reading = ("every false certainty above is the model's own" if p["failed"] == 0 else
               "a prediction that copies one nearby demonstration inherits this rate, and "
               "only a model that averages several demonstrations can be certain and right "
               "more often")
    return ["", f"**The teacher's own demonstrations** at the same goals (a teacher with its own "
            f"random stream) fail the test at a rate of {fmt_rate(floor['rate'], 2)} "
            f"({p['failed']}/"
            f"{p['tested']} pooled; end {p['end']}, path {p['path']}, length {p['length']}, "
            f"unsafe {p['unsafe']}; path RMSE {floor['path_rmse']:.3g} {unit} against the "
            f"teacher's own noise-free path): {reading}."]


def _at(curve: dict, i: int, digits: int = 3, high: float = np.inf) -> str:
    return fmt({k: curve[k][i] for k in ("mean", "low", "high")}, digits, high)


def _header(summary: dict, config: dict, title: str, thesis: str) -> list[str]:
    seeds = summary["seeds"]
    skill = config["skill"]
    return [
        f"## {title} (thesis {thesis})", "",
        f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]}){' — quick form' if config['quick'] else ''}"
        f"; unc_max = {config['unc_max']}, stopping rule: "
        f"{'every' if config['stopping'] == 'all' else 'the mean'} candidate below unc_max. "
        f"Skill: {skill['n_basis']} basis, {skill['n_steps']} steps, ridge {skill['ridge']:g}, "
        f"sigma_k^2 = {skill['signal_variance']:g}, l = {skill['length_scale']:g} cm, "
        f"sigma_s^2 = {skill['noise']:g}, sigma_ProMP^2 = {skill['promp_noise']:g}, "
        f"prior mean: {'data mean' if skill['prior_mean'] == 'mean' else 'zero'}. Teacher "
        "imperfection "
        f"{config['teacher']['imperfection']}. Intervals are 95 % t-intervals of the mean.", ""]


def _iterations_row(name: str, entry: dict, thesis: str) -> str:
    it = entry["iterations_to_certain"]
    return (f"| {name} | {thesis} | {fmt(it, 2)} | {_number(it['median'])} | "
            f"{it['reached']}/{it['runs']} "
            f"| {fmt(entry['final_human_demonstrations'], 2)} | {fmt(entry['final_rmse'])} "
            f"| {fmt(entry['final_goal_error'])} |")


ITERATION_HEADER = ["| strategy | thesis (1 run) | iterations until certain | median | runs "
                    "certain | human demos used | final path RMSE [cm] | final goal error [cm] |",
                    "|---|---|---|---|---|---|---|---|"]


def report_active_request(summary: dict, config: dict) -> str:
    s = summary["strategies"]
    lines = _header(summary, config, "Active request", "§4.1.1, Table 4.2, Fig. 4.1/4.2")
    lines += ITERATION_HEADER
    for name, entry in s.items():
        lines.append(_iterations_row(name, entry, str(THESIS_ITERATIONS.get(name, "–"))))
    lines += ["", "Path RMSE [cm] per iteration (iteration 1 = after the 3 initial demos; a run "
              "that became certain keeps its final value):", ""]
    n_cols = 7
    lines.append("| | " + " | ".join(str(i) for i in range(1, n_cols + 1)) + " |")
    lines.append("|---" * (n_cols + 1) + "|")
    for name, values in THESIS_TABLE_4_2.items():
        cells = [f"{v:g}" for v in values] + [""] * (n_cols - len(values))
        lines.append(f"| thesis, {name} | " + " | ".join(cells) + " |")
    for name, entry in s.items():
        cells = [_at(entry["rmse"], i, 2) for i in range(min(n_cols, len(entry["rmse"]["mean"])))]
        lines.append(f"| ours, {name} | " + " | ".join(cells) + " |")
    if "sensitivity" in summary:
        lines += ["", "Sensitivity to the kernel length scale l (the thresholds live on a scale "
                  "set by sigma_k, l and sigma_ProMP, which the thesis does not print):", "",
                  "| l [cm] | goals uncertain after 3 demos | iterations, max-uncertainty | "
                  "iterations, random |", "|---|---|---|---|"]
        for scale in sorted(summary["sensitivity"], key=float):
            row = summary["sensitivity"][scale]
            first = next(iter(row.values()))
            lines.append(f"| {scale} | {fmt(first['initial_uncertain'], 1)} | "
                         f"{fmt(row['max-uncertainty']['iterations_to_certain'], 2)} | "
                         f"{fmt(row['random']['iterations_to_certain'], 2)} |")
    mu, rnd = s["max-uncertainty"], s["random"]
    faster = mu["iterations_to_certain"]["mean"] < rnd["iterations_to_certain"]["mean"]
    lines += ["", "**Reading.** Max-uncertainty "
              + ("needed fewer" if faster else "did not need fewer")
              + " iterations than random on average "
              f"({mu['iterations_to_certain']['mean']:.2f} vs "
              f"{rnd['iterations_to_certain']['mean']:.2f}; thesis, one run: "
              f"{THESIS_ITERATIONS['max-uncertainty']} vs {THESIS_ITERATIONS['random']}), and its "
              f"RMSE at iteration 2 is {mu['rmse']['mean'][1]:.3f} vs "
              f"{rnd['rmse']['mean'][1]:.3f} cm for random. The integrated-variance strategy "
              "(beyond the thesis) needed "
              f"{fmt(s.get('integrated-variance', mu)['iterations_to_certain'], 2)} iterations.",
              "",
              "**Where and why we differ from the thesis.** The thesis' RMSE falls to about 2e-4 "
              "after three iterations, i.e. its predictions reproduce its reference paths almost "
              "exactly; it does not say what the reference was. Ours is the distance to the "
              "simulated teacher's noise-free path, a bowed minimum-jerk stroke whose bow depends "
              "nonlinearly on the goal, while the demonstrations carry human imperfection, so our "
              "RMSE levels off at the GP's interpolation error (a few millimetres) "
              "instead of 1e-4. The thesis shows a single run per strategy; we report "
              "the distribution over seeds, which shows how much the iteration count depends on "
              "where the 3 initial demonstrations and the 10 goals fall.", ""]
    lines += certainty_section(summary, config, None)
    return "\n".join(lines)


def report_self_exploration(summary: dict, config: dict) -> str:
    s = summary["strategies"]
    lines = _header(summary, config, "Self-exploration of given goals",
                    "§4.1.2, Table 4.4, Fig. 4.3")
    lines += ITERATION_HEADER
    lines.append(_iterations_row("active request (max-uncertainty)", s["active-request"],
                                 "–"))
    lines.append(_iterations_row("self-exploration", s["self-exploration"],
                                 "3 (1 human demo)"))
    lines += ["", "Path RMSE [cm] per iteration:", "", "| | 1 | 2 | 3 | 4 | 5 |",
              "|---|---|---|---|---|---|",
              "| thesis, self-exploration | " + " | ".join(f"{v:g}" for v in THESIS_TABLE_4_4)
              + " | | |"]
    for name, entry in s.items():
        cells = [_at(entry["rmse"], i, 2) for i in range(min(5, len(entry["rmse"]["mean"])))]
        lines.append(f"| ours, {name} | " + " | ".join(cells) + " |")
    a, e = s["active-request"], s["self-exploration"]
    humans_a = a["final_human_demonstrations"]["mean"] - config["n_initial"]
    humans_e = e["final_human_demonstrations"]["mean"] - config["n_initial"]
    lines += ["", f"**Reading.** Beyond the {config['n_initial']} initial demonstrations, "
              f"self-exploration asked the human for {humans_e:.2f} demonstrations on average, "
              f"active request alone for {humans_a:.2f} (thesis: 1 for self-exploration). Final "
              f"path RMSE: {fmt(e['final_rmse'])} vs {fmt(a['final_rmse'])} cm; final goal "
              f"error {fmt(e['final_goal_error'])} vs {fmt(a['final_goal_error'])} cm. "
              "Self-explored samples are the robot's own predicted paths, labelled with where "
              "they really ended: they make the goals certain and reachable, but they do not "
              "carry the teacher's path shape, which is why the path RMSE against the teacher "
              "falls less than the goal error (thesis §4.2.2 notes the same for convoluted "
              "self-explored paths). Self-exploration also needs more iterations in all, since "
              "an execution only certifies goals near where it ended.", ""]
    return "\n".join(lines + certainty_section(summary, config, "final_rmse"))


def report_grid_exploration(summary: dict, config: dict) -> str:
    e = summary["strategies"]["self-exploration"]
    area = e["certain_fraction"]
    lines = _header(summary, config, f"Self-exploration of a {config['grid_size']} x "
                    f"{config['grid_size']} grid", "§4.1.3, Table 4.5, Fig. 4.4")
    lines += ITERATION_HEADER
    for name, entry in summary["strategies"].items():
        lines.append(_iterations_row(name, entry, "figures only"))
    n = len(area["mean"])
    picks = sorted({0, 1, 2, 3, 4, 5, 9, 19, 29, 39, n - 1} & set(range(n)))
    for name, entry in summary["strategies"].items():
        lines += ["", f"{name}:", "",
                  "| iteration | certain area | path RMSE, certain goals [cm] | path RMSE, all "
                  "goals [cm] | goal error [cm] | human demos |", "|---|---|---|---|---|---|"]
        for i in picks:
            lines.append(f"| {i + 1} | {_at(entry['certain_fraction'], i, high=1.0)} | "
                         f"{_at(entry['rmse_certain'], i, 2)} | {_at(entry['rmse'], i, 2)} | "
                         f"{_at(entry['goal_error'], i, 2)} | "
                         f"{_at(entry['human_demonstrations'], i, 2)} |")
    growth = np.diff(area["mean"])
    lines += ["", f"**Reading.** The mean certain area grew from {area['mean'][0]:.1%} to "
              f"{area['mean'][-1]:.1%}; it never fell from one iteration to the next on average "
              f"(smallest mean step {growth.min() if len(growth) else 0:+.3f}). The thesis shows "
              "the same growth in Fig. 4.4 for one run. Human demonstrations beyond the initial "
              f"{config['n_initial']}: "
              f"{e['final_human_demonstrations']['mean'] - config['n_initial']:.2f} on average "
              "(a demonstration is requested only when no grid goal is below the trigger). "
              "See `certainty_maps.png` for the maps of one seed and `grid_paths.png` "
              "for its final predicted paths.", ""]
    gain = summary["strategies"].get("self-exploration, certain-area rule")
    if gain is not None:
        at = min(9, len(area["mean"]) - 1)
        lines += ["**Beyond the thesis: the certain-area exploration rule.** Executing, among "
                  "the goals below the trigger, the one whose sample would make the most "
                  "uncertain goals certain (known in closed form before the execution) needed "
                  f"{fmt(gain['iterations_to_certain'], 2)} iterations until every goal was "
                  f"certain, against {fmt(e['iterations_to_certain'], 2)} for the thesis' rule "
                  f"(runs certain: {gain['iterations_to_certain']['reached']} vs "
                  f"{e['iterations_to_certain']['reached']} of {e['iterations_to_certain']['runs']}"
                  f"); certain area after {at + 1} iterations "
                  f"{_at(gain['certain_fraction'], at, high=1.0)} vs "
                  f"{_at(area, at, high=1.0)}.", ""]
    zero = summary["strategies"].get("self-exploration, zero prior")
    if zero is not None:
        def last(curve):
            return {k: curve[k][-1] for k in ("mean", "low", "high")}

        lines += ["**Drift of self-explored paths.** With the thesis' zero prior mean, the path "
                  "RMSE over the *certain* goals ends at "
                  f"{fmt(last(zero['rmse_certain']), 2)} cm, against "
                  f"{fmt(last(e['rmse_certain']), 2)} cm"
                  " with the data-mean prior, while both end close to their goals. At the "
                  "frontier of the certain area a prediction is shrunk towards the prior; "
                  "executed, it becomes training data, and the next frontier prediction "
                  "extrapolates from it: over tens of explorations the shapes drift. This is "
                  "the thesis' observation of convoluted self-explored paths (§4.2.2, §5), "
                  "measured; a data-mean prior slows it, refinement by a human or a cost on "
                  "path shape (thesis §5) would be needed to remove it.", ""]
    return "\n".join(lines + certainty_section(summary, config, "final_rmse_certain"))


def certainty_section(summary: dict, config: dict, rmse_key: str | None) -> list[str]:
    """Issue 13: the false certainty of every strategy at the end (and, with ``rmse_key``, the
    trade-off against human effort and which strategies dominate)."""
    s = summary["strategies"]
    lines = ["### False certainty (beyond the thesis)", "",
             f"A certain goal (unc < {summary['unc_max']}: the gate would run it at full speed) "
             f"is *falsely certain* when its commanded path fails the sheet's fixed acceptance "
             f"test: {SHEET_ACCEPTANCE.describe()}, no obstacle hit. Human items = "
             "demonstrations + refinements (initial ones included). Refused: explorations the "
             "gate refused because the predicted path left the sheet (skipped, not learned).",
             "",
             through_goal_note(thesis_gate_variants=True), "",
             "| strategy | gate (unc_max) | false certainty, iteration 1 | "
             + " | ".join(CERTAINTY_COLUMNS[:1] + ("pooled (failed/certain)",)
                          + CERTAINTY_COLUMNS[1:])
             + " | final RMSE, certain goals [cm] | largest rise of that RMSE's mean over "
             "iteration 1 [cm] | refused |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in s.items():
        first = {k: e["false_certainty"][k][0] for k in ("mean", "low", "high")}
        pooled = e["final_pooled"]
        lines.append(certainty_row(
            name, e, summary["unc_max"], len(summary["seeds"]), [fmt_rate(first)],
            f"{pooled['failed']}/{pooled['tested']}",
            [fmt(e["final_rmse_certain"], 2), f"{e['rmse_certain_rise']:+.2f}"], 3))
    lines += refit_lines(s, SHEET_ACCEPTANCE.unit)
    lines += floor_lines(summary.get("teacher_floor"), SHEET_ACCEPTANCE.unit)
    if rmse_key is not None:
        points = tradeoff_points(s, rmse_key)
        front = dominating(points)
        lines += ["", front_sentence(front, ": human items against final false certainty "
                                            "and RMSE")]
        ar = s.get("active-request")
        if ar is not None:
            bound = ar["final_human_items"]["mean"] / 3
            extra = (ar["final_human_items"]["mean"] - config["n_initial"]) / 3
            kept = [n for n, e in s.items() if n != "active-request"
                    and e["all_certain"] == len(summary["seeds"])
                    and e["rmse_certain_rise"] <= 0]
            lines += ["", f"Active request alone needed {fmt(ar['final_human_items'], 2)} "
                      f"human items to make every goal certain; a third of that is {bound:.2f} "
                      f"(a third of its requests beyond the {config['n_initial']} initial "
                      f"demonstrations: {extra:.2f}). Strategies that made every goal certain "
                      "in every seed while the mean RMSE over the certain goals never rose "
                      "above iteration 1: " + (", ".join(kept) if kept else "none") + "."]
            flat = [n for n, e in s.items() if n != "active-request"
                    and e["rmse_certain_rise"] <= 0 and e["final_human_items"]["mean"] <= bound]
            lines += ["", "Strategies whose mean RMSE over the certain goals never rose above "
                      f"iteration 1 with at most {bound:.2f} human items, whatever they "
                      "certified: " + (", ".join(
                          f"{n} (certain at the end {s[n]['final_certain_fraction']['mean']:.0%})"
                          for n in flat) if flat else "none") + "."]
    lines.append("")
    return lines
