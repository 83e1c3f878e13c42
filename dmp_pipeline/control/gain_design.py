"""Gains of the adaptive neural controller designed for a joint's actuation (eqs. 33, 36).

The maths layer knows no robot: every function takes a joint's inertia, damping, loop delay
and torque lag as numbers (SI units: kg·m², N·m·s/rad, s). Baxter's numbers are supplied by
:func:`envs.robot.controllers.baxter_designed_gains`.

Linearised joint
----------------
Near ``e = theta - theta_d = 0`` with the RBF networks at zero (``sigma = 1``, so
``L(z) = ln((1 + z) / (1 - z))``, ``L'(0) = 2``), the law of eqs. (33) and (36) is a PD loop per
joint, ``tau = -Kp e - Kd e_dot`` (plus feed-forward), with

    Kp = 2 k1 k2 + 4 k_b / delta^2   [N·m/rad],      Kd = k2   [N·m·s/rad]            (1)

(``v_d ~ -2 k1 e + theta_d_dot`` from eq. 33; the barrier term ``k_b L'(z) phi / delta`` of
eq. 36 ~ ``4 k_b e / delta^2``; ``delta -> delta_inf`` once the envelope has shrunk). One joint,
its links as a rigid inertia ``I`` with viscous damping ``b``, driven through the actuation
``A(s) = e^{-s T} / (1 + s T_a)``, has the open loop (:func:`joint_loop`)

    L(s) = (Kp + Kd s) e^{-s T} / ((1 + s T_a) (I s^2 + b s))                          (2)

``T`` lumps every delay of the loop (:func:`loop_delay`: command delay + state (sensor) delay
+ half the command hold period + half the control sample, the usual first-order stand-in for a
zero-order hold: its phase is exactly ``-w h / 2``; its gain ``sinc(w h / 2)`` <= 1 is left out,
which only under-states the gain margin); ``T_a`` is a first-order torque lag.

Margins (:func:`loop_margins`, :func:`margins_from_response`)
--------------------------------------------------------------
Computed numerically: ``L`` on a dense logarithmic frequency grid (about 500 points a decade),
every sign change of ``ln |L|`` (gain crossover) and every crossing of the phase through
``-180 deg + k 360 deg`` (phase crossover) bracketed on the grid and refined with Brent's
method. Phase margin: the smallest ``180 deg + angle L`` (wrapped to (-180, 180]) over the gain
crossovers; gain margin: the smallest ``-20 log10 |L|`` over the phase crossovers (a crossing
where ``|L| > 1`` gives a negative margin: such a loop is at best conditionally stable, and the
design refuses it); delay margin: phase margin / crossover (s). No crossover: an infinite margin.
For eq. (2), ``|L|`` decreases monotonically with frequency (a product of decreasing factors),
so there is at most one gain crossover and the first phase crossover sets the gain margin.

Design procedure (:func:`design_joint`, :func:`design_gains`)
--------------------------------------------------------------
Write the PD as ``Kd (s + w_z)`` with zero ``w_z = Kp / Kd``. For a fixed ``w_z`` the phase of
eq. (2) does not depend on ``Kd``; ``Kd`` only shifts ``|L|``. So, for each ``w_z`` on a
logarithmic grid and each inertia of the joint's range (the inertia varies with the pose and
the payload: the targets must hold for all of it, sampled at ``n_inertias`` log-spaced values):

* the phase margin is >= its target iff the crossover lies in the highest band of frequencies
  where ``angle L >= -180 deg + PM``: a lower and an upper bound on ``Kd``;
* the gain margin is >= its target iff ``Kd |L/Kd|`` at the first phase crossover is
  ``<= 10^(-GM / 20)``: an upper bound on ``Kd``;
* an optional ``max_crossover`` (rad/s; e.g. a tenth of the sampling rate, where the half-period
  stand-in for the hold stays accurate) is a third upper bound.

The bounds over the whole inertia range give, for each ``w_z``, an interval of ``Kd`` and so of
``Kp = w_z Kd``. Then, lexicographically:

1. stiffness first: ``Kp = min(Kp_max, stiffness_fraction x stiffness_cap)``, where ``Kp_max``
   is the largest ``Kp`` any ``(w_z, Kd)`` allows (the margins and the delay bound it; the cap is
   the stiffness the hardware can render, e.g. a series-elastic spring);
2. bandwidth second: at that ``Kp``, the largest feasible ``Kd`` (the smallest feasible ``w_z``,
   found on the grid and refined by bisection), which maximises the crossover at every inertia;
3. the split of eq. (1): ``k2 = Kd``; ``k1 = (1 - barrier_share) Kp / (2 k2)`` (1/s), at most
   ``k1_max``, and the barrier carries the rest, ``k_b = (Kp - 2 k1 k2) delta^2 / 4`` (N·m·rad).
   ``k1`` also scales what the networks feed back (``v_d ~ -2 k1 e``, ``v_d_dot ~ -2 k1 e_dot``
   multiply C-hat and M-hat in eq. 36) and sets the corner ``2 k1`` of the adaptation's
   integral action, hence the cap (default 5 1/s, the paper reading's value; assumption). In our
   runs under the "baxter" actuation preset with learning rates 20 times below the defaults,
   the adaptive controller lost w2 with ``k1 = 13.7`` 1/s (a small ``Kd``) and held it with ``k1``
   capped at 5 (with the default rates it lost w2 either way: see the adaptation below). Any
   ``k_b > 0`` keeps the paper's Lyapunov argument (eqs. 45-53 with ``V = k_b V1 + V2``: the
   barrier term of eq. 36 cancels ``k_b`` times the cross term of eq. 46). The default equal
   split is an assumption; off ``z = 0`` the k1 k2 part stiffens as
   ``L'(z) / 2`` and the barrier part as ``(L'' L + L'^2) / 4`` (at ``|z| = 0.5``: 1.33x and 2.75x).

The design is then checked on a denser set of inertias with the refined margins (if the grid
let a target slip, the design is repeated with the target raised by the shortfall), and
the margins are also reported at the incremental stiffness the law reaches at ``|z| = z_check``
(default 0.5) with the same ``Kd``: eq. (1) is only the ``z = 0`` slope.

What this does not cover
------------------------
* The barrier stiffens without bound as ``|z| -> 1`` (``L'(z) = 2 / (1 - z^2)``): the margins at
  ``z_check`` are reported, not designed for; near the envelope the loop is far stiffer.
* While the envelope shrinks (``delta(t) > delta_inf``, eq. 30) the barrier stiffness
  ``4 k_b / delta^2`` is lower, and eq. (33)'s ``(delta_dot / delta) e`` term adds damping-like
  feedback; neither is modelled (a lower ``Kp`` at fixed ``Kd`` raises the phase margin here).
* The networks' adaptation (eq. 48). Linearised with frozen activations it adds
  ``g (s + 2 k1) / (s + Gamma rho)`` to the PD (:func:`adaptive_joint_loop`): an extra stiffness
  ``g = sum Gamma |S|^2`` at high frequency and an integral below ``2 k1``. The design leaves it
  out; :func:`adaptive_loop_margins` checks it. The learning rates must keep ``g`` well below
  the designed ``Kp`` (and ``2 k1`` below the crossover), or the margins are lost.
* Sampled-data effects beyond the half-period delay (aliasing, the hold's gain); Coulomb
  friction (no linear effect; stick-slip with the integral-like adaptation); joint coupling
  (one joint at a time with its inertia: :func:`loop_at_a_time_margins` checks a full mass
  matrix); gravity's stiffness; the series spring's own dynamics, velocity noise (``Kd`` times
  the noise is torque noise) and torque saturation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.signal import tf2ss

from ..errors import InvalidInputError
from ..validation import check_number, check_positive
from .controller import ControllerGains

__all__ = [
    "DesignTargets",
    "GainDesign",
    "JointDesign",
    "LoopMargins",
    "adaptive_joint_loop",
    "adaptive_loop_margins",
    "barrier_stiffness_factor",
    "closed_loop_poles",
    "design_gains",
    "design_joint",
    "frequency_grid",
    "joint_loop",
    "linearised_pd",
    "loop_at_a_time_margins",
    "loop_delay",
    "loop_margins",
    "margins_from_response",
    "split_gains",
    "stiffness_factor",
]

#: Grid density of the margin computations (points per decade of frequency).
POINTS_PER_DECADE = 500
#: Relative tolerance of the Brent refinements (frequency, rad/s).
_XTOL = 1e-12


# ----------------------------------------------------------------------------------------------
# The linearised loop
# ----------------------------------------------------------------------------------------------

def loop_delay(command_delay: float = 0.0, state_delay: float = 0.0, command_period: float = 0.0,
               control_dt: float = 0.0) -> float:
    """Total delay ``T`` (s) of a sampled torque loop for eq. (2) of the module docstring.

    ``command_delay + state_delay + command_period / 2 + control_dt / 2``: the transport delays
    of the command and of the measured state, and half of each zero-order hold (the command
    latched for ``command_period`` s, the controller's own sample ``control_dt`` s; a hold of
    period ``h`` lags by exactly ``w h / 2`` rad at ``w`` rad/s).
    """
    values = {"command_delay": command_delay, "state_delay": state_delay,
              "command_period": command_period, "control_dt": control_dt}
    checked = {name: check_number(name, value, minimum=0.0, unit="s") for name, value in values.items()}
    return (checked["command_delay"] + checked["state_delay"]
            + 0.5 * checked["command_period"] + 0.5 * checked["control_dt"])


def _check_loop(inertia: float, damping: float, kp: float, kd: float, delay: float,
                lag: float) -> tuple[float, float, float, float, float, float]:
    inertia = check_number("inertia", inertia, minimum=0.0, unit="kg·m²")
    damping = check_number("damping", damping, minimum=0.0, unit="N·m·s/rad")
    kp = check_number("kp", kp, minimum=0.0, unit="N·m/rad")
    kd = check_number("kd", kd, minimum=0.0, unit="N·m·s/rad")
    delay = check_number("delay", delay, minimum=0.0, unit="s")
    lag = check_number("lag", lag, minimum=0.0, unit="s")
    if inertia == 0.0 and damping == 0.0:
        raise InvalidInputError("inertia and damping cannot both be 0 (the plant 1 / (I s^2 + b s))")
    if kp == 0.0 and kd == 0.0:
        raise InvalidInputError("kp and kd cannot both be 0 (no feedback: no loop to analyse)")
    return inertia, damping, kp, kd, delay, lag


def _log_magnitude(w: np.ndarray, inertia: float, damping: float, kp: float, kd: float,
                   lag: float) -> np.ndarray:
    """``ln |L(j w)|`` of eq. (2) (the delay has unit gain)."""
    return (0.5 * np.log(kp * kp + (kd * w) ** 2) - np.log(w) - 0.5 * np.log((inertia * w) ** 2 + damping ** 2)
            - 0.5 * np.log1p((lag * w) ** 2))


def _phase(w: np.ndarray, inertia: float, damping: float, kp: float, kd: float, delay: float,
           lag: float) -> np.ndarray:
    """The continuous phase (rad) of eq. (2): a sum of angles, no unwrapping needed."""
    return (np.arctan2(kd * w, kp) - 0.5 * np.pi - np.arctan2(inertia * w, damping) - w * delay
            - np.arctan(lag * w))


def joint_loop(w: np.ndarray | float, inertia: float, damping: float, kp: float, kd: float,
               delay: float = 0.0, lag: float = 0.0) -> np.ndarray:
    """Open-loop frequency response ``L(j w)`` of one linearised joint (module docstring, eq. 2).

    Parameters
    ----------
    w : float or array
        Angular frequencies (rad/s), > 0.
    inertia : float
        Joint inertia ``I`` (kg·m², including the rotor's armature), >= 0.
    damping : float
        Viscous damping ``b`` (N·m·s/rad), >= 0 (``I`` and ``b`` not both 0).
    kp, kd : float
        Stiffness (N·m/rad) and damping (N·m·s/rad) of the PD of eq. (1), >= 0, not both 0.
    delay : float, default 0
        Total loop delay ``T`` (s), e.g. :func:`loop_delay`.
    lag : float, default 0
        Time constant ``T_a`` (s) of the first-order torque lag.

    Returns
    -------
    ndarray of complex, the shape of ``w``
        ``(kp + kd s) e^{-s T} / ((1 + s T_a) (I s^2 + b s))`` at ``s = j w`` (dimensionless).
    """
    inertia, damping, kp, kd, delay, lag = _check_loop(inertia, damping, kp, kd, delay, lag)
    s = 1j * np.asarray(w, dtype=float)
    return (kp + kd * s) * np.exp(-s * delay) / ((1.0 + s * lag) * (inertia * s * s + damping * s))


# ----------------------------------------------------------------------------------------------
# Margins
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one open loop ``L(j w)`` (negative feedback).

    Attributes
    ----------
    phase_margin : float
        ``min(180 + angle L)`` over the gain crossovers, deg (wrapped to (-180, 180]); ``inf``
        when ``|L|`` never crosses 1.
    crossover : float
        Gain crossover frequency (rad/s) of the phase margin; ``nan`` when there is none.
    gain_margin : float
        ``min(-20 log10 |L|)`` over the phase crossovers (``angle L = -180 + k 360`` deg), dB;
        ``inf`` when the phase never crosses -180 deg; negative where ``|L| > 1`` there.
    phase_crossover : float
        Phase crossover frequency (rad/s) of the gain margin; ``nan`` when there is none.
    delay_margin : float
        Extra loop delay that removes the phase margin, ``PM / w_c`` (s), the smallest over the
        crossovers; ``inf`` without a crossover, 0 when a phase margin is <= 0.
    """

    phase_margin: float
    crossover: float
    gain_margin: float
    phase_crossover: float
    delay_margin: float

    @property
    def stable(self) -> bool:
        """Positive phase and gain margins (for an open loop without right-half-plane poles,
        as eq. (2): the Nyquist criterion then gives a stable closed loop)."""
        return self.phase_margin > 0.0 and self.gain_margin > 0.0


def _wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """``angle`` (rad) wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle), 2.0 * np.pi)


def _margins(w: np.ndarray, log_mag: np.ndarray, phase: np.ndarray,
             log_mag_at: Callable[[float], float], phase_at: Callable[[float, int], float],
             monotone: bool = False) -> LoopMargins:
    """Margins from a grid (``w``, ``ln |L|``, continuous phase) and scalar evaluators used to
    refine every bracketed crossing (``phase_at(w, i)``: the continuous phase near grid index i).
    ``monotone``: ``|L|`` decreases with frequency, so only the first phase crossing can set the
    gain margin (the later ones, from the delay, are skipped)."""
    pm, w_c, delay_margin = math.inf, math.nan, math.inf
    for i in np.flatnonzero(np.sign(log_mag[:-1]) * np.sign(log_mag[1:]) <= 0):
        if log_mag[i] == 0.0 and i > 0:          # an exact zero is found once, from its left bracket
            continue
        wc = w[i] if log_mag[i] == 0.0 else brentq(log_mag_at, w[i], w[i + 1], xtol=_XTOL * w[i])
        margin = float(np.degrees(_wrap(phase_at(wc, i) + np.pi)))
        if margin < pm:
            pm, w_c = margin, float(wc)
        delay_margin = min(delay_margin, max(np.radians(margin), 0.0) / float(wc))
    gm, w_180 = math.inf, math.nan
    branch = np.floor((phase + np.pi) / (2.0 * np.pi))      # changes where the phase crosses -pi + k 2 pi
    crossings = np.flatnonzero(branch[1:] != branch[:-1])
    for i in crossings[:1] if monotone else crossings:
        target = -np.pi + 2.0 * np.pi * max(branch[i], branch[i + 1])

        def offset(x: float, i: int = i, target: float = target) -> float:
            return phase_at(x, i) - target

        w180 = brentq(offset, w[i], w[i + 1], xtol=_XTOL * w[i])
        margin = float(-20.0 * log_mag_at(w180) / math.log(10.0))
        if margin < gm:
            gm, w_180 = margin, float(w180)
    return LoopMargins(phase_margin=pm, crossover=w_c, gain_margin=gm, phase_crossover=w_180,
                       delay_margin=float(delay_margin))


def frequency_grid(w_min: float, w_max: float, points_per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """Logarithmic grid from ``w_min`` to ``w_max`` (rad/s) with ``points_per_decade`` (at least 17 points)."""
    n = max(int(math.ceil(math.log10(w_max / w_min) * points_per_decade)), 16) + 1
    return np.geomspace(w_min, w_max, n)


def loop_margins(inertia: float, damping: float, kp: float, kd: float, delay: float = 0.0,
                 lag: float = 0.0) -> LoopMargins:
    """Phase margin, gain margin and crossovers of eq. (2) of the module docstring.

    Arguments as :func:`joint_loop`. The grid spans three decades below the slowest and above the
    fastest characteristic frequency of the loop (``Kp/Kd``, ``sqrt(Kp/I)``, ``Kd/I``, ``b/I``,
    ``Kp/b``, ``Kd/b``, ``1/T``, ``1/T_a``), at :data:`POINTS_PER_DECADE`; the phase is the
    exact continuous sum of angles, so the delay needs no unwrapping.
    """
    inertia, damping, kp, kd, delay, lag = _check_loop(inertia, damping, kp, kd, delay, lag)
    rates = [kp / kd if kd > 0 and kp > 0 else None,
             math.sqrt(kp / inertia) if inertia > 0 and kp > 0 else None,
             kd / inertia if inertia > 0 and kd > 0 else None,
             damping / inertia if inertia > 0 and damping > 0 else None,
             kp / damping if damping > 0 and kp > 0 else None,
             kd / damping if damping > 0 and kd > 0 else None,
             1.0 / delay if delay > 0 else None, 1.0 / lag if lag > 0 else None]
    positive = [r for r in rates if r is not None and r > 0]
    w = frequency_grid(min(positive) * 1e-3, max(positive) * 1e3)
    log_mag = _log_magnitude(w, inertia, damping, kp, kd, lag)
    phase = _phase(w, inertia, damping, kp, kd, delay, lag)

    def log_mag_at(x: float) -> float:
        return float(_log_magnitude(np.asarray(x), inertia, damping, kp, kd, lag))

    def phase_at(x: float, _i: int) -> float:
        return float(_phase(np.asarray(x), inertia, damping, kp, kd, delay, lag))

    return _margins(w, log_mag, phase, log_mag_at, phase_at, monotone=True)


def margins_from_response(response: Callable[[np.ndarray], np.ndarray], w_min: float, w_max: float,
                          points_per_decade: int = 2000, values: np.ndarray | None = None) -> LoopMargins:
    """Margins of any open loop given as a function ``response(w) -> L(j w)`` (complex, the
    shape of the array ``w`` of rad/s), between ``w_min`` and ``w_max`` (rad/s).

    The phase is unwrapped along the grid, so the grid must be dense enough that it changes by
    less than pi between neighbours (a delay ``T`` turns it by ``w T``; at ``points_per_decade``
    ``p`` the step is ``w T ln(10) / p``). Each crossing is refined with the phase continued from
    its bracket's left end. ``values``: ``response`` already evaluated on the grid
    (:func:`frequency_grid` of the same arguments), to save its evaluation.
    """
    w_min = check_positive("w_min", w_min, unit="rad/s")
    w_max = check_number("w_max", w_max, minimum=w_min, strict_minimum=True, unit="rad/s")
    w = frequency_grid(w_min, w_max, points_per_decade)
    values = np.asarray(response(w) if values is None else values, dtype=complex)
    if values.shape != w.shape or not np.all(np.isfinite(values)) or np.any(values == 0):
        raise InvalidInputError("response(w) must return finite, nonzero complex values of w's shape")
    log_mag = np.log(np.abs(values))
    angle = np.angle(values)
    phase = np.unwrap(angle)

    def value_at(x: float) -> complex:
        return complex(np.asarray(response(np.array([x])), dtype=complex)[0])

    def log_mag_at(x: float) -> float:
        return math.log(abs(value_at(x)))

    def phase_at(x: float, i: int) -> float:
        return float(phase[i] + _wrap(np.angle(value_at(x)) - angle[i]))

    return _margins(w, log_mag, phase, log_mag_at, phase_at)


def adaptive_joint_loop(w: np.ndarray | float, inertia: float, damping: float, kp: float, kd: float, k1: float,
                        adaptation_gain: float, leak: float = 0.0, delay: float = 0.0,
                        lag: float = 0.0) -> np.ndarray:
    """Eq. (2) of the module docstring with the networks' adaptation linearised (eq. 48).

    With frozen activations ``S``, ``W_dot = -Gamma (S e_v + rho W)`` makes an estimate's output
    ``y`` obey ``y_dot = -Gamma |S|^2 e_v - Gamma rho y``; with ``e_v = e_dot + 2 k1 e`` (eq. 33 near
    ``z = 0``) the networks add ``g (s + 2 k1) / (s + leak)`` to the PD, ``g = sum Gamma |S|^2``
    (``adaptation_gain``, N·m/rad: a stiffness at high frequency, an integral below ``2 k1``) and
    ``leak = Gamma rho`` (1/s). Other arguments as :func:`joint_loop`; ``k1`` in 1/s.
    """
    k1 = check_number("k1", k1, minimum=0.0, unit="1/s")
    gain = check_number("adaptation_gain", adaptation_gain, minimum=0.0, unit="N·m/rad")
    leak = check_number("leak", leak, minimum=0.0, unit="1/s")
    s = 1j * np.asarray(w, dtype=float)
    plant = joint_loop(w, inertia, damping, 1.0, 0.0, delay, lag)          # A(s) / (I s^2 + b s)
    return joint_loop(w, inertia, damping, kp, kd, delay, lag) + gain * (s + 2.0 * k1) / (s + leak) * plant


def adaptive_loop_margins(inertia: float, damping: float, kp: float, kd: float, k1: float,
                          adaptation_gain: float, leak: float = 0.0, delay: float = 0.0,
                          lag: float = 0.0) -> LoopMargins:
    """Margins of :func:`adaptive_joint_loop` (:func:`margins_from_response`, 1000 points a decade
    from ``1e-4`` rad/s to ``10 pi / T``, or ``1e4`` rad/s without a delay)."""
    top = 10.0 * np.pi / delay if delay > 0 else 1e4

    def response(w: np.ndarray) -> np.ndarray:
        return adaptive_joint_loop(w, inertia, damping, kp, kd, k1, adaptation_gain, leak, delay, lag)

    return margins_from_response(response, 1e-4, top, points_per_decade=1000)


def _coupled_arguments(mass_matrix: np.ndarray, damping: np.ndarray | float, kp: np.ndarray | float,
                       kd: np.ndarray | float, delay: float, lag: float) -> tuple:
    """Checked ``(M (n, n), b (n,), Kp (n,), Kd (n,), T, T_a)`` of the coupled-arm functions."""
    mass = np.asarray(mass_matrix, dtype=float)
    if mass.ndim != 2 or mass.shape[0] != mass.shape[1] or not np.all(np.isfinite(mass)):
        raise InvalidInputError(f"mass_matrix must be a finite (n, n) array, got shape {mass.shape}")
    n = mass.shape[0]
    per_joint = [np.broadcast_to(np.asarray(value, dtype=float), (n,)) for value in (damping, kp, kd)]
    return (mass, *per_joint, check_number("delay", delay, minimum=0.0, unit="s"),
            check_number("lag", lag, minimum=0.0, unit="s"))


def loop_at_a_time_margins(mass_matrix: np.ndarray, damping: np.ndarray | float, kp: np.ndarray,
                           kd: np.ndarray, delay: float = 0.0, lag: float = 0.0,
                           w_range: tuple[float, float] | None = None,
                           points_per_decade: int = 500) -> tuple[LoopMargins, ...]:
    """Loop-at-a-time margins of a decentralised PD on a coupled rigid arm (linearised at rest).

    Plant ``y = A(s) (M s^2 + B s)^{-1} u`` with ``A(s) = e^{-s T} / (1 + s T_a)`` on every joint,
    ``M`` the (n, n) mass matrix (kg·m²), ``B = diag(damping)`` (N·m·s/rad); controller
    ``u_i = -(Kp_i + Kd_i s) y_i``. Loop ``i`` is broken with the other ``n - 1`` loops closed:
    ``L_i = C_i [(I + P K_o)^{-1} P]_ii`` with ``K_o`` the controller without joint ``i``.
    Gravity's stiffness and the velocity-dependent (Coriolis) terms are left out.

    Returns the :class:`LoopMargins` of each ``L_i`` (:func:`margins_from_response` at
    ``points_per_decade``) over ``w_range`` (rad/s; default ``1e-2`` to ``10 pi / T`` or ``1e4``).
    """
    mass, damp, kp_, kd_, delay, lag = _coupled_arguments(mass_matrix, damping, kp, kd, delay, lag)
    n = mass.shape[0]
    if w_range is None:
        w_range = (1e-2, 10.0 * np.pi / delay if delay > 0 else 1e4)

    def plants(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = 1j * w[:, None, None]
        actuation = np.exp(-s * delay) / (1.0 + s * lag)
        dynamics = mass[None] * s * s + np.diag(damp)[None] * s
        plant = actuation * np.linalg.inv(dynamics)                    # (F, n, n)
        control = kp_[None, :] + kd_[None, :] * 1j * w[:, None]        # (F, n)
        return plant, control

    def broken(plant: np.ndarray, control: np.ndarray, i: int) -> np.ndarray:
        others = control.copy()
        others[:, i] = 0.0
        closed = np.linalg.solve(np.eye(n)[None] + plant * others[:, None, :], plant)
        return control[:, i] * closed[:, i, i]

    def loop(i: int) -> Callable[[np.ndarray], np.ndarray]:
        def response(w: np.ndarray) -> np.ndarray:
            return broken(*plants(np.asarray(w, dtype=float)), i)
        return response

    grid = frequency_grid(*w_range, points_per_decade)
    plant, control = plants(grid)
    return tuple(margins_from_response(loop(i), *w_range, points_per_decade=points_per_decade,
                                       values=broken(plant, control, i)) for i in range(n))


def _pade_delay(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (descending powers of ``x = s T``) of the (order, order) Pade
    approximant of ``e^{-x}``: ``q_k = (2n - k)! n! / ((2n)! k! (n - k)!)``, ``p_k = (-1)^k q_k``."""
    n = order
    q = np.array([math.factorial(2 * n - k) * math.factorial(n)
                  / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k)) for k in range(n + 1)])
    p = q * (-1.0) ** np.arange(n + 1)
    return p[::-1], q[::-1]


