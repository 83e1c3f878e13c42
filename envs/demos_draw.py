"""Demonstrations of the drawing task (section V-B2, fig. 13(b)): a person draws the sinusoid.

:func:`draw_demonstrations` simulates kinesthetic teaching on a :class:`envs.draw.BaxterDrawEnv`'s
physics with :func:`envs.kinesthetic.guide` in cartesian mode: the person holds the wrist
(the compliant hand pulls the tool point towards a plan and holds the gripper pointing down,
so the recorded motion lags 3-5 mm behind the plan and its small features are smoothed) and
draws the target sinusoid on the paper, "defective and irregular" as in fig. 13(b). Each
demonstration's plan (:func:`plan_drawing`, defaults of :class:`DemonstratorConfig`) differs by

* **timing**: its own drawing time (6 s +- 10 %) and a non-uniform speed along the curve:
  the minimum-jerk progress of a warped time ``w(s) = s + sum_k c_k sin(k pi s) / (k pi)``,
  k = 1, 2, 3, |c_k| <= 0.06 (the speed at a given phase differs by up to +-18 %);
* **amplitude**: the sinusoid's amplitude is off by 10-15 % (random magnitude, signs
  alternating in a shuffled order), the set's errors then centred so that the person has no
  systematic bias (:func:`amplitude_errors`);
* **wobble**: slow in-plane deviations, three sinusoids per axis (0.3-1 Hz, random phases),
  1 mm RMS per axis (peaks of 2-3 mm), and a physiological **tremor** (8-12 Hz, 0.2 mm RMS
  per axis in the plan, filtered by the compliant hand), both faded in and out with
  ``sin^2(pi s)``; the pressure varies too (the tip 1 +- 0.3 mm into the paper);
* **end point**: the curve's end moved by up to +-1 mm in x and y (blended in along the
  curve, so every demonstration starts exactly at the curve's start).

Each demonstration starts at rest at the start of the curve (zero velocity and acceleration)
and ends at rest at its end after a 0.3 s hold. Joint angles are recorded at 100 Hz with
2e-4 rad encoder noise. The task-space demonstrations are the tool point as ``guide``
records it (true kinematics); ``tool_source="encoders"`` gives the forward kinematics of the
noisy recorded joints instead (see :func:`draw_demonstrations` for why that is not the
default). The ink each demonstration leaves on the paper is recorded too (:class:`DrawingDemo`).

Why these magnitudes: the GMM-DMP forcing targets (eq. 5) are second derivatives divided by
the phase, so fast irregularities (a 0.8-3 Hz wobble of 2 mm, or 0.2 mm of white noise from the
encoders) dominate them and the reproduction comes out worse than the demonstrations. With
the defaults, the mean ink error of five demonstrations is about 2 mm, and a GMM-DMP
reproduction (``GMMDMP()`` with its defaults since issue 11, rolled out without the robot) is
closer to the target in 23 of 24 seeds (median ratio 0.18; seed 10: 2.8 against 1.9 mm); with the
old defaults (an 11-sample window, K <= 10) it was 22 of 24, median 0.4. Its jerk is 4 orders of
magnitude lower (the tremor dominates the demos').

:func:`lasa_draw_demonstrations` places the LASA "Sine" handwriting demonstrations on the
paper as task-space (tool-point) demonstrations. :func:`task_to_joint_reference` turns a
task-space trajectory (e.g. a GMM-DMP rollout) into a joint reference by IK.

Every position is in m, base frame; times in s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from dmp_pipeline import DemoSet
from dmp_pipeline.dmp import minimum_jerk
from dmp_pipeline.trajectory import TASK_SPACE_NAMES

from .draw import BaxterDrawEnv
from .kinesthetic import Recording, guide
from .robot import GRIPPER_DOWN, JOINT_NAMES, IKSolver, solve_path
from .tasks.draw import (
    DRAW_TOOL_Z,
    PAPER_CENTRE,
    PRESS_DEPTH,
    TARGET_AMPLITUDE,
    TARGET_Y_END,
    TARGET_Y_START,
    on_paper,
    target_x,
    task_to_joint_reference,
)

__all__ = ["TASK_NAMES", "DemonstratorConfig", "DrawingDemo", "DrawingPlan", "amplitude_errors",
           "draw_demonstrations", "lasa_draw_demonstrations", "plan_drawing", "record_drawings",
           "task_to_joint_reference"]

#: DOF names of the task-space demonstrations (tool point, m, base frame).
TASK_NAMES = TASK_SPACE_NAMES


@dataclass(frozen=True)
class DemonstratorConfig:
    """How the simulated person draws (see the module docstring).

    Parameters
    ----------
    duration : float
        Mean drawing time in s (excluding the holds).
    duration_spread : float
        Relative spread of the drawing time (uniform, +-).
    timing_warp : float
        Bound of the time-warp coefficients c_k (< 1/3 keeps the progress monotonic).
    amplitude_error : (float, float)
        Range of the magnitude of each demonstration's relative amplitude error.
    wobble : float
        RMS of the in-plane wobble per axis (m).
    wobble_band : (float, float)
        Frequency range of the wobble's components (Hz).
    tremor, tremor_band : float, (float, float)
        RMS (m) per in-plane axis and frequency range (Hz) of a physiological tremor in the
        hand's plan (three sinusoids per axis; the compliant hand filters it).
    press_depth, press_wobble : float
        Mean depth of the tip below the paper surface and its variation (m).
    end_jitter : float
        Bound of the end point's displacement in x and y (m).
    hold_start, hold_end : float
        Time at rest at the start and at the end (s).
    encoder_noise : float
        Standard deviation of the joint encoders' noise (rad).
    """

    duration: float = 6.0
    duration_spread: float = 0.1
    timing_warp: float = 0.06
    amplitude_error: tuple[float, float] = (0.10, 0.15)
    wobble: float = 0.001
    wobble_band: tuple[float, float] = (0.3, 1.0)
    tremor: float = 0.0002
    tremor_band: tuple[float, float] = (8.0, 12.0)
    press_depth: float = PRESS_DEPTH
    press_wobble: float = 0.0003
    end_jitter: float = 0.001
    hold_start: float = 0.0
    hold_end: float = 0.3
    encoder_noise: float = 2e-4

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ValueError(f"DemonstratorConfig.duration must be > 0 s, got {self.duration!r}")
        for name in ("hold_start", "hold_end"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"DemonstratorConfig.{name} must be >= 0 s, got {getattr(self, name)!r}")
        if not 0 <= self.timing_warp < 1 / 3:
            raise ValueError(f"DemonstratorConfig.timing_warp must be in [0, 1/3), got {self.timing_warp!r}")
        if not 0 <= self.duration_spread < 1:
            raise ValueError(f"DemonstratorConfig.duration_spread must be in [0, 1), got {self.duration_spread!r}")
        low, high = self.amplitude_error
        if not 0 <= low <= high < 1:
            raise ValueError(f"DemonstratorConfig.amplitude_error must be (low, high) with 0 <= low <= high < 1, "
                             f"got {self.amplitude_error!r}")
        for name in ("wobble", "tremor", "press_wobble", "end_jitter", "encoder_noise"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"DemonstratorConfig.{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class DrawingPlan:
    """The hand's target for one demonstration, sampled every ``dt`` s.

    Attributes
    ----------
    t : ndarray (T,)
        Times (s) from 0 to the end of the final hold.
    positions : ndarray (T, 3)
        Tool-point targets (m, base frame).
    amplitude : float
        The sinusoid's amplitude in this demonstration (m).
    drawing_time : float
        Time spent moving along the curve (s).
    """

    t: np.ndarray
    positions: np.ndarray
    amplitude: float
    drawing_time: float
    dt: float = 0.001

    @property
    def duration(self) -> float:
        """Total duration (s), holds included."""
        return float(self.t[-1])

    def __call__(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Target ``(position (3,) m, GRIPPER_DOWN)`` at ``time`` s (held past the end)."""
        k = min(int(round(time / self.dt)), len(self.t) - 1)
        return self.positions[k], GRIPPER_DOWN


