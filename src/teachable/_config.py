"""Checks of skill settings and skill files read from disk (a store's ``meta``, a ``.npz``).

A file may have been damaged or written by someone hostile: whatever it holds, reading it gives
a skill or a ``ValueError`` that says what is wrong, never a ``RecursionError``, a
``MemoryError`` or a ``TypeError`` from deep inside. Sizes are bounded before anything is
allocated, keys and types are checked, and kernels are rebuilt by
:func:`teachable.gp.kernels.kernel_from_dict` (a whitelist, bounded depth).
"""

from __future__ import annotations

import json
import math
import numbers
import zipfile

import numpy as np

__all__ = ["DOCUMENTED_KEYS", "MAX_N_BASIS", "MAX_N_STEPS", "MAX_N_DIMS", "MAX_CONFIG_BYTES",
           "MAX_ARRAY_ELEMENTS", "check_basis_size", "parse_skill_config", "check_skill_config",
           "check_fitted",
           "parse_fitted",
           "array_header", "npz_headers", "check_skill_headers", "check_skill_arrays"]

#: Keys of a skill's settings beyond the core ones checked below, documented by
#: :class:`~teachable.Skill`: passed on as they are (the skill checks their values; ``fitted``
#: is also checked here, because its kernel is rebuilt). Extend this list when
#: ``Skill.get_config`` gains a key.
DOCUMENTED_KEYS = ["weight_covariance", "normalize", "context_phase", "pseudo_count", "fitted",
                   "dim_names", "space", "reference_orientation", "prior_correlation"]

#: Largest number of basis functions per dimension read from a file.
MAX_N_BASIS = 1_000
#: Largest number of phase samples per trajectory read from a file.
MAX_N_STEPS = 100_000
#: Largest number of trajectory dimensions read from a file.
MAX_N_DIMS = 1_000
#: Largest settings text read (a kernel tree of any sensible size is a few kB).
MAX_CONFIG_BYTES = 1 << 20
#: Largest array read from a skill file (2**27 float64 values: 1 GiB).
MAX_ARRAY_ELEMENTS = 1 << 27
#: Most reasons a stored fit may give for not being trusted (one per hyperparameter).
MAX_UNTRUSTED = 1_000
#: Largest basis matrix (n_steps x n_basis) a file may ask for.
_MAX_BASIS_ELEMENTS = 1 << 24


def check_basis_size(n_basis: int | None, n_steps: int | None,
                     names: tuple[str, str] = ("n_basis", "n_steps")) -> None:
    """Refuse a basis larger than a skill may hold: ``n_basis`` in [1, :data:`MAX_N_BASIS`],
    ``n_steps`` in [2, :data:`MAX_N_STEPS`], ``n_basis * n_steps`` at most 2**24 entries.

    Parameters
    ----------
    n_basis, n_steps : int or None
        The sizes (None: not given, not checked).
    names : tuple of str
        What the error calls them (e.g. the CLI's ``--n-basis``, ``--n-steps``).
    """
    for name, value, low, high in ((names[0], n_basis, 1, MAX_N_BASIS),
                                   (names[1], n_steps, 2, MAX_N_STEPS)):
        if value is not None and not low <= value <= high:
            raise ValueError(f"Expected {name} in [{low}, {high}], got {value}")
    if n_basis is not None and n_steps is not None and n_basis * n_steps > _MAX_BASIS_ELEMENTS:
        raise ValueError(f"Expected {names[0]} * {names[1]} <= {_MAX_BASIS_ELEMENTS} (the basis "
                         f"matrix's entries), got {n_basis} * {n_steps}")


def _integer(value, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"Expected {name} to be an integer, got {_show(value)}")
    if not low <= value <= high:
        raise ValueError(f"Expected {name} in [{low}, {high}], got {value}")
    return int(value)


def _real(value, name: str, low: float = 0.0, *, none: bool = False) -> float | None:
    if value is None and none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"Expected {name} to be a number, got {_show(value)}")
    if not (np.isfinite(value) and value >= low):
        raise ValueError(f"Expected {name} to be finite and >= {low:g}, got {value!r}")
    return float(value)


