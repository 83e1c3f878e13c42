"""A robot arm described as data, for the controllers (no robot model or simulator needed).

The controllers of :mod:`.controller` need only an arm's joint count, names and limits; a
robot package (e.g. :mod:`envs.robot` for Baxter) provides a :class:`RobotDescription`, so
the maths layer never imports a robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """Joint names and limits of an ``n``-joint arm.

    Attributes
    ----------
    joint_names : tuple of str, length n
        Joint names in observation order.
    joint_limits : ndarray of shape (n, 2)
        Position limits ``[lower, upper]`` (rad).
    velocity_limits : ndarray of shape (n,)
        Velocity limits (rad/s), > 0.
    effort_limits : ndarray of shape (n,)
        Torque limits (N·m), > 0.
    name : str
        A label (e.g. ``"baxter-left"``).
    """

    joint_names: tuple[str, ...]
    joint_limits: np.ndarray
    velocity_limits: np.ndarray
    effort_limits: np.ndarray
    name: str = "robot"

    def __post_init__(self) -> None:
        names = tuple(str(name) for name in self.joint_names)
        n = len(names)
        if n == 0 or len(set(names)) != n:
            raise InvalidInputError(f"joint_names must be distinct and non-empty, got {list(names)}")
        limits = np.array(self.joint_limits, dtype=float)
        if limits.shape != (n, 2) or not np.all(np.isfinite(limits)) or np.any(limits[:, 0] >= limits[:, 1]):
            raise InvalidInputError(f"joint_limits must be finite [lower, upper] pairs of shape ({n}, 2) with "
                                    f"lower < upper, got {limits.tolist()}")
        arrays = {"joint_limits": limits}
        for key in ("velocity_limits", "effort_limits"):
            value = np.array(getattr(self, key), dtype=float)
            if value.shape != (n,) or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise InvalidInputError(f"{key} must be {n} finite values > 0, got {value.tolist()}")
            arrays[key] = value
        object.__setattr__(self, "joint_names", names)
        for key, value in arrays.items():
            value.setflags(write=False)
            object.__setattr__(self, key, value)

    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return len(self.joint_names)

    def subset(self, names: Sequence[str]) -> RobotDescription:
        """The description of some of the joints, in the order given."""
        index = [self.joint_names.index(name) for name in names]
        return RobotDescription(tuple(names), self.joint_limits[index], self.velocity_limits[index],
                                self.effort_limits[index], self.name)
