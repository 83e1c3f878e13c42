"""Memory bounds and input errors that used to crash (issue 10 items 5-6).

Each test asks the API for something that used to allocate without bound (a trajectory, a
reference, a rollout or a demonstration set far beyond the caps of
:mod:`dmp_pipeline.validation`) or to crash with a non-input error (ZeroDivisionError,
TypeError), and checks for a one-line :class:`InvalidInputError` instead. Where a test lowers
``MAX_SAMPLES`` or ``MAX_DURATION`` (monkeypatch), it is so that the "before" case stays small
enough to run; every check reads the caps when it is called.
"""

from __future__ import annotations

import numpy as np
import pytest

from dmp_pipeline import DemoSet, Trajectory, validation
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.models import DMPModel


def _one_line(exc: pytest.ExceptionInfo) -> str:
    message = str(exc.value)
    assert "\n" not in message
    return message


def _trajectory(t, n_dof: int = 7) -> Trajectory:
    t = np.asarray(t, dtype=float)
    return Trajectory(t, np.zeros((t.size, n_dof)), np.zeros((t.size, n_dof)), np.zeros((t.size, n_dof)))


# ----------------------------------------------------------------------------- Trajectory
def test_trajectory_longer_than_max_duration_is_refused():
    with pytest.raises(InvalidInputError, match=r"trajectory duration must be a number of s in \[0, 3600\], "
                                                r"got 1e\+07") as info:
        _trajectory([0.0, 1e7])
    _one_line(info)
    assert _trajectory([0.0, validation.MAX_DURATION]).duration == validation.MAX_DURATION


def test_trajectory_file_spanning_1e7_s_is_refused_at_load(tmp_path):
    """The reported case: a 2-sample traj.npz with t = [0, 1e7] (track allocated until killed)."""
    path = tmp_path / "traj.npz"
    zeros = np.zeros((2, 7))
    np.savez(path, format=np.array("baxter-lfd/trajectory"), version=np.array(1, dtype=np.int64),
             t=np.array([0.0, 1e7]), q=zeros, qd=zeros, qdd=zeros)
    with pytest.raises(InvalidInputError, match=r"traj\.npz: corrupted trajectory .*3600") as info:
        Trajectory.load(path)
    _one_line(info)


def test_trajectory_with_more_than_max_samples_is_refused(monkeypatch):
    monkeypatch.setattr(validation, "MAX_SAMPLES", 100)
    _trajectory(np.arange(100) * 0.01, n_dof=1)
    with pytest.raises(InvalidInputError, match="trajectory has 101 samples, more than the cap of 100"):
        _trajectory(np.arange(101) * 0.01, n_dof=1)


# ----------------------------------------------------------------------------- env reference
def test_reference_resampling_refuses_a_grid_beyond_the_caps(monkeypatch):
    from envs.reference import JointReference, ReferenceInputError

    short = _trajectory([0.0, 1.0])
    with pytest.raises(ReferenceInputError, match=r"reference duration must be a number of s in \[0, 3600\], "
                                                  r"got 5000"):
        JointReference.from_trajectory(short, 0.001, 5000.0, 7)
    monkeypatch.setattr(validation, "MAX_DURATION", 1.5)
    with pytest.raises(ReferenceInputError, match=r"reference duration must be .*\[0, 1\.5\], got 2"):
        JointReference.from_trajectory(short, 0.001, 2.0, 7)
    monkeypatch.undo()
    with pytest.raises(ReferenceInputError, match=r"control_dt must be a positive number of s"):
        JointReference.from_trajectory(short, 1e-9, 1.0, 7)
    monkeypatch.setattr(validation, "MAX_SAMPLES", 1000)
    with pytest.raises(ReferenceInputError, match=r"reference: 2 s at 0\.001 s steps is 2,001 samples, "
                                                  r"more than the cap of 1,000"):
        JointReference.from_trajectory(short, 0.001, 2.0, 7)
    assert JointReference.from_trajectory(short, 0.001, 0.999, 7).n_steps == 999


def test_env_reset_refuses_a_reference_beyond_the_sample_cap(monkeypatch):
    """``reset(options={"reference": ...})`` is an input error, raised before the grid is built."""
    from envs.track import BaxterTrackEnv

    env = BaxterTrackEnv(duration=1.0)
    try:
        monkeypatch.setattr(validation, "MAX_SAMPLES", 10_000)
        long = _trajectory(np.linspace(0.0, 20.0, 21))
        with pytest.raises(InvalidInputError, match=r"option 'reference': reference: .*20,001 samples") as info:
            env.reset(seed=0, options={"reference": long})
        _one_line(info)
        with pytest.raises(InvalidInputError, match="option 'reference'"):
            env.reset(seed=0, options={"reference": {"t": [0.0, 1e7], "q": np.zeros((2, 7)),
                                                     "qd": np.zeros((2, 7)), "qdd": np.zeros((2, 7))}})
    finally:
        env.close()


