"""Tests of the drawing task (paper section V-B2): BaxterDraw-v0, its demonstrator and the acceptance run.

Acceptance: a GMM-DMP fitted to five simulated task-space drawing demonstrations, rolled out
with its defaults, turned into a joint reference by IK and replayed in the environment draws a
curve that is closer to the target sinusoid than the demonstrations are on average, and
smoother than them (mean squared jerk at 100 Hz).
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs.draw as draw_env_module
from dmp_pipeline import GMMDMP, DemoSet
from dmp_pipeline.dmp import minimum_jerk
from envs.demos_draw import (
    TASK_NAMES,
    DemonstratorConfig,
    amplitude_errors,
    draw_demonstrations,
    lasa_draw_demonstrations,
)
from envs.draw import BaxterDrawEnv
from envs.replay import replay
from envs.robot import GRIPPER_DOWN, JOINT_NAMES, IKSolver
from envs.tasks import draw as draw_task
from envs.tasks.draw import (
    DRAW_TOOL_Z,
    INK_SPACING,
    INK_TOLERANCE,
    PAPER_CENTRE,
    PAPER_SIZE,
    PAPER_Z,
    PEN_LENGTH,
    PRESS_DEPTH,
    TARGET_SAMPLES,
    TARGET_Y_END,
    TARGET_Y_START,
    DrawTask,
    coverage,
    curve_error,
    ideal_tool_path,
    mean_squared_jerk,
    on_paper,
    path_error,
    target_curve,
    target_error,
    target_x,
    task_to_joint_reference,
    trace_points,
)


# ----------------------------------------------------------------------------- helpers
class Recorder(gym.Wrapper):
    """Keeps every step's task observation (tip x, y, z, touching), time, reward and terms."""

    def reset(self, **kwargs):
        self.tasks, self.times, self.rewards, self.terms = [], [], [], []
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.tasks.append(obs["task"].copy())
        self.times.append(float(obs["time"][0]))
        self.rewards.append(reward)
        self.terms.append((info["coverage"], info["stray"], info["contact"], info["press"]))
        return obs, reward, terminated, truncated, info


def run(env: BaxterDrawEnv, reference, **options) -> tuple[dict, Recorder]:
    recorder = Recorder(env)
    info, _ = replay(recorder, reference, options=options)
    return {**info, "ink": env.unwrapped.task.ink}, recorder   # the trace: an accessor, not in info


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def env() -> BaxterDrawEnv:
    environment = BaxterDrawEnv(render_mode="rgb_array")
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def demos(env) -> tuple[DemoSet, DemoSet]:
    """Five simulated drawing demonstrations (seed 0): (joint demos, task demos)."""
    return draw_demonstrations(5, seed=0, env=env)


@pytest.fixture(scope="module")
def reproduction(env, demos) -> dict:
    """GMM-DMP on the task demos -> rollout (defaults) -> IK -> replay in BaxterDraw-v0."""
    model = GMMDMP().fit(demos[1])
    rollout = model.rollout()
    reference = task_to_joint_reference(env.model, rollout)
    info, recorder = run(env, reference)
    ink_seconds = 0.001 * float(np.sum(np.array(recorder.tasks)[:, 3] == 1.0))
    return {"rollout": rollout, "reference": reference, "info": info, "recorder": recorder,
            "ink_seconds": ink_seconds}


@pytest.fixture(scope="module")
def ideal_episode(env) -> tuple[dict, Recorder]:
    """The default reference (the ideal curve) replayed."""
    return run(env, env.unwrapped._default_reference)


# ----------------------------------------------------------------------------- acceptance
def test_reproduction_is_closer_to_the_target_than_the_demonstrations(demos, reproduction):
    info = reproduction["info"]
    demo_errors = [path_error(q) for q in demos[1].positions]
    assert info["ink"].shape[1] == 2 and len(info["ink"]) > 300
    assert info["ink_error"] < np.mean(demo_errors), (info["ink_error"], demo_errors)
    assert info["ink_coverage"] > 0.95
    assert info["ink_strokes"] == 1
    # the rollout itself, measured the same way
    assert path_error(reproduction["rollout"].q) < np.mean(demo_errors)


def test_reproduction_is_smoother_than_the_demonstrations(demos, reproduction):
    demo_jerk = np.mean([mean_squared_jerk(t, q[:, :2]) for t, q in zip(demos[1].times, demos[1].positions,
                                                                          strict=True)])
    recorder = reproduction["recorder"]
    tip = np.array(recorder.tasks)
    drawn_jerk = mean_squared_jerk(np.array(recorder.times), tip[:, :2])
    rollout = reproduction["rollout"]
    rollout_jerk = mean_squared_jerk(rollout.t, rollout.q[:, :2])
    assert drawn_jerk < demo_jerk, (drawn_jerk, demo_jerk)
    assert rollout_jerk < demo_jerk, (rollout_jerk, demo_jerk)


def test_reward_terms_sum_to_the_reward(reproduction):
    recorder = reproduction["recorder"]
    terms = np.array(recorder.terms)
    np.testing.assert_allclose(np.array(recorder.rewards), terms.sum(axis=1), atol=1e-12)
    # the coverage terms of an episode add up to the final coverage (weight 1)
    assert terms[:, 0].sum() == pytest.approx(reproduction["info"]["ink_coverage"], abs=1e-9)
    assert np.all(terms[:, 0] >= 0) and np.all(terms[:, 1] <= 0)
    assert np.all(terms[:, 2] >= 0) and np.all(terms[:, 3] <= 0)
    # contact: at most contact_weight (0.1) per second; a drawing on the paper earns most of it
    seconds = len(terms) * 0.001
    assert 0.5 * 0.1 * reproduction["ink_seconds"] < terms[:, 2].sum() <= 0.1 * seconds + 1e-9
    assert terms[:, 3].sum() == 0.0                       # never pressed beyond the tip's travel


# ----------------------------------------------------------------------------- the environment
def test_scene_pen_paper_and_payload(env):
    env.reset(seed=0)
    model, data = env.unwrapped.model, env.unwrapped.data
    pen = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pen")
    pen_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pen")
    paper = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "paper")
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "pen_tip")
    assert min(pen, pen_geom, paper, tip) >= 0
    assert model.body_gravcomp[pen] == 0.0
    assert model.geom_contype[pen_geom] == 0 and model.geom_conaffinity[pen_geom] == 0
    assert env.unwrapped.physics.payload_mass == 0.0 == DrawTask.default_payload_mass
    # the tip is PEN_LENGTH along the tool z axis from the tool point
    tool = env.unwrapped.physics.tool_position()
    rotation = env.unwrapped.physics.tool_rotation()
    np.testing.assert_allclose(data.site_xpos[tip], tool + rotation[:, 2] * PEN_LENGTH, atol=1e-12)
    top = model.geom_pos[paper, 2] + model.geom_size[paper, 2]
    assert top == pytest.approx(PAPER_Z)
    np.testing.assert_allclose(model.geom_pos[paper, :2], PAPER_CENTRE)
    np.testing.assert_allclose(2 * model.geom_size[paper, :2], PAPER_SIZE)
    # at the start of the default reference the tip is on the paper at the curve's start
    obs, _ = env.reset(seed=0)
    assert obs["task"][3] == 1.0
    np.testing.assert_allclose(obs["task"][:2], [target_x(TARGET_Y_START), TARGET_Y_START], atol=2e-3)


def test_task_observation(env):
    obs, _ = env.reset(seed=1)
    space = env.observation_space["task"]
    assert obs["task"].shape == (4,) and obs["task"].dtype == np.float64
    assert space.contains(obs["task"])
    np.testing.assert_allclose(obs["task"][:3], env.unwrapped.task.tip_position(env.unwrapped.physics))
    for word in ("tip", "touching", "ink_error", "ink_coverage"):
        assert word in draw_task.__doc__


def test_reset_is_deterministic(env):
    first, _ = env.reset(seed=7)
    second, _ = env.reset(seed=7)
    for key in first:
        np.testing.assert_array_equal(first[key], second[key])
    third, _ = env.reset(seed=8)
    assert not np.array_equal(first["qpos"], third["qpos"])


def test_ink_is_empty_at_reset(env, reproduction):
    assert len(reproduction["info"]["ink"]) > 0  # an episode has drawn before
    _, info = env.reset(seed=0)
    assert "ink" not in info and info["ink_points"] == 0       # fixed shapes only (vector envs)
    assert np.isnan(info["ink_error"]) and np.isnan(info["target_error"])
    assert info["ink_coverage"] == 0.0 and info["ink_length"] == 0.0 and info["ink_strokes"] == 0
    assert env.unwrapped.task.ink.shape == (0, 2)


def test_ink_appears_only_while_touching(env):
    """The pen hovers 15 mm above the paper for 0.8 s, then comes down and draws."""
    t, path = ideal_tool_path(duration=2.0, hold_start=0.0, hold_end=0.2)
    lift = 0.015 * (1.0 - minimum_jerk((t - 0.8) / 0.4))
    path = path + np.column_stack([np.zeros_like(t), np.zeros_like(t), lift])
    info, recorder = run(env, task_to_joint_reference(env.unwrapped.model, (t, path)))
    tasks = np.array(recorder.tasks)
    times = np.array(recorder.times)
    touching = tasks[:, 3] == 1.0
    np.testing.assert_array_equal(touching, tasks[:, 2] - PAPER_Z <= INK_TOLERANCE)
    assert not touching[times < 0.8].any() and touching[times > 1.3].all()
    ink = info["ink"]
    assert len(ink) > 100 and info["ink_strokes"] == 1
    # every ink point is a tip position of a touching step
    touched = tasks[touching, :2]
    nearest = np.min(np.linalg.norm(ink[:, None, :] - touched[None, :, :], axis=2), axis=1)
    assert nearest.max() < 1e-12
    first_y = tasks[np.argmax(touching), 1]
    assert ink[:, 1].min() >= first_y - 1e-12
    assert np.all(np.linalg.norm(np.diff(ink, axis=0), axis=1) >= INK_SPACING - 1e-12)


def test_default_reference_draws_the_target(ideal_episode):
    info, recorder = ideal_episode
    assert info["ink_error"] < 3e-4 and info["target_error"] < 5e-4
    assert info["ink_coverage"] > 0.99
    assert 0.0 < info["max_depth"] < 3e-3
    assert info["ink_length"] == pytest.approx(draw_task.TARGET_LENGTH, rel=0.03)
    terms = np.array(recorder.terms)
    assert terms[:, 0].sum() == pytest.approx(info["ink_coverage"], abs=1e-9)
    assert terms[:, 1].sum() == 0.0 and terms[:, 3].sum() == 0.0        # no stray ink, no press


def test_check_env(env):
    check_env(env.unwrapped, skip_render_check=True)


def test_render_rgb_array(env, ideal_episode):
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10.0
    paper_view = BaxterDrawEnv(render_mode="rgb_array", camera="paper", render_size=(120, 160))
    paper_view.reset(seed=0)
    frame = paper_view.render()
    paper_view.close()
    assert frame.shape == (120, 160, 3) and frame.std() > 10.0


def test_registration():
    environment = gym.make("envs:BaxterDraw-v0")
    assert isinstance(environment.unwrapped, draw_env_module.BaxterDrawEnv)
    environment.close()


# ----------------------------------------------------------------------------- demonstrations
def test_demonstrations_shape_rest_and_paper(demos):
    joints, tools = demos
    assert joints.n_demos == tools.n_demos == 5
    assert joints.names == JOINT_NAMES and tools.names == TASK_NAMES
    for tj, tt, q in zip(joints.times, tools.times, tools.positions, strict=True):
        np.testing.assert_array_equal(tj, tt)
        np.testing.assert_allclose(np.diff(tt), 0.01, atol=1e-9)
        # starts at the curve's start, ends near its end, at rest at both ends
        np.testing.assert_allclose(q[0, :2], [target_x(TARGET_Y_START), TARGET_Y_START], atol=1e-4)
        np.testing.assert_allclose(q[-1, :2], [target_x(TARGET_Y_END), TARGET_Y_END], atol=3e-3)
        assert np.linalg.norm(q[5] - q[0]) < 2e-4
        assert np.ptp(q[tt > tt[-1] - 0.2], axis=0).max() < 5e-4
        # the pen tip stays on the paper
        tip_height = q[:, 2] - PEN_LENGTH - PAPER_Z
        assert tip_height.max() < INK_TOLERANCE and tip_height.min() > -5e-3
        assert on_paper(q).all()


def test_demonstrations_are_irregular(demos):
    _, tools = demos
    errors = np.array([path_error(q) for q in tools.positions])
    assert np.all(errors > 5e-4) and errors.mean() > 1.5e-3
    assert np.std(tools.durations) > 0.1
    widths = [np.ptp(q[:, 0]) for q in tools.positions]
    assert np.ptp(widths) > 0.005  # amplitudes differ by more than 10 %


def test_joint_demonstrations_match_the_task_demonstrations(env, demos):
    joints, tools = demos
    solver = IKSolver(env.unwrapped.model)
    positions, _ = solver.forward_kinematics(joints.positions[0])
    # the joint angles carry 2e-4 rad of encoder noise: their FK is within ~1 mm of the tool path
    assert np.abs(positions - tools.positions[0]).max() < 2e-3


