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
  the table and the floor, not with the robot's links. With each other, the container and
  the cup they are frictionless, like a liquid (``condim = 1`` with contact priority 1, time
  constant :data:`WATER_SOLREF` = 5 ms). At each reset they are stacked in the container (a
  4 x 4 lattice per layer, 13 mm pitch) with a seeded jitter of +-0.5 mm.
* **Where spilled water lands**: the table and the floor (a plane at
  :data:`~envs.tasks.base.FLOOR_Z` = -0.93, which collides with the water, not with the robot)
  take over a sphere's contact parameters (:func:`make_landing_surfaces`: priority 2,
  ``condim = 6`` with sliding friction 1 and rolling friction 3 mm, overdamped ``solref``
  (3 ms, damping ratio 3), restitution ~0.02): a sphere that misses the cup stops within a few
  cm of where it lands, at rest within 0.5 s, instead of sliding off the table and away.
* **Cup**: an open square box on the table, inner 110 mm square (2 x :data:`CUP_INNER_HALF`)
  by :data:`CUP_INNER_HEIGHT` = 80 mm deep, 5 mm walls (its floor geom reaches 30 mm into the
  table, out of sight, so that no landing sphere goes through it). It is a mocap body:
  static, placed at each reset from ``reset(options={"cup_pos": (x, y, z)})`` (centre of its
  bottom, z = the table top) without touching the model. Defaults: :data:`DEMONSTRATED_CUP`
  (0.815, 0.195, -0.22), where the demonstrations pour, and :data:`OTHER_CUP`
  (0.779, 0.019, -0.22), "the other cup" of fig. 12(b): the demonstrated cup turned by
  -0.239 rad about the (vertical) s0 axis, 0.18 m to the robot's right at the same distance
  (0.754 m) from that axis, so that shifting s0's goal by -0.239 rad reaches it
  (:func:`retarget_goal`; within 1 mm, the coordinates being rounded to mm).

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

Retargeting the goal to another cup (:func:`retarget_pour_goal`, methods :data:`GOAL_CUP_METHODS`):

* ``"ik"`` (default, :func:`retarget_goal_ik`): the container's pose at the demonstrated goal
  (forward kinematics) is carried over to the new cup -- the same offset from the cup and the
  same tilt, both turned about the vertical by the change of the cup's azimuth seen from the
  s0 axis (:func:`transfer_pose`) -- and the goal joints are solved by IK seeded by the s0
  rule, within the joint limits; a cup the arm cannot pour into raises
  :class:`UnreachableCupError` saying why (reach, joint limit or tilt);
* ``"s0"`` (:func:`retarget_goal`): only s0 turns, by that azimuth change; exact for cups at
  the demonstrated distance from the s0 axis only.

Sphere accounting, every step (the three shares sum to 1):

* *remaining*: the sphere's centre is inside the container's inner box (container frame);
* *poured*: not remaining, and its centre is inside the cup (within the inner square,
  between the top of the floor and the rim plus one radius);
* *spilled*: every other sphere (out of the container, not in the cup), split by where it is
  (:func:`spill_places`; shares of all spheres, summing to the spilled share):

  * *spilled_on_table*: over the table top, its centre within one radius
    (:data:`ON_SURFACE_TOLERANCE`) of the height of a sphere resting there;
  * *spilled_on_floor*: its centre at most one radius above that of a sphere resting on the
    floor;
  * *spilled_elsewhere*: every other spilled sphere (falling, or lying on the cup's rim, the
    container's outside or another sphere);

  and how far it spread (:func:`spill_spread`): *spill_max_distance* and
  *spill_mean_distance*, the largest and the mean horizontal distance (m) of the spilled
  spheres' centres from the cup's vertical axis (0 when nothing is spilled).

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
final share). ``info`` at reset and at the episode's end (the same keys each time, floats,
ints and one array, so vector environments stack them): ``poured``, ``spilled``,
``remaining`` (shares, sum 1), ``spilled_on_table``, ``spilled_on_floor``,
``spilled_elsewhere`` (shares, sum ``spilled``), ``spill_max_distance``,
``spill_mean_distance`` (m), ``n_spheres`` and ``cup_pos`` ((3,) m). The default payload
is 0 kg (the container and the water are bodies of their own). An episode lasts the
reference's duration plus :attr:`PourTask.settle_time` (1.5 s), so the spheres land.

