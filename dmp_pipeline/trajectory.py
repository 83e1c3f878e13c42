"""The :class:`Trajectory` result type, and the DOF spaces and names it shares with the others.

A motion of ``n_dof`` degrees of freedom is in one of two spaces (:data:`SPACES`), carried by
:class:`Trajectory`, :class:`~dmp_pipeline.demos.DemoSet` and the fitted models
(:class:`~dmp_pipeline.models.DMPModel`) together with the DOFs' names, so that no caller has
to guess the space from the names or the number of DOFs:

* ``"joint"``: joint angles (rad), e.g. Baxter's ``left_s0`` ... ``left_w2``;
* ``"task"``: a tool-point path (m, robot base frame), by default named ``x, y, z``
  (:data:`TASK_SPACE_NAMES`); a 2-D task-space set (e.g. LASA handwriting, ``x, y``) is valid
  too.

``.npz`` schema (``format = "baxter-lfd/trajectory"``, ``version = 2``):

=========== ==================== ==========================================================
key         dtype / shape        meaning
=========== ==================== ==========================================================
``t``       float64 (T,)         sample times (s), strictly increasing
``q``       float64 (T, n_dof)   positions (rad in joint space, m in task space)
``qd``      float64 (T, n_dof)   velocities (rad/s or m/s)
``qdd``     float64 (T, n_dof)   accelerations (rad/s^2 or m/s^2)
``names``   str (n_dof,)         DOF names
``space``   str ()               ``"joint"`` or ``"task"``
=========== ==================== ==========================================================

Version 1 files (``t``, ``q``, ``qd``, ``qdd`` only) still load: their DOFs get the default
names and a space by :func:`version1_space` (for a trajectory, which stored no names:
``"joint"``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError
from .npz_format import load_npz_checked, require_keys, save_npz_atomic
from .validation import check_duration, check_sample_count

TRAJECTORY_FORMAT = "baxter-lfd/trajectory"
TRAJECTORY_VERSION = 2

#: The spaces a motion's DOFs can be in: joint angles (rad) or a tool-point path (m, base frame).
SPACES = ("joint", "task")
#: Default DOF names of a task-space motion (tool point, m, base frame): the first n_dof of these.
TASK_SPACE_NAMES = ("x", "y", "z")


def check_space(space: object) -> str:
    """``space`` if it is one of :data:`SPACES`, else :class:`InvalidInputError`."""
    if not isinstance(space, str) or space not in SPACES:
        raise InvalidInputError(f"space must be 'joint' or 'task', got {space!r}")
    return space


def dof_names(names: Sequence[str] | None, n_dof: int, space: str) -> tuple[str, ...]:
    """The ``n_dof`` DOF names as a tuple of str, checked against ``n_dof``.

    ``names=None`` gives the defaults: ``x, y, z`` (the first ``n_dof``) for a task-space
    motion of up to 3 DOF, else ``dof0, dof1, ...``."""
    if names is None:
        if space == "task" and n_dof <= len(TASK_SPACE_NAMES):
            return TASK_SPACE_NAMES[:n_dof]
        return tuple(f"dof{j}" for j in range(n_dof))
    if isinstance(names, str):
        raise InvalidInputError(f"names must be a sequence of {n_dof} DOF names, got the string {names!r}")
    result = tuple(str(name) for name in names)
    if len(result) != n_dof:
        raise InvalidInputError(f"got {len(result)} DOF names for {n_dof} DOF")
    return result


def version1_space(names: Sequence[str] | None) -> str:
    """The space of a version-1 file (DemoSet, Trajectory or model), which did not store one.

    The one rule for every version-1 file: ``"task"`` if its DOF names are exactly
    ``("x", "y", "z")`` (the drawing demonstrations) or ``("x", "y")`` (LASA handwriting),
    else ``"joint"`` (a version-1 trajectory stored no names: ``"joint"``)."""
    if names is not None and tuple(str(n) for n in names) in (("x", "y", "z"), ("x", "y")):
        return "task"
    return "joint"


@dataclass(frozen=True)
class Trajectory:
    """A sampled motion of ``n_dof`` degrees of freedom.

    Attributes
    ----------
    t : ndarray of shape (T,)
        Sample times in seconds, strictly increasing, starting at 0 for a rollout; at most
        :data:`~dmp_pipeline.validation.MAX_SAMPLES` samples over at most
        :data:`~dmp_pipeline.validation.MAX_DURATION` s.
    q : ndarray of shape (T, n_dof)
        Positions (rad in joint space, m in task space; the demonstrations' unit).
    qd : ndarray of shape (T, n_dof)
        Velocities (unit/s).
    qdd : ndarray of shape (T, n_dof)
        Accelerations (unit/s^2).
    names : tuple of str, length n_dof
        DOF names; ``None`` gives the defaults of :func:`dof_names`.
    space : {"joint", "task"}
        The DOFs' space (module docstring); default ``"joint"``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    names: tuple[str, ...] | None = None
    space: str = "joint"

    def __post_init__(self) -> None:
        try:
            t = np.asarray(self.t, dtype=float)
            arrays = {name: np.asarray(getattr(self, name), dtype=float) for name in ("q", "qd", "qdd")}
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"trajectory t, q, qd, qdd must be arrays of numbers ({exc})") from None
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
        check_sample_count("trajectory", t.size)
        check_duration("trajectory duration", float(t[-1] - t[0]), zero_ok=True)
        space = check_space(self.space)
        names = dof_names(self.names, arrays["q"].shape[1], space)
        object.__setattr__(self, "t", t)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "names", names)

    @property
    def n_dof(self) -> int:
        """Number of degrees of freedom."""
        return int(self.q.shape[1])

    @property
    def duration(self) -> float:
        """Time span ``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def save(self, path: str | os.PathLike) -> None:
        """Write the trajectory to ``path`` (``.npz``, the schema of the module docstring), atomically."""
        save_npz_atomic(
            path, TRAJECTORY_FORMAT, TRAJECTORY_VERSION,
            {"t": self.t, "q": self.q, "qd": self.qd, "qdd": self.qdd,
             "names": np.array(self.names, dtype=str), "space": np.array(self.space)},
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save` (version 1 or 2, see the module docstring)."""
        arrays = load_npz_checked(path, TRAJECTORY_FORMAT, TRAJECTORY_VERSION)
        version = int(arrays["version"])
        require_keys(arrays, ["t", "q", "qd", "qdd"] + (["names", "space"] if version >= 2 else []), path)
        if version >= 2:
            names: list[str] | None = [str(n) for n in np.atleast_1d(arrays["names"])]
            space = str(arrays["space"])
        else:
            names, space = None, version1_space(None)
        try:
            return cls(arrays["t"], arrays["q"], arrays["qd"], arrays["qdd"], names=names, space=space)
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: corrupted trajectory ({exc})") from None
