"""Speed and accuracy of the adaptive neural controller against a plain numpy transcription.

Usage::

    python benchmarks/bench_control.py                 # full: 20 s circle, reference over all 20,000 steps
    python benchmarks/bench_control.py --quick         # smoke run: 3 s circle, no compile timing
    python benchmarks/bench_control.py --json out.json # also write every number
    python benchmarks/bench_control.py --threads 0     # keep the inherited BLAS thread pools in 1-4 as well
    python benchmarks/bench_control.py --no-compile    # skip the JIT compile timing
    python benchmarks/bench_control.py --previous none # skip the previous implementation in 0

What is measured, all in one run:

0. **The README's loop** (README.md, "Trajectory tracking"): ``ctrl =
   AdaptiveNeuralController.from_robot(<Baxter's RobotDescription>, dt=0.001)`` and, on
   ``gym.make("BaxterTrack-v0")``, ``tau = ctrl.step(obs); obs, ... = env.step(tau)`` until the
   episode ends (``--loop-duration`` s, seed 0; ``ctrl.reset()`` and ``env.reset`` untimed;
   garbage collection on, as a user runs it). Each implementation runs in its own fresh
   interpreter (:data:`LOOP_SCRIPT`) with the inherited environment: nothing sets a thread
   variable or limits a thread pool. Rows: ours idle and with the other core busy (a ``while
   True: pass`` process runs during the episode), and the same loop on the sources of
   ``--previous`` (default: the last commit with the BLAS products; ``git archive`` into a
   temporary directory with its own numba cache) idle, busy, and busy with
   ``OPENBLAS_NUM_THREADS=1`` in that interpreter's environment (what the previous path
   needed). After one warm-up episode per interpreter, ``--loop-repeats`` rounds each run one
   episode of every row, so that a change of the machine's load hits every row alike; printed:
   best (median) steps/s, against the target of 10,000 steps/s with the other core busy, ours
   busy / each previous row, and a hash of each episode's torques (are idle and busy runs the
   same to the bit?).
1. **Closed loop.** ``BaxterTrack-v0`` (0.94 kg payload, seed 0) with
   ``baxter_controller()`` (float32 weights): wall time of
   ``controller.step + env.step`` per control step, as a multiple of real time, and the
   environment step alone (replaying the recorded torques) for comparison. The recorded
   observations are the input of 2 and 3.
2. **Step speed** on the recorded observations (replayed open loop, so every implementation
   sees the same inputs): ours (the compiled step of ``dmp_pipeline.control._kernels``) with
   float32 weights (the default) and float64 weights, the plain transcription below (the
   reference), ours without the NN (the control law alone) and the four weight-block
   matrix-vector products alone (the kernel's compiled loops on our storage, and BLAS gemv
   called from numba on the same arrays: the memory-bound floor of any implementation
   that reads every weight once per step). Ours: best (and median) of ``--repeats`` passes
   over all steps (``reset()`` before each), with the share of the weight flush (every
   ``flush_every`` steps) timed inside the best pass; the reference: one pass over
   ``--reference-duration`` s. Garbage collection off while timing. Ratios = reference
   time / our time per step (> 1: ours faster).
3. **Accuracy**: torques of ours against the float64 reference over the whole
   reference run, as ``max_t |tau - tau_ref| / max_t |tau_ref|`` per joint (the report gives the
   worst joint), and the same for the NN compensation torque alone (a stricter test: it
   is smaller than the total).
4. **JIT compile time** (not with ``--quick``): two fresh interpreters with an empty, then
   the filled numba cache (``NUMBA_CACHE_DIR``, a temporary directory): import of
   ``dmp_pipeline.control``, ``envs.robot.baxter_controller()`` (compiles or loads the float32 kernel) and the
   first 40 steps.

The reference (:class:`PlainReference`) transcribes the paper's equations with nothing
shared with the library but the constants: every activation by its distance to every
centre (eq. 28), the paper's block matrices (``S_M v_d_dot = v_d_dot kron S``, eqs. 39-41),
and the update law (48) applied to every weight each step, all in float64.

In 1-4 the BLAS thread pools are limited to one thread (``--threads 1``, threadpoolctl) so
that the numpy reference and the BLAS floor are one core's (ours calls no BLAS). The header
prints versions, CPU count and the load average, which matters on a shared machine: other
processes slow every row, not the ratios as much.
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import io
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import scipy  # noqa: E402
from numba import njit  # noqa: E402

import envs  # noqa: E402,F401  (registers the environments)
from dmp_pipeline.control import AdaptiveNeuralController, NetworkConfig  # noqa: E402
from dmp_pipeline.control import _kernels as kernels  # noqa: E402
from envs.robot import (
    ARM_JOINTS,  # noqa: E402
    baxter_controller,  # noqa: E402
)

ROOT = Path(__file__).resolve().parents[1]
#: The last commit whose controller multiplied by the weights with BLAS (gemv per step from
#: numba, scipy's gemm per flush): the "previous path" of section 0.
PREVIOUS = "1ce0614c324f76e2636ecb5ee8217a66da14fc29"
#: Steps/s the README's loop must reach with the other core busy (issue 13, item 5).
LOOP_TARGET = 10_000

#: Section 0's worker, a fresh interpreter: builds the README's loop, runs one warm-up episode,
#: prints "ready", then runs one timed episode per line "run" on stdin (prints its steps/s and a
#: hash of its torques as JSON) until stdin closes.
LOOP_SCRIPT = """
import hashlib, json, os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
import gymnasium as gym
import numpy as np
import envs  # registers the environments
from dmp_pipeline.control import AdaptiveNeuralController
from envs.robot import baxter_description

