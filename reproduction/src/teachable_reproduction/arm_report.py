"""Markdown reports of the simulated-arm experiments, our numbers beside the thesis'."""

from __future__ import annotations

import numpy as np

from .arm_certainty import certainty_report, refinement_certainty_report
from .drawing_report import fmt, fmt_rate

#: Thesis §4.2.1 / Fig. 4.6: refinements given per context (one run on Darias).
THESIS_REFINEMENTS = {"1": 0, "2": 2, "3": 5}


def cm_text(stat: dict | None, digits: int = 1) -> str:
    """A :func:`mean_ci` dictionary in metres, shown in centimetres."""
    if stat is None or stat.get("mean") is None:
        return "–"
    return fmt({k: 100 * stat[k] for k in ("mean", "low", "high")}, digits)


def _at(curve: dict, i: int, scale: float = 1.0, digits: int = 3,
        high: float = np.inf) -> str:
    i = min(i, len(curve["mean"]) - 1)
    return fmt({k: scale * curve[k][i] for k in ("mean", "low", "high")}, digits, high)


def seeds_text(summary: dict, config: dict) -> str:
    seeds = summary["seeds"]
    return (f"{len(seeds)} seed{'' if len(seeds) == 1 else 's'} ({seeds[0]}-{seeds[-1]})"
            + (" — quick form" if config.get("quick") else ""))


def skill_text(config: dict) -> str:
    s = config["skill"]
    return (f"Skill: {s['n_basis']} basis, {s['n_steps']} steps, ridge {s['ridge']:g}; "
            f"sigma_k^2 = {s['signal_variance']:g} m^2, l = {s['length_scale']:g} m, "
            f"sigma_s^2 = {s['noise']:g} m^2, sigma_ProMP^2 = {s['promp_noise']:g} m^2, prior "
            f"mean: {'data mean' if s['prior_mean'] == 'mean' else 'zero'} (uncertainty floor "
            "sqrt(3 sigma_ProMP^2) = "
            f"{np.sqrt(3 * s['promp_noise']):.3f}).")


def _speed_line(speed: dict, what: str = "robot executions") -> str:
    return (f"{speed['executions']} {what}: {speed['above']} had unc >= unc_max and "
            f"**{speed['above_full_speed']} of those ran at full speed**; "
            f"{speed['full_speed']} of the {speed['executions']} ran at full speed. Pole contacts "
            f"{speed['pole_contacts']}, table contacts {speed['table_contacts']}, executions "
            f"with joint-limit violations {speed['joint_limit_violations']}.")


# ------------------------------------------------------------------------------ refinement
def _refinement_checks(summary: dict, config: dict, d: dict, executed: list[str],
                       c3: str) -> list[str]:
    """The header and the table of what was checked."""
    runs = d["runs"]
    lines = [
        "## Refinement around a pole on the simulated KUKA iiwa (thesis §4.2.1, Table 4.6, "
        "Fig. 4.6-4.10)", "",
        f"{seeds_text(summary, config)}; unc_max = {config['unc_max']}, slow speed "
        f"{config['slow_speed']}, at most {config['max_refinements']} refinements per context. "
        + skill_text(config) + f" Kinesthetic teacher: imperfection "
        f"{config['teacher'].get('imperfection')}, correction gain "
        f"{config['teacher'].get('correction_gain')}; goal marks jittered by "
        f"{config.get('goal_jitter', 0)} m per seed. Demonstrated first: goals "
        f"{', '.join(str(i + 1) for i in config['initial'])}; executed and refined in turn: "
        f"contexts {', '.join(executed)}. Units: metres (cm where marked).", "",
        "| checked | measured |", "|---|---|",
        f"| context {c3}'s first execution touches the pole | {d['c3_first_contact']}/{runs} "
        "seeds |",
        f"| refinements until context {c3} runs contact-free | "
        f"{', '.join('–' if v is None else str(v) for v in d['c3_contact_free_after'])} "
        "(per seed) |",
        f"| context {c3}'s last execution touches the pole | {d['c3_last_contact']}/{runs} "
        "seeds |",
        f"| pole contacts in the final executions of contexts {', '.join(executed)} | "
        f"{d['final_contacts']} of {runs * len(executed)} |",
    ]
    for c in executed:
        worst = 100 * d["final_goal_error_max"][c]
        lines.append(f"| final execution of context {c}: goal error [cm] | "
                     f"{cm_text(d['final_goal_error'][c])} (max {worst:.1f}) |")
    lines += [f"| executions with unc >= unc_max / of those at full speed | "
              f"{d['speed']['above']} / **{d['speed']['above_full_speed']}** |", ""]
    return lines


