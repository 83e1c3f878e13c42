"""Baxter's controllers: the arm as a :class:`~dmp_pipeline.control.robot.RobotDescription`,
our gains for it, and one-call constructors of the controllers of
:mod:`dmp_pipeline.control` (the maths layer knows no robot; this module supplies Baxter).

Gains (the paper gives none; chosen a priori from the closed-loop analysis below, then
checked, unchanged, on payloads 0-2 kg and five seeds; never tuned to one payload):

* Near ``e = 0`` (``sigma = 1``: ``L'(0) = 2``) the law of eq. (36) is a PD loop with
  stiffness ``2 k1 k2 + 4 k_b / delta^2`` (2,500 N·m/rad from the barrier alone at
  ``delta_inf = 0.04`` rad, with ``k_b = 1`` read in radians: our reading of the paper) and
  damping ``k2``. ``k1 = 5`` 1/s gives the position loop a 0.1 s time constant
  (``e_dot = -2 k1 e`` once ``theta_dot = v_d``).
* ``k2`` sets the velocity loop ``M e_v_dot = -k2 e_v``. Baxter's joint inertias along the
  circle (MuJoCo, with armature) are 0.9-3.0 kg·m² on s0-e1, ~0.2 on w0 and w1 and 0.011 on
  w2. ``k2 = 20`` N·m·s/rad on s0-e1 and 2 on w0-w2 give time constants ``I / k2`` of
  45-150 ms (w2: 5.5 ms) and keep the explicit 1 kHz velocity loop well damped on the
  lightest joint (``1 - k2 dt / I = 0.82`` on w2; 20 on the wrist gives 1 - 1.8).
* The learning rates and sigma-modification are :class:`dmp_pipeline.control.NetworkConfig`'s
  defaults (``Gamma_G = Gamma_r = 20``, ``Gamma_M = Gamma_C = 2``, ``rho = 1e-3``): G-hat and
  r-hat act like an integral term ``~2 k1 Gamma |S|^2`` on the position error
  (``|S_G|^2 = 4.6-4.9`` along the circle), so the learned compensation settles within 1-2 s,
  inside the first 4 s period. The M and C inputs are multiplied by ``v_d_dot`` and ``v_d``
  (~1), so they get a tenth of the rate. ``rho`` bounds the weights with a forgetting time
  ``1 / (Gamma rho)`` of 50 s (G, r) and 500 s (M, C), longer than an episode.

These hold in an idealised simulator (torque applied in the same 1 ms step, exact state):
the real arm's series-elastic joints cannot render a 2,500 N·m/rad loop.

Gains designed for the actuation (:func:`baxter_designed_gains`)
----------------------------------------------------------------
:func:`baxter_gains` is the paper's reading (k_b = 1) and stays the default. For a simulator
with realistic actuation (commands latched and delayed, a state delay, a torque lag, friction),
:func:`baxter_designed_gains` designs per-joint ``k1, k2, k_b`` by the procedure of
:mod:`dmp_pipeline.control.gain_design` from Baxter's numbers:

* inertia: per joint the range from the smallest *articulated* inertia ``1 / (M^-1)_ii`` (the
  other joints free: what the joint feels above their bandwidths) to the largest *locked*
  inertia ``M_ii`` (the others held), MuJoCo's mass matrix with the armature, over the paper's
  circle (one lap, every 0.1 s) and the payloads of :data:`DESIGN_PAYLOAD_RANGE` (M is affine in
  the payload mass, so the ends of the range are the extremes). A design on ``M_ii`` alone is
  unstable on the coupled arm (s0 and e0 feel 0.23 and 0.14 kg·m² with the others free against
  1.2-3.5 and 0.7-1.7 held), which :func:`~dmp_pipeline.control.gain_design.closed_loop_poles`
  shows. The design takes no payload: the same gains for every payload and seed.
* damping: the total viscous joint damping (as :class:`envs.robot.actuation.Actuation`'s
  ``viscous_friction``), by default the model's (URDF 0.7 N·m·s/rad); Coulomb friction has no
  linear effect and is not used;
* stiffness cap: the series-elastic springs, :data:`BAXTER_SPRING_STIFFNESS`;
* delay: command delay + state delay + half the command latch period (if slower than the
  control step) + half the control step; the torque lag as given. (Where the latch samples the
  controller's output on its own ticks, as in :mod:`envs.robot.actuation`, the output is held
  once, for the latch period, and the extra half control step is a conservative 0.5 ms.)

The design is then checked on the coupled arm: closed-loop poles and loop-at-a-time margins
(the other six loops closed) with the full mass matrix every 0.5 s of the circle at 0 and 2 kg.
A joint whose coupled margin misses a target is redesigned with that target raised by the
shortfall (up to :data:`COUPLED_ROUNDS` rounds; e.g. s0 and e0 under the "baxter" preset lose
about 1 dB of gain margin to the coupling). :func:`baxter_margins` gives the one-joint margins
of any gains (e.g. today's) under given actuation.

Learning rates (:func:`designed_learning_rates`). Linearised (frozen activations), eq. (48) adds
``g (s + 2 k1) / (s + Gamma rho)`` to each joint's PD
(:func:`~dmp_pipeline.control.gain_design.adaptive_joint_loop`): a stiffness ``g`` at high
frequency, an integral below ``2 k1``. With the default :class:`~dmp_pipeline.control.NetworkConfig`
``g = sum Gamma |S|^2 |u|^2`` reaches 232 N·m/rad along the circle
(:func:`circle_adaptation_gain`): more than the designed wrist stiffness (43-65 N·m/rad under the
"baxter" preset) can carry, while s1 (421 N·m/rad) can. ``Gamma`` of eq. (48) is one matrix for
all joints, so the design keeps the defaults' ``Gamma`` and ``rho`` and gives each joint a factor
``Lambda_i <= 1`` (``NetworkConfig.joint_scale``: the networks learn joint ``i``'s column from
``Lambda_i e_v_i``; the stability argument holds with the Lyapunov function's weight terms divided
by ``Lambda_i``), the largest that keeps the joint's adaptive loop stable with its phase margin at
most :data:`LEARNING_PHASE_MARGIN_COST` below the target and its gain margin at the target. Under
the "baxter" preset: ``Lambda`` = 0.064, 1, 0.042, 0.23, 0.030, 0.014, 0.027 (s0..w2).

What keeps the M and C weights bounded under sensor noise: their inputs ``v_d_dot`` and ``v_d``
carry the measured velocity's noise, as ``e_v`` does, so eq. (48)'s product has a non-zero mean
(``E[v_d_dot e_v] ~ -2 k1 sigma_v^2``) and the weights drift; with the default ``rho = 1e-3`` (a
500 s forgetting time) the drift built up over 60 s of the circle under the "baxter" preset (M and
C norms 0.6 -> 2.5 and 0.4 -> 1.1, s1 leaving the band after ~45 s). The design gives M and C the
forgetting time :data:`NOISY_NETWORK_FORGETTING_S` (``rho = 1 / (Gamma 5 s)``): the sigma-modification
then bounds the drift (norms 0.14 and 0.12 after 60 s, errors steady; README, "Actuation").
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from dmp_pipeline.control import (
    AdaptiveNeuralController,
    ComputedTorqueController,
    ControllerGains,
    NetworkConfig,
    RobotDescription,
)
from dmp_pipeline.control.controller import ACCELERATION_PER_VELOCITY
from dmp_pipeline.control.gain_design import (
    DesignTargets,
    GainDesign,
    JointDesign,
    LoopMargins,
    adaptation_gain,
    closed_loop_poles,
    design_joint,
    joint_learning_scales,
    linearised_pd,
    loop_at_a_time_margins,
    loop_delay,
    loop_margins,
)
from dmp_pipeline.control.rbf import input_blocks
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_number, check_per_joint

from .baxter import ARM_JOINTS, JOINT_NAMES, BaxterConfig, build_model

#: Our k2 for Baxter's left arm (N·m·s/rad): shoulder and elbow joints, then the wrist.
BAXTER_K2 = (20.0, 20.0, 20.0, 20.0, 2.0, 2.0, 2.0)
#: The controllers :func:`make_controller` builds by name.
CONTROLLERS = ("rbfnn", "no-nn", "computed-torque")
#: Stiffness (N·m/rad) of Baxter's series-elastic springs, s0..w2: 843 on s0-e1, 250 on w0-w2
#: (rpiRobotics/baxter-arm-dynamic-model, subfunctions/defineBaxterSingleArmFlex.m, which gives no
#: primary source). The designed position stiffness stays below a fraction of it.
BAXTER_SPRING_STIFFNESS = (843.0, 843.0, 843.0, 843.0, 250.0, 250.0, 250.0)
#: Payloads (kg) whose inertias :func:`baxter_designed_gains` covers: the range the project runs
#: (tests and benchmarks use 0-2 kg; s1's 50 N·m effort limit is reached near 2 kg on the circle).
DESIGN_PAYLOAD_RANGE = (0.0, 2.0)
#: Poses of the inertia range: the circle's joint reference, one 4 s lap every 0.1 s.
DESIGN_POSE_INTERVAL = 0.1
#: Poses of the coupled check (every 0.5 s of the lap, at both ends of the payload range).
CHECK_POSE_INTERVAL = 0.5
#: Default bound on the crossover: the sampling rate ``2 pi / h`` (rad/s, ``h`` the longer of the
#: command period and the control step) over this factor, so that the half-period stand-in for
#: the hold stays accurate (assumption: a rule of thumb; digital-control texts advise sampling
#: at 10-40 times the closed-loop bandwidth).
SAMPLES_PER_CROSSOVER = 20.0


def baxter_description(config: BaxterConfig | None = None) -> RobotDescription:
    """Baxter's left arm: joint names, limits and effort limits (``config``'s s1 limit)."""
    config = config or BaxterConfig()
    return RobotDescription(
        joint_names=tuple(JOINT_NAMES),
        joint_limits=np.array([[j.lower, j.upper] for j in ARM_JOINTS]),
        velocity_limits=np.array([j.velocity for j in ARM_JOINTS]),
        effort_limits=np.array(config.effort_limits),
        name="baxter-left",
    )


def baxter_gains() -> ControllerGains:
    """Our gains for Baxter's left arm (see the module docstring for the procedure): the paper's
    reading (``k_b = 1``), for the idealised simulator. For realistic actuation (delays, a torque
    lag), :func:`baxter_designed_gains` designs gains with stated margins; these ones have
    little margin even without it (:func:`baxter_margins`)."""
    return ControllerGains(k1=5.0, k2=BAXTER_K2)


def baxter_controller(dt: float = 0.001, **options: Any) -> AdaptiveNeuralController:
    """The adaptive neural controller for Baxter's left arm at control step ``dt`` (s): the
    paper's network sizes (3 nodes per dimension, N = 2187) and envelope, :func:`baxter_gains`.

    ``options`` override any :class:`~dmp_pipeline.control.AdaptiveNeuralController`
    parameter (e.g. ``torque_limits`` from an environment's action space, ``learning=False``).
    """
    options.setdefault("gains", baxter_gains())
    return AdaptiveNeuralController.from_robot(baxter_description(), dt, **options)


def baxter_computed_torque(dt: float = 0.001, config: BaxterConfig | None = None,
                           **options: Any) -> ComputedTorqueController:
    """The computed-torque baseline on the payload-free Baxter model (``config``: the
    environment's :class:`~envs.robot.BaxterConfig`, whose payload is set to 0)."""
    base = config if config is not None else BaxterConfig()
    # payload-free, and the robot's own gravity compensation taken as exact (a model does not know
    # its own error); the joint damping and friction are the environment's
    nominal = dataclasses.replace(base, payload_mass=0.0, timestep=dt, gravity_compensation_scale=1.0)
    options.setdefault("torque_limits", np.array(nominal.effort_limits))
    return ComputedTorqueController(build_model(nominal), joint_names=JOINT_NAMES, **options)


#: The gain choices :func:`make_controller` takes by name.
GAIN_CHOICES = ("auto", "paper", "designed")


def make_controller(name: str, *, dt: float = 0.001, torque_limits: np.ndarray | None = None,
                    config: BaxterConfig | None = None, gains: str | ControllerGains = "auto",
                    actuation: Any = None,
                    **options: Any) -> AdaptiveNeuralController | ComputedTorqueController:
    """One of :data:`CONTROLLERS` for Baxter's left arm.

    ``"rbfnn"``: :func:`baxter_controller`; ``"no-nn"``: the same with ``learning=False``;
    ``"computed-torque"``: :func:`baxter_computed_torque` (``config`` is the environment's
    :class:`~envs.robot.BaxterConfig`). ``options`` go to the constructor.

    ``gains`` (rbfnn, no-nn): a :class:`ControllerGains`, or one of :data:`GAIN_CHOICES`:
    ``"paper"`` :func:`baxter_gains`; ``"designed"`` :func:`baxter_designed_gains` for
    ``actuation`` (an :class:`envs.robot.actuation.Actuation`, None for ideal; see
    :func:`actuation_arguments`) and ``config``'s armature and damping; ``"auto"`` (default) the
    paper's under ideal actuation (None, or ``actuation.is_ideal``), designed otherwise.
    The computed-torque baseline ignores both.
    """
    if name not in CONTROLLERS:
        raise InvalidInputError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if torque_limits is not None:
        options["torque_limits"] = np.asarray(torque_limits, dtype=float)
    if name == "computed-torque":
        return baxter_computed_torque(dt, config, **options)
    chosen = _choose_gains(gains, actuation, dt, config)
    if isinstance(chosen, BaxterGainDesign):
        options["gains"] = chosen.gains
        if chosen.network is not None:
            options.setdefault("network", chosen.network)
    else:
        options["gains"] = chosen
    if name == "no-nn":
        options["learning"] = False
    return baxter_controller(dt, **options)


def _choose_gains(gains: str | ControllerGains, actuation: Any, dt: float,
                  config: BaxterConfig | None) -> ControllerGains | BaxterGainDesign:
    """The paper's gains, given ones, or a whole design (gains and learning rates)."""
    if isinstance(gains, ControllerGains):
        return gains
    if gains not in GAIN_CHOICES:
        raise InvalidInputError(f"gains must be one of {', '.join(GAIN_CHOICES)} or ControllerGains, "
                                f"got {gains!r}")
    ideal = actuation is None or bool(getattr(actuation, "is_ideal", False))
    if gains == "paper" or (gains == "auto" and ideal):
        return baxter_gains()
    if actuation is None:
        arguments: dict[str, Any] = {"command_delay_s": 0.0, "state_delay_s": 0.0, "command_period_s": None,
                                     "torque_lag_s": 0.0, "control_dt": dt}
    else:
        arguments = actuation_arguments(actuation, dt)
        if config is not None:
            # the environment's own damping (its damping= argument wins over the preset's friction)
            arguments["viscous_friction"] = None
    return baxter_designed_gains(**arguments, config=config)


@functools.lru_cache(maxsize=4)
def _mass_matrices(armature: tuple[float, ...], interval: float,
                   payloads: tuple[float, ...]) -> tuple[np.ndarray, ...]:
    """Arm mass matrices (7, 7) in kg·m² along one lap of the circle every ``interval`` s, for each
    payload (kg): ``len(payloads) x poses`` matrices (read-only)."""
    from envs.tasks.track import CIRCLE_PERIOD, circle_reference  # envs.tasks imports this package

    matrices = []
    for payload in payloads:
        model = build_model(BaxterConfig(payload_mass=payload, armature=armature))
        data = mujoco.MjData(model)
        reference = circle_reference(model, CIRCLE_PERIOD)
        stride = max(int(round(interval / float(reference.t[1] - reference.t[0]))), 1)
        full = np.zeros((model.nv, model.nv))
        dof = np.array([model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
                        for name in JOINT_NAMES])
        qpos = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
                         for name in JOINT_NAMES])
        for q in reference.q[:-1:stride]:
            data.qpos[qpos] = q
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, full)
            matrix = full[np.ix_(dof, dof)].copy()
            matrix.setflags(write=False)
            matrices.append(matrix)
    return tuple(matrices)


