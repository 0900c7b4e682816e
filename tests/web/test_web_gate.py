"""The page shows the gate's whole verdict: uncertainty, trust in the fit and the sheet.

Two demonstrations the page accepts (contexts 0.4 cm apart, bowed to opposite sides, every
sample on the sheet) make the GP extrapolate at the goal (5, 4.2) below them: its ``unc`` is
below ``unc_max``, but its predicted path leaves the sheet, so the gate refuses to run it. The
page must say "ask" there, never mark that goal certain, and self-exploration must skip and
report it (never a 422 for the gate's refusal), reporting every item it did record. Real
stores, real requests through FastAPI's test client.
"""

import sqlite3
import warnings

import numpy as np
import pytest

pytest.importorskip("fastapi")
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*httpx2")  # starlette: "install httpx2 instead"
    from fastapi.testclient import TestClient

from teachable.web.app import create_app  # noqa: E402
from teachable.worlds.drawing import DrawingTeacher, DrawingWorkspace  # noqa: E402

SCRIPT = {"X-Teachable": "1"}
REFUSED_GOAL = [5.0, 4.2]
#: Far from the bows, each next to a demonstration: certain and on the sheet.
DEMONSTRATED = ([1.5, 8.5], [8.5, 8.5])
GOALS = [REFUSED_GOAL, [1.8, 8.5], [8.2, 8.5]]
SHEET_LIMIT = DrawingWorkspace().bounds.high[0]          # the sheet plus its margin, 11 cm


def bowed(goal, side: float) -> list[list[float]]:
    """A drawing from the start (5, 0) to ``goal`` bowed 4.5 cm to one side, on the sheet."""
    t = np.linspace(0.0, 1.0, 60)[:, None]
    line = np.array([5.0, 0.0]) + t * (np.asarray(goal) - [5.0, 0.0])
    path = line + side * 4.5 * np.sin(np.pi * t) * [1.0, 0.0]
    assert path.min() >= 0.0 and path.max() <= 10.0
    return path.tolist()


def post(client, url, body):
    response = client.post(url, json=body)
    assert response.status_code in (200, 201), response.text
    return response.json()


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(tmp_path / "page.db", goals=GOALS), headers=SCRIPT) as opened:
        opened.store_path = tmp_path / "page.db"
        yield opened


def teach_the_extrapolation(client) -> int:
    """The two opposite bows 0.4 cm apart (the goal below them is goal 0)."""
    for context, side in (([5.0, 4.6], 1.0), ([5.0, 5.0], -1.0)):
        post(client, "/api/demonstrations", {"context": context,
                                             "trajectory": bowed(context, side)})
    return 0


def n_items(path) -> int:
    with sqlite3.connect(path) as connection:
        return connection.execute("SELECT count(*) FROM events WHERE kind = 'record'"
                                  ).fetchone()[0]


def test_predict_asks_where_the_certain_path_leaves_the_sheet(client):
    teach_the_extrapolation(client)
    answer = client.get("/api/predict", params={"x": 5.0, "y": 4.2}).json()
    path = np.array(answer["mean"])
    assert answer["uncertainty"] < answer["unc_max"]            # below the trigger ...
    assert path[:, 0].max() > SHEET_LIMIT                       # ... yet off the sheet
    assert answer["verdict"] == "ask"
    assert "ask for a demonstration first" in answer["message"]
    assert "outside" in answer["message"] and "execute" not in answer["message"]


def test_the_state_never_marks_a_refused_goal_certain(client):
    j = teach_the_extrapolation(client)
    state = client.get("/api/state").json()
    goal = state["goals"][j]
    assert goal["uncertainty"] < state["unc_max"] and not goal["certain"]
    assert not state["all_certain"]


def test_explore_skips_and_reports_a_refused_goal_and_every_item_it_recorded(client):
    j = teach_the_extrapolation(client)
    teacher = DrawingTeacher(imperfection=0.01, random_state=0)
    for context in DEMONSTRATED:
        post(client, "/api/demonstrations", {"context": context,
                                             "trajectory": teacher.demonstrate(context).tolist()})
    state = client.get("/api/state").json()
    assert [g["certain"] for g in state["goals"]] == [False, True, True]
    assert state["goals"][j]["uncertainty"] < state["unc_max"]
    before = n_items(client.store_path)
    first = post(client, "/api/explore", {"steps": 3})
    assert [g["goal_index"] for g in first["refused"]] == [j]
    assert "outside" in first["refused"][0]["reason"]
    assert j not in [a["goal_index"] for a in first["added"]]
    # every item recorded in this request is reported, and nothing else was recorded
    assert sorted(a["goal_index"] for a in first["added"]) == [1, 2]
    assert n_items(client.store_path) - before == len(first["added"])
    # the refused goal does not block later explorations: it is skipped again, never a 422
    for _ in range(2):
        again = client.post("/api/explore", json={"steps": 2})
        assert again.status_code == 200, again.text
        assert [g["goal_index"] for g in again.json()["refused"]] == [j]
    assert not client.get("/api/state").json()["goals"][j]["certain"]
