"""The agent-side wrappers (:mod:`envs.wrappers`) and ``render_quality`` (issue 14, item 7).

Fast: small episodes and tiny frames; the rendering tests skip only if no OpenGL context can be
made (run with ``MUJOCO_GL=egl`` on a machine without a display).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env

import envs
from envs.base import ActionError, RenderError
from envs.wrappers import FlatObservation, Float32Observation, NormalizedTorque

ENV_IDS = sorted(envs.ENVIRONMENTS)
FAST_KWARGS = {"BaxterTrack-v0": {"duration": 1.0}, "BaxterPour-v0": {"n_spheres": 4}}
EFFORT = np.array([50, 50, 50, 50, 15, 15, 15], dtype=float)


def make(env_id: str = "BaxterTrack-v0", **kwargs) -> gym.Env:
    return gym.make(f"envs:{env_id}", **{**FAST_KWARGS.get(env_id, {}), **kwargs})


@pytest.fixture(scope="module")
def track():
    env = make()
    yield env
    env.close()


def _stacks(env: gym.Env) -> dict[str, gym.Env]:
    return {"normalized": NormalizedTorque(env),
            "normalized64": NormalizedTorque(env, dtype="float64"),
            "float32": Float32Observation(NormalizedTorque(env)),
            "flat": FlatObservation(NormalizedTorque(env)),
            "flat32": FlatObservation(NormalizedTorque(env), dtype=np.float32)}


# ----------------------------------------------------------------------------- Gymnasium's checks
@pytest.mark.parametrize("kind", ["normalized", "normalized64", "float32", "flat", "flat32"])
def test_gymnasium_env_checker_passes_on_the_wrapped_env(track, kind):
    wrapped = _stacks(track)[kind]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")             # "the environment is wrapped" and the like
        check_env(wrapped, skip_render_check=True, skip_close_check=True)


def test_spec_recreates_the_wrapped_env_with_its_wrappers():
    wrapped = Float32Observation(FlatObservation(NormalizedTorque(make(), dtype="float64"), dtype="float32"))
    try:
        for spec in (wrapped.spec, EnvSpec.from_json(wrapped.spec.to_json())):
            remade = gym.make(spec)
            try:
                names = [w.name for w in spec.additional_wrappers]
                assert names[-3:] == ["NormalizedTorque", "FlatObservation", "Float32Observation"]
                assert isinstance(remade, Float32Observation)
                assert isinstance(remade.env, FlatObservation) and isinstance(remade.env.env, NormalizedTorque)
                assert remade.env.env.action_space.dtype == np.float64
                assert remade.observation_space == wrapped.observation_space
                assert remade.action_space == wrapped.action_space
                first, _ = wrapped.reset(seed=3)
                second, _ = remade.reset(seed=3)
                assert remade.unwrapped.episode_steps == wrapped.unwrapped.episode_steps    # duration=1.0 kept
                np.testing.assert_array_equal(first, second)
                action = np.full(7, 0.25)
                np.testing.assert_array_equal(wrapped.step(action)[0], remade.step(action)[0])
            finally:
                remade.close()
    finally:
        wrapped.close()


# ----------------------------------------------------------------------------- NormalizedTorque
def test_torque_is_the_action_times_the_effort_limits_bit_for_bit(track):
    wrapper = NormalizedTorque(track)
    rng = np.random.default_rng(0)
    for dtype in (np.float32, np.float64):
        action = rng.uniform(-1, 1, 7).astype(dtype)
        action[0], action[1] = 1.0, -1.0
        torque = wrapper.torque(action)
        assert torque.dtype == np.float64 and torque.shape == (7,)
        np.testing.assert_array_equal(torque, action.astype(np.float64) * EFFORT)
        assert not np.shares_memory(torque, action)
    np.testing.assert_array_equal(wrapper.torque([0.5] * 7), 0.5 * EFFORT)        # a list
    np.testing.assert_array_equal(wrapper.torque(np.ones(7, dtype=int)), EFFORT)  # integers


def test_out_of_range_actions_are_clipped(track):
    wrapper = NormalizedTorque(track)
    action = np.array([2.0, -3.0, 1.5, -1.0, 0.5, np.inf, -np.inf])
    expected = np.array([1.0, -1.0, 1.0, -1.0, 0.5, 1.0, -1.0]) * EFFORT
    for candidate in (action, action.astype(np.float32), action.tolist()):
        np.testing.assert_array_equal(wrapper.torque(candidate), expected)
    wrapper.reset(seed=0)
    wrapper.step(np.full(7, 5.0, dtype=np.float32))
    unwrapped = track.unwrapped
    np.testing.assert_array_equal(unwrapped.data.ctrl[unwrapped.handles.actuator_ids], EFFORT)


@pytest.mark.parametrize("where", [0, 3, 6])
def test_nan_is_passed_on_and_refused_by_the_env(track, where):
    wrapper = NormalizedTorque(track)
    for dtype in (np.float32, np.float64):
        action = np.zeros(7, dtype=dtype)
        action[where] = np.nan
        assert np.isnan(wrapper.torque(action)[where])
        action[(where + 1) % 7] = 3.0                   # the clipping path keeps NaN too
        assert np.isnan(wrapper.torque(action)[where])
        wrapper.reset(seed=0)
        with pytest.raises(ActionError, match="NaN"):
            wrapper.step(action)


def test_bad_actions_and_dtypes_raise_one_line_errors(track):
    wrapper = NormalizedTorque(track)
    with pytest.raises(ActionError, match=r"shape \(7,\), got \(6,\)"):
        wrapper.torque(np.zeros(6, dtype=np.float32))
    with pytest.raises(ActionError, match="numbers"):
        wrapper.torque(["a"] * 7)
    with pytest.raises(ValueError, match="dtype"):
        NormalizedTorque(track, dtype="int32")
    with pytest.raises(ValueError, match="dtype"):
        FlatObservation(track, dtype="not a dtype")


# ----------------------------------------------------------------------------- observations
def test_float32_observations_are_in_their_float32_spaces(track):
    stacks = _stacks(track)
    for wrapped in (stacks["float32"], stacks["flat32"]):
        for box in ([wrapped.observation_space] if isinstance(wrapped.observation_space, spaces.Box)
                    else wrapped.observation_space.spaces.values()):
            assert box.dtype == np.float32 and box.low.dtype == np.float32
        assert wrapped.action_space.dtype == np.float32
        obs, _ = wrapped.reset(seed=0)
        trace = [obs]
        for _ in range(5):
            trace.append(wrapped.step(wrapped.action_space.sample())[0])
        for obs in trace:
            assert wrapped.observation_space.contains(obs)
            for value in (obs.values() if isinstance(obs, dict) else [obs]):
                assert value.dtype == np.float32
    # same values as the float64 observation, rounded
    obs64, _ = track.reset(seed=5)
    obs32, _ = Float32Observation(track).reset(seed=5)
    assert list(obs32) == list(obs64)
    for key, value in obs64.items():
        np.testing.assert_array_equal(obs32[key], value.astype(np.float32))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_flat_observation_is_gymnasium_flatten_bit_for_bit(env_id):
    env = make(env_id)
    try:
        flat, flat32 = FlatObservation(env), FlatObservation(env, dtype="float32")
        reference = spaces.flatten_space(env.observation_space)
        assert flat.observation_space == reference
        assert flat.observation_space == gym.wrappers.FlattenObservation(env).observation_space
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(1)
        for _ in range(4):
            expected = spaces.flatten(env.observation_space, obs)
            vector = flat.observation(obs)
            assert vector.dtype == expected.dtype and vector.shape == reference.shape
            np.testing.assert_array_equal(vector, expected)
            np.testing.assert_array_equal(flat32.observation(obs), expected.astype(np.float32))
            obs = env.step(rng.uniform(-5, 5, 7))[0]
        # the order is the Dict space's (sorted) key order, not the observation's
        vector = flat.observation(obs)
        offsets = np.cumsum([0] + [space.shape[0] for space in env.observation_space.spaces.values()])
        for (key, _), start in zip(env.observation_space.spaces.items(), offsets, strict=False):
            np.testing.assert_array_equal(vector[start:start + obs[key].size], obs[key])
        assert list(env.observation_space.spaces)[:4] == ["q_ref", "qd_ref", "qdd_ref", "qpos"]
    finally:
        env.close()


class _OddSpaces(gym.Env):
    """A Dict observation with a (2, 3) Box, a Discrete and a nested Dict, for the general paths."""

    def __init__(self, nested: bool) -> None:
        entries = {"b": spaces.Box(-1.0, 1.0, (2, 3)), "a": spaces.Box(0.0, 5.0, (2,))}
        if nested:
            entries["c"] = spaces.Discrete(3)
            entries["d"] = spaces.Dict({"y": spaces.Box(-2.0, 2.0, (1,)), "x": spaces.Box(-2.0, 2.0, (2,))})
        self.observation_space = spaces.Dict(entries)
        self.action_space = spaces.Box(-1.0, 1.0, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.observation_space.seed(seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


@pytest.mark.parametrize("nested", [False, True])
def test_flat_and_float32_observations_of_other_spaces(nested):
    env = _OddSpaces(nested)
    flat, as32 = FlatObservation(env), Float32Observation(env) if not nested else None
    assert flat.observation_space == spaces.flatten_space(env.observation_space)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(flat.observation(obs), spaces.flatten(env.observation_space, obs))
        if as32 is not None:
            converted = as32.observation(obs)
            assert as32.observation_space.contains(converted)
            assert all(value.dtype == np.float32 for value in converted.values())
    if nested:
        with pytest.raises(ValueError, match="Box or a Dict of Boxes"):
            Float32Observation(env)


# ----------------------------------------------------------------------------- render_quality
def _render_or_skip(env: gym.Env) -> np.ndarray:
    try:
        return env.render()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")


def _vis(model: mujoco.MjModel) -> tuple:
    return (model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.shadowsize,
            model.vis.quality.offsamples)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_fast_quality_frames_and_a_lean_renderer(env_id):
    env = make(env_id, render_mode="rgb_array", render_size=(84, 84), render_quality="fast")
    try:
        env.reset(seed=0)
        before = _vis(env.unwrapped.model)
        frame = _render_or_skip(env)
        assert frame.shape == (84, 84, 3) and frame.dtype == np.uint8 and frame.std() > 5.0
        assert _vis(env.unwrapped.model) == before == (1280, 960, 4096, 4)     # restored
        renderer = env.unwrapped._renderer
        context = renderer._mjr_context
        assert (context.offWidth, context.offHeight, context.shadowSize, context.offSamples) == (84, 84, 0, 0)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            assert renderer.scene.flags[flag] == 0
        env.step(np.zeros(7))
        second = env.render()
        assert second.shape == (84, 84, 3) and not np.shares_memory(frame, second)
        env.close()
        assert env.unwrapped._renderer is None
        assert env.render().shape == (84, 84, 3)            # a new renderer after close
    finally:
        env.close()


def test_fast_quality_renders_frames_larger_than_the_models_buffer():
    env = make(render_mode="rgb_array", render_size=(970, 1290), render_quality="fast")
    try:
        env.reset(seed=0)
        assert _render_or_skip(env).shape == (970, 1290, 3)
    finally:
        env.close()


def test_full_quality_is_the_plain_mujoco_renderer_bit_for_bit():
    env = make(render_mode="rgb_array", render_size=(48, 64))            # render_quality="full"
    try:
        env.reset(seed=0)
        frame = _render_or_skip(env)
        unwrapped = env.unwrapped
        assert unwrapped._renderer._mjr_context.shadowSize == 4096
        with mujoco.Renderer(unwrapped.model, height=48, width=64) as renderer:
            renderer.update_scene(unwrapped.data, camera=unwrapped.task.camera)
            unwrapped.task.decorate_scene(renderer.scene)
            expected = renderer.render()
        np.testing.assert_array_equal(frame, expected)
    finally:
        env.close()


@pytest.mark.parametrize("bad", ["best", "FAST", None, 1])
def test_a_bad_render_quality_is_a_one_line_error(bad):
    """Refused when the environment is made (also without a render mode), in one line."""
    for render_mode in ("rgb_array", None):
        with pytest.raises(ValueError, match=r"^render_quality must be 'full' or 'fast', got ") as info:
            make(render_mode=render_mode, render_size=(24, 32), render_quality=bad)
        assert "\n" not in str(info.value)


def test_render_quality_changes_no_physics():
    """The same actions give the same states (``mj_step``'s results), bit for bit, rendered fast,
    full or not at all; making a renderer leaves the model's visual settings as they were."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-20, 20, (60, 7))
    runs = []
    for kwargs in ({}, {"render_mode": "rgb_array", "render_size": (24, 32), "render_quality": "fast"},
                   {"render_mode": "rgb_array", "render_size": (24, 32), "render_quality": "full"}):
        env = make(**kwargs)
        try:
            env.reset(seed=4)
            before = _vis(env.unwrapped.model)
            states = []
            for step, action in enumerate(actions):
                env.step(action)
                if kwargs and step in (0, 30):
                    _render_or_skip(env)
                data = env.unwrapped.data
                states.append(data.qpos.tobytes() + data.qvel.tobytes() + data.qacc.tobytes()
                              + data.actuator_force.tobytes())
            assert _vis(env.unwrapped.model) == before
            runs.append(states)
        finally:
            env.close()
    assert runs[0] == runs[1] == runs[2]
