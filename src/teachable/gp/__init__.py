"""Gaussian-process regression over ProMP weights: one shared kernel, an incremental factor.

The names below are imported when first used (PEP 562): the solver alone needs neither
scikit-learn nor the kernels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:   # the names as type checkers and the API reference see them
    from .kernels import kernel_from_dict, kernel_to_dict, squared_exponential
    from .regressor import SharedKernelGP
    from .solver import IncrementalCholesky, NotPositiveDefiniteError

__all__ = ["SharedKernelGP", "IncrementalCholesky", "NotPositiveDefiniteError",
           "squared_exponential", "kernel_to_dict", "kernel_from_dict"]

#: Where each public name lives (a module of this package), imported on first access.
_LAZY = {"SharedKernelGP": "regressor", "IncrementalCholesky": "solver",
         "NotPositiveDefiniteError": "solver", "squared_exponential": "kernels",
         "kernel_to_dict": "kernels", "kernel_from_dict": "kernels"}


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