def closed_loop_poles(mass_matrix: np.ndarray, damping: np.ndarray | float, kp: np.ndarray | float,
                      kd: np.ndarray | float, delay: float = 0.0, lag: float = 0.0,
                      pade_order: int = 6) -> np.ndarray:
    """Closed-loop poles (1/s) of a decentralised PD on a coupled rigid arm, linearised at rest.

    ``M q_ddot + B q_dot = tau``, ``tau_i = A(s) u_i``, ``u_i = -Kp_i q_i - Kd_i q_dot_i``, with
    ``A(s) = e^{-s T} / (1 + s T_a)`` and the delay replaced by its (``pade_order``, ``pade_order``)
    Pade approximant (all-pass: exact in magnitude; in phase accurate to well beyond
    ``w T = 1``). ``M`` (n, n) in kg·m², ``damping`` (N·m·s/rad), ``kp`` (N·m/rad), ``kd``
    (N·m·s/rad) a number or (n,), ``delay`` and ``lag`` in s. The closed loop is stable iff every
    real part is < 0.

    Returns the eigenvalues (complex, 1/s) of the state matrix of ``q, q_dot``, the delays'
    ``n pade_order`` states and the lags' ``n`` states (without a delay or a lag: none of those).
    """
    mass, damp, kp_, kd_, delay, lag = _coupled_arguments(mass_matrix, damping, kp, kd, delay, lag)
    n = mass.shape[0]
    if not isinstance(pade_order, int) or isinstance(pade_order, bool) or pade_order < 1:
        raise InvalidInputError(f"pade_order must be an integer >= 1, got {pade_order!r}")
    if delay > 0:                      # the approximant in x = s T, then time-scaled by T
        num, den = _pade_delay(pade_order)
        a_p, b_p, c_p, d_p = tf2ss(num, den)
        a_p, b_p = a_p / delay, b_p / delay
    else:
        a_p, b_p, c_p, d_p = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
    n_p = a_p.shape[0]
    n_l = 1 if lag > 0 else 0
    size = 2 * n + n * (n_p + n_l)
    gain = np.hstack([-np.diag(kp_), -np.diag(kd_)])           # u = gain @ [q; q_dot]
    a = np.zeros((size, size))
    a[:n, n:2 * n] = np.eye(n)
    inverse = np.linalg.inv(mass)
    a[n:2 * n, n:2 * n] = -inverse @ np.diag(damp)
    offset = 2 * n
    for i in range(n):
        z = slice(offset + i * n_p, offset + (i + 1) * n_p)     # the delay's states of joint i
        a[z, z] = a_p
        a[z, :2 * n] = b_p @ gain[i:i + 1]
        # the delayed command y_i = c_p z + d_p u_i drives the lag (or the joint directly)
        if n_l:
            lag_state = offset + n * n_p + i
            a[lag_state, lag_state] = -1.0 / lag
            a[lag_state, z] = c_p[0] / lag
            a[lag_state, :2 * n] += d_p[0, 0] * gain[i] / lag
            a[n:2 * n, lag_state] += inverse[:, i]
        else:
            a[n:2 * n, z] += np.outer(inverse[:, i], c_p[0])
            a[n:2 * n, :2 * n] += d_p[0, 0] * np.outer(inverse[:, i], gain[i])
    return np.linalg.eigvals(a)