@dataclass(frozen=True)
class DrawingDemo:
    """One simulated demonstration.

    Attributes
    ----------
    recording : Recording
        As recorded at 100 Hz: ``t`` (T,) s, ``q`` (T, 7) rad with encoder noise,
        ``tool`` (T, 3) m, the tool-point positions (true kinematics).
    tool_encoders : ndarray (T, 3)
        Tool-point positions from the forward kinematics of the recorded (noisy) joints (m),
        what the robot's endpoint state would report.
    ink : ndarray (n, 2)
        The ink the demonstration left on the paper (m).
    plan : DrawingPlan
        The hand's target.
    """

    recording: Recording
    tool_encoders: np.ndarray
    ink: np.ndarray
    plan: DrawingPlan


def amplitude_errors(rng: np.random.Generator, n: int,
                     config: DemonstratorConfig | None = None) -> np.ndarray:
    """Relative amplitude errors (n,) of a set of demonstrations: magnitudes U(low, high) with
    signs alternating in a shuffled order, then centred (for n > 1) so that the set has no
    systematic bias (the person aims at the printed curve)."""
    low, high = (config or DemonstratorConfig()).amplitude_error
    signs = rng.permutation(np.where(np.arange(n) % 2 == 0, 1.0, -1.0))
    errors = signs * rng.uniform(low, high, n)
    return errors - errors.mean() if n > 1 else errors


