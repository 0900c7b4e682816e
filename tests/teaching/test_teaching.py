"""The four teaching loops (thesis Alg. 1-4) and the request strategies."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import (
    Execution,
    Gate,
    SafeExecutor,
    SessionObserver,
    TeachingSession,
    UncertainExecutionError,
    active_request,
    refine,
    self_explore,
)
from teachable.teaching.exploration import LargestCertainGain, MostUncertainBelowTrigger
from teachable.teaching.requests import IntegratedVarianceReduction, MaxUncertainty, RandomRequest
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
    session = TeachingSession(skill, candidates, unc_max=unc_max, world=world,
                              random_state=rng)
    self_explore(session, teacher, max_iterations=8)
    executor = SafeExecutor(session, teacher, max_requests=1)
    for j in range(3):   # thresholds below the noise floor make some of these refuse
        try:
            executor.run(candidates[j])
        except UncertainExecutionError:
            pass   # refused: allowed, executing would not be
    for j in range(3, 8):   # direct calls to the gate, certain or not
        try:
            Gate(unc_max).execute_prediction(skill, world, candidates[j], require_certain=True)
        except UncertainExecutionError:
            assert skill.uncertainty(candidates[j:j + 1])[0] >= unc_max


def test_the_gate_refuses_without_calling_the_world():
    skill = make_skill()
    skill.add_demonstration([5.0, 5.0], DrawingTeacher().demonstrate([5.0, 5.0]))

    class FailWorld:
        def execute(self, trajectory, speed=1.0):
            raise AssertionError("must not be called")

    with pytest.raises(UncertainExecutionError, match="unc_max"):
        Gate(0.2).execute_prediction(skill, FailWorld(), np.array([50.0, 50.0]),
                                     require_certain=True)


def test_safe_executor_requests_a_demonstration_only_when_uncertain():
    teacher = DrawingTeacher(random_state=0)
    skill = make_skill()
    skill.add_demonstration([5.0, 5.0], teacher.demonstrate([5.0, 5.0]))
    world = DrawingWorld(random_state=0)
    received = Collect()
    executor = SafeExecutor(TeachingSession(skill, unc_max=0.2, world=world,
                                            observers=[received]), teacher)
    certain = executor.run([5.0, 5.0])
    assert certain.demonstrations_requested == 0 and skill.n_demonstrations == 1
    far = executor.run([1.0, 9.0])
    assert far.uncertainty_before >= 0.2 > far.uncertainty
    assert far.demonstrations_requested == 1 and len(received.items) == 1
    assert len(received.executions) == 2 and received.items[0].source == "human"
    np.testing.assert_allclose(far.execution.reached, [1.0, 9.0], atol=0.2)


def test_safe_executor_gives_up_when_threshold_is_below_noise_floor():
    teacher = DrawingTeacher(random_state=0)
    skill = make_skill()
    executor = SafeExecutor(TeachingSession(skill, unc_max=1e-4, world=DrawingWorld()), teacher,
                            max_requests=2)
    with pytest.raises(UncertainExecutionError):
        executor.run([5.0, 5.0])
    assert skill.n_demonstrations == 2


class Collect(SessionObserver):
    """Keeps everything a session reports."""

    def __init__(self):
        self.states, self.executions, self.items, self.undone = [], [], [], []

    def on_state(self, session, record):
        self.states.append(record)
        return {"n": session.skill.n_demonstrations}

    def on_execution(self, session, gated):
        self.executions.append(gated)

    def on_item(self, session, item):
        self.items.append(item)

    def on_undo(self, session, item):
        self.undone.append(item)


def taught(seed=0, n_initial=3):
    workspace = DrawingWorkspace()
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = make_skill()
    for goal in workspace.random_goals(n_initial, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill, teacher, workspace.random_goals(10, rng)


def session_of(skill, goals, unc_max=0.2, **kwargs):
    return TeachingSession(skill, goals, unc_max=unc_max, **kwargs)


def test_max_uncertainty_and_random_choose_as_specified():
    skill, _, goals = taught()
    session = session_of(skill, goals, random_state=0)
    unc = session.uncertainties
    available = np.ones(10, bool)
    available[np.argmax(unc)] = False
    j = MaxUncertainty().choose(session, available)
    assert j == np.argsort(unc)[-2]
    picks = {RandomRequest().choose(session, available) for _ in range(200)}
    assert picks == set(np.flatnonzero(available))


def test_integrated_variance_closed_form_equals_adding_the_point():
    skill, teacher, goals = taught()
    cov = skill.gp.posterior_covariance(goals, goals)
    var = np.diag(cov)
    j = 4
    predicted = var - cov[:, j] ** 2 / (var[j] + skill.noise)
    skill.add_demonstration(goals[j], teacher.demonstrate(goals[j]))
    np.testing.assert_allclose(skill.weight_variance(goals), predicted, atol=1e-10)


def brute_force_totals(skill, goals):
    """Summed uncertainty over the goals after really adding a (dummy) demonstration at each."""
    totals = []
    for k in range(len(goals)):
        trial = Skill.from_config(skill.get_config())
        for d in skill.demonstrations:
            trial.add_demonstration(d.context, d.trajectory)
        trial.add_demonstration(goals[k], np.zeros((50, 2)))
        totals.append(trial.uncertainty(goals).sum())
    return np.array(totals)


def test_integrated_variance_picks_the_largest_total_reduction():
    skill, _, goals = taught()
    j = IntegratedVarianceReduction().choose(session_of(skill, goals), np.ones(10, bool))
    assert j == int(np.argmin(brute_force_totals(skill, goals)))


def test_integrated_variance_in_a_loop_reads_the_sessions_candidate_set():
    """In a loop the strategy scores on the session's own set, which follows the skill: each
    pick equals the brute-force pick among the candidates not demonstrated yet."""
    skill, teacher, goals = taught()
    session = session_of(skill, goals, unc_max=1e-6, strategy="integrated-variance")
    held = session.candidate_set
    for _ in range(4):
        totals = brute_force_totals(skill, goals)
        totals[session.visited] = np.inf
        j = session.next_request()
        assert j == int(np.argmin(totals))
        session.demonstrate(j, teacher.demonstrate(goals[j]))
    assert session.candidate_set is held and held.solves.shape == (7, 10)


def test_active_request_stops_when_certain_and_counts_iterations():
    skill, teacher, goals = taught()
    session = session_of(skill, goals, random_state=0)
    records = active_request(session, teacher, max_iterations=30)
    assert Gate(0.2).judge(records[-1].uncertainties).mastered
    assert not Gate(0.2).judge(records[-2].uncertainties).mastered
    assert records[-1].action == "stop"
    assert all(r.action == "request" for r in records[:-1])
    assert [r.human_demonstrations for r in records] == list(range(3, 3 + len(records)))
    assert skill.n_demonstrations == 3 + len(records) - 1
    assert session.records == tuple(records)


def test_mean_stopping_is_never_later_than_all():
    for seed in range(3):
        lengths = []
        for stopping in ("mean", "all"):
            skill, teacher, goals = taught(seed)
            session = session_of(skill, goals, stopping=stopping, strategy=MaxUncertainty())
            lengths.append(len(active_request(session, teacher, max_iterations=30)))
        assert lengths[0] <= lengths[1]


def test_self_exploration_adds_reached_context_and_executed_trajectory():
    skill, teacher, goals = taught()
    seen = Collect()
    session = session_of(skill, goals, world=DrawingWorld(random_state=1), observers=[seen])
    records = self_explore(session, teacher, max_iterations=30)
    explored = [i for i in seen.items if i.source == "exploration"]
    assert len(explored) == len(seen.executions) > 0
    for item, gated in zip(explored, seen.executions, strict=True):
        execution = gated.execution
        np.testing.assert_array_equal(item.context, execution.reached)   # where it ended
        assert not np.array_equal(item.context, goals[gated.candidate])
        np.testing.assert_array_equal(item.trajectory, execution.trajectory)
        assert gated.certain and execution.speed == 1.0 and item.candidate == gated.candidate
    humans = [r for r in records if r.action == "request"]
    for r in humans:   # a human was asked only when nothing was below the trigger
        below = r.uncertainties < 0.2
        assert not below[[j for j in range(10) if j not in
                          [q.chosen for q in records[:records.index(r)]]]].any()
    assert seen.states == list(records)
    assert [r.metrics["n"] for r in records] == [3 + k for k in range(len(records))]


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
    seen = Collect()
    session = TeachingSession(skill, unc_max=0.2, world=world, observers=[seen])
    first = session.execute_prediction(goal)
    assert first.execution.info["collision"] and first.certain
    steps = refine(session, teacher, goal, max_refinements=10)
    assert steps[-1].corrected is False                      # accepted at the end
    assert all(s.replaced == 2 for s in steps[:-1])          # replaced, never added
    assert skill.n_demonstrations == 3
    assert not steps[-1].execution.info["collision"]
    assert steps[0].execution.info["collision"] and steps[0].execution.speed == 1.0
    # every execution after the first (being refined) ran slowly
    assert all(s.execution.speed < 1.0 for s in steps[1:])
    assert [i.source for i in seen.items] == ["refinement"] * (len(steps) - 1)
    assert session.refinements == len(steps) - 1


def test_refinement_adds_when_context_has_no_data_and_runs_uncertain_slowly():
    skill, teacher, _ = taught()
    goal = np.array([9.0, 9.0])
    assert skill.predict(goal).uncertainty >= 0.2
    session = TeachingSession(skill, unc_max=0.2, world=DrawingWorld())
    steps = refine(session, teacher, goal, max_refinements=1)
    assert steps[0].execution.speed < 1.0 and steps[0].replaced is None
    assert skill.find_demonstration(goal) is not None


def test_execution_record_is_immutable_value():
    e = Execution(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(AttributeError):
        e.speed = 2.0


def test_certain_area_rule_picks_the_largest_closed_form_gain():
    skill, teacher, _ = taught(seed=2)
    goals = DrawingWorkspace().grid(8)
    session = session_of(skill, goals)
    unc = session.uncertainties
    available = np.ones(len(goals), bool)
    j = LargestCertainGain().choose(session, available)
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
    assert MostUncertainBelowTrigger().choose(session, available) == \
        below[np.argmax(unc[below])]
    assert LargestCertainGain().choose(session, np.zeros(len(goals), bool)) is None


def test_learn_filter_skips_executions_but_uses_the_candidate():
    skill, teacher, goals = taught()
    n_before = skill.n_demonstrations
    seen = Collect()
    session = session_of(skill, goals, world=DrawingWorld(random_state=0), observers=[seen])
    records = self_explore(session, teacher, max_iterations=6, learn=lambda e: False)
    explored = [r for r in records if r.action == "explore"]
    humans = [r for r in records if r.action == "request"]
    assert len(explored) == len(seen.executions) > 0
    assert skill.n_demonstrations == n_before + len(humans)   # nothing self-explored learned
    cells = [g.candidate for g in seen.executions]
    assert len(set(cells)) == len(cells)                      # each candidate used once
    assert session.visited[cells].all() and session.explorations == 0
