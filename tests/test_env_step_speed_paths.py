"""The fast paths of ``BaxterEnv.step`` (issue 13, item 6) change nothing but speed.

``step`` skips work the slow, general code did on every step: it checks a usual action with
one norm, skips the base task's empty hooks, compares MuJoCo's instability counters with one
NumPy call, copies the reference and the time with one row copy, writes the command through a
memoryview and recognises MuJoCo's instability messages by the calling frame. Each test below
pins one of them to what the general code gives: the trajectory to a bare MuJoCo recomputation
(bit for bit), the observation's contents and ownership, the action checks, the instability
report, the task's hooks, and deep copies.
"""

from __future__ import annotations

import copy
import threading

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import envs
import envs.base as env_base
from envs.base import ActionError, BaxterEnv
from envs.reference import JointReference
from envs.tasks.base import Task
from envs.tasks.track import TrackTask

ENV_KWARGS = {"BaxterTrack-v0": {"duration": 0.2}, "BaxterPour-v0": {"n_spheres": 4}, "BaxterDraw-v0": {}}


def make(env_id: str = "BaxterTrack-v0", **kwargs) -> BaxterEnv:
    return gym.make(f"envs:{env_id}", **{**ENV_KWARGS[env_id], **kwargs}).unwrapped


class _PlainTrack(TrackTask):
    """The circle with the base Task's reward hooks (none): the env's plain-task fast path."""

    reward = Task.reward
    success = Task.success


def make_plain(duration: float = 0.1) -> BaxterEnv:
    """A BaxterEnv on :class:`_PlainTrack` (reward 0, info {})."""
    return BaxterEnv(_PlainTrack(duration))


def _actions(effort: np.ndarray) -> list:
    """A fixed sequence (N·m) through every path of the action checks: float64 arrays (random,
    strided, reversed), a list, float32 and int arrays, and finite values from MuJoCo-clamped
    (1e6) over element-checked but not clipped (6e8) to clipped (1e200, -1.7e308)."""
    rng = np.random.default_rng(42)
    random = rng.uniform(-1.2, 1.2, (40, 7)) * effort
    out: list = list(random[:10])
    out += [np.repeat(random[10], 2)[::2], random[11][::-1], random[12].tolist(),
            random[13].astype(np.float32), np.arange(-3, 4)]
    out += [np.full(7, 1e6), np.full(7, -6e8), np.full(7, 1e200), np.full(7, -1.7e308), np.zeros(7)]
    return out + list(random[14:])


def _as_bare_command(action, effort: np.ndarray) -> np.ndarray:
    """What the documented action rules put into data.ctrl: float64, clipped to the effort
    limits only where a value is beyond 1e9 N·m (MuJoCo clamps the rest itself)."""
    torque = np.asarray(action, dtype=np.float64)
    if np.max(np.abs(torque)) > 1e9:
        torque = np.clip(torque, -effort, effort)
    return torque


@pytest.mark.parametrize("env_id", sorted(envs.ENVIRONMENTS))
def test_a_fixed_torque_sequence_is_bare_mujoco_bit_for_bit(env_id):
    env = make(env_id)
    obs, _ = env.reset(seed=3)
    model, effort = env.model, env.action_space.high
    bare = mujoco.MjData(model)
    mujoco.mj_copyData(bare, model, env.data)                     # the reset state
    ids = env.handles.actuator_ids
    for k, action in enumerate(_actions(effort), start=1):
        obs, reward, terminated, truncated, info = env.step(action)
        bare.ctrl[ids] = _as_bare_command(action, effort)
        mujoco.mj_step(model, bare)
        for name in ("qpos", "qvel", "qacc", "ctrl", "act"):
            assert getattr(env.data, name).tobytes() == getattr(bare, name).tobytes(), (k, name)
        assert env.data.time == bare.time
        assert obs["qpos"].tobytes() == bare.qpos[env.handles.qpos_adr].tobytes()
        assert obs["qvel"].tobytes() == bare.qvel[env.handles.dof_adr].tobytes()
        assert obs["time"][0] == k * env.control_dt                 # the general code's float
        assert obs["q_ref"].tobytes() == env.reference.q[k].tobytes()
        assert obs["qd_ref"].tobytes() == env.reference.qd[k].tobytes()
        assert obs["qdd_ref"].tobytes() == env.reference.qdd[k].tobytes()
        assert not terminated and "unstable" not in info and np.isfinite(reward)
    assert env.data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)].number == 0
    np.testing.assert_array_equal(obs["task"], env.task.observation(env.physics))


