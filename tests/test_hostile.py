"""Hostile input (issue 10, "Hardening"): what a careless or adversarial user can throw at the
command line and the environments, and what must happen instead of damage or a silent success.

1. outputs that are not regular files (device nodes, FIFOs, sockets, symlinks to them or to an
   open descriptor) are refused before any work and left as they are;
2. a blown-up simulation fails the command and the run; the payload has one bound;
3. a rejected ``reset`` leaves the environment exactly as it was;
4. Ctrl-C (and SIGTERM) ends a command with ``error: interrupted`` and exit code 130, at any time;
5. bad actions are one clear error, huge finite ones are clipped; rendering without a display
   says how to fix it;
6. corrupted models, unwritable directories, semicolon CSVs, huge CSVs and too-fast retargets
   get a clear line, early and cheaply.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from click.testing import CliRunner

from cli import stages
from cli.main import cli
from dmp_pipeline import GMMDMP, DemoSet
from dmp_pipeline.atomic import AtomicFile, atomic_output, output_path
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.npz_format import save_npz_atomic
from dmp_pipeline.readers import MAX_DEMO_SAMPLES, ResampledWarning, read_recorder_csv
from dmp_pipeline.synthetic import synthetic_demos
from envs import base as env_base
from envs.base import MAX_PAYLOAD_MASS, ActionError, OptionError, RenderError

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = Path(sys.executable).parent / "baxter-lfd"
BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
RECORDER_HEADER = (["time"] + [f"left_{j}" for j in BAXTER_JOINTS] + ["left_gripper"]
                   + [f"right_{j}" for j in BAXTER_JOINTS] + ["right_gripper"])


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def one_error_line(result, code: int, *fragments: str) -> str:
    """The command exited with ``code`` and printed exactly one line on stderr, ``error: ...``
    holding every fragment, and no traceback anywhere."""
    assert result.exit_code == code, (result.exit_code, result.output)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def env_vars() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def default_sigint() -> None:
    """preexec_fn: a child Python installs its Ctrl-C handler only if SIGINT is not ignored
    (it is in a background job of a non-interactive shell)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def snapshot(path: Path) -> tuple[int, int, int]:
    """What kind of file ``path`` is and which one (mode, inode, device): unchanged if equal."""
    info = os.lstat(path)
    return info.st_mode, info.st_ino, info.st_rdev


def no_temporaries(directory: Path) -> bool:
    return not list(directory.glob(".*.tmp"))


@pytest.fixture
def forbid_work(monkeypatch):
    """Make every expensive stage fail loudly: an error must come before any of them."""
    def ran(*args, **kwargs):
        raise AssertionError("the command did work before refusing its output")

    for name in ("track", "fit", "capture", "retarget"):
        monkeypatch.setattr(stages, name, ran)
    import cli.run

    monkeypatch.setattr(cli.run, "run_scenario", ran)