def _refinement_tables(config: dict, fixed: dict, d: dict, executed: list[str]) -> list[str]:
    """Refinements per context against the thesis, and RMSE and unc per iteration."""
    lines = ["Refinements given per context (thesis: one run on Darias):", "",
              "| context | thesis | ours: mean [95% CI] |", "|---|---|---|"]
    for c in executed:
        lines.append(f"| {c} | {THESIS_REFINEMENTS.get(c, '–')} | "
                     f"{fmt(d['refinements'][c], 2)} |")
    lines += ["", f"Contexts uncertain (unc >= {config['unc_max']}) after the 3 initial "
              f"demonstrations: {fmt(d['initially_uncertain'], 2)} of {len(executed)}.", "",
              "Path RMSE [cm] and uncertainty per context and iteration (fixed hyperparameters; "
              "a run that ended keeps its last value):", "",
              "| iteration | " + " | ".join(f"RMSE {c}" for c in executed) + " | "
              + " | ".join(f"unc {c}" for c in executed) + " |",
              "|---" * (1 + 2 * len(executed)) + "|"]
    n = len(fixed["rmse"][executed[0]]["mean"])
    for i in sorted({0, 1, 2, 4, 6, 8, 10, 12, n - 1} & set(range(n))):
        lines.append(f"| {i + 1} | " + " | ".join(
            _at(fixed["rmse"][c], i, 100, 1) for c in executed) + " | " + " | ".join(
            _at(fixed["uncertainty"][c], i, 1, 3) for c in executed) + " |")
    return lines


def _refinement_moves(fixed: dict, executed: list[str]) -> list[str]:
    """How refining one context moved the others' goal errors."""
    lines = ["", "**How refining one context moves the others** (goal error of the predicted "
              "end point [cm], before the first and after the last refinement of a context):",
              "", "| refined | " + " | ".join(f"context {c}" for c in executed) + " |",
              "|---" * (1 + len(executed)) + "|"]
    for c, m in fixed["moves"].items():
        cells = [f"{100 * m['goal_error_before'][int(o) - 1]['mean']:.1f} → "
                 f"{100 * m['goal_error_after'][int(o) - 1]['mean']:.1f}" for o in executed]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def _refit_comparison(summary: dict, fixed: dict, d: dict, executed: list[str],
                      c3: str) -> list[str]:
    """Fixed against re-fitted hyperparameters."""
    lines = ["", "**Fixed vs re-fitted hyperparameters** (with fixed hyperparameters a GP's "
              "posterior variance depends only on the contexts, never on the trajectories; "
              "the thesis' Fig. 4.9 shows it rising after refinements):", "",
              "| | fixed | re-fitted after every item |", "|---|---|---|"]
    refit = summary["modes"].get("refit")
    if refit is not None:
        r = refit["digest"]
        lines += [
            f"| largest change of unc (contexts {', '.join(executed)}) caused by a replacement "
            f"| {fixed['replacement_uncertainty_change_max']:.2e} "
            f"({fixed['replacements']} replacements) | "
            f"{refit['replacement_uncertainty_change_max']:.3f} |",
            f"| largest rise of unc from one iteration to the next | "
            f"{fixed['largest_uncertainty_rise_max']:.2e} | "
            f"{refit['largest_uncertainty_rise_max']:.3f} (seeds with a rise: "
            f"{refit['runs_with_rise']}/{r['runs']}) |",
            f"| refinements per context ({', '.join(executed)}) | "
            + ", ".join(f"{d['refinements'][c]['mean']:.1f}" for c in executed) + " | "
            + ", ".join(f"{r['refinements'][c]['mean']:.1f}" for c in executed) + " |",
            f"| executions above unc_max / at full speed | {d['speed']['above']} / "
            f"{d['speed']['above_full_speed']} | {r['speed']['above']} / "
            f"{r['speed']['above_full_speed']} |",
            f"| final goal error, context {c3} [cm] | {cm_text(d['final_goal_error'][c3])} | "
            f"{cm_text(r['final_goal_error'][c3])} |",
            "| final kernel: sigma_k^2, l [m], sigma_s^2 | "
            + ", ".join(f"{fixed['final_kernel'][k]['mean']:.3g}"
                        for k in ("signal_variance", "length_scale", "noise")) + " | "
            + ", ".join(f"{refit['final_kernel'][k]['mean']:.3g}"
                        for k in ("signal_variance", "length_scale", "noise")) + " |",
            f"| time per refit (L-BFGS on the log marginal likelihood) | – | "
            f"{1e3 * refit['refit_seconds']['mean']:.1f} ms "
            f"({refit['refits_per_run']['mean']:.1f} refits, "
            f"{refit['refit_total_seconds']['mean']:.2f} s per run) |",
            f"| wall time per run (simulation included) | {fixed['seconds']['mean']:.1f} s | "
            f"{refit['seconds']['mean']:.1f} s |"]
    return lines


