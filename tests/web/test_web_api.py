"""The JSON API of the teaching page (teachable.web.app), through FastAPI's test client, on real
store files: every endpoint with good and bad input, persistence across app instances, and a
schemathesis fuzz of the whole API from its OpenAPI schema that must find no 5xx."""

import collections
import importlib
import json
import sqlite3
import sys
import warnings

import numpy as np
import pytest

with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*httpx2")  # starlette: "install httpx2 instead"
    from fastapi.testclient import TestClient

from teachable.store import SkillStore
from teachable.web.app import (
    MAX_BODY_BYTES,
    MAX_EXPLORE_STEPS,
    MAX_GOALS,
    MAX_SAMPLES,
    create_app,
    default_skill_config,
)
from teachable.web.defaults import UNC_MAX
from teachable.worlds.drawing import DrawingTeacher, DrawingWorkspace


@pytest.fixture
def store_path(tmp_path):
    return tmp_path / "page.db"


#: What a script sends with a request that changes something (it sends no Origin).
SCRIPT = {"X-Teachable": "1"}


def open_client(path, **kwargs):
    return TestClient(create_app(path, **kwargs), headers=SCRIPT)


@pytest.fixture
def client(store_path):
    with open_client(store_path) as opened:
        yield opened


def demo(goal, seed=0):
    return DrawingTeacher(imperfection=0.01, random_state=seed).demonstrate(goal)


def goals_of(client):
    return [g["context"] for g in client.get("/api/state").json()["goals"]]


def post_demo(client, goal, seed=0, **extra):
    body = {"context": list(goal), "trajectory": demo(goal, seed).tolist(), **extra}
    return client.post("/api/demonstrations", json=body)


def n_events(path) -> int:
    with sqlite3.connect(path) as connection:
        return connection.execute("SELECT count(*) FROM events").fetchone()[0]


# ---------------------------------------------------------------------------- page and state
def test_page_and_static_files_are_served_without_external_urls(client):
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert 'id="sheet"' in page.text and "/static/app.js" in page.text
    for name in ("app.js", "style.css"):
        response = client.get(f"/static/{name}")
        assert response.status_code == 200 and len(response.text) > 1000
    # Nothing may be downloaded at run time: no URL but the SVG namespace in any static file.
    for text in (page.text, client.get("/static/app.js").text,
                 client.get("/static/style.css").text):
        urls = [u for u in text.replace("'", '"').split('"') if u.startswith(("http:", "https:"))]
        assert set(urls) <= {"http://www.w3.org/2000/svg"}, urls
    assert client.get("/docs").status_code == 404     # Swagger UI would load a CDN
    assert client.get("/openapi.json").status_code == 200


def test_empty_state_lists_reproducible_goals_at_the_prior_level(client, store_path):
    state = client.get("/api/state").json()
    ws = DrawingWorkspace()
    goals = np.array([g["context"] for g in state["goals"]])
    assert goals.shape == (10, 2)
    assert np.all(goals >= ws.goal_low) and np.all(goals <= ws.goal_high)
    uncertainties = [g["uncertainty"] for g in state["goals"]]
    heat = client.get("/api/heatmap").json()
    np.testing.assert_allclose(uncertainties, heat["high"], rtol=1e-12)   # nothing taught yet
    assert heat["high"] > UNC_MAX and not any(g["certain"] for g in state["goals"])
    assert state["items"] == [] and state["n_events"] == 0 and state["history"] == []
    assert set(state["requests"]) == {"max-uncertainty", "random", "integrated-variance"}
    assert all(0 <= j < 10 for j in state["requests"].values())
    assert state["next_request"] == state["requests"]["max-uncertainty"]
    assert state["unc_max"] == UNC_MAX and state["store"] == store_path.name
    # Same seed, same goals (a second app on another file).
    with open_client(store_path.with_name("other.db")) as other:
        assert goals_of(other) == goals.tolist()
    with open_client(store_path.with_name("third.db"), seed=1) as other:
        assert goals_of(other) != goals.tolist()