# ============================================================================ 1. outputs
def _specials(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """Existing things that are not regular files, each with the phrase of its refusal."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sock_path = tmp_path / "sock"
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(sock_path))
    server.close()                                     # the socket file stays
    (tmp_path / "folder").mkdir()
    links = {"to-fifo": fifo, "to-stdout": Path("/proc/self/fd/1"), "dangling": tmp_path / "missing.json",
             "to-folder": tmp_path / "folder", "to-devnull": Path("/dev/null")}
    for name, target in links.items():
        (tmp_path / name).symlink_to(target)
    cases = {
        "fifo": (fifo, "it is a FIFO (named pipe), not a regular file"),
        "socket": (sock_path, "it is a socket, not a regular file"),
        "dev-null": (Path("/dev/null"), "it is a character device, not a regular file"),
        "dev-stdout": (Path("/dev/stdout"), "is a link to an open file descriptor"),
        "proc-fd": (Path("/proc/self/fd/2"), "it is a link to an open file descriptor"),
        "link-to-fifo": (tmp_path / "to-fifo", "it is a symbolic link to a FIFO (named pipe), not a regular file"),
        "link-to-stdout": (tmp_path / "to-stdout", "is a link to an open file descriptor"),
        "link-to-devnull": (tmp_path / "to-devnull", "symbolic link to a character device"),
        "dangling-link": (tmp_path / "dangling", "which does not exist"),
        "link-to-folder": (tmp_path / "to-folder", "it is a symbolic link to a directory"),
        "folder": (tmp_path / "folder", "it is a directory"),
    }
    try:
        os.mknod(tmp_path / "mynull", stat.S_IFCHR | 0o644, os.makedev(1, 3))
        cases["mknod-null"] = (tmp_path / "mynull", "it is a character device, not a regular file")
    except (PermissionError, OSError):               # not root: /dev/null above is the same case
        pass
    return cases


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux /proc and device nodes")
def test_every_writer_refuses_what_is_not_a_regular_file_and_leaves_it(tmp_path):
    cases = _specials(tmp_path)
    before = {name: snapshot(path) for name, (path, _) in cases.items()}
    writers = {
        "output_path": output_path,
        "atomic_output": lambda p: atomic_output(p).__enter__(),
        "AtomicFile(open_file=False)": lambda p: AtomicFile(p, open_file=False),
        "npz": lambda p: save_npz_atomic(p, "test/raw", 1, {"x": np.arange(3)}),
    }
    for name, (path, phrase) in cases.items():
        for writer_name, write in writers.items():
            with pytest.raises(InvalidInputError) as info:
                write(path)
            message = str(info.value)
            assert message.startswith(f"cannot write {path}: ") and phrase in message, (name, writer_name, message)
            assert "\n" not in message and ".tmp" not in message
    assert {name: snapshot(path) for name, (path, _) in cases.items()} == before
    assert no_temporaries(tmp_path)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_symlink_to_a_regular_file_is_written_through_and_kept(tmp_path):
    real = tmp_path / "store" / "metrics.json"
    real.parent.mkdir()
    real.write_text("old")
    link = tmp_path / "metrics.json"
    link.symlink_to(real)
    with atomic_output(link) as handle:
        handle.write(b"new")
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text() == "new"
    assert no_temporaries(tmp_path) and no_temporaries(real.parent)


def test_a_destination_that_becomes_a_fifo_while_writing_is_not_replaced(tmp_path):
    path = tmp_path / "out.json"
    target = AtomicFile(path)
    target.file.write(b"data")
    os.mkfifo(path)                                     # someone puts a FIFO there meanwhile
    with pytest.raises(InvalidInputError, match="it is a FIFO"):
        target.commit()
    assert stat.S_ISFIFO(os.lstat(path).st_mode) and no_temporaries(tmp_path)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux device nodes")
@pytest.mark.parametrize("option", ["-o", "--series", "--rerun"])
def test_track_refuses_a_special_output_before_any_work(tmp_path, forbid_work, option):
    fifo, devnull_link = tmp_path / "fifo", tmp_path / "null-link"
    os.mkfifo(fifo)
    devnull_link.symlink_to("/dev/null")
    specials = ((fifo, "FIFO"), (devnull_link, "character device"), (Path("/dev/null"), "character device"),
                (Path("/proc/self/fd/1"), "open file descriptor"))
    for path, phrase in specials:
        before = snapshot(path)
        extra = [] if option == "-o" else ["-o", str(tmp_path / "m.json")]
        result = invoke("track", "--env", "BaxterTrack-v0", "--duration", "0.2", option, str(path), *extra, "-q")
        one_error_line(result, 2, f"cannot write {path}", phrase)
        assert snapshot(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "null-link"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux device nodes")
def test_the_reported_mknod_case_in_a_real_process(tmp_path):
    """``mknod mynull c 1 3; baxter-lfd track ... -o mynull`` turned the node into a file."""
    node = tmp_path / "mynull"
    try:
        os.mknod(node, stat.S_IFCHR | 0o644, os.makedev(1, 3))
    except PermissionError:
        os.mkfifo(node)                                 # not root: the same refusal for a FIFO
    before = snapshot(node)
    start = time.monotonic()
    done = subprocess.run([str(SCRIPT), "track", "--env", "BaxterTrack-v0", "--duration", "0.2", "-o", "mynull"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env_vars())
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: cannot write mynull: it is a ") and done.stderr.count("\n") == 1
    assert "not a regular file" in done.stderr and done.stdout == ""
    assert snapshot(node) == before and sorted(p.name for p in tmp_path.iterdir()) == ["mynull"]
    assert time.monotonic() - start < 60                # refused up front, not after the simulation


def test_other_commands_check_their_outputs_before_any_work(tmp_path, forbid_work, small_run_dir):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    demos = tmp_path / "demos.npz"
    synthetic_demos(3, 2, 40, seed=0).save(demos)
    model = tmp_path / "model.npz"
    GMMDMP(n_components=1).fit(synthetic_demos(3, 2, 40, seed=0)).save(model)
    for args in (("capture", "pour", "-o", str(fifo)),
                 ("capture", "pour", "-o", str(tmp_path / "d.npz"), "--rerun", str(fifo)),
                 ("fit", str(demos), "-o", str(fifo)),
                 ("retarget", str(model), "-o", str(fifo)),
                 ("envs", "--rerun", str(fifo)),
                 ("run", "circle_payload", "--runs-dir", str(tmp_path / "runs"), "--rerun", str(fifo)),
                 ("report", str(small_run_dir), "--rerun", str(fifo))):
        one_error_line(invoke(*args, "-q"), 2, f"cannot write {fifo}: it is a FIFO")
        assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    # run's directory: a file, a FIFO, or a directory we cannot write into, all before any work
    (tmp_path / "plain").write_text("mine")
    one_error_line(invoke("run", "circle_payload", "--runs-dir", str(tmp_path / "plain"), "-q"), 2,
                   "--runs-dir", "is a file")
    one_error_line(invoke("run", "circle_payload", "--runs-dir", str(fifo / "runs"), "-q"), 2,
                   "--runs-dir", "not a directory")
    assert (tmp_path / "plain").read_text() == "mine" and not (tmp_path / "runs").exists()


def test_report_checks_every_figure_before_drawing_any(tmp_path, small_run_dir):
    first = tmp_path / "first"
    result = invoke("report", str(small_run_dir), "-o", str(first), "-q")
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in first.glob("*.png"))
    assert len(names) >= 2
    out = tmp_path / "second"
    out.mkdir()
    os.mkfifo(out / names[-1])                          # the last figure's name is a FIFO
    one_error_line(invoke("report", str(small_run_dir), "-o", str(out), "-q"), 2,
                   f"cannot write {out / names[-1]}: it is a FIFO")
    assert sorted(p.name for p in out.iterdir()) == [names[-1]]       # no figure was drawn
    assert stat.S_ISFIFO(os.lstat(out / names[-1]).st_mode)


def _unwritable_directory(tmp_path: Path) -> Path | None:
    """A directory this process may not create files in: a chmod 555 one (not as root), else
    Linux's /proc/sys (refused even to root)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    if not os.access(locked, os.W_OK):
        return locked
    locked.chmod(0o755)
    if os.path.isdir("/proc/sys") and not os.access("/proc/sys", os.W_OK):
        return Path("/proc/sys")
    return None


def test_an_unwritable_directory_is_reported_before_the_simulation(tmp_path, forbid_work):
    directory = _unwritable_directory(tmp_path)
    if directory is None:
        pytest.skip("no directory here is unwritable to this user")
    try:
        result = invoke("track", "--env", "BaxterTrack-v0", "--duration", "0.2", "-o", str(directory / "m.json"),
                        "-q")
        one_error_line(result, 2, f"cannot write {directory / 'm.json'}: directory {directory} is not writable")
        one_error_line(invoke("run", "circle_payload", "--runs-dir", str(directory / "runs"), "-q"), 2,
                       "--runs-dir", "not writable")
    finally:
        if directory.is_relative_to(tmp_path):
            directory.chmod(0o755)


# ============================================================================ 2. a blown-up simulation
@pytest.fixture
def unbounded_payload(monkeypatch):
    """Lift the one payload bound, so a 1e9 kg payload can blow the simulation up."""
    monkeypatch.setattr(env_base, "MAX_PAYLOAD_MASS", 1e12)


def test_an_unstable_simulation_fails_track_with_one_line(tmp_path, monkeypatch, capfd, unbounded_payload):
    monkeypatch.chdir(tmp_path)
    result = invoke("track", "--env", "BaxterTrack-v0", "--env-option", "payload_mass=1e9", "--duration", "1",
                    "-o", "m.json", "-q")
    line = one_error_line(result, 1, "the simulation became unstable at t = ",
                          "(MuJoCo: Nan, Inf or huge value", "m.json records the failed run")
    assert "internal error" not in line
    metrics = json.loads((tmp_path / "m.json").read_text())
    assert metrics["stable"] is False and metrics["unstable"].startswith("the simulation became unstable")
    # MuJoCo's own print (on the process's stdout) and its log file are silenced
    captured = capfd.readouterr()
    assert "WARNING" not in captured.out + captured.err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_an_unstable_simulation_is_one_line_in_a_real_process(tmp_path):
    code = ("import envs.base as b; b.MAX_PAYLOAD_MASS = 1e12\n"
            "from cli.main import main\n"
            "main(['track', '--env', 'BaxterTrack-v0', '--env-option', 'payload_mass=1e9', '--duration', '1',"
            " '-o', 'm.json', '-q'])\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**env_vars(), "PYTHONPATH": str(ROOT)})
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("error: the simulation became unstable")
    assert "WARNING" not in done.stdout and sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_an_unstable_case_fails_the_run(tmp_path, unbounded_payload):
    scenario = tmp_path / "blowup.toml"
    scenario.write_text(textwrap.dedent("""\
        name = "blowup"
        task = "circle"
        [[cases]]
        name = "heavy"
        payload = 1e9
        duration = 1.0
        [[cases]]
        name = "normal"
        duration = 1.0
        """))
    result = invoke("run", str(scenario), "--runs-dir", str(tmp_path / "runs"), "-q", "--json")
    assert result.exit_code == 1, result.output
    (run_dir,) = (tmp_path / "runs").iterdir()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["passed"] is False
    assert metrics["cases"]["heavy"]["stable"] is False and "unstable" in metrics["cases"]["heavy"]
    assert metrics["cases"]["normal"]["stable"] is True
    assert json.loads((run_dir / "manifest.json").read_text())["status"] == "complete"


def test_the_payload_has_one_bound_for_reset_the_cli_and_scenarios(tmp_path, forbid_work, monkeypatch):
    from cli.scenario import ScenarioError, validate_scenario

    assert MAX_PAYLOAD_MASS == 10.0
    env = gym.make("envs:BaxterTrack-v0", duration=0.5).unwrapped
    env.reset(seed=0, options={"payload_mass": MAX_PAYLOAD_MASS})
    assert env.physics.payload_mass == MAX_PAYLOAD_MASS
    for bad in (10.001, 1e9, -0.1, float("nan"), True, "2"):
        with pytest.raises(OptionError, match="option 'payload_mass' must be a number of kg in \\[0, 10\\]"):
            env.reset(seed=0, options={"payload_mass": bad})
    one_error_line(invoke("track", "--env", "BaxterTrack-v0", "--payload", "10.5", "-q"), 2,
                   "--payload must be a number of kg in [0, 10], got 10.5")

    def scenario(payload: float) -> dict:
        return {"name": "c", "task": "circle", "cases": [{"name": "a", "payload": payload}]}

    with pytest.raises(ScenarioError, match=r"cases\[0\]\.payload"):
        validate_scenario(scenario(10.5), "s.toml")
    assert "0 to 10" in invoke("track", "--help").output          # the help names the same bound
    for command in ("track", "retarget"):                             # and the duration's range
        assert f"{stages.MIN_DURATION:g} to {stages.MAX_DURATION:g}" in invoke(command, "--help").output
    # one place: moving the bound moves all three
    monkeypatch.setattr(env_base, "MAX_PAYLOAD_MASS", 20.0)
    env.reset(seed=0, options={"payload_mass": 15.0})
    assert validate_scenario(scenario(15.0), "s.toml")["cases"][0]["payload"] == 15.0
    one_error_line(invoke("track", "--env", "BaxterTrack-v0", "--payload", "25", "-q"), 2, "in [0, 20]")


def test_a_huge_env_option_payload_is_bad_input_not_a_blow_up(tmp_path):
    result = invoke("track", "--env", "BaxterTrack-v0", "--env-option", "payload_mass=1e9", "--duration", "1",
                    "-o", str(tmp_path / "m.json"), "-q")
    one_error_line(result, 2, "option 'payload_mass' must be a number of kg in [0, 10], got 1e+09")
    assert not (tmp_path / "m.json").exists()


# ============================================================================ 3. a rejected reset
def _state(env) -> dict:
    u = env.unwrapped
    return {"qpos": u.data.qpos.copy(), "qvel": u.data.qvel.copy(), "act": u.data.act.copy(),
            "ctrl": u.data.ctrl.copy(), "time": u.data.time, "payload": u.physics.payload_mass,
            "step": u.time, "rng": json.dumps(u.np_random.bit_generator.state, default=str),
            "reference": u.reference, "mocap": u.data.mocap_pos.copy()}


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        elif key == "reference":
            assert a[key] is b[key]
        else:
            assert a[key] == b[key], key


BAD_RESETS = [
    ({"payload_mass": 2.0, "initial_qpos": [9] * 7}, "left_s0 = 9 rad is outside its joint limits"),
    ({"payload_mass": 2.0, "initial_qpos": [0.0] * 6}, "option 'initial_qpos' must have 7 values"),
    ({"payload_mass": 2.0, "reference": "circle"}, "option 'reference'"),
    ({"payload_mass": 2.0, "bogus": 1}, "unknown reset option(s) 'bogus'"),
    ({"payload_mass": -1.0}, "option 'payload_mass'"),
    ({"payload_mass": 1e9}, "option 'payload_mass'"),
    ("x", "reset options must be a dict of option name to value, got str 'x'; e.g. options="),
    ([("payload_mass", 2.0)], "reset options must be a dict"),
]


@pytest.mark.parametrize(("options", "message"), BAD_RESETS)
def test_a_rejected_reset_changes_nothing_and_the_episode_goes_on(options, message):
    """``reset(seed=0)``, 500 steps, a bad reset: the next step continues at t = 0.501 s exactly
    as in a twin environment that never saw the bad reset."""
    victim, twin = (gym.make("envs:BaxterTrack-v0", duration=2.0) for _ in range(2))
    action = np.full(7, 0.5)
    for env in (victim, twin):
        env.reset(seed=0, options={"payload_mass": 0.5})
        for _ in range(500):
            obs, *_ = env.step(action)
    before = _state(victim)
    with pytest.raises(OptionError) as info:
        victim.reset(options=options)
    assert message in str(info.value) and "\n" not in str(info.value)
    _assert_same(before, _state(victim))
    for _ in range(3):
        got, want = victim.step(action), twin.step(action)
        for key in want[0]:
            np.testing.assert_array_equal(got[0][key], want[0][key], err_msg=key)
        assert got[1:4] == want[1:4]
    assert got[0]["time"][0] == pytest.approx(0.503)


@pytest.mark.parametrize("seed", ["x", -1, 1.5, True])
def test_a_bad_seed_is_an_option_error_that_changes_nothing(seed):
    env = gym.make("envs:BaxterTrack-v0", duration=1.0)
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.zeros(7))
    before = _state(env)
    with pytest.raises(OptionError, match="reset seed must be None or an integer >= 0"):
        env.reset(seed=seed, options={"payload_mass": 2.0})
    _assert_same(before, _state(env))
    env.reset(seed=np.int64(3))                         # a numpy integer is a fine seed


def test_a_rejected_task_option_changes_nothing_in_the_pour_env():
    env = gym.make("envs:BaxterPour-v0", n_spheres=4)
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(7))
    task = env.unwrapped.task
    before, cup = _state(env), task.cup_pos.copy()
    for bad in ([9.0, 9.0, 9.0], [0.75, 0.25, 0.0], "table", [np.nan, 0.0, -0.22]):
        with pytest.raises(OptionError, match="option 'cup_pos'"):
            env.reset(options={"payload_mass": 2.0, "initial_qpos": np.zeros(7), "cup_pos": bad})
        _assert_same(before, _state(env))
        np.testing.assert_array_equal(task.cup_pos, cup)
    env.reset(seed=0, options={"cup_pos": [0.779, 0.019, -0.22]})    # a good one still works
    np.testing.assert_allclose(task.cup_pos, [0.779, 0.019, -0.22])


