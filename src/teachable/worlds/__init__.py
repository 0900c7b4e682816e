"""Worlds the skills act in: the 2-D drawing toy (§4.1), the simulated KUKA arm (§4.2) and the
simulated Franka Panda that picks and places a box.

The arm and the Panda need the optional extra ``teachable[sim]`` (PyBullet), imported only when
an :class:`ArmWorld` or a :class:`PandaWorld` is created.
"""

from .arm import ArmScene, ArmWorld, KinestheticTeacher
from .drawing import DrawingTeacher, DrawingWorkspace, DrawingWorld
from .panda import PandaScene, PandaTeacher, PandaWorld

__all__ = ["DrawingTeacher", "DrawingWorkspace", "DrawingWorld", "ArmScene", "ArmWorld",
           "KinestheticTeacher", "PandaScene", "PandaTeacher", "PandaWorld"]
