"""Input validation shared by every public entry point.

Each ``check_*`` function returns a clean, C-contiguous float64 *copy* of its input, so that no
public function ever writes into (or keeps a view of) the caller's arrays. Types are strict:
where real numbers are expected, strings, booleans, complex numbers and None are refused, not
converted (``float("1e-4")`` or dropping an imaginary part would hide a caller's mistake).
Error messages follow one shape: ``"Expected <name> with shape (...), got (...)"``.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "check_array",
    "check_context",
    "check_contexts",
    "check_trajectory",
    "check_times",
    "check_positive",
    "check_nonnegative",
    "check_nonnegative_values",
    "check_random_state",
    "check_noise_scale",
    "check_unit_interval",
    "check_dim_names",
    "check_bool",
]


def describe_value(value) -> str:
    """What a caller passed, for an error message: ``None``, ``str '1e-4'``, ``complex128
    array of shape (3,)``."""
    if value is None:
        return "None"
    if isinstance(value, np.ndarray):
        return f"{value.dtype} array of shape {value.shape}"
    text = repr(value)
    return f"{type(value).__name__} {text[:60] + '...' if len(text) > 60 else text}"


def _as_float_array(value, name: str) -> np.ndarray:
    """A float64 copy of an array of real numbers; refuses what is not one (None, strings,
    booleans, complex numbers, ragged or object sequences) instead of converting it."""
    try:
        array, ragged = np.asarray(value), False
    except (TypeError, ValueError):
        array, ragged = None, True      # ragged sequences: numpy refuses them
    if array is not None and array.dtype.kind == "O":
        array = _object_array(array)
    if array is None or array.dtype.kind not in "fiu":
        what = "a ragged sequence" if ragged else describe_value(value)
        kind = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes"}.get(
            "" if array is None else array.dtype.kind)
        raise ValueError(f"Expected {name} to be an array of numbers, got {what}"
                         + (f" ({kind} are refused)" if kind else ""))
    return np.array(array, dtype=float, copy=True)


def _object_array(array: np.ndarray) -> np.ndarray | None:
    """An object array whose elements are all real numbers, as floats; else None."""
    flat = array.ravel()
    if flat.size and all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
                         for v in flat):
        return array.astype(float)
    return None


def _vector(value, name: str, shape_hint: str) -> np.ndarray:
    """A float64 copy of a number (as shape (1,)) or of a non-empty 1-D array of numbers;
    ``shape_hint`` is the shape the error names, e.g. ``"(n_context_dims,)"``."""
    array = _as_float_array(value, name)
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"Expected {name} with shape {shape_hint}, got {array.shape}")
    return array


def _check_finite(array: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"Expected {name} with finite values, got {bad} NaN or inf entries")


def check_array(value, name: str, ndim: int, shape_hint: str) -> np.ndarray:
    """Return a finite float64 copy of ``value`` with ``ndim`` dimensions.

    Parameters
    ----------
    value : array-like
        The input.
    name : str
        Argument name used in error messages.
    ndim : int
        Required number of dimensions.
    shape_hint : str
        Human-readable expected shape, e.g. ``"(n_steps, n_dims)"``.
    """
    array = _as_float_array(value, name)
    if array.ndim != ndim:
        raise ValueError(f"Expected {name} with shape {shape_hint}, got {array.shape}")
    if array.size == 0:
        raise ValueError(f"Expected {name} with shape {shape_hint} and no empty axis, "
                         f"got {array.shape}")
    _check_finite(array, name)
    return np.ascontiguousarray(array)


def check_nonnegative_values(value, name: str) -> np.ndarray:
    """Return a finite float64 copy of a number or a 1-D array of numbers, all >= 0.

    Parameters
    ----------
    value : float or array-like, shape (K,)
        A number is read as one value, shape (1,).
    name : str
        Argument name used in error messages.

    Returns
    -------
    values : ndarray, shape (K,)
    """
    array = _vector(value, name, "(K,) (or a number)")
    _check_finite(array, name)
    if np.any(array < 0):
        raise ValueError(f"Expected {name} >= 0, got {int(np.count_nonzero(array < 0))} "
                         f"negative entries (smallest {float(array.min()):g})")
    return array


def check_context(context, n_context_dims: int | None = None, name: str = "context") -> np.ndarray:
    """Validate one context.

    Parameters
    ----------
    context : array-like, shape (n_context_dims,) or scalar
        A scalar is read as a 1-D context.
    n_context_dims : int, optional
        Required size (the size of the first context a skill was given).

    Returns
    -------
    context : ndarray, shape (n_context_dims,)
    """
    array = _vector(context, name, "(n_context_dims,)")
    if n_context_dims is not None and array.shape[0] != n_context_dims:
        raise ValueError(f"Expected {name} with shape ({n_context_dims},) like the skill's "
                         f"earlier contexts, got {array.shape}")
    _check_finite(array, name)
    return array


def check_contexts(contexts, n_context_dims: int | None = None,
                   name: str = "contexts") -> np.ndarray:
    """Validate a batch of contexts.

    Parameters
    ----------
    contexts : array-like, shape (n_contexts, n_context_dims) or (n_contexts,)
        A 1-D array is read as ``n_contexts`` one-dimensional contexts when the skill's contexts
        are 1-D (or unknown), and as a single context otherwise.

    Returns
    -------
    contexts : ndarray, shape (n_contexts, n_context_dims)
    """
    array = _as_float_array(contexts, name)
    if array.ndim == 1:
        if n_context_dims in (None, 1):
            array = array.reshape(-1, 1)
        elif array.shape[0] == n_context_dims:
            array = array.reshape(1, -1)
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"Expected {name} with shape (n_contexts, n_context_dims), "
                         f"got {array.shape}")
    if n_context_dims is not None and array.shape[1] != n_context_dims:
        raise ValueError(f"Expected {name} with shape (n_contexts, {n_context_dims}), "
                         f"got {array.shape}")
    _check_finite(array, name)
    return np.ascontiguousarray(array)


def check_trajectory(trajectory, n_dims: int | None = None, name: str = "trajectory",
                     min_steps: int = 2) -> np.ndarray:
    """Validate one trajectory.

    Parameters
    ----------
    trajectory : array-like, shape (n_steps, n_dims)
        A 1-D array is read as a one-dimensional trajectory of shape (n_steps, 1).
    n_dims : int, optional
        Required number of dimensions.
    min_steps : int
        Fewest samples accepted.

    Returns
    -------
    trajectory : ndarray, shape (n_steps, n_dims)
    """
    array = _as_float_array(trajectory, name)
    if array.ndim == 1:
        array = array.reshape(-1, 1)
    if array.ndim != 2:
        raise ValueError(f"Expected {name} with shape (n_steps, n_dims), got {array.shape}")
    if array.shape[0] < min_steps or array.shape[1] == 0:
        raise ValueError(f"Expected {name} with shape (n_steps, n_dims) and at least "
                         f"{min_steps} steps, got {array.shape}")
    if n_dims is not None and array.shape[1] != n_dims:
        raise ValueError(f"Expected {name} with shape (n_steps, {n_dims}), got {array.shape}")
    _check_finite(array, name)
    return np.ascontiguousarray(array)


def check_times(times, n_steps: int, name: str = "times") -> np.ndarray:
    """Validate time stamps of a trajectory: shape (n_steps,), finite, strictly increasing."""
    array = _as_float_array(times, name)
    if array.shape != (n_steps,):
        raise ValueError(f"Expected {name} with shape ({n_steps},) like the trajectory, "
                         f"got {array.shape}")
    _check_finite(array, name)
    if np.any(np.diff(array) <= 0):
        raise ValueError(f"Expected {name} strictly increasing, got a step of "
                         f"{float(np.min(np.diff(array)))}")
    return array


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    number = _scalar(value, name)
    if not number > 0:
        raise ValueError(f"Expected {name} > 0, got {value!r}")
    return number


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    number = _scalar(value, name)
    if not number >= 0:
        raise ValueError(f"Expected {name} >= 0, got {value!r}")
    return number


def check_int(value, name: str, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= ``minimum`` (and <=
    ``maximum``, if given)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"Expected {name} to be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"Expected {name} >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"Expected {name} in [{minimum}, {maximum}], got {value}")
    return int(value)


def _scalar(value, name: str) -> float:
    """A real number (not a bool, a string or a complex number) as a float."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"Expected {name} to be a real number, got {describe_value(value)}")
    number = float(value)
    if not np.isfinite(number):
        raise ValueError(f"Expected {name} to be finite, got {value!r}")
    return number


