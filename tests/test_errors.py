"""Every bad input raises InvalidInputError (a ValueError) with a message naming the problem."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from dmp_pipeline import GMMDMP, LWRDMP, DemoSet, DMPParameters, InvalidInputError, NotFittedError, gmm
from dmp_pipeline.models import DMPModel
from dmp_pipeline.synthetic import synthetic_demos
from envs.robot import ARM_JOINT_SHORT_NAMES

LEFT_ARM = [f"left_{j}" for j in ARM_JOINT_SHORT_NAMES]
RIGHT_ARM = [f"right_{j}" for j in ARM_JOINT_SHORT_NAMES]

T20 = np.arange(20) * 0.01
Q20 = np.column_stack([np.sin(T20), np.cos(T20)])


def test_exception_hierarchy():
    assert issubclass(InvalidInputError, ValueError)
    assert issubclass(NotFittedError, InvalidInputError)


# --------------------------------------------------------------------------- DemoSet construction
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_positions(bad):
    q = Q20.copy()
    q[7, 1] = bad
    with pytest.raises(InvalidInputError, match=r"demo 1: positions contain NaN or inf"):
        DemoSet.from_arrays([Q20, q], dt=0.01)


def test_non_finite_times():
    t = T20.copy()
    t[3] = np.nan
    with pytest.raises(InvalidInputError, match=r"demo 0: times contain NaN or inf"):
        DemoSet.from_arrays([Q20], times=[t])


@pytest.mark.parametrize("positions", [np.zeros((20, 2, 2)), np.zeros((20, 0)), np.zeros(())],
                         ids=["3d", "no_dof", "scalar"])
def test_wrong_position_shapes(positions):
    with pytest.raises(InvalidInputError, match=r"positions must have shape \(T, n_dof\)"):
        DemoSet.from_arrays([Q20, positions], times=[T20, T20])


@pytest.mark.parametrize("times", [T20[:-1], np.zeros((20, 1)), np.arange(21) * 0.01],
                         ids=["short", "2d", "long"])
def test_times_of_wrong_shape(times):
    with pytest.raises(InvalidInputError, match=r"times must have shape \(20,\)"):
        DemoSet.from_arrays([Q20], times=[times])


def test_non_numeric_samples():
    with pytest.raises(InvalidInputError, match="not numeric"):
        DemoSet.from_arrays([[["a", "b"]] * 20], dt=0.1)


def test_demo_shorter_than_savgol_window():
    with pytest.raises(InvalidInputError, match=r"demo 1 has 10 samples, fewer than .*savgol_window=11"):
        DemoSet.from_arrays([Q20, Q20[:10]], dt=0.01, savgol_window=11)
    with pytest.raises(InvalidInputError, match=r"demo 1 has 4 samples, fewer than the 5 the smoothing spline"):
        DemoSet.from_arrays([Q20, Q20[:4]], dt=0.01, savgol_window=None)
    with pytest.raises(InvalidInputError, match="savgol_window=21"):
        DemoSet.from_arrays([Q20], dt=0.01, savgol_window=21)


def test_mismatched_dof_counts():
    with pytest.raises(InvalidInputError, match=r"demo 1 has 3 DOF but demo 0 has 2"):
        DemoSet.from_arrays([Q20, np.zeros((20, 3))], dt=0.01)


@pytest.mark.parametrize("times", [
    np.concatenate([T20[:5], T20[4:19]]),          # repeated sample time
    T20[::-1].copy(),                              # decreasing
], ids=["repeated", "decreasing"])
def test_non_increasing_times(times):
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        DemoSet.from_arrays([Q20], times=[times])


def test_empty_set():
    with pytest.raises(InvalidInputError, match="empty demonstration set"):
        DemoSet.from_arrays([], dt=0.01)
    with pytest.raises(InvalidInputError, match="empty demonstration set"):
        DemoSet([], [])


def test_dt_and_times_arguments():
    with pytest.raises(InvalidInputError, match="exactly one of dt"):
        DemoSet.from_arrays([Q20])
    with pytest.raises(InvalidInputError, match="exactly one of dt"):
        DemoSet.from_arrays([Q20], dt=0.01, times=[T20])
    for dt in (0.0, -0.01, np.nan, np.inf):
        with pytest.raises(InvalidInputError, match="dt must be a positive number"):
            DemoSet.from_arrays([Q20], dt=dt)


def test_times_count_and_names_count():
    with pytest.raises(InvalidInputError, match="got 1 time arrays for 2 demonstrations"):
        DemoSet([T20], [Q20, Q20])
    with pytest.raises(InvalidInputError, match="got 3 DOF names for 2 DOF"):
        DemoSet.from_arrays([Q20], dt=0.01, names=["a", "b", "c"])


@pytest.mark.parametrize("window,order,message", [
    (10, 3, "savgol_window must be odd"),
    (3, 3, "larger than savgol_order=3"),
    (11, 1, "savgol_order must be >= 2"),
    (11.0, 3, "savgol_window must be an int"),
    (11, "3", "savgol_order must be an int"),
])
def test_bad_savgol_settings(window, order, message):
    with pytest.raises(InvalidInputError, match=message):
        DemoSet.from_arrays([Q20], dt=0.01, savgol_window=window, savgol_order=order)


def test_lasa_unknown_shape_and_index():
    with pytest.raises(InvalidInputError, match="unknown LASA shape 'Sinus'"):
        DemoSet.from_lasa("Sinus")
    with pytest.raises(InvalidInputError, match=r"LASA demo index 7 out of range 0\.\.6"):
        DemoSet.from_lasa("Sine", demos=[0, 7])


def test_synthetic_demos_arguments():
    with pytest.raises(InvalidInputError, match="n_samples >= 20"):
        synthetic_demos(2, 2, 10)


# --------------------------------------------------------------------------- CSV files
def test_csv_missing_column(write_recorder_csv, recorder_header, recorder_rows):
    header = [name for name in recorder_header if name != "left_e1"]
    data = np.delete(recorder_rows(), recorder_header.index("left_e1"), axis=1)
    path = write_recorder_csv(header=header, data=data)
    with pytest.raises(InvalidInputError, match=r"column\(s\) left_e1 not in the CSV header"):
        DemoSet.from_csv(path, LEFT_ARM)
    # the right arm is complete, so it still loads
    assert DemoSet.from_csv(path, RIGHT_ARM).n_dof == 7


def test_csv_missing_time_column(write_recorder_csv, recorder_header):
    header = ["stamp"] + recorder_header[1:]
    with pytest.raises(InvalidInputError, match="no 'time' column"):
        DemoSet.from_csv(write_recorder_csv(header=header), LEFT_ARM)


def test_csv_missing_file(tmp_path):
    with pytest.raises(InvalidInputError, match="no such file"):
        DemoSet.from_csv(tmp_path / "absent.csv", LEFT_ARM)


def test_csv_missing_file_among_several(write_recorder_csv, tmp_path):
    good = write_recorder_csv()
    with pytest.raises(InvalidInputError, match=r"absent\.csv: no such file"):
        DemoSet.from_csv([good, tmp_path / "absent.csv"], LEFT_ARM)


@pytest.mark.parametrize("line, reason", [
    ("0.5," + ",".join(["abc"] * 16), "left_s0 = 'abc' is not a number"),            # non-numeric
    ("0.5,0.1,0.2", "3 fields, the header has 17"),                                # too few fields
    ("0.5;" + ";".join(["0.1"] * 16), "1 field, the header has 17"),                 # wrong delimiter
    ("0.5," + ",".join(["0.1"] * 17), "18 fields, the header has 17"),               # too many fields
    ("x," + ",".join(["0.1"] * 16), "time = 'x' is not a number"),                   # text time
    ("0.5,0.1,," + ",".join(["0.1"] * 14), "left_s1 = '' is not a number"),          # empty cell
], ids=["non_numeric", "short_row", "wrong_delimiter", "long_row", "text_time", "empty_cell"])
def test_csv_malformed_row(write_recorder_csv, line, reason):
    """The message names the file and the 1-based line (header = line 1, 40 samples, the bad row
    is line 42), not Python's "list index out of range"."""
    path = write_recorder_csv(extra_lines=[line])
    with pytest.raises(InvalidInputError) as info:
        DemoSet.from_csv(path, LEFT_ARM)
    assert str(info.value) == f"{path}, line 42: malformed CSV row ({reason})"


