"""Checks of what is given to a store before anything is written."""

from __future__ import annotations

import json

import numpy as np

from .._config import check_fitted
from .._validation import check_context, check_noise_scale, check_times, check_trajectory
from ..persistence import fitted_settings
from ..skill import Skill
from ._log import LogState

__all__ = ["check_config", "check_item", "check_new_item", "check_fit", "check_shapes",
           "at_position"]


def check_shapes(state: LogState, context: np.ndarray, trajectory: np.ndarray) -> None:
    """A new item has the context size and dimensions of the store's first item."""
    if state.n_context_dims is None:
        return
    if context.shape != (state.n_context_dims,):
        raise ValueError(f"Expected context with shape ({state.n_context_dims},) "
                         f"like the store's earlier items, got {context.shape}")
    if trajectory.shape[1] != state.n_dims:
        raise ValueError(f"Expected trajectory with shape (n_samples, {state.n_dims}) like "
                         f"the store's earlier items, got {trajectory.shape}")


def check_config(skill_config: dict | Skill) -> dict:
    """The JSON-able settings of ``skill_config`` (a dict or an empty Skill), or ValueError."""
    if isinstance(skill_config, Skill):
        if len(skill_config):
            raise ValueError("Expected an empty Skill (or Skill.get_config()) as skill_config, "
                             f"got a skill with {len(skill_config)} demonstrations: record them "
                             f"with record_demonstration")
        skill_config = skill_config.get_config()
    if not isinstance(skill_config, dict):
        raise ValueError(f"Expected skill_config to be a dict from Skill.get_config() or a Skill, "
                         f"got {type(skill_config).__name__}")
    try:
        config = json.loads(json.dumps(skill_config, allow_nan=False))
        Skill.from_config(config)
    except (TypeError, ValueError, KeyError, RecursionError) as error:
        raise ValueError(f"Expected skill_config to be a JSON-able dict from Skill.get_config(), "
                         f"got one that fails: {type(error).__name__}: {error}") from None
    return config


def check_item(context, trajectory, times, context_optional: bool = False):
    """Validated (context, trajectory, times) of an item to record."""
    context = None if (context is None and context_optional) else check_context(context)
    trajectory = check_trajectory(trajectory)
    if times is not None:
        times = check_times(times, trajectory.shape[0])
    return context, trajectory, times


def check_new_item(item) -> tuple:
    """A validated (context, trajectory, times, noise_scale) of an item given as (context,
    trajectory, times) or (context, trajectory, times, noise_scale)."""
    if not isinstance(item, (tuple, list)) or len(item) not in (3, 4):
        raise ValueError(f"Expected an item (context, trajectory, times[, noise_scale]), got "
                         f"{type(item).__name__} {str(item)[:60]}")
    noise_scale = check_noise_scale(item[3]) if len(item) == 4 else 1.0
    return (*check_item(*item[:3]), noise_scale)


def check_fit(fitted: Skill | dict, skill: Skill) -> dict:
    """The fitted hyperparameters of ``fitted`` (a fitted skill of the settings of the store's
    ``skill``, its settings, or their ``"fitted"`` part), checked; ValueError otherwise."""
    config, n_dims = skill.get_config(), skill.n_dims
    if fitted is skill:
        fitted = fitted_settings(skill)
        if fitted is None:
            raise ValueError("Expected the store's skill to be fitted in place (or a fitted "
                             "skill to record), got a skill that was never fitted")
    elif isinstance(fitted, Skill):
        settings = fitted.get_config()
        if not fitted.fitted_:
            raise ValueError("Expected a fitted skill (after fit_hyperparameters), got one "
                             "that was never fitted")
        own = {k: v for k, v in settings.items() if k != "fitted"}
        if own != {k: v for k, v in config.items() if k != "fitted"}:
            different = sorted(k for k in own.keys() | config.keys() - {"fitted"}
                               if own.get(k) != config.get(k))
            raise ValueError(f"Expected a skill of the store's settings, got one whose "
                             f"{', '.join(different)} differ")
        fitted = fitted_settings(fitted)
    elif isinstance(fitted, dict) and "kernel_" not in fitted:
        if "fitted" not in fitted:
            raise ValueError("Expected fitted hyperparameters (a fitted Skill, its "
                             "get_config() or that config's 'fitted'), got settings without "
                             "a fit")
        fitted = fitted["fitted"]
    if not isinstance(fitted, dict):
        raise ValueError(f"Expected a fitted Skill or a dict of fitted hyperparameters, got "
                         f"{type(fitted).__name__}")
    fitted = check_fitted(fitted)        # names a NaN, inf or wrong type before the JSON text
    try:
        fitted = json.loads(json.dumps(fitted, allow_nan=False))
    except (TypeError, ValueError, RecursionError) as error:
        raise ValueError(f"Expected fitted hyperparameters of JSON values (numbers, strings, "
                         f"lists, dicts), got ones that are not: {error}") from None
    noise = fitted.get("promp_noise_")
    if noise is not None and n_dims is not None and len(noise) != n_dims:
        raise ValueError(f"Expected fitted promp_noise_ with {n_dims} values (the store's "
                         f"dimensions), got {len(noise)}")
    return fitted


def at_position(n_items: int, index: int, function, *args):
    """``function(*args)``; a ValueError of one item among several names its position."""
    try:
        return function(*args)
    except ValueError as error:
        if n_items == 1:
            raise
        raise ValueError(f"item {index} of {n_items}: {error}") from None
