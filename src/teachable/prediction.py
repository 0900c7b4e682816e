"""The predicted trajectory distribution of a skill for one context, and its conditioning.

A prediction is Gaussian in the ProMP weights ``w`` (flattened (n_basis, n_dims) row-major, so
entry ``n * D + d`` is basis function n of dimension d), and the trajectory is ``tau = Phi w``
plus independent observation noise per step and dimension (sigma_ProMP^2, thesis §3.1):

* ``predictive_weight_covariance`` Sigma_p: where a new demonstration's weights at this context
  are expected, ``(s^2(c) + sigma_s^2) B`` (``B = I`` in the thesis' model);
* the epistemic weight covariance ``r Sigma_p`` with ``r = s^2 / (s^2 + sigma_s^2)``: how well
  the model knows the mean path, ``s^2(c) B``.

Both bands of the trajectory follow per step and dimension (thesis §3.1, Sigma_tau):

    variance_t,d            = r phi_t^T Sigma_p,dd phi_t + sigma_ProMP,d^2     (the mean path)
    predictive_variance_t,d =   phi_t^T Sigma_p,dd phi_t + sigma_ProMP,d^2     (a new demonstration)

:meth:`Prediction.condition` conditions the weights on passing through a position at a phase
(Paraschos et al. 2013, eqs. 5-6, the ProMP's via-point), which keeps the two covariances
proportional, so several via-points chain.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np

from ._validation import check_array, check_bool, check_unit_interval, describe_value
from .basis import gaussian_basis

__all__ = ["Prediction"]


def _step_quadratic(basis: np.ndarray, covariance: np.ndarray, n_dims: int) -> np.ndarray:
    """``phi_t^T Sigma_dd phi_t`` for every step and dimension, shape (n_steps, n_dims)."""
    out = np.empty((basis.shape[0], n_dims))
    for d in range(n_dims):                 # Sigma_dd: the weights of dimension d
        block = covariance[d::n_dims, d::n_dims]
        out[:, d] = np.einsum("tn,tn->t", basis @ block, basis)
    return out


@dataclass(frozen=True)
class Prediction:
    """The predicted trajectory distribution for one context, in the data's units.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    mean : ndarray, shape (n_steps, n_dims)
        ``mu_tau = Phi mu_w``.
    variance : ndarray, shape (n_steps, n_dims)
        The band of the predicted mean path (epistemic, plus sigma_ProMP^2): thesis §3.1's
        ``diag Sigma_tau``. :attr:`uncertainty`, and so the safety gate, use this band: they
        ask whether the robot knows which path to run, not how much people vary.
    predictive_variance : ndarray, shape (n_steps, n_dims)
        Where a new demonstration at this context is expected: epistemic, plus the
        demonstrations' own variability (``sigma_s^2 B``), plus the observation noise. Use it
        for coverage, likelihoods and to judge a recorded movement.
    uncertainty : float
        ``unc(c) = 1/T sum_t sqrt(sum_d variance_t,d)`` of thesis §3.1.1, of the prediction
        before any via-point (:meth:`condition` leaves it; :attr:`band_uncertainty` is the
        conditioned band's).
    weight_mean : ndarray, shape (n_basis, n_dims)
        Posterior mean of the weights.
    weight_variance : float
        ``s^2(c)``, the GP's posterior variance (in the units of its kernel); the epistemic
        weight covariance is ``s^2(c) B``.
    basis : ndarray, shape (n_steps, n_basis)
    predictive_weight_covariance : ndarray, shape (P, P)
        Sigma_p of the module docstring, P = n_basis * n_dims.
    epistemic_ratio : float
        r: the epistemic weight covariance is ``r * predictive_weight_covariance``.
    observation_noise : ndarray, shape (n_dims,)
        sigma_ProMP,d^2 per dimension.
    basis_width : float
        The basis width h, to evaluate the basis at any phase.
    """

    context: np.ndarray
    mean: np.ndarray
    variance: np.ndarray
    predictive_variance: np.ndarray
    uncertainty: float
    weight_mean: np.ndarray
    weight_variance: float
    basis: np.ndarray = field(repr=False)
    predictive_weight_covariance: np.ndarray = field(repr=False)
    epistemic_ratio: float
    observation_noise: np.ndarray
    basis_width: float
    via_points: tuple = ()

    # ------------------------------------------------------------------ derived
    @property
    def n_steps(self) -> int:
        return self.mean.shape[0]

    @property
    def n_dims(self) -> int:
        return self.mean.shape[1]

    @property
    def std(self) -> np.ndarray:
        """Per-step, per-dimension standard deviation of the mean path, (n_steps, n_dims)."""
        return np.sqrt(self.variance)

    @property
    def predictive_std(self) -> np.ndarray:
        """``sqrt(predictive_variance)``, shape (n_steps, n_dims)."""
        return np.sqrt(self.predictive_variance)

    @property
    def promp_noise(self) -> float:
        """sigma_ProMP^2 (the mean over dimensions, if they differ)."""
        return float(np.mean(self.observation_noise))

    @property
    def weight_covariance(self) -> np.ndarray:
        """The epistemic covariance of the flattened weights, ``s^2(c) B``, shape (P, P)."""
        return self.epistemic_ratio * self.predictive_weight_covariance

    def trajectory_covariance(self, predictive: bool = False) -> np.ndarray:
        """The full covariance of the trajectory, cross-dimension blocks included.

        Parameters
        ----------
        predictive : bool
            False: of the mean path (``variance`` is its diagonal); True: of a new
            demonstration (``predictive_variance`` is its diagonal).

        Returns
        -------
        covariance : ndarray, shape (n_steps, n_dims, n_steps, n_dims)
        """
        predictive = check_bool(predictive, "predictive")
        n_basis, D = self.weight_mean.shape
        weights = self.predictive_weight_covariance if predictive else self.weight_covariance
        blocks = weights.reshape(n_basis, D, n_basis, D)
        out = np.ascontiguousarray(np.einsum("tn,ndme,sm->tdse", self.basis, blocks, self.basis))
        T = self.n_steps
        flat = out.reshape(T * D, T * D)            # a view of the contiguous array
        flat[np.diag_indices(T * D)] += np.tile(self.observation_noise, T)
        return out

    @property
    def covariance(self) -> np.ndarray:
        """``Sigma_tau`` of one dimension, shape (n_steps, n_steps), where every dimension has
        the same one and no cross-covariance (the thesis' model); otherwise use
        :meth:`trajectory_covariance`."""
        full = self.trajectory_covariance()
        first = full[:, 0, :, 0]
        D = self.n_dims
        same = all(np.array_equal(full[:, d, :, d], first) for d in range(D))
        crossed = any(np.any(full[:, d, :, e]) for d in range(D) for e in range(D) if d != e)
        if not same or crossed:
            raise ValueError("Expected a prediction whose dimensions share one covariance (the "
                             "isotropic model), got a learned covariance: use "
                             "trajectory_covariance()")
        return first

    # ------------------------------------------------------------------ conditioning
    def condition(self, phase: float, position, variance=0.0, dims=None) -> Prediction:
        """The prediction conditioned on passing through ``position`` at ``phase``.

        Gaussian conditioning of the weights (the ProMP's via-point, Paraschos et al. 2013,
        eqs. 5-6): the mean path moves through the point, both bands pinch there, and the
        rest of the path follows the learned covariance. Chain calls for several via-points.
        :attr:`uncertainty` (the gate's measure) is left as it is: a via-point moves the path
        but tells the skill nothing new about the movement; :attr:`band_uncertainty` is the
        conditioned band's own mean standard deviation.

        Parameters
        ----------
        phase : float
            In [0, 1]: 0 the start, 1 the end.
        position : array-like, shape (n_dims,) or (len(dims),)
            Where the smooth path ``Phi w`` must pass.
        variance : float or array-like of shape like ``position``
            How exactly (0: exactly; >= 0 and finite). A variance beyond 1e100 times the
            prediction's own leaves the prediction as it is (to about 1e-100): any finite
            variance, up to 1e308, gives a finite band (and a finite mean, unless the position
            is so far away that the mean overflows, which is refused).
        dims : sequence of int, optional
            The dimensions ``position`` gives (default: all), e.g. ``[0, 1, 2]`` for the
            position part of a pose.

        Returns
        -------
        Prediction
            A new prediction (this one is unchanged).

        Raises
        ------
        ValueError
            For a phase outside [0, 1], a position of the wrong shape or not finite, a negative
            or non-finite variance, bad ``dims``, an exact via-point that contradicts an
            earlier one, or a position so far from the prediction that the conditioned mean
            is not finite.
        """
        phase = check_unit_interval(phase, "phase")
        D = self.n_dims
        dims = _check_dims(dims, D)
        position = check_array(position, "position", 1, f"({len(dims)},)")
        if position.shape != (len(dims),):
            raise ValueError(f"Expected position with shape ({len(dims)},), got "
                             f"{position.shape}")
        noise = _check_variance(variance, len(dims))
        n_basis = self.weight_mean.shape[0]
        H = self._via_point_rows(phase, dims)
        Sigma = self.predictive_weight_covariance
        mu = self.weight_mean.ravel()
        with np.errstate(over="ignore", invalid="ignore"):
            innovation = position - H @ mu
            gain, covariance = _gaussian_update(Sigma, H, noise, innovation, phase)
            weight_mean = (mu + gain @ innovation).reshape(n_basis, D)
            conditioned = self._with_weights(
                weight_mean, covariance,
                self.via_points + ((phase, tuple(dims), position, noise),))
        if not np.isfinite(conditioned.mean).all():      # the band does not depend on it
            raise ValueError(f"Expected a position the conditioned prediction can reach with "
                             f"finite numbers, got one (largest |entry| "
                             f"{float(np.max(np.abs(position))):g}) whose conditioned mean "
                             f"overflows; the prediction is unchanged")
        return conditioned

    def exact_via_point_gain(self, phase, dims) -> tuple[np.ndarray, np.ndarray]:
        """``H`` (d, P) and the gain ``Sigma_p H^T (H Sigma_p H^T)^+`` (P, d) of an exact
        via-point of dimensions ``dims`` at ``phase``: :meth:`condition` moves the weights by
        ``gain (position - H w)``. ``Sigma_p`` is ``(s^2 + sigma_s^2) B``, so the gain depends
        on ``B`` alone and serves every context of a skill (:meth:`Skill.through_contexts`).

        ``phase`` may be a sequence of phases: the joint gain of exact via-points of ``dims``
        at each (the rows of ``H`` phase after phase, ``d = len(phases) len(dims)``), which
        equals conditioning on them one after the other.

        Raises
        ------
        ValueError
            For a phase outside [0, 1], an empty sequence of phases, or bad ``dims``.
        """
        values = np.atleast_1d(np.asarray(phase, dtype=object))
        if values.ndim != 1 or values.size == 0:
            raise ValueError(f"Expected phase to be a number in [0, 1] or a non-empty sequence "
                             f"of them, got {describe_value(phase)}")
        phases = [check_unit_interval(p, "phase") for p in values.tolist()]
        dims = _check_dims(dims, self.n_dims)
        H = np.vstack([self._via_point_rows(p, dims) for p in phases])
        zeros = np.zeros(H.shape[0])
        gain, _ = _gaussian_update(self.predictive_weight_covariance, H, zeros, zeros,
                                   phases[0])
        return H, gain

    def _via_point_rows(self, phase: float, dims: list[int]) -> np.ndarray:
        """The rows (d, P) of the flattened weights that give the smooth path's ``dims`` at
        ``phase`` (read-only, shared by every prediction of the same basis)."""
        return _via_point_rows(float(phase), self.weight_mean.shape[0], float(self.basis_width),
                               self.n_dims, tuple(dims))

    @property
    def band_uncertainty(self) -> float:
        """``1/T sum_t sqrt(sum_d variance_t,d)`` of this prediction's own band (equal to
        :attr:`uncertainty` until a via-point pinches the band)."""
        return float(np.mean(np.sqrt(self.variance.sum(axis=1))))

    def _with_weights(self, weight_mean: np.ndarray, covariance: np.ndarray,
                      via_points: tuple) -> Prediction:
        quadratic = np.maximum(_step_quadratic(self.basis, covariance, self.n_dims), 0.0)
        variance = self.epistemic_ratio * quadratic + self.observation_noise[None, :]
        predictive = quadratic + self.observation_noise[None, :]
        covariance.flags.writeable = False
        return replace(self, mean=self.basis @ weight_mean, variance=variance,
                       predictive_variance=predictive,
                       weight_mean=weight_mean, predictive_weight_covariance=covariance,
                       via_points=via_points)


@functools.lru_cache(maxsize=512)
def _via_point_rows(phase: float, n_basis: int, width: float, n_dims: int,
                    dims: tuple[int, ...]) -> np.ndarray:
    """:meth:`Prediction._via_point_rows`, computed once per phase and basis (a fit's
    leave-one-out folds condition on the same phases a thousand times)."""
    phi = gaussian_basis(np.array([phase]), n_basis, width)[0]
    rows = np.kron(phi[None, :], np.eye(n_dims))[list(dims)]
    rows.flags.writeable = False
    return rows


def _check_dims(dims, n_dims: int) -> list[int]:
    if dims is None:
        return list(range(n_dims))
    values = np.asarray(dims)
    if (values.ndim != 1 or values.size == 0 or values.dtype.kind not in "iu"
            or len(set(values.tolist())) != values.size or values.min() < 0
            or values.max() >= n_dims):
        raise ValueError(f"Expected dims as distinct integers in [0, {n_dims}), got {dims!r}")
    return values.tolist()


def _check_variance(variance, n_dims: int) -> np.ndarray:
    values = np.asarray(variance)
    if values.dtype.kind not in "iuf":
        raise ValueError(f"Expected variance to be a number or ({n_dims},) numbers, got "
                         f"{variance!r}")
    values = np.broadcast_to(values.astype(float), (n_dims,)) if values.ndim == 0 else \
        values.astype(float)
    if values.shape != (n_dims,):
        raise ValueError(f"Expected variance as a scalar or with shape ({n_dims},), got shape "
                         f"{values.shape}")
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f"Expected variance finite and >= 0, got {values.tolist()}")
    return values.copy()


#: A via-point variance this many times the prediction's own is as good as infinite.
_VAGUE = 1e100


def _gaussian_update(Sigma: np.ndarray, H: np.ndarray, noise: np.ndarray,
                     innovation: np.ndarray, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Gain ``Sigma H^T S^+`` and covariance ``Sigma - gain H Sigma`` with ``S = H Sigma H^T +
    diag(noise)``; directions where S vanishes must have no innovation (an exact via-point
    already met), else the via-point contradicts what the prediction already knows exactly.

    A variance above :data:`_VAGUE` times the largest variance of ``Sigma`` is taken as that
    bound, so any finite variance gives a finite answer: the via-point then moves the weights
    by at most about 1e-100 of its innovation, the limit of a via-point that says nothing."""
    SH = Sigma @ H.T                                                   # (P, D)
    HSH = H @ SH
    vague = _VAGUE * max(float(np.max(np.abs(np.diag(Sigma)), initial=0.0)),
                         np.finfo(float).tiny)
    S = HSH + np.diag(np.minimum(noise, vague))
    values, vectors = np.linalg.eigh(0.5 * (S + S.T))
    # "vanishes" relative to the prediction's own variances, not the via-point's noise
    scale = max(float(np.max(np.abs(HSH))), float(np.max(np.abs(np.diag(Sigma)), initial=0)))
    null = values <= 1e-12 * max(scale, np.finfo(float).tiny)
    if np.any(null):
        along = vectors[:, null].T @ innovation
        tolerance = 1e-9 * max(1.0, float(np.max(np.abs(innovation))))
        if np.any(np.abs(along) > tolerance):
            raise ValueError(f"Expected a via-point at phase {phase} compatible with what the "
                             f"prediction already fixes exactly (an earlier exact via-point or "
                             f"a zero covariance), got a position {np.abs(along).max():.3g} "
                             f"away from it along a direction it cannot move")
    inverse = (vectors[:, ~null] / values[~null]) @ vectors[:, ~null].T
    gain = SH @ inverse                                                # (P, D)
    covariance = Sigma - gain @ SH.T
    covariance = 0.5 * (covariance + covariance.T)
    return gain, covariance
