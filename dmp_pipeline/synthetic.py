"""Synthetic demonstrations with a known shape, for examples, tests and benchmarks.

Each demonstration is a minimum-jerk point-to-point motion of every DOF with a
smooth bump added (the "skill"), varied from demo to demo like a person would
(duration, amplitude, bump height and timing), plus white measurement noise.
The motions start and end at rest.
"""

from __future__ import annotations

import numpy as np

from .demos import DemoSet
from .dmp import minimum_jerk
from .errors import InvalidInputError


def synthetic_demos(n_demos: int = 5, n_dof: int = 7, n_samples: int = 1000, *,
                    duration: float = 4.0, noise: float = 0.0, variability: float = 0.05,
                    seed: int = 0) -> DemoSet:
    """Demonstrations of a smooth point-to-point skill (rad), seeded.

    ``n_samples`` per demo at a common rate; demo ``i`` lasts ``duration`` times
    a random factor in ``1 +- variability`` and is sampled at
    ``duration / (n_samples - 1)``, so lengths differ when durations do.
    ``noise`` is the standard deviation of added white noise (rad).
    """
    if n_demos < 1 or n_dof < 1 or n_samples < 20:
        raise InvalidInputError("need n_demos >= 1, n_dof >= 1 and n_samples >= 20")
    rng = np.random.default_rng(seed)
    base_start = rng.uniform(-1.0, 1.0, n_dof)
    base_move = rng.uniform(0.3, 1.0, n_dof) * rng.choice([-1.0, 1.0], n_dof)
    base_bump = rng.uniform(0.1, 0.3, n_dof)
    dt = duration / (n_samples - 1)
    positions = []
    for _ in range(n_demos):
        length = duration * (1.0 + variability * rng.uniform(-1.0, 1.0))
        t = np.arange(int(round(length / dt)) + 1) * dt
        s = np.clip(t / t[-1], 0.0, 1.0)[:, None]
        move = base_move * (1.0 + variability * rng.uniform(-1.0, 1.0, n_dof))
        bump = base_bump * (1.0 + variability * rng.uniform(-1.0, 1.0, n_dof))
        centre = 0.4 + variability * rng.uniform(-1.0, 1.0, n_dof)
        start = base_start + 0.2 * variability * rng.uniform(-1.0, 1.0, n_dof)
        window = (s * (1.0 - s)) ** 2 * 16.0
        q = start + move * minimum_jerk(s) + bump * window * np.sin(np.pi * s / centre / 2.0)
        q = q + noise * rng.standard_normal(q.shape)
        positions.append(q)
    return DemoSet.from_arrays(positions, dt=dt, names=[f"joint{j}" for j in range(n_dof)])