def baxter_inertia_range(config: BaxterConfig | None = None) -> np.ndarray:
    """Per-joint inertia range (7, 2) in kg·m², s0..w2: the smallest articulated inertia
    ``1 / (M^-1)_ii`` and the largest locked inertia ``M_ii`` (MuJoCo's mass matrix with
    ``config``'s armature; its payload is ignored) along the circle, over :data:`DESIGN_PAYLOAD_RANGE`."""
    config = config or BaxterConfig()
    armature = tuple(check_per_joint("armature", config.armature, len(JOINT_NAMES), positive=False).tolist())
    matrices = _mass_matrices(armature, DESIGN_POSE_INTERVAL, DESIGN_PAYLOAD_RANGE)
    locked = np.array([np.diag(m) for m in matrices])
    free = np.array([1.0 / np.diag(np.linalg.inv(m)) for m in matrices])
    return np.column_stack([free.min(axis=0), locked.max(axis=0)])


def _actuation(command_delay_s: float, state_delay_s: float, command_period_s: float | None,
               torque_lag_s: float, control_dt: float) -> tuple[float, float]:
    """``(T, T_a)`` in s: the lumped loop delay and the torque lag (see the module docstring)."""
    control_dt = check_number("control_dt", control_dt, minimum=0.0, strict_minimum=True, unit="s")
    period = 0.0 if command_period_s is None else check_number("command_period_s", command_period_s,
                                                                minimum=0.0, unit="s")
    latch = period if period > control_dt else 0.0          # a latch at the control rate adds no hold
    delay = loop_delay(command_delay_s, state_delay_s, latch, control_dt)
    lag = check_number("torque_lag_s", torque_lag_s, minimum=0.0, unit="s")
    return delay, lag


