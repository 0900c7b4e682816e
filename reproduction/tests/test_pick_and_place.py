"""The pick-and-place experiment: its quick form end to end, and that its numbers are the ones
its per-execution and per-iteration rows give."""

import csv

import numpy as np
import pytest

from teachable_reproduction import EXPERIMENTS
from teachable_reproduction.common import load_config
from teachable_reproduction.pick_and_place import grid_poses

from .helpers import quick_result


@pytest.fixture(scope="module")
def result(quick_reproduction):
    return quick_result(quick_reproduction, "pick-and-place")


def test_it_is_registered_with_the_sim_extra():
    assert EXPERIMENTS["pick-and-place"].requires == "sim"


def test_quick_form_writes_its_outputs_and_summary_keys(result):
    summary, folder = result["summary"], result["folder"]
    for name in ("iterations.csv", "executions.csv", "pick_and_place_certain.png",
                 "pick_and_place_grasps.png", "report.md"):
        assert (folder / name).exists(), name
    config = load_config("pick-and-place", quick=True)
    assert summary["n_poses"] == len(grid_poses(config)) == 8
    assert set(summary["strategies"]) == set(config["strategies"])
    for s in summary["strategies"].values():
        for key in ("executions", "successes", "success_rate", "false_certainty",
                    "items_to_all_certain", "seeds_all_certain", "certain_curve",
                    "final_certain_fraction", "certain_falls", "largest_certain_fall"):
            assert key in s, key
        assert all(0.0 <= v <= 1.0 for v in s["certain_curve"])
    refinement = summary["refinement"]
    assert refinement["n"] == len(summary["seeds"])
    assert set(summary["targets"]) == {"certain_success_at_least_0.95",
                                       "all_poses_certain_every_seed"}
    assert 0.0 <= summary["teacher_success"]["mean"] <= 1.0
    assert "Pick and place" in result["report"]
    assert "of a pose test (end point within 0.02 m" in result["report"]
    assert "orientation within 10 degrees RMS" in result["report"]


def test_its_counts_follow_the_rows(result):
    summary, folder = result["summary"], result["folder"]
    with (folder / "executions.csv").open() as handle:
        executions = list(csv.DictReader(handle))
    with (folder / "iterations.csv").open() as handle:
        iterations = list(csv.DictReader(handle))
    for name, s in summary["strategies"].items():
        mine = [e for e in executions if e["strategy"] == name]
        assert s["executions"] == len(mine)
        assert s["successes"] == sum(e["success"] == "True" for e in mine)
        if mine:
            assert s["false_certainty"] == pytest.approx(1.0 - s["success_rate"])
        rows = [r for r in iterations if r["strategy"] == name]
        items = [int(r["human_items"]) for r in rows]
        assert items == sorted(items) and items[0] == summary["initial"]
        assert np.all(np.diff(items) == 1)                  # one human item per request
        executed = sum(int(r["executed"]) for r in rows if r["executed"] != "")
        assert executed == s["executions"]
        falls = []
        for seed in summary["seeds"]:
            certain = [round(float(r["certain_fraction"]) * summary["n_poses"]) for r in rows
                       if int(r["seed"]) == seed]
            falls += [a - b for a, b in zip(certain[:-1], certain[1:], strict=True) if a > b]
        assert s["certain_falls"] == len(falls)
        assert s["largest_certain_fall"] == max(falls, default=0)
