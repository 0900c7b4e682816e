"""teachable: incremental imitation learning with estimation of uncertainty.

Teach a robot a movement skill from a few demonstrations; the skill knows how uncertain it is
(ProMP weights predicted by a Gaussian process over contexts), and uses that to stay safe and to
learn with little human effort. After "Incremental Imitation Learning with Estimation of
Uncertainty" (TU Darmstadt, 2017).
"""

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
