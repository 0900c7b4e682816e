"""What a new page starts with: the 2-D drawing skill of thesis §4.1 and its goals.

The web face owns these settings (a new store is created with :func:`default_skill_config`);
they are the ones of the thesis' drawing experiments, written out here so that the page does not
depend on the experiments' configuration files.
"""

from __future__ import annotations

import numpy as np

from ..gp.numpy_kernels import RBF, ConstantKernel
from ..skill import Skill
from ..worlds.drawing import DrawingWorkspace

__all__ = ["UNC_MAX", "N_GOALS", "default_skill", "default_skill_config", "default_goals"]

#: The uncertainty trigger of safe execution and self-exploration (thesis §4.1: 0.2).
UNC_MAX = 0.2
#: Goals a new page draws in the goal region.
N_GOALS = 10


def default_skill() -> Skill:
    """An empty skill of thesis §4.1: 5 basis functions, 50 steps, ridge 1e-4, a fixed
    ``1.0 * RBF(4 cm)`` kernel, σ_s² = 2.5e-3, σ_ProMP² = 1e-4, zero prior mean, D = 2."""
    kernel = ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed")
    return Skill(n_basis=5, n_steps=50, ridge=1e-4, kernel=kernel, noise=2.5e-3,
                 promp_noise=1e-4, prior_mean="zero", n_dims=2)


def default_skill_config() -> dict:
    """:meth:`Skill.get_config` of :func:`default_skill` (what a new store is created with)."""
    return default_skill().get_config()


def default_goals(workspace: DrawingWorkspace, n_goals: int = N_GOALS,
                  seed: int = 0) -> np.ndarray:
    """``n_goals`` goals drawn reproducibly in the goal region (stream 0 of ``seed``), rounded
    to 0.01 cm.

    Returns
    -------
    goals : ndarray, shape (n_goals, 2)
    """
    return np.round(workspace.random_goals(n_goals, np.random.default_rng([seed, 0])), 2)