def _refinement_sensitivity(summary: dict, executed: list[str], c3: str) -> list[str]:
    """The sensitivity table (empty without sensitivity runs)."""
    lines = []
    if summary["sensitivity"]:
        lines += ["", "**Sensitivity** (the thresholds mean what they mean only for the chosen "
                  "sigma_k, l, sigma_ProMP; l in m):", "",
                  "| variant | contexts uncertain after 3 demos | refinements "
                  + ", ".join(executed) + f" | context {c3} first contact | last contact | "
                  f"final goal error {c3} [cm] | above unc_max / at full speed |",
                  "|---|---|---|---|---|---|---|"]
        for key, s in summary["sensitivity"].items():
            lines.append(
                f"| {key} | {fmt(s['initially_uncertain'], 1)} | "
                + ", ".join(f"{s['refinements'][c]['mean']:.1f}" for c in executed)
                + f" | {s['c3_first_contact']}/{s['runs']} | {s['c3_last_contact']}/{s['runs']} "
                f"| {cm_text(s['final_goal_error'][c3])} | {s['speed']['above']} / "
                f"{s['speed']['above_full_speed']} |")
    return lines


def report_refinement(summary: dict, config: dict) -> str:
    fixed = summary["modes"]["fixed"]
    d = fixed["digest"]
    executed = [str(c + 1) for c in config["execute"]]
    c3 = executed[-1]
    lines = _refinement_checks(summary, config, d, executed, c3)
    lines += _refinement_tables(config, fixed, d, executed)
    lines += _refinement_moves(fixed, executed)
    lines += _refit_comparison(summary, fixed, d, executed, c3)
    lines += _refinement_sensitivity(summary, executed, c3)
    lines += ["", "Speed gate: " + _speed_line(d["speed"], "robot executions (refinement loop "
              "and the final checks, fixed hyperparameters)") + " Pole contacts while the "
              f"teacher moved the arm (demonstrations and refinements): "
              f"{summary['teacher_contacts']['mean']:.2f} per run.", "",
              _refinement_reading(summary, config), "",
              "Figures: `camera_scene.png`, `camera_c3_contact.png`, `camera_c3_refined.png` "
              "(PyBullet TinyRenderer), `predictions_3d.png` (Fig. 4.7), `refinement_c3.png` "
              "(Fig. 4.8), `uncertainty.png` (Fig. 4.9), `rmse_per_context.png` (Fig. 4.10); "
              "`states.csv`, `executions.csv`, `sensitivity.csv`.", ""]
    lines += refinement_certainty_report(summary)
    return "\n".join(lines)


