"""The DMP maths of eqs. (1)-(5): dmp_pipeline.dmp pure functions."""

from __future__ import annotations

import numpy as np
import pytest

from dmp_pipeline import dmp
from dmp_pipeline.dmp import DMPParameters

PARAMS = DMPParameters()          # the paper's l1 = 25, l2 = 10, alpha1 = alpha2 = 8
START = np.array([0.0, 1.0, -0.4])
GOAL = np.array([1.0, -0.5, -0.4 + 1e-3])


def smooth_forcing(zeta3: np.ndarray) -> np.ndarray:
    """A smooth forcing term f(zeta3) for three DOFs, shape (T, 3)."""
    zeta3 = np.asarray(zeta3, dtype=float)
    return np.column_stack([10.0 * np.sin(3.0 * zeta3), 5.0 * np.cos(2.0 * zeta3),
                            -4.0 * zeta3 ** 2])


def analytic_demo(t: np.ndarray, tau: float):
    """Positions, velocities and accelerations of a smooth 2-DOF demo starting and ending at rest.

    q = a + b * minimum_jerk(s) + c * s^3 (1 - s)^3 with s = t / tau, derivatives in closed form.
    """
    s = t / tau
    a, b, c = np.array([0.3, -0.2]), np.array([0.8, -0.5]), np.array([2.0, 3.0])
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    mj_d = (30 * s**2 - 60 * s**3 + 30 * s**4) / tau
    mj_dd = (60 * s - 180 * s**2 + 120 * s**3) / tau**2
    bump = s**3 * (1 - s) ** 3
    bump_d = (3 * s**2 * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2) / tau
    bump_dd = (6 * s * (1 - s) ** 3 - 18 * s**2 * (1 - s) ** 2 + 6 * s**3 * (1 - s)) / tau**2
    q = a + b * mj[:, None] + c * bump[:, None]
    qd = b * mj_d[:, None] + c * bump_d[:, None]
    qdd = b * mj_dd[:, None] + c * bump_dd[:, None]
    return q, qd, qdd


# --------------------------------------------------------------------------- canonical & goal systems
def test_phase_closed_form_solves_canonical_system():
    tau = 2.0
    t = np.linspace(0.0, tau, 2001)
    zeta3 = dmp.phase(t, tau, PARAMS.alpha1)
    assert zeta3[0] == 1.0
    assert zeta3[-1] == pytest.approx(np.exp(-PARAMS.alpha1), rel=1e-12)
    assert np.all(np.diff(zeta3) < 0)
    # tau dzeta3/dt = -alpha1 zeta3 (eq. 1c), checked with central differences
    derivative = np.gradient(zeta3, t)[1:-1]
    np.testing.assert_allclose(tau * derivative, -PARAMS.alpha1 * zeta3[1:-1], rtol=1e-4)


def test_goal_state_closed_form_solves_goal_system():
    tau = 1.5
    t = np.linspace(0.0, 3 * tau, 3001)
    zeta4 = dmp.goal_state(t, tau, PARAMS.alpha2, START, GOAL)
    assert zeta4.shape == (t.size, 3)
    np.testing.assert_array_equal(zeta4[0], START)
    np.testing.assert_allclose(zeta4[-1], GOAL, atol=1e-9)
    derivative = np.gradient(zeta4, t, axis=0)[1:-1]
    np.testing.assert_allclose(tau * derivative, -PARAMS.alpha2 * (zeta4[1:-1] - GOAL),
                               rtol=1e-4, atol=1e-9)


# --------------------------------------------------------------------------- stability with f = 0
def test_zero_forcing_converges_to_goal():
    tau = 1.0
    t = np.linspace(0.0, 3 * tau, 3001)
    q, qd, _ = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, np.zeros((t.size, 3)))
    amplitude = np.abs(GOAL - START)
    error = np.abs(q - GOAL)
    # measured: relative error 1.2e-5 at t = 3 tau, 0.08 at t = tau
    assert np.all(error[-1] <= 1e-4 * amplitude)
    assert np.all(np.abs(qd[-1]) <= 1e-3 * amplitude / tau)
    assert np.all(error[1000] > error[-1])          # still converging at t = tau
    np.testing.assert_array_equal(q[0], START)


