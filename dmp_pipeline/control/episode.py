"""The typed record of one closed-loop episode (what a runner measured; no metrics, no robot).

An :class:`EpisodeLog` holds the time series of one episode of a ``step(obs) -> tau``
controller on an environment whose observations carry ``qpos`` and ``q_ref``: full-rate
errors and torques (every control step) and decimated series for plots. It is filled by a
runner (:func:`envs.episode.run_episode` for Gymnasium envs) and read by the pure metric
functions of :mod:`.metrics`; it knows nothing of MuJoCo or Baxter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class EpisodeLog:
    """Time series of one episode (``n`` joints, ``N`` control steps, ``T`` recorded samples).

    Attributes
    ----------
    dt : float
        Control step (s).
    error : ndarray of shape (N + 1, n)
        ``qpos - q_ref`` (rad) at every control step and after the last.
    torque : ndarray of shape (N, n)
        Commanded torque (N·m) at every step.
    t : ndarray of shape (T,)
        Times of the recorded samples (s), every ``record_every``.
    q, q_ref, tau : ndarray of shape (T, n)
        Joint angles and reference (rad), commanded torque (N·m) at ``t``.
    compensation, w_g_column_norms : ndarray of shape (T, n) or None
        A learning controller's NN torque (N·m) and its W_G column norms (-); None otherwise.
    final_w_g_column_norms : ndarray of shape (n,) or None
        W_G column norms after the last step (learning controllers only).
    clipped_per_joint : ndarray of int, shape (n,) or None
        Commands clipped by the controller, per joint (None: the controller does not count).
    saturated : ndarray of bool, shape (N, n) or None
        Steps where the simulated motor hit its effort limit (if the environment reports it).
    extras : dict of str to ndarray
        Further recorded series the environment provides, e.g. ``tool_pos`` (T, 3) m.
    scene_t : ndarray of shape (S,)
        Times of the scene samples (s).
    body_pos, body_quat : ndarray of shape (S, nbody, 3) and (S, nbody, 4)
        Body poses at ``scene_t`` (m; w x y z), empty without scene recording.
    terminated, truncated : bool
        How the episode ended (Gymnasium's flags of the last step; both False if the runner
        stopped at its own step limit).
    unstable : str or None
        Why the simulation became unstable (e.g. MuJoCo's bad-acceleration warning), or None.
    wall_time : float
        Wall-clock time of the loop (s).
    """

    dt: float
    error: np.ndarray
    torque: np.ndarray
    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    compensation: np.ndarray | None = None
    w_g_column_norms: np.ndarray | None = None
    final_w_g_column_norms: np.ndarray | None = None
    clipped_per_joint: np.ndarray | None = None
    saturated: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    scene_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    body_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    body_quat: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4)))
    terminated: bool = False
    truncated: bool = False
    unstable: str | None = None
    wall_time: float = 0.0

    @property
    def n_steps(self) -> int:
        """Control steps taken ``N``."""
        return int(self.torque.shape[0])

    @property
    def n_joints(self) -> int:
        """Joints ``n``."""
        return int(self.error.shape[1])

    @property
    def duration(self) -> float:
        """Simulated time (s)."""
        return self.n_steps * self.dt

    @property
    def adaptive(self) -> bool:
        """Whether the controller learned and reported NN compensation."""
        return self.compensation is not None
