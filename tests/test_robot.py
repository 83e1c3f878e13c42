"""Tests of the simulated Baxter (envs.robot): model numbers, gravity compensation, payload, IK.

Reference values are the checks of ``/work/shared/reference/baxter.md`` (baxter_common v1.2.0).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from envs.robot import (
    ARM_JOINTS,
    ARM_LINKS,
    DEFAULT_Q_INIT,
    GRIPPER_DOWN,
    GRIPPER_MASS,
    JOINT_NAMES,
    POINT_DOWN,
    TOOL_OFFSET,
    BaxterConfig,
    BaxterPhysics,
    IKInputError,
    IKSolver,
    InvalidConfigError,
    UnreachableTargetError,
    build_model,
    build_spec,
    compile_model,
    get_handles,
    rpy_to_quat,
    set_payload_mass,
    solve_path,
    solve_pose,
)

BENT_POSE = np.array([-0.8, -1.2, 0.0, 1.6, 0.0, 1.2, 0.0])
LIMITS = {  # name: (lower, upper, effort) from baxter.md
    "left_s0": (-1.70167993878, 1.70167993878, 50.0),
    "left_s1": (-2.147, 1.047, 50.0),
    "left_e0": (-3.05417993878, 3.05417993878, 50.0),
    "left_e1": (-0.05, 2.618, 50.0),
    "left_w0": (-3.059, 3.059, 15.0),
    "left_w1": (-1.57079632679, 2.094, 15.0),
    "left_w2": (-3.059, 3.059, 15.0),
}


def circle(duration: float, dt: float) -> np.ndarray:
    """The paper's tool-point circle (m, base frame), shape (T, 3)."""
    t = np.arange(0.0, duration, dt)
    return np.stack([0.65 + 0.1 * np.sin(2 * np.pi * t / 4), 0.2 + 0.1 * np.cos(2 * np.pi * t / 4),
                     np.full_like(t, 0.2)], axis=1)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


@pytest.fixture(scope="module")
def circle_solution(model: mujoco.MjModel):
    """One lap (4 s) at 100 Hz, gripper pointing straight down."""
    return IKSolver(model).solve_path(circle(4.0, 0.01), GRIPPER_DOWN)


# ---------------------------------------------------------------------------------------------
# Model numbers
# ---------------------------------------------------------------------------------------------

def test_left_hand_origin_at_zero_configuration(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    h = get_handles(model)
    np.testing.assert_allclose(data.site_xpos[h.hand_site_id], [0.79746, 0.99246, 0.32098], atol=1e-4)
    np.testing.assert_allclose(data.xpos[h.hand_body_id], data.site_xpos[h.hand_site_id], atol=1e-12)
    # Tool point 0.1577 m along the hand's z axis.
    hand_z = data.site_xmat[h.hand_site_id].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(data.site_xpos[h.tool_site_id],
                               data.site_xpos[h.hand_site_id] + TOOL_OFFSET * hand_z, atol=1e-12)
    assert TOOL_OFFSET == pytest.approx(0.1577)


def test_rpy_convention_is_urdf_fixed_axis() -> None:
    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    for roll, pitch, yaw in [(0.3, -0.7, 1.1), (np.pi / 2, 0, np.pi / 2), (-np.pi / 2, -np.pi / 2, 0)]:
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, rpy_to_quat((roll, pitch, yaw)))
        np.testing.assert_allclose(mat.reshape(3, 3), rz(yaw) @ ry(pitch) @ rx(roll), atol=1e-12)


def test_masses_and_full_inertia(model: mujoco.MjModel) -> None:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link.name) for link in ARM_LINKS]
    assert len(ids) == 8 and min(ids) > 0
    assert model.body_mass[ids].sum() == pytest.approx(19.71, abs=0.01)
    gripper = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in
               ("left_gripper_base", "l_gripper_l_finger", "l_gripper_r_finger",
                "l_gripper_l_finger_tip", "l_gripper_r_finger_tip")]
    assert model.body_mass[gripper].sum() == pytest.approx(0.36) == pytest.approx(GRIPPER_MASS)
    h = get_handles(model)
    assert model.body_mass[h.payload_body_id] == pytest.approx(0.94)
    # The payload's centre of mass is the tool point; gripper parts sit at their body origins.
    data = mujoco.MjData(model)
    data.qpos[h.qpos_adr] = BENT_POSE
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xipos[h.payload_body_id], data.site_xpos[h.tool_site_id], atol=1e-12)
    np.testing.assert_allclose(model.body_ipos[gripper], 0.0, atol=1e-12)
    for link, body in zip(ARM_LINKS, ids, strict=True):
        ixx, ixy, ixz, iyy, iyz, izz = link.inertia
        urdf = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.body_iquat[body])
        rot = rot.reshape(3, 3)
        np.testing.assert_allclose(rot @ np.diag(model.body_inertia[body]) @ rot.T, urdf, atol=1e-12)
        np.testing.assert_allclose(model.body_ipos[body], link.com, atol=1e-12)


