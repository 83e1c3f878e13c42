"""Issue 14: rewards (dm_control's tolerance), the control rate, task variation, vector-safe infos."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from dm_control.utils import rewards as dm_rewards

import envs  # noqa: F401  (registers the environments)
from dmp_pipeline.dmp import minimum_jerk
from dmp_pipeline.errors import InvalidInputError
from envs.draw import BaxterDrawEnv
from envs.pour import BaxterPourEnv
from envs.replay import ReplayController
from envs.tasks.draw import PAPER_Z, PEN_TRAVEL, ideal_tool_path
from envs.tasks.rewards import Tolerance
from envs.tasks.track import joint_reference_from_path
from envs.track import BaxterTrackEnv


# ----------------------------------------------------------------------------- the reward terms
@pytest.mark.parametrize("sigmoid,value", [("gaussian", 0.1), ("gaussian", 0.5), ("linear", 0.0),
                                           ("linear", 0.3), ("quadratic", 0.0), ("quadratic", 0.2),
                                           ("long_tail", 0.1), ("cosine", 0.1)])
def test_tolerance_is_dm_controls(sigmoid, value):
    term = Tolerance((-0.01, 0.02), 0.05, sigmoid, value)
    x = np.random.default_rng(0).uniform(-0.3, 0.3, 400)
    ours = np.array([term(float(v)) for v in x])
    np.testing.assert_allclose(ours, dm_rewards.tolerance(x, (-0.01, 0.02), 0.05, sigmoid, value), atol=1e-12)
    np.testing.assert_array_equal(term(x), dm_rewards.tolerance(x, (-0.01, 0.02), 0.05, sigmoid, value))
    assert term(0.0) == 1.0 and 0.0 <= term(1.0) < 1.0


def test_tolerance_rejects_what_dm_control_rejects():
    with pytest.raises(InvalidInputError, match="Lower bound"):
        Tolerance((1.0, 0.0), 0.1)
    with pytest.raises(InvalidInputError, match="margin"):
        Tolerance((0.0, 0.0), -1.0)


def test_track_reward_is_the_tolerance_of_the_error_and_torque():
    env = BaxterTrackEnv(duration=0.3)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        action = rng.uniform(-5, 5, 7)
        obs, reward, terminated, truncated, info = env.step(action)
        error = np.abs(env.true_qpos() - obs["q_ref"])
        tracking = dm_rewards.tolerance(error, (0, 0), 0.04, "gaussian", 0.1).mean()
        small = dm_rewards.tolerance(np.abs(action) / env.action_space.high, (0, 0), 1.0, "quadratic", 0.0).mean()
        assert info["tracking"] == pytest.approx(tracking, abs=1e-12)
        assert info["small_control"] == pytest.approx(small, abs=1e-12)
        assert reward == pytest.approx(tracking * (0.8 + 0.2 * small), abs=1e-12) and 0.0 <= reward <= 1.0
        assert info["max_error"] == pytest.approx(error.max()) and info["is_success"] == (error.max() < 0.04)
    with pytest.raises(InvalidInputError, match="control_weight"):
        BaxterTrackEnv(duration=0.3, control_weight=1.5)


def test_an_off_reference_arm_earns_less():
    env = BaxterTrackEnv(duration=0.5)
    env.reset(seed=0)
    on = sum(env.step(np.zeros(7))[1] for _ in range(100))
    env.reset(seed=0, options={"initial_qpos": env.reference.q[0] + 0.06})
    off = [env.step(np.zeros(7)) for _ in range(100)]
    assert sum(step[1] for step in off) < 0.5 * on and not off[-1][4]["is_success"]


# ----------------------------------------------------------------------------- the control rate
def test_control_timestep_holds_the_action_and_sets_the_horizon():
    fine = gym.make("BaxterTrack-v0", duration=0.12)
    coarse = gym.make("BaxterTrack-v0", duration=0.12, control_timestep=0.025)
    assert fine.spec.max_episode_steps == 120 and coarse.spec.max_episode_steps == 5
    assert coarse.unwrapped.metadata["render_fps"] == pytest.approx(40.0)
    assert fine.unwrapped.metadata["render_fps"] == pytest.approx(1000.0)
    fine.reset(seed=3)
    coarse.reset(seed=3)
    actions = np.random.default_rng(0).uniform(-3, 3, (5, 7))
    steps = 0
    for action in actions:
        obs, _, terminated, truncated, _ = coarse.step(action)
        steps += 1
        for _ in range(25 if steps < 5 else 20):                  # the last control step is short
            reference, *_ = fine.step(action)
        np.testing.assert_array_equal(obs["qpos"], reference["qpos"])
        np.testing.assert_array_equal(obs["time"], reference["time"])
        if terminated or truncated:
            break
    assert truncated and steps == 5 and obs["time"][0] == pytest.approx(0.12)
    # the spec recreates the same environment (and its horizon)
    again = gym.make(coarse.spec)
    assert again.unwrapped.control_timestep == pytest.approx(0.025) and again.spec.max_episode_steps == 5


@pytest.mark.parametrize("value", [0.0015, 0.0, -0.01, "fast"])
def test_bad_control_timestep_is_refused(value):
    with pytest.raises(InvalidInputError, match="control_timestep"):
        BaxterTrackEnv(duration=0.1, control_timestep=value)


# ----------------------------------------------------------------------------- task variation
def test_variation_is_drawn_per_reset_from_the_seed_and_options_override():
    env = BaxterPourEnv(n_spheres=4, cup_range=0.05, payload_range=(0.0, 1.0))
    cups, payloads = [], []
    for seed in (0, 0, 1):
        _, info = env.reset(seed=seed)
        cups.append(info["cup_pos"])
        payloads.append(env.physics.payload_mass)
    np.testing.assert_array_equal(cups[0], cups[1])
    assert payloads[0] == payloads[1] != payloads[2] and not np.array_equal(cups[0], cups[2])
    assert np.all(np.abs(cups[2][:2] - env.task.default_cup[:2]) <= 0.05)
    _, info = env.reset(seed=1, options={"cup_pos": (0.7, 0.3, -0.22), "payload_mass": 0.25})
    np.testing.assert_array_equal(info["cup_pos"], (0.7, 0.3, -0.22))
    assert env.physics.payload_mass == 0.25
    with pytest.raises(InvalidInputError, match="cup_range"):
        BaxterPourEnv(n_spheres=4, cup_range=0.5)
    with pytest.raises(InvalidInputError, match="payload_range"):
        BaxterPourEnv(n_spheres=4, payload_range=(1.0, 0.5))


def test_without_ranges_a_seed_gives_the_episodes_it_gave():
    plain, ranged = BaxterDrawEnv(), BaxterDrawEnv(target_offset_range=0.0)
    first, _ = plain.reset(seed=5)
    second, info = ranged.reset(seed=5)
    np.testing.assert_array_equal(info["target_start"], plain.task.target.start)
    assert not np.array_equal(first["qpos"], second["qpos"])  # a range draws (two numbers) first
    again, _ = BaxterDrawEnv().reset(seed=5)
    np.testing.assert_array_equal(first["qpos"], again["qpos"])


# ----------------------------------------------------------------------------- pour and draw
def test_pour_can_end_on_spill():
    env = BaxterPourEnv(n_spheres=6, settle_time=0.5, spill_termination=0.5)
    obs, _ = env.reset(seed=0, options={"cup_pos": (0.55, -0.15, -0.22)})      # far from the pour
    controller = ReplayController(env.physics)
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.step(obs))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["spilled"] >= 0.5 and reward < 0


def test_the_pen_cannot_be_driven_through_the_paper_and_pressing_is_penalised():
    """The exploit of issue 14: references 3 cm below the sheet gave return 1 and full coverage.
    Now the pen comes down from 2 cm above the sheet and is told to go 3 cm below it: its stop
    meets the sheet (the tip at most a few mm past its travel), no ink, a negative return."""
    env = BaxterDrawEnv(duration=1.5)
    returns = {}
    for depth in (0.0, 0.03):
        t, path = ideal_tool_path(duration=1.5)
        descent = minimum_jerk(np.clip((t - 0.05) / 0.15, 0.0, 1.0))
        path = path + np.column_stack([np.zeros_like(t), np.zeros_like(t), 0.02 - (0.02 + depth) * descent])
        reference = joint_reference_from_path(env.model, t[::10], path[::10])
        obs, _ = env.reset(seed=0, options={"reference": reference})
        controller = ReplayController(env.physics)
        total, press = 0.0, 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(controller.step(obs))
            total, press = total + reward, press + info["press"]
            if terminated or truncated:
                break
        returns[depth] = (total, press, info)
    drawn, through = returns[0.0], returns[0.03]
    assert drawn[2]["ink_coverage"] > 0.9 and drawn[1] > -0.2 and drawn[0] > 1.0      # (a brief overshoot)
    assert PEN_TRAVEL < through[2]["max_depth"] < PEN_TRAVEL + 0.005          # stopped by the sheet
    assert through[2]["ink_coverage"] < 0.2 and through[0] < 0.0 and through[1] < 0.0   # inked on the way down
    assert "unstable" not in through[2]
    tip = env.task.tip_position(env.physics)
    assert tip[2] > PAPER_Z - PEN_TRAVEL - 0.005


# ----------------------------------------------------------------------------- vector envs
def _short(env_id: str) -> dict:
    return {"BaxterTrack-v0": {"duration": 0.03},
            "BaxterPour-v0": {"n_spheres": 2, "duration": 0.02, "settle_time": 0.0},
            "BaxterDraw-v0": {"duration": 0.02}}[env_id]


@pytest.mark.parametrize("vectorization", ["sync", "async"])
def test_vector_envs_run_across_episode_ends(vectorization):
    """Every env (two copies each) through Gymnasium's vector env past an autoreset: fixed info shapes."""
    for env_id in ("BaxterTrack-v0", "BaxterPour-v0", "BaxterDraw-v0"):
        kwargs = {**_short(env_id), "control_timestep": 0.01}
        vec = gym.make_vec(env_id, num_envs=2, vectorization_mode=vectorization, **kwargs)
        try:
            vec.reset(seed=0)
            horizon = gym.make(env_id, **kwargs).spec.max_episode_steps
            ends = 0
            for _ in range(2 * horizon + 2):
                _, reward, terminated, truncated, info = vec.step(np.zeros((2, 7)))
                assert reward.shape == (2,) and np.all(np.isfinite(reward))
                assert info["is_success"].shape == (2,)
                ends += int(np.sum(terminated | truncated))
            assert ends >= 2
        finally:
            vec.close()