def test_demonstrations_are_seeded():
    config = DemonstratorConfig(duration=1.0, hold_end=0.1)
    first = draw_demonstrations(1, seed=3, config=config)
    again = draw_demonstrations(1, seed=3, config=config)
    other = draw_demonstrations(1, seed=4, config=config)
    assert first[0] == again[0] and first[1] == again[1]
    assert not np.array_equal(first[1].positions[0], other[1].positions[0])


def test_amplitude_errors_are_unbiased():
    errors = amplitude_errors(np.random.default_rng(0), 5)
    assert abs(errors.mean()) < 1e-12
    assert np.all(np.abs(errors) > 0.05) and np.all(np.abs(errors) < 0.2)


def test_lasa_demonstrations_land_on_the_paper():
    lasa = lasa_draw_demonstrations("Sine")
    assert lasa.n_demos == 7 and lasa.names == TASK_NAMES
    for q in lasa.positions:
        assert on_paper(q).all()
        np.testing.assert_allclose(q[:, 2] - PEN_LENGTH, PAPER_Z - PRESS_DEPTH)
    assert np.mean(lasa.starts[:, 1]) == pytest.approx(TARGET_Y_START)
    np.testing.assert_allclose(lasa.goals[:, 1], TARGET_Y_END)
    with pytest.raises(ValueError, match="does not fit on the paper"):
        lasa_draw_demonstrations("Sine", length=0.5)


# ----------------------------------------------------------------------------- helpers and metrics
def test_task_to_joint_reference(env):
    t, path = ideal_tool_path(duration=3.0, hold_start=0.0, hold_end=0.1)
    reference = task_to_joint_reference(env.unwrapped.model, (t, path))
    assert reference.t[0] == 0.0 and reference.duration == pytest.approx(t[-1])
    no_lead = task_to_joint_reference(env.unwrapped.model, (t, path), lead_in=0.0)
    # the lead-in makes the reference start (nearly) at rest
    assert np.abs(reference.qd[0]).max() < 0.2 * np.abs(no_lead.qd[0]).max()
    positions, rotations = IKSolver(env.unwrapped.model).forward_kinematics(reference.q[::50])
    np.testing.assert_allclose(positions, path[::50], atol=1e-5)
    np.testing.assert_allclose(rotations[0], GRIPPER_DOWN, atol=1e-4)
    with pytest.raises(ValueError, match="positions"):
        task_to_joint_reference(env.unwrapped.model, (t, path[:, :2]))


def test_curve_metrics():
    curve = target_curve(501)
    assert curve_error(curve) < 1e-9 and target_error(curve) < 3e-4 and coverage(curve) == 1.0
    assert coverage(TARGET_SAMPLES[:500]) == pytest.approx(0.5, abs=0.02)
    # moved 1 mm along the curve's normal, every point is 1 mm away
    tangent = np.gradient(curve, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) / np.linalg.norm(tangent, axis=1)[:, None]
    inner = slice(50, 450)  # away from the ends
    assert curve_error((curve + 1e-3 * normal)[inner]) == pytest.approx(1e-3, rel=1e-3)
    assert np.isnan(curve_error(np.zeros((0, 2)))) and coverage(np.zeros((0, 2))) == 0.0
    trace = trace_points(np.column_stack([np.linspace(0, 0.01, 1001), np.zeros(1001)]))
    assert 19 <= len(trace) <= 21 and np.diff(trace[:, 0]).min() >= INK_SPACING - 1e-12
    assert path_error(curve) < 1e-9


def test_mean_squared_jerk():
    t = np.linspace(0.0, 2.0, 2001)
    assert mean_squared_jerk(t, np.column_stack([t, 2 * t])) == pytest.approx(0.0, abs=1e-12)
    assert mean_squared_jerk(t, t ** 3) == pytest.approx(36.0, rel=1e-6)
    with pytest.raises(ValueError):
        mean_squared_jerk(t, np.zeros((10, 2)))


def test_invalid_arguments():
    with pytest.raises(ValueError, match="camera"):
        DrawTask(camera="top")
    with pytest.raises(ValueError, match="timing_warp"):
        DemonstratorConfig(timing_warp=0.5)
    with pytest.raises(ValueError, match="tool_source"):
        draw_demonstrations(1, tool_source="mocap")
    assert DRAW_TOOL_Z == pytest.approx(PAPER_Z + PEN_LENGTH)
