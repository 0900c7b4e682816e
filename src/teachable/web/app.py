"""The FastAPI app behind ``teachable serve``: a page and a JSON API over one skill store.

The page teaches the 2-D drawing skill of thesis §4.1 (start (5, 0), goals on a 10 x 10 cm sheet):
it shows each goal coloured by the robot's uncertainty (§3.1.1), a heat map of the uncertainty,
the goal the robot asks for next (Alg. 2, with a selectable strategy), the predicted path with its
band and the safe-execution verdict (Alg. 1), and lets the user draw demonstrations, drag the
predicted path to refine it (Alg. 4), run self-exploration steps (Alg. 3), undo, and download the
store. Every change goes to the store at once, so the page is the store's view: reload it, or
restart the server on the same file, and everything is still there.

Every request is validated (pydantic models in strict mode, finite numbers, bounded coordinates,
at most :data:`MAX_SAMPLES` samples per trajectory, at most :data:`MAX_BODY_BYTES` per body); a
malformed one gets a 4xx answer whose JSON ``message`` names the field, what was expected and what
came. The app writes only to its store (and, for a download, to a temporary copy it deletes).
See ``docs/web.md`` for the API reference.
"""

from __future__ import annotations

import logging
import re
import tempfile
import threading
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np

try:
    from fastapi import FastAPI, Query, Request
    from fastapi import Path as PathParameter
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import FileResponse, JSONResponse, Response
    from fastapi.staticfiles import StaticFiles
    from pydantic import BaseModel, ConfigDict, Field, field_validator
    from starlette.exceptions import HTTPException
    from starlette.middleware.trustedhost import TrustedHostMiddleware
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError(f"the browser page needs FastAPI, uvicorn and pydantic ({error}); "
                      f"install them with: pip install 'teachable[web]'") from None

from ..experiments.common import load_config, make_skill, seed_rng
from ..gp.candidates import CandidateSet
from ..gp.solver import NotPositiveDefiniteError
from ..skill import Skill
from ..store import SkillStore, StoreError
from ..teaching.exploration import choose_exploration
from ..teaching.requests import STRATEGIES, is_certain, make_strategy
from ..teaching.safety import execute_if_certain
from ..worlds.drawing import DrawingWorkspace, DrawingWorld

__all__ = ["create_app", "TeachingPage", "MAX_SAMPLES", "MAX_BODY_BYTES", "COORDINATE_LIMIT",
           "MAX_GOALS", "MAX_EXPLORE_STEPS", "GOAL_RADIUS", "SHEET"]

logger = logging.getLogger("teachable.web")

#: Most samples in one trajectory (a 10 s stroke at 500 Hz).
MAX_SAMPLES = 5000
#: Most bytes in one request body (a 5000-sample trajectory with time stamps is about 300 kB).
MAX_BODY_BYTES = 1 << 20
#: Every coordinate (cm) must lie in [-COORDINATE_LIMIT, COORDINATE_LIMIT].
COORDINATE_LIMIT = 1000.0
#: Most seconds a time stamp may have.
TIME_LIMIT = 1e6
#: Most goals on the page.
MAX_GOALS = 100
#: Most self-exploration steps one request may run.
MAX_EXPLORE_STEPS = 50
#: An item whose context lies within this distance (cm) of a goal is that goal's data.
GOAL_RADIUS = 0.25
#: The sheet (cm): goals must lie on it, and the heat map covers it.
SHEET = ((0.0, 0.0), (10.0, 10.0))
#: Events of the history sent with the state (all of them: ``GET /api/history``).
STATE_HISTORY = 50

STATIC = Path(__file__).with_name("static")
StrategyName = Literal["max-uncertainty", "random", "integrated-variance"]
if set(StrategyName.__args__) != set(STRATEGIES):  # pragma: no cover - the lists must agree
    raise ImportError(f"teachable.web lists strategies {StrategyName.__args__}, "
                      f"teachable.teaching has {sorted(STRATEGIES)}")


