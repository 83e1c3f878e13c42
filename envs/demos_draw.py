"""Demonstrations of the drawing task (section V-B2, fig. 13(b)): a person draws the sinusoid.

:func:`draw_demonstrations` simulates kinesthetic teaching on a :class:`envs.draw.BaxterDrawEnv`'s
physics with :func:`envs.kinesthetic.guide` in cartesian mode: the person holds the wrist
(the compliant hand pulls the tool point towards a plan and holds the gripper pointing down,
so the recorded motion lags behind the plan) and draws the target sinusoid on the paper,
"defective and irregular" as in fig. 13(b). Each demonstration's plan differs by

* **timing**: its own drawing time (6 s +- 10 %) and a non-uniform speed along the curve
  (the minimum-jerk progress of a warped time ``w(s) = s + sum_k c_k sin(k pi s) / (k pi)``,
  k = 1, 2, 3, |c_k| <= 0.15, so the speed varies by up to +-45 % at the same phase);
* **amplitude**: the sinusoid's amplitude scaled by ``1 + 0.12 o_i``, where the offsets
  ``o_i`` are a shuffled even spread over [-1, 1] plus U(-0.25, 0.25) jitter (stratified,
  so the set spans about +-15 % around the target without a systematic bias);
* **wobble**: an in-plane tremor of three sinusoids per axis (0.8-3 Hz, random phases),
  2 mm RMS per axis, faded in and out with ``sin^2(pi s)``; the pressure varies too
  (the tip is pressed 1 +- 0.3 mm into the paper);
* **end point**: the curve's end moved by up to +-1.5 mm in x and y (blended in along
  the curve, so every demo starts exactly at the curve's start).

Each demonstration starts at rest at the start of the curve (0.2 s) and ends at rest at its
end (0.3 s). Joint angles are recorded at 100 Hz with 2e-4 rad encoder noise; the tool-point
positions are the forward kinematics of the *recorded* (noisy) joint angles, as a real
robot would report them (so they carry the sensors' measurement error, as in fig. 15(a)).
The ink each demonstration leaves on the paper is recorded too (:class:`DrawingDemo`).

:func:`lasa_draw_demonstrations` places the LASA "Sine" handwriting demonstrations on the
paper as task-space (tool-point) demonstrations. :func:`task_to_joint_reference` turns a
task-space trajectory (e.g. a GMM-DMP rollout) into a joint reference by IK.

Every position is in m, base frame; times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmp_pipeline import DemoSet

from .draw import BaxterDrawEnv
from .kinesthetic import Recording, guide
from .robot import GRIPPER_DOWN, JOINT_NAMES, IKSolver, solve_path
from .tasks.draw import (
    DRAW_TOOL_Z,
    PAPER_CENTRE,
    PEN_LENGTH,
    PRESS_DEPTH,
    TARGET_AMPLITUDE,
    TARGET_Y_END,
    TARGET_Y_START,
    min_jerk,
    on_paper,
    target_x,
    task_to_joint_reference,
)

__all__ = ["TASK_NAMES", "DemonstratorConfig", "DrawingDemo", "DrawingPlan", "draw_demonstrations",
           "lasa_draw_demonstrations", "plan_drawing", "record_drawings", "task_to_joint_reference"]

#: DOF names of the task-space demonstrations (tool point, m, base frame).
TASK_NAMES = ("x", "y", "z")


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
    amplitude_spread : float
        Amplitude factor ``1 + amplitude_spread * o_i`` (o_i in about [-1.25, 1.25]).
    wobble : float
        RMS of the in-plane wobble per axis (m).
    wobble_band : (float, float)
        Frequency range of the wobble's components (Hz).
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
    timing_warp: float = 0.15
    amplitude_spread: float = 0.12
    wobble: float = 0.002
    wobble_band: tuple[float, float] = (0.8, 3.0)
    press_depth: float = PRESS_DEPTH
    press_wobble: float = 0.0003
    end_jitter: float = 0.0015
    hold_start: float = 0.2
    hold_end: float = 0.3
    encoder_noise: float = 2e-4

    def __post_init__(self) -> None:
        for name in ("duration", "hold_start", "hold_end"):
            if not getattr(self, name) > 0:
                raise ValueError(f"DemonstratorConfig.{name} must be > 0 s, got {getattr(self, name)!r}")
        if not 0 <= self.timing_warp < 1 / 3:
            raise ValueError(f"DemonstratorConfig.timing_warp must be in [0, 1/3), got {self.timing_warp!r}")
        if not 0 <= self.duration_spread < 1:
            raise ValueError(f"DemonstratorConfig.duration_spread must be in [0, 1), got {self.duration_spread!r}")
        for name in ("amplitude_spread", "wobble", "press_wobble", "end_jitter", "encoder_noise"):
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
        ``tool`` (T, 3) m, the true tool-point positions.
    tool : ndarray (T, 3)
        Tool-point positions from the forward kinematics of the recorded (noisy) joints (m).
    ink : ndarray (n, 2)
        The ink the demonstration left on the paper (m).
    plan : DrawingPlan
        The hand's target.
    """

    recording: Recording
    tool: np.ndarray
    ink: np.ndarray
    plan: DrawingPlan


def _stratified_offsets(rng: np.random.Generator, n: int) -> np.ndarray:
    spread = np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1)
    return rng.permutation(spread) + rng.uniform(-0.25, 0.25, n)