def test_csv_bad_row_line_number_counts_blank_lines(write_recorder_csv, recorder_rows):
    path = write_recorder_csv(data=recorder_rows(3), extra_lines=["", "", "0.9,1,2"])
    with pytest.raises(InvalidInputError, match=r"recording\.csv, line 7: malformed CSV row \(3 fields"):
        DemoSet.from_csv(path, LEFT_ARM)


def test_csv_header_only_and_empty_file(write_recorder_csv, tmp_path):
    with pytest.raises(InvalidInputError, match="header but no samples"):
        DemoSet.from_csv(write_recorder_csv(data=np.zeros((0, 17))), LEFT_ARM)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(InvalidInputError, match="empty CSV file"):
        DemoSet.from_csv(empty, LEFT_ARM)


def test_csv_nan_sample_and_too_few_rows(write_recorder_csv, recorder_rows):
    """Errors found after parsing name the file (and the line), not "demo 0"."""
    data = recorder_rows()
    data[5, 3] = np.nan
    path = write_recorder_csv(data=data)
    with pytest.raises(InvalidInputError) as info:
        DemoSet.from_csv(path, LEFT_ARM)
    assert str(info.value) == f"{path}, line 7: left_e0 is 'nan' (NaN or inf)"
    short = write_recorder_csv("short.csv", data=recorder_rows(5))
    with pytest.raises(InvalidInputError) as info:
        DemoSet.from_csv(short, LEFT_ARM, savgol_window=11)
    assert str(info.value) == f"{short}: 5 samples, fewer than the filter window savgol_window=11"
    shorter = write_recorder_csv("shorter.csv", data=recorder_rows(4))
    with pytest.raises(InvalidInputError, match=r"shorter\.csv: 4 samples, fewer than the 5 the smoothing spline"):
        DemoSet.from_csv(shorter, LEFT_ARM, savgol_window=None)
    with pytest.raises(InvalidInputError, match=r"short\.csv: 5 samples, .*savgol_window=7"):
        DemoSet.from_csv([write_recorder_csv("ok.csv"), short], LEFT_ARM, savgol_window=7)


