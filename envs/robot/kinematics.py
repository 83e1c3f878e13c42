"""Inverse kinematics of Baxter's left arm: tool-point paths and single poses to joint angles.

Damped least squares on MuJoCo's site Jacobian (``mj_jacSite``) with error-dependent damping,
joint-limit clamping and an active set (a joint that would cross its limit stops at it and the
others re-solve the remaining error), plus a posture bias towards the seed projected on the
task's null space (the 7-DOF arm is redundant for a 6-D pose), warm-started along a path so that
each solution seeds the next.
On a 1 kHz path consecutive targets are about 0.2 mm apart, so each point typically converges
in one iteration and the forward kinematics of the accepted solution is reused as the first
evaluation for the next point.

Frames and units: positions are of the ``"tool"`` site (or another site) in the base frame
(= MuJoCo world frame, m); orientations are rotation matrices whose columns are the site's axes
in the base frame, or unit quaternions ``(w, x, y, z)``; joint angles in rad, ordered s0..w2.

Orientation constraints (optional, one for the whole path):

* ``orientation``: a full fixed orientation (3 constraints), e.g. :data:`GRIPPER_DOWN`;
* ``tool_axis``: only the direction of the site's z axis (2 constraints, the rotation about it is
  free), e.g. :data:`POINT_DOWN` ``= (0, 0, -1)`` for "gripper pointing straight down".

Example
-------
>>> solver = IKSolver(build_model())                                    # doctest: +SKIP
>>> res = solver.solve_path(positions, orientation=GRIPPER_DOWN)         # (T, 3) -> (T, 7)  # doctest: +SKIP
>>> res.qpos.shape, res.max_residual                                     # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_int, check_number, check_positive

from .baxter import TOOL_SITE, get_handles

__all__ = [
    "DEFAULT_Q_INIT",
    "GRIPPER_DOWN",
    "POINT_DOWN",
    "IKInputError",
    "IKOptions",
    "IKResult",
    "IKSolution",
    "IKSolver",
    "UnreachableTargetError",
    "as_rotation_matrix",
    "solve_path",
    "solve_pose",
]

#: Default initial guess (rad, s0..w2): tool near (0.66, 0.25, 0.17) m pointing straight down,
#: in the joint family of the paper's circle task.
DEFAULT_Q_INIT: tuple[float, ...] = (-0.8, -1.2, 0.0, 1.6, 0.0, 1.2, 0.0)
#: Tool frame pointing straight down (tool z = -base z, tool x = -base x, tool y = +base y): the
#: orientation of :data:`DEFAULT_Q_INIT` up to a few degrees. Columns are the tool axes.
GRIPPER_DOWN: np.ndarray = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
GRIPPER_DOWN.setflags(write=False)
#: Tool z axis straight down, rotation about it free.
POINT_DOWN: np.ndarray = np.array([0.0, 0.0, -1.0])
POINT_DOWN.setflags(write=False)


_VEE_A = np.array([7, 2, 3])  # flat indices of S[2, 1], S[0, 2], S[1, 0]
_VEE_B = np.array([5, 6, 1])  # flat indices of S[1, 2], S[2, 0], S[0, 1]


class IKInputError(InvalidInputError):
    """Bad input to the IK solvers (shape, non-finite value, bad option); the message says which."""


class UnreachableTargetError(InvalidInputError):
    """The solver could not reach a target within tolerance and joint limits.

    Attributes
    ----------
    index : int
        Index of the first failing target along the path (0 for a single pose).
    position : ndarray, shape (3,)
        That target position (m, base frame).
    err_norm, rot_err : float
        Position residual (m) and orientation residual (rad) at the best configuration found.
    """

    def __init__(self, index: int, position: np.ndarray, err_norm: float, rot_err: float) -> None:
        self.index = int(index)
        self.position = np.array(position, dtype=float)
        self.err_norm = float(err_norm)
        self.rot_err = float(rot_err)
        p = ", ".join(f"{v:.4f}" for v in self.position)
        super().__init__(
            f"IK target {self.index} at ({p}) m (base frame) is unreachable: position residual "
            f"{self.err_norm:.3g} m, orientation residual {self.rot_err:.3g} rad after the "
            "iteration limit. Move the target into the workspace, relax the orientation, or "
            "pass a closer q_init.")


@dataclass(frozen=True)
class IKOptions:
    """Solver settings.

    Parameters
    ----------
    tol : float, default 1e-6
        Position tolerance (m) for success.
    rot_tol : float, default 1e-5
        Orientation tolerance (rad) for success (ignored without an orientation constraint).
    max_steps : int, default 100
        Iteration limit per target.
    damping : float, default 1e-3
        Base damping ``lambda`` (m). The step is ``J^T (J J^T + (lambda^2 + |e|^2 / 2) I)^-1 e``:
        error-dependent damping (Sugihara, IEEE T-RO 27(5), 2011, eq. 19) that is strong far from
        the target and vanishes near it, so convergence ends quadratically.
    rot_weight : float, default 1.0
        Weight (m/rad) of orientation errors against position errors.
    max_update_norm : float, default 0.5
        Largest joint step (rad, 2-norm) per iteration.
    posture_gain : float, default 0.1
        Fraction of the way towards the reference posture (the seed ``q_init``) taken in the
        task's exact null space at each iteration of :meth:`IKSolver.solve_pose`, and per path
        sample in :meth:`IKSolver.solve_path` (compounded, ``1 - (1 - g)^stride``, on a knot that
        stands for ``stride`` samples). It keeps the 7-DOF arm's redundant motion from drifting
        along a path: repeated laps of a closed path give the same joints. 0 disables.
    """

    tol: float = 1e-6
    rot_tol: float = 1e-5
    max_steps: int = 100
    damping: float = 1e-3
    rot_weight: float = 1.0
    max_update_norm: float = 0.5
    posture_gain: float = 0.1

    def __post_init__(self) -> None:
        check_number("IKOptions.posture_gain", self.posture_gain, minimum=0.0, maximum=1.0, error=IKInputError)
        for name in ("tol", "rot_tol", "damping", "rot_weight", "max_update_norm"):
            check_positive(f"IKOptions.{name}", getattr(self, name), error=IKInputError)
        check_int("IKOptions.max_steps", self.max_steps, minimum=1, error=IKInputError)


@dataclass(frozen=True)
class IKResult:
    """Solution of a path.

    Attributes
    ----------
    qpos : ndarray, shape (T, 7)
        Joint angles (rad), s0..w2, within the joint limits.
    err_norm : ndarray, shape (T,)
        Position residual (m) of the site at each solution.
    rot_err : ndarray, shape (T,)
        Orientation residual (rad); zeros without an orientation constraint.
    success : ndarray of bool, shape (T,)
        ``err_norm <= tol`` and ``rot_err <= rot_tol``.
    steps : ndarray of int, shape (T,)
        Iterations (Jacobian solves) spent on each target.
    """

    qpos: np.ndarray
    err_norm: np.ndarray
    rot_err: np.ndarray
    success: np.ndarray
    steps: np.ndarray

    @property
    def max_residual(self) -> float:
        """Largest position residual (m) along the path."""
        return float(self.err_norm.max())

    @property
    def max_rot_residual(self) -> float:
        """Largest orientation residual (rad) along the path."""
        return float(self.rot_err.max())


@dataclass(frozen=True)
class IKSolution:
    """Solution of a single pose: ``qpos`` (7,) rad, residuals ``err_norm`` (m) and ``rot_err``
    (rad), ``success`` and the iteration count ``steps``."""

    qpos: np.ndarray
    err_norm: float
    rot_err: float
    success: bool
    steps: int


def as_rotation_matrix(orientation: np.ndarray) -> np.ndarray:
    """A rotation matrix (3, 3) from a rotation matrix or a quaternion ``(w, x, y, z)`` (4,).

    Raises
    ------
    IKInputError
        If the shape is neither (3, 3) nor (4,), or the matrix is not a proper rotation
        (``R^T R = I``, ``det R = 1`` to 1e-6), or the quaternion has zero norm.
    """
    arr = np.asarray(orientation, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise IKInputError("orientation must be finite")
    if arr.shape == (4,):
        norm = np.linalg.norm(arr)
        if norm < 1e-9:
            raise IKInputError("orientation quaternion (w, x, y, z) must have non-zero norm")
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, arr / norm)
        return mat.reshape(3, 3)
    if arr.shape == (3, 3):
        if np.abs(arr.T @ arr - np.eye(3)).max() > 1e-6 or abs(np.linalg.det(arr) - 1.0) > 1e-6:
            raise IKInputError("orientation matrix must be a rotation (orthonormal, det = +1)")
        return arr.copy()
    raise IKInputError(f"orientation must have shape (3, 3) or (4,) (w, x, y, z); got {arr.shape}")


class IKSolver:
    """Damped-least-squares IK for one site of a compiled Baxter model.

    The solver owns a scratch :class:`mujoco.MjData`, so it never disturbs a simulation that
    uses the same model. Only the seven left-arm joints move; other joints keep ``qpos0``.

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled from :func:`envs.robot.baxter.build_spec`.
    site : str, default "tool"
        Name of the site whose pose is constrained.
    options : IKOptions, optional
        Solver settings; ``IKOptions()`` if omitted.
    """

    def __init__(self, model: mujoco.MjModel, site: str = TOOL_SITE,
                 options: IKOptions | None = None) -> None:
        self.model = model
        self.options = IKOptions() if options is None else options
        self.handles = get_handles(model)
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.site_id < 0:
            raise IKInputError(f"model has no site named {site!r}")
        self._data = mujoco.MjData(model)
        self._lo = self.handles.joint_limits[:, 0].copy()
        self._hi = self.handles.joint_limits[:, 1].copy()
        self._qadr = self.handles.qpos_adr
        if np.array_equal(self._qadr, np.arange(self._qadr[0], self._qadr[0] + 7)):
            self._qadr = slice(int(self._qadr[0]), int(self._qadr[0]) + 7)
        self._dofadr = self.handles.dof_adr
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._jac = np.zeros((6, 7))
        self._e = np.zeros(6)
        self._e_pos = self._e[:3]
        self._e_rot = self._e[3:]
        self._s = np.zeros((3, 3))
        self._sol = np.zeros(6)
        # Views into the scratch data (MjData buffers never move).
        self._qpos = self._data.qpos
        self._site_pos = self._data.site_xpos[self.site_id]
        self._site_mat = self._data.site_xmat[self.site_id].reshape(3, 3)
        self._eye3 = np.eye(3)
        if np.array_equal(self._dofadr, np.arange(self._dofadr[0], self._dofadr[0] + 7)):
            self._dofadr = slice(int(self._dofadr[0]), int(self._dofadr[0]) + 7)  # faster view

    # -- input checks ---------------------------------------------------------------------------
    def _q_init(self, q_init: np.ndarray | None) -> np.ndarray:
        q = np.array(DEFAULT_Q_INIT if q_init is None else q_init, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise IKInputError(f"q_init must be a finite array of shape (7,); got shape {q.shape}")
        if np.any(q < self._lo - 1e-9) or np.any(q > self._hi + 1e-9):
            raise IKInputError(f"q_init {np.round(q, 4).tolist()} rad is outside the joint limits")
        return np.clip(q, self._lo, self._hi)

    @staticmethod
    def _constraint(orientation: np.ndarray | None,
                    tool_axis: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        if orientation is not None and tool_axis is not None:
            raise IKInputError("pass at most one of orientation and tool_axis")
        rot = None if orientation is None else as_rotation_matrix(orientation)
        axis = None
        if tool_axis is not None:
            axis = np.asarray(tool_axis, dtype=float)
            if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
                raise IKInputError(f"tool_axis must be a finite non-zero vector of shape (3,); "
                                   f"got shape {axis.shape}")
            axis = axis / np.linalg.norm(axis)
        return rot, axis

    # -- core -----------------------------------------------------------------------------------
    def _fk(self, q: np.ndarray) -> None:
        self._qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_comPos(self.model, self._data)

    def _error(self, target: np.ndarray, rot: np.ndarray | None, axis: np.ndarray | None) -> tuple[float, float]:
        """Fill ``self._e`` with the weighted task error (position, then ``rot_weight`` times the
        orientation error ``sin(theta) n``) at the current kinematics; return the residuals
        (m, rad)."""
        np.subtract(target, self._site_pos, out=self._e_pos)
        err = math.sqrt(self._e_pos @ self._e_pos)
        if rot is None and axis is None:
            return err, 0.0
        if rot is not None:
            # 0.5 sum_i c_i x t_i = 0.5 vee(S - S^T) = sin(theta) n, with S = R_target R_current^T.
            sf = np.matmul(rot, self._site_mat.T, out=self._s).ravel()
            np.subtract(sf[_VEE_A], sf[_VEE_B], out=self._e_rot)
            self._e_rot *= 0.5
            cos_th = 0.5 * (sf[0] + sf[4] + sf[8] - 1.0)
        else:
            zx, zy, zz = self._site_mat[:, 2].tolist()
            ax, ay, az = axis.tolist()
            self._e_rot[:] = (zy * az - zz * ay, zz * ax - zx * az, zx * ay - zy * ax)  # z x axis
            cos_th = zx * ax + zy * ay + zz * az
        rot_err = math.atan2(math.sqrt(self._e_rot @ self._e_rot), cos_th)
        self._e_rot *= self.options.rot_weight
        return err, rot_err

    def _jacobian(self, rot: np.ndarray | None, axis: np.ndarray | None) -> np.ndarray:
        """Task Jacobian (3 or 6, 7) at the current kinematics; the orientation rows are
        ``rot_weight * L @ J_rot`` with ``d e_rot = -L omega`` (exact Newton linearisation)."""
        mujoco.mj_jacSite(self.model, self._data, self._jacp, self._jacr, self.site_id)
        jac = self._jac
        jac[:3] = self._jacp[:, self._dofadr]
        if rot is None and axis is None:
            return jac[:3]
        if rot is not None:
            s = self._s  # from the last _error call
            lin = 0.5 * ((s[0, 0] + s[1, 1] + s[2, 2]) * self._eye3 - s.T)
        else:
            z = self._site_mat[:, 2]
            lin = float(z @ axis) * self._eye3 - z[:, None] * axis
        np.matmul(lin, self._jacr[:, self._dofadr], out=jac[3:])
        jac[3:] *= self.options.rot_weight
        return jac

    def _step(self, jac: np.ndarray, e: np.ndarray, z: np.ndarray | None) -> np.ndarray:
        """Damped least-squares task step plus the posture step projected on the null space:
        ``J^T (J J^T + W I)^-1 e + (I - J^T (J J^T)^-1 J) z`` with ``W = lambda^2 + |e|^2 / 2``.

        The projection uses no damping (only a 1e-12 regulariser), so the posture step ``z``
        (7,) does not leak into the task, and the iteration's fixed point is an exact solution."""
        m = jac.shape[0]
        gram = jac @ jac.T
        a = gram.copy()
        a.flat[::m + 1] += self.options.damping**2 + 0.5 * float(e @ e)
        mujoco.mju_cholFactor(a, 0.0)  # symmetric positive definite (damping > 0)
        sol = self._sol[:m]
        mujoco.mju_cholSolve(sol, a, e)
        dq = jac.T @ sol
        if z is None:
            return dq
        gram.flat[::m + 1] += 1e-12
        mujoco.mju_cholFactor(gram, 0.0)
        mujoco.mju_cholSolve(sol, gram, jac @ z)
        return dq + z - jac.T @ sol

    def _iterate(self, q: np.ndarray, target: np.ndarray, rot: np.ndarray | None,
                 axis: np.ndarray | None, q_ref: np.ndarray,
                 gain: float) -> tuple[np.ndarray, float, float, bool, int]:
        """Solve one target from ``q`` with posture gain ``gain`` per iteration; the kinematics of
        ``q`` must be current in ``_data``."""
        opt = self.options
        m = 3 if rot is None and axis is None else 6
        e = self._e[:m]
        steps = 0
        while True:
            err, rot_err = self._error(target, rot, axis)
            ok = err <= opt.tol and rot_err <= opt.rot_tol
            if ok or steps >= opt.max_steps:
                return q, err, rot_err, ok, steps
            jac = self._jacobian(rot, axis)
            z = gain * (q_ref - q) if gain > 0 else None
            dq = self._step(jac, e, z)
            q_new = q + dq
            blocked = (q_new < self._lo) | (q_new > self._hi)
            if blocked.any():
                # Active set: joints that would cross a limit stop at it; the rest re-solve the
                # remaining error.
                dq = np.minimum(np.maximum(q_new, self._lo), self._hi) - q
                free = ~blocked
                if free.any():
                    dq[free] = self._step(jac[:, free], e - jac[:, blocked] @ dq[blocked],
                                          None if z is None else z[free])
            norm = math.sqrt(dq @ dq)
            if norm > opt.max_update_norm:
                dq *= opt.max_update_norm / norm
            q = np.minimum(np.maximum(q + dq, self._lo), self._hi)
            self._fk(q)
            steps += 1

    # -- public ---------------------------------------------------------------------------------
    def solve_pose(self, position: np.ndarray, orientation: np.ndarray | None = None, *,
                   tool_axis: np.ndarray | None = None, q_init: np.ndarray | None = None,
                   n_restarts: int = 8, seed: int = 0, raise_on_failure: bool = True) -> IKSolution:
        """Joint angles placing the site at one pose (e.g. a retargeted goal).

        Tries ``q_init`` first, then :data:`DEFAULT_Q_INIT`, then ``n_restarts`` seeds drawn
        uniformly within the joint limits (``numpy.random.default_rng(seed)``, deterministic),
        stopping at the first success.

        Parameters
        ----------
        position : array of shape (3,)
            Target site position (m, base frame).
        orientation : array of shape (3, 3) or (4,), optional
            Target site orientation (rotation matrix, columns = site axes, or quaternion w, x, y, z).
        tool_axis : array of shape (3,), optional
            Target direction of the site's z axis instead of a full orientation.
        q_init : array of shape (7,), optional
            Initial guess (rad); :data:`DEFAULT_Q_INIT` if omitted.
        n_restarts : int, default 8
            Extra random seeds tried when the first seeds fail.
        seed : int, default 0
            Seed of the restart generator.
        raise_on_failure : bool, default True
            Raise :class:`UnreachableTargetError` instead of returning ``success=False`` (the
            best attempt, smallest position residual).
        """
        opt = self.options
        target = np.asarray(position, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise IKInputError(f"position must be a finite array of shape (3,); got shape {target.shape}")
        rot, axis = self._constraint(orientation, tool_axis)
        if int(n_restarts) != n_restarts or n_restarts < 0:
            raise IKInputError(f"n_restarts must be an integer >= 0; got {n_restarts}")
        seeds = [self._q_init(q_init)]
        if q_init is not None:
            seeds.append(np.array(DEFAULT_Q_INIT))
        if n_restarts:
            seeds.extend(np.random.default_rng(seed).uniform(self._lo, self._hi, (int(n_restarts), 7)))
        best = None
        total_steps = 0
        for q0 in seeds:
            self._fk(q0)
            q, err, rot_err, ok, steps = self._iterate(q0.copy(), target, rot, axis, q0, opt.posture_gain)
            total_steps += steps
            if best is None or ok or err < best.err_norm:
                best = IKSolution(q, err, rot_err, ok, total_steps)
            if ok:
                break
        best = IKSolution(best.qpos, best.err_norm, best.rot_err, best.success, total_steps)
        if not best.success and raise_on_failure:
            raise UnreachableTargetError(0, target, best.err_norm, best.rot_err)
        return best

    def forward_kinematics(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site poses for joint configurations.

        Parameters
        ----------
        qpos : array of shape (T, 7) or (7,)
            Joint angles (rad), s0..w2.

        Returns
        -------
        positions : ndarray of shape (T, 3) (or (3,))
            Site positions (m, base frame).
        rotations : ndarray of shape (T, 3, 3) (or (3, 3))
            Site orientations (columns = site axes in the base frame).
        """
        q = np.asarray(qpos, dtype=float)
        single = q.ndim == 1
        q = np.atleast_2d(q)
        if q.ndim != 2 or q.shape[1] != 7 or not np.all(np.isfinite(q)):
            raise IKInputError(f"qpos must be finite with shape (T, 7) or (7,); got {np.shape(qpos)}")
        pos = np.empty((q.shape[0], 3))
        mat = np.empty((q.shape[0], 3, 3))
        for k in range(q.shape[0]):
            self._qpos[self._qadr] = q[k]
            mujoco.mj_kinematics(self.model, self._data)
            pos[k] = self._site_pos
            mat[k] = self._site_mat
        return (pos[0], mat[0]) if single else (pos, mat)

    def solve_path(self, positions: np.ndarray, orientation: np.ndarray | None = None, *,
                   tool_axis: np.ndarray | None = None, q_init: np.ndarray | None = None,
                   stride: int = 1, raise_on_failure: bool = True) -> IKResult:
        """Joint trajectory following a Cartesian path of the site, warm-started point to point.

        With ``stride = 1`` every target is solved by damped least squares, seeded by the previous
        solution (about 0.1 ms per point at 1 kHz sampling, one iteration each). With
        ``stride = s > 1`` only every ``s``-th target (and the last) is solved that way; the
        points in between are filled by a cubic spline in joint space (clipped to the limits),
        every point is then checked by forward kinematics, and any point that misses the
        tolerance is polished by the solver from its interpolated value. Either way every
        returned point satisfies the tolerance or is flagged in ``success``.

        Parameters
        ----------
        positions : array of shape (T, 3)
            Site positions (m, base frame), in path order.
        orientation : array of shape (3, 3) or (4,), optional
            One fixed site orientation for the whole path (rotation matrix or quaternion w, x, y, z).
        tool_axis : array of shape (3,), optional
            Fixed direction of the site's z axis instead of a full orientation.
        q_init : array of shape (7,), optional
            Seed (rad) for the first point and reference posture for the null-space bias;
            :data:`DEFAULT_Q_INIT` if omitted.
        stride : int, default 1
            Solve every ``stride``-th target and interpolate between (see above); e.g. 10 for a
            1 kHz path solved at 100 Hz.
        raise_on_failure : bool, default True
            Raise :class:`UnreachableTargetError` at the first failing point; otherwise return
            with ``success`` False there (the path continues from the last iterate).

        Returns
        -------
        IKResult
            ``qpos`` (T, 7) within the joint limits, residuals, success flags, iterations.
        """
        targets = np.asarray(positions, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 3 or targets.shape[0] < 1:
            raise IKInputError(f"positions must have shape (T, 3) with T >= 1; got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            bad = int(np.flatnonzero(~np.isfinite(targets).all(axis=1))[0])
            raise IKInputError(f"positions must be finite; row {bad} is {targets[bad].tolist()}")
        if int(stride) != stride or stride < 1:
            raise IKInputError(f"stride must be an integer >= 1; got {stride}")
        stride = int(stride)
        rot, axis = self._constraint(orientation, tool_axis)
        n = targets.shape[0]
        qpos = np.empty((n, 7))
        err_norm = np.empty(n)
        rot_err = np.empty(n)
        success = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        q_ref = self._q_init(q_init)
        q = q_ref.copy()

        # The posture gain is per path sample: a knot that stands for `stride` samples gets the
        # compounded gain, so that the redundant joints hardly depend on the stride.
        gain = 1.0 - (1.0 - self.options.posture_gain) ** stride
        knots = np.arange(0, n, stride)
        if knots[-1] != n - 1:
            knots = np.append(knots, n - 1)
        self._fk(q)
        for k in knots:
            q, err_norm[k], rot_err[k], success[k], steps[k] = self._iterate(
                q, targets[k], rot, axis, q_ref, gain)
            qpos[k] = q
            if not success[k] and raise_on_failure:
                raise UnreachableTargetError(int(k), targets[k], err_norm[k], rot_err[k])
        if len(knots) == n:
            return IKResult(qpos, err_norm, rot_err, success, steps)

        between = np.ones(n, dtype=bool)
        between[knots] = False
        if len(knots) >= 2:
            spline = CubicSpline(knots, qpos[knots], axis=0)
            qpos[between] = np.clip(spline(np.flatnonzero(between)), self._lo, self._hi)
        pos, mat = self.forward_kinematics(qpos[between])
        err_norm[between], rot_err[between] = _residuals(pos, mat, targets[between], rot, axis)
        opt = self.options
        success[between] = (err_norm[between] <= opt.tol) & (rot_err[between] <= opt.rot_tol)
        for k in np.flatnonzero(between & ~success):
            self._fk(qpos[k])
            q, err_norm[k], rot_err[k], success[k], steps[k] = self._iterate(
                qpos[k].copy(), targets[k], rot, axis, q_ref, self.options.posture_gain)
            qpos[k] = q
        if raise_on_failure and not success.all():
            k = int(np.flatnonzero(~success)[0])
            raise UnreachableTargetError(k, targets[k], err_norm[k], rot_err[k])
        return IKResult(qpos, err_norm, rot_err, success, steps)


def _residuals(pos: np.ndarray, mat: np.ndarray, targets: np.ndarray, rot: np.ndarray | None,
               axis: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation (rad) residuals, each (T,), of site poses ``pos`` (T, 3),
    ``mat`` (T, 3, 3) against ``targets`` (T, 3) and one orientation constraint (or none)."""
    err = np.linalg.norm(targets - pos, axis=1)
    if rot is not None:
        s = np.einsum("ij,tkj->tik", rot, mat)  # R_target R_current^T
        vee = 0.5 * np.stack([s[:, 2, 1] - s[:, 1, 2], s[:, 0, 2] - s[:, 2, 0], s[:, 1, 0] - s[:, 0, 1]], axis=1)
        cos_th = 0.5 * (np.trace(s, axis1=1, axis2=2) - 1.0)
        return err, np.arctan2(np.linalg.norm(vee, axis=1), cos_th)
    if axis is not None:
        z = mat[:, :, 2]
        return err, np.arctan2(np.linalg.norm(np.cross(z, axis), axis=1), z @ axis)
    return err, np.zeros(len(err))


def solve_path(model: mujoco.MjModel, positions: np.ndarray, orientation: np.ndarray | None = None,
               *, tool_axis: np.ndarray | None = None, q_init: np.ndarray | None = None,
               stride: int = 1, site: str = TOOL_SITE, options: IKOptions | None = None,
               raise_on_failure: bool = True) -> IKResult:
    """``IKSolver(model, site, options).solve_path(...)``; see :meth:`IKSolver.solve_path`."""
    return IKSolver(model, site, options).solve_path(
        positions, orientation, tool_axis=tool_axis, q_init=q_init, stride=stride,
        raise_on_failure=raise_on_failure)


def solve_pose(model: mujoco.MjModel, position: np.ndarray, orientation: np.ndarray | None = None,
               *, tool_axis: np.ndarray | None = None, q_init: np.ndarray | None = None,
               n_restarts: int = 8, seed: int = 0, site: str = TOOL_SITE, options: IKOptions | None = None,
               raise_on_failure: bool = True) -> IKSolution:
    """``IKSolver(model, site, options).solve_pose(...)``; see :meth:`IKSolver.solve_pose`."""
    return IKSolver(model, site, options).solve_pose(
        position, orientation, tool_axis=tool_axis, q_init=q_init, n_restarts=n_restarts, seed=seed,
        raise_on_failure=raise_on_failure)