def _damping(config: BaxterConfig, viscous_friction: float | Sequence[float] | None) -> np.ndarray:
    """Total viscous joint damping (7,) in N·m·s/rad: ``viscous_friction`` or the model's."""
    value = config.damping if viscous_friction is None else viscous_friction
    return check_per_joint("viscous_friction", value, len(JOINT_NAMES), positive=False)


@dataclass(frozen=True)
class BaxterGainDesign:
    """Gains designed for Baxter's left arm under a given actuation (:func:`baxter_designed_gains`).

    Attributes
    ----------
    gains : ControllerGains
        Per-joint ``k1`` (1/s), ``k2`` (N·m·s/rad) and ``barrier`` ``k_b`` (N·m·rad), s0..w2.
    design : GainDesign
        The per-joint design report (inertia ranges, Kp, Kd, margins; ``design.summary()``).
    coupled_margins : tuple of LoopMargins, or None
        Per joint, the loop-at-a-time margins on the coupled arm (full mass matrix, the other
        loops closed) with the smallest phase margin over the checked poses; None if not checked.
    max_pole_real : float or None
        The largest real part (1/s) of the coupled closed-loop poles over the checked poses
        (< 0: stable; delay by a Pade approximant); None if not checked.
    network : NetworkConfig or None
        The networks' learning rates for these gains: the default :class:`NetworkConfig` with the
        per-joint factors ``learning_scale`` (:func:`designed_learning_rates`).
    learning_scale : tuple of 7 floats, or None
        Those per-joint factors ``Lambda`` (<= 1), s0..w2.
    adaptation_gain : float or None
        The default rates' largest linearised adaptation gain ``g`` along the circle (N·m/rad).
    """

    gains: ControllerGains
    design: GainDesign
    coupled_margins: tuple[LoopMargins, ...] | None
    max_pole_real: float | None
    network: NetworkConfig | None = None
    learning_scale: tuple[float, ...] | None = None
    adaptation_gain: float | None = None

    def summary(self) -> str:
        """The design's table, then the coupled check."""
        lines = [self.design.summary()]
        if self.learning_scale is not None:
            lines.append("learning: per-joint factors Lambda " + ", ".join(f"{x:.3g}" for x in self.learning_scale)
                         + f" on the default rates (adaptation gain {self.adaptation_gain:.0f} N·m/rad along the "
                         f"circle; the phase margin may fall {LEARNING_PHASE_MARGIN_COST:g} deg below the target)")
        if self.coupled_margins is not None:
            lines.append("coupled arm (loop at a time, worst pose): PM "
                         + ", ".join(f"{m.phase_margin:.1f}" for m in self.coupled_margins) + " deg; GM "
                         + ", ".join(f"{m.gain_margin:.1f}" for m in self.coupled_margins)
                         + f" dB; slowest closed-loop pole Re = {self.max_pole_real:.3g} 1/s")
        return "\n".join(lines)


