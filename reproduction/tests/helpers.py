"""What the reproduction's tests share: the outputs of the suite's one ``reproduce --quick``
(the ``quick_reproduction`` fixture of conftest.py) and a small taught 2-D skill."""

import json

import numpy as np

from teachable.worlds import DrawingTeacher, DrawingWorkspace
from teachable_reproduction.common import make_skill


def quick_result(out, name: str) -> dict:
    """One experiment of the quick reproduction as written: its folder, ``summary.json`` and
    ``report.md``."""
    folder = out / name
    return {"folder": folder, "summary": json.loads((folder / "summary.json").read_text()),
            "report": (folder / "report.md").read_text()}


def taught(seed=0):
    """A 2-D skill of the drawing experiments (prior mean ``"mean"``) from three demonstrations."""
    workspace = DrawingWorkspace()
    rng = np.random.default_rng(seed)
    teacher = DrawingTeacher(workspace, imperfection=0.01, random_state=rng)
    skill = make_skill({"n_basis": 5, "n_steps": 50, "ridge": 1e-4, "length_scale": 4.0,
                        "noise": 2.5e-3, "promp_noise": 1e-4, "prior_mean": "mean"})
    for goal in workspace.random_goals(3, rng):
        skill.add_demonstration(goal, teacher.demonstrate(goal))
    return skill, teacher, workspace
