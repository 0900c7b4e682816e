"""The opening of ``results/REPORT.md``: what was reproduced, where it differs from the thesis
and the figures that show it, readable in a minute. Every number comes from the experiments'
summaries; each experiment's own report (linked) holds the tables and the reasons in full."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from .arm_report import THESIS_REFINEMENTS
from .drawing_report import THESIS_ITERATIONS, THESIS_TABLE_4_2

__all__ = ["Finding", "overview"]


@dataclass
class Finding:
    """One experiment's line in the overview.

    Attributes
    ----------
    title : str
        The experiment in a few words, with the thesis' section.
    reproduced : str
        What the thesis showed and what we measured (Markdown, one sentence or two).
    differs : str or None
        Where we differ from the thesis and why, or ``None``.
    figures : list of (str, str)
        ``(file under the experiment's folder, what it shows)``.
    """

    title: str
    reproduced: str
    differs: str | None = None
    figures: list[tuple[str, str]] = field(default_factory=list)


def _count(value: float, noun: str) -> str:
    """``"no <noun>"`` for zero, else the value with two decimals."""
    return f"no {noun}" if value == 0 else f"{value:.2f} {noun}"


def _sine(s: dict) -> Finding:
    at = {name: entry["rmse_at"] for name, entry in s["strategies"].items()}
    n = "20" if "20" in at["max-variance"] else max(at["max-variance"], key=int)
    mv, rnd = at["max-variance"][n]["mean"], at["random"][n]["mean"]
    return Finding(
        "Learning sin(x) (§3.2.2, Fig. 3.3)",
        f"Adding the point of largest GP variance {'beat' if mv < rnd else 'did not beat'} "
        f"adding random points: RMSE {mv:.1e} vs {rnd:.1e} after {n} points.",
        figures=[("rmse.png", "the RMSE as points are added, both designs")])


def _active_request(s: dict) -> Finding:
    st = s["strategies"]
    mu, rnd = (st[k]["iterations_to_certain"]["mean"] for k in ("max-uncertainty", "random"))
    return Finding(
        "Active request (§4.1.1, Table 4.2)",
        f"Asking for the goal the robot is most uncertain about made every goal certain after "
        f"{mu:.2f} iterations, a random choice after {rnd:.2f} (thesis, one run: "
        f"{THESIS_ITERATIONS['max-uncertainty']} and {THESIS_ITERATIONS['random']}).",
        f"The path RMSE levels off at {st['max-uncertainty']['final_rmse']['mean']:.2f} cm "
        f"where the thesis' falls to {min(THESIS_TABLE_4_2['max-uncertainty']):g}: our "
        "simulated teacher's paths are nonlinear in the goal and carry human imperfection, so "
        "the GP interpolates between them with an error that the thesis' reference paths did "
        "not show.",
        [("curves.png", "RMSE and uncertain goals per iteration, each strategy"),
         ("paths_max-uncertainty.png", "the predicted paths of one seed")])


def _self_exploration(s: dict) -> Finding:
    st, n0 = s["strategies"], s["config"]["n_initial"]
    humans = {k: st[k]["final_human_demonstrations"]["mean"] - n0 for k in st}
    e, a = st["self-exploration"], st["active-request"]
    return Finding(
        "Self-exploration (§4.1.2, Table 4.4)",
        "Executing the goals it is already certain enough about, and learning where each "
        f"execution really ended, the robot asked for "
        f"{_count(humans['self-exploration'], 'human demonstrations')} beyond the {n0} initial "
        f"ones, against {humans['active-request']:.2f} with active request alone (thesis: 1).",
        f"It takes more iterations in all ({e['iterations_to_certain']['mean']:.1f} vs "
        f"{a['iterations_to_certain']['mean']:.1f}) and its paths follow the teacher's less "
        f"closely (final path RMSE {e['final_rmse']['mean']:.2f} vs "
        f"{a['final_rmse']['mean']:.2f} cm): a self-explored sample is the robot's own path, "
        "not the teacher's.",
        [("curves.png", "human demonstrations and RMSE per iteration")])


def _grid_exploration(s: dict) -> Finding:
    st, config = s["strategies"], s["config"]
    e = st["self-exploration"]
    area = e["certain_fraction"]["mean"]
    humans = e["final_human_demonstrations"]["mean"] - config["n_initial"]
    differs = None
    zero = st.get("self-exploration, zero prior")
    if zero is not None:
        differs = ("With the thesis' zero prior mean, self-explored paths drift in shape "
                   "(the path RMSE of the certain goals ends at "
                   f"{zero['rmse_certain']['mean'][-1]:.1f} cm, against "
                   f"{e['rmse_certain']['mean'][-1]:.1f} cm with the data-mean prior we use): "
                   "the thesis' \"convoluted trajectories\", measured."
                   + _false_certainty(s, "certain goals"))
    return Finding(
        "Grid exploration (§4.1.3, Fig. 4.4)",
        f"From {config['n_initial']} demonstrations, self-exploration made the certain part of "
        f"an {config['grid_size']} x {config['grid_size']} grid of goals grow from "
        f"{area[0]:.0%} to {area[-1]:.0%}, with {_count(humans, 'further human demonstrations')}.",
        differs,
        [("certainty_maps.png", "the certain area growing, one seed"),
         ("grid_paths.png", "that seed's final predicted paths")])


def _pct(value) -> str:
    """A rate for prose: one decimal below 10 %, "–" when there is none."""
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value:.1%}" if 0 < value < 0.1 else f"{value:.0%}"


def _gate_rates(s: dict) -> dict | None:
    """False certainty of the thesis' gate and of the calibrated one (paths through their
    goals), after the initial demonstrations and at the end of Alg. 3; None when the run has
    no such strategies."""
    st = s.get("strategies") or {}
    thesis, calibrated = st.get("self-exploration"), st.get("self-exploration, through-goal")
    if thesis is None or calibrated is None or "final_false_certainty" not in thesis:
        return None
    return {name: (e["false_certainty"]["mean"][0], e["final_false_certainty"]["mean"])
            for name, e in (("thesis", thesis), ("calibrated", calibrated))}


def _gate_sentence(rates: dict, what: str) -> str:
    (first, last), (cal_first, cal_last) = rates["thesis"], rates["calibrated"]
    return (f"Of the {what} the thesis' gate runs at full speed, {_pct(first)} already fail "
            f"the user's acceptance test after the initial demonstrations and {_pct(last)} at "
            f"the end of self-exploration; with paths through their goals and the gate "
            f"calibrated to that test, {_pct(cal_first)} and {_pct(cal_last)}")


def _false_certainty(s: dict, what: str) -> str:
    """The thesis' gate against the gate calibrated to the user's test, at iteration 1 and at
    the end of Alg. 3, with the teacher's floors ('' when the run has no such strategies)."""
    rates = _gate_rates(s)
    if rates is None:
        return ""
    return (" " + _gate_sentence(rates, what) + " (docs/experiments.md)."
            + _floor(s.get("teacher_floor"), _pct)
            + _averaged_floor(s.get("averaged_floor"), _pct)
            + _averaging_gate(s["strategies"], s["config"].get("variants") or {}, _pct))


