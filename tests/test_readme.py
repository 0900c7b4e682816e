"""The README's code works as written.

* Every ```python block runs on its own (a fresh namespace and a fresh folder, as a reader
  copying that one snippet would run it), except one that says it reads what the commands
  before it wrote (:data:`CONTINUES`).
* A reader who follows the README from top to bottom in one folder runs every block in order:
  the python blocks, and every line of the ```bash blocks that is safe to run here (the
  ``teachable`` commands on small files, ``curl`` against the ``teachable serve`` the README
  starts, which this test starts on a free port); the lines that are not run here (the Quick
  start, installs, minutes-long experiments) are named in :data:`NOT_RUN` with the reason, and
  their ``teachable`` commands must still parse.
* The README stays a user's: at most 200 lines, no dated measurement, the Quick start two
  commands.
"""

import json
import os
import re
import shlex
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from conftest import stop_process

from teachable.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)


def code_blocks(text: str, language: str) -> list[tuple[int, str]]:
    """``(line, code)`` of every fenced block of ``language``; ``line`` is the README line (from
    1) of the block's first code line."""
    return [(text.count("\n", 0, match.start(2)) + 1, match.group(2))
            for match in FENCE.finditer(text) if match.group(1) == language]


def run_snippet(line: int, code: str, where: Path, name: str = "README.md") -> dict:
    """Execute one block in a fresh namespace with ``where`` as the working folder; a failure's
    traceback names the README line. Returns the namespace."""
    namespace: dict = {"__name__": "__readme__"}
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(where)
        # Leading newlines make the compiled code's line numbers the README's.
        exec(compile("\n" * (line - 1) + code, name, "exec"), namespace)
    return namespace


#: The first line of a python block that reads what the commands before it wrote: it runs in
#: the reader's run only (:func:`test_a_reader_who_follows_the_readme_runs_every_block`).
CONTINUES = "# in the folder where the commands above ran"
SNIPPETS = [(line, code) for line, code in code_blocks(README.read_text(), "python")
            if not code.startswith(CONTINUES)]


def test_the_readme_has_its_snippets():
    assert len(SNIPPETS) >= 2, "expected the README's first skill and its own data's file"
    assert len(code_blocks(README.read_text(), "python")) >= 3, "and the store's snippet"


@pytest.mark.parametrize(("line", "code"), SNIPPETS, ids=[f"line{n}" for n, _ in SNIPPETS])
def test_python_snippet_runs(line, code, tmp_path):
    run_snippet(line, code, tmp_path)


def test_a_snippet_that_uses_another_ones_names_fails_with_its_readme_line(tmp_path):
    text = "intro\n\n```python\nx = 1\n```\n\n```python\ny = x + 1\n```\n"
    blocks = code_blocks(text, "python")
    assert blocks == [(4, "x = 1\n"), (8, "y = x + 1\n")]
    assert run_snippet(*blocks[0], tmp_path)["x"] == 1
    with pytest.raises(NameError, match="'x'") as error:
        run_snippet(*blocks[1], tmp_path)
    assert error.traceback[-1].lineno + 1 == 8           # pytest counts lines from 0


def shell_commands(code: str) -> list[list[str]]:
    """The commands of a bash block, one word list per line (continuations joined, comments and
    blank lines dropped); ``&&`` splits a line into its commands."""
    commands = []
    for line in code.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        while "&&" in words:
            cut = words.index("&&")
            commands.append(words[:cut])
            words = words[cut + 1:]
        if words:
            commands.append(words)
    return commands


def test_every_teachable_command_parses():
    parser = build_parser()
    commands = [words[1:] for _, code in code_blocks(README.read_text(), "bash")
                for words in shell_commands(code) if Path(words[0]).name == "teachable"]
    assert len(commands) >= 6, commands
    for words in commands:
        args = parser.parse_args(words)                  # exits (fails the test) when not
        assert callable(args.func), words


