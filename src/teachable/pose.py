"""Pose trajectories in the tangent space of a reference orientation.

A pose trajectory has the columns ``[px, py, pz, qw, qx, qy, qz]`` (scalar-first unit
quaternions), with the gripper's opening as an eighth column in the ``"pose+gripper"`` space.
The skill's ProMP and GP are Euclidean, so the orientations are mapped to the tangent space of
one reference orientation ``q_ref`` (the Riemannian ProMP of Rozo & Dave, CoRL 2021):

    x_t = Log_{q_ref}(q_t) = theta_t u_t,   q_ref^-1 q_t = (cos(theta_t / 2), sin(theta_t / 2) u_t)

the logarithmic map of the unit-quaternion sphere S^3 at ``q_ref`` (a rotation vector, radians),
and back by ``q_t = q_ref Exp(x_t)``. The rotation algebra is scipy's
(:class:`scipy.spatial.transform.Rotation`).

q and -q are one orientation. Every demonstration is first sign-aligned: sample to sample
(consecutive quaternions on one hemisphere), then as a whole towards ``q_ref``
(``sum_t <q_ref, q_t> >= 0``), so the tangent path does not depend on the signs it was given.
The log is taken on S^3, not on SO(3): a rotation that passes pi away from the reference keeps
going (theta up to 2 pi) instead of wrapping to the opposite rotation vector.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ._validation import _as_float_array

__all__ = ["SPACES", "NORM_TOLERANCE", "PoseFrame", "check_space", "sign_align",
           "mean_orientation", "log_map", "to_tangent", "from_tangent", "geodesic_angle"]

#: Trajectory spaces of a skill and their columns (None: any number of Euclidean columns).
SPACES = {"position": None, "pose": 7, "pose+gripper": 8}

#: Quaternion norms accepted as unit (recorded data are often stored to 3-4 digits).
NORM_TOLERANCE = 0.01


def check_space(space) -> str:
    """``space`` if it is one of :data:`SPACES`, else a ValueError."""
    if not isinstance(space, str) or space not in SPACES:
        raise ValueError(f"Expected space among {list(SPACES)}, got {space!r}")
    return space


def _check_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4), renormalized; a norm off 1 by more than 1 % is an error."""
    norms = np.linalg.norm(quaternions, axis=1)
    if quaternions.size and np.any(np.abs(norms - 1.0) > NORM_TOLERANCE):
        worst = int(np.argmax(np.abs(norms - 1.0)))
        raise ValueError(f"Expected unit quaternions [qw, qx, qy, qz] (norm within "
                         f"{NORM_TOLERANCE} of 1), got one of norm {norms[worst]:.6g} at "
                         f"sample {worst}")
    return quaternions / norms[:, None]


def sign_align(quaternions, reference=None) -> np.ndarray:
    """Choose the sign of every quaternion of a path so the path is continuous on S^3.

    Parameters
    ----------
    quaternions : array-like, shape (T, 4)
        Scalar-first.
    reference : array-like, shape (4,), optional
        The whole path is then turned towards it (``sum_t <reference, q_t> >= 0``); default:
        towards its own first sample.

    Returns
    -------
    aligned : ndarray, shape (T, 4)
        Unit norm; ``aligned[t] = +-quaternions[t] / |quaternions[t]|``.
    """
    q = _check_quaternions(np.array(quaternions, dtype=float).reshape(-1, 4))
    if len(q) == 0:
        return q
    flips = np.sign(np.einsum("ti,ti->t", q[1:], q[:-1]))
    flips[flips == 0] = 1.0
    signs = np.concatenate([[1.0], np.cumprod(flips)])
    q = q * signs[:, None]
    toward = q[0] if reference is None else np.asarray(reference, dtype=float)
    if float(np.sum(q @ toward)) < 0:
        q = -q
    return q


def mean_orientation(quaternions) -> np.ndarray:
    """The chordal L2 mean orientation (scipy's ``Rotation.mean``, sign-free), scalar-first
    with ``qw >= 0``, shape (4,)."""
    q = _check_quaternions(np.asarray(quaternions, dtype=float).reshape(-1, 4))
    mean = Rotation.from_quat(q, scalar_first=True).mean().as_quat(scalar_first=True)
    return mean if mean[0] >= 0 else -mean


