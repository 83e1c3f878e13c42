"""Gain design for the actuation (issue 13, item 2): margins against closed forms, the design
procedure on random plants, and Baxter's designed gains (dmp_pipeline.control.gain_design,
envs.robot.controllers.baxter_designed_gains)."""

from __future__ import annotations

import inspect
import math
import types

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import brentq

from dmp_pipeline.control import ControllerGains
from dmp_pipeline.control.gain_design import (
    DesignTargets,
    adaptive_joint_loop,
    adaptive_loop_margins,
    barrier_stiffness_factor,
    closed_loop_poles,
    design_joint,
    joint_loop,
    linearised_pd,
    loop_at_a_time_margins,
    loop_delay,
    loop_margins,
    margins_from_response,
    split_gains,
    stiffness_factor,
)
from dmp_pipeline.errors import InvalidInputError


def pd_crossover(inertia: float, kp: float, kd: float) -> float:
    """|L| = 1 for (kp + kd s) / (I s^2): kp^2 + kd^2 w^2 = I^2 w^4 (a quadratic in w^2)."""
    w2 = (kd ** 2 + math.sqrt(kd ** 4 + 4.0 * inertia ** 2 * kp ** 2)) / (2.0 * inertia ** 2)
    return math.sqrt(w2)


# ------------------------------------------------------------------------------------ margins

def test_pd_on_a_double_integrator_matches_the_closed_form():
    inertia, kp, kd = 2.0, 400.0, 30.0
    margins = loop_margins(inertia, 0.0, kp, kd)
    w_c = pd_crossover(inertia, kp, kd)
    assert margins.crossover == pytest.approx(w_c, rel=1e-9)
    assert margins.phase_margin == pytest.approx(math.degrees(math.atan(kd * w_c / kp)), abs=1e-7)
    assert margins.gain_margin == math.inf and math.isnan(margins.phase_crossover)
    assert margins.stable


def test_a_delay_keeps_the_crossover_and_costs_w_c_T_of_phase():
    inertia, kp, kd, delay = 2.0, 400.0, 30.0, 0.005
    margins = loop_margins(inertia, 0.0, kp, kd, delay=delay)
    w_c = pd_crossover(inertia, kp, kd)
    assert margins.crossover == pytest.approx(w_c, rel=1e-9)
    assert margins.phase_margin == pytest.approx(math.degrees(math.atan(kd * w_c / kp) - w_c * delay), abs=1e-7)
    # phase crossover: atan(kd w / kp) = w T (the plant gives -180 deg); GM = -20 log10 |L| there
    w_180 = brentq(lambda w: math.atan(kd * w / kp) - w * delay, 1.0, math.pi / delay)
    gain = math.hypot(kp, kd * w_180) / (inertia * w_180 ** 2)
    assert margins.phase_crossover == pytest.approx(w_180, rel=1e-9)
    assert margins.gain_margin == pytest.approx(-20.0 * math.log10(gain), abs=1e-7)
    assert margins.delay_margin == pytest.approx(math.radians(margins.phase_margin) / w_c, rel=1e-9)


def test_an_integrator_with_a_pure_delay_matches_the_closed_form():
    # I = 0, b = 1, kd = 0: L = K e^{-sT} / s, w_c = K, PM = 90 deg - K T, w_180 = pi / (2 T)
    gain, delay = 10.0, 0.02
    margins = loop_margins(0.0, 1.0, gain, 0.0, delay=delay)
    assert margins.crossover == pytest.approx(gain, rel=1e-9)
    assert margins.phase_margin == pytest.approx(90.0 - math.degrees(gain * delay), abs=1e-7)
    assert margins.phase_crossover == pytest.approx(math.pi / (2 * delay), rel=1e-9)
    assert margins.gain_margin == pytest.approx(20 * math.log10(math.pi / (2 * delay * gain)), abs=1e-7)


