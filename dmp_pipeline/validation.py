"""Input validation shared by every layer (the API, the files and the command line), and the
documented caps that bound memory.

Every check raises :class:`~dmp_pipeline.errors.InvalidInputError` with a one-line message
that names the parameter, what was expected and what was given. Booleans are never accepted
as numbers (``True`` is an ``int`` to Python, not to a user).

Caps (why: a trajectory or recording is held in memory as float64 arrays; these keep one
case well inside the 24 GiB of the machines we run on, and far beyond any real motion):

============================ ============ ==================================================
cap                          value        what it bounds
============================ ============ ==================================================
:data:`MAX_SAMPLES`          2,000,000    samples of one trajectory, reference or demo
                                          (33 min at 1 kHz; 7 DOF x 3 arrays x 8 B = 336 MB)
:data:`MAX_DURATION`         3,600 s      duration of a motion or an episode
:data:`MIN_DT`               1e-5 s       sample interval of a rollout or a trajectory
============================ ============ ==================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

from .errors import InvalidInputError

#: Most samples one trajectory, reference or demonstration may have.
MAX_SAMPLES = 2_000_000
#: Longest motion or episode (s).
MAX_DURATION = 3600.0
#: Smallest sample interval (s).
MIN_DT = 1e-5


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (a Python or numpy int or float, not a bool)."""
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def check_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int within ``[minimum, maximum]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral):
        raise InvalidInputError(f"{name} must be an int, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise InvalidInputError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise InvalidInputError(f"{name} must be <= {maximum}, got {value}")
    return value


def check_number(name: str, value: Any, *, minimum: float | None = None, maximum: float | None = None,
                 strict_minimum: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within the bounds (``> minimum`` if ``strict_minimum``)."""
    suffix = f" {unit}" if unit else ""
    if not is_number(value):
        raise InvalidInputError(f"{name} must be a number{suffix and ' of' + suffix}, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (value <= minimum if strict_minimum else value < minimum):
        raise InvalidInputError(f"{name} must be {'>' if strict_minimum else '>='} {minimum:g}{suffix}, "
                                f"got {value:g}")
    if maximum is not None and value > maximum:
        raise InvalidInputError(f"{name} must be <= {maximum:g}{suffix}, got {value:g}")
    return value


def check_vector(name: str, value: Any, size: int | None = None, *, finite: bool = True) -> np.ndarray:
    """``value`` as a float64 array of shape ``(size,)`` (any length if ``size`` is None)."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        count = f"{size} " if size is not None else ""
        raise InvalidInputError(f"{name} must be {count}numbers, got {value!r}") from None
    if array.ndim != 1 or (size is not None and array.shape != (size,)):
        expected = f"({size},)" if size is not None else "(n,)"
        raise InvalidInputError(f"{name} must have shape {expected}, got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    return array


def check_per_joint(name: str, value: Any, n: int, *, positive: bool = True) -> np.ndarray:
    """A scalar (broadcast) or ``(n,)`` array of finite values, all ``> 0`` (``positive``) or ``>= 0``."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise InvalidInputError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    if not np.all(np.isfinite(array)) or (positive and np.any(array <= 0)) or np.any(array < 0):
        raise InvalidInputError(f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {array.tolist()}")
    return array


def check_duration(name: str, value: Any) -> float:
    """A duration in s, ``0 < value <= MAX_DURATION``."""
    return check_number(name, value, minimum=0.0, strict_minimum=True, maximum=MAX_DURATION, unit="s")


def check_dt(name: str, value: Any) -> float:
    """A sample interval in s, ``MIN_DT <= value <= MAX_DURATION``."""
    return check_number(name, value, minimum=MIN_DT, maximum=MAX_DURATION, unit="s")


def check_samples(name: str, duration: float, dt: float) -> int:
    """The sample count ``round(duration / dt) + 1`` of a grid, refused above :data:`MAX_SAMPLES`."""
    count = int(round(duration / dt)) + 1
    if count > MAX_SAMPLES:
        raise InvalidInputError(f"{name}: {duration:g} s at {dt:g} s steps is {count:,} samples, more than the "
                                f"cap of {MAX_SAMPLES:,} (shorten it or use a larger step)")
    return count


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise InvalidInputError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value
