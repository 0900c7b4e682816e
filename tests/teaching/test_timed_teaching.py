"""Durations through the teaching loop: a teacher that answers with a TimedDemonstration gives
its items their time stamps, so a session teaches how long the movement takes (the duration
model of robot_io) as an import does; a teacher that answers with arrays works as before."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.robot_io import DurationModel, Limits, plan_execution
from teachable.store import SkillStore
from teachable.teaching import (
    StoreRecorder,
    TeachingSession,
    TimedDemonstration,
    active_request,
    refine,
)
from teachable.teaching.protocols import trajectory_and_times
from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld


def seconds_at(context) -> float:
    """The teacher's own duration: longer movements to goals further right."""
    return 1.5 + 0.25 * float(context[0])


class TimedTeacher:
    """The drawing teacher, answering with the duration it took (at 50 samples a second)."""

    def __init__(self, seed=0):
        self.inner = DrawingTeacher(DrawingWorkspace(), imperfection=0.01, random_state=seed)

    def demonstrate(self, context):
        path = self.inner.demonstrate(context)
        start = 10.0 + float(np.sum(context))           # any origin: only the span counts
        return TimedDemonstration(path, start + np.linspace(0.0, seconds_at(context),
                                                            len(path)))

    def correct(self, context, executed):
        return TimedDemonstration.lasting(self.inner.demonstrate(context), 2 * seconds_at(context))


def make_skill():
    return Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                 noise=2.5e-3, promp_noise=1e-4)


def goals(n, seed=1):
    return DrawingWorkspace().random_goals(n, np.random.default_rng(seed))


def test_a_timed_teachers_durations_are_learned_from_the_session():
    session = TeachingSession(make_skill(), goals(12), unc_max=1e-9)
    active_request(session, TimedTeacher(), max_iterations=9)
    items = session.items
    assert len(items) == 8 and all(item.times is not None for item in items)
    for item in items:
        assert item.times.shape == (len(item.trajectory),) and not item.times.flags.writeable
        assert item.times[-1] - item.times[0] == pytest.approx(seconds_at(item.context))
    model = DurationModel.from_session(session)
    assert model.n_demonstrations == 8
    held_out = goals(1, seed=7)[0]
    learned = model.predict(held_out)
    assert learned.seconds == pytest.approx(seconds_at(held_out), rel=0.05)
    plan = plan_execution(session.skill, held_out, Limits.of(2, 1e3, 1e4),
                          duration_model=model)
    assert plan.learned_duration == learned
    assert plan.nominal_duration == pytest.approx(learned.seconds)


def test_a_teacher_of_arrays_gives_untimed_items_as_before():
    teacher = DrawingTeacher(DrawingWorkspace(), imperfection=0.01, random_state=0)
    session = TeachingSession(make_skill(), goals(6), unc_max=1e-9)
    active_request(session, teacher, max_iterations=4)
    assert len(session.items) == 3 and all(item.times is None for item in session.items)
    assert DurationModel.from_session(session) is None


def test_the_store_keeps_a_timed_teachers_stamps(tmp_path):
    with SkillStore.create(tmp_path / "timed.db", make_skill().get_config()) as store:
        session = TeachingSession(store.skill, goals(8), unc_max=1e-9,
                                  recorder=StoreRecorder(store))
        active_request(session, TimedTeacher(), max_iterations=6)
        stored = store.items()
        assert [item.times.tolist() for item in stored] == [
            item.times.tolist() for item in session.items]
        from_store = DurationModel.from_items(stored).predict(goals(1, 7)[0])
    assert from_store == DurationModel.from_session(session).predict(goals(1, 7)[0])


def test_a_timed_correction_stands_in_for_the_item_it_replaced():
    session = TeachingSession(make_skill(), goals(6), unc_max=1e9,
                              world=DrawingWorld(random_state=0))
    teacher = TimedTeacher()
    for goal in goals(4, seed=3):
        session.demonstrate(goal, teacher.demonstrate(goal))
    target = session.items[1].context
    steps = refine(session, teacher, target, max_refinements=1)
    assert steps[0].corrected and steps[0].replaced == 1
    assert session.items[-1].source == "refinement"
    assert session.items[-1].replaced == 1
    model = DurationModel.from_session(session)
    assert model.n_demonstrations == 4                   # the corrected item counts once
    spans = sorted(float(np.ptp(item.times)) for item in session.items)
    assert spans[-1] == pytest.approx(2 * seconds_at(target))


def test_bad_time_stamps_are_refused_with_the_reason():
    path = np.zeros((5, 2))
    with pytest.raises(ValueError, match=r"times with shape \(5,\)"):
        TimedDemonstration(path, np.arange(4.0))
    with pytest.raises(ValueError, match="times strictly increasing"):
        TimedDemonstration(path, [0.0, 1.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="seconds > 0"):
        TimedDemonstration.lasting(path, 0.0)
    timed = TimedDemonstration.lasting(path, 2.0)
    assert timed.duration == 2.0 and timed.times[0] == 0.0
    with pytest.raises(ValueError, match="time stamps once"):
        trajectory_and_times(timed, np.arange(5.0))
    session = TeachingSession(make_skill(), goals(3), unc_max=0.2)
    with pytest.raises(ValueError, match="time stamps once"):
        session.demonstrate(0, timed, times=np.arange(5.0))
    assert session.items == () and session.skill.n_demonstrations == 0
