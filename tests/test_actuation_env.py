"""The actuation model inside the environments: gym.make(..., actuation=...)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the environments)
from envs.robot.actuation import BAXTER, Actuation, ActuationError


def rollout(env: gym.Env, torques: np.ndarray, seed: int = 0) -> tuple[list[dict], np.ndarray]:
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    true_q = []
    for tau in torques:
        obs, *_ = env.step(tau)
        seen.append(obs)
        true_q.append(env.unwrapped.true_qpos())
    return seen, np.array(true_q)


def test_ideal_is_the_default_and_changes_nothing():
    torques = np.random.default_rng(0).normal(0.0, 2.0, (40, 7))
    default = gym.make("BaxterTrack-v0", duration=1.0)
    ideal = gym.make("BaxterTrack-v0", duration=1.0, actuation="ideal")
    zeros = gym.make("BaxterTrack-v0", duration=1.0, actuation=Actuation(name="zeros"))
    runs = [rollout(env, torques) for env in (default, ideal, zeros)]
    for seen, true_q in runs[1:]:
        for a, b in zip(runs[0][0], seen, strict=True):
            np.testing.assert_array_equal(a["qpos"], b["qpos"])
            np.testing.assert_array_equal(a["qvel"], b["qvel"])
        np.testing.assert_array_equal(runs[0][1], true_q)
    # ideal: the observation is the true state
    np.testing.assert_array_equal(np.array([o["qpos"] for o in runs[0][0][1:]]), runs[0][1])
    assert default.unwrapped.actuation.name == "ideal"


def test_command_delay_and_rate_reach_the_joints_late():
    delay = Actuation(command_delay_s=0.003)
    env = gym.make("BaxterTrack-v0", duration=1.0, actuation=delay)
    reference = gym.make("BaxterTrack-v0", duration=1.0)
    push = np.zeros((20, 7))
    push[0, 6] = 5.0                              # one 1 ms torque pulse on w2
    _, late = rollout(env, push)
    _, now = rollout(reference, push)
    baseline = gym.make("BaxterTrack-v0", duration=1.0)
    _, still = rollout(baseline, np.zeros((20, 7)))
    moved_now = np.abs(now[:, 6] - still[:, 6]) > 1e-9
    moved_late = np.abs(late[:, 6] - still[:, 6]) > 1e-9
    assert np.argmax(moved_now) == 0 and np.argmax(moved_late) == 3


def test_baxter_sensors_quantise_delay_and_add_seeded_noise():
    env = gym.make("BaxterTrack-v0", duration=1.0, actuation="baxter")
    torques = np.zeros((30, 7))
    seen, true_q = rollout(env, torques, seed=4)
    step = BAXTER.encoder_resolution_rad
    q = np.array([o["qpos"] for o in seen])
    np.testing.assert_allclose(q / step, np.round(q / step), atol=1e-6)
    # one step old and within half a quantisation step of the true position
    assert np.all(np.abs(q[2:] - true_q[:-1]) <= 0.5 * step + 1e-12)
    v = np.array([o["qvel"] for o in seen])
    again, _ = rollout(env, torques, seed=4)
    np.testing.assert_array_equal(v, np.array([o["qvel"] for o in again]))
    other, _ = rollout(env, torques, seed=5)
    assert not np.array_equal(v, np.array([o["qvel"] for o in other]))


def test_task_randomisation_does_not_depend_on_the_actuation():
    ideal = gym.make("BaxterTrack-v0", duration=1.0)
    baxter = gym.make("BaxterTrack-v0", duration=1.0, actuation="baxter")
    ideal.reset(seed=11)
    baxter.reset(seed=11)
    np.testing.assert_array_equal(ideal.unwrapped.true_qpos(), baxter.unwrapped.true_qpos())


def test_baxter_preset_sets_friction_and_gravity_compensation_error():
    env = gym.make("BaxterTrack-v0", duration=1.0, actuation="baxter").unwrapped
    dofs = env.handles.dof_adr
    np.testing.assert_allclose(env.model.dof_damping[dofs], BAXTER.viscous_friction)
    np.testing.assert_allclose(env.model.dof_frictionloss[dofs], BAXTER.coulomb_friction)
    assert env.config.gravity_compensation_scale == pytest.approx(0.95)
    # an explicit env argument wins over the preset
    explicit = gym.make("BaxterTrack-v0", duration=1.0, actuation="baxter", damping=2.0).unwrapped
    np.testing.assert_allclose(explicit.model.dof_damping[dofs], 2.0)


@pytest.mark.parametrize("env_id", ["BaxterTrack-v0", "BaxterPour-v0", "BaxterDraw-v0"])
def test_gymnasium_checker_passes_under_the_baxter_preset(env_id):
    env = gym.make(env_id, actuation="baxter")
    check_env(env.unwrapped, skip_render_check=True)


def test_a_bad_actuation_is_refused_when_the_env_is_made():
    with pytest.raises(ActuationError, match="unknown actuation 'realistic'"):
        gym.make("BaxterTrack-v0", actuation="realistic")


def test_tracking_results_say_which_actuation_and_gains_ran():
    from envs.evaluate import evaluate_tracking
    from envs.robot import baxter_gains

    baxter = evaluate_tracking("BaxterTrack-v0", "rbfnn", duration=0.2,
                               env_kwargs={"actuation": "baxter"}).summary()
    assert baxter["actuation"]["name"] == "baxter" and baxter["actuation"]["command_rate_hz"] == 500.0
    assert baxter["gains"]["k2"] != list(baxter_gains().k2)                  # designed, not the paper's
    assert max(baxter["gains"]["joint_scale"]) == 1.0
    ideal = evaluate_tracking("BaxterTrack-v0", "rbfnn", duration=0.2).summary()
    assert ideal["actuation"]["name"] == "ideal" and ideal["gains"]["k2"] == list(baxter_gains().k2)
    assert evaluate_tracking("BaxterTrack-v0", "computed-torque", duration=0.2).summary()["gains"] is None


def test_the_design_uses_the_environments_own_damping():
    from envs.robot import make_controller
    from envs.robot.baxter import BaxterConfig
    from envs.robot.controllers import actuation_arguments, baxter_designed_gains

    preset = baxter_designed_gains(**actuation_arguments(BAXTER)).gains
    same = make_controller("rbfnn", actuation=BAXTER, config=BaxterConfig(damping=BAXTER.viscous_friction))
    np.testing.assert_array_equal(same.k2, preset.k2)
    # gym.make(..., actuation="baxter", damping=2.0): the design follows the damping the env has
    other = make_controller("rbfnn", actuation=BAXTER, config=BaxterConfig(damping=2.0))
    assert not np.array_equal(other.k2, same.k2)


def test_only_a_sensing_actuation_observes_something_else_than_the_state():
    assert gym.make("BaxterTrack-v0", duration=1.0).unwrapped.observes_true_state
    lagged = gym.make("BaxterTrack-v0", duration=1.0, actuation={"torque_lag_s": 0.005}).unwrapped
    assert lagged.observes_true_state                       # a command path alone leaves the sensors exact
    obs, _ = lagged.reset(seed=0)
    obs, *_ = lagged.step(np.ones(7))
    np.testing.assert_array_equal(obs["qpos"], lagged.true_qpos())
    assert not gym.make("BaxterTrack-v0", duration=1.0, actuation="baxter").unwrapped.observes_true_state
