"""The library needs numpy, scipy and scikit-learn only: plotting, YAML, joblib and tqdm are
not among its dependencies (joblib comes with scikit-learn, which needs it), importing its parts
loads none of the others, and the parts that use an optional one (figures, the reproduction's
sub-commands) say what to install when it is missing."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from teachable.cli import main

ROOT = Path(__file__).resolve().parents[1]
OPTIONAL = ("matplotlib", "yaml", "tqdm", "teachable_reproduction")


def test_the_core_dependencies_are_numpy_scipy_and_scikit_learn():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = {spec.split(">")[0].split("=")[0].split("[")[0].strip()
             for spec in project["dependencies"]}
    assert names == {"numpy", "scipy", "scikit-learn"}
    assert project["optional-dependencies"]["plots"] == ["matplotlib>=3.8"]


@pytest.mark.slow
def test_importing_the_library_loads_no_optional_package():
    code = ("import sys, teachable, teachable.teaching, teachable.store, teachable.io, "
            "teachable.worlds, teachable.demo\n"
            f"print(sorted(m for m in {OPTIONAL!r} if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]", result.stdout


def test_the_reproductions_commands_name_it_when_it_is_not_installed(monkeypatch, capsys,
                                                                    tmp_path):
    monkeypatch.setitem(sys.modules, "teachable_reproduction", None)     # as if not installed
    for command in (["reproduce", "--quick", "--out", str(tmp_path)],
                    ["experiment", "sine", "--quick"]):
        assert main(command) == 1
        error = capsys.readouterr().err
        assert error.startswith(f"teachable {command[0]}: error: expected the thesis' "
                                "reproduction (teachable-reproduction) to be installed")
        assert "pip install -e reproduction" in error
    assert list(tmp_path.iterdir()) == []


def test_the_demo_names_the_plots_extra_when_matplotlib_is_missing(monkeypatch, capsys,
                                                                  tmp_path):
    for name in ("matplotlib", "teachable_reproduction"):               # as if not installed
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.delitem(sys.modules, "teachable.plotting", raising=False)
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 1
    error = capsys.readouterr().err
    assert "teachable demo: error: teachable.plotting: expected matplotlib" in error
    assert "pip install 'teachable[plots]'" in error
    assert not (tmp_path / "demo").exists()
