"""Simulated Baxter (left arm, electric gripper, payload) for baxter-lfd, and its inverse kinematics.

Model numbers from Rethink Robotics' BSD-licensed ``baxter_common`` URDF, release v1.2.0 (see
:mod:`envs.robot.baxter`). Frames: MuJoCo world = Baxter base = torso frame; units SI.

Public API::

    from envs.robot import BaxterConfig, BaxterPhysics, build_spec, compile_model
    from envs.robot import IKSolver, solve_path, solve_pose, GRIPPER_DOWN, UnreachableTargetError
    from envs.robot import baxter_controller, baxter_description, make_controller
"""

from .baxter import (
    ACTUATOR_NAMES,
    ARM_JOINT_SHORT_NAMES,
    ARM_JOINTS,
    ARM_LINKS,
    DEFAULT_ARMATURE,
    GRIPPER_MASS,
    HAND_SITE,
    JOINT_NAMES,
    PAYLOAD_BODY,
    TOOL_OFFSET,
    TOOL_SITE,
    BaxterConfig,
    BaxterHandles,
    BaxterPhysics,
    InvalidConfigError,
    JointSpec,
    LinkInertial,
    bare_robot_model,
    build_model,
    build_spec,
    compile_model,
    get_handles,
    rpy_to_quat,
    set_payload_mass,
)
from .controllers import (
    BAXTER_K2,
    CONTROLLERS,
    baxter_computed_torque,
    baxter_controller,
    baxter_description,
    baxter_gains,
    make_controller,
)
from .kinematics import (
    DEFAULT_Q_INIT,
    GRIPPER_DOWN,
    POINT_DOWN,
    IKInputError,
    IKOptions,
    IKResult,
    IKSolution,
    IKSolver,
    UnreachableTargetError,
    as_rotation_matrix,
    solve_path,
    solve_pose,
)

__all__ = [
    "BAXTER_K2", "CONTROLLERS", "baxter_computed_torque", "baxter_controller", "baxter_description",
    "baxter_gains", "make_controller",
    "ARM_JOINT_SHORT_NAMES",
    "ACTUATOR_NAMES", "ARM_JOINTS", "ARM_LINKS", "DEFAULT_ARMATURE", "DEFAULT_Q_INIT", "GRIPPER_DOWN",
    "GRIPPER_MASS", "HAND_SITE", "JOINT_NAMES", "PAYLOAD_BODY", "POINT_DOWN", "TOOL_OFFSET", "TOOL_SITE",
    "bare_robot_model",
    "BaxterConfig", "BaxterHandles", "BaxterPhysics", "IKInputError", "IKOptions", "IKResult", "IKSolution",
    "IKSolver", "InvalidConfigError", "JointSpec", "LinkInertial", "UnreachableTargetError",
    "as_rotation_matrix", "build_model", "build_spec", "compile_model", "get_handles", "rpy_to_quat",
    "set_payload_mass", "solve_path", "solve_pose",
]
