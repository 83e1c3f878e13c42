"""Simulated Baxter (torso + left arm + electric gripper + payload) built with :class:`mujoco.MjSpec`.

All kinematic and inertial numbers come from Rethink Robotics' ``baxter_common`` repository,
release v1.2.0, file ``baxter_description/urdf/baxter_base/baxter_base.urdf.xacro``
(BSD 3-clause, Copyright (c) 2013-2015 Rethink Robotics), and the electric gripper of
``rethink_ee_description`` (extended narrow fingers). The model is composed here in our own
code; no URDF or mesh is loaded.

Frames and units
----------------
SI units throughout: m, rad, kg, kg·m², N·m, s. The MuJoCo world frame *is* Baxter's ``base``
frame, which coincides with ``torso`` (x forward, y to the robot's left, z up). Every
position this module reports (sites, bodies) is in that frame.

What is modelled
----------------
* ``torso``: fixed base (no joint), a visual box only (it does not collide).
* ``left_arm_mount`` -> ``left_upper_shoulder`` ... ``left_wrist`` -> ``left_hand``: the seven
  hinge joints ``left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2``, each about its
  body's local z axis, with the URDF joint origins (xyz, and rpy in the URDF fixed-axis
  convention ``R = Rz(yaw) Ry(pitch) Rx(roll)``), position limits, link masses, centres of mass and
  full inertia tensors (inertial frame rpy = 0, passed through MuJoCo's ``fullinertia``).
* Electric gripper, rigid (finger opening is not modelled): ``left_gripper_base`` (0.30 kg at
  ``left_hand`` + 0.025 m along z), two fingers (0.02 kg each) and two finger tips (0.01 kg each),
  0.36 kg in all. Finger geometry is approximate (boxes of about the narrow-finger size).
* Sites: ``"left_hand"`` at the ``left_hand`` origin and ``"tool"`` (= URDF ``left_gripper``)
  0.1577 m from ``left_hand`` along its z axis.
* ``payload``: a separate body (sphere of radius ``payload_radius``) whose centre of mass is the
  tool point, rigidly welded to the hand (no joint). Its mass is a parameter (default 0.94 kg,
  0 allowed) and can be changed on a compiled model with :func:`set_payload_mass`.
* Seven ``motor`` actuators (gear 1, named like the joints), control = joint torque in N·m,
  ``ctrlrange`` = effort limits (50, 50, 50, 50, 15, 15, 15) N·m. ``s1_effort_limit`` sets s1's
  limit; the default 50 N·m is baxter_common v1.2.0, older ``baxter.urdf`` files (and robosuite)
  use 100 N·m. Joint velocity limits (1.5 / 4.0 rad/s) are recorded in :data:`ARM_JOINTS` but, as
  MuJoCo has no velocity limits, not enforced.
* The right arm is **absent**: the tasks use the left arm only, the torso is fixed, so the right
  arm (which mirrors the left: mount at y = -0.219645, yaw -0.7854) would not couple with the left
  arm's dynamics; leaving it out halves the simulation cost.

Gravity compensation
--------------------
The real robot always adds gravity-compensation torques for its own links in torque mode; the
payload is not part of that model. This is mirrored with MuJoCo's body ``gravcomp``: every arm
link, the hand and the gripper bodies get ``gravcomp = 1`` (``gravity_compensation=True``,
default) and the payload (and any object an environment adds) keeps ``gravcomp = 0``. The seven
joints set ``actuatorgravcomp``, so the compensation torque is counted as an *actuator* force
(``data.qfrc_actuator``, not ``qfrc_passive``), and the joints' ``actuatorfrcrange`` is the effort
limit: the total motor torque (commanded torque + built-in compensation) is clamped at the effort
limit, as on hardware. With ``gravity_compensation=False`` every body has ``gravcomp = 0`` and the
motors must hold the arm by themselves.

Joint dissipation and armature
------------------------------
``damping`` defaults to the URDF's 0.7 N·m·s/rad (a Gazebo setting, not a measurement) and
``frictionloss`` to the URDF's 0 N·m. ``armature`` (kg·m², added rotor inertia) defaults to
0.05 on s0..e1 and 0.01 on w0..w2: Baxter's joints are series elastic actuators, whose geared motor
inertia is partly felt through the spring; a modest armature represents it and keeps the
light wrist stable at the 1 kHz step. Timestep 0.001 s (Baxter's 1 kHz joint control loop),
``implicitfast`` integrator.

Collisions
----------
Links are capsules of radius 0.06 between successive joint origins, the hand a cylinder of
radius 0.04 and length 0.0464; no meshes. Robot geoms use ``contype = 1, conaffinity = 2``, so the
arm does not collide with itself or the torso but does collide with anything an environment
adds with MuJoCo's default ``contype = conaffinity = 1`` (e.g. a table).

Usage
-----
>>> spec = build_spec(BaxterConfig(payload_mass=0.94))  # doctest: +SKIP
>>> spec.worldbody.add_geom(...)                         # the environment adds a table  # doctest: +SKIP
>>> physics = BaxterPhysics(compile_model(spec))         # doctest: +SKIP
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_number, check_per_joint

__all__ = [
    "ACTUATOR_NAMES",
    "ARM_JOINTS",
    "ARM_JOINT_SHORT_NAMES",
    "ARM_LINKS",
    "DEFAULT_ARMATURE",
    "GRIPPER_MASS",
    "HAND_SITE",
    "JOINT_NAMES",
    "PAYLOAD_BODY",
    "TOOL_OFFSET",
    "TOOL_SITE",
    "BaxterConfig",
    "BaxterHandles",
    "BaxterPhysics",
    "InvalidConfigError",
    "JointSpec",
    "LinkInertial",
    "build_model",
    "build_spec",
    "compile_model",
    "get_handles",
    "rpy_to_quat",
    "set_payload_mass",
]


class InvalidConfigError(InvalidInputError):
    """A robot-model parameter is invalid; the message names the parameter and the value."""


# ----------------------------------------------------------------------------------------------
# Numbers from baxter_common v1.2.0 (baxter_base.urdf.xacro) and rethink_ee_description.
# ----------------------------------------------------------------------------------------------

_HALF_PI = 1.57079632679  # as written in the URDF


@dataclass(frozen=True)
class JointSpec:
    """One URDF revolute joint of the left arm.

    ``xyz`` (m) and ``rpy`` (rad, fixed-axis roll-pitch-yaw) give the child link frame in the
    parent link frame; the joint turns about the child's local z axis. ``lower``/``upper`` (rad),
    ``velocity`` (rad/s) and ``effort`` (N·m) are the URDF limits.
    """

    name: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class LinkInertial:
    """Mass (kg), centre of mass (m, link frame) and inertia about the CoM (kg·m², link axes).

    ``inertia`` is ``(ixx, ixy, ixz, iyy, iyz, izz)`` as in the URDF.
    """

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


#: torso -> left_arm_mount (fixed joint ``left_torso_arm_mount``).
LEFT_ARM_MOUNT_XYZ = (0.024645, 0.219645, 0.118588)
LEFT_ARM_MOUNT_RPY = (0.0, 0.0, 0.7854)
#: left_wrist -> left_hand (fixed joint ``left_hand``).
LEFT_HAND_XYZ = (0.0, 0.0, 0.11355)

#: The seven arm joints, parent to child.
ARM_JOINTS: tuple[JointSpec, ...] = (
    JointSpec("left_s0", "left_upper_shoulder", (0.055695, 0.0, 0.011038), (0.0, 0.0, 0.0),
              -1.70167993878, 1.70167993878, 1.5, 50.0),
    JointSpec("left_s1", "left_lower_shoulder", (0.069, 0.0, 0.27035), (-_HALF_PI, 0.0, 0.0),
              -2.147, 1.047, 1.5, 50.0),
    JointSpec("left_e0", "left_upper_elbow", (0.102, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI),
              -3.05417993878, 3.05417993878, 1.5, 50.0),
    JointSpec("left_e1", "left_lower_elbow", (0.069, 0.0, 0.26242), (-_HALF_PI, -_HALF_PI, 0.0),
              -0.05, 2.618, 1.5, 50.0),
    JointSpec("left_w0", "left_upper_forearm", (0.10359, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI),
              -3.059, 3.059, 4.0, 15.0),
    JointSpec("left_w1", "left_lower_forearm", (0.01, 0.0, 0.2707), (-_HALF_PI, -_HALF_PI, 0.0),
              -1.57079632679, 2.094, 4.0, 15.0),
    JointSpec("left_w2", "left_wrist", (0.115975, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI),
              -3.059, 3.059, 4.0, 15.0),
)

#: Inertials of the eight arm links (the seven moving links and ``left_hand``): 19.71 kg in all.
ARM_LINKS: tuple[LinkInertial, ...] = (
    LinkInertial("left_upper_shoulder", 5.70044, (0.01783, 0.00086, 0.19127),
                 (0.04709102262, 0.00012787556, 0.00614870039, 0.03766976455, 0.00078086899,
                  0.03595988478)),
    LinkInertial("left_lower_shoulder", 3.22698, (0.06845, 0.00269, -0.00529),
                 (0.01175209419, -0.00030096398, 0.00207675762, 0.0278859752, -0.00018821993,
                  0.02078749298)),
    LinkInertial("left_upper_elbow", 4.31272, (-0.00276, 0.00132, 0.18086),
                 (0.02661733557, 0.00029270634, 0.00392189887, 0.02844355207, 0.0010838933,
                  0.01248008322)),
    LinkInertial("left_lower_elbow", 2.07206, (0.02611, 0.00159, -0.01117),
                 (0.00711582686, 0.00036036173, 0.0007459496, 0.01318227876, -0.00019663418,
                  0.00926852064)),
    LinkInertial("left_upper_forearm", 2.24665, (-0.00168, 0.0046, 0.13952),
                 (0.01667742825, 0.00018403705, 0.00018657629, 0.01675457264, -0.00064732352,
                  0.0037463115)),
    LinkInertial("left_lower_forearm", 1.60979, (0.06041, 0.00697, 0.006),
                 (0.00387607152, -0.00044384784, -0.00021115038, 0.00700537914, 0.00015348067,
                  0.0055275524)),
    LinkInertial("left_wrist", 0.35093, (0.00198, 0.00125, 0.01855),
                 (0.00025289155, 5.75311e-6, -1.59345e-6, 0.0002688601, -5.19818e-6,
                  0.0003074118)),
    LinkInertial("left_hand", 0.19125, (0.01093, 0.00042, -0.01532),
                 (0.00017588, 1.47073e-6, 2.43633e-5, 0.00021166377, 1.72689e-6,
                  0.00023745397)),
)

TORSO_MASS = 35.336455  # kg; irrelevant to the dynamics (the torso is fixed)

GRIPPER_BASE_OFFSET = 0.025  # m, left_hand -> left_gripper_base along z
GRIPPER_END_OFFSET = 0.1327  # m, left_gripper_base -> left_gripper (the tool point) along z
#: Tool point: 0.1577 m from the ``left_hand`` origin along its z axis.
TOOL_OFFSET = GRIPPER_BASE_OFFSET + GRIPPER_END_OFFSET
GRIPPER_BASE_MASS = 0.3
FINGER_MASS = 0.02
FINGER_TIP_MASS = 0.01
#: Total gripper mass (kg): base + 2 fingers + 2 tips.
GRIPPER_MASS = GRIPPER_BASE_MASS + 2 * FINGER_MASS + 2 * FINGER_TIP_MASS

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in ARM_JOINTS)
#: The arm joints without their arm prefix, ``s0 s1 e0 e1 w0 w1 w2`` (the same for either arm: the
#: Baxter SDK names a joint ``<arm>_<short name>``, e.g. ``right_e1`` in a ``joint_recorder`` CSV).
ARM_JOINT_SHORT_NAMES: tuple[str, ...] = tuple(name.removeprefix("left_") for name in JOINT_NAMES)
ACTUATOR_NAMES: tuple[str, ...] = JOINT_NAMES
TOOL_SITE = "tool"
HAND_SITE = "left_hand"
PAYLOAD_BODY = "payload"
GRIPPER_BODIES: tuple[str, ...] = ("left_gripper_base", "l_gripper_l_finger", "l_gripper_r_finger",
                                   "l_gripper_l_finger_tip", "l_gripper_r_finger_tip")

#: Default armature (kg·m²) per joint, s0..w2.
DEFAULT_ARMATURE: tuple[float, ...] = (0.05, 0.05, 0.05, 0.05, 0.01, 0.01, 0.01)

LINK_RADIUS = 0.06
HAND_RADIUS = 0.04
HAND_LENGTH = 0.0464
ROBOT_CONTYPE = 1
ROBOT_CONAFFINITY = 2

_RGBA_LINK = (0.55, 0.08, 0.08, 1.0)  # Baxter red
_RGBA_DARK = (0.15, 0.15, 0.15, 1.0)
_RGBA_PAYLOAD = (0.2, 0.4, 0.9, 1.0)


# ----------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------

def _per_joint(name: str, value: float | Sequence[float]) -> tuple[float, ...]:
    """A scalar (broadcast) or 7 values (s0..w2), finite and >= 0, as a 7-tuple of float."""
    return tuple(check_per_joint(name, value, len(ARM_JOINTS), positive=False, error=InvalidConfigError).tolist())


@dataclass(frozen=True)
class BaxterConfig:
    """Parameters of the robot model.

    Parameters
    ----------
    payload_mass : float, default 0.94
        Mass (kg) of the payload welded at the tool point; 0 allowed. Not gravity-compensated.
    payload_radius : float, default 0.03
        Radius (m) of the payload sphere (its geometry and inertia ``2/5 m r²``).
    gravity_compensation : bool, default True
        Built-in gravity compensation of the robot's own links and gripper (body ``gravcomp = 1``,
        counted as actuator torque). ``False`` leaves the motors to hold the whole arm.
    s1_effort_limit : float, default 50.0
        Effort limit (N·m) of ``left_s1`` (baxter_common v1.2.0); older URDFs say 100.
    gravity_compensation_scale : float, default 1.0
        Share of the links' gravity the built-in compensation cancels (body ``gravcomp``), in
        [0, 2]: 0.95 models a 5 % error of the robot's own model (:mod:`envs.robot.actuation`).
    damping : float or sequence of 7 floats, default 0.7
        Joint viscous damping (N·m·s/rad), s0..w2; the URDF value.
    armature : float or sequence of 7 floats, default :data:`DEFAULT_ARMATURE`
        Added rotor inertia (kg·m²) per joint, s0..w2.
    frictionloss : float or sequence of 7 floats, default 0.0
        Coulomb joint friction (N·m), s0..w2; the URDF value.
    timestep : float, default 0.001
        Physics step (s); 1 kHz as Baxter's joint control loop.
    """

    payload_mass: float = 0.94
    payload_radius: float = 0.03
    gravity_compensation: bool = True
    gravity_compensation_scale: float = 1.0
    s1_effort_limit: float = 50.0
    damping: float | tuple[float, ...] = 0.7
    armature: float | tuple[float, ...] = DEFAULT_ARMATURE
    frictionloss: float | tuple[float, ...] = 0.0
    timestep: float = 0.001

    def __post_init__(self) -> None:
        positive = {"minimum": 0.0, "strict_minimum": True, "error": InvalidConfigError}
        check_number("payload_mass", self.payload_mass, minimum=0.0, unit="kg", error=InvalidConfigError)
        check_number("payload_radius", self.payload_radius, unit="m", **positive)
        check_number("s1_effort_limit", self.s1_effort_limit, unit="N·m", **positive)
        check_number("gravity_compensation_scale", self.gravity_compensation_scale, minimum=0.0, maximum=2.0,
                     error=InvalidConfigError)
        check_number("timestep", self.timestep, unit="s", **positive)
        for name in ("damping", "armature", "frictionloss"):
            _per_joint(name, getattr(self, name))

    @property
    def effort_limits(self) -> tuple[float, ...]:
        """Effort limits (N·m), s0..w2, with ``s1_effort_limit`` applied."""
        return tuple(self.s1_effort_limit if j.name == "left_s1" else j.effort for j in ARM_JOINTS)


# ----------------------------------------------------------------------------------------------
# Builder
# ----------------------------------------------------------------------------------------------

def rpy_to_quat(rpy: Sequence[float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (rad) to a unit quaternion ``(w, x, y, z)``, shape (4,).

    ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, i.e. ``q = qz(yaw) * qy(pitch) * qx(roll)``.
    """
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ])


