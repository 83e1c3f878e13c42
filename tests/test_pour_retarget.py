"""Task-space goal retargeting of the pour (:func:`envs.tasks.pour.retarget_goal_ik`): the
container's demonstrated pose relative to the cup carried over to a new cup and solved by IK.

Kinematics only (forward kinematics and IK, milliseconds each): no closed-loop pouring here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cli import stages
from cli.scenario import ScenarioError, validate_scenario
from dmp_pipeline import LWRDMP, DemoSet
from dmp_pipeline.errors import InvalidInputError
from envs.pour import BaxterPourEnv
from envs.robot import ARM_JOINTS, JOINT_NAMES, BaxterConfig, IKSolver, UnreachableTargetError, build_model
from envs.tasks.base import TABLE_TOP_Z
from envs.tasks.pour import (
    DEMONSTRATED_CUP,
    GOAL_CUP_METHODS,
    OTHER_CUP,
    POUR_GOAL,
    ArmReach,
    UnreachableCupError,
    cup_azimuth_change,
    nominal_reference,
    retarget_goal,
    retarget_goal_ik,
    retarget_pour_goal,
    s0_axis_xy,
    transfer_pose,
)

LIMITS = np.array([(joint.lower, joint.upper) for joint in ARM_JOINTS])


def _cup_around_demonstrated(radial: float, sideways: float) -> tuple[float, float, float]:
    """A cup ``radial`` m farther from the s0 axis than the demonstrated one and ``sideways`` m to
    its left (counter-clockwise seen from above), on the table."""
    cup = np.asarray(DEMONSTRATED_CUP[:2])
    out = (cup - s0_axis_xy()) / np.linalg.norm(cup - s0_axis_xy())
    left = np.array([-out[1], out[0]])
    x, y = cup + radial * out + sideways * left
    return (float(x), float(y), TABLE_TOP_Z)


#: Cups around the demonstrated one: 10 cm farther and nearer from the shoulder, 10 cm to either
#: side, diagonals at 8 + 8 cm, and the fig. 12(b) cup (18 cm to the right).
CUPS = {
    "farther": _cup_around_demonstrated(0.10, 0.0),
    "nearer": _cup_around_demonstrated(-0.10, 0.0),
    "left": _cup_around_demonstrated(0.0, 0.10),
    "right": _cup_around_demonstrated(0.0, -0.10),
    "farther-left": _cup_around_demonstrated(0.08, 0.08),
    "nearer-right": _cup_around_demonstrated(-0.08, -0.08),
    "other-cup": OTHER_CUP,
}


@pytest.fixture(scope="module")
def solver() -> IKSolver:
    return IKSolver(build_model(BaxterConfig()))


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two rotation matrices (3, 3)."""
    return float(math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(a.T @ b) - 1.0)))))


# ----------------------------------------------------------------------------- the carried-over pose
@pytest.mark.parametrize("name", CUPS)
def test_the_goal_puts_the_container_at_the_carried_over_pose(solver, name):
    cup = CUPS[name]
    goal = retarget_goal_ik(POUR_GOAL, cup)
    position, rotation = solver.forward_kinematics(np.array(POUR_GOAL))
    wanted_position, wanted_rotation = transfer_pose(position, rotation, cup)
    reached_position, reached_rotation = solver.forward_kinematics(goal)
    assert np.linalg.norm(reached_position - wanted_position) < 1e-3
    assert _rotation_angle(reached_rotation, wanted_rotation) < 1e-3


@pytest.mark.parametrize("name", CUPS)
def test_the_carried_over_pose_keeps_the_offset_tilt_and_bearing(solver, name):
    """The same distance and height above the cup, the same tilt, and the same bearing of the
    container from the cup relative to the line from the s0 axis to the cup."""
    cup, old_cup = np.asarray(CUPS[name]), np.asarray(DEMONSTRATED_CUP)
    position, rotation = solver.forward_kinematics(np.array(POUR_GOAL))
    new_position, new_rotation = transfer_pose(position, rotation, cup)
    np.testing.assert_allclose(np.linalg.norm(new_position - cup), np.linalg.norm(position - old_cup), atol=1e-12)
    assert new_position[2] - cup[2] == pytest.approx(position[2] - old_cup[2], abs=1e-12)
    np.testing.assert_allclose(new_rotation[2], rotation[2], atol=1e-12)          # tilt: the z row

    def bearing(container: np.ndarray, at: np.ndarray) -> float:
        offset, sight = container[:2] - at[:2], at[:2] - s0_axis_xy()
        return math.atan2(offset[1], offset[0]) - math.atan2(sight[1], sight[0])

    assert math.cos(bearing(new_position, cup) - bearing(position, old_cup)) == pytest.approx(1.0, abs=1e-12)


