"""Issue 13: the acceptance tests fail what they should, each learn rule and RefineWorst do
what they say, and the thesis' Alg. 3 is unchanged by the new seams."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import (
    AcceptanceTest,
    ExplorationRule,
    RefineWorst,
    TeachingSession,
    acceptance_threshold,
    averaging_threshold,
    false_certainty,
    make_learn_rule,
    self_explore,
)
from teachable.teaching.gate import GatedExecution
from teachable.teaching.learn_rules import (
    AllOf,
    EvidenceNoise,
    ExploredNoise,
    LearnAlways,
    LearnClean,
    ShapeFilter,
    shape_cost,
)
from teachable.teaching.protocols import Execution
from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld

#: Acceptance tests of the sheet's size (centimetres) and the arm's (metres).
SHEET_ACCEPTANCE = AcceptanceTest(end_tolerance=0.5, path_rmse_tolerance=1.0,
                                  max_length_ratio=None, unit="cm")
ARM_ACCEPTANCE = AcceptanceTest(end_tolerance=0.02, path_rmse_tolerance=0.03,
                                max_length_ratio=1.5, unit="m")


def make_skill():
    return Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                 noise=2.5e-3, promp_noise=1e-4, prior_mean="mean")


def taught(seed=0):
    workspace = DrawingWorkspace()
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = make_skill()
    for goal in workspace.random_goals(3, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill, teacher, workspace


def gated_for(session, context, trajectory, reached=None, **info):
    prediction = session.skill.predict(context)
    trajectory = np.asarray(trajectory, float)
    reached = trajectory[-1] if reached is None else np.asarray(reached, float)
    execution = Execution(commanded=prediction.mean, trajectory=trajectory, reached=reached,
                          info={"collision": False, **info})
    return GatedExecution(prediction, execution, True)


# ---------------------------------------------------------------------------- acceptance
def test_sheet_acceptance_passes_the_teacher_and_fails_each_criterion():
    teacher = DrawingTeacher(DrawingWorkspace())
    goals = np.array([[3.0, 6.0], [7.0, 8.0]])
    ideal = np.array([teacher.ideal_path(g, 50) for g in goals])
    assert SHEET_ACCEPTANCE.judge(ideal, goals, ideal).accepted.all()
    # end point 0.6 cm off (> 0.5) but the path RMSE well under 1 cm: only the end fails
    moved = ideal.copy()
    moved[:, -1] += [0.6, 0.0]
    v = SHEET_ACCEPTANCE.judge(moved, goals, ideal)
    assert v.end_failed.all() and not v.path_failed.any()
    # a 1.5 cm bow in the middle: the path fails, the end does not
    bowed = ideal + 1.5 * np.sin(np.pi * np.linspace(0, 1, 50))[None, :, None] * [0, 1]
    v = SHEET_ACCEPTANCE.judge(bowed, goals, ideal)
    assert v.path_failed.all() and not v.end_failed.any()
    # an obstacle hit alone fails; the sheet has no length bound
    v = SHEET_ACCEPTANCE.judge(ideal, goals, ideal, unsafe=[True, False])
    assert v.failed.tolist() == [True, False] and not v.length_failed.any()


def test_arm_acceptance_length_bound_and_units():
    u = np.linspace(0, 1, 50)[:, None]
    goal = np.array([[0.6, 0.0, 0.1]])
    straight = (np.array([0.45, -0.3, 0.3]) + u * (goal[0] - [0.45, -0.3, 0.3]))[None]
    assert ARM_ACCEPTANCE.judge(straight, goal, straight).accepted.all()
    # a zig-zag of +-1 cm: RMSE 1 cm (< 3 cm), ends on the goal, but 1.9x as long
    zig = straight.copy()
    zig[0, 1:-1, 2] += 0.01 * np.where(np.arange(48) % 2, 1, -1)
    v = ARM_ACCEPTANCE.judge(zig, goal, straight)
    assert v.length_failed.all() and not v.path_failed.any() and not v.end_failed.any()
    assert v.length_ratio[0] > 1.5


def test_acceptance_refuses_bad_shapes_with_clear_errors():
    paths = np.zeros((2, 50, 2))
    with pytest.raises(ValueError, match=r"teacher_paths with shape \(2, 50, 2\)"):
        SHEET_ACCEPTANCE.judge(paths, np.zeros((2, 2)), np.zeros((2, 40, 2)))
    with pytest.raises(ValueError, match=r"goals with shape \(2, 2\)"):
        SHEET_ACCEPTANCE.judge(paths, np.zeros((3, 2)), paths)
    with pytest.raises(ValueError, match="paths with shape"):
        SHEET_ACCEPTANCE.judge(np.zeros((50, 2)), np.zeros((1, 2)), np.zeros((50, 2)))


def test_false_certainty_counts_only_certain_paths():
    teacher = DrawingTeacher(DrawingWorkspace())
    goals = np.array([[3.0, 6.0], [7.0, 8.0], [5.0, 5.0]])
    ideal = np.array([teacher.ideal_path(g, 50) for g in goals])
    paths = ideal.copy()
    paths[0, -1] += [2.0, 0.0]        # fails
    paths[1, -1] += [2.0, 0.0]        # fails, but uncertain: not counted
    fc = false_certainty(SHEET_ACCEPTANCE.judge(paths, goals, ideal), [True, False, True])
    assert fc["rate"] == 0.5 and fc["tested"] == 2 and fc["failed"] == 1 and fc["end"] == 1
    assert np.isnan(false_certainty(SHEET_ACCEPTANCE.judge(paths, goals, ideal),
                                    [False] * 3)["rate"])


# ---------------------------------------------------------------------------- learn rules
def test_clean_rejects_contacts_limits_and_misses():
    skill, teacher, _ = taught()
    session = TeachingSession(skill, unc_max=1.0)
    goal = np.array([4.0, 7.0])
    path = teacher.ideal_path(goal, 50)
    rule = LearnClean(reach_tolerance=0.5)
    assert rule.noise_scale(session, gated_for(session, goal, path)) == 1.0
    assert rule.noise_scale(session, gated_for(session, goal, path, collision=True)) is None
    assert rule.noise_scale(session, gated_for(session, goal, path,
                                               joint_limit_violations=2)) is None
    assert rule.noise_scale(session, gated_for(session, goal, path,
                                               reached=goal + [0.6, 0])) is None


def test_evidence_noise_grows_with_the_miss():
    skill, teacher, _ = taught()
    session = TeachingSession(skill, unc_max=1.0)
    goal = np.array([4.0, 7.0])
    path = teacher.ideal_path(goal, 50)
    rule = EvidenceNoise(tolerance=0.5)
    assert rule.noise_scale(session, gated_for(session, goal, path, reached=goal)) == 1.0
    assert rule.noise_scale(session, gated_for(session, goal, path,
                                               reached=goal + [0.0, 1.5])) == pytest.approx(10)


def test_explored_noise_reaches_the_skill_and_certifies_less():
    """The per-item noise is the skill's: the explored item carries it, and the variance at
    its context falls less than with a human's noise."""
    results = {}
    for scale in (1.0, 100.0):
        skill, teacher, ws = taught()
        goals = ws.grid(5)
        session = TeachingSession(skill, goals, unc_max=0.2,
                                  world=DrawingWorld(ws, random_state=1))
        j = session.next_exploration()
        _, item = session.explore(j, learn=ExploredNoise(scale))
        assert skill.demonstrations[-1].noise_scale == scale
        results[scale] = float(skill.weight_variance(item.context[None])[0])
    assert results[100.0] > 3 * results[1.0]