@pytest.mark.parametrize("row, earlier, message", [
    (6, 5, "time 0.05 s repeats line 7's (0.05 s)"),
    (6, 2, "time 0.02 s is before line 7's (0.05 s)"),
], ids=["duplicate", "decreasing"])
def test_csv_non_increasing_times_name_the_line(write_recorder_csv, recorder_rows, row, earlier, message):
    data = recorder_rows()
    data[row, 0] = data[earlier, 0]                     # sample `row` is on line row + 2
    path = write_recorder_csv(data=data)
    with pytest.raises(InvalidInputError) as info:
        DemoSet.from_csv(path, LEFT_ARM)
    assert str(info.value) == f"{path}, line {row + 2}: {message}; times must be strictly increasing"


def test_csv_directory_and_binary_file(tmp_path):
    with pytest.raises(InvalidInputError) as info:
        DemoSet.from_csv(tmp_path, LEFT_ARM)
    assert str(info.value) == f"{tmp_path}: is a directory, expected a CSV file"
    binary = tmp_path / "noise.csv"
    binary.write_bytes(b"time,left_s0\n" + bytes(range(128, 256)))
    with pytest.raises(InvalidInputError, match=r"noise\.csv: not a text CSV file \(invalid start byte"):
        DemoSet.from_csv(binary, ["left_s0"])


