"""Timed trajectories out: the learned duration, the gate's speed, the limits at every sample
(derivatives recomputed from the positions), and the ROS 2 files read back by the independent
mcap + mcap-ros2-support reader."""

import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from robot_bags import ARM_JOINTS, recording, write_rosbag2

from teachable.cli import main
from teachable.robot_io.duration import DurationModel
from teachable.robot_io.plan import SLOW_SPEED, plan_execution
from teachable.robot_io.timing import Limits, _path_spline, spline_peaks, time_parameterize
from teachable.store import SkillStore
from teachable.teaching.gate import Gate

JOINTS = ",".join(ARM_JOINTS)
GOALS = np.array([[0.3, -0.2, 0.1, -0.5, 0.2, 0.4, -0.1], [0.5, 0.1, -0.2, -0.7, 0.1, 0.3, 0.2],
                  [0.1, -0.4, 0.3, -0.3, 0.4, 0.6, 0.0], [0.4, 0.0, 0.0, -0.6, 0.3, 0.2, 0.1],
                  [0.2, -0.1, 0.2, -0.4, 0.0, 0.5, -0.2]])


def check_within(trajectory, limits, period, tolerance=1e-9):
    """Every finite difference of the positions within the limits (velocity, acceleration,
    jerk), and the reported velocities and accelerations consistent with them."""
    q = trajectory.positions
    np.testing.assert_allclose(np.diff(trajectory.times), period, rtol=0, atol=1e-12)
    velocity = np.diff(q, axis=0) / period
    acceleration = np.diff(q, 2, axis=0) / period**2
    jerk = np.diff(q, 3, axis=0) / period**3
    assert np.all(np.abs(velocity) <= limits.velocity * (1 + tolerance))
    assert np.all(np.abs(acceleration) <= limits.acceleration * (1 + tolerance))
    if limits.jerk is not None:
        assert np.all(np.abs(jerk) <= limits.jerk * (1 + tolerance))
    # What the points report is what the positions do (central differences, O(period^2)).
    central = (q[2:] - q[:-2]) / (2 * period)
    np.testing.assert_allclose(trajectory.velocities[1:-1], central,
                               atol=2 * limits.acceleration.max() * period)
    assert np.all(trajectory.velocities[[0, -1]] == 0)
    if limits.jerk is not None:             # without a jerk limit, acceleration may jump
        assert np.all(trajectory.accelerations[[0, -1]] == 0)


@pytest.mark.parametrize("seed", range(4))
def test_time_parameterize_within_limits_from_the_current_state(seed):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, 100)[:, None]
    path = (rng.normal(size=7) * (10 * s**3 - 15 * s**4 + 6 * s**5)
            + 0.2 * rng.normal(size=7) * np.sin(3 * np.pi * s) + rng.normal(size=7))
    limits = Limits.of(7, rng.uniform(0.5, 2, 7), rng.uniform(1, 5, 7),
                       None if seed == 3 else rng.uniform(5, 40, 7))
    current = path[0] + (0 if seed == 0 else rng.normal(scale=0.3, size=7))
    timed = time_parameterize(path, 0.5, limits, current=current, period=0.004)
    check_within(timed, limits, 0.004)
    np.testing.assert_array_equal(timed.positions[0], current)
    np.testing.assert_array_equal(timed.positions[-1], path[-1])
    assert timed.path_duration == timed.fastest_path_duration > 0.5   # the limits decide
    # Loose limits: the wanted duration itself.
    loose = Limits.of(7, 1e3, 1e4, 1e6)
    slow = time_parameterize(path, 6.0, loose, current=current, period=0.01)
    assert slow.path_duration == 6.0 and slow.fastest_path_duration < 6.0
    check_within(slow, loose, 0.01)
    # The path's own samples are passed through on its time grid.
    on_path = np.round((slow.approach_duration + s[:, 0] * 6.0) / 0.01)
    exact = np.isclose(on_path * 0.01, slow.approach_duration + s[:, 0] * 6.0, atol=1e-12)
    np.testing.assert_allclose(slow.positions[on_path.astype(int)[exact]], path[exact],
                               atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), n_dims=st.integers(1, 7), n_steps=st.integers(4, 120),
       jerk=st.booleans(), period=st.sampled_from([0.01, 0.05]))
