"""The Gymnasium environment loop shared by every Baxter task (dm_control's Environment role).

:class:`BaxterEnv` owns only the loop: it builds the robot (:mod:`envs.robot`) plus
the task's scene, applies the action (left-arm joint torques, N·m), steps MuJoCo
at 1 kHz, and assembles observations. Everything task-specific (scene objects,
default reference, reward, termination, extra observations and reset options)
lives in a :class:`envs.tasks.base.Task`.

Observation (``Dict``; every entry float64):

============ ======= ===== =====================================================
key          shape   unit  meaning
============ ======= ===== =====================================================
``qpos``     (7,)    rad   left-arm joint angles s0, s1, e0, e1, w0, w1, w2
``qvel``     (7,)    rad/s joint velocities
``q_ref``    (7,)    rad   reference position at the current time
``qd_ref``   (7,)    rad/s reference velocity
``qdd_ref``  (7,)    rad/s² reference acceleration
``time``     (1,)    s     time since reset
``task``     (n,)    -     the task's state (see each task's docstring)
============ ======= ===== =====================================================

Action: ``Box(-effort, effort, (7,))`` joint torques in N·m (effort limits 50,
50, 50, 50, 15, 15, 15; s1's is a parameter). Out-of-range finite actions (however large,
1e200 included) are clipped to the effort limits before MuJoCo sees them, so
``data.actuator_force`` never exceeds them; NaN or inf, another shape than (7,) and anything
that is not numbers raise :class:`ActionError` (an ``InvalidInputError``, so a ``ValueError``).
The built-in gravity compensation of the robot's
own links is added by the simulator (as on the real robot) and never covers the
payload or held objects. :class:`envs.wrappers.NormalizedTorque` rescales the
action to [-1, 1] for RL agents.

Actuation (constructor ``actuation=``, :mod:`envs.robot.actuation`): ``"ideal"`` (default) applies
the action in the same 1 ms step and observes the exact state; ``"baxter"`` (or a dict of
parameters) latches commands at a command rate, delays them, lags the torque, adds friction and a
gravity-compensation error, and delays, quantises and adds noise to ``qpos`` / ``qvel``. The
reference, time and task entries stay exact; :meth:`BaxterEnv.true_qpos` gives the simulated joint
angles behind the observation.

Reset options (``reset(options={...})``, a dict): ``reference`` (a ``Trajectory``, a dict or
tuple of t, q, qd, qdd), ``payload_mass`` (kg, 0 to :data:`MAX_PAYLOAD_MASS`),
``initial_qpos`` ((7,) rad within the joint limits) and the task's own keys (``cup_pos`` for
pouring). Every option (the task's too) and the seed are validated before anything changes:
a rejected ``reset`` raises :class:`OptionError` naming the key and leaves the environment
exactly as it was (state, time, payload, reference, random generator). Unknown keys are an
error. The same seed gives the same episode.

An unstable simulation (MuJoCo's warning of NaN, inf or huge positions, velocities or
accelerations, after which it resets the state by itself) ends the episode: ``terminated`` is
True and ``info["unstable"]`` says when, with MuJoCo's message. MuJoCo's own print of that
warning (and its ``MUJOCO_LOG.TXT`` in the current directory) is silenced while an
environment steps; MuJoCo's other warnings go to stderr as one line ``MuJoCo warning: ...``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import re
import sys
import threading
import warnings
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_number, check_vector

from .reference import JointReference, ReferenceInputError
from .robot import BaxterConfig, BaxterPhysics, build_spec, compile_model
from .robot.actuation import Actuation, ActuationModel, resolve_actuation
from .tasks.base import Task

COMMON_OPTIONS = ("reference", "payload_mass", "initial_qpos")
#: Commands beyond this (N·m) are clipped before MuJoCo sees them: it zeroes a control above its
#: mjMAXVAL (1e10) instead of clamping it to the actuator's range.
_HUGE_TORQUE = 1e9
#: An action whose 2-norm (N·m) is below this has every value finite and within +-_HUGE_TORQUE.
_USUAL_NORM = _HUGE_TORQUE / 2
_NDARRAY, _FLOAT64, _ACTION_SHAPE = np.ndarray, np.dtype(np.float64), (7,)
_hypot = math.hypot
#: Columns of BaxterEnv._reference_rows: q_ref, qd_ref, qdd_ref, time.
_Q_REF, _QD_REF, _QDD_REF, _TIME = slice(0, 7), slice(7, 14), slice(14, 21), slice(21, 22)
#: MuJoCo's warnings of a blown-up simulation (it then resets the state by itself).
_INSTABILITY = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                      mujoco.mjtWarning.mjWARN_BADQACC))


#: Heaviest payload (kg) an episode may carry: ``reset(options={"payload_mass": ...})``, the
#: command line's ``--payload`` and a scenario's ``payload`` all use this bound. Baxter's rated
#: payload is 2.2 kg; 10 kg still simulates stably, while 1e9 kg blows the simulation up.
MAX_PAYLOAD_MASS = 10.0


class OptionError(InvalidInputError):
    """A bad ``reset(options=...)`` entry (or seed); the message names the key."""


class ActionError(InvalidInputError):
    """A bad ``step(action)``: not 7 numbers, or NaN or inf."""


class RenderError(InvalidInputError):
    """``render()`` cannot create an OpenGL context (e.g. no display and no ``MUJOCO_GL``)."""


def check_payload_mass(value: object, name: str = "option 'payload_mass'", error: type = OptionError) -> float:
    """A payload mass in kg, ``0 <= value <=`` :data:`MAX_PAYLOAD_MASS`, or ``error`` naming ``name``."""
    return check_number(name, value, minimum=0.0, maximum=MAX_PAYLOAD_MASS, unit="kg", error=error)


# ----------------------------------------------------------------------------- MuJoCo's warnings
class _WarningState(threading.local):
    """Per thread: MuJoCo's instability messages while a :class:`BaxterEnv` stepped."""

    def __init__(self) -> None:
        self.messages: list[str] = []


