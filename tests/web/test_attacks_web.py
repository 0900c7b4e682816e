"""Every attack of issue 12 on the page's server, replayed against real ``teachable serve``
processes through a real HTTP client (httpx), on loopback addresses only.

Each case is one that broke before (the issue says how it was found); every answer of every
request here is checked for what the target demands: no 5xx, a JSON body with a message, and no
absolute path of this machine. Every request loop is bounded in rounds and in seconds.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import pytest
from conftest import stop_process

from teachable.store import SkillStore
from teachable.web.app import create_app
from teachable.web.limits import MAX_ERRORS, MAX_GOALS, MAX_MESSAGE_CHARS
from teachable.worlds.drawing import DrawingTeacher

#: The header a script sends with a request that changes something.
SCRIPT = {"X-Teachable": "1"}
#: Most rounds of each race, and most seconds they may take together.
ROUNDS, ROUND_SECONDS = 25, 90.0
TOKEN = "correct-horse-battery"


# ---------------------------------------------------------------------------- servers
class Served:
    """A ``teachable serve`` process and a client that checks every answer it gets."""

    def __init__(self, process: subprocess.Popen, url: str, folder: Path, output: list[str]):
        self.process, self.url, self.folder, self.output = process, url, folder, output
        self.answers: list[httpx.Response] = []
        self.client = self.connect()

    def connect(self, url: str | None = None, script: bool = True,
                headers: dict | None = None) -> httpx.Client:
        """A client of this server (``script``: it sends :data:`SCRIPT` with every request)."""
        headers = {**(SCRIPT if script else {}), **(headers or {})}
        return httpx.Client(base_url=url or self.url, headers=headers, timeout=30,
                            event_hooks={"response": [self._check]})

    def _check(self, response: httpx.Response) -> None:
        response.read()
        self.answers.append(response)
        assert response.status_code < 500, (response.request.url, response.text[:500])
        assert str(self.folder) not in response.text, response.text[:500]
        if response.status_code >= 400 and response.request.method != "HEAD":
            assert response.json()["message"], response.text[:500]


def _read_lines(process: subprocess.Popen, output: list[str]) -> None:
    for line in process.stdout:
        output.append(line)


@contextmanager
def serve(store: Path, *arguments: str, host: str = "127.0.0.1"):
    """``teachable serve --port 0`` on ``store``; yields a :class:`Served` once it answers."""
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(store), "--create",
         "--port", "0",
         "--host", host, *arguments],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    output: list[str] = []
    threading.Thread(target=_read_lines, args=(process, output), daemon=True).start()
    try:
        # A server on every interface is tested through 127.0.0.1 (only loopback traffic).
        url = _wait_for_url(process, output).replace("//0.0.0.0:", "//127.0.0.1:")
        served = Served(process, url, store.parent, output)
        deadline = time.monotonic() + 30
        while True:
            try:
                served.client.get("/api/state", headers={"Authorization": f"Bearer {TOKEN}"})
                break
            except httpx.TransportError:
                assert time.monotonic() < deadline, "".join(output)
                time.sleep(0.1)
        yield served
    finally:
        stop_process(process)


def _wait_for_url(process: subprocess.Popen, output: list[str]) -> str:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for line in output:
            if " at http" in line:
                return line.split(" at ", 1)[1].split()[0].rstrip("/")
        assert process.poll() is None, f"serve exited with {process.returncode}: {output}"
        time.sleep(0.05)
    raise AssertionError(f"serve printed no URL within 60 s: {output}")


def run_serve(*arguments: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """``teachable serve ...`` expected to stop by itself (a refusal)."""
    return subprocess.run([sys.executable, "-m", "teachable", "serve", *arguments],
                          capture_output=True, text=True, timeout=timeout)


def demo(goal, seed: int = 0) -> dict:
    trajectory = DrawingTeacher(imperfection=0.01, random_state=seed).demonstrate(goal)
    return {"context": list(goal), "trajectory": trajectory.tolist()}


def at_once(*calls):
    """Run ``calls`` in threads released together; their results, in order (an exception
    raised in a thread is raised here)."""
    barrier = threading.Barrier(len(calls))
    results: list = [None] * len(calls)

    def run(k, call):
        barrier.wait()
        try:
            results[k] = call()
        except BaseException as error:   # re-raised below, in the test's thread
            results[k] = error

    threads = [threading.Thread(target=run, args=(k, c)) for k, c in enumerate(calls)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    for result in results:
        if isinstance(result, BaseException):
            raise result
    return results


def rounds():
    """Round numbers, at most ROUNDS and at most ROUND_SECONDS in all."""
    deadline = time.monotonic() + ROUND_SECONDS
    for k in range(ROUNDS):
        if time.monotonic() > deadline:
            return
        yield k


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """One server for the cases that leave its store as they found it."""
    with serve(tmp_path_factory.mktemp("shared") / "shared.db") as served:
        yield served


@pytest.fixture
def pair(tmp_path):
    """Two servers on one new store (docs/web.md supports this)."""
    store = tmp_path / "shared.db"
    with SkillStore.create(store, _skill_config()):
        pass
    with serve(store) as a, serve(store) as b:
        yield a, b, store


def _skill_config() -> dict:
    from teachable.web.defaults import default_skill_config

    return default_skill_config()


# ---------------------------------------------------------------------------- 1: two servers
@pytest.mark.slow
def test_redo_racing_an_undo_on_another_server_answers_the_item_it_redid(pair):
    """Issue 12.1: undo on B against redo on A gave 500 (RedoOut.redone = None)."""
    a, b, store = pair
    goal = a.client.get("/api/state").json()["goals"][0]["context"]
    outcomes = set()
    for k in rounds():
        assert a.client.post("/api/demonstrations", json=demo(goal, k)).status_code == 201
        undo, redo = at_once(lambda: b.client.post("/api/undo"),
                             lambda: a.client.post("/api/redo"))
        assert undo.status_code == 200, undo.text
        assert redo.status_code in (200, 409), redo.text
        outcomes.add(redo.status_code)
        if redo.status_code == 200:
            # The redone item is the one B undid, recorded again with its data.
            assert redo.json()["redone"] == undo.json()["undone"]
            assert redo.json()["context"] == undo.json()["context"]
            assert a.client.post("/api/undo").status_code == 200
    # Both servers and a fresh replay of the log agree.
    state_a, state_b = a.client.get("/api/state").json(), b.client.get("/api/state").json()
    assert state_a["items"] == state_b["items"] and state_a["n_events"] == state_b["n_events"]
    with SkillStore.open(store) as opened:
        assert list(opened.item_ids) == [item["id"] for item in state_a["items"]]
    assert outcomes, "no round ran"


@pytest.mark.slow
def test_refining_an_item_another_server_undoes_answers_409(pair):
    """Issue 12.1: refining an item the other server just undid answered 422 "invalid value"."""
    a, b, _ = pair
    goal = a.client.get("/api/state").json()["goals"][1]["context"]
    for k in rounds():
        item = a.client.post("/api/demonstrations", json=demo(goal, k)).json()["id"]
        refinement = {**demo(goal, 100 + k), "replaces": item}
        undo, refine = at_once(
            lambda: b.client.post("/api/undo"),
            lambda body=refinement: a.client.post("/api/refinements", json=body))
        assert undo.status_code == 200, undo.text
        assert refine.status_code in (201, 409), refine.text
        if refine.status_code == 409:
            message = refine.json()["message"]
            assert message.startswith("replaces:") and str(item) in message, message
        else:                                # the undo came second: it undid the refinement
            assert undo.json()["undone"] == refine.json()["id"]
            assert b.client.post("/api/undo").json()["undone"] == item


@pytest.mark.slow
def test_adding_a_goal_another_server_adds_answers_409_naming_that_goal(pair):
    """Issue 12.1: adding a goal the other server just added answered 422, naming a goal the
    user never sent (the first edit moves the whole set into the store)."""
    a, b, _ = pair
    for k in rounds():
        goal = [round(0.5 + 0.3 * k, 2), 9.5]
        body = {"context": goal}
        first, second = at_once(lambda body=body: a.client.post("/api/goals", json=body),
                                lambda body=body: b.client.post("/api/goals", json=body))
        statuses = sorted([first.status_code, second.status_code])
        assert statuses == [201, 409], (first.text, second.text)
        refused = first if first.status_code == 409 else second
        assert str(goal) in refused.json()["message"]
        goals = a.client.get("/api/state").json()["goals"]
        assert [g["context"] for g in goals].count(goal) == 1
        index = len(goals) - 1
        path = f"/api/goals/{index}"
        removed = at_once(lambda path=path: a.client.delete(path),
                          lambda path=path: b.client.delete(path))
        assert {r.status_code for r in removed} <= {200, 409}, [r.text for r in removed]
    assert len(a.client.get("/api/state").json()["goals"]) <= MAX_GOALS


# ---------------------------------------------------------------------------- 2: rebinding
def _loopback_v6() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.parametrize("host, token", [
    ("127.1", None), ("127.0.0.2", None), ("localhost", None), ("0.0.0.0", TOKEN),
    pytest.param("::1", None, marks=pytest.mark.skipif(not _loopback_v6(),
                                                       reason="no IPv6 loopback here")),
])
@pytest.mark.slow
def test_a_rebinding_page_can_neither_read_nor_write_the_store(tmp_path, host, token):
    """Issue 12.2: --host 127.1, 127.0.0.2 and 0.0.0.0 accepted Host: evil.example with a
    matching Origin, so a rebinding page could download and write the store."""
    store = tmp_path / "bound.db"
    arguments = ("--token", token) if token else ()
    with serve(store, *arguments, host=host) as served:
        url = served.url
        auth = {"Authorization": f"Bearer {token}"} if token else {}
        forged = {"Host": "evil.example", "Origin": "http://evil.example", **auth}
        with served.connect(url, headers=auth) as client:
            for method, path in (("GET", "/api/store"), ("GET", "/api/state"),
                                 ("POST", "/api/undo"), ("GET", "/")):
                answer = client.request(method, path, headers=forged)
                assert answer.status_code == 400, (method, path, answer.text)
                assert "evil.example" in answer.json()["message"]
            assert client.get("/api/state").status_code == 200     # its own address passes
            assert client.get("/api/store").content.startswith(b"SQLite format 3")
        with SkillStore.open(store) as opened:
            assert len(opened) == 0


@pytest.mark.slow
def test_all_interfaces_need_a_token_and_warn(tmp_path):
    """Issue 12.2: --host 0.0.0.0 gave no warning and no authentication."""
    refused = run_serve("--store", str(tmp_path / "open.db"), "--host", "0.0.0.0", "--port", "0")
    assert refused.returncode == 1 and "--token" in refused.stderr and "serving" not in \
        refused.stdout
    assert not (tmp_path / "open.db").exists()
    with serve(tmp_path / "guarded.db", "--token", TOKEN, host="0.0.0.0") as served:
        assert "warning" in "".join(served.output)
        with served.connect() as client:
            assert client.get("/api/state").status_code == 401
            assert client.get("/api/store").status_code == 401
            assert client.post("/api/undo").status_code == 401
            wrong = client.get("/api/state", headers={"Authorization": "Bearer wrong-token"})
            assert wrong.status_code == 401 and "wrong token" in wrong.json()["message"]
            assert client.get("/api/state", headers={
                "Authorization": f"Bearer {TOKEN}"}).status_code == 200
            # The page opened at /?token=... gets a cookie and then works without the header.
            login = client.get(f"/?token={TOKEN}", follow_redirects=True)
            assert login.status_code == 200 and 'id="sheet"' in login.text
            assert client.get("/api/state").status_code == 200


@pytest.mark.slow
def test_cross_site_writes_without_origin_are_refused(shared):
    """Issue 12.2: a cross-site form POST to /api/undo without an Origin header was accepted."""
    served = shared
    n_items = len(served.client.get("/api/state").json()["items"])
    goal = served.client.get("/api/state").json()["goals"][0]["context"]
    assert served.client.post("/api/demonstrations", json=demo(goal)).status_code == 201
    with served.connect(script=False) as browser:
        form = browser.post("/api/undo", content=b"x=1", headers={
            "Content-Type": "application/x-www-form-urlencoded"})
        assert form.status_code == 403 and "X-Teachable" in form.json()["message"]
        evil = browser.post("/api/undo", headers={"Origin": "http://evil.example"})
        assert evil.status_code == 403 and "evil.example" in evil.json()["message"]
        null = browser.post("/api/undo", headers={"Origin": "null"})
        assert null.status_code == 403
        own = browser.post("/api/undo", headers={"Origin": served.url})
        assert own.status_code == 200
    assert len(served.client.get("/api/state").json()["items"]) == n_items


# ---------------------------------------------------------------------------- 3: amplification
def unknown_keys(n: int = 90_000) -> bytes:
    return json.dumps({str(k): 0 for k in range(n)}, separators=(",", ":")).encode()


def test_error_bodies_are_capped_in_count_and_bytes(shared):
    """Issue 12.3: one 1 MiB body of 90,000 unknown keys got a 7.9 MB 422 (81,516 errors)."""
    client = shared.client
    flood = client.post("/api/demonstrations", content=unknown_keys(),
                        headers={"Content-Type": "application/json"})
    assert flood.status_code == 413 and len(flood.content) < 1000
    assert "commas" in flood.json()["message"]
    # Under the separator bound, pydantic's errors are counted and the first ones listed.
    keys = client.post("/api/demonstrations", content=unknown_keys(5000),
                       headers={"Content-Type": "application/json"})
    assert keys.status_code == 422 and len(keys.content) < 2000
    assert "5000 unknown fields" in keys.json()["message"]
    bad = {"context": [1.0, 2.0], "trajectory": [["a", "b"]] * 5000}
    points = client.post("/api/demonstrations", json=bad)
    body = points.json()
    assert points.status_code == 422 and body["n_errors"] == 10_000
    assert len(body["errors"]) == MAX_ERRORS and len(points.content) < 10_000
    assert len(body["message"]) <= MAX_MESSAGE_CHARS and "9995 more" in body["message"]


@pytest.mark.slow
def test_every_input_size_is_bounded(tmp_path, shared):
    """Issue 12.3: --goals had no bound (20,000 goals made GET /api/state take 37 s)."""
    refused = run_serve("--store", str(tmp_path / "many.db"), "--goals", "20000", "--port", "0")
    assert refused.returncode == 2 and "--goals" in refused.stderr and "[1, 100]" in \
        refused.stderr
    assert not (tmp_path / "many.db").exists()
    with pytest.raises(ValueError, match="at most 100 goals, got 101"):
        create_app(tmp_path / "big.db", goals=np.full((101, 2), 5.0))
    # A store whose goal set another program grew to 2,000 goals is refused at start-up;
    # rows written by hand behind the store's back are reported as damage (the chain).
    store = tmp_path / "many-goals.db"
    with SkillStore.create(store, _skill_config()) as opened:
        opened.add_goals(np.column_stack([np.linspace(0, 9, 2000), np.ones(2000)]))
    stopped = run_serve("--store", str(store), "--port", "0")
    assert stopped.returncode == 1 and "at most 100 goals" in stopped.stderr
    tampered = tmp_path / "tampered.db"
    with SkillStore.create(tampered, _skill_config()) as opened:
        opened.add_goals([[5.0, 5.0]])
    with sqlite3.connect(tampered) as connection:
        connection.executemany(
            "INSERT INTO goals (kind, created, n_context_dims, context) VALUES ('add', 'x', 2, ?)",
            [(np.array([k, 1.0]).tobytes(),) for k in range(20_000)])
    stopped = run_serve("--store", str(tampered), "--port", "0")
    assert stopped.returncode == 1 and "is damaged" in stopped.stderr
    client = shared.client
    for body in ({"steps": 51}, {"steps": 10**9}):
        assert client.post("/api/explore", json=body).status_code == 422
    assert client.get("/api/heatmap", params={"n": 101}).status_code == 422
    long = {"context": [1.0, 2.0], "trajectory": [[1.0, 2.0]] * 5001}
    assert client.post("/api/demonstrations", json=long).status_code == 422


@pytest.mark.slow
def test_sigterm_is_honoured_while_a_request_waits_for_the_store(tmp_path):
    """Issue 12.3/12.4: a server ignored SIGTERM for 40 s while requests were running."""
    with serve(tmp_path / "term.db") as served:
        goal = served.client.get("/api/state").json()["goals"][0]["context"]
        holder = sqlite3.connect(tmp_path / "term.db", isolation_level=None)
        holder.execute("BEGIN IMMEDIATE")            # another process's write lock
        try:
            answers: list = []
            waiting = threading.Thread(target=_post_catching, args=(
                served.client, "/api/demonstrations", demo(goal), answers))
            waiting.start()
            time.sleep(0.3)
            served.process.send_signal(signal.SIGTERM)
            served.process.wait(8)                 # issue: 40 s
        finally:
            holder.execute("ROLLBACK")
            holder.close()
        waiting.join(10)
        # The waiting request got its answer (refused: the store was locked), not a 500.
        assert len(answers) == 1 and not isinstance(answers[0], AssertionError), answers
        if isinstance(answers[0], httpx.Response):
            assert answers[0].status_code == 409


def _post_catching(client: httpx.Client, path: str, body: dict, answers: list) -> None:
    try:
        answers.append(client.post(path, json=body))
    except (httpx.TransportError, AssertionError) as error:
        answers.append(error)


# ---------------------------------------------------------------------------- 4: locks
@pytest.mark.slow
def test_a_held_write_lock_is_answered_409_with_retry_after_and_no_path(tmp_path):
    """Issue 12.4: a POST waited 10 s for another process's write lock and answered 409 with
    the store's absolute path; GETs waited ~9 s behind it."""
    store = tmp_path / "locked.db"
    with serve(store) as served:
        goal = served.client.get("/api/state").json()["goals"][0]["context"]
        holder = sqlite3.connect(store, isolation_level=None)
        holder.execute("BEGIN IMMEDIATE")
        try:
            post, get = at_once(
                lambda: served.client.post("/api/demonstrations", json=demo(goal)),
                lambda: (time.sleep(0.2), served.client.get("/api/state"))[1])
        finally:
            holder.execute("ROLLBACK")
            holder.close()
        assert post.status_code == 409 and post.headers["Retry-After"] == "1", post.text
        assert "locked" in post.json()["message"] and "locked.db" in post.json()["message"]
        assert get.status_code in (200, 409)
        if get.status_code == 409:
            assert get.headers["Retry-After"] == "1"
        # Afterwards everything works, and nothing was written by the refused request.
        assert served.client.post("/api/demonstrations", json=demo(goal)).status_code == 201
    with SkillStore.open(store) as opened:
        assert len(opened) == 1