def test_joint_limits_effort_limits_and_actuators(model: mujoco.MjModel) -> None:
    h = get_handles(model)
    assert h.joint_names == tuple(LIMITS) == JOINT_NAMES
    for i, (name, (lower, upper, effort)) in enumerate(LIMITS.items()):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_allclose(model.jnt_axis[jid], [0, 0, 1])
        np.testing.assert_allclose(model.jnt_range[jid], [lower, upper])
        np.testing.assert_allclose(h.joint_limits[i], [lower, upper])
        np.testing.assert_allclose(model.jnt_actfrcrange[jid], [-effort, effort])
        assert model.jnt_actgravcomp[jid]
        aid = h.actuator_ids[i]
        assert model.actuator_trnid[aid, 0] == jid
        assert model.actuator_gear[aid, 0] == 1.0
        assert model.actuator_gaintype[aid] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_biastype[aid] == mujoco.mjtBias.mjBIAS_NONE
        np.testing.assert_allclose(model.actuator_ctrlrange[aid], [-effort, effort])
        assert h.effort_limits[i] == effort
    np.testing.assert_allclose(h.velocity_limits, [1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])
    assert model.opt.timestep == 0.001
    np.testing.assert_allclose(model.dof_damping[h.dof_adr], 0.7)
    np.testing.assert_allclose(model.dof_frictionloss[h.dof_adr], 0.0)
    np.testing.assert_allclose(model.dof_armature[h.dof_adr], [0.05] * 4 + [0.01] * 3)


def test_parameters_reach_the_model() -> None:
    cfg = BaxterConfig(s1_effort_limit=100.0, damping=1.5, armature=0.1, frictionloss=0.2,
                       payload_mass=0.0, gravity_compensation=False)
    m = build_model(cfg)
    h = get_handles(m)
    assert h.effort_limits[1] == 100.0 and m.jnt_actfrcrange[h.joint_ids[1], 1] == 100.0
    np.testing.assert_allclose(m.dof_damping[h.dof_adr], 1.5)
    np.testing.assert_allclose(m.dof_armature[h.dof_adr], 0.1)
    np.testing.assert_allclose(m.dof_frictionloss[h.dof_adr], 0.2)
    assert m.body_mass[h.payload_body_id] == 0.0
    assert not h.gravity_compensation and np.all(m.body_gravcomp == 0)


@pytest.mark.parametrize("kwargs", [{"payload_mass": -0.1}, {"s1_effort_limit": 0.0}, {"timestep": 0.0},
                                    {"damping": (0.7, 0.7)}, {"armature": -0.01},
                                    {"payload_mass": float("nan")}])
def test_invalid_config_raises(kwargs: dict) -> None:
    with pytest.raises(InvalidConfigError):
        BaxterConfig(**kwargs)
    assert issubclass(InvalidConfigError, ValueError)


def test_spec_can_be_extended_with_a_table() -> None:
    spec = build_spec()
    table = spec.worldbody.add_body(name="table", pos=(0.65, 0.2, -0.1))
    table.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX, size=(0.4, 0.5, 0.02))
    physics = BaxterPhysics(compile_model(spec))
    assert physics.handles.joint_names == JOINT_NAMES
    # A pose above the table: no contact (the arm never collides with itself or the torso) ...
    physics.set_state(BENT_POSE)
    assert physics.data.ncon == 0
    # ... and the robot's geoms do collide with the default-contype table when they reach it.
    hand_low = solve_pose(physics.model, np.array([0.65, 0.2, -0.1]), GRIPPER_DOWN).qpos
    physics.set_state(hand_low)
    assert physics.data.ncon > 0
    geoms = {physics.model.geom(c.geom[i]).name for c in physics.data.contact[:physics.data.ncon] for i in (0, 1)}
    assert "table_top" in geoms


