"""DemoSet: construction, Baxter CSV and LASA readers, files (with their space), derivative estimation."""

from __future__ import annotations

import os

import numpy as np
import pytest

from dmp_pipeline import DemoSet, InvalidInputError, Trajectory
from dmp_pipeline.demos import DEMOSET_FORMAT, MIN_WINDOW_FRACTION
from dmp_pipeline.npz_format import save_npz_atomic
from envs.robot import ARM_JOINT_SHORT_NAMES

BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
LEFT_ARM = [f"left_{j}" for j in ARM_JOINT_SHORT_NAMES]


def test_baxter_short_joint_names_live_in_the_robot_package():
    assert ARM_JOINT_SHORT_NAMES == BAXTER_JOINTS


# --------------------------------------------------------------------------- from_arrays
def test_from_arrays_with_dt_and_different_lengths():
    rng = np.random.default_rng(0)
    q1, q2, q3 = (rng.normal(size=(n, 3)) for n in (20, 35, 50))
    demos = DemoSet.from_arrays([q1, q2, q3], dt=0.01)
    assert demos.n_demos == len(demos) == 3
    assert demos.n_dof == 3
    assert demos.names == ("dof0", "dof1", "dof2")
    np.testing.assert_allclose(demos.durations, [0.19, 0.34, 0.49])
    np.testing.assert_allclose(demos.times[1], np.arange(35) * 0.01)
    np.testing.assert_array_equal(demos.positions[2], q3)
    np.testing.assert_array_equal(demos.starts, [q1[0], q2[0], q3[0]])
    np.testing.assert_array_equal(demos.goals, [q1[-1], q2[-1], q3[-1]])


def test_from_arrays_with_times_keeps_them():
    t1 = 2.0 + np.linspace(0.0, 1.0, 30)
    t2 = np.linspace(0.0, 1.5, 40)
    q1, q2 = np.zeros((30, 2)), np.ones((40, 2))
    demos = DemoSet.from_arrays([q1, q2], times=[t1, t2], names=["a", "b"])
    np.testing.assert_array_equal(demos.times[0], t1)
    np.testing.assert_allclose(demos.durations, [1.0, 1.5])
    assert demos.names == ("a", "b")


def test_from_arrays_accepts_1d_single_dof_and_single_2d_array():
    one_dof = DemoSet.from_arrays([np.linspace(0, 1, 20)], dt=0.1)
    assert one_dof.n_dof == 1 and one_dof.positions[0].shape == (20, 1)
    single = DemoSet.from_arrays(np.zeros((25, 4)), dt=0.1)
    assert single.n_demos == 1 and single.n_dof == 4


def test_accessors_return_copies():
    demos = DemoSet.from_arrays([np.zeros((20, 2))], dt=0.1)
    demos.positions[0][:] = 5.0
    demos.times[0][:] = -1.0
    assert np.all(demos.positions[0] == 0.0)
    assert demos.times[0][0] == 0.0


def test_equality():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(30, 2))
    a = DemoSet.from_arrays([q], dt=0.01)
    assert a == DemoSet.from_arrays([q.copy()], dt=0.01)
    assert a != DemoSet.from_arrays([q + 1e-12], dt=0.01)
    assert a != DemoSet.from_arrays([q], dt=0.02)
    assert a != DemoSet.from_arrays([q], dt=0.01, names=["x", "y"])
    assert a != DemoSet.from_arrays([q], dt=0.01, savgol_window=13)
    assert a != DemoSet.from_arrays([q, q], dt=0.01)
    assert a != DemoSet.from_arrays([q], dt=0.01, space="task", names=a.names)


# --------------------------------------------------------------------------- space and DOF names
def test_space_defaults_and_validation():
    q = np.zeros((20, 3))
    assert DemoSet.from_arrays([q], dt=0.1).space == "joint"
    task = DemoSet.from_arrays([q], dt=0.1, space="task")
    assert task.space == "task" and task.names == ("x", "y", "z")       # the default task-space names
    assert DemoSet.from_arrays([q[:, :2]], dt=0.1, space="task").names == ("x", "y")
    assert DemoSet.from_arrays([np.zeros((20, 4))], dt=0.1, space="task").names == ("dof0", "dof1", "dof2", "dof3")
    # names x, y, z do not make a set task-space: only the space does
    assert DemoSet.from_arrays([q], dt=0.1, names=("x", "y", "z")).space == "joint"
    for bad in ("Task", "cartesian", None, 1):
        with pytest.raises(InvalidInputError, match="space must be 'joint' or 'task'"):
            DemoSet.from_arrays([q], dt=0.1, space=bad)