def test_any_path_within_any_limits(seed, n_dims, n_steps, jerk, period):
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(scale=rng.uniform(0.01, 1), size=(n_steps, n_dims)), axis=0)
    limits = Limits.of(n_dims, rng.uniform(0.1, 3, n_dims), rng.uniform(0.2, 10, n_dims),
                       rng.uniform(1, 100, n_dims) if jerk else None)
    current = path[0] + rng.normal(scale=0.5, size=n_dims) * rng.integers(0, 2)
    timed = time_parameterize(path, rng.uniform(0.1, 2), limits, current=current,
                              period=period)
    check_within(timed, limits, period, tolerance=1e-6)
    assert timed.path_duration >= timed.fastest_path_duration
    np.testing.assert_array_equal(timed.positions[0], current)
    np.testing.assert_array_equal(timed.positions[-1], path[-1])


def test_the_spline_peaks_are_exact():
    rng = np.random.default_rng(7)
    path = np.cumsum(rng.normal(size=(30, 3)), axis=0)
    spline = _path_spline(path)
    grid = np.linspace(0, 1, 400_001)
    dense = np.array([np.abs(spline(grid, order)).max(axis=0) for order in (1, 2, 3)])
    peaks = spline_peaks(spline)
    assert np.all(peaks >= dense * (1 - 1e-12))
    np.testing.assert_allclose(peaks, dense, rtol=1e-4)     # the grid misses the knots


def test_bad_limits_and_states_are_refused():
    path = np.linspace(0, 1, 20)[:, None] * np.ones(2)
    with pytest.raises(ValueError, match="max velocity as one positive number or 2"):
        Limits.of(2, [1, 2, 3], 1)
    with pytest.raises(ValueError, match="max acceleration"):
        Limits.of(2, 1, -1)
    with pytest.raises(ValueError, match="current state as 2 finite positions"):
        time_parameterize(path, 1.0, Limits.of(2, 1, 1), current=[0, np.nan])


@pytest.fixture(scope="module")
def arm_store(tmp_path_factory):
    """A store of five timed 7-joint reaches (ROS 2 bags), durations 0.8 .. 1.6 s."""
    folder = tmp_path_factory.mktemp("arm")
    paths = [write_rosbag2(folder / f"reach{i}", [recording(i, 80 + 20 * i, goal)])
             for i, goal in enumerate(GOALS)]
    store = folder / "arm.db"
    assert main(["import", *map(str, paths), "--store", str(store), "--topic",
                 "/joint_states", "--joints", JOINTS, "--context", "end", "--model", "thesis",
                 "--no-fit", "--length-scale", "0.5"]) == 0
    return store


@pytest.mark.slow
def test_the_learned_duration_follows_the_demonstrations(arm_store):
    with SkillStore.open(arm_store) as store:
        items = store.items()
    model = DurationModel.from_items(items)
    durations = np.array([item.times[-1] - item.times[0] for item in items])
    assert 0.7 < durations.min() and durations.max() < 1.8
    learned = np.array([model.predict(item.context).seconds for item in items])
    # Near each demonstration's own duration, and ordered like them.
    np.testing.assert_allclose(learned, durations, rtol=0.2)
    assert np.corrcoef(learned, durations)[0, 1] > 0.9
    far = model.predict(np.full(7, 5.0))
    near = model.predict(items[0].context)
    assert far.log_std > 2 * near.log_std          # it knows where it has seen durations
    assert DurationModel.from_items([]) is None