#: Commands the reader's run does not execute here, by their first words, and why.
NOT_RUN = {
    ("bash", "scripts/reproduce.sh"): "the whole reproduction: CI and test_experiments run it",
    ("bash", "scripts/test.sh"): "the test suite itself",
    ("python3", "-m", "venv"): "this test runs inside the venv the Quick start makes",
    ("source",): "the same",
    ("pip", "install"): "installs: the test runs on the installed package",
    ("teachable", "experiment"): "minutes of simulation: reproduction/tests runs them",
    ("teachable", "reproduce"): "the same",
}


def not_run(words: list[str]) -> str | None:
    """Why ``words`` is not run here, or None."""
    for prefix, why in NOT_RUN.items():
        if tuple(words[:len(prefix)]) == prefix:
            return why
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(words: list[str], where: Path) -> tuple[subprocess.Popen, str]:
    """The README's ``teachable serve ...`` in ``where``, on a free port; returns the process
    and the address that replaces the README's ``127.0.0.1:8000`` once it answers."""
    address = f"127.0.0.1:{free_port()}"
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", *words[1:], "--port", address.split(":")[1]],
        cwd=where, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if httpx.get(f"http://{address}/api/state", timeout=1).status_code == 200:
                return process, address
        except httpx.TransportError:
            time.sleep(0.1)
    stop_process(process)
    pytest.fail(f"{shlex.join(words)} did not answer within 30 s: {process.stdout.read()}")


def run_command(words: list[str], where: Path, address: str | None) -> str:
    """Run one README command in ``where`` with the venv first on PATH; returns its stdout."""
    if words[0] == "curl":
        assert address, "a curl line before the README's `teachable serve`"
        words = [word.replace("127.0.0.1:8000", address) for word in words]
    bin_dir = str(Path(sys.executable).parent)
    env = {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", "")}
    done = subprocess.run(words, cwd=where, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, f"{shlex.join(words)}: {done.stdout}{done.stderr}"
    if words[0] == "curl":                               # the API answers JSON, never an error
        answer = json.loads(done.stdout)
        assert "error" not in answer, f"{shlex.join(words)}: {answer}"
    return done.stdout


@pytest.mark.slow
def test_a_reader_who_follows_the_readme_runs_every_block(tmp_path):
    text = README.read_text()
    blocks = [(text.count("\n", 0, m.start(2)) + 1, m.group(1), m.group(2))
              for m in FENCE.finditer(text) if m.group(1) in ("python", "bash")]
    server, address, ran = None, None, []
    try:
        for line, language, code in blocks:
            if language == "python":
                run_snippet(line, code, tmp_path)
                continue
            for words in shell_commands(code):
                if not_run(words):
                    continue
                if words[:2] == ["teachable", "serve"]:
                    assert server is None, "the README starts two servers"
                    server, address = start_server(words, tmp_path)
                else:
                    run_command(words, tmp_path, address)
                ran.append(words[:2])
    finally:
        if server is not None:
            stop_process(server)
    for must in (["teachable", "import"], ["teachable", "export"], ["teachable", "serve"],
                 ["curl", "-s"]):
        assert must in ran, f"the reader's run never ran {must}: {ran}"
    assert (tmp_path / "path.csv").exists() and (tmp_path / "teachable.db").exists()


def test_readme_is_a_users():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    dated = re.findall(r"\b20\d\d-\d\d-\d\d\b|\b\d+(?:\.\d+)? ?(?:ms|seconds|minutes)\b", text)
    assert not dated, f"dated measurements or timings in the README: {dated}"


def test_quick_start_is_two_commands():
    text = README.read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    (block,) = [code for _, code in code_blocks(section, "bash")]
    commands = [shlex.split(line, comments=True) for line in block.splitlines()]
    assert [c[:2] for c in commands if c] == [["bash", "scripts/reproduce.sh"],
                                             ["bash", "scripts/test.sh"]]
    assert "source .venv/bin/activate" in section and ".venv/bin/teachable" in section
