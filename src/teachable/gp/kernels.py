"""Kernels: the thesis' squared-exponential default, and a safe (pickle-free) serialisation of
a kernel tree to plain JSON-able dictionaries.

A kernel is one of :mod:`teachable.gp.numpy_kernels` (the default; no scikit-learn import) or
any scikit-learn kernel. A description names its classes and, for this package's own, says so
(``"library": "teachable"``); a description without that names scikit-learn classes.
"""

from __future__ import annotations

import copy
import inspect
import sys
from typing import Any

import numpy as np

from . import numpy_kernels

__all__ = ["squared_exponential", "check_kernel", "clone_kernel", "is_kernel",
           "kernel_to_dict", "kernel_from_dict", "NUMPY_KERNEL_CLASSES",
           "sklearn_kernel_classes", "MAX_KERNEL_DEPTH", "MAX_KERNEL_NODES"]

#: The value of a description's "library" key for this package's kernels.
LIBRARY = "teachable"


def squared_exponential(signal_variance: float = 1.0, length_scale=1.0,
                        bounds: tuple[float, float] = (1e-5, 1e5)) -> numpy_kernels.Kernel:
    """The kernel of thesis §3.1, ``k(c, c') = sigma_k^2 exp(-|c - c'|^2 / (2 l^2))``.

    Parameters
    ----------
    signal_variance : float
        sigma_k^2.
    length_scale : float or array-like, shape (n_context_dims,)
        l; an array gives one length scale per context dimension (ARD).
    bounds : (float, float)
        Bounds of both hyperparameters for :meth:`Skill.fit_hyperparameters`.
    """
    return (numpy_kernels.ConstantKernel(signal_variance, bounds)
            * numpy_kernels.RBF(length_scale, bounds))


def _is_sklearn_kernel(kernel) -> bool:
    """Whether ``kernel`` is a scikit-learn kernel (without importing scikit-learn: a kernel
    of it exists only once it is imported)."""
    module = sys.modules.get("sklearn.gaussian_process.kernels")
    return module is not None and isinstance(kernel, module.Kernel)


def is_kernel(kernel) -> bool:
    """Whether ``kernel`` is a kernel of :mod:`teachable.gp.numpy_kernels` or scikit-learn."""
    return isinstance(kernel, numpy_kernels.Kernel) or _is_sklearn_kernel(kernel)


#: Kernel parameters that must be finite and > 0 (an amplitude of 0 makes the skill certain
#: everywhere; a length scale of 0 or below gives no kernel matrix).
POSITIVE_PARAMETERS = ("constant_value", "length_scale")
#: Kernel parameters that must be finite and >= 0.
NONNEGATIVE_PARAMETERS = ("noise_level",)


def check_kernel(kernel):
    """Return ``kernel`` (or the default) after checking it is a kernel with valid values.

    Parameters
    ----------
    kernel : Kernel or None
        A kernel of :mod:`teachable.gp.numpy_kernels` or scikit-learn; None gives
        :func:`squared_exponential`.

    Raises
    ------
    ValueError
        For anything else, or a kernel (or a kernel inside it) whose ``constant_value`` or
        ``length_scale`` (:data:`POSITIVE_PARAMETERS`) is not finite and > 0, or whose
        ``noise_level`` (:data:`NONNEGATIVE_PARAMETERS`) is not finite and >= 0.
    """
    if kernel is None:
        return squared_exponential()
    if not is_kernel(kernel):
        raise ValueError("Expected kernel to be a teachable.gp.numpy_kernels or "
                         "sklearn.gaussian_process.kernels Kernel (e.g. ConstantKernel() * "
                         f"RBF()), got {type(kernel).__name__}")
    _check_kernel_values(kernel, "")
    return kernel