def test_a_cup_turned_about_the_s0_axis_gets_the_s0_rules_pose(solver):
    angle = 0.3
    axis = s0_axis_xy()
    turn = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    x, y = axis + turn @ (np.asarray(DEMONSTRATED_CUP[:2]) - axis)
    cup = (float(x), float(y), TABLE_TOP_Z)
    assert cup_azimuth_change(cup) == pytest.approx(angle, abs=1e-12)
    s0_goal = retarget_goal(POUR_GOAL, cup)
    np.testing.assert_allclose(retarget_goal_ik(POUR_GOAL, cup), s0_goal, atol=1e-6)


def test_the_demonstrated_cup_gives_the_demonstrated_goal_back():
    np.testing.assert_allclose(retarget_goal_ik(POUR_GOAL, DEMONSTRATED_CUP), POUR_GOAL, atol=1e-6)
    other_goal = np.array(POUR_GOAL) + np.array([0.05, -0.03, 0.02, 0.04, -0.1, 0.03, 0.2])
    np.testing.assert_allclose(retarget_goal_ik(other_goal, DEMONSTRATED_CUP), other_goal, atol=1e-6)


def test_the_s0_rule_misses_cups_at_another_distance_the_ik_rule_does_not(solver):
    """The reason for the IK rule: s0 alone leaves the container 10 cm off for a farther cup."""
    cup = CUPS["farther"]
    position, rotation = solver.forward_kinematics(np.array(POUR_GOAL))
    wanted, _ = transfer_pose(position, rotation, cup)
    s0_position, _ = solver.forward_kinematics(retarget_goal(POUR_GOAL, cup))
    assert np.linalg.norm(s0_position - wanted) == pytest.approx(0.10, abs=0.01)


# ----------------------------------------------------------------------------- limits and errors
@pytest.mark.parametrize("cup", [*CUPS.values(), (0.46, 0.74, TABLE_TOP_Z), (0.46, -0.24, TABLE_TOP_Z),
                                 (1.04, 0.0, TABLE_TOP_Z)])
def test_the_goal_respects_the_joint_limits(cup):
    goal = retarget_goal_ik(POUR_GOAL, cup)
    assert np.all(goal >= LIMITS[:, 0]) and np.all(goal <= LIMITS[:, 1])


def test_the_s0_seed_beyond_its_limit_is_clipped():
    """At the table's far left corner the s0 rule asks s0 beyond its upper limit; IK starts at the limit."""
    cup = (0.46, 0.74, TABLE_TOP_Z)
    assert retarget_goal(POUR_GOAL, cup)[0] > LIMITS[0, 1]
    assert retarget_goal_ik(POUR_GOAL, cup)[0] <= LIMITS[0, 1]


def test_a_cup_2_m_away_is_out_of_reach():
    with pytest.raises(UnreachableCupError) as info:
        retarget_goal_ik(POUR_GOAL, (2.0, 0.2, TABLE_TOP_Z))
    error = info.value
    assert error.reason == "reach" and error.joints == ()
    assert isinstance(error, UnreachableTargetError) and isinstance(error, InvalidInputError)
    text = str(error)
    assert "the cup at (2.000, 0.200, -0.220) m is out of reach" in text
    assert "from the shoulder (s1), the arm reaches 0.745 m" in text
    assert "position residual" in text and " mm" in text
    np.testing.assert_allclose(error.cup_pos, (2.0, 0.2, TABLE_TOP_Z))
    assert error.err_norm > 0.5


def test_a_cup_behind_the_robot_hits_the_s0_limit():
    with pytest.raises(UnreachableCupError) as info:
        retarget_goal_ik(POUR_GOAL, (0.0, -0.8, TABLE_TOP_Z))
    assert info.value.reason == "joint limit" and info.value.joints == ("left_s0",)
    assert "left_s0 at its lower limit -1.7017 rad" in str(info.value)
    assert "mm" in str(info.value)


def test_the_reach_is_the_urdfs_link_lengths():
    """|S E| + |E W| from baxter_common's joint offsets (s1 -> e0 -> e1, e1 -> w0 -> w1), the same
    at any joint angles."""
    upper_arm = math.hypot(0.102 + 0.26242, 0.069)
    forearm = math.hypot(0.10359 + 0.2707, 0.01)
    model = build_model(BaxterConfig())
    rng = np.random.default_rng(0)
    reaches = [ArmReach.of_model(model, rng.uniform(LIMITS[:, 0], LIMITS[:, 1])) for _ in range(3)]
    for reach in reaches:
        assert reach.max_reach == pytest.approx(upper_arm + forearm, abs=1e-9)
        np.testing.assert_allclose(reach.wrist_in_tool, reaches[0].wrist_in_tool, atol=1e-9)
        assert reach.shoulder_radius == pytest.approx(0.069, abs=1e-9)


