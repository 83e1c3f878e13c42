"""Fit a GMM-DMP to the LASA handwriting demonstrations of one shape and report its error.

Usage: python examples/fit_lasa.py [SHAPE] [--max-components K]

Prints the chosen number of Gaussian components per DOF, the RMS distance of
the reproduction to the demonstrations' mean (mm), the same for LWR-DMPs fitted
to single demonstrations (the paper's baseline), and how far a retargeted
motion ends from its new goal.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from dmp_pipeline import GMMDMP, LWRDMP, DemoSet, InvalidInputError


def _resample(t: np.ndarray, q: np.ndarray, n: int = 500) -> np.ndarray:
    """Positions at ``n`` points of normalised time: (n, n_dof)."""
    grid = np.linspace(0.0, t[-1], n)
    return np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])


def rms_distance(a: np.ndarray, b: np.ndarray) -> float:
    """RMS Euclidean distance between two (n, n_dof) paths."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("shape", nargs="?", default="Sine", help="LASA shape name (default Sine)")
    parser.add_argument("--max-components", type=int, default=10)
    args = parser.parse_args(argv)
    try:
        demos = DemoSet.from_lasa(args.shape)
        model = GMMDMP(max_components=args.max_components).fit(demos)
    except InvalidInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kinematics = demos.kinematics()
    mean_demo = np.mean([_resample(k.t, k.q) for k in kinematics], axis=0)
    reproduction = model.rollout()
    gmm_error = rms_distance(_resample(reproduction.t, reproduction.q), mean_demo)
    lwr_errors = []
    for kin in kinematics:
        single = DemoSet.from_arrays([kin.q], times=[kin.t])
        lwr = LWRDMP(n_basis=50).fit(single).rollout()
        lwr_errors.append(rms_distance(_resample(lwr.t, lwr.q), mean_demo))
    new_goal = model.goal_ + np.array([5.0, -5.0])
    moved = model.rollout(goal=new_goal, duration=1.5 * model.duration_)
    print(f"LASA shape {args.shape}: {demos.n_demos} demonstrations, "
          f"mean duration {model.duration_:.2f} s")
    print(f"GMM components per DOF (BIC): {model.n_components_.tolist()}")
    print(f"GMM-DMP reproduction, RMS distance to the demonstrations' mean: {gmm_error:.3f} mm")
    print(f"LWR-DMP on single demonstrations, mean RMS distance:           "
          f"{np.mean(lwr_errors):.3f} mm")
    print(f"retargeted (goal +5,-5 mm, 1.5x slower): ends "
          f"{np.linalg.norm(moved.q[-1] - new_goal):.2e} mm from the new goal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
