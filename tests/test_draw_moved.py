"""The drawing moved on the paper (issue 12, part 2): the target placement of the drawing task
(:class:`envs.tasks.draw.TargetPlacement`, the reset options ``target_start`` and
``target_heading_deg``), the rigid retarget of a task-space model (:func:`cli.stages.placement_move`,
:func:`cli.stages.moved_rollout`, ``baxter-lfd retarget --move-to --heading-deg``) and their errors.

The scenario ``draw_moved`` itself is run at reduced size in ``tests/test_scenarios.py``.
"""

from __future__ import annotations

import copy
import json
import math
import re

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.interpolate import interp1d

from cli import stages
from cli.main import cli
from dmp_pipeline import GMMDMP, DemoSet
from envs.base import OptionError
from envs.draw import BaxterDrawEnv
from envs.replay import replay
from envs.robot import IKSolver
from envs.tasks.draw import (
    DEFAULT_PLACEMENT,
    DEFAULT_TARGET_START,
    TARGET_LENGTH,
    TARGET_SAMPLES,
    TARGET_X,
    TARGET_Y_END,
    TARGET_Y_START,
    PlanarMove,
    TargetPlacement,
    coverage,
    curve_error,
    ideal_tool_path,
    on_paper,
    path_error,
    target_curve,
    target_error,
    target_geometry,
    target_x,
    task_to_joint_reference,
    validate_target_placement,
)

#: The draw_moved scenario's placement: the curve's centre 4 cm along +y, turned 45 deg clockwise.
MOVED = TargetPlacement((0.58, 0.17), 45.0)
MOVED_OPTIONS = {"target_start": [0.58, 0.17], "target_heading_deg": 45.0}


