"""An uncertain prediction never runs at full speed: the slow speed is a real reduction.

A slow speed of 1 (or more) would send an uncertain prediction to the world at full speed, so
every place a slow speed enters refuses it with a ValueError that names the argument; a world
that records the speeds it is given shows what really ran.
"""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import Gate, TeachingSession, refine
from teachable.teaching.gate import execute_prediction
from teachable.worlds import DrawingTeacher, DrawingWorld

UNC_MAX = 0.05
BAD_SLOW_SPEEDS = [1.0, 1, 3, 1.5, 0.0, -0.25, float("nan"), float("inf"), True, False, "0.5",
                   None, 1 + 0j]


class SpeedRecordingWorld(DrawingWorld):
    """The real drawing world, recording the speed of every execution it is given."""

    def __init__(self):
        super().__init__(random_state=0)
        self.speeds: list[float] = []

    def execute(self, trajectory, speed=1.0):
        self.speeds.append(speed)
        return super().execute(trajectory, speed)


def one_demonstration_skill() -> Skill:
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                  noise=2.5e-3, promp_noise=1e-4)
    skill.add_demonstration([5.0, 5.0], DrawingTeacher(random_state=0).demonstrate([5.0, 5.0]))
    return skill


FAR = np.array([8.0, 2.0])          # far from the one demonstration: unc well above UNC_MAX


def test_the_context_used_here_is_uncertain():
    assert one_demonstration_skill().uncertainty(FAR[None])[0] > 10 * UNC_MAX


@pytest.mark.parametrize("slow_speed", BAD_SLOW_SPEEDS)
def test_the_gate_refuses_a_slow_speed_that_is_no_reduction(slow_speed):
    world = SpeedRecordingWorld()
    with pytest.raises(ValueError, match="slow_speed"):
        execute_prediction(one_demonstration_skill(), world, FAR, UNC_MAX, slow_speed=slow_speed)
    assert world.speeds == []


@pytest.mark.parametrize("slow_speed", BAD_SLOW_SPEEDS)
def test_a_gate_cannot_be_made_with_a_slow_speed_that_is_no_reduction(slow_speed):
    with pytest.raises(ValueError, match="slow_speed"):
        Gate(UNC_MAX, slow_speed=slow_speed)


@pytest.mark.parametrize("slow_speed", [s for s in BAD_SLOW_SPEEDS if s is not None])
def test_a_session_refuses_a_slow_speed_that_is_no_reduction(slow_speed):
    world = SpeedRecordingWorld()
    with pytest.raises(ValueError, match="slow_speed"):
        TeachingSession(one_demonstration_skill(), unc_max=UNC_MAX, world=world,
                        slow_speed=slow_speed)
    assert world.speeds == []


@pytest.mark.parametrize("slow_speed", [0.25, 0.999, 1e-3])
def test_an_uncertain_prediction_runs_at_the_slow_speed(slow_speed):
    world = SpeedRecordingWorld()
    skill = one_demonstration_skill()
    gated = Gate(UNC_MAX, slow_speed=slow_speed).execute_prediction(skill, world, FAR)
    assert not gated.certain
    session = TeachingSession(skill, unc_max=UNC_MAX, world=world, slow_speed=slow_speed)
    session.execute_prediction(FAR)
    session.execute_prediction([5.0, 5.0], slow=True)     # certain, but asked for slow
    assert world.speeds == [slow_speed] * 3
    assert all(speed < 1.0 for speed in world.speeds)


def test_a_certain_prediction_runs_at_full_speed_unless_asked_for_slow():
    world = SpeedRecordingWorld()
    skill = one_demonstration_skill()
    session = TeachingSession(skill, unc_max=UNC_MAX, world=world)
    assert session.gate.certain(skill.uncertainty(np.array([[5.0, 5.0]])), skill=skill)[0]
    session.execute_prediction([5.0, 5.0])
    session.execute_prediction([5.0, 5.0], slow=True)
    assert world.speeds == [1.0, 0.25]


def test_refinement_runs_every_execution_after_the_first_slowly():
    world = SpeedRecordingWorld()
    skill = one_demonstration_skill()
    session = TeachingSession(skill, unc_max=UNC_MAX, world=world, slow_speed=0.5)

    class Corrector:
        def correct(self, context, executed):
            return None if len(world.speeds) >= 3 else executed

    refine(session, Corrector(), FAR)
    assert world.speeds == [0.5, 0.5, 0.5]
