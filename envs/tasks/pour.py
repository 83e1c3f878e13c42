"""Pouring task of the paper's section V-B1 (figs. 9-12): pour "water" from a held container into a cup.

Scene (m, kg, base frame; the table top is at :data:`~envs.tasks.base.TABLE_TOP_Z` = -0.22):

* **Container**: an open box of five box geoms held rigidly in the left gripper: the body
  ``container`` is a child of the ``payload`` body at the tool point, with ``gravcomp = 0``
  (the robot's built-in compensation does not know it; the 0 kg payload sphere is hidden).
  Inner size 60 mm along the gripper axis by 54 mm between the fingers
  (2 x :data:`CONTAINER_INNER_HALF`; the fingers grip its side walls) by
  :data:`CONTAINER_INNER_HEIGHT` = 70 mm deep, 4 mm walls, :data:`CONTAINER_MASS` = 0.08 kg.
  Its centre is the tool point and its axis (towards the opening) is the hand's +x axis,
  perpendicular to the gripper: the gripper holds it from the side, roughly horizontal, and
  rolling the forearm (w0, whose axis passes 1 cm from the tool point when w1 = 0) tilts the
  container about an axis through itself.
* **Water**: ``n_spheres`` free bodies (default :data:`DEFAULT_N_SPHERES` = 24, at most
  :data:`MAX_SPHERES`), spheres of radius :data:`SPHERE_RADIUS` = 6 mm and water's density
  (0.9 g each), ``gravcomp = 0``. They collide with each other, the container, the cup and
  the table and the floor (frictionless, like a liquid: ``condim = 1`` with contact
  priority, time constant :data:`WATER_SOLREF` = 5 ms), not with the robot's links. At each reset they are stacked
  in the container (a 4 x 4 lattice per layer, 13 mm pitch) with a seeded jitter of +-0.5 mm.
* **Cup**: an open square box on the table, inner 110 mm square (2 x :data:`CUP_INNER_HALF`)
  by :data:`CUP_INNER_HEIGHT` = 80 mm deep, 5 mm walls (its floor geom reaches 30 mm into the
  table, out of sight, so that no landing sphere goes through it). It is a mocap body:
  static, placed at each reset from ``reset(options={"cup_pos": (x, y, z)})`` (centre of its
  bottom, z = the table top) without touching the model. Defaults: :data:`DEMONSTRATED_CUP`
  (0.815, 0.195, -0.22), where the demonstrations pour, and :data:`OTHER_CUP`
  (0.779, 0.019, -0.22), "the other cup" of fig. 12(b): the demonstrated cup turned by
  -0.239 rad about the (vertical) s0 axis, 0.18 m to the robot's right at the same distance
  (0.754 m) from that axis, so that shifting s0's goal by -0.239 rad reaches it
  (:func:`retarget_goal`).

The pour, in joint space (rad, s0..w2), see :func:`pour_plan`:

* :data:`POUR_START` = (1.15, 0.90, -1.25, 2.00, -0.64, -0.15, 0): the container upright
  (tilt 0.1 deg) at the tool point (0.774, 0.433, 0.166), 0.24 m to the left of and 0.19 m
  above the final container position, the gripper horizontal;
* :data:`POUR_GOAL` = (0.80, 0.90, -1.25, 1.70, 1.70, 0, 0), the DMP goal: the container at
  (0.843, 0.295, 0.023) with a straight wrist, tilted 133.5 deg with its opening towards
  the robot's right (-y) and down; the spheres leave it at tilts of 100-125 deg and land
  around (0.815, 0.193), 0.16 m below.
* s0, e1 and w1 bring the container over the cup (minimum jerk over the first
  :data:`MOVE_END` = 60 % of the motion), w0 rolls the forearm by 2.34 rad (minimum jerk from
  :data:`TILT_START` = 35 % to 100 %); s1, e0 and w2 stay fixed, as in the paper. The
  default reference is this plan over :data:`POUR_DURATION` = 4 s, then
  :data:`HOLD_END` = 0.3 s at rest at the goal.

Sphere accounting, every step (the three shares sum to 1):

* *remaining*: the sphere's centre is inside the container's inner box (container frame);
* *poured*: not remaining, and its centre is inside the cup (within the inner square,
  between the top of the floor and the rim plus one radius);
* *spilled*: every other sphere (out of the container, not in the cup).

Task observation (``obs["task"]``, float64, shape (8,)):

===== ======== ===== ================================================================
index name     unit  meaning
===== ======== ===== ================================================================
0-2   tool     m     tool point position (base frame; the container's centre)
3-5   cup      m     cup position (centre of its bottom, base frame)
6     tilt     rad   angle between the container's axis and the vertical, in [0, pi]
7     poured   -     share of the spheres inside the cup, in [0, 1]
===== ======== ===== ================================================================

Reward: the poured share at each step, one term ``poured`` (the last step's reward is the
final share). ``info`` at reset and at the episode's end: ``poured``, ``spilled``,
``remaining`` (shares, sum 1), ``n_spheres`` and ``cup_pos`` ((3,) m). The default payload
is 0 kg (the container and the water are bodies of their own). An episode lasts the
reference's duration plus :attr:`PourTask.settle_time` (1.5 s), so the spheres land.

Simulation: the task switches MuJoCo's constraint solver to CG (Newton factorises a
Hessian over all ~150 DOFs; with the frictionless water CG is about 2x faster, same
solution within tolerance).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from dmp_pipeline import Trajectory
from dmp_pipeline.dmp import minimum_jerk_blend
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_choice, check_duration, check_int

from ..base import OptionError
from ..robot import PAYLOAD_BODY, BaxterPhysics
from ..robot.baxter import ARM_JOINTS, LEFT_ARM_MOUNT_RPY, LEFT_ARM_MOUNT_XYZ
from .base import TABLE_CENTRE, TABLE_HALF, TABLE_TOP_Z, Task, TaskCheck, add_table, read_only

# ----------------------------------------------------------------------------- geometry (m, kg)
#: Container inner half sizes: along the gripper axis (hand z), between the fingers (hand y).
CONTAINER_INNER_HALF = (0.030, 0.027)
#: Container inner depth along its axis (hand x).
CONTAINER_INNER_HEIGHT = 0.07
CONTAINER_WALL = 0.004
CONTAINER_MASS = 0.08

SPHERE_RADIUS = 0.006
#: Sphere mass: water density (1000 kg/m^3).
SPHERE_DENSITY = 1000.0
DEFAULT_N_SPHERES = 24
#: Largest number of spheres (three layers of the 4 x 4 lattice, 39 mm of the 70 mm depth).
MAX_SPHERES = 48
#: Contact time constant (s) and damping ratio of every water contact (stiffer than MuJoCo's default
#: 0.02 s, so that a sphere landing at 2 m/s sinks a few mm, not a few cm, into what it hits).
WATER_SOLREF = (0.005, 1.0)
#: Half-width (m) of the uniform jitter of the spheres' initial positions.
SPHERE_JITTER = 0.0005

#: Cup: inner half size (square), inner depth (from the top of its floor to the rim), wall.
CUP_INNER_HALF = 0.055
CUP_INNER_HEIGHT = 0.08
CUP_WALL = 0.005
#: How far the cup's floor geom reaches below the table top (inside the table, not visible).
CUP_FLOOR_DEPTH = 0.03

#: Where the demonstrations pour: centre of the cup's bottom (base frame, z = table top).
DEMONSTRATED_CUP = (0.815, 0.195, TABLE_TOP_Z)
#: "The other cup" of fig. 12(b): DEMONSTRATED_CUP turned by -0.239 rad about the s0 axis (0.18 m
#: to the robot's right, same distance from the axis).
OTHER_CUP = (0.779, 0.019, TABLE_TOP_Z)

# ----------------------------------------------------------------------------- motion (rad, s)
#: Joints the person moves (indices into s0..w2): s0, e1, w0, w1; the others are held.
MOVING_JOINTS = (0, 3, 4, 5)
HELD_JOINTS = (1, 2, 6)
#: Joints that bring the container over the cup (s0, e1, w1), and the tilting joint (w0).
TRANSLATION_JOINTS = (0, 3, 5)
TILT_JOINT = 4
#: Start of the pour (rad, s0..w2): container upright to the left of and above the cup, gripper horizontal.
POUR_START = (1.15, 0.90, -1.25, 2.00, -0.64, -0.15, 0.0)
#: End of the pour (rad, s0..w2; the DMP goal): container over DEMONSTRATED_CUP, tilted 133.5 deg.
POUR_GOAL = (0.80, 0.90, -1.25, 1.70, 1.70, 0.0, 0.0)
#: Motion time of the nominal pour and time at rest at its end (s).
POUR_DURATION = 4.0
HOLD_END = 0.3
#: Fractions of the motion: translation ends at MOVE_END, the tilt runs from TILT_START to 1.
MOVE_END = 0.6
TILT_START = 0.35

_RGBA_CONTAINER = (0.85, 0.85, 0.9, 0.6)
_RGBA_WATER = (0.15, 0.45, 0.95, 1.0)
_RGBA_CUP = (0.9, 0.55, 0.2, 1.0)
#: Collision bits: water and held objects collide with each other and with the scene
#: (contype 1 | 4, conaffinity 4), but not with the robot's links (contype 1, conaffinity 2).
_WATER_CONTYPE, _WATER_CONAFFINITY = 5, 4
_CUP_CONTYPE, _CUP_CONAFFINITY = 4, 4


def s0_axis_xy() -> np.ndarray:
    """Position (x, y) in m, base frame, of the (vertical) s0 joint axis."""
    yaw = LEFT_ARM_MOUNT_RPY[2]
    offset = ARM_JOINTS[0].xyz
    return np.array([LEFT_ARM_MOUNT_XYZ[0] + math.cos(yaw) * offset[0] - math.sin(yaw) * offset[1],
                     LEFT_ARM_MOUNT_XYZ[1] + math.sin(yaw) * offset[0] + math.cos(yaw) * offset[1]])


def retarget_goal(goal: ArrayLike, cup_pos: ArrayLike,
                  demonstrated_cup: ArrayLike = DEMONSTRATED_CUP) -> np.ndarray:
    """A pour goal (7,) rad for a cup at ``cup_pos`` from the goal (7,) for ``demonstrated_cup``.

    s0 is shifted by the change of the cup's azimuth about the (vertical) s0 axis, so the
    whole final pose turns about that axis with the cup; the other joints are unchanged. Exact
    for cups at the same distance from the s0 axis (as :data:`OTHER_CUP`); a difference in
    distance moves the pour by the same amount relative to the cup.
    """
    axis = s0_axis_xy()
    new = np.asarray(cup_pos, dtype=float)[:2] - axis
    old = np.asarray(demonstrated_cup, dtype=float)[:2] - axis
    out = np.array(goal, dtype=float)
    out[0] += math.atan2(new[1], new[0]) - math.atan2(old[1], old[0])
    return out


# ----------------------------------------------------------------------------- plans
def pour_plan(t: ArrayLike, start: ArrayLike, goal: ArrayLike, duration: float, *,
              move_end: float = MOVE_END, tilt_start: float = TILT_START,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pour's joint plan at times ``t`` (T,) s: q (T, 7) rad, qd (T, 7) rad/s, qdd (T, 7) rad/s^2.

    Every joint goes from ``start`` (7,) to ``goal`` (7,) with a minimum-jerk profile: s0, e1
    and w1 over [0, ``move_end`` * duration], w0 (the tilt) over [``tilt_start`` * duration,
    duration], the other joints (normally start = goal) over [0, duration]. Before 0 the
    plan is at ``start``, after ``duration`` at ``goal``, at rest.
    """
    t = np.asarray(t, dtype=float)
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    begin = np.zeros(7)
    end = np.full(7, float(duration))
    end[list(TRANSLATION_JOINTS)] = move_end * duration
    begin[TILT_JOINT] = tilt_start * duration
    span = end - begin
    p, dp, ddp = minimum_jerk_blend((t[:, None] - begin) / span)
    delta = goal - start
    return start + delta * p, delta * dp / span, delta * ddp / span ** 2


