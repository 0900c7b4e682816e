import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachable.gp.solver import IncrementalCholesky, NotPositiveDefiniteError


def random_spd_points(rng, n):
    X = rng.uniform(-2, 2, size=(n, 2))
    K = np.exp(-0.5 * np.sum((X[:, None] - X[None]) ** 2, axis=-1)) + 1e-3 * np.eye(n)
    return K


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), ops=st.lists(st.sampled_from(["append", "remove", "insert"]),
                                                  min_size=1, max_size=25))
def test_any_edit_sequence_equals_direct_cholesky(seed, ops):
    rng = np.random.default_rng(seed)
    pool = random_spd_points(rng, 40)   # the "universe" of points, a valid SPD matrix
    active: list[int] = []
    free = list(range(40))
    solver = IncrementalCholesky(capacity=2)
    for op in ops:
        if op == "append" or not active:
            j = free.pop()
            solver.append(pool[active, j], pool[j, j])
            active.append(j)
        elif op == "remove":
            i = int(rng.integers(len(active)))
            solver.remove(i)
            free.append(active.pop(i))
        else:
            i = int(rng.integers(len(active) + 1))
            j = free.pop()
            order = active[:i] + [j] + active[i:]
            solver.insert(i, pool[order, j])
            active = order
        A = pool[np.ix_(active, active)]
        if active:
            # round-off of rank-one updates grows slowly with the number of edits: 1e-10 is
            # generous for 25 edits of a matrix whose condition number is ~1e3
            np.testing.assert_allclose(solver.factor, np.linalg.cholesky(A), atol=1e-10)


def test_duplicate_without_noise_raises_and_leaves_factor_unchanged():
    solver = IncrementalCholesky()
    solver.append(np.zeros(0), 1.0)
    before = solver.factor.copy()
    with pytest.raises(NotPositiveDefiniteError, match="increase `noise`"):
        solver.append(np.array([1.0]), 1.0)
    np.testing.assert_array_equal(solver.factor, before)
    with pytest.raises(NotPositiveDefiniteError):
        solver.insert(0, np.array([1.0, 1.0]))
    np.testing.assert_array_equal(solver.factor, before)


def test_solve_and_log_determinant(rng):
    A = random_spd_points(rng, 8)
    solver = IncrementalCholesky()
    solver.reset(A)
    b = rng.normal(size=(8, 3))
    np.testing.assert_allclose(solver.solve(b), np.linalg.solve(A, b), rtol=1e-9)
    assert np.isclose(solver.log_determinant(), np.linalg.slogdet(A)[1])
