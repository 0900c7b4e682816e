"""What a store hands out: its error, the events of its log, its items and its goals."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["StoreError", "Event", "Item", "Goal"]


class StoreError(Exception):
    """A skill store could not be created, opened, read or written (the message says why)."""


@dataclass(frozen=True)
class Event:
    """One row of the log, without its arrays.

    Attributes
    ----------
    id : int
    kind : {"record", "undo", "fit"}
    created : str
        UTC time, ISO 8601.
    source : {"human", "refinement", "exploration"} or None
        For a record; None for an undo or a fit.
    replaces : int or None
        For a refinement: the item it supersedes.
    undoes : int or None
        For an undo: the record event it reverts.
    redoes : int or None
        For a record made by :meth:`SkillStore.redo`: the undone item it records again (read
        from the log, not stored in the row).
    fitted : dict or None
        For a fit: the fitted hyperparameters in use from this event on (the ``"fitted"`` part
        of :meth:`Skill.get_config`).
    """

    id: int
    kind: str
    created: str
    source: str | None = None
    replaces: int | None = None
    undoes: int | None = None
    redoes: int | None = None
    fitted: dict | None = field(default=None, hash=False, repr=False)

    def describe(self) -> str:
        """One line for people, e.g. ``"7 refinement (replaces 3)"``."""
        if self.kind == "undo":
            return f"{self.id} undo of {self.undoes}"
        if self.kind == "fit":
            noise = self.fitted["noise_"] if self.fitted else float("nan")
            return f"{self.id} fit (noise_ {noise:.4g})"
        notes = ([f"replaces {self.replaces}"] if self.replaces is not None else []) + (
            [f"redo of {self.redoes}"] if self.redoes is not None else [])
        return f"{self.id} {self.source}" + (f" ({', '.join(notes)})" if notes else "")


@dataclass(frozen=True)
class Item:
    """A recorded demonstration, refinement or exploration sample.

    Attributes
    ----------
    id : int
    source : {"human", "refinement", "exploration"}
    created : str
        UTC time, ISO 8601.
    context : ndarray, shape (n_context_dims,)
    trajectory : ndarray, shape (n_samples, n_dims)
        As recorded, before resampling onto the skill's phase.
    times : ndarray, shape (n_samples,), or None
    noise_scale : float
        The item's multiplier of sigma_s^2 (1 for a demonstration; a learn rule may make a
        self-explored sample count for less).
    replaces : int or None
        The item this one superseded (refinements).
    replaced_by : int or None
        The (not undone) item that supersedes this one, if any.
    undone_by : int or None
        The undo event that reverted this item, if any.
    """

    id: int
    source: str
    created: str
    context: np.ndarray
    trajectory: np.ndarray = field(repr=False)
    times: np.ndarray | None = field(repr=False)
    noise_scale: float = 1.0
    replaces: int | None = None
    replaced_by: int | None = None
    undone_by: int | None = None

    @property
    def active(self) -> bool:
        """Whether the item is part of the skill now (neither replaced nor undone)."""
        return self.replaced_by is None and self.undone_by is None


@dataclass(frozen=True)
class Goal:
    """A goal of the store's goal set (the contexts a teaching page asks about).

    Attributes
    ----------
    id : int
    created : str
        UTC time, ISO 8601.
    context : ndarray, shape (n_context_dims,)
    """

    id: int
    created: str
    context: np.ndarray
