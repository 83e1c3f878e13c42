"""The shared checks of :mod:`dmp_pipeline.validation` and the places that now use them."""

from __future__ import annotations

import numpy as np
import pytest

from dmp_pipeline import validation as v
from dmp_pipeline.control.rbf import GridSpec, NetworkConfig
from dmp_pipeline.dmp import DMPParameters, minimum_jerk, minimum_jerk_blend
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.gmm import fit_gmm


class _StageError(InvalidInputError):
    pass


@pytest.mark.parametrize(("call", "message"), [
    (lambda: v.check_int("n", 0, minimum=1), "n must be an integer >= 1, got 0"),
    (lambda: v.check_int("n", True, minimum=1), "n must be an integer >= 1, got True"),
    (lambda: v.check_int("n", 2.0, minimum=1, maximum=4), r"n must be an integer in \[1, 4\], got 2.0"),
    (lambda: v.check_number("x", True), "x must be a number, got True"),
    (lambda: v.check_number("x", np.nan, minimum=0.0), "x must be a number >= 0, got nan"),
    (lambda: v.check_number("m", -1.0, minimum=0.0, unit="kg"), "m must be a number of kg >= 0, got -1"),
    (lambda: v.check_positive("w", 0.0), "w must be a positive number, got 0"),
    (lambda: v.check_duration("d", 0.05, minimum=0.1), r"d must be a positive number of s in \[0.1, 3600\]"),
    (lambda: v.check_vector("g", [1.0, 2.0], 3), "g must have 3 values, got 2"),
    (lambda: v.check_vector("g", [True, 1.0], 2), "g must be 2 numbers"),
    (lambda: v.check_vector("g", [1.0, np.inf], 2), "g contains NaN or inf"),
    (lambda: v.check_per_joint("k", np.array([True, False]), 2), "k must be a number or 2 numbers"),
    (lambda: v.check_per_joint("k", [1.0, 0.0], 2), r"k must be finite and > 0, got \[1.0, 0.0\]"),
    (lambda: v.check_samples("r", 1.0, 1e-300), r"r: 1 s at 1e-300 s steps is 1e\+300 samples"),
    (lambda: v.check_choice("c", "top", ("a", "b")), "c must be one of 'a', 'b', got 'top'"),
])
def test_checks_name_the_parameter_the_expected_and_the_given_value(call, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        call()
    assert "\n" not in str(info.value)


def test_checks_raise_the_error_class_they_are_given():
    with pytest.raises(_StageError, match="n must be an integer"):
        v.check_int("n", "3", error=_StageError)
    with pytest.raises(_StageError, match="g must have 3 values"):
        v.check_vector("g", [1.0], 3, error=_StageError)


def test_valid_values_pass_through_converted():
    assert v.check_int("n", np.int64(3), minimum=1) == 3 and type(v.check_int("n", np.int64(3))) is int
    assert v.check_number("x", np.float32(0.5), minimum=0.0, maximum=1.0) == 0.5
    assert v.check_per_joint("k", 2, 3).tolist() == [2.0, 2.0, 2.0]
    assert v.check_samples("r", 1.0, 0.001) == 1001
    assert v.check_duration("d", 0.0, zero_ok=True) == 0.0


@pytest.mark.parametrize(("make", "message"), [
    (lambda: DMPParameters(l1=True), "DMP parameter l1 must be a positive number, got True"),
    (lambda: GridSpec([0.0], [1.0], nodes=True), "grid nodes must be an integer >= 2, got True"),
    (lambda: NetworkConfig(gamma_m=True), "network gamma_m must be a number >= 0, got True"),
    (lambda: fit_gmm(np.zeros((5, 2)), 2, n_init=True), "n_init must be an integer >= 1, got True"),
])
def test_booleans_are_not_numbers_in_the_api(make, message):
    with pytest.raises(InvalidInputError, match=message):
        make()


def test_robot_and_env_parameters_use_the_shared_checks():
    from envs.robot import InvalidConfigError
    from envs.robot.baxter import BaxterConfig
    from envs.tasks.pour import PourTask

    with pytest.raises(InvalidConfigError, match="payload_mass must be a number of kg >= 0, got 'heavy'"):
        BaxterConfig(payload_mass="heavy")                 # was TypeError from math.isfinite
    with pytest.raises(InvalidConfigError, match=r"damping must be a scalar or have shape \(7,\), got \(3,\)"):
        BaxterConfig(damping=(0.1, 0.2, 0.3))
    with pytest.raises(InvalidInputError, match=r"n_spheres must be an integer in \[1, 48\], got True"):
        PourTask(n_spheres=True)


def test_one_minimum_jerk_profile():
    s = np.linspace(-0.5, 1.5, 41)
    b, db, ddb = minimum_jerk_blend(s)
    np.testing.assert_array_equal(b, minimum_jerk(s))
    assert b[0] == 0.0 and b[-1] == 1.0 and db[0] == db[-1] == ddb[0] == ddb[-1] == 0.0
    np.testing.assert_allclose(minimum_jerk(0.5), 0.5)
    from dmp_pipeline import synthetic
    from envs import demos_draw

    assert synthetic.minimum_jerk is minimum_jerk and demos_draw.minimum_jerk is minimum_jerk
