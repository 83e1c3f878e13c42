"""The pipeline's stages as plain functions: capture -> fit -> retarget -> track.

The click commands (:mod:`cli.main`) and the scenario runner (:mod:`cli.run`) are thin
layers over these; each stage is usable from Python too::

    from cli import stages
    demos = stages.capture("pour", n_demos=5, seed=0)
    model, summary = stages.fit(demos)
    reference = stages.retarget(model, goal_cup=(0.779, 0.019, -0.22))
    result = stages.track(reference.joint, "BaxterPour-v0", env_options={"cup_pos": [0.779, 0.019, -0.22]})

Spaces: pouring demonstrations are joint angles (7 DOF, rad); drawing demonstrations are
tool-point positions (3 DOF named x, y, z, m, base frame), as the paper models the drawing
in task space. A task-space motion is turned into a joint reference by IK with the gripper
pointing down (:func:`envs.tasks.draw.task_to_joint_reference`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dmp_pipeline import GMMDMP, LWRDMP, DemoSet, Trajectory
from dmp_pipeline.demos import smoothing_summary
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.models import DEFAULT_BIC_PATIENCE, DEFAULT_MAX_COMPONENTS, DMPModel
from dmp_pipeline.validation import MAX_DURATION as MAX_DURATION
from dmp_pipeline.validation import check_choice, check_duration, check_int, check_number, check_vector

if TYPE_CHECKING:
    from envs.evaluate import TrackingResult
    from envs.tasks.draw import PlanarMove

    from .video import EpisodeVideo

#: Sample interval of generated trajectories (s): the environments' 1 kHz control step.
TRAJECTORY_DT = 0.001
#: Upper bound added to a trajectory's duration for a closed-loop run (s); the environment
#: ends the episode itself after the reference plus its task's settle time.
SETTLE_BOUND = 5.0


#: Episode length (s) when an environment's own reference is tracked and no duration is given:
#: the circle's five laps; the pour's and the drawing's own episodes end earlier by themselves.
OWN_REFERENCE_DURATION = 20.0


class StageError(InvalidInputError):
    """A stage cannot run with the given inputs (the message says why)."""


# ----------------------------------------------------------------------------- capture
#: Largest ``sensor_noise`` of a joint-space capture (pour): encoder noise std, rad.
MAX_ENCODER_NOISE = 0.05
#: Largest ``sensor_noise`` of a task-space capture (draw): tool-point position noise std, m.
MAX_POSITION_NOISE = 0.01
#: Stream of the task-space position noise: ``numpy.random.default_rng([seed, POSITION_NOISE_STREAM])``,
#: apart from the demonstrator's own ``default_rng(seed)``.
POSITION_NOISE_STREAM = 0x5E11


def check_sensor_noise(task: str, value: Any, *, name: str = "sensor_noise",
                       error: type[Exception] = StageError) -> float:
    """``value`` as the ``sensor_noise`` of a simulated ``task`` capture: pour (joint space) an
    encoder noise std in rad, 0..:data:`MAX_ENCODER_NOISE`; draw (task space) a tool-point
    position noise std in m, 0..:data:`MAX_POSITION_NOISE`."""
    if task == "pour":
        return check_number(f"{name} (pour: encoder noise std)", value, minimum=0.0,
                            maximum=MAX_ENCODER_NOISE, unit="rad", error=error)
    return check_number(f"{name} (draw: tool-point position noise std)", value, minimum=0.0,
                        maximum=MAX_POSITION_NOISE, unit="m", error=error)


def capture(task: str, n_demos: int | None = 5, seed: int = 0, *, source: str = "simulated",
            files: Sequence[str] = (), arm: str = "left", shape: str = "Sine",
            sensor_noise: float | None = None,
            progress: Callable[[int, int], None] | None = None) -> DemoSet:
    """Demonstrations for ``task`` (``"pour"`` or ``"draw"``).

    ``source``: ``"simulated"`` (kinesthetic demonstrations in the simulator, seeded:
    pouring gives joint angles, drawing tool-point positions), ``"csv"`` (Baxter SDK
    ``joint_recorder`` files, one demonstration each, joint angles of ``arm``) or
    ``"lasa"`` (the LASA handwriting ``shape`` placed on the drawing paper, tool-point
    positions; the first ``n_demos`` of the shape's demonstrations, None: all). ``seed``,
    ``sensor_noise`` and ``progress(done, n)`` apply to simulated demonstrations.

    ``sensor_noise`` (None: the demonstrators' defaults, bit-identical to before): pour (joint
    space) the encoder noise std in rad, 0..0.05 (default 2e-4); draw (task space) the std in m,
    0..0.01, of white noise added to each recorded tool-point coordinate on top of the
    demonstrator's own 2e-4 rad encoder noise (default: none). The position noise has its own
    generator, ``default_rng([seed, POSITION_NOISE_STREAM])``: same seed, same demonstrations.
    """
    if source not in ("simulated", "csv", "lasa"):
        raise StageError(f"capture source must be simulated, csv or lasa, got {source!r}")
    if task not in ("pour", "draw"):
        raise StageError(f"demonstrations exist for the tasks pour and draw, got {task!r}")
    if n_demos is not None:
        n_demos = check_int("the number of demonstrations", n_demos, minimum=1, error=StageError)
    if sensor_noise is not None:
        if source != "simulated":
            raise StageError("sensor_noise applies to simulated demonstrations only")
        sensor_noise = check_sensor_noise(task, sensor_noise)
    if source == "csv":
        if not files:
            raise StageError("capture from CSV needs at least one file")
        if arm not in ("left", "right"):
            raise StageError(f"arm must be 'left' or 'right', got {arm!r}")
        from envs.robot import ARM_JOINT_SHORT_NAMES

        return DemoSet.from_csv(list(files), [f"{arm}_{joint}" for joint in ARM_JOINT_SHORT_NAMES])
    if source == "lasa":
        if task != "draw":
            raise StageError("LASA handwriting gives drawing demonstrations (x, y, z on the paper): "
                             "use the draw task")
        return _lasa(shape, n_demos)
    if n_demos is None:
        raise StageError("simulated demonstrations need a number of demonstrations")
    if task == "pour":
        from envs.demos_pour import pour_demonstrations

        if sensor_noise is None:
            return pour_demonstrations(n_demos, seed=seed, progress=progress)
        from envs.demos_pour import PourDemonstratorConfig

        return pour_demonstrations(n_demos, seed=seed, config=PourDemonstratorConfig(encoder_noise=sensor_noise),
                                   progress=progress)
    from envs.demos_draw import draw_demonstrations

    demos = draw_demonstrations(n_demos, seed=seed, progress=progress)[1]
    if not sensor_noise:
        return demos
    rng = np.random.default_rng([int(seed), POSITION_NOISE_STREAM])
    noisy = [q + rng.normal(0.0, sensor_noise, q.shape) for q in demos.positions]
    return DemoSet.from_arrays(noisy, times=demos.times, names=demos.names, space=demos.space)


def _lasa(shape: str, n_demos: int | None) -> DemoSet:
    from dmp_pipeline.readers import lasa_shape_names
    from envs.demos_draw import lasa_draw_demonstrations

    names = sorted(lasa_shape_names())
    if shape not in names:
        raise StageError(f"unknown LASA shape {shape!r} (known: {', '.join(names)})")
    if n_demos is None:
        return lasa_draw_demonstrations(shape)
    available = lasa_draw_demonstrations(shape).n_demos
    if n_demos > available:
        raise StageError(f"the LASA shape {shape!r} has {available} demonstrations, asked for {n_demos}")
    return lasa_draw_demonstrations(shape, demos=list(range(n_demos)))


# ----------------------------------------------------------------------------- fit
def make_model(method: str = "gmm", *, max_components: int = DEFAULT_MAX_COMPONENTS, n_components: int = 0,
               n_init: int = 1, n_basis: int = 50, seed: int = 0,
               bic_patience: int | None = DEFAULT_BIC_PATIENCE) -> DMPModel:
    """An unfitted GMM-DMP (``n_components`` 0: BIC over 1..``max_components``, stopping
    ``bic_patience`` K after its best; 0 or None: every K) or LWR-DMP."""
    if method == "gmm":
        return GMMDMP(max_components=max_components, n_components=n_components or None, n_init=n_init,
                      random_state=seed, bic_patience=bic_patience or None)
    if method == "lwr":
        return LWRDMP(n_basis=n_basis)
    raise StageError(f"method must be gmm or lwr, got {method!r}")


#: Most integration steps of one reproduction rollout (:func:`reproduction_errors`): a long
#: demonstration is rolled out with ``duration / REPRODUCTION_STEPS`` steps instead of 1 ms (the
#: DMP is time-scaled, so its accuracy depends on steps per motion, not on the step in s); a
#: 2,000 s recording at 1 ms took 38 s and 3.3 GB, at 20,000 steps 0.5 s and 40 MB.
REPRODUCTION_STEPS = 20_000


#: What ``--smoothing`` / ``fit.smoothing`` accept (``parse_smoothing``).
SMOOTHING_HELP = "auto (a Savitzky-Golay window chosen by GCV), spline (a GCV smoothing spline) or an odd window"


def parse_smoothing(value: object) -> int | str | None:
    """The ``savgol_window`` of :class:`~dmp_pipeline.DemoSet` for a smoothing setting:
    ``"auto"`` -> ``"auto"``, ``"spline"`` -> None, an odd int >= 5 (or its digits) -> that int."""
    if isinstance(value, str) and value.strip().lower() in ("auto", "spline"):
        return "auto" if value.strip().lower() == "auto" else None
    if isinstance(value, str) and value.strip().isdigit():
        value = int(value.strip())
    if isinstance(value, bool) or not isinstance(value, int) or value < 5 or value % 2 == 0:
        raise StageError(f"smoothing must be {SMOOTHING_HELP} of at least 5 samples, got {value!r}")
    return value


def reproduction_errors(model: DMPModel, demos: DemoSet) -> np.ndarray:
    """RMS error (DOF units) per DOF between each demonstration and the model's rollout with
    that demonstration's start, goal and duration (steps of 1 ms, or of duration /
    :data:`REPRODUCTION_STEPS` if that is longer), averaged over the demonstrations, (n_dof,)."""
    errors = []
    for t, q in zip(demos.times, demos.positions, strict=True):
        duration = float(t[-1] - t[0])
        rollout = model.rollout(start=q[0], goal=q[-1], duration=duration,
                                dt=max(TRAJECTORY_DT, duration / REPRODUCTION_STEPS))
        resampled = np.column_stack([np.interp(t - t[0], rollout.t, rollout.q[:, d]) for d in range(q.shape[1])])
        errors.append(np.sqrt(np.mean((resampled - q) ** 2, axis=0)))
    return np.mean(errors, axis=0)


def fit(demos: DemoSet, method: str = "gmm", *, max_components: int = DEFAULT_MAX_COMPONENTS,
        n_components: int = 0, n_init: int = 1, n_basis: int = 50, seed: int = 0, smoothing: object = None,
        bic_patience: int | None = DEFAULT_BIC_PATIENCE,
        progress: Callable[[int, int], None] | None = None) -> tuple[DMPModel, dict[str, Any]]:
    """Fit a motion model to ``demos``; returns it and a summary: ``names``, ``n_components``
    per DOF (gmm; BIC's choice), ``bic_at_cap`` per DOF, ``fit_error`` per DOF
    (:func:`reproduction_errors`), ``smoothing`` (:func:`smoothing_summary`), ``units`` and the
    hyper-parameters. ``smoothing`` (:func:`parse_smoothing`; None: the demonstrations' own
    estimator) replaces the derivative estimator before the fit."""
    if smoothing is not None:
        demos = demos.with_smoothing(parse_smoothing(smoothing))
    model = make_model(method, max_components=max_components, n_components=n_components, n_init=n_init,
                       n_basis=n_basis, seed=seed, bic_patience=bic_patience).fit(demos, progress=progress)
    task = demos.space == "task"
    summary: dict[str, Any] = {
        "method": method, "names": list(demos.names), "units": "m" if task else "rad",
        "space": demos.space, "n_demos": demos.n_demos,
        "n_components": ([int(k) for k in np.atleast_1d(model.n_components_)] if method == "gmm" else None),
        "bic_at_cap": ([bool(b) for b in np.atleast_1d(model.bic_at_cap_)] if method == "gmm" else None),
        "fit_error": reproduction_errors(model, demos).tolist(),
        "smoothing": smoothing_summary(model.smoothing_),
        "params": {k: v for k, v in model.get_params().items() if isinstance(v, (int, float, str, type(None)))},
    }
    return model, summary


# ----------------------------------------------------------------------------- retarget
@dataclass(frozen=True)
class Reference:
    """A generated motion: ``motion`` in the model's space and ``joint``, the joint reference
    (7 DOF, rad; the same object for a joint-space model)."""

    motion: Trajectory
    joint: Trajectory
    goal: np.ndarray
    start: np.ndarray


@functools.lru_cache(maxsize=4)
def robot_model(env_id: str | None = None):
    """An environment's MuJoCo model (cached; IK in its scene, the geometry of its 3-D view), or
    the bare robot's for ``None``."""
    if env_id is None:
        from envs.robot import bare_robot_model

        return bare_robot_model()
    import gymnasium as gym

    import envs  # noqa: F401  (registers the environments)

    env = gym.make(env_id)
    try:
        return env.unwrapped.model
    finally:
        env.close()


def tool_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of the tool point: position (3,) m and rotation (3, 3), base frame."""
    import mujoco

    from envs.robot import TOOL_SITE, get_handles

    model = robot_model()
    data = mujoco.MjData(model)
    handles = get_handles(model)
    data.qpos[handles.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE)
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


def _vector(name: str, value: Sequence[float] | None, size: int) -> np.ndarray | None:
    """``value`` as ``size`` finite floats (:func:`~dmp_pipeline.validation.check_vector`), or None."""
    return None if value is None else check_vector(name, value, size, error=StageError)


def joint_goal_for_xyz(model: DMPModel, xyz: Sequence[float]) -> np.ndarray:
    """Joint goal (7,) rad placing the tool point at ``xyz`` (m, base frame) with the
    orientation of the demonstrated goal, by IK started from that goal."""
    from envs.robot import UnreachableTargetError, solve_pose

    target = _vector("goal-xyz", xyz, 3)
    _, rotation = tool_pose(model.goal_)
    try:
        solution = solve_pose(robot_model(), target, rotation, q_init=np.asarray(model.goal_, dtype=float))
    except UnreachableTargetError:
        raise StageError(f"goal-xyz {target.tolist()} is out of reach with the demonstrated goal's "
                         f"orientation") from None
    return solution.qpos


def joint_goal_for_cup(model: DMPModel, cup_pos: Sequence[float], method: str | None = None) -> np.ndarray:
    """Joint goal (7,) rad pouring into a cup at ``cup_pos`` (m, base frame, on the table), from
    the model's (demonstrated) goal, by ``method`` (:data:`envs.tasks.pour.GOAL_CUP_METHODS`;
    None: ``"ik"``, :func:`envs.tasks.pour.retarget_pour_goal`)."""
    from envs.base import OptionError
    from envs.tasks.pour import (
        DEFAULT_GOAL_CUP_METHOD,
        GOAL_CUP_METHODS,
        UnreachableCupError,
        retarget_pour_goal,
        validate_cup_pos,
    )

    method = check_choice("goal-cup-method", DEFAULT_GOAL_CUP_METHOD if method is None else method,
                          GOAL_CUP_METHODS, error=StageError)
    try:
        cup = validate_cup_pos(_vector("goal-cup", cup_pos, 3))
    except OptionError as exc:
        raise StageError(str(exc).replace("option 'cup_pos'", "goal-cup")) from None
    try:
        return retarget_pour_goal(model.goal_, cup, method=method, model=robot_model())
    except UnreachableCupError as exc:
        raise StageError(f"goal-cup: {exc}") from None


#: Shortest start-to-goal distance in x-y (m) from which a task-space motion has a heading
#: (``heading_deg``): below it the direction is the demonstrations' noise (assumption: 1 mm, 0.5 %
#: of the drawing's 0.20 m chord).
MIN_HEADING_CHORD = 1e-3
#: Largest |heading_deg| accepted (deg); any direction is within one turn. The same bound as the
#: drawing task's ``target_heading_deg`` (envs.tasks.draw.MAX_HEADING_DEG, repeated: this module
#: imports the environments only inside functions; tests/test_draw_moved.py checks they agree).
MAX_HEADING_DEG = 360.0


def demonstrated_heading(model: DMPModel) -> float:
    """The task-space model's heading (rad, counter-clockwise from base +x seen from above): the
    direction of its demonstrated goal from its demonstrated start in x-y,
    ``atan2(g0_y - s0_y, g0_x - s0_x)``. :class:`StageError` when they are less than
    :data:`MIN_HEADING_CHORD` apart (a closed shape has no heading)."""
    chord = np.asarray(model.goal_[:2], dtype=float) - np.asarray(model.start_[:2], dtype=float)
    if np.hypot(*chord) < MIN_HEADING_CHORD:
        raise StageError(f"heading-deg: the model's demonstrated goal is {1e3 * np.hypot(*chord):.2f} mm from its "
                         f"start in x-y (less than {1e3 * MIN_HEADING_CHORD:g} mm), so the motion has no heading "
                         f"to turn; use move-to alone")
    return float(np.arctan2(chord[1], chord[0]))


def placement_move(model: DMPModel, move_to: Sequence[float] | None = None,
                   heading_deg: float | None = None) -> PlanarMove:
    """The rigid move (:class:`envs.tasks.draw.PlanarMove`) that places a task-space model's
    learned motion at ``move_to`` (x, y m; None: where it was) heading ``heading_deg`` (deg,
    counter-clockwise from base +x seen from above; None: as demonstrated).

    With the demonstrated start s0 and heading h0 (:func:`demonstrated_heading`)::

        M(p) = R(theta) (p - s0) + m,   theta = radians(heading_deg) - h0,   m = move_to

    in x and y (z unchanged): the motion turns about the vertical through its start, which then
    lands on ``move_to``, and the start-to-goal direction becomes ``heading_deg``.
    """
    from envs.tasks.draw import PlanarMove

    pivot = np.asarray(model.start_[:2], dtype=float)
    to = pivot if move_to is None else _vector("move-to", move_to, 2)
    angle = 0.0
    if heading_deg is not None:
        heading = check_number("heading-deg", heading_deg, minimum=-MAX_HEADING_DEG, maximum=MAX_HEADING_DEG,
                               unit="deg", error=StageError)
        angle = float(np.radians(heading)) - demonstrated_heading(model)
    return PlanarMove(angle, (float(pivot[0]), float(pivot[1])), (float(to[0]), float(to[1])))


def moved_rollout(model: DMPModel, move: PlanarMove, *, start: np.ndarray | None = None,
                  goal: np.ndarray | None = None, duration: float | None = None,
                  dt: float = TRAJECTORY_DT) -> Trajectory:
    """A task-space model's rollout moved rigidly by ``move`` (:class:`envs.tasks.draw.PlanarMove`).

    A DMP per coordinate moves start and goal by scaling each axis by (g - s) / (g0 - s0) (or not
    at all, for a DOF in ``unit_scaling_``): it cannot turn a shape. A drawing along y has
    g0_x - s0_x of about 0, so its x is either stretched by an arbitrary factor or, learned
    unscaled, keeps its offsets while the chord turns, a sheared curve (the simulated drawing
    model moved to draw_moved's target by start and goal alone rolls out 6.2 mm from it on
    average, moved rigidly 0.33 mm). So the DMP is rolled out in the demonstrated frame,
    with the new ``start``/``goal`` (x, y, z m, base frame; None: the model's own, moved) mapped
    back, and the result is moved::

        x(t) = DMP rollout from M^-1(start) to M^-1(goal)        (demonstrated frame)
        x'(t) = M(x(t)),  xd'(t) = R xd(t),  xdd'(t) = R xdd(t)   (R: M's rotation; z unchanged)

    so the rollout starts at ``start``, ends at ``goal``, and (without them) is the
    reproduction's shape, turned and shifted. Returns the moved :class:`Trajectory` (T, 3).
    """
    back = move.inverse()
    demonstrated = model.rollout(start=None if start is None else back.apply(start),
                                 goal=None if goal is None else back.apply(goal), duration=duration, dt=dt)
    return Trajectory(demonstrated.t, move.apply(demonstrated.q), move.rotate(demonstrated.qd),
                      move.rotate(demonstrated.qdd), names=demonstrated.names, space=demonstrated.space)


#: Shortest motion a retarget may ask for (s): a DMP rollout is defined for any duration, but
#: a motion shorter than this cannot be tracked by a 7-joint arm at 1 kHz. The longest is the
#: model's own cap, :data:`dmp_pipeline.validation.MAX_DURATION` (3600 s), re-exported here as
#: :data:`MAX_DURATION` for the command line's ``--duration`` range.
MIN_DURATION = 0.1


#: Excursion beyond a joint limit tolerated in a generated motion (rad): a rollout whose goal
#: lies on a limit (IK clamps there) overshoots it by about 1e-5 rad.
LIMIT_TOLERANCE = 1e-3


def check_joint_limits(name: str, q: np.ndarray, t: np.ndarray | None = None) -> None:
    """Refuse joint angles (7,) or a path (T, 7) beyond Baxter's left-arm joint limits
    (by more than :data:`LIMIT_TOLERANCE`)."""
    from envs.robot import ARM_JOINTS

    q = np.atleast_2d(q)
    for j, joint in enumerate(ARM_JOINTS):
        low, high = q[:, j].min(), q[:, j].max()
        if low < joint.lower - LIMIT_TOLERANCE or high > joint.upper + LIMIT_TOLERANCE:
            worst = int(np.argmax(q[:, j]) if high > joint.upper + LIMIT_TOLERANCE else np.argmin(q[:, j]))
            when = f" at t = {t[worst]:.2f} s" if t is not None else ""
            raise StageError(f"{name}: {joint.name} = {q[worst, j]:.4g} rad{when} is outside its joint limits "
                             f"[{joint.lower:.4g}, {joint.upper:.4g}] rad")


#: Speed beyond a joint's velocity limit tolerated in a generated motion (relative): none to
#: speak of, only the rounding of a motion that just reaches its limit.
VELOCITY_TOLERANCE = 1e-6


def check_joint_velocities(name: str, qd: np.ndarray, t: np.ndarray) -> None:
    """Refuse a joint velocity path (T, 7) that exceeds Baxter's velocity limits
    (:data:`envs.robot.ARM_JOINTS`, 1.5 rad/s for s0..e1 and 4 rad/s for w0..w2), naming the
    joint, its speed and when, and the shortest duration that would keep it within the
    limits (a DMP's speeds scale with 1 / duration)."""
    from envs.robot import ARM_JOINTS

    qd = np.atleast_2d(qd)
    limits = np.array([joint.velocity for joint in ARM_JOINTS])
    peaks = np.max(np.abs(qd), axis=0)
    ratio = peaks / limits
    j = int(np.argmax(ratio))
    if ratio[j] > 1.0 + VELOCITY_TOLERANCE:
        k = int(np.argmax(np.abs(qd[:, j])))
        duration = float(t[-1] - t[0])
        raise StageError(f"{name}: {ARM_JOINTS[j].name} moves at {peaks[j]:.3g} rad/s at t = {t[k]:.2f} s, "
                         f"above its velocity limit of {limits[j]:g} rad/s; give a duration of at least "
                         f"{duration * ratio[j]:.2f} s (now {duration:.2f} s)")


def retarget(model: DMPModel, *, start: Sequence[float] | None = None, goal: Sequence[float] | None = None,
             goal_xyz: Sequence[float] | None = None, goal_cup: Sequence[float] | None = None,
             goal_cup_method: str | None = None, move_to: Sequence[float] | None = None,
             heading_deg: float | None = None, duration: float | None = None,
             ik_env: str = "BaxterDraw-v0") -> Reference:
    """Roll the model out with a new start, goal and/or duration (eqs. 1-5: spatial and
    temporal scaling) and return the motion and its joint reference.

    Goals: ``goal`` in the model's space (7 rad or x, y, z m); ``goal_xyz`` (m) the tool-point
    goal (joint-space models: IK with the demonstrated goal's orientation; task-space models:
    the goal itself); ``goal_cup`` (m, pour): a goal that pours into a cup there (the cup must
    stand on the table), by ``goal_cup_method`` (:data:`envs.tasks.pour.GOAL_CUP_METHODS`,
    default ``"ik"``: the container's demonstrated pose relative to the cup carried over to the
    new cup and solved by IK, :func:`envs.tasks.pour.retarget_goal_ik`; ``"s0"``: the
    demonstrated final pose turned about the s0 axis, :func:`envs.tasks.pour.retarget_goal`).
    A task-space motion is turned into joints by IK in ``ik_env``'s model (gripper down).
    Joint goals, starts and the whole joint motion must lie within Baxter's joint limits; the
    duration must be in [:data:`MIN_DURATION`, :data:`MAX_DURATION`] s.

    Placing a task-space motion elsewhere (e.g. the drawing on another part of the paper):
    ``move_to`` (x, y m) puts the learned motion's start there and ``heading_deg`` (deg,
    counter-clockwise from base +x seen from above; the drawing's 90 is +y) turns its
    start-to-goal direction to that heading, about the vertical (:func:`placement_move`); the
    motion is moved rigidly, so its shape stays the learned one (:func:`moved_rollout`; a new
    start and goal alone would scale or shear each axis instead). ``start`` and ``goal``/``goal_xyz``
    may still be given (base frame; they are mapped back into the demonstrated frame).
    """
    n = model.n_dof_
    task = model.space_ == "task"
    if any(str(name).startswith("right_") for name in model.names_):
        raise StageError("the model is of Baxter's right arm; the simulated Baxter has the left arm only "
                         "(capture with --arm left)")
    if n != (3 if task else 7):
        raise StageError(f"a joint reference needs a 7-joint or a task-space (x, y, z) model, got {n} DOF "
                         f"({', '.join(model.names_)})")
    given = [name for name, value in (("goal", goal), ("goal-xyz", goal_xyz), ("goal-cup", goal_cup))
             if value is not None]
    if len(given) > 1:
        raise StageError(f"give one goal, not {' and '.join(given)}")
    if goal_cup_method is not None and goal_cup is None:
        raise StageError("goal-cup-method needs goal-cup")
    placed = move_to is not None or heading_deg is not None
    if placed and not task:
        raise StageError("move-to and heading-deg place a task-space motion (x, y, z): the model is in joint "
                         "space")
    new_goal = _vector("goal", goal, n)
    if goal_xyz is not None:
        new_goal = _vector("goal-xyz", goal_xyz, 3) if task else joint_goal_for_xyz(model, goal_xyz)
    if goal_cup is not None:
        if task:
            raise StageError("goal-cup needs a joint-space pouring model (7 joints)")
        new_goal = joint_goal_for_cup(model, goal_cup, goal_cup_method)
    new_start = _vector("start", start, n)
    if not task:
        for name, value in (("start", new_start), ("goal", new_goal)):
            if value is not None:
                check_joint_limits(name, value)
    if duration is not None:
        duration = check_duration("duration", duration, minimum=MIN_DURATION, error=StageError)
    if placed:
        motion = moved_rollout(model, placement_move(model, move_to, heading_deg), start=new_start, goal=new_goal,
                               duration=duration)
    else:
        motion = model.rollout(start=new_start, goal=new_goal, duration=duration, dt=TRAJECTORY_DT)
    if task:
        from envs.robot import UnreachableTargetError
        from envs.tasks.draw import task_to_joint_reference

        try:
            joint = task_to_joint_reference(robot_model(ik_env), motion)
        except UnreachableTargetError as exc:
            index = min(max(exc.index, 0), len(motion.t) - 1)
            raise StageError(f"the tool path is out of reach at t = {motion.t[index]:.2f} s, (x, y, z) = "
                             f"({', '.join(f'{v:.3f}' for v in exc.position)}) m") from None
    else:
        joint = motion
    check_joint_limits("the motion", joint.q, joint.t)
    check_joint_velocities("the motion", joint.qd, joint.t)
    return Reference(motion, joint, motion.q[-1].copy(), motion.q[0].copy())


# ----------------------------------------------------------------------------- track
def check_env_id(env_id: object) -> str:
    """``env_id`` without an ``envs:`` prefix if it names a Baxter environment
    (:data:`envs.ENVIRONMENTS`), else :class:`StageError` naming the known ones."""
    import envs

    if not isinstance(env_id, str) or (name := env_id.removeprefix("envs:")) not in envs.ENVIRONMENTS:
        raise StageError(f"unknown environment {env_id!r} (Baxter environments: {', '.join(envs.ENVIRONMENTS)})")
    return name


def track(trajectory: Trajectory | None, env_id: str, *, controller: str = "rbfnn", payload: float | None = None,
          env_options: Mapping[str, Any] | None = None, duration: float | None = None, seed: int = 0,
          scene_every: float | None = 0.05, actuation: str | Mapping[str, Any] | None = None,
          gains: str = "auto", progress: Callable[[int, int], None] | None = None,
          video: EpisodeVideo | None = None) -> TrackingResult:
    """Execute a joint reference with a controller in an environment and measure it.

    ``actuation`` (a preset name such as ``"baxter"`` or a dict of
    :class:`envs.robot.actuation.Actuation` parameters; None: the environment's ideal default)
    and ``gains`` (:data:`envs.robot.controllers.GAIN_CHOICES`) go to
    :func:`envs.evaluate.evaluate_tracking`.

    ``trajectory`` None tracks the environment's own reference (e.g. the circle) for
    ``duration`` s (default 20). Otherwise the episode runs until the environment ends it
    (the reference plus the task's settle time) unless ``duration`` is shorter. Returns
    :func:`envs.evaluate.evaluate_tracking`'s :class:`~envs.evaluate.TrackingResult` (with the
    task's own outcome: poured share, ink error, drawn jerk).

    ``video`` (a :class:`cli.video.EpisodeVideo`) films the episode: the environment is made to
    render (its :meth:`~cli.video.EpisodeVideo.env_kwargs`) and the video is the episode's
    ``step_hook``; the caller closes it (the MP4 is written then). Rendering changes nothing in
    the simulation: the result is the same with and without a video.
    """
    from envs.evaluate import evaluate_tracking

    env_id = check_env_id(env_id)
    options = dict(env_options or {})
    if payload is not None:
        options["payload_mass"] = check_number("payload", payload, minimum=0.0, unit="kg", error=StageError)
    if duration is not None:
        duration = check_duration("duration", duration, error=StageError)
    if trajectory is not None:
        if trajectory.n_dof != 7:
            hint = (" (a task-space path? track its joint reference, <name>.joint.npz)" if trajectory.n_dof == 3
                    else "")
            raise StageError(f"a joint reference needs 7 joints, got {trajectory.n_dof}{hint}")
        options["reference"] = trajectory
        limit = trajectory.duration + SETTLE_BOUND
        duration = limit if duration is None else min(float(duration), limit)
    elif duration is None:
        duration = OWN_REFERENCE_DURATION
    env_kwargs = {"actuation": actuation} if actuation is not None else {}
    if video is not None:
        env_kwargs.update(video.env_kwargs())
    return evaluate_tracking(env_id, "rbfnn" if controller is None else controller, duration=duration,
                             seed=seed, env_options=options, scene_every=scene_every, progress=progress,
                             env_kwargs=env_kwargs or None, gains=gains, step_hook=video)


def demo_draw_statistics(demos: DemoSet) -> dict[str, float]:
    """Mean ink error (m) and mean squared jerk (m^2/s^6) of task-space drawing demonstrations.

    The ink error of each demonstration is against the default target curve, the one it was drawn
    for (:func:`envs.tasks.draw.path_error` without ``target``), also when a case draws a moved
    target: the checks ask whether the robot draws its target better than the person drew theirs
    (moving a demonstration onto another target would only add the move's own error).
    """
    from envs.tasks.draw import mean_squared_jerk, path_error

    return {"demo_ink_error": float(np.mean([path_error(q) for q in demos.positions])),
            "demo_jerk": float(np.mean([mean_squared_jerk(t, q[:, :2])
                                        for t, q in zip(demos.times, demos.positions, strict=True)]))}