# ---------------------------------------------------------------------------- 8: clear errors
@pytest.mark.slow
def test_serve_names_the_flag_and_the_tampered_goal(tmp_path):
    """Issue 12.8: ``serve --seed -1`` did not name the flag; a 3-D goal in a tampered store
    stopped serve with numpy's "inhomogeneous shape"."""
    seed = run_serve("--store", str(tmp_path / "seed.db"), "--seed", "-1")
    assert seed.returncode == 2 and "argument --seed" in seed.stderr
    # a 3-D goal set written by another program through the store (chained, so not damage)
    store = tmp_path / "goal.db"
    with SkillStore.create(store, _skill_config()) as opened:
        opened.add_goals([[1.0, 1.0, 1.0]])
    stopped = run_serve("--store", str(store), "--port", "0")
    assert stopped.returncode == 1, stopped.stderr
    assert "expected 2-D goals" in stopped.stderr and "3 coordinates" in stopped.stderr
    assert "Traceback" not in stopped.stderr and "inhomogeneous" not in stopped.stderr
    # the same written by hand behind the store's back: reported as damage, no traceback
    tampered = tmp_path / "tampered-goal.db"
    with SkillStore.create(tampered, _skill_config()) as opened:
        opened.add_goals([[5.0, 5.0]])
    with sqlite3.connect(tampered) as connection:
        connection.execute("INSERT INTO goals (kind, created, n_context_dims, context) VALUES "
                           "('add', 'x', 3, ?)", (np.ones(3).tobytes(),))
    stopped = run_serve("--store", str(tampered), "--port", "0")
    assert stopped.returncode == 1 and "is damaged" in stopped.stderr
    assert "Traceback" not in stopped.stderr


