"""The simulated KUKA arm (teachable.worlds.arm), with real PyBullet physics in DIRECT mode.
Skipped as a whole when the optional extra `sim` is not installed."""

import sys

import numpy as np
import pytest

pytest.importorskip("pybullet")

from sklearn.gaussian_process.kernels import RBF, ConstantKernel  # noqa: E402

from teachable import Skill  # noqa: E402
from teachable.teaching import TeachingSession, refine  # noqa: E402
from teachable.worlds.arm import (  # noqa: E402
    N_JOINTS,
    ArmScene,
    ArmWorld,
    KinestheticTeacher,
    import_pybullet,
)
from teachable.worlds.drawing import minimum_jerk  # noqa: E402


@pytest.fixture(scope="module")
def world():
    with ArmWorld(random_state=0) as w:
        yield w


def straight(world, goal, n=40):
    s = minimum_jerk(np.linspace(0, 1, n))[:, None]
    return world.home_position + s * (np.asarray(goal) - world.home_position)


# ------------------------------------------------------------------------------ optional extra
def test_missing_pybullet_names_the_extra(monkeypatch):
    for name in ("pybullet", "pybullet_data", "pybullet_utils", "pybullet_utils.bullet_client"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ImportError, match=r"pip install 'teachable\[sim\]'"):
        import_pybullet()
    with pytest.raises(ImportError, match=r"teachable\[sim\]"):
        ArmWorld()


def test_each_world_owns_a_direct_client_and_closes_it():
    p, _, _ = import_pybullet()
    with ArmWorld() as a, ArmWorld() as b:
        assert a.client._client != b.client._client
        assert a.client.getConnectionInfo()["connectionMethod"] == p.DIRECT
        client = a.client
    assert a.client is None
    with pytest.raises(p.error):
        client.getNumBodies()          # disconnected
    with pytest.raises(RuntimeError, match="closed"):
        a.execute(np.zeros((5, 3)))


# ------------------------------------------------------------------------------ IK execution
def test_ik_execution_reaches_a_reachable_target(world):
    goal = np.array([0.52, -0.08, 0.12])
    execution = world.execute(straight(world, goal))
    # FK of the measured joints after settling; 5 mm covers IK residual and controller error
    assert np.linalg.norm(execution.reached - goal) < 0.005
    final_joints = execution.info["joint_path"][-1]
    assert np.allclose(execution.reached, world.forward_kinematics(final_joints))
    assert execution.trajectory.shape == (40, 3)
    assert execution.info["tracking_error"] < 0.02
    assert not execution.info["collision"]
    assert execution.info["joint_limit_violations"] == 0


def test_execute_validates_and_never_writes_into_the_input(world):
    path = straight(world, [0.5, 0.0, 0.15], n=20)
    before = path.copy()
    execution = world.execute(path)
    assert np.array_equal(path, before)
    assert not execution.commanded.flags.writeable or execution.commanded is not path
    with pytest.raises(ValueError, match=r"Expected trajectory with shape \(n_steps, 3\)"):
        world.execute(np.zeros((10, 7)))
    with pytest.raises(ValueError, match=r"Expected speed in \(0, 1\]"):
        world.execute(path, speed=2.0)
    with pytest.raises(ValueError, match="space"):
        ArmWorld(space="polar")


def test_forward_and_inverse_kinematics_agree(world):
    path = straight(world, [0.6, -0.1, 0.1], n=12)
    joints = world.inverse_kinematics(path)
    assert joints.shape == (12, N_JOINTS)
    assert np.max(np.linalg.norm(world.forward_kinematics(joints) - path, axis=1)) < 0.003


def test_slow_execution_takes_longer_and_is_recorded(world):
    path = straight(world, [0.5, -0.1, 0.1])
    fast, slow = world.execute(path, speed=1.0), world.execute(path, speed=0.25)
    assert slow.info["duration"] == pytest.approx(4 * fast.info["duration"], rel=0.05)
    assert slow.speed == 0.25 and world.log[-1]["speed"] == 0.25
    assert slow.info["peak_joint_velocity"] < fast.info["peak_joint_velocity"]


# ------------------------------------------------------------------------------ safety checks
def test_a_path_through_the_pole_reports_contact_and_one_around_it_does_not(world):
    goal = world.scene.goal_contexts()[2]        # context 3, behind the pole
    through = world.execute(straight(world, goal))
    assert through.info["pole_contact"]
    assert through.info["pole_contact_steps"] > 0 and through.info["pole_links"]
    assert through.info["pole_min_distance"] <= 0.001
    teacher = KinestheticTeacher(world, imperfection=0.0)
    around = world.execute(teacher.ideal_path(goal))
    assert not around.info["pole_contact"]
    assert around.info["pole_min_distance"] > 0.01
    assert np.linalg.norm(around.reached - goal) < 0.005


def test_a_path_into_the_table_reports_table_contact(world):
    goal = np.array([0.55, -0.1, -0.05])          # 5 cm below the table top
    execution = world.execute(straight(world, goal))
    assert execution.info["table_contact"] and execution.info["collision"]
    assert execution.reached[2] > goal[2] + 0.05   # the table stopped the arm