def plan_drawing(rng: np.random.Generator, config: DemonstratorConfig | None = None, *,
                 amplitude_offset: float | None = None, dt: float = 0.001) -> DrawingPlan:
    """Draw one demonstration's plan from ``rng`` (see the module docstring for the model).

    ``amplitude_offset`` is o_i (the amplitude factor is ``1 + amplitude_spread * o_i``);
    drawn from U(-1.25, 1.25) if omitted.
    """
    cfg = config or DemonstratorConfig()
    if amplitude_offset is None:
        amplitude_offset = rng.uniform(-1.25, 1.25)
    drawing_time = cfg.duration * (1.0 + rng.uniform(-cfg.duration_spread, cfg.duration_spread))
    amplitude = TARGET_AMPLITUDE * (1.0 + cfg.amplitude_spread * amplitude_offset)
    warp = rng.uniform(-cfg.timing_warp, cfg.timing_warp, 3)
    end_shift = rng.uniform(-cfg.end_jitter, cfg.end_jitter, 2)
    freqs = rng.uniform(*cfg.wobble_band, (3, 3))      # (axis x, y, z) x component
    phases = rng.uniform(0.0, 2.0 * np.pi, (3, 3))
    weights = rng.uniform(0.5, 1.0, (3, 3))
    # each axis' three components scaled to the wanted RMS (sum of sines: RMS^2 = sum a^2 / 2)
    scale = np.array([cfg.wobble, cfg.wobble, cfg.press_wobble])[:, None] * np.sqrt(2.0) \
        / np.linalg.norm(weights, axis=1, keepdims=True)
    amplitudes = weights * scale

    total = cfg.hold_start + drawing_time + cfg.hold_end
    t = np.linspace(0.0, total, int(round(total / dt)) + 1)
    s = np.clip((t - cfg.hold_start) / drawing_time, 0.0, 1.0)
    k = np.arange(1, 4)
    warped = s + (warp[None, :] * np.sin(np.pi * k[None, :] * s[:, None]) / (np.pi * k[None, :])).sum(axis=1)
    progress = min_jerk(warped)
    y = TARGET_Y_START + (TARGET_Y_END - TARGET_Y_START) * progress
    x = target_x(y, amplitude)
    window = np.sin(np.pi * s) ** 2
    wobble = window[:, None] * np.einsum(
        "ak,tak->ta", amplitudes, np.sin(2.0 * np.pi * freqs[None] * t[:, None, None] + phases[None]))
    positions = np.column_stack([x + end_shift[0] * progress + wobble[:, 0],
                                 y + end_shift[1] * progress + wobble[:, 1],
                                 DRAW_TOOL_Z - cfg.press_depth + wobble[:, 2]])
    return DrawingPlan(t, positions, float(amplitude), float(drawing_time), dt)


def record_drawings(n: int = 5, seed: int | np.random.Generator = 0, *,
                    config: DemonstratorConfig | None = None,
                    env: BaxterDrawEnv | None = None) -> list[DrawingDemo]:
    """Simulate ``n`` kinesthetic drawing demonstrations (seeded) and their ink.

    Each starts with the arm at rest at the plan's start (IK with the gripper pointing down,
    seeded like the task's reference) and the hand guides it along the plan
    (:func:`envs.kinesthetic.guide`, cartesian mode, zero motor torque); the task's ink
    recorder runs at every physics step. ``env`` (a :class:`BaxterDrawEnv`, built if omitted)
    lends its physics; its episode state is overwritten (call ``reset`` before using it).
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    cfg = config or DemonstratorConfig()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    env = env if env is not None else BaxterDrawEnv()
    physics, task = env.unwrapped.physics, env.unwrapped.task
    fk = IKSolver(physics.model)
    offsets = _stratified_offsets(rng, int(n))
    demos = []
    for offset in offsets:
        plan = plan_drawing(rng, cfg, amplitude_offset=float(offset))
        physics.data.qpos[:] = physics.model.qpos0
        physics.data.qvel[:] = 0.0
        physics.set_payload_mass(task.default_payload_mass)
        q0 = solve_path(physics.model, plan.positions[:1], GRIPPER_DOWN).qpos[0]
        physics.set_state(q0)
        task.initialize_episode(physics, rng, {})
        recording = guide(physics, plan.duration, tool_plan=plan, encoder_noise=cfg.encoder_noise,
                          rng=rng, on_step=task.after_step)
        tool, _ = fk.forward_kinematics(recording.q)
        demos.append(DrawingDemo(recording, tool, task.ink, plan))
    task.initialize_episode(physics, rng, {})
    return demos


def draw_demonstrations(n: int = 5, seed: int | np.random.Generator = 0, *,
                        config: DemonstratorConfig | None = None,
                        env: BaxterDrawEnv | None = None) -> tuple[DemoSet, DemoSet]:
    """``n`` simulated drawing demonstrations as ``(joint_demos, task_demos)``.

    Both at 100 Hz with the same times (s, from 0): ``joint_demos`` has 7 DOF (rad, names
    ``left_s0`` .. ``left_w2``, with encoder noise), ``task_demos`` 3 DOF (tool point x, y, z
    in m, base frame, names ``x, y, z``: the forward kinematics of the recorded joints; the
    pen tip is :data:`~envs.tasks.draw.PEN_LENGTH` below). Seeded: the same ``seed`` gives
    the same demonstrations. See :func:`record_drawings` for the ink and the true paths.
    """
    demos = record_drawings(n, seed, config=config, env=env)
    times = [d.recording.t for d in demos]
    joints = DemoSet.from_arrays([d.recording.q for d in demos], times=times, names=JOINT_NAMES)
    tools = DemoSet.from_arrays([d.tool for d in demos], times=times, names=TASK_NAMES)
    return joints, tools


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
    Returns a 3-DOF :class:`DemoSet` (names ``x, y, z``, m, base frame).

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
    del PEN_LENGTH  # noqa: F821 - the tip is below the tool point; x, y are the same
    return DemoSet.from_arrays(positions, times=raw.times, names=TASK_NAMES)
