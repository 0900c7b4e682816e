import pytest


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """``teachable reproduce --quick`` once for the whole suite (every experiment, the arm's
    included: ``teachable[sim]`` is a dependency of the reproduction): the output folder. Tests
    that check one experiment's quick outputs read them from here
    (:func:`helpers.quick_result`) instead of running it again."""
    import pybullet  # noqa: F401  (fail, not skip, without teachable[sim])

    from teachable.cli import main

    out = tmp_path_factory.mktemp("quick-reproduction")
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out
