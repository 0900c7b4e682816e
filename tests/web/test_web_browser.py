"""End to end in a real headless Chromium (Debian's ``chromium``, driven by Playwright): start
``teachable serve`` on a fresh store, draw demonstrations with the mouse and with touch, see the
uncertainty drop at those goals, refine a path by dragging it, explore, undo, reload, and find
everything still there. Writes a screenshot (the README's, ``docs/images/teach-page.png``, when
TEACHABLE_UPDATE_SCREENSHOT=1 is set).

CI installs chromium (``scripts/test.sh``); without it this test fails, it does not skip.
"""

import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from conftest import stop_process

from teachable.store import SkillStore
from teachable.web.defaults import UNC_MAX

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
# The README's screenshot is rewritten only on request (TEACHABLE_UPDATE_SCREENSHOT=1), so that
# running the suite does not modify a tracked file; otherwise it goes to pytest's temp folder.
README_SCREENSHOT = ROOT / "docs" / "images" / "teach-page.png"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serving(store, create: bool):
    """``teachable serve`` in a subprocess on a free port over ``store`` (a new one with
    ``create``); yields its URL once it answers."""
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(store),
         *(["--create"] if create else []), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            if process.poll() is not None:
                pytest.fail(f"teachable serve exited with {process.returncode}: "
                            f"{process.stdout.read()}")
            try:
                if httpx.get(f"{url}/api/state", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("teachable serve did not answer within 30 s")
            time.sleep(0.1)
        yield url
    finally:
        stop_process(process)


@pytest.fixture
def server(tmp_path):
    """``teachable serve`` over a new store."""
    store = tmp_path / "browser.db"
    with serving(store, create=True) as url:
        yield url, store


@pytest.fixture
def browser():
    executable = shutil.which("chromium")
    if executable is None:
        pytest.fail("Debian's chromium is not installed, and the browser test needs it: "
                    "apt-get install -y chromium (scripts/test.sh does this)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright (Python) is not installed: pip install -e '.[test]'")
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        try:
            yield launched
        finally:
            launched.close()


# ---------------------------------------------------------------------------- page helpers
def goal_uncertainty(page, index: int) -> float:
    return float(page.get_attribute(f"#goals .goal[data-index='{index}']", "data-uncertainty"))


def table_uncertainty(page, index: int) -> float:
    return float(page.text_content(f"#goal-table tr[data-index='{index}'] td.unc"))


def client_point(page, x: float, y: float) -> tuple[float, float]:
    point = page.evaluate(f"window.teachable.toClient({x}, {y})")
    return point["x"], point["y"]


def wait_for_events(page, n: int) -> None:
    page.wait_for_function(
        f"document.body.dataset.events === '{n}' && !document.body.dataset.busy", timeout=15000)


def goal_context(page, index: int) -> list[float]:
    return json.loads(page.evaluate(
        f"JSON.stringify(window.teachable.view.state.goals[{index}].context)"))


def stroke(page, goal, n: int = 40, bow: float = 0.8):
    """Client points of a bowed stroke from the start (5, 0) to ``goal`` (sheet cm)."""
    s = np.linspace(0.0, 1.0, n)
    start = np.array([5.0, 0.0])
    d = np.asarray(goal) - start
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    points = start + s[:, None] * d + (bow * np.sin(np.pi * s))[:, None] * normal
    return [client_point(page, x, y) for x, y in points]


def draw(cdp, points, touch: bool = False, interval: float = 0.016) -> None:
    """A stroke through client ``points``, one event every ``interval`` seconds of event time
    (the timestamps the page records, however busy the machine is), by mouse or by touch."""
    start = time.time()
    for i, (x, y) in enumerate(points):
        kind = ("Start" if i == 0 else "Move") if touch else (
            "mousePressed" if i == 0 else "mouseMoved")
        stamp = start + i * interval
        if touch:
            cdp.send("Input.dispatchTouchEvent", {"type": f"touch{kind}", "timestamp": stamp,
                                                  "touchPoints": [{"x": x, "y": y}]})
        else:
            cdp.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y,
                                                  "button": "left", "buttons": 1,
                                                  "clickCount": 1, "timestamp": stamp})
    stamp = start + len(points) * interval
    if touch:
        cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": [],
                                              "timestamp": stamp})
    else:
        x, y = points[-1]
        cdp.send("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x, "y": y,
                                              "button": "left", "buttons": 0,
                                              "clickCount": 1, "timestamp": stamp})


