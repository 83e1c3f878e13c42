"""Bounded reward terms in dm_control's convention: :func:`dm_control.utils.rewards.tolerance`.

Every task's reward is built from terms in [0, 1] that are 1 where the task wants the
quantity (inside ``bounds``) and fall off smoothly outside over ``margin`` (the suite's
convention, e.g. ``cartpole``'s ``upright`` and ``small_control``). :class:`Tolerance` fixes one
such term's parameters, checks them once with dm_control's own function, and evaluates it

* on arrays and for every sigmoid by calling :func:`dm_control.utils.rewards.tolerance` itself;
* on a Python float (the per-step path of an environment at 1 kHz) for the ``"gaussian"``,
  ``"linear"`` and ``"quadratic"`` sigmoids with the same closed forms in scalar ``math``
  (dm_control's call costs ~8 us per scalar, a large share of a ~8 us physics step); the test
  suite checks the two agree to 1e-12 over the whole range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from dm_control.utils import rewards as _dm_rewards

from dmp_pipeline.errors import InvalidInputError

#: Sigmoids with a scalar closed form here; the others go through dm_control on every call.
_SCALAR_SIGMOIDS = ("gaussian", "linear", "quadratic")


@dataclass(frozen=True)
class Tolerance:
    """``tolerance(x, bounds, margin, sigmoid, value_at_margin)`` of dm_control with fixed parameters.

    Parameters (dm_control's meaning)
    ----------
    bounds : (float, float)
        Inclusive interval where the term is 1 (may be infinite at either end).
    margin : float
        Distance outside ``bounds`` at which the term has fallen to ``value_at_margin``
        (same unit as ``x``); 0: the term is 0 outside the bounds.
    sigmoid : str
        dm_control's shape: "gaussian", "linear", "quadratic", "hyperbolic", "long_tail",
        "cosine", "tanh_squared", "reciprocal".
    value_at_margin : float
        Term value at ``margin`` from the bounds, in (0, 1) (0 allowed for "linear" and
        "quadratic", which then reach 0 at the margin).
    """

    bounds: tuple[float, float] = (0.0, 0.0)
    margin: float = 0.0
    sigmoid: str = "gaussian"
    value_at_margin: float = 0.1
    _scale: float = field(init=False, repr=False, compare=False, default=0.0)

    def __post_init__(self) -> None:
        lower, upper = (float(b) for b in self.bounds)
        object.__setattr__(self, "bounds", (lower, upper))
        try:                                   # dm_control's own checks of every parameter
            _dm_rewards.tolerance(0.5 * (lower + upper) if math.isfinite(lower + upper) else 0.0,
                                  bounds=(lower, upper), margin=float(self.margin), sigmoid=self.sigmoid,
                                  value_at_margin=float(self.value_at_margin))
            _dm_rewards.tolerance(upper + 1.0 if math.isfinite(upper) else lower - 1.0, bounds=(lower, upper),
                                  margin=float(self.margin), sigmoid=self.sigmoid,
                                  value_at_margin=float(self.value_at_margin))
        except ValueError as exc:
            raise InvalidInputError(f"reward tolerance {self!r}: {exc}") from None
        value = float(self.value_at_margin)
        scale = {"gaussian": lambda: math.sqrt(-2.0 * math.log(value)) if value > 0 else math.inf,
                 "linear": lambda: 1.0 - value,
                 "quadratic": lambda: math.sqrt(1.0 - value)}.get(self.sigmoid, lambda: 0.0)()
        object.__setattr__(self, "_scale", scale)

    def __call__(self, x: float | np.ndarray) -> float | np.ndarray:
        """The term at ``x`` (a float gives a float, an array an array of the same shape), in [0, 1]."""
        if type(x) is float and self.sigmoid in _SCALAR_SIGMOIDS:
            lower, upper = self.bounds
            if lower <= x <= upper:
                return 1.0
            margin = self.margin
            if margin == 0.0:                  # outside, no margin (NaN too, as dm_control)
                return 0.0
            d = ((lower - x) if x < lower else (x - upper)) / margin * self._scale
            if self.sigmoid == "gaussian":
                return math.exp(-0.5 * d * d)
            if self.sigmoid == "linear":
                return 1.0 - d if abs(d) < 1.0 else 0.0
            return 1.0 - d * d if abs(d) < 1.0 else 0.0
        return _dm_rewards.tolerance(x, bounds=self.bounds, margin=self.margin, sigmoid=self.sigmoid,
                                     value_at_margin=self.value_at_margin)


    def closed_form_factor(self) -> float:
        """``(scale / margin)^2`` (1 / unit^2) of a term at 0 (``bounds == (0, 0)``): the term is
        ``exp(-0.5 f x^2)`` (gaussian) or ``max(0, 1 - f x^2)`` (quadratic). ValueError otherwise."""
        if not (self.bounds == (0.0, 0.0) and self.margin > 0.0 and self.sigmoid in ("gaussian", "quadratic")):
            raise ValueError(f"{self!r} has no closed form at 0")
        return (self._scale / self.margin) ** 2


def check_weight(name: str, value: object) -> float:
    """A reward weight: a finite float >= 0, or :class:`InvalidInputError` naming ``name``."""
    try:
        weight = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number >= 0, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(weight) or weight < 0:
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return weight
