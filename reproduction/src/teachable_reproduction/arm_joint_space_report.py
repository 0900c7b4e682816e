"""The report of ``arm-joint-space``: the same demonstrations learned as end-effector paths and
as joint paths, side by side."""

from __future__ import annotations

from .arm_report import cm_text, seeds_text, skill_text
from .drawing_report import fmt

__all__ = ["report_joint_space"]


def _joint_space_test_rows(summary: dict) -> list[tuple[str, str, str]]:
    """(what, Cartesian, joint space) of the test executions."""
    cart, joint = summary["spaces"]["cartesian"], summary["spaces"]["joint"]
    cc, jc = cart["certain"], joint["certain"]
    return [("goal error, all tests [cm]", cm_text(cart["goal_error"]),
             cm_text(joint["goal_error"])),
            (f"goal error, certain tests [cm] ({cart['n_certain']} / {joint['n_certain']} "
             "tests)", cm_text(cc["goal_error"]), cm_text(jc["goal_error"])),
            ("goal error, worst [cm]", f"{100 * cart['goal_error_max']:.1f}",
             f"{100 * joint['goal_error_max']:.1f}"),
            ("EE path RMSE vs the teacher, certain tests [cm]", cm_text(cc["path_rmse"]),
             cm_text(jc["path_rmse"])),
            ("joint path length, certain tests [rad]", fmt(cc["joint_path_length"], 2),
             fmt(jc["joint_path_length"], 2)),
            ("joint path length / teacher's (IK of its own path), certain tests",
             fmt(cc["joint_length_ratio"], 2), fmt(jc["joint_length_ratio"], 2)),
            ("joint direction reversals per execution, certain tests (teacher's: "
             f"{summary['reference_reversals']['mean']:.1f})", fmt(cc["joint_reversals"], 1),
             fmt(jc["joint_reversals"], 1)),
            (f"pole contacts (the teacher's own paths: {summary['reference_contacts']})",
             f"{cart['pole_contacts']}/{cart['executions']}",
             f"{joint['pole_contacts']}/{joint['executions']}"),
            ("table contacts", f"{cart['table_contacts']}/{cart['executions']}",
             f"{joint['table_contacts']}/{joint['executions']}"),
            ("executions with joint-limit violations", str(cart["joint_limit_violations"]),
             str(joint["joint_limit_violations"])),
            ("unc, all tests (own units, own unc_max)", f"{fmt(cart['uncertainty'])} (unc_max "
             f"{cart['unc_max']:.3f})", f"{fmt(joint['uncertainty'])} (unc_max "
             f"{joint['unc_max']:.3f})"),
            ("s^2(c) / sigma_k^2", fmt(cart["weight_variance_ratio"]),
             fmt(joint["weight_variance_ratio"])),
            ("above unc_max / at full speed", f"{cart['speed']['above']} / "
             f"{cart['speed']['above_full_speed']}", f"{joint['speed']['above']} / "
             f"{joint['speed']['above_full_speed']}")]


def _joint_space_refinement_rows(summary: dict, executed: list[str],
                                  c3: str) -> list[tuple[str, str, str]]:
    """(what, Cartesian, joint space) of the refinement protocol."""
    rc, rj = summary["refinement"]["cartesian"], summary["refinement"]["joint"]
    return [(f"refinement protocol: refinements for contexts {', '.join(executed)}",
              ", ".join(f"{rc['refinements'][c]['mean']:.1f}" for c in executed),
              ", ".join(f"{rj['refinements'][c]['mean']:.1f}" for c in executed)),
             (f"refinement: context {c3} first / last execution touches the pole",
              f"{rc['c3_first_contact']}/{rc['runs']} / {rc['c3_last_contact']}/{rc['runs']}",
              f"{rj['c3_first_contact']}/{rj['runs']} / {rj['c3_last_contact']}/{rj['runs']}"),
             (f"refinement: final goal error, context {c3} [cm]",
              cm_text(rc["final_goal_error"][c3]), cm_text(rj["final_goal_error"][c3])),
             ("refinement: joint path length of the final executions [rad]",
              fmt(rc["final_joint_path_length"], 2), fmt(rj["final_joint_path_length"], 2)),
             ("refinement: above unc_max / at full speed",
              f"{rc['speed']['above']} / {rc['speed']['above_full_speed']}",
              f"{rj['speed']['above']} / {rj['speed']['above_full_speed']}")]