Simulation: the task switches MuJoCo's constraint solver to CG (Newton factorises a
Hessian over all ~150 DOFs; with the frictionless water CG is about 2x faster, same
solution within tolerance).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from dmp_pipeline import Trajectory
from dmp_pipeline.dmp import minimum_jerk_blend
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_choice, check_duration, check_int, check_number, check_vector

from ..base import OptionError
from ..robot import (
    JOINT_NAMES,
    PAYLOAD_BODY,
    TOOL_SITE,
    BaxterPhysics,
    IKSolution,
    IKSolver,
    UnreachableTargetError,
    bare_robot_model,
    get_handles,
)
from ..robot.baxter import ARM_JOINTS, LEFT_ARM_MOUNT_RPY, LEFT_ARM_MOUNT_XYZ
from ._reward_kernels import pour_counts
from .base import FLOOR_Z, TABLE_CENTRE, TABLE_HALF, TABLE_TOP_Z, Task, TaskCheck, add_table, read_only
from .rewards import Tolerance, check_weight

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

# ----------------------------------------------------------------------------- where spilled water lands
#: Contact priority of the table and the floor: above the water's (1), so a sphere's contact with
#: them takes their condim, friction, solref and solimp, not the water's frictionless ones (MuJoCo
#: modeling guide, "Contact parameters": the geom of higher priority sets them). The water's
#: contacts with itself, the container and the cup keep the water's parameters, so the pour is as
#: before. (The robot's links would also take these on the table; the pour never touches it.)
LANDING_PRIORITY = 2
#: Contact dimensionality 6: sliding, torsional and rolling friction, so a sphere that lands can
#: neither slide nor roll far (MuJoCo XML reference, geom/condim).
LANDING_CONDIM = 6
#: Friction (sliding, torsional m, rolling m). Sliding 1.0: a wetted drop does not skid on impact
#: (assumption; it stops the slide within the ~3 ms impact). Torsional and rolling 3 mm, half the
#: radius: a rolling sphere decelerates by (5/7) (0.003 / 0.006) 9.81 = 3.5 m/s^2, so one rolling
#: at 0.5 m/s stops within 4 cm (assumption: a drop stays about where it lands, as a bead on a
#: rough table would; MuJoCo's rolling friction is a torque = coefficient x normal force).
LANDING_FRICTION = (1.0, 0.003, 0.003)
#: solref (time constant s, damping ratio). Ratio 3 (overdamped): restitution ~0 for water
#: (assumption); measured here 0.017-0.020 for a sphere dropped on the table at 1-3.7 m/s (0.12
#: with the water's ratio 1). Time constant 3 ms (MuJoCo needs >= 2 timesteps, 2 ms): a sphere
#: landing at 2 m/s sinks 1.9 mm into the table, one falling 0.71 m to the floor (3.7 m/s) 4.2 mm.
LANDING_SOLREF = (0.003, 3.0)
#: solimp: MuJoCo's default (0.9, 0.95, 0.001, 0.5, 2), impedance 0.9 to 0.95 over 1 mm of
#: penetration (no reason to change it; assumption).
LANDING_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
#: The geoms where spilled water lands (:func:`add_table`, :func:`~envs.tasks.base.add_overview_camera`).
LANDING_GEOMS = ("table", "floor")
#: A spilled sphere counts as lying on the table (on the floor) when its centre is within this
#: distance (m, one radius) of the height of a sphere resting there; landing sinks it <= 4.2 mm.
ON_SURFACE_TOLERANCE = SPHERE_RADIUS

#: Cup: inner half size (square), inner depth (from the top of its floor to the rim), wall.
CUP_INNER_HALF = 0.055
CUP_INNER_HEIGHT = 0.08
CUP_WALL = 0.005
#: How far the cup's floor geom reaches below the table top (inside the table, not visible).
CUP_FLOOR_DEPTH = 0.03

#: Where the demonstrations pour: centre of the cup's bottom (base frame, z = table top).
DEMONSTRATED_CUP = (0.815, 0.195, TABLE_TOP_Z)
#: "The other cup" of fig. 12(b): DEMONSTRATED_CUP turned by -0.239 rad about the s0 axis (0.18 m
#: to the robot's right, same distance from the axis to 1 mm).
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