def test_shape_filter_rejects_a_convoluted_path():
    skill, teacher, _ = taught()
    session = TeachingSession(skill, unc_max=1.0)
    goal = np.array([4.0, 7.0])
    good = teacher.ideal_path(goal, 50)
    u = np.linspace(0, 1, 50)[:, None]
    # one wide loop (what 5 basis functions can carry; finer wiggles the encoding removes)
    loopy = good + 2.0 * np.sin(np.pi * u) * np.column_stack([np.sin(2 * np.pi * u[:, 0]),
                                                               np.cos(2 * np.pi * u[:, 0])])
    assert shape_cost(session, goal, good) < 1.2 < shape_cost(session, goal, loopy)
    rule = ShapeFilter(1.2)
    assert rule.noise_scale(session, gated_for(session, goal, good)) == 1.0
    assert rule.noise_scale(session, gated_for(session, goal, loopy)) is None


def test_all_of_and_make_learn_rule():
    rule = make_learn_rule([{"explored-noise": {"scale": 10}}, {"evidence": {"tolerance": 1}}])
    assert isinstance(rule, AllOf)
    skill, teacher, _ = taught()
    session = TeachingSession(skill, unc_max=1.0)
    goal = np.array([4.0, 7.0])
    path = teacher.ideal_path(goal, 50)
    assert rule.noise_scale(session, gated_for(session, goal, path,
                                               reached=goal + [1.0, 0])) == pytest.approx(20)
    assert AllOf([LearnAlways(), LearnClean(0.5)]).noise_scale(
        session, gated_for(session, goal, path, collision=True)) is None
    assert isinstance(make_learn_rule("always"), LearnAlways)
    with pytest.raises(ValueError, match="Expected learn rule in"):
        make_learn_rule("sometimes")
    with pytest.raises(ValueError, match="scale >= 1"):
        ExploredNoise(0.5)


