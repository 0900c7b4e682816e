"""``teachable reproduce`` writes ``REPORT.md``: it opens with the one-minute overview (what was
reproduced, where it differs, the figures), every number of which comes from the summaries, every
link of which exists, and it speaks to users only."""

import json
import re

import pytest

import teachable_reproduction.cli as experiments_cli
from teachable.cli import main
from teachable_reproduction import experiment_names

#: Words that belong to the project's own work, not to a user's report.
INTERNAL = re.compile(r"issue asks|THESIS-NOTES|the issue|the lead|\bbrief\b", re.IGNORECASE)
TWO_D = ["sine", "active-request", "self-exploration", "grid-exploration"]


def check_report(out, names):
    report = (out / "REPORT.md").read_text()
    assert report.startswith("# teachable: reproduction of the thesis' experiments\n")
    opening = report.split("## The experiments", 1)[0]
    assert "## In one minute" in opening
    # the findings a user must know come first: within the first screen's opening lines
    first = report.splitlines()[:12]
    assert "**What to know first.**" in first
    assert sum(line.startswith("- **") for line in first) >= 1
    assert "None" not in report                          # no Python None in prose or tables
    for header in ("**What was reproduced.**", "**Where we differ from the thesis, and why.**",
                   "**The figures that show it.**"):
        assert header in opening
    # one screen: ten experiments, a line each for what was reproduced and for its figures
    assert len(opening.splitlines()) <= 52, "the overview must stay short"
    links = re.findall(r"\]\(([^)]+)\)", report)
    assert {f"{n}/report.md" for n in names} <= set(links)
    for link in links:                                   # every report and figure exists
        assert (out / link).is_file(), link
    for name in names:
        assert f"({name}/report.md)" in opening
        assert any(link.startswith(f"{name}/") and link.endswith(".png") for link in links)
    assert not INTERNAL.search(report), INTERNAL.search(report)
    return report, opening


def test_reproduce_opens_with_the_overview(tmp_path, monkeypatch):
    monkeypatch.setattr(experiments_cli, "experiment_names", lambda: TWO_D)
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress",
                 "--jobs", "1"]) == 0
    report, opening = check_report(tmp_path, TWO_D)
    summary = json.loads((tmp_path / "active-request" / "summary.json").read_text())
    it = summary["strategies"]["max-uncertainty"]["iterations_to_certain"]["mean"]
    rnd = summary["strategies"]["random"]["iterations_to_certain"]["mean"]
    assert f"certain after {it:.2f} iterations, a random choice after {rnd:.2f}" in opening
    grid = json.loads((tmp_path / "grid-exploration" / "summary.json").read_text())
    area = grid["strategies"]["self-exploration"]["certain_fraction"]["mean"]
    assert f"grow from {area[0]:.0%} to {area[-1]:.0%}" in opening
    assert "safety gate" not in opening                   # no arm experiment ran
    # the 2-D grid's gate is the first finding when the arm did not run, from its summary
    rates = grid["strategies"]["self-exploration"]["false_certainty"]["mean"][0]
    assert report.splitlines()[6].startswith("- **The thesis' gate on the 2-D grid.**")
    assert f"{rates:.0%}" in report.splitlines()[6] or f"{rates:.1%}" in report.splitlines()[6]


@pytest.mark.slow
def test_reproduce_quick_with_the_arm(quick_reproduction):
    tmp_path = quick_reproduction          # the suite's one `reproduce --quick` (every experiment)
    names = experiment_names()
    report, opening = check_report(tmp_path, names)
    # The gate's line adds up every arm execution of the summaries.
    speeds = [json.loads((tmp_path / "arm-exploration" / "summary.json").read_text())["speed"]]
    refinement = json.loads((tmp_path / "arm-refinement" / "summary.json").read_text())
    speeds.append(refinement["modes"]["fixed"]["digest"]["speed"])
    joint = json.loads((tmp_path / "arm-joint-space" / "summary.json").read_text())
    speeds += [space["speed"] for space in joint["spaces"].values()]
    total, above = (sum(s[k] for s in speeds) for k in ("executions", "above"))
    assert (f"Of the {total} executions of the simulated arm, {above} had an uncertainty at "
            "or above unc_max, and 0 of those ran at full speed.") in opening


def test_report_intervals_stay_in_the_quantitys_range():
    from teachable_reproduction.common import format_interval
    from teachable_reproduction.drawing_report import fmt, fmt_rate

    rate = {"mean": 0.05, "low": -0.038, "high": 1.138}
    assert fmt(rate) == "0.050 [0.000, 1.138]"           # non-negative
    assert fmt_rate(rate) == "0.050 [0.000, 1.000]"      # a rate: within [0, 1]
    assert format_interval({"mean": -0.25, "low": -9.78, "high": 9.28}, 2, -1.0, 1.0) \
        == "-0.25 [-1.00, 1.00]"                          # a correlation
    assert fmt(None) == fmt({"mean": None}) == "–"


def test_figures_name_at_most_six_strategies():
    from teachable_reproduction.tradeoff import MAX_LABELLED, labelled_strategies

    names = ["self-exploration", "active-request", "self-exploration, through-goal",
             *[f"variant {k}" for k in range(16)]]
    named = labelled_strategies(names, front=["variant 3", "variant 7", "variant 9",
                                              "variant 11"])
    assert len(named) == MAX_LABELLED == 6
    assert named[:3] == ["self-exploration", "active-request",
                         "self-exploration, through-goal"]
    assert labelled_strategies(names[:4]) == names[:4]   # few strategies: all named


@pytest.mark.parametrize("seeds, said", [([3], "1 seed in 1.5 s"), ([0, 1], "2 seeds in 1.5 s")])
def test_experiment_says_seed_or_seeds(tmp_path, monkeypatch, capsys, seeds, said):
    monkeypatch.setattr(experiments_cli, "run_experiment",
                        lambda *args, **kwargs: {"summary": {"seeds": seeds}, "seconds": 1.5})
    assert main(["experiment", "sine", "--out", str(tmp_path), "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith(f"sine: {said}; report ")
