"""What a :class:`teachable.Skill` does in its trajectory space (``space=``).

``"position"`` (the default): the model sees the trajectories as they are. ``"pose"`` and
``"pose+gripper"``: every trajectory enters the model in the tangent space of the reference
orientation (:mod:`teachable.pose`), and predictions and samples leave it as poses
(:class:`~teachable.pose_prediction.PosePrediction`), the gripper as a step
(:mod:`teachable.gripper`). The ProMP and the GP see 6 (or 7) Euclidean dimensions.
"""

from __future__ import annotations

import numpy as np

from .gripper import GripperModel, gripper_events
from .pose import PoseFrame
from .pose_prediction import PosePrediction

__all__ = ["PoseSpaceMixin"]


class PoseSpaceMixin:
    """The space hooks of :class:`teachable.Skill` (it provides ``_frame``, ``gp``,
    ``encoder`` and ``_demonstrations``)."""

    _frame: PoseFrame

    @property
    def space(self) -> str:
        """``"position"``, ``"pose"`` or ``"pose+gripper"``."""
        return self._frame.space

    @property
    def reference_orientation_(self) -> np.ndarray | None:
        """q_ref [qw, qx, qy, qz] of the tangent space (pose skills with data), else None."""
        reference = self._frame.reference
        return None if reference is None else reference.copy()

    def _encode_space(self, trajectory) -> tuple[np.ndarray, np.ndarray | None]:
        """The model's coordinates of a demonstration given in the skill's space, and the
        reference orientation it fixes (None: the reference stays), for
        :meth:`PoseFrame.adopt` once the skill has taken the demonstration."""
        if not self._frame.is_pose:
            return trajectory, None
        tangent, reference = self._frame.encode(trajectory, first=not self._demonstrations)
        if self._frame.has_gripper and self._demonstrations:
            self._check_switches(tangent[:, 6])
        return tangent, reference

    def _check_switches(self, opening: np.ndarray) -> None:
        phases = np.linspace(0.0, 1.0, len(opening))
        new = len(gripper_events(opening, phases)[0])
        old = len(gripper_events(self._demonstrations[0].trajectory[:, 6],
                                 self.encoder.phase)[0])
        if new != old:
            raise ValueError(f"Expected a gripper that switches {old} times like the skill's "
                             f"demonstrations, got one that switches {new} times")

    def _n_columns(self, model_dims: int) -> int:
        """Columns of the trajectories in the skill's space, for ``model_dims`` model ones."""
        return self._frame.n_columns or model_dims

    def tangent_to_poses(self, paths, contexts=None) -> np.ndarray:
        """Paths in the model's coordinates (e.g. :meth:`predict_mean` of K contexts) in the
        skill's space: a pose skill's decoded from its tangent space, each as
        ``predict(c).mean`` answers it; a position skill's as they are.

        Parameters
        ----------
        paths : array-like, shape (K, n_steps, n_dims)
            Tangent coordinates ``[px, py, pz, x1, x2, x3 (, gripper)]``.
        contexts : array-like, shape (K, n_context_dims), optional
            Their contexts: a ``"pose+gripper"`` skill's opening is then the predicted step of
            each (else the model's smooth coordinate).

        Returns
        -------
        ndarray, shape (K, n_steps, n_columns)
            Unit quaternions, continuous along each path.
        """
        paths = np.asarray(paths, dtype=float)
        if not self._frame.is_pose:
            return paths
        poses = self._frame.decode(paths)
        model = self.gripper_model()
        if contexts is not None and model is not None:
            for k, context in enumerate(np.asarray(contexts, dtype=float)):
                poses[k, :, 7] = model.predict(context).opening(self.encoder.phase)
        return poses

    def gripper_model(self) -> GripperModel | None:
        """The switches and levels learned from the demonstrations (``"pose+gripper"`` with
        data), else None; cached until the data change."""
        if not (self._frame.has_gripper and self._demonstrations):
            return None
        key = (self.gp.revision, len(self._demonstrations))
        cached = getattr(self, "_gripper_cache", None)
        if cached is None or cached[0] != key:
            contexts = np.array([d.context for d in self._demonstrations])
            openings = np.array([d.trajectory[:, 6] for d in self._demonstrations])
            cached = (key, GripperModel(contexts, openings, self.encoder.phase))
            self._gripper_cache = cached
        return cached[1]

    def _in_space(self, prediction, context: np.ndarray):
        """The prediction as the skill's space answers it."""
        if not self._frame.is_pose:
            return prediction
        model = self.gripper_model()
        return PosePrediction(prediction, self._frame,
                              None if model is None else model.predict(context))

    def _samples_in_space(self, samples: np.ndarray, context: np.ndarray,
                          rng: np.random.Generator) -> np.ndarray:
        """Samples (n, T, D) of the model's coordinates in the skill's space."""
        if not self._frame.is_pose:
            return samples
        poses = self._frame.decode(samples)
        model = self.gripper_model()
        if model is not None:
            poses[:, :, 7] = model.predict(context).sample(self.encoder.phase, len(samples),
                                                           rng)
        return poses