@pytest.mark.parametrize("strategy", ["max-uncertainty", "random", "integrated-variance"])
def test_state_with_each_strategy_requests_an_undemonstrated_goal(client, strategy):
    goals = goals_of(client)
    post_demo(client, goals[0])
    state = client.get("/api/state", params={"strategy": strategy}).json()
    assert state["strategy"] == strategy
    j = state["next_request"]
    assert j is not None and j != 0 and not state["goals"][j]["has_data"]
    if strategy == "max-uncertainty":
        uncertainties = [g["uncertainty"] for g in state["goals"]]
        assert j == int(np.argmax(uncertainties))


def test_state_rejects_an_unknown_strategy(client):
    response = client.get("/api/state", params={"strategy": "greedy"})
    assert response.status_code == 422
    assert "strategy" in response.json()["message"] and "greedy" in response.json()["message"]


# ---------------------------------------------------------------------------- demonstrations
def test_demonstration_is_recorded_at_once_and_lowers_the_uncertainty(client, store_path):
    goal = goals_of(client)[0]
    trajectory = demo(goal)
    times = np.linspace(0.0, 1.2, len(trajectory))
    response = client.post("/api/demonstrations", json={
        "context": goal, "trajectory": trajectory.tolist(), "times": times.tolist()})
    assert response.status_code == 201
    record = response.json()
    assert record["id"] == 1 and record["source"] == "human" and record["goal_index"] == 0
    assert record["uncertainty_before"] > UNC_MAX > record["uncertainty_after"]
    # Committed: an independent connection to the file sees the item, exactly as sent.
    with SkillStore.open(store_path) as store:
        (item,) = store.items()
        np.testing.assert_array_equal(item.trajectory, trajectory)
        np.testing.assert_array_equal(item.times, times)
        np.testing.assert_array_equal(item.context, goal)
    state = client.get("/api/state").json()
    assert state["goals"][0]["has_data"] and state["goals"][0]["item_id"] == 1
    assert state["goals"][0]["uncertainty"] == pytest.approx(record["uncertainty_after"])
    assert len(state["items"]) == 1 and len(state["items"][0]["path"]) == 50
    assert state["history"][0]["text"] == "1 human"


NAN_BODY = '{"context": [6.1, NaN], "trajectory": [[5, 0], [6.1, 5.35]]}'
INF_BODY = '{"context": [6.1, 5.35], "trajectory": [[5, 0], [Infinity, 5.35]]}'
NEG_INF_BODY = '{"context": [6.1, 5.35], "trajectory": [[5, 0], [6, 5]], "times": [0, -Infinity]}'
GOOD = {"context": [6.1, 5.35], "trajectory": [[5.0, 0.0], [5.5, 3.0], [6.1, 5.35]]}


@pytest.mark.parametrize("raw, field", [
    (NAN_BODY, "context[1]"),
    (INF_BODY, "trajectory[1][0]"),
    (NEG_INF_BODY, "times[1]"),
    ('{"context": [6.1, 5.35], "trajectory": [[5, 0], [6, 1e999]]}', "trajectory[1][1]"),
    ("", "body"),
    ("null", "body"),
    ("[]", "body"),
    ('{"context": [6.1, 5.35]', "body"),                       # not JSON
    ("{}", "context"),
    ('{"context": [6.1, 5.35], "trajectory": [[5, 0], [6, 1' + "9" * 5000 + "]]}", "body"),
])
@pytest.mark.slow
def test_demonstration_rejects_malformed_json(client, store_path, raw, field):
    response = client.post("/api/demonstrations", content=raw,
                           headers={"content-type": "application/json"})
    assert response.status_code in (400, 422)
    assert field in response.json()["message"]
    assert n_events(store_path) == 0