# ============================================================================ 4. Ctrl-C and SIGTERM
def test_the_command_line_module_imports_only_the_standard_library_and_click():
    """So a Ctrl-C while a command starts is handled by it, and --help is fast."""
    code = ("import sys, cli.main; heavy = [m for m in ('numpy', 'scipy', 'dmp_pipeline', 'envs', 'mujoco', "
            "'numba', 'gymnasium') if m in sys.modules]; print(heavy)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60,
                          check=True)
    assert done.stdout.strip() == "[]"


def test_ctrl_c_at_any_time_is_one_line_and_exit_130(tmp_path):
    """Real processes, SIGINT at several delays from the imports to the simulation: each ends
    with exactly ``error: interrupted`` and 130 (or, if the command had already finished, 0 with
    its complete output); never a traceback, an "ignored" exception or a partial file."""
    output = tmp_path / "m.json"
    outcomes = []
    for delay in (0.15, 0.5, 1.0, 1.8, 2.8, 4.0):
        output.unlink(missing_ok=True)
        process = subprocess.Popen([str(SCRIPT), "track", "--env", "BaxterTrack-v0", "--duration", "0.5", "-o",
                                    str(output), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   env=env_vars(), preexec_fn=default_sigint)
        time.sleep(delay)
        sent = process.poll() is None
        if sent:
            process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
        outcomes.append((delay, process.returncode))
        if process.returncode == 130:
            assert stderr == "error: interrupted\n", (delay, stderr)
            assert not output.exists() or json.loads(output.read_text())["stable"] in (True, False)
        else:
            assert process.returncode == 0, (delay, process.returncode, stderr)
            assert stderr == "" and json.loads(output.read_text())["n_steps"] == 500
        assert no_temporaries(tmp_path)
    interrupted = [delay for delay, code in outcomes if code == 130]
    assert interrupted[:2] == [0.15, 0.5], outcomes           # the early ones always land in the command


_WATCHER = '''
import importlib.machinery, os, signal, sys, threading, time
main_thread = threading.main_thread().ident
where = os.environ["WATCH"]


def landed(top):
    """Whether the main thread runs Python code under C code that mishandles an exception."""
    frame, depth = top, 0
    while frame is not None:
        code = frame.f_code
        if where == "cache" and code.co_name.startswith("_raw_object_cache"):   # llvmlite's callback
            return code.co_name
        if where == "extension" and depth > 0 and code.co_name in ("create_module", "exec_module") \\
                and isinstance(frame.f_locals.get("self"), importlib.machinery.ExtensionFileLoader):
            name = frame.f_locals["self"].name            # an import made by a C extension's init
            if name.startswith("numba"):                  # prints the interrupt, raises ImportError
                return name
        frame, depth = frame.f_back, depth + 1
    return None


def watch():
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        frame = sys._current_frames().get(main_thread)
        name = landed(frame) if frame is not None else None
        if name:
            open(os.environ["HIT_FILE"], "w").write(name)
            os.kill(os.getpid(), signal.SIGINT)
            return
        time.sleep(0.0001)


threading.Thread(target=watch, daemon=True).start()
from cli.main import main
main(sys.argv[1:])
'''


@pytest.mark.parametrize("where", ["cache", "extension"])
def test_ctrl_c_where_c_code_would_swallow_it_still_ends_the_command(tmp_path, where):
    """A SIGINT while C code runs Python code: llvmlite running numba's object-cache callback
    (loading the cached controller), or numba's C extensions importing a module while they
    initialise. Before, the first printed "Exception ignored on calling ctypes callback" and the
    command went on (exit 0) or crashed (SIGSEGV); the second printed a traceback and ended as an
    internal error (``ImportError: numba._devicearray failed to import``, exit 1). Now the
    interrupt is deferred past that code and ends the command. Up to 8 tries to land a signal
    in such a ~ms window; 2 landings are enough."""
    script = tmp_path / "watch.py"
    script.write_text(_WATCHER)
    landed = []
    for attempt in range(8):
        hit = tmp_path / f"hit{attempt}"
        command = [sys.executable, str(script), "track", "--env", "BaxterTrack-v0", "--duration", "0.2",
                   "-o", str(tmp_path / "m.json"), "-q"]
        done = subprocess.run(command, capture_output=True, text=True, timeout=300,
                              env={**env_vars(), "HIT_FILE": str(hit), "PYTHONPATH": str(ROOT), "WATCH": where},
                              preexec_fn=default_sigint)
        assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr
        if hit.exists():
            assert done.returncode == 130 and done.stderr == "error: interrupted\n", \
                (hit.read_text(), done.returncode, done.stderr)
            landed.append(hit.read_text())
            if len(landed) == 2:
                break
        else:
            assert done.returncode == 0, done.stderr
    if not landed:
        pytest.skip(f"no SIGINT landed in the {where} window in 8 tries (machine too fast or cache cold)")


def test_an_interrupt_lost_in_a_c_callback_is_raised_again():
    """The safety net: a KeyboardInterrupt that a C library swallows anyway (reported to
    sys.unraisablehook) is delivered again once the callback has returned."""
    code = textwrap.dedent("""\
        import ctypes, time
        from cli.main import _Interrupts

        def callback():
            raise KeyboardInterrupt

        call = ctypes.CFUNCTYPE(None)(callback)
        start = time.monotonic()
        try:
            with _Interrupts():
                call()                      # swallowed by ctypes
                time.sleep(30)              # the interrupt comes back here, cutting the sleep short
            print("not interrupted")
        except KeyboardInterrupt:
            print("interrupted", time.monotonic() - start)
        """)
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60,
                          preexec_fn=default_sigint)
    what, seconds = done.stdout.split()
    assert what == "interrupted" and float(seconds) < 5 and done.stderr == "", (done.stdout, done.stderr)


