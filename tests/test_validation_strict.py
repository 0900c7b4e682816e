"""Strict types at the entry points (issue 12, items 7 and 8): where real numbers are expected,
strings, booleans, complex numbers and None are refused with a message that says what came,
instead of being converted (``float("1e-4")``) or losing a part (an imaginary one)."""

import numpy as np
import pytest
from conftest import smooth_trajectory

from teachable import Skill
from teachable.store import SkillStore


@pytest.mark.parametrize("name", ["noise", "promp_noise", "ridge"])
@pytest.mark.parametrize("value, message", [
    ("1e-4", r"got str '1e-4'"),
    (True, r"got bool True"),
    (1e-4 + 0j, r"got complex"),
    (None, r"got None"),
    (np.array([1e-4]), r"got float64 array of shape \(1,\)"),
])
def test_settings_must_be_real_numbers(name, value, message):
    with pytest.raises(ValueError, match=rf"Expected {name} to be a real number, {message}"):
        Skill(**{name: value})


def test_a_zero_dimensional_array_is_a_number():
    assert Skill(noise=np.array(1e-3)).noise == 1e-3
    assert Skill(noise=np.float32(0.5)).noise == 0.5


@pytest.mark.parametrize("context, trajectory, message", [
    (None, np.ones((10, 2)), r"Expected context to be an array of numbers, got None"),
    ([0.5, 0.5], None, r"Expected trajectory to be an array of numbers, got None"),
    ([0.5, 0.5], np.ones((10, 2)) + 1j,
     r"trajectory .*got complex128 array of shape \(10, 2\) \(complex numbers are refused\)"),
    ([0.5 + 0j, 0.5], np.ones((10, 2)), r"context .*complex numbers are refused"),
    ([True, False], np.ones((10, 2)), r"context .*booleans are refused"),
    (["0.5", "0.5"], np.ones((10, 2)), r"context .*strings are refused"),
    ([0.5, 0.5], [[0.0, 1.0], [2.0]], r"trajectory to be an array of numbers, got a ragged"),
    ([0.5, None], np.ones((10, 2)), r"context to be an array of numbers, got list \[0.5, None\]"),
])
def test_arrays_must_hold_real_numbers_and_nothing_is_added(context, trajectory, message):
    skill = Skill()
    skill.add_demonstration([0.0, 0.0], np.ones((10, 2)))
    with pytest.raises(ValueError, match=message):
        skill.add_demonstration(context, trajectory)
    assert len(skill) == 1


def test_integer_and_object_arrays_of_numbers_are_accepted():
    skill = Skill()
    skill.add_demonstration(np.array([1, 2]), np.arange(20).reshape(10, 2))
    skill.add_demonstration(np.array([0.5, 2], dtype=object), np.ones((10, 2)))
    assert len(skill) == 2


def test_the_store_refuses_complex_trajectories(tmp_path):
    with SkillStore.create(tmp_path / "s.db", Skill()) as store:
        with pytest.raises(ValueError, match="complex numbers are refused"):
            store.record_demonstration([0.0, 0.0], smooth_trajectory([0.0, 1.0], 20) * (1 + 1j))
        with pytest.raises(ValueError, match="got None"):
            store.add_goals(None)
        assert len(store.history()) == 0
