"""The JSON bodies of the page's API: what a request may carry and what each answer holds.

Requests are strict (no ``"1"`` for 1, no ``true`` for 1.0, no complex numbers, no unknown
fields), finite, and bounded by :mod:`teachable.web.limits`. Answers describe the page's state
(:mod:`teachable.web.page`); ``EventOut`` takes its fields from the store's
:class:`~teachable.store.Event`, so the two cannot disagree.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, create_model, field_validator, model_validator

from ..store import Event
from ..teaching.requests import REQUEST_STRATEGIES
from .limits import (
    COORDINATE_LIMIT,
    MAX_ERRORS,
    MAX_EXPLORE_STEPS,
    MAX_SAMPLES,
    SHEET,
    SHEET_MARGIN,
    TIME_LIMIT,
)

StrategyName = Literal["max-uncertainty", "random", "integrated-variance"]
if set(StrategyName.__args__) != set(REQUEST_STRATEGIES):  # pragma: no cover - the lists must agree
    raise ImportError(f"teachable.web lists strategies {StrategyName.__args__}, "
                      f"teachable.teaching has {sorted(REQUEST_STRATEGIES)}")

# ---------------------------------------------------------------------------- request models
Coordinate = Annotated[float, Field(ge=-COORDINATE_LIMIT, le=COORDINATE_LIMIT)]
SheetCoordinate = Annotated[float, Field(ge=SHEET[0][0], le=SHEET[1][0])]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=2,
                                          description="[x, y] in cm")]
#: A sample of a demonstrated or refined path: on the sheet, or at most SHEET_MARGIN off it
#: (the drawing world's workspace: the gate refuses paths beyond it too).
PathCoordinate = Annotated[float, Field(ge=SHEET[0][0] - SHEET_MARGIN,
                                        le=SHEET[1][0] + SHEET_MARGIN)]
PathPoint = Annotated[list[PathCoordinate], Field(
    min_length=2, max_length=2, description="[x, y] in cm, within 1 cm of the sheet")]
SheetPoint = Annotated[list[SheetCoordinate], Field(min_length=2, max_length=2,
                                                    description="[x, y] in cm, on the sheet")]
Seconds = Annotated[float, Field(ge=-TIME_LIMIT, le=TIME_LIMIT)]


class _Strict(BaseModel):
    """Request bodies: strict types (no "1" for 1, no true for 1.0), finite numbers, no unknown
    fields."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _few_unknown_fields(cls, data: Any) -> Any:
        # Refuse a flood of unknown keys with one error, before pydantic writes one per key.
        if isinstance(data, dict) and len(data) > len(cls.model_fields) + MAX_ERRORS:
            unknown = [key for key in data if key not in cls.model_fields]
            raise ValueError(f"expected an object with the fields {list(cls.model_fields)}, "
                             f"got {len(unknown)} unknown fields (first: {unknown[:3]})")
        return data


class DemonstrationIn(_Strict):
    """A demonstration: the context (goal) it reaches and the samples as recorded."""

    context: Point
    trajectory: Annotated[list[PathPoint], Field(
        min_length=2, max_length=MAX_SAMPLES,
        description="samples [[x, y], ...] in cm, within 1 cm of the sheet")]
    times: Annotated[list[Seconds] | None, Field(
        min_length=2, max_length=MAX_SAMPLES,
        description="time stamps (s) of the samples, strictly increasing (optional)")] = None

    @field_validator("times")
    @classmethod
    def _times_match(cls, times, info):
        trajectory = info.data.get("trajectory")
        if times is None or trajectory is None:
            return times
        if len(times) != len(trajectory):
            raise ValueError(f"expected {len(trajectory)} time stamps (one per sample of the "
                             f"trajectory), got {len(times)}")
        steps = np.diff(times)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise ValueError(f"expected strictly increasing time stamps, got "
                             f"times[{k + 1}] = {times[k + 1]!r} after times[{k}] = "
                             f"{times[k]!r}")
        return times


class RefinementIn(DemonstrationIn):
    """A corrected trajectory for a context; it replaces that context's data."""

    replaces: Annotated[int | None, Field(
        ge=1, le=2**62,
        description="id of the active item to replace (default: the item of this context)")] = None