def plan_drawing(rng: np.random.Generator, config: DemonstratorConfig | None = None, *,
                 amplitude_error: float | None = None, dt: float = 0.001) -> DrawingPlan:
    """Draw one demonstration's plan from ``rng`` (see the module docstring for the model).

    ``amplitude_error`` is the relative amplitude error e (amplitude = 30 mm * (1 + e)); by
    default a random sign times U(low, high) of ``config.amplitude_error``.
    """
    cfg = config or DemonstratorConfig()
    if amplitude_error is None:
        amplitude_error = rng.choice([-1.0, 1.0]) * rng.uniform(*cfg.amplitude_error)
    drawing_time = cfg.duration * (1.0 + rng.uniform(-cfg.duration_spread, cfg.duration_spread))
    amplitude = TARGET_AMPLITUDE * (1.0 + amplitude_error)
    warp = rng.uniform(-cfg.timing_warp, cfg.timing_warp, 3)
    end_shift = rng.uniform(-cfg.end_jitter, cfg.end_jitter, 2)
    freqs = rng.uniform(*cfg.wobble_band, (3, 3))      # (axis x, y, z) x component
    phases = rng.uniform(0.0, 2.0 * np.pi, (3, 3))
    weights = rng.uniform(0.5, 1.0, (3, 3))
    # each axis' three components scaled to the wanted RMS (sum of sines: RMS^2 = sum a^2 / 2)
    scale = np.array([cfg.wobble, cfg.wobble, cfg.press_wobble])[:, None] * np.sqrt(2.0) \
        / np.linalg.norm(weights, axis=1, keepdims=True)
    amplitudes = weights * scale
    tremor_freqs = rng.uniform(*cfg.tremor_band, (2, 3))
    tremor_phases = rng.uniform(0.0, 2.0 * np.pi, (2, 3))
    tremor_amplitudes = cfg.tremor * np.sqrt(2.0 / 3.0)

    total = cfg.hold_start + drawing_time + cfg.hold_end
    t = np.linspace(0.0, total, int(round(total / dt)) + 1)
    s = np.clip((t - cfg.hold_start) / drawing_time, 0.0, 1.0)
    k = np.arange(1, 4)
    warped = s + (warp[None, :] * np.sin(np.pi * k[None, :] * s[:, None]) / (np.pi * k[None, :])).sum(axis=1)
    progress = minimum_jerk(warped)
    y = TARGET_Y_START + (TARGET_Y_END - TARGET_Y_START) * progress
    x = target_x(y, amplitude)
    window = np.sin(np.pi * s) ** 2
    wobble = window[:, None] * np.einsum(
        "ak,tak->ta", amplitudes, np.sin(2.0 * np.pi * freqs[None] * t[:, None, None] + phases[None]))
    tremor = window[:, None] * tremor_amplitudes * np.sin(
        2.0 * np.pi * tremor_freqs[None] * t[:, None, None] + tremor_phases[None]).sum(axis=2)
    wobble[:, :2] += tremor
    positions = np.column_stack([x + end_shift[0] * progress + wobble[:, 0],
                                 y + end_shift[1] * progress + wobble[:, 1],
                                 DRAW_TOOL_Z - cfg.press_depth + wobble[:, 2]])
    return DrawingPlan(t, positions, float(amplitude), float(drawing_time), dt)


