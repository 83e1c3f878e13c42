"""GMM-DMP and LWR-DMP motion models: learning, reproduction, scaling, determinism, files."""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest

from dmp_pipeline import GMMDMP, LWRDMP, DemoSet, InvalidInputError, Trajectory, gmm
from dmp_pipeline.models import MODEL_FORMAT, DMPModel
from dmp_pipeline.npz_format import save_npz_atomic
from dmp_pipeline.synthetic import minimum_jerk
from dmp_pipeline.trajectory import TRAJECTORY_FORMAT


def resample(t: np.ndarray, q: np.ndarray, n: int = 300) -> np.ndarray:
    """Positions (T, n_dof) resampled linearly on normalised time s = (t - t0)/(t_end - t0)."""
    s = (t - t[0]) / (t[-1] - t[0])
    grid = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.interp(grid, s, q[:, j]) for j in range(q.shape[1])])


def rms_distance(a: np.ndarray, b: np.ndarray) -> float:
    """RMS over samples of the Euclidean distance between two (n, D) paths."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def mean_squared_jerk(t: np.ndarray, q: np.ndarray) -> float:
    """Mean over samples of |third finite difference / dt^3|^2."""
    dt = float(np.mean(np.diff(t)))
    return float(np.mean(np.sum((np.diff(q, n=3, axis=0) / dt**3) ** 2, axis=1)))


def demos_mean_path(demos: DemoSet, n: int = 300) -> np.ndarray:
    return np.mean([resample(t, q, n) for t, q in zip(demos.times, demos.positions, strict=True)],
                   axis=0)


# --------------------------------------------------------------------------- fitted attributes
def test_fitted_attributes(gmm7, synthetic7):
    n_dof = synthetic7.n_dof
    assert len(gmm7.weights_) == len(gmm7.means_) == len(gmm7.covariances_) == n_dof
    assert gmm7.n_components_.shape == (n_dof,)
    assert gmm7.bic_.shape == (n_dof, 10)
    np.testing.assert_array_equal(gmm7.bic_at_cap_, gmm7.n_components_ == 10)
    assert gmm7.log_likelihood_.shape == (n_dof,)
    assert gmm7.unit_scaling_.shape == (n_dof,) and gmm7.unit_scaling_.dtype == bool
    assert not np.any(gmm7.unit_scaling_)               # every synthetic joint really moves
    np.testing.assert_allclose(gmm7.start_, synthetic7.starts.mean(axis=0))
    np.testing.assert_allclose(gmm7.goal_, synthetic7.goals.mean(axis=0))
    assert gmm7.duration_ == pytest.approx(float(synthetic7.durations.mean()))
    for dof in range(n_dof):
        k = gmm7.n_components_[dof]
        assert 1 <= k <= 10
        assert k == int(np.argmin(gmm7.bic_[dof])) + 1          # BIC choice, eq. (16)
        assert gmm7.weights_[dof].shape == (k,)
        assert gmm7.means_[dof].shape == (k, 2)
        assert gmm7.covariances_[dof].shape == (k, 2, 2)
        assert gmm7.weights_[dof].sum() == pytest.approx(1.0)
        np.linalg.cholesky(gmm7.covariances_[dof])
        # means_ are in the log phase coordinate u = -ln(zeta3)/alpha1 = t/tau in [0, 1]
        assert np.all((gmm7.means_[dof][:, 0] > 0.0) & (gmm7.means_[dof][:, 0] < 1.0))
        X = np.column_stack([gmm7.gmm_input(gmm7.phase_data_), gmm7.forcing_data_[:, dof]])
        assert gmm7.log_likelihood_[dof] == pytest.approx(
            gmm.log_likelihood(X, gmm7.weights_[dof], gmm7.means_[dof], gmm7.covariances_[dof]),
            rel=1e-7)
    assert gmm7.forcing_data_.shape == (sum(len(t) for t in synthetic7.times), n_dof)
    np.testing.assert_allclose(gmm7.gmm_input(gmm7.phase_data_).max(), 1.0)


def test_bic_shape_with_explicit_n_components(small_demos):
    """Documented: bic_ has shape (n_dof, max_components), all inf except the chosen K.

    Bug: with n_components given, models.py allocates (n_dof, n_components) instead.
    """
    model = GMMDMP(max_components=10, n_components=3).fit(small_demos)
    assert model.bic_.shape == (small_demos.n_dof, 10)
    assert np.all(np.isfinite(model.bic_[:, 2]))
    assert np.all(np.isinf(np.delete(model.bic_, 2, axis=1)))


def test_explicit_n_components_used_for_every_dof(small_model, small_demos):
    np.testing.assert_array_equal(small_model.n_components_, [3] * small_demos.n_dof)
    assert all(w.shape == (3,) for w in small_model.weights_)


def test_forcing_shapes_and_variance(small_model):
    zeta3 = np.exp(-8.0 * np.linspace(0.0, 1.0, 40))
    mean, variance = small_model.forcing(zeta3)
    assert mean.shape == variance.shape == (40, 2)
    assert np.all(np.isfinite(mean)) and np.all(variance >= 0.0)


# --------------------------------------------------------------------------- rollouts
def test_default_rollout_grid_and_boundary_conditions(gmm7):
    trajectory = gmm7.rollout(dt=0.002)
    assert isinstance(trajectory, Trajectory)
    assert trajectory.t[0] == 0.0
    assert trajectory.t[-1] == pytest.approx(gmm7.duration_)
    np.testing.assert_allclose(np.diff(trajectory.t), gmm7.duration_ / (trajectory.t.size - 1))
    assert trajectory.t.size == round(gmm7.duration_ / 0.002) + 1
    assert trajectory.q.shape == trajectory.qd.shape == trajectory.qdd.shape == (trajectory.t.size, 7)
    np.testing.assert_array_equal(trajectory.q[0], gmm7.start_)
    np.testing.assert_array_equal(trajectory.qd[0], 0.0)
    assert np.max(np.abs(trajectory.q[-1] - gmm7.goal_)) <= 1e-3


def test_rollout_reproduces_mean_of_demos(gmm7, synthetic7):
    trajectory = gmm7.rollout()
    error = np.abs(resample(trajectory.t, trajectory.q) - demos_mean_path(synthetic7))
    # measured: 2.6-10.5 mrad per joint (max over the motion); joint excursions are 0.3-1 rad
    assert np.max(error) < 0.03


def test_terminal_correction_off_is_raw_eq4(gmm7):
    raw_model = copy.deepcopy(gmm7)
    raw_model.terminal_correction = False
    raw = raw_model.rollout()
    corrected = gmm7.rollout()
    residual = raw.q[-1] - gmm7.goal_
    # measured raw end error 0.11-1.2 mrad per joint (BIC, noise-free 7-DOF demos)
    assert np.max(np.abs(residual)) < 5e-3
    assert np.max(np.abs(residual)) > 1e-6                     # it really is uncorrected
    assert np.max(np.abs(corrected.q[-1] - gmm7.goal_)) <= 1e-9
    # the correction never moves the motion by more than the end residual
    assert np.all(np.abs(corrected.q - raw.q) <= np.abs(residual) + 1e-12)
    np.testing.assert_array_equal(corrected.q[0], raw.q[0])


# --------------------------------------------------------------------------- joints that barely move
BARELY_DT = 0.01


def barely_moving_positions() -> np.ndarray:
    """One 2 s demo: held joint, returning bump (30 mrad), near-still joint, a normal move."""
    t = np.arange(201) * BARELY_DT
    s = t / t[-1]
    window = 16.0 * (s * (1.0 - s)) ** 2
    return np.column_stack([
        np.full(t.size, 0.5),                                         # held: amplitude exactly 0
        -0.3 + 0.03 * window,                                         # returns to its start
        0.2 + 2e-4 * minimum_jerk(s) + 0.02 * window * np.sin(np.pi * s / 0.8),  # 0.2 mrad amplitude
        0.1 + 0.8 * minimum_jerk(s),                                  # control: a real move
    ])


@pytest.fixture(scope="module", params=[1, 3], ids=["one_demo", "three_identical_demos"])
def barely_moving(request):
    q = barely_moving_positions()
    demos = DemoSet.from_arrays([q] * request.param, dt=BARELY_DT)
    return q, GMMDMP().fit(demos)


def test_barely_moving_joints_are_flagged(barely_moving):
    _, model = barely_moving
    np.testing.assert_array_equal(model.unit_scaling_, [True, True, True, False])


def test_barely_moving_forcing_targets_are_bounded(barely_moving):
    _, model = barely_moving
    targets = model.forcing_data_
    assert np.all(np.isfinite(targets))
    assert np.max(np.abs(targets[:, 0])) < 1e-6                 # measured 3e-9
    # measured 2.9e3 and 1.3e3; the normally moving joint's targets reach 3.8e3
    assert np.max(np.abs(targets[:, 1:3])) < 1e4


def test_barely_moving_joints_reproduced_within_1_mrad(barely_moving):
    q, model = barely_moving
    trajectory = model.rollout(dt=BARELY_DT)
    assert trajectory.q.shape == q.shape
    error = np.max(np.abs(trajectory.q - q), axis=0)
    assert error[0] < 1e-9                                      # held joint stays held
    assert np.all(error[1:3] < 1e-3)                            # measured 0.40-0.46 mrad


def test_new_goal_does_not_rescale_barely_moving_excursions(barely_moving):
    _, model = barely_moving
    shift = np.array([0.1, -0.05, 0.1, 0.1])
    default = model.rollout(dt=BARELY_DT)
    moved = model.rollout(goal=model.goal_ + shift, dt=BARELY_DT)
    np.testing.assert_allclose(moved.q[-1], model.goal_ + shift, atol=1e-9)
    # unit-scaled joints: same forcing, only the spring follows the new goal
    deviation = np.max(np.abs(moved.q - default.q), axis=0)
    assert np.all(deviation[:3] <= np.abs(shift[:3]) + 1e-9)


def test_without_unit_scaling_near_still_joint_blows_up():
    """Control: the hazard the unit-scaling rule prevents (eq. 5 divides by ~0 amplitude)."""
    q = barely_moving_positions()
    model = GMMDMP(n_components=5, amplitude_threshold=1e-12, amplitude_ratio=0.0)
    model.fit(DemoSet.from_arrays([q], dt=BARELY_DT))
    assert not model.unit_scaling_[2]
    assert np.max(np.abs(model.forcing_data_[:, 2])) > 1e6
    moved = model.rollout(goal=model.goal_ + 0.1, dt=BARELY_DT)
    assert np.max(np.abs(moved.q[:, 2] - moved.q[0, 2])) > 1.0     # a 20 mrad wiggle becomes > 1 rad


def test_opposite_amplitudes_across_demos_use_unit_scaling():
    t = np.arange(101) * 0.02
    s = t / t[-1]
    up = np.column_stack([0.3 * minimum_jerk(s), 0.5 * minimum_jerk(s)])
    down = np.column_stack([-0.3 * minimum_jerk(s), 0.5 * minimum_jerk(s)])
    model = GMMDMP(n_components=3).fit(DemoSet.from_arrays([up, down], dt=0.02))
    np.testing.assert_array_equal(model.unit_scaling_, [True, False])


# --------------------------------------------------------------------------- learning from several demos (LASA)
@pytest.mark.parametrize("shape", ["Sine", "CShape"])
def test_gmm_dmp_closer_to_demo_mean_than_single_demo_lwr(shape, lasa_sine):
    demos = lasa_sine if shape == "Sine" else DemoSet.from_lasa(shape)
    target = demos_mean_path(demos)
    model = GMMDMP(max_components=10).fit(demos)
    reproduction = model.rollout(dt=0.01)
    gmm_distance = rms_distance(resample(reproduction.t, reproduction.q), target)
    lwr_distances = []
    for t, q in zip(demos.times, demos.positions, strict=True):
        single = LWRDMP(n_basis=50).fit(DemoSet([t], [q]))
        rollout = single.rollout(dt=0.01)
        lwr_distances.append(rms_distance(resample(rollout.t, rollout.q), target))
    # measured (mm): Sine 1.27 vs 2.16 on average, CShape 0.93 vs 4.11
    assert gmm_distance < 0.8 * np.mean(lwr_distances)


def test_gmm_dmp_of_noisy_demos_is_smoother_than_the_demos(lasa_sine):
    rng = np.random.default_rng(0)
    noisy = DemoSet(lasa_sine.times, [q + rng.normal(0.0, 0.3, q.shape) for q in lasa_sine.positions])
    model = GMMDMP(max_components=10).fit(noisy)
    dt = float(np.mean([np.mean(np.diff(t)) for t in noisy.times]))      # demos' own rate
    reproduction = model.rollout(dt=dt)
    rollout_jerk = mean_squared_jerk(reproduction.t, reproduction.q)
    demo_jerks = [mean_squared_jerk(t, q) for t, q in zip(noisy.times, noisy.positions, strict=True)]
    # measured: 1.7e7 (mm/s^3)^2 for the reproduction vs 6.9e13 .. 1.0e14 for the noisy demos
    assert rollout_jerk < 1e-4 * min(demo_jerks)
    np.testing.assert_allclose(reproduction.q[-1], noisy.goals.mean(axis=0), atol=1e-9)


# --------------------------------------------------------------------------- spatial and temporal scaling
GOAL_FACTORS = np.array([1.5, 0.6, -1.0, 2.0, 0.8, 1.2, 0.7])


def scaled_task(model: GMMDMP):
    amplitude = model.goal_ - model.start_
    start = model.start_ + np.linspace(-0.2, 0.2, amplitude.size)
    return start, start + GOAL_FACTORS * amplitude


def normalised_shape(trajectory: Trajectory, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    return (resample(trajectory.t, trajectory.q) - start) / (goal - start)


@pytest.mark.parametrize("duration_factor", [None, 0.5, 2.0])
def test_new_goal_and_duration_reach_the_goal(gmm7, duration_factor):
    start, goal = scaled_task(gmm7)
    duration = None if duration_factor is None else duration_factor * gmm7.duration_
    trajectory = gmm7.rollout(start=start, goal=goal, duration=duration)
    np.testing.assert_array_equal(trajectory.q[0], start)
    assert np.max(np.abs(trajectory.q[-1] - goal)) <= 1e-3
    assert trajectory.t[-1] == pytest.approx(duration or gmm7.duration_)


@pytest.mark.parametrize("terminal_correction", [True, False])
def test_spatial_scaling_keeps_the_profile(gmm7, terminal_correction):
    model = copy.deepcopy(gmm7)
    model.terminal_correction = terminal_correction
    start, goal = scaled_task(model)
    default = model.rollout()
    moved = model.rollout(start=start, goal=goal)
    shape_error = np.abs(normalised_shape(moved, start, goal)
                         - normalised_shape(default, model.start_, model.goal_))
    assert np.max(shape_error) < 1e-8                  # measured 2e-12: eq. (4) is linear in (g - theta0)
    if not terminal_correction:
        assert np.max(np.abs(moved.q[-1] - goal)) < 1e-2   # measured 1.7 mrad (raw eq. 4)


def test_spatial_and_temporal_scaling_together_keep_the_profile(gmm7):
    start, goal = scaled_task(gmm7)
    default = gmm7.rollout()
    moved = gmm7.rollout(start=start, goal=goal, duration=0.5 * gmm7.duration_)
    shape_error = np.abs(normalised_shape(moved, start, goal)
                         - normalised_shape(default, gmm7.start_, gmm7.goal_))
    assert np.max(shape_error) < 2e-5                  # measured 2.3e-6 (resampling error)


@pytest.mark.parametrize("factor", [2.0, 0.5])
def test_temporal_scaling(gmm7, factor):
    default = gmm7.rollout()
    scaled = gmm7.rollout(duration=factor * gmm7.duration_)
    assert scaled.t[-1] == pytest.approx(factor * gmm7.duration_)
    # measured 1.8e-7 rad at factor 2 (linear-interpolation error of the resampling)
    np.testing.assert_allclose(resample(scaled.t, scaled.q), resample(default.t, default.q),
                               atol=1e-5)
    np.testing.assert_allclose(resample(scaled.t, scaled.qd) * factor,
                               resample(default.t, default.qd), atol=1e-4)


# --------------------------------------------------------------------------- determinism
def test_same_random_state_gives_identical_model(small_demos):
    first = GMMDMP(max_components=4, random_state=5).fit(small_demos)
    second = GMMDMP(max_components=4, random_state=5).fit(small_demos)
    np.testing.assert_array_equal(first.n_components_, second.n_components_)
    np.testing.assert_array_equal(first.bic_, second.bic_)
    for name in ("weights_", "means_", "covariances_"):
        for a, b in zip(getattr(first, name), getattr(second, name), strict=True):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(first.rollout().q, second.rollout().q)
    np.testing.assert_array_equal(first.rollout(goal=[0.0, 0.0]).qdd,
                                  second.rollout(goal=[0.0, 0.0]).qdd)


def test_lwr_is_deterministic(small_demos):
    first = LWRDMP(n_basis=20).fit(small_demos)
    second = LWRDMP(n_basis=20).fit(small_demos)
    np.testing.assert_array_equal(first.weights_, second.weights_)
    np.testing.assert_array_equal(first.rollout().q, second.rollout().q)


# --------------------------------------------------------------------------- LWR baseline
def test_lwr_reproduces_a_single_demo(synthetic7):
    t, q = synthetic7.times[0], synthetic7.positions[0]
    model = LWRDMP(n_basis=50).fit(DemoSet([t], [q]))
    assert model.weights_.shape == (50, 7)
    assert model.centres_.shape == model.widths_.shape == (50,)
    np.testing.assert_allclose(model.centres_[[0, -1]], [1.0, np.exp(-8.0)])
    trajectory = model.rollout(dt=float(t[1] - t[0]))
    assert trajectory.q.shape == q.shape
    assert np.max(np.abs(trajectory.q - q)) < 5e-3        # measured 2.0 mrad


# --------------------------------------------------------------------------- save / load
def assert_same_model(a: DMPModel, b: DMPModel) -> None:
    assert type(a) is type(b)
    assert a.get_params() == b.get_params()
    assert a.names_ == b.names_ and a.space_ == b.space_
    np.testing.assert_array_equal(a.start_, b.start_)
    np.testing.assert_array_equal(a.goal_, b.goal_)
    assert a.duration_ == b.duration_
    np.testing.assert_array_equal(a.unit_scaling_, b.unit_scaling_)
    if isinstance(a, GMMDMP):
        np.testing.assert_array_equal(a.n_components_, b.n_components_)
        np.testing.assert_array_equal(a.bic_, b.bic_)
        np.testing.assert_array_equal(a.log_likelihood_, b.log_likelihood_)
        for name in ("weights_", "means_", "covariances_"):
            for x, y in zip(getattr(a, name), getattr(b, name), strict=True):
                np.testing.assert_array_equal(x, y)
    else:
        for name in ("centres_", "widths_", "weights_", "spread_"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for kwargs in ({}, {"goal": np.asarray(a.goal_) + 0.1, "duration": 1.5, "dt": 0.01}):
        np.testing.assert_array_equal(a.rollout(**kwargs).q, b.rollout(**kwargs).q)
        np.testing.assert_array_equal(a.rollout(**kwargs).qdd, b.rollout(**kwargs).qdd)
    zeta3 = np.linspace(1e-3, 1.0, 30)
    for x, y in zip(a.forcing(zeta3), b.forcing(zeta3), strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("make", [
    lambda: GMMDMP(n_components=3),
    lambda: GMMDMP(max_components=4, random_state=2, terminal_correction=False),
    lambda: GMMDMP(n_components=2, phase_coordinate="linear"),
    lambda: LWRDMP(n_basis=20, width=1.5),
], ids=["gmm_fixed_k", "gmm_bic_raw", "gmm_linear_phase", "lwr"])
def test_model_save_load_round_trip(tmp_path, small_demos, make):
    model = make().fit(small_demos)
    path = tmp_path / "model.npz"
    model.save(path)
    assert os.listdir(tmp_path) == ["model.npz"]
    assert_same_model(model, type(model).load(path))
    assert_same_model(model, DMPModel.load(path))


def test_gmm_model_with_different_k_per_dof_round_trips(tmp_path, gmm7):
    assert len(set(gmm7.n_components_.tolist())) > 1           # padded arrays in the file
    path = tmp_path / "gmm7.npz"
    gmm7.save(path)
    assert_same_model(gmm7, GMMDMP.load(path))


def test_model_save_over_existing_file_replaces_it(tmp_path, small_demos):
    path = tmp_path / "model.npz"
    LWRDMP(n_basis=10).fit(small_demos).save(path)
    replacement = GMMDMP(n_components=2).fit(small_demos)
    replacement.save(path)
    assert os.listdir(tmp_path) == ["model.npz"]
    assert_same_model(replacement, DMPModel.load(path))


def test_one_dof_model(tmp_path):
    t = np.arange(101) * 0.02
    q = (0.2 + 0.5 * minimum_jerk(t / t[-1]))[:, None]
    model = GMMDMP(n_components=4).fit(DemoSet.from_arrays([q], dt=0.02))
    trajectory = model.rollout(goal=1.0, start=0.0)
    assert trajectory.q.shape[1] == 1
    assert trajectory.q[-1, 0] == pytest.approx(1.0, abs=1e-9)
    model.save(tmp_path / "one.npz")
    np.testing.assert_array_equal(GMMDMP.load(tmp_path / "one.npz").rollout().q, model.rollout().q)


# --------------------------------------------------------------------------- space and DOF names
@pytest.mark.parametrize("make", [lambda: GMMDMP(n_components=2), lambda: LWRDMP(n_basis=10)], ids=["gmm", "lwr"])
def test_task_space_model_round_trips_its_space_and_rollouts_carry_it(tmp_path, small_demos, make):
    demos = DemoSet(small_demos.times, small_demos.positions, names=("u", "v"), space="task")
    model = make().fit(demos)
    assert model.space_ == "task" and model.names_ == ("u", "v")
    rollout = model.rollout()
    assert rollout.space == "task" and rollout.names == ("u", "v")
    model.save(tmp_path / "model.npz")
    with np.load(tmp_path / "model.npz") as data:
        assert int(data["version"]) == 2 and str(data["space"]) == "task"
    loaded = DMPModel.load(tmp_path / "model.npz")
    assert_same_model(model, loaded)
    assert loaded.rollout(dt=0.01).space == "task"
    rollout.save(tmp_path / "rollout.npz")
    again = Trajectory.load(tmp_path / "rollout.npz")
    assert again.space == "task" and again.names == ("u", "v")
    np.testing.assert_array_equal(again.q, rollout.q)


def test_joint_space_model_keeps_the_demonstrations_names(small_model, small_demos):
    assert small_model.space_ == "joint" and small_model.names_ == small_demos.names
    rollout = small_model.rollout(dt=0.01)
    assert rollout.space == "joint" and rollout.names == small_demos.names


def as_version1(path) -> None:
    """Rewrite a model file as version 1 wrote it: no ``space`` field."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in ("format", "version", "space")}
    save_npz_atomic(path, MODEL_FORMAT, 1, arrays)


