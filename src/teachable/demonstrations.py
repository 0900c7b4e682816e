"""A skill's training items and their exact edits (thesis §3.1 and §3.4, refinement).

:class:`DemonstrationsMixin` holds the part of :class:`teachable.Skill` that adds, replaces and
removes demonstrations: each one is resampled onto the phase, encoded as ridge weights and handed
to the GP, in O(m^2) (O(m) when a candidate set holds the context's solve); with
``normalize=True`` the standardization follows the data and the GP is refitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import check_context, check_index, check_noise_scale, check_trajectory
from .context_points import check_context_fits
from .gp.candidates import CandidateSet
from .gp.solver import NotPositiveDefiniteError
from .normalization import estimate_standardization

__all__ = ["Demonstration", "DemonstrationsMixin", "MAX_WEIGHT"]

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


class DemonstrationsMixin:
    """Adding, replacing and removing a :class:`teachable.Skill`'s demonstrations (the skill
    provides ``encoder``, ``gp``, ``normalize``, ``context_phase``, ``dim_names``,
    ``_n_dims``, ``_demonstrations`` and ``_standardization``)."""

    def _make_demonstration(self, context, trajectory, times,
                            noise_scale: float = 1.0) -> Demonstration:
        context = check_context(context, self.n_context_dims)
        trajectory = self._encode_space(trajectory)
        trajectory = check_trajectory(trajectory, self._n_dims if self._demonstrations else None)
        if self._n_dims is not None and trajectory.shape[1] != self._n_dims:
            raise ValueError(f"Expected trajectory with shape (n_steps, {self._n_dims}), "
                             f"got {trajectory.shape}")
        if (self.dim_names is not None
                and self._n_columns(trajectory.shape[1]) != len(self.dim_names)):
            raise ValueError(f"Expected trajectory with {len(self.dim_names)} dims (dim_names "
                             f"{list(self.dim_names)}), got {trajectory.shape}")
        check_context_fits(self.context_phase, context.shape[0], trajectory.shape[1])
        with np.errstate(over="ignore", invalid="ignore"):
            on_phase = self.encoder.to_phase(trajectory, times)
            weights = self.encoder.encode_on_phase(on_phase)
        _check_encodable(on_phase, weights)
        for array in (context, on_phase, weights):
            array.flags.writeable = False
        return Demonstration(context, on_phase, weights, check_noise_scale(noise_scale))

    def _outputs(self, weights: np.ndarray) -> np.ndarray:
        """The GP's outputs of data-unit weights (n_basis, n_dims): flattened model units."""
        if self._standardization is None:
            return weights.ravel()
        return self._standardization.to_model(weights).ravel()

    def _restandardize(self, demonstrations: list[Demonstration]) -> None:
        """Refit the GP on ``demonstrations`` with their standardization (normalize=True);
        the skill is unchanged if the kernel matrix is not positive definite."""
        if not demonstrations:
            self._standardization = None
            self.gp.set_hyperparameters(input_scale=None)
            self.gp.fit(np.zeros((0, 1)), np.zeros((0, 1)))
            return
        contexts = np.array([d.context for d in demonstrations])
        with np.errstate(over="ignore", invalid="ignore"):
            standardization = estimate_standardization(
                contexts, np.array([d.trajectory for d in demonstrations]),
                self.encoder.encode_on_phase(np.ones((self.n_steps, 1)))[:, 0])
            Y = np.array([standardization.to_model(d.weights).ravel() for d in demonstrations])
        if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(standardization.context_scale))
                and np.all(np.abs(Y) <= MAX_WEIGHT)):
            raise ValueError("Expected demonstrations the skill can standardize with finite "
                             "values (normalize=True), got contexts or trajectories so large "
                             "that their spread overflows; the skill is unchanged")
        old_standardization, old_scale = self._standardization, self.gp.input_scale_
        self._standardization = standardization
        scales = np.array([d.noise_scale for d in demonstrations])
        try:
            self.gp.set_hyperparameters(input_scale=standardization.context_scale)
            self._gp_call(self.gp.fit, contexts, Y, scales)
        except NotPositiveDefiniteError:
            self._standardization = old_standardization
            self.gp.set_hyperparameters(input_scale=old_scale)
            raise

    def add_demonstration(self, context, trajectory, times=None, *,
                          candidates: CandidateSet | None = None,
                          noise_scale: float = 1.0) -> int:
        """Add a demonstration; O(m^2) (one new row of the Cholesky factor).

        Parameters
        ----------
        context : array-like, shape (n_context_dims,)
            E.g. the goal position the demonstration reaches.
        trajectory : array-like, shape (n_samples, n_dims)
            The recorded samples, any number >= 2; resampled onto ``n_steps`` phase values.
        times : array-like, shape (n_samples,), optional
            Time stamps of the samples (default: equally spaced).
        candidates : CandidateSet, optional
            A candidate set of this skill (from :meth:`candidate_set`) that holds ``context``
            among its candidates, e.g. the set a request was chosen from: the new factor row
            is then read from its solves, O(m) instead of O(m^2). Ignored if it does not hold
            the context.
        noise_scale : float
            This item's multiplier of sigma_s^2 (> 0): a self-explored sample can be given a
            larger noise than a human demonstration so that it counts for less (exact; only
            its diagonal entry of the kernel matrix changes, still O(m^2)).

        Returns
        -------
        index : int
            Position of the demonstration (indices shift down when an earlier one is removed).
        """
        demonstration = self._make_demonstration(context, trajectory, times, noise_scale)
        if self.normalize:
            self._restandardize([*self._demonstrations, demonstration])
        else:
            self._gp_call(self.gp.add, demonstration.context, demonstration.weights.ravel(),
                          self._held_factor_row(demonstration.context, candidates),
                          demonstration.noise_scale)
        self._demonstrations.append(demonstration)
        self._n_dims = demonstration.trajectory.shape[1]
        return len(self._demonstrations) - 1

    def replace_demonstration(self, index: int, trajectory, context=None, times=None, *,
                              noise_scale: float | None = None) -> None:
        """Replace demonstration ``index`` (thesis §3.4, refinement), exactly, in O(m^2).

        Parameters
        ----------
        index : int
        trajectory : array-like, shape (n_samples, n_dims)
            The corrected trajectory.
        context : array-like, shape (n_context_dims,), optional
            A new context (e.g. where the corrected movement really ended); default: keep it.
        times : array-like, shape (n_samples,), optional
        noise_scale : float, optional
            The item's new multiplier of sigma_s^2 (a human correction of an explored sample:
            1); default: keep it.
        """
        index = check_index(index, len(self._demonstrations))
        old = self._demonstrations[index]
        if context is None:
            context = old.context
        demonstration = self._make_demonstration(
            context, trajectory, times, old.noise_scale if noise_scale is None else noise_scale)
        if self.normalize:
            updated = list(self._demonstrations)
            updated[index] = demonstration
            self._restandardize(updated)
        else:
            self._gp_call(self.gp.replace, index, demonstration.context,
                          demonstration.weights.ravel(), demonstration.noise_scale)
        self._demonstrations[index] = demonstration

    def remove_demonstration(self, index: int) -> Demonstration:
        """Remove demonstration ``index`` and return it; later indices shift down by one."""
        index = check_index(index, len(self._demonstrations))
        if self.normalize:
            self._restandardize(self._demonstrations[:index] + self._demonstrations[index + 1:])
        else:
            self.gp.remove(index)
        return self._demonstrations.pop(index)

    def find_demonstration(self, context, tolerance: float = 1e-9) -> int | None:
        """Index of the demonstration whose context is within ``tolerance``, or None."""
        if not self._demonstrations:
            return None
        context = check_context(context, self.n_context_dims)
        distances = np.linalg.norm(self.contexts - context[None, :], axis=1)
        best = int(np.argmin(distances))
        return best if distances[best] <= tolerance else None

    def _gp_call(self, method, *args) -> None:
        try:
            method(*args)
        except NotPositiveDefiniteError as error:
            raise NotPositiveDefiniteError(
                f"{error}. The skill is unchanged (noise_={self.noise_:g}, "
                f"kernel_={self.kernel_}).") from None

    def _held_factor_row(self, context: np.ndarray,
                         candidates: CandidateSet | None) -> np.ndarray | None:
        """``L^-1 k(C, context)`` if ``candidates`` follows this skill's GP and holds
        ``context``: the GP then appends its factor row in O(m) instead of O(m^2)."""
        if candidates is None or self.gp.n_samples == 0:
            return None
        if not isinstance(candidates, CandidateSet):
            raise ValueError(f"Expected candidates to be a CandidateSet, got "
                             f"{type(candidates).__name__}")
        if candidates.gp is not self.gp:
            raise ValueError("Expected candidates from this skill's candidate_set(), got a set "
                             "that follows another model")
        index = candidates.index_of(context)
        return None if index is None else candidates.factor_row(index)