def _span(values: list) -> str:
    known = [v for v in values if v is not None]
    if not known:
        return "no"
    low, high = min(known), max(known)
    text = f"{low}" if low == high else f"{low}-{high}"
    missing = len(values) - len(known)
    return text + (f" (never in {missing} seeds)" if missing else "")


def _refinement_reading(summary: dict, config: dict) -> str:
    fixed = summary["modes"]["fixed"]
    d = fixed["digest"]
    executed = [str(c + 1) for c in config["execute"]]
    c3 = executed[-1]
    text = (f"**Reading.** The predictions that three demonstrations and the refinements of the "
            f"other contexts give for context {c3} pass the pole's side: the first execution "
            f"touched it in {d['c3_first_contact']} of {d['runs']} seeds. The teacher's "
            "corrections guide the arm round the pole; executions were contact-free after "
            f"{_span(d['c3_contact_free_after'])} refinements, and "
            f"{fmt(d['refinements'][c3], 1)} refinements brought context {c3} within the "
            "teacher's tolerance (thesis: 5). Context 1 needed "
            f"{d['refinements'][executed[0]]['mean']:.1f} refinements where the thesis needed "
            f"none: it lies {100 * summary['nearest_demonstration'][executed[0]]:.0f} cm from "
            "the nearest demonstration (seed 0), and the simulated teacher accepts only paths "
            f"within {100 * config['teacher']['tolerance']:.1f} cm RMSE of its own. Contexts "
            f"{', '.join(executed[:-1])} still reach their goals at the end (final goal errors "
            + ", ".join(f"{cm_text(d['final_goal_error'][c])} cm" for c in executed[:-1])
            + "). The goal error of a refined context levels off near 1 cm rather than 0: the "
            "thesis' ridge factor 0.01 on absolute positions pulls the encoded end point towards "
            "the robot base (by 5 mm for the teacher's own paths, measured in arm-joint-space), "
            "and a correction that goes 60 % of the way only partly undoes it. With fixed "
            "hyperparameters a refinement of a context that already has "
            "data changes the predictions but leaves every uncertainty exactly as it was (the "
            "largest change was "
            f"{fixed['replacement_uncertainty_change_max']:.1e}); with hyperparameters "
            "re-fitted by marginal likelihood after every item, ")
    refit = summary["modes"].get("refit")
    return text if refit is None else text + (
        f"the uncertainty rose from one iteration to the next in {refit['runs_with_rise']} of "
        f"{refit['digest']['runs']} seeds (by up to {refit['largest_uncertainty_rise_max']:.3f}), "
        f"as the thesis reports in Fig. 4.7/4.9, at a cost of "
        f"{1e3 * refit['refit_seconds']['mean']:.0f} ms per refit (O(m^3) per optimiser step).")


