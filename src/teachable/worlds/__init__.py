"""Worlds the skills act in: the 2-D drawing toy (§4.1) and the simulated KUKA arm (§4.2)."""

from .drawing import DrawingTeacher, DrawingWorkspace, DrawingWorld

__all__ = ["DrawingTeacher", "DrawingWorkspace", "DrawingWorld"]
