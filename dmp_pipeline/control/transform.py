"""Prescribed-performance error transformation of the joint position controller (eqs. 30-35).

The joint error ``e = theta - theta_d`` (rad) is kept inside a shrinking envelope

    delta(t) = (delta0 - delta_inf) exp(-a t) + delta_inf                    [rad]   (eq. 30)

by working with the transformed error ``phi = L(e / delta)`` (eq. 34): ``L`` maps the
open interval of admissible ratios ``z = e / delta`` onto the real line, so a bounded
``phi`` means the error stays strictly inside the envelope (eq. 35). ``H`` is ``L``'s
inverse (eq. 31). Which interval applies to joint ``i`` depends on the sign of its
*initial* error ``e_i(0)``:

============== ===================================== ================================ ==============
``e_i(0)``     H(phi), eq. (31)                       L(z), eq. (32)                   z-interval
============== ===================================== ================================ ==============
``>= 0``       ``(exp(phi) - sigma) / (1 + exp(phi))`` ``ln((z + sigma) / (1 - z))``   ``(-sigma, 1)``
``< 0``        ``(sigma exp(phi) - 1) / (1 + exp(phi))`` ``ln((z + 1) / (sigma - z))``  ``(-1, sigma)``
============== ===================================== ================================ ==============

Both branches are written here with one pair of per-joint bounds: the interval is
``(-lo, hi)`` with ``(lo, hi) = (sigma, 1)`` for ``e(0) >= 0`` and ``(1, sigma)`` otherwise, and

    H(phi) = (hi exp(phi) - lo) / (1 + exp(phi)),    L(z) = ln((z + lo) / (hi - z)),
    dL/dz  = 1 / (z + lo) + 1 / (hi - z)                                               (eq. 37)

Eq. (35): ``-lo delta(t) < e(t) < hi delta(t)`` while ``phi`` is bounded. With the paper's
``sigma = 1`` both branches coincide (``H(phi) = tanh(phi / 2)``).

Safety (used by :class:`dmp_pipeline.control.AdaptiveNeuralController`): a simulated error
can still leave the envelope (torque saturation, an overwhelming disturbance), where ``L``
is undefined. :func:`clamp_ratio` keeps ``z`` a relative ``margin`` inside the interval,
``[-(1 - margin) lo, (1 - margin) hi]``, and flags every joint outside the open interval
as an envelope violation, so no NaN or inf can appear.

Pure array functions; every argument may be a scalar or an array of joints (shape ``(n,)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..validation import check_positive

#: Default clamp margin of :func:`clamp_ratio`: z is kept 1% of the bound inside the interval.
DEFAULT_CLAMP_MARGIN = 0.01


@dataclass(frozen=True)
class Envelope:
    """Performance envelope ``delta(t)`` (eq. 30) and the shape parameter ``sigma`` (eq. 31).

    Parameters (the paper's section V-A values are the defaults)
    ----------
    delta0 : float, default 0.2
        Initial envelope half-width ``delta(0)`` in rad.
    delta_inf : float, default 0.04
        Final envelope half-width in rad, ``0 < delta_inf <= delta0``.
    a : float, default 1.0
        Convergence rate in 1/s.
    sigma : float, default 1.0
        Asymmetry of the admissible interval: ``(-sigma, 1)`` (in units of ``delta``) for a
        joint starting with ``e(0) >= 0``, ``(-1, sigma)`` otherwise.
    """

    delta0: float = 0.2
    delta_inf: float = 0.04
    a: float = 1.0
    sigma: float = 1.0

    def __post_init__(self) -> None:
        for name in ("delta0", "delta_inf", "a", "sigma"):
            check_positive(f"envelope {name}", getattr(self, name))
        if self.delta_inf > self.delta0:
            raise InvalidInputError(
                f"envelope delta_inf ({self.delta_inf}) must not exceed delta0 ({self.delta0})")

    def delta(self, t: float | np.ndarray) -> float | np.ndarray:
        """``delta(t)`` in rad for ``t`` in s (eq. 30); vectorised over ``t``."""
        return (self.delta0 - self.delta_inf) * np.exp(-self.a * np.asarray(t, dtype=float)) + self.delta_inf

    def derivatives(self, t: float) -> tuple[float, float, float]:
        """``(delta, d delta / dt, d^2 delta / dt^2)`` at one time ``t`` (s): rad, rad/s, rad/s^2."""
        decay = (self.delta0 - self.delta_inf) * math.exp(-self.a * t)
        return decay + self.delta_inf, -self.a * decay, self.a * self.a * decay


def branch_bounds(e0: np.ndarray, sigma: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint bounds ``(lo, hi)`` of the admissible ratio interval ``(-lo, hi)`` (eqs. 31-32).

    ``(lo, hi) = (sigma, 1)`` where ``e0 >= 0`` and ``(1, sigma)`` where ``e0 < 0``.

    Parameters
    ----------
    e0 : array of shape (n,)
        Initial joint errors ``theta(0) - theta_d(0)`` in rad.
    sigma : float
        The envelope's ``sigma``.
    """
    e0 = np.asarray(e0, dtype=float)
    positive = e0 >= 0
    lo = np.where(positive, sigma, 1.0)
    hi = np.where(positive, 1.0, sigma)
    return lo, hi


def transform_h(phi: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``H(phi)`` of eq. (31): the ratio ``z = e / delta`` in ``(-lo, hi)`` for transformed error ``phi``.

    Evaluated as ``(lo + hi) s - lo`` with ``s = 1 / (1 + exp(-phi)) = (1 + tanh(phi / 2)) / 2``,
    which never overflows.
    """
    s = 0.5 * (1.0 + np.tanh(0.5 * np.asarray(phi, dtype=float)))
    return (lo + hi) * s - lo


def transform_l(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``L(z) = ln((z + lo) / (hi - z))`` of eq. (32), the inverse of :func:`transform_h`.

    ``z`` must lie in ``(-lo, hi)`` (use :func:`clamp_ratio` first); outside it the result is
    NaN or inf.
    """
    z = np.asarray(z, dtype=float)
    return np.log((z + lo) / (hi - z))


def transform_l_derivative(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``dL/dz = 1 / (z + lo) + 1 / (hi - z)``: the diagonal of ``Q_dot`` in eq. (37).

    Eq. (37) writes ``L_i'(H_i(phi_i))``; since ``H_i(phi_i) = z_i`` this is ``L_i'(z_i)``.
    It is >= ``4 / (lo + hi)`` everywhere (hence eq. 50 with ``lo + hi = 1 + sigma``).
    """
    z = np.asarray(z, dtype=float)
    return 1.0 / (z + lo) + 1.0 / (hi - z)


def clamp_ratio(z: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                margin: float = DEFAULT_CLAMP_MARGIN) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep ``z`` usable by :func:`transform_l`: ``(z_clamped, clamped, violated)``.

    ``z_clamped = clip(z, -(1 - margin) lo, (1 - margin) hi)``; ``clamped`` marks the joints
    that were moved, ``violated`` those outside the open envelope ``(-lo, hi)`` (eq. 35 broken).
    NaN in ``z`` is reported as violated and clamped to the upper bound.
    """
    z = np.asarray(z, dtype=float)
    low, high = -(1.0 - margin) * lo, (1.0 - margin) * hi
    finite = np.isfinite(z)
    z_safe = np.where(finite, z, high)
    z_clamped = np.clip(z_safe, low, high)
    clamped = (z_clamped != z_safe) | ~finite
    violated = ~finite | (z_safe <= -lo) | (z_safe >= hi)
    return z_clamped, clamped, violated


def error_bounds(delta: float | np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounds of eq. (35): ``(-lo delta, hi delta)`` in rad (broadcast over ``delta``)."""
    delta = np.asarray(delta, dtype=float)
    return -np.multiply.outer(delta, lo), np.multiply.outer(delta, hi)


def desired_velocity(e: np.ndarray, phi: np.ndarray, qd_ref: np.ndarray, delta: float,
                     delta_dot: float, k1: float | np.ndarray) -> np.ndarray:
    """The joint position controller's desired velocity ``v_d`` of eq. (33), rad/s, shape (n,).

    ``v_d = -k1 delta phi + theta_d_dot + (delta_dot / delta) e``
    """
    return -k1 * delta * phi + qd_ref + (delta_dot / delta) * e


def desired_velocity_derivative(e: np.ndarray, e_dot: np.ndarray, phi: np.ndarray, l_prime: np.ndarray,
                                clamped: np.ndarray, qdd_ref: np.ndarray, delta: float, delta_dot: float,
                                delta_ddot: float, k1: float | np.ndarray) -> np.ndarray:
    """Analytic time derivative of eq. (33), rad/s^2, shape (n,).

    With ``z = e / delta``, ``z_dot = (e_dot - (delta_dot / delta) e) / delta`` and
    ``phi_dot = L'(z) z_dot`` (zero for joints whose ratio is clamped, where ``phi`` is held):

        v_d_dot = -k1 (delta_dot phi + delta phi_dot) + theta_d_ddot
                  + ((delta_ddot delta - delta_dot^2) / delta^2) e + (delta_dot / delta) e_dot

    It needs only measured joint velocities (``e_dot = theta_dot - theta_d_dot``) and the
    reference acceleration: no numerical differentiation.
    """
    ratio = delta_dot / delta
    z_dot = (e_dot - ratio * e) / delta
    phi_dot = np.where(clamped, 0.0, l_prime * z_dot)
    return (-k1 * (delta_dot * phi + delta * phi_dot) + qdd_ref
            + ((delta_ddot * delta - delta_dot * delta_dot) / (delta * delta)) * e + ratio * e_dot)
