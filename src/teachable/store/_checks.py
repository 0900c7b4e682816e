"""Checks of what is given to a store before anything is written."""

from __future__ import annotations

import json

import numpy as np

from .._validation import check_context, check_times, check_trajectory
from ..skill import Skill
from ._log import LogState

__all__ = ["check_config", "check_item", "check_shapes", "at_position"]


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


def at_position(n_items: int, index: int, function, *args):
    """``function(*args)``; a ValueError of one item among several names its position."""
    try:
        return function(*args)
    except ValueError as error:
        if n_items == 1:
            raise
        raise ValueError(f"item {index} of {n_items}: {error}") from None
