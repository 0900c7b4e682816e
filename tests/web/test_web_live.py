"""The page drives one live teaching session per store, and its Explore says what happened.

Real stores, real requests through FastAPI's test client, another process's writes through a
second :class:`SkillStore` on the same file: the session is built once and brought up to date
(its answers equal a skill rebuilt from the log), exploration never runs a goal twice, its stop
holds on the next click, and an unknown goal's path runs from the start square to the goal.
"""

import warnings

import numpy as np
import pytest

with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*httpx2")  # starlette: "install httpx2 instead"
    from fastapi.testclient import TestClient

from teachable.store import SkillStore
from teachable.web.app import create_app
from teachable.worlds.drawing import DrawingTeacher, DrawingWorkspace

SCRIPT = {"X-Teachable": "1"}


@pytest.fixture
def store_path(tmp_path):
    return tmp_path / "page.db"


@pytest.fixture
def client(store_path):
    with TestClient(create_app(store_path), headers=SCRIPT) as opened:
        yield opened


def demo(goal, seed=0):
    return DrawingTeacher(imperfection=0.01, random_state=seed).demonstrate(goal).tolist()


def post(client, url, body=None, status=(200, 201)):
    response = client.post(url, json=body)
    assert response.status_code in status, response.text
    return response.json()


def goals_of(client):
    return [g["context"] for g in client.get("/api/state").json()["goals"]]


def fresh_uncertainties(store_path, goals):
    with SkillStore.open(store_path) as store:
        return store.build_skill().uncertainty(np.array(goals))


def state_uncertainties(client):
    return np.array([g["uncertainty"] for g in client.get("/api/state").json()["goals"]])


def test_one_session_follows_every_change_of_the_store(client, store_path):
    """Demonstrations, a correction, an undo, a redo and another process's records: the page
    builds its session once, and its goals' unc equals a skill rebuilt from the log."""
    page = client.app.state.page
    goals = goals_of(client)
    for k in (0, 3, 7):
        post(client, "/api/demonstrations", {"context": goals[k], "trajectory": demo(goals[k], k)})
    candidate_set = page.live.sync(page.goals, None).candidate_set
    post(client, "/api/refinements", {"context": goals[3], "trajectory": demo(goals[3], 9)})
    post(client, "/api/undo")
    post(client, "/api/redo")
    with SkillStore.open(store_path) as other:                   # another process writes
        other.record_demonstration(goals[5], demo(goals[5], 5))
        other.undo()
        other.record_demonstration(goals[6], demo(goals[6], 6))
    np.testing.assert_allclose(state_uncertainties(client),
                               fresh_uncertainties(store_path, goals), atol=1e-10)
    state = client.get("/api/state").json()
    assert [g["has_data"] for g in state["goals"]] == [k in (0, 3, 6, 7) for k in range(10)]
    assert page.live.n_builds == 1                               # never rebuilt ...
    assert page.live.sync(page.goals, None).candidate_set is candidate_set   # ... kept
    # A new goal set is a new candidate set: rebuilt once, and still exact.
    post(client, "/api/goals", {"context": [2.0, 8.0]})
    goals = goals_of(client)
    np.testing.assert_allclose(state_uncertainties(client),
                               fresh_uncertainties(store_path, goals), atol=1e-10)
    assert page.live.n_builds == 2


def test_requests_come_from_the_session_and_repeat_for_the_same_store_state(client):
    goals = goals_of(client)
    post(client, "/api/demonstrations", {"context": goals[0], "trajectory": demo(goals[0])})
    first, again = (client.get("/api/state").json() for _ in range(2))
    assert first["requests"] == again["requests"]
    unc = np.array([g["uncertainty"] for g in first["goals"]])
    without_data = [g["index"] for g in first["goals"] if not g["has_data"]]
    assert first["requests"]["max-uncertainty"] == max(without_data, key=lambda j: unc[j])
    assert first["requests"]["random"] in without_data


