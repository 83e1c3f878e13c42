"""``envs.suite``: the three tasks as dm_env environments built with dm_control.

dm_env's own contract tests (``dm_env.test_utils.EnvironmentTestMixin``) run on every task,
plus: seeding (the same seed gives the same episodes), the episode's end at the Gymnasium
environment's step count, the same trajectory as the Gymnasium environment bit for bit, the
specs, the errors. Episodes are short (tens of 10 ms control steps).
"""

from __future__ import annotations

import subprocess
import sys
import unittest

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import specs, test_utils

from dmp_pipeline.errors import InvalidInputError
from envs import suite
from envs.base import ActionError
from envs.draw import BaxterDrawEnv
from envs.pour import BaxterPourEnv
from envs.track import BaxterTrackEnv

#: Short episodes of 10 ms control steps: track 5 steps, pour 45, draw 80.
SHORT = {
    "track": {"duration": 0.05, "control_timestep": 0.01},
    "pour": {"duration": 0.1, "settle_time": 0.05, "control_timestep": 0.01},
    "draw": {"duration": 0.1, "control_timestep": 0.01},
}
GYM = {"track": BaxterTrackEnv, "pour": BaxterPourEnv, "draw": BaxterDrawEnv}
KEYS = ("qpos", "qvel", "q_ref", "qd_ref", "qdd_ref", "time", "task")


def _run(env: control.Environment, actions) -> list[dm_env.TimeStep]:
    """reset, then a step per action until the episode's LAST step."""
    steps = [env.reset()]
    for action in actions:
        steps.append(env.step(action))
        if steps[-1].last():
            break
    return steps


# ----------------------------------------------------------------------------- dm_env's contract
class _Contract(test_utils.EnvironmentTestMixin):
    """dm_env's tests on a short episode; the action sequence covers two whole episodes."""

    task_name = ""

    def make_object_under_test(self):
        return suite.load(self.task_name, task_kwargs=SHORT[self.task_name], seed=0)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        n_steps = self.environment.task.gym_env.max_episode_steps
        for _ in range(2 * n_steps + 2):
            yield rng.uniform(spec.minimum, spec.maximum) * 0.3

    def test_longer_action_sequence_reaches_last(self):
        self.environment.reset()
        kinds = [self.environment.step(a).step_type for a in self.make_action_sequence()]
        self.assertIn(dm_env.StepType.LAST, kinds)
        self.assertIs(kinds[kinds.index(dm_env.StepType.LAST) + 1], dm_env.StepType.FIRST)


class TrackContractTest(_Contract, unittest.TestCase):
    task_name = "track"


class PourContractTest(_Contract, unittest.TestCase):
    task_name = "pour"


class DrawContractTest(_Contract, unittest.TestCase):
    task_name = "draw"


# ----------------------------------------------------------------------------- suite API
def test_tasks_and_all_tasks_name_the_three_tasks():
    assert suite.TASKS == ("track", "pour", "draw")
    assert suite.ALL_TASKS == (("baxter", "track"), ("baxter", "pour"), ("baxter", "draw"))


@pytest.mark.parametrize("name", ["walker", "", None, "Track"])
def test_unknown_task_is_a_one_line_error_naming_the_choices(name):
    with pytest.raises(InvalidInputError) as caught:
        suite.load(name)
    message = str(caught.value)
    assert isinstance(caught.value, ValueError) and "\n" not in message
    assert "unknown task" in message and "track, pour, draw" in message


@pytest.mark.parametrize("kwargs", [
    {"environment_kwargs": {"n_sub_steps": 3}},
    {"environment_kwargs": {"control_timestep": 0.01}, "task_kwargs": {"control_timestep": 0.01}},
    {"task_kwargs": {"random": 1}, "seed": 1},
    {"seed": -1},
    {"seed": 1.5},
    {"task_kwargs": [("duration", 1.0)]},
])
def test_bad_load_arguments_raise_invalid_input(kwargs):
    with pytest.raises(InvalidInputError):
        suite.load("track", **kwargs)


def test_bad_task_kwargs_are_the_gym_envs_errors():
    with pytest.raises(InvalidInputError, match="control_timestep"):
        suite.load("track", task_kwargs={"control_timestep": 0.0015})
    with pytest.raises(TypeError):
        suite.load("track", task_kwargs={"no_such_argument": 1})


