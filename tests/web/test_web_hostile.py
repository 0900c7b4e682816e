"""The page's server under hostile clients and hostile surroundings, against real ``teachable
serve`` processes on loopback addresses: a script's import of another shape into a running
page's store, requests a browser marks cross-site, slow headers, malformed cookies and a
non-ASCII token, HTTP the server's parser refuses, and a store the user cannot write.

Every loop is bounded in count and time, and every server is stopped (``stop_process``).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest
from conftest import stop_process
from test_attacks_web import demo, serve

from teachable.web.limits import BODY_TIMEOUT, HEADER_TIMEOUT


def _port(served) -> int:
    return urlsplit(served.url).port


def raw_exchange(port: int, request: bytes, timeout: float = 10) -> tuple[int, dict, bytes]:
    """Send ``request`` as bytes on a new connection and read the answer until the server
    closes it: (status, headers with lower-case names, body)."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        try:
            sock.sendall(request)
        except (BrokenPipeError, ConnectionResetError):
            pass                                   # answered before the request was all sent
        received = b""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            chunk = sock.recv(65536)
            if not chunk:
                break
            received += chunk
            head, _, body = received.partition(b"\r\n\r\n")
            headers = _headers(head)
            if "content-length" in headers and len(body) >= int(headers["content-length"]):
                break
    head, _, body = received.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    return status, _headers(head), body


def _headers(head: bytes) -> dict:
    lines = head.decode("latin-1").split("\r\n")[1:]
    return {name.strip().lower(): value.strip()
            for name, _, value in (line.partition(":") for line in lines) if name}


# ---------------------------------------------------------------------------- shapes
@pytest.mark.slow
def test_an_import_of_other_shapes_into_a_served_store_is_named_on_every_route(tmp_path):
    store = tmp_path / "page.db"
    rng = np.random.default_rng(0)
    demos = tmp_path / "three_d.npz"
    contexts = rng.uniform(1, 9, size=(3, 3))
    trajectories = np.stack([np.linspace([5, 0], c[:2], 40) for c in contexts])
    np.savez(demos, contexts=contexts, trajectories=trajectories)
    with serve(store) as served:
        client = served.client
        assert client.get("/api/state").status_code == 200
        imported = subprocess.run(
            [sys.executable, "-m", "teachable", "import", "--store", str(store), "--no-fit",
             str(demos)], capture_output=True, text=True, timeout=120)
        assert imported.returncode == 0, imported.stderr
        answers = [client.get("/api/state"), client.get("/api/predict?x=5&y=5"),
                   client.get("/api/heatmap?n=10"), client.get("/api/history"),
                   client.post("/api/goals", json={"context": [3, 5]}),
                   client.post("/api/demonstrations", json=demo((6.0, 6.0))),
                   client.post("/api/explore", json={"steps": 1})]
        for answer in answers:
            assert answer.status_code == 409, (answer.request.url, answer.text)
            body = answer.json()
            assert body["error"] == "store", body
            assert "3-D contexts" in body["message"] and "2-D" in body["message"], body
            assert "broadcast" not in body["message"] and "meanwhile" not in body["message"]


# ---------------------------------------------------------------------------- cross-site
COSTLY = ["/api/state", "/api/store", "/api/heatmap?n=37", "/api/predict?x=5&y=6",
          "/api/history"]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("hostile") / "hostile.db") as served:
        yield served


