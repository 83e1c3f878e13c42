"""Tracking task of the paper's section V-A: the circle with an unknown payload.

The tool point follows [X, Y, Z] = [0.65 + 0.1 sin(2 pi t / 4), 0.2 + 0.1 cos(2 pi t / 4),
0.2] m (base frame) with the gripper pointing straight down, for 20 s (five laps),
with a 0.94 kg payload in the gripper. The joint reference comes from inverse
kinematics solved every 10 ms (warm-started along the path) and interpolated by a
cubic spline, which also gives the reference velocity and acceleration.

Task observation: the tool point position (3,) in m, base frame.

Reward (dm_control's convention, :mod:`envs.tasks.rewards`; in [0, 1], after every step):

* ``tracking`` = mean over the 7 joints of ``tolerance(|e_i|, bounds=(0, 0), margin=band,
  sigmoid="gaussian", value_at_margin=0.1)``, e = theta - theta_ref (rad) at the step's time:
  1 on the reference, 0.1 at the band's edge (``band`` = 0.04 rad, the paper's delta_inf);
* ``small_control`` = mean over the joints of ``tolerance(|tau_i| / effort_i, bounds=(0, 0),
  margin=1, sigmoid="quadratic", value_at_margin=0)``: 1 without torque, 0 at the limits
  (the commanded torque, before the robot's own gravity compensation);
* reward = ``tracking * ((1 - control_weight) + control_weight * small_control)``, as
  dm_control's ``cartpole`` weighs ``(4 + small_control) / 5`` (``control_weight`` 0.2).

``info`` at every step: the two terms, ``max_error`` (rad, the largest |e_i|) and
``is_success`` (every joint within the band). The paper's evaluation metrics do not use the
reward (:func:`dmp_pipeline.control.tracking_metrics`).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from dmp_pipeline import Trajectory
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_duration

from ..robot import GRIPPER_DOWN, BaxterPhysics, solve_path
from ._reward_kernels import track_terms
from .base import ReferenceCache, Task
from .rewards import Tolerance, check_weight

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


def _reader(array: np.ndarray, index: object) -> Callable[[], np.ndarray]:
    """A function giving ``array[index]`` now: a view where ``index`` is a run of adjacent entries."""
    index = np.asarray(index)
    if np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        view = array[index[0]:index[0] + len(index)]
        return lambda: view
    return lambda: array[index]


class TrackTask(Task):
    """Section V-A: track the IK image of the circle with an unknown 0.94 kg payload."""

    name = "track"
    default_payload_mass = 0.94

    def __init__(self, duration: float = CIRCLE_DURATION, *, band: float = 0.04,
                 control_weight: float = 0.2) -> None:
        self.duration = check_duration("duration", duration)
        self.band = check_duration("band", band)
        self.control_weight = check_weight("control_weight", control_weight)
        if self.control_weight > 1:
            raise InvalidInputError(f"control_weight must be in [0, 1], got {control_weight!r}")
        self._tracking = Tolerance((0.0, 0.0), self.band, "gaussian", 0.1)
        self._small_control = Tolerance((0.0, 0.0), 1.0, "quadratic", 0.0)
        self._gaussian_k = -0.5 * self._tracking.closed_form_factor()
        self._quadratic_q = self._small_control.closed_form_factor()

    def default_reference(self, physics: BaxterPhysics) -> Trajectory:
        return circle_reference(physics.model, self.duration)

    def bind(self, physics: BaxterPhysics) -> None:
        handles, data = physics.handles, physics.data
        # the arm's joint angles (7,) rad and commands (7,) N·m: views where adjacent (the usual case)
        self._qpos = _reader(data.qpos, handles.qpos_adr)
        self._ctrl = _reader(data.ctrl, handles.actuator_ids)
        self._inverse_effort = 1.0 / np.asarray(handles.effort_limits, dtype=float)

    def reward(self, physics: BaxterPhysics) -> tuple[float, dict[str, float]]:
        reference = self.reference
        step = min(int(round(physics.data.time / self.control_dt)), reference.n_steps)
        # the two Tolerance terms' closed form, compiled (envs.tasks._reward_kernels; tested
        # against dm_control's tolerance): ~1 us instead of ~7 us a step
        tracking, small_control, self._max_error = track_terms(
            self._qpos(), reference.q[step], self._ctrl(), self._inverse_effort,
            self._gaussian_k, self._quadratic_q)
        weight = self.control_weight
        reward = tracking * ((1.0 - weight) + weight * small_control)
        return reward, {"tracking": tracking, "small_control": small_control, "max_error": self._max_error}

    def success(self, physics: BaxterPhysics) -> bool:
        """Every joint within the band now (after :meth:`reward` of the same step)."""
        return self._max_error < self.band