def test_subset_and_kinematics_keep_names_and_space():
    rng = np.random.default_rng(5)
    demos = DemoSet.from_arrays([rng.normal(size=(30, 3))], dt=0.01, space="task")
    assert demos.subset(["y"]).space == "task" and demos.subset(["y"]).names == ("y",)
    (kin,) = demos.kinematics()
    assert kin.space == "task" and kin.names == ("x", "y", "z")


def test_task_space_set_round_trips_its_space(tmp_path):
    rng = np.random.default_rng(6)
    demos = DemoSet.from_arrays([rng.normal(size=(30, 3))], dt=0.01, names=("a", "b", "c"), space="task")
    demos.save(tmp_path / "demos.npz")
    with np.load(tmp_path / "demos.npz") as data:
        assert int(data["version"]) == 2 and str(data["space"]) == "task"
    loaded = DemoSet.load(tmp_path / "demos.npz")
    assert loaded == demos and loaded.space == "task" and loaded.names == ("a", "b", "c")


def save_version1(path, names, n_dof: int) -> None:
    """A DemoSet file as version 1 wrote it: no ``space`` field."""
    t = np.arange(20) * 0.1
    save_npz_atomic(path, DEMOSET_FORMAT, 1, {
        "n_demos": np.array(1, dtype=np.int64), "names": np.array(names, dtype=str),
        "savgol": np.array([11, 3], dtype=np.int64), "t_0": t,
        "q_0": np.column_stack([np.sin(t + k) for k in range(n_dof)])})


@pytest.mark.parametrize("names, space", [
    (("x", "y", "z"), "task"),                  # the drawing demonstrations
    (("x", "y"), "task"),                       # LASA handwriting
    (tuple(f"left_{j}" for j in BAXTER_JOINTS), "joint"),
    (("y", "x", "z"), "joint"),                 # only exactly x, y, z or x, y
    (("x", "y", "z", "w"), "joint"),
    (("dof0", "dof1", "dof2"), "joint"),
])
def test_version1_files_load_by_the_documented_rule(tmp_path, names, space):
    path = tmp_path / "v1.npz"
    save_version1(path, names, len(names))
    loaded = DemoSet.load(path)
    assert loaded.space == space and loaded.names == names
    loaded.save(path)                                             # rewritten as version 2
    with np.load(path) as data:
        assert int(data["version"]) == 2
    assert DemoSet.load(path) == loaded


def test_version2_file_without_space_is_corrupted(tmp_path):
    path = tmp_path / "v2.npz"
    save_version1(path, ("x", "y"), 2)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in ("format", "version")}
    save_npz_atomic(path, DEMOSET_FORMAT, 2, arrays)
    with pytest.raises(InvalidInputError, match="field 'space' is missing"):
        DemoSet.load(path)
    arrays["space"] = np.array("cartesian")
    save_npz_atomic(path, DEMOSET_FORMAT, 2, arrays)
    with pytest.raises(InvalidInputError, match="corrupted demonstration file .*space must be"):
        DemoSet.load(path)


def test_subset_by_index_and_name():
    rng = np.random.default_rng(2)
    demos = DemoSet.from_arrays([rng.normal(size=(20, 3))], dt=0.1, names=["a", "b", "c"])
    sub = demos.subset(["c", 0])
    assert sub.names == ("c", "a")
    np.testing.assert_array_equal(sub.positions[0], demos.positions[0][:, [2, 0]])


# --------------------------------------------------------------------------- files
def test_save_load_round_trip(tmp_path, synthetic7):
    path = tmp_path / "demos.npz"
    synthetic7.save(path)
    loaded = DemoSet.load(path)
    assert loaded == synthetic7
    for a, b in zip(loaded.positions, synthetic7.positions, strict=True):
        np.testing.assert_array_equal(a, b)
    assert loaded.names == synthetic7.names
    assert os.listdir(tmp_path) == ["demos.npz"]          # no temporary file left behind


