"""Starting is cheap: ``import teachable`` and the ``teachable`` command import none of the heavy
packages (scikit-learn, matplotlib, PyBullet, the robot formats' readers, YAML, joblib) until
something that needs them is used; the public names stay where they were."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import teachable
import teachable.gp
import teachable.robot_io
import teachable.teaching

#: Packages no start-up may import (each costs from 0.1 s to 2 s).
HEAVY = ("sklearn", "matplotlib", "pybullet", "pyarrow", "h5py", "rosbags", "yaml", "joblib")
TEACHABLE = Path(sys.executable).parent / "teachable"


def _heavy(modules) -> list[str]:
    return sorted(name for name in modules if name.split(".")[0] in HEAVY)


def _modules_after(code: str) -> list[str]:
    """Every module in ``sys.modules`` of a fresh interpreter after running ``code``."""
    code += "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    return json.loads(result.stdout.splitlines()[-1])


def test_importing_teachable_and_its_packages_imports_no_heavy_module():
    modules = _modules_after("import teachable, teachable.gp, teachable.robot_io, "
                             "teachable.robot_io.cli, teachable.cli")
    assert "teachable.robot_io.cli" in modules
    assert _heavy(modules) == []
    assert "teachable.skill" not in modules and "scipy.stats" not in modules


def test_a_world_and_its_teacher_need_no_skill():
    modules = _modules_after("from teachable.worlds import DrawingTeacher, DrawingWorld\n"
                             "from teachable.teaching import Bounds, TimedDemonstration\n"
                             "DrawingWorld().execute(DrawingTeacher().demonstrate([5.0, 5.0]))")
    assert _heavy(modules) == [] and "teachable.skill" not in modules


def test_a_public_name_imports_what_it_needs_when_used():
    modules = _modules_after("from teachable import Skill\nSkill()")
    assert "teachable.skill" in modules and "teachable.gp.numpy_kernels" in modules
    assert "sklearn" not in modules          # the default kernel is teachable's own
    modules = _modules_after("from sklearn.gaussian_process.kernels import RBF\n"
                             "from teachable import Skill\nSkill(kernel=RBF())")
    assert "sklearn" in modules


@pytest.mark.parametrize("package", [teachable, teachable.gp, teachable.robot_io,
                                     teachable.teaching])
def test_every_public_name_is_still_there(package):
    for name in package.__all__:
        assert getattr(package, name) is not None and name in dir(package)
    with pytest.raises(AttributeError, match="has no attribute 'not_a_name'"):
        _ = package.not_a_name


def test_the_names_are_the_modules_own():
    from teachable import Skill, SkillStore, squared_exponential
    from teachable.gp import SharedKernelGP
    from teachable.gp.regressor import SharedKernelGP as gp_class
    from teachable.skill import Skill as skill_class
    from teachable.store import SkillStore as store_class

    assert Skill is skill_class and SkillStore is store_class and SharedKernelGP is gp_class
    assert teachable.robot_io.read_rosbag is teachable.robot_io.rosbag.read_rosbag
    assert callable(squared_exponential)


def _imported_by_command(*arguments: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run the installed ``teachable`` command; the modules it imported (Python's own
    ``-X importtime`` report on stderr)."""
    assert TEACHABLE.is_file(), f"expected the teachable command at {TEACHABLE}"
    result = subprocess.run([str(TEACHABLE), *arguments], capture_output=True, text=True,
                            env=os.environ | {"PYTHONPROFILEIMPORTTIME": "1"})
    modules = [line.rsplit("|", 1)[1].strip() for line in result.stderr.splitlines()
               if line.startswith("import time:") and line.count("|") == 2]
    return result, modules


@pytest.mark.parametrize("arguments", [["--help"], ["import", "--help"], ["export", "--help"],
                                       ["--version"]])
def test_the_command_starts_without_heavy_modules(arguments):
    result, modules = _imported_by_command(*arguments)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "teachable.cli" in modules and "argparse" in modules     # the report is complete
    assert _heavy(modules) == []
    if arguments == ["--help"]:
        for command in ("import", "export", "store-info", "serve", "demo", "experiment"):
            assert command in result.stdout


def test_import_and_export_need_no_scikit_learn_unless_a_store_names_its_kernels(tmp_path):
    source = tmp_path / "demo.csv"
    source.write_text("demo,x0,x1,c0\n0,0,0,0\n0,0.5,0.4,0\n0,1,1,0\n"
                      "1,0,0,1\n1,0.6,0.5,1\n1,1,1.2,1\n")
    store = tmp_path / "s.db"
    result, modules = _imported_by_command("import", str(source), "--store", str(store),
                                           "--model", "thesis")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "teachable.skill" in modules and "teachable.gp.numpy_kernels" in modules
    assert _heavy(modules) == []
    result, modules = _imported_by_command("export", "--store", str(store), "--context", "0.5",
                                           "--out", str(tmp_path / "plan.csv"))
    assert result.returncode == 0, result.stderr[-2000:]
    assert _heavy(modules) == []
    # a store whose skill was made with scikit-learn's kernels loads them from scikit-learn
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    from teachable import Skill, SkillStore
    sklearn_store = tmp_path / "sklearn.db"
    SkillStore.create(sklearn_store, Skill(kernel=ConstantKernel(1.0) * RBF(1.0))).close()
    result, modules = _imported_by_command("store-info", "--store", str(sklearn_store))
    assert result.returncode == 0, result.stderr[-2000:]
    assert "sklearn" in modules and "matplotlib" not in modules