def _payload_inertia(mass: float, radius: float) -> np.ndarray:
    """Diagonal inertia (kg·m²) of a solid sphere, shape (3,)."""
    return np.full(3, 0.4 * mass * radius**2)


def _robot_geom(body: mujoco.MjsBody, **kwargs: object) -> mujoco.MjsGeom:
    geom = body.add_geom(contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, **kwargs)
    return geom


def _add_link_inertial(body: mujoco.MjsBody, link: LinkInertial, gravcomp: float) -> None:
    # Every body sets ipos explicitly: an MjSpec body's ipos defaults to "undefined" (NaN), which
    # the compiler does not treat as the body origin.
    body.mass = link.mass
    body.ipos = link.com
    body.iquat = (1.0, 0.0, 0.0, 0.0)
    ixx, ixy, ixz, iyy, iyz, izz = link.inertia
    body.fullinertia = (ixx, iyy, izz, ixy, ixz, iyz)  # MuJoCo's order differs from the URDF's
    body.explicitinertial = True
    body.gravcomp = gravcomp


def _add_gripper(hand: mujoco.MjsBody, gravcomp: float) -> None:
    """Rigid electric gripper with extended narrow fingers; 0.36 kg in all."""
    base = hand.add_body(name="left_gripper_base", pos=(0, 0, GRIPPER_BASE_OFFSET))
    base.mass = GRIPPER_BASE_MASS
    base.ipos = (0, 0, 0)
    half = np.array([0.035, 0.05, 0.0125])  # visual/collision box, m
    base.inertia = GRIPPER_BASE_MASS / 3.0 * np.array(
        [half[1]**2 + half[2]**2, half[0]**2 + half[2]**2, half[0]**2 + half[1]**2])
    base.explicitinertial = True
    base.gravcomp = gravcomp
    _robot_geom(base, name="left_gripper_base", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                rgba=_RGBA_DARK)
    finger_half = np.array([0.008, 0.004, 0.05])  # one narrow finger, m
    tip_half = np.array([0.008, 0.004, 0.0125])
    for side, sign in (("l", 1.0), ("r", -1.0)):
        finger = _add_box_body(base, f"l_gripper_{side}_finger", (0, sign * 0.035, half[2] + finger_half[2]),
                               finger_half, FINGER_MASS, gravcomp)
        _add_box_body(finger, f"l_gripper_{side}_finger_tip", (0, 0, finger_half[2] + tip_half[2]),
                      tip_half, FINGER_TIP_MASS, gravcomp)


