"""How commands reach Baxter's joints and how its state comes back: the actuation model.

The bare environments are *ideal*: the torque an agent sends is applied in the same 1 ms
physics step, the observation is the exact simulated state, and the only dissipation is the
URDF's 0.7 N·m·s/rad. The real arm differs in ways that decide which gains work (issue 13).
:class:`Actuation` describes those differences; :class:`ActuationModel` applies them, one
control step (one physics step, 1 ms) at a time.

Command path, in order (every part off in ``"ideal"``):

1. **Command rate** (zero-order hold): the robot takes a new command every
   ``1 / command_rate_hz`` s; an action sent between two ticks is ignored (the SDK latches the
   last joint command until the next one).
2. **Command delay**: a latched command acts ``command_delay_s`` later.
3. **Torque response**: first-order lag ``tau_dot = (tau_cmd - tau) / torque_lag_s``,
   discretised exactly over a step (``tau += (1 - exp(-dt / T)) (tau_cmd - tau)``).
4. The joint's motor then clamps to its effort limit (MuJoCo ``ctrlrange``), as today.

Joint and model differences (applied to the MuJoCo model when the environment is built):
viscous friction (``viscous_friction``, the total joint damping), Coulomb friction
(``coulomb_friction``, MuJoCo ``frictionloss``) and an error of the built-in gravity
compensation (``gravity_compensation_error``: the robot compensates ``1 - error`` of its
links' gravity).

State path: the observation's ``qpos`` and ``qvel`` are ``state_delay_s`` old, ``qpos`` is
quantised to ``encoder_resolution_rad`` (plus optional white noise ``position_noise_std``),
``qvel`` gets white noise ``velocity_noise_std``. The noise has its own random stream, seeded
from the environment's seed without drawing from the environment's own stream, so a task's
randomisation is the same under every actuation. The rest of the observation (reference,
time, task) is exact.

Delays are whole control steps: a delay is rounded to the nearest multiple of the control
step (1 ms), the command period too. The series-elastic springs are not simulated (their
stiffness bounds the gains instead: :func:`envs.robot.controllers.baxter_designed_gains`),
nor is the 0.2 s command timeout (the environment gets a command every step).

Preset ``"baxter"``: every number names its source (``../shared/reference/baxter.md``, which
cites Rethink's SDK wiki and the rpiRobotics/baxter-arm-dynamic-model repository) or says
"assumption"; see :data:`PRESETS` and the README's "Actuation" section.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_number, check_per_joint

N_JOINTS = 7
#: Sensor-noise draws are made for this many control steps at a time.
NOISE_BLOCK = 1024


class ActuationError(InvalidInputError):
    """An actuation preset name or parameter is invalid."""


@dataclass(frozen=True)
class Actuation:
    """Parameters of the actuation model (module docstring); the defaults are "ideal".

    Parameters
    ----------
    name : str
        A label for reports ("ideal", "baxter", "custom").
    command_rate_hz : float or None
        Rate at which the robot takes a new command (Hz); None: every control step.
    command_delay_s, state_delay_s : float
        Delay (s) of the command path (latched command to motor) and of the state path
        (joint sensors to observation); rounded to whole control steps.
    torque_lag_s : float
        Time constant (s) of the first-order torque response; 0: immediate.
    viscous_friction : None, float or 7 floats
        Total viscous joint damping (N·m·s/rad), s0..w2; None keeps the environment's.
    coulomb_friction : None, float or 7 floats
        Coulomb joint friction (N·m, MuJoCo ``frictionloss``), s0..w2; None keeps the environment's.
    gravity_compensation_error : float
        Relative error of the built-in gravity compensation of the arm's links, in [-1, 1]
        (0.05: 95 % of their gravity is compensated).
    encoder_resolution_rad : float
        Quantisation step of the measured joint positions (rad); 0: exact.
    position_noise_std, velocity_noise_std : float
        Standard deviation of white noise on the measured positions (rad) and velocities (rad/s).
    """

    name: str = "custom"
    command_rate_hz: float | None = None
    command_delay_s: float = 0.0
    state_delay_s: float = 0.0
    torque_lag_s: float = 0.0
    viscous_friction: float | tuple[float, ...] | None = None
    coulomb_friction: float | tuple[float, ...] | None = None
    gravity_compensation_error: float = 0.0
    encoder_resolution_rad: float = 0.0
    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ActuationError(f"actuation name must be a non-empty string, got {self.name!r}")
        if self.command_rate_hz is not None:
            check_number("actuation command_rate_hz", self.command_rate_hz, minimum=0.0,
                         strict_minimum=True, unit="Hz", error=ActuationError)
        for key in ("command_delay_s", "state_delay_s", "torque_lag_s", "encoder_resolution_rad",
                    "position_noise_std", "velocity_noise_std"):
            check_number(f"actuation {key}", getattr(self, key), minimum=0.0, error=ActuationError)
        check_number("actuation gravity_compensation_error", self.gravity_compensation_error,
                     minimum=-1.0, maximum=1.0, error=ActuationError)
        for key in ("viscous_friction", "coulomb_friction"):
            value = getattr(self, key)
            if value is not None:
                values = check_per_joint(f"actuation {key}", value, N_JOINTS, positive=False, error=ActuationError)
                object.__setattr__(self, key, tuple(values.tolist()))

    @property
    def is_ideal(self) -> bool:
        """True if nothing differs from the ideal actuation (the model is then not used at all)."""
        return self.steps_differ_from_ideal() is False and self.viscous_friction is None and \
            self.coulomb_friction is None and self.gravity_compensation_error == 0.0

    def steps_differ_from_ideal(self) -> bool:
        """True if the command or state path does anything per step (rate, delay, lag, sensors)."""
        return bool(self.command_rate_hz is not None or self.command_delay_s or self.state_delay_s
                    or self.torque_lag_s or self.encoder_resolution_rad or self.position_noise_std
                    or self.velocity_noise_std)

    def alters_observation(self) -> bool:
        """True if the observed ``qpos`` / ``qvel`` differ from the state (delay, quantisation, noise)."""
        return bool(self.state_delay_s or self.encoder_resolution_rad or self.position_noise_std
                    or self.velocity_noise_std)

    def as_dict(self) -> dict[str, Any]:
        """The parameters as plain values (JSON-ready)."""
        return dataclasses.asdict(self)

    def hold_steps(self, control_dt: float) -> int:
        """Control steps per command (>= 1)."""
        if self.command_rate_hz is None:
            return 1
        return max(1, int(round(1.0 / (self.command_rate_hz * control_dt))))

    @staticmethod
    def delay_steps(delay_s: float, control_dt: float) -> int:
        """A delay in whole control steps (nearest)."""
        return int(round(delay_s / control_dt))


#: The ideal actuation of the bare environments (today's behaviour, bit for bit).
IDEAL = Actuation(name="ideal")

#: Baxter as the sources we found describe it (``../shared/reference/baxter.md``).
BAXTER = Actuation(
    name="baxter",
    # Rethink SDK wiki "Arm Control Overview": 100 Hz default, up to ~800 Hz reliably. 500 Hz is
    # our assumption of a torque-control client running well inside that range.
    command_rate_hz=500.0,
    # same page: ~1.6 ms over ROS + 1 ms to the motor controller + 1 ms to the joint board
    # (3.6 ms; rounded to 4 whole 1 ms steps)
    command_delay_s=0.0036,
    # same page: the state is read back in ~1 ms
    state_delay_s=0.001,
    # assumption: the torque loop's bandwidth is not published; 5 ms (32 Hz) for the
    # series-elastic actuator's inner torque loop
    torque_lag_s=0.005,
    # rpiRobotics/baxter-arm-dynamic-model README: 7 (s1), 5 (e1), 3 (w1) N·m·s/rad, called toy
    # numbers there; the other joints keep the URDF's 0.7 (assumption)
    viscous_friction=(0.7, 7.0, 0.7, 5.0, 0.7, 3.0, 0.7),
    # assumption: no measured Coulomb friction found; 0.5 N·m on the large joints, 0.2 on the wrist
    coulomb_friction=(0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2),
    # assumption: the robot's model of its own links is 5 % off
    gravity_compensation_error=0.05,
    # assumption (baxter.md: not found): 14-bit absolute encoders, 2 pi / 2**14 = 0.38 mrad
    encoder_resolution_rad=2.0 * math.pi / 2**14,
    # assumption: velocity noise after the robot's own filtering, 0.01 rad/s
    velocity_noise_std=0.01,
)

#: Presets by name.
PRESETS: dict[str, Actuation] = {"ideal": IDEAL, "baxter": BAXTER}


def resolve_actuation(value: str | Actuation | Mapping[str, Any] | None) -> Actuation:
    """An :class:`Actuation` from a preset name, an instance, or a mapping.

    A mapping may name a ``preset`` to start from (default "ideal") and override any field,
    e.g. ``{"preset": "baxter", "command_delay_s": 0.002}``; unknown keys are refused.
    """
    if value is None:
        return IDEAL
    if isinstance(value, Actuation):
        return value
    if isinstance(value, str):
        if value not in PRESETS:
            raise ActuationError(f"unknown actuation {value!r}; presets: {', '.join(PRESETS)} "
                                 f"(or a dict of Actuation parameters)")
        return PRESETS[value]
    if isinstance(value, Mapping):
        fields = {f.name for f in dataclasses.fields(Actuation)}
        overrides = dict(value)
        preset = overrides.pop("preset", "ideal")
        unknown = sorted(str(key) for key in overrides if key not in fields)
        if unknown:
            raise ActuationError(f"unknown actuation parameter(s) {', '.join(unknown)}; allowed: preset, "
                                 f"{', '.join(sorted(fields))}")
        base = resolve_actuation(preset) if isinstance(preset, str) else None
        if base is None:
            raise ActuationError(f"actuation 'preset' must be a preset name, got {preset!r}")
        overrides.setdefault("name", f"{base.name}+custom" if overrides else base.name)
        try:
            return dataclasses.replace(base, **overrides)
        except TypeError as exc:
            raise ActuationError(f"actuation: {exc}") from None
    raise ActuationError(f"actuation must be a preset name ({', '.join(PRESETS)}), an Actuation or a dict, "
                         f"got {type(value).__name__}")


class ActuationModel:
    """The per-step part of an :class:`Actuation`: command path and state path.

    Parameters
    ----------
    actuation : Actuation
    control_dt : float
        Control (and physics) step in s.
    n : int
        Joints.
    """

    def __init__(self, actuation: Actuation, control_dt: float, n: int = N_JOINTS) -> None:
        self.actuation = actuation
        self.control_dt = float(control_dt)
        self.n = n
        self.hold = actuation.hold_steps(control_dt)
        self.command_delay = actuation.delay_steps(actuation.command_delay_s, control_dt)
        self.state_delay = actuation.delay_steps(actuation.state_delay_s, control_dt)
        lag = actuation.torque_lag_s
        self.lag_gain = 1.0 - math.exp(-self.control_dt / lag) if lag > 0 else 1.0
        self._commands = np.zeros((self.command_delay + 1, n))      # ring buffer of latched commands
        self._states = np.zeros((self.state_delay + 1, 2, n))       # ring buffer of (qpos, qvel)
        self._latched = np.zeros(n)
        self._torque = np.zeros(n)
        self._step = 0
        self._rng = np.random.default_rng(0)
        noisy = actuation.position_noise_std or actuation.velocity_noise_std
        #: (2, 1) noise standard deviations (rad, rad/s), None without noise
        self._noise_scale = (np.array([[actuation.position_noise_std], [actuation.velocity_noise_std]])
                             if noisy else None)
        self._noise: np.ndarray | None = None
        self._noise_block = -1        # step // NOISE_BLOCK of the block in self._noise

    def reset(self, qpos: np.ndarray, qvel: np.ndarray, rng: np.random.Generator) -> None:
        """Start an episode at the state ``(qpos, qvel)`` (the sensors' history is that state,
        the torque and every command in flight are 0); ``rng`` drives the sensor noise."""
        self._commands[:] = 0.0
        self._latched[:] = 0.0
        self._torque[:] = 0.0
        self._states[:, 0] = qpos
        self._states[:, 1] = qvel
        self._step = 0
        self._rng = rng
        self._noise = None
        self._noise_block = -1

    def command(self, action: np.ndarray) -> np.ndarray:
        """The torque (n,) the motors produce during this step for the agent's ``action`` (n,)."""
        if self._step % self.hold == 0:
            self._latched[:] = action
        slot = self._step % self._commands.shape[0]
        self._commands[slot] = self._latched
        arrived = self._commands[(self._step - self.command_delay) % self._commands.shape[0]] \
            if self._step >= self.command_delay else 0.0
        if self.lag_gain == 1.0:
            self._torque[:] = arrived
        else:
            self._torque += self.lag_gain * (arrived - self._torque)
        self._step += 1
        return self._torque

    def measure(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The observed ``(qpos, qvel)`` after this step's true state ``(qpos, qvel)`` (n,) each
        (new arrays)."""
        depth = self._states.shape[0]
        states = self._states
        states[self._step % depth, 0] = qpos
        states[self._step % depth, 1] = qvel
        measured = states[(self._step - self.state_delay) % depth].copy()         # (2, n)
        if self._noise_scale is not None:
            block = self._step % NOISE_BLOCK
            if self._step // NOISE_BLOCK != self._noise_block:
                # once per block of steps, however often the same step is measured
                self._noise_block = self._step // NOISE_BLOCK
                # standard normal draws for NOISE_BLOCK steps at once (the same stream as one
                # draw per step: row-major order), scaled per row (position, velocity)
                self._noise = self._rng.standard_normal((NOISE_BLOCK, 2, self.n))
            measured += self._noise_scale * self._noise[block]
        measured_q, measured_v = measured
        resolution = self.actuation.encoder_resolution_rad
        if resolution:
            np.rint(measured_q * (1.0 / resolution), out=measured_q)
            measured_q *= resolution
        return measured_q, measured_v