def test_an_import_cut_short_by_ctrl_c_is_an_interrupt_not_a_bug(tmp_path, monkeypatch):
    """A C extension turns a KeyboardInterrupt during its initialisation into an ImportError
    (pybind11: "initialization failed", raised from the interrupt)."""
    def interrupted_import(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(stages, "track", interrupted_import)
    result = invoke("track", "--env", "BaxterTrack-v0", "-o", str(tmp_path / "m.json"), "-q")
    assert result.exit_code == 130 and result.stderr == "error: interrupted\n", result.output
    monkeypatch.setattr(stages, "track", lambda *a, **k: (_ for _ in ()).throw(ImportError("no module x")))
    one_error_line(invoke("track", "--env", "BaxterTrack-v0", "-o", str(tmp_path / "m.json"), "-q"), 1,
                   "internal error", "ImportError: no module x")


def test_sigterm_unwinds_like_ctrl_c(tmp_path):
    process = subprocess.Popen([str(SCRIPT), "track", "--env", "BaxterTrack-v0", "--duration", "20", "-o",
                                str(tmp_path / "m.json"), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env_vars())
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and stderr == "error: interrupted\n"
    assert list(tmp_path.iterdir()) == []


# ============================================================================ 5. actions and rendering
@pytest.fixture(scope="module")
def track_env():
    env = gym.make("envs:BaxterTrack-v0", duration=1.0)
    yield env
    env.close()


@pytest.mark.parametrize(("action", "message"), [
    (np.array([object()] * 7), "action must be 7 numbers (joint torques, N·m), got array("),
    ([None] * 7, "action must be 7 numbers"),
    (["1"] * 7, "action must be 7 numbers"),
    ([True] * 7, "action must be 7 numbers"),
    ({"s0": 1.0}, "action must be 7 numbers"),
    (np.zeros(6), "action must have shape (7,) (N·m), got (6,)"),
    (np.zeros((7, 1)), "action must have shape (7,)"),
    ([np.nan, 0, 0, 0, 0, 0, 0], "action contains NaN or inf"),
    ([0, 0, 0, 0, 0, 0, -np.inf], "action contains NaN or inf"),
    ([np.inf, -np.inf, 0, 0, 0, 0, 0], "action contains NaN or inf"),
])
def test_a_bad_action_is_an_action_error(track_env, action, message):
    track_env.reset(seed=0)
    with pytest.raises(ActionError) as info:
        track_env.step(action)
    assert issubclass(ActionError, InvalidInputError) and issubclass(ActionError, ValueError)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


@pytest.mark.parametrize("value", [1e6, 1e200, 1.7e308])
def test_a_huge_finite_action_is_clipped_as_documented(track_env, value):
    import mujoco

    u = track_env.unwrapped
    track_env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # no overflow warning on the way
        for sign in (1.0, -1.0):
            obs, _, terminated, _, info = track_env.step(np.full(7, sign * value))
            np.testing.assert_allclose(u.data.actuator_force[u.handles.actuator_ids], sign * u.action_space.high)
            assert not terminated and "unstable" not in info and np.all(np.isfinite(obs["qvel"]))
    assert u.data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)].number == 0   # not zeroed as a bad control