def _add_box_body(parent: mujoco.MjsBody, name: str, pos: tuple[float, float, float],
                  half: np.ndarray, mass: float, gravcomp: float) -> mujoco.MjsBody:
    """A child body holding one solid box (half sizes ``half``, m) of ``mass`` kg at its origin."""
    body = parent.add_body(name=name, pos=pos)
    body.mass = mass
    body.ipos = (0, 0, 0)
    body.inertia = mass / 3.0 * np.array([half[1]**2 + half[2]**2, half[0]**2 + half[2]**2,
                                          half[0]**2 + half[1]**2])
    body.explicitinertial = True
    body.gravcomp = gravcomp
    _robot_geom(body, name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, rgba=_RGBA_DARK)
    return body


def build_spec(config: BaxterConfig | None = None) -> mujoco.MjSpec:
    """Compose the Baxter model as an uncompiled :class:`mujoco.MjSpec`.

    The caller may add bodies, geoms, cameras, etc. (e.g. a table to ``spec.worldbody``) before
    compiling with :func:`compile_model`. Objects the robot holds must keep ``gravcomp = 0``.

    Parameters
    ----------
    config : BaxterConfig, optional
        Model parameters; ``BaxterConfig()`` if omitted.

    Returns
    -------
    mujoco.MjSpec
        World frame = Baxter base frame = torso frame (m, rad).
    """
    cfg = BaxterConfig() if config is None else config
    gravcomp = float(cfg.gravity_compensation_scale) if cfg.gravity_compensation else 0.0
    damping = _per_joint("damping", cfg.damping)
    armature = _per_joint("armature", cfg.armature)
    frictionloss = _per_joint("frictionloss", cfg.frictionloss)
    efforts = cfg.effort_limits

    spec = mujoco.MjSpec()
    spec.modelname = "baxter_left_arm"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # all angles in rad
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = (0.0, 0.0, -9.81)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960

    world = spec.worldbody
    world.add_light(name="top", pos=(0.5, 0.0, 2.0), dir=(0, 0, -1), diffuse=(0.8, 0.8, 0.8))
    world.add_camera(name="front", pos=(2.2, 0.2, 0.6),
                     xyaxes=(0.0, 1.0, 0.0, -0.27, 0.0, 0.96))

    torso = world.add_body(name="torso")
    torso.mass = TORSO_MASS
    torso_half = np.array([0.13, 0.17, 0.30])
    torso.ipos = (0.0, 0.0, -0.15)
    torso.inertia = TORSO_MASS / 3.0 * np.array(
        [torso_half[1]**2 + torso_half[2]**2, torso_half[0]**2 + torso_half[2]**2,
         torso_half[0]**2 + torso_half[1]**2])  # of the visual box; no effect (fixed body)
    torso.explicitinertial = True
    torso.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_BOX, size=torso_half,
                   pos=(0.0, 0.0, -0.15), contype=0, conaffinity=0, rgba=_RGBA_DARK)

    parent = torso.add_body(name="left_arm_mount", pos=LEFT_ARM_MOUNT_XYZ,
                            quat=rpy_to_quat(LEFT_ARM_MOUNT_RPY))
    parent.ipos = (0, 0, 0)  # massless frame
    links = {link.name: link for link in ARM_LINKS}
    for i, joint in enumerate(ARM_JOINTS):
        body = parent.add_body(name=joint.child, pos=joint.xyz, quat=rpy_to_quat(joint.rpy))
        _add_link_inertial(body, links[joint.child], gravcomp)
        body.add_joint(
            name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=(0, 0, 1),
            range=(joint.lower, joint.upper), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=(damping[i], 0.0, 0.0), armature=armature[i], frictionloss=frictionloss[i],
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE, actfrcrange=(-efforts[i], efforts[i]),
            actgravcomp=True,
        )
        parent = body
    # Capsules between successive joint origins (the next link's origin in this link's frame).
    children = [j.xyz for j in ARM_JOINTS[1:]] + [LEFT_HAND_XYZ]
    for joint, end in zip(ARM_JOINTS, children, strict=True):
        body = spec.body(joint.child)
        _robot_geom(body, name=joint.child, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=(0.0, 0.0, 0.0, *end), size=(LINK_RADIUS, 0, 0), rgba=_RGBA_LINK)

    hand = parent.add_body(name="left_hand", pos=LEFT_HAND_XYZ)
    _add_link_inertial(hand, links["left_hand"], gravcomp)
    _robot_geom(hand, name="left_hand", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=(0.0, 0.0, -HAND_LENGTH / 2), size=(HAND_RADIUS, HAND_LENGTH / 2, 0),
                rgba=_RGBA_DARK)
    hand.add_site(name=HAND_SITE, pos=(0, 0, 0), size=(0.01, 0, 0), rgba=(0, 1, 0, 1))
    hand.add_site(name=TOOL_SITE, pos=(0, 0, TOOL_OFFSET), size=(0.01, 0, 0), rgba=(1, 1, 0, 1))
    _add_gripper(hand, gravcomp)

    payload = hand.add_body(name=PAYLOAD_BODY, pos=(0, 0, TOOL_OFFSET))
    payload.mass = cfg.payload_mass
    payload.ipos = (0, 0, 0)  # centre of mass at the tool point
    payload.inertia = _payload_inertia(cfg.payload_mass, cfg.payload_radius)
    payload.explicitinertial = True
    payload.gravcomp = 0.0  # the real robot's compensation does not know the payload
    _robot_geom(payload, name=PAYLOAD_BODY, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=(cfg.payload_radius, 0, 0), rgba=_RGBA_PAYLOAD)

    for joint, effort in zip(ARM_JOINTS, efforts, strict=True):
        act = spec.add_actuator(name=joint.name, target=joint.name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear = (1.0, 0, 0, 0, 0, 0)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = (-effort, effort)
    return spec


def compile_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a spec from :func:`build_spec` (possibly extended) into an :class:`mujoco.MjModel`.

    Raises
    ------
    InvalidConfigError
        If MuJoCo's compiler rejects the spec (its message is included).
    """
    try:
        return spec.compile()
    except ValueError as exc:  # mujoco raises ValueError with the compiler's message
        raise InvalidConfigError(f"MuJoCo could not compile the Baxter spec: {exc}") from exc


def build_model(config: BaxterConfig | None = None) -> mujoco.MjModel:
    """``compile_model(build_spec(config))``: the compiled robot alone."""
    return compile_model(build_spec(config))


# ----------------------------------------------------------------------------------------------
# Named handles and the runtime helper
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BaxterHandles:
    """Indices into a compiled model for the left arm; all arrays ordered s0..w2.

    Attributes
    ----------
    joint_names, actuator_names : tuple of str, length 7
    joint_ids, qpos_adr, dof_adr, actuator_ids : ndarray of int, shape (7,)
        ``qpos_adr`` indexes ``data.qpos``; ``dof_adr`` indexes ``data.qvel``/``qfrc_*``.
    joint_limits : ndarray, shape (7, 2)
        Lower/upper position limits (rad).
    effort_limits : ndarray, shape (7,)
        Actuator control (torque) limits (N·m), read from ``actuator_ctrlrange``.
    velocity_limits : ndarray, shape (7,)
        URDF velocity limits (rad/s); informational, not enforced by MuJoCo.
    tool_site_id, hand_site_id, payload_body_id, hand_body_id : int
    gravity_compensation : bool
        Whether the robot's links are gravity-compensated (``body_gravcomp > 0``).
    """

    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    joint_ids: np.ndarray
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    joint_limits: np.ndarray
    effort_limits: np.ndarray
    velocity_limits: np.ndarray
    tool_site_id: int
    hand_site_id: int
    payload_body_id: int
    hand_body_id: int
    gravity_compensation: bool


@functools.lru_cache(maxsize=1)
def bare_robot_model() -> mujoco.MjModel:
    """The bare robot's compiled model, built once per process (read-only use: kinematics, IK; every
    Baxter environment has the same kinematics)."""
    return build_model(BaxterConfig())


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    idx = mujoco.mj_name2id(model, obj, name)
    if idx < 0:
        raise InvalidConfigError(f"model has no {obj.name[6:].lower()} named {name!r}; "
                                 "was it built with build_spec()?")
    return int(idx)


def get_handles(model: mujoco.MjModel) -> BaxterHandles:
    """Look up the arm's joints, actuators, sites and payload body by name in a compiled model."""
    joint_ids = np.array([_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES])
    actuator_ids = np.array([_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATOR_NAMES])
    for arr in (joint_ids, actuator_ids):
        arr.setflags(write=False)
    handles = BaxterHandles(
        joint_names=JOINT_NAMES,
        actuator_names=ACTUATOR_NAMES,
        joint_ids=joint_ids,
        qpos_adr=model.jnt_qposadr[joint_ids].copy(),
        dof_adr=model.jnt_dofadr[joint_ids].copy(),
        actuator_ids=actuator_ids,
        joint_limits=model.jnt_range[joint_ids].copy(),
        effort_limits=model.actuator_ctrlrange[actuator_ids, 1].copy(),
        velocity_limits=np.array([j.velocity for j in ARM_JOINTS]),
        tool_site_id=_id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE),
        hand_site_id=_id(model, mujoco.mjtObj.mjOBJ_SITE, HAND_SITE),
        payload_body_id=_id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY),
        hand_body_id=_id(model, mujoco.mjtObj.mjOBJ_BODY, "left_hand"),
        gravity_compensation=bool(model.body_gravcomp[_id(model, mujoco.mjtObj.mjOBJ_BODY, "left_hand")] > 0),
    )
    for name in ("qpos_adr", "dof_adr", "joint_limits", "effort_limits", "velocity_limits"):
        getattr(handles, name).setflags(write=False)
    return handles


