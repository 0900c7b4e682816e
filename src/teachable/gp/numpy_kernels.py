"""The squared-exponential kernel family in numpy, with scikit-learn's kernel interface.

:class:`ConstantKernel`, :class:`RBF`, :class:`WhiteKernel` and their :class:`Product` and
:class:`Sum` compute what their namesakes in :mod:`sklearn.gaussian_process.kernels` compute
(the same formulas, the same log-space hyperparameters ``theta`` and ``bounds``, the same
gradients, names such as ``k2__length_scale`` and the same printed form), without importing
scikit-learn: importing it costs most of a command-line call's start-up. They are the default
kernels of :class:`teachable.Skill`; any scikit-learn kernel works as well, and
:meth:`Kernel.to_sklearn` gives the equivalent scikit-learn kernel (to hand a fitted kernel to
``GaussianProcessRegressor``).
"""

from __future__ import annotations

import copy
import inspect
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial.distance import cdist, pdist, squareform

__all__ = ["Hyperparameter", "Kernel", "ConstantKernel", "RBF", "WhiteKernel", "Product",
           "Sum"]


class Hyperparameter(NamedTuple):
    """One hyperparameter of a kernel, as scikit-learn's ``Hyperparameter`` describes it:
    ``bounds`` is "fixed" or an array of shape (n_elements, 2)."""

    name: str
    value_type: str
    bounds: Any
    n_elements: int = 1
    fixed: bool = False

    @classmethod
    def of(cls, name: str, bounds, n_elements: int = 1) -> Hyperparameter:
        if isinstance(bounds, str):
            return cls(name, "numeric", bounds, n_elements, bounds == "fixed")
        bounds = np.atleast_2d(bounds)
        if n_elements > 1 and bounds.shape[0] == 1:
            bounds = np.repeat(bounds, n_elements, 0)
        return cls(name, "numeric", bounds, n_elements, False)


class Kernel:
    """The interface scikit-learn's kernels share (the parts a GP fit uses)."""

    def get_params(self, deep: bool = True) -> dict:
        """The constructor's arguments by name (and with ``deep`` those of inner kernels as
        ``k1__...``)."""
        params = {name: getattr(self, name)
                  for name in list(inspect.signature(type(self).__init__).parameters)[1:]}
        if deep:
            for name, value in list(params.items()):
                if isinstance(value, Kernel):
                    params.update((f"{name}__{key}", inner)
                                  for key, inner in value.get_params().items())
        return params

    def set_params(self, **params) -> Kernel:
        """Set constructor arguments by name (``k1__constant_value`` for inner kernels)."""
        valid = self.get_params(deep=True)
        for key, value in params.items():
            name, _, inner = key.partition("__")
            if name not in valid:
                raise ValueError(f"Expected a parameter of {type(self).__name__} among "
                                 f"{sorted(valid)}, got {key!r}")
            if inner:
                valid[name].set_params(**{inner: value})
            else:
                setattr(self, key, value)
        return self

    def clone_with_theta(self, theta) -> Kernel:
        """A copy with the log-hyperparameters ``theta``."""
        cloned = copy.deepcopy(self)
        cloned.theta = theta
        return cloned

    @property
    def hyperparameters(self) -> list[Hyperparameter]:
        return [getattr(self, name) for name in dir(type(self))
                if name.startswith("hyperparameter_")]

    @property
    def n_dims(self) -> int:
        """How many free log-hyperparameters ``theta`` has."""
        return self.theta.shape[0]

    @property
    def theta(self) -> np.ndarray:
        """The free hyperparameters' logarithms, shape (n_dims,)."""
        params = self.get_params()
        values = [params[h.name] for h in self.hyperparameters if not h.fixed]
        return np.log(np.hstack(values)) if values else np.array([])

    @theta.setter
    def theta(self, theta) -> None:
        params, index = {}, 0
        for h in self.hyperparameters:
            if h.fixed:
                continue
            if h.n_elements > 1:
                params[h.name] = np.exp(theta[index:index + h.n_elements])
            else:
                params[h.name] = np.exp(theta[index])
            index += h.n_elements
        if index != len(theta):
            raise ValueError(f"Expected theta with {index} entries, got {len(theta)}")
        self.set_params(**params)

    @property
    def bounds(self) -> np.ndarray:
        """The free hyperparameters' log-bounds, shape (n_dims, 2)."""
        bounds = [h.bounds for h in self.hyperparameters if not h.fixed]
        return np.log(np.vstack(bounds)) if bounds else np.array([])

    @property
    def requires_vector_input(self) -> bool:
        return True

    def is_stationary(self) -> bool:
        return True

    def __mul__(self, other) -> Product:
        return Product(self, other if isinstance(other, Kernel) else ConstantKernel(other))

    def __rmul__(self, other) -> Product:
        return Product(other if isinstance(other, Kernel) else ConstantKernel(other), self)

    def __add__(self, other) -> Sum:
        return Sum(self, other if isinstance(other, Kernel) else ConstantKernel(other))

    def __radd__(self, other) -> Sum:
        return Sum(other if isinstance(other, Kernel) else ConstantKernel(other), self)

    def __eq__(self, other) -> bool:
        if type(self) is not type(other):
            return False
        mine, theirs = self.get_params(), other.get_params()
        return not any(np.any(mine.get(key) != theirs.get(key))
                       for key in set(mine) | set(theirs))

    __hash__ = None

    def to_sklearn(self):
        """The equivalent :mod:`sklearn.gaussian_process.kernels` kernel (imports it)."""
        from sklearn.gaussian_process import kernels

        params = {name: value.to_sklearn() if isinstance(value, Kernel) else copy.deepcopy(value)
                  for name, value in self.get_params(deep=False).items()}
        return getattr(kernels, type(self).__name__)(**params)