def test_thesis_rule_object_equals_the_default():
    """LearnAlways is the thesis: the same records and data as no rule at all."""
    runs = []
    for learn in (None, LearnAlways()):
        skill, teacher, ws = taught(3)
        session = TeachingSession(skill, ws.grid(6), unc_max=0.1,
                                  world=DrawingWorld(ws, random_state=4))
        records = self_explore(session, teacher, max_iterations=8, learn=learn)
        runs.append(([r.chosen for r in records], skill.predict_mean(ws.grid(6))))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


# ---------------------------------------------------------------------------- refine worst
def test_refine_worst_corrects_the_worst_sample_within_budget():
    skill, teacher, ws = taught(1)
    session = TeachingSession(skill, ws.grid(6), unc_max=0.1,
                              world=DrawingWorld(ws, random_state=2))
    for _ in range(3):
        session.explore(session.next_exploration(), learn=ExploredNoise(4.0))
    costs = {tuple(i.context): shape_cost(session, i.context, i.trajectory)
             for i in session.items}
    refiner = RefineWorst(max_cost=min(costs.values()) - 1e-9, budget=1)
    worst = refiner.choose(session)
    assert costs[tuple(worst.context)] == max(costs.values())
    index = skill.find_demonstration(worst.context)
    assert skill.demonstrations[index].noise_scale == 4.0
    item = refiner.refine(session, teacher, worst)
    assert item.source == "refinement" and session.refinements == 1
    # the human's correction replaced the sample and counts as a human item
    assert skill.demonstrations[index].noise_scale == 1.0
    assert not np.allclose(skill.demonstrations[index].trajectory,
                           skill.encoder.to_phase(worst.trajectory))
    assert refiner.choose(session) is None        # budget spent


def test_refine_worst_in_the_loop_counts_human_items():
    skill, teacher, ws = taught(2)
    session = TeachingSession(skill, ws.grid(6), unc_max=0.1,
                              world=DrawingWorld(ws, random_state=5))
    records = self_explore(session, teacher, max_iterations=12,
                           refine=RefineWorst(max_cost=1.0, budget=2))
    actions = [r.action for r in records]
    assert actions.count("refine") == session.refinements <= 2
    assert session.refinements >= 1


class RightmostCertain(ExplorationRule):
    """A test rule: the certain available candidate farthest to the right."""

    name = "rightmost-certain"

    def choose(self, session, available):
        ok = available & (session.uncertainties < session.unc_max)
        if not ok.any():
            return None
        return int(np.argmax(np.where(ok, session.candidates[:, 0], -np.inf)))


def test_self_explore_skips_a_certain_prediction_the_gate_refuses():
    """A certain candidate whose predicted path leaves the world's workspace is refused by the
    gate: nothing is executed or learned, the candidate counts as visited, the loop goes on."""
    skill, teacher, _ = taught(0)
    narrow = DrawingWorkspace(sheet_low=(-1.0, -1.0), sheet_high=(6.5, 11.0),
                              sheet_margin=0.0)                   # x <= 6.5 only
    world = DrawingWorld(narrow, random_state=1)
    # two certain goals whose predicted paths reach beyond x = 6.5 (to 7.0 and 7.3), two
    # inside, one far away that stays uncertain (so the loop neither stops nor asks for a
    # demonstration within 5 states)
    goals = np.array([[9.0, 5.0], [9.0, 6.0], [5.0, 6.0], [4.0, 7.0], [60.0, 60.0]])
    session = TeachingSession(skill, goals, unc_max=0.6, world=world,
                              rule=RightmostCertain())
    assert (session.uncertainties[:4] < 0.6).all() and session.uncertainties[4] >= 0.6
    records = self_explore(session, teacher, max_iterations=5)
    assert [r.chosen for r in records[:4]] == [0, 1, 2, 3]
    assert session.refused_explorations == 2
    assert world.executions == session.explorations == 2
    assert session.visited.tolist() == [True, True, True, True, False]
    assert all(item.context[0] <= 6.5 for item in session.items)