def test_zero_forcing_fast_path_matches_reference_over_long_horizon():
    tau = 1.0
    t = np.linspace(0.0, 3 * tau, 601)
    forcing = np.zeros((t.size, 3))
    q, qd, _ = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing)
    q_ref, qd_ref = dmp.integrate_reference(t, START, GOAL, tau, PARAMS, GOAL - START,
                                            lambda z: np.zeros((z.size, 3)), substeps=4)
    np.testing.assert_allclose(q, q_ref, atol=1e-4)
    np.testing.assert_allclose(q[-1], q_ref[-1], atol=1e-6)


@pytest.mark.parametrize("l2", [5.0, 10.0, 20.0])
@pytest.mark.parametrize("alpha2", [2.0, 8.0, 40.0])
def test_critically_damped_approach_is_monotone(l2, alpha2):
    params = DMPParameters(l1=l2**2 / 4.0, l2=l2, alpha1=8.0, alpha2=alpha2)
    tau = 1.0
    t = np.linspace(0.0, 3 * tau, 3001)
    q, qd, _ = dmp.integrate(t, START, GOAL, tau, params, GOAL - START, np.zeros((t.size, 3)))
    direction = np.sign(GOAL - START)
    progress = (q - START) * direction                 # distance travelled towards the goal
    assert np.all(np.diff(progress, axis=0) >= -1e-12)
    assert np.all(qd * direction >= -1e-12)
    assert np.all(progress <= np.abs(GOAL - START) + 1e-12)    # no overshoot


def test_underdamped_spring_overshoots():
    """Control for the monotonicity test: with l1 > l2^2/4 the same check fails."""
    params = DMPParameters(l1=100.0, l2=5.0)
    t = np.linspace(0.0, 3.0, 3001)
    q, _, _ = dmp.integrate(t, START, GOAL, 1.0, params, GOAL - START, np.zeros((t.size, 3)))
    progress = (q - START) * np.sign(GOAL - START)
    assert np.max(progress[:, 0] - np.abs(GOAL - START)[0]) > 0.1


# --------------------------------------------------------------------------- eq. (5) is the inverse of eq. (4)
def test_forcing_targets_fed_back_reproduce_demo():
    tau = 2.0
    t = np.linspace(0.0, tau, 2001)
    q, qd, qdd = analytic_demo(t, tau)
    scale = q[-1] - q[0]
    targets = dmp.forcing_targets(t, q, qd, qdd, tau, PARAMS, scale)
    assert targets.shape == q.shape
    assert np.all(np.isfinite(targets))
    q_out, qd_out, qdd_out = dmp.integrate(t, q[0], q[-1], tau, PARAMS, scale, targets,
                                           terminal_correction=False)
    # measured: 1.1e-7 in q, 5e-7 in qd, 2.5e-6 in qdd (first-order-hold interpolation error)
    assert np.max(np.abs(q_out - q)) < 1e-5
    assert np.max(np.abs(qd_out - qd)) < 1e-4
    assert np.max(np.abs(qdd_out - qdd)) < 1e-3


def test_forcing_targets_match_eq5_literally():
    tau = 1.3
    t = np.linspace(0.0, tau, 301)
    q, qd, qdd = analytic_demo(t, tau)
    scale = np.array([0.7, -1.0])
    targets = dmp.forcing_targets(t, q, qd, qdd, tau, PARAMS, scale)
    zeta3 = np.exp(-PARAMS.alpha1 * t / tau)[:, None]
    zeta4 = q[-1] + (q[0] - q[-1]) * np.exp(-PARAMS.alpha2 * t / tau)[:, None]
    expected = (tau**2 * qdd - (PARAMS.l1 * (zeta4 - q) - PARAMS.l2 * tau * qd)) / (scale * zeta3)
    np.testing.assert_allclose(targets, expected, rtol=1e-12, atol=1e-9)


