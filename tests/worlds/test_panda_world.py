"""The Panda pick-and-place world against PyBullet's physics: an aligned grasp lifts and places
the box, a misaligned one or a wrong release fails, the teacher's demonstrations vary like a
person's and keep the gripper a step, bad inputs are refused with a clear error, and the gate
drives the world."""

import numpy as np
import pytest

pytest.importorskip("pybullet")

from teachable.skill import Skill  # noqa: E402
from teachable.teaching import Teacher, World  # noqa: E402
from teachable.teaching.gate import Gate  # noqa: E402
from teachable.teaching.workspace import OutsideWorkspaceError  # noqa: E402
from teachable.worlds import PandaTeacher, PandaWorld  # noqa: E402
from teachable.worlds.panda import (  # noqa: E402
    MAX_OPENING,
    box_orientation_error,
    down_quaternion,
    grasp_index,
    quaternion_yaw,
    wrap_quarter,
)

POSE = np.array([0.52, 0.05, 0.3])


@pytest.fixture(scope="module")
def world():
    with PandaWorld() as w:
        yield w


@pytest.fixture
def teacher(world):
    return PandaTeacher(world, random_state=0)


def _turned_grasp(teacher, pose, turn):
    """The teacher's ideal path with its hand turned by ``turn`` (rad) from the start to the
    lift (the place unchanged)."""
    from teachable.worlds._panda_teacher import _hold_weight, _turned

    path = teacher.ideal_path(pose)
    weight = _hold_weight(len(path), grasp_index(path))
    out = path.copy()
    out[:, 3:7] = _turned(path[:, 3:7], turn * weight)
    return out


def test_the_ideal_grasp_lifts_the_box_and_places_it_on_the_target(world, teacher):
    world.place_object(POSE)
    info = world.execute(teacher.ideal_path(POSE)).info
    assert info["lifted"] and info["placed"] and info["success"]
    assert info["max_lift"] > 0.1                       # carried 10 cm up, in the fingers
    assert info["place_error"] < 0.02 and info["place_angle_error_deg"] < 10
    assert info["released"] and info["resting"] and not info["robot_table_contact"]
    final = info["final_box_pose"]
    assert np.hypot(*(final[:2] - world.scene.place[:2])) == pytest.approx(info["place_error"])


def test_a_grasp_turned_from_the_box_fails(world, teacher):
    world.place_object(POSE)
    info = world.execute(_turned_grasp(teacher, POSE, np.radians(20))).info
    # friction holds the box turned in the hand: it is lifted and put down turned
    assert info["lifted"] and not info["placed"] and not info["success"]
    assert info["place_angle_error_deg"] > 15
    world.place_object(POSE)
    info = world.execute(_turned_grasp(teacher, POSE, np.pi / 4)).info
    # the diagonal (8.5 cm) does not fit the open hand (8 cm): the fingers land on its edges
    # and the box, if it comes up at all, comes up tilted
    assert not info["placed"] and not info["success"]
    assert info["place_angle_error_deg"] > 30


def test_the_box_symmetry_a_grasp_turned_90_degrees_still_succeeds(world, teacher):
    world.place_object(POSE)
    info = world.execute(_turned_grasp(teacher, POSE, np.pi / 2)).info
    assert info["lifted"] and info["success"]


def test_a_release_5_cm_off_the_target_is_lifted_but_not_placed(world, teacher):
    path = teacher.ideal_path(POSE)
    release = grasp_index(path) + int(0.3 * len(path))   # from the carry on
    path[release:, 1] += 0.05
    world.place_object(POSE)
    info = world.execute(path).info
    assert info["lifted"] and not info["placed"] and not info["success"]
    assert info["place_error"] > 0.03


