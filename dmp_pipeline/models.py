"""DMP motion models learned from demonstrations: GMM-DMP and the LWR baseline.

Both follow scikit-learn conventions: hyper-parameters are keyword arguments
stored by ``__init__``, ``fit(demos)`` returns ``self``, learned attributes end
in ``_``, and using a model before ``fit`` raises :class:`NotFittedError`.

Shared behaviour (:class:`DMPModel`):

* One DMP per DOF (eqs. 1-4) with the paper's constants by default
  (l1 = 25, l2 = 10, alpha1 = alpha2 = 8).
* Each demonstration is time-normalised by its own duration (tau_s = its
  duration), so all demonstrations share one phase; a rollout of duration D uses
  tau_s = D (temporal scaling).
* **Unit-scaling rule for joints that barely move.** Eq. (5) divides by the
  amplitude A = theta_T - theta_1. A DOF is put under *unit scaling* when, for
  any demonstration, |A| < ``amplitude_threshold`` + ``amplitude_ratio`` * E
  (E = max_t |theta_t - theta_1|, the demo's excursion; defaults 1e-3 in the
  DOF's unit, i.e. 1 mrad for joints, and 0.2: a demo whose net motion is
  under a fifth of how far it travels, like the LASA Sine's y (net 1-2.6 mm,
  excursion 16 mm), gives forcing targets that are mostly amplified detail),
  or when the demonstrations' amplitudes have opposite signs, or (``amplitude_consistency``,
  default :data:`DEFAULT_AMPLITUDE_CONSISTENCY` = 1.0, issue 11) when the demonstrations'
  excursions agree better unscaled than scaled by their amplitudes: CV(E) < c CV(E / |A|) over
  the demos (CV = std / mean; two or more demos; c = ``amplitude_consistency``, 0 turns the
  rule off). Eq. (5) assumes that a DOF's whole motion scales with its amplitude; when the
  amplitudes vary 2x between demos but the excursions do not (LASA GShape's x, PShape's y),
  dividing by A makes the demos' forcing targets disagree and stretches a new goal's motion.
  With c = 1 the demonstrations decide: the scaling under which their excursions agree better
  is used. c < 1 would ask for more evidence before leaving the paper's scaling; c = 0.5 was
  the default at first. Measured (LASA leave-one-out, all 26 shapes x 7 folds, with the 7 %
  smoothing floor): medians 0.0564 -> 0.0554 clean and 0.0617 -> 0.0592 at 1 % noise going from
  c = 0.5 to 1.0 (c = 0.5 against no rule: GShape 0.106 -> 0.073, PShape 0.068 -> 0.062 clean).
  Under unit scaling A is replaced by 1 in both eq. (5) and eq. (4): the forcing term is learned in
  absolute units and the demonstrated motion of that DOF is reproduced as it was (a held joint stays
  held, a joint that returns near its start keeps its excursion) instead of
  being divided by ~0 or flipping sign between demonstrations. Such DOFs are
  flagged in ``unit_scaling_``; a new goal moves them (the spring still
  converges to it) but does not rescale their excursion.
* Rollout defaults: the demonstrations' mean start, mean goal and mean duration.
* The model keeps the demonstrations' DOF names (``names_``) and space (``space_``,
  ``"joint"`` or ``"task"``, see :mod:`dmp_pipeline.trajectory`); every rollout is a
  :class:`Trajectory` with them.
* **Terminal correction** (``terminal_correction=True``, default). Eq. (4)
  converges to the goal only asymptotically: at t = duration the raw rollout
  is off by whatever the forcing-term fit leaves (measured: 0.3-4 mrad on
  noise-free 7-DOF demos, up to ~20 mrad with 1 mrad encoder noise, for a
  BIC-chosen GMM with K <= 10). The rollout therefore applies a smooth
  correction: the position residual at the end is blended out along the motion
  with a minimum-jerk profile, so the motion ends exactly at the goal (the final
  velocity is what eq. (4) leaves, ~1e-3 of the peak); see
  :func:`dmp_pipeline.dmp.integrate`.
  Set ``terminal_correction=False`` for eq. (4) alone.

``.npz`` schema (``format = "baxter-lfd/dmp-model"``, ``version = 2``), written by
:meth:`DMPModel.save`:

================== ======================== ==================================================
key                dtype / shape            meaning
================== ======================== ==================================================
``kind``           str ()                   class name, ``"GMMDMP"`` or ``"LWRDMP"``
``params``         str ()                   JSON of the hyper-parameters (``get_params()``)
``names``          str (n_dof,)             DOF names
``space``          str ()                   ``"joint"`` or ``"task"``
``start``          float64 (n_dof,)         mean demonstrated start (rad or m)
``goal``           float64 (n_dof,)         mean demonstrated goal (rad or m)
``duration``       float64 ()               mean demonstrated duration (s)
``unit_scaling``   bool (n_dof,)            DOFs under the unit-scaling rule
``smoothing_*``    method str; window,      how the demos' derivatives were estimated
                   window_s, noise_std,     (:meth:`dmp_pipeline.DemoSet.smoothing_report`;
                   residual_rms, lam        optional: older files report ``"unknown"``; a
                   (n_demos, n_dof)         scalar window is broadcast, a missing window_s
                                            or noise_std reads as NaN)
GMMDMP             see :meth:`GMMDMP._learned_arrays`: ``n_components`` int (n_dof,),
                   ``weights`` (n_dof, K_max), ``means`` (n_dof, K_max, 2), ``covariances``
                   (n_dof, K_max, 2, 2) (beyond a DOF's K: weight 0, identity covariance),
                   ``bic`` (n_dof, max_components), ``log_likelihood`` (n_dof,), ``converged``
                   bool (n_dof,)
LWRDMP             ``centres``, ``widths`` (n_basis,), ``weights``, ``spread`` (n_basis, n_dof)
================== ======================== ==================================================

Version 1 files (no ``space``) still load, with the space of
:func:`dmp_pipeline.trajectory.version1_space`: ``"task"`` if the names are exactly
``x, y, z`` or ``x, y``, else ``"joint"``.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from .demos import DemoSet
from .dmp import DMPParameters, forcing_targets, integrate, phase
from .errors import DemonstrationWarning, InvalidInputError, ModelSelectionWarning, NotFittedError
from .gmm import bic_score, fit_gmm, fit_gmm_bic
from .gmr import gmr_batch, gmr_mean_batch
from .npz_format import load_npz_checked, require_keys, save_npz_atomic
from .trajectory import Trajectory, check_space, version1_space
from .validation import (
    check_dt,
    check_duration,
    check_int,
    check_number,
    check_positive,
    check_samples,
    check_vector,
    is_number,
)

MODEL_FORMAT = "baxter-lfd/dmp-model"
MODEL_VERSION = 2


#: The unit-scaling rule's consistency factor c (module docstring): a DOF is learned unscaled
#: when its demos' excursions agree better unscaled, CV(E) < c CV(E / |A|).
DEFAULT_AMPLITUDE_CONSISTENCY = 1.0


def unit_scaling_mask(demos: DemoSet, threshold: float, ratio: float,
                      consistency: float = 0.0) -> np.ndarray:
    """DOFs that fall under the unit-scaling rule (see the module docstring): (n_dof,) bool.
    ``consistency`` > 0 adds the rule CV(E) < consistency * CV(E / |A|) (two or more demos)."""
    amplitudes = demos.goals - demos.starts
    excursions = np.array([np.abs(q - q[0]).max(axis=0) for q in demos.positions])
    small = np.any(np.abs(amplitudes) < threshold + ratio * excursions, axis=0)
    mixed_sign = np.any(amplitudes > 0, axis=0) & np.any(amplitudes < 0, axis=0)
    mask = small | mixed_sign
    if consistency > 0.0 and demos.n_demos >= 2:
        with np.errstate(divide="ignore", invalid="ignore"):
            scaled = excursions / np.abs(amplitudes)
            cv_scaled = scaled.std(axis=0) / scaled.mean(axis=0)
            cv_unit = excursions.std(axis=0) / excursions.mean(axis=0)
        mask |= np.isfinite(cv_scaled) & np.isfinite(cv_unit) & (cv_unit < consistency * cv_scaled)
    return mask


def forcing_training_data(demos: DemoSet, params: DMPParameters,
                          unit_scaling: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training data of eq. (5) from every demonstration, as :meth:`DMPModel.fit` uses it.

    Each demo is time-normalised by its own duration tau; its spatial scale is
    theta_T - theta_1 per DOF, or 1 for the DOFs flagged in ``unit_scaling`` (n_dof,) bool.
    Returns phases zeta_3 (N,), forcing targets f (N, n_dof) and the index of the
    demonstration each sample comes from (N,) int, N = the demos' total number of samples.
    """
    phases, targets, owners = [], [], []
    for index, kin in enumerate(demos.kinematics()):
        tau = kin.duration
        scale = np.where(unit_scaling, 1.0, kin.q[-1] - kin.q[0])
        phases.append(phase(kin.t, tau, params.alpha1))
        targets.append(forcing_targets(kin.t, kin.q, kin.qd, kin.qdd, tau, params, scale))
        owners.append(np.full(kin.t.size, index))
    return np.concatenate(phases), np.concatenate(targets), np.concatenate(owners)