env = gym.make("BaxterTrack-v0", duration=float(sys.argv[1]))
ctrl = AdaptiveNeuralController.from_robot(baxter_description(), dt=0.001)
assert env.unwrapped.control_dt == 0.001


def episode():
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    torques = []
    start = time.perf_counter()
    while True:
        tau = ctrl.step(obs)
        obs, _, terminated, truncated, _ = env.step(tau)
        torques.append(tau)
        if terminated or truncated:
            break
    elapsed = time.perf_counter() - start
    return {"rate": len(torques) / elapsed, "hash": hashlib.sha256(np.array(torques).tobytes()).hexdigest()[:12]}


episode()                                                    # warm-up
print("ready", flush=True)
for line in sys.stdin:
    print(json.dumps(episode()), flush=True)
"""


class PlainReference:
    """Plain numpy transcription of eqs. (28), (30)-(37), (41) and (48) for Baxter (float64).

    Same choices as the library: 3 nodes per input dimension at the limits and the
    midpoint, widths = the node spacing, C on two and r on four 7-D sub-grids (the other
    blocks' coordinates at their range centres), analytic ``v_d_dot``, clamp margin 0.01,
    torque clipping and the anti-windup hold.
    """

    def __init__(self, ctrl: AdaptiveNeuralController) -> None:
        n, nodes, width = ctrl.n, ctrl.network.nodes, ctrl.network.width
        self.n, self.dt = n, ctrl.dt
        self.k1, self.k2, self.barrier = ctrl.k1.copy(), ctrl.k2.copy(), ctrl.barrier.copy()
        env = ctrl.envelope
        self.delta0, self.delta_inf, self.a, self.sigma = env.delta0, env.delta_inf, env.a, env.sigma
        self.margin = ctrl.clamp_margin
        self.limit = ctrl.torque_limits.copy()
        self.gamma = {m: ctrl.network.gamma(m) for m in "MCGr"}
        self.rho = {m: ctrl.network.rho(m) for m in "MCGr"}
        joint = np.array([[j.lower, j.upper] for j in ARM_JOINTS])
        vel = np.array([j.velocity for j in ARM_JOINTS])
        ranges = [joint, np.column_stack([-vel, vel]), np.column_stack([-vel, vel]),
                  np.column_stack([-2 * vel, 2 * vel])]                        # theta, theta_dot, v_d, v_d_dot
        grids, mids, chis = [], [], []
        for lo_hi in ranges:
            axes = [np.linspace(lo, hi, nodes) for lo, hi in lo_hi]
            mesh = np.meshgrid(*axes, indexing="ij")
            grids.append(np.stack([m.ravel() for m in mesh], axis=1))          # (N, n), first dim slowest
            mids.append(lo_hi.mean(axis=1))
            chis.append(width * (lo_hi[:, 1] - lo_hi[:, 0]) / (nodes - 1))
        N = grids[0].shape[0]

        def cross(blocks):
            rows = []
            for b in blocks:
                parts = [grids[q] if q == b else np.tile(mids[q], (N, 1)) for q in blocks]
                rows.append(np.hstack(parts))
            return np.vstack(rows), np.concatenate([chis[q] for q in blocks])

        self.centres = {"G": (grids[0], chis[0]), "C": cross([0, 1]), "r": cross([0, 1, 2, 3])}
        self.W_M = np.zeros((n * N, n))            # the paper's W_M in R^{nN x n}
        self.W_C = np.zeros((2 * n * N, n))        # W_C in R^{2nN x n}
        self.W_G = np.zeros((N, n))
        self.W_r = np.zeros((4 * N, n))
        self.lo = self.hi = None

    def step(self, obs: dict) -> tuple[np.ndarray, np.ndarray]:
        """(torque, NN compensation torque), both (n,) N·m."""
        q, qd, qr, qdr, qddr = (np.asarray(obs[k], dtype=float) for k in ("qpos", "qvel", "q_ref", "qd_ref",
                                                                           "qdd_ref"))
        t = float(obs["time"][0])
        e = q - qr
        if self.lo is None:
            self.lo = np.where(e >= 0, self.sigma, 1.0)
            self.hi = np.where(e >= 0, 1.0, self.sigma)
        lo, hi = self.lo, self.hi
        decay = (self.delta0 - self.delta_inf) * np.exp(-self.a * t)
        delta, delta_dot, delta_ddot = decay + self.delta_inf, -self.a * decay, self.a ** 2 * decay   # eq. (30)
        z = e / delta
        violated = np.any((z <= -lo) | (z >= hi))
        z_c = np.clip(z, -(1 - self.margin) * lo, (1 - self.margin) * hi)
        clamped = z_c != z
        phi = np.log((z_c + lo) / (hi - z_c))                                   # eqs. (32), (34)
        l_prime = 1 / (z_c + lo) + 1 / (hi - z_c)                               # eq. (37)
        v_d = -self.k1 * delta * phi + qdr + delta_dot / delta * e              # eq. (33)
        e_dot = qd - qdr
        phi_dot = np.where(clamped, 0.0, l_prime * (e_dot - delta_dot / delta * e) / delta)
        v_d_dot = (-self.k1 * (delta_dot * phi + delta * phi_dot) + qddr
                   + (delta_ddot * delta - delta_dot ** 2) / delta ** 2 * e + delta_dot / delta * e_dot)
        e_v = qd - v_d

        def rbf(name, x):                                                       # eq. (28)
            centres, chi = self.centres[name]
            return np.exp(-np.sum(((x - centres) / chi) ** 2, axis=1))

        S_G = rbf("G", q)                                                       # S_M(theta) = blockdiag(S_G)
        S_C = rbf("C", np.concatenate([q, qd]))
        S_r = rbf("r", np.concatenate([q, qd, v_d, v_d_dot]))
        SM_vdot = np.kron(v_d_dot, S_G)                                         # S_M v_d_dot, (nN,)
        SC_vd = np.kron(v_d, S_C)                                               # S_C v_d, (2nN,)
        nn = self.W_M.T @ SM_vdot + self.W_C.T @ SC_vd + self.W_G.T @ S_G + self.W_r.T @ S_r   # eq. (41)
        tau = -self.k2 * e_v - self.barrier * l_prime * phi / delta + nn       # eq. (36)
        clipped = np.clip(tau, -self.limit, self.limit)
        if not (violated or np.any(clipped != tau)):                            # eq. (48), explicit Euler
            g, r, dt = self.gamma, self.rho, self.dt
            self.W_M += dt * (-g["M"] * (np.outer(SM_vdot, e_v) + r["M"] * self.W_M))
            self.W_C += dt * (-g["C"] * (np.outer(SC_vd, e_v) + r["C"] * self.W_C))
            self.W_G += dt * (-g["G"] * (np.outer(S_G, e_v) + r["G"] * self.W_G))
            self.W_r += dt * (-g["r"] * (np.outer(S_r, e_v) + r["r"] * self.W_r))
        return clipped, nn


def record(duration: float, seed: int) -> dict:
    """Closed loop on BaxterTrack-v0: observations, torques and timings."""
    env = gym.make("envs:BaxterTrack-v0", duration=duration)
    obs, _ = env.reset(seed=seed)
    unwrapped = env.unwrapped
    ctrl = baxter_controller(dt=unwrapped.control_dt,
                                               torque_limits=np.asarray(env.action_space.high))
    observations, torques = [], []
    gc.disable()
    start = time.perf_counter()
    while True:
        observations.append(obs)
        tau = ctrl.step(obs)
        torques.append(tau)
        obs, _, terminated, truncated, _ = unwrapped.step(tau)
        if terminated or truncated:
            break
    loop = time.perf_counter() - start
    gc.enable()
    # the environment alone, replaying the same torques
    env.reset(seed=seed)
    gc.disable()
    start = time.perf_counter()
    for tau in torques:
        unwrapped.step(tau)
    env_only = time.perf_counter() - start
    gc.enable()
    env.close()
    errors = np.array([o["qpos"] - o["q_ref"] for o in observations])
    after = np.arange(len(observations)) * unwrapped.control_dt >= 4.0
    return {"observations": observations, "n_steps": len(observations), "dt": unwrapped.control_dt,
            "loop_s": loop, "env_s": env_only,
            "max_error_after_4s": float(np.abs(errors[after]).max()) if after.any() else float("nan")}


def time_ours(observations: list, repeats: int, **kwargs) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    """(best s/step, median s/step, flush s/step of the best pass, torques, compensation) of ours."""
    ctrl = baxter_controller(dt=0.001, **kwargs)
    networks = ctrl.networks
    flush, flush_time = networks.flush, [0.0]

    def timed_flush() -> None:                       # the weight flush (once per flush_every steps), timed
        start = time.perf_counter()
        flush()
        flush_time[0] += time.perf_counter() - start

    networks.flush = timed_flush
    times, flushes, torques, comps = [], [], None, None
    for repeat in range(repeats):
        ctrl.reset()
        flush_time[0] = 0.0
        out = np.empty((len(observations), 7))
        gc.disable()
        start = time.perf_counter()
        for k, obs in enumerate(observations):
            out[k] = ctrl.step(obs)
        times.append((time.perf_counter() - start) / len(observations))
        gc.enable()
        flushes.append(flush_time[0] / len(observations))
        if repeat == 0:
            torques = out
            ctrl.reset()
            comps = np.empty_like(out)
            for k, obs in enumerate(observations):
                ctrl.step(obs)
                comps[k] = ctrl.last_.compensation.sum(axis=0)
    best = int(np.argmin(times))
    return times[best], float(np.median(times)), flushes[best], torques, comps


def time_reference(observations: list) -> tuple[float, np.ndarray, np.ndarray]:
    ref = PlainReference(baxter_controller(dt=0.001))
    torques = np.empty((len(observations), 7))
    comps = np.empty_like(torques)
    gc.disable()
    start = time.perf_counter()
    for k, obs in enumerate(observations):
        torques[k], comps[k] = ref.step(obs)
    elapsed = (time.perf_counter() - start) / len(observations)
    gc.enable()
    return elapsed, torques, comps


@njit(cache=True)
def _four_products_ours(V, P, ni, y):
    """The kernel's four weight-block products (its compiled loops), nothing else."""
    kernels._products(V, P, ni, 0, y)


@njit(cache=True)
def _four_products_blas(V0, V1, V2, V3, P, y0, y1, y2, y3):
    """The same four products by BLAS gemv (np.dot in numba) on the same (w, N) arrays."""
    for b, (V, y) in enumerate(((V0, y0), (V1, y1), (V2, y2), (V3, y3))):
        np.dot(V, P[b, 0], y)


def time_gemv_floor(repeats: int, dtype: str) -> tuple[float, float]:
    """The four activation-times-weights products alone (every weight read once), s per step:
    (the kernel's loops, BLAS gemv), on random weights and activations in our storage."""
    ctrl = baxter_controller(dt=0.001, network=NetworkConfig(weight_dtype=dtype))
    nets = ctrl.networks
    V, P, _, ni, _ = nets.kernel_arrays
    rng = np.random.default_rng(0)
    V[...] = rng.standard_normal(V.shape)
    P[...] = rng.random(P.shape)
    y = np.zeros(int(ni[kernels.NI_YSIZE]), dtype=V.dtype)
    ys = [np.zeros(v.shape[0], dtype=V.dtype) for v in nets._Vstore]
    runs = {"ours": lambda: _four_products_ours(V, P, ni, y),
            "blas": lambda: _four_products_blas(*nets._Vstore, P, *ys)}
    best = {}
    for name, run in runs.items():
        run()
        best[name] = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(2000):
                run()
            best[name] = min(best[name], (time.perf_counter() - start) / 2000)
    np.testing.assert_allclose(y, np.concatenate(ys), rtol=1e-4 if dtype == "float32" else 1e-12)
    return best["ours"], best["blas"]


COMPILE_SCRIPT = """
import time
start = time.perf_counter()
import numpy as np
from envs.robot import baxter_controller
imported = time.perf_counter()
ctrl = baxter_controller(dt=0.001)
built = time.perf_counter()
zero = np.zeros(7)
for k in range(40):                              # includes a flush
    ctrl.step({"qpos": zero, "qvel": zero, "q_ref": zero, "qd_ref": zero, "qdd_ref": zero,
               "time": np.array([k * 0.001])})
done = time.perf_counter()
print(imported - start, built - imported, done - built)
"""


def time_compile() -> dict[str, float]:
    """Cold (empty numba cache) and warm (cached) start of a fresh interpreter, s: import of
    dmp_pipeline.control, construction of the Baxter controller (compiles or loads the float32
    kernel) and its first 40 steps."""
    result = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        for label in ("cold", "warm"):
            out = subprocess.run([sys.executable, "-c", COMPILE_SCRIPT], env=env, cwd=ROOT, check=True,
                                 capture_output=True, text=True).stdout.split()
            imported, built, steps = (float(v) for v in out[-3:])
            result.update({f"{label}_import_s": imported, f"{label}_construct_s": built,
                           f"{label}_steps_s": steps})
    return result


class _LoopWorker:
    """A :data:`LOOP_SCRIPT` process on the sources in ``source`` (inherited environment plus
    ``extra_env``), ready to run episodes."""

    def __init__(self, source: Path, duration: float, extra_env: dict | None = None,
                 cache: str | None = None) -> None:
        env = dict(os.environ, PYTHONPATH=str(source), **(extra_env or {}))
        if cache is not None:
            env["NUMBA_CACHE_DIR"] = cache
        self.process = subprocess.Popen([sys.executable, "-c", LOOP_SCRIPT, str(duration)], env=env, cwd=source,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self.process.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the README loop on {source} did not start (exit code {self.process.wait()})")

    def episode(self) -> dict:
        self.process.stdin.write("run\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def _previous_sources(rev: str, into: Path) -> Path | None:
    """``dmp_pipeline`` and ``envs`` of commit ``rev`` (git archive) in ``into``, or None."""
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "dmp_pipeline", "envs"], check=True,
                                 capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        print(f"previous path: git archive {rev} failed ({error}); skipped")
        return None
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def readme_loop(duration: float, repeats: int, previous: str | None) -> dict:
    """Section 0 for ours and (unless ``previous`` is None) the previous path: steps/s per row.

    One worker process per implementation (started before any timing); the rows' episodes are
    interleaved (``repeats`` rounds, each running every row once), so that a change of the
    machine's load affects every row alike. A busy row runs a ``while True: pass`` process
    during its episode (started 0.2 s before it).
    """
    workers: dict[str, _LoopWorker] = {}
    rows: dict[str, tuple[str, bool]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            workers["ours"] = _LoopWorker(ROOT, duration)
            rows.update({"ours, idle": ("ours", False), "ours, busy": ("ours", True)})
            source = _previous_sources(previous, Path(tmp) / "src") if previous is not None else None
            if source is not None:
                cache = str(Path(tmp) / "numba")                        # its own kernel, compiled here
                label = f"previous ({previous[:7]})"
                workers[label] = _LoopWorker(source, duration, cache=cache)
                workers["1 thread"] = _LoopWorker(source, duration, {"OPENBLAS_NUM_THREADS": "1"}, cache)
                rows.update({f"{label}, idle": (label, False), f"{label}, busy": (label, True),
                             f"{label}, busy, OPENBLAS_NUM_THREADS=1": ("1 thread", True)})
            episodes: dict[str, list[dict]] = {name: [] for name in rows}
            loads = []
            for _ in range(repeats):
                for name, (worker, busy) in rows.items():
                    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
                    try:
                        if busy:
                            time.sleep(0.2)
                        episodes[name].append(workers[worker].episode())
                    finally:
                        if spinner is not None:
                            spinner.kill()
                            spinner.wait()
                loads.append(os.getloadavg()[0])
        finally:
            for worker in workers.values():
                worker.close()
    result = {}
    for name, runs in episodes.items():
        rates = [run["rate"] for run in runs]
        result[name] = {"rates": rates, "best": max(rates), "median": float(np.median(rates)),
                        "hashes": sorted({run["hash"] for run in runs})}
    print(f"\nREADME loop (ctrl.step + env.step on BaxterTrack-v0, {duration:g} s episodes, best (median) of "
          f"{repeats} interleaved rounds; fresh interpreters, inherited thread setup unless noted; load average "
          f"{min(loads):.2f}-{max(loads):.2f}):")
    ours_busy = result["ours, busy"]
    for name, row in result.items():
        versus = (f"{ours_busy['best'] / row['best']:5.2f}x ({ours_busy['median'] / row['median']:5.2f}x)"
                  if name.startswith("previous") else "")
        print(f"  {name:<48} {row['best']:8,.0f} ({row['median']:7,.0f}) steps/s  "
              f"{row['best'] / LOOP_TARGET:5.2f}x target  {versus:>16}  torques {','.join(row['hashes'])}")
    same = len(result["ours, idle"]["hashes"] + result["ours, busy"]["hashes"]) == 2 and \
        result["ours, idle"]["hashes"] == result["ours, busy"]["hashes"]
    status = "met" if ours_busy["best"] >= LOOP_TARGET else "NOT met"
    print(f"  target >= {LOOP_TARGET:,} steps/s with the other core busy: {status} (the ratio column: ours busy / "
          f"that row, best (median)); ours' torques the same to the bit in every episode, idle and busy: "
          f"{'yes' if same else 'NO'}")
    result["load_average"] = [min(loads), max(loads)]
    return result


def relative_error(ours: np.ndarray, ref: np.ndarray) -> float:
    """max over joints of max_t |ours - ref| / max_t |ref|."""
    scale = np.abs(ref).max(axis=0)
    scale[scale == 0] = 1.0
    return float((np.abs(ours - ref).max(axis=0) / scale).max())


def source_hash() -> str:
    root = Path(__file__).resolve().parents[1] / "dmp_pipeline" / "control"
    digest = hashlib.sha256()
    for path in sorted(root.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=20.0, help="closed-loop run length, s")
    parser.add_argument("--reference-duration", type=float, default=None,
                        help="steps of the plain reference, s (default: the whole run)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1,
                        help="BLAS threads in sections 1-4 (0: leave the pools alone; section 0 always does)")
    parser.add_argument("--loop-duration", type=float, default=5.0, help="episode length of section 0, s")
    parser.add_argument("--loop-repeats", type=int, default=5, help="timed episodes per row of section 0")
    parser.add_argument("--previous", type=str, default=PREVIOUS,
                        help="commit of the previous implementation for section 0 ('none': skip)")
    parser.add_argument("--quick", action="store_true",
                        help="3 s run, 2 repeats, no compile timing, no previous path (smoke test)")
    parser.add_argument("--no-compile", action="store_true", help="skip the JIT compile timing (~20 s)")
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    if args.quick:
        args.duration, args.repeats, args.loop_duration, args.loop_repeats, args.previous = 3.0, 2, 2.0, 3, "none"
    load_start = os.getloadavg()
    threads = {"OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"}
    print(f"bench_control: python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"mujoco {mujoco.__version__}; {os.cpu_count()} CPUs; thread variables "
          f"{ {k: v for k, v in os.environ.items() if k in threads} or 'unset'}; BLAS threads in 1-4 "
          f"{args.threads if args.threads > 0 else 'inherited'}; load average {load_start[0]:.2f}; "
          f"sources {source_hash()}")
    loop = readme_loop(args.loop_duration, args.loop_repeats, None if args.previous == "none" else args.previous)
    limiter = None
    if args.threads > 0:
        from threadpoolctl import threadpool_limits
        limiter = threadpool_limits(args.threads)

    rec = record(args.duration, args.seed)
    observations = rec["observations"]
    n_steps, dt = rec["n_steps"], rec["dt"]
    ref_steps = n_steps if args.reference_duration is None else min(n_steps, int(args.reference_duration / dt))
    print(f"closed loop: {n_steps} steps ({n_steps * dt:.1f} s simulated), max |e| after 4 s "
          f"{rec['max_error_after_4s']:.2e} rad")

    t32, t32_med, flush32, tau32, comp32 = time_ours(observations, args.repeats)
    float64 = NetworkConfig(weight_dtype="float64")
    t64, t64_med, flush64, tau64, comp64 = time_ours(observations, args.repeats, network=float64)
    t_law, t_law_med, _, _, _ = time_ours(observations, args.repeats, learning=False)
    (floor32, blas32), (floor64, blas64) = (time_gemv_floor(args.repeats, d) for d in ("float32", "float64"))
    t_ref, tau_ref, comp_ref = time_reference(observations[:ref_steps])

    rows = [
        ("ours, float32 weights (default)", t32, t32_med),
        ("ours, float64 weights", t64, t64_med),
        ("plain numpy transcription (float64, reference)", t_ref, t_ref),
        ("ours without NN (control law only)", t_law, t_law_med),
        ("floor: 4 weight-block mat-vec products, float32", floor32, floor32),
        ("  the same by BLAS gemv (--threads), float32", blas32, blas32),
        ("floor: 4 weight-block mat-vec products, float64", floor64, floor64),
        ("  the same by BLAS gemv (--threads), float64", blas64, blas64),
    ]
    print(f"\n{'step (torque + weight update, 398,034 weights)':<50} {'us/step':>16} {'steps/s':>9} {'vs ref':>8}")
    for name, best, median in rows:
        print(f"{name:<50} {best * 1e6:7.1f} ({median * 1e6:6.1f}) {1 / best:9.0f} {t_ref / best:7.1f}x")
    print(f"(best (median) of {args.repeats} passes; of ours' time, the weight flush every "
          f"{NetworkConfig().flush_every} steps takes {flush32 * 1e6:.1f} us/step amortised in float32, "
          f"{flush64 * 1e6:.1f} in float64)")
    accuracy = {
        "float32_torque": relative_error(tau32[:ref_steps], tau_ref),
        "float64_torque": relative_error(tau64[:ref_steps], tau_ref),
        "float32_compensation": relative_error(comp32[:ref_steps], comp_ref),
        "float64_compensation": relative_error(comp64[:ref_steps], comp_ref),
    }
    print(f"\naccuracy over {ref_steps} steps ({ref_steps * dt:.1f} s), max_t |tau - tau_ref| / max_t |tau_ref|, "
          "worst joint:")
    for key, value in accuracy.items():
        print(f"  {key:<24} {value:.2e}   (target <= 1e-4)")
    per_step_loop = rec["loop_s"] / n_steps
    per_step_env = rec["env_s"] / n_steps
    print(f"\nclosed loop (controller + env.step): {per_step_loop * 1e6:.1f} us/step = "
          f"{dt / per_step_loop:.2f}x real time; env.step alone {per_step_env * 1e6:.1f} us "
          f"({dt / per_step_env:.1f}x real time)")
    compile_times = {}
    if not (args.quick or args.no_compile):
        compile_times = time_compile()
        print("JIT (fresh interpreter; numba cache empty, then filled): import of dmp_pipeline.control "
              f"{compile_times['cold_import_s']:.2f} / {compile_times['warm_import_s']:.2f} s, "
              f"baxter_controller() {compile_times['cold_construct_s']:.2f} / "
              f"{compile_times['warm_construct_s']:.2f} s, "
              f"first 40 steps {compile_times['cold_steps_s']:.2f} / {compile_times['warm_steps_s']:.2f} s")
    load_end = os.getloadavg()
    print(f"load average at start {load_start[0]:.2f}, at end {load_end[0]:.2f} ({os.cpu_count()} CPUs)")
    if args.json:
        result = {"readme_loop": loop,
                  "rows": {name: {"best_s": best, "median_s": median} for name, best, median in rows},
                  "flush_s_per_step": {"float32": flush32, "float64": flush64},
                  "accuracy": accuracy, "n_steps": n_steps, "reference_steps": ref_steps,
                  "closed_loop_s_per_step": per_step_loop, "env_s_per_step": per_step_env,
                  "real_time_factor": dt / per_step_loop, "compile": compile_times,
                  "load_average": [load_start[0], load_end[0]], "sources": source_hash()}
        Path(args.json).write_text(json.dumps(result, indent=2))
    if limiter is not None:
        limiter.unregister()


if __name__ == "__main__":
    main()