def test_csv_errors_are_one_line(write_recorder_csv, recorder_rows):
    data = recorder_rows()
    data[3, 0] = np.inf
    for path in (write_recorder_csv(data=data), write_recorder_csv("b.csv", extra_lines=["1,2"])):
        with pytest.raises(InvalidInputError) as info:
            DemoSet.from_csv(path, LEFT_ARM)
        assert str(path) in str(info.value) and "\n" not in str(info.value)
        assert "demo 0" not in str(info.value)


def test_csv_bad_arm_and_columns(write_recorder_csv):
    from cli import stages

    path = write_recorder_csv()
    with pytest.raises(InvalidInputError, match="arm must be 'left' or 'right'"):
        stages.capture("pour", None, source="csv", files=[str(path)], arm="middle")
    assert stages.capture("pour", None, source="csv", files=[str(path)], arm="right").names == tuple(RIGHT_ARM)
    with pytest.raises(InvalidInputError, match="at least one CSV column"):
        DemoSet.from_csv(path, [])
    with pytest.raises(InvalidInputError, match="got the string 'left_s0'"):
        DemoSet.from_csv(path, "left_s0")
    with pytest.raises(InvalidInputError, match=r"left_elbow not in the CSV header"):
        DemoSet.from_csv(path, ["left_elbow"])


# --------------------------------------------------------------------------- .npz files
@pytest.fixture
def demo_file(tmp_path, small_demos):
    path = tmp_path / "demos.npz"
    small_demos.save(path)
    return path


@pytest.fixture
def model_file(tmp_path, small_model):
    path = tmp_path / "model.npz"
    small_model.save(path)
    return path


LOADERS = {"DemoSet": DemoSet.load, "GMMDMP": GMMDMP.load, "LWRDMP": LWRDMP.load,
           "DMPModel": DMPModel.load}


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_random_bytes(tmp_path, loader):
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(0).bytes(2000))
    with pytest.raises(InvalidInputError) as info:
        LOADERS[loader](path)
    assert str(info.value) == (f"{path}: not a .npz file (binary data without the zip signature, "
                               "not a readable .npz archive)")


@pytest.mark.parametrize("content, kind", [
    (b'{"format": "baxter-lfd/demoset", "version": 1}\n', "JSON text"),
    (b"not a zip archive at all", "text"),
    (b"", "the file is empty"),
], ids=["json", "text", "empty"])
def test_a_file_that_is_no_npz_archive(tmp_path, content, kind):
    """Bug: numpy's message was passed on, advising to "load it unsafely using allow_pickle"."""
    path = tmp_path / "x.npz"
    path.write_bytes(content)
    for load in LOADERS.values():
        with pytest.raises(InvalidInputError) as info:
            load(path)
        assert str(info.value) == f"{path}: not a .npz file ({kind}, not a readable .npz archive)"
        assert "pickle" not in str(info.value)


def test_a_directory_is_not_a_npz_file(tmp_path):
    """Bug: a directory was reported as "no such file"."""
    for load in LOADERS.values():
        with pytest.raises(InvalidInputError) as info:
            load(tmp_path)
        assert str(info.value) == f"{tmp_path}: is a directory, expected a .npz file"


def test_pickled_objects_inside_an_npz_are_refused_without_advice(tmp_path):
    path = tmp_path / "objects.npz"
    np.savez(path, format=np.array("baxter-lfd/demoset"), x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(InvalidInputError) as info:
        DemoSet.load(path)
    assert str(info.value) == (f"{path}: not a readable .npz file "
                               "(it holds pickled Python objects, which are never loaded)")


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.99])
def test_truncated_files(tmp_path, demo_file, model_file, fraction):
    for source, load in ((demo_file, DemoSet.load), (model_file, GMMDMP.load)):
        content = source.read_bytes()
        truncated = tmp_path / f"truncated_{source.name}"
        truncated.write_bytes(content[: int(len(content) * fraction)])
        with pytest.raises(InvalidInputError, match="not a readable .npz file"):
            load(truncated)


