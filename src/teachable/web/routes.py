"""The page's HTTP routes: each one validates its input (:mod:`teachable.web.models`) and
hands it to the :class:`~teachable.web.page.TeachingPage` of the app (``app.state.page``)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request
from fastapi import Path as PathParameter
from fastapi.responses import FileResponse, Response

from .limits import COORDINATE_LIMIT, MAX_GOALS, MAX_HEATMAP
from .models import (
    ERRORS,
    DemonstrationIn,
    EventOut,
    ExploreIn,
    ExploreOut,
    GoalIn,
    GoalsOut,
    HeatmapOut,
    PredictionOut,
    RecordOut,
    RedoOut,
    RefinementIn,
    StateOut,
    StrategyName,
    UndoOut,
)
from .page import TeachingPage

__all__ = ["router", "STATIC"]

STATIC = Path(__file__).with_name("static")
router = APIRouter(responses=ERRORS)


def _page(request: Request) -> TeachingPage:
    return request.app.state.page


Page = Annotated[TeachingPage, Depends(_page)]
Coordinate = Annotated[float, Query(ge=-COORDINATE_LIMIT, le=COORDINATE_LIMIT,
                                    allow_inf_nan=False)]


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC / "index.html", media_type="text/html")


@router.get("/api/state", response_model=StateOut)
def get_state(page: Page, strategy: StrategyName = "max-uncertainty"):
    """Goals with their uncertainty, the next request of every strategy, the active items and
    the latest events."""
    # Checked against StateOut and written by pydantic's serializer in one pass: for thousands
    # of goals and items a fraction of FastAPI's generic encoding.
    body = StateOut.model_validate(page.state(strategy)).model_dump_json()
    return Response(body, media_type="application/json")


@router.get("/api/predict", response_model=PredictionOut)
def get_predict(page: Page, x: Coordinate, y: Coordinate):
    """The predicted mean path for the context (x, y), its per-step standard deviation, the
    uncertainty and the safe-execution verdict."""
    return page.predict(x, y)


@router.get("/api/heatmap", response_model=HeatmapOut)
def get_heatmap(page: Page, n: Annotated[int, Query(ge=2, le=MAX_HEATMAP)] = 40):
    """The uncertainty on an n x n grid of cell centres over the sheet."""
    return page.heatmap(n)


@router.get("/api/history", response_model=list[EventOut])
def get_history(page: Page):
    """Every event of the store's log, oldest first."""
    return page.history()


@router.post("/api/demonstrations", response_model=RecordOut, status_code=201)
def post_demonstration(page: Page, body: DemonstrationIn):
    """Record a human demonstration (committed before the answer)."""
    return page.demonstrate(body)


@router.post("/api/refinements", response_model=RecordOut, status_code=201)
def post_refinement(page: Page, body: RefinementIn):
    """Record a corrected trajectory that replaces its context's data."""
    return page.refine(body)


@router.post("/api/explore", response_model=ExploreOut)
def post_explore(page: Page, body: ExploreIn):
    """Run self-exploration steps and say what was added."""
    return page.explore(body)


@router.post("/api/undo", response_model=UndoOut)
def post_undo(page: Page):
    """Undo the latest item not yet undone (a new event; the history keeps both)."""
    return page.undo()


@router.post("/api/redo", response_model=RedoOut)
def post_redo(page: Page):
    """Record again the item the latest undo reverted (a new event; possible until a new item
    is recorded)."""
    return page.redo()


@router.get("/api/store", responses={200: {"content": {"application/vnd.sqlite3": {}}}})
def get_store(page: Page):
    """Download a consistent copy of the store (an SQLite file)."""
    filename = re.sub(r"[^A-Za-z0-9._-]", "_", page.store.path.name).strip(".") or "teachable.db"
    return Response(page.download(), media_type="application/vnd.sqlite3",
                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})


@router.post("/api/goals", response_model=GoalsOut, status_code=201)
def post_goal(page: Page, body: GoalIn):
    """Add a goal to the page (stored in the store's goal set)."""
    return page.add_goal(body)


@router.delete("/api/goals/{index}", response_model=GoalsOut)
def delete_goal(page: Page, index: Annotated[int, PathParameter(ge=0, le=MAX_GOALS)]):
    """Remove goal ``index`` from the page's goal set (its items stay in the store)."""
    return page.remove_goal(index)