_MUJOCO_WARNINGS = _WarningState()
_INSTABILITY_TEXT = "Nan, Inf or huge value"


def _called_from_env_step() -> bool:
    """Whether the Python code that called MuJoCo (whose warning is being handled) is
    :meth:`BaxterEnv.step`'s own ``mj_step`` call.

    Frame 0 is this function, 1 the warning handler, 2 the caller of ``mujoco.mj_step``: MuJoCo
    calls the handler on the stepping thread, below that thread's Python frames. Looking at
    the frames only when MuJoCo warns (rarely) replaces a per-thread "stepping" flag that every
    step set and cleared (~0.2 us of a ~7 us step)."""
    try:
        return sys._getframe(2).f_code is _ENV_STEP_CODE
    except ValueError:                                      # called with no Python caller
        return False


def _on_mujoco_warning(message: str) -> None:
    """MuJoCo's ``mju_user_warning``: instead of its print on stdout and ``MUJOCO_LOG.TXT``, an
    instability while an env steps is kept for ``info["unstable"]`` (the env reports it); any
    other warning is one line on stderr. Never raises (it is called from inside MuJoCo)."""
    try:
        text = " ".join(str(message).split())
        if _INSTABILITY_TEXT in text and _called_from_env_step():
            messages = _MUJOCO_WARNINGS.messages
            if len(messages) < 16:
                messages.append(text)
            return
        sys.stderr.write(f"MuJoCo warning: {text}\n")
    except BaseException:                                   # noqa: BLE001 - nothing may escape into C
        pass


