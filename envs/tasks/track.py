"""Tracking task of the paper's section V-A: the circle with an unknown payload.

The tool point follows [X, Y, Z] = [0.65 + 0.1 sin(2 pi t / 4), 0.2 + 0.1 cos(2 pi t / 4),
0.2] m (base frame) with the gripper pointing straight down, for 20 s (five laps),
with a 0.94 kg payload in the gripper. The joint reference comes from inverse
kinematics solved every 10 ms (warm-started along the path) and interpolated by a
cubic spline, which also gives the reference velocity and acceleration.

Task observation: the tool point position (3,) in m, base frame.
Reward: 0 (an evaluation task: metrics come from the tracking error, see
:func:`dmp_pipeline.control.evaluate_tracking`).
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from dmp_pipeline import Trajectory
from dmp_pipeline.validation import check_duration

from ..robot import GRIPPER_DOWN, BaxterPhysics, solve_path
from .base import ReferenceCache, Task

CIRCLE_PERIOD = 4.0        # s
CIRCLE_DURATION = 20.0     # s
IK_INTERVAL = 0.01         # s between IK solutions (then cubic-spline interpolation)


def circle_positions(t: np.ndarray) -> np.ndarray:
    """The paper's circle at times ``t`` (s): tool positions (T, 3) in m, base frame."""
    phase = 2.0 * np.pi * np.asarray(t, dtype=float) / CIRCLE_PERIOD
    return np.column_stack([0.65 + 0.1 * np.sin(phase), 0.2 + 0.1 * np.cos(phase),
                            np.full_like(phase, 0.2)])


def joint_reference_from_path(model: mujoco.MjModel, t: np.ndarray, positions: np.ndarray,
                              orientation: np.ndarray | None = GRIPPER_DOWN,
                              dt: float = 0.001, stride: int = 1) -> Trajectory:
    """Joint reference (sampled every ``dt`` s) for a tool path given at times ``t``.

    IK at the given samples (warm-started), then a cubic spline through the joint
    solutions gives q, qd, qdd on the ``dt`` grid. Raises
    :class:`envs.robot.UnreachableTargetError` where a target cannot be reached.
    """
    result = solve_path(model, positions, orientation, stride=stride)
    spline = CubicSpline(t, result.qpos, axis=0)
    grid = np.linspace(t[0], t[-1], int(round((t[-1] - t[0]) / dt)) + 1)
    return Trajectory(grid - grid[0], spline(grid), spline(grid, 1), spline(grid, 2))


def _solve_circle(model: mujoco.MjModel, duration: float) -> Trajectory:
    t = np.arange(int(round(duration / IK_INTERVAL)) + 1) * IK_INTERVAL
    return joint_reference_from_path(model, t, circle_positions(t))


_circle_references = ReferenceCache(_solve_circle)


def circle_reference(model: mujoco.MjModel, duration: float = CIRCLE_DURATION) -> Trajectory:
    """The circle's joint reference for ``model`` over ``duration`` s (cached per kinematic
    model: shared, read-only arrays)."""
    return _circle_references(model, float(duration))


class TrackTask(Task):
    """Section V-A: track the IK image of the circle with an unknown 0.94 kg payload."""

    name = "track"
    default_payload_mass = 0.94

    def __init__(self, duration: float = CIRCLE_DURATION) -> None:
        self.duration = check_duration("duration", duration)

    def default_reference(self, physics: BaxterPhysics) -> Trajectory:
        return circle_reference(physics.model, self.duration)
