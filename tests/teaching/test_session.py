"""The teaching session: steps one at a time equal the loops, undo, recorders, errors."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.store import SkillStore
from teachable.teaching import (
    EXPLORATION_RULES,
    REQUEST_STRATEGIES,
    Bounds,
    Gate,
    SessionObserver,
    StoreRecorder,
    TeachingSession,
    UncertainExecutionError,
    active_request,
    self_explore,
)
from teachable.teaching.gate import execute_prediction
from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld


def make_skill():
    return Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                 noise=2.5e-3, promp_noise=1e-4)


def taught(seed=0, n_initial=3, skill=None):
    workspace = DrawingWorkspace()
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = skill or make_skill()
    for goal in workspace.random_goals(n_initial, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill, teacher, workspace.random_goals(10, rng)


class CountingWorld:
    """A real drawing world that counts its calls and the speeds it ran at."""

    def __init__(self, seed=0):
        self.inner = DrawingWorld(random_state=seed)
        self.speeds = []

    def execute(self, trajectory, speed=1.0):
        self.speeds.append(speed)
        return self.inner.execute(trajectory, speed)


def test_single_steps_equal_the_self_exploration_loop():
    """Driving the session by hand (as the page or a console does) gives the loop's records."""
    skill_a, teacher_a, goals = taught()
    loop = TeachingSession(skill_a, goals, unc_max=0.2, world=DrawingWorld(random_state=3))
    records = self_explore(loop, teacher_a, max_iterations=12)
    skill_b, teacher_b, _ = taught()
    session = TeachingSession(skill_b, goals, unc_max=0.2, world=DrawingWorld(random_state=3))
    for _ in range(12):
        session.record_state()
        if session.is_done() or len(session.records) == 12:
            break
        j = session.next_exploration()
        if j is None:
            j = session.next_request()
            session.demonstrate(j, teacher_b.demonstrate(goals[j]))
        else:
            session.explore(j)
    assert [(r.action, r.chosen, r.human_demonstrations, r.explorations) for r in records] == \
        [(r.action, r.chosen, r.human_demonstrations, r.explorations) for r in session.records]
    assert {r.action for r in records} == {"explore", "request", "stop"}
    np.testing.assert_array_equal(skill_a.predict_mean(goals), skill_b.predict_mean(goals))


def test_undo_restores_skill_counts_and_visited():
    skill, teacher, goals = taught()
    undone = []

    class Watch(SessionObserver):
        def on_undo(self, session, item):
            undone.append(item.source)

    session = TeachingSession(skill, goals, unc_max=0.2, world=DrawingWorld(random_state=0),
                              observers=[Watch()])
    before = skill.predict_mean(goals)
    j = session.next_request()
    session.demonstrate(j, teacher.demonstrate(goals[j]))
    k = session.next_exploration()
    assert k is not None
    session.explore(k)
    corrected = skill.predict(goals[j]).mean + 0.3
    item = session.correct(goals[j], corrected)
    assert item.replaced == 3 and skill.n_demonstrations == 5
    replaced_mean = skill.predict_mean(goals)
    assert session.undo().source == "refinement"
    assert not np.allclose(skill.predict_mean(goals), replaced_mean)
    assert session.undo().source == "exploration"
    assert not session.visited[k] and session.explorations == 0
    assert session.undo().source == "human"
    assert session.undo() is None
    assert skill.n_demonstrations == 3 and session.human_demonstrations == 3
    assert not session.visited.any()
    np.testing.assert_allclose(skill.predict_mean(goals), before, atol=1e-10)
    assert undone == ["refinement", "exploration", "human"]


def test_the_gate_decides_the_speed_and_refuses_without_calling_the_world():
    skill, teacher, goals = taught()
    world = CountingWorld()
    unc = skill.uncertainty(goals)
    certain, uncertain = goals[np.argmin(unc)], np.array([30.0, 30.0])
    assert execute_prediction(skill, world, certain, 0.2).execution.speed == 1.0
    assert execute_prediction(skill, world, certain, 0.2, slow=True).execution.speed == 0.25
    slow = execute_prediction(skill, world, uncertain, 0.2, slow_speed=0.5)
    assert not slow.certain and slow.execution.speed == 0.5
    with pytest.raises(UncertainExecutionError, match="unc_max"):
        execute_prediction(skill, world, uncertain, 0.2, require_certain=True)
    assert world.speeds == [1.0, 0.25, 0.5]
    session = TeachingSession(skill, goals, unc_max=0.2, world=world)
    j = int(np.argmax(unc))
    assert unc[j] >= 0.2
    with pytest.raises(UncertainExecutionError):
        session.explore(j)           # exploration goes through the gate: refused
    assert len(world.speeds) == 3 and not session.visited[j]


def test_predicted_means_follow_the_skill_in_any_dimension():
    rng = np.random.default_rng(1)
    skill = make_skill()
    for _ in range(4):
        skill.add_demonstration(rng.uniform(0, 5, 3), rng.normal(size=(30, 3)))
    candidates = rng.uniform(0, 5, (7, 3))
    session = TeachingSession(skill, candidates, unc_max=0.2)
    np.testing.assert_allclose(session.predicted_means(), skill.predict_mean(candidates),
                               atol=1e-10)
    session.demonstrate(2, rng.normal(size=(30, 3)))
    np.testing.assert_allclose(session.predicted_means(), skill.predict_mean(candidates),
                               atol=1e-10)
    np.testing.assert_allclose(session.uncertainties, skill.uncertainty(candidates),
                               atol=1e-12)


