"""A fixed set of candidate contexts whose solves are updated, not recomputed (thesis §3.1).

An active-request iteration scores K candidate contexts X*, asks for a demonstration at the best
one and adds it. Everything the scores need is the matrix of triangular solves

    V = L^-1 K(C, X*),   shape (m, K),      s_i^2 = k(x_i, x_i) - |v_i|^2   (v_i: column i of V)

with ``L`` the Cholesky factor of ``K(C, C) + sigma_s^2 I`` held by the
:class:`~teachable.gp.regressor.SharedKernelGP`. :class:`CandidateSet` keeps ``V`` and ``s^2``
between iterations and updates them from the GP's change log (:attr:`SharedKernelGP.revision`,
:meth:`SharedKernelGP.first_changed_row`):

* **append** (``gp.add``): the factor gains the row ``[l^T, d]``, so forward substitution gains
  one row of V, ``V_new = (k(c_new, X*) - l^T V) / d``, and every variance drops by its square,
  ``s_i^2 <- s_i^2 - V_new,i^2``: O(K m) instead of the O(K m^2) of fresh solves;
* **remove the last point** (an undo): V loses its last row and every variance gets back its
  square, O(K);
* **remove(i)** / **replace(i, ...)**: rows ``0 .. i-1`` of ``L`` and of ``C`` are unchanged, so
  rows ``0 .. i-1`` of V are kept and rows ``i .. m-1`` are rebuilt by continuing the forward
  substitution, ``V[i:] = L[i:, i:]^-1 (K(C[i:], X*) - L[i:, :i] V[:i])``: O(K m (m - i));
  a replace that keeps the context (only the outputs change) leaves V as it is;
* **fit**, a changed kernel or noise, or a log that no longer reaches back: everything is rebuilt.

The results are exact (the same solves, not an approximation): they equal a fresh prediction to
round-off. With the posterior covariance ``cov(i, j) = k(x_i, x_j) - v_i^T v_j`` the set also
gives, in closed form, the variance after a *hypothetical* demonstration at candidate j,

    s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2),

(the new row of V would be ``cov(j, .) / d`` with ``d^2 = s_j^2 + sigma_s^2``), and the integrated
variance reduction ``sum_i cov(i, j)^2 / (s_j^2 + sigma_s^2)`` of every candidate j.

Memory: the persistent state is V (m x K, plus at most max(16, m/4) spare rows for appends),
s^2 and the prior variances (K each) and the candidates (K x n_context_dims): O(K m), besides
the GP's own O(m^2) factor. Every temporary is bounded: rebuilds hold ``(m - i) x chunk_size``,
the variance reduction ``K x max(1, chunk_size^2 // K)``, scoring at most ``16384 x T`` (the
skill's score ``4096 x L``, L <= T the distinct basis norms). No K x T x T array is ever formed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import solve_triangular

from .._validation import check_context, check_contexts, check_index, check_int
from .regressor import SharedKernelGP

__all__ = ["CandidateSet"]

#: Most candidates handed to one call of ``uncertainty_from_variance``: a score that builds
#: (k, T) temporaries then holds at most 16384 x T floats (6.25 MiB at T = 50). The skill's own
#: score (:func:`teachable.promp.mean_step_std`) works in blocks of its own, with one reused
#: buffer of at most :data:`teachable.promp.SCORE_BUFFER` entries.
SCORE_CHUNK = 16384


class CandidateSet:
    """Posterior variances (and means) of a fixed set of candidate contexts, kept up to date.

    Parameters
    ----------
    gp : SharedKernelGP
        The model; the set follows its changes (it never modifies it).
    candidates : array-like, shape (K, n_context_dims)
        The candidate contexts X* (copied).
    uncertainty_from_variance : callable, optional
        Maps ``s^2`` of shape (k,) to a score of shape (k,), e.g.
        :meth:`teachable.Skill.uncertainty_from_weight_variance`; needed by :meth:`uncertainty`.
    chunk_size : int
        Candidates per block of every loop over candidates; bounds the temporaries (see the
        module notes).

    Notes
    -----
    Every public method first calls :meth:`sync`, so the answers always belong to the GP's
    current state. Costs per change of the GP (K candidates, m training points): append
    O(K m); remove of the last point O(K); remove / replace of point i O(K m (m - i));
    output-only replace O(1); refit O(K m^2).

    Examples
    --------
    >>> import numpy as np
    >>> from teachable.gp import SharedKernelGP
    >>> from teachable.gp.candidates import CandidateSet
    >>> rng = np.random.default_rng(0)
    >>> gp = SharedKernelGP(noise=1e-3).fit(rng.uniform(size=(5, 2)), rng.normal(size=(5, 3)))
    >>> candidates = CandidateSet(gp, rng.uniform(size=(100, 2)))
    >>> j = int(np.argmax(candidates.variance()))
    >>> gp.add(candidates.candidates[j], np.zeros(3))
    >>> candidates.sync()   # one new row of V: O(K m)
    1
    """

    def __init__(self, gp: SharedKernelGP, candidates,
                 uncertainty_from_variance: Callable[[np.ndarray], np.ndarray] | None = None,
                 *, chunk_size: int = 2048) -> None:
        if not isinstance(gp, SharedKernelGP):
            raise ValueError(f"Expected gp to be a SharedKernelGP, got {type(gp).__name__}")
        n_context_dims = None if gp.X_ is None else gp.X_.shape[1]
        self._X = check_contexts(candidates, n_context_dims, name="candidates")
        self._X.flags.writeable = False
        if uncertainty_from_variance is not None and not callable(uncertainty_from_variance):
            raise ValueError("Expected uncertainty_from_variance to be callable, got "
                             f"{type(uncertainty_from_variance).__name__}")
        self._score = uncertainty_from_variance
        self.chunk_size = check_int(chunk_size, "chunk_size", 1)
        self.gp = gp
        K = self._X.shape[0]
        self._storage = np.zeros((0, K))    # rows 0..m-1 hold V = L^-1 K(C, X*)
        self._m = 0
        self._prior = np.zeros(K)           # k(x_i, x_i)
        self._s2 = np.zeros(K)              # k(x_i, x_i) - |v_i|^2, not clipped
        self._revision: int | None = None   # GP revision V belongs to (None: never synced)
        self._index: dict[bytes, int] | None = None   # candidate bytes -> index, built lazily
        self._fingerprint: tuple | None = None
        self.sync()

    # ------------------------------------------------------------------ state
    @property
    def candidates(self) -> np.ndarray:
        """The candidate contexts X*, shape (K, n_context_dims) (read-only)."""
        return self._X

    @property
    def n_candidates(self) -> int:
        """K."""
        return self._X.shape[0]

    def __len__(self) -> int:
        return self._X.shape[0]

    @property
    def solves(self) -> np.ndarray:
        """``V = L^-1 K(C, X*)``, shape (m, K): a read-only view, valid until the next change."""
        self.sync()
        view = self._storage[: self._m]
        view.flags.writeable = False
        return view

    def index_of(self, context) -> int | None:
        """Index of the candidate equal to ``context`` (exactly), or None.

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)
            Finite numbers, as many as each candidate has.

        Raises
        ------
        ValueError
            For a context that is not finite numbers of the candidates' shape.
        """
        context = check_context(context)
        if context.shape != self._X.shape[1:]:
            raise ValueError(f"Expected context with shape {self._X.shape[1:]} like the "
                             f"candidates, got {context.shape}")
        if self._index is None:
            self._index = {row.tobytes(): i for i, row in enumerate(self._X)}
        return self._index.get(context.tobytes())

    def factor_row(self, index: int) -> np.ndarray:
        """``L^-1 k(C, x_index)``, shape (m,): the new factor row a training point at candidate
        ``index`` would get (pass it to :meth:`SharedKernelGP.add` to skip the solve)."""
        index = check_index(index, self.n_candidates)
        self.sync()
        return self._storage[: self._m, index].copy()

    @property
    def nbytes(self) -> int:
        """Bytes held between iterations (V with its spare rows, the K-vectors, X*)."""
        return int(self._storage.nbytes + self._prior.nbytes + self._s2.nbytes + self._X.nbytes)

    def __repr__(self) -> str:
        return (f"CandidateSet(n_candidates={self.n_candidates}, n_samples={self._m}, "
                f"chunk_size={self.chunk_size})")

    # ------------------------------------------------------------------ keeping up with the GP
    def _current_fingerprint(self) -> tuple:
        # The hyperparameters in use change only through SharedKernelGP.set_hyperparameters,
        # which refactors (a change of every row); the objects identify them cheaply.
        gp = self.gp
        return (id(gp.kernel_), gp.noise_, id(gp.input_scale_))

    def sync(self) -> int:
        """Bring V and s^2 up to date with the GP.

        Returns
        -------
        n_rows : int
            Rows of V recomputed: 0 if nothing changed, 1 after one ``add`` (O(K m)),
            ``m - i`` after a ``remove(i)`` or ``replace(i, ...)``, m after a refit.
        """
        gp = self.gp
        fingerprint = self._current_fingerprint()
        if self._revision == gp.revision and fingerprint == self._fingerprint:
            return 0
        m = gp.n_samples
        if m and gp.X_.shape[1] != self._X.shape[1]:
            raise ValueError(f"Expected candidates with shape (n_candidates, {gp.X_.shape[1]}) "
                             f"like the GP's contexts, got {self._X.shape}")
        first = None
        if self._revision is not None and fingerprint == self._fingerprint:
            first = gp.first_changed_row(self._revision)
        if first is None:           # never synced, hyperparameters changed, or log too short
            first, self._m = 0, 0
            self._prior = gp.kernel_diag(self._X)
            self._s2 = self._prior.copy()
        old_m = self._m
        first = min(first, old_m, m)
        self._reserve(m)
        if first == old_m:
            # Appends only: rows old_m..m-1 are new, s_i^2 drops by their squares.
            if m - first == 1:
                self._append_row(first)
            elif m > first:
                self._rebuild_rows(first, m)
                new = self._storage[first:m]
                self._s2 -= np.einsum("mk,mk->k", new, new)
        elif first == m:
            # Only the last rows went away (an undo): the rows kept are exact, and s^2 gets
            # back what those rows had taken, O(K (old_m - m)).
            gone = self._storage[m:old_m]
            if m:
                self._s2 += np.einsum("mk,mk->k", gone, gone)
            else:
                self._s2 = self._prior.copy()
        else:
            # Rows first..old_m-1 changed or went away: rebuild first..m-1, recompute s^2.
            if m > first:
                self._rebuild_rows(first, m)
            V = self._storage[:m]
            self._s2 = self._prior - np.einsum("mk,mk->k", V, V)
        self._m = m
        self._revision, self._fingerprint = gp.revision, fingerprint
        return m - first

    def _reserve(self, m: int) -> None:
        """Room for m rows of V, with spare rows (12.5 %, at least 16) for later appends, and
        growth by at least 25 % so that appends stay amortised O(K)."""
        capacity = self._storage.shape[0]
        if m <= capacity:
            return
        rows = max(m + max(16, m // 8), capacity + capacity // 4)
        new = np.empty((rows, self.n_candidates))
        new[: self._m] = self._storage[: self._m]
        self._storage = new

    def _append_row(self, row: int) -> None:
        # Forward substitution gains one row: V[m] = (k(c_new, X*) - l^T V) / d, where [l^T, d]
        # is the new last row of L; then s_i^2 <- s_i^2 - V[m, i]^2 (thesis §3.1, Sigma_f(c*)).
        L = self.gp.factor
        l, d = L[row, :row], L[row, row]
        new = self.gp.kernel_matrix(self.gp.X_[row: row + 1], self._X)[0]
        if row:
            new -= l @ self._storage[:row]
        new /= d
        self._storage[row] = new
        self._s2 -= new * new

    def _rebuild_rows(self, first: int, m: int) -> None:
        # Rows first..m-1 of V: V[f:] = L[f:, f:]^-1 (K(C[f:], X*) - L[f:, :f] V[:f]); rows
        # 0..f-1 of L and C did not change, so V[:f] is still exact. Blocks of candidates keep
        # the temporaries at (m - f) x chunk_size.
        L = self.gp.factor
        C = self.gp.X_[first:m]
        trailing = L[first:m, first:m]
        coupling = L[first:m, :first]
        for start in range(0, self.n_candidates, self.chunk_size):
            block = slice(start, start + self.chunk_size)
            rhs = self.gp.kernel_matrix(C, self._X[block])
            if first:
                rhs -= coupling @ self._storage[:first, block]
            self._storage[first:m, block] = solve_triangular(
                trailing, rhs, lower=True, check_finite=False, overwrite_b=True)

    # ------------------------------------------------------------------ predictions
    def variance(self) -> np.ndarray:
        """Posterior variance ``s^2`` of every candidate, shape (K,) (clipped at zero against
        round-off, as :meth:`SharedKernelGP.predict`)."""
        self.sync()
        return np.maximum(self._s2, 0.0)

    def weight_variance(self) -> np.ndarray:
        """The same ``s^2``, shape (K,): the weights' posterior covariance is ``s^2 I``."""
        return self.variance()

    def mean(self, n_outputs: int = 1) -> np.ndarray:
        """Posterior mean of every output at every candidate, ``V^T L^-1 Y``, shape (K, P).

        Parameters
        ----------
        n_outputs : int
            P of the prior (zero) prediction while the GP has no data.
        """
        self.sync()
        if self._m == 0:
            return np.zeros((self.n_candidates, check_int(n_outputs, "n_outputs", 1)))
        return self.gp.mean_from_solves(self._storage[: self._m])

    def uncertainty(self) -> np.ndarray:
        """The score ``uncertainty_from_variance(s^2)`` of every candidate, shape (K,).

        Computed in blocks of ``SCORE_CHUNK`` (16384) candidates, so a score that builds (k, T)
        arrays never holds more than ``16384 x T`` entries.
        """
        if self._score is None:
            raise ValueError("this candidate set has no uncertainty_from_variance: create it "
                             "with Skill.candidate_set(contexts) or pass the function")
        return self._score_variances(self.variance())

    def _score_variances(self, variance: np.ndarray) -> np.ndarray:
        if len(variance) <= SCORE_CHUNK:
            return self._score(variance)
        out = np.empty(len(variance))
        for start in range(0, len(variance), SCORE_CHUNK):
            block = slice(start, start + SCORE_CHUNK)
            out[block] = self._score(variance[block])
        return out

    def covariance(self, index: int) -> np.ndarray:
        """Posterior covariance ``cov(i, j) = k(x_i, x_j) - v_i^T v_j`` of every candidate i with
        candidate ``j = index`` (one output), shape (K,). O(K m)."""
        self.sync()
        j = check_index(index, self.n_candidates, name="index")
        prior = self.gp.kernel_matrix(self._X, self._X[j: j + 1])[:, 0]
        if self._m == 0:
            return prior
        V = self._storage[: self._m]
        return prior - V[:, j] @ V

    def _gain_denominator(self, variances: np.ndarray) -> np.ndarray:
        # d^2 = k(x_j, x_j) + sigma_s^2 - |v_j|^2 = s_j^2 + sigma_s^2: the squared pivot that
        # the factor would gain with a point at x_j (unclipped s^2, as the solver computes it).
        return variances + self.gp.noise_

    def hypothetical_variance(self, index: int) -> np.ndarray:
        """Variance of every candidate after a demonstration at candidate ``index``, (K,).

        ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 + sigma_s^2)``: exactly what ``gp.add`` at
        ``x_j`` would give (the appended row of V would be ``cov(j, .) / d``), in O(K m),
        before anyone gives the demonstration. Clipped at zero like :meth:`variance`.
        """
        j = check_index(index, self.n_candidates, name="index")
        cov = self.covariance(j)
        denominator = self._gain_denominator(self._s2[j])
        if denominator <= 0.0:   # noise-free GP and x_j already a training input: no gain
            return self.variance()
        return np.maximum(self._s2 - cov * cov / denominator, 0.0)

    def _selected(self, indices) -> np.ndarray:
        """``indices`` checked and made non-negative, shape (n,) (default: all K)."""
        K = self.n_candidates
        if indices is None:
            return np.arange(K)
        selected = np.array(indices)
        if selected.ndim == 1 and selected.size == 0:
            selected = selected.astype(int)
        if selected.ndim != 1 or not np.issubdtype(selected.dtype, np.integer):
            raise ValueError(f"Expected indices with shape (n,) of integers, got shape "
                             f"{selected.shape} of {selected.dtype}")
        if selected.size and not (-K <= selected.min() and selected.max() < K):
            raise IndexError(f"Expected indices in [0, {K}), got values from "
                             f"{selected.min()} to {selected.max()}")
        return selected % K

    def _covariance_blocks(self, selected: np.ndarray):
        """Yield ``(block, cov)``: slices of ``selected`` and the posterior covariances of all K
        candidates with those candidates, shape (K, b), b = max(1, chunk_size^2 // K)."""
        K = self.n_candidates
        V = self._storage[: self._m]
        step = max(1, self.chunk_size * self.chunk_size // K)
        for start in range(0, len(selected), step):
            block = slice(start, start + step)
            columns = selected[block]
            cov = self.gp.kernel_matrix(self._X, self._X[columns])   # (K, b), prior covariance
            if self._m:
                cov -= V.T @ V[:, columns]                        # minus v_i^T v_j
            yield block, cov

    def variance_reduction(self, indices=None) -> np.ndarray:
        """Integrated variance reduction of a demonstration at each candidate j, shape (n,).

        ``sum_i cov(i, j)^2 / (s_j^2 + sigma_s^2)`` over all K candidates i (the drop of the
        summed variance, a score for information-driven requests). O(K m) per j, so
        O(K^2 m) for all; computed in blocks of ``max(1, chunk_size^2 // K)`` candidates j so
        the temporaries stay at about ``chunk_size^2`` entries.

        Parameters
        ----------
        indices : array-like of int, shape (n,), optional
            Candidates j to score (default: all K).
        """
        self.sync()
        selected = self._selected(indices)
        denominator = self._gain_denominator(self._s2[selected])
        out = np.zeros(len(selected))
        for block, cov in self._covariance_blocks(selected):
            np.square(cov, out=cov)
            totals = cov.sum(axis=0)
            positive = denominator[block] > 0.0
            out[block] = np.where(positive, totals / np.where(positive, denominator[block], 1.0),
                                  0.0)
        return out

    def uncertainty_reduction(self, indices=None) -> np.ndarray:
        """Drop of the summed score after a demonstration at each candidate j, shape (n,).

        ``sum_i unc(s_i^2) - unc(s_i'^2)`` with ``s_i'^2 = s_i^2 - cov(i, j)^2 / (s_j^2 +
        sigma_s^2)`` (:meth:`hypothetical_variance`, clipped at zero): the integrated-variance
        request of :class:`teachable.teaching.IntegratedVarianceReduction`, measured in the
        thesis' uncertainty rather than in s^2. O(K (m + T)) per j; blocks as
        :meth:`variance_reduction`.

        Parameters
        ----------
        indices : array-like of int, shape (n,), optional
            Candidates j to score (default: all K).
        """
        if self._score is None:
            raise ValueError("this candidate set has no uncertainty_from_variance: create it "
                             "with Skill.candidate_set(contexts) or pass the function")
        self.sync()
        selected = self._selected(indices)
        variance = np.maximum(self._s2, 0.0)
        current = self._score_variances(variance).sum()
        denominator = self._gain_denominator(self._s2[selected])
        out = np.zeros(len(selected))
        for block, cov in self._covariance_blocks(selected):
            positive = denominator[block] > 0.0     # a noise-free repeat gains nothing
            np.square(cov, out=cov)
            cov /= np.where(positive, denominator[block], np.inf)[None, :]
            after = np.maximum(variance[:, None] - cov, 0.0)      # (K, b): s_i'^2 per column j
            scores = self._score_variances(after.T.ravel()).reshape(after.shape[1], -1)
            out[block] = current - scores.sum(axis=1)
        return out
