"""The paper's adaptive neural joint controller (section IV-C, eqs. 30-37, 48) and two baselines.

Control law (one call of :meth:`AdaptiveNeuralController.step`, n joints, every vector (n,)):

1. Joint position controller (eqs. 30-35). ``e = theta - theta_d`` (rad), envelope
   ``delta(t)`` (eq. 30, ``t`` = time since the first step after :meth:`reset`),
   ``z = e / delta`` kept inside ``(-lo, hi)`` (branch of eqs. 31-32 chosen by the sign of
   ``e(0)``; see :mod:`.transform`), ``phi = L(z)`` (eq. 34) and the desired velocity

       v_d = -k1 delta phi + theta_d_dot + (delta_dot / delta) e                     (33)

2. Joint velocity controller (eqs. 36-37). ``e_v = theta_dot - v_d`` and

       tau = -k2 e_v - k_b Q_dot(phi) phi / delta + M-hat v_d_dot + C-hat v_d + G-hat + r-hat   (36)

   with ``Q_dot = diag(L_i'(z_i))`` (eq. 37) and the RBF estimates of eq. (41)
   (:mod:`.rbf`). ``k_b = diag(k_b,i)`` weighs the barrier term per joint; ``k_b = 1`` N·m·rad
   is the paper's (implicit) weight.
3. Weight update (eq. 48), one explicit Euler step of ``dt`` after the torque is computed.

``v_d_dot`` is the analytic derivative of eq. (33) (needs only the measured velocity and the
reference acceleration ``theta_d_ddot``; :func:`.transform.desired_velocity_derivative`).
The torque is clipped to the effort limits; the clipped share is counted.

Gains are not given by the paper: :class:`ControllerGains` holds them, and Baxter's, with the
procedure that chose them, are in :mod:`envs.robot.controllers`.

Safety: an initial error outside the envelope (``|e_i(0)| >= delta0``) raises
:class:`InitialErrorError` (or, with ``widen_envelope=True``, ``delta0`` is raised so that
``|e_i(0)| / delta0 = 0.8`` and recorded in ``delta0_``); during a run the ratio is clamped
``clamp_margin`` inside the interval (:func:`.transform.clamp_ratio`), the step is counted as
an envelope violation, and ``phi`` is held (no NaN or inf can appear). Observations with
NaN, inf or wrong shapes raise :class:`ControlInputError`.

Anti-windup (``anti_windup=True``, not in the paper): eq. (48) assumes that the computed
torque is applied and that ``phi`` is bounded. In a step where a torque is clipped or the
error is outside the envelope, the weights are held (conditional integration; counted in
``n_held_``). Where the task is feasible this never triggers (no clipping on the circle for
0-1.7 kg); where it is not (2 kg: s1 needs 52 N·m of its 50 N·m), it keeps the other joints
on their references instead of letting every weight wind up.

Implementation: with ``implementation="fast"`` (the default) a step is one call of a compiled
kernel (:mod:`._kernels`, numba): the observation checks, the control law, the RBF
estimates (:class:`.rbf.FastDynamicsNetworks`), the torque and the update bookkeeping
(its speed is measured by ``benchmarks/bench_control.py``, figures in benchmarks/README.md).
Observations of other types (lists, other dtypes, non-contiguous or read-only arrays) take a
checked path that converts them first, with the same result. ``implementation="plain"`` runs
the direct transcription :class:`.rbf.PlainDynamicsNetworks` (the reference). The fast path
calls no BLAS (its weight products are compiled loops on one thread), so its speed does not
depend on a BLAS thread pool and nothing needs to be limited around it.

Baselines with the same ``step(obs) -> tau`` interface: ``AdaptiveNeuralController(...,
learning=False)`` (weights held at zero, "no-nn") and :class:`ComputedTorqueController`
(nominal payload-free MuJoCo model).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..validation import check_number, check_per_joint
from . import _kernels as K
from .rbf import (
    FastDynamicsNetworks,
    NetworkConfig,
    PlainDynamicsNetworks,
    input_blocks,
)
from .robot import RobotDescription
from .transform import DEFAULT_CLAMP_MARGIN, Envelope, branch_bounds

#: Observation entries the controllers read (the environments' names).
OBS_KEYS = ("qpos", "qvel", "q_ref", "qd_ref", "qdd_ref")
#: Baxter's joints (s0, s1, e0, e1, w0, w1, w2) give no acceleration limits; the v_d_dot block
#: of the r-hat network spans +-ACCELERATION_PER_VELOCITY x the velocity limits (rad/s^2).
ACCELERATION_PER_VELOCITY = 2.0

MESSAGES = {
    "missing": "observation lacks {key!r} (expected keys: {keys})",
    "shape": "observation {key!r} must have shape ({n},), got {shape}",
    "time_shape": "observation 'time' must have shape (1,) (s), got {shape}",
    "nonfinite": "observation {key!r} contains NaN or inf",
    "backwards": "observation time went backwards ({t} s after {prev} s): call reset() before a new episode",
    "dt": ("observation time advanced by {step:.6g} s but the controller integrates its weights "
           "with dt = {dt:.6g} s: build it with the environment's control step"),
    "initial": ("initial error outside the envelope: {joints} (|e(0)| must be < delta0 = {delta0} rad); "
                "start closer to the reference, use a larger Envelope(delta0=...) or widen_envelope=True"),
}


class ControlInputError(InvalidInputError):
    """A bad observation (missing key, wrong shape, NaN or inf, time going backwards)."""


class InitialErrorError(InvalidInputError):
    """The initial joint error lies outside the envelope ``|e(0)| < delta0`` of eq. (30)."""


@dataclass(frozen=True)
class ControllerGains:
    """Feedback gains of eqs. (33) and (36) (see the module docstring for the choice).

    Parameters
    ----------
    k1 : float or sequence of n floats, default 5.0
        Position-loop gain of eq. (33), 1/s.
    k2 : float or sequence of n floats, default 10.0
        Velocity-loop gain of eq. (36), N·m·s/rad (Baxter's, 20 on s0-e1 and 2 on the light
        wrist joints, are :func:`envs.robot.baxter_gains`).
    barrier : float or sequence of n floats, default 1.0
        Weight ``k_b`` of the barrier term ``k_b Q_dot phi / delta`` of eq. (36), N·m·rad (the
        paper: 1); a sequence gives one weight per joint (``k_b = diag(k_b,i)``).

    All three must be finite and > 0 (checked by the controller, which knows ``n``).
    """

    k1: float | tuple[float, ...] = 5.0
    k2: float | tuple[float, ...] = 10.0
    barrier: float | tuple[float, ...] = 1.0


@dataclass(slots=True)
class ControlStep:
    """Diagnostics of the last :meth:`AdaptiveNeuralController.step` (all vectors (n,)).

    Attributes
    ----------
    time : float
        Time since the episode's first step (s).
    delta : float
        Envelope ``delta(t)`` (rad).
    error, phi, v_d, v_d_dot, e_v :
        ``e`` (rad), ``phi`` (-), ``v_d`` (rad/s), ``v_d_dot`` (rad/s^2), ``e_v`` (rad/s).
    compensation : ndarray of shape (4, n)
        ``M-hat v_d_dot, C-hat v_d, G-hat, r-hat`` (N·m); their sum is the NN torque.
    torque_raw, torque :
        Torque of eq. (36) before and after clipping to the effort limits (N·m).
    clipped, violated : ndarray of bool
        Joints whose torque was clipped; joints outside the envelope (eq. 35 broken).
    """

    time: float
    delta: float
    error: np.ndarray
    phi: np.ndarray
    v_d: np.ndarray
    v_d_dot: np.ndarray
    e_v: np.ndarray
    compensation: np.ndarray
    torque_raw: np.ndarray
    torque: np.ndarray
    clipped: np.ndarray
    violated: np.ndarray


class _ObservationReader:
    """Validated copies of the observation entries (one (5, n) buffer) and the time."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.shape = (n,)
        self.buffer = np.zeros((len(OBS_KEYS), n))

    def read(self, obs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, float]:
        buffer = self.buffer
        for row, key in enumerate(OBS_KEYS):
            try:
                value = obs[key]
            except (KeyError, TypeError):
                raise ControlInputError(MESSAGES["missing"].format(key=key, keys=", ".join(OBS_KEYS))) from None
            shape = value.shape if type(value) is np.ndarray else np.shape(value)
            if shape != self.shape:
                raise ControlInputError(MESSAGES["shape"].format(key=key, n=self.n, shape=shape))
            buffer[row] = value
        try:
            time = obs["time"]
        except (KeyError, TypeError):
            raise ControlInputError(MESSAGES["missing"].format(key="time", keys="time")) from None
        if np.shape(time) != (1,):
            raise ControlInputError(MESSAGES["time_shape"].format(shape=np.shape(time)))
        t = float(time[0])
        if not math.isfinite(t):
            raise ControlInputError(MESSAGES["nonfinite"].format(key="time"))
        if not math.isfinite(buffer.sum()):                      # NaN, inf (or an overflowing sum)
            bad = [key for row, key in enumerate(OBS_KEYS) if not np.isfinite(buffer[row]).all()]
            if bad:
                raise ControlInputError(MESSAGES["nonfinite"].format(key=bad[0]))
        return buffer, t


