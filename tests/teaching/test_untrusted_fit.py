"""A fit that collapsed is never trusted by the gate (beyond the thesis; issue 13).

A hyperparameter fit that ends at a bound which shrinks the band everywhere (the amplitude at
its lower bound) or unties it from the context (a length scale at a bound) gives bands that no
longer say what the data say: with an amplitude collapsed, every path looks certain.
The skill names such a fit in ``untrusted_fit_`` and the gate, the session and the page run
nothing at full speed until a fit ends inside its bounds.
"""

import warnings

import numpy as np
import pytest
from conftest import collapsed_skill, unrelated_drawings

from teachable import HyperparameterBoundWarning, Skill
from teachable.hyperparameters import untrusted_at_bounds
from teachable.teaching import (
    Gate,
    TeachingSession,
    UncertainExecutionError,
    self_explore,
)
from teachable.teaching.gate import execute_prediction
from teachable.worlds import DrawingTeacher, DrawingWorld

UNC_MAX = 0.1


class CountingWorld(DrawingWorld):
    """The real drawing world, counting its executions."""

    calls = 0

    def execute(self, trajectory, speed=1.0):
        self.calls += 1
        return super().execute(trajectory, speed)


def test_a_collapsed_fit_is_named_and_its_band_would_pass_the_threshold():
    skill = collapsed_skill()
    assert len(skill.untrusted_fit_) == 1
    assert skill.untrusted_fit_[0].startswith("k1__constant_value = ")
    assert "lower bound" in skill.untrusted_fit_[0]
    # what the guard is for: far from every context the collapsed band is still "certain"
    assert np.all(skill.uncertainty(np.array([[5.0, 5.0], [0.5, 9.5]])) < UNC_MAX)


def test_the_gate_refuses_a_collapsed_fit_and_runs_it_slowly_when_supervised():
    skill = collapsed_skill()
    world = CountingWorld()
    with pytest.raises(UncertainExecutionError, match=r"not trusted \(k1__constant_value = "):
        execute_prediction(skill, world, [5.0, 5.0], UNC_MAX, require_certain=True)
    assert world.calls == 0                         # nothing was executed
    gated = execute_prediction(skill, world, [5.0, 5.0], UNC_MAX, slow_speed=0.25)
    assert not gated.certain and gated.uncertainty < UNC_MAX
    assert gated.execution.speed == 0.25


def test_a_session_on_a_collapsed_fit_is_certain_nowhere_and_asks_the_human():
    skill = collapsed_skill()
    goals = np.array([[3.0, 3.0], [5.0, 5.0], [7.0, 7.0]])
    session = TeachingSession(skill, goals, unc_max=UNC_MAX, world=DrawingWorld(random_state=0),
                              stopping="all")
    assert np.all(session.uncertainties < UNC_MAX) and not session.certain.any()
    assert not session.is_certain() and session.next_exploration() is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        records = self_explore(session, DrawingTeacher(random_state=1), max_iterations=2)
    # Alg. 3 with nothing certain requests demonstrations instead of executing its own guesses
    assert session.explorations == 0 and session.human_demonstrations == 13
    assert [r.action for r in records][:1] == ["request"]


def test_every_exported_answer_agrees_with_the_session_on_a_collapsed_fit():
    skill = collapsed_skill()
    goals = np.array([[3.0, 3.0], [5.0, 5.0], [7.0, 7.0]])
    unc = skill.uncertainty(goals)
    assert np.all(unc < UNC_MAX)                   # each one below the trigger, none certain
    for stopping in ("all", "mean"):
        gate = Gate(UNC_MAX, stopping=stopping)
        session = TeachingSession(skill, goals, gate=gate)
        verdict = gate.judge(unc, skill=skill)
        assert verdict.below.all() and not verdict.trusted
        assert not verdict.certain.any() and not verdict.mastered
        assert not gate.certain(unc, skill=skill).any() and not gate.trusts(skill)
        record = session.record_state()
        assert not record.certain(gate).any() and not record.mastered(gate)
        assert not session.certain.any() and not session.is_certain()
    # the same uncertainties on a trusted fit are certain everywhere
    assert Gate(UNC_MAX).judge(unc).certain.all() and Gate(UNC_MAX).judge(unc).mastered


@pytest.mark.slow
def test_a_fit_inside_its_bounds_is_trusted_and_a_new_fit_clears_the_mark():
    rng = np.random.default_rng(1)
    teacher = DrawingTeacher(random_state=1)
    skill = collapsed_skill()
    assert skill.untrusted_fit_
    for c in rng.uniform(2, 8, (3, 2)):           # adding data does not clear it: the fit holds
        skill.add_demonstration(c, teacher.demonstrate(c))
    assert skill.untrusted_fit_
    fresh = Skill(n_basis=5, n_steps=50, normalize=True)
    for c in rng.uniform(2, 8, (12, 2)):           # contexts that explain the paths
        fresh.add_demonstration(c, teacher.demonstrate(c))
    with warnings.catch_warnings():
        warnings.simplefilter("error", HyperparameterBoundWarning)
        fresh.fit_hyperparameters()
    assert fresh.untrusted_fit_ == ()
    assert Skill().untrusted_fit_ == ()            # never fitted: the user's hyperparameters