# ---------------------------------------------------------------------------- request models
Coordinate = Annotated[float, Field(ge=-COORDINATE_LIMIT, le=COORDINATE_LIMIT)]
SheetCoordinate = Annotated[float, Field(ge=0.0, le=10.0)]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=2,
                                          description="[x, y] in cm")]
SheetPoint = Annotated[list[SheetCoordinate], Field(min_length=2, max_length=2,
                                                    description="[x, y] in cm, on the sheet")]
Seconds = Annotated[float, Field(ge=-TIME_LIMIT, le=TIME_LIMIT)]


class _Strict(BaseModel):
    """Request bodies: strict types (no "1" for 1, no true for 1.0), finite numbers, no unknown
    fields."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")


class DemonstrationIn(_Strict):
    """A demonstration: the context (goal) it reaches and the samples as recorded."""

    context: Point
    trajectory: Annotated[list[Point], Field(min_length=2, max_length=MAX_SAMPLES,
                                             description="samples [[x, y], ...] in cm")]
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


class EventOut(BaseModel):
    id: int
    kind: str
    created: str
    source: str | None
    replaces: int | None
    undoes: int | None
    redoes: int | None = Field(None, description="for a redo: the undone item it records again")
    text: str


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


class ExploreOut(BaseModel):
    steps_requested: int
    added: list[ExploredOut]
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


ERRORS = {400: {"model": ErrorOut}, 409: {"model": ErrorOut}, 413: {"model": ErrorOut},
          422: {"model": ErrorOut}}


class Conflict(Exception):
    """A well-formed request the current state refuses (409)."""


# ---------------------------------------------------------------------------- the page's state
def default_skill_config() -> dict:
    """The skill of the 2-D experiments (``configs/active-request.yaml``), with D = 2."""
    config = make_skill(load_config("active-request")["skill"]).get_config()
    config["n_dims"] = 2
    return config


def default_goals(workspace: DrawingWorkspace, n_goals: int = 10, seed: int = 0) -> np.ndarray:
    """``n_goals`` goals drawn reproducibly in the goal region (stream 0 of ``seed``), rounded
    to 0.01 cm."""
    return np.round(workspace.random_goals(n_goals, seed_rng(seed, 0)), 2)


class TeachingPage:
    """What the page shows and does, over one store (the app is a thin face over this).

    Parameters
    ----------
    store : SkillStore
        Of a skill with 2-D contexts and 2-D trajectories.
    goals : array-like, shape (K, 2)
        The page's goals until they are first edited: from then on the goal set lives in the
        store (:meth:`SkillStore.add_goals`), and a store whose goals were edited brings its
        own goal set, whatever ``goals`` says.
    unc_max : float
        The uncertainty trigger of safe execution and self-exploration.
    workspace : DrawingWorkspace
    seed : int
        Seeds the random request strategy and the exploration world, per event count, so that
        the same store state gives the same answers.
    """

    def __init__(self, store: SkillStore, goals, unc_max: float,
                 workspace: DrawingWorkspace | None = None, seed: int = 0) -> None:
        self.store = store
        self.workspace = workspace or DrawingWorkspace()
        self.unc_max = float(unc_max)
        self.seed = int(seed)
        self.lock = threading.RLock()
        self._initial_goals = np.array(goals, dtype=float).reshape(-1, 2)
        self.goals = self._initial_goals
        self._goal_ids: list[int] | None = None   # ids in the store, once the goals live there
        self._sync_goals()
        for name, value in (("context", store.n_context_dims), ("trajectory", store.n_dims)):
            if value not in (None, 2):
                raise ValueError(f"the page teaches 2-D drawing skills: expected a store with "
                                 f"2-D {name}s, got {value}-D ones in {store.path}")
        config = store.config
        self._empty_skill = (Skill.from_config({**config, "n_dims": 2})
                             if config.get("n_dims") in (None, 2) else None)
        if self._empty_skill is None:
            raise ValueError(f"the page teaches 2-D drawing skills: expected a store with 2-D "
                             f"trajectories, got n_dims = {config.get('n_dims')} in {store.path}")
        # The heat map's grid as a candidate set of the live skill (n, a weak reference to the
        # skill, the set): after each new item it costs O(n^2 m), not O(n^2 m^2). One grid is
        # kept, so a client asking for many sizes cannot pile up n^2 x m arrays.
        self._heatmap_grid: tuple[int, weakref.ref, CandidateSet] | None = None

    # ------------------------------------------------------------------ helpers
    @contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the page lock, with the goal set read from the store (another process may
        have edited it): every request sees one goal set from start to end."""
        with self.lock:
            self._sync_goals()
            yield

    def _sync_goals(self) -> None:
        stored = self.store.goals()
        if not stored and not self.store.goals_written:   # asked only for an empty set
            self.goals, self._goal_ids = self._initial_goals, None
            return
        self.goals = np.array([g.context for g in stored]).reshape(-1, 2)
        self._goal_ids = [g.id for g in stored]

    @property
    def skill(self) -> Skill:
        """The store's live skill (an empty 2-D one while the store is empty)."""
        skill = self.store.skill
        return skill if len(skill) else self._empty_skill

    def _n_events(self) -> int:
        history = self.store.history()
        return history[-1].id if history else 0

    def _nearest_item(self, skill: Skill, contexts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each context: the id of the nearest active item within GOAL_RADIUS (or -1), and
        whether there is one."""
        ids = np.full(len(contexts), -1)
        if len(skill) == 0 or len(contexts) == 0:
            return ids, ids >= 0
        item_ids = np.array(self.store.item_ids)
        distance = np.linalg.norm(contexts[:, None, :] - skill.contexts[None, :, :], axis=2)
        nearest = np.argmin(distance, axis=1)
        near = distance[np.arange(len(contexts)), nearest] <= GOAL_RADIUS
        ids[near] = item_ids[nearest[near]]
        return ids, near

    def _goal_index(self, context: np.ndarray) -> int | None:
        if len(self.goals) == 0:
            return None
        distance = np.linalg.norm(self.goals - context[None], axis=1)
        best = int(np.argmin(distance))
        return best if distance[best] <= GOAL_RADIUS else None

    def _uncertainty(self, skill: Skill, context) -> float:
        return float(skill.uncertainty(np.asarray(context, float)[None])[0])

    def _request(self, name: str, skill: Skill, uncertainties: np.ndarray,
                 available: np.ndarray, n_events: int) -> int | None:
        """Alg. 2: the goal the robot asks a demonstration for (None: all certain, or none
        left without data)."""
        if (len(self.goals) == 0 or not available.any()
                or is_certain(uncertainties, self.unc_max, "all")):
            return None
        rng = np.random.default_rng([self.seed, 2, n_events])
        return int(make_strategy(name).choose(skill, self.goals, uncertainties, available, rng))

    # ------------------------------------------------------------------ reading
    def state(self, strategy: str = "max-uncertainty") -> dict:
        with self._locked():
            skill = self.skill
            n_events = self._n_events()
            uncertainties = (skill.uncertainty(self.goals) if len(self.goals)
                             else np.zeros(0))
            item_of_goal, has_data = self._nearest_item(skill, self.goals)
            requests = {name: self._request(name, skill, uncertainties, ~has_data, n_events)
                        for name in STRATEGIES}
            goals = [{"index": i, "context": goal.tolist(), "uncertainty": float(u),
                      "certain": bool(u < self.unc_max), "has_data": bool(has),
                      "item_id": int(item) if has else None}
                     for i, (goal, u, has, item) in enumerate(
                         zip(self.goals, uncertainties, has_data, item_of_goal, strict=True))]
            items = [{"id": item.id, "source": item.source, "created": item.created,
                      "context": item.context.tolist(), "replaces": item.replaces,
                      "n_samples": int(item.trajectory.shape[0]),
                      "path": skill.encoder.to_phase(item.trajectory, item.times).tolist()}
                     for item in self.store.items()]
            history = self.history()[-STATE_HISTORY:]
            ws = self.workspace
            return {
                "store": self.store.path.name,
                "unc_max": self.unc_max,
                "workspace": {"start": list(ws.start), "goal_low": list(ws.goal_low),
                              "goal_high": list(ws.goal_high),
                              "sheet": [list(SHEET[0]), list(SHEET[1])]},
                "goals": goals,
                "strategy": strategy,
                "strategies": list(STRATEGIES),
                "requests": requests,
                "next_request": requests[strategy],
                "all_certain": bool(len(self.goals) == 0
                                    or is_certain(uncertainties, self.unc_max, "all")),
                "mean_uncertainty": float(uncertainties.mean()) if len(self.goals) else 0.0,
                "items": items,
                "n_events": n_events,
                "history": history,
                "undoable": self.store.undoable,
                "redoable": self.store.redoable,
            }

    def history(self) -> list[dict]:
        return [{"id": e.id, "kind": e.kind, "created": e.created, "source": e.source,
                 "replaces": e.replaces, "undoes": e.undoes, "redoes": e.redoes,
                 "text": e.describe()}
                for e in self.store.history()]

    def predict(self, x: float, y: float) -> dict:
        with self._locked():
            skill = self.skill
            context = np.array([x, y], dtype=float)
            prediction = skill.predict(context)
            certain = prediction.uncertainty < self.unc_max
            item, _ = self._nearest_item(skill, context[None])
            verdict = "execute" if certain else "ask"
            relation = "<" if certain else ">="
            message = (f"unc = {prediction.uncertainty:.3f} {relation} unc_max = "
                       f"{self.unc_max:g}: "
                       + ("execute the predicted path" if certain
                          else "ask for a demonstration first"))
            return {"context": context.tolist(), "mean": prediction.mean.tolist(),
                    "std": prediction.std.tolist(), "uncertainty": prediction.uncertainty,
                    "unc_max": self.unc_max, "verdict": verdict, "message": message,
                    "goal_index": self._goal_index(context),
                    "item_id": int(item[0]) if item[0] >= 0 else None}

    def heatmap(self, n: int) -> dict:
        with self._locked():
            skill = self.skill
            (x0, y0), (x1, y1) = SHEET
            xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
            ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
            held = self._heatmap_grid
            if held is None or held[0] != n or held[1]() is not skill:
                grid = np.column_stack([np.tile(xs, n), np.repeat(ys, n)])
                held = self._heatmap_grid = (n, weakref.ref(skill), skill.candidate_set(grid))
            values = held[2].uncertainty().reshape(n, n)
            low = float(np.sqrt(2 * skill.promp_noise))
            prior = skill.kernel.diag(np.zeros((1, 2)))
            high = float(skill.uncertainty_from_weight_variance(prior)[0])
            return {"x": xs.tolist(), "y": ys.tolist(), "uncertainty": values.tolist(),
                    "unc_max": self.unc_max, "low": low, "high": max(high, low)}

    # ------------------------------------------------------------------ writing
    def _record_out(self, item_id: int, source: str, context: np.ndarray, replaces,
                    before: float) -> dict:
        return {"id": item_id, "source": source, "context": context.tolist(),
                "replaces": replaces, "goal_index": self._goal_index(context),
                "uncertainty_before": before,
                "uncertainty_after": self._uncertainty(self.skill, context),
                "n_items": len(self.store)}

    def demonstrate(self, body: DemonstrationIn) -> dict:
        with self._locked():
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(self.skill, context)
            item_id = self.store.record_demonstration(context, body.trajectory, body.times,
                                                      source="human")
            return self._record_out(item_id, "human", context, None, before)

    def refine(self, body: RefinementIn) -> dict:
        """Alg. 4: the correction replaces the data of its context (``replaces``, or the item
        within GOAL_RADIUS of the context); with no data there it is added as a demonstration."""
        with self._locked():
            skill = self.skill
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(skill, context)
            replaces = body.replaces
            if replaces is None:
                item, near = self._nearest_item(skill, context[None])
                replaces = int(item[0]) if near[0] else None
            elif replaces not in self.store.item_ids:
                active = list(self.store.item_ids)
                raise Conflict(f"replaces: expected the id of an active item (one of {active}), "
                               f"got {replaces}")
            if replaces is None:
                item_id = self.store.record_demonstration(context, body.trajectory, body.times,
                                                          source="human")
                return self._record_out(item_id, "human", context, None, before)
            item_id = self.store.record_refinement(replaces, body.trajectory, context=context,
                                                   times=body.times)
            return self._record_out(item_id, "refinement", context, replaces, before)

    def explore(self, body: ExploreIn) -> dict:
        """Alg. 3, ``steps`` iterations over the page's goals: execute the most uncertain goal
        still below the trigger (through the safety gate) in the drawing world, and record
        (reached end point, executed path) as an exploration item. Stops early when no goal
        without data is left, or none is certain enough (then ``request`` is the goal the
        robot asks a human for)."""
        with self._locked():
            world = DrawingWorld(self.workspace,
                                 random_state=np.random.default_rng([self.seed, 3,
                                                                     self._n_events()]))
            used = np.zeros(len(self.goals), dtype=bool)
            added, stopped, request = [], None, None
            for _ in range(body.steps):
                skill = self.skill
                if len(self.goals) == 0:
                    stopped = "there are no goals"
                    break
                uncertainties = skill.uncertainty(self.goals)
                _, has_data = self._nearest_item(skill, self.goals)
                available = ~has_data & ~used
                if not available.any():
                    stopped = "every goal has data"
                    break
                j = choose_exploration(uncertainties, available, self.unc_max)
                if j is None:
                    request = self._request(body.strategy, skill, uncertainties, available,
                                            self._n_events())
                    stopped = (f"no goal without data is certain enough to explore "
                               f"(unc < {self.unc_max:g}): demonstrate goal {request} first")
                    break
                execution, _ = execute_if_certain(skill, world, self.goals[j], self.unc_max)
                item_id = self.store.record_demonstration(execution.reached,
                                                          execution.trajectory,
                                                          source="exploration")
                used[j] = True
                added.append({"id": item_id, "goal_index": j, "goal": self.goals[j].tolist(),
                              "reached": execution.reached.tolist(),
                              "uncertainty_before": float(uncertainties[j]),
                              "uncertainty_after": self._uncertainty(self.skill,
                                                                     self.goals[j])})
            return {"steps_requested": body.steps, "added": added, "stopped": stopped,
                    "request": request}

    def undo(self) -> dict:
        with self._locked():
            item = self.store.undo()
            if item is None:
                raise Conflict("nothing to undo: the store has no item that is not undone yet")
            return {"undone": item.id, "source": item.source, "context": item.context.tolist(),
                    "restored": item.replaces, "n_items": len(self.store)}

    def redo(self) -> dict:
        with self._locked():
            redoable = self.store.redoable
            item = self.store.redo()
            if item is None:
                raise Conflict("nothing to redo: no item was undone since the last new item")
            return {"redone": redoable, "id": item.id, "source": item.source,
                    "context": item.context.tolist(), "replaces": item.replaces,
                    "n_items": len(self.store)}

    def download(self) -> bytes:
        """A consistent copy of the store (SQLite's backup), written to a temporary file that
        is deleted before this returns."""
        with self.lock, tempfile.TemporaryDirectory(prefix="teachable-download-") as folder:
            return self.store.backup(Path(folder) / "store.db").read_bytes()

    def add_goal(self, body: GoalIn) -> dict:
        with self._locked():
            goal = np.array(body.context, dtype=float)
            if len(self.goals) >= MAX_GOALS:
                raise Conflict(f"goals: expected at most {MAX_GOALS} goals, the page has "
                               f"{len(self.goals)}: remove one first")
            if len(self.goals) and np.min(np.linalg.norm(self.goals - goal, axis=1)) < 1e-9:
                raise Conflict(f"context: goal {goal.tolist()} is already on the page")
            if self._goal_ids is None:   # the first edit: the whole set moves into the store
                self.store.add_goals(np.vstack([self.goals, goal[None]]))
            else:
                self.store.add_goals(goal[None])
            self._sync_goals()
            return {"goals": self.goals.tolist()}

    def remove_goal(self, index: int) -> dict:
        with self._locked():
            if not 0 <= index < len(self.goals):
                raise Conflict(f"index: expected a goal index in [0, {len(self.goals)}), "
                               f"got {index}")
            if self._goal_ids is None:   # the first edit: the rest of the set moves in
                remaining = np.delete(self.goals, index, axis=0)
                if len(remaining):
                    self.store.add_goals(remaining)
                else:                    # no goal left: store the one, then its removal
                    self.store.remove_goal(self.store.add_goals(self.goals)[0])
            else:
                self.store.remove_goal(self._goal_ids[index])
            self._sync_goals()
            return {"goals": self.goals.tolist()}


# ---------------------------------------------------------------------------- errors
def _where(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path")]
    text = ""
    for part in parts:
        text += f"[{part}]" if part.isdigit() else (f".{part}" if text else part)
    return text or "body"


def _describe(value) -> str:
    if isinstance(value, dict):
        keys = list(value)[:6]
        return f"an object with keys {keys}" if value else "an empty object"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _validation_response(error: RequestValidationError) -> JSONResponse:
    errors, lines = [], []
    for entry in error.errors():
        where = _where(entry.get("loc", ()))
        message = str(entry.get("msg", "invalid")).removeprefix("Value error, ")
        got = _describe(entry.get("input"))
        if entry.get("type") == "missing":
            got = "nothing"
        elif entry.get("type") == "json_invalid":
            position = entry.get("loc", ("body", "?"))[-1]
            reason = (entry.get("ctx") or {}).get("error", "")
            where, message = "body", "expected a JSON document"
            got = f"invalid JSON at character {position} ({reason})"
        errors.append({"field": where, "message": message, "got": got,
                       "type": str(entry.get("type", ""))})
        lines.append(f"{where}: {message}; got {got}")
    return JSONResponse(status_code=422, content={
        "error": "invalid request", "message": "; ".join(lines[:5])
        + (f" (and {len(lines) - 5} more)" if len(lines) > 5 else ""), "errors": errors})


def _error(status: int, error: str, message: str) -> JSONResponse:
    return JSONResponse(status_code=status, content={"error": error, "message": message})


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, error: RequestValidationError):
        return _validation_response(error)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException):
        message = str(error.detail)
        if error.status_code == 400 and "parsing the body" in message:
            # FastAPI's answer to a body json.loads raised on (other than JSONDecodeError),
            # e.g. an integer literal of more than 4300 digits.
            message = f"body: expected a JSON document, got one that cannot be parsed ({message})"
        return JSONResponse(status_code=error.status_code, headers=error.headers,
                            content={"error": "http", "message": message})

    @app.exception_handler(Conflict)
    async def conflict(request: Request, error: Conflict):
        return _error(409, "conflict", str(error))

    @app.exception_handler(StoreError)
    async def store_error(request: Request, error: StoreError):
        logger.warning("store error on %s %s: %s", request.method, request.url.path, error)
        return _error(409, "store", str(error))

    @app.exception_handler(NotPositiveDefiniteError)
    async def not_positive_definite(request: Request, error: NotPositiveDefiniteError):
        return _error(422, "skill refused the data", str(error))

    @app.exception_handler(ValueError)
    async def value_error(request: Request, error: ValueError):
        return _error(422, "invalid value", str(error))

    @app.exception_handler(Exception)
    async def unexpected(request: Request, error: Exception):
        logger.exception("unexpected error on %s %s", request.method, request.url.path)
        return _error(500, "internal", f"unexpected {type(error).__name__}: see the server log")


class BodyLimit:
    """ASGI middleware: refuse request bodies over ``limit`` bytes with 413 (read at most
    ``limit + 1`` bytes, whatever Content-Length claims)."""

    def __init__(self, app, limit: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length", b"0")
        if declared.isdigit() and int(declared) > self.limit:
            await self._refuse(send, f"{int(declared)} bytes declared")
            return
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.limit:
                await self._refuse(send, f"more than {self.limit} bytes sent")
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, send, got: str) -> None:
        response = _error(413, "request too large",
                          f"body: expected at most {self.limit} bytes, got {got}")
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(response.body)).encode())]})
        await send({"type": "http.response.body", "body": response.body})


class SameOrigin:
    """ASGI middleware against cross-site requests: a request that changes something (POST,
    PUT, PATCH, DELETE) and carries an ``Origin`` header must come from the page's own origin
    (browsers send ``Origin`` with such requests; scripts like curl send none and pass). Without
    this, any web site open in the same browser could post to the local server."""

    UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] in self.UNSAFE:
            headers = dict(scope.get("headers") or [])
            origin = headers.get(b"origin")
            host = headers.get(b"host", b"")
            if origin is not None and origin.split(b"://", 1)[-1] != host:
                response = _error(403, "cross-origin request refused",
                                  f"Origin: expected this server's own origin (host "
                                  f"{host.decode('latin-1')!r}), got "
                                  f"{origin.decode('latin-1')!r}")
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


# ---------------------------------------------------------------------------- the app
def open_or_create(store_path, skill_config: dict | None = None) -> SkillStore:
    """Open the store at ``store_path``, or create it with ``skill_config`` (default: the
    skill of the 2-D experiments) if the file does not exist."""
    path = Path(store_path)
    if path.exists():
        return SkillStore.open(path)
    return SkillStore.create(path, skill_config or default_skill_config())


def _safe_filename(name: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9._-]", "_", name).strip(".")
    return cleaned or "teachable.db"


def create_app(store_path, *, goals=None, n_goals: int = 10, seed: int = 0,
               unc_max: float | None = None, skill_config: dict | None = None,
               allowed_hosts: list[str] | None = None) -> FastAPI:
    """The FastAPI app of the page over the store at ``store_path``.

    Parameters
    ----------
    store_path : str or path-like
        Opened if it exists, otherwise created for ``skill_config``.
    goals : array-like, shape (K, 2), optional
        The page's goals (default: ``n_goals`` drawn reproducibly from ``seed`` in the goal
        region of :class:`~teachable.worlds.drawing.DrawingWorkspace`).
    n_goals : int
    seed : int
    unc_max : float, optional
        Default: the ``unc_max`` of ``configs/active-request.yaml`` (0.2).
    skill_config : dict, optional
        For a new store; default the skill of ``configs/active-request.yaml``.
    allowed_hosts : list of str, optional
        Host names the server answers to (``Host`` header), e.g. ``["127.0.0.1", "localhost"]``
        against DNS rebinding; default: any.

    Returns
    -------
    FastAPI
        ``app.state.page`` is the :class:`TeachingPage`; the store is closed on shutdown.
    """
    config = load_config("active-request")
    workspace = DrawingWorkspace()
    goal_array = default_goals(workspace, n_goals, seed) if goals is None else np.asarray(
        goals, dtype=float)
    if goal_array.ndim != 2 or goal_array.shape[1] != 2 or not np.all(np.isfinite(goal_array)):
        raise ValueError(f"Expected goals with shape (n_goals, 2) and finite values, got "
                         f"{goal_array.shape}")
    store = open_or_create(store_path, skill_config)
    try:
        page = TeachingPage(store, goal_array, config["unc_max"] if unc_max is None else unc_max,
                            workspace, seed)
    except BaseException:
        store.close()
        raise

    from contextlib import asynccontextmanager

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        store.close()

    # No /docs or /redoc: their pages load scripts from a CDN, and nothing may be downloaded at
    # run time. The schema itself is at /openapi.json.
    app = FastAPI(title="teachable", version=_version(), lifespan=lifespan, docs_url=None,
                  redoc_url=None,
                  description="Teach the 2-D drawing skill of thesis §4.1 in the browser. "
                              "See docs/web.md.")
    app.state.page = page
    _install_error_handlers(app)
    app.add_middleware(BodyLimit, limit=MAX_BODY_BYTES)
    app.add_middleware(SameOrigin)
    if allowed_hosts is not None:
        app.add_middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts))
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    @app.get("/api/state", response_model=StateOut, responses=ERRORS)
    def get_state(strategy: StrategyName = "max-uncertainty"):
        """Goals with their uncertainty, the next request of every strategy, the active items
        and the latest events."""
        return page.state(strategy)

    @app.get("/api/predict", response_model=PredictionOut, responses=ERRORS)
    def get_predict(x: Annotated[float, Query(ge=-COORDINATE_LIMIT, le=COORDINATE_LIMIT,
                                              allow_inf_nan=False)],
                    y: Annotated[float, Query(ge=-COORDINATE_LIMIT, le=COORDINATE_LIMIT,
                                              allow_inf_nan=False)]):
        """The predicted mean path for the context (x, y), its per-step standard deviation,
        the uncertainty and the safe-execution verdict."""
        return page.predict(x, y)

    @app.get("/api/heatmap", response_model=HeatmapOut, responses=ERRORS)
    def get_heatmap(n: Annotated[int, Query(ge=2, le=100)] = 40):
        """The uncertainty on an n x n grid of cell centres over the sheet."""
        return page.heatmap(n)

    @app.get("/api/history", response_model=list[EventOut], responses=ERRORS)
    def get_history():
        """Every event of the store's log, oldest first."""
        with page.lock:
            return page.history()

    @app.post("/api/demonstrations", response_model=RecordOut, status_code=201,
              responses=ERRORS)
    def post_demonstration(body: DemonstrationIn):
        """Record a human demonstration (committed before the answer)."""
        return page.demonstrate(body)

    @app.post("/api/refinements", response_model=RecordOut, status_code=201, responses=ERRORS)
    def post_refinement(body: RefinementIn):
        """Record a corrected trajectory that replaces its context's data."""
        return page.refine(body)

    @app.post("/api/explore", response_model=ExploreOut, responses=ERRORS)
    def post_explore(body: ExploreIn):
        """Run self-exploration steps and say what was added."""
        return page.explore(body)

    @app.post("/api/undo", response_model=UndoOut, responses=ERRORS)
    def post_undo():
        """Undo the latest item not yet undone (a new event; the history keeps both)."""
        return page.undo()

    @app.post("/api/redo", response_model=RedoOut, responses=ERRORS)
    def post_redo():
        """Record again the item the latest undo reverted (a new event; possible until a new
        item is recorded)."""
        return page.redo()

    @app.get("/api/store", responses={200: {"content": {"application/vnd.sqlite3": {}}},
                                      **ERRORS})
    def get_store():
        """Download a consistent copy of the store (an SQLite file)."""
        filename = _safe_filename(page.store.path.name)
        return Response(page.download(), media_type="application/vnd.sqlite3",
                        headers={"Content-Disposition": f'attachment; filename="{filename}"'})

    @app.post("/api/goals", response_model=GoalsOut, status_code=201, responses=ERRORS)
    def post_goal(body: GoalIn):
        """Add a goal to the page (kept in the server's memory, not in the store)."""
        return page.add_goal(body)

    @app.delete("/api/goals/{index}", response_model=GoalsOut, responses=ERRORS)
    def delete_goal(index: Annotated[int, PathParameter(ge=0, le=MAX_GOALS)]):
        """Remove goal ``index`` from the page (its items stay in the store)."""
        return page.remove_goal(index)

    return app


def _version() -> str:
    from .. import __version__

    return __version__