def test_the_gate_decides_the_speed_and_the_limits_the_floor(arm_store):
    with SkillStore.open(arm_store) as store:
        skill, items = store.skill, store.items()
    model = DurationModel.from_items(items)
    context = GOALS[2]
    unc = skill.predict(context).uncertainty
    loose = Limits.of(7, 50, 500, 5000)
    certain = plan_execution(skill, context, loose, unc_max=2 * unc, duration_model=model)
    learned = model.predict(context).seconds
    assert certain.certain and certain.speed == 1
    assert certain.trajectory.path_duration == learned
    assert certain.reason.startswith("certain: unc = ") and "full speed" in certain.reason
    uncertain = plan_execution(skill, context, loose, unc_max=unc / 2, duration_model=model)
    assert not uncertain.certain and uncertain.speed == SLOW_SPEED
    assert uncertain.trajectory.path_duration == pytest.approx(learned / SLOW_SPEED, rel=1e-12)
    assert "slowed to speed 0.25" in uncertain.reason and ">= unc_max" in uncertain.reason
    nothing = plan_execution(skill, context, loose, duration_model=model)
    assert not nothing.certain and "no unc_max was given" in nothing.reason
    tight = Limits.of(7, 0.2, 0.5, 2)
    limited = plan_execution(skill, context, tight, unc_max=2 * unc, duration_model=model)
    assert limited.certain and limited.trajectory.path_duration > learned
    assert "the limits allow no faster than" in limited.reason
    check_within(limited.trajectory, tight, 0.01)
    with pytest.raises(ValueError, match="time-stamped demonstrations.*--duration"):
        plan_execution(skill, context, loose)
    given = plan_execution(skill, context, loose, duration=3.0, unc_max=2 * unc)
    assert given.trajectory.path_duration == 3.0 and "the given duration" in given.reason


def test_the_slow_speed_is_the_gates():
    assert Gate(1.0).slow_speed == SLOW_SPEED


def _decoded(path):
    with path.open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        messages = list(reader.iter_decoded_messages())
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
    return messages, metadata


def test_export_ros2_bag_read_back_by_the_mcap_reader(arm_store, tmp_path, capsys):
    with SkillStore.open(arm_store) as store:
        skill = store.skill
        context = store.items()[1].context
    unc = skill.predict(context).uncertainty
    current = np.zeros(7)
    out = tmp_path / "plan.mcap"
    assert main(["export", "--store", str(arm_store), "--context", *map(str, context),
                 "--format", "ros2-bag", "--out", str(out), "--joint-names", JOINTS,
                 "--max-velocity", "1.0", "--max-acceleration", "2.0", "--max-jerk", "30",
                 "--current", ",".join(map(str, current)), "--unc-max", str(2 * unc)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out}: ") and "certain: unc = " in printed
    messages, metadata = _decoded(out)
    assert len(messages) == 1
    schema, channel, _, message = messages[0]
    assert (channel.topic, schema.name) == ("/joint_trajectory",
                                            "trajectory_msgs/msg/JointTrajectory")
    assert list(message.joint_names) == list(ARM_JOINTS)
    points = message.points
    positions = np.array([p.positions for p in points])
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in points])
    limits = Limits.of(7, 1.0, 2.0, 30)
    plan = plan_execution(skill, context, limits, unc_max=2 * unc,
                          duration_model=DurationModel.from_items(store_items(arm_store)),
                          current=current)
    np.testing.assert_array_equal(positions, plan.trajectory.positions)
    np.testing.assert_array_equal([p.velocities for p in points], plan.trajectory.velocities)
    np.testing.assert_array_equal([p.accelerations for p in points],
                                  plan.trajectory.accelerations)
    np.testing.assert_allclose(times, plan.trajectory.times, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(positions[0], current)
    np.testing.assert_array_equal(positions[-1], skill.predict(context).mean[-1])
    check_within(plan.trajectory, limits, 0.01)
    recorded = json.loads(yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])[
        "custom_data"]["teachable.plan"])
    assert recorded["certain"] is True and recorded["reason"] == plan.reason
    # A second export to the same file is refused; the file is kept.
    assert main(["export", "--store", str(arm_store), "--context", *map(str, context),
                 "--format", "ros2-bag", "--out", str(out), "--joint-names", JOINTS,
                 "--max-velocity", "1", "--max-acceleration", "2"]) == 1
    assert "exists" in capsys.readouterr().err
    assert len(_decoded(out)[0]) == 1