def mean_path(page) -> np.ndarray:
    """The predicted mean path drawn on the sheet, in sheet cm (read from the SVG)."""
    points = page.get_attribute("#mean-path", "points").split()
    xy = np.array([[float(v) for v in p.split(",")] for p in points])
    return np.column_stack([xy[:, 0], 10 - xy[:, 1]])


def open_page(browser, url: str, width: int, height: int):
    """A touch-capable page at ``url``, ready; its JavaScript errors collected in a list."""
    context = browser.new_context(viewport={"width": width, "height": height}, has_touch=True)
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(url + "/")
    page.wait_for_selector("body[data-ready='1']")
    return context, page, errors


# ---------------------------------------------------------------------------- the test
@pytest.mark.slow
def test_teach_in_a_real_browser(server, browser, tmp_path):
    url, store_path = server
    context, page, errors = open_page(browser, url, 1280, 1000)
    assert page.locator("#goals .goal").count() == 10

    # -- draw a demonstration to goal 0 with the mouse -----------------------------------
    before = goal_uncertainty(page, 0)
    assert before > UNC_MAX and table_uncertainty(page, 0) == pytest.approx(before, abs=1e-3)
    goal = goal_context(page, 0)
    cdp = context.new_cdp_session(page)
    draw(cdp, stroke(page, goal))
    wait_for_events(page, 1)
    after = goal_uncertainty(page, 0)
    assert after < UNC_MAX < before, (before, after)
    assert table_uncertainty(page, 0) == pytest.approx(after, abs=1e-3)
    assert page.get_attribute("#goals .goal[data-index='0']", "data-certain") == "true"
    assert page.get_attribute("#verdict", "data-verdict") == "execute"
    with SkillStore.open(store_path) as store:          # in the store at once, as drawn
        (item,) = store.items()
        assert item.source == "human" and item.context.tolist() == goal
        assert len(item.trajectory) >= 30 and item.times is not None
        np.testing.assert_allclose(np.diff(item.times), 0.016, atol=1e-3)   # the events' times
        assert np.linalg.norm(item.trajectory[-1] - goal) < 0.1
        assert np.linalg.norm(item.trajectory[0] - [5.0, 0.0]) < 0.1

    # -- draw the goal the robot asks for, by touch ---------------------------------------
    requested = int(page.get_attribute("#request-marker .next-request", "data-goal"))
    assert requested != 0
    before_request = goal_uncertainty(page, requested)
    draw(cdp, stroke(page, goal_context(page, requested), bow=-0.5), touch=True)
    wait_for_events(page, 2)
    assert goal_uncertainty(page, requested) < UNC_MAX < before_request
    assert page.get_attribute("#request-marker .next-request", "data-goal") != str(requested)

    # -- refine goal 0: drag its predicted path 1 cm to the right -------------------------
    page.click("#goal-table tr[data-index='0']")
    page.wait_for_function("window.teachable.view.prediction && "
                           "window.teachable.view.prediction.goal_index === 0")
    page.wait_for_function("!document.body.dataset.busy")
    original = mean_path(page)
    grab = original[25]
    page.mouse.move(*client_point(page, *grab))
    page.mouse.down()
    for step in np.linspace(0.1, 1.0, 10):
        page.mouse.move(*client_point(page, grab[0] + step, grab[1]))
    page.mouse.up()
    wait_for_events(page, 3)
    refined = mean_path(page)
    shift = refined[25] - original[25]
    assert shift[0] > 0.5 and abs(shift[1]) < 0.3, shift            # it moved where dragged
    assert np.linalg.norm(refined[-1] - goal) < 0.2                   # the goal stayed put
    assert goal_uncertainty(page, 0) < UNC_MAX
    history = page.locator("#history li").all_text_contents()
    assert any("refinement (replaces 1)" in text for text in history), history

    # -- self-exploration, then undo its last item ----------------------------------------
    page.fill("#explore-steps", "3")
    page.click("#explore")
    page.wait_for_function("document.querySelectorAll('#explore-log li').length > 0")
    page.wait_for_function("!document.body.dataset.busy")
    explored = int(page.evaluate("document.body.dataset.events")) - 3
    # Goal 7 lies near goal 0 (unc about 0.19 < unc_max after the two demonstrations; the
    # uncertainty depends only on the contexts), so at least one step executes.
    assert explored >= 1, page.text_content("#explore-log")
    assert page.locator("#items .item.exploration").count() == explored
    assert page.is_disabled("#redo") and not page.is_disabled("#undo")   # nothing undone yet
    page.click("#undo")
    wait_for_events(page, 4 + explored)
    assert "Undid item" in page.text_content("#status")
    assert page.locator("#items .item").count() == 2 + explored - 1
    page.click("#redo")                                  # it comes back as a new item
    wait_for_events(page, 5 + explored)
    assert "Redid item" in page.text_content("#status") and page.is_disabled("#redo")
    assert page.locator("#items .item.exploration").count() == explored
    page.click("#undo")
    wait_for_events(page, 6 + explored)
    assert not page.is_disabled("#redo")
    page.fill("#explore-steps", "2")                     # explore again, for the screenshot
    page.click("#explore")
    page.wait_for_function("!document.body.dataset.busy")

    # -- reload: everything is still there ------------------------------------------------
    state = json.loads(page.evaluate("JSON.stringify(window.teachable.view.state)"))
    path_before_reload = mean_path(page)
    page.reload()
    page.wait_for_selector("body[data-ready='1']")
    reloaded = json.loads(page.evaluate("JSON.stringify(window.teachable.view.state)"))
    assert reloaded["n_events"] == state["n_events"] >= 6 + explored
    assert [i["id"] for i in reloaded["items"]] == [i["id"] for i in state["items"]]
    assert page.locator("#items .item").count() == len(state["items"])
    assert goal_uncertainty(page, 0) == pytest.approx(state["goals"][0]["uncertainty"])
    assert goal_uncertainty(page, requested) < UNC_MAX
    np.testing.assert_allclose(mean_path(page), path_before_reload, atol=1e-9)  # the selection
    assert page.locator("#history li").count() == state["n_events"]
    assert page.get_attribute("#verdict", "data-verdict") == "execute"

    # -- an uncertain goal: a wide band and the verdict "ask" -------------------------------
    uncertain = max(reloaded["goals"], key=lambda g: g["uncertainty"])["index"]
    page.click(f"#goal-table tr[data-index='{uncertain}']")
    page.wait_for_function("window.teachable.view.prediction && "
                           f"window.teachable.view.prediction.goal_index === {uncertain}")
    page.wait_for_function("!document.body.dataset.busy")
    assert page.get_attribute("#verdict", "data-verdict") == "ask"
    assert page.locator("#band circle").count() == 50

    page.mouse.move(1, 1)                                # no hover highlight in the picture
    screenshot = (README_SCREENSHOT if os.environ.get("TEACHABLE_UPDATE_SCREENSHOT")
                  else tmp_path / "teach-page.png")
    screenshot.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(screenshot))
    assert screenshot.stat().st_size > 20000
    assert errors == [], errors
    context.close()