# ----------------------------------------------------------------------------- action modes
def test_residual_mode_with_zero_action_is_the_controller_in_the_loop():
    """The controller inside the env (residual 0, or a reference offset of 0) steps exactly as the
    same controller run outside it on a torque-mode env."""
    from envs.robot import make_controller

    outside = BaxterTrackEnv(duration=0.2)
    controller = make_controller("rbfnn", dt=outside.control_dt, torque_limits=outside.action_space.high,
                                 config=outside.config, actuation=outside.actuation)
    obs, _ = outside.reset(seed=4)
    controller.reset()
    for _ in range(100):
        obs, *_ = outside.step(controller.step(obs))
    for mode in ("residual", "reference"):
        inside = BaxterTrackEnv(duration=0.2, action_mode=mode, control_timestep=0.01)
        inside.reset(seed=4)
        for _ in range(10):
            inner, *_ = inside.step(np.zeros(7))
        np.testing.assert_array_equal(inner["qpos"], obs["qpos"])
        assert inside.controller is not None and inside.controller.n_steps_ == 100


def test_reference_mode_shifts_what_the_controller_tracks():
    env = BaxterTrackEnv(duration=0.6, action_mode="reference", reference_range=0.05)
    assert np.all(env.action_space.high == 0.05)
    obs, _ = env.reset(seed=0)
    offset = np.array([0.03, -0.02, 0.0, 0.02, 0.0, 0.0, 0.0])
    for _ in range(500):
        obs, reward, *_ = env.step(np.append(offset[:6], 0.2))         # w2's 0.2 rad is clipped to 0.05
    shifted = offset.copy()
    shifted[6] = 0.05
    np.testing.assert_allclose(env.true_qpos() - obs["q_ref"], shifted, atol=0.01)
    assert reward < 0.9                                                  # off the task's reference
    with pytest.raises(InvalidInputError, match="action_mode"):
        BaxterTrackEnv(duration=0.2, action_mode="torques")


def test_residual_mode_adds_the_agent_torque():
    ends = []
    for push in (0.0, 3.0):
        env = BaxterTrackEnv(duration=0.3, action_mode="residual")
        env.reset(seed=0)
        for _ in range(200):
            env.step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, push]))    # N·m on w2
        ends.append(env.true_qpos())
    pushed = ends[1] - ends[0]
    assert pushed[6] > 0.002 and np.abs(pushed[:6]).max() < 0.5 * pushed[6]


def test_residual_fraction_bounds_the_agent_torque():
    env = BaxterTrackEnv(duration=0.1, action_mode="residual", residual_fraction=0.1)
    np.testing.assert_allclose(env.action_space.high, 0.1 * np.array([50, 50, 50, 50, 15, 15, 15]))
    env.reset(seed=0)
    np.testing.assert_array_equal(env.check_action(np.full(7, 100.0)), env.action_space.high)
    with pytest.raises(InvalidInputError, match="residual_fraction"):
        BaxterTrackEnv(duration=0.1, action_mode="residual", residual_fraction=0.0)