def _coupled_check(kp: np.ndarray, kd: np.ndarray, damping: np.ndarray, delay: float, lag: float,
                   armature: tuple[float, ...]) -> tuple[tuple[LoopMargins, ...], float]:
    matrices = _mass_matrices(armature, CHECK_POSE_INTERVAL, DESIGN_PAYLOAD_RANGE)
    worst: list[LoopMargins | None] = [None] * len(JOINT_NAMES)
    max_real = -np.inf
    for matrix in matrices:
        max_real = max(max_real, float(closed_loop_poles(matrix, damping, kp, kd, delay, lag).real.max()))
        for i, margins in enumerate(loop_at_a_time_margins(matrix, damping, kp, kd, delay, lag)):
            current = worst[i]
            if current is None or margins.phase_margin < current.phase_margin:
                worst[i] = margins
    return tuple(m for m in worst if m is not None), max_real


#: Rounds of the coupled refinement of :func:`baxter_designed_gains`.
COUPLED_ROUNDS = 4


@functools.lru_cache(maxsize=16)
def _designed(delay: float, lag: float, damping: tuple[float, ...], armature: tuple[float, ...],
              targets: DesignTargets, check_coupling: bool) -> BaxterGainDesign:
    inertia = baxter_inertia_range(BaxterConfig(armature=armature))
    names = [name.removeprefix("left_") for name in JOINT_NAMES]
    per_joint = [targets] * len(JOINT_NAMES)       # the targets each joint is designed to
    coupled, max_real = None, None
    designed: dict[tuple[int, DesignTargets], JointDesign] = {}

    def joint(i: int) -> JointDesign:
        key = (i, per_joint[i])
        if key not in designed:
            designed[key] = design_joint(tuple(inertia[i]), damping[i], delay, lag,
                                         stiffness_cap=BAXTER_SPRING_STIFFNESS[i], targets=per_joint[i],
                                         name=names[i])
        return designed[key]

    for _ in range(COUPLED_ROUNDS):
        joints = tuple(joint(i) for i in range(len(JOINT_NAMES)))
        design = GainDesign(joints=joints, delay=delay, lag=lag, targets=targets)
        if not check_coupling:
            break
        kp = np.array([j.kp for j in joints])
        coupled, max_real = _coupled_check(kp, np.array(design.k2), np.array(damping), delay, lag, armature)
        short = [(targets.phase_margin - m.phase_margin, targets.gain_margin - m.gain_margin) for m in coupled]
        if all(pm <= 0 and gm <= 0 for pm, gm in short):
            break
        # a joint the coupling costs margin is redesigned to a stricter target, by the shortfall
        per_joint = [t if pm <= 0 and gm <= 0 else dataclasses.replace(
            t, phase_margin=min(t.phase_margin + max(pm, 0.0) + 0.5, 85.0),
            gain_margin=t.gain_margin + max(gm, 0.0) + 0.25) for t, (pm, gm) in zip(per_joint, short, strict=True)]
    gains = design.controller_gains()
    network, scale, adaptation = designed_learning_rates(gains, design, inertia, damping, delay, lag, targets)
    return BaxterGainDesign(gains=gains, design=design, coupled_margins=coupled, max_pole_real=max_real,
                            network=network, learning_scale=scale, adaptation_gain=adaptation)