def linearised_pd(gains: ControllerGains, n: int, delta: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """``(Kp, Kd)`` (N·m/rad, N·m·s/rad; (n,) each) of eq. (1) for ``gains`` (k1, k2 and the barrier
    weight each a number or n numbers) at envelope width ``delta`` (rad, default the paper's
    ``delta_inf``), ``sigma = 1``."""
    k1 = np.broadcast_to(np.asarray(gains.k1, dtype=float), (n,))
    k2 = np.broadcast_to(np.asarray(gains.k2, dtype=float), (n,))
    k_b = np.broadcast_to(np.asarray(gains.barrier, dtype=float), (n,))
    delta = check_positive("delta", delta, unit="rad")
    return 2.0 * k1 * k2 + 4.0 * k_b / delta ** 2, k2.copy()


# ----------------------------------------------------------------------------------------------
# Design
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DesignTargets:
    """Targets and choices of the design procedure (module docstring).

    Parameters
    ----------
    phase_margin : float, default 45
        Minimum phase margin (deg) at every inertia of a joint's range.
    gain_margin : float, default 6
        Minimum gain margin (dB).
    stiffness_fraction : float, default 0.5
        ``Kp`` is at most this fraction of the joint's stiffness cap (assumption: half the
        spring, a margin for a spring constant known from one secondary source).
    max_crossover : float or None, default None
        Optional upper bound on the crossover frequency (rad/s) at every inertia.
    barrier_share : float, default 0.5
        Share of ``Kp`` carried by the barrier term of eq. (36) (assumption: an equal split), in
        (0, 1); more where ``k1_max`` binds.
    k1_max : float or None, default 5.0
        Largest ``k1`` (1/s) of the split (assumption: the paper reading's 5 1/s); None: no cap.
    delta : float, default 0.04
        Envelope width (rad) at which eq. (1) is read: the paper's ``delta_inf`` (section V-A).
    z_check : float, default 0.5
        Ratio ``|e| / delta`` at which the margins are also reported with the incremental
        stiffness the law reaches there, in [0, 1).
    design_z : float, default 0
        Ratio ``|e| / delta`` up to which the targets are *designed* to hold: ``0`` designs the
        ``z = 0`` linearisation (eq. 1); e.g. ``0.5`` also enforces them at the stiffer
        incremental stiffness there (:func:`stiffness_factor`, and its geometric mean with the
        ``z = 0`` one in the check), at the cost of a lower ``Kp`` where the margins bind.
    n_inertias : int, default 9
        Log-spaced inertias of a range the design enforces the targets at (33 for the final check).
    """

    phase_margin: float = 45.0
    gain_margin: float = 6.0
    stiffness_fraction: float = 0.5
    max_crossover: float | None = None
    barrier_share: float = 0.5
    k1_max: float | None = 5.0
    delta: float = 0.04
    z_check: float = 0.5
    design_z: float = 0.0
    n_inertias: int = 9

    def __post_init__(self) -> None:
        check_number("phase_margin", self.phase_margin, minimum=0.0, maximum=89.0, strict_minimum=True,
                     unit="deg")
        check_number("gain_margin", self.gain_margin, minimum=0.0, unit="dB")
        check_number("stiffness_fraction", self.stiffness_fraction, minimum=0.0, strict_minimum=True)
        if self.max_crossover is not None:
            check_positive("max_crossover", self.max_crossover, unit="rad/s")
        check_number("barrier_share", self.barrier_share, minimum=0.0, maximum=1.0 - 1e-9,
                     strict_minimum=True)
        if self.k1_max is not None:
            check_positive("k1_max", self.k1_max, unit="1/s")
        check_positive("delta", self.delta, unit="rad")
        check_number("z_check", self.z_check, minimum=0.0, maximum=0.99)
        check_number("design_z", self.design_z, minimum=0.0, maximum=0.99)
        if not isinstance(self.n_inertias, int) or isinstance(self.n_inertias, bool) or self.n_inertias < 2:
            raise InvalidInputError(f"n_inertias must be an integer >= 2, got {self.n_inertias!r}")


@dataclass(frozen=True)
class JointDesign:
    """The designed gains of one joint and what they achieve (worst case over its inertia range).

    Attributes
    ----------
    name : str
    k1 : float
        Position gain of eq. (33), 1/s.
    k2 : float
        Velocity gain of eq. (36), N·m·s/rad (= ``kd``).
    k_b : float
        Barrier weight of eq. (36), N·m·rad.
    kp, kd : float
        Linearised stiffness (N·m/rad) and damping (N·m·s/rad), eq. (1) at ``delta``.
    phase_margin, gain_margin : float
        Smallest margins over the inertia range, deg and dB.
    crossover, crossover_max : float
        Gain crossover (rad/s) at the largest inertia (the slowest: the bandwidth guaranteed
        over the range) and at the smallest.
    delay_margin : float
        Smallest extra delay (s) the loop tolerates over the range.
    limited_by : str
        ``"stiffness cap"`` (Kp at ``stiffness_fraction`` of the cap) or ``"margins"`` (Kp at the
        largest value the margin targets allow).
    inertia : tuple of 2 floats
        The inertia range designed for (kg·m²).
    damping, stiffness_cap : float
        ``b`` (N·m·s/rad) and the cap (N·m/rad, ``inf`` for none).
    barrier_share : float
        Share of ``Kp`` the barrier carries (``targets.barrier_share``, or more where ``k1_max``
        binds).
    kp_check, phase_margin_check, gain_margin_check : float
        Incremental stiffness (N·m/rad) at ``|z| = z_check`` and the smallest margins there.
    """

    name: str
    k1: float
    k2: float
    k_b: float
    kp: float
    kd: float
    phase_margin: float
    gain_margin: float
    crossover: float
    crossover_max: float
    delay_margin: float
    limited_by: str
    inertia: tuple[float, float]
    damping: float
    stiffness_cap: float
    barrier_share: float
    kp_check: float
    phase_margin_check: float
    gain_margin_check: float


@dataclass(frozen=True)
class GainDesign:
    """Per-joint designed gains (one :class:`JointDesign` per joint) and the conditions.

    Attributes
    ----------
    joints : tuple of JointDesign
    delay, lag : float
        Loop delay ``T`` and torque lag ``T_a`` designed for (s).
    targets : DesignTargets
    """

    joints: tuple[JointDesign, ...]
    delay: float
    lag: float
    targets: DesignTargets

    @property
    def k1(self) -> tuple[float, ...]:
        """Per-joint ``k1`` (1/s)."""
        return tuple(j.k1 for j in self.joints)

    @property
    def k2(self) -> tuple[float, ...]:
        """Per-joint ``k2`` (N·m·s/rad)."""
        return tuple(j.k2 for j in self.joints)

    @property
    def k_b(self) -> tuple[float, ...]:
        """Per-joint barrier weight ``k_b`` (N·m·rad)."""
        return tuple(j.k_b for j in self.joints)

    @property
    def meets_targets(self) -> bool:
        """Every joint's worst-case margins meet the targets (and ``Kp`` its cap share)."""
        t = self.targets
        return all(j.phase_margin >= t.phase_margin and j.gain_margin >= t.gain_margin
                   and j.kp <= t.stiffness_fraction * j.stiffness_cap * (1 + 1e-9) for j in self.joints)

    def controller_gains(self) -> ControllerGains:
        """The gains as :class:`~dmp_pipeline.control.ControllerGains` (per-joint k1, k2 and k_b)."""
        return ControllerGains(k1=self.k1, k2=self.k2, barrier=self.k_b)

    def summary(self) -> str:
        """A readable table: gains, linearised PD, margins (worst over the inertia range)."""
        t = self.targets
        lines = [f"Gain design: loop delay {1e3 * self.delay:.3g} ms, torque lag {1e3 * self.lag:.3g} ms; "
                 f"targets PM >= {t.phase_margin:g} deg, GM >= {t.gain_margin:g} dB, "
                 f"Kp <= {t.stiffness_fraction:g} x cap; barrier share {t.barrier_share:g}, "
                 f"k1 <= {t.k1_max} 1/s; at delta = {t.delta:g} rad",
                 f"{'joint':>8} {'I [kg m2]':>13} {'k1':>7} {'k2':>8} {'k_b':>9} {'Kp':>8} {'Kd':>8} "
                 f"{'share':>5} {'PM':>6} {'GM':>6} {'w_c [rad/s]':>13} {'DM[ms]':>7} {'limit':>7} "
                 f"{f'|z|={t.z_check:g}: Kp, PM, GM':>24}"]
        for j in self.joints:
            lines.append(
                f"{j.name:>8} {j.inertia[0]:6.3g}-{j.inertia[1]:<6.3g} {j.k1:7.3g} {j.k2:8.4g} {j.k_b:9.3g} "
                f"{j.kp:8.4g} {j.kd:8.4g} {j.barrier_share:5.2f} {j.phase_margin:6.1f} {j.gain_margin:6.1f} "
                f"{j.crossover:6.3g}-{j.crossover_max:<6.3g} {1e3 * j.delay_margin:7.2f} "
                f"{'cap' if j.limited_by == 'stiffness cap' else 'margins':>7} "
                f"{j.kp_check:10.4g} {j.phase_margin_check:6.1f} {j.gain_margin_check:6.1f}")
        return "\n".join(lines)


def barrier_stiffness_factor(z: float) -> tuple[float, float]:
    """Incremental stiffness of the two position terms at ``|z| = |e| / delta``, relative to ``z = 0``
    (``sigma = 1``, ``L(z) = 2 artanh z``).

    Returns ``(L'(z) / L'(0), (L''(z) L(z) + L'(z)^2) / L'(0)^2)``: the factors multiplying the
    ``2 k1 k2`` part (``d/de`` of ``k1 k2 delta L(z)``) and the ``4 k_b / delta^2`` part (``d/de`` of
    ``k_b L'(z) L(z) / delta``) of eq. (1).
    """
    z = abs(check_number("z", z, minimum=-0.999999, maximum=0.999999))
    slope = 2.0 / (1.0 - z * z)
    curvature = 4.0 * z / (1.0 - z * z) ** 2
    value = 2.0 * math.atanh(z)
    return slope / 2.0, (curvature * value + slope * slope) / 4.0


def stiffness_factor(z: float, barrier_share: float) -> float:
    """Incremental stiffness of the law at ``|z|`` over its ``z = 0`` value (eq. 1), when the barrier
    carries ``barrier_share`` of the ``z = 0`` stiffness: ``(1 - share) f_k1k2(z) + share f_barrier(z)``
    (:func:`barrier_stiffness_factor`); 1 at ``z = 0``."""
    position, barrier = barrier_stiffness_factor(z)
    return (1.0 - barrier_share) * position + barrier_share * barrier


def split_gains(kp: float, kd: float, barrier_share: float = 0.5, delta: float = 0.04,
                k1_max: float | None = None) -> tuple[float, float, float]:
    """``(k1, k2, k_b)`` giving the linearised ``Kp`` (N·m/rad) and ``Kd`` (N·m·s/rad) of eq. (1).

    ``k2 = Kd``; ``k1 = min((1 - barrier_share) Kp / (2 Kd), k1_max)`` (1/s) and the barrier
    carries the rest, ``k_b = (Kp - 2 k1 Kd) delta^2 / 4`` (N·m·rad): ``barrier_share`` of ``Kp``
    unless ``k1_max`` binds. ``delta`` (rad) is the envelope width eq. (1) is read at (the
    paper's ``delta_inf = 0.04``).
    """
    kp = check_positive("kp", kp, unit="N·m/rad")
    kd = check_positive("kd", kd, unit="N·m·s/rad")
    share = check_number("barrier_share", barrier_share, minimum=0.0, maximum=1.0, strict_minimum=True)
    if share >= 1.0:
        raise InvalidInputError("barrier_share must be < 1 (k1 must stay > 0)")
    delta = check_positive("delta", delta, unit="rad")
    k1 = (1.0 - share) * kp / (2.0 * kd)
    if k1_max is not None:
        k1 = min(k1, check_positive("k1_max", k1_max, unit="1/s"))
    return k1, kd, (kp - 2.0 * k1 * kd) * delta * delta / 4.0


def _crossing(values: np.ndarray, log_w: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Log-frequency where ``values`` (..., F) crosses 0 between ``index`` and ``index + 1``
    (linear interpolation in log w)."""
    a = np.take_along_axis(values, index[..., None], axis=-1)[..., 0]
    b = np.take_along_axis(values, index[..., None] + 1, axis=-1)[..., 0]
    fraction = np.clip(a / (a - b), 0.0, 1.0)
    return log_w[index] + fraction * (log_w[index + 1] - log_w[index])


def _unit_log_gain(w: np.ndarray, zero: np.ndarray, inertia: float, damping: float, lag: float) -> np.ndarray:
    """``ln |L(j w)|`` of eq. (2) with ``Kd = 1``, ``Kp = zero``."""
    return (0.5 * np.log(w * w + zero * zero) - np.log(w) - 0.5 * np.log((inertia * w) ** 2 + damping ** 2)
            - 0.5 * np.log1p((lag * w) ** 2))


def _kd_bounds(zeros: np.ndarray, inertias: np.ndarray, damping: float, delay: float, lag: float,
               phase_margin: float, gain_margin: float,
               max_crossover: float | None) -> tuple[np.ndarray, np.ndarray]:
    """For each PD zero ``w_z`` (W,): the interval ``[kd_lo, kd_hi]`` of ``Kd`` meeting the targets
    (``phase_margin`` rad, ``gain_margin`` as a ratio) at every inertia; ``kd_hi = 0`` where none."""
    top = 1.25 * np.pi / delay            # the phase is below -w T: the first -pi crossing is below pi / T
    bottom = 1e-3 * min(float(np.min(zeros)), damping / float(np.max(inertias)) if damping > 0 else np.inf)
    w = frequency_grid(bottom, top)
    log_w = np.log(w)
    lead = np.arctan(w[None, :] / zeros[:, None])                                   # (W, F)
    kd_lo = np.zeros(zeros.shape)
    kd_hi = np.full(zeros.shape, np.inf)
    last = w.size - 1
    for inertia in inertias:
        rest = -0.5 * np.pi - np.arctan2(inertia * w, damping) - w * delay - np.arctan(lag * w)
        phase = lead + rest[None, :]
        slack = phase - (-np.pi + phase_margin)
        ok = slack >= 0
        any_ok = ok.any(axis=1)
        top_ok = last - np.argmax(ok[:, ::-1], axis=1)                 # last grid point meeting the PM target
        top_ok = np.minimum(top_ok, last - 1)
        w_hi = np.exp(_crossing(slack, log_w, top_ok))
        below = ~ok & (np.arange(w.size)[None, :] < top_ok[:, None])
        has_dip = below.any(axis=1)
        dip = (w.size - 1) - np.argmax(below[:, ::-1], axis=1)           # last failing point below that band
        dip = np.minimum(dip, last - 1)
        w_lo = np.where(has_dip, np.exp(_crossing(slack, log_w, dip)), 0.0)
        under = phase < -np.pi
        first_under = np.argmax(under, axis=1)
        starts_under = under[:, 0]                 # below -pi at the grid's start (b = 0, a late zero): refused
        first = np.maximum(first_under - 1, 0)                             # first crossing of -pi
        w_180 = np.exp(_crossing(phase + np.pi, log_w, first))
        hi = np.minimum(np.exp(-_unit_log_gain(w_hi, zeros, inertia, damping, lag)),
                        np.exp(-_unit_log_gain(w_180, zeros, inertia, damping, lag)) / gain_margin)
        if max_crossover is not None:
            hi = np.minimum(hi, np.exp(-_unit_log_gain(np.full(zeros.shape, max_crossover), zeros, inertia,
                                                       damping, lag)))
        lo = np.where(has_dip, np.exp(-_unit_log_gain(np.where(has_dip, w_lo, 1.0), zeros, inertia, damping,
                                                      lag)), 0.0)
        hi = np.where(any_ok & ~starts_under, hi, 0.0)
        kd_lo = np.maximum(kd_lo, lo)
        kd_hi = np.minimum(kd_hi, hi)
    return kd_lo, kd_hi


def _worst_margins(inertias: np.ndarray, damping: float, kp: float, kd: float, delay: float,
                   lag: float) -> tuple[float, float, float, float, float]:
    """Smallest PM (deg), GM (dB), crossover at the largest and the smallest inertia (rad/s), and
    smallest delay margin (s) over ``inertias``."""
    margins = [loop_margins(float(i), damping, kp, kd, delay, lag) for i in inertias]
    return (min(m.phase_margin for m in margins), min(m.gain_margin for m in margins),
            margins[-1].crossover, margins[0].crossover, min(m.delay_margin for m in margins))


def _design_pd(inertias: np.ndarray, damping: float, delay: float, lag: float, phase_margin: float,
               gain_margin: float, kp_limit: float, max_crossover: float | None,
               factor: float = 1.0) -> tuple[float, float, str]:
    """``(Kp, Kd, limited_by)`` of steps 1-2 of the procedure (targets in deg and dB); with
    ``factor > 1`` the targets must also hold at the stiffness ``factor Kp`` (same ``Kd``)."""
    pm = math.radians(phase_margin)
    gm = 10.0 ** (gain_margin / 20.0)

    def bounds(zeros: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = _kd_bounds(zeros, inertias, damping, delay, lag, pm, gm, max_crossover)
        if factor > 1.0:
            lo_f, hi_f = _kd_bounds(factor * zeros, inertias, damping, delay, lag, pm, gm, max_crossover)
            lo, hi = np.maximum(lo, lo_f), np.minimum(hi, hi_f)
        return lo, hi

    scale = 1.0 / (delay + lag)
    zeros = np.geomspace(scale * 1e-5, scale * 1e2, 421)
    kd_lo, kd_hi = bounds(zeros)
    feasible = kd_hi > kd_lo * (1.0 + 1e-9)
    if not feasible.any():
        raise InvalidInputError("no PD meets the margin targets for this joint (lower the targets)")
    kp_top = np.where(feasible, zeros * kd_hi, 0.0)
    best = int(np.argmax(kp_top))
    kp_max = float(kp_top[best])
    if kp_max <= kp_limit:
        return kp_max, float(kd_hi[best]), "margins"
    kp = kp_limit

    def fits(zero: float) -> bool:
        lo, hi = bounds(np.array([zero]))
        return bool(lo[0] * (1.0 + 1e-9) <= kp / zero <= hi[0])

    allowed = feasible & (kd_lo * zeros <= kp) & (kp <= kd_hi * zeros)
    if not allowed.any():
        raise InvalidInputError(f"no PD zero on the design grid gives Kp = {kp:g} N·m/rad with the margin targets")
    first = int(np.argmax(allowed))               # the smallest zero (the largest Kd) on the grid
    if first > 0:                                 # refine between it and its infeasible neighbour
        lo_zero, hi_zero = zeros[first - 1], zeros[first]
        for _ in range(40):
            middle = math.sqrt(lo_zero * hi_zero)
            lo_zero, hi_zero = (lo_zero, middle) if fits(middle) else (middle, hi_zero)
        return kp, float(kp / hi_zero), "stiffness cap"
    return kp, float(kp / zeros[first]), "stiffness cap"


def design_joint(inertia: float | Sequence[float], damping: float, delay: float, lag: float = 0.0, *,
                 stiffness_cap: float = math.inf, targets: DesignTargets | None = None,
                 name: str = "joint") -> JointDesign:
    """Design one joint's gains by the procedure of the module docstring.

    Parameters
    ----------
    inertia : float or (I_min, I_max)
        Joint inertia (kg·m², with armature), or the range it spans (pose, payload): the targets
        hold at every inertia of the range.
    damping : float
        Viscous damping ``b`` (N·m·s/rad), >= 0.
    delay : float
        Total loop delay ``T`` (s), > 0 (:func:`loop_delay`: at least half a control sample);
        without any delay and lag the bandwidth would be unbounded.
    lag : float, default 0
        Torque lag time constant ``T_a`` (s).
    stiffness_cap : float, default inf
        Largest stiffness the joint can render (N·m/rad), e.g. its series spring; ``Kp`` stays
        at most ``targets.stiffness_fraction`` times it.
    targets : DesignTargets, optional
    name : str
        The joint's name in the summary.
    """
    targets = targets or DesignTargets()
    bounds = np.atleast_1d(np.asarray(inertia, dtype=float))
    if bounds.shape not in ((1,), (2,)) or not np.all(np.isfinite(bounds)) or np.any(bounds <= 0):
        raise InvalidInputError(f"inertia must be a positive number or (I_min, I_max) in kg·m², got {inertia!r}")
    i_min, i_max = float(bounds.min()), float(bounds.max())
    damping = check_number("damping", damping, minimum=0.0, unit="N·m·s/rad")
    delay = check_positive("delay", delay, unit="s")
    lag = check_number("lag", lag, minimum=0.0, unit="s")
    cap = check_number("stiffness_cap", stiffness_cap, minimum=0.0, strict_minimum=True, unit="N·m/rad") \
        if math.isfinite(stiffness_cap) else math.inf
    kp_limit = targets.stiffness_fraction * cap
    design_set = np.geomspace(i_min, i_max, targets.n_inertias) if i_max > i_min else np.array([i_min])
    check_set = np.geomspace(i_min, i_max, 4 * (targets.n_inertias - 1) + 1) if i_max > i_min \
        else np.array([i_min])
    share = targets.barrier_share
    for _ in range(4):                      # design_z > 0 with a binding k1 cap: the share moves
        factor = stiffness_factor(targets.design_z, share)
        factors = (1.0,) if factor == 1.0 else (1.0, math.sqrt(factor), factor)
        pm_target, gm_target = targets.phase_margin, targets.gain_margin
        for _ in range(6):
            kp, kd, limited_by = _design_pd(design_set, damping, delay, lag, pm_target, gm_target, kp_limit,
                                            targets.max_crossover, factor)
            worst = [_worst_margins(check_set, damping, f * kp, kd, delay, lag) for f in factors]
            pm, gm = min(m[0] for m in worst), min(m[1] for m in worst)
            _, _, w_c, w_c_max, _ = worst[0]
            delay_margin = min(m[4] for m in worst)
            pm_short, gm_short = targets.phase_margin - pm, targets.gain_margin - gm
            if pm_short <= 0 and gm_short <= 0:
                break
            pm_target += max(pm_short, 0.0) + 0.01
            gm_target += max(gm_short, 0.0) + 0.005
        k1, k2, k_b = split_gains(kp, kd, targets.barrier_share, targets.delta, targets.k1_max)
        effective = 1.0 - 2.0 * k1 * k2 / kp
        if targets.design_z == 0.0 or effective <= share + 1e-9:
            break
        share = effective
    share = 1.0 - 2.0 * k1 * k2 / kp
    kp_check = stiffness_factor(targets.z_check, share) * kp
    pm_check, gm_check, *_ = _worst_margins(check_set, damping, kp_check, kd, delay, lag)
    return JointDesign(name=name, k1=k1, k2=k2, k_b=k_b, kp=kp, kd=kd, phase_margin=pm, gain_margin=gm,
                       crossover=w_c, crossover_max=w_c_max, delay_margin=delay_margin, limited_by=limited_by,
                       inertia=(i_min, i_max), damping=damping, stiffness_cap=cap, barrier_share=share,
                       kp_check=kp_check, phase_margin_check=pm_check, gain_margin_check=gm_check)


def design_gains(inertias: Sequence[float | Sequence[float]], damping: float | Sequence[float], delay: float,
                 lag: float = 0.0, *, stiffness_caps: float | Sequence[float] = math.inf,
                 targets: DesignTargets | None = None, names: Sequence[str] | None = None) -> GainDesign:
    """Design every joint (:func:`design_joint`): ``inertias`` one entry per joint (a number or an
    ``(I_min, I_max)`` range, kg·m²), ``damping`` and ``stiffness_caps`` a number or one per joint
    (N·m·s/rad, N·m/rad); ``delay`` and ``lag`` (s) shared by every joint."""
    n = len(inertias)
    if n == 0:
        raise InvalidInputError("inertias must name at least one joint")
    damping_ = np.broadcast_to(np.asarray(damping, dtype=float), (n,))
    caps = np.broadcast_to(np.asarray(stiffness_caps, dtype=float), (n,))
    names_ = tuple(names) if names is not None else tuple(f"joint{i}" for i in range(n))
    if len(names_) != n:
        raise InvalidInputError(f"names must have {n} entries, got {len(names_)}")
    targets = targets or DesignTargets()
    joints = tuple(design_joint(inertias[i], float(damping_[i]), delay, lag, stiffness_cap=float(caps[i]),
                                targets=targets, name=names_[i]) for i in range(n))
    return GainDesign(joints=joints, delay=float(delay), lag=float(lag), targets=targets)


# ----------------------------------------------------------------------------------------------
# Learning rates
# ----------------------------------------------------------------------------------------------

def adaptation_gain(blocks: Sequence[object], config: object, theta: np.ndarray, theta_dot: np.ndarray,
                    v_d: np.ndarray, v_d_dot: np.ndarray) -> np.ndarray:
    """The networks' linearised adaptation gain ``g = sum_net Gamma_net |S_net|^2 |u_net|^2`` (N·m/rad)
    at each sample, shape (T,).

    Eq. (48) with frozen activations makes every joint's estimate obey ``y_dot = -g e_v - Gamma rho y``
    (:func:`adaptive_joint_loop`); the sum runs over M, C, G, r with their multipliers ``u``
    (``v_d_dot`` for M, ``v_d`` for C, 1 for G and r), and is the same for every joint.
    ``blocks``: the four :class:`~dmp_pipeline.control.rbf.GridSpec` of
    :func:`~dmp_pipeline.control.rbf.input_blocks`; ``config``: a
    :class:`~dmp_pipeline.control.rbf.NetworkConfig`; the states (T, n) in rad, rad/s, rad/s^2.
    """
    from .rbf import MATRIX_NETWORKS, NETWORK_BLOCKS, NETWORKS, CrossGridRBF

    states = [np.atleast_2d(np.asarray(a, dtype=float)) for a in (theta, theta_dot, v_d, v_d_dot)]
    multipliers = {"M": states[3], "C": states[2]}
    gain = np.zeros(states[0].shape[0])
    for name in NETWORKS:
        basis = CrossGridRBF([blocks[b] for b in NETWORK_BLOCKS[name]])
        inputs = np.concatenate([states[b] for b in NETWORK_BLOCKS[name]], axis=1)
        squared = np.array([float(s @ s) for s in map(basis.activations, inputs)])
        if MATRIX_NETWORKS[name]:
            squared *= np.einsum("ti,ti->t", multipliers[name], multipliers[name])
        gain += config.gamma(name) * squared
    return gain


def adaptive_loop_poles(inertia: float, damping: float, kp: float, kd: float, k1: float,
                        adaptation_gain: float, leak: float = 0.0, delay: float = 0.0, lag: float = 0.0,
                        pade_order: int = 6) -> np.ndarray:
    """Closed-loop poles (1/s) of :func:`adaptive_joint_loop`: the roots of
    ``(s + leak) s (I s + b) (1 + T_a s) D(s) + [(Kp + Kd s)(s + leak) + g (s + 2 k1)] N(s)``,
    ``N / D`` the (``pade_order``, ``pade_order``) Pade approximant of the delay (stable iff every
    real part is < 0)."""
    numerator, denominator = (np.array([1.0]), np.array([1.0]))
    if delay > 0:
        num, den = _pade_delay(pade_order)          # in x = s T: scale to s
        powers = delay ** np.arange(len(num) - 1, -1, -1)
        numerator, denominator = num * powers, den * powers
    plant = np.polymul(np.polymul([1.0, leak], [1.0, 0.0]), np.polymul([inertia, damping], [lag, 1.0]))
    control = np.polyadd(np.polymul([kd, kp], [1.0, leak]), adaptation_gain * np.array([1.0, 2.0 * k1]))
    return np.roots(np.polyadd(np.polymul(plant, denominator), np.polymul(control, numerator)))


def upper_gain_margin(inertia: float, damping: float, kp: float, kd: float, k1: float, adaptation_gain: float,
                      leak: float, delay: float, lag: float, crossover: float) -> float:
    """Gain margin (dB) of :func:`adaptive_joint_loop` at its first phase crossing of -180 deg above
    the gain ``crossover`` (rad/s): how much more gain the loop takes. (The adaptation's integral
    action keeps the phase near -180 deg well below the crossover, where the loop gain is large:
    crossings there are not margins against more gain.) ``inf`` without a crossing below
    ``10 pi / T``."""
    top = 10.0 * np.pi / delay if delay > 0 else 1e4
    w = frequency_grid(crossover, max(top, 10.0 * crossover))
    response = adaptive_joint_loop(w, inertia, damping, kp, kd, k1, adaptation_gain, leak, delay, lag)
    phase = np.unwrap(np.angle(response))
    phase += float(_wrap(phase[0])) - phase[0]
    below = np.flatnonzero(phase <= -np.pi)
    if below.size == 0:
        return math.inf
    return float(-20.0 * np.log10(abs(response[below[0]])))


def joint_learning_scales(inertias: Sequence[Sequence[float]], damping: Sequence[float], kp: Sequence[float],
                          kd: Sequence[float], k1: Sequence[float], adaptation: float, leak: float,
                          delay: float, lag: float, *, phase_margin: float, gain_margin: float,
                          smallest: float = 1e-6) -> np.ndarray:
    """Per joint (n,), the largest factor ``Lambda_i <= 1`` on the adaptation gain that keeps joint
    ``i``'s adaptive loop (:func:`adaptive_joint_loop` with gain ``Lambda_i * adaptation`` N·m/rad and
    leak ``leak`` 1/s) stable (:func:`adaptive_loop_poles`), at or above ``phase_margin`` (deg) and
    at or above ``gain_margin`` (dB, :func:`upper_gain_margin`) at every inertia of its list.

    ``Lambda`` is :class:`~dmp_pipeline.control.rbf.NetworkConfig`'s ``joint_scale`` (eq. (48)
    learning from ``Lambda e_v``, which leaves the leak ``Gamma rho`` as it is). ``inertias``: per
    joint a sequence of inertias (kg·m²); ``damping``, ``kp``, ``kd``, ``k1`` per joint
    (N·m·s/rad, N·m/rad, N·m·s/rad, 1/s); ``delay``, ``lag`` in s. Bisection on ``log Lambda_i``
    (to 1 %) between ``smallest`` and 1; :class:`InvalidInputError` if even ``smallest`` misses the
    targets (the PD alone must meet them).
    """
    scales = np.ones(len(inertias))
    for i, joint_inertias in enumerate(inertias):
        def meets(scale: float, i: int = i, joint_inertias: Sequence[float] = joint_inertias) -> bool:
            args = (float(damping[i]), float(kp[i]), float(kd[i]), float(k1[i]), scale * adaptation, leak,
                    delay, lag)
            for inertia in joint_inertias:
                if adaptive_loop_poles(float(inertia), *args).real.max() >= 0.0:
                    return False
                margins = adaptive_loop_margins(float(inertia), *args)
                if margins.phase_margin < phase_margin:
                    return False
                if upper_gain_margin(float(inertia), *args, crossover=margins.crossover) < gain_margin:
                    return False
            return True

        if meets(1.0):
            continue
        if not meets(smallest):
            raise InvalidInputError(f"joint {i}: no learning rate keeps the margins >= {phase_margin:g} deg / "
                                    f"{gain_margin:g} dB (even {smallest:g} x the rate): the PD part does not "
                                    f"meet them")
        low, high = math.log(smallest), 0.0
        while high - low > 0.01:
            middle = 0.5 * (low + high)
            if meets(math.exp(middle)):
                low = middle
            else:
                high = middle
        scales[i] = math.exp(low)
    return scales
