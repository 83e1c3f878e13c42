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
from .tasks.base import Task

COMMON_OPTIONS = ("reference", "payload_mass", "initial_qpos")
#: Commands beyond this (N·m) are clipped before MuJoCo sees them: it zeroes a control above its
#: mjMAXVAL (1e10) instead of clamping it to the actuator's range.
_HUGE_TORQUE = 1e9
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
    """Per thread: whether a :class:`BaxterEnv` is stepping, and MuJoCo's messages meanwhile."""

    def __init__(self) -> None:
        self.stepping = False
        self.messages: list[str] = []


_MUJOCO_WARNINGS = _WarningState()
_INSTABILITY_TEXT = "Nan, Inf or huge value"


def _on_mujoco_warning(message: str) -> None:
    """MuJoCo's ``mju_user_warning``: instead of its print on stdout and ``MUJOCO_LOG.TXT``, an
    instability while an env steps is kept for ``info["unstable"]`` (the env reports it); any
    other warning is one line on stderr. Never raises (it is called from inside MuJoCo)."""
    try:
        text = " ".join(str(message).split())
        state = _MUJOCO_WARNINGS
        if state.stepping and _INSTABILITY_TEXT in text:
            if len(state.messages) < 16:
                state.messages.append(text)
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
        Joint parameters (see :class:`envs.robot.BaxterConfig` for the defaults' reasons).
    render_size : (int, int)
        Height and width of rendered frames in pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    #: Whether the constructor's ``duration`` (if any) is the episode's length. False: it is
    #: the own reference's motion time (pour, draw), followed by holds and the settle time.
    duration_is_episode = False

    def __init__(self, task: Task, *, render_mode: str | None = None,
                 gravity_compensation: bool = True, s1_effort_limit: float = 50.0,
                 damping: float | None = None, armature: float | None = None,
                 frictionloss: float | None = None, render_size: tuple[int, int] = (480, 640)) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = task
        self.render_mode = render_mode
        self.render_size = render_size
        joint_kwargs = {k: v for k, v in (("damping", damping), ("armature", armature),
                                          ("frictionloss", frictionloss)) if v is not None}
        self.config = BaxterConfig(payload_mass=task.default_payload_mass,
                                   gravity_compensation=gravity_compensation,
                                   s1_effort_limit=s1_effort_limit, **joint_kwargs)
        spec = build_spec(self.config)
        task.build(spec)
        self.physics = BaxterPhysics(compile_model(spec))
        self.model, self.data = self.physics.model, self.physics.data
        self.handles = self.physics.handles
        self.control_dt = float(self.model.opt.timestep)
        task.bind(self.physics)
        effort = self.handles.effort_limits.astype(float)
        self.action_space = spaces.Box(-effort, effort, dtype=np.float64)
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
        self._ctrl_view = self.data.ctrl[self._act_ids] if isinstance(self._act_ids, slice) else None
        self._low, self._high = -effort, effort
        self._default_reference = task.default_reference(self.physics)
        self.reference: JointReference | None = None
        self._step = 0
        self._n_steps = 0
        self._renderer: mujoco.Renderer | None = None
        self._warnings = [self.data.warning[index] for index in _INSTABILITY]
        self._unstable_count = 0
        #: Why this episode's simulation became unstable (None while it is sound).
        self.unstable_: str | None = None
        _install_warning_handler()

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
            options.get("payload_mass", self.task.default_payload_mass))}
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
        mujoco.mj_resetData(self.model, self.data)
        _MUJOCO_WARNINGS.messages.clear()
        self.physics.set_payload_mass(checked["payload_mass"])
        self.reference = checked["reference"]
        if "initial_qpos" in checked:
            qpos = checked["initial_qpos"]
        else:
            qpos = self.reference.q[0] + self.np_random.uniform(-1e-3, 1e-3, 7)
            qpos = np.clip(qpos, self.handles.joint_limits[:, 0], self.handles.joint_limits[:, 1])
        self.data.qpos[self._qpos_adr] = qpos
        self.data.qvel[self._dof_adr] = 0.0
        self.data.ctrl[:] = 0.0
        self._n_steps = self.reference.n_steps
        self.task.initialize_episode(self.physics, self.np_random,
                                     {k: checked[k] for k in self.task.option_keys if k in checked})
        mujoco.mj_forward(self.model, self.data)
        self._step = 0
        self._unstable_count = self._instability_count()
        self.unstable_ = None
        return self._observation(), self.task.info(self.physics)

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        if self.reference is None:
            raise RuntimeError("call reset() before step()")
        torque = action if type(action) is np.ndarray and action.dtype == np.float64 else _as_action(action)
        if torque.shape != (7,):
            raise ActionError(f"action must have shape (7,) (N·m), got {torque.shape}")
        # a finite sum means no NaN and no inf; a sum that overflowed (1e308 + 1e308) is checked
        # element by element, so a huge finite action is clipped, not refused (Python floats:
        # no overflow warning)
        values = torque.tolist()
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            raise ActionError("action contains NaN or inf")
        # the motors are ctrl-limited to the effort limits, so MuJoCo clamps a command itself; one
        # beyond +-1e10, though, it zeroes as a "bad control": clip those here (rare, so not always)
        if max(values) > _HUGE_TORQUE or min(values) < -_HUGE_TORQUE:
            torque = np.clip(torque, self._low, self._high)
        if self._ctrl_view is not None:
            self._ctrl_view[:] = torque
        else:
            self.data.ctrl[self._act_ids] = torque
        state = _MUJOCO_WARNINGS
        state.stepping = True
        try:
            mujoco.mj_step(self.model, self.data)
        finally:
            state.stepping = False
        self._step += 1
        task = self.task
        task.after_step(self.physics, self._step * self.control_dt)
        reward, info = task.reward(self.physics)
        terminated = task.terminated(self.physics)
        truncated = self._step >= self._n_steps
        if self._instability_count() != self._unstable_count:
            # MuJoCo found NaN, inf or huge positions, velocities or accelerations and reset the
            # state by itself: the episode is void
            said = _MUJOCO_WARNINGS.messages
            detail = said[-1].rstrip(". ") if said else "NaN, inf or huge state"
            said.clear()
            self.unstable_ = (f"the simulation became unstable at t = {self.time:.3f} s (MuJoCo: {detail}); "
                              f"no result of this episode is valid")
            terminated = True
            info = {**info, "unstable": self.unstable_}
        if truncated or terminated:
            info = {**info, **self.task.info(self.physics)}
        return self._observation(), reward, terminated, truncated, info

    def _observation(self) -> dict[str, np.ndarray]:
        step = self._step
        reference = self.reference
        if step <= self._n_steps:
            q_ref, qd_ref, qdd_ref = reference.q[step], reference.qd[step], reference.qdd[step]
        else:
            q_ref, qd_ref, qdd_ref = reference.at_step(step)
        data = self.data
        return {
            "qpos": data.qpos[self._qpos_adr].copy(),
            "qvel": data.qvel[self._dof_adr].copy(),
            "q_ref": q_ref.copy(),
            "qd_ref": qd_ref.copy(),
            "qdd_ref": qdd_ref.copy(),
            "time": np.array([step * self.control_dt]),
            "task": self.task.observation(self.physics),
        }

    @property
    def time(self) -> float:
        """Time since reset in s."""
        return self._step * self.control_dt

    def _instability_count(self) -> int:
        warnings = self._warnings
        return warnings[0].number + warnings[1].number + warnings[2].number

    @property
    def episode_steps(self) -> int:
        """Control steps of this episode (the reference plus the task's settle time); 0 before reset."""
        return int(self._n_steps)

    # ------------------------------------------------------------------ measurements (episode runners)
    def record_sample(self) -> dict[str, np.ndarray]:
        """Series an episode runner records with the joint data: ``tool_pos`` (3,) m, base frame."""
        return {"tool_pos": self.physics.tool_position()}

    def scene_sample(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's position (nbody, 3) m and orientation (nbody, 4) w x y z, for a 3-D replay."""
        return self.data.xpos.copy(), self.data.xquat.copy()

    def motor_saturated(self) -> np.ndarray:
        """Per joint (7,) bool: the simulated motor (command plus built-in gravity compensation)
        is at its effort limit after the last step."""
        return np.abs(self.data.qfrc_actuator[self._dof_adr]) >= self._high * (1 - 1e-9)

    def episode_outcome(self, log: Any) -> dict[str, Any]:
        """The task's outcome of an episode just run (:meth:`envs.tasks.base.Task.outcome`)."""
        return self.task.outcome(self.physics, log)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            height, width = self.render_size
            with warnings.catch_warnings(record=True) as said:     # GLFW's complaints become the reason
                warnings.simplefilter("always")
                try:
                    self._renderer = mujoco.Renderer(self.model, height=height, width=width)
                except Exception as exc:                           # mujoco.FatalError, RuntimeError
                    raise RenderError(_render_hint(exc, [str(w.message) for w in said])) from None
        self._renderer.update_scene(self.data, camera=self.task.camera)
        self.task.decorate_scene(self._renderer.scene)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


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
