"""The four teaching loops (thesis Alg. 1-4) and the request strategies."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import (
    Execution,
    IntegratedVarianceReduction,
    MaxUncertainty,
    RandomRequest,
    SafeExecutor,
    UncertainExecutionError,
    active_request,
    execute_if_certain,
    is_certain,
    make_strategy,
    refine,
    self_explore,
)
from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld


def make_skill(length_scale=4.0):
    return Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(length_scale, "fixed"),
                 noise=2.5e-3, promp_noise=1e-4)


class GateCheckingWorld:
    """A real drawing world that, on every call, checks the trajectory it is given is the
    current mean prediction of a candidate whose uncertainty is below ``unc_max``."""

    def __init__(self, skill, candidates, unc_max, seed=0):
        self.skill, self.candidates, self.unc_max = skill, candidates, unc_max
        self.inner = DrawingWorld(random_state=seed)
        self.calls = 0

    def execute(self, trajectory, speed=1.0):
        means = self.skill.predict_mean(self.candidates)
        distance = np.abs(means - trajectory[None]).max(axis=(1, 2))
        j = int(np.argmin(distance))
        assert distance[j] < 1e-12, "executed something that is not a current prediction"
        assert self.skill.uncertainty(self.candidates[j:j + 1])[0] < self.unc_max
        self.calls += 1
        return self.inner.execute(trajectory, speed)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), unc_max=st.floats(0.01, 0.6),
       n_initial=st.integers(1, 4), length_scale=st.floats(1.0, 6.0))
def test_no_trajectory_above_the_threshold_is_ever_executed(seed, unc_max, n_initial,
                                                            length_scale):
    rng = np.random.default_rng(seed)
    workspace = DrawingWorkspace()
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    candidates = np.vstack([workspace.random_goals(6, rng), [[30.0, 30.0], [-5.0, 12.0]]])
    skill = make_skill(length_scale)
    for goal in workspace.random_goals(n_initial, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    world = GateCheckingWorld(skill, candidates, unc_max, seed)
    self_explore(skill, world, teacher, candidates, unc_max, max_iterations=8, random_state=rng)
    executor = SafeExecutor(skill, world, teacher, unc_max, max_requests=1)
    for j in range(3):   # thresholds below the noise floor make some of these refuse
        try:
            executor.run(candidates[j])
        except UncertainExecutionError:
            pass   # refused: allowed, executing would not be
    for j in range(3, 8):   # direct calls to the gate, certain or not
        try:
            execute_if_certain(skill, world, candidates[j], unc_max)
        except UncertainExecutionError:
            assert skill.uncertainty(candidates[j:j + 1])[0] >= unc_max


def test_execute_if_certain_refuses_without_calling_the_world():
    skill = make_skill()
    skill.add_demonstration([5.0, 5.0], DrawingTeacher().demonstrate([5.0, 5.0]))

    class FailWorld:
        def execute(self, trajectory, speed=1.0):
            raise AssertionError("must not be called")

    with pytest.raises(UncertainExecutionError, match="unc_max"):
        execute_if_certain(skill, FailWorld(), np.array([50.0, 50.0]), 0.2)


def test_safe_executor_requests_a_demonstration_only_when_uncertain():
    teacher = DrawingTeacher(random_state=0)
    skill = make_skill()
    skill.add_demonstration([5.0, 5.0], teacher.demonstrate([5.0, 5.0]))
    world = DrawingWorld(random_state=0)
    received = []
    executor = SafeExecutor(skill, world, teacher, 0.2,
                            on_demonstration=lambda c, t: received.append(c))
    certain = executor.run([5.0, 5.0])
    assert certain.demonstrations_requested == 0 and skill.n_demonstrations == 1
    far = executor.run([1.0, 9.0])
    assert far.uncertainty_before >= 0.2 > far.uncertainty
    assert far.demonstrations_requested == 1 and len(received) == 1
    np.testing.assert_allclose(far.execution.reached, [1.0, 9.0], atol=0.2)


def test_safe_executor_gives_up_when_threshold_is_below_noise_floor():
    teacher = DrawingTeacher(random_state=0)
    skill = make_skill()
    executor = SafeExecutor(skill, DrawingWorld(), teacher, unc_max=1e-4, max_requests=2)
    with pytest.raises(UncertainExecutionError):
        executor.run([5.0, 5.0])
    assert skill.n_demonstrations == 2


def taught(seed=0, n_initial=3):
    workspace = DrawingWorkspace()
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = make_skill()
    for goal in workspace.random_goals(n_initial, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill, teacher, workspace.random_goals(10, rng)


def test_max_uncertainty_and_random_choose_as_specified():
    skill, _, goals = taught()
    unc = skill.uncertainty(goals)
    available = np.ones(10, bool)
    available[np.argmax(unc)] = False
    rng = np.random.default_rng(0)
    j = MaxUncertainty().choose(skill, goals, unc, available, rng)
    assert j == np.argsort(unc)[-2]
    picks = {RandomRequest().choose(skill, goals, unc, available, rng) for _ in range(200)}
    assert picks == set(np.flatnonzero(available))


def test_integrated_variance_closed_form_equals_adding_the_point():
    skill, teacher, goals = taught()
    cov = skill.gp.posterior_covariance(goals, goals)
    var = np.diag(cov)
    j = 4
    predicted = var - cov[:, j] ** 2 / (var[j] + skill.noise)
    skill.add_demonstration(goals[j], teacher.demonstrate(goals[j]))
    np.testing.assert_allclose(skill.weight_variance(goals), predicted, atol=1e-10)


def test_integrated_variance_picks_the_largest_total_reduction():
    skill, _, goals = taught()
    unc = skill.uncertainty(goals)
    available = np.ones(10, bool)
    j = IntegratedVarianceReduction().choose(skill, goals, unc, available, None)
    totals = []
    for k in range(10):   # brute force: really add a (dummy) demonstration at each candidate
        trial = Skill.from_config(skill.get_config())
        for d in skill.demonstrations:
            trial.add_demonstration(d.context, d.trajectory)
        trial.add_demonstration(goals[k], np.zeros((50, 2)))
        totals.append(trial.uncertainty(goals).sum())
    assert j == int(np.argmin(totals))


def test_integrated_variance_in_a_loop_keeps_its_candidate_set_in_step():
    """In a loop the strategy's candidate set follows the skill: each pick equals the brute
    force pick of a fresh strategy; a new skill or new candidates get a new set."""
    skill, teacher, goals = taught()
    strategy = IntegratedVarianceReduction()
    available = np.ones(10, bool)
    for _ in range(4):
        unc = skill.uncertainty(goals)
        j = strategy.choose(skill, goals, unc, available, None)
        assert j == IntegratedVarianceReduction().choose(skill, goals, unc, available, None)
        held = strategy._candidate_set
        skill.add_demonstration(goals[j], teacher.demonstrate(goals[j]))
        available[j] = False
    strategy.choose(skill, goals, skill.uncertainty(goals), available, None)
    assert strategy._candidate_set is held                 # reused, updated in O(K m)
    strategy.choose(skill, goals[:5], skill.uncertainty(goals[:5]), available[:5], None)
    assert strategy._candidate_set is not held             # other candidates: a new set


def test_active_request_stops_when_certain_and_counts_iterations():
    skill, teacher, goals = taught()
    records = active_request(skill, teacher, goals, make_strategy("max-uncertainty"), 0.2,
                             stopping="all", max_iterations=30, random_state=0)
    assert is_certain(records[-1].uncertainties, 0.2, "all")
    assert not is_certain(records[-2].uncertainties, 0.2, "all")
    assert records[-1].action == "stop"
    assert [r.human_demonstrations for r in records] == list(range(3, 3 + len(records)))
    assert skill.n_demonstrations == 3 + len(records) - 1


def test_mean_stopping_is_never_later_than_all():
    for seed in range(3):
        a = active_request(*taught(seed)[:2], taught(seed)[2], MaxUncertainty(), 0.2,
                           stopping="mean", max_iterations=30)
        b = active_request(*taught(seed)[:2], taught(seed)[2], MaxUncertainty(), 0.2,
                           stopping="all", max_iterations=30)
        assert len(a) <= len(b)


def test_self_exploration_adds_reached_context_and_executed_trajectory():
    skill, teacher, goals = taught()
    world = DrawingWorld(random_state=1)
    items, executions = [], []
    records = self_explore(skill, world, teacher, goals, 0.2, max_iterations=30,
                           on_item=lambda s, c, t: items.append((s, c, t)),
                           on_execution=lambda j, e: executions.append((j, e)))
    explored = [i for i in items if i[0] == "exploration"]
    assert len(explored) == len(executions) > 0
    for (_, context, trajectory), (j, execution) in zip(explored, executions, strict=True):
        np.testing.assert_array_equal(context, execution.reached)   # where it ended, not goal
        assert not np.array_equal(context, goals[j])
        np.testing.assert_array_equal(trajectory, execution.trajectory)
    humans = [r for r in records if r.action == "request"]
    for r in humans:   # a human was asked only when nothing was below the trigger
        below = r.uncertainties < 0.2
        assert not below[[j for j in range(10) if j not in
                          [q.chosen for q in records[:records.index(r)]]]].any()


def test_refinement_replaces_that_contexts_data_until_accepted():
    plain = DrawingTeacher(DrawingWorkspace(), random_state=0)
    goal = np.array([5.0, 7.0])
    middle = plain.ideal_path(goal, 51)[25]          # the obstacle sits on the plain path
    workspace = DrawingWorkspace(obstacle=(middle[0], middle[1], 0.6))
    teacher = DrawingTeacher(workspace, random_state=0, correction_gain=0.7, tolerance=0.05)
    skill = make_skill()
    for g in ([3.0, 6.0], [7.0, 6.5], [5.0, 7.0]):
        skill.add_demonstration(g, plain.demonstrate(g))   # no detour: hits the obstacle
    world = DrawingWorld(workspace, tracking_noise=0.0, lag=0.0)
    assert world.execute(skill.predict(goal).mean).info["collision"]
    steps = refine(skill, world, teacher, goal, unc_max=0.2, max_refinements=10)
    assert steps[-1].corrected is False                      # accepted at the end
    assert all(s.replaced == 2 for s in steps[:-1])          # replaced, never added
    assert skill.n_demonstrations == 3
    assert not steps[-1].execution.info["collision"]
    assert steps[0].execution.info["collision"]
    # every execution after the first (being refined) ran slowly
    assert all(s.execution.speed < 1.0 for s in steps[1:])


def test_refinement_adds_when_context_has_no_data_and_runs_uncertain_slowly():
    skill, teacher, _ = taught()
    goal = np.array([9.0, 9.0])
    assert skill.predict(goal).uncertainty >= 0.2
    steps = refine(skill, DrawingWorld(), teacher, goal, unc_max=0.2, max_refinements=1)
    assert steps[0].execution.speed < 1.0 and steps[0].replaced is None
    assert skill.find_demonstration(goal) is not None


def test_execution_record_is_immutable_value():
    e = Execution(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(AttributeError):
        e.speed = 2.0


def test_certain_area_rule_picks_the_largest_closed_form_gain():
    from teachable.teaching import LargestCertainGain, MostUncertainBelowTrigger

    skill, teacher, _ = taught(seed=2)
    goals = DrawingWorkspace().grid(8)
    scores = skill.candidate_set(goals)
    unc = scores.uncertainty()
    available = np.ones(len(goals), bool)
    j = LargestCertainGain().choose(skill, scores, unc, available, 0.2)
    assert unc[j] < 0.2
    uncertain = unc >= 0.2

    def gain(k):   # brute force: really add a sample at candidate k
        trial = Skill.from_config(skill.get_config())
        for d in skill.demonstrations:
            trial.add_demonstration(d.context, d.trajectory)
        trial.add_demonstration(goals[k], np.zeros((50, 2)))
        return int(np.count_nonzero(uncertain & (trial.uncertainty(goals) < 0.2)))

    below = np.flatnonzero(unc < 0.2)
    assert gain(j) == max(gain(k) for k in below)
    assert MostUncertainBelowTrigger().choose(skill, scores, unc, available, 0.2) == \
        below[np.argmax(unc[below])]
    assert LargestCertainGain().choose(skill, scores, unc, np.zeros(len(goals), bool),
                                       0.2) is None


def test_learn_filter_skips_executions_but_uses_the_candidate():
    skill, teacher, goals = taught()
    n_before = skill.n_demonstrations
    seen = []
    records = self_explore(skill, DrawingWorld(random_state=0), teacher, goals, 0.2,
                           max_iterations=6, learn=lambda e: False,
                           on_execution=lambda j, e: seen.append(j))
    explored = [r for r in records if r.action == "explore"]
    humans = [r for r in records if r.action == "request"]
    assert len(explored) == len(seen) > 0
    assert skill.n_demonstrations == n_before + len(humans)   # nothing self-explored learned
    assert len(set(seen)) == len(seen)                        # each candidate used once