def _samples(X) -> int:
    return np.asarray(X).shape[0]


def _empty(X) -> np.ndarray:
    return np.empty((_samples(X), _samples(X), 0))


class ConstantKernel(Kernel):
    """``k(x, y) = constant_value`` (the amplitude sigma_k^2 of thesis §3.1 in a product)."""

    def __init__(self, constant_value: float = 1.0, constant_value_bounds=(1e-5, 1e5)) -> None:
        self.constant_value = constant_value
        self.constant_value_bounds = constant_value_bounds

    @property
    def hyperparameter_constant_value(self) -> Hyperparameter:
        return Hyperparameter.of("constant_value", self.constant_value_bounds)

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        if Y is None:
            Y = X
        elif eval_gradient:
            raise ValueError("Gradient can only be evaluated when Y is None.")
        dtype = np.array(self.constant_value).dtype
        K = np.full((_samples(X), _samples(Y)), self.constant_value, dtype=dtype)
        if not eval_gradient:
            return K
        if self.hyperparameter_constant_value.fixed:
            return K, _empty(X)
        return K, np.full((_samples(X), _samples(X), 1), self.constant_value, dtype=dtype)

    def diag(self, X) -> np.ndarray:
        return np.full(_samples(X), self.constant_value,
                       dtype=np.array(self.constant_value).dtype)

    def __repr__(self) -> str:
        return f"{np.sqrt(self.constant_value):.3g}**2"


class RBF(Kernel):
    """``k(x, y) = exp(-|x - y|^2 / (2 l^2))``, one length scale or one per dimension (ARD)."""

    def __init__(self, length_scale=1.0, length_scale_bounds=(1e-5, 1e5)) -> None:
        self.length_scale = length_scale
        self.length_scale_bounds = length_scale_bounds

    @property
    def anisotropic(self) -> bool:
        return bool(np.iterable(self.length_scale) and len(self.length_scale) > 1)

    @property
    def hyperparameter_length_scale(self) -> Hyperparameter:
        if self.anisotropic:
            return Hyperparameter.of("length_scale", self.length_scale_bounds,
                                     len(self.length_scale))
        return Hyperparameter.of("length_scale", self.length_scale_bounds)

    def _length_scale(self, X: np.ndarray) -> np.ndarray:
        length_scale = np.squeeze(self.length_scale).astype(float)
        if np.ndim(length_scale) > 1:
            raise ValueError("length_scale cannot be of dimension greater than 1")
        if np.ndim(length_scale) == 1 and X.shape[1] != length_scale.shape[0]:
            raise ValueError(f"Anisotropic kernel must have the same number of dimensions as "
                             f"data ({length_scale.shape[0]}!={X.shape[1]})")
        return length_scale

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        X = np.atleast_2d(X)
        length_scale = self._length_scale(X)
        if Y is None:
            dists = pdist(X / length_scale, metric="sqeuclidean")
            K = squareform(np.exp(-0.5 * dists))
            np.fill_diagonal(K, 1)
        else:
            if eval_gradient:
                raise ValueError("Gradient can only be evaluated when Y is None.")
            K = np.exp(-0.5 * cdist(X / length_scale, Y / length_scale, metric="sqeuclidean"))
        if not eval_gradient:
            return K
        if self.hyperparameter_length_scale.fixed:
            return K, _empty(X)
        if not self.anisotropic or length_scale.shape[0] == 1:
            return K, (K * squareform(dists))[:, :, np.newaxis]
        gradient = (X[:, np.newaxis, :] - X[np.newaxis, :, :]) ** 2 / (length_scale ** 2)
        gradient *= K[..., np.newaxis]
        return K, gradient

    def diag(self, X) -> np.ndarray:
        return np.ones(_samples(X))

    def __repr__(self) -> str:
        if self.anisotropic:
            values = ", ".join(f"{value:.3g}" for value in self.length_scale)
            return f"RBF(length_scale=[{values}])"
        return f"RBF(length_scale={np.ravel(self.length_scale)[0]:.3g})"


