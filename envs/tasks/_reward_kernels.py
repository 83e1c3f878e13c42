"""Compiled per-step reward terms (numba): one call instead of ~14 Python-level tolerance terms.

Each kernel evaluates the closed form of :class:`envs.tasks.rewards.Tolerance` terms whose target
is a point at 0 (dm_control's ``tolerance(x, bounds=(0, 0), margin, sigmoid)``); the tests check
the results against dm_control's own function.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def track_terms(qpos: np.ndarray, q_ref: np.ndarray, ctrl: np.ndarray, inverse_effort: np.ndarray,
                gaussian_k: float, quadratic_q: float) -> tuple[float, float, float]:
    """``(tracking, small_control, max_error)`` of :class:`envs.tasks.track.TrackTask`.

    ``qpos``, ``q_ref`` (n,) rad; ``ctrl`` (n,) N·m; ``inverse_effort`` (n,) 1/(N·m);
    ``gaussian_k = -0.5 (scale / margin)^2`` of the tracking term (1/rad^2) and ``quadratic_q =
    (scale / margin)^2`` of the control term. Returns the mean over joints of ``exp(k e^2)``,
    the mean of ``max(0, 1 - q (tau / effort)^2)`` and ``max |e|`` (rad).
    """
    n = qpos.shape[0]
    tracking = 0.0
    control = 0.0
    largest = 0.0
    for i in range(n):
        error = qpos[i] - q_ref[i]
        tracking += math.exp(gaussian_k * error * error)
        if abs(error) > largest:
            largest = abs(error)
        share = ctrl[i] * inverse_effort[i]
        value = 1.0 - quadratic_q * share * share
        if value > 0.0:
            control += value
    return tracking / n, control / n, largest


@numba.njit(cache=True)
def pour_counts(positions: np.ndarray, container_pos: np.ndarray, container_mat: np.ndarray,
                container_half: np.ndarray, cup_centre: np.ndarray, cup_half: np.ndarray) -> tuple[int, int]:
    """``(in_cup, in_container)`` sphere counts of :meth:`envs.tasks.pour.PourTask.shares`.

    ``positions`` (n, >= 3) m (the spheres' qpos rows); the container's position (3,) m and
    rotation matrix (9,) row-major (MuJoCo's ``xmat``); the container's and the cup's inner half
    extents (3,) m and the cup's centre (3,) m. A sphere is in the container when its position in
    the container's frame is within the half extents, in the cup when within the cup's box and
    not in the container (as ``PourTask._masks``)."""
    in_cup = 0
    in_container = 0
    for k in range(positions.shape[0]):
        dx = positions[k, 0] - container_pos[0]
        dy = positions[k, 1] - container_pos[1]
        dz = positions[k, 2] - container_pos[2]
        inside = True
        for j in range(3):
            local = dx * container_mat[j] + dy * container_mat[3 + j] + dz * container_mat[6 + j]
            if abs(local) > container_half[j]:
                inside = False
                break
        if inside:
            in_container += 1
            continue
        if (abs(positions[k, 0] - cup_centre[0]) <= cup_half[0]
                and abs(positions[k, 1] - cup_centre[1]) <= cup_half[1]
                and abs(positions[k, 2] - cup_centre[2]) <= cup_half[2]):
            in_cup += 1
    return in_cup, in_container