def _show(value) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text[:60] + '...' if len(text) > 60 else text}"


def _check_kernel(value, name: str):
    if not isinstance(value, dict):
        raise ValueError(f"Expected {name} to be a kernel description (a dict), got "
                         f"{_show(value)}")
    from .gp.kernels import kernel_from_dict

    kernel_from_dict(value)          # depth, classes and parameters checked there
    return value


def check_fitted(value) -> dict:
    """The fitted hyperparameters of :meth:`Skill.get_config` (``"fitted"``): their types."""
    keys = ("kernel_", "noise_", "promp_noise_", "pseudo_count_", "band_scale_", "untrusted_")
    if not isinstance(value, dict) or "kernel_" not in value or "noise_" not in value:
        raise ValueError(f"Expected fitted to be a dict with kernel_ and noise_ (of {keys}), "
                         f"got {_show(value)}")
    unknown = sorted(str(k) for k in value if k not in keys)
    if unknown:
        raise ValueError(f"Expected fitted with keys among {keys}, got unknown keys "
                         f"{unknown[:10]}")
    _check_kernel(value["kernel_"], "fitted.kernel_")
    _real(value["noise_"], "fitted.noise_")
    if value.get("promp_noise_") is not None:
        noise = value["promp_noise_"]
        if not isinstance(noise, list) or len(noise) > MAX_N_DIMS:
            raise ValueError(f"Expected fitted.promp_noise_ to be a list of at most "
                             f"{MAX_N_DIMS} numbers, got {_show(noise)}")
        for number in noise:
            _real(number, "fitted.promp_noise_")
    for key in ("pseudo_count_", "band_scale_"):
        if value.get(key) is not None:
            _real(value[key], f"fitted.{key}", 1e-300)
    if "untrusted_" in value:
        reasons = value["untrusted_"]
        if (not isinstance(reasons, list) or len(reasons) > MAX_UNTRUSTED
                or not all(isinstance(r, str) and len(r) <= 200 for r in reasons)):
            raise ValueError(f"Expected fitted.untrusted_ to be a list of at most "
                             f"{MAX_UNTRUSTED} strings of at most 200 characters, got "
                             f"{_show(reasons)}")
    return value


_CORE = {
    "n_basis": lambda v: _integer(v, "n_basis", 1, MAX_N_BASIS),
    "n_steps": lambda v: _integer(v, "n_steps", 2, MAX_N_STEPS),
    "ridge": lambda v: _real(v, "ridge"),
    "width": lambda v: None if v is None else _real(v, "width", 1e-300),
    "noise": lambda v: _real(v, "noise"),
    "promp_noise": lambda v: _real(v, "promp_noise"),
    "prior_mean": lambda v: v if v in ("zero", "mean") else _bad_choice(v),
    "n_dims": lambda v: None if v is None else _integer(v, "n_dims", 1, MAX_N_DIMS),
    "kernel": lambda v: _check_kernel(v, "kernel"),
    "fitted": check_fitted,
    "dim_names": lambda v: _check_names(v),
    "space": lambda v: _check_space(v),
    "reference_orientation": lambda v: _check_reference(v),
    "prior_correlation": lambda v: _real(v, "prior_correlation"),
}


def _check_space(value):
    if value not in ("position", "pose", "pose+gripper"):
        raise ValueError(f"Expected space 'position', 'pose' or 'pose+gripper', got "
                         f"{_show(value)}")
    return value


