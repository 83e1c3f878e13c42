"""Goal-filtered discrete DMP maths: eqs. (1)-(5), as pure array functions.

One DMP per degree of freedom; all functions broadcast over DOFs along the last
axis. Time ``t`` is in seconds, ``tau`` (the paper's tau_s) is the motion's
duration in seconds: every demonstration is time-normalised by its own duration,
so demonstrations of different lengths share one phase, ``xi_3 = exp(-alpha1 t /
tau)``, which runs from 1 at the start to exp(-alpha1) at the end.

Integration scheme (:func:`integrate`): the transformation system (4) is linear
and time-invariant in (zeta_1, zeta_2) once its input ``l1 zeta_4 + s zeta_3 f``
is known, and zeta_3, zeta_4 have closed forms. We discretise it *exactly* with a
first-order hold on that input (matrix exponential of the augmented system) and
evaluate the resulting second-order recurrence as an IIR filter
(:func:`scipy.signal.lfilter`). The only approximation is the piecewise-linear
interpolation of the forcing input between samples (error O(dt^2)); there is no
Python loop over time steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from .validation import check_number


@dataclass(frozen=True)
class DMPParameters:
    """Constants of eqs. (1)-(4); defaults are the paper's experiments (Sec. V-B1).

    ``l1 = l2**2 / 4`` makes the spring-damper critically damped.
    """

    l1: float = 25.0
    l2: float = 10.0
    alpha1: float = 8.0
    alpha2: float = 8.0

    def __post_init__(self) -> None:
        for name in ("l1", "l2", "alpha1", "alpha2"):
            check_number(f"DMP parameter {name}", getattr(self, name), minimum=0.0, strict_minimum=True)


def phase(t: np.ndarray, tau: float, alpha1: float) -> np.ndarray:
    """Canonical system (1c), tau_s dzeta3/dt = -alpha1 zeta3, zeta3(0) = 1, in closed form."""
    return np.exp(-alpha1 * np.asarray(t, dtype=float) / tau)


def goal_state(t: np.ndarray, tau: float, alpha2: float, start: np.ndarray,
               goal: np.ndarray) -> np.ndarray:
    """Goal system (3), zeta4(0) = theta_0, in closed form: shape (T, n_dof)."""
    decay = np.exp(-alpha2 * np.asarray(t, dtype=float) / tau)[:, None]
    return goal + (start - goal) * decay


def forcing_targets(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: float,
                    params: DMPParameters, scale: np.ndarray) -> np.ndarray:
    """Forcing-term targets f_t of eq. (5) for one demonstration.

    ``t`` (T,) s; ``q, qd, qdd`` (T, n_dof); ``scale`` (n_dof,) is the amplitude
    theta_T - theta_1 (or 1 for a DOF under the unit-scaling rule, see
    :class:`dmp_pipeline.models.DMPModel`). Returns f of shape (T, n_dof).
    """
    zeta3 = phase(t, tau, params.alpha1)[:, None]
    zeta4 = goal_state(t, tau, params.alpha2, q[0], q[-1])
    spring = params.l1 * (zeta4 - q) - params.l2 * tau * qd
    return (tau * tau * qdd - spring) / (scale * zeta3)


def _expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring with an order-16 Taylor series.

    Accurate to machine precision for the 4x4 systems used here and ~100x
    cheaper than :func:`scipy.linalg.expm`'s general Pade path at this size.
    """
    norm = float(np.max(np.sum(np.abs(matrix), axis=1)))
    squarings = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    scaled = matrix / 2.0**squarings
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for order in range(1, 17):
        term = term @ scaled / order
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def _foh_recurrence(h: float, tau: float, params: DMPParameters) -> tuple[np.ndarray, ...]:
    """Exact first-order-hold discretisation of y'' = -(l1/tau^2) y - (l2/tau) y' + w(t)."""
    system = np.zeros((4, 4))
    system[0, 1] = 1.0
    system[1, 0] = -params.l1 / tau**2
    system[1, 1] = -params.l2 / tau
    system[1, 2] = 1.0
    system[2, 3] = 1.0
    transition = _expm(system * h)
    return transition[:2, :2], transition[:2, 2], transition[:2, 3] / h


