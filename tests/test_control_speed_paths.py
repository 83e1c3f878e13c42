"""The controller's fast path without BLAS, and the per-joint barrier weight of eq. (36).

* The compiled step multiplies by the weights with its own loops (``dmp_pipeline.control._kernels``):
  its torques must not depend on the BLAS thread pool (the BLAS products they replace did:
  OpenBLAS splits a product differently with 1 and 2 threads), and the float32 fast path must
  stay within the documented 5e-7 (relative) of the float64 plain transcription.
* ``ControllerGains.barrier`` is ``k_b`` of eq. (36), a float or one value per joint, in both
  implementations.

(Speed is measured in ``benchmarks/bench_control.py``, never here.)
"""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from dmp_pipeline.control import ControllerGains, Envelope, NetworkConfig
from dmp_pipeline.control.transform import branch_bounds, clamp_ratio, transform_l, transform_l_derivative
from dmp_pipeline.errors import InvalidInputError
from envs.robot import baxter_controller, baxter_gains

HOME = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])           # Baxter's left arm, rad
BARRIERS = (0.5, 1.0, 2.0, 1.5, 0.25, 3.0, 0.75)                    # N·m·rad, one per joint


def observations(n_steps: int, seed: int, jumps: dict[int, float] | None = None) -> list[dict]:
    """A wobbling reference near Baxter's home pose with noisy measurements (1 ms steps);
    ``jumps`` adds rad to joint 1 at some steps (envelope violations)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_steps):
        t = k * 0.001
        phase = 2 * t + np.arange(7)
        q_ref, qd_ref, qdd_ref = HOME + 0.1 * np.sin(phase), 0.2 * np.cos(phase), -0.4 * np.sin(phase)
        q = q_ref + rng.normal(0, 0.01, 7)
        q[1] += (jumps or {}).get(k, 0.0)
        out.append({"qpos": q, "qvel": qd_ref + rng.normal(0, 0.2, 7), "q_ref": q_ref, "qd_ref": qd_ref,
                    "qdd_ref": qdd_ref, "time": np.array([t])})
    return out


def run(ctrl, obs: list[dict]) -> np.ndarray:
    """Torques of every step, shape (steps, n)."""
    return np.array([ctrl.step(o) for o in obs])


# ------------------------------------------------------------------------------------------
# The fast path without BLAS
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_fast_torques_do_not_depend_on_the_blas_thread_pool(dtype):
    obs = observations(130, seed=3)                                  # 4 flushes (every 32 steps)
    torques = {}
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api="blas"):
            torques[threads] = run(baxter_controller(network=NetworkConfig(weight_dtype=dtype)), obs)
    np.testing.assert_array_equal(torques[1], torques[2])
    assert np.abs(torques[1]).max() > 0.1                            # a real torque, not all zero


def test_float32_fast_path_stays_within_5e_7_of_the_float64_plain_transcription():
    obs = observations(330, seed=6)                                  # 10 flushes, then 10 pending updates
    fast = baxter_controller()                                       # float32 weights (the default)
    plain = baxter_controller(implementation="plain")
    tau_fast, comp_fast, tau_plain, comp_plain = [], [], [], []
    for o in obs:
        tau_fast.append(fast.step(o))
        comp_fast.append(fast.last_.compensation.sum(axis=0))
        tau_plain.append(plain.step(o))
        comp_plain.append(plain.last_.compensation.sum(axis=0))
    for ours, ref in ((tau_fast, tau_plain), (comp_fast, comp_plain)):
        ours, ref = np.array(ours), np.array(ref)
        worst = (np.abs(ours - ref).max(axis=0) / np.abs(ref).max(axis=0)).max()   # worst joint
        assert worst <= 5e-7, worst
    assert np.abs(np.array(comp_plain)).max() > 1e-3                # the networks did learn something


def test_flush_of_the_fast_networks_keeps_every_weight_of_the_plain_ones():
    """Baxter's block widths (112, 56, 7, 7: pairs of weight rows and a single last row) and a
    buffer of 32 pending steps (groups of four), in float64: weights equal to rounding."""
    obs = observations(70, seed=9)                                   # 2 flushes and 6 pending steps
    fast = baxter_controller(network=NetworkConfig(weight_dtype="float64"))
    plain = baxter_controller(implementation="plain")
    run(fast, obs)
    run(plain, obs)
    for name in ("M", "C", "G", "r"):
        expected = plain.networks.weights(name)
        np.testing.assert_allclose(fast.networks.weights(name), expected, rtol=0,
                                   atol=1e-12 * np.abs(expected).max())
    fast.networks.flush()                                            # the 6 pending steps into the weights
    np.testing.assert_allclose(fast.networks.weights("r"), plain.networks.weights("r"), rtol=0,
                               atol=1e-12 * np.abs(plain.networks.weights("r")).max())


# ------------------------------------------------------------------------------------------
# Per-joint barrier weight k_b of eq. (36)
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("implementation", ["fast", "plain"])
def test_equal_per_joint_barriers_give_the_scalars_torques_to_the_bit(implementation):
    obs = observations(80, seed=1, jumps={40: 0.5})                  # flushes and an envelope violation
    for value in (1.0, 2.5):
        scalar = baxter_controller(gains=ControllerGains(k1=5.0, k2=baxter_gains().k2, barrier=value),
                                   implementation=implementation)
        per_joint = baxter_controller(gains=ControllerGains(k1=5.0, k2=baxter_gains().k2, barrier=(value,) * 7),
                                      implementation=implementation)
        np.testing.assert_array_equal(run(per_joint, obs), run(scalar, obs))
        np.testing.assert_array_equal(per_joint.barrier, np.full(7, value))


@pytest.mark.parametrize("implementation", ["fast", "plain"])
def test_per_joint_barrier_is_eq_36_joint_by_joint(implementation):
    ctrl = baxter_controller(gains=ControllerGains(k1=5.0, k2=baxter_gains().k2, barrier=BARRIERS),
                             implementation=implementation, network=NetworkConfig(weight_dtype="float64"))
    kb = np.array(BARRIERS)
    for k, obs in enumerate(observations(40, seed=2)):
        torque = ctrl.step(obs)
        last = ctrl.last_
        delta = Envelope().derivatives(obs["time"][0])[0]
        e = obs["qpos"] - obs["q_ref"]
        if k == 0:
            lo, hi = branch_bounds(e, 1.0)
        z, _, _ = clamp_ratio(e / delta, lo, hi)
        phi, l_prime = transform_l(z, lo, hi), transform_l_derivative(z, lo, hi)
        expected = -ctrl.k2 * last.e_v - kb * l_prime * phi / delta + last.compensation.sum(axis=0)   # eq. (36)
        np.testing.assert_allclose(torque, np.clip(expected, -ctrl.torque_limits, ctrl.torque_limits),
                                   rtol=1e-12, atol=1e-12)


def test_per_joint_barrier_fast_equals_plain():
    obs = observations(100, seed=4, jumps={50: 0.5})
    gains = ControllerGains(k1=5.0, k2=baxter_gains().k2, barrier=BARRIERS)
    fast = run(baxter_controller(gains=gains, network=NetworkConfig(weight_dtype="float64")), obs)
    plain = run(baxter_controller(gains=gains, implementation="plain"), obs)
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-11 * np.abs(plain).max())
    scalar = run(baxter_controller(), obs)                           # k_b = 1 on every joint
    assert np.abs(fast - scalar).max() > 1e-6                        # the weights reach the torque


@pytest.mark.parametrize("barrier, message", [
    ((1.0, 2.0), r"^barrier must be a scalar or have shape \(7,\), got \(2,\)$"),
    ((1.0,) * 6 + (0.0,), r"^barrier must be finite and > 0, got \[1\.0, .*, 0\.0\]$"),
    (-1.0, r"^barrier must be finite and > 0, got \[-1\.0, "),
    ((1.0,) * 6 + (float("nan"),), r"^barrier must be finite and > 0, got \[.*nan\]$"),
    (float("inf"), r"^barrier must be finite and > 0"),
    ("stiff", r"^barrier must be a number or 7 numbers, got 'stiff'$"),
    (True, r"^barrier must be a number or 7 numbers, got True$"),
])
def test_bad_barrier_is_rejected_with_a_one_line_message(barrier, message):
    for implementation in ("fast", "plain"):
        with pytest.raises(InvalidInputError, match=message) as error:
            baxter_controller(gains=ControllerGains(barrier=barrier), implementation=implementation)
        assert "\n" not in str(error.value)