def test_the_base_task_observation_entries_are_new_writable_arrays_sharing_nothing():
    env = make_plain()
    assert env._plain_task                                          # the fast path is under test
    previous, _ = env.reset(seed=0)
    reference_q = env.reference.q.copy()
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(7))
        assert reward == 0.0 and terminated is False and info == {}
        values = list(obs.values()) + list(previous.values())
        for i, a in enumerate(values):
            assert type(a) is np.ndarray and a.dtype == np.float64 and a.flags.writeable
            for b in values[i + 1:]:
                assert not np.shares_memory(a, b)
        assert env.observation_space.contains(obs)
        for value in obs.values():                                  # the caller's to change
            value[...] = 1e3
        previous = obs
    np.testing.assert_array_equal(env.reference.q, reference_q)
    obs, _, _, _, info = env.step(np.zeros(7))
    assert obs["time"][0] == 6 * env.control_dt and obs["qpos"][0] != 1e3 and obs["task"][0] != 1e3
    assert info is not env.step(np.zeros(7))[4]                      # a new info dict every step


def test_a_reference_changed_in_place_or_replaced_is_what_the_next_steps_observe():
    env = make()
    env.reset(seed=0)
    env.reference.q[2] += 0.25                                      # in place: observed
    env.step(np.zeros(7))
    obs, *_ = env.step(np.zeros(7))
    np.testing.assert_array_equal(obs["q_ref"], env.reference.q[2])
    n = env.episode_steps
    q = np.tile(np.linspace(-0.1, 0.1, 7), (n + 1, 1))
    env.reference = JointReference(q, np.ones_like(q), np.full_like(q, 2.0), env.control_dt)   # replaced
    obs, *_ = env.step(np.zeros(7))
    np.testing.assert_array_equal(obs["q_ref"], q[3])
    np.testing.assert_array_equal(obs["qd_ref"], np.ones(7))
    np.testing.assert_array_equal(obs["qdd_ref"], np.full(7, 2.0))
    assert obs["time"][0] == 3 * env.control_dt
    while env.time <= n * env.control_dt:                           # past the end: held, at rest
        obs, *_ = env.step(np.zeros(7))
    np.testing.assert_array_equal(obs["q_ref"], q[-1])
    assert not obs["qd_ref"].any() and not obs["qdd_ref"].any()


@pytest.mark.parametrize(("action", "message"), [
    (np.zeros((7, 1)), "action must have shape (7,) (N·m), got (7, 1)"),
    (np.zeros((1, 7)), "action must have shape (7,) (N·m), got (1, 7)"),
    (np.float64(1.0), "action must have shape (7,) (N·m), got ()"),
    (np.full(6, np.nan), "action must have shape (7,) (N·m), got (6,)"),     # the shape first
    (np.zeros(8), "action must have shape (7,) (N·m), got (8,)"),
    (np.array([0, 0, 0, np.nan, 0, 0, 0], dtype=np.float32), "action contains NaN or inf"),
    ([0.0] * 6 + [float("inf")], "action contains NaN or inf"),
    (np.array([1e308, 1e308, 0, 0, 0, 0, np.nan]), "action contains NaN or inf"),
])
def test_a_refused_action_changes_nothing(action, message):
    env = make()
    env.reset(seed=0)
    env.step(np.ones(7))
    before = (env.data.qpos.tobytes(), env.data.qvel.tobytes(), env.data.ctrl.tobytes(), env.time)
    with pytest.raises(ActionError) as info:
        env.step(action)
    assert str(info.value) == message
    assert before == (env.data.qpos.tobytes(), env.data.qvel.tobytes(), env.data.ctrl.tobytes(), env.time)


def test_only_actions_beyond_1e9_are_clipped_before_mujoco():
    env = make()
    env.reset(seed=0)
    ids, high = env.handles.actuator_ids, env.action_space.high
    env.step(np.full(7, 9e8))                                       # MuJoCo clamps it itself
    np.testing.assert_array_equal(env.data.ctrl[ids], np.full(7, 9e8))
    np.testing.assert_allclose(env.data.actuator_force[ids], high)
    env.step(np.full(7, -2e9))                                      # clipped here
    np.testing.assert_array_equal(env.data.ctrl[ids], -high)


def _kick(env) -> None:
    """Corrupt the state as a blow-up would: MuJoCo resets it at the next mj_step."""
    env.data.qvel[env.handles.dof_adr[0]] = np.nan


