"""Shared fixtures for the dmp_pipeline test suite.

Session-scoped fixtures hold data and fitted models that several tests read;
tests must not mutate them (copy a model with ``copy.deepcopy`` before changing
a hyper-parameter such as ``terminal_correction``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dmp_pipeline import GMMDMP, DemoSet
from dmp_pipeline.synthetic import synthetic_demos

BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
RECORDER_HEADER = (
    ["time"]
    + [f"left_{j}" for j in BAXTER_JOINTS] + ["left_gripper"]
    + [f"right_{j}" for j in BAXTER_JOINTS] + ["right_gripper"]
)


@pytest.fixture(scope="session")
def synthetic7() -> DemoSet:
    """Five noise-free 7-DOF synthetic demonstrations, 300 samples each (~4 s)."""
    return synthetic_demos(5, 7, 300, seed=0)


@pytest.fixture(scope="session")
def gmm7(synthetic7) -> GMMDMP:
    """A GMM-DMP with a BIC sweep (K <= 10) fitted to ``synthetic7`` (read-only)."""
    return GMMDMP(max_components=10).fit(synthetic7)


@pytest.fixture(scope="session")
def small_demos() -> DemoSet:
    """Three small 2-DOF demonstrations for quick API and error tests."""
    return synthetic_demos(3, 2, 60, seed=1)


@pytest.fixture(scope="session")
def small_model(small_demos) -> GMMDMP:
    """A GMM-DMP with K = 3 fitted to ``small_demos`` (read-only)."""
    return GMMDMP(n_components=3).fit(small_demos)


@pytest.fixture(scope="session")
def lasa_sine() -> DemoSet:
    """The LASA "Sine" shape: 7 demonstrations, 2-D, in mm."""
    return DemoSet.from_lasa("Sine")


def _recorder_rows(n_samples: int = 40, dt: float = 0.01, offset: float = 0.0) -> np.ndarray:
    """Sample data in joint_recorder column order: (n_samples, 17), column k+1 = sin(t + k)."""
    t = offset + np.arange(n_samples) * dt
    return np.column_stack([t] + [0.1 * k + np.sin(t + k) for k in range(16)])


@pytest.fixture
def recorder_header() -> list[str]:
    """The joint_recorder header: time, left_s0..left_w2, left_gripper, right_s0..right_gripper."""
    return list(RECORDER_HEADER)


@pytest.fixture
def recorder_rows():
    """Factory ``recorder_rows(n_samples=40, dt=0.01, offset=0.0)`` of CSV data (n_samples, 17)."""
    return _recorder_rows


@pytest.fixture
def write_recorder_csv(tmp_path):
    """Factory: write a Baxter joint_recorder CSV into ``tmp_path`` and return its path."""

    def write(name: str = "recording.csv", data: np.ndarray | None = None,
              header: list[str] | None = None, extra_lines: list[str] | None = None) -> Path:
        data = _recorder_rows() if data is None else data
        header = RECORDER_HEADER if header is None else header
        lines = [",".join(header)]
        lines += [",".join(f"{value:.12f}" for value in row) for row in data]
        lines += list(extra_lines or [])
        path = tmp_path / name
        path.write_text("\n".join(lines) + "\n")
        return path

    return write


def build_small_run_dir(directory: Path) -> Path:
    """A small but real run directory (the layout of :mod:`cli.artifacts`), made with the
    library directly: 3 synthetic 7-DOF demos (named like Baxter's left-arm joints), a GMM-DMP,
    its reproduction and a retargeted rollout, and two 1.2 s closed-loop runs on
    ``BaxterTrack-v0`` (rbfnn and no-nn) with scene samples every 50 ms. Task ``circle``."""
    from cli import artifacts
    from envs.evaluate import evaluate_tracking

    directory.mkdir(parents=True, exist_ok=True)
    (directory / artifacts.TRAJECTORIES).mkdir(exist_ok=True)
    (directory / artifacts.TRACKING).mkdir(exist_ok=True)
    from envs.robot import JOINT_NAMES

    synthetic = synthetic_demos(3, 7, 200, seed=2)
    demos = DemoSet(synthetic.times, synthetic.positions, names=JOINT_NAMES)
    demos.save(directory / artifacts.DEMOS)
    model = GMMDMP(max_components=4).fit(demos)
    model.save(directory / artifacts.MODEL)
    trajectories = {"reproduction": model.rollout(),
                    "retarget-goal": model.rollout(goal=model.goal_ + 0.1)}
    tracking = {}
    for name, trajectory in trajectories.items():
        trajectory.save(directory / artifacts.TRAJECTORIES / f"{name}.npz")
    cases = {}
    for controller in ("rbfnn", "no-nn"):
        result = evaluate_tracking("BaxterTrack-v0", controller, duration=1.2, seed=0,
                                   env_options={"payload_mass": 0.94}, transient=0.6, scene_every=0.05)
        artifacts.save_tracking(directory / artifacts.TRACKING / f"{controller}.npz", result)
        tracking[controller] = f"{artifacts.TRACKING}/{controller}.npz"
        cases[controller] = artifacts.tracking_summary(result)
    manifest = {
        "format": artifacts.RUN_FORMAT, "version": 1, "status": "complete",
        "scenario": {"name": "tiny", "task": "circle"},
        "artifacts": {"demos": artifacts.DEMOS, "model": artifacts.MODEL,
                      "trajectories": {name: f"{artifacts.TRAJECTORIES}/{name}.npz" for name in trajectories},
                      "tracking": tracking, "recording": artifacts.RECORDING},
    }
    artifacts.write_json_atomic(directory / artifacts.MANIFEST, manifest)
    artifacts.write_json_atomic(directory / artifacts.METRICS, {"cases": cases, "checks": [], "passed": True})
    return directory


@pytest.fixture(scope="session")
def small_run_dir(tmp_path_factory) -> Path:
    """A read-only small run directory (see :func:`build_small_run_dir`)."""
    return build_small_run_dir(tmp_path_factory.mktemp("run") / "tiny-20260101-000000")
