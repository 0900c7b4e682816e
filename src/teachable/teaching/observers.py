"""The one way to watch a teaching session: an observer with four hooks.

Subclass :class:`SessionObserver` and override the hooks you need (the others do nothing); pass
instances as ``TeachingSession(..., observers=[...])`` or :meth:`TeachingSession.add_observer`.
The session calls them in the order the observers were added:

* :meth:`~SessionObserver.on_state` — a state was recorded (one per loop iteration); the
  mapping it returns is merged into the record's ``metrics`` (evaluation);
* :meth:`~SessionObserver.on_execution` — a prediction went through the gate (before anything
  is learned from it);
* :meth:`~SessionObserver.on_item` — an item entered the skill (demonstration, exploration or
  correction), e.g. to store it;
* :meth:`~SessionObserver.on_undo` — an item was taken back.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from .gate import GatedExecution
from .records import IterationRecord, SessionItem

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["SessionObserver", "Evaluate"]


class SessionObserver:
    """Hooks a :class:`~teachable.teaching.session.TeachingSession` calls; all do nothing."""

    def on_state(self, session: TeachingSession,
                 record: IterationRecord) -> Mapping[str, Any] | None:
        """A state was recorded; return metrics to store in ``record.metrics`` (or None)."""
        return None

    def on_execution(self, session: TeachingSession, gated: GatedExecution) -> None:
        """A prediction was executed through the gate (nothing learned from it yet)."""

    def on_item(self, session: TeachingSession, item: SessionItem) -> None:
        """An item entered the skill."""

    def on_undo(self, session: TeachingSession, item: SessionItem) -> None:
        """``item`` was taken back (the skill is as before it)."""


class Evaluate(SessionObserver):
    """Metrics of the skill at every recorded state: ``Evaluate(lambda skill: {...})``.

    Parameters
    ----------
    function : callable
        ``function(skill) -> dict`` of JSON-able metrics.
    """

    def __init__(self, function: Callable[..., Mapping[str, Any]]) -> None:
        if not callable(function):
            raise ValueError(f"Expected function to be callable, got {type(function).__name__}")
        self.function = function

    def on_state(self, session, record):
        return self.function(session.skill)