def report_joint_space(summary: dict, config: dict) -> str:
    executed = [str(c + 1) for c in config["execute"]]
    c3 = executed[-1]
    rows = _joint_space_test_rows(summary) + _joint_space_refinement_rows(summary, executed, c3)
    lines = [
        "## Learning in joint space vs Cartesian space (beyond the thesis: its §5)", "",
        f"{seeds_text(summary, config)}. The same kinesthetic demonstrations (goals "
        f"{', '.join(str(i + 1) for i in config['initial'])} and {config['n_train_extra']} "
        "random table positions) are recorded by the arm as EE paths and as joint paths; one "
        "skill learns each. Test: contexts "
        f"{', '.join(executed)} and {config['n_test']} random table positions per seed, each "
        "executed once (Cartesian: IK + position control; joint: position control directly; "
        "slowly where unc >= unc_max). " + skill_text(config) + " Joint space: sigma_k, "
        f"sigma_s, sigma_ProMP scaled by {config.get('joint_scale', 2.0)} rad/m and unc_max by "
        f"{config.get('joint_scale', 2.0)} * sqrt(7/3), so both spaces gate alike.", "",
        "| | Cartesian (EE, IK) | joint space (7-D) |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    lines += _joint_space_reading(summary, config, executed)
    return "\n".join(lines)


def _joint_space_reading(summary: dict, config: dict, executed: list[str]) -> list[str]:
    """The reading of the comparison and the figures."""
    cc, jc = (summary["spaces"][k]["certain"] for k in ("cartesian", "joint"))
    rc, rj = summary["refinement"]["cartesian"], summary["refinement"]["joint"]

    def compare(key: str, what: str) -> str:
        a, b = cc[key]["mean"], jc[key]["mean"]
        if abs(a - b) <= 0.1 * max(abs(a), abs(b)):
            return f"both skills {what} about equally"
        return f"the {'Cartesian' if a < b else 'joint-space'} skill {what} less"

    return ["", f"**Reading.** The normalised posterior variances were identical in "
              f"{summary['same_normalised_variance']} test executions: with fixed "
              "hyperparameters and one length scale the uncertainty depends only on the "
              "contexts, so the two representations differ in what they predict, not in how "
              "certain they are, and the gate treats both alike. On the certain tests "
              f"{compare('goal_error', 'missed the goals')} (Cartesian "
              f"{cm_text(cc['goal_error'])} vs joint {cm_text(jc['goal_error'])} cm) and "
              f"{compare('joint_path_length', 'moved the joints')} "
              f"({cc['joint_path_length']['mean']:.2f} vs {jc['joint_path_length']['mean']:.2f} "
              "rad; the teacher's own path through IK is the reference of the ratio row). In "
              "joint space the GP averages joint angles, so between demonstrations the end "
              "point follows forward kinematics of an average rather than an average of end "
              f"points. In the refinement protocol the joint-space skill needed "
              + ", ".join(f"{rj['refinements'][c]['mean']:.1f}" for c in executed)
              + " refinements (Cartesian: "
              + ", ".join(f"{rc['refinements'][c]['mean']:.1f}" for c in executed)
              + f", at most {config['max_refinements']}): the ridge factor 0.01 shrinks the "
              "encoded values towards zero, which moves the end point of the teacher's own "
              f"paths by {cm_text(summary['encoding_end_error']['joint'])} cm when joint angles "
              f"are encoded and by {cm_text(summary['encoding_end_error']['cartesian'])} cm when "
              "EE positions are; a correction that goes 60 % of the way leaves about 1/0.6 of "
              "that bias, against the teacher's tolerance of "
              f"{100 * config['teacher']['goal_tolerance']:.1f} cm. "
              "PyBullet's null-space IK (rest poses) keeps the Cartesian skill's joint "
              "paths close to the teacher's, so this simulation shows less of the convoluted "
              "joint motion the thesis saw on Darias.",
              "", "Figures: `comparison.png`, `joints.png`, `paths_3d.png`; `executions.csv`.",
              ""]