# ------------------------------------------------------------------------------ exploration
def _exploration_checks(summary: dict, config: dict) -> list[str]:
    """The header and the table of what was checked."""
    n = config["grid_size"]
    lines = [
        f"## Self-exploration of a {n} x {n} table grid on the simulated KUKA iiwa (thesis "
        "§4.2.2, Table 4.7, Fig. 4.11-4.13)", "",
        f"{seeds_text(summary, config)}; unc_max = {config['unc_max']}, {config['n_initial']} "
        f"initial kinesthetic demonstrations at random table positions, at most "
        f"{config['max_iterations']} iterations, stopping when "
        f"{'every' if config['stopping'] == 'all' else 'the mean'} cell is below unc_max. "
        + skill_text(config) + " No pole in this scene.", "",
        "| checked | measured |", "|---|---|",
        f"| certain area after the initial demos → at the end | "
        f"{fmt_rate(summary['initial_area'])} → {fmt_rate(summary['final_area'])} |",
        f"| seeds whose certain area never fell / grew at every iteration | "
        f"{summary['area_never_fell']}/{len(summary['seeds'])} / "
        f"{summary['area_grew_every_iteration']}/{len(summary['seeds'])} |",
        f"| iterations after which the certain cells grew (the others: unchanged) | "
        f"{fmt(summary['growth_fraction'], 2)}; it grew at each of the first 5 in "
        f"{summary['grew_first_5']}/{len(summary['seeds'])} seeds |",
        "| certain *area* (fraction of the grid region below unc_max, on a "
        f"{summary['fine_grid']} x {summary['fine_grid']} grid): after the initial demos → at "
        f"the end | {fmt_rate(summary['fine_area']['initial'])} → "
        f"{fmt_rate(summary['fine_area']['final'])} |",
        "| the certain area grew at every iteration from the start for this many iterations "
        "(per seed) | " + ", ".join(str(k) for k in summary["fine_growth_streak"]) + " |",
        f"| iterations after which the certain area grew; seeds in which it never fell | "
        f"{fmt(summary['fine_growth_fraction'], 2)}; "
        f"{summary['fine_area_never_fell']}/{len(summary['seeds'])} |",
        f"| human demonstrations beyond the initial {config['n_initial']} | "
        f"{fmt(summary['humans_after_initial'], 2)} |",
        f"| iterations | {fmt(summary['iterations'], 1)} |",
        f"| executions with unc >= unc_max / of those at full speed | "
        f"{summary['speed']['above']} / **{summary['speed']['above_full_speed']}** |",
        f"| distance from an explored cell to where its execution ended [cm] | "
        f"{cm_text(summary['reach_error'])} |"]
    return lines


def _exploration_curves(c: dict) -> list[str]:
    """Certain area, errors and human demonstrations at chosen iterations."""
    lines = ["", "| iteration | certain area | grid path RMSE [cm] | end point error, all "
             "cells [cm] | end point error, certain cells [cm] | human demos |",
             "|---|---|---|---|---|---|"]
    length = len(c["certain_fraction"]["mean"])
    for i in sorted({0, 1, 2, 3, 4, 5, 9, 14, 19, 29, 39, length - 1} & set(range(length))):
        certain = (_at(c["goal_error_certain"], i, 100, 1) if "goal_error_certain" in c
                   else "–")
        lines.append(f"| {i + 1} | {_at(c['certain_fraction'], i, high=1.0)} | "
                     f"{_at(c['rmse'], i, 100, 1)} | {_at(c['goal_error'], i, 100, 1)} | "
                     f"{certain} | {_at(c['human_demonstrations'], i, 1, 2)} |")
    return lines


