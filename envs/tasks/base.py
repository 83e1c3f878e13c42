"""The task interface (dm_control's Task role): scene, reference, reward, termination.

A task adds its objects to the robot's :class:`mujoco.MjSpec` before compiling
(:meth:`Task.build`), looks up their ids once compiled (:meth:`Task.bind`), and is
then asked for the default reference, the episode's initial state, the task's
observation, the reward and the end-of-episode info. A new task is one small
file implementing these methods.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from dmp_pipeline import Trajectory
from dmp_pipeline.control import EpisodeLog

from ..robot import BaxterPhysics

#: Height (m, base frame) of the table top used by the pouring and drawing tasks.
TABLE_TOP_Z = -0.22
#: Table extent: centre (x, y) and half sizes (m, base frame).
TABLE_CENTRE = (0.75, 0.25)
TABLE_HALF = (0.35, 0.55)
#: Height (m, base frame) of the floor plane (:func:`add_overview_camera`), 0.71 m below the table top.
FLOOR_Z = -0.93
#: Collision bits of the floor: it collides with the objects a task adds (MuJoCo's default bits
#: 1/1, and the pouring task's water and held objects, contype 1 | 4, conaffinity 4) and with
#: nothing else, not with the robot's links (contype 1, conaffinity 2: 1 & 4 = 0 and 5 & 2 = 0).
FLOOR_CONTYPE, FLOOR_CONAFFINITY = 5, 4


@dataclass(frozen=True)
class TaskCheck:
    """A task check's result: the measured ``value``, the ``threshold`` it is compared with,
    whether it ``passed`` and a ``note`` saying why where that is not obvious."""

    value: float
    threshold: float
    passed: bool
    note: str = ""


def read_only(trajectory: Trajectory) -> Trajectory:
    """A copy of ``trajectory`` whose arrays ``t``, ``q``, ``qd``, ``qdd`` are read-only.

    For references handed out from a cache: a caller cannot change them in place for every
    other environment that shares them (``trajectory.q[0] = ...`` raises ``ValueError``)."""
    copy = dataclasses.replace(trajectory, t=np.array(trajectory.t), q=np.array(trajectory.q),
                               qd=np.array(trajectory.qd), qdd=np.array(trajectory.qdd))
    for array in (copy.t, copy.q, copy.qd, copy.qdd):
        array.setflags(write=False)
    return copy


def kinematic_key(model: mujoco.MjModel) -> bytes:
    """What makes ``model``'s kinematics (and so its IK solutions) what they are, as bytes:
    every body's position and orientation and every joint's range."""
    return np.concatenate([model.body_pos.ravel(), model.body_quat.ravel(), model.jnt_range.ravel()]).tobytes()


class ReferenceCache:
    """A cache of the read-only references ``build(model, *args) -> Trajectory`` per kinematic
    model (:func:`kinematic_key`) and arguments, least recently used first out.

    Environments with the same kinematics share one solved reference (IK along a path takes
    ~0.1-1 s); each gets the same :func:`read_only` :class:`Trajectory`, so none can change it
    for the others. The cache keeps no model alive (it stores keys, not models).
    """

    def __init__(self, build: Callable[..., Trajectory], maxsize: int = 4) -> None:
        self._build = build
        self._maxsize = int(maxsize)
        self._entries: OrderedDict[tuple[bytes, tuple[Hashable, ...]], Trajectory] = OrderedDict()

    def __call__(self, model: mujoco.MjModel, *args: Hashable) -> Trajectory:
        """The reference for ``model`` and ``args`` (built on first use)."""
        key = (kinematic_key(model), args)
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        reference = read_only(self._build(model, *args))
        self._entries[key] = reference
        while len(self._entries) > self._maxsize:
            self._entries.popitem(last=False)
        return reference

    def clear(self) -> None:
        """Forget every cached reference."""
        self._entries.clear()


def add_table(spec: mujoco.MjSpec, top_z: float = TABLE_TOP_Z) -> None:
    """Add a static table (a box, top at ``top_z``) and a floor-level camera that sees arm and table."""
    thickness = 0.04
    spec.worldbody.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[TABLE_HALF[0], TABLE_HALF[1], thickness / 2],
        pos=[TABLE_CENTRE[0], TABLE_CENTRE[1], top_z - thickness / 2],
        rgba=[0.55, 0.4, 0.25, 1.0], friction=[0.8, 0.005, 0.0001])


def look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> list[float]:
    """MuJoCo ``xyaxes`` of a camera at ``eye`` looking at ``target`` (base frame, m), z up."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.tolist(), *up.tolist()]


def add_overview_camera(spec: mujoco.MjSpec) -> None:
    """Floor, lights and a fixed camera ``overview`` that shows the left arm and the table.

    The floor is a plane at :data:`FLOOR_Z` (infinite for collisions; drawn 6 m x 6 m) that
    stops falling objects (:data:`FLOOR_CONTYPE`, :data:`FLOOR_CONAFFINITY`), not the robot."""
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.1],
                            pos=[0.5, 0.3, FLOOR_Z], rgba=[0.75, 0.75, 0.78, 1.0],
                            contype=FLOOR_CONTYPE, conaffinity=FLOOR_CONAFFINITY)
    eye = (1.75, 1.35, 0.85)
    spec.worldbody.add_camera(name="overview", pos=list(eye), xyaxes=look_at(eye, (0.45, 0.2, 0.0)),
                              fovy=50.0)
    spec.worldbody.add_light(name="key", pos=[1.5, 0.0, 2.5], dir=[-0.4, 0.1, -1.0],
                             diffuse=[0.5, 0.5, 0.5], specular=[0.1, 0.1, 0.1])
    spec.worldbody.add_light(name="fill", pos=[0.0, 1.5, 2.0], dir=[0.3, -0.5, -1.0],
                             diffuse=[0.4, 0.4, 0.4], specular=[0.0, 0.0, 0.0])
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]


