"""Closed-loop evaluation of the joint controllers on a Baxter environment (the paper's section V-A).

:func:`evaluate_tracking` runs one episode of ``BaxterTrack-v0`` (or another registered
Baxter environment) with one of the controllers of :mod:`.controller` and returns a dict of
metrics and decimated time series (Figs. 6-8 of the paper).

Section V-A reproduced (20 s circle, seed 0, defaults of
:meth:`.controller.AdaptiveNeuralController.for_baxter`; max |e| per joint for t >= 4 s, in mrad):

=============== ======= ======= ======= ======= ======= ======= ======= =========== ==========
0.94 kg          s0      s1      e0      e1      w0      w1      w2      violations  clipped
=============== ======= ======= ======= ======= ======= ======= ======= =========== ==========
rbfnn            0.32    0.30    0.20    0.087   0.056   0.041   0.058   0           0
no-nn            0.38    2.46    0.25    1.50    0.072   0.11    0.097   0           0
computed-torque  0.75    13.5    1.28    47.2    15.2    66.5    0.69    18,155      0
=============== ======= ======= ======= ======= ======= ======= ======= =========== ==========

With NN learning every joint stays within [-0.04, 0.04] rad from the end of the first
period on, for payloads 0-1.7 kg (worst joint 0.27, 0.30, 0.32, 0.42, 0.45, 3.5 mrad at 0,
0.5, 0.94, 1.5, 1.6, 1.7 kg; seeds 0-4 agree within 1%) and for an initial error of 0.05-0.1
rad on every joint (0.26 mrad). At 2.0 kg the circle is infeasible for any controller: s1
needs 52.1 N·m (built-in gravity compensation included) against its 50 N·m limit; s1 then
sags by up to 0.65 rad where it saturates. In simulation the barrier term of eq. (36) alone
is stiff (2,500 N·m/rad at delta_inf), so without NN learning the error also stays inside
the band (2.5 mrad at 0.94 kg, 11 mrad at 1.7 kg), 8x the error with learning; the
payload-free computed-torque baseline leaves the envelope from 0.94 kg on.

Metrics (arrays are per joint, shape (n,); series have one row per recorded sample):

================================== ========== ===============================================
key                                unit       meaning
================================== ========== ===============================================
``max_abs_error_after_transient``  rad        max |e| for t >= ``transient`` (default 4 s)
``max_abs_error``                  rad        max |e| over the episode
``rms_error``                      rad        RMS of e over the episode
``rms_error_after_transient``      rad        RMS of e for t >= ``transient``
``within_band_after_transient``    bool       all |e| <= ``band`` (default delta_inf) after it
                                              (None for an episode shorter than ``transient``)
``envelope_violations``            steps      steps with some joint outside the envelope (35)
``envelope_violations_per_joint``  steps      the same per joint
``clipped_torque_fraction``        -          share of (step, joint) commands clipped
``clipped_torque_fraction_per_joint`` -       the same per joint
``actuator_saturation_fraction``   -          share where the simulated motor (command +
                                              built-in gravity compensation) hit its limit
``peak_torque``                    N·m        max |tau| commanded (after clipping)
``peak_compensation``              N·m        max |NN torque| over the recorded samples (NaN
                                              for computed-torque)
``final_w_g_column_norms``         -          column norms of W_G at the end
``wall_time``, ``real_time_factor`` s, -     loop time (controller + env), simulated / wall
``t``                              s          recorded times (every ``record_every``)
``q``, ``q_ref``, ``error``        rad        joint angles, reference, error (Figs. 6-7)
``delta``                          rad        envelope delta(t)
``tau``                            N·m        commanded torque
``compensation``                   N·m        NN part M-hat v_d_dot + C-hat v_d + G-hat + r-hat (Fig. 8a)
``w_g_column_norms``               -          column norms of W_G over time (Fig. 8b)
``tool_pos``                       m          tool point (site ``tool``), base frame, (T, 3)
``scene_t``                        s          times of the scene samples (every ``scene_every``)
``body_pos``, ``body_quat``        m, -       every body's position (S, nbody, 3) and orientation
                                              (S, nbody, 4, w x y z) at ``scene_t`` (empty
                                              without ``scene_every``)
``task_info``                      -          the task's end-of-episode info (e.g. ``poured``,
                                              ``ink_error``, ``ink``), read after the last step
================================== ========== ===============================================

Plus ``controller``, ``env_id``, ``seed``, ``payload_mass`` (kg), ``duration`` (s), ``dt`` (s),
``n_steps``, ``delta0`` (rad, the envelope in use) and ``band`` (rad).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import InvalidInputError
from .controller import CONTROLLERS, AdaptiveNeuralController, make_controller
from .transform import Envelope, branch_bounds


def _make_env(env_id: str, duration: float, env_kwargs: Mapping[str, Any] | None) -> gym.Env:
    import importlib

    module, _, name = env_id.rpartition(":")
    importlib.import_module(module or "envs")       # registers the environments
    kwargs = dict(env_kwargs or {})
    if "duration" not in kwargs:
        creator = gym.envs.registration.load_env_creator(gym.spec(name).entry_point)
        if getattr(creator, "duration_is_episode", False):   # e.g. the circle: as long as asked
            kwargs["duration"] = duration
    return gym.make(name, **kwargs)


def evaluate_tracking(env_id: str = "BaxterTrack-v0", controller: str | object = "rbfnn", duration: float = 20.0,
                      seed: int = 0, env_options: Mapping[str, Any] | None = None, *, transient: float = 4.0,
                      band: float | None = None, record_every: float = 0.01,
                      env_kwargs: Mapping[str, Any] | None = None,
                      controller_kwargs: Mapping[str, Any] | None = None,
                      scene_every: float | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      blas_threads: int | None = 1) -> dict[str, Any]:
    """Run one closed-loop episode and measure the tracking.

    Parameters
    ----------
    env_id : str
        A registered environment (``"BaxterTrack-v0"`` or ``"envs:BaxterTrack-v0"``).
    controller : {"rbfnn", "no-nn", "computed-torque"} or controller object
        Which controller (built for the environment's control step and effort limits), or an
        object with ``step(obs) -> tau`` (and optionally ``reset()``).
    duration : float
        Episode length in s. Environments whose own reference lasts as long as asked
        (``duration_is_episode``, e.g. the circle) are built with it; the others' own
        references keep their speed (the pour's ``duration`` is its motion time), and the
        loop stops at the environment's end of the episode if that comes first.
    seed : int
        Reset seed (the initial joint angles' jitter).
    env_options : dict, optional
        ``reset(options=...)``, e.g. ``{"payload_mass": 1.5}``.
    transient : float
        Metrics "after transient" use t >= ``transient`` s (the first 4 s circle period).
    band : float, optional
        Error band of ``within_band_after_transient`` (rad); default the envelope's delta_inf.
    record_every : float
        Spacing of the recorded series in s.
    env_kwargs, controller_kwargs : dict, optional
        Extra ``gym.make`` and controller constructor arguments.
    scene_every : float, optional
        Also record every body's pose every this many s (for a 3-D replay of the scene).
    progress : callable, optional
        Called as ``progress(steps_done, n_steps)`` every recorded sample (progress bars).
    blas_threads : int or None, default 1
        BLAS threads during the episode (threadpoolctl; None leaves the pools alone). The
        controller's weight flush is one small matrix product every 32 steps; with
        OpenBLAS's thread pool it takes 8-15 ms instead of 0.6 ms whenever another core is
        busy (measured on 2 cores with one busy: 2.5x against 5.7x real time).

    Returns
    -------
    dict
        See the module docstring for the keys.
    """
    if isinstance(controller, str) and controller not in CONTROLLERS:
        raise InvalidInputError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if not (np.isfinite(duration) and duration > 0):
        raise InvalidInputError(f"duration must be > 0 s, got {duration!r}")
    env = _make_env(env_id, duration, env_kwargs)
    try:
        obs, _ = env.reset(seed=seed, options=dict(env_options) if env_options else None)
        unwrapped = env.unwrapped
        dt = float(unwrapped.control_dt)
        limits = np.asarray(env.action_space.high, dtype=float)
        if isinstance(controller, str):
            name = controller
            ctrl = make_controller(name, dt=dt, torque_limits=limits, config=getattr(unwrapped, "config", None),
                                   **dict(controller_kwargs or {}))
        else:
            name, ctrl = type(controller).__name__, controller
            if hasattr(ctrl, "reset"):
                ctrl.reset()
        adaptive = isinstance(ctrl, AdaptiveNeuralController)
        n = obs["qpos"].shape[0]
        n_steps = int(round(duration / dt))
        reference = getattr(unwrapped, "reference", None)        # a Baxter env's episode length
        if reference is not None and getattr(reference, "n_steps", None):
            n_steps = min(n_steps, int(reference.n_steps))
        stride = max(1, int(round(record_every / dt)))
        errors = np.full((n_steps + 1, n), np.nan)
        torques = np.full((n_steps, n), np.nan)
        saturated = np.zeros((n_steps, n), dtype=bool)
        series: dict[str, list] = {k: [] for k in ("t", "q", "q_ref", "tau", "compensation", "w_g_column_norms",
                                                   "tool_pos", "scene_t", "body_pos", "body_quat")}
        dof = unwrapped.handles.dof_adr
        data = unwrapped.data
        physics = unwrapped.physics
        scene_stride = max(1, int(round(scene_every / dt))) if scene_every else 0
        done = n_steps
        blas_limit = (threadpool_limits(blas_threads, user_api="blas") if blas_threads
                      else contextlib.nullcontext())
        start = time.perf_counter()
        with blas_limit:
            for k in range(n_steps):
                errors[k] = obs["qpos"] - obs["q_ref"]
                tau = ctrl.step(obs)
                torques[k] = tau
                if k % stride == 0:
                    series["t"].append(k * dt)
                    series["q"].append(obs["qpos"])
                    series["q_ref"].append(obs["q_ref"])
                    series["tau"].append(np.array(tau, dtype=float))
                    series["tool_pos"].append(physics.tool_position())
                    if progress is not None:
                        progress(k, n_steps)
                    if adaptive:
                        series["compensation"].append(ctrl.last_.compensation.sum(axis=0))
                        series["w_g_column_norms"].append(ctrl.weight_column_norms("G"))
                    else:
                        series["compensation"].append(np.full(n, np.nan))
                        series["w_g_column_norms"].append(np.full(n, np.nan))
                if scene_stride and k % scene_stride == 0:
                    series["scene_t"].append(k * dt)
                    series["body_pos"].append(data.xpos.copy())
                    series["body_quat"].append(data.xquat.copy())
                obs, _, terminated, truncated, _ = env.step(tau)
                saturated[k] = np.abs(data.qfrc_actuator[dof]) >= limits * (1 - 1e-9)
                if terminated or truncated:
                    done = k + 1
                    break
        wall = time.perf_counter() - start
        errors[done] = obs["qpos"] - obs["q_ref"]
        errors, torques, saturated = errors[:done + 1], torques[:done], saturated[:done]
        counts = getattr(ctrl, "n_clipped_per_joint_", None)
        if counts is None:                       # a foreign controller: count commands at the limit
            counts = np.count_nonzero(np.abs(torques) >= limits, axis=0)
        clipped_share = np.asarray(counts, dtype=float) / max(done, 1)
        task_info = dict(unwrapped.task.info(physics))
        if progress is not None:
            progress(n_steps, n_steps)
        payload = float(unwrapped.physics.payload_mass) if hasattr(unwrapped, "physics") else float("nan")
        final_norms = ctrl.weight_column_norms("G") if adaptive else np.full(n, np.nan)
    finally:
        env.close()

    envelope = ctrl._envelope if adaptive else Envelope()
    t_all = np.arange(done + 1) * dt
    delta_all = envelope.delta(t_all)
    lo, hi = branch_bounds(errors[0], envelope.sigma)
    z = errors / delta_all[:, None]
    violated = (z <= -lo) | (z >= hi)
    after = t_all >= transient - 1e-9
    band = envelope.delta_inf if band is None else float(band)
    max_after = np.abs(errors[after]).max(axis=0) if after.any() else np.full(n, np.nan)
    series_arrays = {key: np.array(value) for key, value in series.items()}
    if not series["scene_t"]:
        nbody = unwrapped.model.nbody
        series_arrays["body_pos"] = np.zeros((0, nbody, 3))
        series_arrays["body_quat"] = np.zeros((0, nbody, 4))
    t_series = series_arrays["t"]
    return {
        "controller": name, "env_id": env_id, "seed": seed, "payload_mass": payload,
        "duration": done * dt, "dt": dt, "n_steps": done, "delta0": envelope.delta0, "band": band,
        "max_abs_error_after_transient": max_after,
        "max_abs_error": np.abs(errors).max(axis=0),
        "rms_error": np.sqrt(np.mean(errors ** 2, axis=0)),
        "rms_error_after_transient": (np.sqrt(np.mean(errors[after] ** 2, axis=0)) if after.any()
                                      else np.full(n, np.nan)),
        "within_band_after_transient": bool(np.all(max_after <= band)) if after.any() else None,
        "envelope_violations": int(np.count_nonzero(violated.any(axis=1))),
        "envelope_violations_per_joint": np.count_nonzero(violated, axis=0),
        "clipped_torque_fraction": float(clipped_share.mean()),
        "clipped_torque_fraction_per_joint": clipped_share,
        "actuator_saturation_fraction": float(saturated.mean()) if saturated.size else 0.0,
        "peak_torque": np.abs(torques).max(axis=0),
        "peak_compensation": (np.abs(series_arrays["compensation"]).max(axis=0) if adaptive
                              else np.full(n, np.nan)),
        "final_w_g_column_norms": final_norms,
        "wall_time": wall, "real_time_factor": done * dt / wall if wall > 0 else float("inf"),
        "t": t_series,
        "q": series_arrays["q"], "q_ref": series_arrays["q_ref"],
        "error": series_arrays["q"] - series_arrays["q_ref"],
        "delta": envelope.delta(t_series),
        "tau": series_arrays["tau"], "compensation": series_arrays["compensation"],
        "w_g_column_norms": series_arrays["w_g_column_norms"],
        "tool_pos": series_arrays["tool_pos"], "scene_t": series_arrays["scene_t"],
        "body_pos": series_arrays["body_pos"], "body_quat": series_arrays["body_quat"],
        "task_info": task_info,
    }
