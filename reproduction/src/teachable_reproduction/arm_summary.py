"""Statistics over seeds of the simulated-arm experiments (what ``summary.json`` holds)."""

from __future__ import annotations

import numpy as np

from .arm_setup import FINE_GRID
from .common import curve_stats, floor_stats, mean_ci, refit_stats

__all__ = ["summarize", "strategy_stats", "certainty_curve"]

#: The thesis' Alg. 3 among the strategies compared.
THESIS = "self-exploration"


def summarize(runs: list[dict], config: dict) -> dict:
    """The summary of one arm experiment over its seeds' runs."""
    name = config["name"]
    if name == "arm-refinement":
        return _summarize_refinement(runs, config)
    if name == "arm-exploration":
        return _summarize_exploration(runs, config)
    return _summarize_joint_space(runs, config)


def _digest_stats(digests: list[dict]) -> dict:
    contexts = list(digests[0]["refinements"])
    return {
        "initially_uncertain": mean_ci([d["initially_uncertain"] for d in digests]),
        "refinements": {c: mean_ci([d["refinements"][c] for d in digests]) for c in contexts},
        "c3_first_contact": sum(d["c3_first_contact"] for d in digests),
        "c3_last_contact": sum(d["c3_last_contact"] for d in digests),
        "c3_contact_free_after": [d["c3_contact_free_after"] for d in digests],
        "final_goal_error": {c: mean_ci([d["final_goal_error"][c] for d in digests])
                             for c in contexts},
        "final_goal_error_max": {c: float(max(d["final_goal_error"][c] for d in digests))
                                 for c in contexts},
        "final_contacts": sum(d["final_contacts"] for d in digests),
        "speed": {k: sum(d["speed"][k] for d in digests) for k in digests[0]["speed"]},
        "seconds": mean_ci([d["seconds"] for d in digests]),
        "runs": len(digests),
    }


def _summarize_refinement(runs, config):
    executed = config["execute"]
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "unc_max": config["unc_max"], "modes": {}, "sensitivity": {}}
    for mode in runs[0]["modes"]:
        results = [r["modes"][mode] for r in runs]
        entry = {"digest": _digest_stats([r["digest"][mode] for r in runs])}
        length = max(len(res["states"]) for res in results)
        for key in ("rmse", "goal_error", "uncertainty"):
            entry[key] = {str(c + 1): curve_stats(
                [[float(s[key][c]) for s in res["states"]] for res in results], length)
                for c in range(len(results[0]["goals"]))}
        entry["iterations"] = mean_ci([len(res["states"]) for res in results])
        # uncertainty changes between consecutive iterations (at the executed contexts)
        rises, replacement_changes = [], []
        for res in results:
            unc = np.array([s["uncertainty"] for s in res["states"]])[:, executed]
            diffs = np.diff(unc, axis=0)
            rises.append(float(diffs.max()) if len(diffs) else 0.0)
            seen: set = set()
            for i, s in enumerate(res["states"][1:], start=1):
                if s["refined"] in seen:            # a replacement, not a new context
                    replacement_changes.append(float(np.max(np.abs(diffs[i - 1]))))
                seen.add(s["refined"])
        entry["largest_uncertainty_rise"] = mean_ci(rises)
        entry["largest_uncertainty_rise_max"] = float(max(rises))
        entry["runs_with_rise"] = int(sum(r > 1e-9 for r in rises))
        entry["replacement_uncertainty_change_max"] = (float(max(replacement_changes))
                                                       if replacement_changes else 0.0)
        entry["replacements"] = len(replacement_changes)
        entry["seconds"] = mean_ci([res["seconds"] for res in results])
        refits = [t for res in results for t in res["refit_seconds"]]
        if refits:
            entry["refit_seconds"] = mean_ci(refits)
            entry["refits_per_run"] = mean_ci([len(res["refit_seconds"]) for res in results])
            entry["refit_total_seconds"] = mean_ci([sum(res["refit_seconds"]) for res in results])
        final_kernels = [res["states"][-1]["kernel"] for res in results]
        entry["final_kernel"] = {k: mean_ci([fk[k] for fk in final_kernels])
                                 for k in final_kernels[0]}
        moves = {}
        for c in runs[0]["modes"][mode]["moves"]:
            m = [res["moves"][c] for res in results]
            moves[c] = {"goal_error_before": [mean_ci([x["goal_error_before"][g] for x in m])
                                              for g in range(len(m[0]["goal_error_before"]))],
                        "goal_error_after": [mean_ci([x["goal_error_after"][g] for x in m])
                                             for g in range(len(m[0]["goal_error_after"]))]}
        entry["moves"] = moves
        summary["modes"][mode] = entry
    for key in runs[0]["sensitivity"]:
        summary["sensitivity"][key] = _digest_stats([r["sensitivity"][key] for r in runs])
    points = [r["modes"]["fixed"].get("certainty") for r in runs]
    if all(points):
        summary["false_certainty"] = {
            p["after"]: {"rate": mean_ci([q[i]["rate"] for q in points
                                          if q[i]["rate"] is not None]),
                         **{k: int(sum(q[i][k] for q in points))
                            for k in ("tested", "failed", "end", "path", "length", "unsafe")},
                         "human_items": mean_ci([q[i]["human_items"] for q in points])}
            for i, p in enumerate(points[0])}
    summary["teacher_contacts"] = mean_ci([r["modes"]["fixed"]["teacher_contacts"]
                                           for r in runs])
    goals = np.asarray(runs[0]["modes"]["fixed"]["goals"])
    summary["nearest_demonstration"] = {
        str(c + 1): float(np.min(np.linalg.norm(goals[config["initial"]] - goals[c], axis=1)))
        for c in executed}
    return summary


