"""Gaussian-process regression of many outputs that share one kernel (thesis §3.1).

Every ProMP weight of every dimension is one GP output; all P = N·D outputs share the kernel and
the noise ``sigma_s^2``, hence one Cholesky factor ``L`` of ``A = K(C, C) + sigma_s^2 I``:

* posterior mean      ``mu(c) = m + k(c, C) A^-1 (W - 1 m^T)``          (thesis §3.1, mu_f(c*))
* posterior variance  ``s^2(c) = k(c, c) - |L^-1 k(C, c)|^2``           (thesis §3.1, Sigma_f(c*))

and the posterior covariance of the whole weight vector is ``s^2(c) I``: one scalar per context.
The model keeps ``Z = L^-1 W`` and ``u = L^-1 1`` so that the mean at any context is
``m + v^T (Z - u m^T)`` with ``v = L^-1 k(C, c)``, the same ``v`` that gives the variance.

Every change of the training data is counted (:attr:`SharedKernelGP.revision`) and logged with
the first row of ``L`` it touched, so that objects holding solves against ``L`` (a
:class:`~teachable.gp.candidates.CandidateSet`) can update only the rows that changed: an append
touches only the new last row, ``remove(i)`` and ``replace(i, ...)`` rows ``i`` onwards (rows
``0..i-1`` of ``L`` and of ``C`` are untouched by them), ``fit`` every row.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING, Literal

import numpy as np

from .._validation import check_noise_scale, check_nonnegative
from ._rows import _RowsAttribute
from .kernels import check_kernel, clone_kernel
from .likelihood import NOISE_BOUNDS, PSEUDO_COUNT_BOUNDS, HyperparameterFit, LikelihoodMixin
from .solver import IncrementalCholesky, NotPositiveDefiniteError

if TYPE_CHECKING:
    from .numpy_kernels import Kernel

__all__ = ["SharedKernelGP", "PriorMean", "HyperparameterFit", "NOISE_BOUNDS",
           "PSEUDO_COUNT_BOUNDS"]

PriorMean = Literal["zero", "mean"]

#: How many changes :meth:`SharedKernelGP.first_changed_row` remembers; a reader that fell
#: further behind must recompute everything.
CHANGE_LOG_LENGTH = 1024


class SharedKernelGP(LikelihoodMixin):
    """GP regression with one kernel shared by P outputs, updated incrementally.

    Parameters
    ----------
    kernel : Kernel, optional
        Covariance function over contexts. Default: the thesis' squared exponential,
        ``ConstantKernel(1.0) * RBF(1.0)``. Never changed: the kernel in use is :attr:`kernel_`.
    noise : float
        Observation noise variance sigma_s^2 added to the diagonal (scikit-learn's ``alpha``);
        the value in use is :attr:`noise_`.
    prior_mean : {"zero", "mean"}
        "zero" is the thesis' prior; "mean" uses the mean of the training outputs (recomputed on
        every change), so far from the data the prediction is the average output.

    Attributes
    ----------
    kernel_ : Kernel
        The kernel in use: a copy of ``kernel`` until :meth:`fit_hyperparameters` or
        :meth:`set_hyperparameters` replaces it (read-only: change it through those).
    noise_ : float
        The sigma_s^2 in use.
    input_scale_ : ndarray, shape (n_context_dims,), or None
        Contexts are divided by it before the kernel sees them (None: not scaled).
    X_ : ndarray, shape (m, n_context_dims)
        Training inputs (read-only; None before any).
    noise_scale_ : ndarray, shape (m,)
        Each point's multiplier of sigma_s^2: point i has noise ``noise_ * noise_scale_[i]``
        (1 for all unless given; read-only; None before any).
    Y_ : ndarray, shape (m, P)
        Training outputs (read-only; None before any).
    """

    def __init__(self, kernel: Kernel | None = None, noise: float = 1e-4,
                 prior_mean: PriorMean = "zero") -> None:
        self.kernel = check_kernel(kernel)
        self.noise = check_nonnegative(noise, "noise")
        if prior_mean not in ("zero", "mean"):
            raise ValueError(f"Expected prior_mean 'zero' or 'mean', got {prior_mean!r}")
        self.prior_mean = prior_mean
        self._kernel = clone_kernel(self.kernel)
        self._noise = self.noise
        self._input_scale: np.ndarray | None = None
        self._solver = IncrementalCholesky()
        self.X_ = self.Y_ = self._Z = self._u = self.noise_scale_ = None
        # Change log: (revision, first row of L and C that the change may have altered).
        self._revision = 0
        self._changes: deque[tuple[int, int]] = deque(maxlen=CHANGE_LOG_LENGTH)
        # Z^T Z, Z^T u, u^T u for the scatter Y_c^T A^-1 Y_c (valid at revision _scatter_at).
        self._scatter_terms: tuple[np.ndarray, np.ndarray, float] | None = None
        self._scatter_at = -1

    @property
    def kernel_(self) -> Kernel:
        return self._kernel

    @property
    def noise_(self) -> float:
        return self._noise

    @property
    def input_scale_(self) -> np.ndarray | None:
        return self._input_scale

    def set_hyperparameters(self, kernel: Kernel | None = None, noise: float | None = None,
                            input_scale: np.ndarray | None | bool = False) -> None:
        """Use other hyperparameters (the kernel, sigma_s^2, the context scale) and refactor.

        Parameters
        ----------
        kernel : Kernel, optional
            The new :attr:`kernel_` (copied); default: keep it.
        noise : float, optional
            The new :attr:`noise_`; default: keep it.
        input_scale : ndarray of shape (n_context_dims,), or None
            The new :attr:`input_scale_` (None: unscaled); default (False): keep it.

        Raises
        ------
        ValueError
            For a kernel or a noise the constructor refuses; nothing is changed then.
        NotPositiveDefiniteError
            If the new kernel matrix is not positive definite; nothing is changed then.
        """
        old = (self._kernel, self._noise, self._input_scale)
        kernel = None if kernel is None else clone_kernel(check_kernel(kernel))
        noise = None if noise is None else check_nonnegative(noise, "noise")
        if kernel is not None:
            self._kernel = kernel
        if noise is not None:
            self._noise = noise
        if input_scale is not False:
            self._input_scale = (None if input_scale is None
                                 else np.array(input_scale, dtype=float))
        if self.X_ is None:
            self._record_change(0)
            return
        try:
            self.fit(self.X_, self.Y_, self.noise_scale_)
        except NotPositiveDefiniteError:
            self._kernel, self._noise, self._input_scale = old
            raise

    def kernel_matrix(self, X1: np.ndarray, X2: np.ndarray | None = None, **kwargs):
        """``k(X1, X2)`` of the kernel in use on scaled contexts, shape (K1, K2)."""
        if self._input_scale is not None:
            X1 = X1 / self._input_scale
            X2 = None if X2 is None else X2 / self._input_scale
        return self._kernel(X1, X2, **kwargs)

    def kernel_diag(self, X: np.ndarray) -> np.ndarray:
        """``k(x, x)`` of each context, shape (K,)."""
        if self._input_scale is not None:
            X = X / self._input_scale
        return self._kernel.diag(X)

    # ------------------------------------------------------------------ state
    # Training inputs and outputs and the solves Z = L^-1 Y (m, P), u = L^-1 1 (m,), kept in
    # growing row buffers so that an append copies one row, not the whole arrays.
    X_ = _RowsAttribute()
    Y_ = _RowsAttribute()
    noise_scale_ = _RowsAttribute()
    _Z = _RowsAttribute()
    _u = _RowsAttribute()

    @property
    def n_samples(self) -> int:
        """Number of training points m."""
        return 0 if self.X_ is None else self.X_.shape[0]

    @property
    def factor(self) -> np.ndarray:
        """The Cholesky factor L of ``K(C, C) + noise I``, shape (m, m)."""
        return self._solver.factor

    @property
    def revision(self) -> int:
        """Counter incremented by every successful change (fit, add, remove, replace)."""
        return self._revision

    def first_changed_row(self, since: int) -> int | None:
        """The first row of ``L`` (and of ``X_``) that may differ from revision ``since``.

        Rows ``0 .. i-1`` of the factor and of the training inputs are the same now as at
        revision ``since``; rows ``i`` onwards may have changed, been added or been removed.

        Parameters
        ----------
        since : int
            A value of :attr:`revision` read earlier.

        Returns
        -------
        first_row : int or None
            ``n_samples`` (or more) if the factor is unchanged (e.g. only outputs changed),
            or None if the log no longer reaches back to ``since`` (recompute everything).
        """
        if since == self._revision:
            return self.n_samples
        if since > self._revision or not self._changes or self._changes[0][0] > since + 1:
            return None
        # The log is in revision order: walk back from the newest change only as far as needed.
        first = None
        for revision, row in reversed(self._changes):
            if revision <= since:
                break
            first = row if first is None else min(first, row)
        return first

    def _record_change(self, first_row: int) -> None:
        self._revision += 1
        self._changes.append((self._revision, int(first_row)))

    def _diagonal(self, x: np.ndarray, noise_scale: float = 1.0) -> np.ndarray:
        return self.kernel_diag(x) + self._noise * noise_scale

    def centred_outputs(self) -> np.ndarray:
        """``Y_c``: the training outputs minus the prior mean, shape (m, P)."""
        return self.Y_ - self.mean_vector()[None, :]

    def mean_vector(self) -> np.ndarray | None:
        """The prior mean m of the outputs, shape (P,), or None while unknown."""
        if self.Y_ is None:
            return None
        if self.prior_mean == "mean":
            return self.Y_.mean(axis=0)
        return np.zeros(self.Y_.shape[1])

    def _check_point(self, x: np.ndarray, y: np.ndarray) -> None:
        if self.X_ is not None:
            if x.shape != (self.X_.shape[1],):
                raise ValueError(f"Expected context with shape ({self.X_.shape[1]},), "
                                 f"got {x.shape}")
            if y.shape != (self.Y_.shape[1],):
                raise ValueError(f"Expected outputs with shape ({self.Y_.shape[1]},), "
                                 f"got {y.shape}")

    def _refresh_solves(self) -> None:
        """Recompute ``Z = L^-1 Y`` and ``u = L^-1 1`` (O(m^2 P)), after a remove/insert."""
        if self.n_samples == 0:
            self._Z = self._u = None
            return
        self._Z = self._solver.solve_lower(self.Y_)
        self._u = self._solver.solve_lower(np.ones(self.n_samples))

    # ------------------------------------------------------------------ fitting
    def fit(self, X: np.ndarray, Y: np.ndarray,
            noise_scale: np.ndarray | None = None) -> SharedKernelGP:
        """Fit to all data at once (a fresh O(m^3) factorisation).

        Parameters
        ----------
        X : ndarray, shape (m, n_context_dims)
        Y : ndarray, shape (m, P)
        noise_scale : ndarray, shape (m,), optional
            Each point's multiplier of sigma_s^2 (default: all 1).
        """
        X = np.array(X, dtype=float)
        Y = np.array(Y, dtype=float)
        if X.ndim != 2 or Y.ndim != 2 or X.shape[0] != Y.shape[0]:
            raise ValueError(f"Expected X (m, n_context_dims) and Y (m, P) with the same m, "
                             f"got {X.shape} and {Y.shape}")
        scale = (np.ones(X.shape[0]) if noise_scale is None
                 else np.array(noise_scale, dtype=float))
        if scale.shape != (X.shape[0],) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise ValueError(f"Expected noise_scale with shape ({X.shape[0]},) of positive "
                             f"numbers, got {scale.shape}")
        if X.shape[0] == 0:
            self.X_ = self.Y_ = self._Z = self._u = self.noise_scale_ = None
            self._solver = IncrementalCholesky()
            self._record_change(0)
            return self
        matrix = self.kernel_matrix(X) + self._noise * np.diag(scale)
        solver = IncrementalCholesky()
        solver.reset(matrix)
        self._solver, self.X_, self.Y_, self.noise_scale_ = solver, X, Y, scale
        self._refresh_solves()
        self._record_change(0)
        return self

    def add(self, x: np.ndarray, y: np.ndarray, factor_row: np.ndarray | None = None,
            noise_scale: float = 1.0) -> None:
        """Append one training point in O(m^2 + m P) (O(m P) with ``factor_row``).

        Parameters
        ----------
        x : ndarray, shape (n_context_dims,)
        y : ndarray, shape (P,)
        factor_row : ndarray, shape (m,), optional
            ``L^-1 k(C, x)`` when the caller already holds it: a
            :class:`~teachable.gp.candidates.CandidateSet` does for each of its candidates, so a
            demonstration at a requested candidate skips the O(m^2) triangular solve.
        noise_scale : float
            This point's multiplier of sigma_s^2 (> 0): e.g. larger for a self-explored
            sample than for a human demonstration, so that it counts for less. Only the new
            diagonal entry changes: still O(m^2).

        Raises
        ------
        NotPositiveDefiniteError
            If the enlarged kernel matrix is not positive definite; the model is then unchanged.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self._check_point(x, y)
        noise_scale = check_noise_scale(noise_scale)
        if self.X_ is None:
            self.fit(x[None, :], y[None, :], np.array([noise_scale]))
            return
        column = None if factor_row is not None else self.kernel_matrix(self.X_, x[None, :])[:, 0]
        row, pivot = self._solver.append(
            column, float(self._diagonal(x[None, :], noise_scale)[0]), row=factor_row)
        # Forward substitution gains one row: z_new = (y - l^T Z) / d.
        z_new, u_new = (y - row @ self._Z) / pivot, (1.0 - row @ self._u) / pivot
        self._Z_rows.append(z_new)
        self._u_rows.append(u_new)
        self._X_rows.append(x)
        self._Y_rows.append(y)
        self._noise_scale_rows.append(noise_scale)
        current = self._scatter_at == self._revision
        self._record_change(self.n_samples - 1)   # only the new last row of L
        if current:
            ZZ, Zu, uu = self._scatter_terms
            self._scatter_terms = (ZZ + np.outer(z_new, z_new), Zu + z_new * u_new,
                                   uu + u_new * u_new)
            self._scatter_at = self._revision

    def remove(self, index: int) -> None:
        """Delete training point ``index`` (O(m^2) factor update, O(m^2 P) re-solve; the last
        point, e.g. an undo, in O(m P): the other rows of L, Z and u stay as they are)."""
        last = index == self.n_samples - 1
        current = last and self._scatter_at == self._revision and self.n_samples > 1
        if current:   # Z^T Z, Z^T u, u^T u lose the last row's terms: O(P^2)
            z, u = self._Z[-1], self._u[-1]
            ZZ, Zu, uu = self._scatter_terms
            self._scatter_terms = (ZZ - np.outer(z, z), Zu - z * u, uu - u * u)
        self._solver.remove(index)
        self.X_ = np.delete(self.X_, index, axis=0)
        self.Y_ = np.delete(self.Y_, index, axis=0)
        self.noise_scale_ = np.delete(self.noise_scale_, index)
        if self.n_samples == 0:
            self.X_ = self.Y_ = self.noise_scale_ = None
        if last and self.X_ is not None:
            # Forward substitution row by row: rows 0..m-2 of Z = L^-1 Y and u do not depend
            # on the last point.
            self._Z, self._u = self._Z[:-1], self._u[:-1]
        else:
            self._refresh_solves()
        self._record_change(index)   # rows >= index of L moved up and were updated
        if current:
            self._scatter_at = self._revision

    def replace(self, index: int, x: np.ndarray | None, y: np.ndarray,
                noise_scale: float | None = None) -> None:
        """Replace training point ``index``; with the same input (and noise scale) only the
        outputs change and the factor is kept, otherwise the point is removed and re-inserted
        at ``index`` (O(m^2)). ``noise_scale`` None keeps the point's own."""
        y = np.asarray(y, dtype=float)
        x = self.X_[index] if x is None else np.asarray(x, dtype=float)
        self._check_point(x, y)
        old_scale = float(self.noise_scale_[index])
        noise_scale = old_scale if noise_scale is None else check_noise_scale(noise_scale)
        if np.array_equal(x, self.X_[index]) and noise_scale == old_scale:
            Y = self.Y_.copy()
            Y[index] = y
            self.Y_ = Y
            self._refresh_solves()
            self._record_change(self.n_samples)   # the factor is unchanged
            return
        X_rest = np.delete(self.X_, index, axis=0)
        column = np.empty(self.n_samples)
        column[np.arange(self.n_samples) != index] = self.kernel_matrix(X_rest, x[None, :])[:, 0]
        column[index] = self._diagonal(x[None, :], noise_scale)[0]
        backup = self._solver.copy()
        self._solver.remove(index)
        try:
            self._solver.insert(index, column)
        except NotPositiveDefiniteError:
            self._solver = backup
            raise
        X = self.X_.copy()
        X[index] = x
        Y = self.Y_.copy()
        Y[index] = y
        scales = self.noise_scale_.copy()
        scales[index] = noise_scale
        self.X_, self.Y_, self.noise_scale_ = X, Y, scales
        self._refresh_solves()
        self._record_change(index)   # rows >= index of L were downdated / replaced

    # ------------------------------------------------------------------ prediction
    def solve_against(self, X: np.ndarray) -> np.ndarray:
        """``V = L^-1 K(C, X)``, shape (m, K): the triangular solves a prediction needs."""
        if self.n_samples == 0:
            return np.zeros((0, X.shape[0]))
        return self._solver.solve_lower(self.kernel_matrix(self.X_, X))

    def predict(self, X: np.ndarray, return_mean: bool = True,
                n_outputs: int = 1) -> tuple[np.ndarray | None, np.ndarray]:
        """Posterior mean and variance at contexts ``X``.

        Parameters
        ----------
        X : ndarray, shape (K, n_context_dims)
        return_mean : bool
            If False skip the mean (variance-only scoring of many candidates).
        n_outputs : int
            Number of outputs of the prior prediction when there is no data yet.

        Returns
        -------
        mean : ndarray, shape (K, P), or None if ``return_mean`` is False
        variance : ndarray, shape (K,)
            ``s^2``, the same for every output; clipped at zero against round-off.
        """
        X = np.asarray(X, dtype=float)
        prior_variance = self.kernel_diag(X)
        if self.n_samples == 0:
            mean = np.zeros((X.shape[0], n_outputs)) if return_mean else None
            return mean, np.maximum(prior_variance, 0.0)
        V = self.solve_against(X)
        variance = np.maximum(prior_variance - np.einsum("mk,mk->k", V, V), 0.0)
        mean = self.mean_from_solves(V) if return_mean else None
        return mean, variance

    def mean_from_solves(self, V: np.ndarray) -> np.ndarray:
        """Posterior mean from ``V = L^-1 K(C, X)``, shape (K, P)."""
        m = self.mean_vector()
        if self.prior_mean == "zero":
            return V.T @ self._Z
        return m[None, :] + V.T @ (self._Z - np.outer(self._u, m))

    def posterior_covariance(self, X1: np.ndarray, X2: np.ndarray) -> np.ndarray:
        """Posterior covariance ``k(X1, X2) - V1^T V2`` of one output, shape (K1, K2)."""
        X1 = np.asarray(X1, dtype=float)
        X2 = np.asarray(X2, dtype=float)
        prior = self.kernel_matrix(X1, X2)
        if self.n_samples == 0:
            return prior
        return prior - self.solve_against(X1).T @ self.solve_against(X2)

    def residual_scatter(self) -> np.ndarray:
        """``S = Y_c^T A^-1 Y_c``, shape (P, P), with ``Y_c`` the outputs minus the prior mean:
        the statistic of the learned weight covariance (:mod:`.coregionalization`).

        Kept up to date by appends and by removing the last point in O(P^2) (``Z^T Z``,
        ``Z^T u`` and ``u^T u`` gain or lose one term); any other change recomputes them in
        O(m P^2).
        """
        if self.n_samples == 0:
            raise ValueError("the residual scatter needs data: add a demonstration first")
        if self._scatter_at != self._revision:
            self._scatter_terms = (self._Z.T @ self._Z, self._Z.T @ self._u,
                                   float(self._u @ self._u))
            self._scatter_at = self._revision
        ZZ, Zu, uu = self._scatter_terms
        if self.prior_mean == "zero":
            return ZZ.copy()
        m = self.mean_vector()
        return ZZ - np.outer(Zu, m) - np.outer(m, Zu) + uu * np.outer(m, m)
