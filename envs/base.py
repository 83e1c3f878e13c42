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
50, 50, 50, 15, 15, 15; s1's is a parameter). Out-of-range actions are clipped
(by MuJoCo's actuator ``ctrlrange``, so ``data.actuator_force`` never exceeds them);
NaN or inf raise ``ValueError``. The built-in gravity compensation of the robot's
own links is added by the simulator (as on the real robot) and never covers the
payload or held objects. :class:`envs.wrappers.NormalizedTorque` rescales the
action to [-1, 1] for RL agents.

Reset options (``reset(options={...})``), validated: ``reference`` (a
``Trajectory``, a dict or tuple of t, q, qd, qdd), ``payload_mass`` (kg, >= 0),
``initial_qpos`` ((7,) rad within the joint limits) and the task's own keys
(``cup_pos`` for pouring). Unknown keys are an error. The same seed gives the
same episode.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from dmp_pipeline.errors import InvalidInputError

from .reference import JointReference, ReferenceInputError
from .robot import BaxterConfig, BaxterPhysics, build_spec, compile_model
from .tasks.base import Task

COMMON_OPTIONS = ("reference", "payload_mass", "initial_qpos")
#: MuJoCo's warnings of a blown-up simulation (it then resets the state by itself).
_INSTABILITY = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                      mujoco.mjtWarning.mjWARN_BADQACC))


class OptionError(InvalidInputError):
    """A bad ``reset(options=...)`` entry; the message names the key."""


def _vector(name: str, value: object, size: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise OptionError(f"option {name!r} must be {size} numbers, got {value!r}") from None
    if array.shape != (size,):
        raise OptionError(f"option {name!r} must have shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise OptionError(f"option {name!r} contains NaN or inf")
    return array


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

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        options = dict(options or {})
        allowed = COMMON_OPTIONS + self.task.option_keys
        unknown = sorted(set(options) - set(allowed))
        if unknown:
            raise OptionError(f"unknown reset option(s) {', '.join(map(repr, unknown))}; "
                              f"allowed: {', '.join(allowed)}")
        mujoco.mj_resetData(self.model, self.data)
        mass = options.get("payload_mass", self.task.default_payload_mass)
        if isinstance(mass, bool) or not isinstance(mass, (int, float, np.floating, np.integer)) \
                or not np.isfinite(mass) or mass < 0:
            raise OptionError(f"option 'payload_mass' must be a number of kg >= 0, got {mass!r}")
        self.physics.set_payload_mass(float(mass))
        try:
            trajectory = JointReference.parse_option(options.get("reference", self._default_reference))
            self.reference = JointReference.from_trajectory(
                trajectory, self.control_dt, trajectory.duration + self.task.settle_time, 7)
        except ReferenceInputError as exc:
            raise OptionError(f"option 'reference': {exc}") from None
        if "initial_qpos" in options:
            qpos = _vector("initial_qpos", options["initial_qpos"], 7)
            limits = self.handles.joint_limits
            outside = (qpos < limits[:, 0]) | (qpos > limits[:, 1])
            if np.any(outside):
                joint = self.handles.joint_names[int(np.argmax(outside))]
                raise OptionError(f"option 'initial_qpos': {joint} is outside its joint limits")
        else:
            qpos = self.reference.q[0] + self.np_random.uniform(-1e-3, 1e-3, 7)
            qpos = np.clip(qpos, self.handles.joint_limits[:, 0], self.handles.joint_limits[:, 1])
        self.data.qpos[self._qpos_adr] = qpos
        self.data.qvel[self._dof_adr] = 0.0
        self.data.ctrl[:] = 0.0
        self._n_steps = self.reference.n_steps
        self.task.initialize_episode(self.physics, self.np_random, options)
        mujoco.mj_forward(self.model, self.data)
        self._step = 0
        self._unstable_count = self._instability_count()
        self.unstable_ = None
        return self._observation(), self.task.info(self.physics)

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        if self.reference is None:
            raise RuntimeError("call reset() before step()")
        torque = np.asarray(action, dtype=float)
        if torque.shape != (7,):
            raise ValueError(f"action must have shape (7,) (N·m), got {torque.shape}")
        if not math.isfinite(torque @ torque):
            raise ValueError("action contains NaN or inf")
        # the motors are ctrl-limited to the effort limits: MuJoCo clamps the command itself
        if self._ctrl_view is not None:
            self._ctrl_view[:] = torque
        else:
            self.data.ctrl[self._act_ids] = torque
        mujoco.mj_step(self.model, self.data)
        self._step += 1
        task = self.task
        task.after_step(self.physics, self._step * self.control_dt)
        reward, info = task.reward(self.physics)
        terminated = task.terminated(self.physics)
        truncated = self._step >= self._n_steps
        if self._instability_count() != self._unstable_count:
            # MuJoCo found NaN, inf or huge positions, velocities or accelerations and reset the
            # state by itself: the episode is void
            self.unstable_ = (f"the simulation became unstable at t = {self.time:.3f} s (MuJoCo: NaN, inf or "
                              f"huge state); no result of this episode is valid")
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
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        self._renderer.update_scene(self.data, camera=self.task.camera)
        self.task.decorate_scene(self._renderer.scene)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous indices (views are faster to read and write), else the indices."""
    indices = np.asarray(indices)
    if indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices
