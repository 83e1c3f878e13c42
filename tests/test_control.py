"""Tests of the adaptive neural controller (paper section IV) and its evaluation (section V-A).

Fast (< 90 s in all): the error transformation (eqs. 30-35), the RBF networks (eqs. 27-29,
39-41, 48: separable == plain, fast == plain), a 2-link planar arm in MuJoCo whose dynamics
are known exactly, input validation, determinism, and one short BaxterTrack-v0 run.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from dmp_pipeline.control import (
    AdaptiveNeuralController,
    ControlInputError,
    ControllerGains,
    Envelope,
    InitialErrorError,
    NetworkConfig,
)
from dmp_pipeline.control.controller import MESSAGES
from dmp_pipeline.control.rbf import (
    NETWORKS,
    CrossGridRBF,
    FastDynamicsNetworks,
    GridSpec,
    PlainDynamicsNetworks,
    gaussian_rbf,
    input_blocks,
)
from dmp_pipeline.control.transform import (
    branch_bounds,
    clamp_ratio,
    desired_velocity,
    desired_velocity_derivative,
    error_bounds,
    transform_h,
    transform_l,
    transform_l_derivative,
)
from dmp_pipeline.errors import InvalidInputError
from envs.evaluate import evaluate_tracking
from envs.robot import baxter_computed_torque, baxter_controller

# ------------------------------------------------------------------------------------------
# Error transformation, eqs. (30)-(35)
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [1.0, 0.5, 2.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_h_and_l_are_inverse_for_both_signs_of_the_initial_error(sigma, sign):
    e0 = np.full(5, sign * 0.01)
    lo, hi = branch_bounds(e0, sigma)
    expected = (sigma, 1.0) if sign > 0 else (1.0, sigma)
    assert np.all(lo == expected[0]) and np.all(hi == expected[1])
    z = np.linspace(-lo[0], hi[0], 203)[1:-1]
    np.testing.assert_allclose(transform_h(transform_l(z, lo[0], hi[0]), lo[0], hi[0]), z, atol=1e-12)
    phi = np.linspace(-15, 15, 121)         # beyond ~|30|, H(phi) rounds to the interval's end
    np.testing.assert_allclose(transform_l(transform_h(phi, lo[0], hi[0]), lo[0], hi[0]), phi, atol=1e-6)
    # eq. (31) literally
    ephi = np.exp(phi)
    literal = (ephi - sigma) / (1 + ephi) if sign > 0 else (sigma * ephi - 1) / (1 + ephi)
    np.testing.assert_allclose(transform_h(phi, lo[0], hi[0]), literal, atol=1e-12)
    # dL/dz (eq. 37) against a central difference, and its lower bound 4 / (1 + sigma) (eq. 50)
    h = 1e-6
    numeric = (transform_l(z + h, lo[0], hi[0]) - transform_l(z - h, lo[0], hi[0])) / (2 * h)
    np.testing.assert_allclose(transform_l_derivative(z, lo[0], hi[0]), numeric, rtol=1e-5)
    assert np.all(transform_l_derivative(z, lo[0], hi[0]) >= 4 / (1 + sigma) - 1e-12)


def test_bound_35_holds_while_phi_stays_bounded():
    envelope = Envelope()
    rng = np.random.default_rng(3)
    t = np.linspace(0, 20, 2001)
    delta = envelope.delta(t)
    assert delta[0] == pytest.approx(0.2) and delta[-1] == pytest.approx(0.04, abs=1e-9)
    for sigma in (1.0, 0.3):
        e0 = np.array([0.05, -0.05, 0.0])
        lo, hi = branch_bounds(e0, sigma)
        phi = rng.uniform(-8, 8, (t.size, 3))                   # any bounded phi(t)
        e = delta[:, None] * transform_h(phi, lo, hi)           # eq. (30)
        lower, upper = error_bounds(delta, lo, hi)              # eq. (35)
        assert np.all(e > lower) and np.all(e < upper)


def test_clamp_keeps_the_ratio_inside_and_flags_violations():
    lo, hi = branch_bounds(np.array([0.1, -0.1, 0.1, 0.1]), 1.0)
    z = np.array([0.5, -1.3, 1.0, np.nan])
    z_c, clamped, violated = clamp_ratio(z, lo, hi, margin=0.01)
    assert np.all(np.isfinite(transform_l(z_c, lo, hi)))
    np.testing.assert_array_equal(clamped, [False, True, True, True])
    np.testing.assert_array_equal(violated, [False, True, True, True])
    assert z_c[1] == pytest.approx(-0.99) and z_c[2] == pytest.approx(0.99)


# ------------------------------------------------------------------------------------------
# RBF networks, eqs. (27)-(29), (39)-(41), (48)
# ------------------------------------------------------------------------------------------


def test_separable_activations_equal_eq_28_by_distances():
    rng = np.random.default_rng(0)
    grid = GridSpec(np.array([-1.0, -2.0, 0.0, -0.5]), np.array([1.0, 0.5, 2.0, 0.5]), nodes=3, width=0.8)
    assert grid.n_nodes == 81 and grid.centres().shape == (81, 4)
    for _ in range(5):
        x = rng.uniform(-2, 2, 4)
        np.testing.assert_allclose(grid.activations(x), gaussian_rbf(x, grid.centres(), grid.chi), rtol=1e-12)
    cross = CrossGridRBF([grid, GridSpec(-np.ones(4), np.ones(4), nodes=3)])
    assert cross.n_nodes == 162 and cross.n_inputs == 8
    x = rng.normal(size=8)
    np.testing.assert_allclose(cross.activations(x), cross.activations_plain(x), rtol=1e-12)


def test_paper_network_sizes_for_baxter():
    ctrl = baxter_controller(dt=0.001)
    shapes = ctrl.networks.shapes()
    assert shapes == {"M": (2187, 7, 7), "C": (4374, 7, 7), "G": (2187, 1, 7), "r": (8748, 1, 7)}
    assert ctrl.n_weights == 398_034
    for name in NETWORKS:
        assert not ctrl.networks.weights(name).any()           # the paper initialises the weights at 0


@pytest.mark.parametrize("n, nodes", [(1, 3), (2, 5), (3, 3), (4, 2)])
def test_fast_networks_equal_the_plain_transcription(n, nodes):
    rng = np.random.default_rng(n)
    limits = np.column_stack([-rng.uniform(0.5, 2, n), rng.uniform(0.5, 2, n)])
    velocity = rng.uniform(1, 3, n)
    blocks = input_blocks(limits, velocity, 2 * velocity, nodes, 0.9)
    config = NetworkConfig(weight_dtype="float64", flush_every=4, gamma_m=3.0, gamma_c=4.0, gamma_g=5.0,
                           gamma_r=6.0, rho_m=0.1, rho_c=0.2, rho_g=0.3, rho_r=0.4)
    fast, plain = FastDynamicsNetworks(blocks, 0.01, config), PlainDynamicsNetworks(blocks, 0.01, config)
    assert fast.n_weights == plain.n_weights
    for _ in range(15):
        inputs = [rng.normal(size=n) for _ in range(4)]
        expected = plain.estimate(*inputs)
        np.testing.assert_allclose(fast.estimate(*inputs), expected, rtol=1e-11,
                                   atol=1e-13 * np.abs(expected).max())
        e_v = rng.normal(size=n)
        fast.update(e_v)
        plain.update(e_v)
    for name in NETWORKS:
        np.testing.assert_allclose(fast.weights(name), plain.weights(name), rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(fast.column_norms("G"), plain.column_norms("G"), rtol=1e-11)


def test_float32_weights_stay_close_to_float64():
    rng = np.random.default_rng(5)
    blocks = input_blocks(np.array([[-1.0, 1.0]] * 3), np.ones(3), 2 * np.ones(3), 3, 1.0)
    nets = {dtype: FastDynamicsNetworks(blocks, 0.001, NetworkConfig(weight_dtype=dtype, gamma_g=50, gamma_r=50))
            for dtype in ("float32", "float64")}
    worst = 0.0
    for _ in range(300):
        inputs = [rng.normal(size=3) * 0.5 for _ in range(4)]
        out = {dtype: net.estimate(*inputs) for dtype, net in nets.items()}
        scale = np.abs(out["float64"]).max() + 1e-9
        worst = max(worst, np.abs(out["float32"] - out["float64"]).max() / scale)
        e_v = rng.normal(size=3)
        for net in nets.values():
            net.update(e_v)
    assert worst < 1e-5


def test_compiled_networks_equal_the_plain_transcription_through_flushes_and_renormalisation():
    """Many steps: partial and full flushes (flush_every = 5 does not divide the run), held steps
    (an estimate without update) and the renormalisation of a fast-decaying network (W = alpha V)."""
    rng = np.random.default_rng(11)
    n = 3
    limits = np.column_stack([-rng.uniform(0.5, 2, n), rng.uniform(0.5, 2, n)])
    velocity = rng.uniform(1, 3, n)
    blocks = input_blocks(limits, velocity, 2 * velocity, 3, 1.0)
    config = NetworkConfig(weight_dtype="float64", flush_every=5, gamma_m=3.0, gamma_c=4.0, gamma_g=10.0,
                           gamma_r=6.0, rho_m=0.1, rho_c=0.2, rho_g=2.0, rho_r=0.4)   # G: alpha *= 0.8 per step
    fast, plain = FastDynamicsNetworks(blocks, 0.01, config), PlainDynamicsNetworks(blocks, 0.01, config)
    alphas, worst = [], 0.0
    for step in range(160):
        inputs = [rng.normal(size=n) for _ in range(4)]
        expected = plain.estimate(*inputs)
        got = fast.estimate(*inputs)
        worst = max(worst, np.abs(got - expected).max() / max(np.abs(expected).max(), 1e-300))
        if step % 7 == 3:
            continue                                                # held: no update this step
        e_v = rng.normal(size=n)
        fast.update(e_v)
        plain.update(e_v)
        alphas.append(fast._alpha[NETWORKS.index("G")])
        if step == 101:
            fast.flush()                                            # a flush of a partial buffer
    assert worst < 1e-11
    assert np.any(np.diff(alphas) > 0), "the G network's decay factor was never renormalised"
    for name in NETWORKS:
        np.testing.assert_allclose(fast.weights(name), plain.weights(name), rtol=1e-11,
                                   atol=1e-13 * np.abs(plain.weights(name)).max())


# ------------------------------------------------------------------------------------------
# A 2-link planar arm in MuJoCo: the dynamics are known, the payload is not
# ------------------------------------------------------------------------------------------

TWO_LINK_XML = """
<mujoco model="two_link">
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1.0"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.025" mass="0.6"/>
        <body name="payload" pos="0.4 0 0">
          <geom type="sphere" size="0.03" mass="{payload}"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" ctrlrange="-40 40"/>
    <motor joint="j2" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
"""
Q0, AMPLITUDE, OMEGA = np.array([-0.5, 0.8]), np.array([0.3, 0.4]), np.pi   # rad, rad, rad/s (2 s period)


def two_link_reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phase = OMEGA * t
    return (Q0 + AMPLITUDE * math.sin(phase), AMPLITUDE * OMEGA * math.cos(phase),
            -AMPLITUDE * OMEGA ** 2 * math.sin(phase))


def two_link_controller(learning: bool = True, implementation: str = "fast") -> AdaptiveNeuralController:
    return AdaptiveNeuralController(
        joint_limits=np.array([[-np.pi, np.pi]] * 2), velocity_limits=np.array([3.0, 3.0]),
        torque_limits=np.array([40.0, 20.0]), dt=0.001, gains=ControllerGains(k1=5.0, k2=(5.0, 2.0)),
        network=NetworkConfig(nodes=5, weight_dtype="float64"), learning=learning, implementation=implementation)


def run_two_link(controller, duration: float, payload: float = 1.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Closed loop on the 2-link arm; also the true inverse-dynamics torque along the way."""
    model = mujoco.MjModel.from_xml_string(TWO_LINK_XML.format(payload=payload))
    data, scratch = mujoco.MjData(model), mujoco.MjData(model)
    data.qpos[:] = two_link_reference(0.0)[0] + np.random.default_rng(seed).uniform(-0.01, 0.01, 2)
    mujoco.mj_forward(model, data)
    n_steps = int(round(duration / 0.001))
    out = {key: np.zeros((n_steps, 2)) for key in ("error", "torque", "compensation", "truth")}
    out["violated"] = np.zeros(n_steps, dtype=bool)
    for k in range(n_steps):
        t = k * 0.001
        q_ref, qd_ref, qdd_ref = two_link_reference(t)
        obs = {"qpos": data.qpos.copy(), "qvel": data.qvel.copy(), "q_ref": q_ref, "qd_ref": qd_ref,
               "qdd_ref": qdd_ref, "time": np.array([t])}
        torque = controller.step(obs)
        out["error"][k], out["torque"][k] = data.qpos - q_ref, torque
        if isinstance(controller, AdaptiveNeuralController):
            last = controller.last_
            out["compensation"][k] = last.compensation.sum(axis=0)
            out["violated"][k] = last.violated.any()
        scratch.qpos[:], scratch.qvel[:], scratch.qacc[:] = data.qpos, data.qvel, qdd_ref
        mujoco.mj_inverse(model, scratch)                      # the torque that tracks exactly
        out["truth"][k] = scratch.qfrc_inverse
        data.ctrl[:] = torque
        mujoco.mj_step(model, data)
    return out


@pytest.fixture(scope="module")
def two_link_runs():
    return {learning: run_two_link(two_link_controller(learning), 10.0) for learning in (True, False)}


def test_two_link_error_ends_inside_delta_inf_and_below_no_learning(two_link_runs):
    last = slice(-2000, None)                                  # the last 2 s (one period)
    adaptive = np.abs(two_link_runs[True]["error"][last]).max(axis=0)
    fixed = np.abs(two_link_runs[False]["error"][last]).max(axis=0)
    assert np.all(adaptive < 0.04)
    assert np.all(adaptive < 0.6 * fixed), (adaptive, fixed)
    assert not two_link_runs[True]["violated"].any()           # eq. (35) held throughout


def test_two_link_compensation_learns_the_true_dynamics(two_link_runs):
    run = two_link_runs[True]
    last = slice(-2000, None)
    truth, learned = run["truth"][last], run["compensation"][last]
    relative = np.sqrt(np.mean((learned - truth) ** 2, axis=0) / np.mean(truth ** 2, axis=0))
    assert np.all(relative < 0.5), relative
    first = np.sqrt(np.mean((run["compensation"][:2000] - run["truth"][:2000]) ** 2, axis=0))
    assert np.all(np.sqrt(np.mean((learned - truth) ** 2, axis=0)) < first)


def test_fast_controller_equals_plain_controller_on_the_two_link_arm():
    fast = run_two_link(two_link_controller(implementation="fast"), 0.3)
    plain = run_two_link(two_link_controller(implementation="plain"), 0.3)
    np.testing.assert_allclose(fast["torque"], plain["torque"], rtol=1e-9, atol=1e-10)


def test_step_torque_is_eq_36_from_the_transform_functions():
    ctrl = two_link_controller()
    rng = np.random.default_rng(2)
    for k in range(50):
        t = k * 0.001
        q_ref, qd_ref, qdd_ref = two_link_reference(t)
        obs = {"qpos": q_ref + rng.normal(0, 0.01, 2), "qvel": qd_ref + rng.normal(0, 0.1, 2),
               "q_ref": q_ref, "qd_ref": qd_ref, "qdd_ref": qdd_ref, "time": np.array([t])}
        torque = ctrl.step(obs)
        last = ctrl.last_
        delta, delta_dot, delta_ddot = Envelope().derivatives(t)
        e = obs["qpos"] - q_ref
        if k == 0:
            lo, hi = branch_bounds(e, 1.0)                      # the branch is fixed by e(0)
        z, clamped, _ = clamp_ratio(e / delta, lo, hi)
        phi = transform_l(z, lo, hi)
        l_prime = transform_l_derivative(z, lo, hi)
        v_d = desired_velocity(e, phi, qd_ref, delta, delta_dot, ctrl.k1)
        v_d_dot = desired_velocity_derivative(e, obs["qvel"] - qd_ref, phi, l_prime, clamped, qdd_ref,
                                              delta, delta_dot, delta_ddot, ctrl.k1)
        np.testing.assert_allclose(last.v_d, v_d, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(last.v_d_dot, v_d_dot, rtol=1e-10, atol=1e-10)
        expected = (-ctrl.k2 * (obs["qvel"] - v_d) - l_prime * phi / delta + last.compensation.sum(axis=0))
        np.testing.assert_allclose(torque, np.clip(expected, -ctrl.torque_limits, ctrl.torque_limits),
                                   rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------------------------
# Safety, validation and determinism
# ------------------------------------------------------------------------------------------


def _obs(n: int = 2, t: float = 0.0, **overrides) -> dict[str, np.ndarray]:
    obs = {"qpos": np.zeros(n), "qvel": np.zeros(n), "q_ref": np.zeros(n), "qd_ref": np.zeros(n),
           "qdd_ref": np.zeros(n), "time": np.array([t])}
    obs.update(overrides)
    return obs


@pytest.mark.parametrize("key", ["qpos", "qvel", "q_ref", "qd_ref", "qdd_ref"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf_in_the_observation_raises(key, bad):
    ctrl = two_link_controller()
    value = np.zeros(2)
    value[1] = bad
    with pytest.raises(ControlInputError, match=MESSAGES["nonfinite"].format(key=key).replace("(", r"\(")):
        ctrl.step(_obs(**{key: value}))
    with pytest.raises(ValueError, match="NaN or inf"):
        ctrl.step(_obs(time=np.array([np.nan])))


def test_reference_of_the_wrong_dimension_raises():
    ctrl = two_link_controller()
    with pytest.raises(ControlInputError, match=r"'q_ref' must have shape \(2,\), got \(3,\)"):
        ctrl.step(_obs(q_ref=np.zeros(3)))
    with pytest.raises(ControlInputError, match="lacks 'qdd_ref'"):
        ctrl.step({k: v for k, v in _obs().items() if k != "qdd_ref"})
    baxter = baxter_controller(dt=0.001)
    with pytest.raises(ValueError, match=r"'qpos' must have shape \(7,\)"):
        baxter.step(_obs(2))


def test_time_must_advance_by_dt():
    ctrl = two_link_controller()
    ctrl.step(_obs(t=0.0))
    with pytest.raises(ControlInputError, match="dt = 0.001 s"):
        ctrl.step(_obs(t=0.01))
    with pytest.raises(ControlInputError, match="call reset"):
        ctrl.step(_obs(t=-1.0))


def test_initial_error_outside_the_envelope_is_refused_or_widened():
    ctrl = two_link_controller()
    with pytest.raises(InitialErrorError, match=r"joint 1: e\(0\) = -0.25 rad"):
        ctrl.step(_obs(qpos=np.array([0.0, -0.25])))
    wide = AdaptiveNeuralController(joint_limits=np.array([[-3.0, 3.0]] * 2), velocity_limits=np.ones(2),
                                    torque_limits=np.full(2, 10.0), dt=0.001, widen_envelope=True)
    torque = wide.step(_obs(qpos=np.array([0.0, -0.25])))
    assert wide.delta0_ == pytest.approx(0.25 / 0.8) and np.all(np.isfinite(torque))


def test_error_leaving_the_envelope_never_gives_nan_and_is_counted():
    ctrl = two_link_controller()
    ctrl.step(_obs(qpos=np.array([0.01, -0.01])))
    for k, jump in enumerate([0.5, 3.0, -2.0], start=1):                 # far outside delta(t) ~ 0.2
        torque = ctrl.step(_obs(t=k * 0.001, qpos=np.array([jump, -jump]), qvel=np.array([50.0, -50.0])))
        assert np.all(np.isfinite(torque)) and np.all(np.abs(torque) <= ctrl.torque_limits)
        assert np.all(np.isfinite(ctrl.last_.v_d_dot))
    assert ctrl.n_violations_ == 3 and ctrl.n_clipped_ > 0
    assert ctrl.n_held_ == 3                                   # anti-windup: weights held meanwhile


def test_same_seed_and_inputs_give_bit_identical_torques():
    first = run_two_link(two_link_controller(), 0.5, seed=4)
    second = run_two_link(two_link_controller(), 0.5, seed=4)
    np.testing.assert_array_equal(first["torque"], second["torque"])
    ctrl = two_link_controller()
    third = run_two_link(ctrl, 0.2, seed=4)
    ctrl.reset()
    fourth = run_two_link(ctrl, 0.2, seed=4)                   # reset() restores the initial state
    np.testing.assert_array_equal(third["torque"], fourth["torque"])


def _baxter_observations(n_steps: int, seed: int, jumps: dict[int, float] | None = None) -> list[dict]:
    """A wobbling reference near Baxter's home pose and noisy measurements; ``jumps`` adds rad to
    joint 1 at some steps (envelope violations)."""
    rng = np.random.default_rng(seed)
    home = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
    out = []
    for k in range(n_steps):
        t = k * 0.001
        q_ref = home + 0.1 * np.sin(2 * t + np.arange(7))
        qd_ref = 0.2 * np.cos(2 * t + np.arange(7))
        qdd_ref = -0.4 * np.sin(2 * t + np.arange(7))
        q = q_ref + rng.normal(0, 0.01, 7)
        q[1] += (jumps or {}).get(k, 0.0)
        out.append({"qpos": q, "qvel": qd_ref + rng.normal(0, 0.2, 7), "q_ref": q_ref, "qd_ref": qd_ref,
                    "qdd_ref": qdd_ref, "time": np.array([t])})
    return out


def test_compiled_controller_equals_the_plain_one_on_baxter_with_clipping_and_violations():
    observations = _baxter_observations(150, seed=1, jumps={60: 0.5, 61: 0.4, 100: -0.6})
    torques, counts = {}, {}
    for implementation in ("fast", "plain"):
        ctrl = baxter_controller(torque_limits=np.full(7, 4.0), implementation=implementation,
                                                   network=NetworkConfig(weight_dtype="float64"))
        torques[implementation] = np.array([ctrl.step(obs) for obs in observations])
        counts[implementation] = (ctrl.n_steps_, ctrl.n_violations_, ctrl.n_clipped_, ctrl.n_held_,
                                  ctrl.n_violations_per_joint_.tolist(), ctrl.n_clipped_per_joint_.tolist())
    assert counts["fast"] == counts["plain"]
    assert counts["fast"][1] == 3 and 0 < counts["fast"][2] and counts["fast"][3] > 3   # violated, clipped, held
    np.testing.assert_allclose(torques["fast"], torques["plain"], rtol=0, atol=1e-11 * 4.0)


def test_float32_controller_is_bit_identical_run_to_run():
    observations = _baxter_observations(100, seed=2)                # 3 flushes
    runs = []
    for _ in range(2):
        ctrl = baxter_controller()
        runs.append(np.array([ctrl.step(obs) for obs in observations]))
        ctrl.reset()
        runs.append(np.array([ctrl.step(obs) for obs in observations]))
    for run in runs[1:]:
        np.testing.assert_array_equal(run, runs[0])


def test_other_observation_types_take_the_checked_path_with_the_same_result():
    observations = _baxter_observations(40, seed=3)
    reference = baxter_controller()
    converted = baxter_controller()
    for k, obs in enumerate(observations):
        expected = reference.step(obs)
        if k % 3 == 0:
            other = {key: value.tolist() for key, value in obs.items()}                  # lists
        elif k % 3 == 1:
            other = {key: np.repeat(value, 2)[::2] for key, value in obs.items()}        # strided views
        else:
            other = {key: value.copy() for key, value in obs.items()}
            for value in other.values():
                value.setflags(write=False)                                              # read-only
        np.testing.assert_array_equal(converted.step(other), expected)
    np.testing.assert_array_equal(converted.last_.compensation, reference.last_.compensation)


@pytest.mark.parametrize("key", ["qpos", "qvel", "q_ref", "qd_ref", "qdd_ref", "time"])
def test_bad_observation_after_the_first_step_raises_and_changes_nothing(key):
    observations = _baxter_observations(6, seed=4)
    reference, ctrl = baxter_controller(), baxter_controller()
    for obs in observations[:3]:
        reference.step(obs)
        ctrl.step(obs)
    bad = dict(observations[3])
    value = bad[key].copy()
    value[-1] = np.nan
    with pytest.raises(ControlInputError, match=f"'{key}' contains NaN or inf"):
        ctrl.step({**bad, key: value})
    if key != "time":
        with pytest.raises(ControlInputError, match=rf"'{key}' must have shape \(7,\), got \(6,\)"):
            ctrl.step({**bad, key: bad[key][:6].copy()})
    else:
        with pytest.raises(ControlInputError, match=r"'time' must have shape \(1,\)"):
            ctrl.step({**bad, key: np.zeros(2)})
    for obs in observations[3:]:
        np.testing.assert_array_equal(ctrl.step(obs), reference.step(obs))
    assert ctrl.n_steps_ == reference.n_steps_ == 6


def test_last_is_none_before_the_first_step_and_after_reset():
    ctrl = two_link_controller()
    assert ctrl.last_ is None
    ctrl.step(_obs())
    assert ctrl.last_ is not None and ctrl.last_.time == 0.0
    ctrl.reset()
    assert ctrl.last_ is None and ctrl.n_steps_ == 0


def test_reading_the_weights_does_not_change_later_torques():
    rng = np.random.default_rng(8)
    blocks = input_blocks(np.array([[-1.0, 1.0]] * 3), np.ones(3), 2 * np.ones(3), 3, 1.0)
    quiet, watched = (FastDynamicsNetworks(blocks, 0.001, NetworkConfig(flush_every=8)) for _ in range(2))
    for step in range(40):
        inputs = [rng.normal(size=3) for _ in range(4)]
        np.testing.assert_array_equal(quiet.estimate(*inputs), watched.estimate(*inputs))
        e_v = rng.normal(size=3)
        quiet.update(e_v)
        watched.update(e_v)
        if step % 3 == 0:
            watched.column_norms("G")
            watched.weights("C")


def test_bad_configuration_is_rejected():
    with pytest.raises(InvalidInputError, match="joint_limits must have shape"):
        AdaptiveNeuralController(joint_limits=np.zeros(3), velocity_limits=np.ones(3), torque_limits=np.ones(3),
                                 dt=0.001)
    with pytest.raises(InvalidInputError, match="k2 must be"):
        baxter_controller(gains=ControllerGains(k2=(1.0, 2.0)))
    with pytest.raises(InvalidInputError, match="delta_inf"):
        Envelope(delta0=0.1, delta_inf=0.2)
    with pytest.raises(InvalidInputError, match="weight_dtype"):
        NetworkConfig(weight_dtype="float16")


def test_computed_torque_holds_the_nominal_arm_still():
    ctrl = baxter_computed_torque(dt=0.001)
    q = np.array([-0.8, -1.2, 0.0, 1.6, 0.0, 1.2, 0.0])
    from envs.robot import BaxterConfig, BaxterPhysics

    physics = BaxterPhysics.from_config(BaxterConfig(payload_mass=0.0))
    torque = ctrl.step(_obs(7, qpos=q, q_ref=q))
    np.testing.assert_allclose(torque, physics.holding_torque(q), atol=1e-9)


# ------------------------------------------------------------------------------------------
# BaxterTrack-v0 (section V-A)
# ------------------------------------------------------------------------------------------


def test_baxter_circle_error_after_the_first_period_is_within_004_rad():
    metrics = evaluate_tracking("BaxterTrack-v0", controller="rbfnn", duration=6.0, seed=0).to_dict()
    assert metrics["max_abs_error_after_transient"].shape == (7,)
    assert np.all(metrics["max_abs_error_after_transient"] <= 0.04)
    assert metrics["within_band_after_transient"]
    assert metrics["envelope_violations"] == 0
    assert metrics["clipped_torque_fraction"] == 0.0
    assert np.all(np.abs(metrics["error"]) < metrics["delta"][:, None])
    assert metrics["w_g_column_norms"].shape == (600, 7) and metrics["w_g_column_norms"][-1].max() > 0
    for key in ("t", "q", "q_ref", "tau", "compensation", "peak_torque", "rms_error", "real_time_factor"):
        assert key in metrics