@pytest.mark.parametrize("change, field, words", [
    ({"context": [6.1, 5.35, 1.0]}, "context", "at most 2"),
    ({"context": [6.1]}, "context", "at least 2"),
    ({"context": 6.1}, "context", "valid list"),
    ({"context": ["6.1", "5.35"]}, "context[0]", "valid number"),   # strict: no strings
    ({"context": [True, 5.35]}, "context[0]", "valid number"),      # strict: no booleans
    ({"context": [None, 5.35]}, "context[0]", "valid number"),
    ({"context": [6.1, 1e6]}, "context[1]", "less than or equal to 1000"),
    ({"trajectory": [[5.0, 0.0]]}, "trajectory", "at least 2"),
    ({"trajectory": [[5.0, 0.0, 1.0], [6.1, 5.35, 1.0]]}, "trajectory[0]", "at most 2"),
    ({"trajectory": [5.0, 0.0, 6.1, 5.35]}, "trajectory[0]", "valid list"),
    ({"trajectory": [[5.0, 0.0]] * (MAX_SAMPLES + 1)}, "trajectory", f"at most {MAX_SAMPLES}"),
    ({"trajectory": {"x": [5.0, 6.1], "y": [0.0, 5.35]}}, "trajectory", "valid list"),
    ({"times": [0.0, 0.5]}, "times", "expected 3 time stamps"),
    ({"times": [0.0, 0.5, 0.5]}, "times", "strictly increasing"),
    ({"times": "0 1 2"}, "times", "valid list"),
    ({"source": "human"}, "source", "Extra inputs"),
])
@pytest.mark.slow
def test_demonstration_rejects_bad_fields(client, store_path, change, field, words):
    response = client.post("/api/demonstrations", json={**GOOD, **change})
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["message"].startswith(field) and words in body["message"], body["message"]
    assert any(error["field"] == field for error in body["errors"])
    assert "got" in body["message"]
    assert n_events(store_path) == 0