class Task:
    """Base class of the Baxter tasks; subclasses override what they need.

    Class attributes
    ----------------
    name : str
        Short name (``"track"``, ``"pour"``, ``"draw"``).
    default_payload_mass : float
        Payload at the tool point in kg unless ``reset(options={"payload_mass": ...})``.
    option_keys : tuple of str
        The task's own reset options (beyond ``reference``, ``payload_mass``, ``initial_qpos``).
    camera : str
        Camera used by ``render()``.
    settle_time : float
        Seconds the episode runs past the end of the reference (holding its last sample).
    """

    name = "task"
    default_payload_mass = 0.0
    option_keys: tuple[str, ...] = ()
    camera = "overview"
    settle_time = 0.0

    def build(self, spec: mujoco.MjSpec) -> None:
        """Add the task's objects to the robot's spec (before compiling)."""
        add_overview_camera(spec)

    def bind(self, physics: BaxterPhysics) -> None:
        """Look up ids of the task's objects in the compiled model."""

    def default_reference(self, physics: BaxterPhysics) -> Trajectory:
        """The reference used when ``reset`` gets none."""
        raise NotImplementedError

    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """The task's own reset options (keys of :attr:`option_keys` that were given), validated.

        Called by ``reset`` before it changes anything, so a bad value leaves the environment
        as it was: raise :class:`envs.base.OptionError` naming the key. Must not change the
        task's or the simulation's state. The returned values are what
        :meth:`initialize_episode` gets. Default: the options as given.
        """
        return dict(options)

    def sample_options(self, rng: np.random.Generator) -> dict[str, Any]:
        """This episode's task variation, drawn from ``rng`` (the env's generator, after seeding):
        values of the task's own reset options (:attr:`option_keys`), which ``reset`` then
        validates; options given to ``reset`` win. Default: nothing (no draw from ``rng``)."""
        return {}

    def initialize_episode(self, physics: BaxterPhysics, rng: np.random.Generator,
                           options: dict[str, Any]) -> None:
        """Set the task's initial state (after the arm's state is set, before ``mj_forward``);
        ``options`` are the task's own, as :meth:`check_options` returned them."""

    def observation_space(self) -> spaces.Box:
        """Space of the ``task`` observation entry."""
        return spaces.Box(-np.inf, np.inf, (3,), dtype=np.float64)

    def observation(self, physics: BaxterPhysics) -> np.ndarray:
        """The ``task`` observation entry; default: the tool point position (m, base frame)."""
        return physics.data.site_xpos[physics.handles.tool_site_id].copy()

    def decorate_scene(self, scene: mujoco.MjvScene) -> None:
        """Add visual-only geoms to a rendered scene (e.g. the ink trace); default: nothing."""

    def after_step(self, physics: BaxterPhysics, time: float) -> None:
        """Called after every physics step (e.g. to record an ink trace)."""

    def begin_episode(self, reference: Any, control_dt: float) -> None:
        """Told by the environment at every reset, after :meth:`initialize_episode`: the episode's
        joint reference (:class:`envs.reference.JointReference`, sampled every ``control_dt`` s
        from ``data.time = 0``), for rewards that need it (e.g. the tracking error)."""
        self.reference = reference
        self.control_dt = float(control_dt)

    def reward(self, physics: BaxterPhysics) -> tuple[float, dict[str, float]]:
        """``(reward, terms)`` after a control step: the reward and every term it is made of
        (scalars, the same keys at every step, in ``info``). Default: 0 and no terms."""
        return 0.0, {}

    def progress(self, physics: BaxterPhysics) -> dict[str, float]:
        """The task's outcome so far, a few named floats with their unit in the name where they
        have one (recorded with an episode's series, e.g. ``{"poured": 0.4}``); default none."""
        return {}

    def success(self, physics: BaxterPhysics) -> bool:
        """``info["is_success"]`` after a control step: whether the task is achieved now."""
        return False

    def terminated(self, physics: BaxterPhysics) -> bool:
        """Whether the episode ended in a terminal state."""
        return False

    def info(self, physics: BaxterPhysics) -> dict[str, Any]:
        """Summary of the episode so far (returned by ``reset`` and at the episode's end)."""
        return {}

    # -- the task's own metrics and checks (after an episode) ----------------------------------
    #: Checks a scenario may ask of this task (``expect`` keys), with what they compare.
    checks: dict[str, str] = {}

    def outcome(self, physics: BaxterPhysics, log: EpisodeLog) -> dict[str, Any]:
        """The task's metrics of an episode just run (``log``: its record); default :meth:`info`."""
        return dict(self.info(physics))

    def describe(self, outcome: Mapping[str, Any]) -> str:
        """One short phrase for a summary table (e.g. ``poured 100%``); default ``-``."""
        return "-"

    def check(self, name: str, wanted: Any, outcome: Mapping[str, Any],
              demo_stats: Mapping[str, float] | None = None) -> TaskCheck:
        """Evaluate check ``name`` (one of :attr:`checks`) with the scenario's value ``wanted``."""
        raise KeyError(f"task {self.name!r} has no check {name!r} "
                       f"(its checks: {', '.join(self.checks) or 'none'})")
