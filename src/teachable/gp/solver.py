"""An incrementally maintained Cholesky factor of a kernel matrix.

The factor ``L`` of ``A = K(C, C) + noise I`` (``L L^T = A``, lower triangular) is kept under
appending, inserting and removing one training point, each in O(m^2) instead of the O(m^3) of a
fresh factorisation:

* append: a new last row ``[l^T, d]`` with ``l = L^-1 a``, ``d = sqrt(a_mm - l^T l)``;
* remove row/column i: the trailing block becomes ``chol(L33 L33^T + l32 l32^T)``, a rank-one
  *update* (always stable);
* insert at i: ``l21 = L11^-1 a_1``, ``d = sqrt(a_ii - |l21|^2)``, ``l32 = (a_3 - L31 l21) / d``,
  trailing block ``chol(L33 L33^T - l32 l32^T)``, a rank-one *downdate*.

The storage grows geometrically so that appends do not copy the whole factor each time.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

__all__ = ["IncrementalCholesky", "NotPositiveDefiniteError", "cholesky_rank_one"]

#: A pivot ``d^2`` below this fraction of its diagonal entry means the matrix is not (numerically)
#: positive definite.
PIVOT_TOLERANCE = 1e-12


class NotPositiveDefiniteError(np.linalg.LinAlgError):
    """The kernel matrix plus noise is not positive definite (a ``ValueError`` too)."""


def cholesky_rank_one(factor: np.ndarray, vector: np.ndarray, sign: float) -> None:
    """In place: turn ``factor`` (lower, L L^T = A) into the factor of ``A + sign * x x^T``.

    Parameters
    ----------
    factor : ndarray, shape (n, n)
        Lower-triangular factor, overwritten.
    vector : ndarray, shape (n,)
        The vector x, overwritten.
    sign : {+1.0, -1.0}
        Update or downdate.

    Raises
    ------
    NotPositiveDefiniteError
        If a downdate would leave a non-positive pivot.
    """
    n = factor.shape[0]
    for k in range(n):
        diagonal = factor[k, k]
        squared = diagonal * diagonal + sign * vector[k] * vector[k]
        if squared <= PIVOT_TOLERANCE * diagonal * diagonal:
            raise NotPositiveDefiniteError(
                "the kernel matrix is not positive definite after this change: "
                "increase `noise` (the contexts may be duplicates)")
        r = np.sqrt(squared)
        c = r / diagonal
        s = vector[k] / diagonal
        factor[k, k] = r
        if k + 1 < n:
            column = factor[k + 1:, k]
            column += sign * s * vector[k + 1:]
            column /= c
            vector[k + 1:] *= c
            vector[k + 1:] -= s * column


class IncrementalCholesky:
    """Cholesky factor of a symmetric positive definite matrix under row/column edits.

    The matrix itself is never stored; each edit receives the entries it needs.

    Attributes
    ----------
    size : int
        Current dimension m.
    """

    def __init__(self, capacity: int = 16) -> None:
        self._storage = np.zeros((max(capacity, 1), max(capacity, 1)))
        self.size = 0
        self._contiguous: np.ndarray | None = None   # contiguous copy of L for the solves

    def _edited(self) -> None:
        self._contiguous = None

    def _solve_factor(self) -> np.ndarray:
        """L as a contiguous array. The leading block of the oversized storage is a strided
        view that LAPACK would copy on every solve (O(m^2) each time); the copy is made once
        per edit instead."""
        if self._contiguous is None or self._contiguous.shape[0] != self.size:
            self._contiguous = np.ascontiguousarray(self._storage[: self.size, : self.size])
        return self._contiguous

    @property
    def factor(self) -> np.ndarray:
        """The lower-triangular factor L, shape (m, m) (a read-only view)."""
        view = self._storage[: self.size, : self.size]
        view.flags.writeable = False
        return view

    def _reserve(self, size: int) -> None:
        capacity = self._storage.shape[0]
        if size <= capacity:
            return
        new = np.zeros((max(size, 2 * capacity),) * 2)
        new[: self.size, : self.size] = self._storage[: self.size, : self.size]
        self._storage = new

    def solve_lower(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``L^-1 rhs`` for rhs of shape (m,) or (m, k)."""
        if self.size == 0:
            return np.zeros_like(rhs, dtype=float)
        return solve_triangular(self._solve_factor(), rhs, lower=True, check_finite=False)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``A^-1 rhs = L^-T L^-1 rhs``."""
        if self.size == 0:
            return np.zeros_like(rhs, dtype=float)
        half = self.solve_lower(rhs)
        return solve_triangular(self._solve_factor(), half, lower=True, trans="T",
                                check_finite=False)

    def log_determinant(self) -> float:
        """``log |A| = 2 sum log diag L``."""
        return float(2.0 * np.sum(np.log(np.diag(self._storage[: self.size, : self.size]))))

    def append(self, column: np.ndarray, diagonal: float,
               row: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Add a last row/column ``[column; diagonal]`` to the matrix, O(m^2) (O(m) with
        ``row``).

        Parameters
        ----------
        column : ndarray, shape (m,)
            New off-diagonal entries ``A[:m, m]``.
        diagonal : float
            New diagonal entry ``A[m, m]``.
        row : ndarray, shape (m,), optional
            ``L^-1 column`` if the caller already holds it (e.g. a candidate set's solves for
            this point); skips the triangular solve.

        Returns
        -------
        row : ndarray, shape (m,)
            The new factor row ``l = L^-1 column``.
        pivot : float
            The new diagonal entry ``d`` of L.
        """
        m = self.size
        if row is None:
            row = self.solve_lower(np.asarray(column, dtype=float))
        else:
            row = np.array(row, dtype=float)
            if row.shape != (m,):
                raise ValueError(f"Expected row with shape ({m},), got {row.shape}")
        squared = diagonal - float(row @ row)
        if not squared > PIVOT_TOLERANCE * abs(diagonal):
            raise NotPositiveDefiniteError(
                f"the kernel matrix is not positive definite with this point (pivot "
                f"{squared:.3g}): increase `noise` (is the context a duplicate?)")
        pivot = float(np.sqrt(squared))
        self._reserve(m + 1)
        # Everything outside the leading size x size block is zero (every edit keeps it so),
        # so the new column above the diagonal already is.
        self._storage[m, :m] = row
        self._storage[m, m] = pivot
        self.size = m + 1
        self._edited()
        return row, pivot

    def remove(self, index: int) -> None:
        """Delete row and column ``index`` of the matrix, O(m^2) (a rank-one update)."""
        m = self.size
        if not 0 <= index < m:
            raise IndexError(f"Expected index in [0, {m}), got {index}")
        storage = self._storage
        tail_column = storage[index + 1: m, index].copy()
        trailing = storage[index + 1: m, index + 1: m].copy()
        if tail_column.size:
            cholesky_rank_one(trailing, tail_column, +1.0)
        # Shift rows/columns after `index` one place up/left.
        storage[index: m - 1, :index] = storage[index + 1: m, :index]
        storage[index: m - 1, index: m - 1] = trailing
        storage[:m, m - 1] = 0.0
        storage[m - 1, :m] = 0.0
        # Restore the zero upper triangle of the moved block.
        storage[index: m - 1, index: m - 1] = np.tril(storage[index: m - 1, index: m - 1])
        self.size = m - 1
        self._edited()

    def insert(self, index: int, column: np.ndarray) -> None:
        """Insert a row/column at position ``index``, O(m^2) (a rank-one downdate).

        Parameters
        ----------
        index : int
            Position of the new row in the enlarged matrix, 0 <= index <= m.
        column : ndarray, shape (m + 1,)
            The new row/column of the enlarged matrix, including its diagonal entry at ``index``.
        """
        m = self.size
        if not 0 <= index <= m:
            raise IndexError(f"Expected index in [0, {m}], got {index}")
        column = np.asarray(column, dtype=float)
        if index == m:
            self.append(column[:m], float(column[m]))
            return
        storage = self._storage
        head = storage[:index, :index]
        l21 = (solve_triangular(head, column[:index], lower=True, check_finite=False)
               if index else np.zeros(0))
        squared = float(column[index] - l21 @ l21)
        if not squared > PIVOT_TOLERANCE * abs(column[index]):
            raise NotPositiveDefiniteError(
                f"the kernel matrix is not positive definite with this point (pivot "
                f"{squared:.3g}): increase `noise` (is the context a duplicate?)")
        pivot = np.sqrt(squared)
        l31 = storage[index:m, :index]
        l32 = (column[index + 1:] - l31 @ l21) / pivot
        trailing = storage[index:m, index:m].copy()
        cholesky_rank_one(trailing, l32.copy(), -1.0)  # raises before anything is modified
        self._reserve(m + 1)
        storage = self._storage
        storage[index + 1: m + 1, : index] = storage[index:m, :index].copy()
        storage[index + 1: m + 1, index + 1: m + 1] = trailing
        storage[index, :index] = l21
        storage[index, index] = pivot
        storage[index, index + 1:] = 0.0
        storage[:index + 1, index + 1: m + 1] = 0.0
        storage[index + 1: m + 1, index] = l32
        self.size = m + 1
        self._edited()

    def copy(self) -> IncrementalCholesky:
        """An independent copy (used to roll back an edit that failed)."""
        other = IncrementalCholesky(1)
        other._storage = self._storage.copy()
        other.size = self.size
        other._contiguous = None
        return other

    def reset(self, matrix: np.ndarray) -> None:
        """Replace the factor with a fresh factorisation of ``matrix`` (O(m^3))."""
        matrix = np.asarray(matrix, dtype=float)
        try:
            factor = np.linalg.cholesky(matrix)
        except np.linalg.LinAlgError:
            raise NotPositiveDefiniteError(
                "the kernel matrix is not positive definite: increase `noise`, or check that "
                "the kernel is a valid covariance function") from None
        self._storage = np.zeros((max(16, matrix.shape[0]),) * 2)
        self._storage[: len(matrix), : len(matrix)] = factor
        self.size = len(matrix)
        self._contiguous = factor
