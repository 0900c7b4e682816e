"""Fitting a skill's hyperparameters so that the fit does not collapse, and saying when it does.

:meth:`teachable.Skill.fit_hyperparameters` maximises the isotropic log marginal likelihood of
the weights (thesis §3.1; the learned covariance's band is then fitted by leave-one-out,
:mod:`teachable.band_fit`). Two things make that fit trustworthy on real data, whatever the
units:

* **bounds and starts relative to the data.** A kernel whose bounds are scikit-learn's defaults,
  (1e-5, 1e5) in any units, gets instead length scales within ``[1e-2, 1e2]`` times the spread
  of the contexts, an amplitude within ``[1e-3, 1e3]`` times the weights' variance, the noise
  sigma_s^2 within ``[1e-8, 10]`` times it, and one more start at those data-scaled values
  (spread, variance, a tenth of it for the noise) beside the current hyperparameters. With the
  learned weight covariance the fitted amplitude is then set to one (``B`` carries the scale).
  Every fit plans so, from the spread and the variance of the data of now: a fit after
  demonstrations were added starts from the previous fit's values, with the bounds, the
  data-scaled start and the hyperprior of a first fit (the bounds the library chose are not
  taken for a user's). Bounds a user chose are kept as they are.
* **warnings a user can act on** (:class:`HyperparameterBoundWarning`): the thesis' model warns
  for every hyperparameter that ends at a bound (a length scale at its lower bound: the contexts
  explain nothing; at its upper bound: the context is ignored); the learned covariance warns once
  for everything that makes the gate distrust the fit (:func:`warn_untrusted`); both say what to
  change in Python and on the command line (:data:`ADVICE`).

The observation noise sigma_ProMP^2 is fitted per dimension from the ridge residuals of the
demonstrations, ``sum |tau_d - Phi w_d|^2 / (m (T - tr H))`` with ``H`` the ridge hat matrix.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .gp.kernels import clone_kernel

if TYPE_CHECKING:
    from .gp.numpy_kernels import Kernel

__all__ = ["HyperparameterBoundWarning", "FitPlan", "plan_fit", "residual_noise",
           "warn_at_bounds", "warn_untrusted", "untrusted_at_bounds", "same_contexts", "SkillFit",
           "fit_skill"]

#: scikit-learn's default bounds of every kernel hyperparameter.
SKLEARN_DEFAULT_BOUNDS = (1e-5, 1e5)

#: Bounds relative to the data (see the module docstring).
LENGTH_SCALE_RANGE = (1e-2, 1e2)
AMPLITUDE_RANGE = (1e-3, 1e3)
NOISE_RANGE = (1e-8, 1e1)


class HyperparameterBoundWarning(UserWarning):
    """A fitted hyperparameter ended at one of its bounds (named in the message): the optimum
    lies beyond the range searched, or the data say nothing about it."""


@dataclass(frozen=True)
class FitPlan:
    """How to fit: the kernel with its bounds, the bounds of every log-hyperparameter, starts.

    Attributes
    ----------
    kernel : Kernel
        The kernel in use, with data-relative bounds where it had the defaults.
    bounds : ndarray, shape (n_theta, 2) or None
        Log-space bounds in the order of ``SharedKernelGP.hyperparameter_names`` (None: the
        GP's defaults).
    starts : list of ndarray
        Starting points besides the current hyperparameters.
    """

    kernel: Kernel
    bounds: np.ndarray | None
    starts: list
    log_prior: object = None


def _has_default_bounds(kernel: Kernel) -> bool:
    free = [h for h in kernel.hyperparameters if not h.fixed]
    return bool(free) and all(np.allclose(np.asarray(h.bounds, dtype=float).reshape(-1, 2),
                                          [SKLEARN_DEFAULT_BOUNDS]) for h in free)


def _relative(kernel: Kernel, spread: np.ndarray, variance: float | None) -> tuple[Kernel, dict]:
    """A copy of ``kernel`` with data-relative bounds, and its data-scaled values by name;
    ``variance=None`` fixes the amplitudes at one instead (the learned covariance carries the
    scale)."""
    params, values = {}, {}
    for h in kernel.hyperparameters:
        if h.fixed:
            continue
        size = h.n_elements
        if variance is None and h.name.endswith("constant_value"):
            params[h.name], params[f"{h.name}_bounds"] = 1.0, "fixed"
            continue
        if h.name.endswith("length_scale"):
            scale = spread if size == spread.size else np.full(size, spread.mean())
            (low, high), start = LENGTH_SCALE_RANGE, scale
        elif h.name.endswith("noise_level"):
            scale = np.full(size, variance or 1.0)
            (low, high), start = NOISE_RANGE, 0.1 * scale
        else:   # amplitudes (constant_value) and anything else of the weights' scale
            scale = np.full(size, variance or 1.0)
            (low, high), start = AMPLITUDE_RANGE, scale
        bounds = np.column_stack([low * scale, high * scale])
        params[f"{h.name}_bounds"] = tuple(bounds[0]) if size == 1 else bounds
        values[h.name] = float(start[0]) if size == 1 else start
    return clone_kernel(kernel).set_params(**params), values


def plan_fit(kernel: Kernel, noise: float, contexts: np.ndarray, output_variance: float,
             fit_noise: bool, *, fixed_amplitude: bool = False) -> FitPlan:
    """Bounds and starts for a fit (see the module docstring).

    Parameters
    ----------
    kernel : Kernel
        The kernel in use (the fit starts from it).
    noise : float
        The sigma_s^2 in use.
    contexts : ndarray, shape (m, n_context_dims)
        In the kernel's input units.
    output_variance : float
        The scale of the weights' variance in the model's units.
    fit_noise : bool
    fixed_amplitude : bool
        Keep the kernel's amplitude at one.
    """
    if not _has_default_bounds(kernel):
        return FitPlan(kernel, None, [])
    spread = contexts.std(axis=0) if contexts.shape[0] > 1 else np.ones(contexts.shape[1])
    # contexts that do not vary beyond round-off have no scale of their own: unit scale
    top = float(spread.max()) if _contexts_vary(contexts) else 1.0
    spread = np.where(spread > 1e-3 * top, spread, top)
    variance = output_variance if np.isfinite(output_variance) and output_variance > 0 else 1.0
    relative, values = _relative(kernel, spread, None if fixed_amplitude else variance)
    start = clone_kernel(relative).set_params(**values).theta
    bounds = [relative.bounds.reshape(-1, 2)]
    if fit_noise:
        bounds.append(np.log([[NOISE_RANGE[0] * variance, NOISE_RANGE[1] * variance]]))
        start = np.append(start, np.log(0.1 * variance))
    return FitPlan(relative, np.vstack(bounds), [start],
                   _length_scale_prior(relative, spread, len(start)))


#: Standard deviation, in log space, of the hyperprior on each length scale (a factor e).
LENGTH_SCALE_PRIOR_STD = 1.0


def _length_scale_prior(kernel: Kernel, spread: np.ndarray, n_theta: int):
    """A log-normal hyperprior on each length scale, centred on the contexts' spread: with a
    handful of demonstrations the likelihood alone often runs to a bound (the contexts
    'explain nothing'); the prior keeps a length scale near the data's scale unless the data
    clearly say otherwise."""
    centres = np.full(n_theta, np.nan)
    index = 0
    for h in kernel.hyperparameters:
        if h.fixed:
            continue
        if h.name.endswith("length_scale"):
            scale = spread if h.n_elements == spread.size else np.full(h.n_elements,
                                                                       spread.mean())
            centres[index:index + h.n_elements] = np.log(scale)
        index += h.n_elements
    used = np.isfinite(centres)
    if not used.any():
        return None
    variance = LENGTH_SCALE_PRIOR_STD ** 2

    def log_prior(theta):
        difference = np.where(used, theta - np.where(used, centres, 0.0), 0.0)
        return float(-0.5 * np.sum(difference ** 2) / variance), -difference / variance
    return log_prior


def residual_noise(on_phase: np.ndarray, weights: np.ndarray, basis: np.ndarray,
                   ridge: float) -> np.ndarray:
    """sigma_ProMP,d^2 per dimension from the ridge residuals, shape (n_dims,).

    Parameters
    ----------
    on_phase : ndarray, shape (m, n_steps, n_dims)
        The demonstrations on the phase grid.
    weights : ndarray, shape (m, n_basis, n_dims)
        Their ridge weights.
    basis : ndarray, shape (n_steps, n_basis)
    ridge : float
    """
    residuals = on_phase - np.einsum("tn,knd->ktd", basis, weights)
    singular = np.linalg.svd(basis, compute_uv=False) ** 2
    hat_trace = float(np.sum(singular / (singular + ridge))) if ridge > 0 else float(
        np.count_nonzero(singular > 1e-12 * singular.max()))
    n_steps = basis.shape[0]
    dof = max(n_steps - hat_trace, 1.0) * on_phase.shape[0]
    return np.einsum("ktd,ktd->d", residuals, residuals) / dof


def warn_at_bounds(at_bounds: list[tuple[str, str, float]], what: str) -> list[str]:
    """Issue one :class:`HyperparameterBoundWarning` per entry; return the messages."""
    messages = []
    for name, side, value in at_bounds:
        hint = {"lower": "the data do not constrain it from below",
                "upper": "the data do not constrain it from above"}[side]
        advice = ADVICE
        if name.endswith("length_scale") or "length_scale[" in name:
            hint = ("the contexts explain (almost) nothing: the skill predicts the context-free "
                    "mean" if side == "lower" else "the prediction (almost) ignores the context")
        elif name == "noise":
            hint = ("the mean passes through every demonstration: nothing tells a person's "
                    "imperfection apart" if side == "lower" else
                    "the demonstrations are explained as noise")
            advice = NOISE_ADVICE
        message = (f"{what}: the fitted {name} = {value:.3g} is at its {side} bound ({hint}); "
                   f"{advice}")
        warnings.warn(message, HyperparameterBoundWarning, stacklevel=3)
        messages.append(message)
    return messages


def untrusted_at_bounds(at_bounds: list[tuple[str, str, float]]) -> tuple[str, ...]:
    """The bound hits after which the safety gate must not trust the fit's band (beyond the
    thesis): a length scale at either bound (the contexts explain nothing, or are ignored) and
    the kernel's amplitude at its lower bound (the band shrinks towards nothing everywhere).

    Not listed: an amplitude, sigma_s^2 or kappa at its upper bound (they only widen the band),
    and sigma_s^2 or kappa at its lower bound, which precise demonstrations and demonstrations
    that vary in a few directions reach as a matter of course (2 of the 9 vendored real tasks
    do, and their leave-one-out coverage is as good as the others'); they make the band tight
    at the demonstrations, not everywhere.

    Parameters
    ----------
    at_bounds : list of (name, side, value)
        As :meth:`~teachable.gp.likelihood.HyperparameterFit.at_bounds` gives them.

    Returns
    -------
    tuple of str
        One reason per untrusted hit, e.g. ``"noise = 1e-08 at its lower bound"``.
    """
    reasons = []
    for name, side, value in at_bounds:
        if "length_scale" in name or (side == "lower" and "constant_value" in name):
            reasons.append(f"{name} = {value:.3g} at its {side} bound")
    return tuple(reasons)


@dataclass(frozen=True)
class SkillFit:
    """What :func:`fit_skill` fitted besides the GP's kernel and noise.

    Attributes
    ----------
    promp_noise : ndarray of shape (n_dims,), or None
        sigma_ProMP,d^2 in the model's units (None if not fitted).
    warnings : list of str
        The messages of the :class:`HyperparameterBoundWarning` issued.
    untrusted : tuple of str
        Why the gate must not trust this fit (:func:`untrusted_at_bounds`; empty: it may).
    """

    promp_noise: np.ndarray | None
    warnings: list
    untrusted: tuple = ()


def fit_skill(skill, fit_noise: bool, n_restarts: int, random_state,
              fit_promp_noise: bool) -> SkillFit:
    """Fit a skill's mean (the kernel and sigma_s^2, with the plan of :func:`plan_fit`) and
    sigma_ProMP^2 from the residuals.

    The kernel and sigma_s^2 maximise the isotropic marginal likelihood of the weights, in
    which every weight direction counts by how much it varies: the directions that carry the
    path's dependence on the context are heard however many small ones the context does not
    explain. Under one learned ``B`` every direction would count the same and a few
    demonstrations of many weights would vote the context out (``B`` whitens them all);
    with the learned covariance the amplitude is then set to one (``B`` carries the scale,
    sigma_s^2 keeps its ratio to the amplitude), and :func:`teachable.band_fit.fit_band` fits
    the band. With ``fit_noise=False`` the amplitude and sigma_s^2 are kept as they are.
    """
    gp = skill.gp
    learned = skill.weight_covariance == "learned"
    X = gp.X_ if gp.input_scale_ is None else gp.X_ / gp.input_scale_
    variance = float(np.mean(gp.centred_outputs() ** 2))
    fixed_amplitude = learned and not fit_noise
    plan = plan_fit(_planned_kernel(gp.kernel, gp.kernel_), gp.noise_, X, variance, fit_noise,
                    fixed_amplitude=fixed_amplitude)
    if plan.kernel is not gp.kernel_:   # data-relative bounds: the GP must fit with them
        gp.set_hyperparameters(kernel=plan.kernel)
    result = gp.fit_hyperparameters(fit_noise=fit_noise, n_restarts=n_restarts,
                                    random_state=random_state, bounds=plan.bounds,
                                    starts=plan.starts, log_prior=plan.log_prior)
    if learned and not fixed_amplitude:
        _unit_amplitude(gp)
    promp_noise = None
    if fit_promp_noise:
        demonstrations = skill.demonstrations
        scale = (np.ones(skill.n_dims) if skill.standardization_ is None
                 else skill.standardization_.scale)
        promp_noise = np.maximum(residual_noise(
            np.array([d.trajectory for d in demonstrations]),
            np.array([d.weights for d in demonstrations]), skill.encoder.basis,
            skill.ridge) / scale ** 2, 1e-12)
    at_bounds = result.at_bounds()
    messages = [] if learned else warn_at_bounds(at_bounds, "Skill.fit_hyperparameters")
    same = same_contexts(gp.X_)
    if same and not learned:        # the learned model warns once with every reason
        warn_untrusted(same, "Skill.fit_hyperparameters")
    return SkillFit(promp_noise, messages, same + untrusted_at_bounds(at_bounds))


def same_contexts(contexts: np.ndarray) -> tuple[str, ...]:
    """The reason the gate must not trust a fit whose contexts are all the same (to 1e-9 of
    their magnitude), e.g. demonstrations that all end at one place, with the end as the
    context: nothing can tell them apart, whatever the kernel (empty otherwise)."""
    contexts = np.asarray(contexts, dtype=float)
    if contexts.shape[0] < 2 or _contexts_vary(contexts):
        return ()
    return (f"the contexts do not vary: all {contexts.shape[0]} demonstrations have the "
            f"context {np.array2string(contexts[0], precision=4)}",)


def _contexts_vary(contexts: np.ndarray) -> bool:
    """Whether some of ``contexts`` (m, n_context_dims) differ from the others by more than
    1e-9 of their magnitude (round-off does not count)."""
    if contexts.shape[0] < 2 or contexts.size == 0:
        return False
    tiny = 1e-9 * max(float(np.abs(contexts).max()), 1.0)
    return float(np.ptp(contexts, axis=0).max()) > tiny


def _planned_kernel(passed: Kernel, in_use: Kernel) -> Kernel:
    """The kernel a fit plans from: the kernel as passed at the values in use when the passed
    one has scikit-learn's default bounds (the bounds in use are then the library's, planned
    for the data of an earlier fit), else the kernel in use.

    Parameters
    ----------
    passed : Kernel
        The kernel as the user passed it (:attr:`SharedKernelGP.kernel`).
    in_use : Kernel
        The kernel in use (:attr:`SharedKernelGP.kernel_`), of the same structure.
    """
    if not _has_default_bounds(passed) or _has_default_bounds(in_use):
        return in_use
    values = in_use.get_params()
    free = {h.name: values[h.name] for h in passed.hyperparameters
            if not h.fixed and h.name in values}
    return clone_kernel(passed).set_params(**free)


def _unit_amplitude(gp) -> None:
    """``sigma_k^2 k(c, c') -> k(c, c')`` and ``sigma_s^2 -> sigma_s^2 / sigma_k^2`` for a
    kernel ``ConstantKernel * k`` (the posterior mean is unchanged; the learned ``B`` carries
    the scale); other kernels are kept as they are."""
    kernel = gp.kernel_
    if not (type(kernel).__name__ == "Product"                 # either kernel family
            and type(kernel.k1).__name__ == "ConstantKernel"):
        return
    amplitude = float(kernel.k1.constant_value)
    if not (np.isfinite(amplitude) and amplitude > 0):
        return
    unit = clone_kernel(kernel).set_params(k1__constant_value=1.0,
                                           k1__constant_value_bounds="fixed")
    gp.set_hyperparameters(kernel=unit, noise=gp.noise_ / amplitude)


#: What a user can do about a fit the gate does not trust, through the API and the CLI.
ADVICE = ("add demonstrations at contexts that differ more, or that the context really "
          "determines; or fix the kernel: in Python Skill(kernel=ConstantKernel(1.0) * "
          "RBF(L, 'fixed')) and fit_hyperparameters(), on the command line teachable import "
          "... --length-scale L (--no-fit keeps every given value), or --model thesis")


#: What a user can do about sigma_s^2 at a bound of its range.
NOISE_ADVICE = ("add demonstrations repeated at one context (they show a person's imperfection), "
                "or keep sigma_s^2 as given: in Python fit_hyperparameters(fit_noise=False), on "
                "the command line teachable store-fit ... --keep-noise")


def warn_untrusted(reasons: tuple[str, ...], what: str) -> None:
    """One :class:`HyperparameterBoundWarning` naming every reason the gate will not trust a
    fit, and what the user can do about it (nothing if ``reasons`` is empty)."""
    if reasons:
        warnings.warn(f"{what}: the safety gate will certify nothing with this fit "
                      f"({'; '.join(reasons)}); {ADVICE}", HyperparameterBoundWarning,
                      stacklevel=3)