def test_rendering_without_a_display_says_how_to_fix_it():
    code = textwrap.dedent("""\
        import gymnasium as gym, envs
        from envs.base import RenderError
        env = gym.make("envs:BaxterTrack-v0", duration=0.5, render_mode="rgb_array", render_size=(40, 60))
        env.reset(seed=0)
        try:
            env.render()
        except RenderError as exc:
            print(exc)
        """)
    environment = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**environment, "MUJOCO_GL": "glfw"})
    assert done.returncode == 0, done.stderr
    message = done.stdout.strip()
    assert message.startswith("cannot render: no OpenGL context (") and "\n" not in message
    assert "set MUJOCO_GL=egl" in message
    assert issubclass(RenderError, InvalidInputError)


# ============================================================================ 6. clear messages
@pytest.fixture(scope="module")
def model_arrays(tmp_path_factory):
    """A small fitted GMM-DMP's file arrays, to corrupt."""
    path = tmp_path_factory.mktemp("model") / "model.npz"
    GMMDMP(n_components=2).fit(synthetic_demos(3, 7, 60, seed=1)).save(path)
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    return str(arrays.pop("format")), int(arrays.pop("version")), arrays


@pytest.mark.parametrize(("field", "corrupt", "reason"), [
    ("covariances", lambda a: a.__setitem__((0, 0), np.full((2, 2), 1e308)), "not a valid GMM"),
    ("covariances", lambda a: a.__setitem__((0, 0), [[1.0, 2.0], [2.0, 1.0]]), "not a valid GMM"),
    ("means", lambda a: a.__setitem__((0, 0, 0), np.nan), "mixture means contain NaN or inf"),
    ("start", lambda a: a.__setitem__(0, np.nan), "field 'start' contains NaN or inf"),
    ("goal", lambda a: a.__setitem__(3, np.inf), "field 'goal' contains NaN or inf"),
    ("weights", lambda a: a.__setitem__((0, 0), np.nan), "not a valid GMM"),
])
def test_a_corrupted_model_is_one_line_naming_the_file(tmp_path, model_arrays, field, corrupt, reason):
    fmt, version, arrays = model_arrays
    arrays = dict(arrays)
    arrays[field] = arrays[field].copy()
    corrupt(arrays[field])
    path = tmp_path / "bad.npz"
    save_npz_atomic(path, fmt, version, arrays)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # no RuntimeWarning from the loader
        result = invoke("retarget", str(path), "-o", str(tmp_path / "t.npz"), "-q")
    one_error_line(result, 2, f"{path}: corrupted model file", reason)
    assert not (tmp_path / "t.npz").exists()


