"""The safety gate by construction, in the reproduction: no experiment sends anything to
``World.execute`` itself (predictions go through :mod:`teachable.teaching.safety`), except the
named places where a simulated teacher moves the arm along its *own* path (the noise-free
reference, the average of its own demonstrations that the arm's floor is measured on), which is
not a prediction. The walk over the source (ast) is the library's own check,
tests/test_gate_is_the_only_road.py, read from the clone."""

import importlib.util
from pathlib import Path

import teachable_reproduction

PACKAGE = Path(teachable_reproduction.__file__).parent
LIBRARY_CHECK = Path(__file__).resolve().parents[2] / "tests" / "test_gate_is_the_only_road.py"
#: (module, function qualname): teachers moving the arm along their own paths.
TEACHERS_OWN_PATHS = {
    ("teachable_reproduction.arm_joint_space", "_ideal_teacher_runs"),
    ("teachable_reproduction.arm", "judge_averaged_teacher"),
}


def execute_calls(source: str, module: str) -> list[tuple[str, str, int]]:
    """The library check's walk: every ``.execute(`` call that is not SQL."""
    spec = importlib.util.spec_from_file_location("library_gate_check", LIBRARY_CHECK)
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    return check.execute_calls(source, module)


def test_no_experiment_calls_world_execute_but_the_teachers_own_paths():
    calls = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ("teachable_reproduction",) + path.relative_to(PACKAGE).with_suffix("").parts
        calls += execute_calls(path.read_text(), ".".join(p for p in parts if p != "__init__"))
    outside = [f"{m}:{line} in {q}" for m, q, line in calls if (m, q) not in TEACHERS_OWN_PATHS]
    assert not outside, ("World.execute called outside the safety gate (route it through "
                         "TeachingSession.execute / teaching.safety): " + "; ".join(outside))
    # every named teacher's path is really there, so the list cannot go stale unnoticed
    assert {(m, q) for m, q, _ in calls} == TEACHERS_OWN_PATHS
