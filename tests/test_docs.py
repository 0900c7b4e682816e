"""The documentation site builds without a warning, its API reference is generated from the
docstrings, and its tutorials run as written.

* ``mkdocs build --strict`` of ``mkdocs.yml`` (Material, mkdocstrings with numpydoc) into a
  temporary folder: any warning (a broken link or anchor, a page missing from the nav, a
  docstring griffe cannot parse) fails it; a copy with one broken link must fail.
* The API pages hold the objects a user needs, with their parameters.
* Every ```python block of the tutorials, the index and the arm page runs on its own (a fresh
  namespace and folder), and every ``teachable`` command of their ```bash blocks parses.
* The pages that describe the software say what it is, not how it came to be.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_readme import code_blocks, run_snippet, shell_commands

from teachable.cli import build_parser

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: Pages whose python blocks run here (the guides owned elsewhere test their own examples).
RUN_PAGES = sorted((DOCS / "tutorials").glob("*.md")) + [DOCS / "index.md", DOCS / "arm.md"]
#: Pages that must not narrate the project's history.
CURRENT_PAGES = RUN_PAGES + [DOCS / name for name in
                             ("architecture.md", "mathematics.md", "experiments.md",
                              "performance.md")] + [ROOT / "README.md"]
HISTORY = re.compile(r"issue \d+|session \d|readings? \(|probed|not kept|"
                     r"\b20\d\d-\d\d-\d\d\b|\bUTC\b", re.IGNORECASE)


def build(config: Path, site: Path) -> subprocess.CompletedProcess:
    """``mkdocs build --strict`` of ``config`` into ``site``."""
    mkdocs = Path(sys.executable).parent / "mkdocs"
    return subprocess.run([str(mkdocs), "build", "--strict", "--config-file", str(config),
                           "--site-dir", str(site)], capture_output=True, text=True,
                          timeout=600, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built once for this module."""
    site = tmp_path_factory.mktemp("site")
    done = build(ROOT / "mkdocs.yml", site)
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    assert "WARNING" not in output, output
    return site


def test_the_site_builds_strict(site):
    for page in ("index.html", "tutorials/first-skill/index.html", "mathematics/index.html",
                 "calibration/index.html", "store/index.html", "web/index.html",
                 "reference/skill/index.html"):
        assert (site / page).is_file(), page


API = {
    "reference/skill": ["teachable.Skill", "teachable.Skill.predict",
                        "teachable.Skill.add_demonstration", "teachable.Skill.candidate_set",
                        "teachable.Skill.fit_hyperparameters", "teachable.Prediction",
                        "teachable.Prediction.condition"],
    "reference/teaching": ["teachable.teaching.TeachingSession",
                           "teachable.teaching.TeachingSession.execute_prediction",
                           "teachable.teaching.active_request", "teachable.teaching.self_explore",
                           "teachable.teaching.refine", "teachable.teaching.World",
                           "teachable.teaching.Teacher", "teachable.teaching.acceptance_threshold"],
    "reference/store": ["teachable.store.SkillStore",
                        "teachable.store.SkillStore.record_demonstration"],
    "reference/io": ["teachable.io.load_demonstrations_csv", "teachable.io.load_real_task",
                     "teachable.io.export_prediction_csv"],
    "reference/worlds": ["teachable.worlds.drawing.DrawingWorld",
                         "teachable.worlds.arm.ArmWorld",
                         "teachable.worlds.arm.KinestheticTeacher",
                         "teachable.worlds.panda.PandaWorld",
                         "teachable.worlds.panda.PandaTeacher"],
}


@pytest.mark.parametrize("page", sorted(API))
def test_the_api_reference_comes_from_the_docstrings(site, page):
    html = (site / page / "index.html").read_text()
    for name in API[page]:
        assert f'id="{name}"' in html, f"{name} is missing from {page}"
    # numpydoc sections become tables of parameters, not raw "----------" underlines
    assert "Parameters:" in html or "PARAMETER" in html, page
    assert "----------" not in html, page
    # the docstrings' Sphinx roles are rewritten (docs/_ext/sphinx_roles.py), not shown raw
    assert not re.search(r":(?:attr|meth|class|func|mod|data):`", html), page


def test_a_broken_link_fails_the_build(tmp_path):
    shutil.copy(ROOT / "mkdocs.yml", tmp_path / "mkdocs.yml")
    shutil.copytree(DOCS, tmp_path / "docs")
    (tmp_path / "src").symlink_to(ROOT / "src")
    with open(tmp_path / "docs" / "index.md", "a") as page:
        page.write("\nSee [a page that is not there](no-such-page.md).\n")
    done = build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert done.returncode != 0
    assert "no-such-page.md" in done.stdout + done.stderr


SNIPPETS = [(page, line, code) for page in RUN_PAGES
            for line, code in code_blocks(page.read_text(), "python")]


def test_the_tutorials_have_snippets():
    assert {page.name for page, _, _ in SNIPPETS} >= {
        "first-skill.md", "real-data.md", "gate.md", "arm.md", "store.md", "your-robot.md"}


@pytest.mark.parametrize(("page", "line", "code"), SNIPPETS,
                         ids=[f"{p.parent.name}/{p.name}:{n}" for p, n, _ in SNIPPETS])
def test_python_snippet_runs(page, line, code, tmp_path):
    run_snippet(line, code, tmp_path, name=str(page.relative_to(ROOT)))


def test_every_teachable_command_parses():
    parser = build_parser()
    commands = [words[1:] for page in RUN_PAGES
                for _, code in code_blocks(page.read_text(), "bash")
                for words in shell_commands(code) if Path(words[0]).name == "teachable"]
    assert len(commands) >= 8, commands
    for words in commands:
        assert callable(parser.parse_args(words).func), words


@pytest.mark.parametrize("page", CURRENT_PAGES, ids=[p.name for p in CURRENT_PAGES])
def test_the_docs_describe_the_software_as_it_is(page):
    text = page.read_text()
    found = HISTORY.findall(text)
    assert not found, f"{page.name} narrates history: {found}"
    roles = re.findall(r":(?:attr|meth|class|func|mod|data):`[^`]*`", text)
    assert not roles, f"{page.name} has Sphinx roles that Markdown shows verbatim: {roles}"