class ExploreIn(_Strict):
    """Run self-exploration steps (Alg. 3)."""

    steps: Annotated[int, Field(ge=1, le=MAX_EXPLORE_STEPS)] = 1
    strategy: StrategyName = Field(
        "max-uncertainty", description="who to ask when no goal is certain enough to explore")


class GoalIn(_Strict):
    """A new goal on the sheet."""

    context: SheetPoint


# ---------------------------------------------------------------------------- response models
class GoalOut(BaseModel):
    index: int
    context: list[float]
    uncertainty: float
    certain: bool
    has_data: bool
    item_id: int | None


class ItemOut(BaseModel):
    id: int
    source: str
    created: str
    context: list[float]
    replaces: int | None
    n_samples: int
    path: list[list[float]] = Field(description="the item on the skill's phase grid (n_steps)")


_EVENT_NOTES = {"redoes": "for a redo: the undone item it records again"}
#: One event of the store's log (the fields of :class:`teachable.store.Event`) and its text.
EventOut = create_model(
    "EventOut",
    **{f.name: (f.type, Field(f.default, description=_EVENT_NOTES.get(f.name)))
       if f.default is not dataclasses.MISSING else (f.type, ...)
       for f in dataclasses.fields(Event)},
    text=(str, Field(description="one line for people, e.g. '7 refinement (replaces 3)'")))


class WorkspaceOut(BaseModel):
    start: list[float]
    goal_low: list[float]
    goal_high: list[float]
    sheet: list[list[float]]


class StateOut(BaseModel):
    store: str
    unc_max: float
    workspace: WorkspaceOut
    goals: list[GoalOut]
    strategy: StrategyName
    strategies: list[str]
    requests: dict[str, int | None]
    next_request: int | None
    all_certain: bool
    #: Why the gate trusts no band of the store's model (its last fit ended at a bound; empty:
    #: trusted), see ``Skill.untrusted_fit_``.
    untrusted_fit: list[str] = []
    mean_uncertainty: float
    items: list[ItemOut]
    n_events: int
    history: list[EventOut]
    undoable: int | None = Field(description="the item that undo would revert")
    redoable: int | None = Field(description="the undone item that redo would bring back")


class PredictionOut(BaseModel):
    context: list[float]
    mean: list[list[float]]
    std: list[list[float]]
    uncertainty: float
    unc_max: float
    verdict: Literal["execute", "ask"]
    message: str
    goal_index: int | None
    item_id: int | None


class HeatmapOut(BaseModel):
    x: list[float]
    y: list[float]
    uncertainty: list[list[float]] = Field(description="rows over y, columns over x")
    unc_max: float
    low: float
    high: float


class RecordOut(BaseModel):
    id: int
    source: str
    context: list[float]
    replaces: int | None
    goal_index: int | None
    uncertainty_before: float
    uncertainty_after: float
    n_items: int


class ExploredOut(BaseModel):
    id: int
    goal_index: int
    goal: list[float]
    reached: list[float]
    uncertainty_before: float
    uncertainty_after: float


class RefusedOut(BaseModel):
    goal_index: int
    goal: list[float]
    uncertainty: float
    reason: str = Field(description="why the gate refused it (its path leaves the sheet)")


class ExploreOut(BaseModel):
    steps_requested: int
    added: list[ExploredOut]
    refused: list[RefusedOut] = Field(
        default_factory=list, description="goals the gate refused and exploration skipped")
    stopped: str | None
    request: int | None


class UndoOut(BaseModel):
    undone: int
    source: str
    context: list[float]
    restored: int | None = Field(description="the item a refinement had replaced, now back")
    n_items: int


class RedoOut(BaseModel):
    redone: int = Field(description="the undone item that was recorded again")
    id: int = Field(description="the new item")
    source: str
    context: list[float]
    replaces: int | None
    n_items: int


class GoalsOut(BaseModel):
    goals: list[list[float]]


class ErrorOut(BaseModel):
    error: str
    message: str
    errors: list[dict[str, Any]] | None = None
    n_errors: int | None = Field(None, description="how many problems there were in all "
                                                   "(``errors`` lists the first ones)")


#: The error answers every route documents.
ERRORS: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorOut} for status in (400, 401, 403, 409, 413, 422)}