def set_payload_mass(model: mujoco.MjModel, mass: float, radius: float | None = None,
                     scratch: mujoco.MjData | None = None) -> None:
    """Change the payload mass of a compiled model in place (e.g. at an environment reset).

    Writes ``model.body_mass`` and ``model.body_inertia`` (solid sphere, ``2/5 m r²``) of the
    ``payload`` body, forces its ``body_gravcomp`` to 0, and refreshes the mass-dependent constants
    (``body_subtreemass`` etc.) with :func:`mujoco.mj_setConst`. Call ``mj_forward`` on your
    ``MjData`` afterwards if you read derived quantities before the next step.

    Parameters
    ----------
    model : mujoco.MjModel
        A model compiled from :func:`build_spec`.
    mass : float
        New payload mass (kg), >= 0.
    radius : float, optional
        Payload sphere radius (m) used for the inertia; by default the compiled geom's radius.
    scratch : mujoco.MjData, optional
        Scratch data for ``mj_setConst`` (its state is overwritten); a new one if omitted.
    """
    check_number("payload mass", mass, minimum=0.0, unit="kg", error=InvalidConfigError)
    body = _id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
    if radius is None:
        radius = float(model.geom_size[_id(model, mujoco.mjtObj.mjOBJ_GEOM, PAYLOAD_BODY), 0])
    model.body_mass[body] = mass
    model.body_inertia[body] = _payload_inertia(mass, radius)
    model.body_gravcomp[body] = 0.0
    mujoco.mj_setConst(model, mujoco.MjData(model) if scratch is None else scratch)