def _summarize_exploration(runs, config):
    length = max(len(r["series"]["certain_fraction"]) for r in runs)
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "unc_max": config["unc_max"], "curves": {}}
    for key in ("certain_fraction", "rmse", "goal_error", "human_demonstrations",
                "explorations", "mean_uncertainty"):
        summary["curves"][key] = curve_stats([r["series"][key] for r in runs], length)
    for key in ("goal_error_certain", "rmse_certain", "length_ratio_certain"):
        curves = [[v for v in r["series"][key] if v is not None] for r in runs]
        if all(curves):
            summary["curves"][key] = curve_stats(curves, length)
    summary["speed"] = {k: sum(r["speed"][k] for r in runs) for k in runs[0]["speed"]}
    summary["area_never_fell"] = sum(r["area_never_fell"] for r in runs)
    summary["area_grew_every_iteration"] = sum(r["area_grew_every_iteration"] for r in runs)
    summary["growth_fraction"] = mean_ci([r["growth_fraction"] for r in runs])
    summary["grew_first_5"] = sum(r["grew_first_5"] for r in runs)
    summary["fine_area_never_fell"] = sum(r["fine_area_never_fell"] for r in runs)
    summary["fine_growth_fraction"] = mean_ci([r["fine_growth_fraction"] for r in runs])
    summary["fine_growth_streak"] = [r["fine_growth_streak"] for r in runs]
    summary["fine_grid"] = FINE_GRID
    summary["fine_area"] = {"initial": mean_ci([r["series"]["certain_area_fine"][0]
                                                for r in runs]),
                            "final": mean_ci([r["series"]["certain_area_fine"][-1]
                                              for r in runs])}
    degenerate = [r["seed"] for r in runs if r["series"]["length_ratio_certain"][-1] > 2]
    summary["degenerate_seeds"] = degenerate
    summary["iterations"] = mean_ci([len(r["series"]["certain_fraction"]) for r in runs])
    summary["humans_after_initial"] = mean_ci(
        [r["series"]["human_demonstrations"][-1] - config["n_initial"] for r in runs])
    summary["final_area"] = mean_ci([r["series"]["certain_fraction"][-1] for r in runs])
    summary["initial_area"] = mean_ci([r["series"]["certain_fraction"][0] for r in runs])
    summary["cells"] = {when: {key: np.mean([r["cells"][when][key] for r in runs], axis=0)
                               for key in ("rmse", "goal_error", "uncertainty")}
                        for when in ("first", "last")}
    summary["reach_error"] = mean_ci([row["goal_error"] for r in runs
                                      for row in r["executions"]])
    summary["seconds"] = mean_ci([r["seconds"] for r in runs])
    summary["strategies"] = strategy_stats(runs, config)
    if all("teacher_floor" in r for r in runs):
        summary["teacher_floor"] = floor_stats([r["teacher_floor"] for r in runs])
    if all("averaged_floor" in r for r in runs):
        summary["averaged_floor"] = {k: floor_stats([r["averaged_floor"][k] for r in runs])
                                     for k in runs[0]["averaged_floor"]}
    summary["sensitivity"] = {}
    for key in runs[0].get("sensitivity", {}):
        values = [r["sensitivity"][key] for r in runs]
        summary["sensitivity"][key] = {
            k: mean_ci([v[k] for v in values if v[k] is not None]) for k in values[0]}
    return summary