def test_an_instability_is_reported_at_its_step_and_every_later_one():
    env = make(duration=1.0)
    env.reset(seed=0)
    for _ in range(49):
        _, _, terminated, _, info = env.step(np.zeros(7))
        assert not terminated and "unstable" not in info
    _kick(env)
    _, _, terminated, _, info = env.step(np.zeros(7))
    assert terminated and info["unstable"] == env.unstable_
    assert info["unstable"].startswith("the simulation became unstable at t = 0.050 s (MuJoCo: ")
    if mujoco.get_mju_user_warning() is env_base._on_mujoco_warning:
        assert "(MuJoCo: Nan, Inf or huge value in QVEL at DOF 0" in info["unstable"]
    for k in (51, 52):                                              # still void, as before
        _, _, terminated, _, info = env.step(np.zeros(7))
        assert terminated and info["unstable"] == (f"the simulation became unstable at t = 0.0{k} s (MuJoCo: "
                                                   "NaN, inf or huge state); no result of this episode is valid")
    env.reset(seed=0)
    assert env.unstable_ is None
    _kick(env)                                                      # at the very first step
    _, _, terminated, _, info = env.step(np.zeros(7))
    assert terminated and "unstable at t = 0.001 s" in info["unstable"]


def test_a_blow_up_outside_step_is_printed_and_then_reported_by_step(capfd):
    env = make(duration=1.0)
    env.reset(seed=0)
    env.step(np.zeros(7))
    capfd.readouterr()
    _kick(env)
    mujoco.mj_step(env.model, env.data)                             # someone else's mj_step
    _, _, terminated, _, info = env.step(np.zeros(7))
    assert terminated and "(MuJoCo: NaN, inf or huge state)" in info["unstable"]
    if mujoco.get_mju_user_warning() is env_base._on_mujoco_warning:
        err = capfd.readouterr().err
        assert err.startswith("MuJoCo warning: Nan, Inf or huge value in QVEL") and err.count("\n") == 1


def test_an_instability_inside_step_is_kept_for_info_on_any_thread(capfd):
    if mujoco.get_mju_user_warning() is not env_base._on_mujoco_warning:
        pytest.skip("another MuJoCo warning handler is installed")
    results: list[dict] = []

    def run() -> None:
        env = make(duration=1.0)
        env.reset(seed=0)
        env.step(np.zeros(7))
        _kick(env)
        results.append(env.step(np.zeros(7))[4])

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    assert "(MuJoCo: Nan, Inf or huge value in QVEL at DOF 0" in results[0]["unstable"]
    assert "MuJoCo warning" not in capfd.readouterr().err
    assert env_base._MUJOCO_WARNINGS.messages == []                  # this thread heard nothing


class _HookedTask(TrackTask):
    """A track task that overrides every per-step hook and records the calls."""

    def __init__(self) -> None:
        super().__init__(0.1)
        self.calls: list[tuple[str, float | None]] = []

    def after_step(self, physics, time):
        self.calls.append(("after_step", time))

    def reward(self, physics):
        self.calls.append(("reward", None))
        return 2.5, {"r": 2.5}

    def success(self, physics):
        return False

    def terminated(self, physics):
        self.calls.append(("terminated", None))
        return len(self.calls) >= 12

    def observation(self, physics):
        return physics.data.site_xpos[physics.handles.tool_site_id] + 1.0


def test_a_task_s_own_hooks_are_called_every_step_in_order():
    task = _HookedTask()
    env = BaxterEnv(task)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["task"], env.data.site_xpos[env.handles.tool_site_id] + 1.0)
    task.calls.clear()
    obs, reward, terminated, _, info = env.step(np.zeros(7))
    assert task.calls == [("after_step", env.control_dt), ("reward", None), ("terminated", None)]
    assert reward == 2.5 and info == {"r": 2.5, "is_success": False} and not terminated
    for _ in range(3):
        *_, terminated, _, _ = env.step(np.zeros(7))
    assert terminated and task.calls[-2] == ("reward", None)


def test_hooks_set_on_the_task_instance_count_from_the_next_reset():
    env = make_plain()
    env.reset(seed=0)
    assert env.step(np.zeros(7))[1] == 0.0
    env.task.reward = lambda physics: (1.0, {"x": 1.0})
    env.task.observation = lambda physics: np.full(3, 7.0)
    env.reset(seed=0)
    obs, reward, _, _, info = env.step(np.zeros(7))
    assert reward == 1.0 and info == {"x": 1.0, "is_success": False} and np.all(obs["task"] == 7.0)


def test_a_deep_copy_steps_its_own_data_like_the_original():
    env = make()
    env.reset(seed=1)
    for _ in range(3):
        env.step(np.full(7, 0.5))
    twin = copy.deepcopy(env)
    assert twin.data is not env.data
    for action in (np.full(7, 2.0), np.linspace(-1, 1, 7)):
        ours, theirs = env.step(action)[0], twin.step(action)[0]
        for key in ours:
            assert ours[key].tobytes() == theirs[key].tobytes(), key
    assert twin.data.ctrl.tobytes() == env.data.ctrl.tobytes() and twin.data.ctrl.any()
    twin.step(np.full(7, 3.0))
    assert twin.data.qpos.tobytes() != env.data.qpos.tobytes()