@pytest.mark.parametrize("name", suite.TASKS)
def test_specs_match_the_gym_spaces(name):
    env = suite.load(name, task_kwargs=SHORT[name])
    gym_env = env.task.gym_env
    assert isinstance(env, control.Environment) and isinstance(env.physics, suite.BaxterPhysics)
    assert env.physics.model.ptr is gym_env.model and env.physics.data.ptr is gym_env.data
    action = env.action_spec()
    assert isinstance(action, specs.BoundedArray) and action.name == "torque"
    assert action.shape == (7,) and action.dtype == np.float64
    np.testing.assert_array_equal(action.minimum, gym_env.action_space.low)
    np.testing.assert_array_equal(action.maximum, gym_env.action_space.high)
    observation = env.observation_spec()
    assert list(observation) == list(KEYS)
    for key, spec in observation.items():
        box = gym_env.observation_space[key]
        assert spec.shape == box.shape and spec.dtype == np.float64 and spec.name == key
        if np.isfinite(box.low).any() or np.isfinite(box.high).any():
            assert isinstance(spec, specs.BoundedArray)
            np.testing.assert_array_equal(spec.minimum, box.low)
            np.testing.assert_array_equal(spec.maximum, box.high)
        else:
            assert type(spec) is specs.Array
    first = env.reset().observation
    assert list(first) == list(KEYS) and all(v.dtype == np.float64 for v in first.values())
    assert env.control_timestep() == pytest.approx(0.01)


def test_flat_observation_and_an_explicit_control_timestep():
    env = suite.load("track", task_kwargs={"duration": 0.05},
                     environment_kwargs={"flat_observation": True, "control_timestep": 0.005})
    assert env.control_timestep() == pytest.approx(0.005)
    flat = env.reset().observation[control.FLAT_OBSERVATION_KEY]
    assert flat.shape == (5 * 7 + 1 + 3,)
    steps = _run(env, [np.zeros(7)] * 20)
    assert steps[-1].last() and len(steps) - 1 == 10


def test_a_bad_action_raises_the_envs_action_error():
    env = suite.load("track", task_kwargs=SHORT["track"], seed=0)
    env.reset()
    for action in (np.zeros(6), [np.nan] * 7, "torque"):
        with pytest.raises(ActionError):
            env.step(action)
    assert env.step(np.zeros(7)).mid()              # a good action after the bad ones


# ----------------------------------------------------------------------------- seeding
@pytest.mark.parametrize("name", suite.TASKS)
def test_the_same_seed_gives_the_same_episodes(name):
    actions = [np.full(7, 0.5 * k) for k in range(4)]

    def episodes(**seeding):
        env = suite.load(name, task_kwargs={**SHORT[name], **seeding.pop("task_kwargs", {})}, **seeding)
        return [[(s.observation, s.reward) for s in _run(env, actions)] for _ in range(2)]

    first, again, as_random = episodes(seed=7), episodes(seed=7), episodes(task_kwargs={"random": 7})
    for other in (again, as_random):
        for episode, episode_again in zip(first, other, strict=True):
            for (obs, reward), (obs_again, reward_again) in zip(episode, episode_again, strict=True):
                assert reward == reward_again
                for key in KEYS:
                    np.testing.assert_array_equal(obs[key], obs_again[key])
    # the two episodes of one environment start differently, as do those of another seed
    assert not np.array_equal(first[0][0][0]["qpos"], first[1][0][0]["qpos"])
    assert not np.array_equal(first[0][0][0]["qpos"], episodes(seed=8)[0][0][0]["qpos"])


def test_a_random_state_seeds_like_dm_controls_suite():
    a = suite.load("track", task_kwargs={**SHORT["track"], "random": np.random.RandomState(3)})
    b = suite.load("track", task_kwargs=SHORT["track"], seed=3)
    np.testing.assert_array_equal(a.reset().observation["qpos"], b.reset().observation["qpos"])
    assert a.task.episode_seed == b.task.episode_seed is not None


