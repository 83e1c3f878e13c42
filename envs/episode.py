"""Run one closed-loop episode of any Gymnasium environment with any ``step(obs) -> tau``
controller and return its :class:`~dmp_pipeline.control.EpisodeLog`.

The environment's observations must be dicts with ``qpos`` and ``q_ref`` (rad, shape (n,)),
as the Baxter envs' are. What else is recorded depends on what the two sides offer, asked
through public methods only:

* the controller: ``reset()`` (called first), ``n_clipped_per_joint_`` (its clipping count;
  otherwise commands at the action-space bounds are counted), and for a learning
  :class:`~dmp_pipeline.control.AdaptiveNeuralController` its NN compensation (``last_``) and
  W_G column norms;
* the environment (``env.unwrapped``): ``control_dt`` or ``dt`` (s); ``episode_steps`` (the
  episode's length in steps, else ``spec.max_episode_steps``); ``record_sample()`` (a dict of
  arrays recorded with the series, e.g. the tool position); ``scene_sample()`` (body
  positions and quaternions); ``motor_saturated()`` (per-joint bool after a step). A step's
  ``info["unstable"]`` (a message) marks the simulation as blown up and ends the episode.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

from dmp_pipeline.control import AdaptiveNeuralController, EpisodeLog
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import is_number


def _control_dt(unwrapped: Any) -> float:
    for name in ("control_dt", "dt"):
        value = getattr(unwrapped, name, None)
        if is_number(value) and math.isfinite(value) and value > 0:
            return float(value)
    raise InvalidInputError(f"{type(unwrapped).__name__} has no control step (an attribute control_dt or dt in s)")


def run_episode(env: gym.Env, controller: Any, *, seed: int | None = None,
                options: Mapping[str, Any] | None = None, max_steps: int | None = None,
                record_every: float = 0.01, scene_every: float | None = None,
                progress: Callable[[int, int], None] | None = None,
                blas_threads: int | None = 1,
                step_hook: Callable[[gym.Env, int, float], None] | None = None) -> EpisodeLog:
    """Reset ``env`` and run ``controller`` on it until the episode ends or ``max_steps``.

    Parameters
    ----------
    env : gymnasium.Env
        Dict observations with ``qpos`` and ``q_ref``; actions are the controller's torques.
    controller : object
        ``step(obs) -> tau`` (N·m, shape (n,)), optionally ``reset()``.
    seed, options :
        Passed to ``env.reset``.
    max_steps : int, optional
        Step limit; default the environment's episode length (``episode_steps`` or the spec's
        ``max_episode_steps``; one of the three must be known).
    record_every : float
        Spacing of the decimated series (s).
    scene_every : float, optional
        Also record the body poses every this many s (needs ``scene_sample()``).
    progress : callable, optional
        ``progress(steps_done, n_steps)`` at every recorded sample and at the end.
    blas_threads : int or None, default 1
        BLAS threads during the loop (threadpoolctl; None leaves the pools alone). The adaptive
        controller no longer calls BLAS (its products are compiled loops); a controller or
        environment that makes small BLAS calls is still slowed by a busy thread pool.
    step_hook : callable, optional
        ``step_hook(env, k, t)`` whenever the simulation holds the state of step ``k`` (time
        ``t = k * dt`` s): after the reset (k = 0), after every step, and so once more after the
        last one (k = the steps done); e.g. to render frames (:meth:`env.render`). It must not
        change the simulation; its time is not counted in the log's ``wall_time``. Default
        None: nothing is called (the loop is unchanged).
    """
    unwrapped = env.unwrapped
    obs, _ = env.reset(seed=seed, options=dict(options) if options else None)
    dt = _control_dt(unwrapped)
    limit = getattr(unwrapped, "episode_steps", None) or (env.spec.max_episode_steps if env.spec else None)
    bounds = [int(b) for b in (max_steps, limit) if b]
    if not bounds or min(bounds) < 1:
        raise InvalidInputError("the episode length is unknown: pass max_steps")
    n_steps = min(bounds)
    if hasattr(controller, "reset"):
        controller.reset()
    adaptive = isinstance(controller, AdaptiveNeuralController) and controller.learning
    n = int(np.shape(obs["qpos"])[0])
    stride = max(1, int(round(record_every / dt)))
    scene_stride = max(1, int(round(scene_every / dt))) if scene_every else 0
    record_sample = getattr(unwrapped, "record_sample", None)
    scene_sample = getattr(unwrapped, "scene_sample", None) if scene_stride else None
    motor_saturated = getattr(unwrapped, "motor_saturated", None)
    # the tracking error is the simulated joint angles': an environment whose sensors delay or
    # add noise (observes_true_state False) observes something else; otherwise obs["qpos"] is them
    sensed = not getattr(unwrapped, "observes_true_state", True)
    true_qpos = unwrapped.true_qpos if sensed else None

    errors = np.full((n_steps + 1, n), np.nan)
    torques = np.full((n_steps, n), np.nan)
    saturated = np.zeros((n_steps, n), dtype=bool) if motor_saturated is not None else None
    rows: dict[str, list] = {"t": [], "q": [], "q_ref": [], "tau": [], "compensation": [], "w_g": []}
    extras: dict[str, list] = {}
    scene: dict[str, list] = {"t": [], "pos": [], "quat": []}
    done, terminated, truncated, unstable = n_steps, False, False, None
    blas = threadpool_limits(blas_threads, user_api="blas") if blas_threads else contextlib.nullcontext()
    hooked = 0.0                             # time spent in step_hook (s), not the loop's
    start = time.perf_counter()
    with blas:
        for k in range(n_steps):
            if step_hook is not None:
                hooked -= time.perf_counter()
                step_hook(env, k, k * dt)
                hooked += time.perf_counter()
            errors[k] = (true_qpos() if sensed else obs["qpos"]) - obs["q_ref"]
            tau = controller.step(obs)
            torques[k] = tau
            if k % stride == 0:
                rows["t"].append(k * dt)
                rows["q"].append(np.array(true_qpos() if sensed else obs["qpos"], dtype=float))
                rows["q_ref"].append(np.array(obs["q_ref"], dtype=float))
                rows["tau"].append(np.array(tau, dtype=float))
                if adaptive:
                    rows["compensation"].append(controller.last_.compensation.sum(axis=0))
                    rows["w_g"].append(controller.weight_column_norms("G"))
                if record_sample is not None:
                    for key, value in record_sample().items():
                        extras.setdefault(key, []).append(value)
                if progress is not None:
                    progress(k, n_steps)
            if scene_sample is not None and k % scene_stride == 0:
                pos, quat = scene_sample()
                scene["t"].append(k * dt)
                scene["pos"].append(pos)
                scene["quat"].append(quat)
            obs, _, terminated, truncated, info = env.step(tau)
            if saturated is not None:
                saturated[k] = motor_saturated()
            if info.get("unstable"):
                unstable = str(info["unstable"])
            if terminated or truncated:
                done = k + 1
                break
        if step_hook is not None:
            hooked -= time.perf_counter()
            step_hook(env, done, done * dt)
            hooked += time.perf_counter()
    wall = time.perf_counter() - start - hooked
    errors[done] = (true_qpos() if sensed else obs["qpos"]) - obs["q_ref"]
    if progress is not None:
        progress(n_steps, n_steps)
    torques = torques[:done]
    counts = getattr(controller, "n_clipped_per_joint_", None)
    if counts is None:                       # a controller that does not count: commands at the bounds
        high = getattr(env.action_space, "high", None)
        counts = (np.count_nonzero(np.abs(torques) >= np.asarray(high), axis=0) if high is not None
                  else np.zeros(n, dtype=int))
    nbody = int(np.shape(scene["pos"][0])[0]) if scene["pos"] else 0
    return EpisodeLog(
        dt=dt, error=errors[:done + 1], torque=torques,
        t=np.array(rows["t"]), q=np.array(rows["q"]), q_ref=np.array(rows["q_ref"]), tau=np.array(rows["tau"]),
        compensation=np.array(rows["compensation"]) if adaptive else None,
        w_g_column_norms=np.array(rows["w_g"]) if adaptive else None,
        final_w_g_column_norms=controller.weight_column_norms("G") if adaptive else None,
        clipped_per_joint=np.array(counts, dtype=int),
        saturated=saturated[:done] if saturated is not None else None,
        extras={key: np.array(value) for key, value in extras.items()},
        scene_t=np.array(scene["t"]),
        body_pos=np.array(scene["pos"]) if scene["pos"] else np.zeros((0, nbody, 3)),
        body_quat=np.array(scene["quat"]) if scene["quat"] else np.zeros((0, nbody, 4)),
        terminated=bool(terminated), truncated=bool(truncated), unstable=unstable, wall_time=wall,
    )
