"""The user's acceptance test: would a human have accepted this path?

A prediction the gate runs at full speed (``unc < unc_max``, Alg. 1) that fails the user's
:class:`AcceptanceTest` is a *false certainty* (:func:`false_certainty`). A test is fixed by its
user before any result, never tuned to one: an end-point tolerance, a path tolerance against the
teacher's own path, optionally a bound on the path's length, in the world's unit (the thesis'
experiments state theirs in :mod:`teachable_reproduction.acceptance`).

Path RMSE: the root of the mean over time steps of the squared Euclidean distance between the
path and the teacher's path, both sampled at the same number of equally spaced phases.

Poses (``[px, py, pz, qw, qx, qy, qz (, gripper)]``, a pose skill's paths): a test with an
``orientation_tolerance_deg`` judges the end point and the path RMSE on the position columns and
the orientation on its own -- the RMS over the steps of the geodesic angle between the path's and
the teacher's orientations (sign-free: q and -q are one orientation). Position and orientation
are never added together: a pose passes when each passes its own tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import _scalar, check_int, check_nonnegative, check_positive
from ..bands import spread_factor
from ..pose import geodesic_angle
from ..pose_prediction import _local_jacobians

__all__ = ["AcceptanceTest", "Verdicts", "false_certainty", "acceptance_threshold",
           "averaging_threshold"]


@dataclass(frozen=True)
class Verdicts:
    """What an :class:`AcceptanceTest` found, per path (all arrays of shape (K,)).

    Attributes
    ----------
    end_error, path_rmse, length_ratio : ndarray of float
    end_failed, path_failed, length_failed, unsafe : ndarray of bool
        Which criterion each path failed (``unsafe``: contact, limit violation, obstacle hit).
    orientation_error : ndarray of float or None
        RMS geodesic angle to the teacher's orientations, degrees (a pose test; else None).
    orientation_failed : ndarray of bool or None
    """

    end_error: np.ndarray
    path_rmse: np.ndarray
    length_ratio: np.ndarray
    end_failed: np.ndarray
    path_failed: np.ndarray
    length_failed: np.ndarray
    unsafe: np.ndarray
    orientation_error: np.ndarray | None = None
    orientation_failed: np.ndarray | None = None

    @property
    def failed(self) -> np.ndarray:
        """Paths that fail any criterion, shape (K,)."""
        failed = self.end_failed | self.path_failed | self.length_failed | self.unsafe
        if self.orientation_failed is not None:
            failed = failed | self.orientation_failed
        return failed

    @property
    def accepted(self) -> np.ndarray:
        """Paths that pass every criterion, shape (K,)."""
        return ~self.failed

    def counts(self, mask: np.ndarray | None = None) -> dict[str, int]:
        """Failures per criterion (and in all) among ``mask`` (default: every path)."""
        mask = np.ones(len(self.end_error), bool) if mask is None else np.asarray(mask, bool)
        counts = {"tested": int(mask.sum()), "failed": int((self.failed & mask).sum()),
                  "end": int((self.end_failed & mask).sum()),
                  "path": int((self.path_failed & mask).sum()),
                  "length": int((self.length_failed & mask).sum()),
                  "unsafe": int((self.unsafe & mask).sum())}
        if self.orientation_failed is not None:
            counts["orientation"] = int((self.orientation_failed & mask).sum())
        return counts


@dataclass(frozen=True)
class AcceptanceTest:
    """A fixed acceptance test of paths against the teacher's own paths.

    Parameters
    ----------
    end_tolerance : float
        Largest distance from the path's last point to the goal (finite, > 0).
    path_rmse_tolerance : float
        Largest path RMSE against the teacher's path (module docstring; finite, > 0).
    max_length_ratio : float or None
        Largest path length over the teacher's path length (finite, > 0; None: not tested).
    unit : str
        The unit of the tolerances (reports only).
    orientation_tolerance_deg : float or None
        Largest RMS geodesic angle (degrees, in (0, 180]) between the path's orientations and
        the teacher's: the test is then one of poses (module docstring), its other tolerances
        on the position columns. None: every column is judged as a Euclidean coordinate.

    Raises
    ------
    ValueError
        For a tolerance that is not a finite positive number (an infinite one would make
        :func:`acceptance_threshold` meaningless: no band could fail it).
    """

    end_tolerance: float
    path_rmse_tolerance: float
    max_length_ratio: float | None
    unit: str
    orientation_tolerance_deg: float | None = None

    def __post_init__(self) -> None:
        for name in ("end_tolerance", "path_rmse_tolerance"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        if self.max_length_ratio is not None:
            object.__setattr__(self, "max_length_ratio",
                               check_positive(self.max_length_ratio, "max_length_ratio"))
        if not isinstance(self.unit, str):
            raise ValueError(f"Expected unit to be a string, got {self.unit!r}")
        if self.orientation_tolerance_deg is not None:
            value = check_positive(self.orientation_tolerance_deg, "orientation_tolerance_deg")
            if value > 180.0:
                raise ValueError(f"Expected orientation_tolerance_deg in (0, 180], got {value}")
            object.__setattr__(self, "orientation_tolerance_deg", value)

    @property
    def judges_poses(self) -> bool:
        """Whether the test judges poses (an orientation tolerance is given)."""
        return self.orientation_tolerance_deg is not None

    def judge(self, paths, goals, teacher_paths, unsafe=None) -> Verdicts:
        """Judge ``K`` paths.

        Parameters
        ----------
        paths : array-like, shape (K, n_steps, n_dims)
            The executed (or, in a kinematic world, commanded) paths; a pose test's are poses
            ``[px, py, pz, qw, qx, qy, qz (, gripper)]``.
        goals : array-like, shape (K, n_dims)
            Where each path should end (a pose test's: positions, shape (K, 3)).
        teacher_paths : array-like, shape (K, n_steps, n_dims)
            The teacher's own paths to those goals, on the same phases.
        unsafe : array-like of bool, shape (K,), optional
            Paths the world reported as unsafe (contact, limit violation, obstacle hit).

        Returns
        -------
        Verdicts
        """
        paths, goals, teacher_paths, unsafe = self._checked(paths, goals, teacher_paths, unsafe)
        orientation = None
        if self.judges_poses:
            orientation = np.degrees(np.sqrt(np.mean(geodesic_angle(
                paths[:, :, 3:7], teacher_paths[:, :, 3:7]) ** 2, axis=1)))
            paths, teacher_paths = paths[:, :, :3], teacher_paths[:, :, :3]
        K = len(paths)
        end_error = np.linalg.norm(paths[:, -1] - goals, axis=1)
        path_rmse = np.sqrt(np.mean(np.sum((paths - teacher_paths) ** 2, axis=-1), axis=-1))
        length_ratio = _lengths(paths) / np.maximum(_lengths(teacher_paths), 1e-12)
        length_failed = (np.zeros(K, bool) if self.max_length_ratio is None
                         else length_ratio > self.max_length_ratio)
        return Verdicts(end_error, path_rmse, length_ratio, end_error > self.end_tolerance,
                        path_rmse > self.path_rmse_tolerance, length_failed, unsafe,
                        orientation, None if orientation is None
                        else orientation > self.orientation_tolerance_deg)

    def _checked(self, paths, goals, teacher_paths, unsafe):
        """The arguments of :meth:`judge` as arrays of the shapes it needs."""
        paths = np.asarray(paths, dtype=float)
        teacher_paths = np.asarray(teacher_paths, dtype=float)
        if paths.ndim != 3:
            raise ValueError(f"Expected paths with shape (K, n_steps, n_dims), got {paths.shape}")
        if self.judges_poses and paths.shape[2] not in (7, 8):
            raise ValueError(f"Expected pose paths with 7 or 8 columns [px, py, pz, qw, qx, qy, "
                             f"qz (, gripper)] (orientation_tolerance_deg is set), got shape "
                             f"{paths.shape}")
        if teacher_paths.shape != paths.shape:
            raise ValueError(f"Expected teacher_paths with shape {paths.shape}, got "
                             f"{teacher_paths.shape}")
        goals = np.asarray(goals, dtype=float)
        expected = (paths.shape[0], 3 if self.judges_poses else paths.shape[2])
        if goals.shape != expected:
            raise ValueError(f"Expected goals with shape {expected}, got {goals.shape}")
        K = len(paths)
        unsafe = np.zeros(K, bool) if unsafe is None else np.array(unsafe, dtype=bool)
        if unsafe.shape != (K,):
            raise ValueError(f"Expected unsafe with shape ({K},), got {unsafe.shape}")
        return paths, goals, teacher_paths, unsafe

    def describe(self) -> str:
        """The test in words (reports)."""
        u = self.unit
        text = (f"end point within {self.end_tolerance:g} {u} of the goal, path within "
                f"{self.path_rmse_tolerance:g} {u} RMSE of the teacher's own path")
        if self.max_length_ratio is not None:
            text += f", length at most {self.max_length_ratio:g}x the teacher's"
        if self.judges_poses:
            text += (f", orientation within {self.orientation_tolerance_deg:g} degrees RMS of "
                     f"the teacher's")
        return text


def _lengths(paths: np.ndarray) -> np.ndarray:
    return np.sum(np.linalg.norm(np.diff(paths, axis=1), axis=-1), axis=1)


def false_certainty(verdicts: Verdicts, certain) -> dict:
    """The false-certainty rate: of the paths the gate would run at full speed (``certain``),
    the fraction that fail the test (nan when none is certain), with the counts per criterion.

    Parameters
    ----------
    verdicts : Verdicts
    certain : array-like of bool, shape (K,)
        ``unc < unc_max`` per path.
    """
    certain = np.asarray(certain, dtype=bool)
    counts = verdicts.counts(certain)
    rate = counts["failed"] / counts["tested"] if counts["tested"] else float("nan")
    return {"rate": rate, **counts}


def acceptance_threshold(skill, test: AcceptanceTest, *, confidence: float = 0.95,
                         margin: float = 0.0, context=None, n_samples: int = 4000,
                         random_state: int = 0) -> float:
    """The gate's threshold calibrated to the user's test: the ``unc_max`` below which the
    model's own band gives the predicted mean path at least ``confidence`` probability of
    passing ``test``'s end-point and path-RMSE criteria (beyond the thesis).

    Under the model the teacher's path to ``c`` is the predicted mean plus an error
    ``e ~ N(0, s^2(c) Phi B Phi^T)`` (the epistemic band of :attr:`Prediction.variance`
    without sigma_ProMP^2, which is the demonstrations' per-step noise, not the teacher's path).
    With a learned ``B`` (estimated, with its scale, from the m demonstrations) the error is a
    multivariate Student-t with m - 1 degrees of freedom and the same variance: with three
    demonstrations its tails are far heavier than a Gaussian's, and the threshold says so.
    The covariance is ``s^2(c)`` times one matrix for every context, so the probability of
    passing falls with ``s(c)`` alone: for a draw ``z`` of ``e / s``, the path passes iff
    ``s <= s*(z) = min(tol_end / |z_T|, tol_rmse / rmse(z))``. The threshold's ``s`` is the
    ``1 - confidence`` quantile of ``s*`` (``n_samples`` fixed draws), mapped to the thesis'
    measure ``unc = 1/T sum_t sqrt(sum_d variance_t,d)`` at that ``s``; since unc rises with
    ``s^2(c)``, ``unc < threshold`` is ``P_model(pass) >= confidence`` for every context at
    once, up to the Monte Carlo error of the quantile (about +-0.3 % in probability for 4000
    draws at 95 %).

    What the band does not model is left to the user's other criteria (length, contacts) and
    to ``margin``: an execution error of the world (the controller's tracking, in the test's
    unit) taken off both tolerances.

    Poses: with ``orientation_tolerance_deg`` (a pose skill) a draw passes iff its position part
    passes the position tolerances *and* its orientation part, the rotation vectors of the
    tangent error about the predicted mean orientation at ``context`` (first order: their norm
    is the geodesic angle), has an RMS angle within the orientation tolerance; neither is
    traded against the other. Without it, a pose skill's draws are judged in the model's
    tangent coordinates, position units and radians as one Euclidean vector.

    Parameters
    ----------
    skill : Skill
        Fitted (at least one item). With a learned weight covariance ``B`` the threshold
        holds for the skill as it is now; recompute it when ``B`` has changed.
    test : AcceptanceTest
        In the skill's trajectory units.
    confidence : float
        In (0, 1).
    margin : float
        >= 0 and below both tolerances.
    context : array-like, shape (n_context_dims,), optional
        Where ``B`` is read (any context gives the same; default: the first item's).
    n_samples : int
        Draws of the Monte Carlo quantile (>= 1; the default's error is stated above).
    random_state : int
        Seed of the fixed draws (the threshold is a deterministic function of the skill).

    Returns
    -------
    float
        ``unc_max`` for :class:`~teachable.teaching.TeachingSession` and the gate.
    """
    confidence, n_samples, random_state, tol_end, tol_rmse = _checked_calibration(
        test, confidence, margin, n_samples, random_state)
    if not skill.demonstrations:
        raise ValueError("acceptance_threshold needs a fitted skill (at least one item)")
    if test.judges_poses and skill.space == "position":
        raise ValueError("Expected a pose skill (space 'pose' or 'pose+gripper') for a test with "
                         "orientation_tolerance_deg, got a position skill")
    draws, prediction = _unit_path_errors(skill, skill.demonstrations[0].context
                                          if context is None else context, n_samples,
                                          random_state)
    position = draws[:, :, :3] if test.judges_poses else draws
    end = np.linalg.norm(position[:, -1], axis=1)
    rmse = np.sqrt(np.mean(np.sum(position**2, axis=-1), axis=-1))
    s_star = np.minimum(tol_end / np.maximum(end, 1e-300), tol_rmse / np.maximum(rmse, 1e-300))
    if test.judges_poses:
        angle = _orientation_rms(prediction, draws)
        s_star = np.minimum(s_star, np.radians(test.orientation_tolerance_deg)
                            / np.maximum(angle, 1e-300))
    s_max = float(np.quantile(s_star, 1.0 - confidence))
    return float(skill.uncertainty_from_weight_variance(s_max**2)[0])


def _checked_calibration(test, confidence, margin, n_samples, random_state):
    """The checked arguments of :func:`acceptance_threshold`: ``(confidence, n_samples,
    random_state, end tolerance, RMSE tolerance)``, the tolerances less ``margin``."""
    if not isinstance(test, AcceptanceTest):
        raise ValueError(f"Expected test to be an AcceptanceTest, got {type(test).__name__}")
    confidence = _scalar(confidence, "confidence")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"Expected confidence in (0, 1), got {confidence!r}")
    n_samples = check_int(n_samples, "n_samples", 1)
    random_state = check_int(random_state, "random_state", 0)
    margin = check_nonnegative(margin, "margin")
    tol_end, tol_rmse = test.end_tolerance - margin, test.path_rmse_tolerance - margin
    if not (tol_end > 0.0 and tol_rmse > 0.0):
        raise ValueError(f"Expected margin >= 0 and below both tolerances ({test.end_tolerance}, "
                         f"{test.path_rmse_tolerance}), got {margin!r}")
    return confidence, n_samples, random_state, tol_end, tol_rmse


def _unit_path_errors(skill, context, n_samples: int, random_state: int):
    """``n_samples`` fixed draws of the mean path's error per unit of ``s``, shape
    (n_samples, T, D) in the model's coordinates: Gaussian with covariance ``Phi B Phi^T``, or
    with a learned ``B`` a Student-t with m - 1 degrees of freedom and the same variance; and
    the prediction at ``context``."""
    p = skill.predict(np.asarray(context, dtype=float))
    if p.weight_variance <= 0.0:
        raise ValueError(f"Expected a positive posterior variance at context {context!r}, got "
                         f"{p.weight_variance!r}")
    unit = p.weight_covariance / p.weight_variance          # B: the covariance per unit s^2
    n_basis, D = p.weight_mean.shape
    T = p.n_steps
    blocks = unit.reshape(n_basis, D, n_basis, D)
    path_unit = np.einsum("tn,ndme,sm->tdse", p.basis, blocks, p.basis).reshape(T * D, T * D)
    values, vectors = np.linalg.eigh(path_unit)             # PSD, often singular: no Cholesky
    root = vectors * np.sqrt(np.clip(values, 0.0, None))
    rng = np.random.default_rng(random_state)
    z = rng.standard_normal((int(n_samples), T * D))
    dof = _degrees_of_freedom(skill)
    if dof is not None:      # B and its scale estimated from m items: a Student-t, m - 1 dof
        z = z * np.sqrt(dof / rng.chisquare(dof, int(n_samples)))[:, None] / np.sqrt(
            spread_factor(skill.n_demonstrations, "learned"))
    return (z @ root.T).reshape(-1, T, D), p


def _orientation_rms(prediction, draws: np.ndarray) -> np.ndarray:
    """The RMS over the steps of the rotation angle of each draw's orientation error about the
    predicted mean orientation (radians, first order), shape (n_samples,)."""
    inverse = np.linalg.inv(_local_jacobians(prediction.frame, prediction.tangent.mean))
    local = np.einsum("tij,stj->sti", inverse, draws[:, :, 3:6])
    return np.sqrt(np.mean(np.sum(local ** 2, axis=-1), axis=-1))


def _degrees_of_freedom(skill) -> int | None:
    """m - 1 for a learned weight covariance (whose band is then a Student-t: the draws are
    t-distributed with the band's spread factor, its variance, taken out), None for the thesis'
    fixed ``B = I`` (Gaussian draws)."""
    if skill.weight_covariance != "learned" or skill.n_demonstrations < 2:
        return None
    return skill.n_demonstrations - 1


def averaging_threshold(skill, n_averaged: float) -> float:
    """The gate's threshold at which the model must have averaged ``n_averaged``
    demonstrations' worth (beyond the thesis): the ``unc_max`` below which the
    posterior variance of a context's weights, s^2(c), is at most sigma_s^2 / n_averaged.

    k demonstrations of one context leave s^2 = (1 / sigma_k^2 + k / sigma_s^2)^-1 < sigma_s^2 / k
    there, and demonstrations nearby count in proportion to the kernel, so below this threshold a
    prediction carries at most the share of the human's imperfection that the plain average of
    ``n_averaged`` demonstrations carries. Which share the user's test tolerates is the user's to
    measure: demonstrate one goal several times, and take the smallest k whose averages pass the
    test as often as the gate should be right (``arm-exploration``'s ``averaged_floor`` does this
    for the simulated teacher). :func:`acceptance_threshold` asks what the model's band says;
    this asks how much of the human's variability the prediction has averaged away, which the
    band's isotropic shape understates. Use the smaller of the two.

    Parameters
    ----------
    skill : Skill
        Fitted (at least one item); its sigma_s^2 (:attr:`Skill.noise_`) is the human's stated
        imperfection.
    n_averaged : float
        A real number > 0 (booleans and strings are refused).

    Returns
    -------
    float
        ``unc_max`` for :class:`~teachable.teaching.TeachingSession` and the gate.
    """
    n_averaged = check_positive(n_averaged, "n_averaged")
    if not skill.demonstrations:
        raise ValueError("averaging_threshold needs a fitted skill (at least one item)")
    return float(skill.uncertainty_from_weight_variance(skill.noise_ / n_averaged)[0])