def test_save_load_round_trip_non_default_filter_and_irregular_times(tmp_path):
    rng = np.random.default_rng(3)
    times = [np.cumsum(rng.uniform(0.005, 0.015, 40)), np.cumsum(rng.uniform(0.005, 0.015, 31))]
    demos = DemoSet.from_arrays([rng.normal(size=(40, 2)), rng.normal(size=(31, 2))],
                                times=times, names=["left_s0", "left_e1"],
                                savgol_window=15, savgol_order=4)
    path = tmp_path / "irregular"                         # used as given, no suffix appended
    demos.save(path)
    assert os.listdir(tmp_path) == ["irregular"]
    loaded = DemoSet.load(path)
    assert loaded == demos
    assert (loaded.savgol_window, loaded.savgol_order) == (15, 4)


def test_save_over_existing_file_replaces_it(tmp_path):
    path = tmp_path / "demos.npz"
    first = DemoSet.from_arrays([np.zeros((20, 2))], dt=0.1)
    second = DemoSet.from_arrays([np.ones((30, 3))], dt=0.05)
    first.save(path)
    second.save(path)
    assert DemoSet.load(path) == second
    assert os.listdir(tmp_path) == ["demos.npz"]


def test_failed_save_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "demos.npz"
    old = DemoSet.from_arrays([np.zeros((20, 2))], dt=0.1)
    old.save(path)
    original_savez = np.savez

    def half_written_then_crash(handle, **arrays):
        original_savez(handle, **arrays)
        handle.truncate(50)                                # simulate a partial write ...
        raise OSError("disk full")                         # ... interrupted by an error

    monkeypatch.setattr(np, "savez", half_written_then_crash)
    with pytest.raises(InvalidInputError, match="disk full") as info:   # an OSError, named by the destination
        DemoSet.from_arrays([np.ones((30, 3))], dt=0.05).save(path)
    assert str(info.value) == f"cannot write {path}: disk full"
    monkeypatch.undo()
    assert os.listdir(tmp_path) == ["demos.npz"]
    assert DemoSet.load(path) == old


# --------------------------------------------------------------------------- Baxter joint_recorder CSV
def test_from_csv_default_left_arm_all_joints(write_recorder_csv, recorder_rows):
    data = recorder_rows()
    demos = DemoSet.from_csv(write_recorder_csv(data=data), LEFT_ARM)
    assert demos.names == tuple(f"left_{j}" for j in BAXTER_JOINTS) and demos.space == "joint"
    np.testing.assert_allclose(demos.positions[0], data[:, 1:8], atol=1e-11)
    np.testing.assert_allclose(demos.times[0], data[:, 0], atol=1e-12)


def test_from_csv_right_arm_joint_subset(write_recorder_csv, recorder_rows, recorder_header):
    data = recorder_rows()
    demos = DemoSet.from_csv(str(write_recorder_csv(data=data)), ["right_s0", "right_e1"])
    assert demos.names == ("right_s0", "right_e1")
    s0 = recorder_header.index("right_s0")
    e1 = recorder_header.index("right_e1")
    assert (s0, e1) == (9, 12)
    np.testing.assert_allclose(demos.positions[0], data[:, [s0, e1]], atol=1e-11)


def test_from_csv_full_column_names_and_several_files(write_recorder_csv, recorder_rows,
                                                       recorder_header):
    first = recorder_rows(40)
    second = recorder_rows(55, offset=3.0)
    paths = [write_recorder_csv("a.csv", first), write_recorder_csv("b.csv", second)]
    demos = DemoSet.from_csv(paths, ["left_w2", "right_gripper", "left_e0"])
    assert demos.n_demos == 2
    assert demos.names == ("left_w2", "right_gripper", "left_e0")
    columns = [recorder_header.index(c) for c in demos.names]
    np.testing.assert_allclose(demos.positions[1], second[:, columns], atol=1e-11)
    np.testing.assert_allclose(demos.durations, [0.39, 0.54], atol=1e-9)


def test_from_csv_tolerates_spaces_and_blank_lines(write_recorder_csv, recorder_rows,
                                                   recorder_header):
    data = recorder_rows(30)
    header = [f" {name} " for name in recorder_header]
    path = write_recorder_csv(data=data, header=header, extra_lines=["", ""])
    demos = DemoSet.from_csv(path, ["left_s1"])
    np.testing.assert_allclose(demos.positions[0][:, 0], data[:, 2], atol=1e-11)


