"""Worlds the skills act in: the 2-D drawing toy (§4.1) and the simulated KUKA arm (§4.2).

The arm needs the optional extra ``teachable[sim]`` (PyBullet), imported only when an
:class:`ArmWorld` is created.
"""

from .arm import ArmScene, ArmWorld, KinestheticTeacher
from .drawing import DrawingTeacher, DrawingWorkspace, DrawingWorld

__all__ = ["DrawingTeacher", "DrawingWorkspace", "DrawingWorld", "ArmScene", "ArmWorld",
           "KinestheticTeacher"]
