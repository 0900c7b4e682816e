"""Gaussian-process regression over ProMP weights: one shared kernel, an incremental factor."""

from .kernels import kernel_from_dict, kernel_to_dict, squared_exponential
from .regressor import SharedKernelGP
from .solver import IncrementalCholesky, NotPositiveDefiniteError

__all__ = ["SharedKernelGP", "IncrementalCholesky", "NotPositiveDefiniteError",
           "squared_exponential", "kernel_to_dict", "kernel_from_dict"]
