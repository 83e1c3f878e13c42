"""Input validation shared by every layer (the API, the files and the command line), and the
documented caps that bound memory.

Every check raises :class:`~dmp_pipeline.errors.InvalidInputError` (or the subclass of it
given as ``error=``, e.g. a CLI stage's) with a one-line message that names the parameter,
what was expected and what was given. Booleans are never accepted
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

Both sample caps apply: a grid must be within :data:`MAX_SAMPLES` *and* its duration within
:data:`MAX_DURATION` (at the 1 kHz control rate, the sample cap is the tighter one: 2,000 s).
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

#: The error class a check raises unless told another (a subclass of it, e.g. a stage's).
ErrorType = type[InvalidInputError]


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (a Python or numpy int or float, not a bool)."""
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def is_int(value: Any) -> bool:
    """Whether ``value`` is an integer (a Python or numpy int, not a bool)."""
    return isinstance(value, Integral) and not isinstance(value, (bool, np.bool_))


def _has_bool(value: Any) -> bool:
    """Whether ``value`` is, or (as an array or a nested sequence) holds, a boolean."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "b"
    if isinstance(value, (list, tuple)):
        return any(_has_bool(item) for item in value)
    return False


def _range_text(minimum: float | None, maximum: float | None, strict_minimum: bool, fmt: str) -> str:
    """`` >= a``, `` <= b``, `` in [a, b]`` (``(a, b]`` if strict) or nothing."""
    if minimum is not None and maximum is not None:
        return f" in {'(' if strict_minimum else '['}{minimum:{fmt}}, {maximum:{fmt}}]"
    if minimum is not None:
        return f" {'>' if strict_minimum else '>='} {minimum:{fmt}}"
    if maximum is not None:
        return f" <= {maximum:{fmt}}"
    return ""


def check_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None,
              error: ErrorType = InvalidInputError) -> int:
    """``value`` as an int within ``[minimum, maximum]`` (a bool or a float such as 2.0 is refused).

    The one message for a wrong type or a value out of range: ``n must be an integer >= 1, got 0``.
    """
    if not is_int(value) or (minimum is not None and value < minimum) \
            or (maximum is not None and value > maximum):
        raise error(f"{name} must be an integer{_range_text(minimum, maximum, False, 'd')}, got {value!r}")
    return int(value)


def check_number(name: str, value: Any, *, minimum: float | None = None, maximum: float | None = None,
                 strict_minimum: bool = False, unit: str = "", error: ErrorType = InvalidInputError) -> float:
    """``value`` as a finite float within the bounds (``> minimum`` if ``strict_minimum``).

    ``unit`` (e.g. ``"s"``) is named in the message, which is the same for a wrong type, NaN or
    inf and a value out of range: ``duration must be a positive number of s <= 3600, got 1e+09``
    ("positive" where every allowed value is > 0).
    """
    positive = minimum is not None and (minimum > 0 or (minimum == 0 and strict_minimum))
    lower = None if minimum == 0 and strict_minimum else minimum
    expected = (f"{'a positive' if positive else 'a'} number{f' of {unit}' if unit else ''}"
                f"{_range_text(lower, maximum, strict_minimum, 'g')}")
    if not is_number(value):
        raise error(f"{name} must be {expected}, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or (minimum is not None and (number <= minimum if strict_minimum
                                                              else number < minimum)) \
            or (maximum is not None and number > maximum):
        raise error(f"{name} must be {expected}, got {number:g}")
    return number


def check_positive(name: str, value: Any, *, unit: str = "", error: ErrorType = InvalidInputError) -> float:
    """``value`` as a finite float > 0 (:func:`check_number` with ``minimum=0, strict_minimum=True``)."""
    return check_number(name, value, minimum=0.0, strict_minimum=True, unit=unit, error=error)


def check_vector(name: str, value: Any, size: int | None = None, *, finite: bool = True,
                 error: ErrorType = InvalidInputError) -> np.ndarray:
    """``value`` as a new float64 array of shape ``(size,)`` (any length if ``size`` is None);
    booleans, and NaN or inf if ``finite``, are refused."""
    count = f"{size} " if size is not None else ""
    try:
        if _has_bool(value):
            raise TypeError
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be {count}numbers, got {value!r}") from None
    if array.ndim != 1 or (size is not None and array.shape != (size,)):
        if array.ndim == 1:
            raise error(f"{name} must have {size} values, got {array.size}")
        expected = f"({size},)" if size is not None else "(n,)"
        raise error(f"{name} must have shape {expected}, got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise error(f"{name} contains NaN or inf")
    return array


def check_per_joint(name: str, value: Any, n: int, *, positive: bool = True,
                    error: ErrorType = InvalidInputError) -> np.ndarray:
    """A scalar (broadcast) or ``(n,)`` array of finite values, all ``> 0`` (``positive``) or ``>= 0``,
    as a new float64 array (n,)."""
    try:
        if _has_bool(value):
            raise TypeError
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise error(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    if not np.all(np.isfinite(array)) or (positive and np.any(array <= 0)) or np.any(array < 0):
        raise error(f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {array.tolist()}")
    return array


def check_duration(name: str, value: Any, *, minimum: float = 0.0, zero_ok: bool = False,
                   error: ErrorType = InvalidInputError) -> float:
    """A duration in s up to :data:`MAX_DURATION`: ``> 0`` by default, ``>= minimum`` for a
    ``minimum > 0``, ``>= 0`` with ``zero_ok`` (a time span that may be empty)."""
    return check_number(name, value, minimum=minimum, strict_minimum=minimum == 0.0 and not zero_ok,
                        maximum=MAX_DURATION, unit="s", error=error)


def check_dt(name: str, value: Any, *, error: ErrorType = InvalidInputError) -> float:
    """A sample interval in s, ``MIN_DT <= value <= MAX_DURATION``."""
    return check_number(name, value, minimum=MIN_DT, maximum=MAX_DURATION, unit="s", error=error)


def check_samples(name: str, duration: float, dt: float, *, error: ErrorType = InvalidInputError) -> int:
    """The sample count ``round(duration / dt) + 1`` of a grid of step ``dt`` s over ``duration`` s,
    refused above :data:`MAX_SAMPLES` (before anything of that size is allocated)."""
    ratio = duration / dt if dt > 0 else math.inf
    if not math.isfinite(ratio) or ratio + 1 > MAX_SAMPLES:
        count = (f"{ratio + 1:,.0f}" if ratio < 1e15 else f"{ratio + 1:.3g}") if math.isfinite(ratio) \
            else "unboundedly many"
        raise error(f"{name}: {duration:g} s at {dt:g} s steps is {count} samples, more than the "
                    f"cap of {MAX_SAMPLES:,} (shorten it or use a larger step)")
    return int(round(ratio)) + 1


def check_sample_count(name: str, count: int, *, error: ErrorType = InvalidInputError) -> int:
    """``count`` (samples of one trajectory, reference or demonstration) if at most :data:`MAX_SAMPLES`."""
    if count > MAX_SAMPLES:
        raise error(f"{name} has {count:,} samples, more than the cap of {MAX_SAMPLES:,}")
    return int(count)


def check_choice(name: str, value: Any, choices: Sequence[str], *, error: ErrorType = InvalidInputError) -> str:
    """``value`` if it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value
