"""A skill's training items and their exact edits (thesis §3.1 and §3.4, refinement).

:class:`TrainingSet` is the collaborator of :class:`teachable.Skill` that owns its items
(:class:`Demonstration`: context, path on the phase grid, ProMP weights, noise scale), the
trajectories' dimensions and the standardization: it encodes a path as ridge weights and adds,
replaces and removes items in the GP exactly, in O(m^2) (O(m) when a candidate set holds the
context's solve); with ``normalize=True`` the standardization follows the data and the GP is
refitted. The skill checks a path against its own settings (space, dimension names,
``context_phase``) before it hands it over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import (
    check_context,
    check_index,
    check_noise_scale,
    check_nonnegative,
    check_trajectory,
)
from .context_points import check_context_fits
from .gp.candidates import CandidateSet
from .gp.regressor import SharedKernelGP
from .gp.solver import NotPositiveDefiniteError
from .normalization import Standardization, estimate_standardization
from .promp import ProMPEncoder

__all__ = ["Demonstration", "TrainingSet", "MAX_WEIGHT", "call_gp"]

#: Largest magnitude of a ProMP weight (data units) a skill accepts: the GP and the learned
#: weight covariance form sums of the weights' squares, which must stay finite.
MAX_WEIGHT = 1e150


@dataclass(frozen=True)
class Demonstration:
    """One training item of a skill.

    Attributes
    ----------
    context : ndarray, shape (n_context_dims,)
    trajectory : ndarray, shape (n_steps, n_dims)
        The demonstration resampled onto the skill's phase grid.
    weights : ndarray, shape (n_basis, n_dims)
    noise_scale : float
        Its multiplier of sigma_s^2 (1 for a human demonstration; larger counts for less).
    """

    context: np.ndarray
    trajectory: np.ndarray
    weights: np.ndarray
    noise_scale: float = 1.0


def _check_encodable(on_phase: np.ndarray, weights: np.ndarray) -> None:
    """Refuse a trajectory whose phase samples or ProMP weights (n_basis, n_dims) overflow or
    exceed :data:`MAX_WEIGHT`: finite samples can still be too large to encode (a NaN is
    refused earlier, by the trajectory's check)."""
    if np.all(np.isfinite(on_phase)) and np.all(np.abs(weights) <= MAX_WEIGHT):
        return
    finite = np.all(np.isfinite(on_phase)) and np.all(np.isfinite(weights))
    got = (f"weights reach {float(np.max(np.abs(weights))):g}" if finite
           else "resampling or weights overflow")
    raise ValueError(f"Expected a trajectory the skill can encode with finite ProMP weights "
                     f"of magnitude at most {MAX_WEIGHT:g}, got one whose {got} (largest "
                     f"|sample| {float(np.max(np.abs(on_phase))):g})")


def call_gp(gp: SharedKernelGP, method, *args) -> None:
    """``method(*args)`` of ``gp``; a kernel matrix that is not positive definite is re-raised
    with the hyperparameters in use (the GP is unchanged: its edits roll back)."""
    try:
        method(*args)
    except NotPositiveDefiniteError as error:
        raise NotPositiveDefiniteError(
            f"{error}. The skill is unchanged (noise_={gp.noise_:g}, "
            f"kernel_={gp.kernel_}).") from None


class TrainingSet:
    """A skill's training items, in index order, and their exact edits of its GP.

    Parameters
    ----------
    encoder : ProMPEncoder
        Resamples paths onto the phase grid and encodes them as weights (n_basis, n_dims).
    gp : SharedKernelGP
        The GP whose data the items are (contexts -> flattened weights, model units).
    normalize : bool
        Standardize contexts and weights (:mod:`teachable.normalization`); every edit then
        refits the GP.
    n_dims : int, optional
        The trajectories' dimensions D if known before the first item.
    n_columns : int or None
        Columns of a path in the skill's space (a pose skill's 7 or 8; None: the model's D).
    dim_names : tuple of str, optional
        The names of those columns, if given.
    context_phase : float, optional
        Where the path passes through its context (which must then fit in its dimensions).

    Attributes
    ----------
    n_dims : int or None
        D (None until known); set by the first item.
    standardization : Standardization or None
        The standardization in use (``normalize=True`` with items), else None.
    """

    def __init__(self, encoder: ProMPEncoder, gp: SharedKernelGP, normalize: bool,
                 n_dims: int | None = None, n_columns: int | None = None,
                 dim_names: tuple[str, ...] | None = None,
                 context_phase: float | tuple[float, ...] | None = None) -> None:
        self.encoder, self.gp, self.normalize = encoder, gp, normalize
        self.n_dims = n_dims
        self._n_columns, self._dim_names = n_columns, dim_names
        self._context_phase = context_phase
        self.standardization: Standardization | None = None
        self._items: list[Demonstration] = []

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, index: int) -> Demonstration:
        return self._items[index]

    @property
    def items(self) -> tuple[Demonstration, ...]:
        """The items, in index order."""
        return tuple(self._items)

    @property
    def contexts(self) -> np.ndarray:
        """Their contexts, shape (m, n_context_dims) (empty (0, 0) before any)."""
        if not self._items:
            return np.zeros((0, 0))
        return np.array([d.context for d in self._items])

    def make(self, context: np.ndarray, trajectory, times,
             noise_scale: float = 1.0) -> Demonstration:
        """The item of a checked context and a path in model coordinates (checked here against
        D, the dimension names and ``context_phase``): the path resampled onto the phase grid
        and its ridge weights, all read-only."""
        n_dims = self.n_dims
        trajectory = check_trajectory(trajectory, n_dims if self._items else None)
        if n_dims is not None and trajectory.shape[1] != n_dims:
            raise ValueError(f"Expected trajectory with shape (n_steps, {n_dims}), "
                             f"got {trajectory.shape}")
        names = self._dim_names
        if names is not None and (self._n_columns or trajectory.shape[1]) != len(names):
            raise ValueError(f"Expected trajectory with {len(names)} dims (dim_names "
                             f"{list(names)}), got {trajectory.shape}")
        check_context_fits(self._context_phase, context.shape[0], trajectory.shape[1])
        with np.errstate(over="ignore", invalid="ignore"):
            on_phase = self.encoder.to_phase(trajectory, times)
            weights = self.encoder.encode_on_phase(on_phase)
        _check_encodable(on_phase, weights)
        for array in (context, on_phase, weights):
            array.flags.writeable = False
        return Demonstration(context, on_phase, weights, check_noise_scale(noise_scale))

    def add(self, demonstration: Demonstration, candidates: CandidateSet | None = None) -> int:
        """Append ``demonstration`` (O(m^2); O(m) with a ``candidates`` set that holds its
        context); returns its index."""
        self._check_candidates(candidates)
        if self.normalize:
            self._restandardize([*self._items, demonstration])
        else:
            call_gp(self.gp, self.gp.add, demonstration.context,
                    demonstration.weights.ravel(),
                    self._held_factor_row(demonstration.context, candidates),
                    demonstration.noise_scale)
        self._items.append(demonstration)
        self.n_dims = demonstration.trajectory.shape[1]
        return len(self._items) - 1

    def replace(self, index: int, demonstration: Demonstration) -> None:
        """Put ``demonstration`` in place of item ``index`` (checked), exactly, in O(m^2)."""
        if self.normalize:
            updated = list(self._items)
            updated[index] = demonstration
            self._restandardize(updated)
        else:
            call_gp(self.gp, self.gp.replace, index, demonstration.context,
                    demonstration.weights.ravel(), demonstration.noise_scale)
        self._items[index] = demonstration

    def remove(self, index: int) -> Demonstration:
        """Remove item ``index`` and return it; later indices shift down by one."""
        index = check_index(index, len(self._items))
        if self.normalize:
            self._restandardize(self._items[:index] + self._items[index + 1:])
        else:
            self.gp.remove(index)
        return self._items.pop(index)

    def find(self, context, tolerance: float = 1e-9) -> int | None:
        """Index of the item whose context is within ``tolerance`` (finite, >= 0), or None;
        ``context`` is checked even when there is no item."""
        tolerance = check_nonnegative(tolerance, "tolerance")
        context = check_context(context, self.gp.X_.shape[1] if self._items else None)
        if not self._items:
            return None
        distances = np.linalg.norm(self.contexts - context[None, :], axis=1)
        best = int(np.argmin(distances))
        return best if distances[best] <= tolerance else None

    def _restandardize(self, demonstrations: list[Demonstration]) -> None:
        """Refit the GP on ``demonstrations`` with their standardization (normalize=True);
        nothing changes if the kernel matrix is not positive definite."""
        if not demonstrations:
            self.standardization = None
            self.gp.set_hyperparameters(input_scale=None)
            self.gp.fit(np.zeros((0, 1)), np.zeros((0, 1)))
            return
        contexts = np.array([d.context for d in demonstrations])
        with np.errstate(over="ignore", invalid="ignore"):
            standardization = estimate_standardization(
                contexts, np.array([d.trajectory for d in demonstrations]),
                self.encoder.encode_on_phase(np.ones((self.encoder.n_steps, 1)))[:, 0])
            Y = np.array([standardization.to_model(d.weights).ravel() for d in demonstrations])
        if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(standardization.context_scale))
                and np.all(np.abs(Y) <= MAX_WEIGHT)):
            raise ValueError("Expected demonstrations the skill can standardize with finite "
                             "values (normalize=True), got contexts or trajectories so large "
                             "that their spread overflows; the skill is unchanged")
        old_standardization, old_scale = self.standardization, self.gp.input_scale_
        self.standardization = standardization
        scales = np.array([d.noise_scale for d in demonstrations])
        try:
            self.gp.set_hyperparameters(input_scale=standardization.context_scale)
            call_gp(self.gp, self.gp.fit, contexts, Y, scales)
        except NotPositiveDefiniteError:
            self.standardization = old_standardization
            self.gp.set_hyperparameters(input_scale=old_scale)
            raise

    def _check_candidates(self, candidates: CandidateSet | None) -> None:
        """Refuse a ``candidates`` of :meth:`add` that is not None or a set of this GP (the
        other model's check once the GP has data, as a set follows its GP from then on)."""
        if candidates is None:
            return
        if not isinstance(candidates, CandidateSet):
            raise ValueError(f"Expected candidates to be a CandidateSet, got "
                             f"{type(candidates).__name__}")
        if self.gp.n_samples and candidates.gp is not self.gp:
            raise ValueError("Expected candidates from this skill's candidate_set(), got a set "
                             "that follows another model")

    def _held_factor_row(self, context: np.ndarray,
                         candidates: CandidateSet | None) -> np.ndarray | None:
        """``L^-1 k(C, context)`` if ``candidates`` (checked by :meth:`_check_candidates`)
        holds ``context``: the GP then appends its factor row in O(m) instead of O(m^2)."""
        if candidates is None or self.gp.n_samples == 0:
            return None
        index = candidates.index_of(context)
        return None if index is None else candidates.factor_row(index)