# ---------------------------------------------------------------------------- what the page says
def record(url: str, goal) -> None:
    """A demonstration to ``goal`` through the JSON API (as a script would send it)."""
    s = np.linspace(0.0, 1.0, 30)[:, None]
    path = np.array([5.0, 0.0]) + s * (np.asarray(goal) - [5.0, 0.0]) \
        + 0.5 * np.sin(np.pi * s) * [1.0, 0.0]
    response = httpx.post(f"{url}/api/demonstrations", headers={"X-Teachable": "1"},
                          json={"context": list(goal), "trajectory": path.tolist()})
    assert response.status_code == 201, response.text


def drag(page, points) -> None:
    page.mouse.move(*points[0])
    page.mouse.down()
    for point in points[1:]:
        page.mouse.move(*point)
    page.mouse.up()


def boxes(page, selector: str) -> list[dict]:
    """Client rectangles of the elements ``selector`` matches (with their data-index)."""
    return page.evaluate(f"""[...document.querySelectorAll({json.dumps(selector)})].map((e) => {{
        const r = e.getBoundingClientRect();
        return {{x0: r.left, y0: r.top, x1: r.right, y1: r.bottom,
                 index: e.dataset.index ?? e.parentNode.dataset.goal ?? null}}; }})""")


def meet(a: dict, b: dict) -> bool:
    return a["x0"] < b["x1"] and b["x0"] < a["x1"] and a["y0"] < b["y1"] and b["y0"] < a["y1"]