def test_joint_limit_violations_are_counted_and_clipped():
    with ArmWorld(space="joint") as world:
        joints = np.repeat(world.home_joints[None], 10, axis=0)
        joints[5:, 0] = world.upper[0] + 0.3        # joint 1 commanded beyond its limit
        execution = world.execute(joints)
        assert execution.info["joint_limit_violations"] == 5
        assert execution.info["joint_limit_joints"] == [0]
        assert np.all(execution.info["joint_targets"][:, 0] <= world.upper[0])
        assert execution.info["joint_path"][-1, 0] <= world.upper[0] + 1e-3
        ok = world.execute(np.repeat(world.home_joints[None], 10, axis=0))
        assert ok.info["joint_limit_violations"] == 0
        assert ok.trajectory.shape == (10, N_JOINTS)


def test_deterministic_given_a_seed():
    runs = []
    for _ in range(2):
        with ArmWorld(observation_noise=0.001, random_state=7) as world:
            teacher = KinestheticTeacher(world, imperfection=0.02, random_state=3)
            demo = teacher.demonstrate(world.scene.goal_contexts()[0])
            runs.append((demo, world.last_execution.reached))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


# ------------------------------------------------------------------------------ the teacher
def test_teacher_demonstrations_reach_the_goal_avoid_the_pole_and_vary(world):
    teacher = KinestheticTeacher(world, imperfection=0.02, random_state=1)
    goals = world.scene.goal_contexts()
    first = teacher.record_demonstration(goals[2])
    second = teacher.record_demonstration(goals[2])
    for recording in (first, second):
        assert recording.info["source"] == "teacher"
        assert not recording.info["pole_contact"]
        assert np.linalg.norm(recording.reached - goals[2]) < 0.01
    # the direct path to context 3 crosses the pole's axis; the teacher's keeps the clearance
    assert np.min(world.scene.pole_distance(straight(world, goals[2]))) < 0.03
    assert np.min(world.scene.pole_distance(first.trajectory)) > teacher.clearance - 0.01
    a, b = first.trajectory, second.trajectory
    assert len(a) != len(b) or not np.allclose(a, b)
    common = min(len(a), len(b))
    assert np.max(np.abs(a[:common] - b[:common])) > 0.003        # human variability
    for goal in goals[[0, 1, 3, 4, 5]]:
        recording = teacher.record_demonstration(goal)
        assert not recording.info["collision"]
        assert np.linalg.norm(recording.reached - goal) < 0.01


def test_teacher_corrects_towards_its_path_and_accepts_its_own(world):
    teacher = KinestheticTeacher(world, imperfection=0.0)
    goal = world.scene.goal_contexts()[2]
    executed = world.execute(straight(world, goal)).trajectory
    assert teacher.judge(goal, executed)["touched"]
    corrected = teacher.correct(goal, executed)
    ideal = teacher.ideal_path(goal, len(corrected))

    def error(path):
        return np.sqrt(np.mean(np.sum((path - ideal) ** 2, axis=1)))

    assert error(corrected) < 0.6 * error(executed)
    own = world.execute(teacher.ideal_path(goal)).trajectory
    assert teacher.correct(goal, own) is None


def test_teacher_in_joint_space_records_joints(rng):
    with ArmWorld(space="joint") as world:
        teacher = KinestheticTeacher(world, imperfection=0.01, random_state=2)
        goal = world.scene.goal_contexts()[0]
        demo = teacher.demonstrate(goal)
        assert demo.shape[1] == N_JOINTS
        assert np.linalg.norm(world.forward_kinematics(demo[-1]) - goal) < 0.01


# ------------------------------------------------------------------------------ speed gate
def test_refinement_never_runs_an_uncertain_execution_at_full_speed():
    with ArmWorld(random_state=0) as world:
        teacher = KinestheticTeacher(world, imperfection=0.01, random_state=0)
        goals = world.scene.goal_contexts()
        skill = Skill(n_basis=20, n_steps=50, ridge=0.01,
                      kernel=ConstantKernel(0.01, "fixed") * RBF(0.15, "fixed"), noise=1e-5,
                      promp_noise=4e-4, prior_mean="mean")
        for goal in goals[3:]:
            skill.add_demonstration(goal, teacher.demonstrate(goal))
        session = TeachingSession(skill, unc_max=0.055, world=world, slow_speed=0.25)
        steps = refine(session, teacher, goals[0], max_refinements=3)
        assert steps[0].uncertainty >= 0.055          # three demos leave context 1 uncertain
        for step in steps:
            if step.uncertainty >= 0.055 or step.corrected:
                assert step.execution.speed < 1.0
                assert step.execution.info["duration"] > 2 * world.duration


# ------------------------------------------------------------------------------ pictures
def test_render_returns_an_rgb_image_of_the_scene(world):
    image = world.render(64, 48, paths=[(straight(world, [0.5, 0.0, 0.1], 10), (1, 0, 0, 1))])
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5                     # not a blank frame
    assert world.client.getNumBodies() == 1 + 1 + 2 + 1 + len(world.scene.goals)  # no leftovers


def test_scene_helpers():
    scene = ArmScene()
    grid = scene.grid(10)
    assert grid.shape == (100, 3) and np.allclose(grid[:, 2], scene.hover)
    assert scene.goal_contexts().shape == (6, 3)
    assert np.isinf(ArmScene(pole=None).pole_distance(grid)).all()