def log_map(relative: np.ndarray) -> np.ndarray:
    """Log map of S^3 at the identity of quaternions ``relative`` (n, 4), scalar-first, as
    rotation vectors (n, 3), theta in [0, 2 pi]: scipy's
    rotation vector for ``qw >= 0``; for ``qw < 0`` the same rotation the long way round."""
    rotvec = Rotation.from_quat(relative, scalar_first=True).as_rotvec()
    angle = np.linalg.norm(rotvec, axis=1)
    far = (relative[:, 0] < 0) & (angle > 0)
    rotvec[far] *= (1.0 - 2.0 * np.pi / angle[far])[:, None]
    return rotvec


def to_tangent(trajectory, reference) -> np.ndarray:
    """A pose trajectory in the tangent space of ``reference``.

    Parameters
    ----------
    trajectory : array-like, shape (T, 7) or (T, 8)
        ``[px, py, pz, qw, qx, qy, qz]`` (+ gripper opening).
    reference : array-like, shape (4,)
        Scalar-first unit quaternion q_ref.

    Returns
    -------
    tangent : ndarray, shape (T, 6) or (T, 7)
        ``[px, py, pz, x1, x2, x3]`` (+ gripper), x = Log_{q_ref}(q_t) in radians, after
        :func:`sign_align` towards the reference.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    reference = np.asarray(reference, dtype=float)
    q = sign_align(trajectory[:, 3:7], reference)
    relative = (Rotation.from_quat(reference, scalar_first=True).inv()
                * Rotation.from_quat(q, scalar_first=True)).as_quat(scalar_first=True)
    return np.concatenate([trajectory[:, :3], log_map(relative), trajectory[:, 7:]], axis=1)


def from_tangent(tangent, reference) -> np.ndarray:
    """The inverse of :func:`to_tangent`: ``q_t = q_ref Exp(x_t)``, unit norm to rounding.

    Parameters
    ----------
    tangent : array-like, shape (..., T, 6) or (..., T, 7)
    reference : array-like, shape (4,)

    Returns
    -------
    trajectory : ndarray, shape (..., T, 7) or (..., T, 8)
        Quaternions continuous along T (they may have ``qw < 0``).
    """
    tangent = np.asarray(tangent, dtype=float)
    flat = tangent.reshape(-1, tangent.shape[-1])
    rotvec = np.array(flat[:, 3:6])         # a copy: scipy refuses a read-only buffer
    rotation = (Rotation.from_quat(np.asarray(reference, dtype=float), scalar_first=True)
                * Rotation.from_rotvec(rotvec))
    q = rotation.as_quat(scalar_first=True)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    out = np.concatenate([flat[:, :3], q, flat[:, 6:]], axis=1)
    return out.reshape(*tangent.shape[:-1], out.shape[-1])


def geodesic_angle(q1, q2) -> np.ndarray:
    """The angle (radians, in [0, pi]) of the rotation between orientations, sign-free:
    ``2 arccos |<q1, q2>|``; shapes (..., 4) broadcast."""
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    dot = np.abs(np.sum(q1 * q2, axis=-1)) / (np.linalg.norm(q1, axis=-1)
                                               * np.linalg.norm(q2, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


@dataclass
class PoseFrame:
    """A skill's trajectory space and, once it has data, its reference orientation.

    Attributes
    ----------
    space : {"position", "pose", "pose+gripper"}
    reference : ndarray, shape (4,), or None
        q_ref; fixed by the first demonstration (the chordal mean of its orientations) unless
        given, and kept while the skill has data.
    """

    space: str = "position"
    reference: np.ndarray | None = None
    derived: bool = field(default=False, repr=False)   # reference from the data, not given

    def __post_init__(self) -> None:
        check_space(self.space)
        if self.reference is not None and self.space == "position":
            raise ValueError(f"Expected reference_orientation None with space 'position' (it "
                             f"is the reference of a 'pose' or 'pose+gripper' skill), got "
                             f"{self.reference!r}")
        if self.reference is not None:
            reference = _as_float_array(self.reference, "reference_orientation")
            if reference.shape != (4,) or not np.all(np.isfinite(reference)):
                raise ValueError(f"Expected reference_orientation as 4 finite numbers [qw, "
                                 f"qx, qy, qz], got {self.reference!r}")
            unit = _check_quaternions(reference[None, :])[0]
            # a stored reference is kept bit for bit when it is unit to rounding
            exact = abs(float(np.linalg.norm(reference)) - 1.0) <= 4 * np.finfo(float).eps
            self.reference = reference if exact else unit

    @property
    def is_pose(self) -> bool:
        return self.space != "position"

    @property
    def n_columns(self) -> int | None:
        """Columns of the trajectories the skill takes and predicts (None: any)."""
        return SPACES[self.space]

    @property
    def n_tangent(self) -> int | None:
        """Euclidean dimensions the model sees (None: as many as the columns)."""
        return None if self.n_columns is None else self.n_columns - 1

    @property
    def has_gripper(self) -> bool:
        return self.space == "pose+gripper"

    def check(self, trajectory) -> np.ndarray:
        """A pose trajectory (T, n_columns) as float64, T >= 2 and every value finite; a
        ValueError that says what came otherwise."""
        columns = f"[px, py, pz, qw, qx, qy, qz{', gripper' if self.has_gripper else ''}]"
        try:
            array = np.asarray(trajectory)
        except (TypeError, ValueError):      # ragged sequences: numpy refuses them
            array = None
        if (array is None or array.ndim != 2 or array.shape[1] != self.n_columns
                or array.dtype.kind not in "iuf"):
            what = ("a ragged sequence" if array is None
                    else f"{array.shape} of {array.dtype}")
            raise ValueError(f"Expected a {self.space} trajectory with shape (n_samples, "
                             f"{self.n_columns}) of numbers {columns}, got {what}")
        if array.shape[0] < 2:
            raise ValueError(f"Expected a {self.space} trajectory with at least 2 samples, got "
                             f"{array.shape[0]} (shape {array.shape})")
        finite = np.isfinite(array)
        if not np.all(finite):
            sample, column = (int(i) for i in np.argwhere(~finite)[0])
            names = columns[1:-1].split(", ")
            raise ValueError(f"Expected a {self.space} trajectory of finite numbers, got "
                             f"{array[sample, column]} at sample {sample}, column {column} "
                             f"({names[column]}); {np.count_nonzero(~finite)} non-finite "
                             f"values in all")
        return array.astype(float)

    def encode(self, trajectory, first: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """The model's coordinates of a trajectory, and the reference orientation they are
        taken about when it is not yet the frame's.

        Parameters
        ----------
        trajectory : array-like, shape (T, n_columns)
            In the skill's space (``"position"``: any number of columns, returned as it is).
        first : bool
            Whether the skill has no data (a reference derived from earlier data is then
            derived again).

        Returns
        -------
        tangent : ndarray, shape (T, n_tangent)
            :func:`to_tangent` of the trajectory (a position skill's trajectory as it came).
        reference : ndarray, shape (4,), or None
            The chordal mean orientation of this trajectory where it is to become the frame's
            reference, else None. The frame is not changed here: :meth:`adopt` it once the
            skill has taken the demonstration, so that a refused one changes nothing.
        """
        if not self.is_pose:
            return trajectory, None
        trajectory = self.check(trajectory)
        reference = None
        if self.reference is None or (first and self.derived):
            reference = mean_orientation(trajectory[:, 3:7])
        tangent = to_tangent(trajectory, self.reference if reference is None else reference)
        return tangent, reference

    def adopt(self, reference: np.ndarray | None) -> None:
        """Make ``reference`` (from :meth:`encode`) the frame's reference, derived from the
        data; None keeps the reference in use."""
        if reference is not None:
            self.reference = reference
            self.derived = True

    def decode(self, tangent: np.ndarray) -> np.ndarray:
        """The trajectories' own columns of the model's coordinates (..., T, n_tangent)."""
        if not self.is_pose:
            return tangent
        return from_tangent(tangent, self.active_reference)

    def orientation_tangent(self, quaternion, near: np.ndarray) -> np.ndarray:
        """Log_{q_ref} of one orientation (4,), on the branch of S^3 nearest ``near`` (3,)."""
        q = _check_quaternions(np.asarray(quaternion, dtype=float).reshape(1, 4))
        reference = Rotation.from_quat(self.active_reference, scalar_first=True)
        options = [log_map((reference.inv() * Rotation.from_quat(sign * q, scalar_first=True))
                        .as_quat(scalar_first=True))[0] for sign in (1.0, -1.0)]
        return min(options, key=lambda x: float(np.linalg.norm(x - near)))

    @property
    def active_reference(self) -> np.ndarray:
        """q_ref in use: the reference, or the identity before any data."""
        return np.array([1.0, 0, 0, 0]) if self.reference is None else self.reference