def _floor(floor: dict | None, pct) -> str:
    """The teacher's own demonstrations judged by the same test, in one sentence."""
    if not floor:
        return ""
    return (f" The teacher's own demonstrations fail that test {pct(floor['rate']['mean'])} of "
            f"the time ({floor['pooled']['failed']} of {floor['pooled']['tested']}).")


def _averaged_floor(averaged: dict | None, pct) -> str:
    """The floor of a model that averages, in one sentence (every k measured)."""
    if not averaged:
        return ""
    rates = ", ".join(f"{pct(f['rate']['mean'])} for k = {k}" for k, f in averaged.items())
    return (" The average of k of them at the goal itself fails it " + rates + ": no strategy "
            "with k human items is expected below that.")


def _averaging_gate(strategies: dict, variants: dict, pct) -> str:
    """The active-request strategies under the averaging gate (their variant's ``averaged``),
    in one sentence."""
    found = [(f"{spec['averaged']:g}", strategies[name]) for name, spec in variants.items()
             if spec and spec.get("averaged") is not None and name in strategies
             and "final_false_certainty" in strategies[name]]
    if not found:
        return ""
    parts = [f"{pct(e['final_false_certainty']['mean'])} with "
             f"{e['final_human_items']['mean']:.1f} human items for k = {k}" for k, e in found]
    return (" With a gate that also asks for k demonstrations' worth of averaging, active "
            "request ends at " + "; ".join(parts) + ".")