def store_items(path):
    with SkillStore.open(path) as store:
        return store.items()


GOAL_MSG = """trajectory_msgs/JointTrajectory trajectory
trajectory_msgs/MultiDOFJointTrajectory multi_dof_trajectory
control_msgs/JointTolerance[] path_tolerance
control_msgs/JointTolerance[] goal_tolerance
builtin_interfaces/Duration goal_time_tolerance
"""
TOLERANCE_MSG = """string name
float64 position
float64 velocity
float64 acceleration
"""


def _build(typestore, msgtype: str, values: dict):
    """A message of ``msgtype`` from YAML values, every field known to the type (an unknown or
    missing field raises); fields left out take their defaults, as ``ros2 action send_goal``
    does."""
    cls = typestore.types[msgtype]
    fields = typestore.fielddefs[msgtype][1]
    unknown = set(values) - {name for name, _ in fields}
    assert not unknown, unknown
    arguments = {}
    for name, (kind, detail) in fields:
        value = values.get(name)
        arguments[name] = _field(typestore, kind, detail, value)
    return cls(**arguments)


def _field(typestore, kind, detail, value):
    from rosbags.typesys.base import Nodetype

    if kind == Nodetype.BASE:
        defaults = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}
        return value if value is not None else defaults.get(detail[0], 0)
    if kind == Nodetype.NAME:
        return _build(typestore, detail, value or {})
    inner_kind, inner = detail[0]
    items = value or []
    if inner_kind == Nodetype.BASE and inner[0].startswith("float"):
        return np.array(items, dtype=float)
    if inner_kind == Nodetype.BASE:
        return list(items)
    return [_build(typestore, inner, item) for item in items]


@pytest.mark.slow
def test_export_ros2_goal_is_a_follow_joint_trajectory_goal(arm_store, tmp_path, capsys):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    context = store_items(arm_store)[3].context
    out = tmp_path / "goal.yaml"
    assert main(["export", "--store", str(arm_store), "--context", *map(str, context),
                 "--format", "ros2-goal", "--out", str(out), "--max-velocity", "1.5",
                 "--max-acceleration", "3"]) == 0
    assert "uncertain: no unc_max was given" in capsys.readouterr().out
    text = out.read_text()
    assert text.startswith("# control_msgs/action/FollowJointTrajectory goal")
    goal = yaml.safe_load(text)
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    types = get_types_from_msg(GOAL_MSG, "control_msgs/action/FollowJointTrajectory_Goal")
    types.update(get_types_from_msg(TOLERANCE_MSG, "control_msgs/msg/JointTolerance"))
    typestore.register(types)
    name = "control_msgs/action/FollowJointTrajectory_Goal"
    message = _build(typestore, name, goal)
    again = typestore.deserialize_cdr(typestore.serialize_cdr(message, name), name)
    points = again.trajectory.points
    assert list(again.trajectory.joint_names) == list(ARM_JOINTS)   # the store's names
    with SkillStore.open(arm_store) as store:
        plan = plan_execution(store.skill, context, Limits.of(7, 1.5, 3),
                              duration_model=DurationModel.from_items(store.items()))
    np.testing.assert_array_equal([p.positions for p in points], plan.trajectory.positions)
    np.testing.assert_array_equal([p.velocities for p in points], plan.trajectory.velocities)
    assert points[-1].time_from_start.sec + 1e-9 * points[-1].time_from_start.nanosec == (
        pytest.approx(plan.trajectory.duration, abs=1e-9))
    check_within(plan.trajectory, Limits.of(7, 1.5, 3), 0.01)
    assert plan.trajectory.path_duration == pytest.approx(
        plan.nominal_duration / SLOW_SPEED, rel=1e-12) or "limits allow" in plan.reason