class AdaptiveNeuralController:
    """Adaptive neural joint torque controller of eqs. (30)-(48) for an ``n``-joint arm.

    Parameters
    ----------
    joint_limits : array of shape (n, 2)
        Joint position limits (rad): the range of the theta grid.
    velocity_limits : array of shape (n,)
        Joint velocity limits (rad/s): the ranges of the theta_dot and v_d grids.
    torque_limits : array of shape (n,)
        Effort limits (N·m); the torque is clipped to ``[-limit, limit]``.
    dt : float
        Control step (s): the Euler step of the weight update (eq. 48). Consecutive
        observations must be ``dt`` apart.
    acceleration_limits : array of shape (n,), optional
        Range of the v_d_dot grid (rad/s^2); default ``2 s^-1 x velocity_limits``.
    gains : ControllerGains, optional
    envelope : Envelope, optional
        ``delta0, delta_inf, a, sigma`` (default the paper's 0.2, 0.04, 1, 1).
    network : NetworkConfig, optional
        Node counts, widths, ``Gamma``, ``rho``, weight storage.
    learning : bool, default True
        ``False`` holds the NN weights at zero (the paper's "without NN learning").
    implementation : {"fast", "plain"}, default "fast"
        :class:`.rbf.FastDynamicsNetworks` with the compiled step (:mod:`._kernels`) or the
        direct :class:`.rbf.PlainDynamicsNetworks`.
    clamp_margin : float, default 0.01
        Relative margin inside the envelope interval where ``e / delta`` is clamped.
    widen_envelope : bool, default False
        Raise ``delta0`` for an initial error outside the envelope instead of refusing it.

    Attributes
    ----------
    networks : FastDynamicsNetworks or PlainDynamicsNetworks
        The four RBF estimates (their weights start at zero).
    k1, k2, barrier : ndarray of shape (n,)
        The gains of ``gains`` per joint (1/s, N·m·s/rad, N·m·rad).
    last_ : ControlStep or None
        Diagnostics of the last step.
    delta0_ : float or None
        The envelope's ``delta0`` in use this episode (differs from ``envelope.delta0`` only
        after widening).
    envelope_ : Envelope
        The envelope in use this episode (``envelope`` with ``delta0_`` after widening).
    n_steps_, n_violations_, n_clipped_, n_held_ : int
        Steps this episode; steps with an envelope violation; clipped (step, joint) torques;
        steps whose weight update was held (anti-windup).
    n_violations_per_joint_, n_clipped_per_joint_ : ndarray of int, shape (n,)
        The same per joint (views of the counters the compiled step updates).
    """

    def __init__(self, *, joint_limits: np.ndarray, velocity_limits: np.ndarray, torque_limits: np.ndarray,
                 dt: float, acceleration_limits: np.ndarray | None = None,
                 gains: ControllerGains | None = None, envelope: Envelope | None = None,
                 network: NetworkConfig | None = None, learning: bool = True, implementation: str = "fast",
                 clamp_margin: float = DEFAULT_CLAMP_MARGIN, widen_envelope: bool = False,
                 anti_windup: bool = True) -> None:
        limits = np.asarray(joint_limits, dtype=float)
        if limits.ndim != 2 or limits.shape[1] != 2:
            raise InvalidInputError(f"joint_limits must have shape (n, 2), got {limits.shape}")
        n = limits.shape[0]
        self.n = n
        velocity = check_per_joint("velocity_limits", velocity_limits, n)
        if acceleration_limits is None:
            acceleration_limits = ACCELERATION_PER_VELOCITY * velocity
        self.torque_limits = check_per_joint("torque_limits", torque_limits, n)
        self._limits = self.torque_limits.tolist()
        self.dt = check_number("dt", dt, minimum=0.0, strict_minimum=True, unit="s")
        self.gains = gains or ControllerGains()
        self.k1 = check_per_joint("k1", self.gains.k1, n)
        self.k2 = check_per_joint("k2", self.gains.k2, n)
        self.barrier = check_per_joint("barrier", self.gains.barrier, n)
        self.envelope = envelope or Envelope()
        self.network = network or NetworkConfig()
        if implementation not in ("fast", "plain"):
            raise InvalidInputError(f"implementation must be 'fast' or 'plain', got {implementation!r}")
        if not (0 < clamp_margin < 1):
            raise InvalidInputError(f"clamp_margin must be in (0, 1), got {clamp_margin!r}")
        self._ci = np.zeros(K.CI_HEADER + 2 * n, dtype=np.int64)     # counters and flags of the compiled step
        self.learning = bool(learning)
        self.implementation = implementation
        self.clamp_margin = float(clamp_margin)
        self.widen_envelope = bool(widen_envelope)
        self.anti_windup = bool(anti_windup)
        blocks = input_blocks(limits, velocity, acceleration_limits, self.network.nodes, self.network.width)
        cls = FastDynamicsNetworks if implementation == "fast" else PlainDynamicsNetworks
        self.networks = cls(blocks, self.dt, self.network)
        self._reader = _ObservationReader(n)
        # state of the compiled step (rows / entries named in ._kernels)
        self._cf = np.zeros((K.CF_ROWS, n))
        cf = self._cf
        cf[K.CF_K1], cf[K.CF_K2], cf[K.CF_KB], cf[K.CF_LIMIT] = self.k1, self.k2, self.barrier, self.torque_limits
        self.joint_scale = check_per_joint("network joint_scale", self.network.joint_scale, n, positive=False)
        cf[K.CF_LEARN] = self.joint_scale
        self._cs = np.zeros(K.CS_SIZE)
        self._cs[K.CS_DT] = self.dt
        if implementation == "fast":
            self._kernel = K.kernel(self.network.weight_dtype)
            self._kernel_args = (self._cf, self._cs, self._ci, *self.networks.kernel_arrays)
        else:
            self._kernel = None
        self.reset()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_robot(cls, robot: RobotDescription, dt: float, **kwargs: object) -> AdaptiveNeuralController:
        """The controller for ``robot``: its joint, velocity and effort limits as the network
        ranges and the torque clip, the paper's network sizes (3 nodes per dimension) and envelope.

        Keyword arguments override any constructor parameter (e.g. ``gains``, ``torque_limits``
        read from an environment's action space, ``learning=False``).
        """
        defaults: dict[str, object] = {"joint_limits": robot.joint_limits,
                                       "velocity_limits": robot.velocity_limits,
                                       "torque_limits": robot.effort_limits}
        defaults.update(kwargs)
        return cls(dt=dt, **defaults)

    def reset(self) -> None:
        """Start a new episode: weights to zero, the next step defines ``e(0)`` and ``t = 0``."""
        self.networks.reset()
        self._lo: np.ndarray | None = None
        self._hi: np.ndarray | None = None
        self.delta0_: float | None = None
        self.envelope_ = self.envelope
        self._cf[K.CF_E:] = 0.0
        self._cs[K.CS_T0] = self._cs[K.CS_TPREV] = 0.0
        self._ci[K.CI_STEPS] = self._ci[K.CI_HELD] = self._ci[K.CI_VIOLATIONS] = self._ci[K.CI_HASPREV] = 0
        self._ci[K.CI_HEADER:] = 0

    @property
    def learning(self) -> bool:
        """Whether the NN weights adapt (False: held at zero, the paper's "without NN learning")."""
        return bool(self._ci[K.CI_LEARNING])

    @learning.setter
    def learning(self, value: bool) -> None:
        self._ci[K.CI_LEARNING] = bool(value)

    @property
    def anti_windup(self) -> bool:
        """Whether the weights are held in steps with a clipped torque or an envelope violation."""
        return bool(self._ci[K.CI_ANTIWINDUP])

    @anti_windup.setter
    def anti_windup(self, value: bool) -> None:
        self._ci[K.CI_ANTIWINDUP] = bool(value)

    @property
    def n_steps_(self) -> int:
        """Steps this episode."""
        return int(self._ci[K.CI_STEPS])

    @property
    def n_held_(self) -> int:
        """Steps whose weight update was held (anti-windup) this episode."""
        return int(self._ci[K.CI_HELD])

    @property
    def n_violations_(self) -> int:
        """Steps with an envelope violation this episode."""
        return int(self._ci[K.CI_VIOLATIONS])

    @property
    def n_violations_per_joint_(self) -> np.ndarray:
        """Steps with an envelope violation this episode, per joint (a view of the counters)."""
        return self._ci[K.CI_HEADER:K.CI_HEADER + self.n]

    @property
    def n_clipped_per_joint_(self) -> np.ndarray:
        """Clipped torques this episode, per joint (a view of the counters)."""
        return self._ci[K.CI_HEADER + self.n:]

    # ------------------------------------------------------------------ control
    def _start(self, e0: np.ndarray, t: float) -> None:
        envelope = self.envelope
        lo, hi = branch_bounds(e0, envelope.sigma)
        bound = np.where(e0 >= 0, hi, lo)          # |z(0)| must stay below it
        outside = np.abs(e0) >= bound * envelope.delta0
        if np.any(outside):
            if not self.widen_envelope:
                joints = ", ".join(f"joint {i}: e(0) = {e0[i]:+.4g} rad" for i in np.flatnonzero(outside))
                raise InitialErrorError(MESSAGES["initial"].format(joints=joints, delta0=envelope.delta0))
            delta0 = float(np.max(np.abs(e0) / bound) / 0.8)
            envelope = dataclasses.replace(envelope, delta0=delta0)
        self.envelope_ = envelope
        self.delta0_ = envelope.delta0
        self._lo, self._hi = lo, hi
        margin = 1.0 - self.clamp_margin
        cf, cs = self._cf, self._cs
        cf[K.CF_LO], cf[K.CF_HI], cf[K.CF_ZLOW], cf[K.CF_ZHIGH] = lo, hi, -margin * lo, margin * hi
        cs[K.CS_T0] = t
        cs[K.CS_DELTA0], cs[K.CS_DELTAINF], cs[K.CS_A] = envelope.delta0, envelope.delta_inf, envelope.a

    def step(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Joint torques (N·m, shape (n,), clipped to the effort limits) for one observation.

        ``obs`` holds ``qpos, qvel, q_ref, qd_ref, qdd_ref`` (each (n,): rad, rad/s, rad/s^2)
        and ``time`` ((1,), s), like the environments' observations. Updates the NN weights
        (eq. 48) after computing the torque.
        """
        if self._lo is not None and self._kernel is not None:
            # the compiled step takes float64 C-contiguous arrays and checks sizes, NaN/inf and the time itself;
            # anything else (a missing key, another type) goes through the checked path
            try:
                status = self._kernel(K.STEP, obs["qpos"], obs["qvel"], obs["q_ref"], obs["qd_ref"],
                                      obs["qdd_ref"], obs["time"], *self._kernel_args)
            except (KeyError, TypeError, IndexError):
                status = self._checked_step(obs)
        else:
            status = self._checked_step(obs)
        if status:
            if status < 0:
                self._raise(status, obs)
            self.networks.flush()
        return self._cf[K.CF_TORQUE].copy()

    def _checked_step(self, obs: Mapping[str, np.ndarray]) -> int:
        """The step on validated float64 copies of the observation (first step, other inputs, plain path)."""
        values, t = self._reader.read(obs)
        if self._lo is None:
            self._start(values[0] - values[2], t)
        time = np.array([t])
        if self._kernel is not None:
            return self._kernel(K.STEP, *values, time, *self._kernel_args)
        cf, ci = self._cf, self._ci
        violated = K.law_step(*values, time, cf, self._cs, ci)
        if violated < 0:
            return violated
        if self.learning:
            cf[K.CF_COMP:K.CF_COMP + 4] = self.networks.estimate(values[0].copy(), values[1].copy(),
                                                                 cf[K.CF_VD].copy(), cf[K.CF_VDD].copy())
        if K.finish_step(cf, ci, violated, self.learning):
            self.networks.update(cf[K.CF_EVL].copy())                 # eq. (48), Lambda e_v
        return K.OK

    def _raise(self, status: int, obs: Mapping[str, np.ndarray]) -> None:
        """The ControlInputError of a failed compiled step (nothing was changed)."""
        if K.ERR_SHAPE >= status > K.ERR_TIME_SHAPE:
            key = OBS_KEYS[K.ERR_SHAPE - status]
            raise ControlInputError(MESSAGES["shape"].format(key=key, n=self.n, shape=np.shape(obs[key])))
        if status == K.ERR_TIME_SHAPE:
            raise ControlInputError(MESSAGES["time_shape"].format(shape=np.shape(obs["time"])))
        if status == K.ERR_TIME_NONFINITE:
            raise ControlInputError(MESSAGES["nonfinite"].format(key="time"))
        if K.ERR_NONFINITE >= status > K.ERR_BACKWARDS:
            raise ControlInputError(MESSAGES["nonfinite"].format(key=OBS_KEYS[K.ERR_NONFINITE - status]))
        t, prev = float(obs["time"][0]), float(self._cs[K.CS_TPREV])
        if status == K.ERR_BACKWARDS:
            raise ControlInputError(MESSAGES["backwards"].format(t=t, prev=prev))
        if status == K.ERR_DT:
            raise ControlInputError(MESSAGES["dt"].format(step=t - prev, dt=self.dt))
        raise ControlInputError(f"internal: unknown step status {status}")  # pragma: no cover

    @property
    def last_(self) -> ControlStep | None:
        """Diagnostics of the last step (:class:`ControlStep`), or None before the first."""
        if not self._ci[K.CI_STEPS]:
            return None
        cf, cs = self._cf, self._cs
        delta = float(cs[K.CS_DELTA])
        e = cf[K.CF_E].copy()
        z = e / delta
        torque_raw, torque = cf[K.CF_RAW].copy(), cf[K.CF_TORQUE].copy()
        return ControlStep(float(cs[K.CS_TIME]), delta, e, cf[K.CF_PHI].copy(), cf[K.CF_VD].copy(),
                           cf[K.CF_VDD].copy(), cf[K.CF_EV].copy(), cf[K.CF_COMP:K.CF_COMP + 4].copy(), torque_raw,
                           torque, torque != torque_raw, (z <= -self._lo) | (z >= self._hi))

    @property
    def n_clipped_(self) -> int:
        """Clipped (step, joint) torques this episode."""
        return int(self.n_clipped_per_joint_.sum())

    def weight_column_norms(self, network: str = "G") -> np.ndarray:
        """Norms of the columns of a network's weight matrix (Fig. 8b shows ``W_G``), shape (n,)."""
        return self.networks.column_norms(network)

    @property
    def n_weights(self) -> int:
        """Number of NN weights (398,034 for Baxter with the paper's sizes)."""
        return self.networks.n_weights


class ComputedTorqueController:
    """Computed-torque baseline with the nominal (payload-free) rigid-body model.

    ``tau = M0(q) (qdd_ref - kd e_dot - kp e) + b0(q, qd) - g_comp(q)`` (N·m), evaluated by
    ``mujoco.mj_inverse`` on a separate model without the payload (the controller's
    belief); ``b0`` holds Coriolis, centrifugal, gravity and joint damping, ``g_comp`` is the
    robot's built-in gravity compensation (``qfrc_gravcomp``), which the simulator adds by itself.

    Parameters
    ----------
    model : mujoco.MjModel
        The nominal model (for Baxter :func:`envs.robot.baxter_computed_torque` builds it
        without the payload).
    joint_names : sequence of str
        The model's joints driven, in observation order.
    torque_limits : array of shape (n,)
        Effort limits (N·m) for clipping.
    kp, kd : float or array of shape (n,)
        PD gains on the error, 1/s^2 and 1/s (default 100 and 20: critically damped, 10 rad/s).
    """

    def __init__(self, model: mujoco.MjModel, *, joint_names: Sequence[str], torque_limits: np.ndarray,
                 kp: float | np.ndarray = 100.0, kd: float | np.ndarray = 20.0) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in joint_names]
        missing = [name for name, index in zip(joint_names, ids, strict=True) if index < 0]
        if missing:
            raise InvalidInputError(f"the nominal model lacks joints {missing}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.n = len(ids)
        self._qpos_adr = model.jnt_qposadr[ids].copy()
        self._dof_adr = model.jnt_dofadr[ids].copy()
        self.torque_limits = check_per_joint("torque_limits", torque_limits, self.n)
        self.kp = check_per_joint("kp", kp, self.n, positive=False)
        self.kd = check_per_joint("kd", kd, self.n, positive=False)
        self._reader = _ObservationReader(self.n)
        self.n_clipped_per_joint_ = np.zeros(self.n, dtype=int)
        self.last_torque_raw_: np.ndarray | None = None

    def reset(self) -> None:
        """Nothing is learned; resets the counters."""
        self.n_clipped_per_joint_[:] = 0

    @property
    def n_clipped_(self) -> int:
        """Clipped (step, joint) torques since the last reset."""
        return int(self.n_clipped_per_joint_.sum())

    def step(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Joint torques (N·m, shape (n,), clipped) for one observation (as the adaptive controller's)."""
        values, _ = self._reader.read(obs)
        q, qd, q_ref, qd_ref, qdd_ref = values
        d = self.data
        d.qpos[self._qpos_adr] = q
        d.qvel[self._dof_adr] = qd
        d.qacc[self._dof_adr] = qdd_ref - self.kd * (qd - qd_ref) - self.kp * (q - q_ref)
        mujoco.mj_inverse(self.model, d)
        torque_raw = d.qfrc_inverse[self._dof_adr] - d.qfrc_gravcomp[self._dof_adr]
        limit = self.torque_limits
        torque = np.minimum(np.maximum(torque_raw, -limit), limit)
        clipped = torque != torque_raw
        if clipped.any():
            self.n_clipped_per_joint_ += clipped
        self.last_torque_raw_ = torque_raw
        return torque