# --------------------------------------------------------------------------- fast path vs plain RK4
def test_integrate_matches_rk4_reference_for_smooth_forcing():
    tau = 1.0
    t = np.linspace(0.0, tau, 2001)
    forcing = smooth_forcing(dmp.phase(t, tau, PARAMS.alpha1))
    q, qd, _ = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing)
    q_ref, qd_ref = dmp.integrate_reference(t, START, GOAL, tau, PARAMS, GOAL - START,
                                            smooth_forcing, substeps=1)
    # measured: 6.1e-7 in q, 4.7e-6 in qd (dt = 0.5 ms; the error is O(dt^2), see below)
    assert np.max(np.abs(q - q_ref)) < 1e-6
    assert np.max(np.abs(qd - qd_ref)) < 1e-5


def test_integrate_error_is_second_order_in_dt():
    tau = 1.0
    errors = []
    for n in (251, 501):
        t = np.linspace(0.0, tau, n)
        forcing = smooth_forcing(dmp.phase(t, tau, PARAMS.alpha1))
        q, _, _ = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing)
        q_ref, _ = dmp.integrate_reference(t, START, GOAL, tau, PARAMS, GOAL - START,
                                           smooth_forcing, substeps=4)
        errors.append(np.max(np.abs(q - q_ref)))
    assert 3.0 < errors[0] / errors[1] < 5.0            # measured 4.00


def test_integrate_accelerations_consistent_with_positions():
    tau = 1.0
    t = np.linspace(0.0, tau, 4001)
    forcing = smooth_forcing(dmp.phase(t, tau, PARAMS.alpha1))
    q, qd, qdd = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[2:-2], qd[2:-2], atol=1e-5)
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[2:-2], qdd[2:-2], atol=1e-3)
    np.testing.assert_array_equal(qd[0], 0.0)


def test_linear_response_is_exact_for_a_step_input():
    """Critically damped y'' = -w^2 y - 2 w y' + c from rest: y = c/w^2 (1 - (1 + w t) e^{-w t})."""
    tau = 0.8
    t = np.linspace(0.0, 2.0, 41)            # coarse grid: the scheme is exact for linear inputs
    c = np.array([3.0, -7.0])
    y, yd = dmp.linear_response(t, tau, PARAMS, np.tile(c, (t.size, 1)))
    omega = PARAMS.l2 / (2.0 * tau)
    expected = c / omega**2 * (1.0 - (1.0 + omega * t[:, None]) * np.exp(-omega * t[:, None]))
    expected_d = c * t[:, None] * np.exp(-omega * t[:, None])
    np.testing.assert_allclose(y, expected, atol=1e-12)
    np.testing.assert_allclose(yd, expected_d, atol=1e-12)


# --------------------------------------------------------------------------- terminal correction
def test_terminal_correction_ends_exactly_at_goal_and_is_bounded():
    tau = 1.0
    t = np.linspace(0.0, tau, 1001)
    forcing = smooth_forcing(dmp.phase(t, tau, PARAMS.alpha1))
    raw = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing)
    corrected = dmp.integrate(t, START, GOAL, tau, PARAMS, GOAL - START, forcing,
                              terminal_correction=True)
    residual = raw[0][-1] - GOAL
    assert np.all(np.abs(residual[:2]) > 1e-2)             # eq. (4) alone is not at the goal at t = tau
    np.testing.assert_allclose(corrected[0][-1], GOAL, atol=1e-12)
    np.testing.assert_array_equal(corrected[0][0], START)
    assert np.all(np.abs(corrected[0] - raw[0]) <= np.abs(residual) + 1e-12)
    np.testing.assert_allclose(corrected[1][[0, -1]], raw[1][[0, -1]], atol=1e-12)
    np.testing.assert_allclose(corrected[2][[0, -1]], raw[2][[0, -1]], atol=1e-9)
    # derivatives of the corrected motion stay consistent
    np.testing.assert_allclose(np.gradient(corrected[0], t, axis=0)[2:-2], corrected[1][2:-2],
                               atol=1e-4)


def test_minimum_jerk_blend_boundary_conditions():
    b, bd, bdd = dmp.minimum_jerk_blend(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(b, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(bd[[0, 2]], 0.0)
    np.testing.assert_allclose(bdd, 0.0, atol=1e-12)
    u = np.linspace(0, 1, 1001)
    b, bd, _ = dmp.minimum_jerk_blend(u)
    np.testing.assert_allclose(np.gradient(b, u)[1:-1], bd[1:-1], atol=1e-4)