def test_export_errors(arm_store, tmp_path, capsys):
    base = ["export", "--store", str(arm_store), "--context", *["0.1"] * 7]
    cases = [
        (["--format", "ros2-bag", "--out", str(tmp_path / "a.mcap")], "--max-velocity"),
        (["--format", "ros2-goal", "--out", str(tmp_path / "g.yaml"), "--max-velocity", "1",
          "--max-acceleration", "1", "--joint-names", "a,b"], "7 distinct joint names"),
        (["--format", "ros2-goal", "--out", str(tmp_path / "g.yaml"), "--max-velocity",
          "1,2", "--max-acceleration", "1"], "max velocity as one positive number or 7"),
        (["--format", "json", "--out", str(tmp_path / "p.csv")], "ending in .json"),
        (["--out", str(tmp_path / "p.csv"), "--max-velocity", "1"],
         "--max-velocity only with --format ros2-bag or ros2-goal"),
        (["--format", "ros2-bag", "--out", str(tmp_path / "c.mcap"), "--max-velocity", "1",
          "--max-acceleration", "1", "--current", "0,0"], "current state as 7"),
    ]
    for extra, message in cases:
        assert main(base + extra) == 1
        error = capsys.readouterr().err
        assert error.startswith("teachable export: error: ") and message in error, error
    assert not any(tmp_path.iterdir())


def test_a_cartesian_skill_exports_a_pose_stamped_sequence(tmp_path, capsys):
    paths = [write_rosbag2(tmp_path / f"pose{i}", [recording(i, 60 + 10 * i)])
             for i in range(3)]
    store = tmp_path / "pose.db"
    assert main(["import", *map(str, paths), "--store", str(store), "--topic", "/ee_pose",
                 "--context-topic", "/object_pose", "--model", "thesis", "--no-fit"]) == 0
    context = [0.51, -0.19, 0.03]
    out = tmp_path / "poses.mcap"
    assert main(["export", "--store", str(store), "--context", *map(str, context), "--format",
                 "ros2-bag", "--out", str(out), "--max-velocity", "0.25",
                 "--max-acceleration", "1", "--max-jerk", "10", "--frame-id", "table"]) == 0
    capsys.readouterr()
    messages, _ = _decoded(out)
    with SkillStore.open(store) as opened:
        plan = plan_execution(opened.skill, context, Limits.of(7, 0.25, 1, 10),
                              duration_model=DurationModel.from_items(opened.items()))
    assert len(messages) == plan.trajectory.times.size
    assert {(m[1].topic, m[0].name) for m in messages} == {
        ("/pose_trajectory", "geometry_msgs/msg/PoseStamped")}
    poses = [m[3].pose for m in messages]
    positions = np.array([[p.position.x, p.position.y, p.position.z] for p in poses])
    quaternions = np.array([[p.orientation.w, p.orientation.x, p.orientation.y,
                             p.orientation.z] for p in poses])
    np.testing.assert_array_equal(positions, plan.trajectory.positions[:, :3])
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-12)
    expected = plan.trajectory.positions[:, 3:]
    np.testing.assert_allclose(quaternions,
                               expected / np.linalg.norm(expected, axis=1, keepdims=True))
    stamps = np.array([m[3].header.stamp.sec * 10**9 + m[3].header.stamp.nanosec
                       for m in messages])
    np.testing.assert_allclose(np.diff(stamps), 1e7, atol=1)
    assert {m[3].header.frame_id for m in messages} == {"table"}
    check_within(plan.trajectory, Limits.of(7, 0.25, 1, 10), 0.01)
    assert main(["export", "--store", str(store), "--context", *map(str, context), "--format",
                 "ros2-goal", "--out", str(tmp_path / "g.yaml"), "--max-velocity", "1",
                 "--max-acceleration", "1"]) == 1
    assert "joint-space skill for --format ros2-goal" in capsys.readouterr().err
