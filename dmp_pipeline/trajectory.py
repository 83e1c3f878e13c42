"""The :class:`Trajectory` result type: sampled positions and their derivatives."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ._npz import load_npz_checked, require_keys, save_npz_atomic
from .errors import InvalidInputError

TRAJECTORY_FORMAT = "baxter-lfd/trajectory"
TRAJECTORY_VERSION = 1


@dataclass(frozen=True)
class Trajectory:
    """A sampled motion of ``n_dof`` degrees of freedom.

    Attributes
    ----------
    t : ndarray of shape (T,)
        Sample times in seconds, strictly increasing, starting at 0 for a rollout.
    q : ndarray of shape (T, n_dof)
        Positions (rad for joints, the demonstrations' unit in task space).
    qd : ndarray of shape (T, n_dof)
        Velocities (unit/s).
    qdd : ndarray of shape (T, n_dof)
        Accelerations (unit/s^2).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        arrays = {name: np.asarray(getattr(self, name), dtype=float) for name in ("q", "qd", "qdd")}
        if t.ndim != 1 or t.size < 1:
            raise InvalidInputError(f"trajectory t must have shape (T,), got {t.shape}")
        for name, value in arrays.items():
            if value.ndim != 2 or value.shape[0] != t.size:
                raise InvalidInputError(
                    f"trajectory {name} must have shape ({t.size}, n_dof), got {value.shape}"
                )
        shapes = {value.shape for value in arrays.values()}
        if len(shapes) != 1:
            raise InvalidInputError(f"trajectory q, qd, qdd shapes differ: {sorted(shapes)}")
        for name, value in {"t": t, **arrays}.items():
            if not np.all(np.isfinite(value)):
                raise InvalidInputError(f"trajectory {name} contains NaN or inf")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise InvalidInputError("trajectory times must be strictly increasing")
        object.__setattr__(self, "t", t)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    @property
    def n_dof(self) -> int:
        """Number of degrees of freedom."""
        return int(self.q.shape[1])

    @property
    def duration(self) -> float:
        """Time span ``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def save(self, path: str | os.PathLike) -> None:
        """Write the trajectory to ``path`` (``.npz``, atomically).

        Schema (``format = "baxter-lfd/trajectory"``, ``version = 1``): float64
        arrays ``t`` (T,), ``q``, ``qd``, ``qdd`` (T, n_dof).
        """
        save_npz_atomic(
            path, TRAJECTORY_FORMAT, TRAJECTORY_VERSION,
            {"t": self.t, "q": self.q, "qd": self.qd, "qdd": self.qdd},
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`."""
        arrays = load_npz_checked(path, TRAJECTORY_FORMAT, TRAJECTORY_VERSION)
        require_keys(arrays, ["t", "q", "qd", "qdd"], path)
        try:
            return cls(arrays["t"], arrays["q"], arrays["qd"], arrays["qdd"])
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: corrupted trajectory ({exc})") from None