def cup_azimuth_change(cup_pos: ArrayLike, demonstrated_cup: ArrayLike = DEMONSTRATED_CUP) -> float:
    """Change (rad) of the cup's azimuth about the (vertical) s0 axis from ``demonstrated_cup`` to
    ``cup_pos`` (each (3,) m, base frame; only x, y count), in (-pi, pi], positive counter-clockwise
    seen from above."""
    axis = s0_axis_xy()
    new = np.asarray(cup_pos, dtype=float)[:2] - axis
    old = np.asarray(demonstrated_cup, dtype=float)[:2] - axis
    turn = math.atan2(new[1], new[0]) - math.atan2(old[1], old[0])
    return float(math.atan2(math.sin(turn), math.cos(turn)))


def retarget_goal(goal: ArrayLike, cup_pos: ArrayLike,
                  demonstrated_cup: ArrayLike = DEMONSTRATED_CUP) -> np.ndarray:
    """The ``"s0"`` rule: a pour goal (7,) rad for a cup at ``cup_pos`` from the goal (7,) for
    ``demonstrated_cup`` (m, base frame), turning joint s0 only.

    s0 is shifted by the change of the cup's azimuth about the (vertical) s0 axis
    (:func:`cup_azimuth_change`), so the whole final pose turns about that axis with the cup;
    the other joints are unchanged. Exact for cups at the same distance from the s0 axis (as
    :data:`OTHER_CUP`); a difference in distance moves the pour by the same amount relative to
    the cup (use :func:`retarget_goal_ik` there). The result may lie beyond s0's joint limits.
    """
    out = np.array(goal, dtype=float)
    out[0] += cup_azimuth_change(cup_pos, demonstrated_cup)
    return out


# ----------------------------------------------------------------------------- task-space retargeting
#: Rules that retarget the pour's goal to a new cup (``baxter-lfd retarget --goal-cup-method``, the
#: scenario key ``goal_cup_method``): ``"ik"`` carries the container's pose over to the cup and
#: solves the joints by IK (:func:`retarget_goal_ik`); ``"s0"`` turns joint s0 only
#: (:func:`retarget_goal`).
GOAL_CUP_METHODS = ("ik", "s0")
DEFAULT_GOAL_CUP_METHOD = "ik"


class UnreachableCupError(UnreachableTargetError):
    """No goal within Baxter's joint limits puts the container at its pose carried over to a cup.

    Attributes, besides :class:`~envs.robot.UnreachableTargetError`'s ``position`` (the
    container's target position, (3,) m), ``err_norm`` (m) and ``rot_err`` (rad) where IK
    stopped:

    cup_pos : ndarray, shape (3,)
        The cup (m, base frame).
    reason : {"reach", "joint limit", "orientation"}
        Why: the wrist would be farther from the shoulder than the arm's length; IK stopped
        with joints at their limits (``joints``); or neither (the container's tilt cannot be
        held there).
    joints : tuple of str
        Joints at a limit where IK stopped (empty unless ``reason == "joint limit"``).
    """

    def __init__(self, cup_pos: np.ndarray, target: np.ndarray, err_norm: float, rot_err: float,
                 reason: str, joints: tuple[str, ...], message: str) -> None:
        super().__init__(0, target, err_norm, rot_err)
        self.cup_pos = np.array(cup_pos, dtype=float)
        self.reason = reason
        self.joints = joints
        self.args = (message,)