def test_overwritten_bytes_inside_file(tmp_path, demo_file):
    content = bytearray(demo_file.read_bytes())
    middle = len(content) // 2
    content[middle:middle + 32] = bytes(32)
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(bytes(content))
    with pytest.raises(InvalidInputError, match="not a readable .npz file"):
        DemoSet.load(damaged)


def test_missing_file(tmp_path):
    for load in LOADERS.values():
        with pytest.raises(InvalidInputError, match="no such file"):
            load(tmp_path / "absent.npz")


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_foreign_npz(tmp_path, loader):
    path = tmp_path / "foreign.npz"
    np.savez(path, x=np.arange(3), y=np.eye(2))
    with pytest.raises(InvalidInputError, match="not a baxter-lfd/.* file \\(no 'format' field\\)"):
        LOADERS[loader](path)


def test_model_file_loaded_as_demoset_and_vice_versa(demo_file, model_file):
    with pytest.raises(InvalidInputError,
                       match=r"not a baxter-lfd/demoset file \(format 'baxter-lfd/dmp-model'\)"):
        DemoSet.load(model_file)
    for load in (GMMDMP.load, LWRDMP.load, DMPModel.load):
        with pytest.raises(InvalidInputError,
                           match=r"not a baxter-lfd/dmp-model file \(format 'baxter-lfd/demoset'\)"):
            load(demo_file)


def test_model_of_the_other_kind(tmp_path, model_file, small_demos):
    with pytest.raises(InvalidInputError, match="holds a GMMDMP, not a LWRDMP"):
        LWRDMP.load(model_file)
    lwr_path = tmp_path / "lwr.npz"
    LWRDMP(n_basis=10).fit(small_demos).save(lwr_path)
    with pytest.raises(InvalidInputError, match="holds a LWRDMP, not a GMMDMP"):
        GMMDMP.load(lwr_path)


def rewrite(path, **changes):
    """Rewrite a saved .npz with some fields replaced (value) or removed (None)."""
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


def test_newer_schema_version(demo_file, model_file):
    rewrite(demo_file, version=np.array(3))
    with pytest.raises(InvalidInputError, match=r"version 3 is not supported"):
        DemoSet.load(demo_file)
    rewrite(model_file, version=np.array(99))
    with pytest.raises(InvalidInputError, match=r"version 99 is not supported"):
        GMMDMP.load(model_file)


def test_missing_or_malformed_fields(demo_file, model_file):
    rewrite(demo_file, q_1=None)
    with pytest.raises(InvalidInputError, match="field 'q_1' is missing"):
        DemoSet.load(demo_file)
    rewrite(model_file, covariances=None)
    with pytest.raises(InvalidInputError, match="corrupted model file"):
        GMMDMP.load(model_file)


def test_invalid_values_inside_a_demo_file(demo_file):
    with np.load(demo_file) as data:
        q0 = data["q_0"].copy()
    q0[3, 0] = np.nan
    rewrite(demo_file, q_0=q0)
    with pytest.raises(InvalidInputError, match="corrupted demonstration file.*NaN"):
        DemoSet.load(demo_file)


def test_invalid_mixture_inside_a_model_file(model_file):
    with np.load(model_file) as data:
        weights = data["weights"].copy()
        params = json.loads(str(data["params"]))
    weights[0, 0] = np.nan
    rewrite(model_file, weights=weights)
    with pytest.raises(InvalidInputError, match="corrupted model file.*not a valid GMM"):
        GMMDMP.load(model_file)
    params["max_components"] = 0
    rewrite(model_file, params=np.array(json.dumps(params)))
    with pytest.raises(InvalidInputError, match="max_components"):
        GMMDMP.load(model_file)