def _install_warning_handler() -> None:
    """Route MuJoCo's warnings through :func:`_on_mujoco_warning` unless someone else already
    set a handler (theirs is kept)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_on_mujoco_warning)


class BaxterEnv(gym.Env):
    """Left-arm torque control of a simulated Baxter on one :class:`Task`.

    Parameters
    ----------
    task : Task
        What the episode is about (scene, reference, reward).
    render_mode : {"rgb_array", None}
        ``"rgb_array"`` renders offscreen (set ``MUJOCO_GL=egl`` on a headless machine).
    gravity_compensation : bool
        Built-in gravity compensation of the robot's own links (default on).
    s1_effort_limit : float
        Effort limit of s1 in N·m (50 in baxter_common v1.2.0; older URDFs say 100).
    damping, armature, frictionloss : float
        Joint parameters (see :class:`envs.robot.BaxterConfig` for the defaults' reasons); given
        here, they win over the actuation's friction.
    render_size : (int, int)
        Height and width of rendered frames in pixels.
    actuation : "ideal", "baxter", Actuation or dict, default "ideal"
        How commands reach the joints and the state comes back (:mod:`envs.robot.actuation`):
        ``"ideal"`` applies the action in the same step and observes the exact state (the
        environments' behaviour before issue 13, bit for bit); ``"baxter"`` adds the command
        rate, delays, torque lag, friction, the gravity-compensation error and sensor
        quantisation and noise; a dict starts from a ``preset`` and overrides parameters.
    render_quality : {"full", "fast"}, default "full"
        See :meth:`render`.
    payload_range : (float, float), optional
        Payload mass (kg) drawn uniformly from this range at every reset (the env's generator:
        the same seed, the same payload), unless ``reset`` gets ``payload_mass``. Default: the
        task's fixed payload.
    start_jitter : float, default 1e-3
        The initial joint angles are the reference's first sample plus a uniform draw in
        ``[-start_jitter, start_jitter]`` rad per joint (unless ``initial_qpos`` is given).
    action_mode : {"torque", "residual", "reference"}, default "torque"
        ``"torque"``: the action is the joint torques (N·m). ``"residual"``: the paper's adaptive
        neural controller (:func:`envs.robot.make_controller` ``"rbfnn"``, gains for this
        actuation, weights from zero at every reset) runs every physics step inside the env on
        the observed state and the reference, and the action (N·m, the same box) is added to its
        torque (the sum clipped to the effort limits): an agent improves the demonstrated skill
        instead of learning torques from scratch. ``"reference"``: the same controller tracks
        the reference shifted by the action, joint offsets in rad within ``±reference_range``
        (the observation keeps the task's own reference).
    reference_range : float, default 0.1
        Largest reference offset (rad) of ``action_mode="reference"``.
    residual_fraction : float, default 1.0
        ``action_mode="residual"``: the action box is this fraction of the effort limits (e.g.
        0.1 for an agent whose exploration should not overpower the controller).
    control_timestep : float, optional
        Seconds per ``step`` (the agent's control period), a whole multiple of the 1 ms physics
        step; the action is held in between. Default (None): the physics step, 1 kHz. The
        episode has ``ceil(physics steps / multiple)`` steps (``spec.max_episode_steps`` for the
        default reference) and ``metadata["render_fps"]`` is ``1 / control_timestep``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1000.0}
    _spec: Any = None
    #: Whether the constructor's ``duration`` (if any) is the episode's length. False: it is
    #: the own reference's motion time (pour, draw), followed by holds and the settle time.
    duration_is_episode = False

    def __init__(self, task: Task, *, render_mode: str | None = None,
                 gravity_compensation: bool = True, s1_effort_limit: float = 50.0,
                 damping: float | None = None, armature: float | None = None,
                 frictionloss: float | None = None, render_size: tuple[int, int] = (480, 640),
                 actuation: str | Actuation | Mapping[str, Any] | None = "ideal",
                 render_quality: str = "full", control_timestep: float | None = None,
                 payload_range: tuple[float, float] | None = None, start_jitter: float = 1e-3,
                 action_mode: str = "torque", reference_range: float = 0.1,
                 residual_fraction: float = 1.0) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = task
        self.render_mode = render_mode
        self.render_size = render_size
        #: Rendering quality (see :meth:`render`).
        self.render_quality = self._check_render_quality(render_quality)
        #: The actuation model's parameters (:class:`envs.robot.actuation.Actuation`).
        self.actuation = resolve_actuation(actuation)
        if damping is None:
            damping = self.actuation.viscous_friction
        if frictionloss is None:
            frictionloss = self.actuation.coulomb_friction
        joint_kwargs = {k: v for k, v in (("damping", damping), ("armature", armature),
                                          ("frictionloss", frictionloss)) if v is not None}
        self.config = BaxterConfig(payload_mass=task.default_payload_mass,
                                   gravity_compensation=gravity_compensation,
                                   gravity_compensation_scale=1.0 - self.actuation.gravity_compensation_error,
                                   s1_effort_limit=s1_effort_limit, **joint_kwargs)
        spec = build_spec(self.config)
        task.build(spec)
        self.physics = BaxterPhysics(compile_model(spec))
        self.model, self.data = self.physics.model, self.physics.data
        self.handles = self.physics.handles
        self.control_dt = float(self.model.opt.timestep)
        self._n_substeps = _substeps(control_timestep, self.control_dt)
        #: Task variation drawn from the env's generator at every reset (options override it).
        self.payload_range = None if payload_range is None else _payload_range(payload_range)
        self.start_jitter = check_number("start_jitter", start_jitter, minimum=0.0, maximum=0.1, unit="rad")
        #: Seconds per ``step`` (an action is held for ``control_timestep / control_dt`` physics steps).
        self.control_timestep = self._n_substeps * self.control_dt
        # rendering one frame per step plays back in real time (gymnasium's RecordVideo)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_timestep}
        # the per-step command and state paths; None (nothing to do) for every ideal part
        self._actuator = (ActuationModel(self.actuation, self.control_dt)
                          if self.actuation.steps_differ_from_ideal() else None)
        task.bind(self.physics)
        effort = self.handles.effort_limits.astype(float)
        self.action_space = spaces.Box(-effort, effort, dtype=np.float64)
        #: What an action is (see the class docstring): "torque", "residual" or "reference".
        self.action_mode = _check_action_mode(action_mode)
        #: The adaptive neural controller that runs every physics step in the "residual" and
        #: "reference" modes (None in "torque"); gains for this env's actuation ("auto").
        self.controller = None
        self._apply = self._advance
        #: the action check of this mode, bound once (one call on step's path)
        self._check = self._checked_torque
        if self.action_mode != "torque":
            from .robot.controllers import make_controller  # (heavy: only for these modes)

            self.controller = make_controller("rbfnn", dt=self.control_dt, torque_limits=effort,
                                              config=self.config, actuation=self.actuation)
            self._apply = self._advance_with_controller
        if self.action_mode == "residual":
            self.residual_fraction = check_number("residual_fraction", residual_fraction, minimum=0.0,
                                                  strict_minimum=True, maximum=1.0)
            self.action_space = spaces.Box(-effort * self.residual_fraction, effort * self.residual_fraction,
                                           dtype=np.float64)
        if self.action_mode == "reference":
            self.reference_range = check_number("reference_range", reference_range, minimum=0.0,
                                                strict_minimum=True, maximum=1.0, unit="rad")
            bound = np.full(7, self.reference_range)
            self.action_space = spaces.Box(-bound, bound, dtype=np.float64)
        if self.action_mode == "reference" or (self.action_mode == "residual" and self.residual_fraction < 1.0):
            self._check = self._clipped_to_the_action_space
        limits = self.handles.joint_limits
        inf7 = np.full(7, np.inf)
        self.observation_space = spaces.Dict({
            "qpos": spaces.Box(limits[:, 0] - 0.1, limits[:, 1] + 0.1, dtype=np.float64),
            "qvel": spaces.Box(-inf7, inf7, dtype=np.float64),
            "q_ref": spaces.Box(limits[:, 0] - 0.1, limits[:, 1] + 0.1, dtype=np.float64),
            "qd_ref": spaces.Box(-inf7, inf7, dtype=np.float64),
            "qdd_ref": spaces.Box(-inf7, inf7, dtype=np.float64),
            "time": spaces.Box(0.0, np.inf, (1,), dtype=np.float64),
            "task": task.observation_space(),
        })
        self._qpos_adr = _as_slice(self.handles.qpos_adr)
        self._dof_adr = _as_slice(self.handles.dof_adr)
        self._act_ids = _as_slice(self.handles.actuator_ids)
        self._bind_views()
        self._reference_rows = np.zeros((0, 22))          # see _pack_reference
        self._rows_reference: JointReference | None = None
        self._low, self._high = -effort, effort
        self._default_reference = task.default_reference(self.physics)
        self.reference: JointReference | None = None
        self._step = 0
        self._n_steps = 0
        self._renderer: mujoco.Renderer | None = None
        self._unstable_count = 0
        self._counts_at_reset = self._counts.tobytes()
        #: Why this episode's simulation became unstable (None while it is sound).
        self.unstable_: str | None = None
        _install_warning_handler()

    def _bind_views(self) -> None:
        """Views into ``self.data`` that ``step`` reads and writes (valid while that MjData lives;
        made again for a deep copy), then the task's hooks (:meth:`_bind_task_hooks`)."""
        data = self.data
        # the motors' commands (7,) N·m: a memoryview (copying a float64 (7,) action into it is
        # ~0.1 us cheaper than a NumPy assignment), None for non-adjacent actuators
        self._ctrl_buffer = memoryview(data.ctrl[self._act_ids]) if isinstance(self._act_ids, slice) else None
        # the arm's joint angles (7,) rad and velocities (7,) rad/s, None if not adjacent
        adjacent = isinstance(self._qpos_adr, slice) and isinstance(self._dof_adr, slice)
        self._qpos_view = data.qpos[self._qpos_adr] if adjacent else None
        self._qvel_view = data.qvel[self._dof_adr] if adjacent else None
        self._tool_view = data.site_xpos[self.handles.tool_site_id]        # (3,) m, the base Task's
        # MuJoCo's instability counters, data.warning[i].number: Python objects (0.3 us to read
        # all three) and a live int32 view of them (one NumPy call to compare with those at
        # reset); the view covers all of MuJoCo's counters should the three ever not be adjacent
        self._warnings = [data.warning[index] for index in _INSTABILITY]
        numbers = data.warning.number
        adjacent_counts = _as_slice(np.array(_INSTABILITY))
        self._counts = numbers[adjacent_counts] if isinstance(adjacent_counts, slice) else numbers
        self._bind_task_hooks()

    def adopt_data(self, data: mujoco.MjData) -> None:
        """Run on ``data`` (a ``mujoco.MjData`` of this environment's model, e.g. the one inside
        a ``dm_control.mujoco.Physics`` of it, :mod:`envs.suite`) from now on, instead of the
        environment's own: the task is bound to it again and the episode must be reset."""
        if not isinstance(data, mujoco.MjData) or data.qpos.shape != (self.model.nq,) \
                or data.ctrl.shape != (self.model.nu,):
            raise InvalidInputError("adopt_data needs a mujoco.MjData of this environment's model")
        self.physics = BaxterPhysics(self.model, data)
        self.data = data
        self.task.bind(self.physics)
        self.reference = None
        self._bind_views()

    def __deepcopy__(self, memo: dict) -> BaxterEnv:
        """A deep copy whose views (:meth:`_bind_views`) are into its own copy of the data."""
        copied = type(self).__new__(type(self))
        memo[id(self)] = copied
        views = ("_ctrl_buffer", "_qpos_view", "_qvel_view", "_tool_view", "_warnings", "_counts",
                 "_task_observation")
        for name, value in self.__dict__.items():
            if name not in views:
                setattr(copied, name, copy.deepcopy(value, memo))
        copied._bind_views()
        return copied

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None,
              options: Mapping[str, Any] | None = None) -> tuple[dict, dict]:
        """Start an episode (see the module docstring for the options).

        Everything is validated first: a bad seed or option raises :class:`OptionError` and
        changes nothing (the episode in progress can go on).
        """
        seed, checked = self._check_reset(seed, options)
        try:
            return self._apply_reset(seed, checked)
        except BaseException:
            # a failure after the state was touched (a bug, or Ctrl-C): the env needs a new reset
            self.reference = None
            raise

    def _check_reset(self, seed: int | None,
                     options: Mapping[str, Any] | None) -> tuple[int | None, dict[str, Any]]:
        """The validated seed and options (the task's own included), changing nothing."""
        if seed is not None:
            if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise OptionError(f"reset seed must be None or an integer >= 0, got {seed!r}")
            seed = int(seed)
        if options is None:
            options = {}
        if not isinstance(options, Mapping):
            raise OptionError(f"reset options must be a dict of option name to value, got "
                              f"{type(options).__name__} {options!r:.60}; e.g. options={{'payload_mass': 0.94}}")
        allowed = COMMON_OPTIONS + self.task.option_keys
        unknown = sorted((repr(key) for key in options if key not in allowed), key=str)
        if unknown:
            raise OptionError(f"unknown reset option(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}")
        checked: dict[str, Any] = {"payload_mass": check_payload_mass(
            options.get("payload_mass", self.task.default_payload_mass)), "_given": frozenset(options)}
        try:
            trajectory = JointReference.parse_option(options.get("reference", self._default_reference))
            checked["reference"] = JointReference.from_trajectory(
                trajectory, self.control_dt, trajectory.duration + self.task.settle_time, 7)
        except ReferenceInputError as exc:
            raise OptionError(f"option 'reference': {exc}") from None
        if "initial_qpos" in options:
            qpos = check_vector("option 'initial_qpos'", options["initial_qpos"], 7, error=OptionError)
            limits = self.handles.joint_limits
            outside = (qpos < limits[:, 0]) | (qpos > limits[:, 1])
            if np.any(outside):
                j = int(np.argmax(outside))
                raise OptionError(f"option 'initial_qpos': {self.handles.joint_names[j]} = {qpos[j]:.4g} rad "
                                  f"is outside its joint limits [{limits[j, 0]:.4g}, {limits[j, 1]:.4g}] rad")
            checked["initial_qpos"] = qpos
        checked.update(self.task.check_options({k: options[k] for k in self.task.option_keys if k in options}))
        return seed, checked

    def _apply_reset(self, seed: int | None, checked: dict[str, Any]) -> tuple[dict, dict]:
        super().reset(seed=seed)
        self._sample_variation(checked)
        mujoco.mj_resetData(self.model, self.data)
        _MUJOCO_WARNINGS.messages.clear()
        self.physics.set_payload_mass(checked["payload_mass"])
        self.reference = self._pack_reference(checked["reference"])
        if "initial_qpos" in checked:
            qpos = checked["initial_qpos"]
        else:
            qpos = self.reference.q[0] + self.np_random.uniform(-self.start_jitter, self.start_jitter, 7)
            qpos = np.clip(qpos, self.handles.joint_limits[:, 0], self.handles.joint_limits[:, 1])
        self.data.qpos[self._qpos_adr] = qpos
        self.data.qvel[self._dof_adr] = 0.0
        self.data.ctrl[:] = 0.0
        self._n_steps = self.reference.n_steps
        self.task.initialize_episode(self.physics, self.np_random,
                                     {k: checked[k] for k in self.task.option_keys if k in checked})
        self.task.begin_episode(self.reference, self.control_dt)
        if self.controller is not None:
            self.controller.reset()
        mujoco.mj_forward(self.model, self.data)
        if self._actuator is not None:
            # the sensors' noise has its own stream, spawned from the episode's seed sequence (the
            # environment's own stream is not drawn from, so the task's randomisation does not
            # depend on the actuation)
            self._actuator.reset(self.data.qpos[self._qpos_adr], self.data.qvel[self._dof_adr],
                                 np.random.default_rng(self.np_random.bit_generator.seed_seq.spawn(1)[0]))
        self._step = 0
        self._unstable_count = self._instability_count()
        self.unstable_ = None
        self._counts_at_reset = self._counts.tobytes()
        self._bind_task_hooks()
        # the per-step keys too (their values on the initial state), so that an autoreset's info
        # has the keys of a step's (Gymnasium's vector envs stack them)
        _, _, info = self.step_outcome()
        return self._observation(), {**info, **self.task.info(self.physics)}

    def _sample_variation(self, checked: dict[str, Any]) -> None:
        """Draw this episode's task variation from ``self.np_random`` into ``checked``: the payload
        from ``payload_range``, then the task's own (:meth:`Task.sample_options`), each only where
        ``reset`` got no option for it. Nothing is drawn without a range, so the episodes of a
        seed stay what they were."""
        given = checked.pop("_given", frozenset())
        if self.payload_range is not None and "payload_mass" not in given:
            checked["payload_mass"] = float(self.np_random.uniform(*self.payload_range))
        sampled = {k: v for k, v in self.task.sample_options(self.np_random).items() if k not in given}
        if sampled:
            checked.update(self.task.check_options(sampled))

    def _bind_task_hooks(self) -> None:
        """Which of the task's per-step hooks ``step`` must call: those the task overrides (on
        its class or the instance); the base :class:`Task`'s do nothing, and its observation
        (the tool point) is read from a view of ``data.site_xpos``. Run at construction and at
        every reset."""
        task = self.task

        def overridden(name: str) -> bool:
            return getattr(type(task), name) is not getattr(Task, name) or name in getattr(task, "__dict__", {})

        self._task_after_step = overridden("after_step")
        self._plain_task = not (self._task_after_step or overridden("reward") or overridden("terminated"))
        #: the ``task`` observation entry: a copy of the tool point, or the task's own
        self._task_observation = (functools.partial(task.observation, self.physics) if overridden("observation")
                                  else self._tool_view.copy)

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        """Apply ``action`` (7,) joint torques in N·m for one control step: ``control_timestep`` s,
        the action held over its physics steps of ``control_dt`` s (fewer at the episode's end).

        Returns Gymnasium's ``(observation, reward, terminated, truncated, info)``; ``info`` holds
        the task's reward terms and ``is_success`` at every step (scalars, the same keys every
        step) and the task's summary at the episode's end. Raises :class:`ActionError` for
        another shape than (7,), NaN or inf, or anything that is not numbers; clips finite values
        beyond ±1e9 N·m to the effort limits (see the module docstring). The same actions from
        the same reset give the same trajectory, bit for bit.

        Speed: a plain task's (no reward) step costs ~1.65 bare ``mj_step`` of its model (~12 us
        against ~7 us, ``benchmarks/bench_envs.py``), most of the rest being the observation's
        seven new arrays (~0.25 us each after a step); each NumPy call here costs ~0.2-0.4 us.
        BaxterTrack-v0's reward brings it to ~20 us (2.7x).
        """
        if self.reference is None:
            raise RuntimeError("call reset() before step()")
        substeps = self._n_substeps
        if substeps > 1:
            substeps = max(min(substeps, self._n_steps - self._step), 1)
        self._apply(self._check(action), substeps)
        reward, terminated, info = self.step_outcome()
        truncated = self._step >= self._n_steps
        if truncated or terminated:
            info = {**info, **self.task.info(self.physics)}
        return self._observation(), reward, terminated, truncated, info

    def check_action(self, action: object) -> np.ndarray:
        """``action`` as the (7,) float64 array a step applies: :class:`ActionError` for
        another shape than (7,), NaN or inf, or anything that is not numbers; torques (N·m)
        beyond ±1e9 clipped to the effort limits (see the module docstring); reference offsets
        (rad, ``action_mode="reference"``) clipped to ``±reference_range``."""
        return self._check(action)

    def _clipped_to_the_action_space(self, action: object) -> np.ndarray:
        """:meth:`check_action` of the modes whose box is narrower than the effort limits (reference
        offsets in rad; a residual torque with ``residual_fraction < 1``)."""
        return np.clip(self._checked_torque(action), self.action_space.low, self.action_space.high)

    def _checked_torque(self, action: object) -> np.ndarray:
        """:meth:`check_action` for the torque modes."""
        torque = action if type(action) is _NDARRAY and action.dtype is _FLOAT64 else _as_action(action)
        # the usual action in two C calls: 7 numbers (a list of 7 floats: another shape gives
        # another length, nested lists or a float, on which hypot raises TypeError) whose 2-norm
        # is below _HUGE_TORQUE / 2, so every value is finite and within +-_HUGE_TORQUE (NaN
        # fails the comparison, inf gives an inf norm); any other action takes the checks one
        # by one (_unusual_action), which refuse it or clip it
        values = torque.tolist()
        try:
            usual = _hypot(*values) < _USUAL_NORM and len(values) == 7
        except TypeError:
            usual = False
        return torque if usual else self._unusual_action(torque)

    def physics_step(self, torque: np.ndarray) -> None:
        """One physics step (``control_dt`` s) with ``torque`` ((7,) N·m, as :meth:`check_action`
        returns it) through the actuation and the task's per-step hook, without observation or
        reward: for runners that step physics themselves (:mod:`envs.suite`'s dm_control
        physics). ``step`` is this, ``control_timestep / control_dt`` times, plus the rest."""
        if self.reference is None:
            raise RuntimeError("call reset() before physics_step()")
        self._apply(torque, 1)

    def _advance_with_controller(self, action: np.ndarray, substeps: int) -> None:
        """``substeps`` physics steps with the adaptive neural controller in the loop, every step:
        its torque plus the agent's (``"residual"``, the sum clipped to the effort limits), or its
        torque for the reference shifted by the agent's offset (``"reference"``, rad)."""
        controller, residual = self.controller, self.action_mode == "residual"
        for _ in range(substeps):
            obs = self._observation()
            if residual:
                torque = np.clip(controller.step(obs) + action, self._low, self._high)
            else:
                obs["q_ref"] += action
                torque = controller.step(obs)
            self._advance(torque, 1)

    def _advance(self, torque: np.ndarray, substeps: int) -> None:
        """``substeps`` physics steps holding the checked ``torque`` (7,) N·m."""
        actuator, ctrl = self._actuator, self._ctrl_buffer
        for _ in range(substeps):
            # ---- the motor command: ``torque`` (7,) N·m reaches data.ctrl here, and only here ----
            command = torque if actuator is None else actuator.command(torque)   # rate, delay, lag
            if ctrl is not None:
                ctrl[:] = command
            else:
                self.data.ctrl[self._act_ids] = command
            mujoco.mj_step(self.model, self.data)    # the only mj_step of a step (see _called_from_env_step)
            self._step += 1
            if self._task_after_step:
                self.task.after_step(self.physics, self._step * self.control_dt)

    def step_outcome(self) -> tuple[float, bool, dict]:
        """``(reward, terminated, info)`` of the control step just taken (without the end-of-episode
        summary): the task's reward and terms, ``is_success``, MuJoCo's instability."""
        if self._plain_task:
            # the base Task's hooks do nothing (reward 0 without terms, never terminated)
            reward, info, terminated = 0.0, {}, False
        else:
            task, physics = self.task, self.physics
            reward, terms = task.reward(physics)
            info = {**terms, "is_success": bool(task.success(physics))}
            terminated = task.terminated(physics)
        # MuJoCo found NaN, inf or huge positions, velocities or accelerations (and reset the
        # state by itself) if its instability counters differ from those at reset
        if self._counts.tobytes() != self._counts_at_reset and self._instability_count() != self._unstable_count:
            terminated = True
            info = {**info, "unstable": self._note_instability()}
        return reward, terminated, info

    def _unusual_action(self, torque: np.ndarray) -> np.ndarray:
        """``torque`` (float64 array) checked one rule at a time: :class:`ActionError` for another
        shape than (7,), then for NaN or inf; clipped to the effort limits (N·m) if a value is
        beyond ±:data:`_HUGE_TORQUE`. Returns the torque to apply, (7,) N·m."""
        if torque.shape != _ACTION_SHAPE:
            raise ActionError(f"action must have shape (7,) (N·m), got {torque.shape}")
        # a finite sum means no NaN and no inf; a sum that overflowed (1e308 + 1e308) is checked
        # element by element, so a huge finite action is clipped, not refused (Python floats:
        # no overflow warning)
        values = torque.tolist()
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            raise ActionError("action contains NaN or inf")
        # the motors are ctrl-limited to the effort limits, so MuJoCo clamps a command itself; one
        # beyond +-1e10, though, it zeroes as a "bad control": clip those here
        if max(values) > _HUGE_TORQUE or min(values) < -_HUGE_TORQUE:
            torque = np.clip(torque, self._low, self._high)
        return torque

    def _note_instability(self) -> str:
        """Record that MuJoCo found NaN, inf or huge positions, velocities or accelerations (and
        reset the state by itself): the episode is void. Returns ``info["unstable"]``."""
        said = _MUJOCO_WARNINGS.messages
        detail = said[-1].rstrip(". ") if said else "NaN, inf or huge state"
        said.clear()
        self.unstable_ = (f"the simulation became unstable at t = {self.time:.3f} s (MuJoCo: {detail}); "
                          f"no result of this episode is valid")
        return self.unstable_

    def observation(self) -> dict[str, np.ndarray]:
        """The observation now (as ``step`` returns it; see the module docstring)."""
        return self._observation()

    def _observation(self) -> dict[str, np.ndarray]:
        """The observation (see the module docstring): new float64 arrays, owned by the caller."""
        step = self._step
        reference = self.reference
        if step <= self._n_steps and reference is self._rows_reference:
            # one copy of the step's row [q_ref, qd_ref, qdd_ref, time] (see _pack_reference)
            row = self._reference_rows[step].copy()
            q_ref, qd_ref, qdd_ref, time = row[_Q_REF], row[_QD_REF], row[_QDD_REF], row[_TIME]
        else:
            if step <= self._n_steps:
                q_ref, qd_ref, qdd_ref = reference.q[step], reference.qd[step], reference.qdd[step]
            else:
                q_ref, qd_ref, qdd_ref = reference.at_step(step)
            q_ref, qd_ref, qdd_ref = q_ref.copy(), qd_ref.copy(), qdd_ref.copy()
            time = np.array([step * self.control_dt])
        # ---- the joint state the agent sees: data.qpos / data.qvel are read here, and only here ----
        if self._qpos_view is not None:
            qpos, qvel = self._qpos_view.copy(), self._qvel_view.copy()
        else:
            qpos, qvel = self.data.qpos[self._qpos_adr], self.data.qvel[self._dof_adr]   # copies
        if self._actuator is not None:
            qpos, qvel = self._actuator.measure(qpos, qvel)   # state delay, quantisation, noise
        return {"qpos": qpos, "qvel": qvel, "q_ref": q_ref, "qd_ref": qd_ref, "qdd_ref": qdd_ref,
                "time": time, "task": self._task_observation()}

    def _pack_reference(self, reference: JointReference) -> JointReference:
        """``reference`` stored as one (n_steps + 1, 22) array of rows [q (7) rad, qd (7) rad/s,
        qdd (7) rad/s², time (1) s], returned as a :class:`JointReference` whose ``q``, ``qd``
        and ``qdd`` are views of it (the same values; a change of ``env.reference.q[k]`` is
        still observed), so that a step copies its reference and time with one copy."""
        n_steps = reference.n_steps
        rows = np.empty((n_steps + 1, 22))
        rows[:, _Q_REF] = reference.q
        rows[:, _QD_REF] = reference.qd
        rows[:, _QDD_REF] = reference.qdd
        rows[:, 21] = np.arange(n_steps + 1) * self.control_dt        # = step * control_dt, bit for bit
        self._reference_rows = rows
        self._rows_reference = JointReference(rows[:, _Q_REF], rows[:, _QD_REF], rows[:, _QDD_REF],
                                              reference.control_dt)
        return self._rows_reference

    @property
    def time(self) -> float:
        """Time since reset in s."""
        return self._step * self.control_dt

    def _instability_count(self) -> int:
        warnings = self._warnings
        return warnings[0].number + warnings[1].number + warnings[2].number

    @property
    def episode_steps(self) -> int:
        """Physics steps (``control_dt`` each) of this episode (the reference plus the task's
        settle time); 0 before reset. ``step`` calls: :attr:`max_episode_steps`."""
        return int(self._n_steps)

    @property
    def max_episode_steps(self) -> int:
        """``step`` calls in this episode (after reset) or, before the first reset, in an episode
        of the default reference: ``ceil(physics steps / (control_timestep / control_dt))``."""
        n_steps = self._n_steps or self._default_episode_steps()
        return -(-int(n_steps) // self._n_substeps)

    def _default_episode_steps(self) -> int:
        """Physics steps of an episode of the default reference (its duration plus the settle time)."""
        duration = float(self._default_reference.duration) + float(self.task.settle_time)
        return int(round(duration / self.control_dt))

    @property
    def spec(self) -> Any:
        """Gymnasium's :class:`~gymnasium.envs.registration.EnvSpec` of this environment (set by
        ``gym.make``) with ``max_episode_steps`` filled in: the ``step`` calls of an episode of
        the default reference at this ``control_timestep`` (the environment truncates by
        itself; ``gym.make(env.spec)`` adds a ``TimeLimit`` at the same step)."""
        spec = self._spec
        if spec is None or spec.max_episode_steps is not None:
            return spec
        return dataclasses.replace(spec, max_episode_steps=-(-self._default_episode_steps() // self._n_substeps))

    @spec.setter
    def spec(self, value: Any) -> None:
        self._spec = value

    # ------------------------------------------------------------------ measurements (episode runners)
    def record_sample(self) -> dict[str, np.ndarray]:
        """Series an episode runner records with the joint data: ``tool_pos`` (3,) m, base frame,
        and the task's progress, ``progress_<name>`` (a float each, :meth:`Task.progress`: e.g.
        the poured share), so a recording can show the task's outcome over time."""
        sample = {"tool_pos": self.physics.tool_position()}
        for name, value in self.task.progress(self.physics).items():
            sample[f"progress_{name}"] = float(value)
        return sample

    def scene_sample(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's position (nbody, 3) m and orientation (nbody, 4) w x y z, for a 3-D replay."""
        return self.data.xpos.copy(), self.data.xquat.copy()

    @property
    def observes_true_state(self) -> bool:
        """Whether the observation's ``qpos`` and ``qvel`` are the simulated state itself (no
        sensor delay, quantisation or noise: the ideal actuation's state path)."""
        return self._actuator is None or not self.actuation.alters_observation()

    def true_qpos(self) -> np.ndarray:
        """The arm's simulated joint angles (7,) rad, s0..w2: the observation's ``qpos`` without
        the actuation's sensor delay, quantisation and noise (a copy). Episode runners measure
        tracking with it when :attr:`observes_true_state` is False."""
        view = self._qpos_view
        return view.copy() if view is not None else self.data.qpos[self._qpos_adr]

    def motor_saturated(self) -> np.ndarray:
        """Per joint (7,) bool: the simulated motor (command plus built-in gravity compensation)
        is at its effort limit after the last step."""
        return np.abs(self.data.qfrc_actuator[self._dof_adr]) >= self._high * (1 - 1e-9)

    def episode_outcome(self, log: Any) -> dict[str, Any]:
        """The task's outcome of an episode just run (:meth:`envs.tasks.base.Task.outcome`)."""
        return self.task.outcome(self.physics, log)

    # ------------------------------------------------------------------ rendering
    @staticmethod
    def _check_render_quality(value: object) -> str:
        """``value`` if it is a valid ``render_quality`` ("full" or "fast"), else
        :class:`InvalidInputError` (a ``ValueError``) in one line."""
        if not isinstance(value, str) or value not in ("full", "fast"):
            raise InvalidInputError(f"render_quality must be 'full' or 'fast', got {value!r}")
        return value

    def render(self) -> np.ndarray | None:
        """The scene from the task's camera: a new (height, width, 3) uint8 RGB frame of
        ``render_size`` pixels, or None unless ``render_mode="rgb_array"``.

        ``render_quality`` (read when the renderer is made, at the first call and the first
        after :meth:`close`; a bad value raises :class:`InvalidInputError` there):

        * ``"full"`` (the default): three lights casting shadows (4096² shadow maps), 4x
          multisampling, a 1280x960 offscreen buffer: ~120-145 ms a frame at 84x84 and
          ~150-160 ms at 480x640 on a CPU renderer (EGL on llvmpipe, 2 cores;
          ``benchmarks/bench_envs.py --render``), ~0.35-0.6 s for the first.
        * ``"fast"``: no shadows (and no shadow map), no reflections, no skybox, no
          multisampling (aliased edges) and an offscreen buffer of ``render_size`` (which may
          then exceed 1280x960): ~1.6-1.9 ms a frame at 84x84 and ~4-5 ms at 480x640 on the same
          renderer, ~40-60 ms for the first. Same camera, scene and colours.

        Neither changes the physics: the fast renderer's OpenGL context is made while the
        model's visual settings ``vis.quality.shadowsize``, ``vis.quality.offsamples`` and
        ``vis.global_.offwidth`` / ``offheight`` are lowered, and they are restored right after,
        so the model stays as it was. Raises :class:`RenderError` without an OpenGL context.
        """
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            fast = self._check_render_quality(self.render_quality) == "fast"
            height, width = self.render_size
            vis = self.model.vis
            saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.shadowsize, vis.quality.offsamples)
            with warnings.catch_warnings(record=True) as said:     # GLFW's complaints become the reason
                warnings.simplefilter("always")
                try:
                    if fast:                # the buffer of the frame's size, no shadow map, no multisampling
                        vis.global_.offwidth, vis.global_.offheight = width, height
                        vis.quality.shadowsize, vis.quality.offsamples = 0, 0
                    self._renderer = mujoco.Renderer(self.model, height=height, width=width)
                except Exception as exc:                           # mujoco.FatalError, RuntimeError
                    raise RenderError(_render_hint(exc, [str(w.message) for w in said])) from None
                finally:
                    (vis.global_.offwidth, vis.global_.offheight, vis.quality.shadowsize,
                     vis.quality.offsamples) = saved
            if fast:
                flags = self._renderer.scene.flags
                for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                             mujoco.mjtRndFlag.mjRND_SKYBOX):
                    flags[flag] = 0
        self._renderer.update_scene(self.data, camera=self.task.camera)
        self.task.decorate_scene(self._renderer.scene)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the renderer and its OpenGL context (if any); ``render()`` makes a new one."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


#: The code of the one function whose ``mj_step`` call may warn of an instability for ``info``.
_ENV_STEP_CODE = BaxterEnv._advance.__code__


#: The environments' action modes (``action_mode=``).
ACTION_MODES = ("torque", "residual", "reference")


def _check_action_mode(value: object) -> str:
    """``value`` if it is one of :data:`ACTION_MODES`, else :class:`InvalidInputError`."""
    if not isinstance(value, str) or value not in ACTION_MODES:
        raise InvalidInputError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {value!r}")
    return value


def _payload_range(value: object) -> tuple[float, float]:
    """``payload_range`` as (low, high) kg within [0, :data:`MAX_PAYLOAD_MASS`], or
    :class:`InvalidInputError`."""
    try:
        low, high = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise InvalidInputError(f"payload_range must be (low, high) in kg, got {value!r}") from None
    low = check_payload_mass(low, "payload_range low", InvalidInputError)
    high = check_payload_mass(high, "payload_range high", InvalidInputError)
    if low > high:
        raise InvalidInputError(f"payload_range low ({low:g} kg) must not exceed high ({high:g} kg)")
    return low, high


def _substeps(control_timestep: object, physics_dt: float) -> int:
    """Physics steps per control step for ``control_timestep`` (s; None: 1), or
    :class:`InvalidInputError` for a value that is not a positive whole multiple of ``physics_dt``."""
    if control_timestep is None:
        return 1
    seconds = check_number("control_timestep", control_timestep, minimum=0.0, strict_minimum=True, unit="s")
    multiple = round(seconds / physics_dt)
    if multiple < 1 or abs(multiple * physics_dt - seconds) > 1e-9 * max(seconds, 1.0):
        raise InvalidInputError(f"control_timestep must be a whole multiple of the physics step "
                                f"{physics_dt:g} s, got {seconds:g} s")
    return int(multiple)


def _as_action(action: object) -> np.ndarray:
    """``action`` as a float64 array, or :class:`ActionError` for anything that is not numbers."""
    try:
        array = np.asarray(action)
        if array.dtype.kind not in "iuf":
            raise TypeError
        return array.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        text = " ".join(repr(action).split())
        raise ActionError(f"action must be 7 numbers (joint torques, N·m), got "
                          f"{text[:80] + '...' if len(text) > 80 else text}") from None


def _render_hint(exc: Exception, said: list[str]) -> str:
    """One line: why rendering failed and how to fix it."""
    backend = os.environ.get("MUJOCO_GL", "")
    # the first complaint names the cause (GLFW: "(65550) b'X11: The DISPLAY environment variable
    # is missing'"); MuJoCo's own error after it only says that there is no context
    reasons = [" ".join(str(text).split()) for text in (*said, exc) if str(text).strip()]
    reason = re.sub(r"^\(\d+\) b?'(.*)'$", r"\1", reasons[0]) if reasons else type(exc).__name__
    if backend.lower() == "egl":
        fix = "EGL is not usable here: set MUJOCO_GL=osmesa (software rendering) before starting Python"
    else:
        fix = ("on a machine without a display set MUJOCO_GL=egl (or MUJOCO_GL=osmesa) before starting "
               "Python, e.g. MUJOCO_GL=egl python ...")
    return f"cannot render: no OpenGL context ({reason}); {fix}"


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous indices (views are faster to read and write), else the indices."""
    indices = np.asarray(indices)
    if indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices
