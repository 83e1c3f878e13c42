"""The layers and the typed pieces: one-way imports, an episode runner for any Gymnasium env,
pure tracking metrics, task-owned outcomes, one error root, and bugs reported as bugs."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from click.testing import CliRunner
from gymnasium import spaces

from cli.main import BUG_MESSAGE, cli
from dmp_pipeline.control import (
    AdaptiveNeuralController,
    Envelope,
    EpisodeLog,
    RobotDescription,
    tracking_metrics,
)
from dmp_pipeline.errors import ConvergenceWarning, InvalidInputError
from envs.episode import run_episode

ROOT = Path(__file__).resolve().parent.parent
IMPORT = re.compile(r"^\s*(from|import) +(?P<module>[\w.]+)", re.MULTILINE)


def _imports(package: str) -> set[tuple[str, str]]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for match in IMPORT.finditer(path.read_text()):
            found.add((str(path.relative_to(ROOT)), match["module"].split(".")[0]))
    return found


def test_dependencies_run_one_way():
    assert {(f, m) for f, m in _imports("dmp_pipeline") if m in ("envs", "cli")} == set()
    assert {(f, m) for f, m in _imports("envs") if m == "cli"} == set()


def test_the_maths_layer_imports_without_mujoco_or_gymnasium():
    code = ("import sys, dmp_pipeline, dmp_pipeline.control, dmp_pipeline.control.metrics; "
            "bad = [m for m in ('envs', 'cli', 'gymnasium') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_input_error_has_one_root():
    from cli.scenario import ScenarioError
    from cli.stages import StageError
    from dmp_pipeline.control import ControlInputError, InitialErrorError
    from envs.base import OptionError
    from envs.reference import ReferenceInputError
    from envs.robot import IKInputError, InvalidConfigError, UnreachableTargetError

    for error in (ScenarioError, StageError, ControlInputError, InitialErrorError, OptionError,
                  ReferenceInputError, IKInputError, InvalidConfigError, UnreachableTargetError):
        assert issubclass(error, InvalidInputError), error


# ------------------------------------------------------------------ a non-Baxter environment
class PointMass(gym.Env):
    """Unit masses on a line (n joints, 1 ms steps) that must follow q_ref(t) = amplitude * sin(t)."""

    metadata = {"render_modes": []}

    def __init__(self, n: int = 2, amplitude: float = 0.1, steps: int = 400) -> None:
        self.n, self.amplitude, self.dt, self.steps = n, amplitude, 0.001, steps
        self.episode_steps = steps
        box = spaces.Box(-np.inf, np.inf, (n,), dtype=np.float64)
        self.observation_space = spaces.Dict({k: box for k in ("qpos", "qvel", "q_ref", "qd_ref", "qdd_ref")}
                                             | {"time": spaces.Box(0, np.inf, (1,), dtype=np.float64)})
        self.action_space = spaces.Box(-5.0, 5.0, (n,), dtype=np.float64)

    def _obs(self):
        t = self.k * self.dt
        a = self.amplitude
        return {"qpos": self.q.copy(), "qvel": self.qd.copy(), "q_ref": np.full(self.n, a * np.sin(t)),
                "qd_ref": np.full(self.n, a * np.cos(t)), "qdd_ref": np.full(self.n, -a * np.sin(t)),
                "time": np.array([t])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.k, self.q, self.qd = 0, np.zeros(self.n), np.zeros(self.n)
        return self._obs(), {}

    def step(self, action):
        tau = np.clip(action, -5.0, 5.0)
        self.qd = self.qd + self.dt * tau
        self.q = self.q + self.dt * self.qd
        self.k += 1
        return self._obs(), 0.0, False, self.k >= self.steps, {}


class ConstantTorque:
    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)
        self.resets = 0

    def reset(self):
        self.resets += 1

    def step(self, obs):
        return self.tau


def test_run_episode_on_a_foreign_env_and_metrics_against_closed_form():
    env = PointMass(n=2, steps=400)
    ctrl = ConstantTorque([1.0, 9.0])          # the second joint's command is at the action bound (clipped)
    log = run_episode(env, ctrl, seed=0, max_steps=1000, record_every=0.01)
    assert ctrl.resets == 1
    assert log.n_steps == 400 and log.truncated and not log.terminated and log.unstable is None
    assert log.error.shape == (401, 2) and log.torque.shape == (400, 2) and log.t.shape == (40,)
    assert not log.adaptive and log.extras == {}
    # closed form of the discrete double integrator: q_k = dt^2 tau k (k + 1) / 2
    k = np.arange(401)
    tau = np.array([1.0, 5.0])
    q = 1e-6 * tau[None, :] * (k * (k + 1) / 2)[:, None]
    np.testing.assert_allclose(log.error, q - 0.1 * np.sin(k * 0.001)[:, None], atol=1e-12)
    metrics = tracking_metrics(log, Envelope(), transient=0.2)
    np.testing.assert_allclose(metrics.max_abs_error, np.abs(log.error).max(axis=0))
    np.testing.assert_allclose(metrics.rms_error, np.sqrt((log.error ** 2).mean(axis=0)))
    np.testing.assert_allclose(metrics.clipped_torque_fraction_per_joint, [0.0, 1.0])   # 9 >= the bound 5
    assert metrics.stable and metrics.within_band_after_transient is False
    delta = Envelope().delta(k * 0.001)
    assert metrics.envelope_violations == np.count_nonzero((np.abs(log.error) >= delta[:, None]).any(axis=1)) > 0


def test_run_episode_needs_a_known_length():
    class Endless(PointMass):
        spec = None

        def __init__(self):
            super().__init__()
            del self.episode_steps

    with pytest.raises(InvalidInputError, match="episode length"):
        run_episode(Endless(), ConstantTorque([0.0, 0.0]))


def test_controller_from_a_robot_description_runs_a_foreign_arm():
    robot = RobotDescription(("a", "b"), np.array([[-1.0, 1.0], [-1.0, 1.0]]), np.array([2.0, 2.0]),
                             np.array([5.0, 5.0]), name="two masses")
    ctrl = AdaptiveNeuralController.from_robot(robot, dt=0.001)
    log = run_episode(PointMass(n=2, steps=2000), ctrl, seed=0, record_every=0.01)
    assert log.adaptive and log.compensation.shape == (200, 2)
    metrics = tracking_metrics(log, ctrl.envelope_, transient=1.0)
    assert metrics.within_band_after_transient and metrics.envelope_violations == 0
    with pytest.raises(InvalidInputError, match="joint_limits"):
        RobotDescription(("a",), np.array([[1.0, -1.0]]), np.array([1.0]), np.array([1.0]))


def test_metrics_flag_envelope_violations_and_instability():
    t = np.arange(101) * 0.01
    error = np.zeros((101, 1))
    error[60:] = 0.05                                           # outside delta_inf = 0.04 from t = 0.6 s
    log = EpisodeLog(dt=0.01, error=error, torque=np.zeros((100, 1)), t=t[:-1], q=error[:-1],
                     q_ref=np.zeros((100, 1)), tau=np.zeros((100, 1)))
    envelope = Envelope(delta0=0.2, delta_inf=0.04, a=10.0)
    metrics = tracking_metrics(log, envelope, transient=0.5)
    assert metrics.within_band_after_transient is False
    expected = int(np.count_nonzero(0.05 >= envelope.delta(t[60:])))
    assert metrics.envelope_violations == expected > 0
    log.unstable = "blew up"
    assert tracking_metrics(log, envelope, transient=0.5).stable is False


# ------------------------------------------------------------------ Baxter: tasks own their outcome
def test_evaluate_tracking_result_is_typed_and_the_task_owns_its_outcome():
    from envs.evaluate import SERIES_KEYS, evaluate_tracking

    result = evaluate_tracking("BaxterDraw-v0", "no-nn", duration=0.3, seed=0)
    assert result.controller == "no-nn" and result.adaptive is False
    assert {"ink_error", "drawn_jerk", "ink_length_share"} <= set(result.task)
    assert result.task_summary.startswith(("ink", "no ink"))
    flat = result.to_dict()
    assert set(SERIES_KEYS) <= set(flat) and flat["task_info"] is not result.task
    assert np.isnan(flat["compensation"]).all()
    check = result.check("smoother_than_demos", True, {"demo_jerk": float("inf"), "demo_ink_error": 1.0})
    assert check.threshold == float("inf")
    with pytest.raises(KeyError, match="poured_min"):
        result.check("poured_min", 0.9)


def test_an_unstable_simulation_ends_the_episode_and_is_a_failed_case():
    from envs.evaluate import evaluate_tracking

    class Kick:
        """Holds the arm, then corrupts the state (as a blow-up would) at step 100."""

        def __init__(self, env):
            self.env, self.k = env, 0

        def step(self, obs):
            self.k += 1
            if self.k == 100:
                self.env.unwrapped.data.qvel[0] = np.nan
            return np.zeros(7)

    env = gym.make("envs:BaxterTrack-v0", duration=1.0)
    log = run_episode(env, Kick(env), seed=0)
    assert log.terminated and log.n_steps == 100 and "unstable at t = 0.100 s" in log.unstable
    assert tracking_metrics(log).stable is False
    env.reset(seed=0)                                          # a new episode is sound again
    assert env.unwrapped.unstable_ is None
    result = evaluate_tracking("BaxterTrack-v0", "rbfnn", duration=0.5)
    assert result.metrics.stable and result.summary()["unstable"] is None


def test_em_that_stops_at_max_iter_warns():
    from dmp_pipeline.gmm import fit_gmm

    X = np.random.default_rng(0).normal(size=(300, 2))
    with pytest.warns(ConvergenceWarning, match="max_iter=1"):
        fit_gmm(X, 3, max_iter=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        fit_gmm(X, 2)


# ------------------------------------------------------------------ the CLI: bugs are bugs
def test_an_unexpected_exception_in_a_stage_is_reported_as_a_bug(monkeypatch, tmp_path):
    from cli import stages

    def broken(*args, **kwargs):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(stages, "capture", broken)
    runner = CliRunner()
    out = runner.invoke(cli, ["capture", "pour", "-q", "-n", "2", "-o", str(tmp_path / "d.npz")],
                        catch_exceptions=False)
    assert out.exit_code == 1
    assert out.output.strip().splitlines() == [
        "error: " + BUG_MESSAGE.format(kind="ZeroDivisionError", message="float division by zero")]
    assert "Traceback" not in out.output and not (tmp_path / "d.npz").exists()
    out = runner.invoke(cli, ["--debug", "capture", "pour", "-q", "-n", "2", "-o", str(tmp_path / "d.npz")],
                        catch_exceptions=False)
    assert out.exit_code == 1 and "Traceback (most recent call last)" in out.output
    assert "ZeroDivisionError" in out.output.strip().splitlines()[-1]


def test_a_value_error_from_inside_is_a_bug_not_bad_input(monkeypatch, tmp_path):
    from cli import stages

    def broken(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(stages, "capture", broken)
    out = CliRunner().invoke(cli, ["capture", "pour", "-n", "2", "-o", str(tmp_path / "d.npz")],
                             catch_exceptions=False)
    assert out.exit_code == 1 and "internal error" in out.output


def test_bad_input_still_exits_2(tmp_path):
    out = CliRunner().invoke(cli, ["fit", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "m.npz")],
                             catch_exceptions=False)
    assert out.exit_code == 2 and len(out.output.strip().splitlines()) == 1
    assert out.output.startswith("error: ") and "internal error" not in out.output