# --------------------------------------------------------------------------- LASA
def test_from_lasa_sine(lasa_sine):
    assert lasa_sine.n_demos == 7
    assert lasa_sine.n_dof == 2
    assert lasa_sine.names == ("x", "y") and lasa_sine.space == "task"
    assert all(q.shape == (1000, 2) for q in lasa_sine.positions)
    # all demonstrations end at the origin of the LASA frame (the attractor)
    np.testing.assert_allclose(lasa_sine.goals, 0.0, atol=1.0)


def test_from_lasa_subset_and_scale(lasa_sine):
    two = DemoSet.from_lasa("Sine", demos=[0, 3], scale=1e-3)
    assert two.n_demos == 2
    np.testing.assert_allclose(two.positions[1], lasa_sine.positions[3] * 1e-3)


# --------------------------------------------------------------------------- derivative estimation
def noisy_sine(noise: float, seed: int = 0, dt: float = 0.01, duration: float = 2.0):
    omega = np.pi
    t = np.arange(0.0, duration + dt / 2, dt)
    q = np.sin(omega * t) + noise * np.random.default_rng(seed).standard_normal(t.size)
    return t, q, omega * np.cos(omega * t), -omega**2 * np.sin(omega * t)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.mark.parametrize("window", [11, 21])
def test_savgol_derivatives_of_noisy_sine_beat_finite_differences(window):
    dt = 0.01
    t, q, velocity, acceleration = noisy_sine(1e-3, dt=dt)
    demos = DemoSet.from_arrays([q], dt=dt, savgol_window=window)
    (kin,) = demos.kinematics()
    assert isinstance(kin, Trajectory)
    np.testing.assert_array_equal(kin.q[:, 0], q)
    vel_error = rms(kin.qd[:, 0] - velocity)
    acc_error = rms(kin.qdd[:, 0] - acceleration)
    fd_vel_error = rms(np.gradient(q, dt) - velocity)
    fd_acc_error = rms(np.gradient(np.gradient(q, dt), dt) - acceleration)
    # measured (window 11 / 21): vel 0.026 / 0.0094 vs FD 0.073; acc 0.80 / 0.20 vs FD 6.4
    assert vel_error < 0.5 * fd_vel_error
    assert acc_error < 0.2 * fd_acc_error
    assert vel_error < 0.05 * np.pi * (0.4 if window == 21 else 1.0)     # < 1.6 % / 0.6 % of peak
    assert acc_error < 0.15 * np.pi**2 * (0.4 if window == 21 else 1.0)  # < 15 % / 6 % of peak


def test_savgol_derivatives_exact_for_a_cubic():
    t = np.linspace(0.0, 1.0, 101)
    q = np.column_stack([1 + 2 * t - 3 * t**2 + 0.5 * t**3, t**2])
    (kin,) = DemoSet.from_arrays([q], times=[t], savgol_window=11).kinematics()
    np.testing.assert_allclose(kin.qd[:, 0], 2 - 6 * t + 1.5 * t**2, atol=1e-9)
    np.testing.assert_allclose(kin.qdd[:, 0], -6 + 3 * t, atol=1e-7)
    np.testing.assert_allclose(kin.qdd[:, 1], 2.0, atol=1e-7)


def test_non_uniform_times_are_resampled_onto_a_uniform_grid():
    rng = np.random.default_rng(4)
    steps = rng.uniform(0.005, 0.015, 199)
    t = 1.5 + np.concatenate([[0.0], np.cumsum(steps)])          # jittered, not starting at 0
    omega = 2.0
    q = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    (kin,) = DemoSet.from_arrays([q], times=[t], savgol_window=21).kinematics()
    assert kin.t.size == t.size
    grid = np.linspace(t[0], t[-1], t.size)
    np.testing.assert_allclose(kin.t, grid - t[0], atol=1e-12)
    assert kin.t[0] == 0.0
    np.testing.assert_allclose(np.diff(kin.t), np.diff(kin.t)[0], rtol=1e-9)
    np.testing.assert_allclose(kin.q[:, 0], np.interp(grid, t, q[:, 0]), atol=1e-12)
    # derivatives of the resampled signal still follow the analytic ones
    np.testing.assert_allclose(kin.qd[:, 0], omega * np.cos(omega * grid), atol=5e-3)
    np.testing.assert_allclose(kin.qdd[:, 1], -omega**2 * np.cos(omega * grid), atol=0.1)


