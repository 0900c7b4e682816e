import numpy as np
import pytest

from teachable import HyperparameterBoundWarning, Skill
from teachable.worlds import DrawingTeacher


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


def assert_replays_as_written(store, expected) -> None:
    """An older store's skill, replayed, predicts what the teachable that wrote it predicted
    (``expected``: its contexts, means, variances and goals), to round-off: the expected file
    came from another build of numpy/scipy (bitwise equality held on that one, not across
    builds)."""
    for context, mean, variance in zip(expected["contexts"], expected["means"],
                                       expected["variances"], strict=True):
        prediction = store.skill.predict(context)
        np.testing.assert_allclose(prediction.mean, mean, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(prediction.variance, variance, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal([g.context for g in store.goals()], expected["goals"])


def unrelated_drawings(seed: int = 0):
    """Twelve (context, drawing) pairs whose drawings' goals have nothing to do with their
    contexts."""
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(random_state=seed)
    return [(c, teacher.demonstrate(rng.uniform(2, 8, 2))) for c in rng.uniform(2, 8, (12, 2))]


def collapsed_skill(seed: int = 0) -> Skill:
    """A skill fitted to :func:`unrelated_drawings`: the fit's amplitude runs to its lower
    bound and the band shrinks to the same small value everywhere."""
    skill = Skill(n_basis=5, n_steps=50, normalize=True)
    for c, drawing in unrelated_drawings(seed):
        skill.add_demonstration(c, drawing)
    with pytest.warns(HyperparameterBoundWarning, match="k1__constant_value"):
        skill.fit_hyperparameters()
    return skill