def test_plain_npy_file_is_refused_cleanly(tmp_path):
    """A .npy (not .npz) file is a foreign file too.

    Bug: np.load returns an ndarray for .npy files and npz_format.load_npz_checked uses it
    in a ``with`` statement, so a raw TypeError ("does not support the context
    manager protocol") escapes instead of InvalidInputError.
    """
    path = tmp_path / "array.npy"
    np.save(path, np.arange(5))
    with pytest.raises(InvalidInputError, match="array.npy"):
        DemoSet.load(path)
    with pytest.raises(InvalidInputError, match="array.npy"):
        GMMDMP.load(path)
    with pytest.raises(InvalidInputError) as info:
        DemoSet.load(path)
    assert str(info.value) == f"{path}: not a baxter-lfd/demoset file (a plain .npy array, not an .npz archive)"


# --------------------------------------------------------------------------- failed saves
def test_save_into_missing_directory(tmp_path, small_demos, small_model):
    for obj in (small_demos, small_model):
        target = tmp_path / "missing" / "file.npz"
        with pytest.raises(InvalidInputError, match="does not exist"):
            obj.save(target)
        assert not target.exists()
    assert os.listdir(tmp_path) == []


def test_save_onto_an_existing_directory(tmp_path, small_demos):
    """A failed save raises InvalidInputError and leaves nothing behind.

    Bug: saving to a path that is a directory lets IsADirectoryError from
    os.replace (npz_format.save_npz_atomic) escape instead of InvalidInputError.
    """
    (tmp_path / "target").mkdir()
    with pytest.raises(InvalidInputError, match="target: it is a directory"):
        small_demos.save(tmp_path / "target")
    assert os.listdir(tmp_path) == ["target"]
    assert os.listdir(tmp_path / "target") == []