def test_oversized_bodies_are_refused_with_413(client, store_path):
    padding = " " * (MAX_BODY_BYTES + 1)
    response = client.post("/api/demonstrations", content=json.dumps(GOOD) + padding,
                           headers={"content-type": "application/json"})
    assert response.status_code == 413 and "at most" in response.json()["message"]

    def chunks():   # no Content-Length: counted while reading
        for _ in range(MAX_BODY_BYTES // 65536 + 2):
            yield b" " * 65536

    response = client.post("/api/demonstrations", content=chunks(),
                           headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert n_events(store_path) == 0
    assert client.post("/api/demonstrations", json=GOOD).status_code == 201


def test_a_demonstration_off_the_goals_uses_its_own_context(client):
    record = post_demo(client, [2.0, 2.0]).json()
    assert record["goal_index"] is None and record["context"] == [2.0, 2.0]


# ---------------------------------------------------------------------------- prediction
def test_predict_gives_mean_band_and_verdict(client, store_path):
    goal = goals_of(client)[0]
    before = client.get("/api/predict", params={"x": goal[0], "y": goal[1]}).json()
    assert before["verdict"] == "ask" and "ask for a demonstration" in before["message"]
    assert np.array(before["mean"]).shape == (50, 2) and np.array(before["std"]).shape == (50, 2)
    post_demo(client, goal)
    after = client.get("/api/predict", params={"x": goal[0], "y": goal[1]}).json()
    assert after["verdict"] == "execute" and after["uncertainty"] < UNC_MAX
    assert after["goal_index"] == 0 and after["item_id"] == 1
    # The same numbers as the skill rebuilt from the log.
    with SkillStore.open(store_path) as store:
        reference = store.build_skill().predict(goal)
    np.testing.assert_allclose(after["mean"], reference.mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(after["std"], reference.std, rtol=0, atol=1e-12)
    # The path reaches the goal and the band is narrow there (both in cm).
    assert np.linalg.norm(np.array(after["mean"][-1]) - goal) < 0.1
    # Before any data the band is wide between the start and the goal, which the shown path
    # (the prior through the start square and the goal) pins.
    assert max(s for row in after["std"] for s in row) < 0.1 < min(before["std"][25])
    far = client.get("/api/predict", params={"x": -900, "y": 900}).json()
    assert far["verdict"] == "ask"


@pytest.mark.parametrize("params, field", [
    ({"x": 1.0}, "y"),
    ({"x": "nan", "y": 1.0}, "x"),
    ({"x": 1.0, "y": "inf"}, "y"),
    ({"x": "-Infinity", "y": 1.0}, "x"),
    ({"x": "one", "y": 1.0}, "x"),
    ({"x": 1e9, "y": 1.0}, "x"),
    ({"x": 1.0, "y": ""}, "y"),
])
def test_predict_rejects_bad_query(client, params, field):
    response = client.get("/api/predict", params=params)
    assert response.status_code == 422
    assert response.json()["message"].startswith(field)


def test_heatmap_is_lowest_where_the_skill_was_taught(client):
    post_demo(client, [6.0, 5.0])
    heat = client.get("/api/heatmap", params={"n": 20}).json()
    values = np.array(heat["uncertainty"])
    assert values.shape == (20, 20) and len(heat["x"]) == len(heat["y"]) == 20
    assert heat["low"] <= values.min() and values.max() <= heat["high"] + 1e-12
    row, col = np.unravel_index(np.argmin(values), values.shape)
    assert abs(heat["x"][col] - 6.0) <= 0.5 and abs(heat["y"][row] - 5.0) <= 0.5
    for n in (1, 101, "many", 2.5):
        response = client.get("/api/heatmap", params={"n": n})
        assert response.status_code == 422 and response.json()["message"].startswith("n")


def test_heatmap_follows_every_change_of_the_store(client, store_path):
    """The page keeps its grid as a candidate set of the live skill; after demonstrations, a
    refinement, an undo and another process's write it still equals a fresh skill's values."""
    def fresh_heat(n):
        heat = client.get("/api/heatmap", params={"n": n}).json()
        xs, ys = np.array(heat["x"]), np.array(heat["y"])
        grid = np.column_stack([np.tile(xs, n), np.repeat(ys, n)])
        with SkillStore.open(store_path) as store:
            expected = store.build_skill().uncertainty(grid) if len(store) else None
        return np.array(heat["uncertainty"]).ravel(), expected

    goals = goals_of(client)
    for i, goal in enumerate(goals[:3]):
        post_demo(client, goal, seed=i)
        values, expected = fresh_heat(12)
        np.testing.assert_allclose(values, expected, atol=1e-10)
    client.post("/api/refinements", json={"context": goals[1],
                                          "trajectory": demo(goals[1], seed=9).tolist()})
    client.post("/api/undo")
    values, expected = fresh_heat(12)
    np.testing.assert_allclose(values, expected, atol=1e-10)
    with SkillStore.open(store_path) as other:             # another process's write
        other.record_demonstration(goals[4], demo(goals[4], seed=4))
    values, expected = fresh_heat(12)
    np.testing.assert_allclose(values, expected, atol=1e-10)
    values, expected = fresh_heat(7)                       # another size: a new grid
    np.testing.assert_allclose(values, expected, atol=1e-10)


# ---------------------------------------------------------------------------- refinement
def test_refinement_replaces_the_goals_data_and_keeps_history(client, store_path):
    goal = goals_of(client)[0]
    post_demo(client, goal)
    corrected = demo(goal, seed=5) + np.sin(np.linspace(0, np.pi, len(demo(goal, seed=5))))[
        :, None] * [0.8, 0.0]
    response = client.post("/api/refinements", json={"context": goal,
                                                     "trajectory": corrected.tolist()})
    assert response.status_code == 201
    record = response.json()
    assert record["source"] == "refinement" and record["replaces"] == 1 and record["id"] == 2
    state = client.get("/api/state").json()
    assert [item["id"] for item in state["items"]] == [2]
    assert state["goals"][0]["item_id"] == 2
    assert [e["text"] for e in state["history"]] == ["1 human", "2 refinement (replaces 1)"]
    # The prediction follows the correction: its middle moved about 0.8 cm to the right.
    mean = np.array(client.get("/api/predict", params={"x": goal[0], "y": goal[1]}).json()["mean"])
    original = demo(goal)
    middle = np.interp(0.5, np.linspace(0, 1, len(original)), original[:, 0])
    assert mean[25, 0] - middle > 0.5
    # The replaced item is no longer active: refining it explicitly is a conflict.
    again = client.post("/api/refinements", json={"context": goal, "replaces": 1,
                                                  "trajectory": corrected.tolist()})
    assert again.status_code == 409 and "replaces" in again.json()["message"]
    missing = client.post("/api/refinements", json={"context": goal, "replaces": 99,
                                                    "trajectory": corrected.tolist()})
    assert missing.status_code == 409 and "99" in missing.json()["message"]
    explicit = client.post("/api/refinements", json={"context": goal, "replaces": 2,
                                                     "trajectory": demo(goal).tolist()})
    assert explicit.status_code == 201 and explicit.json()["replaces"] == 2
    assert n_events(store_path) == 3


def test_refinement_without_data_adds_a_demonstration(client):
    goal = goals_of(client)[4]
    record = client.post("/api/refinements", json={"context": goal,
                                                   "trajectory": demo(goal).tolist()}).json()
    assert record["replaces"] is None and record["source"] == "human"


@pytest.mark.parametrize("change, field", [
    ({"replaces": 0}, "replaces"),
    ({"replaces": "1"}, "replaces"),
    ({"replaces": 1.0}, "replaces"),
    ({"replaces": 2**70}, "replaces"),
    ({"trajectory": [[0.0, float("nan")], [1.0, 1.0]]}, "trajectory[0][1]"),
    ({"context": None}, "context"),
])
def test_refinement_rejects_bad_fields(client, store_path, change, field):
    body = {**GOOD, **change}
    response = client.post("/api/refinements", content=json.dumps(body),
                           headers={"content-type": "application/json"})
    assert response.status_code == 422 and response.json()["message"].startswith(field)
    assert n_events(store_path) == 0


# ---------------------------------------------------------------------------- exploration
def test_explore_executes_certain_goals_and_records_what_it_reached(client, store_path):
    goals = goals_of(client)
    for k in (0, 3, 7):
        post_demo(client, goals[k], seed=k)
    response = client.post("/api/explore", json={"steps": 3})
    assert response.status_code == 200
    result = response.json()
    assert 1 <= len(result["added"]) <= 3 and result["steps_requested"] == 3
    with SkillStore.open(store_path) as store:
        sources = {item.id: item.source for item in store.items()}
    for added in result["added"]:
        assert sources[added["id"]] == "exploration"
        assert added["goal_index"] not in (0, 3, 7)
        assert added["uncertainty_before"] < UNC_MAX              # Alg. 3: only below trigger
        assert added["uncertainty_after"] < added["uncertainty_before"]
        # The world's tracking error: the reached point is near the executed prediction's end.
        assert np.linalg.norm(np.array(added["reached"]) - added["goal"]) < 2.0
    if len(result["added"]) < 3:
        assert result["stopped"] and result["request"] is not None


def test_explore_on_an_empty_store_asks_for_a_demonstration(client, store_path):
    result = client.post("/api/explore", json={"steps": 5}).json()
    assert result["added"] == [] and result["request"] is not None
    assert "demonstrate goal" in result["stopped"]
    assert n_events(store_path) == 0
    assert client.post("/api/explore", json={}).status_code == 200   # steps default to 1


@pytest.mark.parametrize("body, field", [
    ({"steps": 0}, "steps"),
    ({"steps": MAX_EXPLORE_STEPS + 1}, "steps"),
    ({"steps": "3"}, "steps"),
    ({"steps": 2.5}, "steps"),
    ({"steps": True}, "steps"),
    ({"steps": 2, "strategy": "best"}, "strategy"),
    ([3], "body"),
])
@pytest.mark.slow
def test_explore_rejects_bad_bodies(client, body, field):
    response = client.post("/api/explore", json=body)
    assert response.status_code == 422 and response.json()["message"].startswith(field)


# ---------------------------------------------------------------------------- undo, download
def test_undo_walks_back_as_new_events(client, store_path):
    nothing = client.post("/api/undo")
    assert nothing.status_code == 409 and "nothing to undo" in nothing.json()["message"]
    goal = goals_of(client)[0]
    post_demo(client, goal)
    client.post("/api/refinements", json={"context": goal, "trajectory": demo(goal, 1).tolist()})
    first = client.post("/api/undo").json()
    assert first["undone"] == 2 and first["restored"] == 1 and first["n_items"] == 1
    assert [i["id"] for i in client.get("/api/state").json()["items"]] == [1]
    second = client.post("/api/undo").json()
    assert second["undone"] == 1 and second["restored"] is None and second["n_items"] == 0
    history = client.get("/api/history").json()
    assert [e["kind"] for e in history] == ["record", "record", "undo", "undo"]
    assert [e["undoes"] for e in history[2:]] == [2, 1]
    assert n_events(store_path) == 4
    assert client.post("/api/undo").status_code == 409
    # redo brings the undone items back, newest undo first, as new items
    state = client.get("/api/state").json()
    assert state["redoable"] == 1 and state["undoable"] is None
    redone = client.post("/api/redo").json()
    assert redone["redone"] == 1 and redone["replaces"] is None and redone["n_items"] == 1
    again = client.post("/api/redo").json()
    assert again["redone"] == 2 and again["replaces"] == redone["id"]   # the refinement again
    assert client.get("/api/history").json()[-1]["redoes"] == 2
    nothing = client.post("/api/redo")
    assert nothing.status_code == 409 and "nothing to redo" in nothing.json()["message"]
    assert client.get("/api/state").json()["redoable"] is None


def test_download_is_a_consistent_copy_and_nothing_is_written_beside_the_store(
        client, store_path, tmp_path):
    before = {p.name for p in tmp_path.iterdir()}
    goal = goals_of(client)[0]
    post_demo(client, goal)
    client.post("/api/refinements", json={"context": goal, "trajectory": demo(goal, 1).tolist()})
    response = client.get("/api/store")
    assert response.status_code == 200
    assert response.content.startswith(b"SQLite format 3\x00")
    assert response.headers["content-disposition"] == 'attachment; filename="page.db"'
    copy = tmp_path / "downloads" / "copy.db"
    copy.parent.mkdir()
    copy.write_bytes(response.content)
    with SkillStore.open(copy) as downloaded, SkillStore.open(store_path) as original:
        assert [e.describe() for e in downloaded.history()] == [
            e.describe() for e in original.history()]
        np.testing.assert_array_equal(downloaded.items()[0].trajectory,
                                      original.items()[0].trajectory)
    after = {p.name for p in tmp_path.iterdir()} - {"downloads"}
    assert after - before <= {"page.db-wal", "page.db-shm"}, after - before


# ---------------------------------------------------------------------------- goals
@pytest.mark.slow
def test_goals_can_be_added_and_removed(client):
    assert client.post("/api/goals", json={"context": [2.0, 9.5]}).status_code == 201
    goals = goals_of(client)
    assert len(goals) == 11 and goals[-1] == [2.0, 9.5]
    duplicate = client.post("/api/goals", json={"context": [2.0, 9.5]})
    assert duplicate.status_code == 409 and "already" in duplicate.json()["message"]
    off = client.post("/api/goals", json={"context": [2.0, 10.5]})
    assert off.status_code == 422 and off.json()["message"].startswith("context[1]")
    removed = client.delete("/api/goals/0").json()["goals"]
    assert len(removed) == 10 and removed[0] == goals[1]
    assert client.delete("/api/goals/10").status_code == 409
    assert client.delete("/api/goals/-1").status_code == 422
    assert client.delete("/api/goals/first").status_code == 422
    for k in range(MAX_GOALS - 10):
        assert client.post("/api/goals", json={"context": [k / 10, 1.0]}).status_code == 201
    full = client.post("/api/goals", json={"context": [5.0, 5.0]})
    assert full.status_code == 409 and f"at most {MAX_GOALS}" in full.json()["message"]
    for _ in range(MAX_GOALS):
        assert client.delete("/api/goals/0").status_code == 200
    state = client.get("/api/state").json()     # no goals: nothing to request, nothing breaks
    assert state["goals"] == [] and state["next_request"] is None
    assert client.post("/api/explore", json={"steps": 2}).json()["stopped"] == "there are no goals"


@pytest.mark.slow
def test_edited_goals_live_in_the_store_and_survive_a_restart(store_path):
    with open_client(store_path) as first:
        defaults = goals_of(first)
        with SkillStore.open(store_path) as store:
            assert not store.goals_written                 # viewing writes nothing
        assert first.post("/api/goals", json={"context": [2.0, 9.5]}).status_code == 201
        with SkillStore.open(store_path) as store:         # the first edit moved the whole set
            assert [g.context.tolist() for g in store.goals()] == defaults + [[2.0, 9.5]]
        assert first.delete("/api/goals/3").status_code == 200
        edited = goals_of(first)
        assert edited == defaults[:3] + defaults[4:] + [[2.0, 9.5]]
        with open_client(store_path) as second:            # another server on the same store
            assert goals_of(second) == edited
            assert second.post("/api/goals", json={"context": [1.0, 9.0]}).status_code == 201
        assert goals_of(first) == edited + [[1.0, 9.0]]   # ... whose edit the first one sees
    # a restart, even with other goals asked for, keeps the stored set
    with open_client(store_path, goals=[[5.0, 5.0]]) as restarted:
        assert goals_of(restarted) == edited + [[1.0, 9.0]]
        for _ in range(len(edited) + 1):
            assert restarted.delete("/api/goals/0").status_code == 200
    with open_client(store_path) as emptied:               # an empty set is kept too
        assert goals_of(emptied) == []
    with SkillStore.open(store_path) as store:             # the log keeps every edit
        rows = store._db().execute("SELECT kind FROM goals").fetchall()
        assert [r[0] for r in rows].count("remove") == len(edited) + 2


def test_removing_the_only_unedited_goal_is_stored(store_path):
    with open_client(store_path, goals=[[4.0, 6.0]]) as client:
        assert client.delete("/api/goals/0").json()["goals"] == []
    with open_client(store_path, goals=[[4.0, 6.0]]) as client:
        assert goals_of(client) == []


# ---------------------------------------------------------------------------- errors, startup
def test_unknown_routes_and_methods_answer_json(client):
    missing = client.get("/api/nothing")
    assert missing.status_code == 404 and missing.json()["message"] == "Not Found"
    wrong = client.get("/api/undo")
    assert wrong.status_code == 405 and "message" in wrong.json()


def test_cross_origin_writes_and_foreign_hosts_are_refused(client, store_path):
    evil = client.post("/api/demonstrations", json=GOOD, headers={"Origin": "http://evil.example"})
    assert evil.status_code == 403 and "evil.example" in evil.json()["message"]
    assert client.post("/api/undo", headers={"Origin": "null"}).status_code == 403
    assert n_events(store_path) == 0
    # The page's own origin, and scripts that send no Origin, pass; reading is not guarded.
    own = client.post("/api/demonstrations", json=GOOD, headers={"Origin": "http://testserver"})
    assert own.status_code == 201
    assert client.get("/api/state", headers={"Origin": "http://evil.example"}).status_code == 200
    hosts = ["127.0.0.1", "localhost"]
    with TestClient(create_app(store_path, allowed_hosts=hosts),
                    base_url="http://rebound.example") as foreign:
        assert foreign.get("/api/state").status_code == 400
    with TestClient(create_app(store_path, allowed_hosts=hosts),
                    base_url="http://127.0.0.1:8000") as local:
        assert local.get("/api/state").json()["n_events"] == 1


def test_everything_persists_across_app_instances(store_path):
    with open_client(store_path) as first:
        goals = goals_of(first)
        post_demo(first, goals[0])
        post_demo(first, goals[3], seed=3)
        first.post("/api/refinements", json={"context": goals[0],
                                             "trajectory": demo(goals[0], 9).tolist()})
        first.post("/api/explore", json={"steps": 2})
        state_1 = first.get("/api/state").json()
        heat_1 = first.get("/api/heatmap").json()
    with open_client(store_path) as second:
        state_2 = second.get("/api/state").json()
        heat_2 = second.get("/api/heatmap").json()
    assert state_2["items"] == state_1["items"] and state_2["history"] == state_1["history"]
    assert [g["uncertainty"] for g in state_2["goals"]] == pytest.approx(
        [g["uncertainty"] for g in state_1["goals"]], rel=1e-9)
    np.testing.assert_allclose(heat_2["uncertainty"], heat_1["uncertainty"], rtol=1e-9)
    assert state_1["n_events"] >= 4


def test_the_page_refuses_stores_of_other_skills(tmp_path):
    config = default_skill_config()
    with SkillStore.create(tmp_path / "three.db", config) as store:
        store.record_demonstration([1.0, 2.0, 3.0], np.ones((5, 2)))
    with pytest.raises(ValueError, match="2-D contexts, got 3-D"):
        create_app(tmp_path / "three.db")
    (tmp_path / "notes.db").write_text("not a database")
    from teachable.store import StoreError
    with pytest.raises(StoreError, match="not an SQLite database"):
        create_app(tmp_path / "notes.db")


def test_missing_fastapi_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "fastapi", None)
    monkeypatch.delitem(sys.modules, "teachable.web.app")
    with pytest.raises(ImportError, match=r"pip install 'teachable\[web\]'"):
        importlib.import_module("teachable.web.app")
    monkeypatch.undo()
    importlib.import_module("teachable.web.app")


def test_serve_command_is_registered_and_checks_its_arguments(capsys):
    from teachable.cli import build_parser

    args = build_parser().parse_args(["serve", "--store", "x.db", "--port", "8123"])
    assert (str(args.store), args.host, args.port) == ("x.db", "127.0.0.1", 8123)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["serve", "--port", "99999"])
    assert "expected a port" in capsys.readouterr().err


def test_serve_refuses_a_file_that_is_not_a_store(tmp_path, capsys):
    from teachable.cli import main

    (tmp_path / "notes.db").write_text("shopping list")
    assert main(["serve", "--store", str(tmp_path / "notes.db"), "--port", "0"]) == 1
    assert "not a teachable skill store" in capsys.readouterr().err
    assert (tmp_path / "notes.db").read_text() == "shopping list"


# ---------------------------------------------------------------------------- fuzz
@pytest.mark.slow
def test_fuzz_the_whole_api_from_its_openapi_schema_finds_no_5xx(store_path):
    """Schemathesis draws valid and invalid requests for every operation of the OpenAPI schema
    (up to 12 per operation, about 100 in all) against a store that already holds a few items."""
    import schemathesis

    app = create_app(store_path)
    statuses = collections.Counter()
    with TestClient(app, headers=SCRIPT) as client:
        goals = goals_of(client)
        for k in (0, 3, 7):
            post_demo(client, goals[k], seed=k)
        schema = schemathesis.openapi.from_asgi("/openapi.json", app)
        operations = [result.ok() for result in schema.get_all_operations()]
        assert len(operations) == 12           # every route, /api/redo included
        for operation in operations:
            fuzz(operation, statuses)()
    assert sum(statuses.values()) >= 80
    # The fuzz reached the handlers, not only the validation: some requests succeeded ...
    assert statuses[("POST /api/demonstrations", 2)] + statuses[("POST /api/refinements", 2)] >= 1
    # ... and some were refused.
    assert sum(v for (_, kind), v in statuses.items() if kind == 4) >= 10


def fuzz(operation, statuses):
    """A hypothesis test of one operation: valid and invalid requests, none may get a 5xx, every
    refusal carries a message."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
    from schemathesis.generation import GenerationMode

    cases = st.one_of(operation.as_strategy(generation_mode=GenerationMode.POSITIVE),
                      operation.as_strategy(generation_mode=GenerationMode.NEGATIVE))

    @settings(max_examples=12, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(case=cases)
    def check(case):
        response = case.call(headers=SCRIPT)
        statuses[(operation.label, response.status_code // 100)] += 1
        assert response.status_code < 500, (case.as_curl_command(), response.text)
        if response.status_code >= 400:
            assert response.json()["message"]

    return check
