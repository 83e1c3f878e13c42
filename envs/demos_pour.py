"""Demonstrations of the pouring task (section V-B1, fig. 9): a person guides the arm and pours.

:func:`pour_demonstrations` simulates kinesthetic teaching on a :class:`envs.pour.BaxterPourEnv`'s
physics with :func:`envs.kinesthetic.guide` in joint mode: the person moves s0, e1, w0 and w1
(the compliant hand pulls them towards a plan; the recorded motion lags and sags a little, the
container and the water are not gravity-compensated) and holds s1, e0 and w2 at their start
values. The water really is poured during the demonstration (into the cup at
:data:`~envs.tasks.pour.DEMONSTRATED_CUP`).

The plan is the nominal pour of :mod:`envs.tasks.pour` (:func:`~envs.tasks.pour.pour_plan`:
minimum-jerk profiles from :data:`~envs.tasks.pour.POUR_START` to
:data:`~envs.tasks.pour.POUR_GOAL`, s0/e1/w1 first, the w0 tilt later). Each demonstration's
plan differs by

* **duration**: 4 s +- 10 % (uniform);
* **amplitude**: each moving joint's excursion (goal - start) scaled by 1 +- 5 % (uniform,
  independently per joint), so the goals differ between demonstrations;
* **timing**: the tilt starts at 35 % +- 5 % of the motion, the translation ends at
  60 % +- 3 %;
* **tremor**: on each moving joint a sinusoid of 1 mrad +- 30 % at 8 +- 1 Hz with a random
  phase, faded in and out with ``sin^2`` over the motion (so the plan starts and ends at rest).

Each demonstration starts at rest (0.2 s, after the arm and the water have settled for 0.5 s,
not recorded) and ends at rest (0.3 s at the goal). Joint angles ``left_s0`` ... ``left_w2``
are recorded at 100 Hz with 2e-4 rad encoder noise. The same seed gives identical
demonstrations; demonstration i depends only on (seed, i).

Units: rad, s; positions in m, base frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dmp_pipeline import DemoSet
from dmp_pipeline.validation import check_int

from .kinesthetic import Recording, guide
from .pour import BaxterPourEnv
from .robot import JOINT_NAMES
from .tasks.pour import (
    DEMONSTRATED_CUP,
    MOVE_END,
    MOVING_JOINTS,
    POUR_DURATION,
    POUR_GOAL,
    POUR_START,
    TILT_START,
    pour_plan,
)

_TABLE_DT = 0.001  # s, the physics step

__all__ = ["PourDemo", "PourDemonstratorConfig", "PourPlan", "plan_pour", "pour_demonstrations",
           "record_pours"]


@dataclass(frozen=True)
class PourDemonstratorConfig:
    """How the simulated person pours (see the module docstring).

    Parameters
    ----------
    duration : float
        Mean motion time in s (excluding the holds).
    duration_spread : float
        Relative spread of the motion time (uniform, +-).
    amplitude_spread : float
        Relative spread of each moving joint's excursion (uniform, +-).
    tilt_start, tilt_start_spread : float
        When the tilt (w0) starts, as a fraction of the motion time, and its spread (+-).
    move_end, move_end_spread : float
        When s0, e1, w1 arrive, as a fraction of the motion time, and its spread (+-).
    tremor, tremor_frequency, tremor_frequency_spread : float
        Tremor amplitude (rad; each joint's is scaled by U(0.7, 1.3)), frequency (Hz) and its
        spread (+- Hz).
    hold_start, hold_end : float
        Recorded time at rest at the start and at the end (s).
    settle : float
        Time (s, not recorded) the arm and the water settle at the start pose before recording.
    encoder_noise : float
        Standard deviation of the joint encoders' noise (rad).
    """

    duration: float = POUR_DURATION
    duration_spread: float = 0.10
    amplitude_spread: float = 0.05
    tilt_start: float = TILT_START
    tilt_start_spread: float = 0.05
    move_end: float = MOVE_END
    move_end_spread: float = 0.03
    tremor: float = 1e-3
    tremor_frequency: float = 8.0
    tremor_frequency_spread: float = 1.0
    hold_start: float = 0.2
    hold_end: float = 0.3
    settle: float = 0.5
    encoder_noise: float = 2e-4

    def __post_init__(self) -> None:
        for name in ("duration", "tremor_frequency"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PourDemonstratorConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("amplitude_spread", "tilt_start_spread", "move_end_spread", "tremor",
                     "tremor_frequency_spread", "hold_start", "hold_end", "settle", "encoder_noise"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PourDemonstratorConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 <= self.duration_spread < 1:
            raise ValueError(f"PourDemonstratorConfig.duration_spread must be in [0, 1), "
                             f"got {self.duration_spread!r}")
        low = self.tilt_start - self.tilt_start_spread
        high = self.move_end + self.move_end_spread
        if not (0 <= low and high <= 1 and self.move_end - self.move_end_spread > 0
                and self.tilt_start + self.tilt_start_spread < 1):
            raise ValueError("PourDemonstratorConfig: tilt_start and move_end (with their spreads) "
                             "must stay within (0, 1)")


@dataclass(frozen=True)
class PourPlan:
    """The hand's joint-space target for one demonstration.

    Attributes
    ----------
    start, goal : ndarray (7,)
        Start and goal (rad, s0..w2); the held joints have goal = start.
    duration : float
        Motion time (s), between ``hold_start`` and ``hold_start + duration``.
    tilt_start, move_end : float
        Fractions of the motion time (see :func:`envs.tasks.pour.pour_plan`).
    tremor_amplitude, tremor_frequency, tremor_phase : ndarray (7,)
        Tremor per joint (rad, Hz, rad); zero amplitude on the held joints.
    hold_start, hold_end : float
        Time at rest before and after the motion (s).
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    tilt_start: float
    move_end: float
    tremor_amplitude: np.ndarray
    tremor_frequency: np.ndarray
    tremor_phase: np.ndarray
    hold_start: float
    hold_end: float

    @property
    def total(self) -> float:
        """Recorded time (s): holds plus motion."""
        return self.hold_start + self.duration + self.hold_end

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Target joint angles (T, 7) rad at times ``t`` (T,) s."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tau = t - self.hold_start
        q = pour_plan(tau, self.start, self.goal, self.duration, move_end=self.move_end,
                      tilt_start=self.tilt_start)[0]
        s = np.clip(tau / self.duration, 0.0, 1.0)[:, None]
        envelope = np.sin(np.pi * s) ** 2
        tremor = self.tremor_amplitude * np.sin(2.0 * np.pi * self.tremor_frequency * tau[:, None]
                                                + self.tremor_phase)
        return q + envelope * tremor

    def __call__(self, time: float) -> np.ndarray:
        """Target joint angles (7,) rad at ``time`` s (``guide``'s ``joint_plan``).

        Read from a table sampled every 1 ms (built on the first call) at 1 ms multiples, as
        ``guide`` asks; evaluated exactly at other times.
        """
        k = time / _TABLE_DT
        index = int(round(k))
        if abs(k - index) > 1e-6:
            return self.sample(np.array([time]))[0]
        table = self.__dict__.get("_table")
        if table is None:
            table = self.sample(np.arange(int(round(self.total / _TABLE_DT)) + 1) * _TABLE_DT)
            object.__setattr__(self, "_table", table)
        return table[min(index, len(table) - 1)] if index >= 0 else self.start.copy()


@dataclass(frozen=True)
class PourDemo:
    """One simulated demonstration.

    Attributes
    ----------
    recording : Recording
        As recorded at 100 Hz: ``t`` (T,) s, ``q`` (T, 7) rad with encoder noise, ``tool`` (T, 3) m.
    plan : PourPlan
        The hand's target.
    poured, spilled, remaining : float
        Shares of the spheres in the cup, elsewhere and still in the container after the
        demonstration (measured ``measure_time`` s after its end, default the env's
        ``settle_time`` of 1.5 s, with the hand holding the final pose).
    """

    recording: Recording
    plan: PourPlan
    poured: float
    spilled: float
    remaining: float


def plan_pour(rng: np.random.Generator, config: PourDemonstratorConfig | None = None) -> PourPlan:
    """Draw one demonstration's plan from ``rng`` (see the module docstring for the model)."""
    cfg = config or PourDemonstratorConfig()
    start = np.array(POUR_START, dtype=float)
    nominal = np.array(POUR_GOAL, dtype=float)
    moving = list(MOVING_JOINTS)
    duration = cfg.duration * (1.0 + rng.uniform(-cfg.duration_spread, cfg.duration_spread))
    goal = nominal.copy()
    scale = 1.0 + rng.uniform(-cfg.amplitude_spread, cfg.amplitude_spread, len(moving))
    goal[moving] = start[moving] + scale * (nominal[moving] - start[moving])
    tilt_start = cfg.tilt_start + rng.uniform(-cfg.tilt_start_spread, cfg.tilt_start_spread)
    move_end = cfg.move_end + rng.uniform(-cfg.move_end_spread, cfg.move_end_spread)
    amplitude = np.zeros(7)
    amplitude[moving] = cfg.tremor * rng.uniform(0.7, 1.3, len(moving))
    frequency = np.full(7, cfg.tremor_frequency)
    frequency[moving] += rng.uniform(-cfg.tremor_frequency_spread, cfg.tremor_frequency_spread, len(moving))
    phase = rng.uniform(0.0, 2.0 * np.pi, 7)
    return PourPlan(start, goal, float(duration), float(tilt_start), float(move_end), amplitude, frequency,
                    phase, cfg.hold_start, cfg.hold_end)


def _hold(target: np.ndarray):
    return lambda t: target


def record_pours(n: int = 5, seed: int = 0, *, config: PourDemonstratorConfig | None = None,
                 env: BaxterPourEnv | None = None, cup_pos: tuple[float, float, float] = DEMONSTRATED_CUP,
                 measure_time: float | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[PourDemo]:
    """Simulate ``n`` demonstrations (see the module docstring) and return them in full.

    Parameters
    ----------
    n : int
        Number of demonstrations (>= 1).
    seed : int
        Seed; demonstration i uses ``numpy.random.default_rng([seed, i])``.
    config : PourDemonstratorConfig, optional
        The person's model.
    env : BaxterPourEnv, optional
        Environment whose physics is guided (its state is overwritten); a new one (default
        sphere count) if omitted.
    cup_pos : (3,) floats
        Where the cup stands (m, base frame).
    measure_time : float, optional
        Time (s) after the recording, holding the goal, before the shares are measured;
        the env's ``settle_time`` if omitted.
    progress : callable, optional
        Called as ``progress(done, n)`` after each demonstration (progress bars).
    """
    n = check_int("n", n, minimum=1)
    cfg = config or PourDemonstratorConfig()
    env = env if env is not None else BaxterPourEnv()
    physics = env.unwrapped.physics
    task = env.unwrapped.task
    wait = task.settle_time if measure_time is None else float(measure_time)
    demos = []
    for i in range(int(n)):
        rng = np.random.default_rng([int(seed), i])
        plan = plan_pour(rng, cfg)
        env.reset(seed=int(rng.integers(2**31)), options={"initial_qpos": plan.start, "cup_pos": cup_pos})
        if cfg.settle > 0:
            guide(physics, cfg.settle, joint_plan=_hold(plan.start), encoder_noise=0.0)
        recording = guide(physics, plan.total, joint_plan=plan, encoder_noise=cfg.encoder_noise, rng=rng)
        if wait > 0:
            guide(physics, wait, joint_plan=_hold(plan.sample(np.array([plan.total]))[0]), encoder_noise=0.0)
        poured, spilled, remaining = task.shares(physics)
        demos.append(PourDemo(recording, plan, poured, spilled, remaining))
        if progress is not None:
            progress(i + 1, int(n))
    return demos


def pour_demonstrations(n: int = 5, seed: int = 0, **kw) -> DemoSet:
    """``n`` simulated pouring demonstrations as a :class:`DemoSet` (joint angles, rad, 100 Hz).

    DOF names ``left_s0`` ... ``left_w2``; each demonstration starts and ends at rest. Keyword
    arguments go to :func:`record_pours` (``config``, ``env``, ``cup_pos``, ``measure_time``,
    ``progress``).
    The same ``seed`` gives identical demonstrations.
    """
    demos = record_pours(n, seed, **kw)
    return DemoSet.from_arrays([d.recording.q for d in demos], times=[d.recording.t for d in demos],
                               names=JOINT_NAMES, space="joint")