def _arm_refinement(s: dict) -> Finding:
    d = s["modes"]["fixed"]["digest"]
    executed = [str(c + 1) for c in s["config"]["execute"]]
    first, last = executed[0], executed[-1]
    r = {c: d["refinements"][c]["mean"] for c in executed}
    return Finding(
        "Refinement around a pole (§4.2.1, Table 4.6; a simulated KUKA iiwa)",
        f"Context {last}'s first execution touched the pole in {d['c3_first_contact']} of "
        f"{d['runs']} seeds, its last one in {d['c3_last_contact']}, after {r[last]:.1f} "
        f"refinements (thesis: {THESIS_REFINEMENTS.get(last, '–')}).",
        f"Context {first} needed {r[first]:.1f} refinements where the thesis needed "
        f"{THESIS_REFINEMENTS.get(first, '–')}: in our scene it lies "
        f"{100 * s['nearest_demonstration'][first]:.0f} cm from the nearest demonstration, and "
        "the simulated teacher accepts only paths close to its own.",
        [("camera_c3_contact.png", f"context {last} hitting the pole"),
         ("camera_c3_refined.png", "the same context after its refinements"),
         ("refinement_c3.png", "its paths, refinement by refinement")])


def _arm_exploration(s: dict) -> Finding:
    n = s["config"]["grid_size"]
    ratio = s["curves"]["length_ratio_certain"]["mean"][-1]
    bad = s.get("degenerate_seeds", [])
    longer = (f", and in {len(bad)} of {len(s['seeds'])} seeds more than twice as long, "
              "because every execution is learned, also those that hit the table" if bad else "")
    return Finding(
        "Self-exploration on the arm (§4.2.2, Fig. 4.13)",
        f"The certain part of a {n} x {n} grid on the table grew from "
        f"{s['initial_area']['mean']:.0%} to {s['final_area']['mean']:.0%} in "
        f"{s['iterations']['mean']:.0f} iterations, with "
        f"{_count(s['humans_after_initial']['mean'], 'human demonstrations')} after the "
        "initial ones.",
        "Self-explored paths grow convoluted, as the thesis saw on Darias: at the end the "
        f"predicted paths of certain cells are {ratio:.2f} times as long as the teacher's"
        f"{longer}." + _false_certainty(s, "certain cells"),
        [("certainty_maps.png", "the certain area, iteration by iteration"),
         ("grid_rmse.png", "the error per cell at the end")])


def _arm_joint_space(s: dict) -> Finding:
    c, j = (s["spaces"][k]["certain"]["goal_error"]["mean"] for k in ("cartesian", "joint"))
    return Finding(
        "Joint vs Cartesian space (beyond the thesis: its §5)",
        f"On the tests the robot was certain about, the goal error was {100 * c:.1f} cm for "
        f"the Cartesian skill and {100 * j:.1f} cm for the joint-space one; both were equally "
        f"certain (the same normalised variance in {s['same_normalised_variance']} tests).",
        figures=[("comparison.png", "goal error and path length, both spaces")])