def _summarize_joint_space(runs, config):
    summary: dict = {"experiment": config["name"], "seeds": [r["seed"] for r in runs],
                     "spaces": {}, "refinement": {}}
    keys = ("goal_error", "joint_path_length", "joint_length_ratio", "ee_path_length",
            "path_rmse", "uncertainty", "weight_variance_ratio", "joint_reversals")
    for space in ("cartesian", "joint"):
        rows = [row for r in runs for row in r["spaces"][space]["rows"]]
        entry = {key: mean_ci([row[key] for row in rows]) for key in keys}
        certain = [row for row in rows if row["certain"]]
        entry["certain"] = {key: mean_ci([row[key] for row in certain]) for key in keys}
        entry["n_certain"] = len(certain)
        entry["goal_error_max"] = float(max(row["goal_error"] for row in rows))
        entry["pole_contacts"] = sum(row["pole_contact"] for row in rows)
        entry["table_contacts"] = sum(row["table_contact"] for row in rows)
        entry["joint_limit_violations"] = sum(row["joint_limit_violations"] > 0 for row in rows)
        entry["executions"] = len(rows)
        entry["speed"] = {k: sum(r["spaces"][space]["speed"][k] for r in runs)
                          for k in runs[0]["spaces"][space]["speed"]}
        entry["unc_max"] = runs[0]["spaces"][space]["unc_max"]
        summary["spaces"][space] = entry
        summary["refinement"][space] = _digest_stats([r["refinement"][space] for r in runs])
        summary["refinement"][space]["final_joint_path_length"] = mean_ci(
            [v for r in runs for v in r["refinement"][space]["final_joint_path_length"]])
    summary["reference_reversals"] = mean_ci([v for r in runs for v in r["reference_reversals"]])
    summary["reference_contacts"] = sum(r["reference_contacts"] for r in runs)
    summary["encoding_end_error"] = {
        space: mean_ci([v for r in runs for v in r["encoding_end_error"][space]])
        for space in ("cartesian", "joint")}
    same = [np.isclose(a["weight_variance_ratio"], b["weight_variance_ratio"], rtol=1e-6)
            for r in runs for a, b in zip(r["spaces"]["cartesian"]["rows"],
                                          r["spaces"]["joint"]["rows"], strict=True)]
    summary["same_normalised_variance"] = f"{sum(same)}/{len(same)}"
    return summary


def certainty_curve(points_per_run: list[list[dict]]) -> dict:
    """Mean and 95 % CI over runs of the false-certainty rate at every evaluated iteration (a
    run that stopped earlier keeps its last evaluation; a run with nothing certain is left
    out at that iteration)."""
    iterations = sorted({p["iteration"] for points in points_per_run for p in points})
    stats = []
    for t in iterations:
        rates = []
        for points in points_per_run:
            before = [p for p in points if p["iteration"] <= t]
            if before and before[-1]["rate"] is not None:
                rates.append(before[-1]["rate"])
        stats.append(mean_ci(rates))
    return {"iteration": iterations, "mean": [x["mean"] for x in stats],
            "low": [x["low"] for x in stats], "high": [x["high"] for x in stats],
            "n": [x["n"] for x in stats]}


def strategy_stats(runs: list[dict], config: dict) -> dict:
    """Per strategy compared (the thesis' Alg. 3 = the main run, active request alone, the
    variants): the false-certainty curve and the final state (rate, pooled failures per
    criterion, human items = demonstrations + refinements, grid path RMSE, path length ratio
    of the certain cells, learned executions with contacts or limit violations)."""
    names = [THESIS, *runs[0].get("strategies", {})]
    out = {}
    for name in names:
        digests = [r if name == THESIS else r["strategies"][name] for r in runs]
        if any("certainty" not in d for d in digests):
            continue
        finals = [d["certainty"][-1] for d in digests]
        series = [d["series"] for d in digests]
        humans = [s["human_demonstrations"][-1] + s["refinements"][-1] for s in series]
        pooled = {k: int(sum(f[k] for f in finals))
                  for k in ("tested", "failed", "end", "path", "length", "unsafe")}
        out[name] = {
            "false_certainty": certainty_curve([d["certainty"] for d in digests]),
            "final_false_certainty": mean_ci([f["rate"] for f in finals
                                              if f["rate"] is not None]),
            "final_pooled": {**pooled, "rate": pooled["failed"] / pooled["tested"]
                             if pooled["tested"] else None},
            "final_human_items": mean_ci(humans),
            "final_refinements": mean_ci([s["refinements"][-1] for s in series]),
            "final_rmse": mean_ci([s["rmse"][-1] for s in series]),
            "final_length_ratio_certain": mean_ci([s["length_ratio_certain"][-1]
                                                   for s in series
                                                   if s["length_ratio_certain"][-1] is not None]),
            "final_certain_fraction": mean_ci([s["certain_fraction"][-1] for s in series]),
            "all_certain": int(sum(s["certain_fraction"][-1] >= 1.0 for s in series)),
            "learned_unsafe": int(sum(d["learned_unsafe"] for d in digests)),
            "refused_explorations": int(sum(s["refused"][-1] for s in series)),
            "iterations": mean_ci([len(s["certain_fraction"]) for s in series]),
            "runs": len(digests)}
        if all("refit" in d for d in digests):      # hyperparameters fitted after every item
            out[name]["refit"] = refit_stats([d["refit"] for d in digests])
        gates = [d.get("unc_max", config["unc_max"]) for d in digests]
        if any(g != config["unc_max"] for g in gates):    # a variant with its own gate
            out[name]["unc_max"] = mean_ci(gates)
    return out