class BaxterPhysics:
    """A compiled Baxter model, its data and named accessors for the left arm.

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled from :func:`build_spec` (environments may have added bodies).
    data : mujoco.MjData, optional
        A new ``MjData(model)`` if omitted.

    Attributes
    ----------
    model, data, handles : the model, its data and the :class:`BaxterHandles`.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data
        self.handles = get_handles(model)
        self._scratch = mujoco.MjData(model)

    @classmethod
    def from_config(cls, config: BaxterConfig | None = None) -> BaxterPhysics:
        """Build, compile and wrap the robot alone."""
        return cls(build_model(config))

    # -- state ---------------------------------------------------------------------------------
    @property
    def qpos(self) -> np.ndarray:
        """Arm joint angles (rad), shape (7,), a copy."""
        return self.data.qpos[self.handles.qpos_adr].copy()

    @property
    def qvel(self) -> np.ndarray:
        """Arm joint velocities (rad/s), shape (7,), a copy."""
        return self.data.qvel[self.handles.dof_adr].copy()

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> None:
        """Set the arm's joint angles (rad, (7,)) and velocities (rad/s, (7,), default 0), then
        run ``mj_forward``."""
        self.data.qpos[self.handles.qpos_adr] = _vec7("qpos", qpos)
        self.data.qvel[self.handles.dof_adr] = 0.0 if qvel is None else _vec7("qvel", qvel)
        mujoco.mj_forward(self.model, self.data)

    def set_torque(self, torque: np.ndarray) -> None:
        """Command the seven motors (N·m, shape (7,)); MuJoCo clamps to the effort limits."""
        self.data.ctrl[self.handles.actuator_ids] = _vec7("torque", torque)

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` physics steps of ``model.opt.timestep`` seconds."""
        mujoco.mj_step(self.model, self.data, nstep=n_steps)

    # -- frames (base frame, m) -----------------------------------------------------------------
    def tool_position(self) -> np.ndarray:
        """Tool point position (m, base frame), shape (3,), a copy."""
        return self.data.site_xpos[self.handles.tool_site_id].copy()

    def tool_rotation(self) -> np.ndarray:
        """Tool frame rotation (base frame axes as columns), shape (3, 3), a copy."""
        return self.data.site_xmat[self.handles.tool_site_id].reshape(3, 3).copy()

    def hand_position(self) -> np.ndarray:
        """``left_hand`` origin (m, base frame), shape (3,), a copy."""
        return self.data.site_xpos[self.handles.hand_site_id].copy()

    # -- dynamics ------------------------------------------------------------------------------
    @property
    def payload_mass(self) -> float:
        """Current payload mass (kg)."""
        return float(self.model.body_mass[self.handles.payload_body_id])

    def set_payload_mass(self, mass: float) -> None:
        """Change the payload mass (kg) in place; see :func:`set_payload_mass`."""
        set_payload_mass(self.model, mass, scratch=self._scratch)
        mujoco.mj_forward(self.model, self.data)

    def holding_torque(self, qpos: np.ndarray) -> np.ndarray:
        """Motor torque (N·m, shape (7,)) that holds the arm still at ``qpos`` (rad, (7,)).

        It is the gravity torque ``qfrc_bias`` at zero velocity minus the built-in gravity
        compensation (zero when the model was built with ``gravity_compensation=False``), i.e. the
        command to send with zero velocity and acceleration. Uses scratch data; ``self.data`` is
        untouched. Only the stages these two terms need run: kinematics, the centres of mass,
        recursive Newton-Euler without accelerations (``mj_rne``, the bias at zero velocity) and
        the passive forces (``mj_passive``, which holds the gravity compensation); not the
        collision detection and constraint solve of ``mj_forward``, which cost as much again and
        grow with the scene's contacts (the same numbers to the bit, ~2x faster: 15 against 30 us
        in the pour scene).
        """
        d = self._scratch
        d.qpos[:] = self.data.qpos
        d.qvel[:] = 0.0
        d.qpos[self.handles.qpos_adr] = _vec7("qpos", qpos)
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_rne(self.model, d, 0, d.qfrc_bias)
        mujoco.mj_passive(self.model, d)
        dof = self.handles.dof_adr
        return d.qfrc_bias[dof] - d.qfrc_gravcomp[dof]


def _vec7(name: str, value: np.ndarray) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (len(ARM_JOINTS),):
        raise InvalidConfigError(f"{name} must have shape ({len(ARM_JOINTS)},); got {arr.shape}")
    return arr
