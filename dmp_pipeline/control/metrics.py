"""Tracking metrics of an episode: pure functions of an :class:`~.episode.EpisodeLog`.

The paper's section V-A judges a controller by the joint errors against the prescribed
envelope (eqs. 30, 35) and the error band +-delta_inf after the first period (Figs. 6-7).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .episode import EpisodeLog
from .transform import Envelope, branch_bounds

#: Metrics "after the transient" use t >= this many s by default (the circle's first period).
DEFAULT_TRANSIENT = 4.0


@dataclass(frozen=True, eq=False)
class TrackingMetrics:
    """Numbers of one episode (per-joint arrays have shape (n,)).

    ======================================= ===== ==========================================
    attribute                               unit  meaning
    ======================================= ===== ==========================================
    ``max_abs_error_after_transient``       rad   max |e| for t >= ``transient``
    ``max_abs_error``                       rad   max |e| over the episode
    ``rms_error``                           rad   RMS of e over the episode
    ``rms_error_after_transient``           rad   RMS of e for t >= ``transient``
    ``within_band_after_transient``         -     all |e| <= ``band`` after it (None for an
                                                  episode no longer than ``transient``)
    ``envelope_violations``                 steps steps with some joint outside eq. (35)
    ``envelope_violations_per_joint``       steps the same per joint
    ``clipped_torque_fraction``             -     share of (step, joint) commands clipped
    ``clipped_torque_fraction_per_joint``   -     the same per joint
    ``actuator_saturation_fraction``        -     share where the motor hit its limit
    ``peak_torque``                         N·m   max |tau| commanded
    ``peak_compensation``                   N·m   max |NN torque| (NaN without NN)
    ``final_w_g_column_norms``              -     W_G column norms at the end (NaN without NN)
    ``transient``, ``band``, ``delta0``     s, rad, rad  the settings used
    ``stable``                              -     False if the simulation became unstable
    ``wall_time``, ``real_time_factor``     s, -  loop time, simulated / wall time
    ======================================= ===== ==========================================
    """

    max_abs_error_after_transient: np.ndarray
    max_abs_error: np.ndarray
    rms_error: np.ndarray
    rms_error_after_transient: np.ndarray
    within_band_after_transient: bool | None
    envelope_violations: int
    envelope_violations_per_joint: np.ndarray
    clipped_torque_fraction: float
    clipped_torque_fraction_per_joint: np.ndarray
    actuator_saturation_fraction: float
    peak_torque: np.ndarray
    peak_compensation: np.ndarray
    final_w_g_column_norms: np.ndarray
    transient: float
    band: float
    delta0: float
    stable: bool
    wall_time: float
    real_time_factor: float

    def to_dict(self) -> dict[str, Any]:
        """The metrics by name (arrays stay arrays)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def envelope_violations(error: np.ndarray, dt: float, envelope: Envelope) -> np.ndarray:
    """Which (step, joint) errors lie outside the envelope interval of eq. (35), shape of ``error``.

    ``error`` (N + 1, n) rad at t = k dt; the branch of eqs. (31)-(32) is chosen by the sign of
    ``error[0]``, as the controller does.
    """
    delta = envelope.delta(np.arange(error.shape[0]) * dt)
    lo, hi = branch_bounds(error[0], envelope.sigma)
    z = error / delta[:, None]
    return (z <= -lo) | (z >= hi)


def tracking_metrics(log: EpisodeLog, envelope: Envelope | None = None, *, transient: float = DEFAULT_TRANSIENT,
                     band: float | None = None) -> TrackingMetrics:
    """The tracking metrics of ``log``.

    Parameters
    ----------
    log : EpisodeLog
    envelope : Envelope, optional
        The envelope the controller used (its ``envelope_``); default the paper's.
    transient : float
        "After transient" means t >= ``transient`` s.
    band : float, optional
        Error band (rad) of ``within_band_after_transient``; default ``envelope.delta_inf``.
    """
    envelope = envelope or Envelope()
    errors, n, steps = log.error, log.n_joints, log.n_steps
    t_all = np.arange(errors.shape[0]) * log.dt
    violated = envelope_violations(errors, log.dt, envelope)
    after = t_all >= transient - 1e-9
    band = envelope.delta_inf if band is None else float(band)
    nan = np.full(n, np.nan)
    max_after = np.abs(errors[after]).max(axis=0) if after.any() else nan
    if log.clipped_per_joint is not None:
        counts = np.asarray(log.clipped_per_joint, dtype=float)
    else:
        counts = np.zeros(n)
    clipped_share = counts / max(steps, 1)
    stable = log.unstable is None
    return TrackingMetrics(
        max_abs_error_after_transient=max_after,
        max_abs_error=np.abs(errors).max(axis=0),
        rms_error=np.sqrt(np.mean(errors ** 2, axis=0)),
        rms_error_after_transient=np.sqrt(np.mean(errors[after] ** 2, axis=0)) if after.any() else nan,
        within_band_after_transient=(bool(np.all(max_after <= band)) and stable) if after.any() else None,
        envelope_violations=int(np.count_nonzero(violated.any(axis=1))),
        envelope_violations_per_joint=np.count_nonzero(violated, axis=0),
        clipped_torque_fraction=float(clipped_share.mean()),
        clipped_torque_fraction_per_joint=clipped_share,
        actuator_saturation_fraction=(float(log.saturated.mean())
                                      if log.saturated is not None and log.saturated.size else 0.0),
        peak_torque=np.abs(log.torque).max(axis=0) if steps else np.zeros(n),
        peak_compensation=(np.abs(log.compensation).max(axis=0) if log.compensation is not None
                           and len(log.compensation) else nan),
        final_w_g_column_norms=(np.asarray(log.final_w_g_column_norms) if log.final_w_g_column_norms is not None
                                else nan),
        transient=float(transient), band=band, delta0=float(envelope.delta0), stable=stable,
        wall_time=float(log.wall_time),
        real_time_factor=log.duration / log.wall_time if log.wall_time > 0 else float("inf"),
    )
