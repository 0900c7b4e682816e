"""`teachable import`'s default model on a goal-conditioned skill: it generalizes at least as
well as the thesis' model, and says only what the command line can act on."""

import numpy as np
import pytest
from conftest import smooth_trajectory

from teachable.cli import main
from teachable.io import RawDemonstration, save_demonstrations_npz
from teachable.store import SkillStore

LOW, HIGH = np.array([0.3, -0.2, 0.1]), np.array([0.6, 0.2, 0.3])


def reaches(m: int, rng) -> list[RawDemonstration]:
    """m reaches to random goals (the goal shapes the path), each with a person's smooth
    error of a few millimetres and its own number of samples."""
    demonstrations = []
    for i, goal in enumerate(rng.uniform(LOW, HIGH, (m, 3))):
        path = smooth_trajectory(goal, int(rng.integers(50, 70)))
        s = np.linspace(0, 1, len(path))[:, None]
        path = path + 0.003 * np.sin(np.pi * s) * rng.standard_normal(3)
        demonstrations.append(RawDemonstration(path, label=f"reach{i}"))
    return demonstrations


def held_out_error(store_path, goals) -> float:
    with SkillStore.open(store_path) as store:
        skill = store.skill
        return float(np.mean([np.sqrt(np.mean(np.sum(
            (skill.predict(g).mean - smooth_trajectory(g, skill.n_steps)) ** 2, axis=1)))
            for g in goals]))


@pytest.mark.slow
@pytest.mark.parametrize("m", [6, 10])
def test_the_default_model_generalizes_at_least_as_well_as_the_thesis_model(tmp_path, m,
                                                                             capsys):
    rng = np.random.default_rng(0)
    source = save_demonstrations_npz(reaches(m, rng), tmp_path / "reaches.npz")
    for name, extra in (("default", []), ("thesis", ["--model", "thesis"])):
        assert main(["import", str(source), "--store", str(tmp_path / f"{name}.db"),
                     "--context", "end", *extra]) == 0
    err = capsys.readouterr().err
    goals = rng.uniform(LOW + 0.03, HIGH - 0.03, (20, 3))
    default, thesis = (held_out_error(tmp_path / f"{n}.db", goals) for n in ("default", "thesis"))
    assert default <= thesis, (default, thesis)
    # fewer than 2 (d + 1) = 8 goals: untrusted, with advice naming the CLI's own options
    warned = [line for line in err.splitlines() if "certify nothing" in line]
    assert len(warned) == (1 if m < 8 else 0)
    assert all("--length-scale" in line and "--model thesis" in line for line in warned)


@pytest.mark.parametrize("context, extra, expected", [
    ("end", [], 0.95), ("end", ["--prior-correlation", "0"], None),
    ("start", [], None), ("start", ["--prior-correlation", "0.5"], 0.5)])
def test_the_goal_gets_the_correlated_prior_unless_told(tmp_path, context, extra, expected):
    source = save_demonstrations_npz(reaches(4, np.random.default_rng(1)), tmp_path / "r.npz")
    assert main(["import", str(source), "--store", str(tmp_path / "s.db"), "--context", context,
                 "--no-fit", *extra]) == 0
    with SkillStore.open(tmp_path / "s.db") as store:
        assert store.skill.get_config().get("prior_correlation") == expected


def test_a_correlated_prior_for_the_thesis_model_is_refused_by_name(tmp_path, capsys):
    source = save_demonstrations_npz(reaches(3, np.random.default_rng(2)), tmp_path / "r.npz")
    code = main(["import", str(source), "--store", str(tmp_path / "s.db"), "--context", "end",
                 "--model", "thesis", "--prior-correlation", "0.9"])
    assert code != 0
    assert "prior_correlation 0 with weight_covariance 'isotropic'" in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()