# ---------------------------------------------------------------------------------------------
# Gravity compensation and payload
# ---------------------------------------------------------------------------------------------

def _drift(config: BaxterConfig, seconds: float = 0.5) -> tuple[float, float]:
    """Largest joint excursion (rad) and tool drop (m) after ``seconds`` of zero torque."""
    physics = BaxterPhysics.from_config(config)
    physics.set_state(BENT_POSE)
    z0 = physics.tool_position()[2]
    physics.set_torque(np.zeros(7))
    physics.step(round(seconds / physics.model.opt.timestep))
    return float(np.abs(physics.qpos - BENT_POSE).max()), float(z0 - physics.tool_position()[2])


def test_gravity_compensation_holds_the_bare_arm() -> None:
    excursion, drop = _drift(BaxterConfig(payload_mass=0.0))
    assert excursion < 1e-6 and abs(drop) < 1e-6


def test_payload_is_not_compensated_and_arm_sags() -> None:
    excursion, drop = _drift(BaxterConfig(payload_mass=0.94))
    assert drop > 0.02 and excursion > 0.05


def test_without_gravity_compensation_the_arm_falls() -> None:
    _, sag = _drift(BaxterConfig(payload_mass=0.94))
    excursion, drop = _drift(BaxterConfig(payload_mass=0.0, gravity_compensation=False))
    assert drop > 0.2 and excursion > 0.5 and drop > 2 * sag


def test_gravity_compensation_counts_against_the_effort_limit() -> None:
    physics = BaxterPhysics.from_config()
    physics.set_state(BENT_POSE)
    s1 = physics.handles.dof_adr[1]
    comp = physics.data.qfrc_gravcomp[s1]
    assert comp < -20.0  # s1 needs a large negative compensation torque at this pose
    for command in (30.0, -50.0):
        physics.set_torque(np.array([0, command, 0, 0, 0, 0, 0]))
        mujoco.mj_forward(physics.model, physics.data)
        assert physics.data.qfrc_actuator[s1] == pytest.approx(np.clip(command + comp, -50.0, 50.0))
    assert physics.data.qfrc_passive[s1] == pytest.approx(0.0)


def test_holding_torque_on_the_circle_matches_reference(circle_solution) -> None:
    physics = BaxterPhysics.from_config(BaxterConfig(gravity_compensation=False, payload_mass=0.94))
    tau = np.array([physics.holding_torque(q) for q in circle_solution.qpos])
    peak = np.abs(tau).max(axis=0)
    assert peak[1] == pytest.approx(45.0, rel=0.15)
    assert peak[3] == pytest.approx(18.0, rel=0.15)
    assert np.all(peak <= physics.handles.effort_limits)
    # With built-in compensation only the payload remains for the motors.
    compensated = BaxterPhysics.from_config(BaxterConfig(payload_mass=0.94))
    tau_c = np.array([compensated.holding_torque(q) for q in circle_solution.qpos])
    assert 0 < np.abs(tau_c).max(axis=0)[1] < 0.2 * peak[1]


def test_payload_mass_change_at_runtime(circle_solution) -> None:
    physics = BaxterPhysics.from_config(BaxterConfig(gravity_compensation=False))
    h = physics.handles
    q = circle_solution.qpos[37]
    tau_a = physics.holding_torque(q)
    physics.set_payload_mass(2.0)
    assert physics.payload_mass == 2.0
    assert physics.model.body_gravcomp[h.payload_body_id] == 0.0
    tau_b = physics.holding_torque(q)
    # Extra holding torque = J_tool^T (delta m * g) at the payload's centre of mass (the tool point).
    physics.set_state(q)
    jacp = np.zeros((3, physics.model.nv))
    mujoco.mj_jacSite(physics.model, physics.data, jacp, None, h.tool_site_id)
    expected = jacp[:, h.dof_adr].T @ np.array([0.0, 0.0, (2.0 - 0.94) * 9.81])
    np.testing.assert_allclose(tau_b - tau_a, expected, atol=1e-10)
    # Same torques as a model compiled with that payload; zero payload allowed.
    fresh = BaxterPhysics.from_config(BaxterConfig(gravity_compensation=False, payload_mass=2.0))
    np.testing.assert_allclose(fresh.holding_torque(q), tau_b, atol=1e-9)
    np.testing.assert_allclose(physics.model.body_inertia[h.payload_body_id],
                               fresh.model.body_inertia[h.payload_body_id])
    set_payload_mass(physics.model, 0.0)
    assert physics.model.body_mass[h.payload_body_id] == 0.0
    with pytest.raises(InvalidConfigError):
        physics.set_payload_mass(-1.0)