@pytest.mark.parametrize("names, space", [(("x", "y"), "task"), (("x", "z"), "joint"), (("a", "b"), "joint")])
def test_version1_model_file_loads_by_the_documented_rule(tmp_path, small_demos, names, space):
    demos = DemoSet(small_demos.times, small_demos.positions, names=names, space="task")
    model = GMMDMP(n_components=2).fit(demos)
    model.save(tmp_path / "v1.npz")
    as_version1(tmp_path / "v1.npz")
    loaded = GMMDMP.load(tmp_path / "v1.npz")
    assert loaded.space_ == space and loaded.names_ == names
    np.testing.assert_array_equal(loaded.rollout().q, model.rollout().q)


def test_version1_trajectory_file_loads_in_joint_space(tmp_path):
    t = np.arange(5) * 0.1
    q = np.column_stack([t, t, t])
    save_npz_atomic(tmp_path / "v1.npz", TRAJECTORY_FORMAT, 1, {"t": t, "q": q, "qd": q, "qdd": q})
    loaded = Trajectory.load(tmp_path / "v1.npz")
    assert loaded.space == "joint" and loaded.names == ("dof0", "dof1", "dof2")     # it stored no names
    np.testing.assert_array_equal(loaded.q, q)


def test_trajectory_space_and_names_are_checked():
    t, q = np.arange(3) * 0.1, np.zeros((3, 2))
    assert Trajectory(t, q, q, q).names == ("dof0", "dof1") and Trajectory(t, q, q, q).space == "joint"
    assert Trajectory(t, q, q, q, space="task").names == ("x", "y")
    with pytest.raises(InvalidInputError, match="space must be 'joint' or 'task'"):
        Trajectory(t, q, q, q, space="cartesian")
    with pytest.raises(InvalidInputError, match="got 3 DOF names for 2 DOF"):
        Trajectory(t, q, q, q, names=("a", "b", "c"))


def test_fit_reports_progress_per_dof_without_changing_the_result(small_demos):
    calls = []
    with_progress = GMMDMP(n_components=3).fit(small_demos,
                                               progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 2), (2, 2)]
    plain = GMMDMP(n_components=3).fit(small_demos)
    for a, b in zip(with_progress.means_, plain.means_, strict=True):
        np.testing.assert_array_equal(a, b)
    lwr_calls = []
    LWRDMP(n_basis=10).fit(small_demos, progress=lambda done, total: lwr_calls.append((done, total)))
    assert lwr_calls == [(2, 2)]


def test_a_dof_whose_excursion_does_not_scale_with_its_amplitude_gets_unit_scaling():
    """Issue 11 (amplitude_consistency): three demos bulge out by the same 1.0 on the way, but
    end 0.3, 0.45 and 0.6 from their start. Dividing by the amplitude would make their forcing
    targets disagree 2x, so the DOF is unit-scaled; when the bulge scales with the amplitude the
    paper's scaling stays; amplitude_consistency=0 turns the rule off."""
    t = np.linspace(0.0, 1.0, 201)
    bump = np.sin(np.pi * t)
    ramp = 3 * t**2 - 2 * t**3
    same_bulge = [np.column_stack([bump + a * ramp]) for a in (0.3, 0.45, 0.6)]
    scaled_bulge = [np.column_stack([a * (bump / 0.3 + ramp)]) for a in (0.3, 0.45, 0.6)]
    demos = DemoSet([t] * 3, same_bulge)
    assert GMMDMP(n_components=2).fit(demos).unit_scaling_.tolist() == [True]
    assert GMMDMP(n_components=2, amplitude_consistency=0.0).fit(demos).unit_scaling_.tolist() == [False]
    assert GMMDMP(n_components=2).fit(DemoSet([t] * 3, scaled_bulge)).unit_scaling_.tolist() == [False]
    assert GMMDMP(n_components=2).fit(DemoSet([t], same_bulge[:1])).unit_scaling_.tolist() == [False]
    with pytest.raises(InvalidInputError, match="amplitude_consistency"):
        GMMDMP(amplitude_consistency=-1.0).fit(demos)
