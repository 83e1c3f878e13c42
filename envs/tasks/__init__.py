"""Tasks: what an episode is about (scene objects, reference, reward), one small file each."""

from .base import Task

__all__ = ["Task"]
