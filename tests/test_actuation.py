"""The actuation model (envs.robot.actuation): command path, state path, presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.robot.actuation import (
    BAXTER,
    IDEAL,
    Actuation,
    ActuationError,
    ActuationModel,
    resolve_actuation,
)

DT = 0.001


def run_commands(actuation: Actuation, actions: np.ndarray) -> np.ndarray:
    model = ActuationModel(actuation, DT, n=actions.shape[1])
    model.reset(np.zeros(actions.shape[1]), np.zeros(actions.shape[1]), np.random.default_rng(0))
    return np.array([model.command(a).copy() for a in actions])


def test_ideal_passes_every_command_through_in_the_same_step():
    actions = np.random.default_rng(1).normal(size=(50, 7))
    np.testing.assert_array_equal(run_commands(IDEAL, actions), actions)
    assert IDEAL.is_ideal and not BAXTER.is_ideal


def test_command_delay_shifts_by_whole_steps_and_starts_at_zero():
    actions = np.arange(1.0, 21.0)[:, None] * np.ones((1, 2))
    applied = run_commands(Actuation(command_delay_s=0.0031), actions)      # rounds to 3 steps
    np.testing.assert_array_equal(applied[:3], 0.0)
    np.testing.assert_array_equal(applied[3:], actions[:-3])


def test_command_rate_holds_each_command_for_its_period():
    actions = np.arange(1.0, 13.0)[:, None]
    applied = run_commands(Actuation(command_rate_hz=250.0), actions)       # 4 ms period
    np.testing.assert_array_equal(applied[:, 0], np.repeat(actions[::4, 0], 4))


def test_torque_lag_is_the_exact_first_order_step_response():
    lag = 0.005
    applied = run_commands(Actuation(torque_lag_s=lag), np.ones((30, 1)))
    t = DT * np.arange(1, 31)
    np.testing.assert_allclose(applied[:, 0], 1.0 - np.exp(-t / lag), rtol=1e-12)


def test_state_delay_quantisation_and_noise():
    actuation = Actuation(state_delay_s=0.002, encoder_resolution_rad=0.01, velocity_noise_std=0.1)
    model = ActuationModel(actuation, DT, n=1)
    model.reset(np.array([0.123]), np.array([0.0]), np.random.default_rng(3))
    seen = []
    for k in range(1, 8):
        model.command(np.zeros(1))
        q, v = model.measure(np.array([0.1 * k]), np.array([1.0 * k]))
        seen.append((q[0], v[0]))
    q_seen = np.array([s[0] for s in seen])
    v_seen = np.array([s[1] for s in seen])
    expected_q = np.concatenate([[0.12, 0.12], 0.1 * np.arange(1, 6)])     # 2 steps old, on the 0.01 grid
    np.testing.assert_allclose(q_seen, np.round(expected_q / 0.01) * 0.01, atol=1e-12)
    true_v = np.concatenate([[0.0, 0.0], np.arange(1.0, 6.0)])
    noise = v_seen - true_v
    assert np.all(noise != 0.0) and np.all(np.abs(noise) < 0.6)
    # the same seed gives the same noise
    again = ActuationModel(actuation, DT, n=1)
    again.reset(np.array([0.123]), np.array([0.0]), np.random.default_rng(3))
    for k in range(1, 8):
        again.command(np.zeros(1))
        _, v = again.measure(np.array([0.1 * k]), np.array([1.0 * k]))
        assert v[0] == v_seen[k - 1]


def test_the_baxter_preset_in_whole_steps():
    assert BAXTER.hold_steps(DT) == 2
    assert BAXTER.delay_steps(BAXTER.command_delay_s, DT) == 4          # 3.6 ms
    assert BAXTER.delay_steps(BAXTER.state_delay_s, DT) == 1
    assert IDEAL.hold_steps(DT) == 1


def test_resolve_names_instances_and_overrides():
    assert resolve_actuation(None) is IDEAL
    assert resolve_actuation("baxter") is BAXTER
    custom = resolve_actuation({"preset": "baxter", "command_delay_s": 0.002})
    assert custom.command_delay_s == 0.002 and custom.torque_lag_s == BAXTER.torque_lag_s
    assert custom.name == "baxter+custom"
    assert resolve_actuation(custom) is custom
    assert math.isclose(resolve_actuation({"torque_lag_s": 0.01}).torque_lag_s, 0.01)


@pytest.mark.parametrize("value, match", [
    ("real", "unknown actuation 'real'"),
    ({"delay": 1}, "unknown actuation parameter"),
    ({"command_delay_s": -1}, "command_delay_s"),
    ({"viscous_friction": [1, 2]}, "viscous_friction"),
    ({"gravity_compensation_error": 3}, "gravity_compensation_error"),
    ({"command_rate_hz": 0}, "command_rate_hz"),
    (3.0, "must be a preset name"),
])
def test_bad_actuation_is_refused_in_one_line(value, match):
    with pytest.raises(ActuationError, match=match) as info:
        resolve_actuation(value)
    assert "\n" not in str(info.value)
