"""Adaptive neural joint control of the paper's section IV (eqs. 25-54) and its evaluation (section V-A).

Public API::

    from dmp_pipeline.control import AdaptiveNeuralController, evaluate_tracking
    ctrl = AdaptiveNeuralController.for_baxter(dt=0.001)
    tau = ctrl.step(obs)                      # (7,) N·m from an environment observation
    metrics = evaluate_tracking("BaxterTrack-v0", controller="rbfnn", duration=20.0, seed=0)

Modules: :mod:`.rbf` (RBF networks, eqs. 27-29, 39-41, 48), :mod:`.transform` (error
transformation and envelope, eqs. 30-35), :mod:`.controller` (the controller, eq. 36, and the
baselines), :mod:`._kernels` (the compiled numba step of the fast path), :mod:`.evaluate`
(closed-loop runs and metrics).
"""

from .controller import (
    CONTROLLERS,
    AdaptiveNeuralController,
    ComputedTorqueController,
    ControlInputError,
    ControllerGains,
    ControlStep,
    InitialErrorError,
    make_controller,
)
from .evaluate import evaluate_tracking
from .rbf import CrossGridRBF, FastDynamicsNetworks, GridSpec, NetworkConfig, PlainDynamicsNetworks
from .transform import Envelope

__all__ = [
    "CONTROLLERS", "AdaptiveNeuralController", "ComputedTorqueController", "ControlInputError", "ControlStep",
    "ControllerGains", "CrossGridRBF", "Envelope", "FastDynamicsNetworks", "GridSpec", "InitialErrorError",
    "NetworkConfig", "PlainDynamicsNetworks", "evaluate_tracking", "make_controller",
]
