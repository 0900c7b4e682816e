"""The README's code works as written: every ```python block runs on its own (a fresh namespace
and a fresh folder, as a reader copying that one snippet would run it); every ``teachable``
command of its ```bash blocks parses; the Quick start stays two commands."""

import re
import shlex
from pathlib import Path

import pytest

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


SNIPPETS = code_blocks(README.read_text(), "python")


def test_the_readme_has_its_snippets():
    assert len(SNIPPETS) >= 3, "expected the README's library, store and performance snippets"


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


def test_every_teachable_command_parses():
    parser = build_parser()
    commands = []
    for _, code in code_blocks(README.read_text(), "bash"):
        for line in code.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words and Path(words[0]).name == "teachable":
                commands.append(words[1:])
    assert len(commands) >= 4, commands
    for words in commands:
        args = parser.parse_args(words)                  # exits (fails the test) when not
        assert callable(args.func), words


def test_quick_start_is_two_commands():
    text = README.read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    (block,) = [code for _, code in code_blocks(section, "bash")]
    commands = [shlex.split(line, comments=True) for line in block.splitlines()]
    assert [c[:2] for c in commands if c] == [["bash", "scripts/reproduce.sh"],
                                             ["bash", "scripts/test.sh"]]
    assert "source .venv/bin/activate" in section and ".venv/bin/teachable" in section
