"""The gates the experiments' variants ask for (a number, ``"acceptance"``, ``"averaged"``), the
arm's evaluation cells, the averaged floor, and the grid's variants leaving the thesis' runs
unchanged."""

import numpy as np
import pytest

from teachable.teaching import acceptance_threshold, averaging_threshold
from teachable_reproduction.acceptance import SHEET_ACCEPTANCE

from .helpers import taught


def test_grid_variants_leave_the_thesis_runs_as_they_were():
    """Adding active request and the variants to grid-exploration changes none of the
    thesis' numbers (each strategy draws its own streams), and every strategy reports its
    false certainty and human items."""
    from teachable_reproduction import drawing
    from teachable_reproduction.common import load_config

    small = {"grid_size": 5, "max_iterations": 6, "compare_rules": [],
             "compare_prior_means": []}
    plain = load_config("grid-exploration", {**small, "variants": {},
                                             "compare_active_request": False})
    full = load_config("grid-exploration", small)
    a, b = drawing.run_grid_exploration(plain, 3), drawing.run_grid_exploration(full, 3)
    # (assert_equal: nan == nan, e.g. an RMSE over no certain goal)
    np.testing.assert_equal(a["strategies"]["self-exploration"],
                            b["strategies"]["self-exploration"])
    assert set(b["strategies"]) == {"self-exploration", "active-request", *(
        n if spec.get("request") else f"self-exploration, {n}"
        for n, spec in full["variants"].items())}
    through = b["strategies"]["self-exploration, through-goal"]
    assert through["unc_max"] > full["unc_max"]     # the calibrated gate is looser on the sheet
    assert b["strategies"]["active-request, through-goal"]["explorations"][-1] == 0
    summary = drawing.summarize([b], full)
    for name, entry in summary["strategies"].items():
        rate = entry["final_false_certainty"]["mean"]
        assert rate is None or np.isnan(rate) or 0 <= rate <= 1, name
        assert entry["final_human_items"]["mean"] >= full["n_initial"]
        assert entry["final_pooled"]["failed"] <= entry["final_pooled"]["tested"]


def test_evaluation_cells_are_an_even_sub_grid_with_corners():
    from teachable_reproduction.arm import evaluation_cells

    cells = evaluation_cells(10, 4)
    assert len(cells) == 16 and {0, 9, 90, 99} <= set(cells.tolist())
    assert sorted({c % 10 for c in cells}) == [0, 3, 6, 9]



def test_variant_threshold_takes_acceptance_a_number_or_nothing():
    from teachable_reproduction.common import variant_threshold

    skill, _, _ = taught()
    assert variant_threshold({}, skill, SHEET_ACCEPTANCE) is None
    assert variant_threshold({"gate": 0.3}, skill, SHEET_ACCEPTANCE) == 0.3
    assert variant_threshold({"gate": "acceptance"}, skill, SHEET_ACCEPTANCE) == \
        acceptance_threshold(skill, SHEET_ACCEPTANCE)
    for bad in ("sure", -1, True):
        with pytest.raises(ValueError, match="gate"):
            variant_threshold({"gate": bad}, skill, SHEET_ACCEPTANCE)



def test_variant_threshold_takes_the_stricter_of_acceptance_and_averaging():
    from teachable_reproduction.common import variant_threshold

    skill, _, _ = taught()
    both = variant_threshold({"gate": "acceptance", "averaged": 2}, skill, SHEET_ACCEPTANCE)
    assert both == min(acceptance_threshold(skill, SHEET_ACCEPTANCE),
                       averaging_threshold(skill, 2))
    for spec in ({"averaged": 2}, {"gate": 0.3, "averaged": 2}):
        with pytest.raises(ValueError, match="averaged"):
            variant_threshold(spec, skill, SHEET_ACCEPTANCE)


def test_the_averaged_floor_at_a_budget_of_human_items():
    from teachable_reproduction.arm_certainty import averaged_floor_lines, floor_at

    def floor(rate):
        return {"rate": {"mean": rate, "low": rate - 0.01, "high": rate + 0.01, "n": 10},
                "pooled": {"tested": 160, "failed": round(160 * rate), "end": 0,
                           "path": round(160 * rate), "length": 0, "unsafe": 0},
                "path_rmse": 0.02}

    averaged = {"1": floor(0.3), "3": floor(0.07), "4": floor(0.04)}
    assert set(floor_at(averaged, 3.5)) == {3, 4}      # the measured k either side
    assert set(floor_at(averaged, 3.0)) == {3}
    assert set(floor_at(averaged, 9.0)) == {4} and set(floor_at(averaged, 0.5)) == {1}
    assert floor_at(None, 3) == {}
    between = " ".join(averaged_floor_lines(averaged, 3.5))
    assert "0.070 [0.060, 0.080] at k = 3 and 0.040" in between
    assert "so 5.5% for seeds with 3 or 4 items" in between and "above the target" in between
    within = " ".join(averaged_floor_lines(averaged, 3.8))
    assert "so 4.6% for seeds with 3 or 4 items" in within and "within the target" in within
    one = " ".join(averaged_floor_lines(averaged, 3.0))
    assert "so 7.0% for seeds with 3 items" in one
    assert averaged_floor_lines(None, 3.5) == []
