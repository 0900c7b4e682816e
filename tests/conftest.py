import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def smooth_trajectory(context, n_samples=60, n_dims=None):
    """A smooth, bowed path from the origin to `context` (nonlinear in the context)."""
    context = np.atleast_1d(np.asarray(context, dtype=float))
    n_dims = n_dims or max(len(context), 2)
    s = np.linspace(0.0, 1.0, n_samples)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    goal = np.resize(context, n_dims)
    bow = 0.3 * np.sin(np.pi * s)[:, None] * np.cos(np.arange(n_dims) + goal.sum())[None, :]
    return shape[:, None] * goal[None, :] + bow


def stop_process(process, timeout: float = 10) -> None:
    """Stop a ``teachable serve`` subprocess: SIGTERM, then SIGKILL after ``timeout`` s."""
    import subprocess

    process.terminate()
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """``teachable reproduce --quick`` once for the whole suite (every experiment, the arm's
    included: ``teachable[sim]`` is part of the test install): the output folder. Tests that
    check one experiment's quick outputs read them from here (:func:`quick_result`) instead of
    running it again."""
    import pybullet  # noqa: F401  (fail, not skip, without teachable[sim])

    from teachable.cli import main

    out = tmp_path_factory.mktemp("quick-reproduction")
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out


def quick_result(out, name: str) -> dict:
    """One experiment of :func:`quick_reproduction` as written: its folder, ``summary.json`` and
    ``report.md``."""
    import json

    folder = out / name
    return {"folder": folder, "summary": json.loads((folder / "summary.json").read_text()),
            "report": (folder / "report.md").read_text()}