def nominal_reference(start: ArrayLike = POUR_START, goal: ArrayLike = POUR_GOAL,
                      duration: float = POUR_DURATION, hold_end: float = HOLD_END,
                      dt: float = 0.001) -> Trajectory:
    """The nominal pour as a joint reference: :func:`pour_plan` for ``duration`` s then
    ``hold_end`` s at rest at the goal, sampled every ``dt`` s."""
    total = duration + hold_end
    t = np.linspace(0.0, total, int(round(total / dt)) + 1)
    return Trajectory(t, *pour_plan(t, start, goal, duration))


@lru_cache(maxsize=8)
def _cached_nominal(duration: float) -> Trajectory:
    """:func:`nominal_reference` for ``duration`` s, shared by the envs: read-only arrays."""
    return read_only(nominal_reference(duration=duration))


# ----------------------------------------------------------------------------- scene
def _boxes_inertia(boxes: list[tuple[np.ndarray, np.ndarray]], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia about it (3,) (diagonal, body axes) of uniform boxes
    given as (centre, half sizes) in the body frame, with total ``mass``."""
    volumes = np.array([np.prod(2.0 * half) for _, half in boxes])
    masses = mass * volumes / volumes.sum()
    centres = np.array([c for c, _ in boxes])
    com = masses @ centres / mass
    inertia = np.zeros(3)
    for m, (centre, half) in zip(masses, boxes, strict=True):
        h2 = (2.0 * half) ** 2
        own = m / 12.0 * np.array([h2[1] + h2[2], h2[0] + h2[2], h2[0] + h2[1]])
        r = centre - com
        inertia += own + m * (r @ r - r * r)
    return com, inertia


def _open_box(inner_half: tuple[float, float], height: float, wall: float,
              bottom_z: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The five boxes (centre, half sizes) of an open box whose inner floor is at ``bottom_z``."""
    a, b = inner_half
    top = bottom_z + height
    mid = 0.5 * (bottom_z + top)
    return [
        (np.array([0.0, 0.0, bottom_z - wall / 2]), np.array([a + wall, b + wall, wall / 2])),
        (np.array([a + wall / 2, 0.0, mid]), np.array([wall / 2, b + wall, height / 2])),
        (np.array([-a - wall / 2, 0.0, mid]), np.array([wall / 2, b + wall, height / 2])),
        (np.array([0.0, b + wall / 2, mid]), np.array([a, wall / 2, height / 2])),
        (np.array([0.0, -b - wall / 2, mid]), np.array([a, wall / 2, height / 2])),
    ]


def container_lattice(n: int, radius: float = SPHERE_RADIUS) -> np.ndarray:
    """Initial sphere centres (n, 3) in the container frame: a lattice filling the inner box
    layer by layer from the floor (x along the gripper axis, y between the fingers, z up)."""
    a, b = CONTAINER_INNER_HALF
    pitch = 2.0 * radius + 0.001
    nx = int((2 * a) // pitch)
    ny = int((2 * b) // pitch)
    nz = int(CONTAINER_INNER_HEIGHT // pitch)
    if n > nx * ny * nz:
        raise ValueError(f"at most {nx * ny * nz} spheres of radius {radius} m fit the container, got {n}")
    xs = (np.arange(nx) - (nx - 1) / 2) * pitch
    ys = (np.arange(ny) - (ny - 1) / 2) * pitch
    zs = -CONTAINER_INNER_HEIGHT / 2 + radius + 0.0005 + np.arange(nz) * pitch
    grid = np.array([(x, y, z) for z in zs for x in xs for y in ys])
    return grid[:n]


def add_container(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Add the open container at the tool point (child of the payload body), axis = hand +x."""
    payload = spec.body(PAYLOAD_BODY)
    for geom in payload.geoms:  # the (0 kg) payload sphere would sit inside the container
        geom.rgba = (0.0, 0.0, 0.0, 0.0)
    # container axes in the hand frame: x_c = hand z (gripper axis), y_c = -hand y, z_c = hand x
    rotation = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # columns
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    body = payload.add_body(name="container", pos=(0.0, 0.0, 0.0), quat=quat)
    boxes = _open_box(CONTAINER_INNER_HALF, CONTAINER_INNER_HEIGHT, CONTAINER_WALL,
                      -CONTAINER_INNER_HEIGHT / 2)
    com, inertia = _boxes_inertia(boxes, CONTAINER_MASS)
    body.mass = CONTAINER_MASS
    body.ipos = com
    body.iquat = (1.0, 0.0, 0.0, 0.0)
    body.inertia = inertia
    body.explicitinertial = True
    body.gravcomp = 0.0
    for k, (centre, half) in enumerate(boxes):
        body.add_geom(name=f"container_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                      rgba=_RGBA_CONTAINER, contype=_WATER_CONTYPE, conaffinity=_WATER_CONAFFINITY)
    return body


def add_cup(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Add the cup: a mocap body (static, moved at reset) of five box geoms; origin = bottom centre."""
    body = spec.worldbody.add_body(name="cup", pos=DEMONSTRATED_CUP, mocap=True)
    boxes = _open_box((CUP_INNER_HALF, CUP_INNER_HALF), CUP_INNER_HEIGHT, CUP_WALL, CUP_WALL)
    # the floor reaches CUP_FLOOR_DEPTH into the table (hidden there), so no landing sphere goes through it
    half = boxes[0][1].copy()
    half[2] = (CUP_WALL + CUP_FLOOR_DEPTH) / 2
    boxes[0] = (np.array([0.0, 0.0, CUP_WALL - half[2]]), half)
    for k, (centre, half) in enumerate(boxes):
        body.add_geom(name=f"cup_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                      rgba=_RGBA_CUP, contype=_CUP_CONTYPE, conaffinity=_CUP_CONAFFINITY)
    return body


def add_water(spec: mujoco.MjSpec, n: int, radius: float = SPHERE_RADIUS) -> None:
    """Add ``n`` free spheres ``water_00``, ... (placed in the container at each reset)."""
    mass = SPHERE_DENSITY * 4.0 / 3.0 * math.pi * radius ** 3
    for i in range(n):
        body = spec.worldbody.add_body(name=f"water_{i:02d}", pos=(0.0, 0.0, -1.0 - 2.5 * radius * i))
        body.mass = mass
        body.ipos = (0.0, 0.0, 0.0)
        body.inertia = np.full(3, 0.4 * mass * radius ** 2)
        body.explicitinertial = True
        body.gravcomp = 0.0
        body.add_freejoint(name=f"water_{i:02d}")
        body.add_geom(name=f"water_{i:02d}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(radius, 0.0, 0.0),
                      rgba=_RGBA_WATER, contype=_WATER_CONTYPE, conaffinity=_WATER_CONAFFINITY,
                      condim=1, priority=1, solref=WATER_SOLREF)


def add_closeup_camera(spec: mujoco.MjSpec) -> None:
    """A camera ``"pour"`` looking at the cup and the container from the front-left, 1 m away."""
    target = np.array([DEMONSTRATED_CUP[0], DEMONSTRATED_CUP[1], -0.1])
    eye = np.array([1.55, 0.75, 0.35])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    spec.worldbody.add_camera(name="pour", pos=eye, xyaxes=[*right, *up])


def validate_cup_pos(value: object) -> np.ndarray:
    """The ``cup_pos`` option as an array (3,) (m, base frame), or :class:`OptionError`.

    The cup must stand on the table: z within 1 mm of the table top and its footprint inside
    the table's extent.
    """
    try:
        pos = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise OptionError(f"option 'cup_pos' must be 3 numbers (x, y, z) in m, got {value!r}") from None
    if pos.shape != (3,):
        raise OptionError(f"option 'cup_pos' must have shape (3,) (x, y, z in m), got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise OptionError("option 'cup_pos' contains NaN or inf")
    if abs(pos[2] - TABLE_TOP_Z) > 1e-3:
        raise OptionError(f"option 'cup_pos': the cup must stand on the table top, z = {TABLE_TOP_Z} m; "
                          f"got z = {pos[2]:.4f} m")
    reach = CUP_INNER_HALF + CUP_WALL
    for axis, name in ((0, "x"), (1, "y")):
        low = TABLE_CENTRE[axis] - TABLE_HALF[axis] + reach
        high = TABLE_CENTRE[axis] + TABLE_HALF[axis] - reach
        if not low <= pos[axis] <= high:
            raise OptionError(f"option 'cup_pos': the cup is off the table ({name} = {pos[axis]:.4f} m; "
                              f"the cup fits for {name} in [{low:.3f}, {high:.3f}] m)")
    return pos


# ----------------------------------------------------------------------------- task
class PourTask(Task):
    """Section V-B1: pour the spheres from the held container into the cup (see the module docstring).

    Parameters
    ----------
    n_spheres : int
        Number of water spheres (1 to :data:`MAX_SPHERES`), default 24.
    duration : float
        Motion time (s) of the default reference (then 0.3 s at rest), default 4.
    settle_time : float
        Seconds the episode runs past the reference's end (the spheres land), default 1.5.
    cup_pos : (3,) floats
        Cup position used when ``reset`` gets no ``cup_pos`` (m, base frame), default
        :data:`DEMONSTRATED_CUP`.
    camera : {"overview", "pour"}
        Camera of ``render()``: the arm and the table, or a close-up of the cup and container.
    """

    name = "pour"
    default_payload_mass = 0.0
    option_keys = ("cup_pos",)
    settle_time = 1.5

    def __init__(self, n_spheres: int = DEFAULT_N_SPHERES, *, duration: float = POUR_DURATION,
                 settle_time: float = 1.5, cup_pos: tuple[float, float, float] = DEMONSTRATED_CUP,
                 camera: str = "overview") -> None:
        self.n_spheres = check_int("n_spheres", n_spheres, minimum=1, maximum=MAX_SPHERES)
        self.duration = check_duration("duration", duration)
        self.settle_time = check_duration("settle_time", settle_time, zero_ok=True)
        self.camera = check_choice("camera", camera, ("overview", "pour"))
        try:
            self.default_cup = validate_cup_pos(cup_pos)
        except OptionError as exc:
            raise InvalidInputError(str(exc).replace("option 'cup_pos'", "cup_pos")) from None
        self._lattice = container_lattice(self.n_spheres)
        self._cup_box = np.array([CUP_INNER_HALF, CUP_INNER_HALF, (CUP_INNER_HEIGHT + SPHERE_RADIUS) / 2])
        self._set_cup(self.default_cup)

    def _set_cup(self, cup: np.ndarray) -> None:
        self.cup_pos = np.array(cup, dtype=float)
        # centre of the cup's inner volume (from the top of its floor to the rim plus a radius)
        self._cup_centre = self.cup_pos + np.array([0.0, 0.0, CUP_WALL + self._cup_box[2]])
        self._cup_top = float(self._cup_centre[2] + self._cup_box[2])

    # -- scene ---------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        super().build(spec)
        spec.option.solver = mujoco.mjtSolver.mjSOL_CG
        add_table(spec)
        add_container(spec)
        add_cup(spec)
        add_water(spec, self.n_spheres)
        add_closeup_camera(spec)

    def bind(self, physics: BaxterPhysics) -> None:
        model = physics.model

        def lookup(obj: mujoco.mjtObj, name: str) -> int:
            idx = mujoco.mj_name2id(model, obj, name)
            if idx < 0:
                raise ValueError(f"the model has no {name!r}; was it built by PourTask.build?")
            return int(idx)

        self._container_id = lookup(mujoco.mjtObj.mjOBJ_BODY, "container")
        cup = lookup(mujoco.mjtObj.mjOBJ_BODY, "cup")
        self._cup_mocap = int(model.body_mocapid[cup])
        joints = [lookup(mujoco.mjtObj.mjOBJ_JOINT, f"water_{i:02d}") for i in range(self.n_spheres)]
        qadr = model.jnt_qposadr[joints]
        vadr = model.jnt_dofadr[joints]
        n = self.n_spheres
        if np.array_equal(qadr, qadr[0] + 7 * np.arange(n)) and np.array_equal(vadr, vadr[0] + 6 * np.arange(n)):
            # contiguous free joints: (n, 7) and (n, 6) views of qpos and qvel
            self._qpos = physics.data.qpos[qadr[0]:qadr[0] + 7 * n].reshape(n, 7)
            self._qvel = physics.data.qvel[vadr[0]:vadr[0] + 6 * n].reshape(n, 6)
        else:  # pragma: no cover - add_water adds the spheres in order
            raise ValueError("the water spheres' joints are not contiguous in qpos")
        self._container_box = np.array([*CONTAINER_INNER_HALF, CONTAINER_INNER_HEIGHT / 2])
        # distance from the container's origin to its farthest point (m)
        self._container_reach = float(np.linalg.norm(
            [CONTAINER_INNER_HALF[0] + CONTAINER_WALL, CONTAINER_INNER_HALF[1] + CONTAINER_WALL,
             CONTAINER_INNER_HEIGHT / 2 + CONTAINER_WALL]))
        self._cache_time = -1.0

    def default_reference(self, physics: BaxterPhysics) -> Trajectory:
        return _cached_nominal(self.duration)

    # -- episode -------------------------------------------------------------------------------
    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        return {"cup_pos": validate_cup_pos(options["cup_pos"])} if "cup_pos" in options else {}

    def initialize_episode(self, physics: BaxterPhysics, rng: np.random.Generator,
                           options: dict[str, Any]) -> None:
        cup = validate_cup_pos(options["cup_pos"]) if "cup_pos" in options else self.default_cup
        model, data = physics.model, physics.data
        self._set_cup(cup)
        data.mocap_pos[self._cup_mocap] = cup
        data.mocap_quat[self._cup_mocap] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(model, data)  # the container's pose for the arm's initial state
        rotation = data.xmat[self._container_id].reshape(3, 3)
        local = self._lattice + rng.uniform(-SPHERE_JITTER, SPHERE_JITTER, self._lattice.shape)
        self._qpos[:, :3] = data.xpos[self._container_id] + local @ rotation.T
        self._qpos[:, 3:] = (1.0, 0.0, 0.0, 0.0)
        self._qvel[:] = 0.0
        self._cache_time = -1.0

    # -- accounting ----------------------------------------------------------------------------
    def sphere_positions(self, physics: BaxterPhysics) -> np.ndarray:
        """Sphere centres (n, 3) in m, base frame (from ``qpos``, a copy)."""
        return self._qpos[:, :3].copy()

    def _masks(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(in_cup, in_container), each (n,) bool, at the current state of ``data``."""
        pos = self._qpos[:, :3]
        local = (pos - data.xpos[self._container_id]) @ data.xmat[self._container_id].reshape(3, 3)
        in_container = (np.abs(local) <= self._container_box).all(axis=1)
        in_cup = (np.abs(pos - self._cup_centre) <= self._cup_box).all(axis=1) & ~in_container
        return in_cup, in_container

    def shares(self, physics: BaxterPhysics) -> tuple[float, float, float]:
        """(poured, spilled, remaining): shares of the spheres in the cup, elsewhere and in the
        container (each in [0, 1], summing to 1), at the current state.

        The container's pose is the one of the last kinematics pass (``mj_step`` computes it
        at the beginning of a step, so it lags the spheres' positions by one 1 ms step).
        """
        in_cup, in_container = self._masks(physics.data)
        n = self.n_spheres
        poured = int(np.count_nonzero(in_cup))
        remaining = int(np.count_nonzero(in_container))
        return poured / n, (n - poured - remaining) / n, remaining / n

    def _poured(self, physics: BaxterPhysics) -> float:
        """The poured share, computed once per simulation time (reward and observation share it)."""
        data = physics.data
        if data.time != self._cache_time:
            self._cache_time = data.time
            z = self._qpos[:, 2]
            if z.min() > self._cup_top:  # fast path: every sphere is above the cup
                self._cached_poured = 0.0
            elif data.xpos[self._container_id, 2] - self._container_reach > self._cup_top:
                # the container is above the cup: no sphere can be in both
                inside = (np.abs(self._qpos[:, :3] - self._cup_centre) <= self._cup_box).all(axis=1)
                self._cached_poured = np.count_nonzero(inside) / self.n_spheres
            else:
                self._cached_poured = self.shares(physics)[0]
        return self._cached_poured

    def tilt(self, physics: BaxterPhysics) -> float:
        """Angle (rad) between the container's axis and the vertical (0 upright, pi upside down)."""
        return float(math.acos(max(-1.0, min(1.0, physics.data.xmat[self._container_id][8]))))

    # -- observation, reward, info -------------------------------------------------------------
    def observation_space(self) -> spaces.Box:
        low = np.array([-np.inf] * 6 + [0.0, 0.0])
        high = np.array([np.inf] * 6 + [np.pi, 1.0])
        return spaces.Box(low, high, dtype=np.float64)

    def observation(self, physics: BaxterPhysics) -> np.ndarray:
        obs = np.empty(8)
        obs[:3] = physics.data.site_xpos[physics.handles.tool_site_id]
        obs[3:6] = self.cup_pos
        obs[6] = self.tilt(physics)
        obs[7] = self._poured(physics)
        return obs

    def reward(self, physics: BaxterPhysics) -> tuple[float, dict[str, float]]:
        poured = self._poured(physics)
        return poured, {"poured": poured}

    def info(self, physics: BaxterPhysics) -> dict[str, Any]:
        poured, spilled, remaining = self.shares(physics)
        return {"poured": poured, "spilled": spilled, "remaining": remaining,
                "n_spheres": self.n_spheres, "cup_pos": self.cup_pos.copy()}

    checks = {"poured_min": "share of the spheres in the cup at the end >= the value"}

    def describe(self, outcome: Mapping[str, Any]) -> str:
        return f"poured {100 * float(outcome['poured']):.0f}%"

    def check(self, name: str, wanted: Any, outcome: Mapping[str, Any],
              demo_stats: Mapping[str, float] | None = None) -> TaskCheck:
        if name != "poured_min":
            return super().check(name, wanted, outcome, demo_stats)
        value = float(outcome["poured"])
        return TaskCheck(value, float(wanted), bool(value >= wanted))