def test_an_unstable_loop_has_negative_margins():
    # L = K e^{-sT} / s with K T > pi / 2
    margins = loop_margins(0.0, 1.0, 100.0, 0.0, delay=0.02)
    assert margins.phase_margin < 0 and margins.gain_margin < 0 and not margins.stable
    assert margins.delay_margin == 0.0


def test_the_response_agrees_with_scipy_signal_and_the_generic_margins():
    inertia, damping, kp, kd, lag = 0.3, 0.7, 120.0, 4.0, 0.005
    w = np.geomspace(0.1, 1e4, 400)
    # (kp + kd s) / ((1 + s lag)(I s^2 + b s)) as a rational transfer function
    _, reference = signal.freqs([kd, kp], np.polymul([lag, 1.0], [inertia, damping, 0.0]), worN=w)
    assert np.allclose(joint_loop(w, inertia, damping, kp, kd, lag=lag), reference, rtol=1e-12)
    direct = loop_margins(inertia, damping, kp, kd, lag=lag)

    def rational(x: np.ndarray) -> np.ndarray:
        return signal.freqs([kd, kp], np.polymul([lag, 1.0], [inertia, damping, 0.0]), worN=x)[1]

    generic = margins_from_response(rational, 1e-2, 1e5)
    assert generic.phase_margin == pytest.approx(direct.phase_margin, abs=1e-6)
    assert generic.crossover == pytest.approx(direct.crossover, rel=1e-8)
    assert generic.gain_margin == pytest.approx(direct.gain_margin, abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_the_margins_are_where_the_closed_loop_meets_the_imaginary_axis(seed):
    rng = np.random.default_rng(seed)
    inertia, damping = 10 ** rng.uniform(-2, 0.5), rng.uniform(0, 3)
    delay, lag = rng.uniform(0.001, 0.01), rng.uniform(0, 0.01)
    kd = inertia * 10 ** rng.uniform(1, 1.8)
    kp = kd * 10 ** rng.uniform(0.3, 1.3)
    margins = loop_margins(inertia, damping, kp, kd, delay, lag)
    # the gain margin: scaled by it, the loop has a closed-loop pole at j w_180
    scale = 10 ** (margins.gain_margin / 20)
    poles = closed_loop_poles(np.array([[inertia]]), damping, scale * kp, scale * kd, delay, lag, pade_order=10)
    edge = poles[np.argmax(poles.real)]
    assert abs(edge.real) < 1e-6 * margins.phase_crossover
    assert abs(edge.imag) == pytest.approx(margins.phase_crossover, rel=1e-6)
    # the delay margin: with that much more delay the crossover has a phase margin of 0
    longer = loop_margins(inertia, damping, kp, kd, delay + margins.delay_margin, lag)
    assert longer.phase_margin == pytest.approx(0.0, abs=1e-6)
    # and the Pade closed loop is stable exactly when both margins are positive
    assert (closed_loop_poles(np.array([[inertia]]), damping, kp, kd, delay, lag).real.max() < 0) == margins.stable


def test_closed_loop_poles_without_delay_are_the_quadratic_roots():
    poles = closed_loop_poles(np.array([[2.0]]), 0.7, 400.0, 30.0)
    assert np.allclose(np.sort_complex(poles), np.sort_complex(np.roots([2.0, 30.7, 400.0])))


def test_loop_at_a_time_on_a_diagonal_arm_is_one_joint_at_a_time():
    inertias, kp, kd = np.array([1.5, 0.2]), np.array([300.0, 40.0]), np.array([30.0, 3.0])
    coupled = loop_at_a_time_margins(np.diag(inertias), 0.7, kp, kd, 0.004, 0.005)
    for i, margins in enumerate(coupled):
        alone = loop_margins(inertias[i], 0.7, kp[i], kd[i], 0.004, 0.005)
        assert margins.phase_margin == pytest.approx(alone.phase_margin, abs=1e-5)
        assert margins.gain_margin == pytest.approx(alone.gain_margin, abs=1e-5)


def test_the_linearised_adaptation_adds_a_stiffness_and_an_integral():
    w = np.geomspace(0.01, 1e3, 50)
    inertia, damping, kp, kd, k1, gain, leak = 0.5, 0.7, 100.0, 5.0, 3.0, 40.0, 0.02
    s = 1j * w
    expected = (kp + kd * s + gain * (s + 2 * k1) / (s + leak)) / (inertia * s ** 2 + damping * s)
    assert np.allclose(adaptive_joint_loop(w, inertia, damping, kp, kd, k1, gain, leak), expected, rtol=1e-12)
    without = adaptive_loop_margins(inertia, damping, kp, kd, k1, 0.0, leak, 0.004, 0.005)
    assert without.phase_margin == pytest.approx(loop_margins(inertia, damping, kp, kd, 0.004, 0.005).phase_margin,
                                                 abs=1e-5)
    assert adaptive_loop_margins(inertia, damping, kp, kd, k1, gain, leak, 0.004, 0.005).phase_margin \
        < without.phase_margin - 5.0


def test_loop_delay_sums_the_delays_and_half_of_each_hold():
    assert loop_delay(0.002, 0.001, 0.002, 0.001) == pytest.approx(0.0045)
    with pytest.raises(InvalidInputError):
        loop_delay(-0.001)


def test_bad_loops_are_refused():
    with pytest.raises(InvalidInputError):
        loop_margins(0.0, 0.0, 1.0, 1.0)
    with pytest.raises(InvalidInputError):
        loop_margins(1.0, 0.0, 0.0, 0.0)
    with pytest.raises(InvalidInputError):
        loop_margins(float("nan"), 0.0, 1.0, 1.0)


# ------------------------------------------------------------------------------------ design

def test_the_split_reproduces_the_linearised_pd():
    k1, k2, k_b = split_gains(420.0, 90.0, barrier_share=0.3, delta=0.04)
    kp, kd = linearised_pd(ControllerGains(k1=k1, k2=k2, barrier=k_b), 1, delta=0.04)
    assert kp[0] == pytest.approx(420.0) and kd[0] == pytest.approx(90.0)
    assert 4 * k_b / 0.04 ** 2 == pytest.approx(0.3 * 420.0)
    with pytest.raises(InvalidInputError):
        split_gains(420.0, 90.0, barrier_share=1.0)


def test_a_binding_k1_cap_moves_the_rest_of_kp_to_the_barrier():
    k1, k2, k_b = split_gains(52.0, 0.94, barrier_share=0.5, delta=0.04, k1_max=5.0)
    assert k1 == 5.0 and k2 == 0.94
    kp, _ = linearised_pd(ControllerGains(k1=k1, k2=k2, barrier=k_b), 1)
    assert kp[0] == pytest.approx(52.0)
    joint = design_joint(0.011, 0.7, 0.0045, 0.005, targets=DesignTargets(k1_max=5.0))
    assert joint.k1 == 5.0 and joint.barrier_share > 0.5
    free = design_joint(0.011, 0.7, 0.0045, 0.005, targets=DesignTargets(k1_max=None))
    assert free.k1 > 5.0 and free.barrier_share == pytest.approx(0.5)
    assert (free.kp, free.kd) == (joint.kp, joint.kd)          # the cap changes the split only


def test_the_stiffness_factors_are_the_slopes_of_the_law():
    # torques of the two position terms of eqs. (33, 36) with sigma = 1, per unit gain
    delta, z = 0.04, 0.5

    def position(e):                # k1 k2 delta L(z)
        return delta * 2 * math.atanh(e / delta)

    def barrier(e):                 # k_b L'(z) L(z) / delta
        ratio = e / delta
        return 2 / (1 - ratio ** 2) * 2 * math.atanh(ratio) / delta

    h = 1e-7
    slope = [(f(z * delta + h) - f(z * delta - h)) / (2 * h) for f in (position, barrier)]
    at_zero = [2.0, 4.0 / delta ** 2]
    assert barrier_stiffness_factor(z) == pytest.approx((slope[0] / at_zero[0], slope[1] / at_zero[1]), rel=1e-6)
    assert barrier_stiffness_factor(0.0) == (1.0, 1.0)
    assert stiffness_factor(0.5, 0.5) == pytest.approx(0.5 * (slope[0] / 2 + slope[1] / at_zero[1]), rel=1e-6)


def random_plant(rng: np.random.Generator) -> dict:
    low = 10 ** rng.uniform(-2.2, 0.3)
    return {"inertia": (low, low * 10 ** rng.uniform(0, 1.2)), "damping": rng.uniform(0, 3),
            "delay": rng.uniform(0.0005, 0.012), "lag": rng.choice([0.0, rng.uniform(0.0005, 0.01)]),
            "stiffness_cap": float(10 ** rng.uniform(1, 3.5))}


@pytest.mark.parametrize("seed", range(6))
def test_the_design_meets_its_targets_on_random_plants(seed):
    rng = np.random.default_rng(100 + seed)
    plant = random_plant(rng)
    targets = DesignTargets(phase_margin=float(rng.uniform(30, 60)), gain_margin=float(rng.uniform(3, 10)),
                            stiffness_fraction=float(rng.uniform(0.3, 1.0)),
                            barrier_share=float(rng.uniform(0.1, 0.9)))
    joint = design_joint(plant["inertia"], plant["damping"], plant["delay"], plant["lag"],
                         stiffness_cap=plant["stiffness_cap"], targets=targets)
    assert joint.phase_margin >= targets.phase_margin and joint.gain_margin >= targets.gain_margin
    assert joint.kp <= targets.stiffness_fraction * plant["stiffness_cap"] * (1 + 1e-9)
    assert joint.limited_by in ("margins", "stiffness cap")
    # independently: inertias the design never saw, inside the range, meet the targets too
    for inertia in rng.uniform(*plant["inertia"], size=5):
        margins = loop_margins(inertia, plant["damping"], joint.kp, joint.kd, plant["delay"], plant["lag"])
        assert margins.phase_margin >= targets.phase_margin - 0.05
        assert margins.gain_margin >= targets.gain_margin - 0.02
    # the gains give back the designed PD
    kp, kd = linearised_pd(ControllerGains(k1=joint.k1, k2=joint.k2, barrier=joint.k_b), 1, targets.delta)
    assert kp[0] == pytest.approx(joint.kp) and kd[0] == pytest.approx(joint.kd)


def feasible(inertias, damping, kp, kd, delay, lag, targets) -> bool:
    return all(m.phase_margin >= targets.phase_margin and m.gain_margin >= targets.gain_margin
               for m in (loop_margins(i, damping, kp, kd, delay, lag) for i in inertias))


def test_no_stiffer_pd_meets_the_targets_where_the_margins_bind():
    targets = DesignTargets()
    inertia, damping, delay, lag = (0.05, 0.35), 0.7, 0.0045, 0.005
    joint = design_joint(inertia, damping, delay, lag, targets=targets)
    assert joint.limited_by == "margins"
    corners = (inertia[0], math.sqrt(inertia[0] * inertia[1]), inertia[1])
    for kp in joint.kp * np.array([1.03, 1.1, 1.3]):
        for kd in joint.kd * np.geomspace(0.2, 5.0, 61):
            assert not feasible(corners, damping, kp, kd, delay, lag, targets)


def test_at_the_stiffness_cap_the_damping_is_the_largest_that_meets_the_targets():
    targets = DesignTargets()
    inertia, damping, delay, lag = (1.2, 3.3), 0.7, 0.0045, 0.005
    joint = design_joint(inertia, damping, delay, lag, stiffness_cap=843.0, targets=targets)
    assert joint.limited_by == "stiffness cap" and joint.kp == pytest.approx(421.5)
    grid = np.geomspace(*inertia, 9)
    assert feasible(grid, damping, joint.kp, joint.kd, delay, lag, targets)
    assert not feasible(grid, damping, joint.kp, 1.01 * joint.kd, delay, lag, targets)


def test_design_z_holds_the_targets_at_the_stiffer_slope():
    base = design_joint((0.05, 0.35), 0.7, 0.0045, 0.005)
    robust = design_joint((0.05, 0.35), 0.7, 0.0045, 0.005, targets=DesignTargets(design_z=0.5))
    assert base.phase_margin_check < 45.0 <= robust.phase_margin_check
    assert robust.kp < base.kp


def test_a_max_crossover_bounds_the_crossover():
    joint = design_joint((0.5, 1.0), 0.7, 0.0005, 0.0, stiffness_cap=843.0,
                         targets=DesignTargets(max_crossover=100.0))
    assert joint.crossover_max <= 100.0 * (1 + 1e-6)


def test_bad_design_inputs_are_refused():
    with pytest.raises(InvalidInputError):
        design_joint((0.0, 1.0), 0.7, 0.004)
    with pytest.raises(InvalidInputError):
        design_joint(1.0, 0.7, 0.0)                 # no delay: the bandwidth would be unbounded
    with pytest.raises(InvalidInputError):
        DesignTargets(phase_margin=95.0)
    with pytest.raises(InvalidInputError):
        DesignTargets(barrier_share=1.0)


# ------------------------------------------------------------------------------------ Baxter

BAXTER_LIKE = {"command_delay_s": 0.002, "state_delay_s": 0.001, "command_period_s": 0.002, "torque_lag_s": 0.005}


@pytest.fixture(scope="module")
def baxter_design():
    from envs.robot.controllers import baxter_designed_gains

    return baxter_designed_gains(**BAXTER_LIKE)


def test_baxter_designed_gains_meet_the_targets_on_every_joint(baxter_design):
    from envs.robot.controllers import BAXTER_SPRING_STIFFNESS

    design = baxter_design.design
    assert design.delay == pytest.approx(0.0045) and design.lag == 0.005
    assert design.meets_targets
    for joint, spring in zip(design.joints, BAXTER_SPRING_STIFFNESS, strict=True):
        assert joint.phase_margin >= 45.0 and joint.gain_margin >= 6.0
        assert joint.kp <= 0.5 * spring * (1 + 1e-9) < spring
    # on the coupled arm: stable, and every loop (the others closed) meets the targets too
    assert baxter_design.max_pole_real < 0
    assert all(m.phase_margin >= 45.0 and m.gain_margin >= 6.0 for m in baxter_design.coupled_margins)


def test_baxter_designed_gains_are_per_joint_controller_gains(baxter_design):
    from envs.robot.controllers import baxter_inertia_range

    gains = baxter_design.gains
    assert isinstance(gains, ControllerGains)
    assert len(gains.k1) == len(gains.k2) == len(gains.barrier) == 7
    kp, kd = linearised_pd(gains, 7)
    assert np.allclose(kp, [j.kp for j in baxter_design.design.joints])
    assert np.allclose(kd, [j.kd for j in baxter_design.design.joints])
    # the inertia range spans the articulated (others free) to the locked (others held) inertia
    ranges = baxter_inertia_range()
    assert np.all(ranges[:, 0] < ranges[:, 1])
    assert ranges[0, 0] < 0.5 < 1.0 < ranges[0, 1]            # s0: 0.23 free, 3.5 held (2 kg)
    assert "s1" in baxter_design.summary() and "coupled arm" in baxter_design.summary()


def test_baxter_design_takes_no_payload(baxter_design):
    from envs.robot import BaxterConfig
    from envs.robot.controllers import baxter_designed_gains

    assert not any("payload" in name for name in inspect.signature(baxter_designed_gains).parameters)
    for payload in (0.0, 2.0):
        other = baxter_designed_gains(**BAXTER_LIKE, config=BaxterConfig(payload_mass=payload))
        assert other.gains == baxter_design.gains


def test_a_command_latch_at_the_control_rate_adds_no_hold():
    from envs.robot.controllers import baxter_designed_gains

    ideal = baxter_designed_gains(0.0, 0.0, None, 0.0, check_coupling=False)
    assert ideal.design.delay == pytest.approx(0.0005)
    same = baxter_designed_gains(0.0, 0.0, 0.001, 0.0, check_coupling=False)
    assert same.gains == ideal.gains


def test_todays_gains_have_little_margin_ideally_and_none_under_baxter_like_actuation():
    from envs.robot.controllers import baxter_gains, baxter_margins

    ideal = baxter_margins(baxter_gains(), 0.0, 0.0, None, 0.0)
    assert all(0.0 < m.phase_margin < 25.0 for m in ideal)
    assert min(m.phase_margin for m in ideal[4:6]) < 5.0          # w0, w1
    realistic = baxter_margins(baxter_gains(), **BAXTER_LIKE)
    assert all(m.phase_margin < 0.0 for m in realistic)


def test_actuation_arguments_round_to_control_steps():
    from envs.robot.controllers import actuation_arguments

    preset = types.SimpleNamespace(command_rate_hz=500.0, command_delay_s=0.0036, state_delay_s=0.001,
                                   torque_lag_s=0.005, viscous_friction=(0.7, 7.0, 0.7, 5.0, 0.7, 3.0, 0.7))
    arguments = actuation_arguments(preset, 0.001)
    assert arguments["command_delay_s"] == pytest.approx(0.004)
    assert arguments["command_period_s"] == pytest.approx(0.002)
    assert arguments["viscous_friction"] == preset.viscous_friction
    every_step = types.SimpleNamespace(command_rate_hz=None, command_delay_s=0.0, state_delay_s=0.0,
                                       torque_lag_s=0.0, viscous_friction=None)
    assert actuation_arguments(every_step)["command_period_s"] is None


def test_make_controller_chooses_the_gains(baxter_design):
    from envs.robot.controllers import baxter_gains, make_controller

    actuation = types.SimpleNamespace(command_rate_hz=500.0, command_delay_s=0.002, state_delay_s=0.001,
                                      torque_lag_s=0.005, viscous_friction=None, is_ideal=False)
    assert make_controller("rbfnn", gains="paper", actuation=actuation).gains == baxter_gains()
    assert make_controller("no-nn", gains="auto", actuation=None).gains == baxter_gains()
    designed = make_controller("no-nn", gains="auto", actuation=actuation)
    assert designed.gains == baxter_design.gains
    assert np.allclose(designed.barrier, baxter_design.design.k_b)
    with pytest.raises(InvalidInputError):
        make_controller("rbfnn", gains="tuned")


def test_design_gains_designs_each_joint_and_summarises():
    from dmp_pipeline.control.gain_design import design_gains

    design = design_gains([(0.5, 1.0), 0.011], [0.7, 0.7], 0.0045, 0.005, stiffness_caps=[843.0, 250.0],
                          names=["big", "small"])
    assert [j.name for j in design.joints] == ["big", "small"]
    assert design.joints[1] == design_joint(0.011, 0.7, 0.0045, 0.005, stiffness_cap=250.0, name="small")
    assert design.meets_targets and len(design.k1) == len(design.k_b) == 2
    assert design.controller_gains() == ControllerGains(k1=design.k1, k2=design.k2, barrier=design.k_b)
    assert "small" in design.summary()
    with pytest.raises(InvalidInputError):
        design_gains([1.0], 0.7, 0.004, names=["a", "b"])