def test_a_session_over_a_store_records_every_item(tmp_path):
    skill, teacher, goals = taught()
    path = tmp_path / "taught.db"
    with SkillStore.create(path, skill.get_config()) as store:
        for d in skill.demonstrations:
            store.record_demonstration(d.context, d.trajectory)
        session = TeachingSession(store.skill, goals, unc_max=0.2,
                                  world=DrawingWorld(random_state=0),
                                  recorder=StoreRecorder(store))
        records = self_explore(session, teacher, max_iterations=6)
        assert len(store) == 3 + sum(r.action != "stop" for r in records)
        sources = [item.source for item in store.items()]
        assert sources.count("exploration") == session.explorations > 0
        assert session.items[-1].id == store.item_ids[-1]
        live = store.skill.predict_mean(goals)
        session.undo()
        assert len(store) == 3 + sum(r.action != "stop" for r in records) - 1
    with SkillStore.open(path) as store:
        assert len(store) == len(session.items) + 3
        assert not np.allclose(store.skill.predict_mean(goals), live)


def test_active_request_drives_the_session_strategy_by_name():
    skill, teacher, goals = taught()
    session = TeachingSession(skill, goals, unc_max=0.2, strategy="random", random_state=0)
    records = active_request(session, teacher, max_iterations=30)
    chosen = [r.chosen for r in records[:-1]]
    assert len(set(chosen)) == len(chosen) and session.visited[chosen].all()
    assert session.is_certain()


def test_registries_have_distinct_names():
    assert not set(REQUEST_STRATEGIES) & set(EXPLORATION_RULES)
    for registry in (REQUEST_STRATEGIES, EXPLORATION_RULES):
        assert all(cls.name == name for name, cls in registry.items())


def test_bad_input_is_named():
    skill, teacher, goals = taught()
    with pytest.raises(ValueError, match="unc_max"):
        TeachingSession(skill, goals, unc_max=-1.0)
    with pytest.raises(ValueError, match="request strategy in"):
        TeachingSession(skill, goals, unc_max=0.2, strategy="max-uncertainty-below-trigger")
    with pytest.raises(ValueError, match="exploration rule in"):
        TeachingSession(skill, goals, unc_max=0.2, rule="max-uncertainty")
    with pytest.raises(ValueError, match="candidates"):
        TeachingSession(skill, goals[:, :1], unc_max=0.2)
    with pytest.raises(ValueError, match="stopping"):
        TeachingSession(skill, goals, unc_max=0.2, stopping="never")
    with pytest.raises(ValueError, match="visited with shape"):
        TeachingSession(skill, goals, unc_max=0.2, visited=[True])
    session = TeachingSession(skill, goals, unc_max=0.2)
    with pytest.raises(ValueError, match="candidate to be an index in"):
        session.demonstrate(10, teacher.demonstrate(goals[0]))
    with pytest.raises(ValueError, match="no world"):
        session.execute_prediction(goals[0])
    with pytest.raises(ValueError, match="SessionObserver"):
        session.add_observer(print)
    with pytest.raises(ValueError, match="no candidates"):
        TeachingSession(skill, unc_max=0.2).next_request()
    with pytest.raises(ValueError, match="recorder"):
        TeachingSession(skill, goals, unc_max=0.2, recorder=_OtherRecorder())
    assert skill.n_demonstrations == 3          # nothing was changed


def test_a_session_takes_its_gate_whole_or_its_settings_never_both():
    skill, _, goals = taught()
    gate = Gate(0.2, slow_speed=0.5, stopping="mean")
    session = TeachingSession(skill, goals, gate=gate)
    assert session.gate is gate and session.unc_max == 0.2
    assert session.slow_speed == 0.5 and session.stopping == "mean"
    for extra in ({"unc_max": 0.2}, {"slow_speed": 0.5}, {"stopping": "all"}):
        with pytest.raises(ValueError, match=f"either a gate or {next(iter(extra))}"):
            TeachingSession(skill, goals, gate=gate, **extra)
    with pytest.raises(ValueError, match="unc_max .or a gate"):
        TeachingSession(skill, goals)
    with pytest.raises(ValueError, match="gate to be a Gate"):
        TeachingSession(skill, goals, gate=0.2)
    default = TeachingSession(skill, goals, unc_max=0.2)
    assert default.gate == Gate(0.2, 0.25, "all")


def test_the_gate_judges_k_uncertainties_and_their_paths():
    gate = Gate(0.2, stopping="mean", bounds=Bounds((0.0, 0.0), (1.0, 1.0)))
    paths = np.full((3, 4, 2), 0.5)
    paths[2, 1] = [0.5, 1.5]                            # leaves the box
    verdict = gate.judge([0.1, 0.3, 0.1], paths=paths)
    assert verdict.below.tolist() == [True, False, True]
    assert verdict.inside.tolist() == [True, True, False]
    assert verdict.certain.tolist() == [True, False, False]
    assert verdict.mastered                              # mean 0.167 < 0.2
    assert not Gate(0.2).judge([0.1, 0.3, 0.1]).mastered  # "all"
    assert gate.judge([]).mastered and gate.judge([]).certain.shape == (0,)
    with pytest.raises(ValueError, match=r"paths of shape \(3, n_steps, n_dims\)"):
        gate.judge([0.1, 0.3, 0.1], paths=paths[:2])
    with pytest.raises(ValueError, match="uncertainties of shape"):
        gate.judge(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="bounds to be a Bounds"):
        Gate(0.2, bounds=((0, 0), (1, 1)))
    for bad in (0.0, -1.0, float("nan"), True, "0.2"):
        with pytest.raises(ValueError, match="unc_max"):
            Gate(bad)


class _OtherRecorder:
    skill = make_skill()