@pytest.mark.parametrize("marks", [
    {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Dest": "image"},
    {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "cors", "Sec-Fetch-Dest": "empty"},
    {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate", "Sec-Fetch-Dest": "iframe"},
    {"Sec-Fetch-Site": "same-site", "Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Dest": "script"},
    {"Sec-Fetch-Site": "same-origin", "Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Dest": "image"},
])
@pytest.mark.slow
def test_requests_a_browser_marks_cross_site_are_refused_before_any_work(page, marks):
    client = page.connect(script=False, headers=marks)
    for path in COSTLY:
        answer = client.get(path)
        assert answer.status_code == 403, (path, answer.text)
        assert answer.headers["content-type"] == "application/json"
        assert "Sec-Fetch-" in answer.json()["message"], answer.text


@pytest.mark.parametrize("marks", [
    {},                                                     # a script, an older browser
    {"Sec-Fetch-Site": "same-origin", "Sec-Fetch-Mode": "cors", "Sec-Fetch-Dest": "empty"},
    {"Sec-Fetch-Site": "none", "Sec-Fetch-Mode": "navigate", "Sec-Fetch-Dest": "document"},
])
def test_the_page_its_own_requests_and_typed_addresses_are_answered(page, marks):
    client = page.connect(script=False, headers=marks)
    for path in COSTLY:
        assert client.get(path).status_code == 200, path


def test_a_link_from_another_site_still_opens_the_page(page):
    client = page.connect(script=False, headers={
        "Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate",
        "Sec-Fetch-Dest": "document"})
    answer = client.get("/")
    assert answer.status_code == 200 and "<html" in answer.text.lower()


def test_the_download_and_the_heat_map_are_cached_until_the_store_changes(page):
    client = page.client
    first, again = client.get("/api/store"), client.get("/api/store")
    assert first.content == again.content
    heat = [client.get("/api/heatmap?n=23").json() for _ in range(2)]
    assert heat[0] == heat[1]
    recorded = client.post("/api/demonstrations", json=demo((4.0, 7.0)))
    assert recorded.status_code == 201, recorded.text
    try:
        assert client.get("/api/store").content != first.content     # the new item is in it
        fresh = client.get("/api/heatmap?n=23").json()
        assert fresh["uncertainty"] != heat[0]["uncertainty"]
    finally:
        assert client.post("/api/undo").status_code == 200


# ---------------------------------------------------------------------------- slow headers
def _limit_open_files(count: int):
    def limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (count, count))
    return limit


@pytest.mark.slow
def test_slow_header_sockets_neither_hold_the_page_nor_stay_open(tmp_path):
    """140 sockets sending a partial request and a header line every 2 s, against a server
    allowed 128 open files: the teacher's GET /api/state is answered, and every slow socket is
    closed by the server within HEADER_TIMEOUT (plus slack)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(tmp_path / "slow.db"),
         "--create", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=_limit_open_files(128))
    sockets: list[socket.socket] = []
    try:
        line = process.stdout.readline()
        assert " at http" in line, line
        # Read the server's output on: a full pipe would stop the server, not the guard.
        output: list[str] = []
        threading.Thread(target=output.extend, args=(process.stdout,), daemon=True).start()
        port = urlsplit(line.split(" at ", 1)[1].split()[0]).port
        assert httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=30).status_code == 200
        for _ in range(140):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5)
            sock.sendall(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\n")
            sockets.append(sock)
        opened = time.monotonic()
        answered = []
        for round_ in range(3):                      # the slow clients keep sending
            for sock in sockets:
                try:
                    sock.sendall(f"X-Slow-{round_}: 1\r\n".encode())
                except OSError:
                    pass
            start = time.monotonic()
            answer = httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=10)
            answered.append((answer.status_code, time.monotonic() - start))
            time.sleep(1.0)
        assert all(status == 200 for status, _ in answered), answered
        assert max(seconds for _, seconds in answered) < 5, answered
        closed = 0
        for sock in sockets:
            sock.settimeout(max(0.1, opened + HEADER_TIMEOUT + 5 - time.monotonic()))
            try:
                closed += sock.recv(1) == b""
            except ConnectionResetError:
                closed += 1
            except TimeoutError:
                pass
        assert closed == len(sockets), f"{closed} of {len(sockets)} slow sockets closed"
        assert process.poll() is None
        assert not any("Traceback" in line or "out of system resource" in line
                       for line in output), "".join(output)[-2000:]
    finally:
        for sock in sockets:
            sock.close()
        stop_process(process)


@pytest.mark.slow
def test_a_body_that_trickles_is_answered_408_in_json(page):
    """A POST that declares 1000 bytes and sends 10: answered 408 within BODY_TIMEOUT (plus
    slack), not held open."""
    with socket.create_connection(("127.0.0.1", _port(page)), timeout=BODY_TIMEOUT + 10) as sock:
        start = time.monotonic()
        sock.sendall(b"POST /api/demonstrations HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                     b"X-Teachable: 1\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 1000\r\n\r\n{\"context\"")
        received = b""
        while b"\r\n\r\n" not in received or not received.rstrip().endswith(b"}"):
            chunk = sock.recv(4096)
            if not chunk:
                break
            received += chunk
        waited = time.monotonic() - start
    head, _, body = received.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 408"), received[:300]
    assert BODY_TIMEOUT - 1 < waited < BODY_TIMEOUT + 5, waited
    assert "body: expected the whole body within" in json.loads(body)["message"]


# ---------------------------------------------------------------------------- cookies, token
TOKEN = "correct-horse-battery"


@pytest.mark.parametrize("others", [
    "a(b=1",                       # a name SimpleCookie refuses with an exception
    'prefs={"theme": "dark", "n": 2}',
    "=nameless",
    "spaced=a value with spaces",
    "bare",
    'quoted="x;y',
    "ünïcode=wert",
])
@pytest.mark.slow
def test_the_token_cookie_is_found_among_any_other_cookies(tmp_path, others):
    with serve(tmp_path / "cookies.db", "--token", TOKEN) as served:
        for header in (f"{others}; teachable-token={TOKEN}",
                       f"teachable-token={TOKEN}; {others}"):
            client = served.connect(headers={"Cookie": header.encode("utf-8")})
            answer = client.get("/api/state")
            assert answer.status_code == 200, (header, answer.text)
        wrong = served.connect(headers={
            "Cookie": f"{others}; teachable-token=wrong-token".encode()})
        assert wrong.get("/api/state").status_code == 401


@pytest.mark.slow
def test_a_non_ascii_token_works_from_the_printed_login_link(tmp_path):
    token = "pässwörd-123"
    with serve(tmp_path / "umlaut.db", "--token", token) as served:
        line = next(line for line in served.output if " at http" in line)
        link = line.split("(open ", 1)[1].split(";", 1)[0]
        assert link.isascii(), link
        browser = httpx.Client(timeout=30, follow_redirects=False)
        login = browser.get(link)
        assert login.status_code == 303, login.text
        assert browser.get(f"{served.url}/api/state").status_code == 200
        bearer = httpx.get(f"{served.url}/api/state", timeout=30,
                           headers={"Authorization": f"Bearer {token}".encode()})
        assert bearer.status_code == 200
        assert httpx.get(f"{served.url}/api/state", timeout=30).status_code == 401


# ---------------------------------------------------------------------------- HTTP errors
@pytest.mark.parametrize("request_bytes, status", [
    (b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nHost: 127.0.0.1\r\n\r\n", 400),
    (b"POST /api/undo HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: -1\r\n\r\n", 400),
    (b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * (1 << 20)
     + b"\r\n\r\n", 431),
    (b"GET /api/state HTTP/1.1\r\n\r\n", 400),
    (b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nBad Header: 1\r\n\r\n", 400),
    (b"GET\x00 / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 400),
])
def test_requests_the_http_parser_refuses_are_answered_in_json(page, request_bytes, status):
    got, headers, body = raw_exchange(_port(page), request_bytes)
    assert got == status, (got, body[:300])
    assert headers["content-type"] == "application/json", headers
    answer = json.loads(body)
    assert answer["error"] == "invalid HTTP request" and answer["message"].startswith("HTTP: ")


# ---------------------------------------------------------------------------- permissions
def _unprivileged():
    """A ``preexec_fn`` and an interpreter to run ``teachable`` as user 65534 (nobody) when
    this runs as root, so that file permissions apply; as any other user, the user itself."""
    if os.geteuid() != 0:
        return None, sys.executable, {}
    src = Path(__file__).resolve().parents[2] / "src"
    import numpy
    site = Path(numpy.__file__).resolve().parents[1]
    env = {"PYTHONPATH": f"{src}{os.pathsep}{site}", "HOME": tempfile.gettempdir()}

    def drop():
        os.setgroups([])
        os.setgid(65534)
        os.setuid(65534)

    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for python in (sys.executable, shutil.which(version) or "", f"/usr/bin/{version}"):
        try:
            if python and subprocess.run([python, "-c", "import teachable.web.app"],
                                         preexec_fn=drop, env={**os.environ, **env},
                                         capture_output=True, timeout=60).returncode == 0:
                return drop, python, env
        except PermissionError:          # an interpreter in a folder only root may enter
            continue
    raise AssertionError(f"no {version} that user 65534 can run teachable with")


@pytest.fixture
def open_folder():
    """A folder every user may write (cleaned up), outside root's private temp folders."""
    folder = Path(tempfile.mkdtemp(prefix="teachable-perm-"))
    folder.chmod(0o777)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _serve_as_user(store: Path) -> subprocess.CompletedProcess:
    """``teachable serve`` on ``store`` as the unprivileged user, expected to refuse: its
    output once it exits, or (stopped) once it prints a line on stdout ("serving")."""
    drop, python, env = _unprivileged()
    process = subprocess.Popen([python, "-m", "teachable", "serve", "--store", str(store),
                                "--port", "0"], preexec_fn=drop, env={**os.environ, **env},
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()            # "" once it exits
    finally:
        stop_process(process)
    stdout, stderr = process.communicate()
    return subprocess.CompletedProcess(process.args, process.returncode, line + stdout, stderr)


@pytest.mark.slow
def test_serve_refuses_a_store_file_the_user_cannot_write(open_folder):
    from teachable.store import SkillStore
    from teachable.web.defaults import default_skill_config

    store = open_folder / "readonly.db"
    with SkillStore.create(store, default_skill_config()):
        pass
    store.chmod(0o444)                  # the folder stays writable: SQLite would read it
    before = store.read_bytes()
    done = _serve_as_user(store)
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert "serving" not in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "error: --store" in lines[0], done.stderr
    assert "readonly.db" in lines[0] and "cannot write" in lines[0], lines[0]
    assert store.read_bytes() == before


@pytest.mark.slow
def test_serve_on_a_store_in_a_folder_the_user_cannot_search_is_one_error_line(open_folder):
    from teachable.store import SkillStore
    from teachable.web.defaults import default_skill_config

    hidden = open_folder / "private"
    hidden.mkdir()
    with SkillStore.create(hidden / "hidden.db", default_skill_config()):
        pass
    hidden.chmod(0o700)
    done = _serve_as_user(hidden / "hidden.db")
    assert done.returncode == 1, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "error: --store" in lines[0], done.stderr
    assert "Traceback" not in done.stderr and "permission" in lines[0].lower(), lines[0]