#: Phase margin (deg) the learning may cost below the PD design's target (assumption: 5 deg).
LEARNING_PHASE_MARGIN_COST = 5.0
#: Forgetting time ``1 / (Gamma rho)`` (s) of the M and C networks under designed gains (assumption:
#: about one period of the 4 s circle, long enough to keep what a period teaches, short enough that
#: the drift the velocity noise drives through v_d_dot and v_d cannot build up over an episode).
NOISY_NETWORK_FORGETTING_S = 5.0
#: Spacing (s) of the circle samples at which the adaptation gain is evaluated.
ADAPTATION_SAMPLE_INTERVAL = 0.02


@functools.lru_cache(maxsize=1)
def circle_adaptation_gain() -> float:
    """The largest linearised adaptation gain ``g`` (N·m/rad) of the default :class:`NetworkConfig`
    along one lap of the circle reference (on the reference: ``v_d = theta_d_dot``,
    ``v_d_dot = theta_d_ddot``), :func:`~dmp_pipeline.control.gain_design.adaptation_gain`."""
    from envs.tasks.track import CIRCLE_PERIOD, circle_reference  # envs.tasks imports this package

    description = baxter_description()
    model = build_model(BaxterConfig())
    reference = circle_reference(model, CIRCLE_PERIOD)
    stride = max(int(round(ADAPTATION_SAMPLE_INTERVAL / float(reference.t[1] - reference.t[0]))), 1)
    config = NetworkConfig()
    blocks = input_blocks(description.joint_limits, description.velocity_limits,
                          ACCELERATION_PER_VELOCITY * description.velocity_limits, config.nodes, config.width)
    q, qd, qdd = reference.q[::stride], reference.qd[::stride], reference.qdd[::stride]
    return float(adaptation_gain(blocks, config, q, qd, qd, qdd).max())