def _check_kernel_values(kernel, prefix: str) -> None:
    """Refuse a parameter of :data:`POSITIVE_PARAMETERS` or :data:`NONNEGATIVE_PARAMETERS`
    of ``kernel`` or of a kernel inside it (``prefix``: the path to ``kernel``, as
    ``get_params`` names it) that is out of range."""
    for name, value in kernel.get_params(deep=False).items():
        if is_kernel(value):
            _check_kernel_values(value, f"{prefix}{name}__")
            continue
        positive = name in POSITIVE_PARAMETERS
        if not positive and name not in NONNEGATIVE_PARAMETERS:
            continue
        try:
            values = np.asarray(value)
        except (TypeError, ValueError):
            values = None                       # ragged: numpy refuses it
        valid = (values is not None and values.dtype.kind in "fiu" and values.ndim <= 1
                 and values.size > 0 and np.all(np.isfinite(values))
                 and np.all(values > 0 if positive else values >= 0))
        if not valid:
            text = repr(value)
            text = text[:60] + "..." if len(text) > 60 else text
            where = f" (kernel parameter {prefix}{name})" if prefix else ""
            raise ValueError(f"Expected kernel with {type(kernel).__name__}.{name} finite and "
                             f"{'> 0' if positive else '>= 0'}{where}, got {text}")


def clone_kernel(kernel):
    """An independent copy of ``kernel`` with the same parameters."""
    if isinstance(kernel, numpy_kernels.Kernel):
        return copy.deepcopy(kernel)
    from sklearn.base import clone

    return clone(kernel)


def _encode(value: Any) -> Any:
    if is_kernel(value):
        return kernel_to_dict(value)
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist()}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    return value


#: Deepest kernel tree :func:`kernel_from_dict` rebuilds (kernels inside kernels).
MAX_KERNEL_DEPTH = 32
#: Most kernels (nodes) in one tree :func:`kernel_from_dict` rebuilds.
MAX_KERNEL_NODES = 256
#: Most numbers in one array-valued parameter (e.g. ARD length scales).
MAX_PARAMETER_VALUES = 100_000
#: The classes a description of this package's kernels may name.
NUMPY_KERNEL_CLASSES = {cls.__name__: cls for cls in (
    numpy_kernels.ConstantKernel, numpy_kernels.WhiteKernel, numpy_kernels.RBF,
    numpy_kernels.Sum, numpy_kernels.Product)}

#: The scikit-learn classes a description without "library" may name: its concrete kernels.
SKLEARN_KERNEL_NAMES = ("ConstantKernel", "WhiteKernel", "RBF", "Matern", "RationalQuadratic",
                        "ExpSineSquared", "DotProduct", "PairwiseKernel", "Sum", "Product",
                        "Exponentiation", "CompoundKernel")


def sklearn_kernel_classes() -> dict:
    """The concrete kernels of :mod:`sklearn.gaussian_process.kernels` by name (no abstract
    base, nothing else); imports scikit-learn."""
    from sklearn.gaussian_process import kernels

    return {name: getattr(kernels, name) for name in SKLEARN_KERNEL_NAMES}


class _Budget:
    """Counts the kernels of one description (bounded width as well as depth)."""

    def __init__(self) -> None:
        self.nodes = 0

    def spend(self) -> None:
        self.nodes += 1
        if self.nodes > MAX_KERNEL_NODES:
            raise ValueError(f"Expected a kernel description of at most {MAX_KERNEL_NODES} "
                             f"kernels, got more")


def _decode_numbers(value: Any, name: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) > MAX_PARAMETER_VALUES:
        raise ValueError(f"Expected {name} to be a list of at most {MAX_PARAMETER_VALUES} "
                         f"numbers, got {type(value).__name__}")
    try:
        array = np.asarray(value)
    except ValueError:
        raise ValueError(f"Expected {name} to be a list of numbers, got a ragged one") from None
    if array.dtype.kind not in "fiu" or array.size > MAX_PARAMETER_VALUES or array.ndim > 2:
        raise ValueError(f"Expected {name} to be a list of numbers, got one of "
                         f"{array.dtype} with shape {array.shape}")
    return array.astype(float)


def _decode(value: Any, name: str, depth: int, budget: _Budget) -> Any:
    if isinstance(value, dict):
        if "__array__" in value:
            return _decode_numbers(value["__array__"], name)
        if "__tuple__" in value and isinstance(value["__tuple__"], list):
            items = value["__tuple__"]
            if len(items) > MAX_PARAMETER_VALUES:
                raise ValueError(f"Expected {name} to be a short tuple, got {len(items)} items")
            return tuple(_decode(v, name, depth + 1, budget) for v in items)
        if "kernel" in value:
            return _from_dict(value, depth + 1, budget)
        raise ValueError(f"Expected {name} to be a number, an array, a tuple or a kernel, got "
                         f"a dict with keys {sorted(map(str, value))[:5]}")
    if isinstance(value, list):
        if depth > MAX_KERNEL_DEPTH or len(value) > MAX_PARAMETER_VALUES:
            raise ValueError(f"Expected {name} to be a short, flat list")
        return [_decode(v, name, depth + 1, budget) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        raise ValueError(f"Expected {name} to be finite, got {value}")
    if value is None or isinstance(value, (int, float, str)) and not isinstance(value, bool):
        return value
    raise ValueError(f"Expected {name} to be a number, a string, an array or a kernel, got "
                     f"{type(value).__name__}")


def kernel_to_dict(kernel) -> dict:
    """A JSON-able description of a kernel tree (class names and parameters)."""
    kernel = check_kernel(kernel)
    params = kernel.get_params(deep=False)
    description = {"kernel": type(kernel).__name__,
                   "params": {key: _encode(value) for key, value in params.items()}}
    if isinstance(kernel, numpy_kernels.Kernel):
        description["library"] = LIBRARY
    return description


def kernel_from_dict(description: dict):
    """Rebuild a kernel written by :func:`kernel_to_dict`.

    Only the classes of :data:`NUMPY_KERNEL_CLASSES` (with ``"library": "teachable"``) or the
    concrete scikit-learn kernels of :data:`SKLEARN_KERNEL_NAMES` are accepted, with the
    parameters their
    constructors take, at most :data:`MAX_KERNEL_DEPTH` deep and :data:`MAX_KERNEL_NODES`
    kernels in all, so that a stored file cannot make the loader construct arbitrary objects,
    recurse without bound or allocate without bound.

    Raises
    ------
    ValueError
        Naming what is wrong with the description.
    """
    return _from_dict(description, 1, _Budget())


def _kernel_class(description: dict):
    """The class a description names, from the family its "library" says."""
    library, name = description.get("library"), description["kernel"]
    if library not in (None, LIBRARY):
        raise ValueError(f"Expected a kernel description's library to be {LIBRARY!r} or "
                         f"absent (scikit-learn), got {str(library)[:80]!r}")
    if not isinstance(name, str):
        return None, sorted(NUMPY_KERNEL_CLASSES if library else SKLEARN_KERNEL_NAMES)
    if library == LIBRARY:
        return NUMPY_KERNEL_CLASSES.get(name), sorted(NUMPY_KERNEL_CLASSES)
    if name not in SKLEARN_KERNEL_NAMES:
        return None, sorted(SKLEARN_KERNEL_NAMES)
    return sklearn_kernel_classes()[name], sorted(SKLEARN_KERNEL_NAMES)


def _from_dict(description: Any, depth: int, budget: _Budget):
    if depth > MAX_KERNEL_DEPTH:
        raise ValueError(f"Expected a kernel description at most {MAX_KERNEL_DEPTH} kernels "
                         f"deep, got a deeper one")
    if not isinstance(description, dict) or "kernel" not in description:
        text = repr(description)
        raise ValueError(f"Expected a kernel description with a 'kernel' key, got "
                         f"{text[:80] + '...' if len(text) > 80 else text}")
    budget.spend()
    name = description["kernel"]
    cls, known_classes = _kernel_class(description)
    if cls is None:
        raise ValueError(f"Expected a kernel class among {known_classes}, got "
                         f"{str(name)[:80]!r}")
    params = description.get("params", {})
    if not isinstance(params, dict):
        raise ValueError(f"Expected the params of kernel {name} to be a dict, got "
                         f"{type(params).__name__}")
    known = list(inspect.signature(cls.__init__).parameters)[1:]
    unknown = sorted(str(key) for key in params if key not in known)
    if unknown:
        raise ValueError(f"Expected parameters of {name} among {known}, got {unknown[:5]}")
    decoded = {key: _decode(value, f"{name}.{key}", depth, budget)
               for key, value in params.items()}
    try:
        return cls(**decoded)
    except (TypeError, ValueError) as error:
        raise ValueError(f"Expected valid parameters of {name}, got {error}") from None
