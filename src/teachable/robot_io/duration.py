"""How long a movement takes, learned from the demonstrations' own time stamps.

A skill's phase hides time: every demonstration is resampled onto z in [0, 1]. What is left of
time is each demonstration's duration ``d_i = t_last - t_first``. :class:`DurationModel` learns
it over the contexts like any other output of the skill: a one-output
:class:`~teachable.gp.regressor.SharedKernelGP` on ``log d`` (durations are positive and vary by
factors), so a prediction has a duration and an uncertainty (the log-normal's median
``exp(mu)`` and ``std`` of ``log d``).

Hyperparameters: contexts standardized (divided by their standard deviation), a squared-exponential
kernel of unit length scale and signal variance ``max(var(log d), 0.05^2)``, the prior mean the
mean of ``log d``, and the noise, the demonstrators' own scatter of durations, fitted by the
marginal likelihood when there are at least three demonstrations (else a quarter of the signal
variance).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._validation import check_context, check_contexts
from ..gp.numpy_kernels import RBF, ConstantKernel
from ..gp.regressor import SharedKernelGP

__all__ = ["Duration", "DurationModel"]

#: The smallest signal standard deviation of log durations (5 %).
MIN_LOG_STD = 0.05


@dataclass(frozen=True)
class Duration:
    """The learned duration at one context.

    Attributes
    ----------
    seconds : float
        ``exp(mu)``, the median of the predicted log-normal duration.
    log_std : float
        Posterior standard deviation of ``log d`` (how well the duration is known there).
    n_demonstrations : int
        How many timed demonstrations it was learned from.
    """

    seconds: float
    log_std: float
    n_demonstrations: int


class DurationModel:
    """A GP over contexts of the demonstrations' log durations.

    Parameters
    ----------
    contexts : array-like, shape (m, n_context_dims)
    durations : array-like, shape (m,)
        Seconds, each > 0.
    """

    def __init__(self, contexts, durations) -> None:
        contexts = check_contexts(contexts)
        durations = np.asarray(durations, dtype=float)
        if durations.shape != (contexts.shape[0],) or contexts.shape[0] == 0:
            raise ValueError(f"Expected one duration per context ({contexts.shape[0]}, at least "
                             f"one), got shape {durations.shape}")
        if not np.all(np.isfinite(durations)) or np.any(durations <= 0):
            raise ValueError(f"Expected positive finite durations, got {durations.tolist()}")
        log_durations = np.log(durations)
        signal = max(float(np.var(log_durations)), MIN_LOG_STD**2)
        scale = contexts.std(axis=0)
        self.gp = SharedKernelGP(ConstantKernel(signal, "fixed") * RBF(
            np.ones(contexts.shape[1]), "fixed"), noise=signal / 4, prior_mean="mean")
        self.gp.set_hyperparameters(input_scale=np.where(scale > 0, scale, 1.0))
        self.gp.fit(contexts, log_durations[:, None])
        if contexts.shape[0] >= 3:
            with warnings.catch_warnings():         # a noise at its bound is still a noise
                warnings.simplefilter("ignore")
                self.gp.fit_hyperparameters(fit_noise=True)
        self.n_demonstrations = contexts.shape[0]

    @classmethod
    def from_items(cls, items) -> DurationModel | None:
        """The model of a store's items (:class:`teachable.store.Item`: ``context``,
        ``times``), from those with time stamps; None when none has them."""
        timed = [item for item in items if item.times is not None]
        if not timed:
            return None
        return cls([item.context for item in timed],
                   [item.times[-1] - item.times[0] for item in timed])

    @classmethod
    def from_session(cls, session) -> DurationModel | None:
        """The model of a :class:`~teachable.teaching.TeachingSession`'s items that came with
        time stamps (a teacher's :class:`~teachable.teaching.TimedDemonstration`, or
        ``times=``); a correction that replaced an item of the session stands in its place.
        None when none has them (a teacher that answers with arrays)."""
        kept: list = []
        for item in session.items:
            if item.source == "refinement" and item.replaced is not None:
                same = [i for i, k in enumerate(kept) if np.array_equal(k.context, item.context)]
                if same:
                    del kept[same[-1]]
            kept.append(item)
        return cls.from_items(kept)

    def predict(self, context) -> Duration:
        """The duration at ``context`` (shape (n_context_dims,))."""
        context = check_context(context, self.gp.X_.shape[1])
        mean, variance = self.gp.predict(context[None])
        return Duration(float(np.exp(mean[0, 0])), float(np.sqrt(variance[0])),
                        self.n_demonstrations)