def _write_csv(path: Path, rows: np.ndarray, delimiter: str = ",") -> Path:
    lines = [delimiter.join(RECORDER_HEADER)] + [delimiter.join(f"{v:.6f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _rows(n: int, dt: float = 0.01) -> np.ndarray:
    t = np.arange(n) * dt
    return np.column_stack([t] + [0.2 * np.sin(0.5 * t + k) for k in range(16)])


@pytest.mark.parametrize(("delimiter", "name"), [(";", "semicolon"), ("\t", "tab")])
def test_a_csv_with_another_delimiter_gets_a_hint(tmp_path, delimiter, name):
    path = _write_csv(tmp_path / "rec.csv", _rows(50), delimiter)
    with pytest.raises(InvalidInputError) as info:
        read_recorder_csv(path, ["left_s0"])
    assert f"{name}-separated" in str(info.value) and "comma-separated" in str(info.value)
    one_error_line(invoke("capture", "pour", "--from-csv", str(path), "-o", str(tmp_path / "d.npz"), "-q"), 2,
                   f"{path}: not a joint_recorder CSV (no 'time' column in header; ",
                   f"the header looks {name}-separated")


def test_a_long_recording_is_resampled_by_the_stated_rule(tmp_path):
    path = _write_csv(tmp_path / "long.csv", _rows(MAX_DEMO_SAMPLES + 500))
    with pytest.warns(ResampledWarning, match=rf"{MAX_DEMO_SAMPLES + 500:,} samples over 24\.99 s resampled to "
                                              rf"{MAX_DEMO_SAMPLES:,} \(79\.99 Hz"):
        t, q = read_recorder_csv(path, ["left_s0", "left_w2"])
    assert t.shape == (MAX_DEMO_SAMPLES,) and q.shape == (MAX_DEMO_SAMPLES, 2)
    assert t[0] == 0.0 and t[-1] == pytest.approx(24.99) and np.allclose(np.diff(t), np.diff(t)[0])
    np.testing.assert_allclose(q[:, 0], 0.2 * np.sin(0.5 * t), atol=1e-5)     # left_s0 is column 1: k = 0
    kept, _ = read_recorder_csv(path, ["left_s0"], max_samples=None)
    assert kept.size == MAX_DEMO_SAMPLES + 500
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # at the cap: no warning, every sample
        t, _ = read_recorder_csv(_write_csv(tmp_path / "ok.csv", _rows(MAX_DEMO_SAMPLES)), ["left_s0"])
    assert t.size == MAX_DEMO_SAMPLES


def test_a_200k_row_csv_is_captured_and_fitted_cheaply(tmp_path):
    """3 min 17 s and 3.1 GB before; now bounded: resampled to MAX_DEMO_SAMPLES (one warning
    line) and a reproduction rollout of at most stages.REPRODUCTION_STEPS steps."""
    rows = _rows(200_000)
    np.savetxt(tmp_path / "huge.csv", rows, delimiter=",", header=",".join(RECORDER_HEADER), comments="",
               fmt="%.6f")
    code = textwrap.dedent("""\
        import resource, sys, time
        from cli.main import cli
        start = time.monotonic()
        for args in (["capture", "pour", "--from-csv", "huge.csv", "-o", "d.npz", "-q"],
                     ["fit", "d.npz", "-o", "m.npz", "--max-components", "4", "-q"]):
            code = cli.main(args, standalone_mode=False)
            assert code == 0, (args, code)
        try:        # this process's peak (ru_maxrss would count the forked parent's pages too)
            status = open("/proc/self/status").read()
            peak = int(status.split("VmHWM:")[1].split()[0])
        except (OSError, IndexError):
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(time.monotonic() - start, peak)
        """)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**env_vars(), "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    seconds, max_rss_kb = map(float, done.stdout.split()[-2:])
    assert seconds < 90 and max_rss_kb < 1_000_000, (seconds, max_rss_kb)
    warning_lines = [line for line in done.stderr.splitlines()
                     if line.startswith("warning: ") and "resampled" in line]
    assert len(warning_lines) == 1, done.stderr
    assert "huge.csv: 200,000 samples over 2000 s resampled to 2,000" in warning_lines[0]
    assert all(line.startswith(("warning: ", "[")) or not line.strip() for line in done.stderr.splitlines())
    assert DemoSet.load(tmp_path / "d.npz").positions[0].shape == (MAX_DEMO_SAMPLES, 7)


@pytest.fixture(scope="module")
def pour_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("pour") / "model.npz"
    model, _ = stages.fit(stages.capture("pour", 2, seed=0), max_components=3)
    model.save(path)
    return model, path


def test_a_retarget_beyond_the_velocity_limits_is_refused(tmp_path, pour_model):
    model, path = pour_model
    assert stages.retarget(model).joint.duration > 1.0                 # the demonstrated speed is fine
    with pytest.raises(stages.StageError) as info:
        stages.retarget(model, duration=0.1)
    message = str(info.value)
    assert message.startswith("the motion: left_") and " rad/s at t = " in message
    assert "above its velocity limit of " in message and "give a duration of at least" in message
    minimum = float(message.split("at least ")[1].split(" s")[0])
    stages.retarget(model, duration=minimum + 0.05)                    # the suggested duration works
    with pytest.raises(stages.StageError, match="velocity limit"):
        stages.retarget(model, duration=max(minimum - 0.3, 0.1))
    out = tmp_path / "t.npz"
    one_error_line(invoke("retarget", str(path), "-o", str(out), "--duration", "0.1", "-q"), 2,
                   "above its velocity limit", "rad/s")
    assert not out.exists()
