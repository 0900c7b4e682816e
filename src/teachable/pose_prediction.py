"""The prediction of a pose skill: a Gaussian in the tangent space, answered as poses.

:class:`PosePrediction` wraps the model's :class:`~teachable.prediction.Prediction` of the
tangent coordinates ``[px, py, pz, x1, x2, x3 (, gripper)]`` (:mod:`teachable.pose`). Its
:attr:`~PosePrediction.mean` has the trajectories' own columns (unit quaternions, the gripper a
step, :mod:`teachable.gripper`); every other attribute of the tangent prediction (``variance``,
``predictive_variance``, ``uncertainty``, the weights and their covariances) is read through
as it is, in tangent coordinates.

:meth:`~PosePrediction.tangent_std` gives the orientation's standard deviation about the
predicted mean orientation: the reference tangent's covariance per step ``Sigma_t`` (3 x 3)
maps to the mean's own tangent space (``q = q_mean Exp(delta)``) by the Jacobian
``J_t = d Log_{q_ref}(q_mean,t Exp(delta)) / d delta`` at 0, ``Sigma_local = J^-1 Sigma J^-T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .gripper import GripperPrediction
from .pose import PoseFrame, from_tangent, log_map
from .prediction import Prediction

__all__ = ["PosePrediction"]

_ORIENTATION = slice(3, 6)


def _step_blocks(prediction: Prediction, predictive: bool) -> np.ndarray:
    """The trajectory covariance's block of each step, shape (T, D, D)."""
    n_basis, D = prediction.weight_mean.shape
    weights = (prediction.predictive_weight_covariance if predictive
               else prediction.weight_covariance).reshape(n_basis, D, n_basis, D)
    basis = prediction.basis
    blocks = np.einsum("tn,ndme,tm->tde", basis, weights, basis)
    return blocks + np.diag(prediction.observation_noise)[None]


def _local_jacobians(frame: PoseFrame, tangent_mean: np.ndarray, step: float = 1e-6
                     ) -> np.ndarray:
    """``J_t`` (T, 3, 3) by central differences of the tangent of ``q_mean,t Exp(delta)``."""
    pose = from_tangent(tangent_mean, frame.active_reference)
    mean = Rotation.from_quat(pose[:, 3:7], scalar_first=True)
    columns = []
    for axis in np.eye(3):
        moved = []
        for sign in (1.0, -1.0):
            turned = (mean * Rotation.from_rotvec(sign * step * axis)).as_quat(scalar_first=True)
            # stay on the mean's branch of S^3 (its sign), so the difference is local
            same = np.sign(np.sum(turned * pose[:, 3:7], axis=1))
            shifted = pose.copy()
            shifted[:, 3:7] = turned * same[:, None]
            moved.append(_tangent_keeping_branch(shifted, frame.active_reference,
                                                 tangent_mean))
        columns.append((moved[0] - moved[1]) / (2.0 * step))
    return np.stack(columns, axis=2)


def _tangent_keeping_branch(pose: np.ndarray, reference: np.ndarray, near: np.ndarray
                            ) -> np.ndarray:
    """Orientation tangents (T, 3) of ``pose`` per sample, on the branch nearest ``near``."""
    relative = (Rotation.from_quat(reference, scalar_first=True).inv()
                * Rotation.from_quat(pose[:, 3:7], scalar_first=True)).as_quat(scalar_first=True)
    options = np.stack([log_map(relative), log_map(-relative)])             # (2, T, 3)
    distance = np.linalg.norm(options - near[None, :, 3:6], axis=2)
    return options[np.argmin(distance, axis=0), np.arange(len(pose))]


@dataclass(frozen=True)
class PosePrediction:
    """A pose skill's prediction for one context.

    Attributes
    ----------
    tangent : Prediction
        The model's Gaussian over the tangent coordinates, shape (n_steps, 6) or (n_steps, 7).
    frame : PoseFrame
        The space and the reference orientation.
    gripper : GripperPrediction or None
        The switches and levels (``"pose+gripper"``).
    """

    tangent: Prediction
    frame: PoseFrame
    gripper: GripperPrediction | None = None

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.tangent, name)

    @property
    def mean(self) -> np.ndarray:
        """The mean pose path, shape (n_steps, 7) or (n_steps, 8): unit quaternions (sign
        continuous along the path), the gripper a step."""
        pose = from_tangent(self.tangent.mean, self.frame.active_reference)
        if self.gripper is not None:
            pose[:, 7] = self.gripper.opening(self.phase)
        return pose

    @property
    def phase(self) -> np.ndarray:
        """The phase grid, shape (n_steps,)."""
        return np.linspace(0.0, 1.0, self.tangent.n_steps)

    @property
    def n_dims(self) -> int:
        """Columns of :attr:`mean` (7 or 8)."""
        return self.frame.n_columns

    def tangent_std(self, predictive: bool = False) -> np.ndarray:
        """Standard deviations per step, shape (n_steps, 6) or (n_steps, 7).

        Parameters
        ----------
        predictive : bool
            False: of the mean path (the band of ``variance``); True: of a new demonstration.

        Returns
        -------
        std : ndarray
            Position in data units; orientation in radians about the predicted mean
            orientation (its own tangent axes); the gripper's opening (the switch mixture of
            :mod:`teachable.gripper`).
        """
        variance = self.tangent.predictive_variance if predictive else self.tangent.variance
        std = np.sqrt(np.maximum(variance, 0.0))
        blocks = _step_blocks(self.tangent, predictive)[:, _ORIENTATION, _ORIENTATION]
        inverse = np.linalg.inv(_local_jacobians(self.frame, self.tangent.mean))
        local = np.einsum("tij,tjk,tlk->til", inverse, blocks, inverse)
        std[:, _ORIENTATION] = np.sqrt(np.maximum(np.einsum("tii->ti", local), 0.0))
        if self.gripper is not None:
            std[:, 6] = self.gripper.std(self.phase)
        return std

    def condition(self, phase: float, position=None, orientation=None, variance=0.0,
                  orientation_variance=0.0) -> PosePrediction:
        """The prediction through a pose at ``phase`` (the ProMP's via-point on the tangent).

        Parameters
        ----------
        phase : float
            In [0, 1].
        position : array-like, shape (3,), optional
        orientation : array-like, shape (4,), optional
            A unit quaternion [qw, qx, qy, qz] (either sign): its tangent on the branch nearest
            the prediction's at that phase.
        variance, orientation_variance : float or array-like of shape (3,)
            How exactly (data units squared, radians squared; 0: exactly).

        Returns
        -------
        PosePrediction
        """
        if position is None and orientation is None:
            raise ValueError("Expected a via-point position, orientation or both, got neither")
        values, variances, dims = [], [], []
        if position is not None:
            values.append(np.asarray(position, dtype=float).reshape(-1))
            variances.append(np.broadcast_to(np.asarray(variance, dtype=float), (3,)))
            dims += [0, 1, 2]
        if orientation is not None:
            near = self._tangent_at(phase)
            values.append(self.frame.orientation_tangent(orientation, near))
            variances.append(np.broadcast_to(np.asarray(orientation_variance, dtype=float),
                                             (3,)))
            dims += [3, 4, 5]
        tangent = self.tangent.condition(phase, np.concatenate(values),
                                         np.concatenate(variances), dims=dims)
        return PosePrediction(tangent, self.frame, self.gripper)

    def _tangent_at(self, phase: float) -> np.ndarray:
        """The mean's orientation tangent at ``phase`` (3,)."""
        H = self.tangent._via_point_rows(phase, [3, 4, 5])
        return H @ self.tangent.weight_mean.ravel()