class WhiteKernel(Kernel):
    """``k(x, y) = noise_level`` if x is y (the same sample), else 0."""

    def __init__(self, noise_level: float = 1.0, noise_level_bounds=(1e-5, 1e5)) -> None:
        self.noise_level = noise_level
        self.noise_level_bounds = noise_level_bounds

    @property
    def hyperparameter_noise_level(self) -> Hyperparameter:
        return Hyperparameter.of("noise_level", self.noise_level_bounds)

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        if Y is not None and eval_gradient:
            raise ValueError("Gradient can only be evaluated when Y is None.")
        if Y is not None:
            return np.zeros((_samples(X), _samples(Y)))
        K = self.noise_level * np.eye(_samples(X))
        if not eval_gradient:
            return K
        if self.hyperparameter_noise_level.fixed:
            return K, _empty(X)
        return K, self.noise_level * np.eye(_samples(X))[:, :, np.newaxis]

    def diag(self, X) -> np.ndarray:
        return np.full(_samples(X), self.noise_level, dtype=np.array(self.noise_level).dtype)

    def __repr__(self) -> str:
        return f"WhiteKernel(noise_level={self.noise_level:.3g})"


class _Operator(Kernel):
    """Two kernels combined; their hyperparameters named ``k1__...`` and ``k2__...``."""

    def __init__(self, k1: Kernel, k2: Kernel) -> None:
        self.k1 = k1
        self.k2 = k2

    @property
    def hyperparameters(self) -> list[Hyperparameter]:
        return [Hyperparameter.of(f"{prefix}__{h.name}", h.bounds, h.n_elements)
                for prefix, kernel in (("k1", self.k1), ("k2", self.k2))
                for h in kernel.hyperparameters]

    @property
    def theta(self) -> np.ndarray:
        return np.append(self.k1.theta, self.k2.theta)

    @theta.setter
    def theta(self, theta) -> None:
        first = self.k1.n_dims
        self.k1.theta = theta[:first]
        self.k2.theta = theta[first:]

    @property
    def bounds(self) -> np.ndarray:
        if self.k1.bounds.size == 0:
            return self.k2.bounds
        if self.k2.bounds.size == 0:
            return self.k1.bounds
        return np.vstack((self.k1.bounds, self.k2.bounds))

    def __eq__(self, other) -> bool:
        if type(self) is not type(other):
            return False
        return ((self.k1 == other.k1 and self.k2 == other.k2)
                or (self.k1 == other.k2 and self.k2 == other.k1))

    __hash__ = None


class Product(_Operator):
    """``k1(x, y) * k2(x, y)``."""

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        if not eval_gradient:
            return self.k1(X, Y) * self.k2(X, Y)
        K1, gradient1 = self.k1(X, Y, eval_gradient=True)
        K2, gradient2 = self.k2(X, Y, eval_gradient=True)
        return K1 * K2, np.dstack((gradient1 * K2[:, :, np.newaxis],
                                   gradient2 * K1[:, :, np.newaxis]))

    def diag(self, X) -> np.ndarray:
        return self.k1.diag(X) * self.k2.diag(X)

    def __repr__(self) -> str:
        return f"{self.k1} * {self.k2}"


class Sum(_Operator):
    """``k1(x, y) + k2(x, y)``."""

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        if not eval_gradient:
            return self.k1(X, Y) + self.k2(X, Y)
        K1, gradient1 = self.k1(X, Y, eval_gradient=True)
        K2, gradient2 = self.k2(X, Y, eval_gradient=True)
        return K1 + K2, np.dstack((gradient1, gradient2))

    def diag(self, X) -> np.ndarray:
        return self.k1.diag(X) + self.k2.diag(X)

    def __repr__(self) -> str:
        return f"{self.k1} + {self.k2}"