def test_save_to_an_empty_name(small_demos, small_model, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for obj in (small_demos, small_model):
        with pytest.raises(InvalidInputError) as info:
            obj.save("")
        assert str(info.value) == "empty output file name"
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- model hyper-parameters
@pytest.mark.parametrize("value", [0, -1, 1.5, True, "3", None])
def test_bad_max_components(small_demos, value):
    with pytest.raises(InvalidInputError, match="max_components must be an integer >= 1"):
        GMMDMP(max_components=value).fit(small_demos)


@pytest.mark.parametrize("kwargs,message", [
    ({"n_components": 0}, "n_components must be an integer >= 1"),
    ({"n_components": 2.5}, "n_components must be an integer >= 1"),
    ({"phase_coordinate": "cubic"}, "phase_coordinate must be 'log' or 'linear'"),
    ({"reg_covar": 0.0}, "reg_covar must be a positive number"),
    ({"tol": -1e-3}, "tol must be a positive number"),
    ({"max_iter": 0}, "max_iter must be an integer >= 1"),
    ({"n_init": 0}, "n_init must be an integer >= 1"),
    ({"random_state": 1.5}, "random_state must be an int"),
    ({"l1": -25.0}, "DMP parameter l1 must be a positive number"),
    ({"alpha1": np.nan}, "DMP parameter alpha1 must be a positive number"),
    ({"amplitude_threshold": 0.0}, "amplitude_threshold must be a positive number"),
    ({"amplitude_ratio": 1.0}, r"amplitude_ratio must be in \[0, 1\)"),
])
def test_bad_gmm_dmp_hyper_parameters(small_demos, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        GMMDMP(**kwargs).fit(small_demos)


@pytest.mark.parametrize("kwargs,message", [
    ({"n_basis": 1}, "n_basis must be an integer >= 2, got 1"),
    ({"n_basis": 0}, "n_basis must be an integer >= 2, got 0"),
    ({"width": 0.0}, "width must be a positive number"),
    ({"l2": 0.0}, "DMP parameter l2 must be a positive number"),
])
def test_bad_lwr_hyper_parameters(small_demos, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        LWRDMP(**kwargs).fit(small_demos)


def test_bad_dmp_parameters():
    with pytest.raises(InvalidInputError, match="DMP parameter alpha2 must be a positive number"):
        DMPParameters(alpha2=-8.0)
    with pytest.raises(InvalidInputError, match="DMP parameter l1 must be a positive number"):
        DMPParameters(l1=np.inf)


def test_fit_needs_a_demoset():
    with pytest.raises(InvalidInputError, match="fit expects a DemoSet, got ndarray"):
        GMMDMP().fit(Q20)


# --------------------------------------------------------------------------- using models
@pytest.mark.parametrize("make", [GMMDMP, LWRDMP])
def test_use_before_fit(tmp_path, make):
    model = make()
    with pytest.raises(NotFittedError, match="not fitted yet"):
        model.rollout()
    with pytest.raises(NotFittedError, match="not fitted yet"):
        model.forcing(np.array([1.0, 0.5]))
    with pytest.raises(NotFittedError, match="not fitted yet"):
        model.save(tmp_path / "model.npz")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("kwargs,message", [
    ({"goal": [0.1, 0.2, 0.3]}, "goal must have 2 values, got 3"),
    ({"goal": [0.1]}, "goal must have 2 values, got 1"),
    ({"start": np.zeros(4)}, "start must have 2 values, got 4"),
    ({"goal": [np.nan, 0.0]}, "goal contains NaN or inf"),
    ({"start": [0.0, np.inf]}, "start contains NaN or inf"),
    ({"goal": "up"}, "goal must be 2 numbers"),
    ({"duration": 0.0}, "duration must be a positive number"),
    ({"duration": -2.0}, "duration must be a positive number"),
    ({"duration": np.nan}, "duration must be a positive number"),
    ({"dt": 0.0}, "dt must be a positive number"),
])
def test_bad_rollout_arguments(small_model, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        small_model.rollout(**kwargs)


def test_forcing_with_non_finite_phase(small_model):
    with pytest.raises(InvalidInputError, match="phase values contain NaN or inf"):
        small_model.forcing(np.array([1.0, np.nan]))


def test_non_finite_goal_of_a_one_dof_model_is_named():
    """Bug: DMPModel._vector returns a size-1 value for a 1-DOF model before its
    finiteness check, so a NaN goal only fails later as 'trajectory q contains
    NaN or inf' (with RuntimeWarnings), a message that does not name the goal."""
    demos = synthetic_demos(2, 1, 60, seed=3)
    model = GMMDMP(n_components=2).fit(demos)
    with pytest.raises(InvalidInputError, match="goal contains NaN or inf"):
        model.rollout(goal=np.nan)


# --------------------------------------------------------------------------- pure GMM functions
@pytest.mark.parametrize("X,message", [
    (np.zeros((10, 3)), r"GMM data must have shape \(N, 2\)"),
    (np.zeros(10), r"GMM data must have shape \(N, 2\)"),
    (np.array([[0.0, 1.0], [np.nan, 2.0]]), "GMM data contain NaN or inf"),
])
def test_bad_gmm_data(X, message):
    with pytest.raises(InvalidInputError, match=message):
        gmm.fit_gmm(X, 1)
    with pytest.raises(InvalidInputError, match=message):
        gmm.fit_gmm_bic(X, 2)
    with pytest.raises(InvalidInputError, match=message):
        gmm.log_likelihood(X, np.ones(1), np.zeros((1, 2)), np.eye(2)[None])


@pytest.mark.parametrize("value", [0, -1, 1.5])
def test_bad_component_counts(value):
    X = np.random.default_rng(0).normal(size=(30, 2))
    with pytest.raises(InvalidInputError, match="max_components must be"):
        gmm.fit_gmm_bic(X, value)
    with pytest.raises(InvalidInputError, match="n_components must be"):
        gmm.fit_gmm(X, value)


def test_more_components_than_samples_and_bad_n_init():
    X = np.random.default_rng(0).normal(size=(4, 2))
    with pytest.raises(InvalidInputError, match="cannot fit 5 components to 4 samples"):
        gmm.fit_gmm(X, 5)
    with pytest.raises(InvalidInputError, match="n_init must be an integer >= 1, got 0"):
        gmm.fit_gmm(X, 2, n_init=0)