def _real_holdout(s: dict) -> Finding:
    at = s["levels"].index(0.95)
    mine, thesis = s["overall"]["calibrated"], s["overall"]["thesis (isotropic)"]
    in_range = sum(t["coverage95_in_0.90_0.98"] for t in s["targets"].values())
    return Finding(
        "Calibration on real demonstrations (beyond the thesis)",
        f"Leaving one demonstration out of {len(s['tasks'])} real Franka tasks, the 95 % band "
        f"of the calibrated skill (learned weight covariance, standardized) covered "
        f"{mine['coverage'][at]:.0%} of the held-out coordinates ({in_range} of "
        f"{len(s['tasks'])} tasks within 90-98 %), the thesis' model's "
        f"{thesis['coverage'][at]:.0%}; mean NLPD {mine['nlpd_mean']['mean']:.2f} against "
        f"{thesis['nlpd_mean']['mean']:.2f}.",
        figures=[("calibration.png", "coverage against the nominal level, every method")])


def _few_demonstrations_sentence(s: dict) -> str:
    parts = []
    for m, entry in s["by_m"].items():
        calibrated = entry["methods"]["calibrated"]
        rate = calibrated["false_certainty"]
        parts.append(f"m = {m}: {calibrated['certified']['mean']:.0f} of {s['n_goals']} goals "
                     f"certified" + ("" if rate is None else f", {rate:.0%} of them failing"))
    thesis = [e["methods"]["thesis"]["false_certainty"] for e in s["by_m"].values()]
    worst = max((r for r in thesis if r is not None), default=None)
    return ("A 3-D reach with its goal as context, taught from m demonstrations: with the "
            "calibrated recipe (docs/calibration.md) the gate certified " + "; ".join(parts)
            + " (judged by the user's test against the teacher's ideal path)"
            + ("" if worst is None else f"; the thesis' model's gate, worst {worst:.0%}") + ".")


def _few_demonstrations_short(s: dict) -> str:
    """The fewest and the most demonstrations of the sweep in one sentence."""
    by_m = s["by_m"]

    def certified(m: str) -> str:
        calibrated = by_m[m]["methods"]["calibrated"]
        rate = calibrated["false_certainty"]
        return (f"{calibrated['certified']['mean']:.0f} of {s['n_goals']} goals from m = {m}"
                + ("" if rate is None else f" ({_pct(rate)} of them failing the user's test)"))

    ends = dict.fromkeys((min(by_m, key=int), max(by_m, key=int)))
    thesis = [e["methods"]["thesis"]["false_certainty"] for e in by_m.values()]
    worst = max((r for r in thesis if r is not None), default=None)
    return ("On a 3-D reach taught from m demonstrations, the calibrated gate certified "
            + " and ".join(certified(m) for m in ends)
            + ("" if worst is None else f"; of what the thesis' gate certified, up to "
               f"{_pct(worst)} failed") + ".")


def _few_demonstrations(s: dict) -> Finding:
    return Finding(
        "What few demonstrations can promise (beyond the thesis)",
        _few_demonstrations_sentence(s),
        figures=[("few_demonstrations.png", "path error and the gate's certainty against m")])


def _pick_and_place(s: dict) -> Finding:
    parts = []
    for name, entry in s["strategies"].items():
        rate = entry["success_rate"]
        items = entry["items_to_all_certain_ci"]
        parts.append(f"{name}: " + ("no pose certain" if rate is None else
                                    f"{rate:.0%} of {entry['executions']} certain executions "
                                    "succeeded")
                     + (f", every pose certain after {items['mean']:.1f} human items"
                        if items else ", not every pose certain")
                     + f" ({entry['seeds_all_certain']} of {len(s['seeds'])} seeds)")
    return Finding(
        "Pick and place on a simulated Panda (beyond the thesis)",
        f"A pose+gripper skill with the box's pose as context, {s['n_poses']} grid poses, "
        "success judged by the physics: " + "; ".join(parts) + ".",
        figures=[("pick_and_place_grasps.png", "the arm and the predicted grasps with their "
                  "bands"), ("pick_and_place_certain.png", "certain fraction against human "
                             "items")])


FINDINGS: dict[str, Callable[[dict], Finding]] = {
    "sine": _sine, "active-request": _active_request, "self-exploration": _self_exploration,
    "grid-exploration": _grid_exploration, "arm-refinement": _arm_refinement,
    "arm-exploration": _arm_exploration, "arm-joint-space": _arm_joint_space,
    "real-holdout": _real_holdout, "few-demonstrations": _few_demonstrations,
    "pick-and-place": _pick_and_place,
}