def _exploration_sensitivity(summary: dict, config: dict) -> list[str]:
    """The sensitivity table (empty without sensitivity runs)."""
    lines = []
    if summary["sensitivity"]:
        lines += ["", "**Sensitivity** (runs of at most "
                  f"{config['sensitivity'].get('max_iterations')} iterations, the clean and "
                  f"exploration-rule variants {config['max_iterations']}; l in m, sigma_s^2 in "
                  "m^2; the exploration rule `certain-area` (beyond the thesis) executes the cell "
                  "below the trigger whose sample would make the most uncertain cells certain, "
                  "known in closed form before the execution):", "",
                  "| variant | certain cells after 3 demos | at the end | iterations with growth "
                  "(cells; area) |"
                  " human demos beyond 3 |"
                  " end point error, certain cells [cm] | grid path RMSE [cm] | path length / "
                  "teacher's | table contacts | executions with limit violations |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for key, s in summary["sensitivity"].items():
            growth = (f"{fmt(s['growth_fraction'], 2)} (area: "
                      f"{fmt(s['fine_growth_fraction'], 2)})" if "fine_growth_fraction" in s
                      else "–")
            lines.append(f"| {key} | {fmt_rate(s['initial_area'])} | {fmt_rate(s['final_area'])} | "
                         f"{growth} | {fmt(s['humans'], 2)} | {cm_text(s['goal_error_certain'])} | "
                         f"{cm_text(s['rmse'])} | {fmt(s['length_ratio_certain'], 2)} | "
                         f"{s['table_contacts']['mean']:.1f} per run | "
                         f"{s['joint_limit_violations']['mean']:.1f} per run |")
    return lines


def _exploration_reading(summary: dict, config: dict) -> list[str]:
    """The speed gate, the reading and the figures."""
    c = summary["curves"]
    ratio = c.get("length_ratio_certain")
    error = c["goal_error"]["mean"]
    certain_error = c.get("goal_error_certain", {}).get("mean")
    rmse = c["rmse"]["mean"]
    return ["", "Speed gate: " + _speed_line(summary["speed"], "self-exploration "
                                               "executions"), "",
              f"**Reading.** Every execution is the mean prediction of the most uncertain cell "
              f"still below the trigger (Alg. 3), so nothing at or above unc_max ran. The "
              f"certain area went from {summary['initial_area']['mean']:.0%} to "
              f"{summary['final_area']['mean']:.0%} with "
              f"{summary['humans_after_initial']['mean']:.2f} human demonstrations after the "
              f"first {config['n_initial']}. Measured as an area (a {summary['fine_grid']} x "
              f"{summary['fine_grid']} grid over the region) rather than in cells, it grew at "
              f"every one of the first {min(summary['fine_growth_streak'])} iterations in every "
              "seed; it stalls later, when the cells still below the trigger lie inside the "
              "certain region and executing them moves no frontier. The end-point error over "
              "all cells went from "
              f"{100 * error[0]:.1f} to {100 * error[-1]:.1f} cm"
              + (f" (certain cells: {100 * certain_error[0]:.1f} to "
                 f"{100 * certain_error[-1]:.1f} cm)" if certain_error else "")
              + f", the grid path RMSE from {100 * rmse[0]:.1f} to {100 * rmse[-1]:.1f} cm. "
              "Executions near the edge of the certain area end centimetres away from the cell "
              "they were meant for (table above); the sample is learned where it really ended, "
              "which is what makes self-exploration a supervised problem (§3.3). The explored "
              "paths are the robot's own predictions, not the teacher's paths"
              + (f"; at the end the predicted paths of certain cells are {ratio['mean'][-1]:.2f} "
                 "times as long as the teacher's" if ratio else "")
              + " (thesis §4.2.2: convoluted self-explored trajectories). "
              + _degenerate_text(summary, config), "",
              "Figures: `curves.png`, `certainty_maps.png` (Fig. 4.13), `grid_rmse.png` "
              "(Fig. 4.12), `predictions_3d.png`, `camera_explored.png`; `runs.csv`, "
              "`executions.csv`, `grid_cells.csv`.", ""]




def report_exploration(summary: dict, config: dict) -> str:
    lines = _exploration_checks(summary, config)
    lines += _exploration_curves(summary["curves"])
    lines += _exploration_sensitivity(summary, config)
    lines += _exploration_reading(summary, config)
    lines += certainty_report(summary, config)
    return "\n".join(lines)


def _degenerate_text(summary: dict, config: dict) -> str:
    bad = summary["degenerate_seeds"]
    text = (f"In {len(bad)} of {len(summary['seeds'])} seeds"
            + (f" ({', '.join(str(b) for b in bad)})" if bad else "")
            + " the predicted paths of certain cells ended more than twice as long as the "
            "teacher's: Alg. 3 learns every execution, including those that hit the table or "
            "pushed joints to their limits, and such samples make the next predictions worse.")
    clean = summary["sensitivity"].get("learn only clean executions")
    if clean:
        text += (" Learning only from executions without contacts or limit violations (beyond "
                 f"the thesis; same {config['max_iterations']} iterations) gave a final path "
                 f"length ratio of {fmt(clean['length_ratio_certain'], 2)}, a grid path RMSE of "
                 f"{cm_text(clean['rmse'])} cm and a certain area of "
                 f"{fmt_rate(clean['final_area'])} "
                 "(sensitivity table).")
    return text