@pytest.mark.slow
def test_a_bind_failure_prints_no_serving_and_creates_no_store(tmp_path):
    """Issue 12.8: a bind failure still printed "serving ..." and left an empty store."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        failed = run_serve("--store", str(tmp_path / "new.db"), "--create", "--port", str(port))
    assert failed.returncode == 1 and "cannot listen" in failed.stderr
    assert "serving" not in failed.stdout and not (tmp_path / "new.db").exists()


@pytest.mark.skipif(not _loopback_v6(), reason="no IPv6 loopback here")
@pytest.mark.slow
def test_ipv6_loopback_prints_a_url_that_works(tmp_path):
    """Issue 12.8: --host ::1 printed an invalid URL."""
    with serve(tmp_path / "six.db", host="::1") as served:
        assert served.url.startswith("http://[::1]:")
        assert httpx.URL(served.url).host == "::1"
        assert served.client.get("/api/state").status_code == 200


def test_head_answers_like_get_without_a_body(shared):
    """Issue 12.8: HEAD /api/state answered 405."""
    served = shared
    for path in ("/api/state", "/api/history", "/", "/static/app.js"):
        head, get = served.client.head(path), served.client.get(path)
        assert head.status_code == 200 and head.content == b""
        assert head.headers["content-type"] == get.headers["content-type"]
        assert int(head.headers["content-length"]) == len(get.content)
    assert served.client.head("/api/undo").status_code == 405


# ---------------------------------------------------------------------------- strict types
@pytest.mark.parametrize("change, field", [
    ({"context": ["6.1", 5.35]}, "context[0]"),
    ({"context": [True, 5.35]}, "context[0]"),
    ({"context": [{"real": 6.1, "imag": 1.0}, 5.35]}, "context[0]"),
    ({"trajectory": [[5.0, "0"], [6.1, 5.35]]}, "trajectory[0][1]"),
    ({"times": [0.0, False]}, "times"),
])
def test_strings_booleans_and_complex_numbers_are_not_floats(tmp_path, change, field):
    """Issue 12.7 (the web entries): complex, strings and booleans where floats are expected."""
    app = create_app(tmp_path / "types.db")
    from fastapi.testclient import TestClient

    with TestClient(app, headers=SCRIPT) as client:
        body = {"context": [6.1, 5.35], "trajectory": [[5.0, 0.0], [6.1, 5.35]], **change}
        answer = client.post("/api/demonstrations", json=body)
        assert answer.status_code == 422 and answer.json()["message"].startswith(field)
        for x in ("1j", "1+2j", "true", "nan", "inf"):
            assert client.get("/api/predict", params={"x": x, "y": 5}).status_code == 422
    with SkillStore.open(tmp_path / "types.db") as opened:
        assert len(opened) == 0


@pytest.mark.parametrize("argument, value, words", [
    ("unc_max", "0.2", "unc_max to be a finite number"),
    ("unc_max", True, "unc_max to be a finite number"),
    ("unc_max", 0.2 + 0j, "unc_max to be a finite number"),
    ("goals", [[1 + 2j, 5.0]], "complex numbers"),
    ("goals", [["5", "5"]], "strings"),
    ("goals", [[True, False]], "booleans"),
    ("n_goals", True, "n_goals to be an integer"),
    ("n_goals", 2.0, "n_goals to be an integer"),
    ("seed", -1, "seed to be an integer in"),
])
def test_create_app_refuses_values_of_the_wrong_type(tmp_path, argument, value, words):
    with pytest.raises(ValueError, match=words):
        create_app(tmp_path / "typed.db", **{argument: value})
    assert not (tmp_path / "typed.db").exists()


@pytest.mark.slow
def test_a_store_that_is_gone_is_an_error_not_a_new_empty_store(tmp_path):
    """Issue 12.6: deleting the store while serving, then a restart silently created an empty
    store (4 items lost). Without --create a missing store is refused and nothing is made."""
    missing = tmp_path / "gone.db"
    stopped = run_serve("--store", str(missing), "--port", "0")
    assert stopped.returncode == 1 and "--create" in stopped.stderr
    assert "Traceback" not in stopped.stderr and not missing.exists()