def _yaw_rotation(angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` rad about the vertical (base z) axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transfer_pose(position: ArrayLike, rotation: ArrayLike, cup_pos: ArrayLike,
                  demonstrated_cup: ArrayLike = DEMONSTRATED_CUP) -> tuple[np.ndarray, np.ndarray]:
    """The container's pose for a cup at ``cup_pos`` from its pose over ``demonstrated_cup``.

    With ``R_z`` the rotation about the vertical by the change of the cup's azimuth about the
    s0 axis (:func:`cup_azimuth_change`), the new pose is

        p' = c' + R_z (p - c),      R' = R_z R

    (``p`` (3,) m and ``R`` (3, 3) the demonstrated position and orientation, columns = the
    site's axes; ``c``, ``c'`` (3,) m the two cups): the container keeps its offset from the
    cup and its tilt, both turned so that it faces the new cup from the same side as seen
    from the arm. The azimuth is taken about the s0 axis, the vertical axis the whole arm turns
    about, rather than about the base origin: then a cup turned about that axis (at the same
    distance, as :data:`OTHER_CUP`) gets exactly the pose the s0 rule (:func:`retarget_goal`)
    reaches, and only the change of distance and height is left to the other joints.
    """
    turn = _yaw_rotation(cup_azimuth_change(cup_pos, demonstrated_cup))
    cup = np.asarray(cup_pos, dtype=float)
    old_cup = np.asarray(demonstrated_cup, dtype=float)
    return cup + turn @ (np.asarray(position, dtype=float) - old_cup), turn @ np.asarray(rotation, dtype=float)


@dataclass(frozen=True)
class ArmReach:
    """How far the wrist can be from the shoulder: the reach test of :func:`retarget_goal_ik`.

    Points of Baxter's left arm (joint origins, URDF numbers of :data:`~envs.robot.baxter.ARM_JOINTS`):
    the shoulder S (s1), the elbow E (e1) and the wrist W (w1). The distances |S E| and |E W|
    do not depend on the joint angles (the joints between them, e0 and w0, turn about axes
    through both ends), so |S W| <= |S E| + |E W| = :attr:`max_reach` (triangle inequality).
    W is fixed in the tool frame (w2 and its offsets lie along the tool's z axis), and S turns
    with s0 on a horizontal circle about the s0 axis.

    Attributes
    ----------
    wrist_in_tool : ndarray, shape (3,)
        W in the tool (container) frame (m).
    shoulder_radius, shoulder_z : float
        S's distance from the s0 axis and its height (m, base frame).
    max_reach : float
        |S E| + |E W| (m): 0.371 + 0.374 = 0.745 m for Baxter.
    """

    wrist_in_tool: np.ndarray
    shoulder_radius: float
    shoulder_z: float
    max_reach: float

    @classmethod
    def of_model(cls, model: mujoco.MjModel, q: ArrayLike) -> ArmReach:
        """Measure the reach in ``model`` by forward kinematics at any joint angles ``q`` (7,) rad."""
        data = mujoco.MjData(model)
        data.qpos[get_handles(model).qpos_adr] = np.asarray(q, dtype=float)
        mujoco.mj_kinematics(model, data)

        def point(joint: int) -> np.ndarray:
            return data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ARM_JOINTS[joint].child)]

        shoulder, elbow, wrist = point(1), point(3), point(5)
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE)
        tool_rotation = data.site_xmat[site].reshape(3, 3)
        return cls(wrist_in_tool=tool_rotation.T @ (wrist - data.site_xpos[site]),
                   shoulder_radius=float(np.linalg.norm(shoulder[:2] - s0_axis_xy())),
                   shoulder_z=float(shoulder[2]),
                   max_reach=float(np.linalg.norm(elbow - shoulder) + np.linalg.norm(wrist - elbow)))

    def wrist_distance(self, position: ArrayLike, rotation: ArrayLike) -> float:
        """Smallest distance (m) from the shoulder S (over every s0) to the wrist W for the tool
        at ``position`` (3,) m with ``rotation`` (3, 3): ``hypot(r - shoulder_radius, z - shoulder_z)``
        with W at distance ``r`` from the s0 axis and height ``z``."""
        wrist = np.asarray(position, dtype=float) + np.asarray(rotation, dtype=float) @ self.wrist_in_tool
        radius = float(np.linalg.norm(wrist[:2] - s0_axis_xy()))
        return math.hypot(radius - self.shoulder_radius, float(wrist[2]) - self.shoulder_z)


def _joints_at_limits(q: np.ndarray, limits: np.ndarray, tolerance: float = 1e-6) -> list[tuple[str, str]]:
    """``(name, description)`` ("left_s0", "left_s0 at its lower limit -1.7017 rad") of the joints
    of ``q`` (7,) rad within ``tolerance`` rad of their ``limits`` (7, 2) rad."""
    found = []
    for name, value, (low, high) in zip(JOINT_NAMES, q, limits, strict=True):
        if value <= low + tolerance:
            found.append((name, f"{name} at its lower limit {low:.4f} rad"))
        elif value >= high - tolerance:
            found.append((name, f"{name} at its upper limit {high:.4f} rad"))
    return found


def _unreachable_cup(cup: np.ndarray, target: np.ndarray, rotation: np.ndarray, solution: IKSolution,
                     reach: ArmReach, limits: np.ndarray) -> UnreachableCupError:
    """The error for a cup whose container pose (``target`` (3,) m, ``rotation`` (3, 3)) IK could not
    reach (where it stopped: ``solution``), saying why: reach, joint limits, or the tilt."""
    where = f"the cup at ({', '.join(f'{v:.3f}' for v in cup)}) m"
    residual = (f"IK position residual {1e3 * solution.err_norm:.1f} mm, orientation residual "
                f"{solution.rot_err:.3g} rad")
    distance = reach.wrist_distance(target, rotation)
    if distance > reach.max_reach:
        message = (f"{where} is out of reach for the pour: the container over it puts the wrist (w1) "
                   f"{distance:.3f} m from the shoulder (s1), the arm reaches {reach.max_reach:.3f} m "
                   f"({residual})")
        return UnreachableCupError(cup, target, solution.err_norm, solution.rot_err, "reach", (), message)
    at_limits = _joints_at_limits(solution.qpos, limits)
    if at_limits:
        message = (f"{where} cannot be poured into within Baxter's joint limits: IK stops with "
                   f"{', '.join(text for _, text in at_limits)} ({residual})")
        joints = tuple(name for name, _ in at_limits)
        return UnreachableCupError(cup, target, solution.err_norm, solution.rot_err, "joint limit", joints,
                                   message)
    message = (f"{where} is out of reach with the pour's tilt: the wrist is within the arm's "
               f"length ({distance:.3f} of {reach.max_reach:.3f} m) but IK from the demonstrated "
               f"posture finds no joint angles that hold the container there ({residual})")
    return UnreachableCupError(cup, target, solution.err_norm, solution.rot_err, "orientation", (), message)


def retarget_goal_ik(goal: ArrayLike, cup_pos: ArrayLike, demonstrated_cup: ArrayLike = DEMONSTRATED_CUP,
                     model: mujoco.MjModel | None = None) -> np.ndarray:
    """The ``"ik"`` rule: a pour goal (7,) rad for a cup at ``cup_pos`` that puts the container
    where it was, relative to the cup, at the goal (7,) rad for ``demonstrated_cup`` (m, base frame).

    1. The container's (tool site's) pose at ``goal`` by forward kinematics
       (:meth:`envs.robot.IKSolver.forward_kinematics`).
    2. That pose carried over to the new cup (:func:`transfer_pose`: the same offset from the
       cup and the same tilt, turned with the cup's azimuth about the s0 axis).
    3. The joints by IK (:class:`envs.robot.IKSolver`, damped least squares: position to 1e-6 m,
       orientation to 1e-5 rad, :class:`~envs.robot.IKOptions` defaults; every iterate clamped
       to the model's joint limits, i.e. the URDF's), seeded by the s0 rule
       (:func:`retarget_goal`, clipped to the limits), which is already exact for a cup at the
       demonstrated distance from the s0 axis. The seed is also the posture the 7-DOF arm's
       redundancy is pulled towards, so the goal stays in the demonstrated arm posture. Only
       this seed is tried (not :meth:`~envs.robot.IKSolver.solve_pose`'s fallback and random
       seeds): another posture (elbow or wrist flipped) would turn the DMP's joint-space motion
       from the demonstrated start into something else than a pour, and would hide why the
       cup is out of reach.

    The demonstrated cup gives ``goal`` back (the seed is already a solution). ``model`` is a
    compiled Baxter model (default: the bare robot's; every Baxter environment has the same
    kinematics).

    Raises
    ------
    UnreachableCupError
        If IK finds no joint angles for the carried-over pose; the message says why (the wrist
        out of the arm's reach, with the distances; joints at their limits, which; or the tilt)
        and gives the IK residuals (mm, rad).
    """
    model = bare_robot_model() if model is None else model
    goal = check_vector("goal", goal, 7)
    cup = check_vector("cup_pos", cup_pos, 3)
    demonstrated = check_vector("demonstrated_cup", demonstrated_cup, 3)
    solver = IKSolver(model)
    limits = get_handles(model).joint_limits
    position, rotation = solver.forward_kinematics(goal)
    target, target_rotation = transfer_pose(position, rotation, cup, demonstrated)
    seed = np.clip(retarget_goal(goal, cup, demonstrated), limits[:, 0], limits[:, 1])
    # solve_path on the one target is solve_pose's first attempt (the same iteration and posture
    # bias towards the seed) without its fallback seeds, which land in other arm postures
    result = solver.solve_path(target[None], target_rotation, q_init=seed, raise_on_failure=False)
    solution = IKSolution(result.qpos[0], float(result.err_norm[0]), float(result.rot_err[0]),
                          bool(result.success[0]), int(result.steps[0]))
    if not solution.success:
        raise _unreachable_cup(cup, target, target_rotation, solution, ArmReach.of_model(model, goal), limits)
    return solution.qpos


def retarget_pour_goal(goal: ArrayLike, cup_pos: ArrayLike, demonstrated_cup: ArrayLike = DEMONSTRATED_CUP, *,
                       method: str = DEFAULT_GOAL_CUP_METHOD, model: mujoco.MjModel | None = None) -> np.ndarray:
    """A pour goal (7,) rad for a cup at ``cup_pos`` (m) by one of :data:`GOAL_CUP_METHODS`:
    ``"ik"`` (:func:`retarget_goal_ik`, the default) or ``"s0"`` (:func:`retarget_goal`)."""
    check_choice("method", method, GOAL_CUP_METHODS)
    if method == "s0":
        return retarget_goal(goal, cup_pos, demonstrated_cup)
    return retarget_goal_ik(goal, cup_pos, demonstrated_cup, model)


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


def make_landing_surfaces(spec: mujoco.MjSpec, names: tuple[str, ...] = LANDING_GEOMS) -> None:
    """Give the geoms ``names`` of ``spec`` (the table and the floor) the contact parameters of
    the surfaces where spilled water lands and comes to rest (:data:`LANDING_PRIORITY`,
    :data:`LANDING_CONDIM`, :data:`LANDING_FRICTION`, :data:`LANDING_SOLREF`,
    :data:`LANDING_SOLIMP`); their collision bits are left as they are."""
    for name in names:
        geom = spec.geom(name)
        if geom is None:
            raise ValueError(f"the spec has no geom {name!r} (add the table and the floor first)")
        geom.priority = LANDING_PRIORITY
        geom.condim = LANDING_CONDIM
        geom.friction = LANDING_FRICTION
        geom.solref = LANDING_SOLREF
        geom.solimp = LANDING_SOLIMP


def spill_places(positions: ArrayLike, spilled: ArrayLike, radius: float = SPHERE_RADIUS,
                 tolerance: float = ON_SURFACE_TOLERANCE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the spilled spheres lie: (on_table, on_floor, elsewhere), each (n,) bool, a partition
    of ``spilled`` (n,) bool, from the sphere centres ``positions`` (n, 3) m, base frame.

    * on the table: over the table's top (:data:`~envs.tasks.base.TABLE_CENTRE`,
      :data:`~envs.tasks.base.TABLE_HALF`) with the centre within ``tolerance`` m of
      ``TABLE_TOP_Z + radius``, the height of a sphere resting there;
    * on the floor: the centre at most ``tolerance`` m above ``FLOOR_Z + radius``;
    * elsewhere: every other spilled sphere (falling, or lying on something else: the cup's rim,
      the container's outside, another sphere).
    """
    pos = np.asarray(positions, dtype=float)
    spilled = np.asarray(spilled, dtype=bool)
    over_table = (np.abs(pos[:, :2] - np.asarray(TABLE_CENTRE)) <= np.asarray(TABLE_HALF)).all(axis=1)
    at_table_height = np.abs(pos[:, 2] - (TABLE_TOP_Z + radius)) <= tolerance
    on_table = spilled & over_table & at_table_height
    on_floor = spilled & ~on_table & (pos[:, 2] <= FLOOR_Z + radius + tolerance)
    return on_table, on_floor, spilled & ~on_table & ~on_floor


def spill_spread(positions: ArrayLike, spilled: ArrayLike, cup_pos: ArrayLike) -> tuple[float, float]:
    """(largest, mean) horizontal distance in m of the spilled spheres' centres (``positions``
    (n, 3) m where ``spilled`` (n,) bool) from the cup's vertical axis through ``cup_pos`` (3,) m;
    (0.0, 0.0) when nothing is spilled."""
    pos = np.asarray(positions, dtype=float)[np.asarray(spilled, dtype=bool)]
    if len(pos) == 0:
        return 0.0, 0.0
    distance = np.linalg.norm(pos[:, :2] - np.asarray(cup_pos, dtype=float)[:2], axis=1)
    return float(distance.max()), float(distance.mean())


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
    poured_weight, over_cup_weight, tilt_weight, spill_weight : float
        Reward weights (default 1, 0.1, 0.1, 1). After every step the reward is
        ``(w_p poured + w_o over_cup + w_t over_cup tilted - w_s spilled) / (w_p + w_o + w_t)``,
        in [-w_s / (w_p + w_o + w_t), 1]: ``poured`` and ``spilled`` are shares of the spheres,
        ``over_cup`` is 1 while the container's centre is within the cup's inner half width
        (0.055 m) of the cup's axis and falls to 0.1 at 0.10 m beyond, ``tilted`` is 1 past
        horizontal and falls to 0.1 upright (dm_control's ``tolerance``, gaussian); every term
        is in ``info`` at every step.
    spill_termination : float or None
        End the episode (terminated) once at least this share has spilled; None (default): never.
    success_poured : float
        ``info["is_success"]`` while at least this share is in the cup (default 0.9, the
        scenarios' check).
    cup_range : float, optional
        Task variation: at every reset the cup stands uniformly in the square of this half
        width (m) around ``cup_pos`` (the whole square on the table), unless ``reset`` gets
        ``cup_pos``. The default reference still pours where it was demonstrated.
    """

    name = "pour"
    default_payload_mass = 0.0
    option_keys = ("cup_pos",)
    settle_time = 1.5

    def __init__(self, n_spheres: int = DEFAULT_N_SPHERES, *, duration: float = POUR_DURATION,
                 settle_time: float = 1.5, cup_pos: tuple[float, float, float] = DEMONSTRATED_CUP,
                 camera: str = "overview", poured_weight: float = 1.0, over_cup_weight: float = 0.1,
                 tilt_weight: float = 0.1, spill_weight: float = 1.0, spill_termination: float | None = None,
                 success_poured: float = 0.9, cup_range: float | None = None) -> None:
        self.weights = {"poured": check_weight("poured_weight", poured_weight),
                        "over_cup": check_weight("over_cup_weight", over_cup_weight),
                        "tilt": check_weight("tilt_weight", tilt_weight),
                        "spill": check_weight("spill_weight", spill_weight)}
        self._weight_sum = self.weights["poured"] + self.weights["over_cup"] + self.weights["tilt"]
        if self._weight_sum <= 0:
            raise InvalidInputError("poured_weight, over_cup_weight and tilt_weight must not all be 0")
        self.spill_termination = (None if spill_termination is None else
                                  check_number("spill_termination", spill_termination, minimum=0.0,
                                               strict_minimum=True, maximum=1.0))
        self.success_poured = check_number("success_poured", success_poured, minimum=0.0, strict_minimum=True,
                                           maximum=1.0)
        #: Reward terms (:mod:`envs.tasks.rewards`): the container's centre within the cup's inner
        #: half width of its axis (m), falling to 0.1 at 0.10 m beyond; the container past
        #: horizontal (rad), falling to 0.1 at upright.
        self._over_cup = Tolerance((0.0, CUP_INNER_HALF), 0.10, "gaussian", 0.1)
        self._tilted = Tolerance((math.pi / 2, math.pi), math.pi / 2, "gaussian", 0.1)
        self._spilled = 0.0
        self._poured_now = 0.0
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
        self.cup_range = None
        if cup_range is not None:
            half = check_number("cup_range", cup_range, minimum=0.0, unit="m")
            for dx in (-half, half):               # every cup of the square must stand on the table
                for dy in (-half, half):
                    try:
                        validate_cup_pos(self.default_cup + np.array([dx, dy, 0.0]))
                    except OptionError as exc:
                        where = ", ".join(f"{v:.3f}" for v in self.default_cup)
                        reason = str(exc).split(": ", 1)[-1]
                        raise InvalidInputError(f"cup_range {half:g} m around the cup at ({where}) m: a corner "
                                                f"of that square is off the table: {reason}") from None
            self.cup_range = half

    def sample_options(self, rng: np.random.Generator) -> dict[str, Any]:
        """With ``cup_range``: a cup uniform in the square of that half width (m) around the
        default cup (x then y from ``rng``); otherwise nothing."""
        if self.cup_range is None:
            return {}
        offset = rng.uniform(-self.cup_range, self.cup_range, 2)
        return {"cup_pos": self.default_cup + np.array([offset[0], offset[1], 0.0])}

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
        make_landing_surfaces(spec)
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
        return self._shares_of(*self._masks(physics.data))

    def _shares_of(self, in_cup: np.ndarray, in_container: np.ndarray) -> tuple[float, float, float]:
        """(poured, spilled, remaining) shares from the masks (n,) bool of :meth:`_masks`."""
        n = self.n_spheres
        poured = int(np.count_nonzero(in_cup))
        remaining = int(np.count_nonzero(in_container))
        return poured / n, (n - poured - remaining) / n, remaining / n

    def spill(self, physics: BaxterPhysics) -> dict[str, float]:
        """Where the spilled spheres are, at the current state (see the module docstring's
        "Sphere accounting"): the shares ``spilled_on_table``, ``spilled_on_floor`` and
        ``spilled_elsewhere`` of all spheres (summing to the ``spilled`` share of
        :meth:`shares`) and ``spill_max_distance``, ``spill_mean_distance`` (m)."""
        return self._spill_of(*self._masks(physics.data))

    def _spill_of(self, in_cup: np.ndarray, in_container: np.ndarray) -> dict[str, float]:
        """:meth:`spill` from the masks (n,) bool of :meth:`_masks`."""
        spilled = ~(in_cup | in_container)
        positions = self._qpos[:, :3]
        on_table, on_floor, elsewhere = spill_places(positions, spilled)
        largest, mean = spill_spread(positions, spilled, self.cup_pos)
        n = self.n_spheres
        return {"spilled_on_table": int(np.count_nonzero(on_table)) / n,
                "spilled_on_floor": int(np.count_nonzero(on_floor)) / n,
                "spilled_elsewhere": int(np.count_nonzero(elsewhere)) / n,
                "spill_max_distance": largest, "spill_mean_distance": mean}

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
        """The reward of the class docstring and its terms: ``poured``, ``spilled`` (shares),
        ``over_cup`` and ``tilted`` (tolerance terms in [0, 1])."""
        data = physics.data
        # the counts of shares() in one compiled pass (envs.tasks._reward_kernels; ~1 us, not ~19)
        poured, spilled = self.progress(physics).values()
        self._spilled = spilled
        offset = data.xpos[self._container_id, :2] - self._cup_centre[:2]
        over_cup = self._over_cup(math.hypot(float(offset[0]), float(offset[1])))
        tilted = self._tilted(self.tilt(physics))
        w = self.weights
        reward = (w["poured"] * poured + w["over_cup"] * over_cup + w["tilt"] * over_cup * tilted
                  - w["spill"] * spilled) / self._weight_sum
        self._poured_now = poured
        return reward, {"poured": poured, "spilled": spilled, "over_cup": over_cup, "tilted": tilted}

    def progress(self, physics: BaxterPhysics) -> dict[str, float]:
        """The ``poured`` and ``spilled`` shares now."""
        data, n = physics.data, self.n_spheres
        container = self._container_id
        in_cup, in_container = pour_counts(self._qpos, data.xpos[container], data.xmat[container],
                                           self._container_box, self._cup_centre, self._cup_box)
        return {"poured": in_cup / n, "spilled": (n - in_cup - in_container) / n}

    def success(self, physics: BaxterPhysics) -> bool:
        """At least ``success_poured`` of the spheres in the cup (after :meth:`reward`)."""
        return self._poured_now >= self.success_poured

    def terminated(self, physics: BaxterPhysics) -> bool:
        """With ``spill_termination`` set: at least that share spilled (after :meth:`reward`)."""
        return self.spill_termination is not None and self._spilled >= self.spill_termination

    def info(self, physics: BaxterPhysics) -> dict[str, Any]:
        """The shares (:meth:`shares`), where the spill went (:meth:`spill`), ``n_spheres`` and
        ``cup_pos``: the same keys at every call, plain floats and ints and one (3,) array."""
        masks = self._masks(physics.data)
        poured, spilled, remaining = self._shares_of(*masks)
        return {"poured": poured, "spilled": spilled, "remaining": remaining, **self._spill_of(*masks),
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
