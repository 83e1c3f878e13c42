"""The Baxter tasks as dm_env environments built with dm_control, loaded like ``dm_control.suite``.

.. code-block:: python

    import numpy as np
    from envs import suite

    env = suite.load("pour", task_kwargs={"actuation": "baxter"}, seed=0)
    timestep = env.reset()                  # StepType.FIRST, reward and discount None
    while not timestep.last():              # env.task.gym_env.max_episode_steps steps of 1 ms
        timestep = env.step(np.zeros(env.action_spec().shape))   # (7,) N·m
    env.task.last_info["poured"]            # the episode's summary, as the gym env's info

:func:`load` returns a :class:`dm_control.rl.control.Environment` whose physics is a
:class:`BaxterPhysics` (a :class:`dm_control.mujoco.Physics` of the very model of the
Gymnasium environment, :mod:`envs.base`) and whose task is a :class:`BaxterTask` (a
:class:`dm_control.rl.control.Task`). Both drive the Gymnasium environment behind them (the
task's ``gym_env``), which runs on the physics' own ``MjData`` (:meth:`envs.base.BaxterEnv.adopt_data`):
a step is the Gymnasium environment's step, physics step by physics step (the actuation model's
per-millisecond delays, the drawing task's ink), so the same seed and actions give the same
trajectory, bit for bit, as ``gym.make("envs:BaxterPour-v0").reset(seed=...)``.

Specs
-----
``action_spec()``: ``BoundedArray((7,), float64, -effort, effort, name="torque")``, the left
arm's joint torques s0, s1, e0, e1, w0, w1, w2 in N·m (effort limits 50, 50, 50, 50, 15, 15, 15).
A bad action (another shape, NaN or inf, not numbers) raises :class:`envs.base.ActionError` (a
``ValueError``); finite values beyond the limits are clamped (see :mod:`envs.base`).

``observation_spec()``: an ``OrderedDict`` of float64 arrays, the Gymnasium observation's entries
in this order: ``qpos`` (7,) rad, ``qvel`` (7,) rad/s, ``q_ref`` (7,) rad, ``qd_ref`` (7,) rad/s,
``qdd_ref`` (7,) rad/s², ``time`` (1,) s, ``task`` (n,) (the task's state: track (3,) tool point m,
pour (8,), draw (4,)). An entry with a finite bound is a ``specs.BoundedArray`` of the Gymnasium
space's bounds, one unbounded everywhere a ``specs.Array``.

Reward: the Gymnasium environment's reward of the control step (float). Discount: 1.0 during the
episode and at its time limit; 0.0 when the episode terminates (e.g. an unstable simulation).

Episodes: every ``reset()`` starts an episode of the task's default reference, with the initial
state randomised by a seed drawn from the task's ``random`` (a ``numpy.random.RandomState``
seeded from ``seed=``, or ``task_kwargs={"random": ...}`` as in dm_control's suite), so the same
seed gives the same sequence of episodes. An episode has ``gym_env.max_episode_steps`` steps of
``control_timestep`` s (the last one may be shorter, as in the Gymnasium environment): the
``time_limit`` is that length in seconds.

Instability: a simulation that blows up (MuJoCo's NaN, inf or huge positions, velocities or
accelerations, after which MuJoCo resets the state by itself) ends the episode as in the
Gymnasium environment, with ``StepType.LAST`` and discount 0; the task's ``last_info["unstable"]``
says when, with MuJoCo's message. Stepping does not raise ``dm_control.rl.control.PhysicsError``
(dm_control's own ``physics.forward()`` and ``reset`` still check the state as usual).
"""

from __future__ import annotations

import collections
import importlib
import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
from dm_control.mujoco import engine as _engine
from dm_control.mujoco.wrapper import core as _dm_core
from dm_control.rl import control
from dm_env import specs
from gymnasium import spaces

from dmp_pipeline.errors import InvalidInputError

from . import base as _base
from .base import BaxterEnv

TASKS = ("track", "pour", "draw")
#: ``(domain, task)`` pairs, as in ``dm_control.suite.ALL_TASKS`` (one domain, ``baxter``).
ALL_TASKS = tuple(("baxter", name) for name in TASKS)