def test_the_mark_survives_saving_and_a_bad_stored_mark_is_a_clear_error(tmp_path):
    skill = collapsed_skill()
    path = tmp_path / "collapsed.npz"
    skill.save(path)
    assert Skill.load(path).untrusted_fit_ == skill.untrusted_fit_
    config = skill.get_config()
    assert Skill.from_config(config).untrusted_fit_ == skill.untrusted_fit_
    config["fitted"]["untrusted_"] = [3]
    with pytest.raises(ValueError, match="fitted.untrusted_"):
        Skill.from_config(config)
    config["fitted"]["untrusted_"] = "k1"
    with pytest.raises(ValueError, match="fitted.untrusted_"):
        Skill.from_config(config)


@pytest.mark.parametrize("hit, untrusted", [
    (("k1__constant_value", "lower", 1e-3), True),
    (("k1__constant_value", "upper", 1e3), False),
    (("k2__length_scale", "lower", 1e-2), True),
    (("k2__length_scale[1]", "upper", 1e2), True),
    (("noise", "lower", 1e-8), False),
    (("noise", "upper", 10.0), False),
    (("pseudo_count", "lower", 1e-2), False),
    (("pseudo_count", "upper", 1e4), False),
])
def test_which_bounds_shrink_or_untie_the_band(hit, untrusted):
    reasons = untrusted_at_bounds([hit])
    assert bool(reasons) is untrusted
    if untrusted:
        assert reasons[0].startswith(f"{hit[0]} = ") and hit[1] in reasons[0]


@pytest.mark.slow
def test_the_page_certifies_nothing_on_a_stored_collapsed_fit(tmp_path):
    """A store keeps the fit's mark with its settings: the page says why no goal is certain."""
    from teachable.store import SkillStore
    from teachable.web.page import TeachingPage

    skill = collapsed_skill()
    with SkillStore.create(tmp_path / "collapsed.db", skill.get_config()) as store:
        for d in skill.demonstrations:
            store.record_demonstration(d.context, d.trajectory)
        assert store.skill.untrusted_fit_ == skill.untrusted_fit_
        page = TeachingPage(store, [[3.0, 6.0], [7.0, 6.0]], unc_max=UNC_MAX)
        state = page.state()
        assert all(g["uncertainty"] < UNC_MAX for g in state["goals"])
        assert not any(g["certain"] for g in state["goals"]) and not state["all_certain"]
        assert state["untrusted_fit"] == list(skill.untrusted_fit_)
        answer = page.predict(5.0, 6.0)
        assert answer["uncertainty"] < UNC_MAX and answer["verdict"] == "ask"
        assert "not trusted" in answer["message"] and "k1__constant_value" in answer["message"]


@pytest.mark.slow
def test_store_fit_says_when_the_gate_will_not_trust_the_fit(tmp_path, capsys):
    """`teachable store-fit` on drawings whose goals are unrelated to their contexts: the fitted
    store keeps the mark, and the command says what it means for the gate."""
    from teachable.cli import main
    from teachable.store import SkillStore

    path, out = tmp_path / "unrelated.db", tmp_path / "fitted.db"
    with SkillStore.create(path, Skill(n_basis=5, n_steps=50, normalize=True)) as store:
        for c, drawing in unrelated_drawings():
            store.record_demonstration(c, drawing)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HyperparameterBoundWarning)
        assert main(["store-fit", "--store", str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "the safety gate will not trust this fit (k1__constant_value = " in err, err
    with SkillStore.open(out) as fitted:
        assert fitted.skill.untrusted_fit_ and fitted.skill.untrusted_fit_[0] in err


@pytest.mark.parametrize("learned", [False, True])
def test_demonstrations_that_all_share_one_context_are_untrusted_and_say_why(learned):
    """Every demonstration at one context (say, all ending at the same place, the end as
    context): nothing tells the contexts apart, the fit says so and the gate trusts nothing;
    the kernel's bounds keep a sensible scale instead of the round-off's."""
    from teachable.hyperparameters import plan_fit, same_contexts

    rng = np.random.default_rng(0)
    context = np.array([43.1, -12.1, 51.2])
    contexts = context + np.array([[0.0, 1e-14, 0.0]] * 8) * rng.integers(0, 2, (8, 1))
    kwargs = {"weight_covariance": "learned", "normalize": True} if learned else {}
    skill = Skill(n_basis=5, n_steps=30, **kwargs)
    s = np.linspace(0, 1, 40)[:, None]
    for c in contexts:
        skill.add_demonstration(c, s * [1.0, 2.0] + 0.05 * rng.standard_normal(2) * s * (1 - s))
    with pytest.warns(HyperparameterBoundWarning, match="the contexts do not vary: all 8"):
        skill.fit_hyperparameters()
    assert skill.untrusted_fit_[0].startswith("the contexts do not vary")
    assert not TeachingSession(skill, contexts[:2], unc_max=1e9).certain.any()
    assert same_contexts(contexts) != () and same_contexts(contexts[:1]) == ()
    assert same_contexts(contexts + np.outer(np.arange(8), [0.0, 1e-3, 0.0])) == ()
    from teachable.gp.numpy_kernels import RBF, ConstantKernel
    plan = plan_fit(ConstantKernel(1.0) * RBF(np.ones(3)), 1e-4, contexts, 1.0, True)
    low, high = np.exp(plan.bounds[1])
    assert 1e-3 < low < 1 < high < 1e3
