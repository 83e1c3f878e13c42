"""The one exception type that every input check of :mod:`dmp_pipeline` raises.

Every problem with what a caller passes in (NaN or inf samples, wrong shapes,
too few samples for the derivative filter, mismatched DOF counts, non-increasing
times, an empty demonstration set, bad hyper-parameters, a corrupted or foreign
``.npz`` file) raises :class:`InvalidInputError`, a subclass of ``ValueError``,
whose message names the problem in one line.
"""

from __future__ import annotations


class InvalidInputError(ValueError):
    """Bad input to :mod:`dmp_pipeline`; the message names the problem."""


class NotFittedError(InvalidInputError):
    """A model was used (rollout, save, forcing) before ``fit`` was called."""