def _check_reference(value):
    if value is None:
        return None
    if (not isinstance(value, list) or len(value) != 4
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ValueError(f"Expected reference_orientation to be null or 4 numbers [qw, qx, qy, "
                         f"qz], got {_show(value)}")
    return [float(v) for v in value]


def _check_names(value):
    if not isinstance(value, list) or len(value) > MAX_N_DIMS or not all(
            isinstance(name, str) and 0 < len(name) <= 64 for name in value):
        raise ValueError(f"Expected dim_names to be a list of at most {MAX_N_DIMS} names, got "
                         f"{_show(value)}")
    return value


def _bad_choice(value):
    raise ValueError(f"Expected prior_mean 'zero' or 'mean', got {_show(value)}")


def check_skill_config(config, extra: tuple[str, ...] = ()) -> dict:
    """Check a skill's settings read from a file, as :meth:`Skill.get_config` writes them.

    Parameters
    ----------
    config : dict
        Keys of :meth:`Skill.get_config`, or of :data:`DOCUMENTED_KEYS`.
    extra : tuple of str
        More keys the caller accepts (and removes), e.g. a file's ``format_version``.

    Returns
    -------
    config : dict
        A shallow copy, numbers as Python ints and floats.

    Raises
    ------
    ValueError
        Naming the key: not a dict, an unknown key, a value of the wrong type, a size above
        the bounds (:data:`MAX_N_BASIS`, :data:`MAX_N_STEPS`, :data:`MAX_N_DIMS`), a kernel
        that is too deep, not a kernel class or has unknown parameters.
    """
    if not isinstance(config, dict):
        raise ValueError(f"Expected the skill settings to be a JSON object (a dict of "
                         f"Skill.get_config()), got {_show(config)}")
    known = [k for k in _CORE if k not in DOCUMENTED_KEYS]
    unknown = sorted(str(k) for k in config
                     if k not in known and k not in DOCUMENTED_KEYS and k not in extra)
    if unknown:
        raise ValueError(f"Expected skill settings with keys among {known} (or "
                         f"{DOCUMENTED_KEYS}), got unknown keys {unknown[:10]}")
    if "kernel" not in config:
        raise ValueError("Expected skill settings with a 'kernel' key (Skill.get_config() "
                         "writes one), got none")
    checked = dict(config)
    for key, check in _CORE.items():
        if key in config:
            checked[key] = check(config[key])
    check_basis_size(checked.get("n_basis", 5), checked.get("n_steps", 50))
    return checked


def _parse_json(text, what: str):
    if not isinstance(text, str):
        raise ValueError(f"Expected the {what} as JSON text, got {_show(text)}")
    if len(text) > MAX_CONFIG_BYTES:
        raise ValueError(f"Expected {what} of at most {MAX_CONFIG_BYTES} characters, "
                         f"got {len(text)}")
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError(f"Expected {what} as JSON, got text nested too deeply to "
                         f"parse") from None
    except ValueError as error:
        raise ValueError(f"Expected {what} as JSON, got text that is not: "
                         f"{error}") from None


def parse_fitted(text) -> dict:
    """Parse and check the JSON text of fitted hyperparameters (:func:`check_fitted`), as a
    store's fit event holds them."""
    return check_fitted(_parse_json(text, "fitted hyperparameters"))


def parse_skill_config(text, extra: tuple[str, ...] = ()) -> dict:
    """Parse and check the JSON text of a skill's settings (:func:`check_skill_config`, which
    gets ``extra``).

    Raises
    ------
    ValueError
        For text that is too long (:data:`MAX_CONFIG_BYTES`), not JSON, nested too deeply for
        the parser, or settings that fail :func:`check_skill_config`.
    """
    config = _parse_json(text, "skill settings")
    return check_skill_config(config, extra)


def _shape_text(shape) -> str:
    text = repr(tuple(shape))
    return text if len(text) <= 80 else text[:77] + "..."


def array_header(handle, name: str, available: int,
                 max_elements: int = MAX_ARRAY_ELEMENTS) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype a ``.npy`` stream declares, read from its header alone.

    Parameters
    ----------
    handle : binary file
        Positioned at the start of the ``.npy`` data (a file, or a member of an ``.npz``).
    name : str
        What the array is, for the messages.
    available : int
        Bytes the stream holds (the file's size, or the member's uncompressed size).
    max_elements : int
        Most values accepted.

    Raises
    ------
    ValueError
        For a header that cannot be read, a shape of more than ``max_elements`` values, or a
        shape whose values need more bytes than ``available``: nothing large is allocated.
    """
    try:
        version = np.lib.format.read_magic(handle)
        read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read(handle)
    except (ValueError, OSError, EOFError, SyntaxError, OverflowError, MemoryError,
            zipfile.BadZipFile) as error:
        raise ValueError(f"Expected {name} to be a readable .npy array, got a header that is "
                         f"not: {str(error)[:200]}") from None
    if not all(isinstance(dim, int) and dim >= 0 for dim in shape):
        raise ValueError(f"Expected {name} with a shape of non-negative integers, got "
                         f"{_shape_text(shape)}")
    n_values = math.prod(shape)
    if n_values > max_elements:
        raise ValueError(f"Expected at most {max_elements} values in an array, got {name} of "
                         f"shape {_shape_text(shape)}")
    if n_values * dtype.itemsize > available - handle.tell():
        raise ValueError(f"Expected {name} to hold the {n_values} values of {dtype} its header "
                         f"declares (shape {_shape_text(shape)}), got only {available} bytes")
    return shape, dtype


def npz_headers(archive: zipfile.ZipFile, what: str,
                max_elements: int = MAX_ARRAY_ELEMENTS) -> dict[str, tuple]:
    """:func:`array_header` of every member of an ``.npz`` archive: ``{name: (shape, dtype)}``
    (names without ``.npy``); ``what`` names the file in the messages."""
    headers = {}
    for info in archive.infolist():
        name = info.filename.removesuffix(".npy")
        try:
            with archive.open(info) as handle:
                headers[name] = array_header(handle, repr(name), info.file_size,
                                             max_elements)
        except (OSError, zipfile.BadZipFile, RuntimeError, NotImplementedError) as error:
            raise ValueError(f"Expected {what} with readable arrays, got {name!r}: "
                             f"{error}") from None
    return headers


def check_skill_headers(archive: zipfile.ZipFile, what: str) -> dict[str, tuple[int, ...]]:
    """Check a skill file's arrays from their headers, before any is read.

    Returns
    -------
    shapes : dict
        Each array's shape, by name.

    Raises
    ------
    ValueError
        For an array larger than :data:`MAX_ARRAY_ELEMENTS` or than the file holds, a
        ``config`` that is not one string of at most :data:`MAX_CONFIG_BYTES` characters, or
        other arrays of a dtype other than numbers.
    """
    shapes = {}
    for name, (shape, dtype) in npz_headers(archive, what).items():
        if name == "config":
            if shape != () or dtype.kind != "U" or dtype.itemsize > 4 * MAX_CONFIG_BYTES:
                raise ValueError(f"Expected 'config' to be one string of at most "
                                 f"{MAX_CONFIG_BYTES} characters, got shape "
                                 f"{_shape_text(shape)} of dtype {dtype}")
        elif dtype.kind not in "fiu":
            raise ValueError(f"Expected {name!r} to hold real numbers, got dtype {dtype}")
        shapes[name] = shape
    return shapes


def check_skill_arrays(shapes: dict[str, tuple[int, ...]], config: dict) -> None:
    """Check that a skill file's arrays (:func:`check_skill_headers`) fit its settings.

    Raises
    ------
    ValueError
        For ``contexts`` (n, K) and ``trajectories`` (n, n_steps, D) that do not match, or
        ``noise_scales`` not of shape (n,).
    """
    contexts, trajectories = shapes.get("contexts"), shapes.get("trajectories")
    if contexts is None or trajectories is None:
        return                                   # the loader names the missing array
    n_steps = config.get("n_steps", 50)
    if (len(contexts) != 2 or len(trajectories) != 3 or contexts[0] != trajectories[0]
            or (trajectories[0] and trajectories[1] != n_steps)):
        raise ValueError(f"Expected contexts (n, n_context_dims) and trajectories (n, "
                         f"{n_steps}, n_dims) for the same n, got {contexts} and "
                         f"{trajectories}")
    scales = shapes.get("noise_scales")
    if scales is not None and tuple(scales) != (contexts[0],):
        raise ValueError(f"Expected noise_scales with shape ({contexts[0]},) like the "
                         f"contexts, got {tuple(scales)}")
