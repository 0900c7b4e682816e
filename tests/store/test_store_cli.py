"""Tests of `teachable import`, `teachable export` and `teachable store-info` (run in-process)."""

import csv
import json
import re

import numpy as np
import pytest
from conftest import smooth_trajectory

from teachable import Skill
from teachable.cli import main
from teachable.io import RawDemonstration, save_demonstrations_csv, save_demonstrations_npz
from teachable.store import SkillStore


@pytest.fixture
def files(tmp_path, rng):
    demos = [RawDemonstration(smooth_trajectory(goal, 30 + 5 * i), context=goal, label=f"d{i}")
             for i, goal in enumerate(rng.uniform(0, 1, (4, 2)))]
    first = save_demonstrations_csv(demos[:2], tmp_path / "a.csv")
    second = save_demonstrations_npz(demos[2:], tmp_path / "b.npz")
    return demos, first, second


@pytest.mark.slow
def test_import_export_info(tmp_path, files, capsys):
    demos, first, second = files
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), str(second), "--store", str(store_path), "--model",
                 "thesis", "--no-fit", "--n-basis", "7", "--length-scale", "0.5"]) == 0
    assert "created" in capsys.readouterr().out
    with SkillStore.open(store_path) as store:
        assert store.config["n_basis"] == 7 and len(store) == 4
        assert store.config["kernel"]["params"]["k2"]["params"]["length_scale"] == 0.5
        for item, demo in zip(store.items(), demos, strict=True):
            np.testing.assert_array_equal(item.trajectory, demo.trajectory)
            np.testing.assert_array_equal(item.context, demo.context)
        expected = store.skill.predict([0.4, 0.6])
    # Importing the same file again is refused (it would double the demonstrations); asked
    # for, it appends (history is never rewritten).
    assert main(["import", str(first), "--store", str(store_path)]) != 0
    assert "already in s.db as item 1" in capsys.readouterr().err
    with SkillStore.open(store_path) as store:
        assert len(store) == 4
    assert main(["import", str(first), "--store", str(store_path), "--allow-duplicates"]) == 0
    assert "recorded 2 items (ids 5..6)" in capsys.readouterr().out

    out = tmp_path / "plan.csv"
    assert main(["export", "--store", str(store_path), "--context", "0.4", "0.6",
                 "--out", str(out), "--duration", "2", "--dims", "x,y"]) == 0
    with out.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 50 and float(rows[-1]["time"]) == 2.0
    with SkillStore.open(store_path) as store:
        expected = store.skill.predict([0.4, 0.6])
    np.testing.assert_array_equal([float(r["y"]) for r in rows], expected.mean[:, 1])
    out = tmp_path / "plan.json"
    assert main(["export", "--store", str(store_path), "--context", "0.4", "0.6",
                 "--out", str(out)]) == 0
    np.testing.assert_array_equal(json.loads(out.read_text())["std"], expected.std)

    capsys.readouterr()
    assert main(["store-info", "--store", str(store_path), "--last", "2"]) == 0
    text = capsys.readouterr().out
    assert "6 active of 6 recorded; human 6" in text and "integrity ok" in text
    assert "n_basis=7" in text and text.count(" human active") == 2
    assert "goals        none stored" in text and "next undo: item 6, next redo: none" in text
    with SkillStore.open(store_path) as store:
        store.add_goals([[0.4, 0.6], [0.2, 0.1]])
    assert main(["store-info", "--store", str(store_path)]) == 0
    assert "goals        2 (a teaching page's goal set)" in capsys.readouterr().out


@pytest.mark.slow
def test_import_real_task(tmp_path, capsys):
    store_path = tmp_path / "h.db"
    assert main(["import", "real:h", "--store", str(store_path), "--prior-mean", "mean",
                 "--source", "exploration"]) == 0
    with SkillStore.open(store_path) as store:
        items = store.items()
        assert len(items) == 8 and {item.source for item in items} == {"exploration"}
        np.testing.assert_array_equal(items[0].context, items[0].trajectory[0])  # the start


@pytest.mark.slow
def test_import_context_choices(tmp_path, files, capsys):
    demos, first, _ = files
    assert main(["import", str(first), "--store", str(tmp_path / "e.db"), "--context", "end",
                 "--context-dims", "1"]) == 0
    with SkillStore.open(tmp_path / "e.db") as store:
        assert [item.context.tolist() for item in store.items()] == [
            [demo.trajectory[-1, 0]] for demo in demos[:2]]
    plain = tmp_path / "plain.csv"
    plain.write_text("demo,x0\na,0\na,1\n")
    assert main(["import", str(plain), "--store", str(tmp_path / "f.db"),
                 "--context", "file"]) == 1
    assert "use --context start|end" in capsys.readouterr().err
    assert not (tmp_path / "f.db").exists()