def check_random_state(random_state: int | np.random.Generator | None) -> np.random.Generator:
    """Turn ``random_state`` into a :class:`numpy.random.Generator`.

    Parameters
    ----------
    random_state : int, Generator or None
        A seed (an integer >= 0, not a bool), an existing generator (returned as is), or None
        for fresh OS entropy.
    """
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None:
        return np.random.default_rng()
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        if random_state < 0:
            raise ValueError(f"Expected random_state >= 0 (a seed), got {random_state}")
        return np.random.default_rng(random_state)
    raise ValueError(f"Expected random_state to be an int, a numpy Generator or None, "
                     f"got {type(random_state).__name__}")


def check_bool(value, name: str) -> bool:
    """Return ``value`` as a bool, raising unless it is True or False (a numpy bool too):
    ``"no"``, 0 or None would otherwise be read by their truth value."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"Expected {name} to be True or False, got {describe_value(value)}")
    return bool(value)


def check_index(index, size: int, name: str = "index") -> int:
    """Validate a position into a collection of ``size`` items (negative indices allowed)."""
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise ValueError(f"Expected {name} to be an integer, got {index!r}")
    if not -size <= index < size:
        raise IndexError(f"Expected {name} in [0, {size}), got {index}")
    return int(index) % size


def check_dim_names(names, n_dims: int | None) -> tuple[str, ...] | None:
    if names is None:
        return None
    if isinstance(names, str) or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"Expected dim_names as a sequence of non-empty strings, got {names!r}")
    names = tuple(names)
    if len(set(names)) != len(names) or (n_dims is not None and len(names) != n_dims):
        raise ValueError(f"Expected {n_dims or 'n_dims'} distinct dim_names, got {list(names)}")
    return names


def check_noise_scale(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"Expected noise_scale to be a positive number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"Expected noise_scale to be a positive number, got {value}")
    return value


def check_unit_interval(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"Expected {name} to be a number in [0, 1], got {value!r}")
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"Expected {name} in [0, 1], got {value}")
    return value