def test_the_teacher_aligns_with_the_box_varies_and_keeps_the_gripper_a_step(world, teacher):
    demonstrations = [teacher.record_demonstration(POSE) for _ in range(3)]
    assert all(d.info["success"] for d in demonstrations)
    lengths = {len(d.trajectory) for d in demonstrations}
    assert len(lengths) > 1                                  # a person records as long as it takes
    yaws = []
    for d in demonstrations:
        path = d.trajectory
        assert path.shape[1] == 8
        np.testing.assert_allclose(np.linalg.norm(path[:, 3:7], axis=1), 1.0, atol=1e-9)
        assert set(np.unique(path[:, 7])) == {0.0, MAX_OPENING}   # commands, not a ramp
        assert np.count_nonzero(np.diff(path[:, 7])) == 2          # close once, open once
        k = grasp_index(path)
        yaws.append(float(wrap_quarter(quaternion_yaw(path[k, 3:7]) - POSE[2])))
    assert max(abs(y) for y in yaws) < np.radians(8)           # aligned with the box
    intended = [teacher.intended_demonstration(POSE) for _ in range(8)]
    turned = [wrap_quarter(quaternion_yaw(p[grasp_index(p), 3:7]) - POSE[2]) for p in intended]
    assert 0.5 < np.degrees(np.std(turned)) < 5                # as a person aligns it (2°)
    closes = [grasp_index(p) / len(p) for p in intended]
    assert 0.005 < np.std(closes) < 0.05                       # and times it


def test_the_grasp_yaw_and_the_place_error_follow_the_box_symmetry():
    assert wrap_quarter(np.radians(60)) == pytest.approx(np.radians(-30))
    assert wrap_quarter(np.radians(30)) == pytest.approx(np.radians(30))
    assert quaternion_yaw(down_quaternion(0.4)) == pytest.approx(0.4)
    from scipy.spatial.transform import Rotation

    def upright(yaw):
        q = Rotation.from_euler("z", yaw).as_quat()
        return np.concatenate([q[3:], q[:3]])

    assert box_orientation_error(upright(np.pi / 2 + 0.01), 0.0) == pytest.approx(0.01)
    assert box_orientation_error(upright(np.pi / 4), 0.0) == pytest.approx(np.pi / 4)


def test_the_correction_turns_a_misaligned_grasp_back(world, teacher):
    world.place_object(POSE)
    executed = world.execute(_turned_grasp(teacher, POSE, np.radians(15))).trajectory
    assert not teacher.accepts(POSE, executed)
    corrected = teacher.correct(POSE, executed)
    k = grasp_index(corrected)
    error = wrap_quarter(quaternion_yaw(corrected[k, 3:7]) - POSE[2])
    assert abs(error) < np.radians(6)
    assert world.last_execution.info["success"]


def test_bad_inputs_are_refused_with_a_clear_error(world, teacher):
    for bad, match in (([0.5, 0.0], r"context"), ([0.5, np.nan, 0.0], r"context"),
                       ([2.0, 0.0, 0.0], r"inside")):
        with pytest.raises(ValueError, match=match):
            world.place_object(bad)
    world.place_object(POSE)
    path = teacher.ideal_path(POSE, 40)
    n_log = len(world.log)
    nan = path.copy()
    nan[5, 0] = np.nan
    long = path.copy()
    long[:, 3:7] *= 1.5
    for bad, match in ((path[:, :7], r"shape \(n_samples >= 2, 8\)"), (nan, "finite"),
                       (long, "unit quaternions"), ("path", "shape")):
        with pytest.raises(ValueError, match=match):
            world.execute(bad)
    for speed in (0.0, 2.0):
        with pytest.raises(ValueError, match="speed"):
            world.execute(path, speed=speed)
    with PandaWorld() as fresh, pytest.raises(ValueError, match="place_object"):
        fresh.execute(path)
    with pytest.raises(RuntimeError, match="PandaWorld was closed"):
        fresh.place_object(POSE)
    assert len(world.log) == n_log                             # nothing was executed


def test_the_gate_drives_the_world_and_keeps_paths_above_the_table(world, teacher):
    assert isinstance(world, World) and isinstance(teacher, Teacher)
    skill = Skill(n_basis=12, n_steps=60, space="pose+gripper")
    for pose in world.scene.random_poses(3, 1):
        skill.add_demonstration(pose, teacher.demonstrate(pose))
    world.place_object(POSE)
    gated = Gate(unc_max=1e-12).execute_prediction(skill, world, POSE)
    assert not gated.certain and gated.execution.speed == 0.25     # uncertain: slowly
    assert gated.execution.trajectory.shape == (60, 8)
    n_log = len(world.log)
    below = skill.predict(POSE).mean.copy()
    below[:, 2] -= 0.2                                          # through the table top
    with pytest.raises(OutsideWorkspaceError):
        Gate(unc_max=1.0).check_inside(below, "the path", world)
    assert len(world.log) == n_log
