"""docs/robots.md runs as written: the session's shell steps (all but the `ros2` lines, which need
a robot) on bags this test records, and the example adapter driving the simulated iiwa."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from robot_bags import ARM_JOINTS, recording, write_rosbag2

from teachable import Skill
from teachable.robot_io import DurationModel
from teachable.store import SkillStore
from teachable.teaching import TeachingSession
from teachable.teaching.gate import Gate

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "robots.md"


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", GUIDE.read_text(), flags=re.S)


def without_ros(block: str) -> str:
    """The block's commands but those starting with ``ros2`` (continuation lines joined)."""
    commands = block.replace("\\\n", " ").splitlines()
    return "\n".join(line for line in commands if not line.lstrip().startswith("ros2 "))


@pytest.mark.slow
def test_the_session_steps_run_verbatim(tmp_path):
    for index, name in enumerate(["demo_01", "demo_02", "demo_03", "request_01"]):
        write_rosbag2(tmp_path / name, [recording(index, 90 + 15 * index)],
                      storage="sqlite3" if index % 2 else "mcap")
    steps = [block for block in blocks("bash") if "pip install" not in block
             and "--store S " not in block]
    assert len(steps) == 6
    script = "set -euo pipefail\n" + "\n".join(without_ros(step) for step in steps)
    environment = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=environment,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "demonstrate with the object at (" in done.stdout
    x, y, unc = (float(v) for v in (tmp_path / "next_request.txt").read_text().split())
    with SkillStore.open(tmp_path / "reach.db") as store:
        contexts = [item.context.tolist() for item in store.items()]
        skill = store.skill
    assert contexts == [[0.40, 0.10], [0.55, -0.05], [0.45, 0.20], [x, y]]
    assert unc > 0
    goal = yaml.safe_load((tmp_path / "goal.yaml").read_text())["trajectory"]
    assert goal["joint_names"] == list(ARM_JOINTS)
    np.testing.assert_array_equal(goal["points"][0]["positions"], np.zeros(7))
    np.testing.assert_array_equal(goal["points"][-1]["positions"],
                                  skill.predict([0.50, 0.05]).mean[-1])
    with (tmp_path / "plan.mcap").open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        ((_, channel, _, message),) = list(reader.iter_decoded_messages())
    assert channel.topic == "/joint_trajectory"
    assert list(message.joint_names) == list(ARM_JOINTS)
    assert len(message.points) == len(goal["points"])


def test_the_example_adapter_runs_the_simulated_arm(tmp_path):
    (code,) = blocks("python")
    namespace: dict = {}
    exec(compile(code, str(GUIDE), "exec"), namespace)
    goals = np.array([[0.3, -0.2, 0.1, -0.5, 0.2, 0.4, -0.1], [0.5, 0.1, -0.2, -0.7, 0.1, 0.3,
                                                                0.2],
                      [0.1, -0.4, 0.3, -0.3, 0.4, 0.6, 0.0]])
    paths = [write_rosbag2(tmp_path / f"d{i}", [recording(i, 80, goal)])
             for i, goal in enumerate(goals)]
    teacher = namespace["BagTeacher"](lambda context: paths[int(context[0])], ARM_JOINTS)
    skill = Skill(n_basis=8, n_steps=60)
    session = TeachingSession(skill, unc_max=1.0)
    for i in range(3):
        session.demonstrate([float(i)], teacher.demonstrate(np.array([float(i)])))
    # the bags' own stamps came with the items: the session teaches the duration
    stamps = [recording(i, 80, goal).stamps for i, goal in enumerate(goals)]
    for item, ns in zip(session.items, stamps, strict=True):
        np.testing.assert_allclose(item.times - item.times[0], (ns - ns[0]) * 1e-9, atol=1e-9)
    spans = [(ns[-1] - ns[0]) * 1e-9 for ns in stamps]
    learned = DurationModel.from_session(session).predict([1.0]).seconds
    assert min(spans) <= learned <= max(spans)
    world, arm = namespace["simulated_iiwa"](duration=1.0)
    try:
        home = np.array(arm.home_joints)
        unc = skill.predict([1.0]).uncertainty
        for unc_max, speed in ((2 * unc, 1.0), (unc / 2, 0.25)):
            gated = Gate(unc_max).execute_prediction(skill, world, [1.0])
            timed = gated.execution.info["timed"]
            assert gated.execution.speed == speed
            assert timed.path_duration >= 1.0 / speed
            np.testing.assert_array_equal(timed.positions[0], home)
            np.testing.assert_array_equal(timed.positions[-1], skill.predict([1.0]).mean[-1])
            measured = gated.execution.trajectory
            assert measured.shape == timed.positions.shape
            # The arm followed what it was sent (position control, with physics).
            assert np.abs(measured[-1] - timed.positions[-1]).max() < 0.05
            assert arm.log[-1]["joint_limit_violations"] == 0
            # The simulation ran the points at their own times: one period each.
            simulated = arm.last_execution.info
            assert simulated["substeps"] == 2
            assert simulated["duration"] == pytest.approx(timed.duration + 2 * arm.time_step)
    finally:
        arm.close()