# ----------------------------------------------------------------------------- models
@pytest.mark.parametrize(("kwargs", "message"), [
    ({"dt": 1e-9}, r"dt must be a positive number of s in \[1e-05, 3600\], got 1e-09"),
    ({"dt": 1e-6}, r"dt must be .*got 1e-06"),
    ({"dt": "0.01"}, r"dt must be a positive number of s .*got '0.01'"),
    ({"dt": True}, r"dt must be a positive number of s in \[1e-05, 3600\], got True"),
    ({"duration": 1e9}, r"duration must be a positive number of s <= 3600, got 1e\+09"),
    ({"duration": 5000.0, "dt": 0.01}, r"duration must be .*<= 3600, got 5000"),
])
def test_rollout_refuses_durations_and_steps_beyond_the_caps(small_model, kwargs, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        small_model.rollout(**kwargs)
    _one_line(info)


def test_rollout_refuses_more_than_max_samples(small_model, monkeypatch):
    monkeypatch.setattr(validation, "MAX_SAMPLES", 10_000)
    assert len(small_model.rollout(duration=9.0, dt=0.001).t) == 9001
    with pytest.raises(InvalidInputError, match=r"rollout: 20 s at 0\.001 s steps is 20,001 samples"):
        small_model.rollout(duration=20.0, dt=0.001)


@pytest.mark.parametrize("duration", [1e9, 0.0, -1.0, np.nan])
def test_model_file_with_a_bad_duration_is_refused_at_load(small_model, tmp_path, duration):
    """The reported case: a model file with duration = 1e9 gave a MemoryError traceback at rollout."""
    path = tmp_path / "model.npz"
    small_model.save(path)
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    arrays["duration"] = np.array(duration)
    np.savez(path, **arrays)
    with pytest.raises(InvalidInputError, match=r"model\.npz: corrupted model file \(duration must be a positive "
                                                r"number of s <= 3600") as info:
        DMPModel.load(path)
    _one_line(info)


# ----------------------------------------------------------------------------- demonstrations
Q = np.sin(np.linspace(0.0, 3.0, 50))[:, None]


@pytest.mark.parametrize(("dt", "message"), [
    (1e-300, r"dt must be a positive number of s in \[1e-05, 3600\], got 1e-300"),   # was ZeroDivisionError
    ("a", r"dt must be a positive number of s .*got 'a'"),                            # was TypeError
    (True, r"dt must be a positive number of s in \[1e-05, 3600\], got True"),
    (np.inf, r"dt must be a positive number of s in \[1e-05, 3600\], got inf"),
    (1e4, r"dt must be .*got 10000"),
])
def test_demoset_refuses_a_bad_dt(dt, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        DemoSet.from_arrays([Q], dt=dt).kinematics()
    _one_line(info)


def test_demoset_refuses_times_too_dense_for_the_filter_or_too_long():
    with pytest.raises(InvalidInputError, match=r"demo 0: the mean sample interval .* is below the 1e-05 s"):
        DemoSet.from_arrays([Q], times=[np.linspace(0.0, 1e-290, 50)]).kinematics()
    with pytest.raises(InvalidInputError, match=r"demo 0: duration must be .*<= 3600, got 1e\+07"):
        DemoSet.from_arrays([Q], times=[np.linspace(0.0, 1e7, 50)])


def test_demoset_refuses_more_than_max_samples(monkeypatch):
    monkeypatch.setattr(validation, "MAX_SAMPLES", 100)
    q = np.sin(np.linspace(0.0, 3.0, 101))[:, None]
    with pytest.raises(InvalidInputError, match="demo 1 has 101 samples, more than the cap of 100"):
        DemoSet.from_arrays([q[:100], q], dt=0.01)
    with pytest.raises(InvalidInputError, match="demo 0 has 101 samples, more than the cap of 100"):
        DemoSet([np.arange(101) * 0.01], [q])
    assert DemoSet.from_arrays([q[:100]], dt=0.01).n_demos == 1


# ----------------------------------------------------------------------------- the CLI's stages
def test_retarget_duration_cap_is_the_models(gmm7, monkeypatch):
    """``stages.retarget`` bounds the duration by the model's cap (validation.MAX_DURATION), not a
    CLI-only 600 s; the command line's range reads it from ``stages.MAX_DURATION``."""
    from cli import stages

    assert stages.MAX_DURATION == validation.MAX_DURATION == 3600.0
    monkeypatch.setattr(validation, "MAX_DURATION", 10.0)
    with pytest.raises(stages.StageError, match=r"duration must be a positive number of s in \[0\.1, 10\], "
                                                r"got 20"):
        stages.retarget(gmm7, duration=20.0)
    with pytest.raises(stages.StageError, match=r"duration must be .*got 0\.05"):
        stages.retarget(gmm7, duration=0.05)
    with pytest.raises(stages.StageError, match=r"duration must be .*got 'long'"):
        stages.retarget(gmm7, duration="long")


def test_scenario_durations_are_capped_by_max_duration():
    from cli.scenario import ScenarioError, validate_scenario

    def scenario(duration: float) -> dict:
        return {"name": "c", "task": "circle", "cases": [{"name": "a", "duration": duration}]}

    assert validate_scenario(scenario(1000.0), "s.toml")["cases"][0]["duration"] == 1000.0
    with pytest.raises(ScenarioError, match=r"cases\[0\]\.duration: must be in \[0\.1, 3600\], got 3601"):
        validate_scenario(scenario(3601.0), "s.toml")


def test_track_stage_refuses_a_duration_or_payload_that_is_not_a_number():
    from cli import stages

    with pytest.raises(stages.StageError, match=r"payload must be a number of kg >= 0, got 'heavy'"):
        stages.track(None, "BaxterTrack-v0", payload="heavy")        # was TypeError (math.isfinite)
    with pytest.raises(stages.StageError, match=r"duration must be a positive number of s <= 3600, got 1e\+07"):
        stages.track(None, "BaxterTrack-v0", duration=1e7)
    with pytest.raises(stages.StageError, match=r"unknown environment \['BaxterTrack-v0'\]"):
        stages.track(None, ["BaxterTrack-v0"])                         # was TypeError (unhashable)
