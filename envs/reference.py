"""Joint reference trajectories sampled on an environment's control grid.

A tracking environment exposes, at every step, the reference position,
velocity and acceleration at the current time. :class:`JointReference`
resamples a :class:`dmp_pipeline.Trajectory` (or raw arrays) once, at reset,
onto the control grid ``k * control_dt`` by linear interpolation, so a step
only indexes an array. Past the reference's end it holds the final position
with zero velocity and acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmp_pipeline import Trajectory
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_dt, check_duration, check_samples


class ReferenceInputError(InvalidInputError):
    """A reference trajectory that cannot be used (shape, DOF count, NaN, times)."""


@dataclass(frozen=True)
class JointReference:
    """Reference samples on a uniform control grid.

    Attributes
    ----------
    q, qd, qdd : ndarray of shape (n_steps + 1, n_joints)
        Position (rad), velocity (rad/s) and acceleration (rad/s^2) at times
        ``k * control_dt`` for k = 0..n_steps.
    control_dt : float
        Grid spacing in s.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    control_dt: float

    @property
    def n_steps(self) -> int:
        """Number of control steps covered (the grid has ``n_steps + 1`` samples)."""
        return int(self.q.shape[0] - 1)

    @property
    def duration(self) -> float:
        """Time span of the grid in s."""
        return self.n_steps * self.control_dt

    def at_step(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference (q, qd, qdd) at control step ``step`` (held after the end)."""
        if step <= self.n_steps:
            return self.q[step], self.qd[step], self.qdd[step]
        return self.q[-1], np.zeros_like(self.qd[-1]), np.zeros_like(self.qdd[-1])

    @classmethod
    def from_trajectory(cls, trajectory: Trajectory, control_dt: float, duration: float,
                        n_joints: int) -> JointReference:
        """Resample ``trajectory`` (times from 0) onto ``k * control_dt``, k = 0..duration/control_dt.

        Beyond the trajectory's last time, the last position is held and the
        velocity and acceleration are zero. ``control_dt`` and ``duration`` are in s; a grid of
        more than :data:`~dmp_pipeline.validation.MAX_SAMPLES` samples, or a ``duration`` above
        :data:`~dmp_pipeline.validation.MAX_DURATION`, raises :class:`ReferenceInputError`
        before anything is allocated.
        """
        if trajectory.n_dof != n_joints:
            raise ReferenceInputError(
                f"reference has {trajectory.n_dof} joints, the environment needs {n_joints}")
        control_dt = check_dt("control_dt", control_dt, error=ReferenceInputError)
        duration = check_duration("reference duration", duration, zero_ok=True, error=ReferenceInputError)
        n_steps = check_samples("reference", duration, control_dt, error=ReferenceInputError) - 1
        grid = np.arange(n_steps + 1) * control_dt
        t = trajectory.t - trajectory.t[0]
        inside = grid <= t[-1] + 1e-12

        def resample(values: np.ndarray, hold: bool) -> np.ndarray:
            out = np.column_stack([np.interp(grid, t, values[:, j]) for j in range(n_joints)])
            if not hold:
                out[~inside] = 0.0
            return out

        return cls(resample(trajectory.q, True), resample(trajectory.qd, False),
                   resample(trajectory.qdd, False), float(control_dt))

    @staticmethod
    def parse_option(value: object) -> Trajectory:
        """The ``reference`` reset option as a :class:`Trajectory`.

        Accepts a ``Trajectory``, a dict with keys t, q, qd, qdd, or a tuple (t, q, qd, qdd).
        """
        if isinstance(value, Trajectory):
            return value
        if isinstance(value, dict):
            missing = [k for k in ("t", "q", "qd", "qdd") if k not in value]
            if missing:
                raise ReferenceInputError(f"reference dict lacks {', '.join(missing)}")
            parts = (value["t"], value["q"], value["qd"], value["qdd"])
        elif isinstance(value, (tuple, list)) and len(value) == 4:
            parts = tuple(value)
        else:
            raise ReferenceInputError(
                "reference must be a Trajectory, a dict with t, q, qd, qdd, or a tuple (t, q, qd, qdd)")
        try:
            return Trajectory(*(np.asarray(p, dtype=float) for p in parts))
        except (TypeError, ValueError) as exc:
            raise ReferenceInputError(f"invalid reference: {exc}") from None
