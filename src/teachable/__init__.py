"""teachable: incremental imitation learning with estimation of uncertainty.

Teach a robot a movement skill from a few demonstrations; the skill knows how uncertain it is
(ProMP weights predicted by a Gaussian process over contexts), and uses that to stay safe and to
learn with little human effort. After "Incremental Imitation Learning with Estimation of
Uncertainty" (TU Darmstadt, 2017).

The public names are imported when first used (PEP 562), so that ``import teachable`` and the
``teachable`` command start without scikit-learn, SciPy's statistics or any optional extra.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_attributes

if TYPE_CHECKING:   # the names as type checkers and the API reference see them
    from .gp.kernels import squared_exponential
    from .gp.solver import NotPositiveDefiniteError
    from .hyperparameters import HyperparameterBoundWarning
    from .prediction import Prediction
    from .promp import ProMPEncoder
    from .skill import Demonstration, Skill
    from .store import SkillStore, StoreError

__version__ = "0.1.0"

__all__ = ["Skill", "Prediction", "Demonstration", "ProMPEncoder", "squared_exponential",
           "HyperparameterBoundWarning",
           "NotPositiveDefiniteError", "SkillStore", "StoreError", "__version__"]

#: Where each public name lives (a module of this package), imported on first access.
_LAZY = {"Skill": "skill", "Demonstration": "skill", "Prediction": "prediction",
         "ProMPEncoder": "promp", "squared_exponential": "gp.kernels",
         "HyperparameterBoundWarning": "hyperparameters",
         "NotPositiveDefiniteError": "gp.solver", "SkillStore": "store", "StoreError": "store"}


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
