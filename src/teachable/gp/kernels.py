"""Kernels: the thesis' squared-exponential default, and a safe (pickle-free) serialisation of
any scikit-learn kernel tree to plain JSON-able dictionaries."""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.gaussian_process import kernels as sk_kernels

__all__ = ["squared_exponential", "check_kernel", "kernel_to_dict", "kernel_from_dict"]


def squared_exponential(signal_variance: float = 1.0, length_scale=1.0,
                        bounds: tuple[float, float] = (1e-5, 1e5)) -> sk_kernels.Kernel:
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
    return sk_kernels.ConstantKernel(signal_variance, bounds) * sk_kernels.RBF(length_scale,
                                                                               bounds)


def check_kernel(kernel) -> sk_kernels.Kernel:
    """Return ``kernel`` (or the default) after checking it is a scikit-learn kernel."""
    if kernel is None:
        return squared_exponential()
    if not isinstance(kernel, sk_kernels.Kernel):
        raise ValueError("Expected kernel to be a sklearn.gaussian_process.kernels.Kernel "
                         f"(e.g. ConstantKernel() * RBF()), got {type(kernel).__name__}")
    return kernel


def _encode(value: Any) -> Any:
    if isinstance(value, sk_kernels.Kernel):
        return kernel_to_dict(value)
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist()}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "__array__" in value:
            return np.asarray(value["__array__"], dtype=float)
        if "__tuple__" in value:
            return tuple(_decode(v) for v in value["__tuple__"])
        if "kernel" in value:
            return kernel_from_dict(value)
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def kernel_to_dict(kernel: sk_kernels.Kernel) -> dict:
    """A JSON-able description of a scikit-learn kernel tree (class names and parameters)."""
    kernel = check_kernel(kernel)
    params = kernel.get_params(deep=False)
    return {"kernel": type(kernel).__name__,
            "params": {key: _encode(value) for key, value in params.items()}}


def kernel_from_dict(description: dict) -> sk_kernels.Kernel:
    """Rebuild a kernel written by :func:`kernel_to_dict`.

    Only classes of :mod:`sklearn.gaussian_process.kernels` are accepted, so a stored file cannot
    make the loader construct arbitrary objects.
    """
    if not isinstance(description, dict) or "kernel" not in description:
        raise ValueError(f"Expected a kernel description with a 'kernel' key, got {description!r}")
    name = description["kernel"]
    cls = getattr(sk_kernels, str(name), None)
    if not (isinstance(cls, type) and issubclass(cls, sk_kernels.Kernel)):
        raise ValueError(f"Expected a kernel class of sklearn.gaussian_process.kernels, "
                         f"got {name!r}")
    params = {key: _decode(value) for key, value in description.get("params", {}).items()}
    return cls(**params)