@pytest.mark.slow
def test_import_bad_input_records_nothing(tmp_path, files, capsys):
    _, first, _ = files
    bad = tmp_path / "bad.csv"
    bad.write_text("demo,x0,x1,c0,c1\nz,1,2,0,0\nz,oops,3,0,0\n")
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), str(bad), "--store", str(store_path)]) == 1
    assert "line 3" in capsys.readouterr().err
    assert not store_path.exists()  # the good file before the bad one was not recorded either
    assert main(["import", str(first), "--store", str(store_path)]) == 0
    assert main(["import", str(first), "--store", str(store_path), "--noise", "1"]) == 1
    assert "fixed when a store is created" in capsys.readouterr().err
    other = tmp_path / "3d.csv"
    other.write_text("demo,x0,x1,x2,c0,c1\nz,1,2,3,0,0\nz,2,3,4,0,0\n")
    assert main(["import", str(other), "--store", str(store_path)]) == 1
    assert "with 2 dims" in capsys.readouterr().err
    with SkillStore.open(store_path) as store:
        assert len(store.history()) == 2


def test_cli_store_errors(tmp_path, capsys):
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"\x00" * 100)
    assert main(["store-info", "--store", str(junk)]) == 1
    assert "is not a teachable skill store" in capsys.readouterr().err
    assert main(["export", "--store", str(tmp_path / "none.db"), "--context", "1",
                 "--out", str(tmp_path / "p.csv")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["export", "--store", str(junk), "--context", "1",
                 "--out", str(tmp_path / "p.txt")]) == 1
    assert ".csv or .json" in capsys.readouterr().err


@pytest.mark.slow
def test_store_fit_writes_a_new_store_with_the_fitted_hyperparameters(tmp_path, rng, capsys):
    store_path, out = tmp_path / "s.db", tmp_path / "fitted.db"
    with SkillStore.create(store_path, Skill(n_basis=5, n_steps=30).get_config()) as store:
        goals = rng.uniform(0, 1, (8, 2))
        ids = [store.record_demonstration(g, smooth_trajectory(g, 30)) for g in goals]
        store.record_refinement(ids[2], 0.95 * smooth_trajectory(goals[2], 30))
        store.undo()
        store.add_goals([[0.5, 0.5]])
        history = store.history()
    assert main(["store-fit", "--store", str(store_path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "log marginal likelihood" in text and f"wrote {out}" in text
    with SkillStore.open(store_path) as original, SkillStore.open(out) as fitted:
        assert original.config["kernel"] == Skill(n_basis=5).get_config()["kernel"]  # unchanged
        assert fitted.history() == history and len(fitted.goals()) == 1
        expected = original.build_skill().fit_hyperparameters()
        assert fitted.config == expected.get_config()
        assert fitted.skill.log_marginal_likelihood() == pytest.approx(
            expected.log_marginal_likelihood(), rel=1e-12)
        assert fitted.skill.log_marginal_likelihood() > original.skill.log_marginal_likelihood()
    assert main(["store-fit", "--store", str(store_path), "--out", str(out)]) == 1
    assert "already exists" in capsys.readouterr().err
    lonely = tmp_path / "one.db"
    with SkillStore.create(lonely, Skill(n_basis=5).get_config()) as store:
        store.record_demonstration([0.1, 0.1], smooth_trajectory([0.1, 0.1]))
    assert main(["store-fit", "--store", str(lonely), "--out", str(tmp_path / "x.db")]) == 1
    assert "needs at least 2" in capsys.readouterr().err


@pytest.mark.slow
def test_import_of_real_data_gives_a_fitted_calibrated_skill(tmp_path, capsys):
    """``teachable import real:scoop`` with no settings, then ``export``: a fitted, normalized
    skill whose path starts at the context and ends where the demonstrations end, columns
    named as in the data; a fit at a bound is printed."""
    from teachable.io import load_real_task

    store_path, out = tmp_path / "s.db", tmp_path / "p.csv"
    assert main(["import", "real:scoop", "--store", str(store_path)]) == 0
    printed = capsys.readouterr()
    assert "fitted to 9 demonstrations" in printed.out
    with SkillStore.open(store_path) as store:
        config = store.config
        assert config["weight_covariance"] == "learned" and config["normalize"] is True
        assert config["context_phase"] == 0.0 and "fitted" in config
        assert config["dim_names"] == ["px", "py", "pz", "qw", "qx", "qy", "qz"]
    assert main(["export", "--store", str(store_path), "--context", "42", "-55", "55",
                 "--out", str(out)]) == 0
    assert "never fitted" not in capsys.readouterr().err
    with out.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    start = [float(rows[0][k]) for k in ("px", "py", "pz")]
    end = [float(rows[-1][k]) for k in ("px", "py", "pz")]
    np.testing.assert_allclose(start, [42, -55, 55], atol=1e-9)
    ends = np.mean([d.trajectory[-1, :3] for d in load_real_task("scoop")], axis=0)
    np.testing.assert_allclose(end, ends, atol=1.0)


@pytest.mark.slow
def test_store_info_says_whether_the_gate_trusts_the_fit_and_why_not(tmp_path, rng, capsys):
    goals = rng.uniform(0, 1, (8, 2))
    varied = [RawDemonstration(smooth_trajectory(g, 40), context=g, label=f"v{i}")
              for i, g in enumerate(goals)]
    same = [RawDemonstration(smooth_trajectory(g, 40), context=goals[0], label=f"s{i}")
            for i, g in enumerate(goals)]
    for name, demos, expected in (("varied", varied, "trust        the gate may certify"),
                                  ("same", same, "trust        the gate certifies nothing: "
                                                 "the contexts do not vary: all 8")):
        source = save_demonstrations_csv(demos, tmp_path / f"{name}.csv")
        assert main(["import", str(source), "--store", str(tmp_path / f"{name}.db")]) == 0
        capsys.readouterr()
        assert main(["store-info", "--store", str(tmp_path / f"{name}.db")]) == 0
        text = capsys.readouterr().out
        assert expected in text and "weight_covariance=learned" in text
    assert main(["import", str(tmp_path / "varied.csv"), "--store", str(tmp_path / "n.db"),
                 "--no-fit"]) == 0
    capsys.readouterr()
    assert main(["store-info", "--store", str(tmp_path / "n.db")]) == 0
    assert "trust  " not in capsys.readouterr().out       # never fitted: nothing to judge


@pytest.mark.parametrize("option, value, message", [
    ("--signal-variance", "0", "argument --signal-variance: expected a finite number > 0, got '0'"),
    ("--signal-variance", "-1", "argument --signal-variance: expected a finite number > 0"),
    ("--length-scale", "0", "argument --length-scale: expected a finite number > 0, got '0'"),
    ("--length-scale", "-1", "argument --length-scale: expected a finite number > 0"),
    ("--length-scale", "nan", "argument --length-scale: expected a finite number > 0"),
    ("--length-scale", "abc", "argument --length-scale: expected a number > 0, got 'abc'"),
    ("--seed", "-1", "argument --seed: expected an integer >= 0, got -1"),
])
def test_import_refuses_bad_kernel_settings_and_seeds(tmp_path, files, capsys, option, value,
                                                      message):
    _, first, _ = files
    store_path = tmp_path / "s.db"
    with pytest.raises(SystemExit) as exit_info:
        main(["import", str(first), "--store", str(store_path), "--model", "thesis",
              "--no-fit", option, value])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not store_path.exists()


def test_store_fit_refuses_a_negative_seed(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["store-fit", "--store", str(tmp_path / "s.db"), "--in-place", "--seed", "-1"])
    assert exit_info.value.code == 2
    assert "argument --seed: expected an integer >= 0, got -1" in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    (["--n-basis", "60", "--n-steps", "50", "--ridge", "0"],
     "Expected ridge large enough that Phi^T Phi + ridge I is positive definite"),
])
def test_import_refuses_basis_sizes_in_one_line(tmp_path, files, capsys, options, message):
    _, first, _ = files
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), "--store", str(store_path), "--model", "thesis",
                 "--no-fit", *options]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not store_path.exists()


