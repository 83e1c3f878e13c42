"""Contract tests run over every registered Baxter environment (Gymnasium API, determinism, options)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from dmp_pipeline import Trajectory
from envs.base import OptionError
from envs.wrappers import NormalizedTorque

ENV_IDS = sorted(envs.ENVIRONMENTS)
FAST_KWARGS = {"BaxterTrack-v0": {"duration": 1.0}, "BaxterPour-v0": {"n_spheres": 4}}


def make(env_id: str, **kwargs) -> gym.Env:
    return gym.make(f"envs:{env_id}", **{**FAST_KWARGS.get(env_id, {}), **kwargs})


@pytest.fixture(scope="module", params=ENV_IDS)
def env(request):
    environment = make(request.param)
    yield environment
    environment.close()


def test_all_three_paper_tasks_are_registered():
    assert {"BaxterTrack-v0", "BaxterPour-v0", "BaxterDraw-v0"} <= set(ENV_IDS)
    for env_id in ENV_IDS:
        assert env_id in gym.registry


def test_gymnasium_env_checker_passes(env):
    check_env(env.unwrapped, skip_render_check=True)


def test_spaces_are_the_documented_ones(env):
    unwrapped = env.unwrapped
    effort = np.array([50, 50, 50, 50, 15, 15, 15], dtype=float)
    np.testing.assert_allclose(unwrapped.action_space.high, effort)
    np.testing.assert_allclose(unwrapped.action_space.low, -effort)
    keys = {"qpos", "qvel", "q_ref", "qd_ref", "qdd_ref", "time", "task"}
    assert set(unwrapped.observation_space.spaces) == keys


def test_same_seed_same_episode_and_no_shared_memory(env):
    rng = np.random.default_rng(0)
    actions = rng.uniform(-5, 5, (30, 7))
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=7)
        trace = [obs]
        for action in actions:
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.isfinite(reward)
            trace.append(obs)
        runs.append(trace)
    for first, second in zip(*runs, strict=True):
        for key in first:
            np.testing.assert_array_equal(first[key], second[key])
    for previous, current in zip(runs[0][:-1], runs[0][1:], strict=True):
        for key in current:
            assert not np.shares_memory(previous[key], current[key]), key
            assert np.all(np.isfinite(current[key])), key


def test_different_seeds_differ(env):
    first, _ = env.reset(seed=1)
    second, _ = env.reset(seed=2)
    assert not np.array_equal(first["qpos"], second["qpos"])


def test_reference_at_reset_matches_the_start_of_the_reference(env):
    obs, _ = env.reset(seed=0)
    assert obs["time"][0] == 0.0
    assert np.max(np.abs(obs["qpos"] - obs["q_ref"])) <= 1e-3 + 1e-12


def test_actions_are_clipped_and_bad_actions_refused(env):
    env.reset(seed=0)
    env.step(np.full(7, 1e6))
    unwrapped = env.unwrapped
    applied = unwrapped.data.actuator_force[unwrapped.handles.actuator_ids]
    np.testing.assert_allclose(applied, unwrapped.action_space.high)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6))


def test_payload_is_not_observable(env):
    light, _ = env.reset(seed=3, options={"payload_mass": 0.0})
    heavy, _ = env.reset(seed=3, options={"payload_mass": 2.0})
    for key in light:
        np.testing.assert_array_equal(light[key], heavy[key])
    assert env.unwrapped.physics.payload_mass == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"payload": 1.0}, "unknown reset option"),
        ({"payload_mass": -0.5}, "payload_mass"),
        ({"payload_mass": float("nan")}, "payload_mass"),
        ({"initial_qpos": np.zeros(6)}, "initial_qpos"),
        ({"initial_qpos": np.full(7, 3.0)}, "outside its joint limits"),
        ({"reference": (np.linspace(0, 1, 5), np.zeros((5, 6)), np.zeros((5, 6)), np.zeros((5, 6)))},
         "reference"),
        ({"reference": "circle"}, "reference"),
    ],
)
def test_bad_options_raise_a_clear_error(env, options, message):
    with pytest.raises(OptionError, match=message):
        env.reset(seed=0, options=options)


def test_reference_option_is_tracked_and_held_after_its_end(env):
    t = np.linspace(0.0, 0.05, 51)
    q0 = env.unwrapped.handles.joint_limits.mean(axis=1) * 0.1
    q = q0 + np.outer(t, np.full(7, 0.1))
    reference = Trajectory(t, q, np.full_like(q, 0.1), np.zeros_like(q))
    obs, _ = env.reset(seed=0, options={"reference": reference})
    np.testing.assert_allclose(obs["q_ref"], q0)
    for _ in range(60):
        obs, _, terminated, truncated, _ = env.step(np.zeros(7))
        if terminated or truncated:
            break
    np.testing.assert_allclose(obs["q_ref"], q[-1], atol=1e-12)


def test_flatten_and_normalized_wrappers(env):
    flat = gym.wrappers.FlattenObservation(NormalizedTorque(env))
    obs, _ = flat.reset(seed=0)
    assert isinstance(flat.observation_space, gym.spaces.Box)
    assert flat.observation_space.contains(obs.astype(flat.observation_space.dtype))
    np.testing.assert_allclose(flat.action_space.high, 1.0)
    np.testing.assert_allclose(NormalizedTorque(env).torque(np.ones(7)), env.unwrapped.action_space.high)
    flat.step(np.ones(7, dtype=np.float32))


def test_rgb_array_rendering_shows_the_scene():
    renderable = make(ENV_IDS[0], render_mode="rgb_array", render_size=(120, 160))
    renderable.reset(seed=0)
    image = renderable.render()
    renderable.close()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5.0


def test_async_vector_env_steps():
    vector = gym.make_vec(f"envs:{ENV_IDS[0]}", num_envs=2, vectorization_mode="async",
                          **FAST_KWARGS.get(ENV_IDS[0], {}))
    try:
        obs, _ = vector.reset(seed=0)
        assert obs["qpos"].shape == (2, 7)
        obs, reward, terminated, truncated, _ = vector.step(np.zeros((2, 7)))
        assert reward.shape == (2,) and np.all(np.isfinite(obs["qvel"]))
    finally:
        vector.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_cached_default_reference_is_read_only_and_envs_share_nothing_writeable(env_id):
    """The solved default reference is cached (per kinematic model, or per duration for the pour)
    and shared by every env; its arrays are read-only, and each env resamples its own copy."""
    first, second = make(env_id), make(env_id)
    try:
        shared = [e.unwrapped.task.default_reference(e.unwrapped.physics) for e in (first, second)]
        assert shared[0] is shared[1]
        for name in ("t", "q", "qd", "qdd"):
            array = getattr(shared[0], name)
            assert not array.flags.writeable, name
            with pytest.raises(ValueError, match="read-only"):
                array[0] = 1.0
        for e in (first, second):
            e.reset(seed=0)
        reachable = [[getattr(shared[i], n) for n in ("t", "q", "qd", "qdd")]
                     + [e.unwrapped.reference.q, e.unwrapped.reference.qd, e.unwrapped.reference.qdd]
                     for i, e in enumerate((first, second))]
        for a in reachable[0]:
            for b in reachable[1]:
                if np.shares_memory(a, b):
                    assert not a.flags.writeable and not b.flags.writeable
        before = second.unwrapped.reference.q.copy()
        first.unwrapped.reference.q[:] += 1.0
        np.testing.assert_array_equal(second.unwrapped.reference.q, before)
    finally:
        first.close()
        second.close()


def test_reference_cache_keys_on_kinematics_and_arguments_and_is_bounded():
    from envs.tasks.base import ReferenceCache, kinematic_key

    calls = []

    def build(model, duration):
        calls.append(duration)
        t = np.linspace(0.0, duration, 3)
        return Trajectory(t, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((3, 7)))

    cache = ReferenceCache(build, maxsize=2)
    env = make("BaxterTrack-v0")
    try:
        model = env.unwrapped.physics.model
        assert cache(model, 1.0) is cache(model, 1.0) and calls == [1.0]
        cache(model, 2.0)
        cache(model, 3.0)                       # evicts 1.0, the least recently used
        cache(model, 1.0)
        assert calls == [1.0, 2.0, 3.0, 1.0]
        key = kinematic_key(model)
        model.body_pos[1, 0] += 0.01            # other kinematics: another key, another reference
        try:
            assert kinematic_key(model) != key
            cache(model, 1.0)
            assert calls[-1] == 1.0 and len(calls) == 5
        finally:
            model.body_pos[1, 0] -= 0.01
    finally:
        env.close()