# ----------------------------------------------------------------------------- episode end
@pytest.mark.parametrize(("name", "kwargs", "n_steps"), [
    ("track", SHORT["track"], 5),
    ("track", {"duration": 0.055, "control_timestep": 0.01}, 6),     # last step 5 ms, as in gym
    ("track", {"duration": 0.02}, 20),                                 # 1 ms control steps
    ("pour", SHORT["pour"], 45),
    ("draw", SHORT["draw"], 80),
])
def test_the_episode_ends_with_last_at_the_gym_envs_step_count(name, kwargs, n_steps):
    env = suite.load(name, task_kwargs=kwargs, seed=1)
    gym_env = env.task.gym_env
    assert gym_env.max_episode_steps == n_steps
    for _ in range(2):
        steps = _run(env, [np.zeros(7)] * (n_steps + 5))
        kinds = [s.step_type for s in steps]
        assert kinds == [dm_env.StepType.FIRST] + [dm_env.StepType.MID] * (n_steps - 1) + [dm_env.StepType.LAST]
        assert steps[-1].discount == 1.0                    # a time limit, not a termination
        assert all(s.discount == 1.0 for s in steps[1:-1])
        assert all(isinstance(s.reward, float) and np.isfinite(s.reward) for s in steps[1:])
        assert round(env.physics.time() / 0.001) == gym_env.episode_steps
        assert steps[-1].observation["time"][0] == pytest.approx(gym_env.episode_steps * 0.001)
        assert set(gym_env.task.info(gym_env.physics)) <= set(env.task.last_info)
    assert env.step(np.zeros(7)).first()


def test_a_time_limit_of_environment_kwargs_wins():
    env = suite.load("track", task_kwargs=SHORT["track"], environment_kwargs={"time_limit": 0.03})
    assert len(_run(env, [np.zeros(7)] * 10)) - 1 == 3


def test_an_unstable_simulation_ends_the_episode_with_discount_zero():
    env = suite.load("track", task_kwargs=SHORT["track"], seed=0)
    env.reset()
    env.physics.data.qvel[:] = 1e20                 # MuJoCo finds a huge velocity and resets
    step = env.step(np.zeros(7))                    # no PhysicsError: the episode ends
    assert step.last() and step.discount == 0.0
    assert "unstable" in env.task.last_info and "MuJoCo" in env.task.last_info["unstable"]
    assert env.step(np.zeros(7)).first()
    assert env.step(np.zeros(7)).mid()


# ----------------------------------------------------------------------------- same as gym
@pytest.mark.parametrize(("name", "kwargs"), [
    ("track", SHORT["track"]),
    ("track", {"duration": 0.055, "control_timestep": 0.01, "actuation": "baxter"}),
    ("pour", SHORT["pour"]),
    ("draw", SHORT["draw"]),
    ("draw", {**SHORT["draw"], "actuation": "baxter"}),
])
def test_the_trajectory_is_the_gym_envs_bit_for_bit(name, kwargs):
    env = suite.load(name, task_kwargs=kwargs, seed=11)
    for _ in range(2):                               # two episodes: the seed stream goes on
        steps = [env.reset()]
        gym_env = GYM[name](**kwargs)
        gym_obs, gym_info = gym_env.reset(seed=env.task.episode_seed)
        qpos, gym_qpos = [env.physics.data.qpos.copy()], [gym_env.data.qpos.copy()]
        rewards, gym_rewards = [], []
        done = False
        while not done:
            steps.append(env.step(np.zeros(7)))
            obs, reward, terminated, truncated, gym_info = gym_env.step(np.zeros(7))
            done = terminated or truncated
            assert steps[-1].last() == done
            qpos.append(env.physics.data.qpos.copy())
            gym_qpos.append(gym_env.data.qpos.copy())
            rewards.append(steps[-1].reward)
            gym_rewards.append(reward)
            for key in KEYS:
                np.testing.assert_array_equal(steps[-1].observation[key], obs[key])
        np.testing.assert_array_equal(np.array(qpos), np.array(gym_qpos))      # every body, bit for bit
        assert rewards == gym_rewards
        for key, value in gym_info.items():           # the step's terms and the episode's summary
            np.testing.assert_array_equal(np.asarray(env.task.last_info[key]), np.asarray(value), err_msg=key)


# ----------------------------------------------------------------------------- imports
def test_importing_envs_does_not_import_dm_control():
    code = ("import sys, envs; assert 'dm_control' not in sys.modules and 'envs.suite' not in sys.modules; "
            "from envs import suite; assert 'dm_control' in sys.modules and callable(suite.load)")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