def designed_learning_rates(gains: ControllerGains, design: GainDesign, inertia: np.ndarray,
                            damping: Sequence[float], delay: float, lag: float,
                            targets: DesignTargets) -> tuple[NetworkConfig, tuple[float, ...], float]:
    """Learning rates for designed gains: the default :class:`NetworkConfig` (its ``Gamma`` and
    ``rho``) with per-joint factors ``joint_scale`` (``Lambda``), each the largest <= 1 that keeps
    the joint's linearised adaptive loop
    (:func:`~dmp_pipeline.control.gain_design.adaptive_joint_loop`, the circle's largest
    adaptation gain :func:`circle_adaptation_gain`, the smallest leak ``Gamma rho``) stable, within
    :data:`LEARNING_PHASE_MARGIN_COST` of the phase-margin target and at the gain-margin target,
    at 9 inertias of its range (:func:`~dmp_pipeline.control.gain_design.joint_learning_scales`).
    Returns ``(config, Lambda, adaptation gain)``.

    Why: the adaptation adds a stiffness ``g`` (~230 N·m/rad with the default rates) that a joint
    designed to its margins (the wrist: 43-65 N·m/rad under the "baxter" preset) cannot carry,
    while s1 (421 N·m/rad) can; one common factor would slow every joint to the wrist's pace.
    """
    config = NetworkConfig()
    adaptation = circle_adaptation_gain()
    leak = min(config.gamma(name) * config.rho(name) for name in ("M", "C", "G", "r"))
    kp, kd = linearised_pd(gains, len(JOINT_NAMES), targets.delta)
    k1 = check_per_joint("k1", gains.k1, len(JOINT_NAMES))
    inertias = [np.geomspace(low, high, 9) for low, high in inertia]
    scales = joint_learning_scales(inertias, damping, kp, kd, k1, adaptation, leak, delay, lag,
                                   phase_margin=targets.phase_margin - LEARNING_PHASE_MARGIN_COST,
                                   gain_margin=targets.gain_margin)
    scales = tuple(float(f"{x:.3g}") for x in scales)
    # M and C learn from v_d_dot and v_d, which carry the measured velocity's noise as e_v does:
    # E[v_d_dot e_v] ~ -2 k1 sigma_v^2 != 0, a drift that rho = 1e-3 (500 s) lets accumulate
    leak = {f"rho_{name.lower()}": 1.0 / (config.gamma(name) * NOISY_NETWORK_FORGETTING_S) for name in ("M", "C")}
    return dataclasses.replace(config, joint_scale=scales, **leak), scales, adaptation