def turn(angle_deg: float) -> np.ndarray:
    """R(angle) (2, 2), counter-clockwise seen from above, written out independently of PlanarMove."""
    a = math.radians(angle_deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def brute_force_curve_error(points: np.ndarray, polyline: np.ndarray) -> float:
    """Mean distance (m) of points (n, 2) to a polyline (m, 2), every segment tried."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    distances = []
    for p in points:
        u = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        distances.append(np.min(np.linalg.norm(p - (a + u[:, None] * ab), axis=1)))
    return float(np.mean(distances))


@pytest.fixture(scope="module")
def near_curve_points() -> np.ndarray:
    """200 points (200, 2) m within about 5 mm of the default curve, some beyond its ends."""
    rng = np.random.default_rng(12)
    y = rng.uniform(TARGET_Y_START - 0.01, TARGET_Y_END + 0.01, 200)
    return np.column_stack([target_x(y) + rng.normal(0.0, 0.003, y.size), y])


@pytest.fixture(scope="module")
def env() -> BaxterDrawEnv:
    environment = BaxterDrawEnv()
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def drawing_model() -> GMMDMP:
    """A GMM-DMP (K = 6) on three ideal drawings of the default curve with amplitudes of 90, 100
    and 110 % (3 s along the curve, 0.2 s at rest at the end, 100 Hz)."""
    paths = []
    for scale in (0.9, 1.0, 1.1):
        _, path = ideal_tool_path(duration=3.0, hold_start=0.0, hold_end=0.2, dt=0.01)
        path[:, 0] = TARGET_X + scale * (path[:, 0] - TARGET_X)
        paths.append(path)
    demos = DemoSet.from_arrays(paths, dt=0.01, names=("x", "y", "z"), space="task")
    return GMMDMP(n_components=6).fit(demos)


# ----------------------------------------------------------------------------- the placement
def test_the_default_placement_is_todays_curve(near_curve_points):
    """Before placements the curve was built once, uniform in y, with arc-length samples of it."""
    y = np.linspace(TARGET_Y_START, TARGET_Y_END, 8001)
    polyline = np.column_stack([target_x(y), y])
    steps = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    samples = interp1d(steps, polyline, axis=0)(np.linspace(0.0, steps[-1], 1000))
    geometry = target_geometry()
    np.testing.assert_array_equal(geometry.polyline, polyline)
    np.testing.assert_array_equal(geometry.samples, samples)
    np.testing.assert_array_equal(TARGET_SAMPLES, samples)
    assert geometry.length == TARGET_LENGTH == float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
    for same in (None, DEFAULT_PLACEMENT, TargetPlacement((0.65, 0.10), 90.0),
                 TargetPlacement((0.65, 0.1), -270.0), validate_target_placement(),
                 validate_target_placement([0.65, 0.10], 90)):
        assert target_geometry(same) is geometry
        assert curve_error(near_curve_points, same) == curve_error(near_curve_points)
    np.testing.assert_array_equal(target_curve(), polyline)
    assert curve_error(near_curve_points) == pytest.approx(brute_force_curve_error(near_curve_points, polyline),
                                                           rel=1e-12)


def test_a_moved_curve_is_the_rigid_transform_of_the_default(near_curve_points):
    start = np.asarray(DEFAULT_TARGET_START)
    rotation = turn(45.0 - 90.0)
    expected = (target_curve() - start) @ rotation.T + MOVED.start
    np.testing.assert_allclose(target_curve(target=MOVED), expected, rtol=0, atol=1e-15)
    geometry = target_geometry(MOVED)
    np.testing.assert_allclose(geometry.polyline, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(geometry.samples, (TARGET_SAMPLES - start) @ rotation.T + MOVED.start,
                               rtol=0, atol=1e-15)
    assert geometry.length == pytest.approx(TARGET_LENGTH, rel=1e-12)
    assert target_geometry(TargetPlacement((0.58, 0.17), 45.0)) is geometry          # cached per placement
    # the curve runs 0.20 m along its heading, and lies on the paper
    chord = TARGET_Y_END - TARGET_Y_START
    np.testing.assert_allclose(MOVED.end, np.add(MOVED.start, chord * np.array([math.cos(math.pi / 4),
                                                                                 math.sin(math.pi / 4)])),
                               atol=1e-12)
    assert on_paper(geometry.polyline).all()
    # points moved with the curve are as far from it as before
    moved_points = near_curve_points @ rotation.T + (MOVED.start - rotation @ start)
    assert curve_error(moved_points, MOVED) == pytest.approx(curve_error(near_curve_points), rel=1e-9)
    assert curve_error(moved_points, MOVED) == pytest.approx(brute_force_curve_error(moved_points, expected),
                                                             rel=1e-12)
    assert target_error(moved_points, MOVED) == pytest.approx(target_error(near_curve_points), rel=1e-9)
    assert coverage(moved_points, target=MOVED) == coverage(near_curve_points)
    assert path_error(moved_points, MOVED) == pytest.approx(path_error(near_curve_points), rel=1e-9)
    assert curve_error(moved_points) > 0.02                  # the default curve is elsewhere


def test_a_planar_move_and_its_inverse():
    move = PlanarMove(0.7, (0.65, 0.10), (0.58, 0.17))
    points = np.random.default_rng(0).normal(size=(20, 3))
    moved = move.apply(points)
    np.testing.assert_array_equal(moved[:, 2], points[:, 2])                       # z untouched
    np.testing.assert_allclose(move.inverse().apply(moved), points, rtol=0, atol=1e-14)
    np.testing.assert_allclose(moved[:, :2], (points[:, :2] - (0.65, 0.10)) @ turn(math.degrees(0.7)).T
                               + (0.58, 0.17), rtol=0, atol=1e-14)
    np.testing.assert_allclose(move.rotate(points)[:, :2], points[:, :2] @ turn(math.degrees(0.7)).T, atol=1e-14)
    np.testing.assert_allclose(move.apply([0.65, 0.10, -0.12]), [0.58, 0.17, -0.12], atol=1e-15)
    assert PlanarMove(0.0, (0.3, 0.4), (0.3, 0.4)).is_identity
    np.testing.assert_array_equal(PlanarMove(0.0, (0.3, 0.4), (0.3, 0.4)).apply(points), points)


@pytest.mark.parametrize("start, heading, message", [
    ((0.70, 0.15), 30.0, "options 'target_start' = (0.7, 0.15) m and 'target_heading_deg' = 30: the target "
                         "curve leaves the paper (its point (0.8732, 0.2500) m is 118.2 mm beyond the sheet's "
                         "edge x = 0.7550 m); at this heading the start must lie in x [0.5450, 0.5818] m and "
                         "y [0.0575, 0.2425] m"),
    ((0.65, 0.20), None, "the target curve leaves the paper (its point (0.6500, 0.4000) m is 51.5 mm beyond "
                         "the sheet's edge y = 0.3485 m); at this heading the start must lie in x [0.5750, "
                         "0.7250] m and y [0.0515, 0.1485] m"),
    (None, 0.0, "'target_heading_deg' = 0: the target curve leaves the paper"),
    ("here", None, "option 'target_start' must be 2 numbers, got 'here'"),
    ([0.6], None, "option 'target_start' must have 2 values, got 1"),
    ([0.6, float("nan")], None, "option 'target_start' contains NaN or inf"),
    ([True, False], None, "option 'target_start' must be 2 numbers"),
    (None, 400.0, "option 'target_heading_deg' must be a number of deg in [-360, 360], got 400"),
    (None, "north", "option 'target_heading_deg' must be a number of deg in [-360, 360], got 'north'"),
])
def test_off_paper_or_malformed_placements_are_refused(start, heading, message):
    with pytest.raises(OptionError) as info:
        validate_target_placement(start, heading)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_the_start_range_in_the_message_is_right():
    """The starts the message offers at a heading put the curve on the paper (its corners, 0.1 mm
    inside as printed), and 1 mm beyond them it is off."""
    for heading in (0.0, 45.0, 150.0, 270.0):
        with pytest.raises(OptionError) as info:
            validate_target_placement((0.0, 0.0), heading)
        found = re.search(r"start must lie in x \[([\d.]+), ([\d.]+)\] m and y \[([\d.]+), ([\d.]+)\] m",
                          str(info.value))
        x0, x1, y0, y1 = (float(v) for v in found.groups())
        inside = 1e-4                                    # m: the message prints 0.1 mm
        for x, y in ((x0 + inside, y0 + inside), (x0 + inside, y1 - inside), (x1 - inside, y0 + inside),
                     (x1 - inside, y1 - inside)):
            assert on_paper(target_curve(target=validate_target_placement((x, y), heading))).all()
        for x, y in ((x0 - 1e-3, y0), (x1 + 1e-3, y0), (x0, y0 - 1e-3), (x0, y1 + 1e-3)):
            with pytest.raises(OptionError, match="leaves the paper"):
                validate_target_placement((x, y), heading)


# ----------------------------------------------------------------------------- the environment
def test_reset_moves_the_printed_target_and_the_measure(env):
    model, data = env.unwrapped.model, env.unwrapped.data
    printed = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"target_{k}") for k in range(60)]
    _, info = env.reset(seed=0)
    default_xpos = data.geom_xpos[printed].copy()
    assert env.unwrapped.task.target == DEFAULT_PLACEMENT and info["target_heading_deg"] == 90.0
    _, info = env.reset(seed=0, options=MOVED_OPTIONS)
    assert env.unwrapped.task.target == MOVED
    np.testing.assert_allclose(info["target_start"], MOVED.start)
    assert info["target_heading_deg"] == 45.0
    # every printed segment moved with the curve (rigidly; height unchanged)
    np.testing.assert_allclose(data.geom_xpos[printed], MOVED.move.apply(default_xpos), rtol=0, atol=1e-12)
    # a rejected reset changes nothing
    with pytest.raises(OptionError, match="leaves the paper"):
        env.reset(seed=0, options={"target_start": [0.70, 0.15], "target_heading_deg": 30.0})
    assert env.unwrapped.task.target == MOVED
    with pytest.raises(OptionError, match="unknown reset option"):
        env.reset(options={"target_heading": 45.0})
    env.reset(seed=0)
    assert env.unwrapped.task.target == DEFAULT_PLACEMENT
    np.testing.assert_array_equal(data.geom_xpos[printed], default_xpos)


def test_an_ideal_drawing_of_the_moved_target_is_measured_against_it(env):
    """Closed loop (3.2 s, the replay controller): the ideal drawing of the moved curve, with the
    moved target (measured: 0.31 mm; the default curve drawn so: 0.16 mm)."""
    t, path = ideal_tool_path(duration=3.0, hold_start=0.1, hold_end=0.1, target=MOVED)
    np.testing.assert_allclose(path[0, :2], MOVED.start, atol=1e-15)
    np.testing.assert_allclose(path[-1, :2], MOVED.end, atol=1e-12)
    info, _ = replay(env, task_to_joint_reference(env.unwrapped.model, (t, path)), options=MOVED_OPTIONS)
    assert info["ink_strokes"] == 1 and info["ink_coverage"] > 0.95
    ink = env.unwrapped.task.ink
    assert info["ink_error"] < 5e-4 and info["ink_error"] == curve_error(ink, MOVED)
    assert curve_error(ink) > 0.02                          # far from the default curve


# ----------------------------------------------------------------------------- the retarget
def test_the_placement_move_lands_the_start_and_turns_the_heading(drawing_model):
    model = drawing_model
    move = stages.placement_move(model, (0.58, 0.17), 45.0)
    start, goal = move.apply(model.start_), move.apply(model.goal_)
    np.testing.assert_allclose(start, [0.58, 0.17, model.start_[2]], rtol=0, atol=1e-15)
    assert goal[2] == model.goal_[2]
    assert math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0])) == pytest.approx(45.0, abs=1e-12)
    assert np.linalg.norm(goal - start) == pytest.approx(np.linalg.norm(model.goal_ - model.start_), rel=1e-12)
    assert stages.placement_move(model).is_identity                       # nothing asked, nothing moved
    only_turned = stages.placement_move(model, heading_deg=0.0)
    np.testing.assert_allclose(only_turned.apply(model.start_), model.start_, atol=1e-15)


def test_a_moved_rollout_moved_back_is_the_unmoved_rollout(drawing_model):
    model = drawing_model
    move = stages.placement_move(model, (0.58, 0.17), 45.0)
    moved = stages.moved_rollout(model, move)
    plain = model.rollout(dt=stages.TRAJECTORY_DT)
    np.testing.assert_array_equal(moved.t, plain.t)
    back = move.inverse()
    np.testing.assert_allclose(back.apply(moved.q), plain.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.rotate(moved.qd), plain.qd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.rotate(moved.qdd), plain.qdd, rtol=0, atol=1e-9)
    assert moved.names == plain.names and moved.space == "task"
    # the shape is the learned one: as far from the moved target as the reproduction from the default
    assert path_error(moved.q, MOVED) == pytest.approx(path_error(plain.q), abs=1e-6)


def test_a_given_start_and_goal_are_mapped_back_into_the_demonstrated_frame(drawing_model):
    model = drawing_model
    move = stages.placement_move(model, (0.58, 0.17), 45.0)
    start = move.apply(model.start_) + [0.002, -0.001, 0.0]
    goal = move.apply(model.goal_) + [0.001, 0.003, 0.0]
    moved = stages.moved_rollout(model, move, start=start, goal=goal, duration=2.5)
    np.testing.assert_allclose(moved.q[0], start, rtol=0, atol=1e-12)
    back = move.inverse()
    plain = model.rollout(start=back.apply(start), goal=back.apply(goal), duration=2.5, dt=stages.TRAJECTORY_DT)
    np.testing.assert_allclose(back.apply(moved.q), plain.q, rtol=0, atol=1e-9)
    assert moved.duration == pytest.approx(2.5)


def test_stages_retarget_places_the_drawing_and_solves_its_joints(drawing_model):
    reference = stages.retarget(drawing_model, move_to=[0.58, 0.17], heading_deg=45.0)
    expected = stages.moved_rollout(drawing_model, stages.placement_move(drawing_model, (0.58, 0.17), 45.0))
    np.testing.assert_array_equal(reference.motion.q, expected.q)
    np.testing.assert_allclose(reference.start[:2], [0.58, 0.17], atol=1e-15)
    positions, _ = IKSolver(stages.robot_model("BaxterDraw-v0")).forward_kinematics(reference.joint.q[::100])
    np.testing.assert_allclose(positions, reference.motion.q[::100], atol=1e-4)


def test_the_heading_bounds_agree():
    from envs.tasks import draw

    assert stages.MAX_HEADING_DEG == draw.MAX_HEADING_DEG


def test_retarget_placement_errors(drawing_model, gmm7):
    with pytest.raises(stages.StageError, match="move-to and heading-deg place a task-space motion"):
        stages.retarget(gmm7, move_to=[0.6, 0.2])
    with pytest.raises(stages.StageError, match="move-to and heading-deg place a task-space motion"):
        stages.retarget(gmm7, heading_deg=10.0)
    with pytest.raises(stages.StageError, match="move-to must have 2 values, got 3"):
        stages.retarget(drawing_model, move_to=[0.6, 0.2, 0.0])
    with pytest.raises(stages.StageError, match=r"heading-deg must be a number of deg in \[-360, 360\], got 400"):
        stages.retarget(drawing_model, heading_deg=400.0)
    closed = copy.deepcopy(drawing_model)
    closed.goal_ = closed.start_ + [0.0002, 0.0, 0.0]
    with pytest.raises(stages.StageError, match="0.20 mm from its start in x-y .* no heading to turn"):
        stages.demonstrated_heading(closed)
    with pytest.raises(stages.StageError, match="the tool path is out of reach"):
        stages.retarget(drawing_model, move_to=[2.0, 2.0])


# ----------------------------------------------------------------------------- the command line
def test_the_retarget_command_moves_and_turns_a_drawing(drawing_model, tmp_path):
    drawing_model.save(tmp_path / "model.npz")
    runner = CliRunner()
    result = runner.invoke(cli, ["retarget", str(tmp_path / "model.npz"), "-o", str(tmp_path / "traj.npz"),
                                 "--move-to", "0.58,0.17", "--heading-deg", "45", "--json", "-q"],
                           catch_exceptions=False)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    expected = stages.moved_rollout(drawing_model, stages.placement_move(drawing_model, (0.58, 0.17), 45.0))
    np.testing.assert_allclose(out["start"], expected.q[0], atol=1e-12)
    np.testing.assert_allclose(out["goal"], expected.q[-1], atol=1e-12)
    for args, message in ((["--move-to", "0.58"], "--move-to must have 2 values, got 1"),
                          (["--heading-deg", "north"], "'north' is not a valid float")):
        result = runner.invoke(cli, ["retarget", str(tmp_path / "model.npz"), "-o", str(tmp_path / "t.npz"),
                                     *args], catch_exceptions=False)
        assert result.exit_code == 2 and message in result.output, result.output


# ----------------------------------------------------------------------------- the report
class RecordedCase:
    """A stand-in for :class:`cli.report.RunContents` with one case's recorded task outcome."""

    def __init__(self, task: dict) -> None:
        self.task = task

    def case_summary(self, case: str) -> dict:
        return {"task": self.task}


def test_the_report_measures_and_shows_each_case_against_its_own_target(near_curve_points):
    from cli.report import _case_target, _deviation_mm, _draws_its_target, _ink_error

    moved_ink = MOVED.move.apply(near_curve_points)
    recorded = RecordedCase({"target_start": [0.58, 0.17], "target_heading_deg": 45.0, "ink_coverage": 1.0})
    assert _case_target(recorded, "a") == MOVED
    assert _ink_error(recorded, "a", moved_ink) == curve_error(moved_ink, MOVED)     # not recorded: computed
    assert _case_target(RecordedCase({}), "a") == DEFAULT_PLACEMENT                   # runs before placements
    assert _case_target(RecordedCase({"target_start": "x", "target_heading_deg": 1}), "a") == DEFAULT_PLACEMENT
    np.testing.assert_allclose(np.concatenate(_deviation_mm(moved_ink, MOVED)),
                               np.concatenate(_deviation_mm(near_curve_points)), atol=1e-9)
    assert _draws_its_target(recorded, "a") and _draws_its_target(RecordedCase({}), "a")
    assert not _draws_its_target(RecordedCase({"ink_coverage": 0.03}), "a")