def _gate(summaries: dict[str, dict]) -> str | None:
    """The safety gate over every robot execution of the arm experiments."""
    speeds = []
    if "arm-refinement" in summaries:
        speeds.append(summaries["arm-refinement"]["modes"]["fixed"]["digest"]["speed"])
    if "arm-exploration" in summaries:
        speeds.append(summaries["arm-exploration"]["speed"])
    if "arm-joint-space" in summaries:
        speeds += [space["speed"] for space in summaries["arm-joint-space"]["spaces"].values()]
    if not speeds:
        return None
    total = sum(sp["executions"] for sp in speeds)
    above = sum(sp["above"] for sp in speeds)
    fast = sum(sp["above_full_speed"] for sp in speeds)
    return (f"**The safety gate (Alg. 1).** Of the {total} executions of the simulated arm, "
            f"{above} had an uncertainty at or above unc_max, and {fast} of those ran at full "
            "speed.")


def _first_findings(summaries: dict[str, dict]) -> list[str]:
    """The findings a user must know, one line each, from the summaries that were run."""
    lines = []
    arm = "arm-exploration" in summaries and _gate_rates(summaries["arm-exploration"])
    grid = "grid-exploration" in summaries and _gate_rates(summaries["grid-exploration"])
    if arm:
        lines.append("**The thesis' gate on the simulated arm.** "
                     + _gate_sentence(arm, "grid cells") + ".")
    elif grid:
        lines.append("**The thesis' gate on the 2-D grid.** " + _gate_sentence(grid, "goals")
                     + ".")
    if "real-holdout" in summaries:
        s = summaries["real-holdout"]
        at = s["levels"].index(0.95)
        mine, thesis = s["overall"]["calibrated"], s["overall"]["thesis (isotropic)"]
        lines.append("**The calibrated model on real demonstrations.** Its 95 % band covered "
                     f"{mine['coverage'][at]:.0%} of the held-out coordinates of "
                     f"{len(s['tasks'])} real Franka tasks, the thesis' model's "
                     f"{thesis['coverage'][at]:.0%}.")
    if "few-demonstrations" in summaries:
        lines.append("**What few demonstrations can promise.** "
                     + _few_demonstrations_short(summaries["few-demonstrations"]))
    gate = _gate(summaries)
    if gate:
        lines.append(gate)
    return [f"- {line}" for line in lines]


def overview(summaries: dict[str, dict]) -> list[str]:
    """Markdown lines of the one-minute overview.

    Parameters
    ----------
    summaries : dict
        ``{experiment name: its summary}`` (with ``"config"``), in report order; experiments
        that were not run are left out of the overview.

    Returns
    -------
    list of str
        The lines, from the section header on, ending with an empty line.
    """
    findings = {name: FINDINGS[name](summary) for name, summary in summaries.items()
                if name in FINDINGS}
    seeds = sorted({len(s["seeds"]) for s in summaries.values()})
    counts = (f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]} to {seeds[-1]}")
    lines = ["## In one minute", ""]
    first = _first_findings(summaries)
    if first:
        lines += ["**What to know first.**", "", *first, ""]
    lines += [f"Every experiment ran over {counts} seeds, where the thesis shows one run; the "
              "numbers are means over seeds (each experiment's report gives the 95 % intervals "
              "and the tables).", "", "**What was reproduced.**", ""]
    lines += [f"- **{f.title}.** {f.reproduced} ([report]({name}/report.md))"
              for name, f in findings.items()]
    lines += ["", "**Where we differ from the thesis, and why.**", ""]
    lines += [f"- **{f.title}.** {f.differs}" for f in findings.values() if f.differs]
    lines += ["", "**The figures that show it.**", ""]
    for name, f in findings.items():
        if f.figures:
            lines.append(f"- {f.title}: " + "; ".join(f"[{file}]({name}/{file}) ({what})"
                                                   for file, what in f.figures))
    return lines + [""]