def baxter_designed_gains(command_delay_s: float, state_delay_s: float, command_period_s: float | None,
                          torque_lag_s: float, control_dt: float = 0.001, *,
                          viscous_friction: float | Sequence[float] | None = None,
                          targets: DesignTargets | None = None,
                          config: BaxterConfig | None = None, check_coupling: bool = True) -> BaxterGainDesign:
    """Per-joint gains for Baxter's left arm designed for the given actuation (module docstring).

    Parameters
    ----------
    command_delay_s, state_delay_s : float
        Transport delay of the torque command and of the measured state (s).
    command_period_s : float or None
        Period (s) at which commands are latched and held; ``None`` (or a period no longer than
        ``control_dt``) for commands applied at the control rate.
    torque_lag_s : float
        Time constant (s) of the first-order torque lag.
    control_dt : float, default 0.001
        Control step (s): half of it counts as delay (the controller's own hold).
    viscous_friction : None, float or 7 floats
        Total viscous joint damping (N·m·s/rad), s0..w2, as the actuation sets it
        (:class:`envs.robot.actuation.Actuation`); None: ``config``'s damping (the URDF's 0.7).
    targets : DesignTargets, optional
        Margins, stiffness fraction, barrier split. Default :class:`DesignTargets` (PM >= 45 deg,
        GM >= 6 dB, Kp <= half the spring, equal split) with the crossover below the sampling
        rate over :data:`SAMPLES_PER_CROSSOVER`.
    config : BaxterConfig, optional
        Armature and joint damping of the model (its payload is *not* used).
    check_coupling : bool, default True
        Also check the gains on the coupled arm (poles and loop-at-a-time margins with the full
        mass matrix every 0.5 s of the circle at 0 and 2 kg) and redesign a joint that misses a
        target there (module docstring); a few seconds. False: the one-joint design only.

    Returns
    -------
    BaxterGainDesign
        ``.gains`` (a :class:`ControllerGains`), ``.design`` (the report, ``.summary()``) and the
        coupled check. Results are cached per argument set.
    """
    config = config or BaxterConfig()
    delay, lag = _actuation(command_delay_s, state_delay_s, command_period_s, torque_lag_s, control_dt)
    damping = tuple(_damping(config, viscous_friction).tolist())
    armature = tuple(check_per_joint("armature", config.armature, len(JOINT_NAMES), positive=False).tolist())
    if targets is None:
        hold = max(float(command_period_s or 0.0), float(control_dt))
        targets = DesignTargets(max_crossover=2.0 * np.pi / (SAMPLES_PER_CROSSOVER * hold))
    return _designed(delay, lag, damping, armature, targets, bool(check_coupling))