# ---------------------------------------------------------------------------------------------
# Inverse kinematics
# ---------------------------------------------------------------------------------------------

def test_circle_reachable_gripper_down(model: mujoco.MjModel, circle_solution) -> None:
    res = circle_solution
    assert res.qpos.shape == (400, 7) and res.err_norm.shape == (400,) and res.success.all()
    assert res.max_residual < 1e-4 and res.max_rot_residual < 1e-4
    h = get_handles(model)
    assert np.all(res.qpos >= h.joint_limits[:, 0]) and np.all(res.qpos <= h.joint_limits[:, 1])
    # Independent check by forward kinematics: position and tool z axis = -base z.
    pos, rot = IKSolver(model).forward_kinematics(res.qpos)
    np.testing.assert_allclose(pos, circle(4.0, 0.01), atol=1e-4)
    np.testing.assert_allclose(rot[:, :, 2], np.tile([0.0, 0.0, -1.0], (400, 1)), atol=1e-4)
    # Joint family of baxter.md: s0 -0.96..-0.67, s1 -1.52..-1.00, e1 1.20..1.97, w1 1.12..1.38.
    # s1, e1 and w1 are fixed by the geometry; s0 trades against e0 (redundancy), and with our
    # null-space posture (e0 near 0) it runs about 0.05 rad lower, hence its wider margin.
    lo, hi = res.qpos.min(axis=0), res.qpos.max(axis=0)
    for j, (ref_lo, ref_hi, margin) in {0: (-0.96, -0.67, 0.08), 1: (-1.52, -1.00, 0.02),
                                        3: (1.20, 1.97, 0.02), 5: (1.12, 1.38, 0.02)}.items():
        assert abs(lo[j] - ref_lo) < margin and abs(hi[j] - ref_hi) < margin, (JOINT_NAMES[j], lo[j], hi[j])


def test_circle_20s_at_1khz_fast_path_equals_plain_path(model: mujoco.MjModel) -> None:
    solver = IKSolver(model)
    path = circle(20.0, 0.001)
    fast = solver.solve_path(path, GRIPPER_DOWN, stride=10)
    assert fast.qpos.shape == (20000, 7) and fast.success.all() and fast.max_residual < 1e-4
    plain = solver.solve_path(path[:4000], GRIPPER_DOWN)  # first lap, every point solved
    assert plain.success.all() and np.all(plain.steps[1:] <= 3)
    # Same task-space result; the redundant joints differ by a few mrad (posture relaxation).
    pos_fast, _ = solver.forward_kinematics(fast.qpos[:4000])
    pos_plain, _ = solver.forward_kinematics(plain.qpos)
    np.testing.assert_allclose(pos_fast, pos_plain, atol=2e-6)
    np.testing.assert_allclose(fast.qpos[:4000], plain.qpos, atol=5e-3)
    # The null-space posture bias makes the solution periodic: lap 2 repeats lap 3.
    np.testing.assert_allclose(fast.qpos[4000:8000], fast.qpos[8000:12000], atol=1e-6)


def test_circle_with_axis_only_constraint_and_quaternion(model: mujoco.MjModel) -> None:
    path = circle(4.0, 0.02)
    res = solve_path(model, path, tool_axis=POINT_DOWN)
    assert res.success.all() and res.max_residual < 1e-4
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, GRIPPER_DOWN.ravel())
    res_q = solve_path(model, path, quat)
    res_m = solve_path(model, path, GRIPPER_DOWN)
    np.testing.assert_allclose(res_q.qpos, res_m.qpos, atol=1e-9)


