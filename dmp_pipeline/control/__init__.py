"""Adaptive neural joint control of the paper's section IV (eqs. 25-54) and its tracking metrics.

Public API::

    from dmp_pipeline.control import AdaptiveNeuralController, RobotDescription
    ctrl = AdaptiveNeuralController.from_robot(robot, dt=0.001)   # any arm described as data
    tau = ctrl.step(obs)                                          # (n,) N·m from an observation
    metrics = tracking_metrics(log, ctrl.envelope_)               # pure function of an EpisodeLog

For Baxter, ``envs.robot.baxter_controller(dt=0.001)`` builds the controller and
``envs.evaluate.evaluate_tracking`` runs and measures a closed-loop episode.

Modules: :mod:`.robot` (an arm as data), :mod:`.rbf` (RBF networks, eqs. 27-29, 39-41, 48),
:mod:`.transform` (error transformation and envelope, eqs. 30-35), :mod:`.controller` (the
controller, eq. 36, and the baselines), :mod:`._kernels` (the compiled numba step of the fast
path), :mod:`.episode` (the typed log of an episode), :mod:`.metrics` (tracking metrics).
"""

from .controller import (
    AdaptiveNeuralController,
    ComputedTorqueController,
    ControlInputError,
    ControllerGains,
    ControlStep,
    InitialErrorError,
)
from .episode import EpisodeLog
from .metrics import DEFAULT_TRANSIENT, TrackingMetrics, envelope_violations, tracking_metrics
from .rbf import CrossGridRBF, FastDynamicsNetworks, GridSpec, NetworkConfig, PlainDynamicsNetworks
from .robot import RobotDescription
from .transform import Envelope

__all__ = [
    "DEFAULT_TRANSIENT", "AdaptiveNeuralController", "ComputedTorqueController", "ControlInputError",
    "ControlStep", "ControllerGains", "CrossGridRBF", "Envelope", "EpisodeLog", "FastDynamicsNetworks", "GridSpec",
    "InitialErrorError", "NetworkConfig", "PlainDynamicsNetworks", "RobotDescription", "TrackingMetrics",
    "envelope_violations", "tracking_metrics",
]