@pytest.mark.parametrize("arrays, message", [
    (dict(trajectories=np.ones((3, 10, 2)), contexts=np.array(1.0)),
     r"Expected contexts with shape \(n_demos, n_context_dims\)"),
    (dict(trajectories=np.zeros((0, 10, 2))), "Expected at least one demonstration in"),
], ids=["scalar-contexts", "no-demonstrations"])
def test_import_of_a_bad_npz_is_one_error_line(tmp_path, capsys, arrays, message):
    source = tmp_path / "bad.npz"
    np.savez(source, **arrays)
    assert main(["import", str(source), "--store", str(tmp_path / "s.db")]) == 1
    error = capsys.readouterr().err
    assert error.startswith("teachable import: error: ") and error.count("\n") == 1
    assert re.search(message, error) and not (tmp_path / "s.db").exists()


@pytest.mark.parametrize("extra, message", [
    (["--n-basis", "100000"], r"Expected --n-basis in \[1, 1000\], got 100000"),
    (["--n-steps", "1000000"], r"Expected --n-steps in \[2, 100000\], got 1000000"),
    (["--n-basis", "1000", "--n-steps", "100000"], r"Expected --n-basis \* --n-steps <="),
    (["--context", "start", "--context-dims", "-1"],
     r"Expected --context-dims in \[1, 2\] .*, got -1"),
    (["--context", "start", "--context-dims", "0"], r"Expected --context-dims in \[1, 2\]"),
    (["--context", "end", "--context-dims", "5"], r"Expected --context-dims in \[1, 2\]"),
], ids=["n-basis", "n-steps", "product", "context-dims-negative", "context-dims-zero",
        "context-dims-too-many"])