def test_nearly_uniform_times_are_not_resampled():
    t = np.arange(100) * 0.01
    t[1:-1] += 1e-6                                               # 0.01 % jitter < 0.1 % tolerance
    q = np.sin(t)[:, None]
    (kin,) = DemoSet.from_arrays([q], times=[t], savgol_window=11).kinematics()
    np.testing.assert_array_equal(kin.q, q)
    np.testing.assert_array_equal(kin.t, t - t[0])


# ------------------------------------------------------------------ the default: a GCV Savitzky-Golay window
def test_savgol_hat_trace_equals_the_trace_of_the_explicit_hat_matrix():
    """The closed-form trace (leverages of the polynomial fit) against the filter applied to
    every unit vector, for windows from the smallest to the whole demo and orders 2-4."""
    from scipy.signal import savgol_filter

    from dmp_pipeline.demos import savgol_hat_trace

    n = 41
    for order in (2, 3, 4):
        for window in (order + 1 + (order + 1) % 2 * 0 + (order % 2 == 0), 9, 21, 41):
            if window <= order or window % 2 == 0:
                continue
            hat = np.column_stack([savgol_filter(np.eye(n)[:, i], window, order, mode="interp") for i in range(n)])
            assert savgol_hat_trace(n, window, order) == pytest.approx(np.trace(hat), rel=1e-10)


@pytest.mark.parametrize(("noise", "rate"), [(1e-4, 100.0), (1e-3, 100.0), (1e-2, 100.0), (1e-3, 1000.0)])
def test_default_smoothing_is_chosen_from_the_data(noise, rate):
    """Sines with known white noise at two sampling rates, 10 noise seeds: the default (a
    Savitzky-Golay window chosen by modified GCV) estimates the noise level within 15 %, and its
    accelerations (which drive the forcing targets of eq. 5) are at the median within 1.3x of
    the best fixed window's (an oracle that knows the true acceleration), and within 2x for at
    least 9 of the 10 seeds (GCV now and then undersmooths a short noisy demo: for 201 samples
    at 1 % noise one seed in 20 gets 3.9x); they beat the 11-sample window we used to ship at
    the median, and its velocities too."""
    from scipy.signal import savgol_filter

    dt = 1.0 / rate
    ratios, noise_estimates, versus_old, velocity_old = [], [], [], []
    for seed in range(10):
        t, q, velocity, acceleration = noisy_sine(noise, seed=seed, dt=dt)
        demos = DemoSet([t], [q], min_window_fraction=0.0)      # GCV alone (the floor: the next test)
        report = demos.smoothing_report()
        assert report["method"] == "savgol-gcv" and report["window"].shape == (1, 1)
        assert report["window_s"][0, 0] == pytest.approx(report["window"][0, 0] * dt)
        noise_estimates.append(report["noise_std"][0, 0] / noise)
        (kin,) = demos.kinematics()
        inner = slice(len(t) // 20, -len(t) // 20)                                # boundaries apart
        error = rms((kin.qdd[:, 0] - acceleration)[inner])
        oracle = min(rms((savgol_filter(q, w, 3, deriv=2, delta=dt) - acceleration)[inner])
                     for w in np.unique(np.geomspace(5, len(t) // 2, 80).astype(int) // 2 * 2 + 1))
        ratios.append(error / oracle)
        (fixed,) = DemoSet.from_arrays([q], dt=dt, savgol_window=11).kinematics()
        versus_old.append(error / rms((fixed.qdd[:, 0] - acceleration)[inner]))
        velocity_old.append(rms((kin.qd[:, 0] - velocity)[inner]) / rms((fixed.qd[:, 0] - velocity)[inner]))
        assert 0 < rms(kin.q[:, 0] - q) < 1.2 * noise                           # positions smoothed
    assert 0.85 < min(noise_estimates) and max(noise_estimates) < 1.15
    assert np.median(ratios) < 1.3 and sorted(ratios)[-2] < 2.0
    assert np.median(versus_old) < 1.0 and np.median(velocity_old) < 1.0


def test_more_noise_gets_a_wider_window_and_clean_data_the_floor():
    """GCV alone (min_window_fraction=0) gives clean data the narrowest window and widens it with
    the noise; the default floor, 7 % of the samples (14.07 of 201, rounded up to the odd 15),
    is the least any demo gets."""
    assert MIN_WINDOW_FRACTION == 0.07
    def window(noise: float, **kwargs) -> int:
        demos = DemoSet([noisy_sine(noise, dt=0.01)[0]], [noisy_sine(noise, dt=0.01)[1]], **kwargs)
        return int(demos.smoothing_report()["window"][0, 0])

    alone = [window(noise, min_window_fraction=0.0) for noise in (0.0, 1e-4, 1e-3, 1e-2)]
    assert alone[0] == 5 and alone == sorted(alone) and alone[-1] > alone[1]
    floored = [window(noise) for noise in (0.0, 1e-4, 1e-3, 1e-2)]
    assert floored == [max(15, w) for w in alone]
    assert window(0.0, min_window_fraction=0.2) == 41
    with pytest.raises(InvalidInputError, match="min_window_fraction"):
        DemoSet([np.arange(10.0)], [np.arange(10.0)], min_window_fraction=1.5)


def test_windows_are_chosen_per_demo_and_dof():
    t, clean, _, _ = noisy_sine(0.0)
    _, noisy, _, _ = noisy_sine(1e-2, seed=1)
    report = DemoSet([t, t], [np.column_stack([clean, noisy]), np.column_stack([noisy, clean])],
                     min_window_fraction=0.0).smoothing_report()
    assert report["window"].shape == (2, 2)
    assert report["window"][0, 0] < report["window"][0, 1] and report["window"][1, 1] < report["window"][1, 0]


@pytest.mark.parametrize(("noise", "rate"), [(1e-3, 100.0), (1e-2, 100.0), (1e-3, 1000.0)])
def test_spline_smoothing_is_chosen_from_the_data(noise, rate):
    """The opt-in GCV smoothing spline: its residual estimates the noise level, and its
    derivatives beat the 11-sample Savitzky-Golay window at any rate."""
    dt = 1.0 / rate
    t, q, velocity, acceleration = noisy_sine(noise, dt=dt)
    demos = DemoSet.from_arrays([q], dt=dt, savgol_window=None)
    report = demos.smoothing_report()
    assert report["method"] == "spline-gcv" and report["residual_rms"].shape == (1, 1)
    assert 0.7 * noise < report["residual_rms"][0, 0] < 1.2 * noise      # the noise, within 30 %
    (kin,) = demos.kinematics()
    (fixed,) = DemoSet.from_arrays([q], dt=dt, savgol_window=11).kinematics()
    inner = slice(len(t) // 20, -len(t) // 20)                              # boundaries apart
    assert rms((kin.qdd[:, 0] - acceleration)[inner]) < rms((fixed.qdd[:, 0] - acceleration)[inner])
    assert rms((kin.qd[:, 0] - velocity)[inner]) < rms((fixed.qd[:, 0] - velocity)[inner])
    assert 0 < rms(kin.q[:, 0] - q) < 1.2 * noise                              # positions smoothed


def test_smoothing_can_be_fixed_and_round_trips_through_files(tmp_path):
    t, q, _, _ = noisy_sine(1e-3, dt=0.01)
    light = DemoSet.from_arrays([q], dt=0.01, savgol_window=None, smoothing=1e-12).smoothing_report()
    heavy = DemoSet.from_arrays([q], dt=0.01, savgol_window=None, smoothing=1e-3).smoothing_report()
    assert light["method"] == "spline" and light["lam"][0, 0] == 1e-12
    assert light["residual_rms"][0, 0] < heavy["residual_rms"][0, 0]
    for demos in (DemoSet([t], [q], min_window_fraction=0.2),
                  DemoSet.from_arrays([q], dt=0.01, savgol_window=None, smoothing=1e-6),
                  DemoSet.from_arrays([q], dt=0.01, savgol_window=None), DemoSet.from_arrays([q], dt=0.01),
                  DemoSet.from_arrays([q], dt=0.01, savgol_window=11)):
        demos.save(tmp_path / "d.npz")
        loaded = DemoSet.load(tmp_path / "d.npz")
        assert loaded == demos and loaded.smoothing_report()["method"] == demos.smoothing_report()["method"]
    with pytest.raises(InvalidInputError, match="smoothing"):
        DemoSet.from_arrays([q], dt=0.01, smoothing=-1.0)
    with pytest.raises(InvalidInputError, match="smoothing spline needs"):
        DemoSet.from_arrays([q[:4]], dt=0.01, savgol_window=None)


def test_a_fitted_model_reports_and_saves_the_smoothing(tmp_path):
    from dmp_pipeline import GMMDMP

    t, q, _, _ = noisy_sine(2e-3, dt=0.01)
    model = GMMDMP(max_components=3).fit(DemoSet.from_arrays([q, q[::-1]], dt=0.01, savgol_window=None))
    assert model.smoothing_["method"] == "spline-gcv" and model.smoothing_["residual_rms"].shape == (2, 1)
    model.save(tmp_path / "m.npz")
    loaded = GMMDMP.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(loaded.smoothing_["residual_rms"], model.smoothing_["residual_rms"])


# ------------------------------------------------------------------ demonstrations that disagree
def test_demonstrations_that_disagree_are_warned_about():
    from dmp_pipeline import GMMDMP
    from dmp_pipeline.errors import DemonstrationWarning

    _, q, _, _ = noisy_sine(1e-3)
    ramp = np.linspace(0.0, 1.0, q.size)
    agree = DemoSet.from_arrays([np.column_stack([ramp, q]), np.column_stack([1.1 * ramp, q])], dt=0.01)
    assert agree.disagreements() == []
    opposite = DemoSet.from_arrays([np.column_stack([ramp, q]), np.column_stack([-ramp, q]),
                                    np.column_stack([ramp, q])], dt=0.01)
    (message,) = opposite.disagreements()
    assert message.startswith("DOF dof0: demonstration(s) 1 move it the opposite way")
    slow = DemoSet([np.arange(q.size) * 0.01, np.arange(q.size) * 0.03], [q, q])
    (message,) = slow.disagreements()
    assert "durations range from 2 to 6 s (x3)" in message
    with pytest.warns(DemonstrationWarning, match="opposite way"):
        GMMDMP(n_components=2).fit(opposite)
    # a DOF that barely moves (net displacement at the noise level) is not judged
    still = DemoSet.from_arrays([np.column_stack([ramp, 1e-4 * np.sign(k - 0.5) + 1e-4 *
                                                  np.random.default_rng(k).standard_normal(q.size)])
                                 for k in (0, 1)], dt=0.01)
    assert still.disagreements() == []


def test_model_files_from_before_the_gcv_window_still_load(tmp_path):
    """A model file whose smoothing_window is one int (written before issue 11) loads; the window
    is broadcast to (n_demos, n_dof) and the missing window_s / noise_std read as NaN."""
    from dmp_pipeline import GMMDMP
    from dmp_pipeline.npz_format import load_npz_checked, save_npz_atomic

    _, q, _, _ = noisy_sine(1e-3)
    model = GMMDMP(n_components=2).fit(DemoSet.from_arrays([q, 1.1 * q], dt=0.01, savgol_window=11))
    model.save(tmp_path / "new.npz")
    arrays = load_npz_checked(tmp_path / "new.npz", "baxter-lfd/dmp-model", 99)
    old = {k: v for k, v in arrays.items() if k not in ("smoothing_window_s", "smoothing_noise_std", "format",
                                                          "version")}
    old["smoothing_window"] = np.array(11)
    save_npz_atomic(tmp_path / "old.npz", str(arrays["format"]), int(arrays["version"]), old)
    loaded = GMMDMP.load(tmp_path / "old.npz").smoothing_
    np.testing.assert_array_equal(loaded["window"], np.full((2, 1), 11))
    assert np.all(np.isnan(loaded["window_s"])) and np.all(np.isnan(loaded["noise_std"]))
    np.testing.assert_array_equal(GMMDMP.load(tmp_path / "new.npz").smoothing_["window_s"],
                                  model.smoothing_["window_s"])