def linear_response(t: np.ndarray, tau: float, params: DMPParameters,
                    w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Response of y'' = -(l1/tau^2) y - (l2/tau) y' + w(t) from rest at 0.

    ``t`` (T,) uniform grid in s, ``w`` (T, m) input samples (linear between
    samples). Returns ``y, y'`` each (T, m). Exact first-order-hold
    discretisation evaluated as one IIR filter (see the module docstring).
    """
    h = float(t[1] - t[0])
    transition, gain_hold, gain_ramp = _foh_recurrence(h, tau, params)
    # b_k: contribution of the input over step k to the state, shape (T-1, 2, m)
    b = (gain_hold[None, :, None] * w[:-1, None, :]
         + gain_ramp[None, :, None] * (w[1:] - w[:-1])[:, None, :])
    trace = float(np.trace(transition))
    det = float(np.linalg.det(transition))
    # Cayley-Hamilton: x_{k+2} = tr x_{k+1} - det x_k + b_{k+1} + (Phi - tr I) b_k
    c = np.zeros((t.size, 2, w.shape[1]))
    c[1] = b[0]
    if t.size > 2:
        c[2:] = b[1:] + np.einsum("ij,kjd->kid", transition - trace * np.eye(2), b[:-1])
    state = lfilter([1.0], [1.0, -trace, det], c, axis=0)
    return state[:, 0, :], state[:, 1, :]


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile b(s) = 10 s^3 - 15 s^4 + 6 s^5 of the progress ``s`` (any shape,
    clipped to [0, 1]: 0 before the motion, 1 after it); same shape as ``s``, unitless.

    The one implementation (the DMP's terminal correction, the synthetic demonstrations and the
    pouring and drawing tasks' plans all use it); derivatives: :func:`minimum_jerk_blend`.
    """
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def minimum_jerk_blend(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk blend b(u) (:func:`minimum_jerk`) and its derivatives db/du, d2b/du2.

    ``u`` of any shape, clipped to [0, 1] (outside it the blend is at rest: derivatives 0);
    returns three arrays of that shape. b(0) = 0, b(1) = 1, with zero first and second
    derivatives at both ends.
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return (minimum_jerk(u),
            30.0 * u**2 * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


def integrate(t: np.ndarray, start: np.ndarray, goal: np.ndarray, tau: float,
              params: DMPParameters, scale: np.ndarray, forcing: np.ndarray, *,
              terminal_correction: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll out eq. (4) from rest at ``start`` on the uniform grid ``t`` (T,).

    ``forcing`` (T, n_dof) holds f(zeta_3(t)) at the grid points; ``scale``
    (n_dof,) is the spatial scaling term (theta_g - theta_0, or 1 under the
    unit-scaling rule). Returns positions, velocities and accelerations, each
    (T, n_dof). Exact for a forcing input that is linear between samples.

    With ``terminal_correction`` the residual e = q(t_end) - goal of eq. (4) is
    blended out along the whole motion, q <- q - e b(t / t_end) with the
    minimum-jerk blend b (:func:`minimum_jerk_blend`), and qd, qdd get the
    matching derivatives. The motion then ends exactly at the goal; the
    correction never exceeds |e| in position, leaves the start and the final
    velocity untouched, and keeps the accelerations continuous. Eq. (4) alone
    only converges to the goal asymptotically: at t = tau its residual is set
    by how well the forcing term is learned (a few mrad for a BIC-chosen GMM).
    """
    t = np.asarray(t, dtype=float)
    zeta3 = phase(t, tau, params.alpha1)[:, None]
    # y = zeta1 - theta0 starts at rest at 0; its input w is (l1 (zeta4 - theta0) + s zeta3 f)/tau^2
    drive = (goal - start) * (1.0 - np.exp(-params.alpha2 * t / tau))[:, None]
    w = (params.l1 * drive + scale * zeta3 * forcing) / tau**2
    y, yd = linear_response(t, tau, params, w)
    q = start + y
    qdd = w - (params.l1 * y + params.l2 * tau * yd) / tau**2
    if terminal_correction:
        span = float(t[-1] - t[0])
        blend, blend_d, blend_dd = minimum_jerk_blend((t - t[0]) / span)
        residual = q[-1] - goal
        q = q - residual * blend[:, None]
        yd = yd - residual * blend_d[:, None] / span
        qdd = qdd - residual * blend_dd[:, None] / span**2
    return q, yd, qdd


def integrate_reference(t: np.ndarray, start: np.ndarray, goal: np.ndarray, tau: float,
                        params: DMPParameters, scale: np.ndarray, forcing_fn,
                        substeps: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Plain RK4 integration of eqs. (1), (3), (4) (the slow path, for tests).

    ``forcing_fn(zeta3)`` maps phases (m,) to forcing values (m, n_dof); the
    phase and goal systems are integrated numerically too. Returns positions
    and velocities at the grid ``t`` (each (T, n_dof)).
    """
    t = np.asarray(t, dtype=float)
    n_dof = np.size(start)
    state = np.concatenate([np.asarray(start, float), np.zeros(n_dof), [1.0],
                            np.asarray(start, float)])

    def derivative(x: np.ndarray) -> np.ndarray:
        z1, z2 = x[:n_dof], x[n_dof:2 * n_dof]
        z3, z4 = x[2 * n_dof], x[2 * n_dof + 1:]
        f = np.asarray(forcing_fn(np.array([z3])), dtype=float).reshape(n_dof)
        dz1 = z2 / tau
        dz2 = (params.l1 * (z4 - z1) - params.l2 * z2 + scale * z3 * f) / tau
        dz3 = -params.alpha1 * z3 / tau
        dz4 = -params.alpha2 * (z4 - goal) / tau
        return np.concatenate([dz1, dz2, [dz3], dz4])

    q_out = np.empty((t.size, n_dof))
    qd_out = np.empty((t.size, n_dof))
    q_out[0], qd_out[0] = state[:n_dof], state[n_dof:2 * n_dof] / tau
    for k in range(t.size - 1):
        h = (t[k + 1] - t[k]) / substeps
        for _ in range(substeps):
            k1 = derivative(state)
            k2 = derivative(state + 0.5 * h * k1)
            k3 = derivative(state + 0.5 * h * k2)
            k4 = derivative(state + h * k3)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        q_out[k + 1], qd_out[k + 1] = state[:n_dof], state[n_dof:2 * n_dof] / tau
    return q_out, qd_out