def test_import_options_out_of_range_are_refused_by_name(tmp_path, files, capsys, extra,
                                                         message):
    _, first, _ = files
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), "--store", str(store_path), "--model", "thesis",
                 "--no-fit", *extra]) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and re.search(message, error), error
    assert not store_path.exists()


def test_import_context_dims_in_range_is_used(tmp_path, files, capsys):
    _, first, _ = files
    assert main(["import", str(first), "--store", str(tmp_path / "s.db"), "--model", "thesis",
                 "--no-fit", "--context", "start", "--context-dims", "1"]) == 0
    with SkillStore.open(tmp_path / "s.db") as store:
        assert store.n_context_dims == 1


def test_export_dims_of_the_wrong_count_are_refused_by_name(tmp_path, files, capsys):
    _, first, _ = files
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), "--store", str(store_path), "--model", "thesis",
                 "--no-fit"]) == 0
    for dims in ("a,b,c", "a,a", "a,"):
        assert main(["export", "--store", str(store_path), "--context", "0.4", "0.6",
                     "--out", str(tmp_path / "p.csv"), "--dims", dims]) == 1
        error = capsys.readouterr().err
        assert "Expected --dims with 2 distinct non-empty comma-separated names" in error
        assert f"got {dims!r}" in error and not (tmp_path / "p.csv").exists()


@pytest.mark.slow
def test_import_into_an_existing_store_refits_it_to_all_its_items(tmp_path, rng, capsys):
    demos = [RawDemonstration(smooth_trajectory(g, 40), context=g, label=f"v{i}")
             for i, g in enumerate(rng.uniform(0, 1, (9, 2)))]
    first = save_demonstrations_csv(demos[:3], tmp_path / "first.csv")
    more = save_demonstrations_csv(demos[3:], tmp_path / "more.csv")
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), "--store", str(store_path)]) == 0
    capsys.readouterr()
    assert main(["store-info", "--store", str(store_path)]) == 0
    assert "3 demonstrations: fewer than 6" in capsys.readouterr().out
    assert main(["import", str(more), "--store", str(store_path)]) == 0
    out = capsys.readouterr().out
    assert "fitted to 9 demonstrations" in out and "the fit to them is event 10" in out
    with SkillStore.open(store_path) as store:
        assert [event.kind for event in store.history()][-1] == "fit"
        refitted = store.build_skill()
        refitted.fit_hyperparameters(n_restarts=2, random_state=0)
        np.testing.assert_allclose(store.skill.uncertainty(demos[0].context[None]),
                                   refitted.uncertainty(demos[0].context[None]), rtol=1e-6)
    assert main(["store-info", "--store", str(store_path)]) == 0
    assert "fewer than 6" not in capsys.readouterr().out
    # --no-fit keeps the store's fit: no fit event.
    extra = save_demonstrations_csv([RawDemonstration(smooth_trajectory([0.3, 0.7], 40),
                                                      context=[0.3, 0.7])], tmp_path / "x.csv")
    assert main(["import", str(extra), "--store", str(store_path), "--no-fit"]) == 0
    out, err = capsys.readouterr()
    assert "fitted" not in out
    assert (f"warning: s.db: its fit is from before these items (--no-fit); fit them to all "
            f"10 with teachable store-fit --store {store_path} --in-place") in err
    with SkillStore.open(store_path) as store:
        assert [event.kind for event in store.history()].count("fit") == 1


def test_import_into_a_store_never_fitted_keeps_its_hyperparameters(tmp_path, files, capsys):
    _, first, second = files
    store_path = tmp_path / "s.db"
    assert main(["import", str(first), "--store", str(store_path), "--model", "thesis",
                 "--no-fit"]) == 0
    capsys.readouterr()
    assert main(["import", str(second), "--store", str(store_path)]) == 0
    out, err = capsys.readouterr()
    assert "fitted" not in out and "are as given, never fitted to its 2 items" in err
    assert f"teachable store-fit --store {store_path} --in-place" in err
    with SkillStore.open(store_path) as store:
        assert "fit" not in [event.kind for event in store.history()]
        assert not store.skill.fitted_


def test_help_texts_name_the_export_formats_and_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["export", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "a ROS 2 bag (--format ros2-bag)" in text and ".mcap file or a bag folder" in text
    assert "the skill store to predict from" in text and "one number per context" in text
    with pytest.raises(SystemExit):
        main(["import", "--help"])
    assert "who produced the demonstrations" in " ".join(capsys.readouterr().out.split())
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    assert "basis.png" in capsys.readouterr().out
