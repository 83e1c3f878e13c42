"""Closed-loop tracking evaluation on the Baxter environments (the paper's section V-A).

:func:`evaluate_tracking` is a convenience over three separate pieces: it builds the
environment and (by name) the controller, runs one episode with
:func:`envs.episode.run_episode` (an :class:`~dmp_pipeline.control.EpisodeLog`), measures it
with :func:`dmp_pipeline.control.tracking_metrics`, and asks the task for its own outcome
(:meth:`envs.tasks.base.Task.outcome`: poured share, ink error, ...). The result is a
:class:`TrackingResult`; ``to_dict()`` gives its numbers and series by name for JSON and files.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from dmp_pipeline.control import (
    DEFAULT_TRANSIENT,
    AdaptiveNeuralController,
    Envelope,
    EpisodeLog,
    TrackingMetrics,
    tracking_metrics,
)
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_duration

from .robot.controllers import CONTROLLERS, make_controller

#: Time series of a :class:`TrackingResult` (one row per recorded sample; see ``to_dict``).
SERIES_KEYS = ("t", "q", "q_ref", "error", "delta", "tau", "compensation", "w_g_column_norms",
               "tool_pos", "scene_t", "body_pos", "body_quat")


@dataclass(eq=False)
class TrackingResult:
    """One closed-loop episode: who ran it, its log, its tracking metrics and the task's outcome.

    Attributes
    ----------
    controller : str
        The controller's name (``"rbfnn"``, ``"no-nn"``, ``"computed-torque"`` or a class name).
    adaptive : bool
        Whether the controller learned NN compensation (its series are in the log; False for
        ``no-nn``, whose weights are held at zero, and for ``computed-torque``).
    env_id : str
    seed : int or None
    payload_mass : float
        Payload at the tool point (kg; NaN if the environment has none).
    log : EpisodeLog
    metrics : TrackingMetrics
    envelope : Envelope
        The envelope the controller used (eq. 30).
    task : dict
        The task's outcome (:meth:`envs.tasks.base.Task.outcome`); arrays among its values
        (e.g. the ink trace) are kept out of JSON summaries.
    task_summary : str
        The task's one-phrase outcome (:meth:`envs.tasks.base.Task.describe`), ``-`` if none.
    actuation : dict or None
        The environment's actuation parameters (:class:`envs.robot.actuation.Actuation`), None if
        it has none.
    gains : dict or None
        The adaptive controller's ``k1``, ``k2``, ``barrier`` (per joint) and learning factors
        ``joint_scale``; None for another controller.
    """

    controller: str
    adaptive: bool
    env_id: str
    seed: int | None
    payload_mass: float
    log: EpisodeLog
    metrics: TrackingMetrics
    envelope: Envelope
    task: dict[str, Any] = field(default_factory=dict)
    task_summary: str = "-"
    task_object: Any = field(default=None, repr=False)
    actuation: dict[str, Any] | None = None
    gains: dict[str, Any] | None = None

    def check(self, name: str, wanted: Any, demo_stats: Mapping[str, float] | None = None) -> Any:
        """The task's check ``name`` on this episode (:meth:`envs.tasks.base.Task.check`); an
        unstable simulation fails every check."""
        if self.task_object is None:
            raise InvalidInputError(f"{self.env_id} has no task checks (asked for {name!r})")
        result = self.task_object.check(name, wanted, self.task, demo_stats)
        if not self.metrics.stable:
            return type(result)(result.value, result.threshold, False, self.log.unstable or "unstable")
        return result

    def series(self) -> dict[str, np.ndarray]:
        """The recorded time series by :data:`SERIES_KEYS` (compensation and W_G norms are NaN
        for a controller without NN; body poses empty without scene recording), and the task's
        progress ``progress_<name>`` (T,) where the task reports one (:meth:`Task.progress`)."""
        log = self.log
        n, rows = log.n_joints, len(log.t)
        nan = np.full((rows, n), np.nan)
        tool = log.extras.get("tool_pos", np.zeros((rows, 3)) * np.nan)
        return {
            "t": log.t, "q": log.q, "q_ref": log.q_ref, "error": log.q - log.q_ref if rows else log.q,
            "delta": np.asarray(self.envelope.delta(log.t), dtype=float), "tau": log.tau,
            "compensation": log.compensation if log.compensation is not None else nan,
            "w_g_column_norms": log.w_g_column_norms if log.w_g_column_norms is not None else nan,
            "tool_pos": tool, "scene_t": log.scene_t, "body_pos": log.body_pos, "body_quat": log.body_quat,
            **{key: np.asarray(value, dtype=float) for key, value in log.extras.items()
               if key.startswith("progress_")},
        }

    def summary(self) -> dict[str, Any]:
        """The numbers (no time series): identity, settings and metrics."""
        log = self.log
        return {"controller": self.controller, "adaptive": self.adaptive, "env_id": self.env_id, "seed": self.seed,
                "payload_mass": self.payload_mass, "duration": log.duration, "dt": log.dt, "n_steps": log.n_steps,
                "unstable": log.unstable, "actuation": self.actuation, "gains": self.gains,
                **self.metrics.to_dict()}

    def to_dict(self) -> dict[str, Any]:
        """:meth:`summary`, :meth:`series` and ``task_info`` (the task's outcome) in one dict."""
        return {**self.summary(), **self.series(), "task_info": dict(self.task)}


def make_env(env_id: str, duration: float | None = None, env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """``gym.make`` of ``env_id`` (``"Name-v0"`` or ``"module:Name-v0"``; the module, default
    ``envs``, is imported to register it). ``duration`` (s) is passed to environments whose
    constructor's duration is the episode's length (``duration_is_episode``, e.g. the circle)."""
    module, _, name = env_id.rpartition(":")
    try:
        importlib.import_module(module or "envs")
        entry_point = gym.spec(name).entry_point
    except (ImportError, gym.error.Error) as exc:
        raise InvalidInputError(f"unknown environment {env_id!r}: {exc}") from None
    kwargs = dict(env_kwargs or {})
    if duration is not None and "duration" not in kwargs:
        creator = (gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str)
                   else entry_point)
        if getattr(creator, "duration_is_episode", False):
            kwargs["duration"] = duration
    return gym.make(name, **kwargs)


def evaluate_tracking(env_id: str = "BaxterTrack-v0", controller: str | object = "rbfnn", duration: float = 20.0,
                      seed: int = 0, env_options: Mapping[str, Any] | None = None, *,
                      transient: float = DEFAULT_TRANSIENT, band: float | None = None, record_every: float = 0.01,
                      env_kwargs: Mapping[str, Any] | None = None,
                      controller_kwargs: Mapping[str, Any] | None = None, scene_every: float | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      blas_threads: int | None = 1, gains: str = "auto",
                      step_hook: Callable[[gym.Env, int, float], None] | None = None) -> TrackingResult:
    """Build, run and measure one closed-loop episode.

    Parameters
    ----------
    env_id : str
        A registered environment (``"BaxterTrack-v0"`` or ``"envs:BaxterTrack-v0"``).
    controller : {"rbfnn", "no-nn", "computed-torque"} or controller object
        By name (built for the environment's control step, effort limits and configuration by
        :func:`envs.robot.make_controller`), or an object with ``step(obs) -> tau``.
    duration : float
        Episode length (s). Environments whose own reference lasts as long as asked (the
        circle) are built with it; the others keep their reference's speed, and the episode
        stops at their end if that comes first.
    seed : int
        Reset seed.
    env_options : dict, optional
        ``reset(options=...)``, e.g. ``{"payload_mass": 1.5}``.
    transient, band :
        See :func:`dmp_pipeline.control.tracking_metrics` (s, rad).
    record_every, scene_every, progress, blas_threads, step_hook :
        See :func:`envs.episode.run_episode` (``step_hook``: e.g. a video recorder's frames).
    env_kwargs, controller_kwargs : dict, optional
        Extra ``gym.make`` and controller constructor arguments, e.g. ``env_kwargs={"actuation":
        "baxter"}`` (:mod:`envs.robot.actuation`).
    gains : {"auto", "paper", "designed"}
        Gains of a controller built by name (:func:`envs.robot.make_controller`): "designed" for
        the environment's actuation, "paper" our reading of the paper, "auto" the paper's under
        ideal actuation and designed otherwise. Ignored when ``controller_kwargs`` gives ``gains``.
    """
    from .episode import run_episode

    if isinstance(controller, str) and controller not in CONTROLLERS:
        raise InvalidInputError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    duration = check_duration("duration", duration)
    env = make_env(env_id, duration, env_kwargs)
    try:
        unwrapped = env.unwrapped
        dt = float(unwrapped.control_dt)
        if isinstance(controller, str):
            name = controller
            options = dict(controller_kwargs or {})
            options.setdefault("gains", gains)
            ctrl = make_controller(name, dt=dt, torque_limits=np.asarray(env.action_space.high, dtype=float),
                                   config=getattr(unwrapped, "config", None),
                                   actuation=getattr(unwrapped, "actuation", None), **options)
        else:
            name, ctrl = type(controller).__name__, controller
        log = run_episode(env, ctrl, seed=seed, options=env_options, max_steps=int(round(duration / dt)),
                          record_every=record_every, scene_every=scene_every, progress=progress,
                          blas_threads=blas_threads, step_hook=step_hook)
        adaptive = log.adaptive
        envelope = ctrl.envelope_ if isinstance(ctrl, AdaptiveNeuralController) else Envelope()
        outcome = unwrapped.episode_outcome(log) if hasattr(unwrapped, "episode_outcome") else {}
        task = getattr(unwrapped, "task", None)
        summary = task.describe(outcome) if task is not None else "-"
        physics = getattr(unwrapped, "physics", None)
        payload = float(physics.payload_mass) if physics is not None else float("nan")
        actuation = getattr(unwrapped, "actuation", None)
        actuation = actuation.as_dict() if hasattr(actuation, "as_dict") else None
        gains = ({"k1": ctrl.k1.tolist(), "k2": ctrl.k2.tolist(), "barrier": ctrl.barrier.tolist(),
                  "joint_scale": np.broadcast_to(ctrl.joint_scale, (ctrl.n,)).tolist()}
                 if isinstance(ctrl, AdaptiveNeuralController) else None)
    finally:
        env.close()
    metrics = tracking_metrics(log, envelope, transient=transient, band=band)
    return TrackingResult(controller=name, adaptive=adaptive, env_id=env_id, seed=seed, payload_mass=payload,
                          log=log, metrics=metrics, envelope=envelope, task=outcome, task_summary=summary,
                          task_object=task, actuation=actuation, gains=gains)