def test_a_correction_uses_the_sessions_rule_and_an_explicit_item_must_be_near(client):
    goal = goals_of(client)[2]
    item = post(client, "/api/demonstrations", {"context": goal, "trajectory": demo(goal)})["id"]
    # Exactly the item's context: it replaces the item.
    corrected = post(client, "/api/refinements", {"context": goal, "trajectory": demo(goal, 1)})
    assert corrected["source"] == "refinement" and corrected["replaces"] == item
    # An explicit item far from the context drawn for: refused, nothing recorded.
    far = client.post("/api/refinements", json={"context": [goal[0] + 2.0, goal[1]],
                                                "trajectory": demo(goal, 2),
                                                "replaces": corrected["id"]})
    assert far.status_code == 409 and far.json()["message"].startswith("replaces:")
    assert str(corrected["id"]) in far.json()["message"]
    assert client.get("/api/state").json()["n_events"] == 2


def test_explore_after_one_demonstration_says_why_it_ran_nothing(client):
    goals = goals_of(client)
    post(client, "/api/demonstrations", {"context": goals[0], "trajectory": demo(goals[0])})
    state = client.get("/api/state").json()
    result = post(client, "/api/explore", {"steps": 3})
    assert result["added"] == [] and result["request"] == state["next_request"]
    unc = {g["index"]: g["uncertainty"] for g in state["goals"] if not g["has_data"]}
    least = min(unc, key=unc.get)
    assert min(unc.values()) >= state["unc_max"]                # the reason is true ...
    assert (f"the least uncertain, goal {least}, has unc = {unc[least]:.3f} >= unc_max = "
            f"{state['unc_max']:g}") in result["stopped"]       # ... and said
    assert result["stopped"].endswith(f"demonstrate goal {state['next_request']} first")


def test_explore_runs_each_goal_once_and_its_stop_holds_on_the_next_click(client):
    goals = goals_of(client)
    for k in (0, 3, 7):
        post(client, "/api/demonstrations", {"context": goals[k], "trajectory": demo(goals[k], k)})
    explored, clicks = [], 0
    while clicks < 12:
        clicks += 1
        result = post(client, "/api/explore", {"steps": 1})
        if not result["added"]:
            break
        explored += [a["goal_index"] for a in result["added"]]
    assert explored and len(explored) == len(set(explored)), explored   # never a goal twice
    assert not set(explored) & {0, 3, 7}
    stopped = result["stopped"]
    assert stopped
    # Nothing changed: the next click stops the same way and records nothing.
    n_events = client.get("/api/state").json()["n_events"]
    again = post(client, "/api/explore", {"steps": 3})
    assert again["added"] == [] and again["stopped"] == stopped
    state = client.get("/api/state").json()
    assert state["n_events"] == n_events
    # Every explored goal has its exploration item as data in the state.
    items = {i["id"]: i["source"] for i in state["items"]}
    for j in explored:
        goal = state["goals"][j]
        assert goal["has_data"] and items[goal["item_id"]] == "exploration"


def test_an_undone_exploration_frees_its_goal_and_a_redo_keeps_its_aim(client):
    goals = goals_of(client)
    for k in (0, 3, 7):
        post(client, "/api/demonstrations", {"context": goals[k], "trajectory": demo(goals[k], k)})
    added = post(client, "/api/explore", {"steps": 1})["added"]
    assert len(added) == 1
    j = added[0]["goal_index"]
    post(client, "/api/undo")
    assert not client.get("/api/state").json()["goals"][j]["has_data"]
    redone = post(client, "/api/redo")
    goal = client.get("/api/state").json()["goals"][j]
    assert goal["has_data"] and goal["item_id"] == redone["id"]


def test_an_unknown_goals_path_runs_from_the_start_square_to_the_goal(client):
    goals = goals_of(client)
    post(client, "/api/demonstrations", {"context": goals[0], "trajectory": demo(goals[0])})
    start = np.array(DrawingWorkspace().start)
    for j, goal in enumerate(goals):
        answer = client.get("/api/predict", params={"x": goal[0], "y": goal[1]}).json()
        mean = np.array(answer["mean"])
        assert np.linalg.norm(mean[0] - start) < 0.05, (j, mean[0])
        if answer["uncertainty"] >= answer["unc_max"]:          # unknown: pinned exactly
            assert answer["verdict"] == "ask"
            np.testing.assert_allclose(mean[0], start, atol=1e-6)
            np.testing.assert_allclose(mean[-1], goal, atol=1e-6)
            # it heads for the goal: ever closer to it along the way
            distance = np.linalg.norm(mean - goal, axis=1)
            assert distance[len(mean) // 2] < distance[0]
