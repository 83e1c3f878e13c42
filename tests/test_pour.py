"""Tests of the pouring task (section V-B1): BaxterPour-v0, its demonstrator and the learned pours.

The three pouring checks (demonstrations replayed, GMM-DMP reproduction, retargeted rollout)
run with the default 24 spheres and share the demonstrations and the fitted model through
module-scoped fixtures; the API checks use a 4-sphere environment.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dmp_pipeline import GMMDMP, DemoSet, Trajectory
from envs.base import OptionError
from envs.demos_pour import PourDemonstratorConfig, plan_pour, pour_demonstrations, record_pours
from envs.pour import BaxterPourEnv
from envs.replay import ReplayController, replay
from envs.robot import JOINT_NAMES
from envs.tasks.base import TABLE_TOP_Z
from envs.tasks.pour import (
    DEMONSTRATED_CUP,
    HELD_JOINTS,
    MOVING_JOINTS,
    OTHER_CUP,
    POUR_DURATION,
    POUR_GOAL,
    POUR_START,
    nominal_reference,
    retarget_goal,
    s0_axis_xy,
)

MIN_POURED = 0.9
FAR_CUP = (0.55, 0.65, TABLE_TOP_Z)   # on the table, away from where the water lands


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def pour_env():
    """The pouring environment with the default sphere count (24)."""
    env = BaxterPourEnv()
    yield env
    env.close()


@pytest.fixture(scope="module")
def small_env():
    """A 4-sphere environment for quick API checks."""
    env = BaxterPourEnv(n_spheres=4)
    yield env
    env.close()


@pytest.fixture(scope="module")
def recorded(pour_env):
    """Five simulated demonstrations (seed 0), with their plans and the shares they poured."""
    return record_pours(5, seed=0, env=pour_env)


@pytest.fixture(scope="module")
def demo_set(recorded) -> DemoSet:
    return DemoSet.from_arrays([d.recording.q for d in recorded], times=[d.recording.t for d in recorded],
                               names=JOINT_NAMES)


@pytest.fixture(scope="module")
def model(demo_set) -> GMMDMP:
    return GMMDMP(max_components=10).fit(demo_set)


# ----------------------------------------------------------------------------- scene and spaces
def test_scene_held_container_free_water_and_default_observation(small_env):
    env = small_env
    model, physics = env.model, env.physics
    container = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "container")
    assert model.body_gravcomp[container] == 0.0
    assert model.body_parentid[container] == physics.handles.payload_body_id
    for i in range(4):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"water_{i:02d}")
        assert model.body_gravcomp[body] == 0.0
        assert model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_FREE
    obs, info = env.reset(seed=0)
    assert physics.payload_mass == 0.0
    task = obs["task"]
    assert task.shape == (8,) and env.observation_space["task"].contains(task)
    np.testing.assert_allclose(task[:3], physics.tool_position())
    np.testing.assert_allclose(task[3:6], DEMONSTRATED_CUP)
    assert task[6] < 0.01 and task[7] == 0.0          # upright, nothing poured
    np.testing.assert_allclose(env.data.xpos[container], physics.tool_position(), atol=1e-12)
    assert info["remaining"] == 1.0 and info["poured"] == 0.0 and info["spilled"] == 0.0
    assert info["n_spheres"] == 4


def test_cup_position_comes_from_the_reset_option(small_env):
    body_pos = small_env.model.body_pos.copy()
    obs, info = small_env.reset(seed=0, options={"cup_pos": OTHER_CUP})
    np.testing.assert_allclose(obs["task"][3:6], OTHER_CUP)
    np.testing.assert_allclose(info["cup_pos"], OTHER_CUP)
    cup = mujoco.mj_name2id(small_env.model, mujoco.mjtObj.mjOBJ_BODY, "cup")
    np.testing.assert_allclose(small_env.data.xpos[cup], OTHER_CUP)
    np.testing.assert_array_equal(small_env.model.body_pos, body_pos)   # the model is untouched
    obs, _ = small_env.reset(seed=0)
    np.testing.assert_allclose(obs["task"][3:6], DEMONSTRATED_CUP)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"cup_pos": (1.5, 0.2, TABLE_TOP_Z)}, "off the table"),
        ({"cup_pos": (0.8, -0.5, TABLE_TOP_Z)}, "off the table"),
        ({"cup_pos": (0.8, 0.2, 0.0)}, "table top"),
        ({"cup_pos": (0.8, 0.2)}, "shape"),
        ({"cup_pos": np.zeros((3, 1))}, "shape"),
        ({"cup_pos": (0.8, np.nan, TABLE_TOP_Z)}, "NaN"),
        ({"cup_pos": "left"}, "cup_pos"),
        ({"payload_mass": -0.1}, "payload_mass"),
        ({"cup": DEMONSTRATED_CUP}, "unknown reset option"),
    ],
)
def test_bad_options_raise_option_error(small_env, options, message):
    with pytest.raises(OptionError, match=message):
        small_env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"n_spheres": 0}, "n_spheres"), ({"n_spheres": 49}, "n_spheres"), ({"n_spheres": 2.5}, "n_spheres"),
     ({"settle_time": -1.0}, "settle_time"), ({"cup_pos": (3.0, 0.0, TABLE_TOP_Z)}, "off the table"),
     ({"camera": "top"}, "camera")],
)
def test_bad_constructor_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BaxterPourEnv(**kwargs)


def test_reset_is_deterministic(small_env):
    runs = []
    for _ in range(2):
        obs, _ = small_env.reset(seed=5)
        trace = [obs, {"water": small_env.task.sphere_positions(small_env.physics)}]
        for _ in range(50):
            obs, *_ = small_env.step(np.zeros(7))
        trace += [obs, {"water": small_env.task.sphere_positions(small_env.physics)}]
        runs.append(trace)
    for first, second in zip(*runs, strict=True):
        for key in first:
            np.testing.assert_array_equal(first[key], second[key])
    small_env.reset(seed=6)
    other = small_env.task.sphere_positions(small_env.physics)
    assert not np.array_equal(other, runs[0][1]["water"])


def test_gymnasium_env_checker_passes(small_env):
    check_env(small_env.unwrapped, skip_render_check=True)


def test_rgb_array_rendering_is_not_blank():
    env = BaxterPourEnv(n_spheres=4, render_mode="rgb_array", render_size=(96, 128))
    try:
        env.reset(seed=0)
        image = env.render()
    finally:
        env.close()
    assert image.shape == (96, 128, 3) and image.dtype == np.uint8
    assert image.std() > 5.0


def test_registered_id_makes_the_env():
    env = gym.make("envs:BaxterPour-v0", n_spheres=2)
    assert isinstance(env.unwrapped, BaxterPourEnv)
    env.close()


# ----------------------------------------------------------------------------- motion plan
def test_nominal_reference_moves_four_joints_from_upright_to_tilted(small_env):
    ref = nominal_reference()
    assert ref.duration == pytest.approx(POUR_DURATION + 0.3)
    np.testing.assert_allclose(ref.q[0], POUR_START)
    np.testing.assert_allclose(ref.q[-1], POUR_GOAL)
    np.testing.assert_allclose(ref.qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.ptp(ref.q[:, list(HELD_JOINTS)], axis=0), 0.0)
    assert np.all(np.ptp(ref.q[:, list(MOVING_JOINTS)], axis=0) > 0.1)
    task, physics = small_env.task, small_env.physics
    physics.set_state(np.array(POUR_START))
    assert task.tilt(physics) < np.radians(1.0)
    physics.set_state(np.array(POUR_GOAL))
    assert np.radians(125.0) < task.tilt(physics) < np.radians(140.0)


def test_episode_lasts_the_reference_plus_the_settle_time(small_env):
    reference = Trajectory(np.array([0.0, 0.2]), np.tile(POUR_START, (2, 1)), np.zeros((2, 7)),
                           np.zeros((2, 7)))
    small_env.reset(seed=0, options={"reference": reference})
    assert small_env.reference.n_steps == round((0.2 + small_env.task.settle_time) / small_env.control_dt)


def test_retarget_goal_turns_the_final_pose_about_the_s0_axis(small_env):
    np.testing.assert_allclose(retarget_goal(POUR_GOAL, DEMONSTRATED_CUP), POUR_GOAL)
    goal = retarget_goal(POUR_GOAL, OTHER_CUP)
    changed = np.flatnonzero(goal != np.asarray(POUR_GOAL))
    assert changed.tolist() == [0]
    physics = small_env.physics
    physics.set_state(np.array(POUR_GOAL))
    before = physics.tool_position()
    physics.set_state(goal)
    after = physics.tool_position()
    axis = s0_axis_xy()
    angle = goal[0] - POUR_GOAL[0]
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    np.testing.assert_allclose(after[:2], axis + rotation @ (before[:2] - axis), atol=1e-9)
    cups = np.array([DEMONSTRATED_CUP[:2], OTHER_CUP[:2]]) - axis
    assert np.linalg.norm(cups[0] - cups[1]) == pytest.approx(0.18, abs=0.01)
    assert np.linalg.norm(cups[0]) == pytest.approx(np.linalg.norm(cups[1]), abs=1e-3)


def test_shares_partition_the_spheres_and_the_reward_is_made_of_its_terms(small_env):
    """The nominal pour with the cup out of the way: everything ends spilled, nothing poured."""
    obs, info = small_env.reset(seed=0, options={"cup_pos": FAR_CUP})
    controller = ReplayController(small_env.physics)
    step = 0
    while True:
        obs, reward, terminated, truncated, info = small_env.step(controller.step(obs))
        step += 1
        assert info["poured"] == obs["task"][7]
        poured, spilled, _ = small_env.task.shares(small_env.physics)     # the compiled counts agree
        assert info["poured"] == poured and info["spilled"] == pytest.approx(spilled, abs=1e-15)
        # the default weights 1, 0.1, 0.1 and 1 (envs.tasks.pour.PourTask)
        expected = (info["poured"] + 0.1 * info["over_cup"] + 0.1 * info["over_cup"] * info["tilted"]
                    - info["spilled"]) / 1.2
        assert reward == pytest.approx(expected, abs=1e-12) and -1 / 1.2 <= reward <= 1.0
        assert all(0.0 <= info[key] <= 1.0 for key in ("poured", "spilled", "over_cup", "tilted"))
        if terminated or truncated:
            break
        assert set(info) == {"poured", "spilled", "over_cup", "tilted", "is_success"}
        assert info["is_success"] is False
        if step % 250 == 0:
            assert sum(small_env.task.shares(small_env.physics)) == pytest.approx(1.0)
    assert info["poured"] + info["spilled"] + info["remaining"] == pytest.approx(1.0)
    assert info["poured"] == 0.0 and info["spilled"] == 1.0 and info["remaining"] == 0.0
    assert obs["task"][6] > np.radians(120.0)


# ----------------------------------------------------------------------------- demonstrations
def test_demonstrations_are_seeded(small_env):
    first = pour_demonstrations(1, seed=3, env=small_env)
    second = pour_demonstrations(1, seed=3, env=small_env)
    assert first == second
    assert first.names == tuple(JOINT_NAMES)
    assert not np.array_equal(plan_pour(np.random.default_rng([3, 0])).goal,
                              plan_pour(np.random.default_rng([4, 0])).goal)
    with pytest.raises(ValueError, match="n must be"):
        record_pours(0, env=small_env)
    with pytest.raises(ValueError, match="duration_spread"):
        PourDemonstratorConfig(duration_spread=1.5)


def test_demonstrations_vary_like_a_person_and_start_and_end_at_rest(recorded, demo_set):
    assert demo_set.n_demos == 5 and demo_set.n_dof == 7
    for t in demo_set.times:
        np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)           # 100 Hz
    durations = np.array([d.plan.duration for d in recorded])
    assert np.all(np.abs(durations / POUR_DURATION - 1.0) <= 0.1) and np.ptp(durations) > 0.1
    excursions = np.array([d.plan.goal - d.plan.start for d in recorded])[:, list(MOVING_JOINTS)]
    nominal = (np.asarray(POUR_GOAL) - np.asarray(POUR_START))[list(MOVING_JOINTS)]
    ratio = excursions / nominal
    assert np.all(np.abs(ratio - 1.0) <= 0.05 + 1e-12) and np.all(np.ptp(ratio, axis=0) > 0.005)
    assert np.ptp([d.plan.tilt_start for d in recorded]) > 0.01
    for demo in recorded:   # at rest over the first 0.15 s and the last 0.2 s (true tool positions)
        tool = demo.recording.tool
        assert np.ptp(tool[:16], axis=0).max() < 5e-4 and np.ptp(tool[-21:], axis=0).max() < 5e-4
    for kin in demo_set.kinematics():
        held = kin.q[:, list(HELD_JOINTS)]
        assert np.ptp(held, axis=0).max() < 0.01                        # held (sagging a little)
        np.testing.assert_allclose(kin.q[0], POUR_START, atol=0.02)
    goals = demo_set.goals[:, list(MOVING_JOINTS)]
    assert np.all(np.ptp(goals, axis=0) > 0.005)


# ----------------------------------------------------------------------------- pouring
def test_the_demonstrations_pour_into_the_cup(recorded):
    assert [d.poured for d in recorded] == pytest.approx([1.0] * 5, abs=1.0 - MIN_POURED)


def test_each_demonstration_replayed_pours_into_the_demonstrated_cup(pour_env, demo_set):
    poured = []
    for kinematics in demo_set.kinematics():
        info, _ = replay(pour_env, kinematics, options={"cup_pos": DEMONSTRATED_CUP})
        assert info["poured"] + info["spilled"] + info["remaining"] == pytest.approx(1.0)
        poured.append(info["poured"])
    assert min(poured) >= MIN_POURED, poured


def test_gmm_dmp_reproduction_pours_into_the_demonstrated_cup(pour_env, model):
    info, errors = replay(pour_env, model.rollout(), options={"cup_pos": DEMONSTRATED_CUP})
    assert info["poured"] >= MIN_POURED, info
    assert max(errors) < 0.05


def test_retargeted_rollout_pours_into_the_other_cup(pour_env, model):
    goal = retarget_goal(model.goal_, OTHER_CUP)
    info, _ = replay(pour_env, model.rollout(goal=goal), options={"cup_pos": OTHER_CUP})
    assert info["poured"] >= MIN_POURED, info
    # without retargeting, the reproduction misses the other cup
    missed, _ = replay(pour_env, model.rollout(), options={"cup_pos": OTHER_CUP})
    assert missed["poured"] < 0.5, missed
