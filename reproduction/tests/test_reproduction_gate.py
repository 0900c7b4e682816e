"""The safety gate by construction, in the reproduction: no experiment sends anything to
``World.execute`` itself (predictions go through :mod:`teachable.teaching.safety`), except the
named places where a simulated teacher moves the arm along its *own* path (the noise-free
reference, the average of its own demonstrations that the arm's floor is measured on), which is
not a prediction; and no experiment orders anything against ``unc_max`` itself (it asks the
gate). The walks over the source (ast) are the library's own checks,
tests/teaching/test_gate_is_the_only_road.py, read from the clone."""

import importlib.util
from pathlib import Path

import teachable_reproduction

PACKAGE = Path(teachable_reproduction.__file__).parent
LIBRARY_CHECK = (Path(__file__).resolve().parents[2] / "tests" / "teaching"
                 / "test_gate_is_the_only_road.py")
#: (module, function qualname): teachers moving the arm along their own paths.
TEACHERS_OWN_PATHS = {
    ("teachable_reproduction.arm_joint_space", "_ideal_teacher_runs"),
    ("teachable_reproduction.arm", "judge_averaged_teacher"),
}


def library_check():
    """The library's check module (its walks ``execute_calls`` and ``unc_max_comparisons``)."""
    spec = importlib.util.spec_from_file_location("library_gate_check", LIBRARY_CHECK)
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    return check


def sources():
    """(module name, source) of every module of the reproduction."""
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ("teachable_reproduction",) + path.relative_to(PACKAGE).with_suffix("").parts
        yield ".".join(p for p in parts if p != "__init__"), path.read_text()


def test_no_experiment_calls_world_execute_but_the_teachers_own_paths():
    check = library_check()
    calls = []
    for module, source in sources():
        calls += check.execute_calls(source, module)
    outside = [f"{m}:{line} in {q}" for m, q, line in calls if (m, q) not in TEACHERS_OWN_PATHS]
    assert not outside, ("World.execute called outside the safety gate (route it through "
                         "TeachingSession.execute / teaching.safety): " + "; ".join(outside))
    # every named teacher's path is really there, so the list cannot go stale unnoticed
    assert {(m, q) for m, q, _ in calls} == TEACHERS_OWN_PATHS


def test_no_experiment_compares_against_unc_max():
    check = library_check()
    found = []
    for module, source in sources():
        found += check.unc_max_comparisons(source, module)
    assert not found, ("a comparison against unc_max in the reproduction (ask the gate: "
                       "Gate.judge / Gate.certain): " + "; ".join(f"{m}:{n}" for m, n in found))