def test_unreachable_target_raises(model: mujoco.MjModel) -> None:
    with pytest.raises(UnreachableTargetError, match="target 0") as info:
        solve_pose(model, np.array([3.0, 0.0, 0.0]))
    assert isinstance(info.value, ValueError)
    np.testing.assert_allclose(info.value.position, [3.0, 0.0, 0.0])
    assert info.value.err_norm > 1.0
    path = circle(1.0, 0.01)
    path[42] = [3.0, 0.0, 0.0]
    for stride in (1, 10):
        with pytest.raises(UnreachableTargetError, match=r"target 42 at \(3.0000, 0.0000, 0.0000\)"):
            solve_path(model, path, GRIPPER_DOWN, stride=stride)
    res = solve_path(model, path, GRIPPER_DOWN, raise_on_failure=False)
    assert not res.success[42] and res.success[:42].all()


def test_single_pose_retargeting(model: mujoco.MjModel) -> None:
    goal = np.array([0.7, 0.05, 0.12])  # a new cup position, gripper straight down
    sol = solve_pose(model, goal, GRIPPER_DOWN, q_init=BENT_POSE)
    assert sol.success and sol.qpos.shape == (7,) and sol.err_norm < 1e-6
    pos, rot = IKSolver(model).forward_kinematics(sol.qpos)
    np.testing.assert_allclose(pos, goal, atol=1e-6)
    np.testing.assert_allclose(rot, GRIPPER_DOWN, atol=1e-4)
    # Position-only targets from random reachable configurations.
    solver = IKSolver(model)
    rng = np.random.default_rng(0)
    h = get_handles(model)
    for _ in range(10):
        target, _ = solver.forward_kinematics(rng.uniform(h.joint_limits[:, 0], h.joint_limits[:, 1]))
        assert solver.solve_pose(target).err_norm < 1e-6


def test_ik_input_validation(model: mujoco.MjModel) -> None:
    solver = IKSolver(model)
    with pytest.raises(IKInputError, match="shape"):
        solver.solve_path(np.zeros((5, 2)))
    with pytest.raises(IKInputError, match="finite"):
        solver.solve_path(np.full((3, 3), np.nan))
    with pytest.raises(IKInputError, match="rotation"):
        solver.solve_pose(np.array([0.6, 0.2, 0.2]), 2 * np.eye(3))
    with pytest.raises(IKInputError, match="at most one"):
        solver.solve_pose(np.array([0.6, 0.2, 0.2]), GRIPPER_DOWN, tool_axis=POINT_DOWN)
    with pytest.raises(IKInputError, match="joint limits"):
        solver.solve_pose(np.array([0.6, 0.2, 0.2]), q_init=np.full(7, 3.0))
    with pytest.raises(IKInputError, match="stride"):
        solver.solve_path(circle(0.1, 0.01), stride=0)
    assert issubclass(IKInputError, ValueError) and len(DEFAULT_Q_INIT) == len(ARM_JOINTS)


def test_ik_leaves_simulation_data_untouched(model: mujoco.MjModel) -> None:
    physics = BaxterPhysics(model)
    physics.set_state(BENT_POSE)
    before = physics.data.qpos.copy()
    IKSolver(model).solve_pose(np.array([0.6, 0.3, 0.1]), GRIPPER_DOWN)
    np.testing.assert_array_equal(physics.data.qpos, before)


@pytest.mark.parametrize("env_id", ["BaxterPour-v0", "BaxterDraw-v0"])
def test_holding_torque_equals_the_full_forward_pass(env_id) -> None:
    """holding_torque runs only kinematics, com positions, RNE and the passive forces; it must give
    what mj_forward's qfrc_bias - qfrc_gravcomp gives at zero velocity, in scenes with contacts."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the environments)

    env = gym.make(env_id)
    env.reset(seed=0)
    physics = env.unwrapped.physics
    full = mujoco.MjData(physics.model)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, 7)
        full.qpos[:] = physics.data.qpos
        full.qvel[:] = 0.0
        full.qpos[physics.handles.qpos_adr] = q
        mujoco.mj_forward(physics.model, full)
        dof = physics.handles.dof_adr
        np.testing.assert_array_equal(physics.holding_torque(q), full.qfrc_bias[dof] - full.qfrc_gravcomp[dof])
    env.close()