def explore_log_ids(page) -> list[int]:
    return [int(i) for i in page.eval_on_selector_all("#explore-log li",
                                                      "(ls) => ls.map((l) => l.dataset.id)")]


def active_ids(page, source: str) -> list[int]:
    return json.loads(page.evaluate(
        "JSON.stringify(window.teachable.view.state.items"
        f".filter((i) => i.source === '{source}').map((i) => i.id))"))


@pytest.mark.slow
def test_the_page_explains_what_it_shows(server, browser, tmp_path):
    url, _ = server
    state = httpx.get(f"{url}/api/state").json()
    goals = {g["index"]: g["context"] for g in state["goals"]}
    record(url, goals[0])
    record(url, goals[httpx.get(f"{url}/api/state").json()["next_request"]])
    context, page, errors = open_page(browser, url, 1280, 800)

    # -- a stroke that does not begin at the black square: said so, nothing recorded -------
    for start, away in (([8.0, 1.0], "3.2"), ([6.3, 0.0], "1.3")):
        s = np.linspace(0.0, 1.0, 25)[:, None]
        points = np.asarray(start) + s * (np.asarray(goals[3]) - start)
        # The square flashes for 1.6 s: watched as it happens, not read afterwards (a loaded
        # machine can take longer than that between the drag and a later read).
        page.evaluate("""() => { window.flashed = false;
            const square = document.getElementById('start');
            new MutationObserver(() => { if (square.classList.contains('flash'))
                window.flashed = true; }).observe(square, {attributes: true}); }""")
        drag(page, [client_point(page, x, y) for x, y in points])
        page.wait_for_function("document.getElementById('status').classList.contains('error')")
        text = page.text_content("#status")
        assert f"began {away} cm from the start" in text and "Not recorded" in text, text
        assert page.evaluate("window.flashed")
        page.wait_for_function("!document.getElementById('start').classList.contains('flash')")
        assert page.evaluate("window.teachable.view.selection") is None   # not a click either
        page.wait_for_timeout(300)
        assert page.evaluate("document.body.dataset.events") == "2"
    with_ok = httpx.get(f"{url}/api/state").json()
    assert with_ok["n_events"] == 2

    # -- a legend for every kind of line and mark, styled like the sheet ------------------
    kinds = page.eval_on_selector_all("#line-legend li", "(ls) => ls.map((l) => l.dataset.kind)")
    assert set(kinds) >= {"human", "refinement", "exploration", "aim", "execute", "ask", "band",
                          "request", "start", "region"}, kinds
    style = ("(e) => { const s = getComputedStyle(e); "
             "return [s.stroke, s.strokeDasharray, s.fill]; }")
    assert (page.eval_on_selector("#line-legend li[data-kind='human'] line", style)
            == page.eval_on_selector("#items .item.human", style))

    # -- goal labels: none meets another, a goal's disc, the ring or its "?" ----------------
    def check_labels():
        labels = boxes(page, "#goal-labels .label")
        discs = boxes(page, "#goals .goal circle")
        ring = boxes(page, "#request-marker circle") + boxes(page, "#request-marker text")
        assert len(labels) == len(discs) == len(goals)
        for i, a in enumerate(labels):
            for b in labels[i + 1:] + discs + ring:
                assert not meet(a, b), (a, b)
        return labels

    assert np.linalg.norm(np.subtract(goals[5], goals[6])) < 0.5   # close: their labels would meet
    check_labels()

    # -- the band of an uncertain point stays on the sheet ---------------------------------
    # An uncertain path runs from the start square to its goal, its band pinched at both; near
    # the bottom edge the band reaches below the sheet, over the tick labels.
    page.mouse.click(*client_point(page, 0.6, 0.1))
    page.wait_for_function("window.teachable.view.prediction && Math.abs("
                           "window.teachable.view.prediction.context[0] - 0.6) < 0.05")
    page.wait_for_function("!document.body.dataset.busy")
    prediction = json.loads(page.evaluate("JSON.stringify(window.teachable.view.prediction)"))
    mean, std = np.asarray(prediction["mean"]), np.asarray(prediction["std"])[:, 0]
    radius = np.minimum(2 * std, 6)
    t = int(np.argmin(mean[:, 1] - radius))                    # the disc reaching lowest
    assert mean[t, 1] - radius[t] < -0.25, "the band must leave the sheet for this check"
    hits = "(p) => document.elementsFromPoint(p.x, p.y).filter((e) => e.closest('#band')).length"
    below = dict(zip("xy", client_point(page, mean[t, 0], -0.2), strict=True))   # off the sheet
    inside = dict(zip("xy", client_point(page, mean[t, 0], max(mean[t, 1], 0.1)), strict=True))
    assert page.evaluate(hits, inside) > 0                     # the band is there on the sheet
    assert page.evaluate(hits, below) == 0                     # and clipped at its edge

    # -- explore: what it did, and why a path ends where it ends ---------------------------
    assert "where it really ended" in page.text_content("#explore-help")
    page.fill("#explore-steps", "10")
    page.click("#explore")
    page.wait_for_function("document.getElementById('explore-message').textContent !== ''")
    page.wait_for_function("!document.body.dataset.busy")
    explored = active_ids(page, "exploration")
    assert explored, "the two demonstrations leave a goal certain enough to explore"
    message = page.text_content("#explore-message")
    assert f"ran {len(explored)} of the 10 steps" in message, message
    assert "where it really ended" in message and "cm from" in message, message
    if len(explored) < 10:
        assert "It stopped because" in message, message
    assert explore_log_ids(page) == explored
    aims = page.eval_on_selector_all("#aims line", "(ls) => ls.map((l) => [l.dataset.id, "
                                     "[+l.getAttribute('x2'), 10 - l.getAttribute('y2')]])")
    assert [int(i) for i, _ in aims] == explored
    for _, end in aims:                                       # each line ends at a goal
        assert min(np.linalg.norm(np.subtract(end, g)) for g in goals.values()) < 1e-9
    check_labels()
    for width, height in ((1280, 800), (390, 844)):
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(200)
        page.mouse.move(1, 1)
        shot = tmp_path / f"teach-page-{width}x{height}.png"
        page.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 20000
        assert page.evaluate("document.documentElement.scrollWidth") <= width
    page.set_viewport_size({"width": 1280, "height": 800})

    # -- undo: the undone item leaves the explore log and the sheet ------------------------
    page.click("#undo")
    wait_for_events(page, 3 + len(explored))
    assert explore_log_ids(page) == explored[:-1] == active_ids(page, "exploration")
    assert page.locator("#aims line").count() == len(explored) - 1
    assert page.text_content("#explore-message") == ""
    assert errors == [], errors
    context.close()


@pytest.mark.slow
def test_the_page_says_why_nothing_is_certain_on_a_collapsed_fit(tmp_path, browser):
    """A store whose model's fit collapsed (Skill.untrusted_fit_): every goal's unc is below
    the trigger, yet the page marks none certain and says why."""
    from conftest import collapsed_skill


    skill = collapsed_skill()
    path = tmp_path / "collapsed.db"
    with SkillStore.create(path, skill.get_config()) as store:
        for d in skill.demonstrations:
            store.record_demonstration(d.context, d.trajectory)
    with serving(path, create=False) as url:
        state = httpx.get(f"{url}/api/state").json()
        assert state["untrusted_fit"] and not state["all_certain"]
        assert not any(g["certain"] for g in state["goals"])
        context, page, errors = open_page(browser, url, 1280, 800)
        text = page.text_content("#request-text")
        assert "last fit is not trusted (k1__constant_value = " in text, text
        assert errors == []
        context.close()
