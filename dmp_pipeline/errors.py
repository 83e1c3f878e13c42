"""The project's one root of input errors, and its warnings.

Every problem with what a caller passes in, in every layer (NaN or inf samples, wrong shapes,
too few samples, mismatched DOF counts, bad hyper-parameters, a corrupted or foreign file, an
environment's bad reset option or reference, an unreachable IK target, a bad scenario key)
raises a subclass of :class:`InvalidInputError` (itself a ``ValueError``) whose message names
the problem in one line. The command line reports exactly these (and ``OSError`` on the
user's files) as bad input, exit code 2; any other exception is a bug (exit code 1).
"""

from __future__ import annotations


class InvalidInputError(ValueError):
    """Bad input to baxter-lfd (the root of every input error); the message names the problem."""


class NotFittedError(InvalidInputError):
    """A model was used (rollout, save, forcing) before ``fit`` was called."""


class ConvergenceWarning(UserWarning):
    """An iterative fit (EM) stopped at its iteration limit before meeting its tolerance."""


class ModelSelectionWarning(UserWarning):
    """BIC chose the largest number of components it was allowed: the cap, not BIC, chose it."""


class DemonstrationWarning(UserWarning):
    """The demonstrations disagree (opposite directions of a DOF, very different durations):
    the model averages them at equal phase, which may not be the skill the user meant."""