class DMPModel:
    """Base class: forcing-target extraction, rollout and files. Use a subclass."""

    _kind = "base"

    def __init__(self, *, l1: float = 25.0, l2: float = 10.0, alpha1: float = 8.0,
                 alpha2: float = 8.0, amplitude_threshold: float = 1e-3,
                 amplitude_ratio: float = 0.2, terminal_correction: bool = True,
                 amplitude_consistency: float = DEFAULT_AMPLITUDE_CONSISTENCY) -> None:
        self.l1 = l1
        self.l2 = l2
        self.alpha1 = alpha1
        self.alpha2 = alpha2
        self.amplitude_threshold = amplitude_threshold
        self.amplitude_ratio = amplitude_ratio
        self.amplitude_consistency = amplitude_consistency
        self.terminal_correction = terminal_correction

    # ------------------------------------------------------------------ parameters
    def get_params(self) -> dict:
        """Hyper-parameters as a dict (the constructor's keyword arguments)."""
        return {name: getattr(self, name) for name in self._param_names()}

    @classmethod
    def _param_names(cls) -> list[str]:
        return ["l1", "l2", "alpha1", "alpha2", "amplitude_threshold", "amplitude_ratio",
                "amplitude_consistency", "terminal_correction"]

    @property
    def dmp_parameters(self) -> DMPParameters:
        """The constants of eqs. (1)-(4) as a :class:`DMPParameters`."""
        return DMPParameters(self.l1, self.l2, self.alpha1, self.alpha2)

    def _validate_params(self) -> None:
        self.dmp_parameters  # noqa: B018 - validates l1, l2, alpha1, alpha2
        check_positive("amplitude_threshold", self.amplitude_threshold)
        if not (is_number(self.amplitude_ratio) and 0 <= self.amplitude_ratio < 1):
            raise InvalidInputError(
                f"amplitude_ratio must be in [0, 1), got {self.amplitude_ratio!r}")
        check_number("amplitude_consistency", self.amplitude_consistency, minimum=0.0)

    # ------------------------------------------------------------------ fitting
    def fit(self, demos: DemoSet, *, progress: Callable[[int, int], None] | None = None) -> DMPModel:
        """Learn one DMP per DOF from ``demos``; returns ``self``.

        ``progress(done, n_dof)``, if given, is called after each DOF's forcing term is fitted
        (progress bars; it does not change the result)."""
        if not isinstance(demos, DemoSet):
            raise InvalidInputError(f"fit expects a DemoSet, got {type(demos).__name__}")
        self._validate_params()
        params = self.dmp_parameters
        self.unit_scaling_ = unit_scaling_mask(demos, self.amplitude_threshold,
                                               self.amplitude_ratio, self.amplitude_consistency)
        self.phase_data_, self.forcing_data_, self.demo_index_ = forcing_training_data(
            demos, params, self.unit_scaling_)
        if not np.all(np.isfinite(self.forcing_data_)):
            raise InvalidInputError("forcing targets are not finite: check the demonstrations")
        self.n_dof_ = demos.n_dof
        self.names_ = tuple(demos.names)
        self.space_ = demos.space
        self.start_ = demos.starts.mean(axis=0)
        self.goal_ = demos.goals.mean(axis=0)
        self.duration_ = float(demos.durations.mean())
        self.smoothing_ = demos.smoothing_report()
        for message in demos.disagreements(self.amplitude_threshold):
            warnings.warn(message, DemonstrationWarning, stacklevel=2)
        self._fit_forcing(self.phase_data_, self.forcing_data_, progress)
        return self

    def _fit_forcing(self, xi: np.ndarray, f: np.ndarray,
                     progress: Callable[[int, int], None] | None = None) -> None:  # pragma: no cover
        raise NotImplementedError

    def _predict_forcing(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _predict_forcing_mean(self, xi: np.ndarray) -> np.ndarray:
        return self._predict_forcing(xi)[0]

    def _check_fitted(self) -> None:
        if not hasattr(self, "n_dof_"):
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet: call fit(demos) first")

    # ------------------------------------------------------------------ prediction
    def forcing(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Learned forcing term at phases ``xi`` (T,): mean and variance, each (T, n_dof)."""
        self._check_fitted()
        xi = np.asarray(xi, dtype=float).ravel()
        if not np.all(np.isfinite(xi)):
            raise InvalidInputError("phase values contain NaN or inf")
        return self._predict_forcing(xi)

    def _vector(self, name: str, value, default: np.ndarray) -> np.ndarray:
        """``value`` as finite floats (n_dof,) (:func:`~dmp_pipeline.validation.check_vector`), or
        a copy of ``default`` for None."""
        if value is None:
            return default.copy()
        return check_vector(name, [value] if is_number(value) else value, self.n_dof_)

    def rollout(self, start: Sequence[float] | None = None, goal: Sequence[float] | None = None,
                duration: float | None = None, dt: float = 0.001) -> Trajectory:
        """Generate a motion from the learned DMPs (eq. 4 with the learned forcing term).

        Parameters
        ----------
        start, goal : array-like of shape (n_dof,), optional
            theta_0 and theta_g; default the demonstrations' mean start and goal.
            A new start/goal rescales the motion by (theta_g - theta_0) (spatial
            scaling) except for DOFs in ``unit_scaling_``.
        duration : float, optional
            Duration in s (tau_s); default the demonstrations' mean duration.
        dt : float
            Sample interval in s; the grid is ``linspace(0, duration, n)`` with
            ``n = round(duration / dt) + 1`` so the last sample is at ``duration``.

        Returns
        -------
        Trajectory
            ``t`` (T,), ``q``, ``qd``, ``qdd`` (T, n_dof), starting at rest at ``start``, with
            the model's ``names_`` and ``space_``.
        """
        self._check_fitted()
        start = self._vector("start", start, self.start_)
        goal = self._vector("goal", goal, self.goal_)
        duration = self.duration_ if duration is None else check_duration("duration", duration)
        dt = check_dt("dt", dt)
        n_samples = max(check_samples("rollout", duration, dt), 2)
        t = np.linspace(0.0, duration, n_samples)
        params = self.dmp_parameters
        scale = np.where(self.unit_scaling_, 1.0, goal - start)
        forcing_mean = self._predict_forcing_mean(phase(t, duration, params.alpha1))
        q, qd, qdd = integrate(t, start, goal, duration, params, scale, forcing_mean,
                               terminal_correction=bool(self.terminal_correction))
        return Trajectory(t, q, qd, qdd, names=self.names_, space=self.space_)

    # ------------------------------------------------------------------ files
    def _learned_arrays(self) -> dict[str, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _restore_learned(self, arrays: dict[str, np.ndarray]) -> None:  # pragma: no cover
        raise NotImplementedError

    def save(self, path: str | os.PathLike) -> None:
        """Write the fitted model to ``path`` (``.npz``, the schema of the module docstring),
        atomically."""
        self._check_fitted()
        arrays = {
            "kind": np.array(type(self).__name__),
            "params": np.array(json.dumps(self.get_params())),
            "names": np.array(self.names_, dtype=str),
            "space": np.array(self.space_),
            "start": self.start_, "goal": self.goal_,
            "duration": np.array(self.duration_),
            "unit_scaling": self.unit_scaling_,
            "smoothing_method": np.array(str(self.smoothing_["method"])),
            "smoothing_residual_rms": np.asarray(self.smoothing_["residual_rms"], float),
            "smoothing_lam": np.asarray(self.smoothing_["lam"], float),
            "smoothing_window": np.asarray(self.smoothing_["window"], np.int64),
            "smoothing_window_s": np.asarray(self.smoothing_["window_s"], float),
            "smoothing_noise_std": np.asarray(self.smoothing_["noise_std"], float),
        }
        arrays.update(self._learned_arrays())
        save_npz_atomic(path, MODEL_FORMAT, MODEL_VERSION, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> DMPModel:
        """Read a model written by :meth:`save` (``GMMDMP.load`` or ``LWRDMP.load``).

        Called on :class:`DMPModel` itself it returns whichever kind the file holds. Version 1
        and 2 files load (see the module docstring).
        """
        arrays = load_npz_checked(path, MODEL_FORMAT, MODEL_VERSION)
        version = int(arrays["version"])
        require_keys(arrays, ["kind", "params", "names", "start", "goal", "duration",
                              "unit_scaling"] + (["space"] if version >= 2 else []), path)
        kinds = {klass.__name__: klass for klass in (GMMDMP, LWRDMP)}
        kind = str(arrays["kind"])
        if kind not in kinds:
            raise InvalidInputError(f"{path}: unknown model kind {kind!r}")
        klass = kinds[kind]
        if cls is not DMPModel and klass is not cls:
            raise InvalidInputError(f"{path}: holds a {kind}, not a {cls.__name__}")
        try:
            model = klass(**json.loads(str(arrays["params"])))
            model._validate_params()
            model.names_ = tuple(str(n) for n in np.atleast_1d(arrays["names"]))
            model.n_dof_ = len(model.names_)
            model.space_ = (check_space(str(arrays["space"])) if version >= 2
                            else version1_space(model.names_))
            model.start_ = np.asarray(arrays["start"], float)
            model.goal_ = np.asarray(arrays["goal"], float)
            model.duration_ = check_duration("duration", float(arrays["duration"]))
            model.unit_scaling_ = np.asarray(arrays["unit_scaling"], bool)
            model.smoothing_ = _smoothing_from_arrays(arrays, model.n_dof_)
            for name in ("start_", "goal_", "unit_scaling_"):
                if getattr(model, name).shape != (model.n_dof_,):
                    raise InvalidInputError(f"field {name[:-1]!r} has the wrong shape")
            for name in ("start_", "goal_"):
                if not np.all(np.isfinite(getattr(model, name))):
                    raise ValueError(f"field {name[:-1]!r} contains NaN or inf")
            with np.errstate(all="ignore"):      # garbage numbers are refused below, not warned about
                model._restore_learned(arrays)
        except (TypeError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"{path}: corrupted model file ({exc})") from None
        return model


def _smoothing_from_arrays(arrays: dict, n_dof: int) -> dict:
    """The ``smoothing_`` report of a model file (see the schema: older files lack some keys)."""
    if "smoothing_method" not in arrays:
        empty = np.zeros((0, n_dof))
        return {"method": "unknown", "residual_rms": empty, "lam": empty.copy(),
                "window": np.zeros((0, n_dof), np.int64), "window_s": empty.copy(), "noise_std": empty.copy()}
    residual = np.asarray(arrays["smoothing_residual_rms"], float)
    if residual.ndim != 2 or residual.shape[1] != n_dof:
        raise ValueError(f"smoothing_residual_rms has shape {residual.shape}, expected (n_demos, {n_dof})")
    missing = np.full(residual.shape, np.nan)
    window = np.broadcast_to(np.asarray(arrays["smoothing_window"], np.int64), residual.shape).copy()
    report = {"method": str(arrays["smoothing_method"]), "residual_rms": residual,
              "lam": np.asarray(arrays["smoothing_lam"], float), "window": window,
              "window_s": np.asarray(arrays.get("smoothing_window_s", missing), float),
              "noise_std": np.asarray(arrays.get("smoothing_noise_std", missing), float)}
    for key in ("lam", "window_s", "noise_std"):
        if report[key].shape != residual.shape:
            raise ValueError(f"smoothing_{key} has shape {report[key].shape}, expected {residual.shape}")
    return report


#: GMMDMP's default BIC search (issue 11): K = 1, 2, ... up to this cap ...
DEFAULT_MAX_COMPONENTS = 30
#: ... stopping a DOF's sweep once this many consecutive K after BIC's best were all worse.
DEFAULT_BIC_PATIENCE = 3


class GMMDMP(DMPModel):
    """GMM-DMP: forcing term encoded by a GMM (eqs. 8-16), retrieved by GMR (eqs. 17-24).

    One 2-D mixture over (phase, f) per DOF, fitted to the data of all
    demonstrations together.

    Parameters
    ----------
    max_components : int, default :data:`DEFAULT_MAX_COMPONENTS` (30)
        Largest K tried; K is chosen by BIC (eq. 16) over 1, 2, ... A cap that BIC's choice
        reaches is warned about (:class:`~dmp_pipeline.errors.ModelSelectionWarning`,
        ``bic_at_cap_``): then the cap, not BIC, chose the model. Why 30 (issue 11, LASA
        leave-one-out, ``benchmarks/bench_generalisation.py``): with 10, BIC's choice was the cap
        in 52-85 % of the fits; with 30 and patience 3, in 7-10 % (4-7 % with the first 5 % smoothing
        floor).
    bic_patience : int or None, default :data:`DEFAULT_BIC_PATIENCE` (3)
        Stop a DOF's sweep once BIC has not improved for this many consecutive K (the choice
        is then interior), so a large ``max_components`` costs only the K up to BIC's minimum
        plus ``bic_patience``; None sweeps every K up to ``max_components``. Why 3: patience 6
        was 0.4 % better on clean LASA at 50 % more fit time, with 24-27 % of the choices at
        the cap (it reaches 30 more often).
    n_components : int, optional
        An explicit K for every DOF (skips the BIC sweep).
    phase_coordinate : {"log", "linear"}
        The GMM's input coordinate. ``"linear"`` is eq. (8) literally, a
        mixture over (zeta_3, f). ``"log"`` (default) uses u = -ln(zeta_3) /
        alpha1 = t / tau_s (normalised time, in [0, 1]) instead: the same
        function f(zeta_3), but the components spread evenly over the motion,
        whereas zeta_3 squeezes the last half of every motion into
        zeta_3 < exp(-alpha1 / 2) = 0.018, where K <= 10 components cannot
        resolve f. Measured on 7-DOF demos: raw end error 0.7-1.3 mrad with
        "log" against 3-6 mrad with "linear". ``means_`` and ``covariances_``
        are in this coordinate (input first).
    reg_covar, tol, max_iter, n_init :
        Covariance floor (standardised units), EM tolerance on the mean
        log-likelihood, EM iteration cap, k-means++ restarts per K
        (see :mod:`dmp_pipeline.gmm`).
    random_state : int
        Seed of the k-means++ initialisation; the same seed gives the same model.
    l1, l2, alpha1, alpha2, amplitude_threshold, amplitude_ratio, amplitude_consistency :
        DMP constants and the unit-scaling rule (module docstring).

    Attributes
    ----------
    weights_, means_, covariances_ : list (one per DOF) of arrays (K,), (K, 2), (K, 2, 2)
    n_components_ : ndarray (n_dof,) int
    bic_at_cap_ : ndarray (n_dof,) bool
        DOFs whose chosen K is ``max_components``.
    bic_ : ndarray (n_dof, max_components)
        BIC score of each K (inf where not evaluated; all inf except the chosen
        K's entry when ``n_components`` is given).
    log_likelihood_ : ndarray (n_dof,)
    converged_ : ndarray (n_dof,) bool
    start_, goal_ : ndarray (n_dof,); duration_ : float; unit_scaling_ : ndarray (n_dof,) bool
    names_ : tuple of str (n_dof,); space_ : "joint" or "task" (from the demonstrations)
    phase_data_ (N,), forcing_data_ (N, n_dof), demo_index_ (N,) : the training data of eq. (5).
    """

    def __init__(self, max_components: int = DEFAULT_MAX_COMPONENTS, *,
                 bic_patience: int | None = DEFAULT_BIC_PATIENCE,
                 n_components: int | None = None,
                 phase_coordinate: str = "log", reg_covar: float = 1e-6, tol: float = 1e-4,
                 max_iter: int = 500, n_init: int = 1, random_state: int = 0, l1: float = 25.0, l2: float = 10.0,
                 alpha1: float = 8.0, alpha2: float = 8.0,
                 amplitude_threshold: float = 1e-3, amplitude_ratio: float = 0.2,
                 terminal_correction: bool = True,
                 amplitude_consistency: float = DEFAULT_AMPLITUDE_CONSISTENCY) -> None:
        super().__init__(l1=l1, l2=l2, alpha1=alpha1, alpha2=alpha2,
                         amplitude_threshold=amplitude_threshold,
                         amplitude_ratio=amplitude_ratio,
                         terminal_correction=terminal_correction,
                         amplitude_consistency=amplitude_consistency)
        self.max_components = max_components
        self.bic_patience = bic_patience
        self.n_components = n_components
        self.phase_coordinate = phase_coordinate
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.n_init = n_init
        self.random_state = random_state

    @classmethod
    def _param_names(cls) -> list[str]:
        return ["max_components", "bic_patience", "n_components", "phase_coordinate", "reg_covar", "tol",
                "max_iter", "n_init", "random_state"] + super()._param_names()

    def _validate_params(self) -> None:
        super()._validate_params()
        check_int("max_components", self.max_components, minimum=1)
        if self.bic_patience is not None:
            check_int("bic_patience", self.bic_patience, minimum=1)
        if self.n_components is not None:
            check_int("n_components", self.n_components, minimum=1)
        check_positive("reg_covar", self.reg_covar)
        if self.phase_coordinate not in ("log", "linear"):
            raise InvalidInputError(
                f"phase_coordinate must be 'log' or 'linear', got {self.phase_coordinate!r}")
        check_positive("tol", self.tol)
        check_int("max_iter", self.max_iter, minimum=1)
        check_int("n_init", self.n_init, minimum=1)
        check_int("random_state", self.random_state)

    def gmm_input(self, xi: np.ndarray) -> np.ndarray:
        """Map phases zeta_3 (T,) to the GMM's input coordinate (see ``phase_coordinate``)."""
        if self.phase_coordinate == "linear":
            return np.asarray(xi, dtype=float)
        return -np.log(np.maximum(xi, np.finfo(float).tiny)) / self.alpha1

    def _fit_forcing(self, xi: np.ndarray, f: np.ndarray,
                     progress: Callable[[int, int], None] | None = None) -> None:
        self._padded = None
        xi = self.gmm_input(xi)
        options = dict(reg_covar=self.reg_covar, tol=self.tol, max_iter=self.max_iter,
                       n_init=self.n_init)
        seeds = np.random.default_rng(self.random_state).integers(0, 2**63 - 1, size=f.shape[1])
        self.weights_, self.means_, self.covariances_ = [], [], []
        width = max(self.max_components, self.n_components or 0)
        self.bic_ = np.full((f.shape[1], width), np.inf)
        log_likelihood, converged, chosen = [], [], []
        for dof in range(f.shape[1]):
            data = np.column_stack([xi, f[:, dof]])
            if self.n_components is None:
                mixture, scores = fit_gmm_bic(data, self.max_components, rng=int(seeds[dof]),
                                              patience=self.bic_patience, **options)
                self.bic_[dof, :scores.size] = scores
            else:
                mixture = fit_gmm(data, self.n_components, rng=int(seeds[dof]), **options)
                self.bic_[dof, self.n_components - 1] = bic_score(
                    mixture.log_likelihood, self.n_components, data.shape[0])
            self.weights_.append(mixture.weights)
            self.means_.append(mixture.means)
            self.covariances_.append(mixture.covariances)
            log_likelihood.append(mixture.log_likelihood)
            converged.append(mixture.converged)
            chosen.append(mixture.n_components)
            if progress is not None:
                progress(dof + 1, f.shape[1])
        self.n_components_ = np.array(chosen, dtype=int)
        self.bic_at_cap_ = (self.n_components_ >= self.max_components) & (self.n_components is None)
        if self.bic_at_cap_.any():
            names = ", ".join(self.names_[i] if hasattr(self, "names_") else str(i)
                              for i in np.flatnonzero(self.bic_at_cap_))
            warnings.warn(f"BIC chose the cap max_components={self.max_components} for {names}: raise "
                          f"max_components (the cap, not BIC, chose the model)", ModelSelectionWarning,
                          stacklevel=3)
        self.log_likelihood_ = np.array(log_likelihood)
        self.converged_ = np.array(converged, dtype=bool)

    def _padded_mixtures(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if getattr(self, "_padded", None) is None:
            arrays = self._learned_arrays()
            self._padded = (arrays["weights"], arrays["means"], arrays["covariances"])
        return self._padded

    def _predict_forcing(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return gmr_batch(self.gmm_input(xi), *self._padded_mixtures())

    def _predict_forcing_mean(self, xi: np.ndarray) -> np.ndarray:
        return gmr_mean_batch(self.gmm_input(xi), *self._padded_mixtures())

    def _learned_arrays(self) -> dict[str, np.ndarray]:
        k_max = int(self.n_components_.max())
        weights = np.zeros((self.n_dof_, k_max))
        means = np.zeros((self.n_dof_, k_max, 2))
        covariances = np.tile(np.eye(2), (self.n_dof_, k_max, 1, 1))
        for dof, k in enumerate(self.n_components_):
            weights[dof, :k] = self.weights_[dof]
            means[dof, :k] = self.means_[dof]
            covariances[dof, :k] = self.covariances_[dof]
        return {"n_components": self.n_components_, "weights": weights, "means": means,
                "covariances": covariances, "bic": self.bic_,
                "log_likelihood": self.log_likelihood_, "converged": self.converged_}

    def _restore_learned(self, arrays: dict[str, np.ndarray]) -> None:
        for key in ("n_components", "weights", "means", "covariances", "bic", "log_likelihood",
                    "converged"):
            if key not in arrays:
                raise KeyError(key)
        counts = np.asarray(arrays["n_components"], int)
        weights, means, covariances = arrays["weights"], arrays["means"], arrays["covariances"]
        if counts.shape != (self.n_dof_,) or weights.shape[0] != self.n_dof_ \
                or means.shape != weights.shape + (2,) \
                or covariances.shape != weights.shape + (2, 2) \
                or np.any(counts < 1) or np.any(counts > weights.shape[1]):
            raise ValueError("mixture arrays have inconsistent shapes")
        self._padded = None
        self.n_components_ = counts
        self.weights_ = [weights[d, :k].copy() for d, k in enumerate(counts)]
        self.means_ = [means[d, :k].copy() for d, k in enumerate(counts)]
        self.covariances_ = [covariances[d, :k].copy() for d, k in enumerate(counts)]
        for w, c in zip(self.weights_, self.covariances_, strict=True):
            det = c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2
            if not (np.all(np.isfinite(c)) and np.all(det > 0) and np.all(w > 0)
                    and abs(w.sum() - 1.0) < 1e-6):
                raise ValueError("mixture parameters are not a valid GMM")
        if not all(np.all(np.isfinite(m)) for m in self.means_):
            raise ValueError("mixture means contain NaN or inf")
        self.bic_ = np.asarray(arrays["bic"], float)
        self.bic_at_cap_ = (self.n_components_ >= self.max_components) & (self.n_components is None)
        self.log_likelihood_ = np.asarray(arrays["log_likelihood"], float)
        self.converged_ = np.asarray(arrays["converged"], bool)


class LWRDMP(DMPModel):
    """The paper's baseline: forcing term of eqs. (6)-(7) learned by LWR.

    ``n_basis`` normalised Gaussian basis functions of the phase with centres
    c_i = exp(-alpha1 * i / (n_basis - 1)) (evenly spaced in time) and widths
    h_i = ``width`` / (c_{i+1} - c_i)^2 (the last reuses the previous spacing),
    so neighbouring bases cross near exp(-width / 4) (default 2: ~0.6, enough
    overlap for a smooth f without blurring 50 bases into each other). Each weight gamma_i is the
    locally weighted least-squares constant, gamma_i = sum_t psi_i f_t / sum_t
    psi_i, over the pooled data of all demonstrations given (the paper fits one
    demonstration per model).

    Attributes
    ----------
    centres_, widths_ : ndarray (n_basis,)
    weights_ : ndarray (n_basis, n_dof)  gamma_i of eq. (6)
    spread_ : ndarray (n_basis, n_dof)   locally weighted residual variance per basis
    start_, goal_, duration_, unit_scaling_, names_, space_ : as for :class:`GMMDMP`
    """

    def __init__(self, n_basis: int = 50, *, width: float = 2.0, l1: float = 25.0,
                 l2: float = 10.0, alpha1: float = 8.0, alpha2: float = 8.0,
                 amplitude_threshold: float = 1e-3, amplitude_ratio: float = 0.2,
                 terminal_correction: bool = True,
                 amplitude_consistency: float = DEFAULT_AMPLITUDE_CONSISTENCY) -> None:
        super().__init__(l1=l1, l2=l2, alpha1=alpha1, alpha2=alpha2,
                         amplitude_threshold=amplitude_threshold,
                         amplitude_ratio=amplitude_ratio,
                         terminal_correction=terminal_correction,
                         amplitude_consistency=amplitude_consistency)
        self.n_basis = n_basis
        self.width = width

    @classmethod
    def _param_names(cls) -> list[str]:
        return ["n_basis", "width"] + super()._param_names()

    def _validate_params(self) -> None:
        super()._validate_params()
        check_int("n_basis", self.n_basis, minimum=2)
        check_positive("width", self.width)

    def _activations(self, xi: np.ndarray) -> np.ndarray:
        """Unnormalised Gaussians psi_i(xi) of eq. (7), shape (T, n_basis), max-shifted."""
        log_psi = -self.widths_[None, :] * (xi[:, None] - self.centres_[None, :]) ** 2
        return np.exp(log_psi - log_psi.max(axis=1, keepdims=True))

    def _fit_forcing(self, xi: np.ndarray, f: np.ndarray,
                     progress: Callable[[int, int], None] | None = None) -> None:
        self.centres_ = np.exp(-self.alpha1 * np.linspace(0.0, 1.0, self.n_basis))
        spacing = np.abs(np.diff(self.centres_))
        spacing = np.append(spacing, spacing[-1])
        self.widths_ = self.width / spacing**2
        log_psi = -self.widths_[None, :] * (xi[:, None] - self.centres_[None, :]) ** 2
        psi = np.exp(log_psi)
        mass = psi.sum(axis=0)
        # A basis that no sample reaches falls back to its nearest sample.
        empty = mass < 1e-300
        if np.any(empty):
            psi[:, empty] = np.exp(log_psi[:, empty] - log_psi[:, empty].max(axis=0))
            mass = psi.sum(axis=0)
        self.weights_ = psi.T @ f / mass[:, None]
        residual = (f[:, None, :] - self.weights_[None, :, :]) ** 2
        self.spread_ = np.einsum("tb,tbd->bd", psi, residual) / mass[:, None]
        if progress is not None:                                        # all DOFs in one solve
            progress(f.shape[1], f.shape[1])

    def _predict_forcing(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        psi = self._activations(xi)
        phi = psi / psi.sum(axis=1, keepdims=True)                     # eq. (7)
        mean = phi @ self.weights_                                      # eq. (6)
        variance = phi @ self.spread_
        return mean, variance

    def _learned_arrays(self) -> dict[str, np.ndarray]:
        return {"centres": self.centres_, "widths": self.widths_, "weights": self.weights_,
                "spread": self.spread_}

    def _restore_learned(self, arrays: dict[str, np.ndarray]) -> None:
        for key in ("centres", "widths", "weights", "spread"):
            if key not in arrays:
                raise KeyError(key)
        self.centres_ = np.asarray(arrays["centres"], float)
        self.widths_ = np.asarray(arrays["widths"], float)
        self.weights_ = np.asarray(arrays["weights"], float)
        self.spread_ = np.asarray(arrays["spread"], float)
        if self.centres_.shape != (self.n_basis,) or self.weights_.shape != (self.n_basis, self.n_dof_):
            raise ValueError("basis arrays have inconsistent shapes")
        if not all(np.all(np.isfinite(a)) for a in (self.centres_, self.widths_, self.weights_, self.spread_)):
            raise ValueError("basis arrays contain NaN or inf")