def baxter_margins(gains: ControllerGains, command_delay_s: float, state_delay_s: float,
                   command_period_s: float | None, torque_lag_s: float, control_dt: float = 0.001, *,
                   viscous_friction: float | Sequence[float] | None = None, delta: float = 0.04,
                   config: BaxterConfig | None = None) -> tuple[LoopMargins, ...]:
    """Per-joint margins of ``gains`` on Baxter's left arm, linearised (eq. 1 of
    :mod:`dmp_pipeline.control.gain_design` at envelope width ``delta`` rad), under the actuation
    of :func:`baxter_designed_gains` (same arguments), one joint at a time over its inertia range
    (:func:`baxter_inertia_range`, 33 log-spaced inertias).

    Each joint's :class:`LoopMargins` holds the worst case of the range: the smallest phase
    margin with its crossover, the smallest gain margin with its phase crossover, the smallest
    delay margin. E.g. ``baxter_margins(baxter_gains(), 0, 0, None, 0)``: ideal actuation (the
    controller's half-step hold only).
    """
    config = config or BaxterConfig()
    delay, lag = _actuation(command_delay_s, state_delay_s, command_period_s, torque_lag_s, control_dt)
    damping = _damping(config, viscous_friction)
    kp, kd = linearised_pd(gains, len(JOINT_NAMES), delta)
    result = []
    for i, (low, high) in enumerate(baxter_inertia_range(config)):
        margins = [loop_margins(float(inertia), float(damping[i]), float(kp[i]), float(kd[i]), delay, lag)
                   for inertia in np.geomspace(low, high, 33)]
        by_phase = min(margins, key=lambda m: m.phase_margin)
        by_gain = min(margins, key=lambda m: m.gain_margin)
        result.append(LoopMargins(phase_margin=by_phase.phase_margin, crossover=by_phase.crossover,
                                  gain_margin=by_gain.gain_margin, phase_crossover=by_gain.phase_crossover,
                                  delay_margin=min(m.delay_margin for m in margins)))
    return tuple(result)


def actuation_arguments(actuation: Any, control_dt: float = 0.001) -> dict[str, Any]:
    """The arguments of :func:`baxter_designed_gains` and :func:`baxter_margins` for an
    :class:`envs.robot.actuation.Actuation` (any object with its ``command_rate_hz``,
    ``command_delay_s``, ``state_delay_s``, ``torque_lag_s`` and ``viscous_friction``): the delays
    rounded to whole control steps, as the actuation model applies them.

    ``baxter_designed_gains(**actuation_arguments(BAXTER))`` designs for the "baxter" preset.
    """
    control_dt = check_number("control_dt", control_dt, minimum=0.0, strict_minimum=True, unit="s")

    def steps(value: float) -> float:
        return round(float(value) / control_dt) * control_dt

    rate = actuation.command_rate_hz
    period = None if rate is None else max(round(1.0 / (float(rate) * control_dt)), 1) * control_dt
    return {"command_delay_s": steps(actuation.command_delay_s), "state_delay_s": steps(actuation.state_delay_s),
            "command_period_s": period, "torque_lag_s": float(actuation.torque_lag_s), "control_dt": control_dt,
            "viscous_friction": actuation.viscous_friction}