_ENV_CLASSES = {"track": "envs.track:BaxterTrackEnv", "pour": "envs.pour:BaxterPourEnv",
                "draw": "envs.draw:BaxterDrawEnv"}
#: Accepted ``environment_kwargs``: ``control_timestep`` goes to the Gymnasium environment, the
#: others to control.Environment.
_ENVIRONMENT_KEYS = ("time_limit", "flat_observation", "control_timestep")

# dm_control's import routes MuJoCo's warnings to absl logging; give them back to envs.base's
# handler, which keeps an instability during a step for ``info["unstable"]`` (a user's own
# handler, set after this import or instead of dm_control's, is left alone)
if mujoco.get_mju_user_warning() is _dm_core._warning_callback:
    mujoco.set_mju_user_warning(_base._on_mujoco_warning)


class BaxterPhysics(_engine.Physics):
    """A :class:`dm_control.mujoco.Physics` whose ``step`` is the Gymnasium environment's.

    ``set_control(torque)`` keeps the (validated) torque (7,) N·m; ``step(nstep)`` takes ``nstep``
    physics steps of ``timestep()`` s (1 ms) with it through :meth:`envs.base.BaxterEnv.physics_step`
    (actuation model, task hook), fewer at the end of the episode's reference exactly like
    ``gym_env.step``. dm_control's ``legacy_step`` is not used: after a step the state is the
    Gymnasium environment's (position-dependent fields of the state before the last ``mj_step``).
    """

    _gym_env: BaxterEnv | None = None

    def attach(self, gym_env: BaxterEnv) -> None:
        """Drive ``gym_env``, which runs on this physics' data (``adopt_data``) from now on."""
        if gym_env.model is not self.model.ptr:
            raise InvalidInputError("BaxterPhysics.attach needs the environment of this physics' model")
        gym_env.adopt_data(self.data.ptr)
        self._gym_env = gym_env
        self._torque = np.zeros(7)

    @property
    def gym_env(self) -> BaxterEnv:
        """The Gymnasium environment this physics steps."""
        if self._gym_env is None:
            raise RuntimeError("BaxterPhysics is not attached to an environment (use envs.suite.load)")
        return self._gym_env

    def set_control(self, control: Any) -> None:
        """Hold ``control`` (7,) joint torques in N·m for the next ``step``: checked by
        :meth:`envs.base.BaxterEnv.check_action` (:class:`envs.base.ActionError` for a bad one)."""
        self._torque = self.gym_env.check_action(control)

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps (1 ms each) holding the torque of :meth:`set_control`; at the
        end of the episode only the physics steps left in it, as ``gym_env.step`` does (past
        the end, with a longer ``time_limit``, all ``nstep``)."""
        env = self.gym_env
        remaining = env.episode_steps - int(round(env.time / env.control_dt))
        if remaining > 0:
            nstep = min(int(nstep), remaining)
        torque, physics_step = self._torque, env.physics_step
        for _ in range(int(nstep)):
            physics_step(torque)


class BaxterTask(control.Task):
    """The dm_control task of a Baxter Gymnasium environment (``gym_env``, run on ``physics``).

    Parameters
    ----------
    gym_env : envs.base.BaxterEnv
        The environment (attached to the physics by :func:`load`).
    random : int, numpy.random.RandomState or None
        Seeds the episodes (as dm_control's suite tasks): each ``initialize_episode`` resets
        ``gym_env`` with a seed drawn from it. None: a fresh, unpredictable stream.
    """

    def __init__(self, gym_env: BaxterEnv, random: int | np.random.RandomState | None = None) -> None:
        if not isinstance(random, np.random.RandomState):
            try:
                random = np.random.RandomState(random)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"seed must be None, an integer >= 0 or a numpy RandomState, "
                                        f"got {random!r}: {exc}") from None
        self._random = random
        self.gym_env = gym_env
        #: The seed ``gym_env.reset`` got for the current episode (None before the first):
        #: ``gym_env.reset(seed=task.episode_seed)`` starts the same episode in Gymnasium.
        self.episode_seed: int | None = None
        self._outcome: tuple[float, bool, dict] = (0.0, False, {})
        # this step's observation: gym_env.observation() draws the sensor noise of the
        # "baxter" actuation (a new block at reset and every 1024 physics steps), so it is
        # read once per step (reset's is the one gym_env.reset returned)
        self._observation: dict[str, np.ndarray] | None = None
        #: ``info`` of the last control step as ``gym_env.step`` gives it (reward terms,
        #: ``is_success``, ``unstable``; the task's summary at the episode's end); at reset
        #: the task's summary.
        self.last_info: dict[str, Any] = {}

    @property
    def random(self) -> np.random.RandomState:
        """The task's random number generator (seeds of the episodes)."""
        return self._random

    def initialize_episode(self, physics: BaxterPhysics) -> None:
        """Reset ``gym_env`` (initial state, default reference, the task's episode) with a seed
        drawn from :attr:`random`."""
        self.episode_seed = int(self._random.randint(0, 2**31 - 1))
        self._observation, self.last_info = self.gym_env.reset(seed=self.episode_seed)
        self._outcome = (0.0, False, {})
        physics.set_control(np.zeros(7))

    def before_step(self, action: Any, physics: BaxterPhysics) -> None:
        """Check ``action`` ((7,) N·m) and hold it for the control step's physics steps."""
        physics.set_control(action)

    def after_step(self, physics: BaxterPhysics) -> None:
        """The control step's reward, termination and info (``gym_env.step_outcome``), once."""
        env = self.gym_env
        self._observation = None
        self._outcome = reward, terminated, info = env.step_outcome()
        if terminated or int(round(env.time / env.control_dt)) >= env.episode_steps:
            info = {**info, **env.task.info(env.physics)}
        self.last_info = info

    def action_spec(self, physics: BaxterPhysics) -> specs.BoundedArray:
        """(7,) float64 joint torques in N·m within the effort limits, named ``torque`` (a residual
        torque in ``action_mode="residual"``; reference offsets in rad, named ``reference_offset``,
        in ``action_mode="reference"``)."""
        space = self.gym_env.action_space
        name = "reference_offset" if self.gym_env.action_mode == "reference" else "torque"
        return specs.BoundedArray(shape=space.shape, dtype=np.float64, minimum=space.low,
                                  maximum=space.high, name=name)

    def observation_spec(self, physics: BaxterPhysics) -> collections.OrderedDict:
        """An ``OrderedDict`` of the Gymnasium observation space's entries (float64)."""
        space = self.gym_env.observation_space
        return collections.OrderedDict((key, _array_spec(space[key], key)) for key in self._keys())

    def get_observation(self, physics: BaxterPhysics) -> collections.OrderedDict:
        """The Gymnasium observation of this step (``gym_env.observation()``, read once per
        step and reset), as an ``OrderedDict`` of new float64 arrays."""
        observation = self._observation
        if observation is None:
            observation = self._observation = self.gym_env.observation()
        return collections.OrderedDict([(key, observation[key].copy()) for key in self._keys()])

    def get_reward(self, physics: BaxterPhysics) -> float:
        """The last control step's reward (``gym_env.step_outcome``)."""
        return float(self._outcome[0])

    def get_termination(self, physics: BaxterPhysics) -> float | None:
        """0.0 (the episode ends, discount 0) if the last control step terminated it, else None."""
        return 0.0 if self._outcome[1] else None

    def _keys(self) -> tuple[str, ...]:
        keys = getattr(self, "_observation_keys", None)
        if keys is None:
            # the env's observation order (qpos, qvel, q_ref, ..., task), not the space's sorted one
            names = tuple(self.gym_env.observation_space.spaces)
            order = ("qpos", "qvel", "q_ref", "qd_ref", "qdd_ref", "time", "task")
            keys = self._observation_keys = (tuple(k for k in order if k in names)
                                             + tuple(k for k in names if k not in order))
        return keys


def load(task_name: str, task_kwargs: Mapping[str, Any] | None = None,
         environment_kwargs: Mapping[str, Any] | None = None, *,
         seed: int | None = None) -> control.Environment:
    """A dm_env environment of the Baxter task ``task_name`` (one of :data:`TASKS`).

    Parameters
    ----------
    task_name : {"track", "pour", "draw"}
        The task (``BaxterTrack-v0``, ``BaxterPour-v0``, ``BaxterDraw-v0``).
    task_kwargs : dict, optional
        Keyword arguments of the Gymnasium environment's constructor (e.g. ``actuation="baxter"``,
        ``control_timestep=0.01`` s, ``duration`` s, pour's ``settle_time`` s, ``n_spheres``);
        ``random`` (an int or a RandomState) seeds the episodes as in dm_control's suite.
    environment_kwargs : dict, optional
        ``time_limit`` (s; default the episode's length), ``flat_observation`` (bool) for
        :class:`dm_control.rl.control.Environment`, and ``control_timestep`` (s, a whole number
        of 1 ms physics steps; given to the Gymnasium environment, not also in ``task_kwargs``).
    seed : int, optional
        Seeds the episodes (the same seed gives the same episodes); not with ``random``.

    Returns
    -------
    dm_control.rl.control.Environment
        ``physics`` a :class:`BaxterPhysics`, ``task`` a :class:`BaxterTask` (its ``gym_env`` is
        the Gymnasium environment, its ``last_info`` the last step's ``info``).
    """
    if not isinstance(task_name, str) or task_name not in TASKS:
        raise InvalidInputError(f"unknown task {task_name!r}; choose one of {', '.join(TASKS)}")
    gym_kwargs = _mapping("task_kwargs", task_kwargs)
    env_kwargs = _mapping("environment_kwargs", environment_kwargs)
    random = gym_kwargs.pop("random", None)
    if seed is not None:
        if random is not None:
            raise InvalidInputError("give the seed once: seed= or task_kwargs['random'], not both")
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidInputError(f"seed must be None or an integer >= 0, got {seed!r}")
        random = int(seed)
    unknown = sorted(str(key) for key in env_kwargs if key not in _ENVIRONMENT_KEYS)
    if unknown:
        raise InvalidInputError(f"unknown environment_kwargs {', '.join(unknown)}; allowed: "
                                f"{', '.join(_ENVIRONMENT_KEYS)} (n_sub_steps: use control_timestep)")
    if "control_timestep" in env_kwargs:
        if "control_timestep" in gym_kwargs:
            raise InvalidInputError("give control_timestep once: in task_kwargs or environment_kwargs")
        gym_kwargs["control_timestep"] = env_kwargs.pop("control_timestep")

    module_name, class_name = _ENV_CLASSES[task_name].split(":")
    gym_env: BaxterEnv = getattr(importlib.import_module(module_name), class_name)(**gym_kwargs)

    physics = BaxterPhysics.from_model(_dm_core.MjModel(gym_env.model))
    physics.attach(gym_env)
    task = BaxterTask(gym_env, random=random)
    n_sub_steps = int(round(gym_env.control_timestep / gym_env.control_dt))
    if "time_limit" in env_kwargs:
        time_limit = env_kwargs.pop("time_limit")
    else:
        time_limit = _time_limit(gym_env.max_episode_steps, physics.timestep(), n_sub_steps)
    return control.Environment(physics, task, time_limit=time_limit, n_sub_steps=n_sub_steps, **env_kwargs)


def _time_limit(n_steps: int, timestep: float, n_sub_steps: int) -> float:
    """The episode's length in s, ``n_steps`` control steps, nudged by ulps so that
    control.Environment's ``time_limit / (timestep * n_sub_steps)`` is within (n_steps - 1, n_steps]:
    its episode then ends exactly at step ``n_steps``, as the Gymnasium environment's."""
    period = timestep * n_sub_steps
    limit = n_steps * period
    while limit / period > n_steps:
        limit = math.nextafter(limit, 0.0)
    while limit / period <= n_steps - 1:
        limit = math.nextafter(limit, math.inf)
    return limit


def _array_spec(space: spaces.Box, name: str) -> specs.Array:
    """A dm_env spec of a float64 Box: bounded if any bound is finite."""
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    if np.all(np.isneginf(low)) and np.all(np.isposinf(high)):
        return specs.Array(shape=space.shape, dtype=np.float64, name=name)
    return specs.BoundedArray(shape=space.shape, dtype=np.float64, minimum=low, maximum=high, name=name)


def _mapping(name: str, value: Mapping[str, Any] | None) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InvalidInputError(f"{name} must be a dict or None, got {type(value).__name__}")
    return dict(value)