# ---------------------------------------------------------------------------- the calibrated gate
def _draws_passing(skill, context, test, n=3000, seed=1):
    """Fraction of paths drawn from the model's mean-path band at ``context`` (teacher = mean +
    epistemic error) for which the predicted mean passes ``test``."""
    p = skill.predict(context)
    rng = np.random.default_rng(seed)
    values, vectors = np.linalg.eigh(p.weight_covariance)
    root = vectors * np.sqrt(np.clip(values, 0, None))
    w = p.weight_mean.ravel()[None] + rng.standard_normal((n, root.shape[0])) @ root.T
    teacher = np.einsum("tn,knd->ktd", p.basis, w.reshape(n, *p.weight_mean.shape))
    verdicts = test.judge(np.repeat(p.mean[None], n, 0), teacher[:, -1], teacher)
    return float(np.mean(verdicts.accepted))


@pytest.mark.parametrize("context_phase", [None, 1.0])
def test_acceptance_threshold_means_the_model_gives_the_test_95_percent(context_phase):
    """Below the calibrated threshold the model's own band passes the test with >= 95 %
    (checked by independent draws), above it with less; with the path ending at its goal
    (context_phase) the end criterion no longer binds and the threshold is looser."""
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                  noise=2.5e-3, promp_noise=1e-4, prior_mean="mean",
                  context_phase=context_phase)
    rng = np.random.default_rng(0)
    workspace = DrawingWorkspace()
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    for goal in workspace.random_goals(3, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    threshold = acceptance_threshold(skill, SHEET_ACCEPTANCE)
    grid = workspace.grid(12)
    unc = skill.uncertainty(grid)
    inside = grid[np.argmin(np.where(unc < threshold, threshold - unc, np.inf))]
    outside = grid[np.argmin(np.where(unc > threshold, unc - threshold, np.inf))]
    assert _draws_passing(skill, inside, SHEET_ACCEPTANCE) >= 0.94
    assert _draws_passing(skill, outside, SHEET_ACCEPTANCE) < 0.95 + 0.01
    far = np.array([30.0, 30.0])                        # far from every demonstration
    assert skill.uncertainty(far[None])[0] > threshold
    assert _draws_passing(skill, far, SHEET_ACCEPTANCE) < 0.9
    looser = acceptance_threshold(skill, SHEET_ACCEPTANCE, confidence=0.5)
    tighter = acceptance_threshold(skill, SHEET_ACCEPTANCE, margin=0.2)
    assert tighter < threshold < looser
    assert acceptance_threshold(skill, SHEET_ACCEPTANCE) == threshold      # deterministic


def test_acceptance_threshold_is_looser_when_paths_end_at_their_goals():
    a, _, _ = taught()
    b = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
              noise=2.5e-3, promp_noise=1e-4, prior_mean="mean", context_phase=1.0)
    for d in a.demonstrations:
        b.add_demonstration(d.context, d.trajectory)
    assert acceptance_threshold(b, SHEET_ACCEPTANCE) > 2 * acceptance_threshold(
        a, SHEET_ACCEPTANCE)


def test_acceptance_threshold_refuses_bad_arguments():
    skill, _, _ = taught()
    for kwargs, match in (({"confidence": 1.0}, "confidence"), ({"confidence": 0}, "confidence"),
                          ({"margin": -0.1}, "margin"), ({"margin": 0.5}, "margin"),
                          ({"margin": float("nan")}, "margin")):
        with pytest.raises(ValueError, match=match):
            acceptance_threshold(skill, SHEET_ACCEPTANCE, **kwargs)
    with pytest.raises(ValueError, match="fitted"):
        acceptance_threshold(make_skill(), SHEET_ACCEPTANCE)


def test_averaging_threshold_asks_for_k_demonstrations_worth():
    """Below averaging_threshold(skill, k) a context's s^2 is at most sigma_s^2 / k: k
    demonstrations of that very context make it certain, k - 1 do not."""
    workspace = DrawingWorkspace()
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=0)
    goal = workspace.random_goals(1, np.random.default_rng(0))[0]
    for k in (1, 2, 4):
        skill = make_skill()
        for _ in range(k):
            skill.add_demonstration(goal, teacher.demonstrate(goal))
        unc = skill.uncertainty(goal[None])[0]
        assert unc < averaging_threshold(skill, k)
        assert unc > averaging_threshold(skill, k + 1)
    # the same rule on every context: unc < threshold iff s^2 < sigma_s^2 / k
    skill, _, workspace = taught()
    grid = workspace.grid(10)
    for k in (0.5, 1, 3):
        below = skill.uncertainty(grid) < averaging_threshold(skill, k)
        assert np.array_equal(below, skill.weight_variance(grid) < skill.noise_ / k)
    assert averaging_threshold(skill, 4) < averaging_threshold(skill, 2)
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="n_averaged"):
            averaging_threshold(skill, bad)
    with pytest.raises(ValueError, match="fitted"):
        averaging_threshold(make_skill(), 2)