# ----------------------------------------------------------------------------- determinism and options
def test_the_same_input_gives_the_same_goal():
    cup = CUPS["farther-left"]
    assert np.array_equal(retarget_goal_ik(POUR_GOAL, cup), retarget_goal_ik(POUR_GOAL, cup))


def test_an_environments_model_gives_the_same_goal():
    env = BaxterPourEnv(n_spheres=1)
    try:
        goal = retarget_goal_ik(POUR_GOAL, CUPS["nearer"], model=env.unwrapped.model)
    finally:
        env.close()
    np.testing.assert_allclose(goal, retarget_goal_ik(POUR_GOAL, CUPS["nearer"]), atol=1e-9)


def test_retarget_pour_goal_picks_the_method():
    cup = CUPS["right"]
    assert GOAL_CUP_METHODS[0] == "ik"
    np.testing.assert_array_equal(retarget_pour_goal(POUR_GOAL, cup), retarget_goal_ik(POUR_GOAL, cup))
    np.testing.assert_array_equal(retarget_pour_goal(POUR_GOAL, cup, method="s0"), retarget_goal(POUR_GOAL, cup))
    with pytest.raises(InvalidInputError, match="method must be one of 'ik', 's0', got 'yaw'"):
        retarget_pour_goal(POUR_GOAL, cup, method="yaw")


# ----------------------------------------------------------------------------- the retarget stage
@pytest.fixture(scope="module")
def pour_model() -> LWRDMP:
    """A joint-space model of two nominal pours (no simulation), goals near POUR_GOAL."""
    references = [nominal_reference(goal=np.array(POUR_GOAL) + shift, dt=0.01) for shift in (0.0, 0.01)]
    demos = DemoSet([r.t for r in references], [r.q for r in references], names=JOINT_NAMES)
    return LWRDMP().fit(demos)


def test_the_retarget_stage_uses_the_ik_rule_by_default(pour_model):
    cup = CUPS["farther"]
    reference = stages.retarget(pour_model, goal_cup=cup)
    np.testing.assert_allclose(reference.goal, retarget_goal_ik(pour_model.goal_, cup), atol=1e-6)
    reference = stages.retarget(pour_model, goal_cup=cup, goal_cup_method="s0")
    np.testing.assert_allclose(reference.goal, retarget_goal(pour_model.goal_, cup), atol=1e-6)


def test_the_retarget_stage_names_goal_cup_in_its_errors(pour_model):
    unreachable = r"goal-cup: the cup at \(1\.040, 0\.740, -0\.220\) m is out of reach"
    with pytest.raises(stages.StageError, match=unreachable):
        stages.retarget(pour_model, goal_cup=(1.04, 0.74, TABLE_TOP_Z))
    with pytest.raises(stages.StageError, match="goal-cup-method must be one of 'ik', 's0', got 'yaw'"):
        stages.retarget(pour_model, goal_cup=CUPS["left"], goal_cup_method="yaw")
    with pytest.raises(stages.StageError, match="goal-cup-method needs goal-cup"):
        stages.retarget(pour_model, goal_cup_method="s0")


# ----------------------------------------------------------------------------- the scenario key
def _scenario(**retarget) -> dict:
    return {"name": "x", "task": "pour", "retarget": [{"name": "r", **retarget}], "cases": [{"name": "a"}]}


def test_the_scenario_key_goal_cup_method():
    scenario = validate_scenario(_scenario(goal_cup=list(OTHER_CUP), goal_cup_method="s0"))
    assert scenario["retarget"][0]["goal_cup_method"] == "s0"
    assert "goal_cup_method" not in validate_scenario(_scenario(goal_cup=list(OTHER_CUP)))["retarget"][0]
    with pytest.raises(ScenarioError, match=r"retarget\[0\]\.goal_cup_method: must be one of ik, s0, got 'yaw'"):
        validate_scenario(_scenario(goal_cup=list(OTHER_CUP), goal_cup_method="yaw"), "s.toml")
    with pytest.raises(ScenarioError, match=r"retarget\[0\]\.goal_cup_method: needs goal_cup"):
        validate_scenario(_scenario(goal_cup_method="ik"), "s.toml")
