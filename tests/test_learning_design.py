"""Per-joint learning factors (NetworkConfig.joint_scale) and the learning rates designed for them."""

from __future__ import annotations

import numpy as np
import pytest
from test_control_speed_paths import observations  # a wobbling reference with noisy measurements

from dmp_pipeline.control import NetworkConfig
from dmp_pipeline.control.gain_design import (
    adaptive_loop_margins,
    adaptive_loop_poles,
    joint_learning_scales,
    upper_gain_margin,
)
from dmp_pipeline.errors import InvalidInputError
from envs.robot import baxter_controller


@pytest.mark.parametrize("implementation", ["fast", "plain"])
def test_unit_joint_scale_is_the_papers_law_bit_for_bit(implementation):
    obs = observations(80, seed=1)
    default = baxter_controller(implementation=implementation)
    ones = baxter_controller(implementation=implementation, network=NetworkConfig(joint_scale=(1.0,) * 7))
    np.testing.assert_array_equal([default.step(o) for o in obs], [ones.step(o) for o in obs])


def test_joint_scale_scales_each_joints_learning_the_same_in_both_implementations():
    scale = (1.0, 0.5, 0.0, 2.0, 1.0, 0.25, 1.0)
    obs = observations(100, seed=2)
    fast = baxter_controller(network=NetworkConfig(joint_scale=scale, weight_dtype="float64"))
    plain = baxter_controller(implementation="plain", network=NetworkConfig(joint_scale=scale))
    reference = baxter_controller(implementation="plain")
    torques = {name: np.array([c.step(o) for o in obs]) for name, c in
               (("fast", fast), ("plain", plain), ("reference", reference))}
    np.testing.assert_allclose(torques["fast"], torques["plain"], rtol=1e-9, atol=1e-9)
    # joint 2 learns nothing; the others' weight columns are the reference's times the factor
    g_plain, g_reference = plain.weight_column_norms("G"), reference.weight_column_norms("G")
    assert g_plain[2] == 0.0 and g_reference[2] > 0.0
    np.testing.assert_allclose(g_plain, np.array(scale) * g_reference, rtol=1e-6)


def test_bad_joint_scale_is_refused():
    with pytest.raises(InvalidInputError, match="joint_scale"):
        NetworkConfig(joint_scale=-1.0)
    with pytest.raises(InvalidInputError, match="joint_scale"):
        baxter_controller(network=NetworkConfig(joint_scale=(1.0, 1.0)))


def test_joint_learning_scales_meet_their_own_targets():
    inertias = [[0.5, 2.0], [0.02, 0.05]]
    damping, kp, kd, k1 = [1.0, 0.5], [200.0, 30.0], [40.0, 2.0], [2.0, 5.0]
    delay, lag, adaptation, leak = 0.005, 0.005, 200.0, 0.02
    scales = joint_learning_scales(inertias, damping, kp, kd, k1, adaptation, leak, delay, lag,
                                   phase_margin=40.0, gain_margin=6.0)
    assert np.all((scales > 0) & (scales <= 1))

    def meets(i: int, factor: float) -> bool:
        for inertia in inertias[i]:
            args = (damping[i], kp[i], kd[i], k1[i], factor * adaptation, leak, delay, lag)
            margins = adaptive_loop_margins(inertia, *args)
            if (adaptive_loop_poles(inertia, *args).real.max() >= 0 or margins.phase_margin < 40.0
                    or upper_gain_margin(inertia, *args, crossover=margins.crossover) < 6.0):
                return False
        return True

    for i in range(2):
        assert meets(i, scales[i])
        if scales[i] < 1.0:
            assert not meets(i, 1.2 * scales[i])
    assert scales[1] < 1.0                 # the light, soft joint cannot take the full adaptation


def test_adaptive_poles_match_the_closed_form_without_delay():
    # no delay, no lag, no leak: I s^3 + (b + Kd) s^2 + (Kp + g) s + 2 k1 g (times s for the leak root)
    inertia, b, kp, kd, k1, g = 0.3, 0.5, 50.0, 5.0, 2.0, 20.0
    poles = adaptive_loop_poles(inertia, b, kp, kd, k1, g)
    expected = np.roots([inertia, b + kd, kp + g, 2 * k1 * g])
    nonzero = poles[np.abs(poles) > 1e-9]
    np.testing.assert_allclose(np.sort_complex(nonzero), np.sort_complex(expected), rtol=1e-9)


def test_designed_learning_rates_for_the_baxter_preset():
    from envs.robot.actuation import BAXTER
    from envs.robot.baxter import BaxterConfig
    from envs.robot.controllers import NOISY_NETWORK_FORGETTING_S, actuation_arguments, baxter_designed_gains

    design = baxter_designed_gains(**actuation_arguments(BAXTER))
    scale = np.array(design.network.joint_scale)
    assert scale.shape == (7,) and np.all((scale > 0) & (scale <= 1))
    assert scale[1] == 1.0 and scale.min() < 0.1            # s1 carries the full adaptation, the wrist not
    for name in ("M", "C"):                                 # noise-fed networks forget in 5 s
        leak = design.network.gamma(name) * design.network.rho(name)
        assert leak == pytest.approx(1 / NOISY_NETWORK_FORGETTING_S)
    for name in ("G", "r"):
        assert design.network.rho(name) == NetworkConfig().rho(name)
    # the design takes no payload: a config with another payload gives the same gains and rates
    other = baxter_designed_gains(**actuation_arguments(BAXTER), config=BaxterConfig(payload_mass=1.7))
    assert other.gains == design.gains and other.network == design.network