def record_drawings(n: int = 5, seed: int | np.random.Generator = 0, *,
                    config: DemonstratorConfig | None = None,
                    env: BaxterDrawEnv | None = None,
                    progress: Callable[[int, int], None] | None = None) -> list[DrawingDemo]:
    """Simulate ``n`` kinesthetic drawing demonstrations (seeded) and their ink.

    Each starts with the arm at rest at the plan's start (IK with the gripper pointing down,
    seeded like the task's reference) and the hand guides it along the plan
    (:func:`envs.kinesthetic.guide`, cartesian mode, zero motor torque); the task's ink
    recorder runs at every physics step. ``env`` (a :class:`BaxterDrawEnv`, built if omitted)
    lends its physics; its episode state is overwritten (call ``reset`` before using it).
    ``progress(done, n)`` is called after each demonstration.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    cfg = config or DemonstratorConfig()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    env = env if env is not None else BaxterDrawEnv()
    physics, task = env.unwrapped.physics, env.unwrapped.task
    fk = IKSolver(physics.model)
    errors = amplitude_errors(rng, int(n), cfg)
    demos = []
    for error in errors:
        plan = plan_drawing(rng, cfg, amplitude_error=float(error))
        mujoco.mj_resetData(physics.model, physics.data)
        physics.set_payload_mass(task.default_payload_mass)
        q0 = solve_path(physics.model, plan.positions[:1], GRIPPER_DOWN).qpos[0]
        physics.set_state(q0)
        task.initialize_episode(physics, rng, {})
        recording = guide(physics, plan.duration, tool_plan=plan, encoder_noise=cfg.encoder_noise,
                          rng=rng, on_step=task.after_step)
        tool_encoders, _ = fk.forward_kinematics(recording.q)
        demos.append(DrawingDemo(recording, tool_encoders, task.ink, plan))
        if progress is not None:
            progress(len(demos), int(n))
    task.initialize_episode(physics, rng, {})
    return demos


def draw_demonstrations(n: int = 5, seed: int | np.random.Generator = 0, *,
                        config: DemonstratorConfig | None = None, env: BaxterDrawEnv | None = None,
                        tool_source: str = "kinematics",
                        progress: Callable[[int, int], None] | None = None) -> tuple[DemoSet, DemoSet]:
    """``n`` simulated drawing demonstrations as ``(joint_demos, task_demos)``.

    Both at 100 Hz with the same times (s, from 0). ``joint_demos``: 7 DOF, rad, names
    ``left_s0`` .. ``left_w2``, with encoder noise. ``task_demos``: 3 DOF, the tool point's
    x, y, z in m, base frame, names ``x, y, z``, space ``"task"`` (the pen tip is
    :data:`~envs.tasks.draw.PEN_LENGTH` below it). ``tool_source`` picks where the tool
    positions come from:

    * ``"kinematics"`` (default): the tool point as :func:`envs.kinesthetic.guide` records it
      (the true kinematics, like an external tracker);
    * ``"encoders"``: the forward kinematics of the recorded (noisy) joint angles, as the
      robot's endpoint state would report it. The 2e-4 rad encoder noise becomes about
      0.2 mm of white noise per axis, whose second derivatives through a fixed 11-sample
      Savitzky-Golay window dominated the DMP forcing targets (measured before issue 11:
      reproductions worse than the demos in most seeds, mean 3.0 mm against 1.6 mm). The
      default GCV window (:class:`~dmp_pipeline.DemoSet`) widens itself for such noise and
      estimates it (0.19-0.20 mm): over seeds 0-4 the reproductions' ink error is 0.46 mm
      against the demos' 1.95 mm (rolled out without the robot).

    Seeded: the same ``seed`` gives the same demonstrations. See :func:`record_drawings`
    for the ink, the plans and both tool paths.
    """
    if tool_source not in ("kinematics", "encoders"):
        raise ValueError(f"tool_source must be 'kinematics' or 'encoders', got {tool_source!r}")
    demos = record_drawings(n, seed, config=config, env=env, progress=progress)
    times = [d.recording.t for d in demos]
    joints = DemoSet.from_arrays([d.recording.q for d in demos], times=times, names=JOINT_NAMES,
                                 space="joint")
    tools = [d.recording.tool if tool_source == "kinematics" else d.tool_encoders for d in demos]
    return joints, DemoSet.from_arrays(tools, times=times, names=TASK_NAMES, space="task")


def lasa_draw_demonstrations(shape: str = "Sine", *, demos: list[int] | None = None,
                             length: float = TARGET_Y_END - TARGET_Y_START,
                             centre: tuple[float, float] = PAPER_CENTRE,
                             z: float = DRAW_TOOL_Z - PRESS_DEPTH) -> DemoSet:
    """The LASA handwriting ``shape`` (2-D, mm) placed on the paper as tool-point demonstrations.

    The LASA x axis (from the start towards the goal at the origin) becomes base +y, the LASA
    y axis base +x. One uniform scale (about 4.3 for "Sine") makes the mean start-to-goal
    distance along LASA x equal to ``length`` (m); the mean start and the goal are then
    centred on ``centre[1]`` in y (for "Sine": y from 0.10 to 0.30 m, like the target), and
    the shape's lateral extent is centred on ``centre[0]`` in x. ``z`` is the tool-point
    height (m), by default the drawing height: the pen tip 1 mm into the paper surface
    (:data:`~envs.tasks.draw.PAPER_Z`). Times are the dataset's (s).
    Returns a 3-DOF task-space :class:`DemoSet` (names ``x, y, z``, m, base frame).

    Raises ``ValueError`` if the placed shape's pen-tip path would leave the paper.
    """
    raw = DemoSet.from_lasa(shape, demos=demos)
    starts = raw.starts
    goals = raw.goals
    span = float(np.mean(goals[:, 0] - starts[:, 0]))
    if abs(span) < 1e-9:
        raise ValueError(f"LASA shape {shape!r} has no extent along its x axis; cannot place it")
    scale = length / abs(span)
    direction = np.sign(span)
    mid_along = 0.5 * (np.mean(starts[:, 0]) + np.mean(goals[:, 0]))
    lateral = np.concatenate([q[:, 1] for q in raw.positions])
    mid_lateral = 0.5 * (lateral.min() + lateral.max())
    positions = []
    for q in raw.positions:
        y = centre[1] + direction * scale * (q[:, 0] - mid_along)
        x = centre[0] + scale * (q[:, 1] - mid_lateral)
        xyz = np.column_stack([x, y, np.full_like(x, z)])
        if not on_paper(xyz).all():
            raise ValueError(f"LASA shape {shape!r} placed with length {length} m does not fit on the "
                             "paper; pass a smaller length or another centre")
        positions.append(xyz)
    return DemoSet.from_arrays(positions, times=raw.times, names=TASK_NAMES, space="task")
